"""DP's network: LeRobot's own ``DiffusionModel`` (``lerobot.policies.diffusion``), built from a :class:`DPConfig`.

:func:`diffusion_config` is the one translation of our fields into LeRobot's ``DiffusionConfig`` (features of the
modelled state/action width and one ``observation.images.<camera>`` per camera, random-init backbone, one
observation step, ``horizon = chunk_size``). :func:`lerobot_observation` turns a prepared UniDex batch into the
observation LeRobot's model reads (``observation.state (B, 1, D)``, ``observation.images (B, 1, N, 3, H, W)``).
"""

from __future__ import annotations

from typing import Any

import torch

from unidex_policies.dp.config import IMAGENET_MEAN, IMAGENET_STD, DPConfig

__all__ = ["diffusion_config", "image_key", "normalize_images", "lerobot_observation"]


def image_key(camera: str) -> str:
    return f"observation.images.{camera}"


def diffusion_config(c: DPConfig, dim: int):
    """LeRobot's ``DiffusionConfig`` of ``c`` for a ``dim``-wide state and action (native width or 82)."""
    from lerobot.configs.types import FeatureType, NormalizationMode, PolicyFeature
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig

    h, w = c.image_size
    inputs = {"observation.state": PolicyFeature(type=FeatureType.STATE, shape=(dim,))}
    for cam in c.cameras:
        inputs[image_key(cam)] = PolicyFeature(type=FeatureType.VISUAL, shape=(3, h, w))
    return DiffusionConfig(
        device="cpu", n_obs_steps=c.n_obs_steps, horizon=c.chunk_size, n_action_steps=c.chunk_size,
        input_features=inputs, output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(dim,))},
        normalization_mapping={"VISUAL": NormalizationMode.IDENTITY, "STATE": NormalizationMode.IDENTITY,
                               "ACTION": NormalizationMode.IDENTITY},
        vision_backbone=c.vision_backbone, resize_shape=(h, w), crop_ratio=c.crop_ratio, crop_is_random=True,
        pretrained_backbone_weights=None, use_group_norm=c.use_group_norm,
        spatial_softmax_num_keypoints=c.spatial_softmax_num_keypoints, use_separate_rgb_encoder_per_camera=True,
        down_dims=tuple(c.down_dims), kernel_size=c.kernel_size, n_groups=c.n_groups,
        diffusion_step_embed_dim=c.diffusion_step_embed_dim, use_film_scale_modulation=c.use_film_scale_modulation,
        noise_scheduler_type=c.noise_scheduler_type, num_train_timesteps=c.num_train_timesteps,
        beta_schedule=c.beta_schedule, beta_start=c.beta_start, beta_end=c.beta_end,
        prediction_type=c.prediction_type, clip_sample=c.clip_sample, clip_sample_range=c.clip_sample_range,
        num_inference_steps=c.num_inference_steps, do_mask_loss_for_padding=False)


def normalize_images(images: torch.Tensor, how: str) -> torch.Tensor:
    """``(..., 3, H, W)`` in [0, 1] -> per-channel ``(x - mean) / std`` (``imagenet``) or as is (``none``)."""
    if how == "none":
        return images
    mean = torch.as_tensor(IMAGENET_MEAN, dtype=images.dtype, device=images.device)[:, None, None]
    std = torch.as_tensor(IMAGENET_STD, dtype=images.dtype, device=images.device)[:, None, None]
    return (images - mean) / std


def lerobot_observation(c: DPConfig, batch: dict[str, Any], state: torch.Tensor) -> dict[str, torch.Tensor]:
    """The observation of LeRobot's ``DiffusionModel``: ``state (B, D)`` as ``(B, 1, D)``, the cameras' normalised
    images ``(B, 3, H, W)`` stacked as ``(B, 1, N, 3, H, W)`` (LeRobot's encoder resizes them to ``image_size``)."""
    images = batch.get("images") or {}
    missing = [cam for cam in c.cameras if cam not in images]
    if missing:
        raise ValueError(f"dp needs the camera images {[image_key(m) for m in missing]}; the batch has "
                         f"{sorted(image_key(k) for k in images) or 'none'} (convert the dataset with --images, or "
                         f"set cameras to the ones it has)")
    stacked = torch.stack([images[cam].to(state.device, state.dtype) for cam in c.cameras], dim=1)
    return {"observation.state": state[:, None], "observation.images": normalize_images(
        stacked, c.image_normalization)[:, None]}
