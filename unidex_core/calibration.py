"""Calibration files: one small, versioned JSON per (source, hand, side) holding the dummy-base offset.

Written by ``unidex calibrate`` (GUI or ``--auto``) and ``unidex retarget --calibrate``; read by
``unidex convert --calibration FILE`` and recorded in the dataset metadata. One source of truth:
the hand's TOML holds the shipped defaults, a calibration file holds a user's tuned values.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from unidex_core.errors import SpecError
from unidex_core.specs import Offset, format_validation_error

__all__ = ["FORMAT", "VERSION", "Calibration", "load_calibration", "load_versioned_json", "save_calibration", "user_calibration_dir"]

FORMAT = "unidex-calibration"
VERSION = 1


class Calibration(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    format: str = FORMAT
    version: int = VERSION
    source: str
    hand: str
    side: str
    offset: Offset
    ik: dict[str, float] = Field(default_factory=dict)
    """Retargeting weights tuned with the offset (``w_rest``, ``w_prev``, ...)."""
    library_version: str = ""
    frames: list[str] = Field(default_factory=list)
    """Which frames it was tuned on (``sequence/clip:start-end``)."""
    residual_before_mm: float | None = None
    residual_after_mm: float | None = None
    method: str = "manual"


def user_calibration_dir() -> Path:
    """The user's calibration folder (``UNIDEX_CALIBRATION_DIR`` or the platform's config dir)."""
    env = os.environ.get("UNIDEX_CALIBRATION_DIR")
    if env:
        return Path(env)
    import platformdirs

    return Path(platformdirs.user_config_dir("unidex")) / "calibrations"


def load_versioned_json(path: str | Path, model: type[BaseModel], fmt: str, version: int, what: str,
                        hint: str = "") -> BaseModel:
    """Read a small versioned JSON file (``"format"``, ``"version"`` fields) into ``model``.

    Every failure is a :class:`SpecError` naming the file and the field: unreadable file, invalid
    JSON, another ``format`` (``hint`` says what the file should be), another ``version``, bad fields.
    """
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as err:
        raise SpecError(str(p), f"cannot read {what} ({err.strerror})") from None
    except json.JSONDecodeError as err:
        raise SpecError(str(p), f"not valid JSON ({err})") from None
    if not isinstance(data, dict) or data.get("format") != fmt:
        got = data.get("format") if isinstance(data, dict) else None
        raise SpecError(str(p), f"field 'format' is {got!r}, expected '{fmt}'{hint}")
    if data.get("version") != version:
        raise SpecError(str(p), f"field 'version' is {data.get('version')!r}; this library reads version {version}")
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise SpecError(str(p), format_validation_error(err)) from None


def load_calibration(path: str | Path, hand: str | None = None, side: str | None = None,
                     source: str | None = None) -> Calibration:
    """Read and validate a calibration file; a mismatched hand/side/source or version is rejected."""
    cal = load_versioned_json(path, Calibration, FORMAT, VERSION, "calibration")
    for field, want in (("hand", hand), ("side", side), ("source", source)):
        if want is not None and getattr(cal, field) != want:
            raise SpecError(str(path), f"field '{field}' is '{getattr(cal, field)}' but this run needs '{want}'")
    return cal


def save_calibration(cal: Calibration, path: str | Path) -> Path:
    """Write atomically (temp file + rename)."""
    from unidex_core.atomic import atomic_write_bytes

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(json.loads(cal.model_dump_json()), indent=2, sort_keys=True) + "\n"
    atomic_write_bytes(p, text.encode("utf-8"))
    return p


def default_calibration_path(source: str, hand: str, side: str) -> Path:
    return user_calibration_dir() / f"{source}__{hand}__{side}.json"


def find_user_calibrations(source: str, hand: str) -> dict[str, Calibration]:
    """Calibrations saved in the user's folder for (source, hand), per side."""
    out: dict[str, Any] = {}
    for side in ("left", "right"):
        p = default_calibration_path(source, hand, side)
        if p.exists():
            out[side] = load_calibration(p, hand=hand, side=side, source=source)
    return out
