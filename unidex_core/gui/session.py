"""The state behind the calibration GUI, independent of any GUI toolkit.

A :class:`CalibrationSession` holds the frames being tuned, the current dummy-base offset and IK
weights, and re-solves those frames through the same :class:`~unidex_core.retarget.Retargeter` as
``unidex convert`` whenever a setting changes — there is no second IK implementation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from unidex_core.errors import InputError
from unidex_core.geometry import transform_points
from unidex_core.retarget.config import WEIGHT_FIELDS, RetargetConfig
from unidex_core.specs import HandSpec, Offset

__all__ = ["CalibrationSession", "parse_frame_range", "load_session_frames"]


def parse_frame_range(text: str | None, n: int) -> range:
    """``"a:b"`` (either side optional) -> a range within ``0..n``; ``None`` -> up to 60 frames spread evenly."""
    if text is None:
        step = max(1, n // 60)
        return range(0, n, step)
    a, sep, b = text.partition(":")
    if not sep:
        raise InputError(f"--frames '{text}': expected 'a:b' (e.g. 0:30)")
    try:
        lo = int(a) if a else 0
        hi = int(b) if b else n
    except ValueError:
        raise InputError(f"--frames '{text}': a and b must be integers") from None
    lo, hi = max(0, lo), min(n, hi)
    if lo >= hi:
        raise InputError(f"--frames '{text}': empty range for a clip of {n} frames")
    return range(lo, hi)


@dataclass
class SessionFrames:
    """The frames being tuned (``F`` of them)."""

    clip_id: str
    indices: list[int]
    tips: np.ndarray  # (F, 5, 3) world
    keypoints: np.ndarray  # (F, 21, 3) world
    T_world_hand: np.ndarray  # (F, 4, 4)
    valid: np.ndarray  # (F,)
    frames: list = field(default_factory=list)  # the source Frame objects (lazy images)
    fps: float | None = None  # the clip's frame rate (stored in the calibration file)


def load_session_frames(reader, root, side: str, clip_id: str | None = None,
                        frames: str | None = None) -> SessionFrames:
    """Pick a clip (``clip_id`` = ``"<sequence>/<clip>"`` or just ``<clip>``; default: the first with this hand)."""
    chosen = None
    ids = []
    for clip in reader.clips(root):
        cid = f"{clip.sequence.id}/{clip.clip_id}"
        ids.append(cid)
        if clip_id is not None and clip_id not in (cid, clip.clip_id):
            continue
        fr = list(clip.frames())
        if any(f.hand(side).valid for f in fr):
            chosen = (cid, fr, float(clip.fps or 0) or None)
            break
    if chosen is None:
        if clip_id is not None:
            from unidex_core.errors import UnknownNameError

            raise UnknownNameError("clip", clip_id, ids)
        raise InputError(f"{root}: no clip has a valid {side} hand")
    cid, fr, fps = chosen
    rng = parse_frame_range(frames, len(fr))
    sel = [fr[i] for i in rng]
    kp = np.stack([f.hand(side).keypoints for f in sel])
    T = np.stack([f.hand(side).T_world_hand for f in sel])
    valid = np.array([f.hand(side).valid for f in sel]) & np.isfinite(kp).all(axis=(1, 2))
    from unidex_core.sources.keypoints import FINGERTIPS

    return SessionFrames(cid, list(rng), kp[:, list(FINGERTIPS)], kp, T, valid, sel, fps)


class CalibrationSession:
    """Tune one (source, hand, side) calibration on a few frames."""

    def __init__(self, spec: HandSpec, side: str, source: str, data: SessionFrames,
                 offset: Offset | None = None, weights: dict[str, float] | None = None):
        self.spec, self.side, self.source, self.data = spec, side, source, data
        self.default_offset = spec.resolve_offset(side, source)
        self.offset = spec.resolve_offset(side, source, offset)
        self.weights = {**{n: RetargetConfig.model_fields[n].default for n in WEIGHT_FIELDS}, **(weights or {})}
        self.initial_offset = self.offset
        self.method = "manual"
        self._result = None
        self.residual_initial_mm = self.mean_residual_mm()

    # -- solving ---------------------------------------------------------------------------------
    def retargeter(self):
        return RetargetConfig(hand=self.spec, side=self.side, source=self.source, offset=self.offset,
                              **self.weights).build()

    def set_offset(self, offset: Offset) -> None:
        self.offset = offset
        self._result = None

    def set_weight(self, name: str, value: float) -> None:
        if name not in WEIGHT_FIELDS:
            raise InputError(f"unknown IK weight '{name}'; valid: {', '.join(WEIGHT_FIELDS)}")
        self.weights[name] = float(value)
        self._result = None

    def solve(self):
        """Retarget the session's frames with the current settings (cached until a setting changes)."""
        if self._result is None:
            d = self.data
            tips = np.where(d.valid[:, None, None], d.tips, np.nan)
            self._result = self.retargeter().solve(tips, np.where(d.valid[:, None, None], d.T_world_hand, np.eye(4)))
        return self._result

    def mean_residual_mm(self) -> float:
        r = self.solve().residual_mm
        return float(np.nanmean(r)) if np.isfinite(r).any() else float("nan")

    def auto(self) -> Offset:
        """Automatic calibration from the current offset (the prior's centre); applies and returns it."""
        from unidex_core.retarget import calibrate_offset

        d = self.data
        res = calibrate_offset(self.retargeter(), np.where(d.valid[:, None, None], d.tips, np.nan),
                               np.where(d.valid[:, None, None], d.T_world_hand, np.eye(4)), initial=self.offset)
        self.set_offset(res.offset)
        self.method = "auto"
        return res.offset

    def reset(self) -> None:
        self.set_offset(self.default_offset)

    # -- what the GUI shows ----------------------------------------------------------------------
    def robot_mesh(self, i: int) -> tuple[np.ndarray, np.ndarray] | None:
        """World-frame vertices ``(V, 3)`` and faces of the robot hand at session frame ``i``."""
        from unidex_core.kinematics.meshes import posed_vertices
        from unidex_core.kinematics.numpy_fk import link_poses_numpy

        res = self.solve()
        if not res.valid[i]:
            return None
        info = self.spec.urdf_info(self.side)  # type: ignore[arg-type]
        poses = link_poses_numpy(info, {n: res.q[i:i + 1, k] for k, n in enumerate(res.joint_names)}, 1)
        T_world_base = self.data.T_world_hand[i] @ self.offset.matrix()
        poses = {k: T_world_base @ v for k, v in poses.items()}
        verts, faces = posed_vertices(self.spec, self.side, poses)
        return verts[0], faces

    def robot_tips(self, i: int) -> np.ndarray:
        """``(m, 3)`` world fingertip positions of the robot at frame ``i``."""
        import torch

        from unidex_core.kinematics import load_hand_model

        res = self.solve()
        p = load_hand_model(self.spec, self.side).fingertips(torch.as_tensor(res.q[i:i + 1])).numpy()[0]
        return transform_points(self.data.T_world_hand[i] @ self.offset.matrix(), p[None])[0]

    def scene_points(self, i: int, max_points: int = 30000) -> tuple[np.ndarray, np.ndarray] | None:
        """World points ``(P, 3)`` and colours ``(P, 3)`` in [0, 1] of frame ``i`` (None without depth; cached)."""
        cache = self.__dict__.setdefault("_scene_cache", {})
        if (i, max_points) not in cache:
            cache[(i, max_points)] = self._scene_points(i, max_points)
        return cache[(i, max_points)]

    def _scene_points(self, i: int, max_points: int):
        f = self.data.frames[i]
        if f.depth is None:
            return None
        depth = f.depth()
        if depth is None:
            return None
        rgb = f.rgb() if f.rgb is not None else None
        if rgb is None:
            rgb = np.full(depth.shape + (3,), 160, np.uint8)
        from unidex_core.pointcloud import backproject

        pts = backproject(depth, rgb, f.K, max_depth=1.5)
        if len(pts) > max_points:
            pts = pts[np.random.default_rng(0).choice(len(pts), max_points, replace=False)]
        return transform_points(f.T_world_camera, pts[None, :, :3])[0], pts[:, 3:6]

    def calibration(self, library_version: str | None = None):
        from unidex_core import __version__
        from unidex_core.calibration import Calibration

        return Calibration(
            source=self.source, hand=self.spec.name, side=self.side, offset=self.offset, ik=dict(self.weights),
            fps=self.data.fps, library_version=library_version or __version__,
            frames=[f"{self.data.clip_id}:{self.data.indices[0]}-{self.data.indices[-1]}"],
            residual_before_mm=self.residual_initial_mm, residual_after_mm=self.mean_residual_mm(), method=self.method,
        )

    def save(self, path=None):
        from unidex_core.calibration import default_calibration_path, save_calibration

        p = path or default_calibration_path(self.source, self.spec.name, self.side)
        return save_calibration(self.calibration(), p)
