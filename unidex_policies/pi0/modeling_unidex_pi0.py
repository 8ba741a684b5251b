"""The LeRobot policy class of ``unidex_pi0`` (found by LeRobot's factory by its naming convention)."""

from __future__ import annotations

from lerobot.policies.pretrained import PreTrainedPolicy

from unidex_core.policy.lerobot import UniDexLeRobotMixin
from unidex_policies.pi0.configuration_unidex_pi0 import Pi0LeRobotConfig
from unidex_policies.pi0.policy import FAMILY

__all__ = ["Pi0LeRobotPolicy"]


class Pi0LeRobotPolicy(UniDexLeRobotMixin, PreTrainedPolicy):
    config_class = Pi0LeRobotConfig
    name = Pi0LeRobotConfig.lerobot_type
    unidex_family = FAMILY
