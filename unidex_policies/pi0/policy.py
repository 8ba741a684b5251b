"""π0 as a UniDex policy (:class:`unidex_core.policy.contract.PolicyFamily`).

:class:`Pi0Policy` wraps :class:`~.model.Pi0Model` with the prompt tokenizer (UniDex-VLA's, on PaliGemma's
sentencepiece model in ``paper`` or the shipped tiny one in ``tiny``) and the FAAS normaliser (as buffers, so a
LeRobot checkpoint carries it). It consumes the batches of :func:`unidex_core.policy.batch.prepare_batch`:
normalised state, the normalised relative FAAS chunk, its mask, the camera images and the prompts.
"""

from __future__ import annotations

from typing import Any

import torch

from unidex_core.policy.contract import refuse_unknown_options
from unidex_policies.pi0.config import Pi0Config
from unidex_policies.pi0.model import Pi0Model, sample_pi0_time
from unidex_policies.unidex_vla.policy import PromptFlowFamily, PromptFlowPolicy

__all__ = ["Pi0Policy", "Pi0Family", "FAMILY"]

_OPTIONS = ("use_kv_cache", "num_steps", "prev_chunk", "delay", "execution_horizon", "beta")


class Pi0Policy(PromptFlowPolicy):
    """π0: the camera images, the prompt and the state (:class:`~unidex_policies.unidex_vla.policy.PromptFlowPolicy`)
    """

    model_class = Pi0Model
    config: Pi0Config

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

    def _time(self, actions: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        c = self.config
        return sample_pi0_time(actions.shape[0], c.time_beta_alpha, c.time_beta_beta, c.time_scale, c.time_offset,
                               generator=generator, device=actions.device)

    def _check_options(self, options: dict[str, Any]) -> None:
        refuse_unknown_options("pi0", options, _OPTIONS)


class Pi0Family(PromptFlowFamily[Pi0Config]):
    config_class = Pi0Config
    policy_class = Pi0Policy


FAMILY = Pi0Family()
