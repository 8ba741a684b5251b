"""Flow matching for UniDex-VLA (official_unidex.md §4.4) and real-time chunking (Black et al. 2025).

Convention: ``t = 0`` is noise ``x0 ~ N(0, I)``, ``t = 1`` is the (normalised) action ``x1``:

- ``x_t = (1 - (1 - sigma_min) t) x0 + t x1``; target velocity ``u = x1 - (1 - sigma_min) x0``;
- training ``t ~ U(0, 1)``; inference: forward Euler from 0 to 1 with ``dt = 1 / num_steps`` (official 10),
  the result clamped to ``±final_action_clip``;
- time embedding: sinusoidal, ``dim`` = expert width, ``max_period`` 100, ``t`` unscaled in [0, 1].

Real-time chunking (guided inference, arXiv 2506.07339): the new chunk is pulled towards an (aligned) previous
chunk ``Y`` with prefix weights ``W`` (:func:`rtc_prefix_weights`) by a ΠGDM-style guidance term
``min(beta, (t^2 + (1-t)^2) / (t (1-t))) * VJP((Y - x1_hat) W, d x1_hat / d x_t)``, ``x1_hat = x_t + (1 - t) v``.
Everything is per sample (tensors ``t``, ``delay``), so any batch size is correct.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

__all__ = [
    "sample_time", "flow_interpolate", "flow_target", "sinusoidal_time_embedding", "euler_integrate",
    "rtc_prefix_weights", "rtc_guidance_coefficient", "guided_velocity", "sampling_start",
]

VelocityFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
"""``v = f(x_t (B, H, A), t (B,))``."""


def _bcast(t: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return t.to(like.dtype).reshape(t.shape[0], *([1] * (like.dim() - 1)))


def sample_time(batch: int, device=None, dtype=torch.float32, generator: torch.Generator | None = None) -> torch.Tensor:
    """``t ~ U(0, 1)`` (official: ``torch.rand``, no Beta), shape (B,)."""
    return torch.rand(batch, device=device, dtype=dtype, generator=generator)


def flow_interpolate(x0: torch.Tensor, x1: torch.Tensor, t: torch.Tensor, sigma_min: float) -> torch.Tensor:
    """``x_t = (1 - (1 - sigma_min) t) x0 + t x1``; ``t`` (B,)."""
    tb = _bcast(t, x0)
    return (1.0 - (1.0 - sigma_min) * tb) * x0 + tb * x1


def flow_target(x0: torch.Tensor, x1: torch.Tensor, sigma_min: float) -> torch.Tensor:
    """Target velocity ``u = d x_t / d t = x1 - (1 - sigma_min) x0``."""
    return x1 - (1.0 - sigma_min) * x0


def sinusoidal_time_embedding(t: torch.Tensor, dim: int, max_period: float = 100.0) -> torch.Tensor:
    """(B,) -> (B, dim): ``[sin(t f_k), cos(t f_k)]``, ``f_k = exp(-log(max_period) k / (dim/2 - 1))``."""
    half = dim // 2
    k = torch.arange(half, device=t.device, dtype=torch.float32)
    freqs = torch.exp(-math.log(max_period) * k / max(half - 1, 1))
    arg = t.float()[:, None] * freqs[None]
    emb = torch.cat([arg.sin(), arg.cos()], dim=-1)
    if dim % 2:
        emb = torch.cat([emb, torch.zeros_like(emb[:, :1])], dim=-1)
    return emb


def rtc_prefix_weights(horizon: int, delay, execution_horizon, device=None) -> torch.Tensor:
    """Soft-masking weights of real-time chunking (RTC eq. 5), shape (H,) or (B, H) for per-sample ``delay``.

    ``W_i = 1`` for ``i < d``; ``c_i (e^{c_i} - 1) / (e - 1)`` with ``c_i = (H - s - i) / (H - s - d + 1)`` for
    ``d <= i < H - s``; ``0`` for ``i >= H - s``. ``d`` = delay (steps executed while inferring), ``s`` =
    execution horizon. Requires ``0 <= d <= H - s``.
    """
    h = horizon
    d = torch.as_tensor(delay, device=device, dtype=torch.float32)
    s = torch.as_tensor(execution_horizon, device=device, dtype=torch.float32)
    if bool((d < 0).any()) or bool((s < 0).any()) or bool((d > h - s).any()):
        raise ValueError(f"real-time chunking needs 0 <= delay <= chunk_size - execution_horizon "
                         f"(delay {delay}, execution_horizon {execution_horizon}, chunk_size {h})")
    i = torch.arange(h, device=device, dtype=torch.float32)
    d_, s_ = d[..., None], s[..., None]
    c = (h - s_ - i) / (h - s_ - d_ + 1.0)
    soft = c * torch.expm1(c) / (math.e - 1.0)
    w = torch.where(i < d_, torch.ones_like(soft), torch.where(i < h - s_, soft, torch.zeros_like(soft)))
    return w


def rtc_guidance_coefficient(t: torch.Tensor, beta: float) -> torch.Tensor:
    """``min(beta, (t^2 + (1 - t)^2) / (t (1 - t)))`` per sample (``beta`` where ``t`` is 0 or 1)."""
    t = t.float()
    den = t * (1.0 - t)
    val = (t ** 2 + (1.0 - t) ** 2) / den.clamp_min(1e-12)
    return torch.where(den > 0, torch.clamp(val, max=beta), torch.full_like(t, float(beta)))


def guided_velocity(velocity_fn: VelocityFn, x_t: torch.Tensor, t: torch.Tensor, prev_chunk: torch.Tensor,
                    weights: torch.Tensor, beta: float) -> torch.Tensor:
    """RTC guided velocity ``v + c(t) * [(Y - x1_hat) W]^T d x1_hat / d x_t`` (per-sample VJP).

    ``weights`` (H,) or (B, H). The VJP of the summed objective is per sample because samples do not interact.
    """
    with torch.enable_grad():
        x = x_t.detach().requires_grad_(True)
        v = velocity_fn(x, t)
        x1_hat = x + _bcast(1.0 - t, x) * v
        w = weights if weights.dim() == 2 else weights[None].expand(x.shape[0], -1)
        err = (prev_chunk.to(x.dtype) - x1_hat.detach()) * w[..., None].to(x.dtype)
        (g,) = torch.autograd.grad(x1_hat, x, grad_outputs=err)
    coef = rtc_guidance_coefficient(t, beta).to(x_t.dtype)
    return (v.detach() + _bcast(coef, x_t) * g).detach()


def sampling_start(who: str, shape: tuple[int, int, int], like: torch.Tensor, noise: torch.Tensor | None,
                   generator: torch.Generator | None, prev_chunk: torch.Tensor | None, delay,
                   execution_horizon) -> tuple[torch.Tensor, torch.Tensor | None]:
    """The start of a sampled chunk: ``(x0, weights)``.

    ``x0`` (B, H, A) is ``noise``, else ``randn(shape)`` from ``generator`` on ``like``'s device and dtype;
    ``weights`` are the RTC prefix weights (:func:`rtc_prefix_weights`) when ``prev_chunk`` is given (then
    ``execution_horizon`` is required; the error names ``who``), else ``None``.
    """
    dev = like.device
    if noise is None:
        noise = torch.randn(shape, generator=generator, device=dev, dtype=like.dtype)
    weights = None
    if prev_chunk is not None:
        if execution_horizon is None:
            raise ValueError(f"{who}: real-time chunking (prev_chunk) needs execution_horizon")
        weights = rtc_prefix_weights(shape[1], delay, execution_horizon, device=dev)
    return noise, weights


def euler_integrate(velocity_fn: VelocityFn, x0: torch.Tensor, num_steps: int, clip: float | None = None,
                    prev_chunk: torch.Tensor | None = None, weights: torch.Tensor | None = None,
                    beta: float = 5.0) -> torch.Tensor:
    """Forward Euler from ``t = 0`` to 1: ``x <- x + dt v(x, k dt)``, ``dt = 1 / num_steps``; clamp at the end.

    With ``prev_chunk`` (and its RTC ``weights``) each velocity is the guided one (:func:`guided_velocity`).
    """
    if prev_chunk is not None and weights is None:
        raise ValueError("euler_integrate: prev_chunk needs its RTC weights")
    b = x0.shape[0]
    dt = 1.0 / num_steps
    x = x0
    for k in range(num_steps):
        t = torch.full((b,), k * dt, device=x0.device, dtype=torch.float32)
        if prev_chunk is not None and weights is not None:
            v = guided_velocity(velocity_fn, x, t, prev_chunk, weights, beta)
        else:
            v = velocity_fn(x, t)
        x = x + dt * v
    if clip is not None:
        x = x.clamp(-clip, clip)
    return x
