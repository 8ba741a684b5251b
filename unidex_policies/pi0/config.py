"""π0 configuration: the dimensions and hyper-parameters of π0 (Black et al. 2024) on UniDex's FAAS data.

Pure Python (no torch): ``unidex list-policies`` reads presets and parameter counts from here.

Fields left ``None`` take the value of the chosen ``preset`` in :meth:`Pi0Config.__post_init__`; a value given
explicitly always wins (``lerobot-train --policy.type=unidex_pi0 --policy.preset=tiny --policy.n_layers=4``).

The model (:mod:`.model`) is UniDex-VLA's mixture of transformers (:mod:`unidex_policies.unidex_vla.mot`) with
π0's two weight sets -- the PaliGemma ``vlm`` (Gemma-2B in ``paper``) over ``[image tokens | text tokens]`` and
the ``action`` expert (Gemma-300M) over ``[state token | action tokens]`` -- joint attention with π0's block
mask, RoPE with θ = 10,000 for both, no logit soft-cap (Gemma 1). The image tokens come from a SigLIP vision
tower (transformers' ``SiglipVisionModel``, ``vision_*``; ``paper`` = So400m/14 at 224, intermediate 4304 as
lerobot builds it) and a linear projector to the vlm width. π0's own flow matching (lerobot
``policies/pi0/modeling_pi0.py`` + ``policies/common/flow_matching.py``):

- ``t = 1`` is noise, ``t = 0`` the action: ``x_t = t noise + (1 - t) a``, target ``u = noise - a``;
- training ``t = Beta(time_beta_alpha, time_beta_beta) * time_scale + time_offset`` (1.5, 1, 0.999, 0.001);
- inference: forward Euler from ``t = 1`` to 0 in ``num_inference_steps`` (10) steps of ``dt = -1/N``;
- time embedding: sine-cosine with periods from ``time_min_period`` (4e-3) to ``time_max_period`` (4.0), fused
  with the action embedding by ``action_time_mlp_in``/``_out`` (SiLU), the state by ``state_proj``.

Action space: FAAS (82-D chunks), as UniDex-VLA; π0_base was pre-trained on 32-D padded robot vectors, so
its ``state_proj``/``action_in_proj``/``action_out_proj`` only load when ``state_dim``/``action_dim`` are 32
(:mod:`.checkpoints`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from unidex_core.policy.config import FROM_PRESET
from unidex_policies.unidex_vla.config import PromptFlowConfig, _linear, prompt_flow_params

__all__ = ["Pi0Config", "PRESETS", "RECIPES", "param_counts"]

# Recipes. ``posttrain``: the paper post-trains π0 with AdamW at 2.5e-5 (batch 8); betas, eps, weight decay and
# the gradient clip are openpi's / lerobot's PI0Config defaults (0.9/0.95, 1e-8, 0.01, 1.0), the schedule constant.
# ``short``: short CPU runs (AdamW 3e-3, warm-up 5 %, cosine to 0.05 x; on the 90-frame demo, 300 steps of batch 8
# lower the loss 19x at 3e-3 against 6.5x at UniDex-VLA's 1e-3).
RECIPES: dict[str, dict[str, Any]] = {
    "posttrain": dict(lr=2.5e-5, betas=(0.9, 0.95), eps=1e-8, weight_decay=0.01, warmup_steps=0,
                      decay_steps=0, decay_lr_ratio=1.0, schedule="constant"),
    "short": dict(lr=3e-3, betas=(0.9, 0.95), eps=1e-8, weight_decay=1e-10, warmup_steps=0.05,
                  decay_steps=1.0, decay_lr_ratio=0.05, schedule="cosine"),
}

PRESETS: dict[str, dict[str, Any]] = {
    # tests and the CPU: 32x32 images (patch 8 -> 16 tokens), 2-layer 64-wide mixtures, the shipped tokenizer
    "tiny": dict(
        image_size=32, patch_size=8, vision_width=64, vision_mlp=128, vision_layers=2, vision_heads=2,
        resize_antialias=True,
        vlm_width=64, vlm_mlp=128, vocab_size=1024, n_layers=2, n_heads=2, n_kv_heads=1, head_dim=32,
        expert_width=64, expert_mlp=128, max_text_tokens=24, recipe="short",
    ),
    # π0 as lerobot/openpi build it: SigLIP So400m/14 at 224 (intermediate 4304), PaliGemma's Gemma-2B vlm,
    # a Gemma-300M action expert (width 1024, MLP 4096), 48 prompt tokens; the paper's post-training recipe
    "paper": dict(
        image_size=224, patch_size=14, vision_width=1152, vision_mlp=4304, vision_layers=27, vision_heads=16,
        resize_antialias=False,
        vlm_width=2048, vlm_mlp=16384, vocab_size=257152, n_layers=18, n_heads=8, n_kv_heads=1, head_dim=256,
        expert_width=1024, expert_mlp=4096, max_text_tokens=48, recipe="posttrain",
    ),
}


@dataclass
class Pi0Config(PromptFlowConfig):
    """All π0 settings. ``None`` = the preset's value (see the module docstring); the preset, recipe and data
    fields are :class:`~unidex_core.policy.config.RecipeConfig`'s, the backbone's, action's, state's and
    tokenizer's :class:`~unidex_policies.unidex_vla.config.PromptFlowConfig`'s."""

    policy_name: ClassVar[str] = "pi0"  # also names the policy in the shared tokenizer's messages
    lerobot_type: ClassVar[str] = "unidex_pi0"
    inputs: ClassVar[tuple[str, ...]] = ("image", "state", "language")
    PRESETS: ClassVar[dict[str, dict[str, Any]]] = PRESETS
    RECIPES: ClassVar[dict[str, dict[str, Any]]] = RECIPES
    TUPLE_FIELDS: ClassVar[tuple[str, ...]] = ("cameras",)

    # --- SigLIP vision tower (transformers' SiglipVisionModel, no pooling head, as PaliGemma's)
    cameras: tuple[str, ...] = ("ego",)
    """Cameras of the prefix, in order (``observation.images.<camera>``); each gives (image/patch)^2 tokens."""
    image_size: int = FROM_PRESET
    """Square input resolution: images are resized keeping their aspect ratio and centre-padded with black."""
    patch_size: int = FROM_PRESET
    vision_width: int = FROM_PRESET
    vision_mlp: int = FROM_PRESET
    vision_layers: int = FROM_PRESET
    vision_heads: int = FROM_PRESET
    vision_layer_norm_eps: float = 1e-6
    resize_antialias: bool = FROM_PRESET
    """Antialiased resize (tiny: the 224 px frames become 32 px); π0/openpi resize bilinear without it."""

    # --- backbone: PromptFlowConfig's mixture of transformers (vlm + action expert), with Gemma 1's RoPE θ and no
    # logit soft-cap
    rope_theta_expert: float = 10_000.0
    attn_logit_softcap: float | None = None

    # --- π0 flow matching
    time_beta_alpha: float = 1.5
    time_beta_beta: float = 1.0
    time_scale: float = 0.999
    time_offset: float = 0.001
    time_min_period: float = 4e-3
    time_max_period: float = 4.0

    # --- weights: local paths only (nothing is downloaded)
    pi0_checkpoint: str | None = None
    """π0 weights as lerobot stores them (``lerobot/pi0_base``: a folder with ``model.safetensors``, or the file)."""

    mask_loss: bool = True
    """Mask absent hands and unused slots out of the loss (π0's loss is a plain mean)."""

    def checks(self) -> list[tuple[bool, str]]:
        return [
            *super().checks(),
            (self.image_size % self.patch_size == 0, f"image_size {self.image_size} must be a multiple of "
                                                     f"patch_size {self.patch_size}"),
            (self.expert_width % 2 == 0, "expert_width must be even (sine-cosine time embedding)"),
            (len(self.cameras) >= 1, "cameras must name at least one camera"),
            (self.n_obs_steps == 1, "n_obs_steps must be 1 (the framework's batch holds the current frame only)"),
            (self.num_inference_steps >= 1, "num_inference_steps must be >= 1"),
        ]

    @property
    def num_image_tokens(self) -> int:
        """Image tokens of one camera: ``(image_size / patch_size)^2`` (paper: 256)."""
        return (self.image_size // self.patch_size) ** 2

    @property
    def prefix_len(self) -> int:
        return len(self.cameras) * self.num_image_tokens + self.max_text_tokens


# --- parameter counts (pure arithmetic; tests compare them with the built models) -----------------
def _siglip_layer(w: int, m: int) -> int:
    return 2 * w + 4 * _linear(w, w) + 2 * w + _linear(w, m) + _linear(m, w)  # ln1, q/k/v/out, ln2, fc1, fc2


def param_counts(c: Pi0Config) -> dict[str, int]:
    """Parameters of each part of the model built from ``c``.

    SigLIP = patch convolution (with bias) + position embedding (one per patch) + ``vision_layers`` encoder layers
    (two LayerNorms, q/k/v/out with biases, fc1/fc2) + the post-LayerNorm (no pooling head); projector =
    Linear(vision_width -> vlm_width); vlm = token embedding + ``n_layers`` Gemma layers (no final norm: its
    outputs are never read); action expert = ``n_layers`` Gemma layers + a final RMSNorm; heads = ``state_proj``,
    ``action_in_proj``, ``action_time_mlp_in`` (2w -> w), ``action_time_mlp_out``, ``action_out_proj``.
    """
    w_v, p = c.vision_width, c.patch_size
    vision = (3 * p * p * w_v + w_v + c.num_image_tokens * w_v + c.vision_layers * _siglip_layer(w_v, c.vision_mlp)
              + 2 * w_v)
    projector = _linear(w_v, c.vlm_width)
    shared = prompt_flow_params(c)
    vlm, expert, heads = shared["vlm"], shared["expert"], shared["heads"]
    out = {"vision": vision, "projector": projector, "vlm": vlm, "action_expert": expert, "heads": heads}
    out["total"] = vision + projector + vlm + expert + heads
    return out
