"""DP3 configuration: the 3D Diffusion Policy (Ze et al. 2024) with named presets and recipes.

Pure Python (no torch): ``unidex list-policies`` reads presets and parameter counts from here.

Fields left ``None`` take the value of the chosen ``preset`` in :meth:`DP3Config.__post_init__`; a value
given explicitly always wins. The model:

- point encoder (``pc_*``): the cloud is downsampled to ``pc_num_points`` (deterministic farthest-point
  sampling from point 0, or a random subset), each point (xyz; xyz + rgb with ``pc_use_rgb``) goes through
  an MLP ``pc_widths`` with LayerNorm + ReLU after every layer, a max-pool over the points, and a linear
  projection to ``pc_out_dim`` (+ LayerNorm, ``pc_final_norm``);
- state: an MLP ``state_widths`` (ReLU between layers) on the low-dimensional state;
- ``n_obs_steps`` (point feature + state feature) vectors, concatenated, condition LeRobot's conditional 1D
  U-Net of Diffusion Policy (``down_dims``, ``kernel_size``, ``n_groups``, FiLM with scale modulation,
  ``diffusion_step_embed_dim``) through FiLM;
- DDPM training with ``num_train_timesteps`` steps, DDIM sampling with ``num_inference_steps`` steps
  (diffusers' schedulers), ``prediction_type`` ``sample`` (DP3) or ``epsilon`` (DP).

Action space: ``native`` (the default; the paper's DP3 outputs the robot's own joint vector) models, per
side the dataset holds, the 9-D relative wrist and the hand's independent joints (mimic joints are derived
from their masters), normalised by the hand's joint limits; ``faas`` models the 82-D FAAS chunk.
``hand``/``sides`` name the dataset's hand; ``unidex train`` and ``lerobot-train`` fill them from the
dataset's metadata (``meta/unidex.json``).

``n_obs_steps``: the framework's batch is the current frame (``prepare_batch``; LeRobot would window the point
cloud with the state, one delta list for every ``observation.*`` key), so the paper's state horizon is not
available: only ``n_obs_steps = 1`` is accepted (docs/policies.md, DP3).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from unidex_core.policy.config import FROM_PRESET, REFERENCE_NATIVE_DIM
from unidex_core.policy.diffusion import DIFFUSION_RECIPES, UNetDiffusionConfig, linear_params

__all__ = ["DP3Config", "PRESETS", "RECIPES", "REFERENCE_NATIVE_DIM", "param_counts"]

# Recipes: DP's (unidex_core.policy.diffusion): ``paper`` (= ``posttrain``) is DP3's optimiser and schedule, AdamW
# 1e-4, betas 0.95/0.999, weight decay 1e-6, 500 warm-up steps, cosine to 0; ``short`` for short CPU runs.
RECIPES: dict[str, dict[str, Any]] = DIFFUSION_RECIPES

PRESETS: dict[str, dict[str, Any]] = {
    # the paper's model: 512 points, 64-D point feature, U-Net 512/1024/2048, horizon 32, lr 1e-4 (batch 32)
    "paper": dict(pc_num_points=512, pc_widths=(64, 128, 256), pc_out_dim=64, state_widths=(64, 64),
                  down_dims=(512, 1024, 2048), diffusion_step_embed_dim=128, chunk_size=32, recipe="paper"),
    # tests and the CPU
    "tiny": dict(pc_num_points=256, pc_widths=(64, 128, 256), pc_out_dim=64, state_widths=(64, 64),
                 down_dims=(32, 64), diffusion_step_embed_dim=32, chunk_size=32, recipe="short"),
}



@dataclass
class DP3Config(UNetDiffusionConfig):
    """All DP3 settings. ``None`` = the preset's value (see the module docstring); the preset, recipe and data
    fields are :class:`~unidex_core.policy.config.RecipeConfig`'s, the U-Net's and the noise scheduler's
    :class:`~unidex_core.policy.diffusion.UNetDiffusionConfig`'s."""

    policy_name: ClassVar[str] = "dp3"
    lerobot_type: ClassVar[str] = "unidex_dp3"
    inputs: ClassVar[tuple[str, ...]] = ("pointcloud", "state")
    PRESETS: ClassVar[dict[str, dict[str, Any]]] = PRESETS
    TUPLE_FIELDS: ClassVar[tuple[str, ...]] = ("pc_widths", "state_widths")

    # --- point encoder
    pc_num_points: int = FROM_PRESET
    pc_sampling: str = "fps"
    """``fps`` (deterministic farthest-point sampling from point 0), ``random`` (a random subset per sample,
    from the policy's generator) or ``none`` (every point)."""
    pc_use_rgb: bool = False
    pc_widths: tuple[int, ...] = FROM_PRESET
    pc_out_dim: int = FROM_PRESET
    pc_final_norm: bool = True

    # --- state
    state_widths: tuple[int, ...] = FROM_PRESET
    """MLP on the state (the native state, or the 82-D FAAS state), ReLU between layers."""

    # --- diffusion: DDIM sampling in 10 steps
    num_inference_steps: int = 10

    def checks(self) -> list[tuple[bool, str]]:
        return [*super().checks(),
            (self.pc_sampling in ("fps", "random", "none"),
             f"pc_sampling '{self.pc_sampling}' is not one of: fps, random, none"),
            (self.chunk_size % (2 ** (len(self.down_dims) - 1)) == 0,
             f"chunk_size {self.chunk_size} must be a multiple of 2^{len(self.down_dims) - 1} (the U-Net halves it "
             f"{len(self.down_dims) - 1} times)"),
        ]



# --- parameter counts (pure arithmetic; tests compare them with the built models) -----------------
_linear = linear_params


def param_counts(c: DP3Config) -> dict[str, int]:
    """Parameters of each part of the model built from ``c``.

    Point encoder: per-point Linear + LayerNorm layers, a projection Linear (+ LayerNorm). State MLP: Linears.
    U-Net: :func:`unidex_core.policy.diffusion.unet1d_params`, conditioned on the point and state features.
    """
    cin = 6 if c.pc_use_rgb else 3
    enc, w_prev = 0, cin
    for w in c.pc_widths:
        enc += _linear(w_prev, w) + 2 * w
        w_prev = w
    enc += _linear(w_prev, c.pc_out_dim) + (2 * c.pc_out_dim if c.pc_final_norm else 0)
    state_in = 82 if c.action_space == "faas" else c.action_dim
    st, w_prev = 0, state_in
    for w in c.state_widths:
        st += _linear(w_prev, w)
        w_prev = w
    unet = c.unet_params(c.n_obs_steps * (c.pc_out_dim + c.state_widths[-1]))
    return {"point_encoder": enc, "state_mlp": st, "unet": unet, "total": enc + st + unet}
