"""π0 (unidex_policies/pi0) against lerobot's PI0: the importer against the real state-dict layout of lerobot's
PI0Policy (built on the meta device), the whole network against lerobot's PI0Pytorch at a tiny scale (same weights
through our importer: per-element loss and sampled chunk), π0's time sampling against scipy's Beta, the time
embedding and the resize against lerobot's functions, parameter counts, ``unidex train``/``unidex eval`` and
``lerobot-train --policy.type=unidex_pi0``.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("transformers")
pytest.importorskip("lerobot")

from policy_support import (  # noqa: E402
    lerobot_train_and_load,
    policy_fixtures,
    train_losses,
    unidex_train_and_eval,
    write_policy_dataset,
)

HAND = "inspire"


reg, use_reg, norm = policy_fixtures("pi0", HAND)


@pytest.fixture(scope="module")
def ds(reg, tmp_path_factory) -> Path:
    return write_policy_dataset(tmp_path_factory.mktemp("pi0") / "ds", reg.hands.get(HAND), lengths=(40, 36),
                                points=16, image_size=(64, 64))


# --- registration and parameter counts ----------------------------------------------------------------
def test_spec_lists_without_torch():
    code = ("import sys; from unidex_policies.pi0 import policy_spec; s = policy_spec(); "
            "assert 'torch' not in sys.modules, 'torch imported'; "
            "print(s.lerobot_type, s.inputs, [(p.name, p.parameters) for p in s.presets])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.startswith("unidex_pi0 ('image', 'state', 'language')")


@pytest.mark.parametrize("preset", ["tiny", "paper"])
def test_param_counts_match_built_models(preset):
    from unidex_policies.pi0 import policy_spec
    from unidex_policies.pi0.config import Pi0Config, param_counts
    from unidex_policies.pi0.model import Pi0Model

    cfg = Pi0Config(preset=preset)
    with torch.device("meta" if preset == "paper" else "cpu"):
        model = Pi0Model(cfg)
    counts = param_counts(cfg)
    parts = {"vision": model.vision_tower, "projector": model.projector, "vlm": model.mot.vlm,
             "action_expert": model.mot.action}
    for k, mod in parts.items():
        assert sum(p.numel() for p in mod.parameters()) == counts[k], k
    assert sum(p.numel() for p in model.parameters()) == counts["total"]
    assert policy_spec().preset(preset).parameters == counts["total"]
    assert not hasattr(model.mot, "proprio")  # pi0's state token runs through the action expert


def test_lerobot_type_does_not_collide():
    import lerobot.policies  # noqa: F401  (lerobot's own types)
    from lerobot.configs.policies import PreTrainedConfig

    import unidex_policies.pi0.configuration_unidex_pi0  # noqa: F401

    choices = PreTrainedConfig.get_known_choices()
    assert "pi0" in choices and "unidex_pi0" in choices
    assert choices["pi0"] is not choices["unidex_pi0"]


# --- lerobot's PI0 as the reference -------------------------------------------------------------------
@contextlib.contextmanager
def _lerobot_pi0_builders(tiny: dict | None = None):
    """Patch lerobot's pi0 builders within the block only: ``PI0Pytorch.to`` becomes a no-op (PI0Policy's
    constructor moves the model to ``config.device``, which fails on meta); with ``tiny`` the Gemma variants, the
    SigLIP sizes and the projector width (hard-coded 2048 in lerobot) come from ``tiny``."""
    from lerobot.policies.pi0 import modeling_pi0 as m

    saved = {k: getattr(m, k) for k in ("get_gemma_config", "CONFIG_MAPPING",
                                        "PaliGemmaForConditionalGenerationWithPiGemma")}
    to = m.PI0Pytorch.to
    m.PI0Pytorch.to = lambda self, *a, **k: self
    try:
        if tiny is not None:
            base, pali = saved["CONFIG_MAPPING"], saved["PaliGemmaForConditionalGenerationWithPiGemma"]
            m.get_gemma_config = lambda variant: m.GemmaConfig(**tiny[variant])
            m.CONFIG_MAPPING = {"gemma": base["gemma"],
                                "paligemma": lambda: base["paligemma"](vision_config=dict(tiny["vision"]))}

            def paligemma(config):
                config.vision_config.projection_dim = config.text_config.hidden_size
                return pali(config=config)

            m.PaliGemmaForConditionalGenerationWithPiGemma = paligemma
        yield m
    finally:
        m.PI0Pytorch.to = to
        for k, v in saved.items():
            setattr(m, k, v)


def _lerobot_config(**kw):
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.pi0.configuration_pi0 import PI0Config

    cfg = PI0Config(dtype="float32", device="cpu", **kw)
    res = cfg.image_resolution
    cfg.input_features = {"observation.images.ego": PolicyFeature(type=FeatureType.VISUAL, shape=(3, *res)),
                          "observation.state": PolicyFeature(type=FeatureType.STATE, shape=(cfg.max_state_dim,))}
    cfg.output_features = {"action": PolicyFeature(type=FeatureType.ACTION, shape=(cfg.max_action_dim,))}
    return cfg


@pytest.mark.lerobot
def test_importer_maps_every_key_of_lerobot_pi0_policy():
    """lerobot's PI0Policy (π0's sizes, FAAS-wide projections) on the meta device: every state-dict key maps to one
    of our parameters with its shape, or is unused with a reason; our ``paper`` count = lerobot's - unused."""
    from unidex_policies.pi0.checkpoints import map_pi0_key
    from unidex_policies.pi0.config import Pi0Config
    from unidex_policies.pi0.model import Pi0Model

    cfg = Pi0Config(preset="paper")
    lcfg = _lerobot_config(max_state_dim=cfg.state_dim, max_action_dim=cfg.action_dim, chunk_size=cfg.chunk_size,
                           n_action_steps=cfg.chunk_size)
    assert (lcfg.paligemma_variant, lcfg.action_expert_variant, lcfg.num_inference_steps) == (
        "gemma_2b", "gemma_300m", cfg.num_inference_steps)
    assert (lcfg.time_sampling_beta_alpha, lcfg.time_sampling_beta_beta, lcfg.time_sampling_scale,
            lcfg.time_sampling_offset, lcfg.min_period, lcfg.max_period) == (
        cfg.time_beta_alpha, cfg.time_beta_beta, cfg.time_scale, cfg.time_offset, cfg.time_min_period,
        cfg.time_max_period)
    assert tuple(lcfg.image_resolution) == (cfg.image_size, cfg.image_size)
    assert lcfg.tokenizer_max_length == cfg.max_text_tokens and lcfg.optimizer_lr == cfg.lr
    with _lerobot_pi0_builders() as m, torch.device("meta"):
        theirs = m.PI0Policy(lcfg).state_dict()
        ours = Pi0Model(cfg).state_dict()
    assert len(theirs) == 778 and sum(v.numel() for v in theirs.values()) == 4_028_173_122
    mapped, unused = {}, {}
    for key, t in theirs.items():
        kind, val = map_pi0_key(key)
        assert kind in ("load", "ignore"), key
        if kind == "ignore":
            unused[key] = (val, t.numel())
            continue
        assert val in ours, (key, val)
        assert tuple(ours[val].shape) == tuple(t.shape), (key, tuple(t.shape), tuple(ours[val].shape))
        assert val not in mapped, (key, mapped.get(val))
        mapped[val] = key
    assert set(mapped) == set(ours)  # every parameter of ours comes from the file
    root = "model.paligemma_with_expert."
    assert set(unused) == {root + "paligemma.lm_head.weight", root + "gemma_expert.lm_head.weight",
                           root + "paligemma.model.language_model.norm.weight"}
    assert unused[root + "paligemma.lm_head.weight"][1] == 257_152 * 2048
    assert unused[root + "gemma_expert.lm_head.weight"][1] == 257_152 * 1024
    assert all(reason for reason, _ in unused.values())
    remain = sum(v.numel() for v in theirs.values()) - sum(n for _, n in unused.values())
    assert remain == sum(v.numel() for v in ours.values()) == 3_238_200_130


_TINY = {  # lerobot hard-codes 8 query heads, vocabulary 257152 and SigLIP's intermediate 4304
    "gemma_2b": dict(width=64, depth=2, mlp_dim=128, num_heads=8, num_kv_heads=1, head_dim=8),
    "gemma_300m": dict(width=32, depth=2, mlp_dim=64, num_heads=8, num_kv_heads=1, head_dim=8),
    "vision": dict(hidden_size=32, num_hidden_layers=1, num_attention_heads=2, patch_size=8, vision_use_head=False),
}


def _tiny_ours(**kw):
    from unidex_policies.pi0.config import Pi0Config

    v, e, s = _TINY["gemma_2b"], _TINY["gemma_300m"], _TINY["vision"]
    return Pi0Config(preset="tiny", image_size=32, patch_size=s["patch_size"], vision_width=s["hidden_size"],
                     vision_mlp=4304, vision_layers=s["num_hidden_layers"], vision_heads=s["num_attention_heads"],
                     resize_antialias=False, vlm_width=v["width"], vlm_mlp=v["mlp_dim"], vocab_size=257152,
                     n_layers=v["depth"], n_heads=8, n_kv_heads=1, head_dim=8, expert_width=e["width"],
                     expert_mlp=e["mlp_dim"], max_text_tokens=6, state_dim=8, action_dim=8, chunk_size=4, **kw)


@pytest.fixture(scope="module")
def tiny_pair(tmp_path_factory):
    """lerobot's PI0Pytorch at a tiny scale and its weights as a lerobot-format safetensors file."""
    from safetensors.torch import save_file

    torch.manual_seed(0)
    lcfg = _lerobot_config(max_state_dim=8, max_action_dim=8, chunk_size=4, n_action_steps=4, image_resolution=(32, 32),
                           num_inference_steps=3)
    with _lerobot_pi0_builders(_TINY) as m:
        ref = m.PI0Pytorch(lcfg).eval()
    with torch.no_grad():  # non-trivial norms (Gemma's (1 + w) starts at w = 0)
        for name, p in ref.named_parameters():
            if name.endswith("layernorm.weight") or name.endswith("norm.weight"):
                p.normal_(0.0, 0.1)
    state = {f"model.{k}": v.detach().clone().contiguous() for k, v in ref.state_dict().items()}
    # PaliGemma ties lm_head to the token embedding; a file may store the tied tensor once, under lm_head (lerobot's
    # from_pretrained copies it back to embed_tokens). lerobot's random init unties them, so tie them here.
    pali = "model.paligemma_with_expert.paligemma."
    state[pali + "lm_head.weight"] = state.pop(pali + "model.language_model.embed_tokens.weight")
    path = tmp_path_factory.mktemp("pi0w") / "model.safetensors"
    save_file(state, str(path))
    return ref, path, state


def _inputs(b=2, t=6, seed=0):
    g = torch.Generator().manual_seed(seed)
    images = torch.rand(b, 3, 32, 32, generator=g)
    ids = torch.randint(0, 257152, (b, t), generator=g)
    mask = torch.ones(b, t, dtype=torch.bool)
    mask[1, 4:] = False  # padding moves the suffix positions of row 1
    state = torch.randn(b, 8, generator=g)
    actions = torch.randn(b, 4, 8, generator=g)
    noise = torch.randn(b, 4, 8, generator=g)
    time = torch.tensor([0.3, 0.85])
    return images, ids, mask, state, actions, noise, time


@pytest.mark.lerobot
def test_network_equals_lerobot_pi0_through_the_importer(tiny_pair):
    from unidex_policies.pi0.checkpoints import load_pi0_weights
    from unidex_policies.pi0.model import Pi0Model

    ref, path, state = tiny_pair
    torch.manual_seed(1)
    ours = Pi0Model(_tiny_ours()).eval()
    report = load_pi0_weights(ours, path.parent)
    assert len(report.loaded) == len(ours.state_dict())
    assert "vlm lm_head" in report.ignored["model.paligemma_with_expert.paligemma.lm_head.weight"]
    images, ids, mask, st, actions, noise, time = _inputs()
    with torch.no_grad():
        theirs = ref.forward([images * 2 - 1], [torch.ones(2, dtype=torch.bool)], ids, mask, st, actions, noise, time)
        mine = ours.loss([images], ids, mask, st, actions, noise=noise, time=time, reduce=False)
    assert mine.shape == theirs.shape == (2, 4, 8)
    np.testing.assert_allclose(mine.numpy(), theirs.numpy(), rtol=1e-4, atol=1e-5)
    with torch.no_grad():
        a_ref = ref.sample_actions([images * 2 - 1], [torch.ones(2, dtype=torch.bool)], ids, mask, st, noise=noise)
    for cache in (True, False):
        a = ours.sample_actions([images], ids, mask, st, noise=noise, num_steps=3, use_kv_cache=cache)
        np.testing.assert_allclose(a.numpy(), a_ref.numpy(), rtol=1e-4, atol=1e-5)
    # one projection against the raw tensors of the file
    w, b = state["model.state_proj.weight"], state["model.state_proj.bias"]
    np.testing.assert_allclose(ours.state_proj(st).detach().numpy(), (st @ w.T + b).numpy(), rtol=1e-6, atol=1e-6)
    emb = state["model.paligemma_with_expert.paligemma.lm_head.weight"]
    assert torch.equal(ours.mot.vlm.embed_tokens.weight, emb)  # the tied tensor became the embedding


def test_importer_pi0_base_widths_and_errors(tiny_pair, tmp_path):
    from safetensors.torch import save_file

    from unidex_policies.pi0.checkpoints import load_pi0_weights
    from unidex_policies.pi0.model import Pi0Model
    from unidex_policies.unidex_vla.checkpoints import CheckpointError

    _, _, state = tiny_pair
    # pi0_base: 32-D padded state/action projections, keys without the "model." prefix, legacy time_mlp_* names
    base = {k[len("model."):]: v for k, v in state.items()}
    base["state_proj.weight"] = torch.randn(32, 32)
    base["action_in_proj.weight"] = torch.randn(32, 32)
    base["action_out_proj.weight"], base["action_out_proj.bias"] = torch.randn(32, 32), torch.randn(32)
    base["time_mlp_in.weight"] = base.pop("action_time_mlp_in.weight")
    save_file(base, str(tmp_path / "model.safetensors"))
    model = Pi0Model(_tiny_ours())
    before = model.state_proj.weight.detach().clone()
    report = load_pi0_weights(model, tmp_path / "model.safetensors")
    kept = {k for k, r in report.ignored.items() if "kept at initialisation" in r}
    assert kept == {f"{m}.{p}" for m in ("state_proj", "action_in_proj", "action_out_proj") for p in ("weight", "bias")}
    assert torch.equal(model.state_proj.weight, before)
    assert torch.equal(model.action_time_mlp_in.weight, state["model.action_time_mlp_in.weight"])
    assert torch.equal(model.mot.action.norm.weight,
                       state["model.paligemma_with_expert.gemma_expert.model.norm.weight"])
    # a wrong shape inside the network names the key; nothing is copied
    bad = dict(base)
    key = "paligemma_with_expert.gemma_expert.model.layers.1.mlp.up_proj.weight"
    bad[key] = torch.zeros(3, 3)
    save_file(bad, str(tmp_path / "bad.safetensors"))
    with pytest.raises(CheckpointError, match="mot.action.layers.1.mlp.up_proj.weight"):
        load_pi0_weights(Pi0Model(_tiny_ours()), tmp_path / "bad.safetensors")
    (tmp_path / "pickles").mkdir()
    torch.save({"state_proj.weight": torch.zeros(1)}, tmp_path / "pickles" / "model.pt")
    with pytest.raises(CheckpointError, match=r"no \*\.safetensors"):  # pickles are never read
        load_pi0_weights(Pi0Model(_tiny_ours()), tmp_path / "pickles")
    with pytest.raises(CheckpointError, match="does not exist"):
        load_pi0_weights(Pi0Model(_tiny_ours()), tmp_path / "absent")


# --- π0's pieces against their references ---------------------------------------------------------------
def test_time_sampling_is_pi0_beta():
    from scipy import stats

    from unidex_policies.pi0.model import sample_pi0_time

    t = sample_pi0_time(20000, 1.5, 1.0, 0.999, 0.001, generator=torch.Generator().manual_seed(0)).numpy()
    assert stats.kstest(t, stats.beta(1.5, 1.0, loc=0.001, scale=0.999).cdf).pvalue > 1e-3
    again = sample_pi0_time(8, 1.5, 1.0, 0.999, 0.001, generator=torch.Generator().manual_seed(0)).numpy()
    np.testing.assert_allclose(again, t[:8], rtol=1e-6)  # reproducible with a generator
    other = sample_pi0_time(20000, 2.0, 3.0, 1.0, 0.0).numpy()  # general Beta through torch.distributions
    assert stats.kstest(other, stats.beta(2.0, 3.0).cdf).pvalue > 1e-3


def test_time_embedding_and_resize_match_lerobot():
    from lerobot.policies.common.vla_utils import create_sinusoidal_pos_embedding, resize_with_pad_torch

    from unidex_policies.pi0.model import pi0_time_embedding, resize_with_pad

    t = torch.tensor([0.001, 0.37, 1.0])
    ref = create_sinusoidal_pos_embedding(t, 64, min_period=4e-3, max_period=4.0, device=t.device)
    np.testing.assert_allclose(pi0_time_embedding(t, 64, 4e-3, 4.0).numpy(), ref.numpy(), rtol=1e-12, atol=1e-12)
    img = torch.rand(2, 3, 30, 48, generator=torch.Generator().manual_seed(0))
    ref = resize_with_pad_torch(img.permute(0, 2, 3, 1), 32, 32).permute(0, 3, 1, 2)
    out = resize_with_pad(img, 32)
    assert out.shape == (2, 3, 32, 32)
    np.testing.assert_allclose(out.numpy(), ref.numpy(), atol=1e-6)


def test_paper_tokenizer_needs_a_local_paligemma_tokenizer(norm):
    from unidex_policies.pi0.config import Pi0Config
    from unidex_policies.unidex_vla.tokenizer import PromptTokenizer, TokenizerError

    with pytest.raises(TokenizerError, match="vocab_size 257152"):  # the shipped tiny tokenizer does not fit
        PromptTokenizer.from_config(Pi0Config(preset="paper"))
    tok = PromptTokenizer.from_config(Pi0Config(preset="tiny"))
    ids, mask = tok.encode(["grab the mug"])
    assert ids.shape == (1, 24) and tok.decode(ids, mask) == ["grab the mug"]


# --- training -------------------------------------------------------------------------------------------
def test_tiny_overfits_one_batch(use_reg, norm, ds):
    from unidex_core.policy.batch import ChunkSpec, TorchNormalizer, prepare_batch
    from unidex_core.policy.data import DatasetView, WindowDataset, collate
    from unidex_policies.pi0.policy import FAMILY

    torch.manual_seed(0)
    cfg = FAMILY.make_config("tiny")
    model = FAMILY.build(cfg, norm)
    spec = ChunkSpec(cfg.chunk_size)
    wins = WindowDataset(DatasetView(ds), spec, with_points=False, with_images=True)
    batch = prepare_batch(collate([wins[i] for i in (0, 11, 33, 50)]), TorchNormalizer(norm), spec)
    assert batch["images"]["ego"].shape == (4, 3, 64, 64)
    # the same noise and times every step (a fixed regression target)
    losses = train_losses(model, lambda: model.loss(batch, generator=torch.Generator().manual_seed(0)), 60)
    assert losses[-1] < losses[0] / 10, (losses[0], losses[-1])
    out = model.predict_chunk(batch, generator=torch.Generator().manual_seed(0), num_steps=4)
    assert out.shape == (4, cfg.chunk_size, 82) and torch.isfinite(out).all()
    with pytest.raises(ValueError, match=r"observation.images.\{side\}.*the batch has: ego"):
        FAMILY.build(FAMILY.make_config("tiny", cameras=("side",)), norm).loss(batch)


def test_unidex_train_and_eval(use_reg, ds, tmp_path):
    cfg, _ = unidex_train_and_eval("pi0", HAND, ds, tmp_path)
    assert (cfg["preset"], cfg["action_dim"], cfg["num_inference_steps"], cfg["cameras"]) == ("tiny", 82, 10, ["ego"])


@pytest.mark.integration
@pytest.mark.lerobot
def test_lerobot_train(ds, tmp_path, reg):
    saved, policy = lerobot_train_and_load("unidex_pi0", ds, tmp_path, reg)
    assert saved["cameras"] == ["ego"] and saved["num_inference_steps"] == 10
    assert policy.config.preset == "tiny" and tuple(policy.config.cameras) == ("ego",)
