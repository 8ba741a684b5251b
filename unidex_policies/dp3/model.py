"""DP3's networks: the compact point encoder, the state MLP and the conditional 1D U-Net (LeRobot's, reused).

The point encoder follows the DP3 paper (Ze et al. 2024, §3.2): a per-point MLP with LayerNorm and ReLU after each
layer, a max-pool over the points (order-free), and a projection to a small feature (+ LayerNorm). The U-Net is
LeRobot's ``DiffusionConditionalUnet1d`` (Diffusion Policy's, FiLM-conditioned on the diffusion step and the
observation features); the noise schedules are diffusers' ``DDPMScheduler`` (training) and ``DDIMScheduler``
(sampling).
"""

from __future__ import annotations

from types import SimpleNamespace

import torch
from torch import nn

from unidex_core.policy.batch import masked_mean
from unidex_policies.dp3.config import DP3Config

__all__ = ["farthest_point_sample", "downsample_points", "PointEncoder", "StateMLP", "make_unet", "DP3Net"]


def farthest_point_sample(xyz: torch.Tensor, k: int) -> torch.Tensor:
    """``(B, k)`` indices of deterministic farthest-point sampling of ``xyz`` ``(B, N, 3)``, starting at point 0.

    Each next point is the one farthest (squared distance, ties: lowest index) from those chosen so far. The
    loop works in place on a ``(B, 3, N)`` copy (a few small kernels per step: it runs every training step).
    """
    b, n, _ = xyz.shape
    k = min(k, n)
    with torch.no_grad():
        pts = xyz.detach().transpose(1, 2).contiguous()
        idx = torch.empty(b, k, dtype=torch.long, device=xyz.device)
        dist = torch.full((b, n), float("inf"), dtype=xyz.dtype, device=xyz.device)
        diff = torch.empty_like(pts)
        d = torch.empty_like(dist)
        cur = torch.zeros(b, 1, dtype=torch.long, device=xyz.device)
        for i in range(k):
            idx[:, i:i + 1] = cur
            torch.sub(pts, torch.gather(pts, 2, cur[:, None, :].expand(-1, 3, -1)), out=diff)
            torch.sum(diff.square_(), 1, out=d)
            torch.minimum(dist, d, out=dist)
            cur = dist.argmax(dim=1, keepdim=True)  # first maximal value = lowest index on ties
    return idx


def downsample_points(points: torch.Tensor, k: int, how: str, generator: torch.Generator | None = None) -> torch.Tensor:
    """``(B, N, C)`` -> ``(B, min(k, N), C)``: ``fps``, ``random`` (a subset per row from ``generator``) or ``none``."""
    b, n, c = points.shape
    if how == "none" or n <= k:
        return points
    if how == "fps":
        idx = farthest_point_sample(points[..., :3], k)
    elif how == "random":
        idx = torch.stack([torch.randperm(n, generator=generator)[:k] for _ in range(b)]).to(points.device)
    else:
        raise ValueError(f"unknown point sampling '{how}'")
    return torch.gather(points, 1, idx[..., None].expand(-1, -1, c))


class PointEncoder(nn.Module):
    """``(B, N, C)`` points -> ``(B, out_dim)``: per-point ``Linear -> LayerNorm -> ReLU`` layers, max-pool,
    projection."""

    def __init__(self, in_dim: int, widths: tuple[int, ...], out_dim: int, final_norm: bool = True):
        super().__init__()
        layers, w_prev = [], in_dim
        for w in widths:
            layers += [nn.Linear(w_prev, w), nn.LayerNorm(w), nn.ReLU()]
            w_prev = w
        self.mlp = nn.Sequential(*layers)
        self.proj = nn.Sequential(nn.Linear(w_prev, out_dim), nn.LayerNorm(out_dim) if final_norm else nn.Identity())

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        return self.proj(self.mlp(points).max(dim=1).values)


class StateMLP(nn.Module):
    """``Linear -> ReLU -> ... -> Linear`` on the low-dimensional state."""

    def __init__(self, in_dim: int, widths: tuple[int, ...]):
        super().__init__()
        layers: list[nn.Module] = []
        w_prev = in_dim
        for i, w in enumerate(widths):
            layers.append(nn.Linear(w_prev, w))
            if i < len(widths) - 1:
                layers.append(nn.ReLU())
            w_prev = w
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def make_unet(c: DP3Config, action_dim: int, cond_dim: int) -> nn.Module:
    """LeRobot's ``DiffusionConditionalUnet1d`` with DP3's widths (it reads only these config attributes)."""
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionConditionalUnet1d

    ns = SimpleNamespace(diffusion_step_embed_dim=c.diffusion_step_embed_dim, down_dims=tuple(c.down_dims),
                         kernel_size=c.kernel_size, n_groups=c.n_groups,
                         use_film_scale_modulation=c.use_film_scale_modulation, gradient_checkpointing=False,
                         action_feature=SimpleNamespace(shape=(action_dim,)))
    return DiffusionConditionalUnet1d(ns, global_cond_dim=cond_dim)


def _schedulers(c: DP3Config):
    from diffusers import DDIMScheduler, DDPMScheduler

    common = dict(num_train_timesteps=c.num_train_timesteps, beta_start=c.beta_start, beta_end=c.beta_end,
                  beta_schedule=c.beta_schedule, clip_sample=c.clip_sample, clip_sample_range=c.clip_sample_range,
                  prediction_type=c.prediction_type)
    return DDPMScheduler(**common, variance_type="fixed_small"), DDIMScheduler(**common, set_alpha_to_one=True,
                                                                                steps_offset=0)


class DP3Net(nn.Module):
    """Point encoder + state MLP -> FiLM condition of the U-Net; DDPM loss and DDIM sampling on ``(B, H, A)`` chunks."""

    def __init__(self, c: DP3Config, action_dim: int, state_dim: int):
        super().__init__()
        self.config = c
        self.action_dim = action_dim
        self.point_encoder = PointEncoder(6 if c.pc_use_rgb else 3, tuple(c.pc_widths), c.pc_out_dim, c.pc_final_norm)
        self.state_mlp = StateMLP(state_dim, tuple(c.state_widths))
        cond = c.n_obs_steps * (c.pc_out_dim + c.state_widths[-1])
        self.unet = make_unet(c, action_dim, cond)
        self.train_scheduler, self.sample_scheduler = _schedulers(c)

    def condition(self, points: torch.Tensor, state: torch.Tensor,
                  generator: torch.Generator | None = None) -> torch.Tensor:
        c = self.config
        pts = downsample_points(points, c.pc_num_points, c.pc_sampling, generator)
        pts = pts[..., : (6 if c.pc_use_rgb else 3)]
        return torch.cat([self.point_encoder(pts), self.state_mlp(state)], dim=-1)

    def loss(self, cond: torch.Tensor, actions: torch.Tensor, mask: torch.Tensor | None,
             generator: torch.Generator | None = None) -> torch.Tensor:
        b = actions.shape[0]
        noise = torch.randn(actions.shape, generator=generator, dtype=actions.dtype).to(actions.device)
        t = torch.randint(0, self.config.num_train_timesteps, (b,), generator=generator).to(actions.device)
        noisy = self.train_scheduler.add_noise(actions, noise, t)
        pred = self.unet(noisy, t, global_cond=cond)
        target = actions if self.config.prediction_type == "sample" else noise
        return masked_mean((pred - target) ** 2, mask)

    @torch.no_grad()
    def sample(self, cond: torch.Tensor, horizon: int, generator: torch.Generator | None = None,
               num_steps: int | None = None) -> torch.Tensor:
        b = cond.shape[0]
        x = torch.randn((b, horizon, self.action_dim), generator=generator, dtype=cond.dtype).to(cond.device)
        sched = self.sample_scheduler
        sched.set_timesteps(int(num_steps or self.config.num_inference_steps))
        for t in sched.timesteps:
            out = self.unet(x, torch.full((b,), int(t), dtype=torch.long, device=x.device), global_cond=cond)
            x = sched.step(out, t, x).prev_sample
        return x
