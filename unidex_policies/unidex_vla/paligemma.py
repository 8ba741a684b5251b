"""Import PaliGemma's Gemma-2B weights (local Hugging Face safetensors) into the vlm mixture ``mot.vlm``.

Accepted key layouts (``google/paligemma-3b-pt-224``):

- classic: ``language_model.model.layers.{i}...``, ``language_model.model.embed_tokens.weight``,
  ``language_model.model.norm.weight``, ``language_model.lm_head.weight``, ``vision_tower...``,
  ``multi_modal_projector...``;
- newer transformers: ``model.language_model.layers.{i}...``, ``model.language_model.embed_tokens.weight``,
  ``model.language_model.norm.weight``, ``lm_head.weight``, ``model.vision_tower...``,
  ``model.multi_modal_projector...``.

Language-model keys are renamed by dropping the prefix (our module names mirror Gemma's) and loaded strictly
(:func:`.checkpoints.strict_load`). Ignored with their reason: the vision tower and the multi-modal projector
(point tokens replace the image), the final ``norm`` (the official vlm has none) and ``lm_head`` (tied to the
embedding; no text is generated). Tensors are read lazily, so the vision tower is never loaded.

Freezing (embedding, last-layer post-attention parts) is :meth:`UniDexVLAModel.freeze_official`.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from .checkpoints import CheckpointError, LoadReport, strict_load

if TYPE_CHECKING:
    import torch

__all__ = ["load_paligemma_weights", "classify_paligemma_key", "safetensors_files", "safetensors_entries",
           "LANGUAGE_PREFIXES", "IGNORED"]

WHAT = "PaliGemma weights"
LANGUAGE_PREFIXES = ("language_model.model.", "model.language_model.")
IGNORED: dict[str, str] = {
    "vision_tower.": "vision tower unused: point-cloud tokens replace the image",
    "model.vision_tower.": "vision tower unused: point-cloud tokens replace the image",
    "multi_modal_projector.": "image projector unused: point-cloud tokens replace the image",
    "model.multi_modal_projector.": "image projector unused: point-cloud tokens replace the image",
    "language_model.model.norm.": "final norm unused: the official vlm mixture has no final norm",
    "model.language_model.norm.": "final norm unused: the official vlm mixture has no final norm",
    "language_model.lm_head.": "lm_head unused: tied to the token embedding, no text is generated",
    "lm_head.": "lm_head unused: tied to the token embedding, no text is generated",
}


def classify_paligemma_key(key: str) -> tuple[str, str]:
    """``("ignore", reason)``, ``("load", our_name)`` or ``("unexpected", key)`` for a checkpoint key."""
    for pre, reason in IGNORED.items():
        if key.startswith(pre):
            return "ignore", reason
    for pre in LANGUAGE_PREFIXES:
        if key.startswith(pre):
            return "load", key[len(pre):]
    return "unexpected", key


def safetensors_files(path: Path, what: str = WHAT) -> list[Path]:
    """The safetensors files of ``path``: the file itself, the shards of ``model.safetensors.index.json``, or
    every ``*.safetensors`` of the folder. ``what`` names the weights in messages."""
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise CheckpointError(f"{what}: {path} does not exist (weights are only read from local paths)")
    index = path / "model.safetensors.index.json"
    if index.is_file():
        try:
            weight_map = json.loads(index.read_text())["weight_map"]
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise CheckpointError(f"{what}: cannot read {index}: {err}") from err
        files = [path / f for f in sorted(set(weight_map.values()))]
        absent = [str(f) for f in files if not f.is_file()]
        if absent:
            raise CheckpointError(f"{what}: shards listed in {index} are missing: {', '.join(absent)}")
        return files
    files = sorted(path.glob("*.safetensors"))
    if not files:
        raise CheckpointError(f"{what}: no *.safetensors file in folder {path}")
    return files


def safetensors_entries(files: list[Path], what: str = WHAT) -> Iterator[tuple[Path, str, Callable[[], torch.Tensor]]]:
    """``(file, key, load)`` for every key of the safetensors ``files`` in turn; ``load()`` reads its tensor
    (while the loop is at that key: the file is open).

    Raises:
        CheckpointError: a file that cannot be opened or read, named with ``what``.
    """
    from safetensors import safe_open

    def load(fh, f: Path, key: str) -> torch.Tensor:
        try:
            return fh.get_tensor(key)
        except Exception as err:  # noqa: BLE001 - report any reader failure with the file name
            raise CheckpointError(f"{what}: cannot read safetensors file {f}: {err}") from err

    for f in files:
        try:
            with safe_open(str(f), framework="pt") as fh:
                for key in fh.keys():
                    yield f, key, functools.partial(load, fh, f, key)
        except CheckpointError:
            raise
        except Exception as err:  # noqa: BLE001 - report any reader failure with the file name
            raise CheckpointError(f"{what}: cannot read safetensors file {f}: {err}") from err


def load_paligemma_weights(vlm, path) -> LoadReport:
    """Load PaliGemma's language model from ``path`` (a folder of HF safetensors, or one file) into ``vlm``.

    Args:
        vlm: the vlm :class:`.mot.Mixture` (``embed_tokens`` + ``layers``).
    Returns:
        the :class:`LoadReport` (``ignored``: checkpoint key -> reason).
    Raises:
        CheckpointError: missing path/shard, unreadable file, or missing / unexpected / wrong-shape keys.
    """
    path = Path(path)
    state: dict[str, torch.Tensor] = {}
    ignored: dict[str, str] = {}
    for _, key, load in safetensors_entries(safetensors_files(path)):
        kind, val = classify_paligemma_key(key)
        if kind == "ignore":
            ignored[key] = val
        else:
            state[val] = load()
    report = strict_load(vlm, state, WHAT, str(path))
    report.ignored = dict(sorted(ignored.items()))
    return report
