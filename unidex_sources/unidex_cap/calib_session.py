"""The state behind ``unidex cap-calibrate`` (GUI or ``--auto``), independent of any GUI toolkit.

A :class:`RigCalibrationSession` holds a few synchronised frames of one capture session: the RealSense
points (camera frame) and the Vision Pro joints (in the calibrated VP frame: the head frame for
``mount = "head"``, avp_stream's world for ``"world"``), and the current ``T_RS_VP``. Moving a slider sets
the six numbers ``x y z roll pitch yaw`` of ``T_RS_VP``; :meth:`auto` runs the robust fit of :mod:`.fit`
from the current value.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from unidex_core.errors import InputError
from unidex_core.geometry import transform_from_xyz_rpy, transform_points, xyz_rpy_from_transform

if TYPE_CHECKING:
    from unidex_sources.unidex_cap.fit import FitResult

__all__ = ["RigCalibrationSession", "open_session"]

MAX_FRAMES = 12


def _pick(n_valid: list[int], frames: str | None, max_frames: int) -> list[int]:
    from unidex_core.gui.session import parse_frame_range

    if not n_valid:
        return []
    rng = parse_frame_range(frames, max(n_valid) + 1) if frames is not None else None
    pool = [k for k in n_valid if rng is None or k in rng]
    if len(pool) > max_frames:
        pool = [pool[i] for i in np.linspace(0, len(pool) - 1, max_frames).round().astype(int)]
    return pool


class RigCalibrationSession:
    """Tune ``T_RS_VP`` on up to ``max_frames`` frames of one session (kept-frame indices ``frames`` a:b)."""

    def __init__(self, reader, seq, T_init=None, frames: str | None = None, max_frames: int = MAX_FRAMES,
                 stride: int = 1, max_depth: float = 2.0):
        from unidex_core.pointcloud import backproject
        from unidex_sources.unidex_cap.reader import _read_depth, _read_rgb

        self.reader, self.seq = reader, seq
        s = reader.synced(seq)
        self.synced = s
        self.mount = s.mount
        usable = [k for k in range(len(s))
                  if s.rs.stems[s.rs_index[k]] in s.rs.depth
                  and any(s.vp.valid(side)[s.vp_index[k]] for side in ("left", "right"))]
        self.indices = _pick(usable, frames, max_frames)
        if not self.indices:
            raise InputError(f"{seq.path}: no synchronised frame has both depth and a tracked hand"
                             + (f" in --frames {frames}" if frames else ""))
        self.K = s.rs.K
        self.stems, self.clouds, self.colors, self.skeletons, self.depths = [], [], [], [], []
        for k in self.indices:
            stem = s.rs.stems[s.rs_index[k]]
            depth = _read_depth(s.rs.depth[stem], s.rs.depth_scale, s.rs.image_size)
            rgb = _read_rgb(s.rs.color[stem]) if stem in s.rs.color else None
            if rgb is not None and rgb.shape[:2] != depth.shape:
                rgb = None
            pts = backproject(depth, rgb, s.rs.K, max_depth=max_depth, stride=stride)
            self.stems.append(stem)
            self.depths.append(depth)
            self.clouds.append(pts[:, :3].astype(np.float64))
            self.colors.append(pts[:, 3:6] if rgb is not None else np.full((len(pts), 3), 0.6, np.float32))
            self.skeletons.append(np.stack([s.joints_vp(k, side) for side in ("left", "right")]))
        self.T_default = np.asarray(s.calibration.matrix() if T_init is None else T_init, dtype=np.float64)
        self.T = self.T_default.copy()
        self.method = "manual"
        self.last_fit: FitResult | None = None
        self._sample: list[np.ndarray] | None = None
        self.residual_initial_mm = self.residual()[0]

    # -- the six numbers ---------------------------------------------------------------------------
    @property
    def pose(self) -> np.ndarray:
        """``(6,)`` x, y, z (m), roll, pitch, yaw (rad) of ``T_RS_VP``."""
        return xyz_rpy_from_transform(self.T)

    def set_pose(self, pose) -> None:
        v = np.asarray(pose, dtype=np.float64)
        self.T = transform_from_xyz_rpy(v[:3], v[3:6])
        self.method = "manual"

    def set_matrix(self, T) -> None:
        self.T = np.asarray(T, dtype=np.float64).copy()

    def reset(self) -> None:
        self.T = self.T_default.copy()

    # -- fitting and figures -------------------------------------------------------------------------
    def residual(self) -> tuple[float, float]:
        """(median surface distance mm of the points within 20 mm, fraction of those within 5 mm)."""
        from unidex_sources.unidex_cap.fit import residual_mm

        if self._sample is None:  # a fixed subset keeps the GUI responsive on full-size frames
            rng = np.random.default_rng(0)
            self._sample = [c if len(c) <= 20000 else c[rng.choice(len(c), 20000, replace=False)] for c in self.clouds]
        return residual_mm(self.T, self._sample, self.skeletons)

    def auto(self, **kwargs) -> np.ndarray:
        """Fit from the current ``T_RS_VP`` (see :func:`.fit.fit_rig_transform`); applies and returns it."""
        from unidex_sources.unidex_cap.fit import fit_rig_transform

        kwargs.setdefault("depths", self.depths)
        kwargs.setdefault("K", self.K)
        res = fit_rig_transform(self.clouds, self.skeletons, self.T, **kwargs)
        self.last_fit = res
        self.T = res.T
        self.method = "auto"
        return res.T

    def skeleton_rs(self, i: int) -> dict[str, np.ndarray]:
        """side -> ``(25, 3)`` Vision Pro joints of session frame ``i`` in the RealSense frame (tracked hands only)."""
        out = {}
        for side, J in zip(("left", "right"), self.skeletons[i], strict=True):
            if np.isfinite(J).all():
                out[side] = transform_points(self.T, J[None])[0]
        return out

    def cloud(self, i: int, max_points: int = 30000) -> tuple[np.ndarray, np.ndarray]:
        pts, col = self.clouds[i], self.colors[i]
        if len(pts) > max_points:
            sel = np.random.default_rng(0).choice(len(pts), max_points, replace=False)
            pts, col = pts[sel], col[sel]
        return pts, col

    def calibration(self):
        from unidex_core import __version__
        from unidex_sources.unidex_cap.calibration import CapCalibration

        after, inl = self.residual()
        return CapCalibration.from_matrix(
            self.T, mount=self.mount, method=self.method, library_version=__version__, session=str(self.seq.path),
            frames=list(self.stems), residual_before_mm=_finite(self.residual_initial_mm),
            residual_after_mm=_finite(after), inlier_fraction=_finite(inl))

    def save(self, path=None) -> Path:
        from unidex_sources.unidex_cap.calibration import save_cap_calibration

        return save_cap_calibration(self.calibration(), path)


def _finite(x):
    return float(x) if x is not None and np.isfinite(x) else None


def open_session(input_dir, options: dict | None = None, init: str | None = None, frames: str | None = None,
                 max_frames: int = MAX_FRAMES, sequence: str | None = None) -> RigCalibrationSession:
    """A session over the capture folder ``input_dir`` (its first session, or ``sequence`` by id).

    ``options`` are reader options (``max_skew``, ``clock_offset``, ``mount`` ...; ``robot_camera``, ``speed`` and
    ``fps`` are ignored: calibration happens in the RealSense frame on every synchronised frame). ``init``: a
    rig calibration file to start from (default: the one the reader would use).
    """
    from unidex_sources.unidex_cap.calibration import load_cap_calibration
    from unidex_sources.unidex_cap.reader import UnidexCapReader

    opts = {k: v for k, v in (options or {}).items() if k not in ("robot_camera", "speed", "fps")}
    T_init = None
    if init is not None:
        cal = load_cap_calibration(init)
        opts["calibration"] = cal
        T_init = cal.matrix()
    reader = UnidexCapReader(**opts)
    seqs = reader.sequences(input_dir)
    if not seqs:
        raise InputError(f"--input {input_dir}: no capture session (a folder with color/ or depth/ and a Vision Pro "
                         "recording: tracking.jsonl, avp*.pkl or avp*.npz)")
    if sequence is not None:
        match = [s for s in seqs if s.id == sequence]
        if not match:
            from unidex_core.errors import UnknownNameError

            raise UnknownNameError("session", sequence, [s.id for s in seqs])
        seq = match[0]
    else:
        seq = seqs[0]
    return RigCalibrationSession(reader, seq, T_init=T_init, frames=frames, max_frames=max_frames)
