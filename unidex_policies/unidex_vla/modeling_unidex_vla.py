"""The LeRobot policy class of ``unidex_vla`` (found by LeRobot's factory by its naming convention)."""

from __future__ import annotations

from lerobot.policies.pretrained import PreTrainedPolicy

from unidex_core.policy.lerobot import UniDexLeRobotMixin, chunk_spec
from unidex_core.policy.train import make_normalizer

from unidex_policies.unidex_vla.configuration_unidex_vla import UniDexVLALeRobotConfig
from unidex_policies.unidex_vla.policy import FAMILY

__all__ = ["UniDexVLALeRobotPolicy"]


class UniDexVLALeRobotPolicy(UniDexLeRobotMixin, PreTrainedPolicy):
    config_class = UniDexVLALeRobotConfig
    name = "unidex_vla"

    def __init__(self, config: UniDexVLALeRobotConfig, **kwargs):
        super().__init__(config)
        config.validate_features()
        self.inner = FAMILY.build(config.to_unidex(), make_normalizer())
        self.chunk = chunk_spec(config)
        self.reset()
