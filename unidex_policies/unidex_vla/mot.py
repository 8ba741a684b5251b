"""Mixture of transformers (open-pi-zero style) for UniDex-VLA (official_unidex.md §4.1, §4.3).

Three mixtures -- ``vlm`` (PaliGemma's Gemma), ``proprio`` and ``action`` -- each with its own weights in
every layer, run ``n_layers`` layers in lockstep. Per layer each mixture applies its own Gemma RMSNorm
``(1 + w)``, its own bias-free q/k/v projections and its own RoPE (``rope_theta_vlm`` for the vlm,
``rope_theta_expert`` for the experts); attention is JOINT over the concatenated sequence (MQA, tanh soft-cap
of the logits, the block mask of :func:`block_attention_mask`), then each mixture applies its own o_proj,
residual, pre-MLP RMSNorm (``post_attention_layernorm``, Gemma-1 naming) and GeGLU MLP. The vlm has no final
norm; the experts have one (``norm``).

Module names inside a mixture mirror Hugging Face's Gemma (``layers.{i}.self_attn.q_proj`` ...,
``embed_tokens`` on the vlm) so importing PaliGemma is a rename (:mod:`.paligemma`).

KV cache: the prefix (vlm + proprio) never attends to the actions, so its keys/values do not depend on the
noisy actions. :meth:`MixtureOfTransformers.forward` with ``return_cache=True`` on the prefix returns every
layer's K/V; a later call with only the action mixture and ``cache=`` attends to them exactly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import cast

import torch
from torch import nn
from torch.nn import functional as F

__all__ = [
    "MIXTURES", "GemmaRMSNorm", "GeGLU", "GemmaAttentionProj", "GemmaLayer", "Mixture", "MixtureOfTransformers",
    "rotate_half", "apply_rope", "joint_attention", "position_ids", "block_attention_mask", "KVCache",
]

MIXTURES = ("vlm", "proprio", "action")
KVCache = list  # one (K, V) pair per layer, each (B, n_kv_heads, L_prefix, head_dim), RoPE applied


class GemmaRMSNorm(nn.Module):
    """Gemma RMSNorm: ``x / sqrt(mean(x^2) + eps) * (1 + w)`` computed in float32; ``w`` starts at 0."""

    def __init__(self, dim: int, eps: float = 1e-6) -> None:
        super().__init__()
        self.eps = eps
        self.weight = nn.Parameter(torch.zeros(dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        xf = x.float()
        out = xf * torch.rsqrt(xf.pow(2).mean(-1, keepdim=True) + self.eps)
        return (out * (1.0 + self.weight.float())).to(x.dtype)


class GeGLU(nn.Module):
    """Gemma MLP: ``down(gelu_tanh(gate(x)) * up(x))``, no biases."""

    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        self.gate_proj = nn.Linear(dim, hidden, bias=False)
        self.up_proj = nn.Linear(dim, hidden, bias=False)
        self.down_proj = nn.Linear(hidden, dim, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.down_proj(F.gelu(self.gate_proj(x), approximate="tanh") * self.up_proj(x))


class GemmaAttentionProj(nn.Module):
    """A mixture's attention projections (the attention itself is joint: :func:`joint_attention`)."""

    def __init__(self, dim: int, n_heads: int, n_kv_heads: int, head_dim: int) -> None:
        super().__init__()
        self.n_heads, self.n_kv_heads, self.head_dim = n_heads, n_kv_heads, head_dim
        self.q_proj = nn.Linear(dim, n_heads * head_dim, bias=False)
        self.k_proj = nn.Linear(dim, n_kv_heads * head_dim, bias=False)
        self.v_proj = nn.Linear(dim, n_kv_heads * head_dim, bias=False)
        self.o_proj = nn.Linear(n_heads * head_dim, dim, bias=False)

    def _heads(self, x: torch.Tensor, n: int) -> torch.Tensor:
        b, length, _ = x.shape
        return x.view(b, length, n, self.head_dim).transpose(1, 2)  # (B, n, L, hd)

    def q(self, h: torch.Tensor) -> torch.Tensor:
        return self._heads(self.q_proj(h), self.n_heads)

    def kv(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self._heads(self.k_proj(h), self.n_kv_heads), self._heads(self.v_proj(h), self.n_kv_heads)


class GemmaLayer(nn.Module):
    def __init__(self, dim: int, mlp: int, n_heads: int, n_kv_heads: int, head_dim: int, eps: float) -> None:
        super().__init__()
        self.input_layernorm = GemmaRMSNorm(dim, eps)
        self.self_attn = GemmaAttentionProj(dim, n_heads, n_kv_heads, head_dim)
        self.post_attention_layernorm = GemmaRMSNorm(dim, eps)
        self.mlp = GeGLU(dim, mlp)


class Mixture(nn.Module):
    """One mixture's stack of Gemma layers (+ ``embed_tokens`` for the vlm, + final ``norm`` for experts)."""

    def __init__(self, dim: int, mlp: int, cfg, rope_theta: float, vocab_size: int | None = None,
                 final_norm: bool = False) -> None:
        super().__init__()
        self.dim, self.rope_theta = dim, rope_theta
        if vocab_size is not None:
            self.embed_tokens = nn.Embedding(vocab_size, dim)
            nn.init.normal_(self.embed_tokens.weight, std=0.02)
        self.layers = nn.ModuleList(
            GemmaLayer(dim, mlp, cfg.n_heads, cfg.n_kv_heads, cfg.head_dim, cfg.rms_norm_eps)
            for _ in range(cfg.n_layers))
        if final_norm:
            self.norm = GemmaRMSNorm(dim, cfg.rms_norm_eps)

    @property
    def normalizer(self) -> float:
        """Input scale ``sqrt(hidden size)`` (Gemma / PaliGemma / official)."""
        return math.sqrt(self.dim)

    def layer(self, i: int) -> GemmaLayer:
        """Layer ``i`` of the stack (``layers`` holds only GemmaLayers; nn.ModuleList is not generic)."""
        return cast(GemmaLayer, self.layers[i])


# --- functional pieces ---------------------------------------------------------------------------------------
def rotate_half(x: torch.Tensor) -> torch.Tensor:
    half = x.shape[-1] // 2
    return torch.cat((-x[..., half:], x[..., :half]), dim=-1)


def apply_rope(x: torch.Tensor, pos: torch.Tensor, theta: float) -> torch.Tensor:
    """Rotary embedding (HF Gemma's rotate-half layout). ``x`` (B, heads, L, hd); ``pos`` (L,) or (B, L)."""
    hd = x.shape[-1]
    inv_freq = 1.0 / (theta ** (torch.arange(0, hd, 2, device=x.device, dtype=torch.float32) / hd))
    freqs = pos.to(device=x.device, dtype=torch.float32)[..., None] * inv_freq  # (..., L, hd/2)
    emb = torch.cat((freqs, freqs), dim=-1)
    if emb.dim() == 3:  # (B, L, hd) -> (B, 1, L, hd)
        emb = emb[:, None]
    cos, sin = emb.cos(), emb.sin()
    xf = x.float()
    return (xf * cos + rotate_half(xf) * sin).to(x.dtype)


def joint_attention(q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, allowed: torch.Tensor,
                    softcap: float | None) -> torch.Tensor:
    """Soft-capped MQA/GQA attention.

    Args:
        q: (B, n_heads, Lq, hd); k, v: (B, n_kv_heads, Lk, hd); allowed: (B, Lq, Lk) bool.
    Returns:
        (B, Lq, n_heads * hd).
    """
    b, nh, lq, hd = q.shape
    groups = nh // k.shape[1]
    if groups > 1:
        k = k.repeat_interleave(groups, dim=1)
        v = v.repeat_interleave(groups, dim=1)
    scores = torch.matmul(q, k.transpose(-1, -2)) * (hd ** -0.5)
    if softcap:
        scores = torch.tanh(scores / softcap) * softcap
    mask = torch.zeros(allowed.shape, dtype=scores.dtype, device=scores.device)
    mask = mask.masked_fill(~allowed, torch.finfo(scores.dtype).min)
    scores = scores + mask[:, None]
    probs = torch.softmax(scores, dim=-1, dtype=torch.float32).to(v.dtype)
    out = torch.matmul(probs, v)  # (B, nh, Lq, hd)
    return out.transpose(1, 2).reshape(b, lq, nh * hd)


def position_ids(num_point_tokens: int, num_text_tokens: int, num_proprio: int = 1,
                 num_actions: int = 0) -> dict[str, torch.Tensor]:
    """Official position ids (§4.1, ``pcd_pos_embed: False``), independent of padding.

    vlm: point token 0 -> 1, the other point tokens -> 2, text tokens 3, 4, ... (padding included);
    proprio: 1, 2, ...; actions continue after proprio within the expert (2 .. H + 1 with one proprio token).
    """
    p, t = num_point_tokens, num_text_tokens
    vlm = [1] * min(p, 1) + [2] * max(p - 1, 0) + list(range(3, 3 + t))
    proprio = list(range(1, 1 + num_proprio))
    action = list(range(1 + num_proprio, 1 + num_proprio + num_actions))
    return {"vlm": torch.tensor(vlm, dtype=torch.long), "proprio": torch.tensor(proprio, dtype=torch.long),
            "action": torch.tensor(action, dtype=torch.long)}


def block_attention_mask(vlm_valid: torch.Tensor, num_proprio: int, num_actions: int) -> torch.Tensor:
    """Official block mask (§4.1) as booleans (True = may attend), (B, L, L) over [vlm | proprio | actions].

    Keys: valid vlm tokens are visible to everyone; padded vlm tokens to no one; proprio tokens to proprio and
    actions; action tokens to actions only (bidirectional inside the chunk). Padded vlm *queries* see the valid
    vlm tokens like any vlm query (their outputs are never used; this keeps every softmax row well defined).
    """
    b, lv = vlm_valid.shape
    lp, la = num_proprio, num_actions
    block = torch.cat([torch.zeros(lv, dtype=torch.long), torch.ones(lp, dtype=torch.long),
                       torch.full((la,), 2, dtype=torch.long)]).to(vlm_valid.device)
    key_ok = torch.cat([vlm_valid.bool(), torch.ones(b, lp + la, dtype=torch.bool, device=vlm_valid.device)], 1)
    allowed = block[None, :, None] >= block[None, None, :]  # query block >= key block
    return allowed & key_ok[:, None, :]


# --- the mixture of transformers ---------------------------------------------------------------------------------
class MixtureOfTransformers(nn.Module):
    """vlm + proprio + action mixtures with joint attention (see the module docstring)."""

    def __init__(self, cfg, mixtures: Sequence[str] = MIXTURES) -> None:
        """``mixtures``: the subset of :data:`MIXTURES` to build (pi0 has no proprio mixture: its state token
        runs through the action expert's weights, as the first token of the ``action`` input)."""
        super().__init__()
        unknown = [n for n in mixtures if n not in MIXTURES]
        if unknown:
            raise ValueError(f"mixture of transformers: unknown mixtures {unknown}; valid: {', '.join(MIXTURES)}")
        self.cfg = cfg
        self.names = tuple(n for n in MIXTURES if n in mixtures)
        self.n_layers = cfg.n_layers
        self.softcap = cfg.attn_logit_softcap
        if "vlm" in self.names:
            self.vlm = Mixture(cfg.vlm_width, cfg.vlm_mlp, cfg, cfg.rope_theta_vlm, vocab_size=cfg.vocab_size)
        for n in ("proprio", "action"):
            if n in self.names:
                setattr(self, n, Mixture(cfg.expert_width, cfg.expert_mlp, cfg, cfg.rope_theta_expert,
                                         final_norm=True))

    def mixture(self, name: str) -> Mixture:
        return getattr(self, name)

    def forward(self, embeds: Mapping[str, torch.Tensor], positions: Mapping[str, torch.Tensor],
                allowed: torch.Tensor, outputs: Sequence[str] = ("action",), cache: KVCache | None = None,
                return_cache: bool = False):
        """Run the active mixtures (the keys of ``embeds``, in vlm/proprio/action order).

        Args:
            embeds: name -> (B, L_name, width) inputs, already multiplied by ``sqrt(width)``.
            positions: name -> (L_name,) or (B, L_name) position ids.
            allowed: (B, L_active, L_cache + L_active) bool mask; rows = active tokens, columns = cached
                tokens then active tokens (slice of :func:`block_attention_mask`).
            outputs: mixtures whose final hidden states are returned (expert ones after the final ``norm``).
                The last layer computes queries and the post-attention part only for these.
            cache: per-layer (K, V) of a prefix (from ``return_cache=True``).
            return_cache: also return this call's per-layer (K, V) (cached K/V included).
        Returns:
            dict name -> (B, L_name, width) for ``outputs``, and the cache when ``return_cache``.
        """
        active = [n for n in MIXTURES if n in embeds]
        hidden = {n: embeds[n] for n in active}
        lens = [hidden[n].shape[1] for n in active]
        starts = dict(zip(active, [sum(lens[:i]) for i in range(len(lens))], strict=True))
        new_cache: KVCache = []
        for i in range(self.n_layers):
            last = i == self.n_layers - 1
            need_q = [n for n in active if not last or n in outputs]
            ks, vs, qs = [], [], []
            for n in active:
                mix = self.mixture(n)
                layer = mix.layer(i)
                h = layer.input_layernorm(hidden[n])
                pos = positions[n]
                k, v = layer.self_attn.kv(h)
                ks.append(apply_rope(k, pos, mix.rope_theta))
                vs.append(v)
                if n in need_q:
                    qs.append(apply_rope(layer.self_attn.q(h), pos, mix.rope_theta))
            k_all, v_all = torch.cat(ks, 2), torch.cat(vs, 2)
            if cache is not None:
                k_all = torch.cat([cache[i][0], k_all], 2)
                v_all = torch.cat([cache[i][1], v_all], 2)
            if return_cache:
                new_cache.append((k_all, v_all))
            if not need_q:
                continue
            rows = torch.cat([torch.arange(starts[n], starts[n] + hidden[n].shape[1], device=allowed.device)
                              for n in need_q])
            att = joint_attention(torch.cat(qs, 2), k_all, v_all, allowed[:, rows], self.softcap)
            off = 0
            for n in need_q:
                ln = hidden[n].shape[1]
                layer = self.mixture(n).layer(i)
                x = hidden[n] + layer.self_attn.o_proj(att[:, off:off + ln])
                hidden[n] = x + layer.mlp(layer.post_attention_layernorm(x))
                off += ln
        out = {}
        for n in outputs:
            mix = self.mixture(n)
            out[n] = mix.norm(hidden[n]) if hasattr(mix, "norm") else hidden[n]
        return (out, new_cache) if return_cache else out

    def unused_parameter_names(self, outputs: Sequence[str] = ("action",)) -> list[str]:
        """Parameters that receive no gradient when only ``outputs`` are used (last-layer queries and
        post-attention parts of the other mixtures, their final norms): candidates for freezing under DDP."""
        last = self.n_layers - 1
        names = []
        for n in self.names:
            if n in outputs:
                continue
            pre = f"{n}.layers.{last}."
            for p in ("self_attn.q_proj.", "self_attn.o_proj.", "post_attention_layernorm.", "mlp."):
                names += [k for k, _ in self.named_parameters() if k.startswith(pre + p)]
            names += [k for k, _ in self.named_parameters() if k.startswith(f"{n}.norm.")]
        return names
