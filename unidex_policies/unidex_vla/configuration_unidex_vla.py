"""The LeRobot policy type ``unidex_vla``: ``lerobot-train --policy.type=unidex_vla --policy.preset=tiny ...``.

The config is LeRobot's ``PreTrainedConfig`` and UniDex-VLA's own :class:`~.config.UniDexVLAConfig` at once
(one owner of every field); ``preset`` (default ``tiny``) fills the fields left unset, as in ``unidex train``.
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from unidex_core.policy.lerobot import UniDexLeRobotConfigMixin
from unidex_policies.unidex_vla.config import UniDexVLAConfig

__all__ = ["UniDexVLALeRobotConfig"]


@PreTrainedConfig.register_subclass(UniDexVLAConfig.lerobot_type)
@dataclass
class UniDexVLALeRobotConfig(UniDexLeRobotConfigMixin, PreTrainedConfig, UniDexVLAConfig):
    n_action_steps: int = 30  # actions executed per prediction (UniDexLeRobotConfigMixin)
