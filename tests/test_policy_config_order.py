"""A saved policy config loads by field name, whatever the order of its fields: a ``run.json`` config of
``unidex train`` and a LeRobot ``config.json`` written in the field order of the configs before their fields moved
to shared bases (commit a7f6042; PromptFlowConfig, the diffusion base) still load to the same config.

The old orders are written out here by hand (the fields of each config class as they stood then); the values are
those of a config with non-default settings, so a field read into the wrong place would show.
"""

from __future__ import annotations

import importlib
import json
from pathlib import Path
from typing import Any

import pytest

_RECIPE = ("preset", "chunk_size", "recipe", "lr", "betas", "eps", "weight_decay", "warmup_steps", "decay_steps",
           "decay_lr_ratio", "schedule", "grad_clip_norm", "target_fps", "chunk_frame", "mask_loss", "extra")
_NATIVE = ("action_space", "hand", "sides", "native_dim")
_UNET = ("down_dims", "kernel_size", "n_groups", "diffusion_step_embed_dim", "use_film_scale_modulation")
_SCHEDULER = ("num_train_timesteps", "num_inference_steps", "beta_schedule", "beta_start", "beta_end",
              "prediction_type", "clip_sample", "clip_sample_range")
_MOT = ("vlm_width", "vlm_mlp", "vocab_size", "n_layers", "n_heads", "n_kv_heads", "head_dim", "expert_width",
        "expert_mlp", "max_text_tokens", "rope_theta_vlm", "rope_theta_expert", "attn_logit_softcap", "rms_norm_eps",
        "action_dim", "state_dim", "n_obs_steps")

# policy -> (the config class, its fields in the a7f6042 order, settings that differ from the defaults)
OLD: dict[str, tuple[str, tuple[str, ...], dict[str, Any]]] = {
    "dp": ("unidex_policies.dp.config:DPConfig",
           (*_RECIPE, *_NATIVE, "cameras", "image_size", "crop_ratio", "image_normalization", "vision_backbone",
            "use_group_norm", "spatial_softmax_num_keypoints", "n_obs_steps", *_UNET, "noise_scheduler_type",
            *_SCHEDULER),
           dict(hand="inspire", sides=("right",), cameras=("ego", "wrist"), image_size=(40, 48), crop_ratio=0.9,
                down_dims=(32, 64), kernel_size=3, num_inference_steps=7, beta_end=0.03, lr=2e-4)),
    "dp3": ("unidex_policies.dp3.config:DP3Config",
            (*_RECIPE, *_NATIVE, "pc_num_points", "pc_sampling", "pc_use_rgb", "pc_widths", "pc_out_dim",
             "pc_final_norm", "state_widths", "n_obs_steps", *_UNET, *_SCHEDULER),
            dict(hand="inspire", action_space="faas", pc_num_points=100, pc_sampling="random", state_widths=(32, 16),
                 n_groups=4, down_dims=(16, 32), num_inference_steps=5, prediction_type="epsilon", clip_sample=False)),
    "pi0": ("unidex_policies.pi0.config:Pi0Config",
            (*_RECIPE, "cameras", "image_size", "patch_size", "vision_width", "vision_mlp", "vision_layers",
             "vision_heads", "vision_layer_norm_eps", "resize_antialias", *_MOT, "num_inference_steps",
             "time_beta_alpha", "time_beta_beta", "time_scale", "time_offset", "time_min_period", "time_max_period",
             "tokenizer_path", "pi0_checkpoint"),
            dict(cameras=("ego", "wrist"), n_layers=3, rope_theta_expert=123.0, attn_logit_softcap=30.0,
                 time_max_period=8.0, num_inference_steps=4, tokenizer_path="/nowhere/tokenizer.model",
                 mask_loss=False)),
    "unidex_vla": ("unidex_policies.unidex_vla.config:UniDexVLAConfig",
                   (*_RECIPE, "pc_variant", "pc_groups", "pc_group_size", "pc_encoder_dim", "pc_patch_widths",
                    "pc_width", "pc_depth", "pc_heads", "pc_mlp_ratio", "pc_swiglu", "pc_scale_mlp", "pc_qkv_fused",
                    "pc_use_rgb", "pc_drop_last_group", "vlm_width", "vlm_mlp", "vocab_size", "image_token_id",
                    "n_layers", "n_heads", "n_kv_heads", "head_dim", "expert_width", "expert_mlp", "max_text_tokens",
                    "rope_theta_vlm", "rope_theta_expert", "attn_logit_softcap", "rms_norm_eps", "action_dim",
                    "state_dim", "n_obs_steps", "flow_sigma_min", "num_inference_steps", "time_max_period",
                    "final_action_clip", "tokenizer_path", "uni3d_checkpoint", "paligemma_path"),
                   dict(pc_groups=16, pc_drop_last_group=True, image_token_id=1000, rope_theta_expert=10_000.0,
                        attn_logit_softcap=None, time_max_period=4.0, flow_sigma_min=1e-4, chunk_size=20)),
}


def _import(target: str):
    mod, _, name = target.partition(":")
    return getattr(importlib.import_module(mod), name)


def _in_old_order(saved: dict, old: tuple[str, ...]) -> dict:
    """``saved`` with the keys of ``old`` first, in that order, then the others as they stand."""
    missing = [k for k in old if k not in saved]
    assert not missing, f"fields of the old config gone: {missing}"
    return {**{k: saved[k] for k in old}, **{k: v for k, v in saved.items() if k not in old}}


@pytest.mark.parametrize("policy", sorted(OLD))
def test_run_config_in_old_field_order_loads(policy):
    target, old, settings = OLD[policy]
    cls = _import(target)
    cfg = cls(**settings)
    text = json.dumps(_in_old_order(cfg.to_dict(), old))  # what run.json held
    assert list(json.loads(text))[: len(old)] == list(old)
    loaded = cls.from_dict(json.loads(text))
    assert loaded == cfg
    for k, v in settings.items():
        assert getattr(loaded, k) == v, k


_LEROBOT = {"dp": "unidex_policies.dp.configuration_unidex_dp:DPLeRobotConfig",
            "dp3": "unidex_policies.dp3.configuration_unidex_dp3:DP3LeRobotConfig",
            "pi0": "unidex_policies.pi0.configuration_unidex_pi0:Pi0LeRobotConfig",
            "unidex_vla": "unidex_policies.unidex_vla.configuration_unidex_vla:UniDexVLALeRobotConfig"}


@pytest.mark.parametrize("policy", sorted(OLD))
def test_lerobot_config_in_old_field_order_loads(policy, tmp_path: Path):
    pytest.importorskip("lerobot")
    from lerobot.configs.policies import PreTrainedConfig

    target, old, settings = OLD[policy]
    cfg = _import(_LEROBOT[policy])(**settings, n_action_steps=5, device="cpu")
    cfg._save_pretrained(tmp_path)
    saved = json.loads((tmp_path / "config.json").read_text())
    # the old config.json: the type tag, the policy's own fields in the old order, then LeRobot's
    (tmp_path / "config.json").write_text(json.dumps({"type": saved.pop("type"), **_in_old_order(saved, old)}))
    loaded = PreTrainedConfig.from_pretrained(tmp_path)
    assert type(loaded) is type(cfg)
    assert loaded.to_unidex() == cfg.to_unidex() == _import(target)(**settings)
    assert (loaded.n_action_steps, loaded.frame_stride) == (5, 1)
