"""Merge a rendered robot hand into a scene RGB-D image and turn it into a coloured point cloud.

The steps of the official training loaders, as pure numpy functions:

1. :func:`merge_depth` removes the human-hand pixels (``human_mask``) from the scene and z-merges
   the rendered robot hand: a pixel takes the robot where the robot is rendered there and the
   scene is empty (unknown depth or masked) or farther. Robot pixels get one fixed colour (black,
   as the official renderer paints the hand).
2. :func:`backproject` drops depth above ``max_depth`` (1.15 m, official) and back-projects the
   remaining pixels with the pinhole model into ``(P, 6)`` points: xyz metres in the camera frame
   + rgb in [0, 1].
3. :func:`transform` maps the points to another frame (``T_a_camera``), :func:`crop_box` keeps an
   axis-aligned box, :func:`farthest_point_sample` downsamples (see :mod:`.fps`).

Conventions: camera frame **OpenCV** (x right, y down, z forward); depth ``(H, W)`` metres with 0
(or NaN / inf) = unknown; ``K`` ``(3, 3)``; pixel centres at integer coordinates. The official
crop boxes are written in the OpenGL camera frame: :func:`box_gl_to_cv` converts them.
"""

from __future__ import annotations

import numpy as np

from unidex_core.errors import InputError
from unidex_core.geometry import transform_points
from unidex_core.pointcloud.fps import farthest_point_indices, farthest_point_sample

__all__ = [
    "MAX_DEPTH_M",
    "ROBOT_COLOR",
    "merge_depth",
    "backproject",
    "unit_rgb",
    "transform",
    "crop_box",
    "check_box",
    "box_gl_to_cv",
    "farthest_point_sample",
    "farthest_point_indices",
]

MAX_DEPTH_M = 1.15
"""Depth truncation of the official loaders (metres): farther pixels are dropped."""
ROBOT_COLOR = (0, 0, 0)
"""Colour of robot-hand pixels (uint8 RGB): black, as the official renderer paints the hand."""


def _valid_depth(d: np.ndarray) -> np.ndarray:
    return np.isfinite(d) & (d > 0)


def merge_depth(scene_depth, scene_rgb, human_mask, robot_depth, robot_color=ROBOT_COLOR, *,
                return_robot_mask: bool = False):
    """Scene with the human hand removed and the robot hand z-merged in.

    Args:
        scene_depth: ``(H, W)`` metres, 0 / non-finite = unknown.
        scene_rgb: ``(H, W, 3) uint8``.
        human_mask: ``(H, W) bool``, True on the human hand (removed), or ``None`` for no mask.
        robot_depth: ``(H, W)`` rendered robot depth (:func:`.render.render_depth`; ``inf`` or 0 =
            no robot), or ``None`` for no robot.
        robot_color: ``(3,)`` uint8 RGB of robot pixels.

    Returns:
        ``(depth (H, W) float32 with 0 = empty, rgb (H, W, 3) uint8)``. Masked pixels without
        robot have depth 0 and rgb 0; robot pixels have the robot depth and ``robot_color``.
        With ``return_robot_mask``, also the ``(H, W) bool`` pixels the robot took.
    """
    depth = np.asarray(scene_depth, dtype=np.float32)
    rgb = np.asarray(scene_rgb)
    if depth.ndim != 2:
        raise InputError(f"merge_depth: scene_depth must be (H, W), got {depth.shape}")
    hw = depth.shape
    if rgb.shape != (*hw, 3) or rgb.dtype != np.uint8:
        raise InputError(f"merge_depth: scene_rgb must be (H, W, 3) = {(*hw, 3)} uint8, got {rgb.shape} {rgb.dtype}")
    m = None if human_mask is None else np.asarray(human_mask, dtype=bool)
    if m is not None and m.shape != hw:
        raise InputError(f"merge_depth: human_mask has shape {m.shape}, expected {hw}")
    rd = None if robot_depth is None else np.asarray(robot_depth, dtype=np.float32)
    if rd is not None and rd.shape != hw:
        raise InputError(f"merge_depth: robot_depth has shape {rd.shape}, expected {hw}")
    color = np.asarray(robot_color)
    if rd is not None and (color.shape != (3,) or (color < 0).any() or (color > 255).any()):
        raise InputError(f"merge_depth: robot_color must be 3 values in 0..255, got {robot_color!r}")
    from unidex_core.pointcloud.fps import numba_available

    if numba_available():  # the same arrays in one compiled pass
        from unidex_core.pointcloud import _kernels

        out = _kernels.merge(depth, np.ascontiguousarray(rgb), m, rd,
                             color.astype(np.uint8) if rd is not None else np.zeros(3, np.uint8))
        return out if return_robot_mask else out[:2]
    out_d = np.where(_valid_depth(depth), depth, np.float32(0))
    out_rgb = rgb.copy()
    if m is not None:
        out_d[m] = 0
        out_rgb[m] = 0
    if rd is not None:
        robot = _valid_depth(rd) & ((out_d == 0) | (rd < out_d))
        out_d[robot] = rd[robot]
        out_rgb[robot] = color.astype(np.uint8)
    else:
        robot = np.zeros(hw, dtype=bool)
    if return_robot_mask:
        return out_d, out_rgb, robot
    return out_d, out_rgb


def backproject(depth, rgb, K, max_depth: float | None = MAX_DEPTH_M, *, stride: int = 1) -> np.ndarray:
    """Pinhole back-projection of every valid pixel.

    Args:
        depth: ``(H, W)`` metres; 0 / non-finite = no point.
        rgb: ``(H, W, 3) uint8`` (or ``None``: colours are 0).
        K: ``(3, 3)`` intrinsics.
        max_depth: pixels with depth above it are dropped (``None``: keep all).
        stride: use every ``stride``-th pixel in both directions (1 = all).

    Returns:
        ``(P, 6) float32``: x, y, z in the OpenCV camera frame (metres), r, g, b in [0, 1]; row-major
        pixel order.
    """
    d = np.asarray(depth)
    K = np.asarray(K, dtype=np.float64)
    if d.ndim != 2:
        raise InputError(f"backproject: depth must be (H, W), got {d.shape}")
    if K.shape != (3, 3):
        raise InputError(f"backproject: K must be (3, 3), got {K.shape}")
    if rgb is not None and np.shape(rgb) != (*d.shape, 3):
        raise InputError(f"backproject: rgb must be {(*d.shape, 3)}, got {np.shape(rgb)}")
    s = int(stride)
    if s < 1:
        raise InputError(f"backproject: stride must be >= 1, got {stride}")
    ds = d[::s, ::s]
    ok = _valid_depth(ds)
    if max_depth is not None:
        ok &= ds <= max_depth
    vv, uu = np.nonzero(ok)
    z = ds[vv, uu].astype(np.float32)
    u = (uu * s).astype(np.float32)
    v = (vv * s).astype(np.float32)
    out = np.empty((len(z), 6), dtype=np.float32)
    out[:, 0] = (u - np.float32(K[0, 2])) * z / np.float32(K[0, 0])
    out[:, 1] = (v - np.float32(K[1, 2])) * z / np.float32(K[1, 1])
    out[:, 2] = z
    if rgb is None:
        out[:, 3:] = 0
    else:
        out[:, 3:] = unit_rgb(np.asarray(rgb)[::s, ::s][vv, uu])
    return out


def unit_rgb(rgb) -> np.ndarray:
    """uint8 colours ``(..., 3)`` -> float32 in [0, 1], the clouds' colour columns (``float32(c) / float32(255)``:
    the compiled back-projection computes the same)."""
    return np.asarray(rgb).astype(np.float32) / np.float32(255)


def transform(points, T_a_b) -> np.ndarray:
    """Points ``(P, 3 + C)`` with xyz in frame b -> frame a (``T_a_b`` ``(4, 4)``); other columns kept."""
    p = np.asarray(points)
    if p.ndim != 2 or p.shape[1] < 3:
        raise InputError(f"transform: points must be (P, D) with D >= 3, got {p.shape}")
    T = np.asarray(T_a_b, dtype=np.float64)
    if T.shape != (4, 4):
        raise InputError(f"transform: T_a_b must be (4, 4), got {T.shape}")
    out = p.copy()
    out[:, :3] = transform_points(T, p[:, :3])
    return out


def check_box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """A crop box ``(lo (3,), hi (3,))`` as float64 arrays, or an :class:`InputError` naming what is wrong."""
    lo, hi = np.asarray(lo, dtype=np.float64).reshape(-1), np.asarray(hi, dtype=np.float64).reshape(-1)
    if lo.shape != (3,) or hi.shape != (3,) or (lo > hi).any():
        raise InputError(f"crop_box: lo and hi must be (3,) with lo <= hi, got lo={lo.tolist()} hi={hi.tolist()}")
    return lo, hi


def crop_box(points, lo, hi) -> np.ndarray:
    """Keep the points ``(P, D)`` whose xyz lie in the closed box ``lo <= xyz <= hi`` (``(3,)`` each)."""
    p = np.asarray(points)
    if p.ndim != 2 or p.shape[1] < 3:
        raise InputError(f"crop_box: points must be (P, D) with D >= 3, got {p.shape}")
    lo, hi = check_box(lo, hi)
    keep = np.ones(len(p), dtype=bool)
    for k in range(3):  # column by column against Python floats: no float64 copy of float32 points
        col = p[:, k]
        keep &= col >= float(lo[k])
        keep &= col <= float(hi[k])
    return p[keep]


def box_gl_to_cv(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned box in the OpenGL camera frame (x right, y up, z back) -> the OpenCV frame.

    The official per-dataset ``PCD_MASK`` boxes are written in the OpenGL frame; y and z flip sign,
    so their bounds swap: ``lo_cv = (lo_x, -hi_y, -hi_z)``, ``hi_cv = (hi_x, -lo_y, -lo_z)``.
    """
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    flip = np.array([1.0, -1.0, -1.0])
    a, b = lo * flip, hi * flip
    return np.minimum(a, b), np.maximum(a, b)
