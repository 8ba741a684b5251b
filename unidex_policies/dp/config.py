"""DP configuration: Diffusion Policy (Chi et al. 2023) as LeRobot implements it, with named presets and recipes.

Pure Python (no torch): ``unidex list-policies`` reads presets and parameter counts from here.

The model is LeRobot's own ``DiffusionModel`` (``lerobot.policies.diffusion``), built from a ``DiffusionConfig``
that :func:`unidex_policies.dp.model.diffusion_config` derives from these fields; nothing of the network is
re-implemented. Fields left ``None`` take the value of the chosen ``preset`` in :meth:`DPConfig.__post_init__`; a
value given explicitly always wins.

- vision (one encoder per camera in ``cameras``, LeRobot's ``DiffusionRgbEncoder``): the ``(3, H, W)`` image in
  [0, 1] is normalised per channel (``image_normalization``: ImageNet mean/std, or ``none``), resized to
  ``image_size`` inside the encoder (so the model does not depend on the dataset's image size), optionally
  cropped (``crop_ratio`` < 1: random crop in training, centre crop in eval), through a torchvision
  ``vision_backbone`` (ResNet-18; random init: ``pretrained_backbone_weights`` is always ``None``, nothing is
  downloaded) with GroupNorm in place of BatchNorm (``use_group_norm``, the DP paper's choice when training from
  scratch), a spatial softmax with ``spatial_softmax_num_keypoints`` keypoints and a Linear + ReLU;
- the state (native or FAAS, absent slots zeroed) and the image features, concatenated, condition LeRobot's
  conditional 1D U-Net (``down_dims``, ``kernel_size``, ``n_groups``, FiLM with scale modulation,
  ``diffusion_step_embed_dim``);
- ``noise_scheduler_type`` DDPM (or DDIM) with ``num_train_timesteps`` steps; sampling with
  ``num_inference_steps`` steps (``None`` = ``num_train_timesteps``, LeRobot's default); ``prediction_type``
  ``epsilon`` (DP, ``paper``) or ``sample`` (``tiny``).

Action space: ``native`` (the default; the paper's DP outputs the robot's own joint vector) models, per side the
dataset holds, the 9-D relative wrist and the hand's independent joints, normalised by the hand's joint limits
(:mod:`unidex_core.policy.native`); ``faas`` models the 82-D FAAS chunk. ``hand``/``sides`` name the dataset's hand;
``unidex train`` and ``lerobot-train`` fill them from the dataset's metadata (``meta/unidex.json``).

``n_obs_steps``: the paper's state horizon is 4, but the framework's batch is the current frame
(``prepare_batch``; ``unidex train`` windows no observation history, and LeRobot would window every
``observation.*`` key, the images included, with one delta list), so only ``n_obs_steps = 1`` is accepted
(docs/policies.md, DP). The loss is the MSE over the entries of the chunk that the slot mask keeps (present
slots, not padding): LeRobot's ``do_mask_loss_for_padding`` masks padding only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from unidex_core.policy.config import FROM_PRESET, REFERENCE_NATIVE_DIM
from unidex_core.policy.diffusion import DIFFUSION_RECIPES, UNetDiffusionConfig, linear_params

__all__ = ["DPConfig", "PRESETS", "RECIPES", "REFERENCE_NATIVE_DIM", "BACKBONES", "IMAGENET_MEAN", "IMAGENET_STD",
           "param_counts"]

# Recipes: Diffusion Policy's, shared with DP3 (unidex_core.policy.diffusion): ``paper`` (= ``posttrain``) is DP's
# optimiser as LeRobot's DiffusionConfig presets it (AdamW 1e-4, betas 0.95/0.999, weight decay 1e-6, 500 warm-up
# steps, cosine to 0); ``short`` for short CPU runs.
RECIPES: dict[str, dict[str, Any]] = DIFFUSION_RECIPES

PRESETS: dict[str, dict[str, Any]] = {
    # the paper's DP: LeRobot's ResNet-18 encoder and U-Net 512/1024/2048 (its defaults), 224 x 224 images (the
    # datasets' default size), horizon 32, lr 1e-4 (batch 32)
    "paper": dict(image_size=(224, 224), down_dims=(512, 1024, 2048), diffusion_step_embed_dim=128, chunk_size=32,
                  prediction_type="epsilon", recipe="paper"),
    # tests and the CPU: 64 x 64 images (96 x 96 learns as well, 1.35x slower), a small U-Net; the denoiser
    # predicts the clean chunk (``sample``, as DP3):
    # with ``epsilon`` the loss of a 300-step CPU run does not fall (measured: 1.14 -> 0.98 in 100 steps on one batch)
    "tiny": dict(image_size=(64, 64), down_dims=(64, 128), diffusion_step_embed_dim=64, chunk_size=32,
                 prediction_type="sample", recipe="short"),
}


BACKBONES: dict[str, tuple[int, ...]] = {"resnet18": (2, 2, 2, 2), "resnet34": (3, 4, 6, 3)}
"""torchvision's basic-block ResNets (blocks per stage); their 512-channel feature map feeds the spatial softmax."""

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


@dataclass
class DPConfig(UNetDiffusionConfig):
    """All DP settings. ``None`` = the preset's value (see the module docstring); the preset, recipe and data
    fields are :class:`~unidex_core.policy.config.RecipeConfig`'s, the U-Net's and the noise scheduler's
    :class:`~unidex_core.policy.diffusion.UNetDiffusionConfig`'s."""

    policy_name: ClassVar[str] = "dp"
    lerobot_type: ClassVar[str] = "unidex_dp"
    inputs: ClassVar[tuple[str, ...]] = ("image", "state")
    PRESETS: ClassVar[dict[str, dict[str, Any]]] = PRESETS
    TUPLE_FIELDS: ClassVar[tuple[str, ...]] = ("cameras", "image_size")

    # --- vision (LeRobot's DiffusionRgbEncoder, one per camera)
    cameras: tuple[str, ...] = ("ego",)
    """Cameras read from ``observation.images.<camera>`` (``ego``: the frame after visual alignment)."""
    image_size: tuple[int, int] = FROM_PRESET
    """``(H, W)`` the encoder resizes every image to (LeRobot's ``resize_shape``)."""
    crop_ratio: float = 1.0
    """< 1: crop ``image_size x crop_ratio`` (random in training, from torch's global generator; centre in eval)."""
    image_normalization: str = "imagenet"
    """``imagenet`` (per-channel mean/std, what a ResNet expects) or ``none`` (the [0, 1] pixels as they are)."""
    vision_backbone: str = "resnet18"
    use_group_norm: bool = True
    spatial_softmax_num_keypoints: int = 32

    # --- diffusion (LeRobot's noise scheduler: diffusers' DDPM/DDIM)
    noise_scheduler_type: str = "DDPM"
    prediction_type: str = FROM_PRESET
    """``epsilon`` (the paper's DP and LeRobot's default) or ``sample`` (``tiny``: learns within a few hundred
    steps)."""

    def apply_preset(self) -> None:
        super().apply_preset()
        h, w = (int(d) for d in self.image_size)
        self.image_size = (h, w)

    def checks(self) -> list[tuple[bool, str]]:
        levels = len(self.down_dims)
        return [*super().checks(),
            (self.vision_backbone in BACKBONES,
             f"vision_backbone '{self.vision_backbone}' is not one of: {', '.join(BACKBONES)}"),
            (self.image_normalization in ("imagenet", "none"),
             f"image_normalization '{self.image_normalization}' is not one of: imagenet, none"),
            (len(self.cameras) >= 1, "cameras must name at least one camera"),
            (len(self.image_size) == 2 and all(int(d) > 0 for d in self.image_size),
             f"image_size {self.image_size} must be (H, W) > 0"),
            (0 < self.crop_ratio <= 1, f"crop_ratio {self.crop_ratio} must be in (0, 1]"),
            (self.noise_scheduler_type in ("DDPM", "DDIM"),
             f"noise_scheduler_type '{self.noise_scheduler_type}' is not one of: DDPM, DDIM"),
            # LeRobot's DiffusionConfig asks for a multiple of 2^len(down_dims)
            (self.chunk_size % (2 ** levels) == 0,
             f"chunk_size {self.chunk_size} must be a multiple of 2^{levels} (LeRobot's DiffusionConfig with "
             f"{levels} U-Net levels)"),
        ]



# --- parameter counts (pure arithmetic; tests compare them with the built models) -----------------
_linear = linear_params


def _resnet_backbone(blocks: tuple[int, ...]) -> int:
    """torchvision's basic-block ResNet without its pooling and classifier (convs have no bias; a norm layer,
    BatchNorm or GroupNorm, has 2 x channels): the 7x7 stem, then per stage ``n`` blocks of two 3x3 convs,
    the first block of stages 2-4 with a strided 1x1 projection."""
    n = 3 * 64 * 49 + 2 * 64
    c_in = 64
    for stage, n_blocks in enumerate(blocks):
        c = 64 * 2 ** stage
        for b in range(n_blocks):
            i = c_in if b == 0 else c
            n += i * c * 9 + 2 * c + c * c * 9 + 2 * c
            if b == 0 and i != c:
                n += i * c + 2 * c
        c_in = c
    return n


def param_counts(c: DPConfig) -> dict[str, int]:
    """Parameters of each part of the model built from ``c`` (one RGB encoder per camera).

    RGB encoder (LeRobot's ``DiffusionRgbEncoder``): the ResNet backbone, the spatial softmax's 1x1 conv from 512
    channels to K keypoints, a Linear ``2K -> 2K``. U-Net: :func:`unidex_core.policy.diffusion.unet1d_params`,
    conditioned on the state and 2K features per camera.
    """
    k = c.spatial_softmax_num_keypoints
    enc = _resnet_backbone(BACKBONES[c.vision_backbone]) + _linear(512, k) + _linear(2 * k, 2 * k)
    unet = c.unet_params(c.n_obs_steps * (c.action_dim + len(c.cameras) * 2 * k))
    rgb = len(c.cameras) * enc
    return {"rgb_encoder": rgb, "unet": unet, "total": rgb + unet}
