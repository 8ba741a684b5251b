"""The LeRobot policy class of ``unidex_vla`` (found by LeRobot's factory by its naming convention)."""

from __future__ import annotations

from lerobot.policies.pretrained import PreTrainedPolicy

from unidex_core.policy.lerobot import UniDexLeRobotMixin
from unidex_policies.unidex_vla.configuration_unidex_vla import UniDexVLALeRobotConfig
from unidex_policies.unidex_vla.policy import FAMILY

__all__ = ["UniDexVLALeRobotPolicy"]


class UniDexVLALeRobotPolicy(UniDexLeRobotMixin, PreTrainedPolicy):
    config_class = UniDexVLALeRobotConfig
    name = UniDexVLALeRobotConfig.lerobot_type
    unidex_family = FAMILY
