"""Uni3D point encoder of UniDex-VLA: grouping math, shapes, parameter counts, checkpoint layout and loading."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

pytest.importorskip("torch")
import torch  # noqa: E402

pytest.importorskip("timm")

from unidex_policies.unidex_vla.checkpoints import CheckpointError  # noqa: E402
from unidex_policies.unidex_vla.config import UniDexVLAConfig, param_counts  # noqa: E402
from unidex_policies.unidex_vla.grouping import farthest_point_sample, group, knn  # noqa: E402
from unidex_policies.unidex_vla.uni3d import Uni3DEncoder, load_uni3d_weights  # noqa: E402


# --- brute-force numpy references ----------------------------------------------------------------------
def np_fps(xyz: np.ndarray, k: int) -> np.ndarray:
    n = len(xyz)
    chosen = [0]
    dist = np.full(n, np.inf)
    for _ in range(k - 1):
        dist = np.minimum(dist, ((xyz - xyz[chosen[-1]]) ** 2).sum(-1))
        chosen.append(int(np.argmax(dist)))  # first maximum = lowest index
    return np.array(chosen)


def np_knn(xyz: np.ndarray, centres: np.ndarray, k: int) -> np.ndarray:
    d = ((centres[:, None, :] - xyz[None, :, :]) ** 2).sum(-1)
    return np.argsort(d, axis=1, kind="stable")[:, :k]


def cloud(b: int, n: int, seed: int = 0, dtype=torch.float32) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    xyz = torch.rand(b, n, 3, generator=g, dtype=torch.float64) * 0.6 - 0.3
    rgb = torch.rand(b, n, 3, generator=g, dtype=torch.float64)
    return torch.cat([xyz, rgb], -1).to(dtype)


# --- grouping ------------------------------------------------------------------------------------------
def test_fps_matches_numpy_reference():
    pts = cloud(3, 300, seed=1, dtype=torch.float64)[..., :3]
    idx = farthest_point_sample(pts, 40)
    assert idx.shape == (3, 40) and idx.dtype == torch.long
    for b in range(3):
        ref = np_fps(pts[b].numpy(), 40)
        assert idx[b].tolist() == ref.tolist()
        assert idx[b, 0] == 0 and len(set(idx[b].tolist())) == 40


def test_fps_ties_take_lowest_index():
    pts = torch.tensor([[[0.0, 0, 0], [1, 0, 0], [-1, 0, 0], [1, 0, 0]]])
    assert farthest_point_sample(pts, 2).tolist() == [[0, 1]]


def test_fps_matches_fpsample():
    fpsample = pytest.importorskip("fpsample")
    pts = cloud(2, 500, seed=2)[..., :3]
    idx = farthest_point_sample(pts, 64)
    for b in range(2):
        ref = fpsample.fps_sampling(pts[b].numpy(), 64, start_idx=0)
        assert idx[b].tolist() == [int(i) for i in ref]


def test_fps_rejects_too_many_samples():
    with pytest.raises(ValueError, match="cannot take"):
        farthest_point_sample(torch.zeros(1, 4, 3), 5)


def test_knn_matches_numpy_and_includes_centre():
    pts = cloud(2, 200, seed=3, dtype=torch.float64)[..., :3]
    cidx = farthest_point_sample(pts, 16)
    centres = torch.stack([pts[b, cidx[b]] for b in range(2)])
    nn_idx = knn(pts, centres, 12)
    assert nn_idx.shape == (2, 16, 12)
    for b in range(2):
        ref = np_knn(pts[b].numpy(), centres[b].numpy(), 12)
        assert nn_idx[b].tolist() == ref.tolist()
        assert nn_idx[b, :, 0].tolist() == cidx[b].tolist()  # each centre is its own nearest neighbour


def test_group_relative_xyz_and_colour():
    pts = cloud(2, 256, seed=4, dtype=torch.float64)
    nb, centres = group(pts, 8, 10)
    assert nb.shape == (2, 8, 10, 6) and centres.shape == (2, 8, 3)
    for b in range(2):
        p = pts[b].numpy()
        cidx = np_fps(p[:, :3], 8)
        np.testing.assert_array_equal(centres[b].numpy(), p[cidx, :3])
        kidx = np_knn(p[:, :3], p[cidx, :3], 10)
        np.testing.assert_allclose(nb[b, ..., :3].numpy(), p[kidx, :3] - p[cidx, None, :3])
        np.testing.assert_array_equal(nb[b, ..., 3:].numpy(), p[kidx, 3:])
    np.testing.assert_array_equal(nb[:, :, 0, :3].numpy(), 0.0)


# --- encoder --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("preset", ["tiny", "small"])
def test_output_shape_and_param_count(preset):
    cfg = UniDexVLAConfig(preset=preset)
    enc = Uni3DEncoder(cfg).eval()
    n = max(cfg.pc_groups * 2, 300)
    with torch.no_grad():
        out = enc(cloud(2, n))
    assert out.shape == (2, cfg.num_point_tokens, cfg.pc_width) == (2, cfg.pc_groups + 1, cfg.pc_width)
    assert torch.isfinite(out).all()
    assert sum(p.numel() for p in enc.parameters()) == param_counts(cfg)["uni3d"]


def test_paper_encoder_param_count_on_meta():
    cfg = UniDexVLAConfig(preset="paper")
    with torch.device("meta"):
        enc = Uni3DEncoder(cfg)
    n = sum(p.numel() for p in enc.parameters())
    assert n == param_counts(cfg)["uni3d"]
    assert 0.29e9 < n < 0.31e9


@pytest.mark.parametrize("preset,timm_name",
                         [("small", "eva02_tiny_patch14_224"), ("paper", "eva02_large_patch14_448")])
def test_block_keys_match_timm_eva(preset, timm_name):
    import timm

    cfg = UniDexVLAConfig(preset=preset)
    with torch.device("meta"):
        enc = Uni3DEncoder(cfg)
        eva = timm.create_model(timm_name, pretrained=False)
    ours = {k: tuple(v.shape) for k, v in enc.state_dict().items() if k.startswith("visual.")}
    theirs = {f"visual.{k}": tuple(v.shape) for k, v in eva.state_dict().items() if k.startswith("blocks.")}
    assert ours == theirs
    top = {k.split(".")[0] for k in enc.state_dict()}
    assert top == {"encoder", "encoder2trans", "cls_token", "cls_pos", "pos_embed", "visual"}


@pytest.mark.parametrize("variant", ["b", "s", "g"])
def test_variant_dims_match_timm(variant):
    import timm

    names = {"ti": "eva02_tiny_patch14_224", "s": "eva02_small_patch14_224", "b": "eva02_base_patch14_448",
             "l": "eva02_large_patch14_448", "g": "eva_giant_patch14_560"}
    cfg = UniDexVLAConfig(preset="paper", pc_variant=variant)
    with torch.device("meta"):
        enc = Uni3DEncoder(cfg)
        eva = timm.create_model(names[variant], pretrained=False)
    assert cfg.pc_width == eva.embed_dim and cfg.pc_depth == len(eva.blocks)
    assert cfg.pc_heads == eva.blocks[0].attn.num_heads
    blk = {k: tuple(v.shape) for k, v in enc.visual.blocks[0].state_dict().items()}
    assert blk == {k: tuple(v.shape) for k, v in eva.blocks[0].state_dict().items()}


def test_drop_last_group():
    cfg = UniDexVLAConfig(preset="tiny", pc_drop_last_group=True)
    full_cfg = UniDexVLAConfig(preset="tiny")
    torch.manual_seed(0)
    enc = Uni3DEncoder(cfg).eval()
    full = Uni3DEncoder(full_cfg).eval()
    full.load_state_dict(enc.state_dict())
    x = cloud(2, 200, seed=5)
    with torch.no_grad():
        a, b = enc(x), full(x)
    assert a.shape == (2, cfg.pc_groups, cfg.pc_width) == (2, cfg.num_point_tokens, cfg.pc_width)
    torch.testing.assert_close(a, b[:, :-1])


def test_xyz_only_encoder():
    cfg = UniDexVLAConfig(preset="tiny", pc_use_rgb=False)
    enc = Uni3DEncoder(cfg).eval()
    assert enc.encoder.first_conv[0].in_channels == 3
    assert sum(p.numel() for p in enc.parameters()) == param_counts(cfg)["uni3d"]
    x = cloud(1, 200, seed=6)
    with torch.no_grad():
        a = enc(x)
        x2 = x.clone()
        x2[..., 3:] = torch.rand_like(x2[..., 3:])
        torch.testing.assert_close(a, enc(x2))  # colour ignored
        assert enc(x[..., :3]).shape == a.shape


def test_rejects_missing_colour():
    enc = Uni3DEncoder(UniDexVLAConfig(preset="tiny"))
    with pytest.raises(ValueError, match="rgb"):
        enc(torch.zeros(1, 100, 3))


def test_permutation_invariance_with_point0_first():
    cfg = UniDexVLAConfig(preset="tiny")
    torch.manual_seed(1)
    enc = Uni3DEncoder(cfg).eval()
    x = cloud(2, 400, seed=7)
    rest = 1 + torch.randperm(399, generator=torch.Generator().manual_seed(3))
    perm = torch.cat([torch.zeros(1, dtype=torch.long), rest])
    with torch.no_grad():
        torch.testing.assert_close(enc(x), enc(x[:, perm]), atol=1e-5, rtol=1e-5)


def _randomise_bn(enc, seed=0):
    g = torch.Generator().manual_seed(seed)
    for bn in (enc.encoder.first_conv[1], enc.encoder.second_conv[1]):
        c = bn.num_features
        bn.running_mean.copy_(torch.randn(c, generator=g) * 0.1)
        bn.running_var.copy_(torch.rand(c, generator=g) + 0.5)
        with torch.no_grad():
            bn.weight.copy_(torch.rand(c, generator=g) + 0.5)
            bn.bias.copy_(torch.randn(c, generator=g) * 0.1)


def test_patch_encoder_and_positions_against_numpy():
    """One group by hand: numpy FPS/kNN, Conv1d(kernel 1) = matmul, BN in eval mode, max-pools, GELU MLP."""
    cfg = UniDexVLAConfig(preset="tiny")
    torch.manual_seed(2)
    enc = Uni3DEncoder(cfg).eval()
    _randomise_bn(enc)
    x = cloud(1, 300, seed=8)
    seen = {}
    enc.visual.blocks[0].register_forward_pre_hook(lambda m, args: seen.setdefault("x", args[0].detach()))
    with torch.no_grad():
        enc(x)
    tokens = seen["x"][0].double().numpy()  # (G + 1, W): input of the first EVA block

    sd = {k: v.double().numpy() for k, v in enc.state_dict().items()}
    p = x[0].double().numpy()
    cidx = np_fps(p[:, :3], cfg.pc_groups)
    kidx = np_knn(p[:, :3], p[cidx, :3], cfg.pc_group_size)

    def conv(h, name):  # h (K, cin); Conv1d with kernel 1
        return h @ sd[f"{name}.weight"][:, :, 0].T + sd[f"{name}.bias"]

    def bn(h, name):
        return (h - sd[f"{name}.running_mean"]) / np.sqrt(sd[f"{name}.running_var"] + 1e-5) * sd[f"{name}.weight"] \
            + sd[f"{name}.bias"]

    def gelu(h):
        return 0.5 * h * (1 + np.vectorize(math.erf)(h / math.sqrt(2)))

    for g in (0, 7, cfg.pc_groups - 1):
        c = p[cidx[g], :3]
        feat = np.concatenate([p[kidx[g], :3] - c, p[kidx[g], 3:]], axis=1)  # (K, 6)
        f = conv(np.maximum(bn(conv(feat, "encoder.first_conv.0"), "encoder.first_conv.1"), 0), "encoder.first_conv.3")
        f = np.concatenate([np.broadcast_to(f.max(0), f.shape), f], axis=1)  # global first, then per point
        f = conv(np.maximum(bn(conv(f, "encoder.second_conv.0"), "encoder.second_conv.1"), 0), "encoder.second_conv.3")
        tok = f.max(0) @ sd["encoder2trans.weight"].T + sd["encoder2trans.bias"]
        pos = gelu(c @ sd["pos_embed.0.weight"].T + sd["pos_embed.0.bias"]) @ sd["pos_embed.2.weight"].T \
            + sd["pos_embed.2.bias"]
        np.testing.assert_allclose(tokens[1 + g], tok + pos, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(tokens[0], sd["cls_token"][0, 0] + sd["cls_pos"][0, 0], rtol=1e-6)


def test_gradients_flow_and_train_mode():
    cfg = UniDexVLAConfig(preset="tiny")
    enc = Uni3DEncoder(cfg).train()
    out = enc(cloud(2, 200, seed=9))
    out.square().mean().backward()
    assert enc.cls_token.grad is not None and enc.encoder.first_conv[0].weight.grad is not None
    assert enc.visual.blocks[-1].mlp.fc2.weight.grad is not None


# --- checkpoint loading -----------------------------------------------------------------------------------
def _official_layout(enc) -> dict:
    """A full Uni3D checkpoint for ``enc``: point_encoder.* (+ unused timm keys) and foreign top-level keys."""
    sd = {f"point_encoder.{k}": torch.randn_like(v.float()).to(v.dtype) if v.is_floating_point() else v.clone()
          for k, v in enc.state_dict().items()}
    w = enc.cfg.pc_width
    sd.update({
        "point_encoder.visual.patch_embed.proj.weight": torch.zeros(w, 3, 14, 14),
        "point_encoder.visual.patch_embed.proj.bias": torch.zeros(w),
        "point_encoder.visual.pos_embed": torch.zeros(1, 257, w),
        "point_encoder.visual.cls_token": torch.zeros(1, 1, w),
        "point_encoder.visual.norm.weight": torch.ones(w),
        "point_encoder.visual.fc_norm.weight": torch.ones(w),
        "point_encoder.visual.head.weight": torch.zeros(10, w),
        "point_encoder.trans2embed.weight": torch.zeros(1024, w),
        "point_encoder.trans2embed.bias": torch.zeros(1024),
        "logit_scale": torch.tensor(2.0),
    })
    return sd


def test_load_official_layout(tmp_path):
    cfg = UniDexVLAConfig(preset="tiny")
    src = Uni3DEncoder(cfg)
    sd = _official_layout(src)
    path = tmp_path / "model.pt"
    torch.save({"module": sd, "epoch": 3}, path)
    dst = Uni3DEncoder(cfg)
    report = load_uni3d_weights(dst, path)
    for k, v in dst.state_dict().items():
        torch.testing.assert_close(v, sd[f"point_encoder.{k}"])
    assert len(report.loaded) == len(dst.state_dict())
    assert "point_encoder.visual.patch_embed.proj.weight" not in report.ignored  # reported after stripping
    assert "visual.patch_embed.proj.weight" in report.ignored and "trans2embed.bias" in report.ignored
    assert "visual.norm.weight" in report.ignored and "visual.head.weight" in report.ignored
    assert "logit_scale" in report.ignored and "point_encoder" in report.ignored["logit_scale"]


def test_load_stripped_keys_and_missing_bn_counter(tmp_path):
    cfg = UniDexVLAConfig(preset="tiny")
    src = Uni3DEncoder(cfg)
    sd = {k: v for k, v in src.state_dict().items() if not k.endswith("num_batches_tracked")}
    path = tmp_path / "stripped.pt"
    torch.save(sd, path)
    dst = Uni3DEncoder(cfg)
    load_uni3d_weights(dst, path)
    torch.testing.assert_close(dst.cls_pos, src.cls_pos)


def test_load_mismatch_names_all_keys(tmp_path):
    cfg = UniDexVLAConfig(preset="tiny")
    sd = _official_layout(Uni3DEncoder(cfg))
    del sd["point_encoder.encoder2trans.bias"]
    sd["point_encoder.visual.blocks.9.attn.proj.weight"] = torch.zeros(4, 4)
    sd["point_encoder.cls_pos"] = torch.zeros(1, 1, cfg.pc_width + 1)
    path = tmp_path / "bad.pt"
    torch.save(sd, path)
    dst = Uni3DEncoder(cfg)
    before = dst.cls_token.detach().clone()
    with pytest.raises(CheckpointError) as err:
        load_uni3d_weights(dst, path)
    msg = str(err.value)
    assert "encoder2trans.bias" in msg and "missing" in msg
    assert "visual.blocks.9.attn.proj.weight" in msg and "unexpected" in msg
    assert "cls_pos" in msg and "wrong shape" in msg and str(path) in msg
    torch.testing.assert_close(dst.cls_token, before)  # nothing copied


def test_load_missing_file(tmp_path):
    with pytest.raises(CheckpointError, match="does not exist"):
        load_uni3d_weights(Uni3DEncoder(UniDexVLAConfig(preset="tiny")), tmp_path / "nope.pt")


class _Evil:
    def __init__(self, target):
        self.target = target

    def __reduce__(self):
        return (os.system, (f"touch {self.target}",))


def test_load_refuses_code_pickles(tmp_path):
    target = tmp_path / "pwned"
    path = tmp_path / "evil.pt"
    torch.save({"point_encoder.cls_token": torch.zeros(1, 1, 64), "x": _Evil(target)}, path)
    assert not target.exists()
    with pytest.raises(CheckpointError, match="weights-only"):
        load_uni3d_weights(Uni3DEncoder(UniDexVLAConfig(preset="tiny")), path)
    assert not target.exists()
