"""DP (unidex_policies/dp, an adapter around lerobot's DiffusionModel): parameter counts, the paper preset against
lerobot's own DiffusionConfig defaults, the loss and the sampler against lerobot's own DiffusionPolicy on the same
weights, noise and diffusion steps, the slot mask, overfitting one batch, ``unidex train``/``unidex eval`` and
``lerobot-train --policy.type=unidex_dp`` on an image dataset.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("diffusers")
pytest.importorskip("lerobot")
pytest.importorskip("av")

from policy_support import (  # noqa: E402
    lerobot_train_and_load,
    policy_fixtures,
    train_losses,
    unidex_train_and_eval,
    write_policy_dataset,
)

HAND = "inspire"  # mimic joints: 12 URDF joints, 6 degrees of freedom per side
IMAGE = (48, 48)  # the test dataset's frames
FAST = dict(image_size=(32, 32), num_inference_steps=4)  # model settings that keep the tests quick on the CPU
# torchvision's ImageNet statistics, written out (the reference for image_normalization="imagenet")
MEAN, STD = (0.485, 0.456, 0.406), (0.229, 0.224, 0.225)


reg, use_reg, norm = policy_fixtures("dp", HAND)


@pytest.fixture(scope="module")
def ds(reg, tmp_path_factory) -> Path:
    return write_policy_dataset(tmp_path_factory.mktemp("dp") / "ds", reg.hands.get(HAND), lengths=(40, 36), points=8,
                                image_size=IMAGE)


def _cfg(preset="tiny", **kw):
    from unidex_policies.dp.policy import FAMILY

    return FAMILY.configure_for_data(FAMILY.make_config(preset, **kw), [{"hands": [HAND], "sides": ["right"]}])


def _batch(ds, norm, horizon, frames=(0, 11, 33, 50)):
    from unidex_core.policy.batch import ChunkSpec, TorchNormalizer, prepare_batch
    from unidex_core.policy.data import DatasetView, WindowDataset, collate

    spec = ChunkSpec(horizon)
    wins = WindowDataset(DatasetView(ds), spec, with_points=False, with_images=True)
    return prepare_batch(collate([wins[i] for i in frames]), TorchNormalizer(norm), spec)


# --- registration, presets and parameter counts -------------------------------------------------------
def test_spec_lists_without_torch():
    code = ("import json, sys; from unidex_policies.dp import policy_spec; s = policy_spec(); "
            "print(json.dumps([s.lerobot_type, s.action_space, list(s.inputs), "
            "{p.name: p.parameters for p in s.presets}, 'torch' in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    lerobot_type, space, inputs, counts, torch_loaded = json.loads(out.stdout.strip().splitlines()[-1])
    assert (lerobot_type, space, inputs, torch_loaded) == ("unidex_dp", "native", ["image", "state"], False)
    # ResNet-18 without its classifier alone is 11,176,512 parameters (torchvision)
    assert set(counts) == {"tiny", "paper"} and counts["paper"] > 250e6 > 20e6 > counts["tiny"] > 11_176_512


@pytest.mark.parametrize("preset,space,cameras", [("tiny", "native", ("ego",)), ("tiny", "faas", ("ego", "ego_raw")),
                                                  ("paper", "native", ("ego",))])
def test_param_counts_match_built_models(use_reg, norm, preset, space, cameras):
    from unidex_policies.dp.config import param_counts
    from unidex_policies.dp.policy import FAMILY

    cfg = _cfg(preset, action_space=space, cameras=cameras)
    with torch.device("meta") if preset == "paper" else contextlib.nullcontext():  # paper: 261 M parameters
        model = FAMILY.build(cfg, norm)
    want = param_counts(cfg)
    assert sum(p.numel() for p in model.diffusion.rgb_encoder.parameters()) == want["rgb_encoder"]
    assert sum(p.numel() for p in model.diffusion.unet.parameters()) == want["unet"]
    assert sum(p.numel() for p in model.parameters()) == want["total"]
    assert len(model.diffusion.rgb_encoder) == len(cameras)
    assert cfg.native_dim == (15 if space == "native" else None)


def test_paper_preset_is_lerobots_diffusion_policy(use_reg, norm):
    """The paper preset's network and recipe are lerobot's DiffusionConfig defaults, except what the framework and
    the brief fix: one observation step, horizon 32, no pretrained weights (so GroupNorm, the DP paper's choice
    when training from scratch), the image size, identity normalisation in lerobot's processors."""
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig

    from unidex_policies.dp.config import RECIPES
    from unidex_policies.dp.model import diffusion_config

    ours = diffusion_config(_cfg("paper"), 15)
    theirs = DiffusionConfig(device="cpu", input_features=ours.input_features, output_features=ours.output_features)
    differ = {f.name for f in dataclasses.fields(DiffusionConfig)
              if getattr(ours, f.name) != getattr(theirs, f.name)}
    assert differ == {"n_obs_steps", "horizon", "pretrained_backbone_weights", "use_group_norm", "resize_shape",
                      "normalization_mapping"}, differ
    assert (ours.n_obs_steps, ours.horizon, ours.resize_shape, ours.pretrained_backbone_weights) == (
        1, 32, (224, 224), None)
    assert ours.num_inference_steps is None and ours.do_mask_loss_for_padding is False
    paper = RECIPES["paper"]
    assert (paper["lr"], tuple(paper["betas"]), paper["eps"], paper["weight_decay"], paper["warmup_steps"],
            paper["schedule"]) == (theirs.optimizer_lr, tuple(theirs.optimizer_betas), theirs.optimizer_eps,
                                   theirs.optimizer_weight_decay, theirs.scheduler_warmup_steps, theirs.scheduler_name)


def test_lerobot_type_does_not_collide():
    import lerobot.policies  # noqa: F401  (lerobot's own types)
    from lerobot.configs.policies import PreTrainedConfig

    assert "unidex_dp" not in [c for c in PreTrainedConfig.get_known_choices() if c != "unidex_dp"]
    import unidex_policies.dp.configuration_unidex_dp  # noqa: F401

    assert "unidex_dp" in PreTrainedConfig.get_known_choices() and "diffusion" in PreTrainedConfig.get_known_choices()


# --- against lerobot's own DiffusionPolicy ---------------------------------------------------------------------
def _reference(model, **overrides):
    """lerobot's DiffusionPolicy with the adapter's DiffusionConfig (``overrides`` applied) and its weights."""
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy

    ref = DiffusionPolicy(dataclasses.replace(model.lerobot_config, **overrides))
    ref.diffusion.load_state_dict(model.diffusion.state_dict())
    return ref


def _normalised_inputs(model, batch):
    """What lerobot's model reads, computed here: the native state with absent slots zeroed (B, 1, D), the ImageNet-
    normalised image (B, 3, H, W), the native chunk (B, H, D)."""
    nat = model.native
    state = nat.to_native(batch["state"]) * nat.mask_to_native(batch["state_mask"]).float()
    img = (batch["images"]["ego"] - torch.tensor(MEAN)[:, None, None]) / torch.tensor(STD)[:, None, None]
    return {"observation.state": state[:, None], "observation.images.ego": img,
            "action": nat.to_native(batch["actions"]), "action_is_pad": batch["action_is_pad"]}


@pytest.mark.parametrize("padded,prediction", [(False, "epsilon"), (True, "sample")])
def test_loss_equals_lerobots_compute_loss(use_reg, norm, ds, padded, prediction):
    from unidex_policies.dp.policy import FAMILY

    torch.manual_seed(0)
    model = FAMILY.build(_cfg(prediction_type=prediction, **FAST), norm)
    batch = _batch(ds, norm, model.config.chunk_size, frames=(0, 20, 70) if padded else (0, 5, 41))
    assert bool(batch["action_is_pad"].any()) == padded  # frame 70 of the 36-frame episode 2 runs past its end
    # the modelled (right-hand) slots are all present: the slot mask is the padding mask
    assert bool(model.native.mask_to_native(batch["state_mask"]).all())
    ref = _reference(model, do_mask_loss_for_padding=padded)
    ours = model.loss(batch, generator=torch.Generator().manual_seed(5))
    torch.manual_seed(5)  # lerobot draws the noise, then the steps, from torch's global generator
    theirs, _ = ref.forward(_normalised_inputs(model, batch))
    torch.testing.assert_close(ours, theirs, rtol=1e-5, atol=1e-6)
    assert float(ours.detach()) > 0.1  # an untrained model: not a trivially small number


def test_sampler_equals_lerobots_predict_action_chunk(use_reg, norm, ds):
    """``predict_chunk`` (FAAS space, so the output is lerobot's directly) against DiffusionPolicy's own sampling
    with the same prior noise and the same DDPM step noise."""
    from unidex_policies.dp.policy import FAMILY

    torch.manual_seed(0)
    model = FAMILY.build(_cfg(action_space="faas", **FAST), norm).eval()
    batch = _batch(ds, norm, model.config.chunk_size, frames=(3, 60))
    ref = _reference(model).eval()
    ours = model.predict_chunk(batch, generator=torch.Generator().manual_seed(9))
    g = torch.Generator().manual_seed(9)
    prior = torch.randn((2, model.config.chunk_size, 82), generator=g)
    torch.set_rng_state(g.get_state())  # the step noise continues the same stream
    inputs = _normalised_inputs_faas(batch)
    theirs = ref.predict_action_chunk(inputs, noise=prior)
    torch.testing.assert_close(ours, theirs, rtol=1e-5, atol=1e-5)
    assert ours.shape == (2, 32, 82) and ours.abs().max() <= 1 + 1e-6  # clipped samples


def _normalised_inputs_faas(batch):
    img = (batch["images"]["ego"] - torch.tensor(MEAN)[:, None, None]) / torch.tensor(STD)[:, None, None]
    return {"observation.state": (batch["state"] * batch["state_mask"].float())[:, None],
            "observation.images.ego": img}


def test_faas_loss_is_the_mean_over_kept_slots(use_reg, norm, ds):
    """With action_space=faas the slot mask (absent side, unused slots) is applied: the loss is the mean squared error
    of the U-Net's prediction (caught with a hook) against the noise (the generator's first draw) over the kept
    entries only, computed here by hand."""
    from unidex_policies.dp.policy import FAMILY

    torch.manual_seed(0)
    model = FAMILY.build(_cfg(action_space="faas", prediction_type="epsilon", **FAST), norm)
    batch = _batch(ds, norm, model.config.chunk_size, frames=(1, 2))
    mask = batch["action_mask"]
    assert 0 < mask.float().mean() < 0.5  # one side of one hand
    seen = []
    hook = model.diffusion.unet.register_forward_hook(lambda mod, args, kwargs_out: seen.append(kwargs_out.detach()))
    try:
        loss = model.loss(batch, generator=torch.Generator().manual_seed(3)).detach()
    finally:
        hook.remove()
    noise = torch.randn(batch["actions"].shape, generator=torch.Generator().manual_seed(3))
    err = (seen[0] - noise) ** 2
    want = float((err * mask).sum() / mask.sum())
    assert float(loss) == pytest.approx(want, rel=1e-5)
    assert abs(float(err.mean()) - want) > 1e-3  # the unmasked mean is another number


def test_missing_camera_is_a_clear_error(use_reg, norm, ds):
    from unidex_policies.dp.policy import FAMILY

    model = FAMILY.build(_cfg(cameras=("wrist",), **FAST), norm)
    batch = _batch(ds, norm, model.config.chunk_size, frames=(1,))
    with pytest.raises(ValueError, match=r"observation\.images\.wrist.*observation\.images\.ego"):
        model.loss(batch)
    with pytest.raises(ValueError, match="vision_backbone 'vit' is not one of: resnet18, resnet34"):
        _cfg(vision_backbone="vit")


# --- training ---------------------------------------------------------------------------------------------
def test_tiny_overfits_one_batch(use_reg, norm, ds):
    from unidex_policies.dp.policy import FAMILY

    torch.manual_seed(0)
    model = FAMILY.build(_cfg(**FAST), norm)
    batch = _batch(ds, norm, model.config.chunk_size)
    g = torch.Generator().manual_seed(0)  # fresh noise and diffusion steps every step
    losses = train_losses(model, lambda: model.loss(batch, generator=g), 40)
    first, last = np.mean(losses[:5]), np.mean(losses[-5:])
    assert first / last > 3, (first, last)


def test_unidex_train_and_eval(use_reg, ds, tmp_path):
    cfg, _ = unidex_train_and_eval("dp", HAND, ds, tmp_path, "--set", "num_inference_steps=4")
    assert (cfg["hand"], cfg["sides"], cfg["native_dim"], cfg["action_space"]) == (HAND, ["right"], 15, "native")


def test_unidex_train_needs_images(use_reg, reg, tmp_path):
    from click.testing import CliRunner

    from unidex_core.cli import cli

    plain = write_policy_dataset(tmp_path / "plain", reg.hands.get(HAND), lengths=(12,), points=8)
    res = CliRunner().invoke(cli, ["train", "--policy", "dp", "--dataset", str(plain), "--steps", "1",
                                   "--out", str(tmp_path / "run"), "--no-progress"])
    assert res.exit_code != 0 and "convert with --images" in res.output, res.output


@pytest.mark.integration
@pytest.mark.lerobot
def test_lerobot_train(ds, tmp_path, reg):
    saved, policy = lerobot_train_and_load("unidex_dp", ds, tmp_path, reg)
    assert saved["hand"] == HAND and saved["native_dim"] == 15
    assert policy.config.hand == HAND and tuple(policy.config.sides) == ("right",)
    assert tuple(policy.config.cameras) == ("ego",)
