"""Calibration files: one small, versioned JSON per (source, hand, side) holding the dummy-base offset.

Written by ``unidex calibrate`` (GUI or ``--auto``) and ``unidex retarget --calibrate``; read by
``unidex convert --calibration FILE`` and recorded in the dataset metadata. One source of truth:
the hand's TOML holds the shipped defaults, a calibration file holds a user's tuned values.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from unidex_core.errors import SpecError
from unidex_core.specs import Offset, format_validation_error

__all__ = ["FORMAT", "VERSION", "Calibration", "load_calibration", "load_versioned_json", "save_calibration",
           "user_calibration_dir"]

FORMAT = "unidex-calibration"
VERSION = 2
"""2: ``ik.smoothing_s`` in seconds and ``fps``; version 1 (``ik.smoothing`` in frames) converts on read."""


class Calibration(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    format: str = FORMAT
    version: int = VERSION
    source: str
    hand: str
    side: str
    offset: Offset
    ik: dict[str, float] = Field(default_factory=dict)
    """Retargeting weights tuned with the offset (``w_rest``, ``w_prev``, ``smoothing_s`` seconds, ...)."""
    fps: float | None = Field(None, gt=0)
    """Frame rate of the frames it was tuned on, when known."""
    library_version: str = ""
    frames: list[str] = Field(default_factory=list)
    """Which frames it was tuned on (``sequence/clip:start-end``)."""
    residual_before_mm: float | None = None
    residual_after_mm: float | None = None
    method: str = "manual"


ModelT = TypeVar("ModelT", bound=BaseModel)


def user_calibration_dir() -> Path:
    """The user's calibration folder (``UNIDEX_CALIBRATION_DIR`` or the platform's config dir)."""
    env = os.environ.get("UNIDEX_CALIBRATION_DIR")
    if env:
        return Path(env)
    import platformdirs

    return Path(platformdirs.user_config_dir("unidex")) / "calibrations"


def load_versioned_json(path: str | Path, model: type[ModelT], fmt: str, version: int, what: str,
                        hint: str = "",
                        upgrades: dict[int, Callable[[dict, Path], dict]] | None = None) -> ModelT:
    """Read a small versioned JSON file (``"format"``, ``"version"`` fields) into ``model``.

    Every failure is a :class:`SpecError` naming the file and the field: unreadable file, invalid
    JSON, another ``format`` (``hint`` says what the file should be), another ``version``, bad fields.
    ``upgrades`` maps an older version to a function ``(data, path) -> data`` of the next version,
    applied in turn until ``version``.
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
    while upgrades and data.get("version") != version and data.get("version") in upgrades:
        old = data["version"]
        data = upgrades[old](dict(data), p)
        if data.get("version") == old:  # pragma: no cover - an upgrade must move on
            break
    if data.get("version") != version:
        readable = ", ".join(str(v) for v in sorted({version, *(upgrades or {})}))
        raise SpecError(str(p), f"field 'version' is {data.get('version')!r}; this library reads version "
                                f"{readable}")
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise SpecError(str(p), format_validation_error(err)) from None


def _smoothing_to_seconds(data: dict, path: Path) -> dict:
    """``ik.smoothing`` (frames) -> ``ik.smoothing_s`` = frames / fps (the file's ``fps``, else 30 with a warning)."""
    ik = data.get("ik")
    if isinstance(ik, dict) and "smoothing" in ik:
        from unidex_core.retarget.config import DEFAULT_FPS

        ik = dict(ik)
        frames = ik.pop("smoothing")
        fps = data.get("fps")
        if not isinstance(fps, (int, float)) or isinstance(fps, bool) or fps <= 0:
            fps = DEFAULT_FPS
            warnings.warn(f"{path}: ik.smoothing is {frames!r} frames and the file gives no fps: assuming "
                          f"{DEFAULT_FPS:g} fps, smoothing_s = {frames!r}/{DEFAULT_FPS:g} s (re-save the "
                          f"calibration to store seconds)", UserWarning, stacklevel=4)
        try:
            ik["smoothing_s"] = float(frames) / float(fps)
        except (TypeError, ValueError):
            raise SpecError(str(path), f"field 'ik.smoothing' is {frames!r}, expected a number of frames") from None
        data = {**data, "ik": ik}
    return data


def _upgrade_v1(data: dict, path: Path) -> dict:
    """Version 1 -> 2: smoothing in seconds."""
    return {**_smoothing_to_seconds(data, path), "version": 2}


def load_calibration(path: str | Path, hand: str | None = None, side: str | None = None,
                     source: str | None = None) -> Calibration:
    """Read and validate a calibration file; a mismatched hand/side/source or version is rejected.

    Version 1 files (smoothing in frames) convert on read: ``ik.smoothing`` frames become
    ``ik.smoothing_s = smoothing / fps`` (the file's ``fps``; 30, with a warning, when it has none).
    """
    cal = load_versioned_json(path, Calibration, FORMAT, VERSION, "calibration", upgrades={1: _upgrade_v1})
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
