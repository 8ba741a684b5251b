"""The rig calibration ``T_RS_VP``: one small, versioned JSON file (``format: unidex-cap-calibration``).

It is a second calibration model next to the retargeting offsets of :mod:`unidex_core.calibration`
(those are per (source, hand, side); this one is per capture rig and user), kept in this plugin because
the core names no source. It is written by ``unidex cap-calibrate`` (GUI or ``--auto``) with the core's
atomic writer, into the same user calibration folder by default, and read by the ``unidex-cap``
reader (option ``calibration``; otherwise the session's ``calibration.json``, then the user's file).

``T_RS_VP`` maps Vision Pro coordinates to RealSense camera coordinates (OpenCV axes),
``P_RS = T_RS_VP @ P_VP``. With ``mount = "head"`` (the rig: RealSense on the headset) ``VP`` is the
Vision Pro's head frame (avp_stream's ``head`` pose), so ``P_VP = inv(T_world_head(t)) @ P_world``;
with ``mount = "world"`` (a camera fixed in the room) ``VP`` is avp_stream's Z-up world itself.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

__all__ = ["FORMAT", "VERSION", "MOUNTS", "CapCalibration", "load_cap_calibration", "save_cap_calibration",
           "default_cap_calibration_path", "identity_calibration"]

FORMAT = "unidex-cap-calibration"
VERSION = 1
MOUNTS = ("head", "world")
FILE_NAME = "unidex-cap__T_RS_VP.json"


class CapCalibration(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True)

    format: str = FORMAT
    version: int = VERSION
    T_RS_VP: tuple[tuple[float, float, float, float], ...] = Field(
        default=((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0)))
    """4x4, row-major: the Vision Pro frame in the RealSense camera frame (metres)."""
    mount: Literal["head", "world"] = "head"
    method: str = "manual"
    """``manual`` (GUI sliders), ``auto`` (fit to the depth points), ``fixture`` ..."""
    library_version: str = ""
    session: str = ""
    """The session folder it was fitted on."""
    frames: list[str] = Field(default_factory=list)
    """RealSense frame stems used."""
    residual_before_mm: float | None = None
    residual_after_mm: float | None = None
    """Median distance of the hand's depth points (within 20 mm) to the skeleton's surface."""
    inlier_fraction: float | None = None
    note: str = ""

    @field_validator("T_RS_VP")
    @classmethod
    def _rigid(cls, v):
        T = np.asarray(v, dtype=np.float64)
        if T.shape != (4, 4):
            raise ValueError(f"must be a 4x4 matrix, got shape {T.shape}")
        R = T[:3, :3]
        if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-9) or np.abs(R.T @ R - np.eye(3)).max() > 1e-5 \
                or np.linalg.det(R) <= 0:
            raise ValueError("must be a rigid transform (orthonormal rotation, det +1, last row 0 0 0 1)")
        return v

    def matrix(self) -> np.ndarray:
        """``(4, 4)`` float64 ``T_RS_VP``."""
        return np.asarray(self.T_RS_VP, dtype=np.float64)

    @classmethod
    def from_matrix(cls, T, **fields) -> CapCalibration:
        T = np.asarray(T, dtype=np.float64).copy()
        U, _, Vt = np.linalg.svd(T[:3, :3])  # re-orthonormalise float noise
        T[:3, :3] = U @ Vt
        T[3] = (0, 0, 0, 1)
        return cls(T_RS_VP=tuple((float(r[0]), float(r[1]), float(r[2]), float(r[3])) for r in T), **fields)


def identity_calibration(mount: str = "head") -> CapCalibration:
    return CapCalibration.model_validate({"mount": mount, "method": "identity"})  # validates mount


def default_cap_calibration_path() -> Path:
    """``<user calibration folder>/unidex-cap__T_RS_VP.json`` (``UNIDEX_CALIBRATION_DIR`` overrides the folder)."""
    from unidex_core.calibration import user_calibration_dir

    return user_calibration_dir() / FILE_NAME


def load_cap_calibration(path: str | Path) -> CapCalibration:
    """Read and validate; a wrong ``format`` or ``version`` is rejected naming the field."""
    from unidex_core.calibration import load_versioned_json

    return load_versioned_json(path, CapCalibration, FORMAT, VERSION, "rig calibration",
                               hint=" (a unidex cap-calibrate file)")


def save_cap_calibration(cal: CapCalibration, path: str | Path | None = None) -> Path:
    """Write atomically (the core's calibration writer); default: :func:`default_cap_calibration_path`."""
    from unidex_core.calibration import save_calibration

    return save_calibration(cal, path or default_cap_calibration_path())  # type: ignore[arg-type]
