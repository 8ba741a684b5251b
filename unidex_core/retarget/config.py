"""Retargeting settings: a validated config whose :meth:`build` returns the solver."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from unidex_core.specs import HandSpec, Offset

__all__ = ["RetargetConfig"]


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
    """Dummy-base offset ``T_offset`` (xyz m, rpy rad); default: the hand's per-source default."""
    w_rest: float = Field(1e-6, ge=0)
    """Weight pulling the independent joints toward the rest pose."""
    w_prev: float = Field(4e-5, ge=0)
    """Weight pulling toward the previous frame's solution (sequences only)."""
    max_iters: int = Field(20, ge=1, le=500)
    tol: float = Field(1e-9, gt=0)
    """Converged when an accepted step lowers the cost by less than ``tol + rtol * cost`` (m^2), or the step
    is tiny (1e-10 rad)."""
    rtol: float = Field(1e-3, ge=0)
    smoothing: float = Field(2.0, ge=0)
    """Sequences: std (frames) of a Gaussian filter on the joint trajectory; 0 = off. The default removes
    keypoint-tracking noise (joint jitter at the ground truth's level on 3 mm noise, benchmarks/retarget.py)."""
    dtype: Literal["float64", "float32"] = "float64"
    device: str = "cpu"

    def resolved_offset(self) -> Offset:
        return self.offset if self.offset is not None else self.hand.side(self.side).offset_for(self.source)

    def build(self):
        """The stateless batched :class:`~unidex_core.retarget.solver.Retargeter`."""
        from unidex_core.retarget.solver import Retargeter

        return Retargeter(self)
