"""The LeRobot policy type ``unidex_vla``: ``lerobot-train --policy.type=unidex_vla --policy.preset=tiny ...``.

The config is LeRobot's ``PreTrainedConfig`` and UniDex-VLA's own :class:`~.config.UniDexVLAConfig` at once
(one owner of every field); ``preset`` (default ``tiny``) fills the fields left unset, as in ``unidex train``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import NormalizationMode

from unidex_core.policy.lerobot import UniDexLeRobotConfigMixin

from unidex_policies.unidex_vla.config import UniDexVLAConfig

__all__ = ["UniDexVLALeRobotConfig"]


@PreTrainedConfig.register_subclass("unidex_vla")
@dataclass
class UniDexVLALeRobotConfig(UniDexLeRobotConfigMixin, PreTrainedConfig, UniDexVLAConfig):
    unidex_config_class = UniDexVLAConfig
    frame_stride: int = 1
    """Frames between chunk steps (LeRobot does not know the dataset's fps when it builds windows)."""
    n_action_steps: int = 30
    """Actions of a chunk executed by ``select_action`` before the next prediction."""
    extra: dict = field(default_factory=dict)
    normalization_mapping: dict[str, NormalizationMode] = field(default_factory=lambda: {
        "VISUAL": NormalizationMode.IDENTITY, "STATE": NormalizationMode.IDENTITY,
        "ACTION": NormalizationMode.IDENTITY})
    """Identity in LeRobot's processors: the policy normalises with the FAAS normaliser itself."""

    def __post_init__(self) -> None:
        PreTrainedConfig.__post_init__(self)
        UniDexVLAConfig.__post_init__(self)
        if self.betas is not None:
            self.betas = tuple(self.betas)
