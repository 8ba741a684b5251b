"""The LeRobot policy type ``unidex_dp``: ``lerobot-train --policy.type=unidex_dp --policy.preset=tiny ...``.

Not LeRobot's ``diffusion`` type: the network is the same (``DiffusionModel``), but the data path is UniDex's (the
chunk relative to the current wrist in the current camera, the FAAS normaliser, the native action space, the slot
mask). The config is LeRobot's ``PreTrainedConfig`` and DP's own :class:`~.config.DPConfig` at once (one owner of
every field); ``preset`` (default ``tiny``) fills the fields left unset, as in ``unidex train``. The hand of the
native action space comes from the dataset's ``meta/unidex.json`` when the policy is built (``--policy.hand``
overrides).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import NormalizationMode

from unidex_core.policy.lerobot import UniDexLeRobotConfigMixin

from unidex_policies.dp.config import DPConfig

__all__ = ["DPLeRobotConfig"]


@PreTrainedConfig.register_subclass("unidex_dp")
@dataclass
class DPLeRobotConfig(UniDexLeRobotConfigMixin, PreTrainedConfig, DPConfig):
    unidex_config_class = DPConfig
    requires_points = False
    requires_images = True
    frame_stride: int = 1
    """Frames between chunk steps (LeRobot does not know the dataset's fps when it builds windows)."""
    n_action_steps: int = 16
    """Actions of a chunk executed by ``select_action`` before the next prediction."""
    extra: dict = field(default_factory=dict)
    normalization_mapping: dict[str, NormalizationMode] = field(default_factory=lambda: {
        "VISUAL": NormalizationMode.IDENTITY, "STATE": NormalizationMode.IDENTITY,
        "ACTION": NormalizationMode.IDENTITY})
    """Identity in LeRobot's processors: the policy normalises the state/actions with the FAAS normaliser and the
    images (``image_normalization``) itself."""

    def __post_init__(self) -> None:
        PreTrainedConfig.__post_init__(self)
        DPConfig.__post_init__(self)

    def validate_features(self) -> None:
        super().validate_features()
        feats = dict(self.input_features or {})
        missing = [f"observation.images.{c}" for c in self.cameras if f"observation.images.{c}" not in feats]
        if missing:
            have = sorted(k for k in feats if k.startswith("observation.images."))
            raise ValueError(f"unidex_dp: cameras {list(self.cameras)} need the dataset features {missing}; the "
                             f"dataset has {have} (set --policy.cameras)")
