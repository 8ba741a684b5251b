"""DP as a UniDex policy (:class:`unidex_core.policy.contract.PolicyFamily`): an adapter around LeRobot's own
``DiffusionModel`` (the RGB encoders, the conditional 1D U-Net and the noise scheduler are LeRobot's modules).

:class:`DPPolicy` consumes the batches of :func:`unidex_core.policy.batch.prepare_batch` (normalised state, the
normalised relative FAAS chunk, its mask, ``images``). With ``action_space="native"`` it converts the chunk and the
state to the dataset hand's own vector (:mod:`unidex_core.policy.native`), trains and samples there, and converts
the sample back to FAAS in :meth:`DPPolicy.predict_chunk` (slots of sides it does not model hold the current pose),
so ``unidex eval`` and the deployment API treat it like any other policy.

What differs from LeRobot's ``DiffusionModel.compute_loss``: the noise and the diffusion steps come from the
caller's generator (drawn in the same order, noise first), and the squared error is averaged over the entries the
slot mask keeps (``action_mask``: present slots, not padding) instead of padding only. With an all-true mask and the
same draws it is LeRobot's loss (tests/test_policy_dp.py checks it against ``DiffusionPolicy.forward``).
"""

from __future__ import annotations

from typing import Any

import torch

from unidex_core.faas import Normalizer
from unidex_core.policy.batch import masked_mean
from unidex_core.policy.contract import refuse_unknown_options
from unidex_core.policy.native import NativeFamily, NativePolicy, model_chunk_to_faas, model_state, model_targets
from unidex_policies.dp.config import DPConfig
from unidex_policies.dp.model import diffusion_config, lerobot_observation

__all__ = ["DPPolicy", "DPFamily", "FAMILY"]


class DPPolicy(NativePolicy):
    """The trainable policy: ``loss(batch)``, ``predict_chunk(batch)``; ``forward`` is the loss (for DDP).

    ``diffusion`` is LeRobot's ``DiffusionModel`` (its state dict loads into ``DiffusionPolicy.diffusion``);
    ``lerobot_config`` the ``DiffusionConfig`` it was built from.
    """

    config: DPConfig

    def __init__(self, config: DPConfig, normalizer: Normalizer):
        super().__init__(config, normalizer)
        from lerobot.policies.diffusion.modeling_diffusion import DiffusionModel

        self.lerobot_config = diffusion_config(config, self.model_dim)
        self.diffusion = DiffusionModel(self.lerobot_config)

    def global_condition(self, batch: dict[str, Any]) -> torch.Tensor:
        """``(B, n_cond)``: the modelled state and the cameras' image features (LeRobot's conditioning)."""
        obs = lerobot_observation(self.config, batch, model_state(batch, self.native))
        return self.diffusion._prepare_global_conditioning(obs)

    def loss(self, batch: dict[str, Any], generator: torch.Generator | None = None) -> torch.Tensor:
        actions, mask = model_targets(batch, self.native)  # (B, H, D), (B, H, D) bool or None
        cond = self.global_condition(batch)
        sched = self.diffusion.noise_scheduler
        noise = torch.randn(actions.shape, generator=generator, dtype=actions.dtype).to(actions.device)
        t = torch.randint(0, sched.config.num_train_timesteps, (actions.shape[0],),
                          generator=generator).long().to(actions.device)
        pred = self.diffusion.unet(sched.add_noise(actions, noise, t), t, global_cond=cond)
        target = noise if self.config.prediction_type == "epsilon" else actions
        return masked_mean((pred - target) ** 2, mask)

    @torch.no_grad()
    def predict_chunk(self, batch: dict[str, Any], generator: torch.Generator | None = None,
                      **options: Any) -> torch.Tensor:
        """``(B, H, 82)`` normalised relative chunk; ``options``: ``num_steps`` (denoising steps; default the
        config's ``num_inference_steps``, else ``num_train_timesteps``)."""
        refuse_unknown_options("dp", options, ("num_steps",))
        cond = self.global_condition(batch)
        model = self.diffusion
        default = steps = model.num_inference_steps
        if options.get("num_steps") is not None:
            steps = int(options["num_steps"])
            if not 1 <= steps <= self.config.num_train_timesteps:
                raise ValueError(f"dp: num_steps {steps} must be in [1, {self.config.num_train_timesteps}]")
        b, dim = cond.shape[0], self.lerobot_config.action_feature.shape[0]
        # the prior on the CPU generator (as the loss' draws), then LeRobot's sampling loop
        noise = torch.randn((b, self.config.chunk_size, dim), generator=generator, dtype=cond.dtype).to(cond.device)
        model.num_inference_steps = steps
        try:
            x = model.conditional_sample(b, global_cond=cond, generator=generator, noise=noise)
        finally:
            model.num_inference_steps = default
        return model_chunk_to_faas(x, batch, self.native, self.normalizer)


class DPFamily(NativeFamily[DPConfig]):
    config_class = DPConfig
    policy_class = DPPolicy


FAMILY = DPFamily()
