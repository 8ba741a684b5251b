"""The LeRobot policy type ``unidex_dp``: ``lerobot-train --policy.type=unidex_dp --policy.preset=tiny ...``.

Not LeRobot's ``diffusion`` type: the network is the same (``DiffusionModel``), but the data path is UniDex's (the
chunk relative to the current wrist in the current camera, the FAAS normaliser, the native action space, the slot
mask). The config is LeRobot's ``PreTrainedConfig`` and DP's own :class:`~.config.DPConfig` at once (one owner of
every field); ``preset`` (default ``tiny``) fills the fields left unset, as in ``unidex train``. The hand of the
native action space comes from the dataset's ``meta/unidex.json`` when the policy is built (``--policy.hand``
overrides).
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from unidex_core.policy.lerobot import UniDexLeRobotConfigMixin
from unidex_policies.dp.config import DPConfig

__all__ = ["DPLeRobotConfig"]


@PreTrainedConfig.register_subclass(DPConfig.lerobot_type)
@dataclass
class DPLeRobotConfig(UniDexLeRobotConfigMixin, PreTrainedConfig, DPConfig):
    n_action_steps: int = 16  # actions executed per prediction (UniDexLeRobotConfigMixin)
