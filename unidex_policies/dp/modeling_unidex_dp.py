"""The LeRobot policy class of ``unidex_dp`` (found by LeRobot's factory by its naming convention)."""

from __future__ import annotations

from lerobot.policies.pretrained import PreTrainedPolicy

from unidex_core.policy.lerobot import UniDexLeRobotMixin
from unidex_policies.dp.configuration_unidex_dp import DPLeRobotConfig
from unidex_policies.dp.policy import FAMILY

__all__ = ["DPLeRobotPolicy"]


class DPLeRobotPolicy(UniDexLeRobotMixin, PreTrainedPolicy):
    config_class = DPLeRobotConfig
    name = DPLeRobotConfig.lerobot_type
    unidex_family = FAMILY
