"""The LeRobot policy class of ``unidex_pi0`` (found by LeRobot's factory by its naming convention)."""

from __future__ import annotations

from lerobot.policies.pretrained import PreTrainedPolicy

from unidex_core.policy.lerobot import UniDexLeRobotMixin, chunk_spec
from unidex_core.policy.train import make_normalizer

from unidex_policies.pi0.configuration_unidex_pi0 import Pi0LeRobotConfig
from unidex_policies.pi0.policy import FAMILY

__all__ = ["Pi0LeRobotPolicy"]


class Pi0LeRobotPolicy(UniDexLeRobotMixin, PreTrainedPolicy):
    config_class = Pi0LeRobotConfig
    name = "unidex_pi0"

    def __init__(self, config: Pi0LeRobotConfig, **kwargs):
        super().__init__(config)
        config.validate_features()
        self.inner = FAMILY.build(config.to_unidex(), make_normalizer())
        self.chunk = chunk_spec(config)
        self.reset()
