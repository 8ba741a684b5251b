"""DP3 (unidex_policies/dp3): parameter counts, the point encoder against numpy, native <-> FAAS on a hand with
mimic joints, overfitting one batch, ``unidex train``/``unidex eval`` and ``lerobot-train --policy.type=unidex_dp3``.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("diffusers")
pytest.importorskip("lerobot")

from policy_support import (  # noqa: E402
    lerobot_train_and_load,
    policy_fixtures,
    train_losses,
    unidex_train_and_eval,
    write_policy_dataset,
)

HAND = "inspire"  # mimic joints: 12 URDF joints, 6 degrees of freedom per side


reg, use_reg, norm = policy_fixtures("dp3", HAND)


@pytest.fixture(scope="module")
def ds(reg, tmp_path_factory) -> Path:
    return write_policy_dataset(tmp_path_factory.mktemp("dp3") / "ds", reg.hands.get(HAND), lengths=(40, 36), points=64)


def _cfg(preset="tiny", **kw):
    from unidex_policies.dp3.policy import FAMILY

    return FAMILY.configure_for_data(FAMILY.make_config(preset, **kw), [{"hands": [HAND], "sides": ["right"]}])


# --- registration and parameter counts ----------------------------------------------------------------
def test_spec_lists_without_torch():
    code = ("import json, sys; from unidex_policies.dp3 import policy_spec; s = policy_spec(); "
            "print(json.dumps([s.lerobot_type, s.action_space, {p.name: p.parameters for p in s.presets}, "
            "'torch' in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    lerobot_type, space, counts, torch_loaded = json.loads(out.stdout.strip().splitlines()[-1])
    assert (lerobot_type, space, torch_loaded) == ("unidex_dp3", "native", False)
    assert set(counts) == {"tiny", "paper"} and counts["paper"] > 200e6 > 1e6 > counts["tiny"]


@pytest.mark.parametrize("preset,space", [("tiny", "native"), ("tiny", "faas"), ("paper", "native")])
def test_param_counts_match_built_models(use_reg, norm, preset, space):
    from unidex_policies.dp3.config import param_counts
    from unidex_policies.dp3.policy import FAMILY

    cfg = _cfg(preset, action_space=space)
    with torch.device("meta") if preset == "paper" else contextlib.nullcontext():  # paper: 252 M parameters
        model = FAMILY.build(cfg, norm)
    want = param_counts(cfg)
    for part in ("point_encoder", "state_mlp", "unet"):
        assert sum(p.numel() for p in getattr(model.net, part).parameters()) == want[part], part
    assert sum(p.numel() for p in model.parameters()) == want["total"]
    assert cfg.native_dim == (15 if space == "native" else None)


def test_lerobot_type_does_not_collide():
    import lerobot.policies  # noqa: F401  (lerobot's own types)
    from lerobot.configs.policies import PreTrainedConfig

    assert "unidex_dp3" not in [c for c in PreTrainedConfig.get_known_choices() if c != "unidex_dp3"]
    import unidex_policies.dp3.configuration_unidex_dp3  # noqa: F401

    assert "unidex_dp3" in PreTrainedConfig.get_known_choices() and "diffusion" in PreTrainedConfig.get_known_choices()


# --- the point encoder --------------------------------------------------------------------------------
def _np_layernorm(x, w, b, eps=1e-5):
    mu = x.mean(-1, keepdims=True)
    var = ((x - mu) ** 2).mean(-1, keepdims=True)
    return (x - mu) / np.sqrt(var + eps) * w + b


def _np_encoder(enc, pts: np.ndarray) -> np.ndarray:
    """Per-point Linear -> LayerNorm -> ReLU, max over points, Linear -> LayerNorm, written out in numpy."""
    mods = list(enc.mlp)
    x = pts.astype(np.float64)
    for lin, ln in zip(mods[0::3], mods[1::3], strict=True):
        x = x @ lin.weight.detach().double().numpy().T + lin.bias.detach().double().numpy()
        x = np.maximum(_np_layernorm(x, ln.weight.detach().double().numpy(), ln.bias.detach().double().numpy()), 0)
    x = x.max(axis=1)
    lin, ln = enc.proj
    x = x @ lin.weight.detach().double().numpy().T + lin.bias.detach().double().numpy()
    return _np_layernorm(x, ln.weight.detach().double().numpy(), ln.bias.detach().double().numpy())


def test_point_encoder_numpy_and_permutation_invariance():
    from unidex_policies.dp3.model import PointEncoder

    torch.manual_seed(0)
    enc = PointEncoder(3, (64, 128, 256), 64).eval()
    with torch.no_grad():  # non-trivial LayerNorm affine parameters
        for m in enc.modules():
            if isinstance(m, torch.nn.LayerNorm):
                m.weight.uniform_(0.5, 1.5), m.bias.uniform_(-0.2, 0.2)
    pts = torch.rand(3, 57, 3) * 0.4
    torch.set_grad_enabled(False)
    try:
        _check_encoder(enc, pts)
    finally:
        torch.set_grad_enabled(True)


def _check_encoder(enc, pts):
    out = enc(pts)
    assert out.shape == (3, 64)
    np.testing.assert_allclose(out.double().numpy(), _np_encoder(enc, pts.numpy()), atol=2e-5)
    perm = torch.randperm(57)
    torch.testing.assert_close(enc(pts[:, perm]), out, atol=1e-6, rtol=0)
    # the max-pool ignores duplicates: a cloud and the same cloud with repeated points encode the same
    torch.testing.assert_close(enc(torch.cat([pts, pts[:, :10]], dim=1)), out, atol=1e-6, rtol=0)


def test_farthest_point_sampling_vs_numpy():
    from unidex_policies.dp3.model import downsample_points, farthest_point_sample

    rng = np.random.default_rng(1)
    xyz = rng.random((2, 200, 3))
    idx = farthest_point_sample(torch.as_tensor(xyz), 20).numpy()
    for b in range(2):
        chosen, d = [0], ((xyz[b] - xyz[b, 0]) ** 2).sum(-1)
        for _ in range(19):
            chosen.append(int(np.argmax(d)))
            d = np.minimum(d, ((xyz[b] - xyz[b, chosen[-1]]) ** 2).sum(-1))
        assert idx[b].tolist() == chosen
    pts = torch.as_tensor(rng.random((2, 200, 6)), dtype=torch.float32)
    assert downsample_points(pts, 20, "fps").shape == (2, 20, 6)
    assert downsample_points(pts, 20, "random", torch.Generator().manual_seed(0)).shape == (2, 20, 6)
    assert downsample_points(pts, 500, "fps").shape == (2, 200, 6)


# --- native <-> FAAS --------------------------------------------------------------------------------------
def test_native_faas_round_trip_inspire_with_mimic(reg, norm):
    from unidex_core import faas
    from unidex_core.policy.native import NativeActions, native_layout

    spec = reg.hands.get(HAND)
    lay = native_layout(spec, ["right"], norm)
    assert lay.dim == 9 + 6
    assert lay.names[9:] == ("right.thumb_proximal_yaw_joint", "right.thumb_proximal_pitch_joint",
                             "right.index_proximal_joint", "right.middle_proximal_joint", "right.ring_proximal_joint",
                             "right.pinky_proximal_joint")
    nat = NativeActions(lay).double()
    for k in ("enc_a", "enc_b", "dec_c", "dec_d"):
        setattr(nat, k, torch.as_tensor(getattr(lay, k)))
    yaw, pitch, idx, mid_, ring, pinky = 0.9, 0.45, 1.2, 0.3, 0.7, 1.4
    # the URDF limits of inspire: yaw [0, 1.308], pitch [0, 0.6], proximal joints [0, 1.47]
    q_n = [2 * yaw / 1.308 - 1, 2 * pitch / 0.6 - 1] + [2 * v / 1.47 - 1 for v in (idx, mid_, ring, pinky)]
    wrist = faas.pose9d_from_matrix(np.eye(4)) + np.array([0, 0, 0, 0, 0, 0, 0.01, -0.02, 0.03])
    native = torch.as_tensor(np.concatenate([wrist, q_n]))[None]
    base = torch.zeros(1, 82, dtype=torch.float64)
    f_n = nat.to_faas(native, base)
    raw = norm.unnormalize(f_n.numpy())[0]
    j = raw[faas.JOINTS["right"]]
    # FAAS slots by hand: thumb 1 yaw, 2 pitch, 3 = 1.334 pitch, 4 = 0.667 pitch (mimic); a finger's proximal slot
    # holds q, its intermediate slot q_int - 0.04545 with q_int = 1.06399 q - 0.04545 (mimic)
    want = {1: yaw, 2: pitch, 3: 1.334 * pitch, 4: 0.667 * pitch}
    for s, q in zip((7, 12, 17, 22), (idx, mid_, ring, pinky), strict=True):
        want[s], want[s + 1] = q, 1.06399 * q - 0.04545 - 0.04545
    for s, v in want.items():
        assert j[s] == pytest.approx(v, abs=1e-9), s
    np.testing.assert_allclose(raw[faas.WRIST["right"]], wrist, atol=1e-12)
    # the same vector from the hand's own encoder (all 12 joints, mimic applied); and back to native
    fm = faas.faas_map(spec, "right")
    q = fm.decode_joints(j)
    vec, _ = faas.encode(spec, {"right": q}, {"right": faas.matrix_from_pose9d(wrist)})
    driven = fm.mask
    assert sorted(np.flatnonzero(driven)) == sorted(want)
    np.testing.assert_allclose(vec[faas.JOINTS["right"]][driven], j[driven], atol=1e-9)
    torch.testing.assert_close(nat.to_native(torch.as_tensor(norm.normalize(vec))[None]), native, atol=1e-9, rtol=0)
    torch.testing.assert_close(nat.to_native(f_n), native, atol=1e-12, rtol=0)
    # untouched slots keep the base (the other side, unused slots)
    untouched = np.setdiff1d(np.arange(82), lay.dst)
    assert (f_n[0, untouched] == 0).all() and 18 + 0 in untouched and 9 in untouched


def test_native_policy_chunk_is_faas_and_holds_other_sides(use_reg, norm):
    from unidex_core import faas
    from unidex_policies.dp3.policy import FAMILY

    model = FAMILY.build(_cfg(), norm).eval()
    b, n = 2, 80
    state_raw = torch.zeros(b, 82)
    state_raw[:, faas.WRIST["right"]] = torch.as_tensor(faas.pose9d_from_matrix(np.eye(4)), dtype=torch.float32)
    state_raw[:, faas.WRIST["left"]] = state_raw[:, faas.WRIST["right"]]
    state_raw[:, 50 + 7] = 0.8  # a left joint: held
    batch = {"state": model.normalizer.normalize(state_raw), "state_raw": state_raw,
             "state_mask": torch.ones(b, 82, dtype=torch.bool), "points": torch.rand(b, n, 6)}
    out = model.predict_chunk(batch, generator=torch.Generator().manual_seed(0))
    assert out.shape == (b, 32, 82)
    raw = model.normalizer.unnormalize(out)
    torch.testing.assert_close(raw[..., faas.WRIST["left"]], state_raw[:, None, faas.WRIST["left"]].expand(-1, 32, -1))
    torch.testing.assert_close(raw[..., 50 + 7], torch.full((b, 32), 0.8))
    again = model.predict_chunk(batch, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(out, again)


def test_faas_action_space_trains_and_predicts_82d(use_reg, norm):
    from unidex_policies.dp3.policy import FAMILY

    model = FAMILY.build(FAMILY.make_config("tiny", action_space="faas", chunk_size=8), norm)
    assert model.native is None and model.net.action_dim == 82
    b = 2
    batch = {"state": torch.rand(b, 82) * 2 - 1, "state_raw": torch.zeros(b, 82),
             "state_mask": torch.ones(b, 82, dtype=torch.bool), "points": torch.rand(b, 300, 6),
             "actions": torch.rand(b, 8, 82) * 2 - 1, "action_mask": torch.rand(b, 8, 82) > 0.3}
    loss = model.loss(batch, generator=torch.Generator().manual_seed(0))
    loss.backward()
    assert torch.isfinite(loss) and model.net.unet.final_conv[1].weight.grad is not None
    out = model.predict_chunk(batch, generator=torch.Generator().manual_seed(0), num_steps=3)
    assert out.shape == (b, 8, 82) and out.abs().max() <= 1.0 + 1e-6  # clipped samples


# --- training ---------------------------------------------------------------------------------------------
def test_tiny_overfits_one_batch(use_reg, norm, ds):
    from unidex_core.policy.batch import ChunkSpec, TorchNormalizer, prepare_batch
    from unidex_core.policy.data import DatasetView, WindowDataset, collate
    from unidex_policies.dp3.policy import FAMILY

    torch.manual_seed(0)
    cfg = _cfg()
    model = FAMILY.build(cfg, norm)
    spec = ChunkSpec(cfg.chunk_size)
    wins = WindowDataset(DatasetView(ds), spec)
    batch = prepare_batch(collate([wins[i] for i in (0, 11, 33, 50)]), TorchNormalizer(norm), spec)
    g = torch.Generator().manual_seed(0)  # fresh noise and diffusion steps every step
    losses = train_losses(model, lambda: model.loss(batch, generator=g), 100)
    first, last = np.mean(losses[:5]), np.mean(losses[-10:])
    assert first / last > 5, (first, last)


def test_unidex_train_and_eval(use_reg, ds, tmp_path):
    cfg, _ = unidex_train_and_eval("dp3", HAND, ds, tmp_path)
    assert (cfg["hand"], cfg["sides"], cfg["native_dim"], cfg["action_space"]) == (HAND, ["right"], 15, "native")


@pytest.mark.integration
@pytest.mark.lerobot
def test_lerobot_train(ds, tmp_path, reg):
    saved, policy = lerobot_train_and_load("unidex_dp3", ds, tmp_path, reg)
    assert saved["hand"] == HAND and saved["native_dim"] == 15
    assert policy.config.hand == HAND and tuple(policy.config.sides) == ("right",)
