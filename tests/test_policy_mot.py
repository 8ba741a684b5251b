"""UniDex-VLA mixture of transformers and flow matching against hand-written references (official §4.1, §4.3, §4.4)."""

from __future__ import annotations

import math

import pytest
import torch

from unidex_policies.unidex_vla.config import UniDexVLAConfig
from unidex_policies.unidex_vla.flow import (
    euler_integrate,
    flow_interpolate,
    flow_target,
    guided_velocity,
    rtc_guidance_coefficient,
    rtc_prefix_weights,
    sinusoidal_time_embedding,
)
from unidex_policies.unidex_vla.mot import (
    GeGLU,
    GemmaRMSNorm,
    MixtureOfTransformers,
    block_attention_mask,
    position_ids,
)


# --- (b) block mask and position ids ---------------------------------------------------------------------------
def test_block_mask_hand_table():
    # 3 point tokens (valid), 2 text tokens of which the 2nd is padding, 1 proprio, 2 actions
    vlm_valid = torch.tensor([[True, True, True, True, False]])
    got = block_attention_mask(vlm_valid, num_proprio=1, num_actions=2)[0]
    T, F = True, False
    #            p0 p1 p2 t0 pad pr a0 a1      (keys)
    want = [[T, T, T, T, F, F, F, F],   # p0
            [T, T, T, T, F, F, F, F],   # p1
            [T, T, T, T, F, F, F, F],   # p2
            [T, T, T, T, F, F, F, F],   # t0
            [T, T, T, T, F, F, F, F],   # pad (query row: sees the valid vlm tokens; output unused)
            [T, T, T, T, F, T, F, F],   # proprio: vlm + itself
            [T, T, T, T, F, T, T, T],   # a0: vlm + proprio + all actions
            [T, T, T, T, F, T, T, T]]   # a1
    assert got.tolist() == want


def test_block_mask_per_sample_padding():
    vlm_valid = torch.tensor([[True, True, False], [True, True, True]])
    m = block_attention_mask(vlm_valid, 1, 1)
    assert m[0, :, 2].tolist() == [False] * 5
    assert m[1, :, 2].tolist() == [True] * 5


def test_position_ids_hand_lists():
    pos = position_ids(num_point_tokens=3, num_text_tokens=2, num_proprio=1, num_actions=2)
    assert pos["vlm"].tolist() == [1, 2, 2, 3, 4]
    assert pos["proprio"].tolist() == [1]
    assert pos["action"].tolist() == [2, 3]
    paper = UniDexVLAConfig(preset="paper", pc_drop_last_group=True)  # official 512 point tokens, 28 text
    pos = position_ids(paper.num_point_tokens, paper.max_text_tokens, 1, paper.chunk_size)
    assert pos["vlm"].tolist() == [1] + [2] * 511 + list(range(3, 31))
    assert pos["action"].tolist() == list(range(2, 32))


# --- (c) one layer of joint attention against a naive per-head reference -------------------------------------------
def _rms(x, w, eps):
    return x / torch.sqrt((x * x).mean(-1, keepdim=True) + eps) * (1 + w)


def _gelu_tanh(x):
    return 0.5 * x * (1 + torch.tanh(math.sqrt(2 / math.pi) * (x + 0.044715 * x ** 3)))


def _rope_naive(vec, p, theta):
    """Rotate-half RoPE of one head vector at position p, written out per frequency pair."""
    hd = vec.shape[0]
    half = hd // 2
    out = torch.empty_like(vec)
    for j in range(half):
        ang = p * theta ** (-(2 * j) / hd)
        c, s = math.cos(ang), math.sin(ang)
        out[j] = vec[j] * c - vec[j + half] * s
        out[j + half] = vec[j + half] * c + vec[j] * s
    return out


def _naive_layer(mot, embeds, positions, allowed, cfg):
    names = ["vlm", "proprio", "action"]
    nh, nkv, hd = cfg.n_heads, cfg.n_kv_heads, cfg.head_dim
    qs, ks, vs, lens = [], [], [], []
    for n in names:
        mix = getattr(mot, n)
        lay = mix.layers[0]
        x = embeds[n][0].double()
        h = _rms(x, lay.input_layernorm.weight.double(), cfg.rms_norm_eps)
        q = h @ lay.self_attn.q_proj.weight.double().T
        k = h @ lay.self_attn.k_proj.weight.double().T
        v = h @ lay.self_attn.v_proj.weight.double().T
        L = x.shape[0]
        q, k, v = q.view(L, nh, hd), k.view(L, nkv, hd), v.view(L, nkv, hd)
        theta = cfg.rope_theta_vlm if n == "vlm" else cfg.rope_theta_expert
        for i in range(L):
            p = float(positions[n][i])
            for hh in range(nh):
                q[i, hh] = _rope_naive(q[i, hh].clone(), p, theta)
            for hh in range(nkv):
                k[i, hh] = _rope_naive(k[i, hh].clone(), p, theta)
        qs.append(q), ks.append(k), vs.append(v), lens.append(L)
    q, k, v = torch.cat(qs), torch.cat(ks), torch.cat(vs)
    L = q.shape[0]
    att = torch.zeros(L, nh, hd, dtype=torch.float64)
    per_kv = nh // nkv
    for hh in range(nh):
        kvh = hh // per_kv  # MQA/GQA: query head hh reads kv head hh // (n_heads / n_kv_heads)
        for i in range(L):
            logits = []
            for j in range(L):
                s = float(q[i, hh] @ k[j, kvh]) / math.sqrt(hd)
                s = cfg.attn_logit_softcap * math.tanh(s / cfg.attn_logit_softcap)
                logits.append(s if allowed[0, i, j] else -math.inf)
            w = torch.softmax(torch.tensor(logits, dtype=torch.float64), 0)
            att[i, hh] = (w[:, None] * v[:, kvh]).sum(0)
    att = att.reshape(L, nh * hd)
    out, off = {}, 0
    for n, ln in zip(names, lens, strict=True):
        mix = getattr(mot, n)
        lay = mix.layers[0]
        x = embeds[n][0].double() + att[off:off + ln] @ lay.self_attn.o_proj.weight.double().T
        h = _rms(x, lay.post_attention_layernorm.weight.double(), cfg.rms_norm_eps)
        mlp = (_gelu_tanh(h @ lay.mlp.gate_proj.weight.double().T) * (h @ lay.mlp.up_proj.weight.double().T))
        x = x + mlp @ lay.mlp.down_proj.weight.double().T
        if hasattr(mix, "norm"):
            x = _rms(x, mix.norm.weight.double(), cfg.rms_norm_eps)
        out[n] = x
        off += ln
    return out


def test_joint_attention_layer_vs_naive():
    torch.manual_seed(0)
    cfg = UniDexVLAConfig(preset="tiny", n_layers=1, n_heads=4, n_kv_heads=2, head_dim=8, vlm_width=24,
                          vlm_mlp=40, expert_width=16, expert_mlp=32, vocab_size=11,
                          attn_logit_softcap=2.0)  # small cap: the tanh matters
    mot = MixtureOfTransformers(cfg)
    with torch.no_grad():
        for name, p in mot.named_parameters():
            if name.endswith("layernorm.weight") or name.endswith("norm.weight"):
                p.normal_(0, 0.5)  # exercise (1 + w)
            else:
                p.normal_(0, 0.4)
    lv, lp, la = 5, 1, 3
    embeds = {"vlm": torch.randn(1, lv, 24), "proprio": torch.randn(1, lp, 16), "action": torch.randn(1, la, 16)}
    pos = position_ids(3, 2, lp, la)
    allowed = block_attention_mask(torch.tensor([[True, True, True, True, False]]), lp, la)
    got = mot(embeds, pos, allowed, outputs=("vlm", "proprio", "action"))
    with torch.no_grad():
        want = _naive_layer(mot, embeds, pos, allowed, cfg)
    for n in ("vlm", "proprio", "action"):
        torch.testing.assert_close(got[n][0].double(), want[n], atol=1e-4, rtol=1e-4)


def test_rmsnorm_and_geglu_formulas():
    torch.manual_seed(1)
    norm = GemmaRMSNorm(7, eps=1e-6)
    with torch.no_grad():
        norm.weight.normal_()
    x = torch.randn(3, 7)
    want = x / torch.sqrt(x.pow(2).mean(-1, keepdim=True) + 1e-6) * (1 + norm.weight)
    torch.testing.assert_close(norm(x), want)
    assert torch.equal(GemmaRMSNorm(4).weight, torch.zeros(4))  # (1 + 0): identity scale at init
    mlp = GeGLU(5, 9)
    x = torch.randn(2, 5)
    g, u = x @ mlp.gate_proj.weight.T, x @ mlp.up_proj.weight.T
    torch.testing.assert_close(mlp(x), (_gelu_tanh(g) * u) @ mlp.down_proj.weight.T, atol=1e-6, rtol=1e-5)
    assert mlp.gate_proj.bias is None and mlp.down_proj.bias is None


def test_mot_kv_cache_matches_full():
    torch.manual_seed(2)
    cfg = UniDexVLAConfig(preset="tiny")
    mot = MixtureOfTransformers(cfg).eval()
    lv, la = 6, 4
    valid = torch.tensor([[True] * 6, [True] * 4 + [False] * 2])
    embeds = {"vlm": torch.randn(2, lv, cfg.vlm_width), "proprio": torch.randn(2, 1, cfg.expert_width),
              "action": torch.randn(2, la, cfg.expert_width)}
    pos = position_ids(3, 3, 1, la)
    allowed = block_attention_mask(valid, 1, la)
    full = mot(embeds, pos, allowed)["action"]
    lp = lv + 1
    prefix = {k: embeds[k] for k in ("vlm", "proprio")}
    _, cache = mot(prefix, pos, allowed[:, :lp, :lp], outputs=(), return_cache=True)
    assert len(cache) == cfg.n_layers and cache[0][0].shape == (2, cfg.n_kv_heads, lp, cfg.head_dim)
    step = mot({"action": embeds["action"]}, pos, allowed[:, lp:], cache=cache)["action"]
    torch.testing.assert_close(step, full, atol=1e-5, rtol=1e-5)


def test_module_names_mirror_gemma():
    mot = MixtureOfTransformers(UniDexVLAConfig(preset="tiny"))
    names = set(dict(mot.named_parameters()))
    for part in ("self_attn.q_proj", "self_attn.k_proj", "self_attn.v_proj", "self_attn.o_proj", "mlp.gate_proj",
                 "mlp.up_proj", "mlp.down_proj"):
        assert f"vlm.layers.1.{part}.weight" in names and f"action.layers.0.{part}.weight" in names
    assert {"vlm.embed_tokens.weight", "proprio.norm.weight", "action.norm.weight",
            "vlm.layers.0.input_layernorm.weight", "vlm.layers.0.post_attention_layernorm.weight"} <= names
    assert "vlm.norm.weight" not in names and not any(n.endswith(".bias") for n in names)


# --- (d) flow matching -----------------------------------------------------------------------------------------
def test_flow_interpolation_and_target_formulas():
    x0 = torch.tensor([[[1.0, -2.0]], [[0.5, 4.0]]])
    x1 = torch.tensor([[[3.0, 1.0]], [[-1.0, 2.0]]])
    t = torch.tensor([0.25, 0.8])
    s = 0.001
    want = torch.stack([(1 - (1 - s) * 0.25) * x0[0] + 0.25 * x1[0], (1 - (1 - s) * 0.8) * x0[1] + 0.8 * x1[1]])
    torch.testing.assert_close(flow_interpolate(x0, x1, t, s), want)
    torch.testing.assert_close(flow_target(x0, x1, s), x1 - 0.999 * x0)
    # u is d x_t / d t
    eps = 1e-3
    fd = (flow_interpolate(x0, x1, t + eps, s) - flow_interpolate(x0, x1, t - eps, s)) / (2 * eps)
    torch.testing.assert_close(fd, flow_target(x0, x1, s), atol=1e-3, rtol=1e-3)


def test_euler_constant_velocity_exact_and_clip():
    x0 = torch.randn(3, 4, 2)
    c = torch.randn(1, 4, 2)
    calls = []

    def vel(x, t):
        calls.append(t.clone())
        return c.expand_as(x)

    out = euler_integrate(vel, x0, 10)
    torch.testing.assert_close(out, x0 + c, atol=1e-6, rtol=1e-6)
    assert [round(float(t[0]), 6) for t in calls] == [round(k / 10, 6) for k in range(10)]
    assert calls[0].shape == (3,)
    big = euler_integrate(lambda x, t: torch.full_like(x, 500.0), torch.zeros(1, 2, 2), 10, clip=100.0)
    assert torch.equal(big, torch.full((1, 2, 2), 100.0))


def test_time_embedding_formula():
    t = torch.tensor([0.0, 0.3, 1.0])
    emb = sinusoidal_time_embedding(t, 8, max_period=100.0)
    assert emb.shape == (3, 8)
    f = [math.exp(-math.log(100.0) * k / 3) for k in range(4)]
    want = [[math.sin(tt * fk) for fk in f] + [math.cos(tt * fk) for fk in f] for tt in t.tolist()]
    torch.testing.assert_close(emb, torch.tensor(want), atol=1e-6, rtol=1e-6)


def test_rtc_prefix_weights_hand_values():
    H, d, s = 8, 2, 3
    w = rtc_prefix_weights(H, d, s).tolist()
    denom = H - s - d + 1  # 4
    want = []
    for i in range(H):
        if i < d:
            want.append(1.0)
        elif i < H - s:
            c = (H - s - i) / denom
            want.append(c * (math.exp(c) - 1) / (math.e - 1))
        else:
            want.append(0.0)
    assert w == pytest.approx(want, abs=1e-6)
    assert w[2] == pytest.approx(0.75 * (math.exp(0.75) - 1) / (math.e - 1), abs=1e-6)
    per = rtc_prefix_weights(H, torch.tensor([2, 0]), s)
    assert per.shape == (2, H) and per[0].tolist() == pytest.approx(want, abs=1e-6)
    assert per[1, 0] < 1.0
    with pytest.raises(ValueError):
        rtc_prefix_weights(H, 6, 3)


def test_rtc_guidance_coefficient_and_batch_independence():
    t = torch.tensor([0.0, 0.5, 0.9])
    got = rtc_guidance_coefficient(t, beta=5.0)
    assert got.tolist() == pytest.approx([5.0, 2.0, min(5.0, (0.81 + 0.01) / 0.09)])
    torch.manual_seed(3)
    A = torch.randn(4, 4)

    def vel(x, tt):  # a nonlinear per-sample field
        return torch.tanh(x @ A) * (1 + tt[:, None, None])

    x = torch.randn(3, 5, 4)
    tt = torch.full((3,), 0.3)
    prev = torch.randn(3, 5, 4)
    w = rtc_prefix_weights(5, 1, 2)
    batched = guided_velocity(vel, x, tt, prev, w, 5.0)
    for b in range(3):
        one = guided_velocity(vel, x[b:b + 1], tt[b:b + 1], prev[b:b + 1], w, 5.0)
        torch.testing.assert_close(batched[b:b + 1], one)
    # against the explicit formula: v + c * J^T [(Y - x1_hat) W], J = d x1_hat / d x_t
    b = 1
    xb = x[b].clone().requires_grad_(True)
    x1_hat = xb + 0.7 * vel(xb[None], tt[:1])[0]
    jac = torch.autograd.functional.jacobian(lambda z: z + 0.7 * vel(z[None], tt[:1])[0], x[b])  # (5,4,5,4)
    e = (prev[b] - x1_hat.detach()) * w[:, None]
    g = torch.einsum("ij,ijkl->kl", e, jac)
    want = vel(x[b][None], tt[:1])[0] + rtc_guidance_coefficient(tt[:1], 5.0)[0] * g
    torch.testing.assert_close(batched[b], want.detach(), atol=1e-5, rtol=1e-5)
