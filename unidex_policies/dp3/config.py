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

import dataclasses
from dataclasses import dataclass, field
from typing import Any

__all__ = ["DP3Config", "PRESETS", "RECIPES", "REFERENCE_NATIVE_DIM", "param_counts", "preset_names", "action_dim"]

# Recipes. ``paper``: DP3's optimiser (AdamW 1e-4, betas 0.95/0.999, weight decay 1e-6) and schedule (500 warm-up
# steps, cosine to 0 over the run; ``posttrain`` is the same: the UniDex paper post-trains DP3 with it, and
# ``unidex train --recipe posttrain`` names it so). ``short``: short CPU runs (AdamW 1e-3, warm-up 5 %, cosine to 0.05 x).
RECIPES: dict[str, dict[str, Any]] = {
    "paper": dict(lr=1e-4, betas=(0.95, 0.999), eps=1e-8, weight_decay=1e-6, warmup_steps=500,
                  decay_steps=1.0, decay_lr_ratio=0.0, schedule="cosine"),
    "short": dict(lr=1e-3, betas=(0.9, 0.95), eps=1e-8, weight_decay=1e-6, warmup_steps=0.05,
                  decay_steps=1.0, decay_lr_ratio=0.05, schedule="cosine"),
}
RECIPES["posttrain"] = dict(RECIPES["paper"])

PRESETS: dict[str, dict[str, Any]] = {
    # the paper's model: 512 points, 64-D point feature, U-Net 512/1024/2048, horizon 32, lr 1e-4 (batch 32)
    "paper": dict(pc_num_points=512, pc_widths=(64, 128, 256), pc_out_dim=64, state_widths=(64, 64),
                  down_dims=(512, 1024, 2048), diffusion_step_embed_dim=128, chunk_size=32, recipe="paper"),
    # tests and the CPU
    "tiny": dict(pc_num_points=256, pc_widths=(64, 128, 256), pc_out_dim=64, state_widths=(64, 64),
                 down_dims=(32, 64), diffusion_step_embed_dim=32, chunk_size=32, recipe="short"),
}

REFERENCE_NATIVE_DIM = 30
"""Native action width the listed parameter counts assume before a dataset fixes it: a two-sided hand with six
independent joints per side (Inspire, the demo dataset): 2 x (9 + 6). The counts of a run are in its config."""


def preset_names() -> list[str]:
    return list(PRESETS)


@dataclass
class DP3Config:
    """All DP3 settings. ``None`` = the preset's value (see the module docstring)."""

    preset: str = "tiny"

    # --- action space
    action_space: str = "native"
    """``native``: per side the 9-D relative wrist + the hand's independent joints; ``faas``: the 82-D chunk."""
    hand: str | None = None
    """The dataset's hand (native action space); filled from the dataset by ``unidex train``/``lerobot-train``."""
    sides: tuple[str, ...] | None = None
    """The sides the dataset holds (native); default: from the dataset, else all the hand's sides."""
    native_dim: int | None = None
    """Width of the native action vector (set with ``hand``/``sides``)."""

    # --- point encoder
    pc_num_points: int | None = None
    pc_sampling: str = "fps"
    """``fps`` (deterministic farthest-point sampling from point 0), ``random`` (a random subset per sample,
    from the policy's generator) or ``none`` (every point)."""
    pc_use_rgb: bool = False
    pc_widths: tuple[int, ...] | None = None
    pc_out_dim: int | None = None
    pc_final_norm: bool = True

    # --- state
    state_widths: tuple[int, ...] | None = None
    """MLP on the state (the native state, or the 82-D FAAS state), ReLU between layers."""
    n_obs_steps: int = 1

    # --- U-Net (lerobot's DiffusionConditionalUnet1d)
    down_dims: tuple[int, ...] | None = None
    kernel_size: int = 5
    n_groups: int = 8
    diffusion_step_embed_dim: int | None = None
    use_film_scale_modulation: bool = True

    # --- diffusion
    num_train_timesteps: int = 100
    num_inference_steps: int = 10
    beta_schedule: str = "squaredcos_cap_v2"
    beta_start: float = 1e-4
    beta_end: float = 0.02
    prediction_type: str = "sample"
    clip_sample: bool = True
    clip_sample_range: float = 1.0

    chunk_size: int | None = None

    # --- training recipe (``recipe`` names one of RECIPES; explicit fields override it)
    recipe: str | None = None
    lr: float | None = None
    betas: tuple[float, float] | None = None
    eps: float | None = None
    weight_decay: float | None = None
    warmup_steps: float | None = None
    decay_steps: float | None = None
    decay_lr_ratio: float | None = None
    schedule: str | None = None
    grad_clip_norm: float = 1.0

    # --- data
    target_fps: float | None = None
    chunk_frame: str = "camera"
    mask_loss: bool = True

    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"dp3: unknown preset '{self.preset}'; valid presets: {', '.join(PRESETS)}")
        self.apply_preset()

    def apply_preset(self) -> None:
        for k, v in PRESETS[self.preset].items():
            if getattr(self, k, None) is None:
                setattr(self, k, v)
        if self.recipe not in RECIPES:
            raise ValueError(f"dp3: unknown recipe '{self.recipe}'; valid recipes: {', '.join(RECIPES)}")
        for k, v in RECIPES[self.recipe].items():
            if getattr(self, k) is None:
                setattr(self, k, v)
        for k in ("pc_widths", "state_widths", "down_dims", "betas", "sides"):
            if getattr(self, k) is not None:
                setattr(self, k, tuple(getattr(self, k)))
        checks = [
            (self.action_space in ("native", "faas"), f"action_space '{self.action_space}' is not one of: native, faas"),
            (self.pc_sampling in ("fps", "random", "none"), f"pc_sampling '{self.pc_sampling}' is not one of: fps, random, none"),
            (self.prediction_type in ("sample", "epsilon"), f"prediction_type '{self.prediction_type}' is not one of: sample, epsilon"),
            (self.chunk_frame in ("camera", "official"), f"chunk_frame '{self.chunk_frame}' is not one of: camera, official"),
            (self.n_obs_steps == 1, "n_obs_steps must be 1: the framework's batch holds the current frame only "
                                    "(docs/policies.md, DP3)"),
            (self.chunk_size % (2 ** (len(self.down_dims) - 1)) == 0,
             f"chunk_size {self.chunk_size} must be a multiple of 2^{len(self.down_dims) - 1} (the U-Net halves it "
             f"{len(self.down_dims) - 1} times)"),
            (all(d % self.n_groups == 0 for d in self.down_dims), f"down_dims {self.down_dims} must be multiples of "
                                                                   f"n_groups {self.n_groups}"),
            (1 <= self.num_inference_steps <= self.num_train_timesteps, "need 1 <= num_inference_steps <= num_train_timesteps"),
        ]
        for ok, msg in checks:
            if not ok:
                raise ValueError(f"dp3: {msg}")

    @property
    def action_dim(self) -> int:
        return action_dim(self)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        for k in ("pc_widths", "state_widths", "down_dims", "betas", "sides"):
            d[k] = list(d[k]) if d[k] is not None else None
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> DP3Config:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"dp3 config: unknown fields {unknown}; valid: {sorted(names)}")
        return cls(**d)


def action_dim(c: DP3Config) -> int:
    """Width of the modelled action vector (82 for FAAS; the native width, or the reference before a dataset)."""
    if c.action_space == "faas":
        return 82
    return int(c.native_dim or REFERENCE_NATIVE_DIM)


# --- parameter counts (pure arithmetic; tests compare them with the built models) -----------------
def _linear(i: int, o: int) -> int:
    return i * o + o


def _conv_block(i: int, o: int, k: int) -> int:  # Conv1d + GroupNorm
    return i * o * k + o + 2 * o


def _res_block(i: int, o: int, cond: int, c: DP3Config) -> int:
    k = c.kernel_size
    film = _linear(cond, 2 * o if c.use_film_scale_modulation else o)
    return _conv_block(i, o, k) + film + _conv_block(o, o, k) + (i * o + o if i != o else 0)


def param_counts(c: DP3Config) -> dict[str, int]:
    """Parameters of each part of the model built from ``c``.

    Point encoder: per-point Linear + LayerNorm layers, a projection Linear (+ LayerNorm). State MLP: Linears.
    U-Net (lerobot's ``DiffusionConditionalUnet1d``): a diffusion-step MLP ``E -> 4E -> E``; per level two
    FiLM residual blocks (Conv1d + GroupNorm twice, a FiLM Linear from ``E + cond`` to ``2 x`` channels, a 1x1
    residual conv where the width changes) and a stride-2 conv (not after the last level); two middle blocks;
    per upper level two blocks on the skip-concatenated input and a transposed conv; a final conv block and a
    1x1 conv to the action width.
    """
    cin = 6 if c.pc_use_rgb else 3
    enc, w_prev = 0, cin
    for w in c.pc_widths:
        enc += _linear(w_prev, w) + 2 * w
        w_prev = w
    enc += _linear(w_prev, c.pc_out_dim) + (2 * c.pc_out_dim if c.pc_final_norm else 0)
    state_in = 82 if c.action_space == "faas" else action_dim(c)
    st, w_prev = 0, state_in
    for w in c.state_widths:
        st += _linear(w_prev, w)
        w_prev = w
    a, e = action_dim(c), c.diffusion_step_embed_dim
    cond = e + c.n_obs_steps * (c.pc_out_dim + c.state_widths[-1])
    dims = list(c.down_dims)
    in_out = [(a, dims[0])] + list(zip(dims[:-1], dims[1:]))
    unet = _linear(e, 4 * e) + _linear(4 * e, e)
    for ind, (i, o) in enumerate(in_out):
        unet += _res_block(i, o, cond, c) + _res_block(o, o, cond, c)
        if ind < len(in_out) - 1:
            unet += o * o * 3 + o
    unet += 2 * _res_block(dims[-1], dims[-1], cond, c)
    for o, i in reversed(in_out[1:]):
        unet += _res_block(2 * i, o, cond, c) + _res_block(o, o, cond, c) + o * o * 4 + o
    unet += _conv_block(dims[0], dims[0], c.kernel_size) + _linear(dims[0], a)
    return {"point_encoder": enc, "state_mlp": st, "unet": unet, "total": enc + st + unet}
