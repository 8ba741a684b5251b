"""The LeRobot policy class of ``unidex_dp`` (found by LeRobot's factory by its naming convention)."""

from __future__ import annotations

from lerobot.policies.pretrained import PreTrainedPolicy

from unidex_core.policy.lerobot import UniDexLeRobotMixin, chunk_spec
from unidex_core.policy.native import lerobot_dataset_unidex_meta
from unidex_core.policy.train import make_normalizer

from unidex_policies.dp.configuration_unidex_dp import DPLeRobotConfig
from unidex_policies.dp.policy import FAMILY

__all__ = ["DPLeRobotPolicy"]


class DPLeRobotPolicy(UniDexLeRobotMixin, PreTrainedPolicy):
    config_class = DPLeRobotConfig
    name = "unidex_dp"

    def __init__(self, config: DPLeRobotConfig, dataset_meta=None, **kwargs):
        super().__init__(config)
        config.validate_features()
        if config.action_space == "native" and config.hand is None:
            # lerobot-train hands the dataset's metadata to the policy; the hand and sides go into config.json
            FAMILY.configure_for_data(config, [lerobot_dataset_unidex_meta(dataset_meta)]
                                      if dataset_meta is not None else [])
        own = config.to_unidex()
        self.inner = FAMILY.build(own, make_normalizer())
        config.sides, config.native_dim = own.sides, own.native_dim
        self.chunk = chunk_spec(config)
        self.reset()
