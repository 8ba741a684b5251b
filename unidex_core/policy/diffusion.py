"""Shared facts of the two diffusion policies (DP and DP3), pure Python: their recipes and the parameter count of
LeRobot's conditional 1D U-Net (``lerobot.policies.diffusion.modeling_diffusion.DiffusionConditionalUnet1d``), which
both use as their denoiser.
"""

from __future__ import annotations

from typing import Any

__all__ = ["DIFFUSION_RECIPES", "linear_params", "unet1d_params"]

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
