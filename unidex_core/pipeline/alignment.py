"""Visual alignment for conversion: per frame, the human hand out of the RGB-D, the posed robot
hand in, then the point cloud (SPEC §6), in the source camera's OpenCV frame.

The human-hand mask is the source's own (precomputed files) when it has one, else the geometric
mask from the posed keypoints (:func:`unidex_core.pointcloud.human_hand_mask`); a learned
segmenter can be passed as ``segmenter``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import is_dataclass, replace

import numpy as np

from unidex_core.geometry import invert_transform, transform_points
from unidex_core.specs import HandSpec, Side

__all__ = ["make_pointcloud_fn", "make_frame_fn", "sampling_mode", "image_keys", "robot_meshes_in_camera",
           "pose_robot_batch",
           "FrameInputs", "FPS_MODES"]


def image_keys(options) -> tuple[str | None, str | None]:
    """``(aligned image key, raw image key)`` of :class:`~.episode.EpisodeOptions` (``None``: not written)."""
    from unidex_core.exchange.video import IMAGE_PREFIX

    if not getattr(options, "image_size", 0):
        return None, None
    cam = options.camera
    return f"{IMAGE_PREFIX}{cam}", (f"{IMAGE_PREFIX}{cam}_raw" if options.raw_images else None)


def robot_meshes_in_camera(spec: HandSpec, robot: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    """``robot``: side -> {"q": (n,), "T_camera_base": (4, 4)} -> ``[(vertices_cam (V, 3), faces (F, 3))]``.

    A side that already holds ``"vertices_camera"`` (``(V, 3)``, from :func:`pose_robot_batch`) is not posed again.
    """
    out = []
    for side, r in robot.items():
        if "vertices_camera" in r:
            out.append((r["vertices_camera"], r["faces"]))
            continue
        verts, faces = _posed_in_camera(spec, side, np.asarray(r["q"], dtype=float)[None],
                                        np.asarray(r["T_camera_base"], dtype=float)[None])
        out.append((verts[0], faces))
    return out


def _posed_in_camera(spec: HandSpec, side: Side, q: np.ndarray, T_camera_base: np.ndarray):
    """``q (B, n)``, ``T_camera_base (B, 4, 4)`` -> ``(vertices_cam (B, V, 3), faces (F, 3))``: one batched FK."""
    from unidex_core.kinematics.meshes import posed_vertices
    from unidex_core.kinematics.numpy_fk import link_poses_numpy

    info = spec.urdf_info(side)
    poses = link_poses_numpy(info, {n: q[:, k] for k, n in enumerate(info.actuated_joints)}, len(q))
    return posed_vertices(spec, side, {k: T_camera_base @ v for k, v in poses.items()})


def pose_robot_batch(spec: HandSpec, robot: list[dict]) -> list[dict]:
    """:meth:`~.episode.RetargetedClip.robot_at` of several frames -> the same dicts with each side's
    ``"vertices_camera"`` ``(V, 3)`` and ``"faces"`` added, from one batched forward kinematics per side
    (posing frame by frame costs ~6 ms of Python a side; batched, a fraction of it)."""
    out = [{s: dict(r) for s, r in frame.items()} for frame in robot]
    for side in {s for frame in robot for s in frame}:
        at = [t for t, frame in enumerate(robot) if side in frame]
        q = np.stack([np.asarray(robot[t][side]["q"], dtype=float) for t in at])
        T = np.stack([np.asarray(robot[t][side]["T_camera_base"], dtype=float) for t in at])
        verts, faces = _posed_in_camera(spec, side, q, T)
        for k, t in enumerate(at):
            out[t][side]["vertices_camera"] = verts[k]
            out[t][side]["faces"] = faces
    return out


class FrameInputs:
    """One source frame's hand-independent inputs, computed once and shared by every hand converted from it.

    ``depth`` / ``rgb`` are decoded, the human-hand ``mask`` built and the scene sampled
    (:func:`unidex_core.pointcloud.shared.sample_scene`) on first use; :func:`make_frame_fn`'s functions
    take one as ``inputs`` (``convert`` makes one per frame for all its hands).
    """

    def __init__(self, frame, segmenter: Callable | None = None):
        self.frame = frame
        self.segmenter = segmenter
        self._cache: dict = {}

    def _get(self, key, make):
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    @property
    def depth(self) -> np.ndarray | None:
        """``(H, W) float32`` metres, or ``None`` for a frame without depth."""
        f = self.frame
        return self._get("depth", lambda: f.depth() if f.depth is not None else None)

    @property
    def rgb(self) -> np.ndarray:
        """``(H, W, 3) uint8`` (mid grey for a frame without colour)."""
        def make():
            f = self.frame
            c = f.rgb() if f.rgb is not None else None
            if c is None:
                w, h = f.image_size
                c = np.full((h, w, 3), 128, np.uint8)
            return c
        return self._get("rgb", make)

    @property
    def mask(self) -> np.ndarray:
        """``(H, W) bool`` the human hand (see :func:`_human_mask`)."""
        return self._get("mask", lambda: _human_mask(self.frame, self.depth, self.rgb, self.segmenter))

    def scene(self, box, n_points: int, max_depth):
        """The frame's :class:`~unidex_core.pointcloud.shared.SceneSample` (for ``box``, ``n_points``,
        ``max_depth``)."""
        from unidex_core.pointcloud.shared import sample_scene

        key = ("scene", json.dumps(box, default=float), int(n_points), max_depth)
        return self._get(key, lambda: sample_scene(self.depth, self.rgb, self.frame.K, human_mask=self.mask, box=box,
                                                   n_points=n_points, max_depth=max_depth))


FPS_MODES = ("auto", "shared", "cover", "exact")
"""How ``convert`` samples the clouds (``EpisodeOptions.fps``): ``shared``, the scene sampled once per frame for
every hand (:mod:`unidex_core.pointcloud.shared`); ``cover``, near-exact FPS of each hand's merged cloud (the
``"cover"`` FPS backend: a greedy cover, then exact FPS; covering radius within 1.5 % of exact FPS's on the
benchmark); ``exact``, exact FPS of each hand's merged cloud; ``auto`` (the default), shared when a job converts a
clip for several hands, else cover (:func:`unidex_core.pipeline.convert.run_job` decides; a lone
:func:`make_frame_fn` takes cover). ``shared`` and ``cover`` need the compiled kernels (numba); without them, and
with ``stride`` > 1, the sampling is exact."""


def sampling_mode(mode: str, hands: int, stride: int = 1) -> str:
    """The sampling that ``mode`` (one of :data:`FPS_MODES`) takes for ``hands`` hands: ``shared``, ``cover`` or
    ``exact`` (``auto``: shared for several hands, else cover; both need the compiled kernels and ``stride`` 1)."""
    from unidex_core.pointcloud.fps import numba_available

    resolved = mode if mode != "auto" else ("shared" if hands > 1 else "cover")
    return resolved if resolved in ("shared", "cover") and stride == 1 and numba_available() else "exact"


def make_frame_fn(spec: HandSpec, source: str, options, segmenter: Callable | None = None, box=None,
                  stride: int = 1, pointcloud: bool = True, warm_start: bool = False) -> Callable:
    """``(frame, robot, inputs=None) -> {feature: array}``: the point cloud (``options.points > 0`` and
    ``pointcloud``) and the images (``options.image_size > 0``) of one frame, from one robot render.

    - ``observation.pointcloud`` ``(N, 6) float32`` (zeros for a frame without depth);
    - ``observation.images.<camera>`` ``(S, S, 3) uint8``: :func:`unidex_core.pointcloud.image.aligned_image`
      (a frame without depth: the robot is drawn over the whole scene, no z-test);
    - ``observation.images.<camera>_raw``: the source frame, cropped and resized the same way.

    ``inputs``: the frame's :class:`FrameInputs`, shared with the other hands of the frame (made here when
    omitted). The cloud follows ``options.fps`` (:data:`FPS_MODES`); ``stride`` > 1 takes exact FPS.
    ``warm_start``: the function is called on one clip's frames in order (as ``convert`` does), so the shared
    sampling may start each frame from what the last one needed
    (:class:`~unidex_core.pointcloud.shared.ContinuationHint`); off, every frame is sampled on its own.
    """
    from unidex_core.errors import UnknownNameError
    from unidex_core.pointcloud import align_frame, aligned_image, points_from_aligned, to_square
    from unidex_core.pointcloud.pipeline import robot_depth_image

    box = _crop_box(box, options, source)
    with_pc = pointcloud and options.points > 0
    img_key, raw_key = image_keys(options)
    size = int(getattr(options, "image_size", 0) or 0)
    mode = getattr(options, "fps", "auto")
    if mode not in FPS_MODES:
        raise UnknownNameError("point-cloud sampling (--fps)", mode, FPS_MODES)
    sampling = sampling_mode(mode, 1, stride)  # a lone frame function is one hand's
    shared = sampling == "shared"
    fps_backend = "cover" if sampling == "cover" else "auto"
    hint = None
    if shared and warm_start:
        from unidex_core.pointcloud.shared import ContinuationHint

        hint = ContinuationHint()

    def fn(frame, robot: dict, inputs: FrameInputs | None = None) -> dict:
        inp = inputs if inputs is not None else FrameInputs(frame, segmenter)
        out: dict = {}
        depth = inp.depth
        w, h = frame.image_size
        if with_pc and depth is None:
            out["observation.pointcloud"] = np.zeros((options.points, 6), np.float32)
        if img_key is None and (not with_pc or depth is None):
            return out
        meshes = robot_meshes_in_camera(spec, robot)
        rd = robot_depth_image(meshes, frame.K, (w, h)) if meshes else None
        cloud = with_pc and depth is not None
        if cloud and shared:
            from unidex_core.pointcloud.shared import hand_cloud

            out["observation.pointcloud"] = hand_cloud(inp.scene(box, options.points, options.max_depth), rd,
                                                       hint=hint)
        if (cloud and not shared) or img_key is not None:  # the z-merge of this hand
            scene_depth = depth if depth is not None else np.zeros((h, w), np.float32)
            aligned = align_frame(scene_depth, inp.rgb, frame.K, human_mask=inp.mask, robot_depth=rd)
            if cloud and not shared:
                out["observation.pointcloud"] = points_from_aligned(aligned, frame.K, box=box, n_points=options.points,
                                                                    max_depth=options.max_depth, stride=stride,
                                                                    start=0, backend=fps_backend)
            if img_key is not None:
                out[img_key] = aligned_image(aligned, frame.K, size)
                if raw_key is not None:
                    out[raw_key] = to_square(inp.rgb, size)
        return out

    return fn


def _human_mask(frame, depth, rgb, segmenter) -> np.ndarray:
    """The human-hand mask ``(h, w)`` of ``frame``: its valid hands' keypoints in the camera, the source's own
    mask when it has one, the depth and the optional segmenter (:func:`unidex_core.pointcloud.human_hand_mask`)."""
    from unidex_core.pointcloud import human_hand_mask

    T_cw = invert_transform(frame.T_world_camera)
    kps = [transform_points(T_cw, frame.hand(s).keypoints[None])[0] for s in ("left", "right")
           if frame.hand(s).valid]
    pre = frame.mask() if frame.mask is not None else None
    return human_hand_mask(tuple(frame.image_size), frame.K, np.stack(kps) if kps else np.full((1, 21, 3), np.nan),
                           precomputed=pre, scene_depth=depth, segmenter=segmenter, rgb=rgb)


def make_pointcloud_fn(spec: HandSpec, source: str, options, segmenter: Callable | None = None,
                       box=None, stride: int = 1) -> Callable:
    """``(frame, robot, inputs=None) -> (N, 6) float32`` (xyz camera metres + rgb in [0, 1]): the cloud of
    :func:`make_frame_fn`."""
    no_images = replace(options, image_size=0, raw_images=False) if is_dataclass(options) and not isinstance(
        options, type) else options
    frame_fn = make_frame_fn(spec, source, no_images, segmenter, box, stride, pointcloud=True)

    def fn(frame, robot: dict, inputs: FrameInputs | None = None) -> np.ndarray:
        return frame_fn(frame, robot, inputs)["observation.pointcloud"]

    return fn


def _crop_box(box, options, source):
    """The crop box: the one given, else the options', else the source's default (``None``: no crop)."""
    from unidex_core.registry import get_registry

    if box is None:
        box = options.pointcloud_box
    if box is None:
        try:
            box = get_registry().sources.get(source).crop_box
        except Exception:
            box = None
    return box
