"""The LeRobot policy type ``unidex_vla``: ``lerobot-train --policy.type=unidex_vla --policy.preset=tiny ...``.

The config is LeRobot's ``PreTrainedConfig`` and UniDex-VLA's own :class:`~.config.UniDexVLAConfig` at once
(one owner of every field); ``preset`` (default ``tiny``) fills the fields left unset, as in ``unidex train``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, NormalizationMode

from unidex_core.policy.lerobot import REQUIRED_FEATURES, chunk_spec, optimizer_preset, scheduler_preset

from unidex_policies.unidex_vla.config import UniDexVLAConfig

__all__ = ["UniDexVLALeRobotConfig"]


@PreTrainedConfig.register_subclass("unidex_vla")
@dataclass
class UniDexVLALeRobotConfig(PreTrainedConfig, UniDexVLAConfig):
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

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> list[int]:
        return chunk_spec(self).action_delta_indices()

    @property
    def reward_delta_indices(self) -> None:
        return None

    def get_optimizer_preset(self):
        return optimizer_preset(self)

    def get_scheduler_preset(self):
        return scheduler_preset(self)

    def validate_features(self) -> None:
        feats = dict(self.input_features or {})
        missing = [k for k in (*REQUIRED_FEATURES, "observation.pointcloud") if k not in feats]
        if missing:
            raise ValueError(f"unidex_vla needs the dataset features {missing} (a UniDex dataset from "
                             "`unidex convert` with point clouds has them)")
        if "action" not in (self.output_features or {}):
            raise ValueError("unidex_vla needs an 'action' feature")
        _ = FeatureType

    def to_unidex(self) -> UniDexVLAConfig:
        from unidex_core.policy.lerobot import own_fields

        return own_fields(self, UniDexVLAConfig)
