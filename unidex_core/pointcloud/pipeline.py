"""One frame's visual alignment: human hand out, robot hand in, point cloud of N points.

:func:`scene_point_cloud` chains :mod:`.render` (robot meshes -> depth), :mod:`.merge`
(z-merge, back-projection, frame change, crop, FPS)::

    from unidex_core.pointcloud import human_hand_mask, scene_point_cloud
    mask = human_hand_mask((w, h), K, keypoints_cam, precomputed=frame.mask() if frame.mask else None,
                           scene_depth=depth)
    pts = scene_point_cloud(depth, rgb, K, human_mask=mask,
                            robot_meshes=[(verts_cam, faces)],        # posed hand(s), camera frame
                            T_out_camera=None, box=(lo, hi), n_points=10_000)   # (10000, 6) float32

The order is the official one: mask, z-merge, drop depth > 1.15 m, back-project, change frame,
crop, FPS. ``box`` is in the output frame (the camera frame when ``T_out_camera`` is ``None``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from unidex_core.errors import InputError
from unidex_core.pointcloud.merge import (
    MAX_DEPTH_M,
    ROBOT_COLOR,
    backproject,
    check_box,
    crop_box,
    farthest_point_sample,
    merge_depth,
    transform,
)
from unidex_core.pointcloud.render import concat_meshes, render_depth

__all__ = ["scene_point_cloud", "robot_depth_image", "align_frame"]


def robot_depth_image(robot_meshes: Sequence[tuple[np.ndarray, np.ndarray]], K,
                      size: tuple[int, int]) -> np.ndarray | None:
    """Depth ``(H, W) float32`` (inf = empty) of all ``[(vertices_cam (V, 3), faces (F, 3)), ...]``, or ``None``."""
    meshes = [m for m in robot_meshes if len(m[1])]
    if not meshes:
        return None
    V, F = concat_meshes(meshes)
    return render_depth(V, F, K, size)


def align_frame(depth, rgb, K, *, human_mask=None, robot_meshes=(), robot_depth=None,
                robot_color=ROBOT_COLOR) -> dict:
    """The z-buffer merge of one frame, shared by the point cloud and the image
    (:func:`unidex_core.pointcloud.image.aligned_image`).

    Returns ``{"depth": merged (H, W) float32 (0 = empty), "rgb": merged (H, W, 3) uint8 (robot
    pixels ``robot_color``, removed human pixels 0), "robot_depth": (H, W) float32 (inf = no robot),
    "robot_mask": (H, W) bool (pixels the robot took), "human_mask": the mask given}``.
    """
    d = np.asarray(depth)
    if d.ndim != 2:
        raise InputError(f"align_frame: depth must be (H, W), got {d.shape}")
    h, w = d.shape
    rd = robot_depth_image(robot_meshes, K, (w, h)) if robot_meshes else None
    if robot_depth is not None:
        given = np.asarray(robot_depth, dtype=np.float32)
        given = np.where(np.isfinite(given) & (given > 0), given, np.float32(np.inf))
        rd = given if rd is None else np.minimum(rd, given)
    merged_d, merged_rgb, robot = merge_depth(d, rgb, human_mask, rd, robot_color, return_robot_mask=True)
    if rd is None:
        rd = np.full((h, w), np.inf, np.float32)
    hm = None if human_mask is None else np.asarray(human_mask, dtype=bool)
    return {"depth": merged_d, "rgb": merged_rgb, "robot_depth": rd, "robot_mask": robot, "human_mask": hm}


def points_from_aligned(aligned: dict, K, *, T_out_camera=None, box=None, n_points: int = 10_000,
                        max_depth: float | None = MAX_DEPTH_M, stride: int = 1, rng=None, start: int = 0,
                        backend: str = "auto", return_count: bool = False):
    """The rest of :func:`scene_point_cloud` after :func:`align_frame`: back-project, frame, crop, FPS."""
    from unidex_core.pointcloud.fps import numba_available

    if T_out_camera is None and numba_available():  # back-project and crop in one compiled pass
        if box is not None:
            check_box(*box)
        from unidex_core.pointcloud import _kernels

        pts = _kernels.backproject_crop(aligned["depth"], aligned["rgb"], K, max_depth, stride, box)
    else:
        pts = backproject(aligned["depth"], aligned["rgb"], K, max_depth, stride=stride)
        if T_out_camera is not None:
            pts = transform(pts, T_out_camera)
        if box is not None:
            lo, hi = box
            pts = crop_box(pts, lo, hi)
    out, n_real = farthest_point_sample(pts, n_points, start=start, rng=rng, backend=backend)
    out = np.ascontiguousarray(out, dtype=np.float32)
    return (out, n_real) if return_count else out


def scene_point_cloud(
    depth,
    rgb,
    K,
    *,
    human_mask: np.ndarray | None = None,
    robot_meshes: Sequence[tuple[np.ndarray, np.ndarray]] = (),
    robot_depth: np.ndarray | None = None,
    robot_color=ROBOT_COLOR,
    T_out_camera: np.ndarray | None = None,
    box: tuple[Sequence[float], Sequence[float]] | None = None,
    n_points: int = 10_000,
    max_depth: float | None = MAX_DEPTH_M,
    stride: int = 1,
    rng=None,
    start: int = 0,
    backend: str = "auto",
    return_count: bool = False,
):
    """The point cloud of one RGB-D frame with the human hand replaced by the robot hand.

    Args:
        depth: ``(H, W)`` scene depth, metres (0 = unknown).
        rgb: ``(H, W, 3) uint8`` scene colour.
        K: ``(3, 3)`` intrinsics of both images.
        human_mask: ``(H, W) bool`` True on the human hand (see :func:`.mask.human_hand_mask`).
        robot_meshes: posed robot hands ``[(vertices (V, 3) OpenCV camera frame, faces (F, 3))]``;
            rendered with :func:`.render.render_depth`.
        robot_depth: an already rendered robot depth ``(H, W)`` (inf / 0 = none); combined with
            ``robot_meshes`` by the nearer surface.
        robot_color: uint8 RGB of robot pixels.
        T_out_camera: ``(4, 4)`` pose of the camera in the output frame (``None``: camera frame).
        box: ``(lo (3,), hi (3,))`` crop in the output frame, or ``None``.
        n_points: N; fewer real points are padded by repetition.
        max_depth: depth truncation (metres), ``None`` for none.
        stride: back-project every ``stride``-th pixel (1 = all; 2 quarters the FPS input).
        rng, start, backend: FPS start (see :func:`.fps.farthest_point_indices`).
        return_count: also return how many of the N points are real (not repeats).

    Returns:
        ``(N, 6) float32`` xyz metres in the output frame + rgb in [0, 1]; with ``return_count``,
        ``(points, n_real)``. A frame without any valid point gives zeros and ``n_real = 0``.
    """
    if np.ndim(depth) != 2:
        raise InputError(f"scene_point_cloud: depth must be (H, W), got {np.shape(depth)}")
    aligned = align_frame(depth, rgb, K, human_mask=human_mask, robot_meshes=robot_meshes,
                          robot_depth=robot_depth, robot_color=robot_color)
    return points_from_aligned(aligned, K, T_out_camera=T_out_camera, box=box, n_points=n_points,
                               max_depth=max_depth, stride=stride, rng=rng, start=start, backend=backend,
                               return_count=return_count)
