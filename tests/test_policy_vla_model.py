"""UniDex-VLA model: KV cache exactness, parameter counts, PaliGemma import, masked loss and overfitting."""

from __future__ import annotations

import json

import pytest
import torch

from policy_support import train_losses
from unidex_policies.unidex_vla.checkpoints import CheckpointError
from unidex_policies.unidex_vla.config import UniDexVLAConfig, param_counts
from unidex_policies.unidex_vla.model import UniDexVLAModel

try:
    from unidex_policies.unidex_vla.uni3d import Uni3DEncoder  # noqa: F401

    HAVE_UNI3D = True
except ImportError:  # the colleague's encoder is not there yet
    HAVE_UNI3D = False


class StandInEncoder(torch.nn.Module):
    """(B, N, 6) -> (B, num_point_tokens, pc_width) from the first points (stands in for Uni3D)."""

    def __init__(self, cfg):
        super().__init__()
        self.p = cfg.num_point_tokens
        self.lin = torch.nn.Linear(6, cfg.pc_width)

    def forward(self, points):
        return self.lin(points[:, : self.p])


def build(cfg):
    return UniDexVLAModel(cfg) if HAVE_UNI3D else UniDexVLAModel(cfg, point_encoder=StandInEncoder(cfg))


def batch(cfg, b=2, n=256, seed=0):
    g = torch.Generator().manual_seed(seed)
    pts = torch.cat([torch.rand(b, n, 3, generator=g) - 0.5, torch.rand(b, n, 3, generator=g)], -1)
    ids = torch.randint(0, cfg.vocab_size - 1, (b, cfg.max_text_tokens), generator=g)
    mask = torch.ones(b, cfg.max_text_tokens, dtype=torch.bool)
    mask[-1, cfg.max_text_tokens // 2:] = False  # last sample right-padded
    state = torch.randn(b, cfg.state_dim, generator=g)
    actions = torch.randn(b, cfg.chunk_size, cfg.action_dim, generator=g)
    return pts, ids, mask, state, actions


# --- (a) KV cache ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("preset", ["tiny", "small"])
def test_kv_cache_equals_uncached(preset):
    torch.manual_seed(0)
    cfg = UniDexVLAConfig(preset=preset)
    model = build(cfg).eval()
    pts, ids, mask, state, _ = batch(cfg, n=512 if preset == "small" else 256)
    noise = torch.randn(2, cfg.chunk_size, cfg.action_dim)
    steps = 10 if preset == "tiny" else 3
    a = model.sample_actions(pts, ids, mask, state, noise=noise, num_steps=steps)
    b = model.sample_actions(pts, ids, mask, state, noise=noise, num_steps=steps, use_kv_cache=False)
    assert a.shape == (2, cfg.chunk_size, cfg.action_dim)
    torch.testing.assert_close(a, b, atol=1e-4, rtol=0)
    # the text matters, the padded tokens do not
    ids2 = ids.clone()
    ids2[1, ~mask[1]] = (ids2[1, ~mask[1]] + 1) % (cfg.vocab_size - 1)
    c = model.sample_actions(pts, ids2, mask, state, noise=noise, num_steps=steps)
    torch.testing.assert_close(c, a, atol=1e-5, rtol=0)
    ids2[1, 1] = (ids2[1, 1] + 1) % (cfg.vocab_size - 1)
    d = model.sample_actions(pts, ids2, mask, state, noise=noise, num_steps=steps)
    assert (d[1] - a[1]).abs().max() > 1e-5 and torch.allclose(d[0], a[0], atol=1e-5)


def test_real_time_chunking_batch_and_cache():
    torch.manual_seed(1)
    cfg = UniDexVLAConfig(preset="tiny")
    model = build(cfg).eval()
    pts, ids, mask, state, prev = batch(cfg, b=3)
    noise = torch.randn(3, cfg.chunk_size, cfg.action_dim)
    kw = dict(prev_chunk=prev, delay=3, execution_horizon=10, beta=5.0, num_steps=5)
    a = model.sample_actions(pts, ids, mask, state, noise=noise, **kw)
    b = model.sample_actions(pts, ids, mask, state, noise=noise, use_kv_cache=False, **kw)
    torch.testing.assert_close(a, b, atol=1e-4, rtol=0)
    plain = model.sample_actions(pts, ids, mask, state, noise=noise, num_steps=5)
    # guidance pulls the frozen prefix (i < delay) towards the previous chunk
    assert (a[:, :3] - prev[:, :3]).abs().mean() < (plain[:, :3] - prev[:, :3]).abs().mean()
    for i in range(3):  # batch-size independent (the official works only for batch 1)
        one = model.sample_actions(pts[i:i + 1], ids[i:i + 1], mask[i:i + 1], state[i:i + 1],
                                   noise=noise[i:i + 1], **dict(kw, prev_chunk=prev[i:i + 1]))
        torch.testing.assert_close(one[0], a[i], atol=1e-4, rtol=0)
    with pytest.raises(ValueError):
        model.sample_actions(pts, ids, mask, state, prev_chunk=prev, delay=2)


# --- (e) parameter counts -------------------------------------------------------------------------------------------
def _parts(model):
    n = lambda m: sum(p.numel() for p in m.parameters())  # noqa: E731
    return {"uni3d": n(model.point_encoder), "projector": n(model.projector), "vlm": n(model.mot.vlm),
            "proprio_expert": n(model.mot.proprio), "action_expert": n(model.mot.action),
            "heads": n(model.proprio_encoder) + n(model.action_encoder) + n(model.action_decoder)}


@pytest.mark.parametrize("preset", ["tiny", "small", "paper"])
def test_param_counts_match_formula(preset):
    cfg = UniDexVLAConfig(preset=preset)
    if preset == "paper":
        with torch.device("meta"):
            model = build(cfg)
    else:
        model = build(cfg)
    want = param_counts(cfg)
    got = _parts(model)
    keys = list(got) if HAVE_UNI3D else [k for k in got if k != "uni3d"]
    assert {k: got[k] for k in keys} == {k: want[k] for k in keys}
    assert got["vlm"] + got["proprio_expert"] + got["action_expert"] == want["backbone"]
    if HAVE_UNI3D:
        assert sum(p.numel() for p in model.parameters()) == want["total"]
    if preset == "paper":
        assert 3.05e9 < want["backbone"] < 3.2e9  # Gemma-2B ~2.5 B + two ~0.31 B experts (§4.3)
        assert 0.29e9 < want["uni3d"] < 0.32e9  # Uni3D-L ~0.30 B


# --- (f) PaliGemma import -----------------------------------------------------------------------------------------
def _hf_state(vlm, layout):
    lang = "language_model.model." if layout == "classic" else "model.language_model."
    top = "" if layout == "classic" else "model."
    g = torch.Generator().manual_seed(5)
    state = {lang + k: torch.randn(v.shape, generator=g) for k, v in vlm.state_dict().items()}
    d = vlm.dim
    state[lang + "norm.weight"] = torch.randn(d, generator=g)
    state[("language_model." if layout == "classic" else "") + "lm_head.weight"] = torch.randn(
        vlm.embed_tokens.weight.shape, generator=g)
    state[top + "vision_tower.vision_model.embeddings.patch_embedding.weight"] = torch.randn(8, 3, 2, 2)
    state[top + "vision_tower.vision_model.post_layernorm.weight"] = torch.randn(8)
    state[top + "multi_modal_projector.linear.weight"] = torch.randn(d, 8)
    state[top + "multi_modal_projector.linear.bias"] = torch.randn(d)
    return state


def _write_sharded(folder, state):
    from safetensors.torch import save_file

    keys = sorted(state)
    half = len(keys) // 2
    shards = {"model-00001-of-00002.safetensors": keys[:half], "model-00002-of-00002.safetensors": keys[half:]}
    weight_map = {}
    for name, ks in shards.items():
        save_file({k: state[k].contiguous() for k in ks}, str(folder / name))
        weight_map.update({k: name for k in ks})
    (folder / "model.safetensors.index.json").write_text(json.dumps({"metadata": {}, "weight_map": weight_map}))


@pytest.mark.parametrize("layout", ["classic", "new"])
def test_paligemma_import(tmp_path, layout):
    cfg = UniDexVLAConfig(preset="tiny", paligemma_path=str(tmp_path))
    model = build(cfg)
    state = _hf_state(model.mot.vlm, layout)
    _write_sharded(tmp_path, state)
    reports = model.load_pretrained()
    rep = reports["paligemma"]
    lang = "language_model.model." if layout == "classic" else "model.language_model."
    for k, v in model.mot.vlm.state_dict().items():
        assert torch.equal(v, state[lang + k]), k
    ignored = rep.ignored
    assert set(ignored) == {k for k in state if not k.startswith(lang) or k == lang + "norm.weight"}
    assert "point-cloud" in ignored[next(k for k in ignored if "vision_tower" in k)]
    assert "no final norm" in ignored[lang + "norm.weight"]
    assert "tied" in ignored[next(k for k in ignored if "lm_head" in k)]
    assert len(rep.loaded) == len(model.mot.vlm.state_dict())


def test_paligemma_import_strict(tmp_path):
    from unidex_policies.unidex_vla.paligemma import load_paligemma_weights

    cfg = UniDexVLAConfig(preset="tiny")
    model = build(cfg)
    state = _hf_state(model.mot.vlm, "classic")
    missing = "language_model.model.layers.1.mlp.up_proj.weight"
    del state[missing]
    extra = "language_model.model.layers.0.self_attn.rotary_emb.extra"
    state[extra] = torch.zeros(3)
    wrong = "language_model.model.layers.0.self_attn.k_proj.weight"
    state[wrong] = torch.zeros(5, 5)
    _write_sharded(tmp_path, state)
    before = model.mot.vlm.layers[0].self_attn.q_proj.weight.clone()
    with pytest.raises(CheckpointError) as err:
        load_paligemma_weights(model.mot.vlm, tmp_path)
    msg = str(err.value)
    assert "layers.1.mlp.up_proj.weight" in msg and "rotary_emb.extra" in msg and "layers.0.self_attn.k_proj" in msg
    assert "missing" in msg and "unexpected" in msg and "wrong shape" in msg
    assert torch.equal(model.mot.vlm.layers[0].self_attn.q_proj.weight, before)  # nothing copied
    (tmp_path / "model-00002-of-00002.safetensors").unlink()
    with pytest.raises(CheckpointError, match="missing"):
        load_paligemma_weights(model.mot.vlm, tmp_path)
    with pytest.raises(CheckpointError, match="does not exist"):
        load_paligemma_weights(model.mot.vlm, tmp_path / "nope")


def test_freeze_official():
    cfg = UniDexVLAConfig(preset="tiny")
    model = build(cfg)
    frozen = set(model.freeze_official())
    last = cfg.n_layers - 1
    want = {"mot.vlm.embed_tokens.weight"} | {
        f"mot.vlm.layers.{last}.{p}.weight" for p in
        ("self_attn.o_proj", "self_attn.v_proj", "mlp.gate_proj", "mlp.up_proj", "mlp.down_proj",
         "post_attention_layernorm")}
    assert frozen == want
    assert model.mot.vlm.layers[last].self_attn.q_proj.weight.requires_grad
    assert model.mot.vlm.layers[last].self_attn.k_proj.weight.requires_grad
    assert model.mot.vlm.layers[0].self_attn.v_proj.weight.requires_grad


# --- (g) loss: mask, gradients, overfitting -------------------------------------------------------------------------
def test_loss_mask_and_gradient_isolation():
    torch.manual_seed(2)
    cfg = UniDexVLAConfig(preset="tiny")
    model = build(cfg)
    pts, ids, mask, state, actions = batch(cfg)
    noise = torch.randn_like(actions)
    t = torch.tensor([0.3, 0.7])
    lm = torch.rand(actions.shape) > 0.4
    captured = {}

    def hook(_m, _i, out):
        out.retain_grad()
        captured["v"] = out

    h = model.action_decoder.register_forward_hook(hook)
    loss = model.loss(pts, ids, mask, state, actions, lm, noise=noise, time=t)
    loss.backward()
    h.remove()
    v = captured["v"]
    u = actions - (1 - cfg.flow_sigma_min) * noise
    want = ((v.detach() - u) ** 2)[lm].mean()
    torch.testing.assert_close(loss.detach(), want)
    assert torch.all(v.grad[~lm] == 0) and torch.all(v.grad[lm] != 0)
    # None = the official plain mean
    full = model.loss(pts, ids, mask, state, actions, None, noise=noise, time=t)
    v2 = model.velocity(model._prefix_embeds(pts, ids, state),
                        (1 - (1 - cfg.flow_sigma_min) * t[:, None, None]) * noise + t[:, None, None] * actions,
                        t, model._mask(mask), model._positions("cpu"))
    torch.testing.assert_close(full, ((v2 - u) ** 2).mean())


def test_tiny_overfits_one_batch():
    torch.manual_seed(3)
    cfg = UniDexVLAConfig(preset="tiny", chunk_size=8, action_dim=16, state_dim=16)
    model = build(cfg)
    pts, ids, mask, state, actions = batch(cfg, n=64)
    noise = torch.randn_like(actions)
    t = torch.tensor([0.2, 0.6])
    lm = torch.ones_like(actions, dtype=torch.bool)
    lm[:, :, 12:] = False  # e.g. unused slots
    # > 10x by ~25 steps at lr 1e-3 (measured: ~70x at 30)
    losses = train_losses(model, lambda: model.loss(pts, ids, mask, state, actions, lm, noise=noise, time=t), 50,
                          lr=1e-3, optimizer=torch.optim.Adam)
    assert losses[-1] < losses[0] / 10, (losses[0], losses[-1])


def test_with_real_prompt_tokenizer():
    tok = pytest.importorskip("unidex_policies.unidex_vla.tokenizer")
    torch.manual_seed(4)
    cfg = UniDexVLAConfig(preset="tiny")
    model = build(cfg).eval()
    ids, tmask = tok.PromptTokenizer.from_config(cfg).encode(["pick up the cup\n", "go"])
    pts, _, _, state, actions = batch(cfg)
    noise = torch.randn_like(actions)
    a = model.sample_actions(pts, ids, tmask, state, noise=noise, num_steps=2)
    b = model.sample_actions(pts, ids, tmask, state, noise=noise, num_steps=2, use_kv_cache=False)
    torch.testing.assert_close(a, b, atol=1e-4, rtol=0)
    assert torch.isfinite(model.loss(pts, ids, tmask, state, actions)).item()
