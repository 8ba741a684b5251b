"""One episode = one human clip retargeted to one robot hand (both sides where present).

Frames: the FAAS reference frame is the source camera (OpenCV), as in the official code: the state
holds each canonical wrist pose ``T_camera_wrist`` and the joints; ``action[t]`` is the state of
frame ``t + 1`` (absolute; the relative wrist chunks of SPEC §2 are built at training time with
:func:`unidex_core.faas.relative_chunk`). The last frame's action repeats its state.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from unidex_core import faas
from unidex_core.geometry import invert_transform
from unidex_core.kinematics.reference import link_poses_numpy
from unidex_core.specs import HandSpec, Offset

__all__ = ["EpisodeOptions", "EpisodeData", "build_episode", "wrist_link_in_base"]

SIDES = ("right", "left")  # FAAS order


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
    """``T_base_wrist`` (4, 4) of the wrist link (at the zero pose) times the canonical rotation."""
    info = spec.urdf_info(side)  # type: ignore[arg-type]
    T = link_poses_numpy(info, {}, 1)[spec.wrist_link][0]
    R = np.asarray(spec.side(side).R_wrist_canonical, dtype=float)
    out = T.copy()
    out[:3, :3] = T[:3, :3] @ R
    return out


def _hand_arrays(frames, side):
    tips = np.stack([f.hand(side).fingertips for f in frames])  # (T, 5, 3)
    T = np.stack([f.hand(side).T_world_hand for f in frames])
    valid = np.array([f.hand(side).valid for f in frames]) & np.isfinite(tips).all(axis=(1, 2)) & np.isfinite(T).all(axis=(1, 2))
    return tips, T, valid


def build_episode(
    clip,
    spec: HandSpec,
    offsets: dict[str, Offset] | None = None,
    source: str | None = None,
    options: EpisodeOptions = EpisodeOptions(),
    pointcloud_fn: Callable | None = None,
    key: str | None = None,
) -> EpisodeData:
    """Retarget ``clip`` (a :class:`~unidex_core.sources.Clip`) to ``spec`` and assemble its features.

    Args:
        offsets: per side dummy-base offset (calibration); default: the hand's offset for ``source``.
        pointcloud_fn: ``(frame, robot) -> (N, 6) float32`` or ``None``; ``robot`` holds per side the
            posed mesh inputs (``T_camera_base``, ``q``). Omitted: no point clouds.
    """
    from unidex_core.retarget import RetargetConfig, SequenceRetargeter

    frames = list(clip.frames())
    n = len(frames)
    T_wc = np.stack([f.T_world_camera for f in frames]) if n else np.zeros((0, 4, 4))
    T_cw = invert_transform(T_wc)
    q_by_side: dict[str, np.ndarray] = {}
    T_cam_wrist: dict[str, np.ndarray] = {}
    T_cam_base: dict[str, np.ndarray] = {}
    valid_by_side: dict[str, np.ndarray] = {}
    residual = np.full((n, 2, 5), np.nan, dtype=np.float32)
    converged = np.zeros((n, 2), dtype=bool)
    for si, side in enumerate(SIDES):
        if side not in spec.sides or n == 0:
            continue
        tips, T_wh, valid = _hand_arrays(frames, side)
        if not valid.any():
            continue
        off = (offsets or {}).get(side) or spec.side(side).offset_for(source)
        cfg = RetargetConfig(hand=spec, side=side, source=source, offset=off, **options.retarget)
        res = SequenceRetargeter(cfg.build()).process(np.where(valid[:, None, None], tips, np.nan), T_wh)
        ok = valid & res.valid
        T_wb = T_wh @ off.matrix()
        T_cb = T_cw @ T_wb
        q_by_side[side] = res.q
        T_cam_base[side] = T_cb
        T_cam_wrist[side] = T_cb @ wrist_link_in_base(spec, side)
        valid_by_side[side] = ok
        fidx = [faas.FINGERS.index(f) for f in spec.fingers]
        residual[:, si, fidx] = np.where(ok[:, None], res.residual_mm, np.nan)
        converged[:, si] = res.converged & ok
    any_valid = np.zeros(n, dtype=bool)
    for v in valid_by_side.values():
        any_valid |= v
    state = np.tile(np.concatenate([faas.UNSEEN_POSE9, faas.UNSEEN_POSE9, np.zeros(64)]), (n, 1))
    mask = np.zeros((n, faas.DIM), dtype=bool)
    for side, q in q_by_side.items():
        ok = valid_by_side[side]
        vec, m = faas.encode(spec, {side: np.where(ok[:, None], q, 0.0)},
                             {side: np.where(ok[:, None, None], T_cam_wrist[side], np.eye(4))})
        state[ok, faas.WRIST[side]] = vec[ok, faas.WRIST[side]]
        state[ok, faas.JOINTS[side]] = vec[ok, faas.JOINTS[side]]
        mask[ok] |= m[ok]
    keep = np.flatnonzero(any_valid)
    dropped = {"no valid hand": int(n - len(keep))} if n - len(keep) else {}
    st = state[keep]
    action = np.concatenate([st[1:], st[-1:]]) if len(keep) else st
    out = {
        "observation.state": st.astype(np.float32),
        "action": action.astype(np.float32),
        "observation.faas_mask": mask[keep],
        "retarget.residual_mm": residual[keep].reshape(len(keep), -1),
        "retarget.converged": converged[keep],
    }
    if pointcloud_fn is not None and options.points > 0:
        clouds = []
        for i in keep:
            robot = {side: {"q": q_by_side[side][i], "T_camera_base": T_cam_base[side][i]}
                     for side in q_by_side if valid_by_side[side][i]}
            clouds.append(pointcloud_fn(frames[i], robot))
        out["observation.pointcloud"] = (np.stack(clouds).astype(np.float32) if clouds
                                         else np.zeros((0, options.points, 6), np.float32))
    r = residual[keep]
    source_times = [frames[i].timestamp_s for i in keep]
    stats = {
        "source_timestamps": source_times,
        "frames": int(len(keep)),
        "residual_mm_mean": float(np.nanmean(r)) if np.isfinite(r).any() else None,
        "residual_mm_p95": float(np.nanpercentile(r, 95)) if np.isfinite(r).any() else None,
        "converged_fraction": float(converged[keep][mask[keep][:, [0, 9]]].mean()) if len(keep) and mask[keep][:, [0, 9]].any() else None,
        "sides": sorted(q_by_side),
    }
    language = clip.language or "manipulate the object"
    task = f"Use {spec.display_name} hands to {language}." if clip.language else language
    return EpisodeData(key or f"{clip.sequence.id}/{clip.clip_id}/{spec.name}", task, clip.fps, out, dropped, stats)
