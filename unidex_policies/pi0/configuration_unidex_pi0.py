"""The LeRobot policy type ``unidex_pi0``: ``lerobot-train --policy.type=unidex_pi0 --policy.preset=tiny ...``
(lerobot's own π0 is ``pi0``).

The config is LeRobot's ``PreTrainedConfig`` and π0's own :class:`~.config.Pi0Config` at once (one owner of
every field); ``preset`` (default ``tiny``) fills the fields left unset, as in ``unidex train``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import NormalizationMode

from unidex_core.policy.lerobot import UniDexLeRobotConfigMixin

from unidex_policies.pi0.config import Pi0Config

__all__ = ["Pi0LeRobotConfig"]


@PreTrainedConfig.register_subclass("unidex_pi0")
@dataclass
class Pi0LeRobotConfig(UniDexLeRobotConfigMixin, PreTrainedConfig, Pi0Config):
    unidex_config_class = Pi0Config
    requires_points = False
    frame_stride: int = 1
    """Frames between chunk steps (LeRobot does not know the dataset's fps when it builds windows)."""
    n_action_steps: int = 30
    """Actions of a chunk executed by ``select_action`` before the next prediction."""
    extra: dict = field(default_factory=dict)
    normalization_mapping: dict[str, NormalizationMode] = field(default_factory=lambda: {
        "VISUAL": NormalizationMode.IDENTITY, "STATE": NormalizationMode.IDENTITY,
        "ACTION": NormalizationMode.IDENTITY})
    """Identity in LeRobot's processors: the policy normalises with the FAAS normaliser itself and maps the
    images to [-1, 1] itself."""

    def __post_init__(self) -> None:
        PreTrainedConfig.__post_init__(self)
        Pi0Config.__post_init__(self)

    def validate_features(self) -> None:
        super().validate_features()
        feats = dict(getattr(self, "input_features", None) or {})
        missing = [f"observation.images.{c}" for c in self.cameras if f"observation.images.{c}" not in feats]
        if missing:
            have = sorted(k for k in feats if k.startswith("observation.images."))
            raise ValueError(f"unidex_pi0 needs the dataset features {missing} (cameras {list(self.cameras)}; the "
                             f"dataset has {have or 'no images: convert with --images'})")
