"""π0 network on UniDex-VLA's mixture of transformers (see :mod:`.config` for the conventions).

Sequence: ``[cameras x num_image_tokens image tokens | max_text_tokens text tokens]`` through the ``vlm``
mixture, ``[1 state token | chunk_size action tokens]`` through the ``action`` expert, jointly attended with
UniDex-VLA's block mask (prefix bidirectional among its valid tokens; the state token sees the prefix and
itself; the action tokens see everything), which is π0's mask (lerobot ``make_att_2d_masks`` with att-mask
blocks ``[0 .. 0 | 1 | 1 0 .. 0]``). Positions are π0's: ``cumsum(valid) - 1`` over the whole sequence, so
padded text does not advance them. Inputs are scaled as π0 scales them: text embeddings by ``sqrt(vlm_width)``
(Gemma's scaled embedding), image tokens and the expert's inputs not at all.

All tensors given to this module are already normalised (state, actions); images are float (B, 3, H, W) in
[0, 1] (resized and mapped to [-1, 1] here, as π0's preprocessing does).
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

from unidex_core.policy.batch import masked_mean
from unidex_policies.unidex_vla.flow import euler_integrate, sampling_start
from unidex_policies.unidex_vla.mot import MixtureOfTransformers, block_attention_mask

__all__ = ["Pi0Model", "pi0_time_embedding", "sample_pi0_time", "resize_with_pad", "build_vision_tower"]


def pi0_time_embedding(t: torch.Tensor, dim: int, min_period: float, max_period: float) -> torch.Tensor:
    """π0's sine-cosine embedding (B,) -> (B, dim): ``[sin(2π t / P_k), cos(2π t / P_k)]`` with periods
    ``P_k = min_period (max_period / min_period)^(k / (dim/2 - 1))``, computed in float64 (float32 on MPS)."""
    if dim % 2:
        raise ValueError(f"pi0 time embedding: dimension {dim} must be even")
    dtype = torch.float32 if t.device.type == "mps" else torch.float64
    frac = torch.linspace(0.0, 1.0, dim // 2, dtype=dtype, device=t.device)
    period = min_period * (max_period / min_period) ** frac
    arg = (2 * math.pi / period)[None] * t.to(dtype)[:, None]
    return torch.cat([arg.sin(), arg.cos()], dim=1)


def sample_pi0_time(batch: int, alpha: float, beta: float, scale: float, offset: float,
                    generator: torch.Generator | None = None, device=None) -> torch.Tensor:
    """π0's training times ``Beta(alpha, beta) * scale + offset``, shape (B,) float32.

    ``beta == 1`` (π0: Beta(1.5, 1)) samples by the inverse CDF ``U^(1/alpha)`` (the CDF of Beta(a, 1) is
    ``x^a``), so a ``generator`` makes it reproducible; other ``beta`` use ``torch.distributions.Beta`` (the
    global generator).
    """
    if beta == 1.0:
        u = torch.rand(batch, generator=generator, dtype=torch.float32)
        x = u.pow(1.0 / alpha)
    else:
        x = torch.distributions.Beta(torch.tensor(float(alpha)), torch.tensor(float(beta))).sample((batch,))
    return (x * scale + offset).to(device=device, dtype=torch.float32)


def resize_with_pad(images: torch.Tensor, size: int, antialias: bool = False) -> torch.Tensor:
    """(B, 3, H, W) in [0, 1] -> (B, 3, size, size): bilinear resize keeping the aspect ratio (the longer side
    becomes ``size``), clamped to [0, 1], centre-padded with black (π0/openpi's ``resize_with_pad``)."""
    b, c, h, w = images.shape
    if (h, w) == (size, size):
        return images
    ratio = max(w / size, h / size)
    rh, rw = int(h / ratio), int(w / ratio)
    out = F.interpolate(images, size=(rh, rw), mode="bilinear", align_corners=False, antialias=antialias)
    out = out.clamp(0.0, 1.0)
    ph, pw = size - rh, size - rw
    return F.pad(out, (pw // 2, pw - pw // 2, ph // 2, ph - ph // 2), value=0.0)


def build_vision_tower(cfg) -> nn.Module:
    """transformers' ``SiglipVisionModel`` with the config's sizes and no pooling head (PaliGemma's tower)."""
    from transformers import SiglipVisionConfig, SiglipVisionModel

    vc = SiglipVisionConfig(
        hidden_size=cfg.vision_width, intermediate_size=cfg.vision_mlp, num_hidden_layers=cfg.vision_layers,
        num_attention_heads=cfg.vision_heads, num_channels=3, image_size=cfg.image_size, patch_size=cfg.patch_size,
        hidden_act="gelu_pytorch_tanh", layer_norm_eps=cfg.vision_layer_norm_eps, attention_dropout=0.0,
        vision_use_head=False)
    vc._attn_implementation = "eager"  # noqa: SLF001 - deterministic and identical on every device
    return SiglipVisionModel(vc)


class Pi0Model(nn.Module):
    """The π0 network (see the module docstring); dimensions from :class:`~.config.Pi0Config`.

    Parameter names follow lerobot's ``PI0Pytorch`` where π0 has its own modules (``state_proj``,
    ``action_in_proj``, ``action_time_mlp_in``/``_out``, ``action_out_proj``), so :mod:`.checkpoints` is a
    rename; the vision tower is ``vision_tower`` (a ``SiglipVisionModel``), the multi-modal projector
    ``projector``, the Gemma stacks ``mot.vlm`` / ``mot.action``.
    """

    def __init__(self, cfg) -> None:
        super().__init__()
        self.cfg = cfg
        self.vision_tower = build_vision_tower(cfg)
        self.projector = nn.Linear(cfg.vision_width, cfg.vlm_width)
        self.mot = MixtureOfTransformers(cfg, mixtures=("vlm", "action"))
        w = cfg.expert_width
        self.state_proj = nn.Linear(cfg.state_dim, w)
        self.action_in_proj = nn.Linear(cfg.action_dim, w)
        self.action_time_mlp_in = nn.Linear(2 * w, w)
        self.action_time_mlp_out = nn.Linear(w, w)
        self.action_out_proj = nn.Linear(w, cfg.action_dim)

    # --- sequence pieces --------------------------------------------------------------------------------------
    def embed_image(self, image: torch.Tensor) -> torch.Tensor:
        """(B, 3, H, W) in [0, 1] -> (B, num_image_tokens, vlm_width): resize/pad, [-1, 1], SigLIP, projector."""
        c = self.cfg
        x = resize_with_pad(image.float(), c.image_size, c.resize_antialias) * 2.0 - 1.0
        feats = self.vision_tower(pixel_values=x).last_hidden_state
        return self.projector(feats)

    def embed_prefix(self, images: list[torch.Tensor], text_ids: torch.Tensor, text_mask: torch.Tensor):
        """images: one (B, 3, H, W) per camera; text_ids/text_mask (B, T) -> (embeddings (B, Lp, vlm_width),
        valid (B, Lp) bool)."""
        c = self.cfg
        if text_ids.shape[1] != c.max_text_tokens:
            raise ValueError(f"pi0: text_ids has {text_ids.shape[1]} tokens, config max_text_tokens is "
                             f"{c.max_text_tokens}")
        if len(images) != len(c.cameras):
            raise ValueError(f"pi0: {len(images)} camera images given, the config has cameras {list(c.cameras)}")
        embs = [self.embed_image(im) for im in images]
        txt = self.mot.vlm.embed_tokens(text_ids) * self.mot.vlm.normalizer
        b = text_ids.shape[0]
        valid = [torch.ones(b, e.shape[1], dtype=torch.bool, device=txt.device) for e in embs] + [text_mask.bool()]
        return torch.cat([e.to(txt.dtype) for e in embs] + [txt], 1), torch.cat(valid, 1)

    def embed_suffix(self, state: torch.Tensor, x_t: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """state (B, state_dim), x_t (B, H, action_dim), t (B,) -> (B, 1 + H, expert_width)."""
        c = self.cfg
        s = self.state_proj(state)[:, None]
        a = self.action_in_proj(x_t)
        te = pi0_time_embedding(t, c.expert_width, c.time_min_period, c.time_max_period).to(a.dtype)
        at = torch.cat([a, te[:, None].expand_as(a)], dim=2)
        at = self.action_time_mlp_out(F.silu(self.action_time_mlp_in(at)))
        return torch.cat([s.to(at.dtype), at], 1)

    def _layout(self, valid: torch.Tensor):
        """Block mask (B, L, L) over [prefix | state | actions] and π0's positions per mixture."""
        h = self.cfg.chunk_size
        allowed = block_attention_mask(valid, 1, h)
        pos_prefix = torch.cumsum(valid.long(), 1) - 1
        pos_suffix = valid.long().sum(1, keepdim=True) + torch.arange(1 + h, device=valid.device)[None]
        return allowed, {"vlm": pos_prefix, "action": pos_suffix}

    def velocity(self, prefix: torch.Tensor, valid: torch.Tensor, state: torch.Tensor, x_t: torch.Tensor,
                 t: torch.Tensor) -> torch.Tensor:
        """π0's velocity ``v(x_t, t)`` (B, H, action_dim) over the full sequence (the reference path)."""
        allowed, pos = self._layout(valid)
        out = self.mot({"vlm": prefix, "action": self.embed_suffix(state, x_t, t)}, pos, allowed,
                       outputs=("action",))
        return self.action_out_proj(out["action"][:, -self.cfg.chunk_size:])

    # --- training ---------------------------------------------------------------------------------------------
    def loss(self, images: list[torch.Tensor], text_ids: torch.Tensor, text_mask: torch.Tensor,
             state: torch.Tensor, actions: torch.Tensor, loss_mask: torch.Tensor | None = None,
             noise: torch.Tensor | None = None, time: torch.Tensor | None = None,
             reduce: bool = True) -> torch.Tensor:
        """π0's flow-matching loss.

        Args:
            images: one (B, 3, H, W) float in [0, 1] per camera; text_ids (B, T) long, text_mask (B, T) bool;
            state: (B, state_dim); actions: (B, H, action_dim) normalised;
            loss_mask: (B, H, action_dim) bool (True = counted) or None (π0's plain mean);
            noise: (B, H, action_dim), default N(0, I); time: (B,), default π0's Beta sampling;
            reduce: False returns the per-element ``(u - v)^2`` (B, H, action_dim), as lerobot's forward.
        """
        c = self.cfg
        b = actions.shape[0]
        noise = torch.randn_like(actions) if noise is None else noise
        if time is None:
            time = sample_pi0_time(b, c.time_beta_alpha, c.time_beta_beta, c.time_scale, c.time_offset,
                                   device=actions.device)
        tb = time.to(actions.dtype)[:, None, None]
        x_t = tb * noise + (1 - tb) * actions
        u = noise - actions
        prefix, valid = self.embed_prefix(images, text_ids, text_mask)
        err = (u - self.velocity(prefix, valid, state, x_t, time)).pow(2)
        if not reduce:
            return err
        return masked_mean(err, loss_mask)

    # --- inference --------------------------------------------------------------------------------------------
    @torch.no_grad()
    def sample_actions(self, images: list[torch.Tensor], text_ids: torch.Tensor, text_mask: torch.Tensor,
                       state: torch.Tensor, noise: torch.Tensor | None = None, num_steps: int | None = None,
                       use_kv_cache: bool = True, generator: torch.Generator | None = None,
                       prev_chunk: torch.Tensor | None = None, delay=0, execution_horizon=None,
                       beta: float = 5.0) -> torch.Tensor:
        """A normalised action chunk (B, H, action_dim): forward Euler from ``t = 1`` (noise) to 0.

        UniDex-VLA's integrator (:func:`unidex_policies.unidex_vla.flow.euler_integrate`, ``s`` from 0 to 1) runs
        on ``s = 1 - t`` with velocity ``-v(x, 1 - s)``: the same steps as π0's ``x <- x + dt v``, ``dt = -1/N``,
        at ``t = 1, 1 - 1/N, ...``; its real-time chunking (``prev_chunk``, ``delay``, ``execution_horizon``,
        ``beta``) then applies unchanged (its action estimate ``x + (1 - s) v_s`` is π0's ``x_t - t v``).
        ``use_kv_cache``: prefill the image/text prefix once (exact; it never attends to the suffix).
        """
        c = self.cfg
        b, h = state.shape[0], c.chunk_size
        noise, weights = sampling_start("pi0", (b, h, c.action_dim), state, noise, generator, prev_chunk, delay,
                                        execution_horizon)
        prefix, valid = self.embed_prefix(images, text_ids, text_mask)
        if use_kv_cache:
            allowed, pos = self._layout(valid)
            lp = prefix.shape[1]
            _, cache = self.mot({"vlm": prefix}, pos, allowed[:, :lp, :lp], outputs=(), return_cache=True)
            rows = allowed[:, lp:, :]

            def v_pi0(x, t):
                out = self.mot({"action": self.embed_suffix(state, x, t)}, pos, rows, outputs=("action",),
                               cache=cache)
                return self.action_out_proj(out["action"][:, -h:])
        else:
            def v_pi0(x, t):
                return self.velocity(prefix, valid, state, x, t)

        def vel(x, s):
            return -v_pi0(x, 1.0 - s)

        return euler_integrate(vel, noise, num_steps or c.num_inference_steps, clip=None, prev_chunk=prev_chunk,
                               weights=weights, beta=beta)

    # --- weights ------------------------------------------------------------------------------------------------
    def load_pretrained(self) -> dict:
        """Load ``cfg.pi0_checkpoint`` (lerobot's π0 safetensors) when set; ``{"pi0": report}`` or ``{}``."""
        if not self.cfg.pi0_checkpoint:
            return {}
        from .checkpoints import load_pi0_weights

        return {"pi0": load_pi0_weights(self, self.cfg.pi0_checkpoint)}
