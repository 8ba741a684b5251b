"""Prompt tokenizer of UniDex-VLA: the shipped tiny model, prefix layout, padding, paths and vocab checks."""

from __future__ import annotations

import importlib.util
import io
import sys
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")
spm = pytest.importorskip("sentencepiece")

from unidex_policies.unidex_vla.config import UniDexVLAConfig  # noqa: E402
from unidex_policies.unidex_vla.tokenizer import PromptTokenizer, TokenizerError  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ASSET = ROOT / "unidex_policies" / "unidex_vla" / "assets" / "tiny_tokenizer.model"
PROMPTS = [
    "Use Inspire hands to pick up the mug.",
    "Use Shadow hands to pour the milk into the bowl.\n",  # dataset prompts already end in "\n"
    "Use the left Wuji hand to open the drawer.",
    "Stir 3 times,  slowly! ü ✓",  # two spaces, digits, byte-fallback characters
    "",
]


def _train(path: Path, vocab: int, text: list[str]) -> None:
    buf = io.BytesIO()
    spm.SentencePieceTrainer.train(
        sentence_iterator=iter(text), model_writer=buf, model_type="bpe", vocab_size=vocab, pad_id=0, eos_id=1,
        bos_id=2, unk_id=3, byte_fallback=True, user_defined_symbols=["\n"], character_coverage=1.0,
        num_threads=1, minloglevel=2)
    path.write_bytes(buf.getvalue())


@pytest.fixture(scope="module")
def tok() -> PromptTokenizer:
    return PromptTokenizer.from_config(UniDexVLAConfig(preset="tiny"))


def test_shipped_model_ids_and_size(tok):
    assert ASSET.is_file() and ASSET.stat().st_size < 1_000_000
    sp = tok.sp
    assert sp.get_piece_size() == 1024
    assert (sp.pad_id(), sp.eos_id(), sp.bos_id(), sp.unk_id()) == (0, 1, 2, 3)
    assert sp.piece_to_id("\n") not in (sp.unk_id(), -1)
    for hand in ["Inspire", "Leap", "Shadow", "Allegro", "Ability", "Oymotion", "Xhand", "Wuji"]:
        assert len(sp.encode(f"Use {hand} hands")) <= 4  # the hand names are (nearly) single pieces


def test_small_preset_uses_the_same_tokenizer():
    assert PromptTokenizer.from_config(UniDexVLAConfig(preset="small")).vocab_size == 1024


def test_round_trip_and_layout(tok):
    ids, mask = tok.encode(PROMPTS)
    L = UniDexVLAConfig(preset="tiny").max_text_tokens
    assert ids.shape == mask.shape == (len(PROMPTS), L)
    assert ids.dtype == torch.long and mask.dtype == torch.bool
    assert tok.decode(ids, mask) == PROMPTS
    assert tok.decode(ids) == PROMPTS  # pad pieces decode to nothing
    nl = tok.sp.piece_to_id("\n")
    for i in range(len(PROMPTS)):
        n = int(mask[i].sum())
        assert ids[i, 0] == tok.bos_id
        assert ids[i, n - 1] == nl  # the "\n" closing the prefix
        assert mask[i, :n].all() and not mask[i, n:].any()
        assert (ids[i, n:] == tok.pad_id).all()
        assert tok.bos_id not in ids[i, 1:n].tolist()
    assert int(mask[-1].sum()) == 2  # "" -> <bos> "\n"
    assert (ids[1, :int(mask[1].sum())] == nl).sum() == 2  # a prompt ending in "\n" gets two newlines


def test_pieces_match_sentencepiece(tok):
    ids, mask = tok.encode([PROMPTS[0]])
    expected = [tok.bos_id] + tok.sp.encode(PROMPTS[0] + "\n")
    assert ids[0, mask[0]].tolist() == expected


def test_truncation():
    cfg = UniDexVLAConfig(preset="tiny", max_text_tokens=6)
    tok = PromptTokenizer.from_config(cfg)
    long = "Use Allegro hands to pick up and put down the red toy car next to the blue box."
    ids, mask = tok.encode([long, "Use Leap"])
    assert ids.shape == (2, 6) and mask[0].all()
    full = [tok.bos_id] + tok.sp.encode(long + "\n")
    assert ids[0].tolist() == full[:6]
    assert int(mask[1].sum()) == len(tok.sp.encode("Use Leap\n")) + 1 < 6


def test_file_and_folder_paths(tmp_path):
    folder = tmp_path / "tok"
    folder.mkdir()
    (folder / "tokenizer.model").write_bytes(ASSET.read_bytes())
    by_dir = PromptTokenizer.from_config(UniDexVLAConfig(preset="tiny", tokenizer_path=str(folder)))
    file_cfg = UniDexVLAConfig(preset="tiny", tokenizer_path=str(folder / "tokenizer.model"))
    by_file = PromptTokenizer.from_config(file_cfg)
    assert by_dir.source == by_file.source == str(folder / "tokenizer.model")
    assert torch.equal(by_dir.encode(PROMPTS)[0], by_file.encode(PROMPTS)[0])
    with pytest.raises(TokenizerError, match="not a file"):
        PromptTokenizer.from_config(UniDexVLAConfig(preset="tiny", tokenizer_path=str(tmp_path / "missing")))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(TokenizerError, match="tokenizer.model"):
        PromptTokenizer.from_config(UniDexVLAConfig(preset="tiny", tokenizer_path=str(empty)))
    bad = tmp_path / "bad.model"
    bad.write_bytes(b"not a model")
    with pytest.raises(TokenizerError, match="not a sentencepiece model"):
        PromptTokenizer.from_config(UniDexVLAConfig(preset="tiny", tokenizer_path=str(bad)))


def test_paligemma_style_path(tmp_path):
    text = [f"Use the robot hand to move object number {i} onto the plate." for i in range(200)]
    folder = tmp_path / "paligemma"
    folder.mkdir()
    _train(folder / "tokenizer.model", 300, text)
    cfg = UniDexVLAConfig(preset="tiny", image_token_id=300, vocab_size=320, paligemma_path=str(folder))
    tok = PromptTokenizer.from_config(cfg)
    assert tok.source == str(folder / "tokenizer.model") and tok.vocab_size == 300
    ids, mask = tok.encode(["Use the robot hand."])
    assert ids[0, 0] == 2 and ids.max() < 300
    assert tok.decode(ids, mask) == ["Use the robot hand."]
    # tokenizer_path wins over paligemma_path
    cfg2 = UniDexVLAConfig(preset="tiny", paligemma_path=str(folder), tokenizer_path=str(ASSET))
    assert PromptTokenizer.from_config(cfg2).vocab_size == 1024
    with pytest.raises(TokenizerError, match="does not exist"):
        PromptTokenizer.from_config(UniDexVLAConfig(preset="tiny", paligemma_path=str(tmp_path / "nope")))


def test_vocab_mismatch_error(tmp_path):
    with pytest.raises(TokenizerError) as err:
        PromptTokenizer.from_config(UniDexVLAConfig(preset="paper"))  # the tiny model vs PaliGemma's ids
    msg = str(err.value)
    assert "tiny_tokenizer.model" in msg and "1024" in msg and "257152" in msg and "257216" in msg
    with pytest.raises(TokenizerError, match="vocab_size 1024"):
        PromptTokenizer.from_config(UniDexVLAConfig(preset="tiny", vocab_size=1024))
    path = tmp_path / "tokenizer.model"
    _train(path, 300, [f"a prompt about thing {i}" for i in range(100)])
    with pytest.raises(TokenizerError) as err:
        PromptTokenizer.from_config(UniDexVLAConfig(preset="tiny", tokenizer_path=str(path)))
    assert str(path) in str(err.value) and "300 pieces" in str(err.value) and "1024" in str(err.value)


def test_encode_rejects_a_bare_string(tok):
    with pytest.raises(TypeError):
        tok.encode("Use Leap hands")


def test_training_script_reproduces_the_shipped_model(tmp_path):
    spec = importlib.util.spec_from_file_location("train_tiny_tokenizer", ROOT / "tools" / "train_tiny_tokenizer.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    try:
        spec.loader.exec_module(mod)
        out = mod.train(tmp_path / "t.model")
    finally:
        sys.modules.pop(spec.name, None)
    assert out.read_bytes() == ASSET.read_bytes()
