"""One episode = one human clip retargeted to one robot hand (both sides where present).

Two steps:

1. :func:`retarget_clip` (pure, no images): the clip's hand annotations -> per-frame FAAS state,
   action, slot mask, residuals, convergence and the posed robot (``q``, ``T_camera_base``) per side.
2. :func:`stream_episodes` writes those features of one or several hands into their episode sinks
   (:class:`~unidex_core.exchange.EpisodeSpool` or ``EpisodeWriter``) in batches of frames, computing
   the point clouds batch by batch, so memory does not grow with the clip's length.
   :func:`build_episode` is the in-memory variant (all arrays returned; small clips, tests).

Frames: the FAAS reference frame is the frame ``Frame.T_world_camera`` places, the source camera
(OpenCV) as in the official code, or what the reader names instead
(:func:`unidex_core.sources.records.reference_frame`, e.g. HOT3D's headset without camera calibration):
the state holds each canonical wrist pose ``T_camera_wrist`` in it and the joints.

Which frames are kept (docs/conversion.md): the episode runs from the first to the last frame in
which at least one of the hand's sides is valid (annotated and retargeted); frames outside are
dropped (reason ``"no valid hand (clip start/end)"``). Frames inside without any valid hand are
*kept* with the mask off (identity wrist, zero joints, mask False), so an episode's
``timestamp = frame_index / fps`` stays the source's clock. A clip with no valid frame at all yields
no episode.

``action[t]`` is, per side, the state of frame ``t + 1`` when that side is valid there, else the
last frame at or before ``t + 1`` where it is valid (hold; the first valid frame before that), with
each wrist in the **world** frame (``T_world_wrist = T_world_camera @ T_camera_wrist``) instead of
its camera: an action chunk ``action[t .. t+H-1]`` re-expressed in the current camera
(``inv(T_world_camera[t]) @ T_world_wrist``), or relative to the current wrist, then needs only the
current frame's ``observation.T_world_camera``, so head motion of egocentric recordings does not
leak into actions (SPEC §9; :mod:`unidex_core.policy.chunks`). Joints are absolute in both. The
relative wrist chunks of SPEC §2 are built at training time.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from unidex_core import faas
from unidex_core.geometry import invert_transform
from unidex_core.kinematics.numpy_fk import link_poses_numpy
from unidex_core.specs import HandSpec, Offset

__all__ = ["EpisodeOptions", "EpisodeData", "RetargetedClip", "build_episode", "retarget_clip", "stream_episodes",
           "episode_task", "wrist_link_in_base", "world_actions", "DROP_EDGES", "DROP_CLIP",
           "MASKED_NO_HAND"]

SIDES = faas.SIDE_ORDER  # ("right", "left"), the FAAS order
DROP_EDGES = "no valid hand (clip start/end)"
DROP_CLIP = "no valid hand (whole clip, skipped)"
MASKED_NO_HAND = "no valid hand (kept, mask off)"


@dataclass(frozen=True)
class EpisodeOptions:
    points: int = 10000
    """Points per frame in ``observation.pointcloud`` (0 = no point clouds)."""
    pointcloud_box: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    """Crop box ``(lo, hi)`` in the camera frame, metres; ``None`` = the source's default or no crop."""
    max_depth: float = 1.15
    retarget: dict[str, Any] = field(default_factory=dict)
    """Extra :class:`~unidex_core.retarget.RetargetConfig` fields (weights, smoothing, iterations)."""
    seed: int = 0
    batch_frames: int = 16
    """Frames per batch handed to the episode sink (point clouds of one batch are in memory at once)."""
    image_size: int = 0
    """Side of the square ``observation.images.<camera>`` frames (0 = no images; ``--images`` gives 224)."""
    raw_images: bool = False
    """Also write the source frame as ``observation.images.<camera>_raw`` (needs ``image_size``)."""
    camera: str = "ego"
    """The camera name in the image feature keys (the reader's ``camera_name``, default ``ego``)."""
    fps: str = "auto"
    """Point-cloud sampling: ``shared`` (the scene sampled once per frame for every hand, near-exact FPS),
    ``cover`` (near-exact FPS of each hand's merged cloud), ``exact`` (exact FPS of each hand's merged cloud) or
    ``auto`` (shared when a clip is converted for several hands at once, else cover: one hand gains nothing from
    sharing); :data:`~.alignment.FPS_MODES`."""


@dataclass
class RetargetedClip:
    """The image-free part of an episode: ``T`` kept frames (see the module docstring)."""

    key: str
    task: str
    fps: float
    frames: dict[str, np.ndarray]
    """``observation.state`` / ``action`` ``(T, 82)`` float32, ``observation.faas_mask`` ``(T, 82)`` bool,
    ``observation.T_world_camera`` ``(T, 9)`` float32,
    ``retarget.residual_mm`` ``(T, 10)`` float32 (NaN where a side/finger is absent),
    ``retarget.converged`` ``(T, 2)`` bool."""
    robot: dict[str, dict[str, np.ndarray]]
    """side -> ``{"q": (T, n), "T_camera_base": (T, 4, 4), "valid": (T,) bool}`` (retargeted sides only)."""
    kept: np.ndarray
    """``(T,)`` positions of the kept frames in the clip's frame list."""
    dropped: dict[str, int]
    """Reason -> frames dropped (not written)."""
    masked: dict[str, int]
    """Reason -> frames kept with the mask off."""
    stats: dict[str, Any]
    spec: HandSpec | None = None
    """The hand (posing its meshes for the point clouds and images)."""

    @property
    def num_frames(self) -> int:
        return len(self.kept)

    def robot_at(self, t: int) -> dict[str, dict[str, np.ndarray]]:
        """The posed robot sides of kept frame ``t``: side -> ``{"q": (n,), "T_camera_base": (4, 4)}``."""
        return {s: {"q": r["q"][t], "T_camera_base": r["T_camera_base"][t]}
                for s, r in self.robot.items() if r["valid"][t]}

    def robots(self, lo: int, hi: int) -> list[dict[str, dict[str, np.ndarray]]]:
        """:meth:`robot_at` of kept frames ``lo .. hi - 1``, each side's camera-frame mesh posed in one batch
        (``"vertices_camera"`` ``(V, 3)``, ``"faces"``; :func:`~.alignment.pose_robot_batch`) when the hand is known."""
        robot = [self.robot_at(t) for t in range(lo, hi)]
        if self.spec is None or not any(robot):
            return robot
        from unidex_core.pipeline.alignment import pose_robot_batch

        return pose_robot_batch(self.spec, robot)


@dataclass
class EpisodeData:
    """Arrays of one episode (``T`` frames kept), ready for the dataset writer."""

    key: str
    task: str
    fps: float
    frames: dict[str, np.ndarray]
    """Feature name -> ``(T, ...)`` array (``observation.state``, ``action``, ``observation.faas_mask``, ...)."""
    dropped: dict[str, int]
    """Reason -> number of frames dropped."""
    stats: dict[str, Any]

    @property
    def num_frames(self) -> int:
        return len(self.frames["observation.state"])


def wrist_link_in_base(spec: HandSpec, side: str) -> np.ndarray:
    """``T_base_wrist`` (4, 4) of the wrist link (at the zero pose) times the canonical rotation (a new array)."""
    return _wrist_link_in_base(spec, side).copy()


@functools.lru_cache(maxsize=64)
def _wrist_link_in_base(spec: HandSpec, side: str) -> np.ndarray:
    """:func:`wrist_link_in_base`, computed once per hand side (the URDF's forward kinematics: ~3 ms)."""
    info = spec.urdf_info(side)  # type: ignore[arg-type]
    T = link_poses_numpy(info, {}, 1)[spec.wrist_link][0]
    R = np.asarray(spec.side(side).R_wrist_canonical, dtype=float)
    out = T.copy()
    out[:3, :3] = T[:3, :3] @ R
    out.setflags(write=False)
    return out


def episode_task(clip, spec: HandSpec) -> str:
    """The language task of an episode, the official prompt: ``"Use <Hand> hands to <clip language>."``."""
    if clip.language:
        return f"Use {spec.name.capitalize()} hands to {clip.language}."
    return "manipulate the object"


def _hand_arrays(frames, side):
    tips = np.stack([f.hand(side).fingertips for f in frames])  # (T, 5, 3)
    T = np.stack([f.hand(side).T_world_hand for f in frames])
    valid = (np.array([f.hand(side).valid for f in frames]) & np.isfinite(tips).all(axis=(1, 2))
             & np.isfinite(T).all(axis=(1, 2)))
    return tips, T, valid


def retarget_clip(
    clip,
    spec: HandSpec,
    offsets: dict[str, Offset] | None = None,
    source: str | None = None,
    options: EpisodeOptions = EpisodeOptions(),
    key: str | None = None,
    frames: list | None = None,
    retarget_overrides: dict[str, dict[str, Any]] | None = None,
) -> RetargetedClip:
    """Retarget ``clip`` (a :class:`~unidex_core.sources.Clip`) to ``spec``; no images are read.

    Args:
        offsets: per side dummy-base offset (calibration); default: the hand's offset for ``source``.
        frames: the clip's frames when already listed (``list(clip.frames())``).
        retarget_overrides: per side extra RetargetConfig fields (a calibration's ``ik`` weights),
            applied over ``options.retarget``.
    """
    from unidex_core.retarget import RetargetConfig, SequenceRetargeter

    frames = list(clip.frames()) if frames is None else frames
    n = len(frames)
    T_wc = np.stack([f.T_world_camera for f in frames]) if n else np.zeros((0, 4, 4))
    T_cw = invert_transform(T_wc)
    residual = np.full((n, 2, 5), np.nan, dtype=np.float32)
    converged = np.zeros((n, 2), dtype=bool)
    state = np.tile(np.concatenate([faas.UNSEEN_POSE9, faas.UNSEEN_POSE9, np.zeros(64)]), (n, 1))
    mask = np.zeros((n, faas.DIM), dtype=bool)
    robot: dict[str, dict[str, np.ndarray]] = {}
    for si, side in enumerate(SIDES):
        if side not in spec.sides or n == 0:
            continue
        tips, T_wh, valid = _hand_arrays(frames, side)
        if not valid.any():
            continue
        off = spec.resolve_offset(side, source, (offsets or {}).get(side))
        extra = {**options.retarget, **((retarget_overrides or {}).get(side) or {})}
        cfg = RetargetConfig(hand=spec, side=side, source=source, offset=off, **extra)
        res = SequenceRetargeter(cfg.build()).process(np.where(valid[:, None, None], tips, np.nan), T_wh,
                                                      fps=float(clip.fps or 0) or None)  # smoothing in seconds
        ok = valid & np.asarray(res.valid, dtype=bool)
        if not ok.any():
            continue
        T_cb = T_cw @ (T_wh @ off.matrix())
        T_cam_wrist = T_cb @ wrist_link_in_base(spec, side)
        q = np.where(ok[:, None], res.q, 0.0)
        vec, m = faas.encode(spec, {side: q}, {side: np.where(ok[:, None, None], T_cam_wrist, np.eye(4))})
        for sl in (faas.WRIST[side], faas.JOINTS[side]):
            state[ok, sl] = vec[ok, sl]
        mask[ok] |= m[ok]
        fidx = [faas.FINGERS.index(f) for f in spec.fingers]
        residual[:, si, fidx] = np.where(ok[:, None], res.residual_mm, np.nan)
        converged[:, si] = np.asarray(res.converged, dtype=bool) & ok
        robot[side] = {"q": q, "T_camera_base": T_cb, "valid": ok}
    any_valid = np.zeros(n, dtype=bool)
    for r in robot.values():
        any_valid |= r["valid"]
    idx = np.flatnonzero(any_valid)
    kept = np.arange(idx[0], idx[-1] + 1) if len(idx) else np.zeros(0, dtype=int)
    dropped = {(DROP_EDGES if len(kept) else DROP_CLIP): int(n - len(kept))} if n - len(kept) else {}
    n_masked = int(len(kept) - len(idx))
    masked = {MASKED_NO_HAND: n_masked} if n_masked else {}
    st = state[kept]
    T_wc_kept = T_wc[kept]
    action = world_actions(st, T_wc_kept, {side: r["valid"][kept] for side, r in robot.items()})
    t = len(kept)
    out = {
        "observation.state": st.astype(np.float32),
        "action": action.astype(np.float32),
        "observation.faas_mask": mask[kept],
        "observation.T_world_camera": faas.pose9d_from_matrix(T_wc_kept).astype(np.float32),
        "retarget.residual_mm": residual[kept].reshape(t, 2 * len(faas.FINGERS)),
        "retarget.converged": converged[kept],
    }
    robot_kept = {s: {k: v[kept] for k, v in r.items()} for s, r in robot.items()}
    r = residual[kept]
    m_wrist = mask[kept][:, [faas.WRIST["right"].start, faas.WRIST["left"].start]]
    stats = {
        "source_timestamps": [float(frames[i].timestamp_s) for i in kept],
        "frames": int(t),
        "residual_mm_mean": float(np.nanmean(r)) if np.isfinite(r).any() else None,
        "residual_mm_p95": float(np.nanpercentile(r, 95)) if np.isfinite(r).any() else None,
        "converged_fraction": float(converged[kept][m_wrist].mean()) if m_wrist.any() else None,
        "sides": sorted(robot),
    }
    return RetargetedClip(key or f"{clip.sequence.id}/{clip.clip_id}/{spec.name}", episode_task(clip, spec),
                          clip.fps, out, robot_kept, kept, dropped, masked, stats, spec)


def world_actions(state: np.ndarray, T_world_camera: np.ndarray, valid: dict[str, np.ndarray]) -> np.ndarray:
    """Per-frame actions ``(T, 82)``: the next frame's state with the wrists in the world frame.

    Args:
        state: ``(T, 82)`` FAAS states, wrists ``T_camera_wrist``.
        T_world_camera: ``(T, 4, 4)`` camera poses.
        valid: side -> ``(T,)`` bool, where the side is present.

    A side absent at ``t + 1`` holds the last frame at or before ``t + 1`` where it is present (or the
    first one after, at the start of the clip). Sides absent in the whole clip keep the identity wrist
    and zero joints of the state.
    """
    t = len(state)
    action = state.astype(np.float64, copy=True)
    if t == 0:
        return action
    nxt = np.minimum(np.arange(t) + 1, t - 1)
    for side, ok in valid.items():
        if not ok.any():
            continue
        idx = np.where(ok, np.arange(t), -1)
        last = np.maximum.accumulate(idx)  # last valid frame at or before each frame
        first = int(np.flatnonzero(ok)[0])
        src = np.where(last[nxt] >= 0, last[nxt], first)
        T_cam_wrist = faas.matrix_from_pose9d(state[src][:, faas.WRIST[side]])
        action[:, faas.WRIST[side]] = faas.pose9d_from_matrix(T_world_camera[src] @ T_cam_wrist)
        action[:, faas.JOINTS[side]] = state[src][:, faas.JOINTS[side]]
    return action


def _clouds(rc: RetargetedClip, frames: list, pointcloud_fn: Callable, lo: int, hi: int, points: int) -> np.ndarray:
    if hi <= lo:
        return np.zeros((0, points, 6), np.float32)
    return np.stack([np.asarray(pointcloud_fn(frames[int(rc.kept[t])], robot), dtype=np.float32)
                     for t, robot in zip(range(lo, hi), rc.robots(lo, hi), strict=True)])


def stream_episodes(rcs: list[RetargetedClip], frames: list, sinks: list, frame_fns: list[Callable | None],
                    options: EpisodeOptions = EpisodeOptions(), segmenter: Callable | None = None) -> list[int]:
    """Write several hands' episodes of one clip, each source frame read once for all of them.

    ``rcs[i]`` (one hand's :class:`RetargetedClip`) goes into ``sinks[i]`` with the features of
    ``frame_fns[i](frame, robot, inputs)`` (or none); ``inputs`` is the frame's
    :class:`~unidex_core.pipeline.alignment.FrameInputs`, made once per source frame and shared by
    the hands (decoded images, the human-hand mask, the sampled scene). Frames go out in batches
    of ``options.batch_frames`` per hand, the robot posed per batch, so memory holds one source
    frame and one batch per hand. Returns the frames written per hand.
    """
    from unidex_core.pipeline.alignment import FrameInputs

    b = max(1, int(options.batch_frames))
    n = [rc.num_frames for rc in rcs]
    cursor = [0] * len(rcs)
    posed: list[list] = [[] for _ in rcs]
    pending: list[list] = [[] for _ in rcs]
    positions = sorted({int(p) for rc in rcs for p in rc.kept})
    for pos in positions:
        inputs = None
        for i, rc in enumerate(rcs):
            t = cursor[i]
            if t >= n[i] or int(rc.kept[t]) != pos:
                continue
            if t % b == 0:  # a new batch: pose its robots in one go
                posed[i] = rc.robots(t, min(t + b, n[i])) if frame_fns[i] is not None else []
            feats: dict = {}
            fn = frame_fns[i]
            if fn is not None:
                if inputs is None:
                    inputs = FrameInputs(frames[pos], segmenter)
                feats = fn(frames[pos], posed[i][t % b], inputs)
            pending[i].append(feats)
            cursor[i] = t + 1
            if len(pending[i]) == b or cursor[i] == n[i]:
                lo, hi = cursor[i] - len(pending[i]), cursor[i]
                batch = {k: v[lo:hi] for k, v in rc.frames.items()}
                for k in pending[i][0]:
                    batch[k] = np.stack([f[k] for f in pending[i]])
                sinks[i].add_frames(batch)
                pending[i] = []
    return n


def build_episode(
    clip,
    spec: HandSpec,
    offsets: dict[str, Offset] | None = None,
    source: str | None = None,
    options: EpisodeOptions = EpisodeOptions(),
    pointcloud_fn: Callable | None = None,
    key: str | None = None,
) -> EpisodeData:
    """In-memory episode: :func:`retarget_clip` plus every point cloud (use :func:`stream_episodes` for long clips).

    Args:
        pointcloud_fn: ``(frame, robot) -> (N, 6) float32`` or ``None``; ``robot`` holds per side the
            posed mesh inputs (``T_camera_base``, ``q``). Omitted: no point clouds.
    """
    frames = list(clip.frames())
    rc = retarget_clip(clip, spec, offsets=offsets, source=source, options=options, key=key, frames=frames)
    out = dict(rc.frames)
    if pointcloud_fn is not None and options.points > 0:
        out["observation.pointcloud"] = _clouds(rc, frames, pointcloud_fn, 0, rc.num_frames, options.points)
    return EpisodeData(rc.key, rc.task, rc.fps, out, {**rc.dropped}, {**rc.stats, "masked": rc.masked})
