"""DP3 as a UniDex policy (:class:`unidex_core.policy.contract.PolicyFamily`).

:class:`DP3Policy` consumes the batches of :func:`unidex_core.policy.batch.prepare_batch` (normalised state, the
normalised relative FAAS chunk, its mask, the point clouds). With ``action_space="native"`` it converts the chunk
and the state to the dataset hand's own vector (:mod:`unidex_core.policy.native`), trains and samples there, and
converts the sample back to FAAS in :meth:`DP3Policy.predict_chunk`, so ``unidex eval`` and the deployment API treat
it like any other policy. Slots outside the modelled sides (and unused slots) are filled with "hold": the relative
identity wrist and the current joint values.
"""

from __future__ import annotations

from typing import Any

import torch

from unidex_core.faas import Normalizer
from unidex_core.policy.contract import refuse_unknown_options
from unidex_core.policy.native import NativeFamily, NativePolicy, model_chunk_to_faas, model_state, model_targets
from unidex_policies.dp3.config import DP3Config
from unidex_policies.dp3.model import DP3Net

__all__ = ["DP3Policy", "DP3Family", "FAMILY"]


class DP3Policy(NativePolicy):
    """The trainable policy: ``loss(batch)``, ``predict_chunk(batch)``; ``forward`` is the loss (for DDP)."""

    config: DP3Config

    def __init__(self, config: DP3Config, normalizer: Normalizer):
        super().__init__(config, normalizer)
        self.net = DP3Net(config, action_dim=self.model_dim, state_dim=self.model_dim)

    # --- observation -> condition
    def _condition(self, batch: dict[str, Any], generator: torch.Generator | None) -> torch.Tensor:
        if "points" not in batch:
            raise ValueError("dp3 needs point clouds (observation.pointcloud): convert the dataset with --points N")
        state = model_state(batch, self.native)
        return self.net.condition(batch["points"].to(state.device), state, generator)

    def loss(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
        actions, mask = model_targets(batch, self.native)
        return self.net.loss(self._condition(batch, generator), actions, mask, generator)

    @torch.no_grad()
    def predict_chunk(self, batch: dict[str, Any], generator: torch.Generator | None = None,
                      **options: Any) -> torch.Tensor:
        """``(B, H, 82)`` normalised relative chunk; ``options``: ``num_steps`` (DDIM steps)."""
        refuse_unknown_options("dp3", options, ("num_steps",))
        cond = self._condition(batch, generator)
        x = self.net.sample(cond, self.config.chunk_size, generator, options.get("num_steps"))
        return model_chunk_to_faas(x, batch, self.native, self.normalizer)


class DP3Family(NativeFamily[DP3Config]):
    config_class = DP3Config
    policy_class = DP3Policy


FAMILY = DP3Family()
