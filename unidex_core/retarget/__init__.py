"""Kinematic retargeting: human fingertips -> robot joints (SPEC §4, the paper's eq. 2-3).

``RetargetConfig(...).build()`` gives a stateless, batched :class:`Retargeter`;
:class:`SequenceRetargeter` keeps warm starts and temporal smoothing for whole sequences;
:func:`calibrate_offset` fits the 6-DoF dummy-base offset of a (source, hand) pair.
"""

from unidex_core.retarget.calibrate import CalibrationResult, calibrate_offset
from unidex_core.retarget.config import RetargetConfig
from unidex_core.retarget.sequence import SequenceRetargeter
from unidex_core.retarget.solver import Retargeter, RetargetResult

__all__ = [
    "RetargetConfig",
    "Retargeter",
    "RetargetResult",
    "SequenceRetargeter",
    "calibrate_offset",
    "CalibrationResult",
]
