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
from unidex_core.policy.config import ConfigT, RecipeFamily
from unidex_policies.unidex_vla.config import UniDexVLAConfig
from unidex_policies.unidex_vla.model import UniDexVLAModel
from unidex_policies.unidex_vla.tokenizer import PromptTokenizer

__all__ = ["PromptFlowPolicy", "PromptFlowFamily", "UniDexVLAPolicy", "UniDexVLAFamily", "FAMILY"]


class PromptFlowPolicy(torch.nn.Module):
    """What UniDex-VLA and pi0 share as policies: a flow-matching model (``model_class(config)``) on an
    observation, the tokenised prompt and the state; ``loss(batch)``, ``predict_chunk(batch)``; ``forward`` is the
    loss (for DDP). A subclass sets ``model_class`` and gives :meth:`_inputs` (``(observation, ids, text mask,
    state)`` of a batch) and :meth:`_time` (the training time of each sample, drawn after the noise)."""

    model_class: Any
    load_report: dict[str, Any]
    """What the family's ``build`` loaded from the configured checkpoints (empty for none)."""

    def __init__(self, config, normalizer: Normalizer):
        super().__init__()
        self.config = config
        self.model = self.model_class(config)
        self.tokenizer = PromptTokenizer.from_config(config)
        self.normalizer = TorchNormalizer(normalizer)

    def _inputs(self, batch: dict[str, Any]) -> tuple[Any, torch.Tensor, torch.Tensor, torch.Tensor]:
        raise NotImplementedError

    def _time(self, actions: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        raise NotImplementedError

    def _check_options(self, options: dict[str, Any]) -> None:
        """Refuse ``predict_chunk`` options the model does not take (default: the model's signature does)."""

    def loss(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
        obs, ids, tmask, state = self._inputs(batch)
        actions = batch["actions"]
        noise = time = None
        if generator is not None:
            noise = torch.randn(actions.shape, generator=generator, dtype=actions.dtype).to(actions.device)
            time = self._time(actions, generator)
        return self.model.loss(obs, ids, tmask, state, actions, batch.get("action_mask"), noise=noise, time=time)

    def forward(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
        return self.loss(batch, generator)

    @torch.no_grad()
    def predict_chunk(self, batch: dict[str, Any], generator: torch.Generator | None = None,
                      **options: Any) -> torch.Tensor:
        """``(B, H, 82)`` normalised relative chunk; ``options``: use_kv_cache, num_steps, prev_chunk, delay,
        execution_horizon, beta (real-time chunking)."""
        self._check_options(options)
        obs, ids, tmask, state = self._inputs(batch)
        return self.model.sample_actions(obs, ids, tmask, state, generator=generator, **options)


class UniDexVLAPolicy(PromptFlowPolicy):
    """UniDex-VLA: point clouds, the prompt and the state (:class:`PromptFlowPolicy`)."""

    model_class = UniDexVLAModel
    config: UniDexVLAConfig

    def _inputs(self, batch: dict[str, Any]):
        if "points" not in batch:
            raise ValueError("unidex-vla needs point clouds (observation.pointcloud): convert the dataset with "
                             "--points N (N > 0)")
        dev = batch["state"].device
        ids, mask = self.tokenizer.encode(list(batch["prompts"]))
        return batch["points"].to(dev), ids.to(dev), mask.to(dev), batch["state"]

    def _time(self, actions: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        return torch.rand((actions.shape[0],), generator=generator, dtype=actions.dtype).to(actions.device)


class PromptFlowFamily(RecipeFamily[ConfigT]):
    """The family of a :class:`PromptFlowPolicy`: ``build`` makes ``policy_class(config, normalizer)`` and loads
    the checkpoints its config names (``model.load_pretrained()``, kept as ``load_report``)."""

    policy_class: Any

    def build(self, config: ConfigT, normalizer: Normalizer) -> Any:
        policy = self.policy_class(config, normalizer)
        policy.load_report = policy.model.load_pretrained()
        return policy


class UniDexVLAFamily(PromptFlowFamily[UniDexVLAConfig]):
    config_class = UniDexVLAConfig
    policy_class = UniDexVLAPolicy


FAMILY = UniDexVLAFamily()
