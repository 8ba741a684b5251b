"""Prompt tokenizer of UniDex-VLA: the text part of the PaliGemma prefix (official_unidex.md §4.1).

``encode(prompts) -> (ids (B, max_text_tokens), mask (B, max_text_tokens))`` with each row
``<bos>`` + the pieces of ``prompt + "\\n"``, right-padded with the pad id and truncated to
``cfg.max_text_tokens`` (as the official processor truncates the whole 540-token prefix, a prompt that is too
long loses its tail, the ``"\\n"`` included). The point-cloud placeholder tokens are not produced here: the
model puts the point embeddings in front of these text tokens itself.

The sentencepiece model is ``cfg.tokenizer_path`` (a ``tokenizer.model`` file or a folder holding one), else
``cfg.paligemma_path``/``tokenizer.model``, else the tiny one shipped in ``assets/tiny_tokenizer.model``
(``tools/train_tiny_tokenizer.py``). Its piece count must equal ``cfg.image_token_id`` (the placeholder id comes
right after the text pieces, as PaliGemma's ``<image>`` = 257152) and ``cfg.vocab_size`` must cover it.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from .config import UniDexVLAConfig

if TYPE_CHECKING:
    from unidex_policies.pi0.config import Pi0Config

__all__ = ["PromptTokenizer", "TokenizerError", "TINY_TOKENIZER", "resolve_tokenizer_path"]

TINY_TOKENIZER = "assets/tiny_tokenizer.model"
"""The shipped tokenizer, relative to this package (loaded through importlib.resources)."""


class TokenizerError(ValueError):
    """A tokenizer file that is missing, unreadable or does not fit the config."""


def resolve_tokenizer_path(cfg: UniDexVLAConfig | Pi0Config) -> Path | None:
    """The ``tokenizer.model`` the config names (``None`` = the shipped tiny one)."""
    for field, value in (("tokenizer_path", cfg.tokenizer_path),
                         ("paligemma_path", getattr(cfg, "paligemma_path", None))):
        if not value:
            continue
        p = Path(value).expanduser()
        if p.is_dir():
            p = p / "tokenizer.model"
        elif field == "paligemma_path" and not p.exists():
            raise TokenizerError(f"{_owner(cfg)} tokenizer: paligemma_path {p} does not exist")
        if not p.is_file():
            raise TokenizerError(f"{_owner(cfg)} tokenizer: {field} gives {p}, which is not a file "
                                 "(expected a sentencepiece tokenizer.model or a folder holding one)")
        return p
    return None


def _owner(cfg) -> str:
    """The policy a config belongs to, for messages (``policy_name``; UniDex-VLA's config has none)."""
    return getattr(cfg, "policy_name", "unidex-vla")


class PromptTokenizer:
    """Sentencepiece prompt tokenizer producing the fixed-length text part of the VLM prefix."""

    def __init__(self, model_proto: bytes, cfg: UniDexVLAConfig | Pi0Config, source: str):
        import sentencepiece as spm

        self.cfg = cfg
        self.source = source
        self.max_len = int(cfg.max_text_tokens)
        try:
            self.sp = spm.SentencePieceProcessor(model_proto=model_proto)
        except Exception as err:  # noqa: BLE001 - sentencepiece raises RuntimeError/OSError variants
            raise TokenizerError(f"{_owner(cfg)} tokenizer: {source} is not a sentencepiece model ({err})") from err
        n = self.sp.get_piece_size()
        image_token_id = getattr(cfg, "image_token_id", None)
        if image_token_id is None:  # no placeholder token (pi0 embeds the images directly): pieces = vocabulary
            if n != cfg.vocab_size:
                raise TokenizerError(
                    f"{_owner(cfg)} tokenizer: {source} has a vocabulary of {n} pieces, but the config (preset "
                    f"'{cfg.preset}') has vocab_size {cfg.vocab_size}; they must be equal (set tokenizer_path to the "
                    "model's sentencepiece tokenizer.model, e.g. PaliGemma's)")
        elif n != image_token_id or cfg.vocab_size < image_token_id + 1:
            raise TokenizerError(
                f"{_owner(cfg)} tokenizer: {source} has a vocabulary of {n} pieces, but the config (preset "
                f"'{cfg.preset}') has image_token_id {image_token_id} and vocab_size {cfg.vocab_size}; "
                f"the tokenizer needs exactly image_token_id pieces and vocab_size >= image_token_id + 1")
        self.bos_id = self.sp.bos_id()
        if self.bos_id < 0:
            raise TokenizerError(f"{_owner(cfg)} tokenizer: {source} has no <bos> piece")
        self.pad_id = self.sp.pad_id() if self.sp.pad_id() >= 0 else 0
        if self.max_len < 1:
            raise TokenizerError(f"{_owner(cfg)} tokenizer: max_text_tokens must be >= 1, got {self.max_len}")

    @classmethod
    def from_config(cls, cfg: UniDexVLAConfig | Pi0Config) -> PromptTokenizer:
        """The tokenizer the config names (see the module docstring), checked against the config."""
        path = resolve_tokenizer_path(cfg)
        if path is None:
            ref = resources.files(__package__).joinpath(TINY_TOKENIZER)
            return cls(ref.read_bytes(), cfg, source=f"the shipped tiny tokenizer ({TINY_TOKENIZER})")
        try:
            data = path.read_bytes()
        except OSError as err:
            raise TokenizerError(f"{_owner(cfg)} tokenizer: cannot read {path}: {err}") from err
        return cls(data, cfg, source=str(path))

    @property
    def vocab_size(self) -> int:
        return self.sp.get_piece_size()

    def encode(self, prompts: list[str]) -> tuple[torch.Tensor, torch.Tensor]:
        """prompts (B strings) -> ids LongTensor (B, max_text_tokens), mask BoolTensor (B, max_text_tokens).

        Row = ``<bos>`` + pieces of ``prompt + "\\n"``, truncated to ``max_text_tokens``, right-padded with the
        pad id; ``mask`` is True on the real tokens.
        """
        if isinstance(prompts, str):
            raise TypeError("PromptTokenizer.encode takes a list of prompts, not one string")
        b = len(prompts)
        ids = torch.full((b, self.max_len), self.pad_id, dtype=torch.long)
        mask = torch.zeros((b, self.max_len), dtype=torch.bool)
        for i, pieces in enumerate(self.sp.encode([p + "\n" for p in prompts])):
            row = ([self.bos_id] + list(pieces))[: self.max_len]
            ids[i, : len(row)] = torch.tensor(row, dtype=torch.long)
            mask[i, : len(row)] = True
        return ids, mask

    def decode(self, ids: torch.Tensor, mask: torch.Tensor | None = None) -> list[str]:
        """Inverse of :meth:`encode` for prompts that fit: drops ``<bos>``, the padding and the final ``"\\n"``."""
        out = []
        for i, row in enumerate(ids.tolist()):
            if mask is not None:
                row = [t for t, m in zip(row, mask[i].tolist(), strict=True) if m]
            if row and row[0] == self.bos_id:
                row = row[1:]
            text = self.sp.decode(row)
            out.append(text[:-1] if text.endswith("\n") else text)
        return out
