"""The LeRobot policy class of ``unidex_dp3`` (found by LeRobot's factory by its naming convention)."""

from __future__ import annotations

from lerobot.policies.pretrained import PreTrainedPolicy

from unidex_core.policy.lerobot import UniDexLeRobotMixin
from unidex_policies.dp3.configuration_unidex_dp3 import DP3LeRobotConfig
from unidex_policies.dp3.policy import FAMILY

__all__ = ["DP3LeRobotPolicy"]


class DP3LeRobotPolicy(UniDexLeRobotMixin, PreTrainedPolicy):
    config_class = DP3LeRobotConfig
    name = DP3LeRobotConfig.lerobot_type
    unidex_family = FAMILY
