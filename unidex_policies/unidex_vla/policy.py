"""UniDex-VLA as a UniDex policy (:class:`unidex_core.policy.contract.PolicyFamily`).

:class:`UniDexVLAPolicy` wraps :class:`~.model.UniDexVLAModel` with the prompt tokenizer and the FAAS
normaliser (as buffers, so a LeRobot checkpoint carries it too). It consumes the batches of
:func:`unidex_core.policy.batch.prepare_batch`: normalised state, the normalised relative chunk, its
mask, the point clouds and the prompts.
"""

from __future__ import annotations

from typing import Any

import torch

from unidex_core.faas import Normalizer
from unidex_core.policy.batch import TorchNormalizer
from unidex_core.policy.config import RecipeFamily
from unidex_policies.unidex_vla.config import UniDexVLAConfig
from unidex_policies.unidex_vla.model import UniDexVLAModel
from unidex_policies.unidex_vla.tokenizer import PromptTokenizer

__all__ = ["UniDexVLAPolicy", "UniDexVLAFamily", "FAMILY"]


class UniDexVLAPolicy(torch.nn.Module):
    """The trainable policy: ``loss(batch)``, ``predict_chunk(batch)``; ``forward`` is the loss (for DDP)."""

    load_report: dict[str, Any]
    """What :meth:`build` loaded from the configured checkpoints (empty for none)."""

    def __init__(self, config: UniDexVLAConfig, normalizer: Normalizer):
        super().__init__()
        self.config = config
        self.model = UniDexVLAModel(config)
        self.tokenizer = PromptTokenizer.from_config(config)
        self.normalizer = TorchNormalizer(normalizer)

    def _inputs(self, batch: dict[str, Any]):
        if "points" not in batch:
            raise ValueError("unidex-vla needs point clouds (observation.pointcloud): convert the dataset with "
                             "--points N (N > 0)")
        dev = batch["state"].device
        ids, mask = self.tokenizer.encode(list(batch["prompts"]))
        return batch["points"].to(dev), ids.to(dev), mask.to(dev), batch["state"]

    def loss(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
        pts, ids, tmask, state = self._inputs(batch)
        actions = batch["actions"]
        noise = time = None
        if generator is not None:
            noise = torch.randn(actions.shape, generator=generator, dtype=actions.dtype).to(actions.device)
            time = torch.rand((actions.shape[0],), generator=generator, dtype=actions.dtype).to(actions.device)
        return self.model.loss(pts, ids, tmask, state, actions, batch.get("action_mask"), noise=noise, time=time)

    def forward(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
        return self.loss(batch, generator)

    @torch.no_grad()
    def predict_chunk(self, batch: dict[str, Any], generator: torch.Generator | None = None,
                      **options: Any) -> torch.Tensor:
        """``(B, H, 82)`` normalised relative chunk; ``options``: use_kv_cache, num_steps, prev_chunk, delay,
        execution_horizon, beta (real-time chunking)."""
        pts, ids, tmask, state = self._inputs(batch)
        return self.model.sample_actions(pts, ids, tmask, state, generator=generator, **options)


class UniDexVLAFamily(RecipeFamily[UniDexVLAConfig]):
    name = "unidex-vla"
    lerobot_type = "unidex_vla"
    config_class = UniDexVLAConfig

    def build(self, config: UniDexVLAConfig, normalizer: Normalizer) -> UniDexVLAPolicy:
        policy = UniDexVLAPolicy(config, normalizer)
        policy.load_report = policy.model.load_pretrained()
        return policy


FAMILY = UniDexVLAFamily()
