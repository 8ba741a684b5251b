"""UniDex-VLA configuration: every dimension and hyper-parameter of the official model, with named presets.

Pure Python (no torch): ``unidex list-policies`` reads presets and parameter counts from here.

Fields left ``None`` take the value of the chosen ``preset`` in :meth:`UniDexVLAConfig.__post_init__`;
a value given explicitly always wins (so ``lerobot-train --policy.preset=small --policy.pc_depth=4``
works). The official dimensions (``paper``) are those of ../shared/docs/research/official_unidex.md §4:

- Uni3D point encoder (``pc_*``): FPS to ``pc_groups`` centres, kNN ``pc_group_size``, a PointNet
  patch encoder on ``[xyz - centre, rgb]``, a centre-position MLP, a CLS token, EVA/ViT blocks
  (timm's ``EvaBlock``); ``pc_variant`` names the official widths (ti/s/b/l/g), ``paper`` = Uni3D-L.
  The official code drops the last group by accident (it keeps 512 of the 513 tokens); we keep all
  ``pc_groups + 1`` tokens unless ``pc_drop_last_group`` reproduces the official behaviour.
- Backbone: a mixture of transformers (vlm, proprio and action experts with their own weights, joint
  attention with the official block mask), Gemma-style RMSNorm ``(1 + w)``, GeGLU MLP, MQA
  (``n_heads`` query heads, ``n_kv_heads`` key/value heads), ``head_dim``, tanh logit soft-cap, RoPE
  with ``rope_theta_vlm`` for the vlm and ``rope_theta_expert`` for the experts.
- Flow matching: ``t ~ U(0, 1)``, ``sigma_min`` 1e-3, ``num_inference_steps`` forward-Euler steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from unidex_core.policy.config import FROM_PRESET, RecipeConfig

__all__ = ["PromptFlowConfig", "UniDexVLAConfig", "PRESETS", "PC_VARIANTS", "RECIPES", "param_counts",
           "gemma_layer_params", "prompt_flow_params"]

# Uni3D's point-encoder widths by name, from timm's EVA-02 / EVA configs the official code instantiates
# (``eva02_{tiny,small}_patch14_224``, ``eva02_{base,large}_patch14_448``, ``eva_giant_patch14_560``).
# ``pc_qkv_fused``: timm builds ti, s and g with one fused ``attn.qkv`` (+ ``q_bias``/``v_bias``), b and l with
# separate ``attn.{q,k,v}_proj``: the same parameter count, different checkpoint keys.
PC_VARIANTS: dict[str, dict[str, Any]] = {
    "ti": dict(pc_width=192, pc_depth=12, pc_heads=3, pc_mlp_ratio=4 * 2 / 3, pc_swiglu=True, pc_scale_mlp=False,
               pc_qkv_fused=True),
    "s": dict(pc_width=384, pc_depth=12, pc_heads=6, pc_mlp_ratio=4 * 2 / 3, pc_swiglu=True, pc_scale_mlp=False,
              pc_qkv_fused=True),
    "b": dict(pc_width=768, pc_depth=12, pc_heads=12, pc_mlp_ratio=4 * 2 / 3, pc_swiglu=True, pc_scale_mlp=True,
              pc_qkv_fused=False),
    "l": dict(pc_width=1024, pc_depth=24, pc_heads=16, pc_mlp_ratio=4 * 2 / 3, pc_swiglu=True, pc_scale_mlp=True,
              pc_qkv_fused=False),
    "g": dict(pc_width=1408, pc_depth=40, pc_heads=16, pc_mlp_ratio=6144 / 1408, pc_swiglu=False, pc_scale_mlp=False,
              pc_qkv_fused=True),
}

# Training recipes (official_unidex.md §4.5). ``warmup_steps`` / ``decay_steps`` are clipped to the run's steps.
RECIPES: dict[str, dict[str, Any]] = {
    "pretrain": dict(lr=1e-4, betas=(0.9, 0.95), eps=1e-8, weight_decay=1e-10, warmup_steps=2000,
                     decay_steps=200_000, decay_lr_ratio=0.1, schedule="cosine"),
    "posttrain": dict(lr=2.5e-5, betas=(0.9, 0.95), eps=1e-8, weight_decay=1e-10, warmup_steps=0,
                      decay_steps=0, decay_lr_ratio=1.0, schedule="constant"),
    # short CPU runs: AdamW ~1e-3, warm-up at most 5 % of the steps (fraction), cosine to the end
    "short": dict(lr=1e-3, betas=(0.9, 0.95), eps=1e-8, weight_decay=1e-10, warmup_steps=0.05,
                  decay_steps=1.0, decay_lr_ratio=0.05, schedule="cosine"),
}

_PAPER: dict[str, Any] = dict(
    pc_variant="l", pc_groups=512, pc_group_size=64, pc_encoder_dim=512, pc_patch_widths=(128, 256, 512),
    **PC_VARIANTS["l"],
    vlm_width=2048, vlm_mlp=16384, vocab_size=257216, image_token_id=257152, n_layers=18, n_heads=8,
    n_kv_heads=1, head_dim=256, expert_width=1024, expert_mlp=4096, max_text_tokens=28,
    recipe="pretrain",
)

PRESETS: dict[str, dict[str, Any]] = {
    # tests and the CPU; no external file (the tokenizer ships in the package)
    "tiny": dict(
        pc_variant="custom", pc_groups=32, pc_group_size=16, pc_encoder_dim=64, pc_patch_widths=(32, 64, 128),
        pc_width=64, pc_depth=2,
        pc_heads=2, pc_mlp_ratio=2.0, pc_swiglu=True, pc_scale_mlp=True, pc_qkv_fused=False,
        vlm_width=64, vlm_mlp=128, vocab_size=1025, image_token_id=1024, n_layers=2, n_heads=2, n_kv_heads=1,
        head_dim=32, expert_width=64, expert_mlp=128, max_text_tokens=24, recipe="short",
    ),
    # tens of millions of parameters, file-free
    "small": dict(
        pc_variant="ti", pc_groups=128, pc_group_size=32, pc_encoder_dim=256, pc_patch_widths=(128, 256, 512),
        **PC_VARIANTS["ti"],
        vlm_width=384, vlm_mlp=1536, vocab_size=1025, image_token_id=1024, n_layers=6, n_heads=4, n_kv_heads=1,
        head_dim=64, expert_width=256, expert_mlp=1024, max_text_tokens=24, recipe="short",
    ),
    # the official dimensions: Uni3D-L + PaliGemma's Gemma-2B + two 1024-wide experts
    "paper": _PAPER,
}


@dataclass
class PromptFlowConfig(RecipeConfig):
    """What UniDex-VLA's and π0's configs share (the configs of a
    :class:`~unidex_policies.unidex_vla.policy.PromptFlowPolicy`): the mixture of transformers (:mod:`.mot`: the
    ``vlm`` over ``[observation tokens | text tokens]`` and the action expert(s)), the FAAS action and state, the
    flow-matching steps and the prompt tokenizer. The subclass adds its observation encoder and the rest of its flow
    matching, and may change a default (``rope_theta_expert``, ``attn_logit_softcap``, ``time_max_period``)."""

    # --- backbone: mixture of transformers
    vlm_width: int = FROM_PRESET
    vlm_mlp: int = FROM_PRESET
    vocab_size: int = FROM_PRESET
    n_layers: int = FROM_PRESET
    n_heads: int = FROM_PRESET
    n_kv_heads: int = FROM_PRESET
    head_dim: int = FROM_PRESET
    expert_width: int = FROM_PRESET
    expert_mlp: int = FROM_PRESET
    max_text_tokens: int = FROM_PRESET
    """Text tokens after the observation tokens (``<bos>`` + prompt + ``"\\n"``, right-padded; UniDex-VLA official
    540 - 512 = 28, π0 48)."""
    rope_theta_vlm: float = 10_000.0
    rope_theta_expert: float = 100.0
    attn_logit_softcap: float | None = 50.0
    """Tanh soft-cap of the attention logits (``None``: none, as Gemma 1 and π0)."""
    rms_norm_eps: float = 1e-6

    # --- action / state (FAAS)
    action_dim: int = 82
    state_dim: int = 82
    chunk_size: int = 30
    n_obs_steps: int = 1

    # --- flow matching
    num_inference_steps: int = 10
    """Forward-Euler steps of the sampler."""
    time_max_period: float = 100.0
    """Longest period of the sine-cosine time embedding."""

    # --- tokenizer: a local path only (nothing is downloaded)
    tokenizer_path: str | None = None
    """A sentencepiece ``tokenizer.model`` (PaliGemma's, or a folder holding one); ``None`` = the tiny tokenizer
    shipped with UniDex-VLA (1024 pieces)."""

    def checks(self) -> list[tuple[bool, str]]:
        return [(self.n_heads % self.n_kv_heads == 0, "n_heads must be a multiple of n_kv_heads")]


@dataclass
class UniDexVLAConfig(PromptFlowConfig):
    """All UniDex-VLA settings. ``None`` = the preset's value (see the module docstring); the preset, recipe and
    data fields are :class:`~unidex_core.policy.config.RecipeConfig`'s, the backbone's, action's, state's and
    tokenizer's :class:`PromptFlowConfig`'s."""

    policy_name: ClassVar[str] = "unidex-vla"
    lerobot_type: ClassVar[str] = "unidex_vla"
    inputs: ClassVar[tuple[str, ...]] = ("pointcloud", "state", "language")
    PRESETS: ClassVar[dict[str, dict[str, Any]]] = PRESETS
    RECIPES: ClassVar[dict[str, dict[str, Any]]] = RECIPES
    TUPLE_FIELDS: ClassVar[tuple[str, ...]] = ("pc_patch_widths",)

    # --- Uni3D point encoder
    pc_variant: str = FROM_PRESET
    pc_groups: int = FROM_PRESET
    pc_group_size: int = FROM_PRESET
    pc_encoder_dim: int = FROM_PRESET
    pc_patch_widths: tuple[int, int, int] = FROM_PRESET
    """Widths ``(c1, c2, c3)`` of the PointNet patch encoder's convolutions (official ``(128, 256, 512)``)."""
    pc_width: int = FROM_PRESET
    pc_depth: int = FROM_PRESET
    pc_heads: int = FROM_PRESET
    pc_mlp_ratio: float = FROM_PRESET
    pc_swiglu: bool = FROM_PRESET
    pc_scale_mlp: bool = FROM_PRESET
    pc_qkv_fused: bool = FROM_PRESET
    """One fused ``attn.qkv`` projection (timm's ti/s/g) or separate q/k/v projections (b/l): the checkpoint key
    layout."""
    pc_use_rgb: bool = True
    pc_drop_last_group: bool = False
    """Reproduce the official encoder's accidental drop of the last group token (official: True)."""

    image_token_id: int = FROM_PRESET
    """Token id of the point-cloud placeholder (PaliGemma's ``<image>``, 257152)."""

    # --- flow matching
    flow_sigma_min: float = 1e-3
    final_action_clip: float = 100.0

    # --- weights: local paths only (nothing is downloaded)
    uni3d_checkpoint: str | None = None
    """A Uni3D checkpoint with ``point_encoder.*`` (or already stripped) keys, e.g. ``model-l.pt``."""
    paligemma_path: str | None = None
    """A folder with PaliGemma's Hugging Face safetensors (``model*.safetensors``) and its tokenizer."""

    def preset_values(self) -> dict[str, Any]:
        values = dict(PRESETS[self.preset])
        variant = self.pc_variant or values.get("pc_variant")
        if variant in PC_VARIANTS:
            values.update(PC_VARIANTS[variant])
        elif variant not in (None, "custom"):
            raise ValueError(f"unidex-vla: unknown pc_variant '{variant}'; valid: {', '.join(PC_VARIANTS)}, custom")
        return values

    @property
    def num_point_tokens(self) -> int:
        """Point tokens in the prefix: CLS + one per group (minus one with ``pc_drop_last_group``)."""
        return self.pc_groups + 1 - int(self.pc_drop_last_group)

    @property
    def prefix_len(self) -> int:
        return self.num_point_tokens + self.max_text_tokens


# --- parameter counts (pure arithmetic; tests compare them with the built models) -----------------
def _linear(i: int, o: int, bias: bool = True) -> int:
    return i * o + (o if bias else 0)


def gemma_layer_params(d: int, mlp: int, c: PromptFlowConfig) -> int:
    """A Gemma layer of width ``d`` and MLP ``mlp`` with ``c``'s attention sizes."""
    q = d * c.n_heads * c.head_dim
    kv = 2 * d * c.n_kv_heads * c.head_dim
    o = c.n_heads * c.head_dim * d
    return q + kv + o + 3 * d * mlp + 2 * d  # q, k, v, o (no biases), gate/up/down, two RMSNorms


def prompt_flow_params(c: PromptFlowConfig) -> dict[str, int]:
    """Parameters of the parts UniDex-VLA and π0 share: ``vlm`` = token embedding + ``n_layers`` Gemma layers (no
    final norm: its outputs are never read); ``expert`` (each expert) = ``n_layers`` Gemma layers + a final RMSNorm;
    ``heads`` = the state projection, the action input projection, the time MLP (``2w -> w``, ``w -> w``: π0's
    ``action_time_mlp_in``/``_out``) and the action output projection."""
    vlm = c.vocab_size * c.vlm_width + c.n_layers * gemma_layer_params(c.vlm_width, c.vlm_mlp, c)
    expert = c.n_layers * gemma_layer_params(c.expert_width, c.expert_mlp, c) + c.expert_width
    w = c.expert_width
    heads = (_linear(c.state_dim, w) + _linear(c.action_dim, w) + _linear(2 * w, w) + _linear(w, w)
             + _linear(w, c.action_dim))
    return {"vlm": vlm, "expert": expert, "heads": heads}


def _eva_block(c: UniDexVLAConfig) -> int:
    d = c.pc_width
    h = int(d * c.pc_mlp_ratio)
    attn = _linear(d, d) + _linear(d, d, bias=False) + _linear(d, d) + _linear(d, d)  # q(+bias) k v(+bias) proj
    if c.pc_swiglu:
        mlp = 2 * _linear(d, h) + (2 * h if c.pc_scale_mlp else 0) + _linear(h, d)
    else:
        mlp = _linear(d, h) + (2 * h if c.pc_scale_mlp else 0) + _linear(h, d)
    return 2 * d + attn + 2 * d + mlp  # norm1, attn, norm2, mlp


def param_counts(c: UniDexVLAConfig) -> dict[str, int]:
    """Trainable-or-frozen parameters of each part of the model built from ``c`` (BatchNorm buffers excluded).

    Formula (docs/policies.md): Uni3D = PointNet patch encoder + ``encoder2trans`` + CLS token and position +
    centre MLP + ``pc_depth`` EVA blocks; projector = Linear(pc_width -> vlm_width); vlm = token embedding
    + ``n_layers`` Gemma layers (no final norm); each expert = ``n_layers`` Gemma layers + a final RMSNorm;
    heads = proprio encoder, action encoder (pi0 style, time-conditioned) and action decoder.
    """
    cin = 6 if c.pc_use_rgb else 3
    e = c.pc_encoder_dim
    c1, c2, c3 = c.pc_patch_widths
    patch = _linear(cin, c1) + 2 * c1 + _linear(c1, c2) + _linear(2 * c2, c3) + 2 * c3 + _linear(c3, e)
    uni3d = (patch + _linear(e, c.pc_width) + 2 * c.pc_width + _linear(3, 128) + _linear(128, c.pc_width)
             + c.pc_depth * _eva_block(c))
    projector = _linear(c.pc_width, c.vlm_width)
    shared = prompt_flow_params(c)
    vlm, expert, heads = shared["vlm"], shared["expert"], shared["heads"]
    out = {"uni3d": uni3d, "projector": projector, "vlm": vlm, "proprio_expert": expert, "action_expert": expert,
           "heads": heads}
    out["backbone"] = vlm + 2 * expert
    out["total"] = uni3d + projector + vlm + 2 * expert + heads
    return out
