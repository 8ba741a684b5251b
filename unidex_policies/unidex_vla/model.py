"""UniDex-VLA model: Uni3D point tokens + text -> mixture of transformers -> flow-matching action chunk.

Sequence (official_unidex.md §4.1): ``[num_point_tokens point tokens | max_text_tokens text tokens |
1 proprio token | chunk_size action tokens]``. Point features are projected to the vlm width, divided by
``sqrt(vlm_width)`` and put in front of the text embeddings; each mixture's input is then multiplied by
``sqrt(its hidden size)`` (PaliGemma / official, §4.2 end). All tensors given to this module are already
normalised (state, actions); see :mod:`.flow` for the flow-matching conventions.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from unidex_core.policy.batch import masked_mean

from .flow import (
    euler_integrate,
    flow_interpolate,
    flow_target,
    sample_time,
    sampling_start,
    sinusoidal_time_embedding,
)
from .mot import MixtureOfTransformers, block_attention_mask, position_ids

__all__ = ["UniDexVLAModel", "ActionEncoder"]


class ActionEncoder(nn.Module):
    """pi0-style time-conditioned action encoder (§4.3): ``W3(SiLU(W2([time_emb(t), W1 a])))``."""

    def __init__(self, action_dim: int, width: int, time_max_period: float) -> None:
        super().__init__()
        self.width, self.time_max_period = width, time_max_period
        self.linear_1 = nn.Linear(action_dim, width)
        self.linear_2 = nn.Linear(2 * width, width)
        self.nonlinearity = nn.SiLU()
        self.linear_3 = nn.Linear(width, width)

    def forward(self, actions: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """actions (B, H, action_dim), t (B,) in [0, 1] -> (B, H, width)."""
        a = self.linear_1(actions)
        te = sinusoidal_time_embedding(t, self.width, self.time_max_period).to(a.dtype)
        te = te[:, None].expand(-1, a.shape[1], -1)
        return self.linear_3(self.nonlinearity(self.linear_2(torch.cat([te, a], dim=-1))))


class UniDexVLAModel(nn.Module):
    """The UniDex-VLA network (see the module docstring); dimensions from :class:`UniDexVLAConfig`.

    Args:
        cfg: the configuration.
        point_encoder: optional replacement of the Uni3D encoder (any module mapping (B, N, 6) to
            (B, cfg.num_point_tokens, cfg.pc_width)); ``None`` builds :class:`uni3d.Uni3DEncoder`.
    """

    def __init__(self, cfg, point_encoder: nn.Module | None = None) -> None:
        super().__init__()
        self.cfg = cfg
        if point_encoder is None:
            from .uni3d import Uni3DEncoder

            point_encoder = Uni3DEncoder(cfg)
        self.point_encoder = point_encoder
        self.projector = nn.Linear(cfg.pc_width, cfg.vlm_width, bias=True)
        self.mot = MixtureOfTransformers(cfg)
        w = cfg.expert_width
        self.proprio_encoder = nn.Linear(cfg.state_dim, w)
        self.action_encoder = ActionEncoder(cfg.action_dim, w, cfg.time_max_period)
        self.action_decoder = nn.Linear(w, cfg.action_dim)

    # --- sequence pieces ------------------------------------------------------------------------------------
    def _positions(self, device) -> dict[str, torch.Tensor]:
        c = self.cfg
        pos = position_ids(c.num_point_tokens, c.max_text_tokens, 1, c.chunk_size)
        return {k: v.to(device) for k, v in pos.items()}

    def _mask(self, text_mask: torch.Tensor) -> torch.Tensor:
        b = text_mask.shape[0]
        pts = torch.ones(b, self.cfg.num_point_tokens, dtype=torch.bool, device=text_mask.device)
        return block_attention_mask(torch.cat([pts, text_mask.bool()], 1), 1, self.cfg.chunk_size)

    def _prefix_embeds(self, points: torch.Tensor, text_ids: torch.Tensor, state: torch.Tensor) -> dict:
        c = self.cfg
        if text_ids.shape[1] != c.max_text_tokens:
            raise ValueError(f"unidex-vla: text_ids has {text_ids.shape[1]} tokens, config max_text_tokens "
                             f"is {c.max_text_tokens}")
        feats = self.point_encoder(points)
        if feats.shape[1] != c.num_point_tokens:
            raise ValueError(f"unidex-vla: point encoder gave {feats.shape[1]} tokens, expected "
                             f"{c.num_point_tokens}")
        vlm, pro = self.mot.mixture("vlm"), self.mot.mixture("proprio")
        pc = self.projector(feats) / math.sqrt(c.vlm_width)
        txt = vlm.embed_tokens(text_ids)
        x_vlm = torch.cat([pc.to(txt.dtype), txt], 1) * vlm.normalizer
        x_pro = self.proprio_encoder(state)[:, None] * pro.normalizer
        return {"vlm": x_vlm, "proprio": x_pro}

    def _action_embeds(self, x_t: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        return self.action_encoder(x_t, t) * self.mot.mixture("action").normalizer

    def velocity(self, prefix: dict, x_t: torch.Tensor, t: torch.Tensor, allowed: torch.Tensor,
                 positions: dict) -> torch.Tensor:
        """Full-sequence velocity ``v(x_t, t)`` (B, H, action_dim) given prefix embeddings."""
        embeds = dict(prefix, action=self._action_embeds(x_t, t))
        out = self.mot(embeds, positions, allowed, outputs=("action",))
        return self.action_decoder(out["action"])

    # --- training ---------------------------------------------------------------------------------------------
    def loss(self, points: torch.Tensor, text_ids: torch.Tensor, text_mask: torch.Tensor, state: torch.Tensor,
             actions: torch.Tensor, loss_mask: torch.Tensor | None = None, noise: torch.Tensor | None = None,
             time: torch.Tensor | None = None) -> torch.Tensor:
        """Flow-matching loss.

        Args:
            points: (B, N, 6) xyz + rgb; text_ids (B, T) long and text_mask (B, T) bool, T = max_text_tokens;
            state: (B, state_dim); actions: (B, H, action_dim) normalised, H = chunk_size;
            loss_mask: (B, H, action_dim) bool (True = counted) or None (plain mean: the official loss);
            noise: (B, H, action_dim) x0, default N(0, I); time: (B,) t, default U(0, 1).
        Returns:
            scalar: mean of ``(v - u)^2`` over the entries where ``loss_mask`` is True.
        """
        b = actions.shape[0]
        sigma = self.cfg.flow_sigma_min
        x0 = torch.randn_like(actions) if noise is None else noise
        t = sample_time(b, actions.device, actions.dtype) if time is None else time
        x_t = flow_interpolate(x0, actions, t, sigma)
        u = flow_target(x0, actions, sigma)
        v = self.velocity(self._prefix_embeds(points, text_ids, state), x_t, t, self._mask(text_mask),
                          self._positions(actions.device))
        return masked_mean((v - u).pow(2), loss_mask)

    # --- inference --------------------------------------------------------------------------------------------
    @torch.no_grad()
    def sample_actions(self, points: torch.Tensor, text_ids: torch.Tensor, text_mask: torch.Tensor,
                       state: torch.Tensor, noise: torch.Tensor | None = None, num_steps: int | None = None,
                       use_kv_cache: bool = True, generator: torch.Generator | None = None,
                       prev_chunk: torch.Tensor | None = None, delay=0, execution_horizon=None,
                       beta: float = 5.0) -> torch.Tensor:
        """Sample a normalised action chunk (B, H, action_dim) by forward Euler (``num_steps``, default config).

        Args:
            points, text_ids, text_mask, state: as in :meth:`loss`.
            noise: (B, H, action_dim) x0, default ``randn`` with ``generator``.
            use_kv_cache: prefill vlm + proprio once and run only the action mixture per step (exact);
                False recomputes the whole sequence every step (the reference).
            prev_chunk: (B, H, action_dim) previous chunk aligned to this chunk's time steps (entry i = the
                previous plan for step i of the new chunk) -> real-time chunking (guided inference) with
                ``delay`` (int or (B,) tensor) and ``execution_horizon`` (required then), guidance cap ``beta``.
        """
        c = self.cfg
        b, h = state.shape[0], c.chunk_size
        steps = num_steps or c.num_inference_steps
        dev = state.device
        noise, weights = sampling_start("unidex-vla", (b, h, c.action_dim), state, noise, generator, prev_chunk,
                                        delay, execution_horizon)
        prefix = self._prefix_embeds(points, text_ids, state)
        allowed = self._mask(text_mask)
        pos = self._positions(dev)
        if use_kv_cache:
            lp = prefix["vlm"].shape[1] + 1
            _, cache = self.mot(prefix, pos, allowed[:, :lp, :lp], outputs=(), return_cache=True)
            rows = allowed[:, lp:, :]

            def vel(x, t):
                out = self.mot({"action": self._action_embeds(x, t)}, pos, rows, outputs=("action",), cache=cache)
                return self.action_decoder(out["action"])
        else:
            def vel(x, t):
                return self.velocity(prefix, x, t, allowed, pos)

        return euler_integrate(vel, noise, steps, clip=c.final_action_clip, prev_chunk=prev_chunk,
                               weights=weights, beta=beta)

    # --- weights ------------------------------------------------------------------------------------------------
    def load_pretrained(self) -> dict:
        """Load ``cfg.uni3d_checkpoint`` into the point encoder and ``cfg.paligemma_path`` into ``mot.vlm``.

        Returns:
            ``{"uni3d": report, "paligemma": report}`` for the paths that are set.
        Raises:
            CheckpointError: a file is missing or does not match the model.
        """
        out = {}
        if self.cfg.uni3d_checkpoint:
            from .uni3d import Uni3DEncoder, load_uni3d_weights

            if not isinstance(self.point_encoder, Uni3DEncoder):
                raise TypeError(f"unidex-vla: uni3d_checkpoint loads into the Uni3D point encoder, not into "
                                f"{type(self.point_encoder).__name__}")
            out["uni3d"] = load_uni3d_weights(self.point_encoder, self.cfg.uni3d_checkpoint)
        if self.cfg.paligemma_path:
            from .paligemma import load_paligemma_weights

            out["paligemma"] = load_paligemma_weights(self.mot.vlm, self.cfg.paligemma_path)
        return out

    def freeze_official(self) -> list[str]:
        """Freeze what the official recipe freezes (§4.3); returns the frozen parameter names.

        The vlm token embedding, and in the vlm's LAST layer the "unused" post-attention parts: ``o_proj``,
        ``v_proj``, the MLP and ``post_attention_layernorm``. Note (§4.3): the last-layer vlm ``v_proj`` (and
        ``k_proj``) still feed the proprio/action attention, so freezing ``v_proj`` is the official choice (or
        oversight), reproduced here; the last-layer vlm ``q_proj`` is genuinely unused but left trainable, as
        officially (see ``mot.unused_parameter_names()`` for every parameter without a gradient).
        """
        last = self.cfg.n_layers - 1
        prefixes = ["mot.vlm.embed_tokens."] + [
            f"mot.vlm.layers.{last}.{p}." for p in
            ("self_attn.o_proj", "self_attn.v_proj", "mlp", "post_attention_layernorm")]
        frozen = []
        for name, p in self.named_parameters():
            if any(name.startswith(pre) for pre in prefixes):
                p.requires_grad_(False)
                frozen.append(name)
        return frozen
