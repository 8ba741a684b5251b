"""π0 as a UniDex policy (:class:`unidex_core.policy.contract.PolicyFamily`).

:class:`Pi0Policy` wraps :class:`~.model.Pi0Model` with the prompt tokenizer (UniDex-VLA's, on PaliGemma's
sentencepiece model in ``paper`` or the shipped tiny one in ``tiny``) and the FAAS normaliser (as buffers, so a
LeRobot checkpoint carries it). It consumes the batches of :func:`unidex_core.policy.batch.prepare_batch`:
normalised state, the normalised relative FAAS chunk, its mask, the camera images and the prompts.
"""

from __future__ import annotations

from typing import Any

import torch

from unidex_core.faas import Normalizer
from unidex_core.policy.batch import TorchNormalizer
from unidex_core.policy.config import RecipeFamily
from unidex_policies.pi0.config import Pi0Config
from unidex_policies.pi0.model import Pi0Model, sample_pi0_time
from unidex_policies.unidex_vla.tokenizer import PromptTokenizer

__all__ = ["Pi0Policy", "Pi0Family", "FAMILY"]

_OPTIONS = ("use_kv_cache", "num_steps", "prev_chunk", "delay", "execution_horizon", "beta")


class Pi0Policy(torch.nn.Module):
    """The trainable policy: ``loss(batch)``, ``predict_chunk(batch)``; ``forward`` is the loss (for DDP)."""

    load_report: dict[str, Any]
    """What :meth:`build` loaded from the configured checkpoints (empty for none)."""

    def __init__(self, config: Pi0Config, normalizer: Normalizer):
        super().__init__()
        self.config = config
        self.model = Pi0Model(config)
        self.tokenizer = PromptTokenizer.from_config(config)
        self.normalizer = TorchNormalizer(normalizer)

    def _inputs(self, batch: dict[str, Any]):
        images = batch.get("images") or {}
        missing = [c for c in self.config.cameras if c not in images]
        if missing:
            have = ", ".join(sorted(images)) or "none"
            raise ValueError(f"pi0 needs the camera images observation.images.{{{', '.join(missing)}}} (the batch has: "
                             f"{have}); convert the dataset with --images, or set cameras to the ones it has")
        dev = batch["state"].device
        ids, mask = self.tokenizer.encode(list(batch["prompts"]))
        return [images[c].to(dev) for c in self.config.cameras], ids.to(dev), mask.to(dev), batch["state"]

    def loss(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
        images, ids, tmask, state = self._inputs(batch)
        actions = batch["actions"]
        noise = time = None
        if generator is not None:
            c = self.config
            noise = torch.randn(actions.shape, generator=generator, dtype=actions.dtype).to(actions.device)
            time = sample_pi0_time(actions.shape[0], c.time_beta_alpha, c.time_beta_beta, c.time_scale,
                                   c.time_offset, generator=generator, device=actions.device)
        return self.model.loss(images, ids, tmask, state, actions, batch.get("action_mask"), noise=noise, time=time)

    def forward(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
        return self.loss(batch, generator)

    @torch.no_grad()
    def predict_chunk(self, batch: dict[str, Any], generator: torch.Generator | None = None,
                      **options: Any) -> torch.Tensor:
        """``(B, H, 82)`` normalised relative chunk; ``options``: use_kv_cache, num_steps, prev_chunk, delay,
        execution_horizon, beta (real-time chunking)."""
        unknown = set(options) - set(_OPTIONS)
        if unknown:
            raise TypeError(f"pi0 predict_chunk: unknown options {sorted(unknown)} (valid: {', '.join(_OPTIONS)})")
        images, ids, tmask, state = self._inputs(batch)
        return self.model.sample_actions(images, ids, tmask, state, generator=generator, **options)


class Pi0Family(RecipeFamily[Pi0Config]):
    name = "pi0"
    lerobot_type = "unidex_pi0"
    config_class = Pi0Config

    def build(self, config: Pi0Config, normalizer: Normalizer) -> Pi0Policy:
        policy = Pi0Policy(config, normalizer)
        policy.load_report = policy.model.load_pretrained()
        return policy


FAMILY = Pi0Family()
