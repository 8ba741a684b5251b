"""The LeRobot policy type ``unidex_pi0``: ``lerobot-train --policy.type=unidex_pi0 --policy.preset=tiny ...``
(lerobot's own π0 is ``pi0``).

The config is LeRobot's ``PreTrainedConfig`` and π0's own :class:`~.config.Pi0Config` at once (one owner of
every field); ``preset`` (default ``tiny``) fills the fields left unset, as in ``unidex train``.
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from unidex_core.policy.lerobot import UniDexLeRobotConfigMixin
from unidex_policies.pi0.config import Pi0Config

__all__ = ["Pi0LeRobotConfig"]


@PreTrainedConfig.register_subclass(Pi0Config.lerobot_type)
@dataclass
class Pi0LeRobotConfig(UniDexLeRobotConfigMixin, PreTrainedConfig, Pi0Config):
    n_action_steps: int = 30  # actions executed per prediction (UniDexLeRobotConfigMixin)
