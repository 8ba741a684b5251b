"""The LeRobot policy type ``unidex_dp3``: ``lerobot-train --policy.type=unidex_dp3 --policy.preset=tiny ...``.

The config is LeRobot's ``PreTrainedConfig`` and DP3's own :class:`~.config.DP3Config` at once (one owner of every
field); ``preset`` (default ``tiny``) fills the fields left unset, as in ``unidex train``. The hand of the native
action space comes from the dataset's ``meta/unidex.json`` when the policy is built (``--policy.hand`` overrides).
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from unidex_core.policy.lerobot import UniDexLeRobotConfigMixin
from unidex_policies.dp3.config import DP3Config

__all__ = ["DP3LeRobotConfig"]


@PreTrainedConfig.register_subclass(DP3Config.lerobot_type)
@dataclass
class DP3LeRobotConfig(UniDexLeRobotConfigMixin, PreTrainedConfig, DP3Config):
    n_action_steps: int = 16  # actions executed per prediction (UniDexLeRobotConfigMixin)
