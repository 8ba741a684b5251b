"""Shared facts of the two diffusion policies (DP and DP3), pure Python: their recipes, the config fields of their
denoiser, LeRobot's conditional 1D U-Net (``lerobot.policies.diffusion.modeling_diffusion.DiffusionConditionalUnet1d``),
and of its noise scheduler (diffusers' DDPM/DDIM), and the U-Net's parameter count.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from unidex_core.policy.config import FROM_PRESET, NativeActionConfig

__all__ = ["DIFFUSION_RECIPES", "PREDICTION_TYPES", "UNetDiffusionConfig", "linear_params", "unet1d_params"]

# ``paper``: Diffusion Policy's optimiser as LeRobot's DiffusionConfig presets it (lr 1e-4, betas 0.95/0.999, eps
# 1e-8, weight decay 1e-6; AdamW, as the UniDex paper) and its schedule (500 warm-up steps, cosine to 0 over the run);
# ``posttrain`` is the same (the UniDex paper post-trains DP and DP3 with it, and ``unidex train --recipe posttrain``
# names it so). ``short``: short CPU runs (AdamW 1e-3, warm-up 5 %, cosine to 0.05 x).
DIFFUSION_RECIPES: dict[str, dict[str, Any]] = {
    "paper": dict(lr=1e-4, betas=(0.95, 0.999), eps=1e-8, weight_decay=1e-6, warmup_steps=500,
                  decay_steps=1.0, decay_lr_ratio=0.0, schedule="cosine"),
    "short": dict(lr=1e-3, betas=(0.9, 0.95), eps=1e-8, weight_decay=1e-6, warmup_steps=0.05,
                  decay_steps=1.0, decay_lr_ratio=0.05, schedule="cosine"),
}
DIFFUSION_RECIPES["posttrain"] = dict(DIFFUSION_RECIPES["paper"])

PREDICTION_TYPES = ("epsilon", "sample")
"""What the denoiser predicts: the noise (Diffusion Policy, LeRobot's default) or the clean chunk (DP3)."""


def linear_params(i: int, o: int) -> int:
    """A ``Linear(i, o)`` with bias."""
    return i * o + o


def _conv_block(i: int, o: int, k: int) -> int:  # Conv1d + GroupNorm
    return i * o * k + o + 2 * o


def _res_block(i: int, o: int, cond: int, k: int, film_scale: bool) -> int:
    film = linear_params(cond, 2 * o if film_scale else o)
    return _conv_block(i, o, k) + film + _conv_block(o, o, k) + (i * o + o if i != o else 0)


def unet1d_params(action_dim: int, global_cond_dim: int, down_dims, kernel_size: int, step_embed_dim: int,
                  film_scale: bool) -> int:
    """Parameters of LeRobot's ``DiffusionConditionalUnet1d``.

    A diffusion-step MLP ``E -> 4E -> E``; per level two FiLM residual blocks (Conv1d + GroupNorm twice, a FiLM
    Linear from ``E + global_cond_dim`` to ``2 x`` channels with scale modulation, a 1x1 residual conv where the
    width changes) and a stride-2 conv (not after the last level); two middle blocks; per upper level two blocks on
    the skip-concatenated input and a transposed conv; a final conv block and a 1x1 conv to the action width.
    """
    a, e, k = action_dim, step_embed_dim, kernel_size
    cond = e + global_cond_dim
    dims = list(down_dims)
    in_out = [(a, dims[0])] + list(zip(dims[:-1], dims[1:], strict=True))
    n = linear_params(e, 4 * e) + linear_params(4 * e, e)
    for ind, (i, o) in enumerate(in_out):
        n += _res_block(i, o, cond, k, film_scale) + _res_block(o, o, cond, k, film_scale)
        if ind < len(in_out) - 1:
            n += o * o * 3 + o
    n += 2 * _res_block(dims[-1], dims[-1], cond, k, film_scale)
    for o, i in reversed(in_out[1:]):
        n += _res_block(2 * i, o, cond, k, film_scale) + _res_block(o, o, cond, k, film_scale) + o * o * 4 + o
    return n + _conv_block(dims[0], dims[0], k) + linear_params(dims[0], a)


@dataclass
class UNetDiffusionConfig(NativeActionConfig):
    """What DP's and DP3's configs share on top of the native action space: the recipes (``DIFFUSION_RECIPES``),
    the one-frame observation, the conditional 1D U-Net and the noise scheduler. The subclass adds its observation
    encoder and may change a default (DP: ``prediction_type`` from the preset; DP3: 10 inference steps)."""

    RECIPES: ClassVar[dict[str, dict[str, Any]]] = DIFFUSION_RECIPES
    TUPLE_FIELDS: ClassVar[tuple[str, ...]] = ("down_dims",)

    n_obs_steps: int = 1
    """Observation frames of the condition; only 1 (the framework's batch holds the current frame only)."""

    # --- U-Net (LeRobot's DiffusionConditionalUnet1d)
    down_dims: tuple[int, ...] = FROM_PRESET
    kernel_size: int = 5
    n_groups: int = 8
    diffusion_step_embed_dim: int = FROM_PRESET
    use_film_scale_modulation: bool = True

    # --- diffusion (diffusers' noise schedulers)
    num_train_timesteps: int = 100
    num_inference_steps: int | None = None
    """Denoising steps of the sampler (``None``: ``num_train_timesteps``)."""
    beta_schedule: str = "squaredcos_cap_v2"
    beta_start: float = 1e-4
    beta_end: float = 0.02
    prediction_type: str = "sample"
    """One of ``PREDICTION_TYPES``."""
    clip_sample: bool = True
    clip_sample_range: float = 1.0

    def checks(self) -> list[tuple[bool, str]]:
        return [*super().checks(),
            (self.prediction_type in PREDICTION_TYPES,
             f"prediction_type '{self.prediction_type}' is not one of: {', '.join(PREDICTION_TYPES)}"),
            (self.n_obs_steps == 1, "n_obs_steps must be 1: the framework's batch holds the current frame only "
                                    f"(docs/policies.md, {self.policy_name.upper()})"),
            (all(d % self.n_groups == 0 for d in self.down_dims), f"down_dims {self.down_dims} must be multiples of "
                                                                   f"n_groups {self.n_groups}"),
            (self.num_inference_steps is None or 1 <= self.num_inference_steps <= self.num_train_timesteps,
             "need 1 <= num_inference_steps <= num_train_timesteps"),
        ]

    def unet_params(self, global_cond_dim: int) -> int:
        """Parameters of the U-Net on ``action_dim`` conditioned on ``global_cond_dim`` features
        (:func:`unet1d_params`)."""
        return unet1d_params(self.action_dim, global_cond_dim, self.down_dims, self.kernel_size,
                             self.diffusion_step_embed_dim, self.use_film_scale_modulation)
