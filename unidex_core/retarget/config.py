"""Retargeting settings: a validated config whose :meth:`build` returns the solver."""

from __future__ import annotations

import warnings
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from unidex_core.specs import HandSpec, Offset

__all__ = ["RetargetConfig", "DEFAULT_FPS", "DEFAULT_SMOOTHING_S", "IK_FIELDS", "WEIGHT_FIELDS", "field_help"]

DEFAULT_FPS = 30.0
"""The frame rate assumed where a sequence's is not known (keypoints without timestamps, old files)."""
DEFAULT_SMOOTHING_S = 2.0 / 30.0
"""Default smoothing std in seconds: 2 frames at 30 fps, the frame-based default it replaces."""


class RetargetConfig(BaseModel):
    """How one hand side is retargeted.

    Weights are relative to the squared fingertip error in m^2: ``w_rest = 1e-6`` makes a 1 rad
    deviation from the rest pose cost as much as 1 mm of fingertip error.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True)

    hand: HandSpec
    side: Literal["left", "right"]
    source: str | None = None
    """Source id whose default dummy-base offset is used when ``offset`` is not given."""
    offset: Offset | None = None
    """Dummy-base offset ``T_hand_base`` (xyz m, rpy rad); default: the hand's per-source default."""
    # json_schema_extra "ik": what a calibration's "ik" table may set ("weight": also a GUI slider and a CLI
    # option --w-...; "help": that option's help). IK_FIELDS / WEIGHT_FIELDS below are read from these marks.
    w_rest: float = Field(1e-6, ge=0, json_schema_extra={"ik": "weight", "help": "Rest-pose weight."})
    """Weight pulling the independent joints toward the rest pose."""
    w_prev: float = Field(4e-5, ge=0, json_schema_extra={"ik": "weight",
                                                          "help": "Temporal weight toward the previous frame."})
    """Weight pulling toward the previous frame's solution (sequences only)."""
    max_iters: int = Field(20, ge=1, le=500, json_schema_extra={"ik": "setting"})
    tol: float = Field(1e-9, gt=0, json_schema_extra={"ik": "setting"})
    """Converged when an accepted step lowers the cost by less than ``tol + rtol * cost`` (m^2), or the step
    is tiny (1e-10 rad)."""
    rtol: float = Field(1e-3, ge=0)
    n_starts: int = Field(4, ge=1, le=64)
    """Cold solves (no ``q_init``: :meth:`Retargeter.solve`, the sequence keyframes) run from this many joint
    seeds (rest, mid-range, fixed quasi-random) in one batch and keep the lowest cost per frame (per finger where
    the fingers are decoupled): from the rest pose alone far-flexed many-joint fingers end in local minima."""
    smoothing_s: float = Field(DEFAULT_SMOOTHING_S, ge=0, json_schema_extra={"ik": "setting"})
    """Sequences: std (seconds) of a Gaussian filter in time on the joint trajectory; 0 = off. The default
    (2/30 s, 2 frames at 30 fps) removes keypoint-tracking noise (joint jitter at the ground truth's level
    on 3 mm noise at 30 fps, benchmarks/retarget.py), and means the same in time at any frame rate."""
    smoothing: float | None = Field(None, ge=0)
    """Deprecated: the std in frames (the old setting). When given it wins over ``smoothing_s`` and keeps
    its old meaning, ``smoothing / fps`` seconds at the rate of the frames processed; use ``smoothing_s``."""
    dtype: Literal["float64", "float32"] = "float64"
    device: str = "cpu"

    @model_validator(mode="after")
    def _deprecated_frames(self):
        if self.smoothing is not None:
            warnings.warn("RetargetConfig.smoothing (frames) is deprecated: set smoothing_s in seconds "
                          f"(smoothing={self.smoothing:g} frames is {self.smoothing:g}/fps s; at 30 fps "
                          f"{self.smoothing / DEFAULT_FPS:.4g} s)", DeprecationWarning, stacklevel=2)
        return self

    def smoothing_frames(self, fps: float) -> float:
        """The smoothing std in frames at ``fps`` (``smoothing_s * fps``, or the deprecated ``smoothing``)."""
        if self.smoothing is not None:
            return float(self.smoothing)
        if not fps or fps <= 0:
            raise ValueError(f"smoothing needs a positive frame rate, got {fps!r}")
        return float(round(self.smoothing_s * fps, 9))  # 2/30 s at 30 fps is exactly 2 frames

    def smoothing_seconds(self, fps: float) -> float:
        """The smoothing std in seconds for frames at ``fps`` (the deprecated ``smoothing`` / fps)."""
        return float(self.smoothing) / fps if self.smoothing is not None else float(self.smoothing_s)

    def resolved_offset(self) -> Offset:
        """The offset used: ``offset``, else the hand's for ``source`` (:meth:`HandSpec.resolve_offset`)."""
        return self.hand.resolve_offset(self.side, self.source, self.offset)

    def build(self):
        """The stateless batched :class:`~unidex_core.retarget.solver.Retargeter`."""
        from unidex_core.retarget.solver import Retargeter

        return Retargeter(self)


def _ik_kind(name: str) -> str | None:
    extra = RetargetConfig.model_fields[name].json_schema_extra
    return extra.get("ik") if isinstance(extra, dict) else None  # type: ignore[return-value]


IK_FIELDS: tuple[str, ...] = tuple(n for n in RetargetConfig.model_fields if _ik_kind(n))
"""The RetargetConfig fields a calibration's ``ik`` table may set (``w_rest``, ``w_prev``, ``max_iters``, ``tol``,
``smoothing_s``): the fields marked ``"ik"``, so a new one needs one edit."""
WEIGHT_FIELDS: tuple[str, ...] = tuple(n for n in IK_FIELDS if _ik_kind(n) == "weight")
"""The IK weights (``w_rest``, ``w_prev``): a log10 slider each in the calibration GUI, ``--w-...`` in the CLI."""


def field_help(name: str) -> str:
    """The short help of a RetargetConfig field (its ``help`` mark), for the CLI's options."""
    extra = RetargetConfig.model_fields[name].json_schema_extra
    return str(extra.get("help", "")) if isinstance(extra, dict) else ""
