"""Run folders and atomic checkpoints.

::

    RUN/run.json                 the run: policy, config, datasets, weights, train/held-out episodes, version
    RUN/metrics.jsonl            one JSON object per logged step ({"step", "loss", "lr", ...})
    RUN/loss.png                 the loss curve
    RUN/checkpoints/step-000300/ model.safetensors, config.json, normalizer.json, data_spec.json,
                                 train_state.pt (optimizer + scheduler; weights-only loadable), meta.json
    RUN/checkpoints/LATEST       the name of the newest complete checkpoint

A checkpoint is written into a hidden temporary folder and renamed only when every file is on disk;
``meta.json`` (``"complete": true``) is its last file. A crash leaves at most a ``.tmp-*`` folder,
which is never taken for a checkpoint and is removed by the next save.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from unidex_core import atomic
from unidex_core.errors import InputError

__all__ = ["save_checkpoint", "latest_checkpoint", "read_json", "CKPT_DIR"]

CKPT_DIR = "checkpoints"


def read_json(path: Path) -> Any:
    try:
        return json.loads(Path(path).read_text())
    except OSError as err:
        raise InputError(f"{path}: cannot read ({err.strerror})") from err
    except json.JSONDecodeError as err:
        raise InputError(f"{path}: not valid JSON ({err})") from err


def _write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(obj, indent=2, sort_keys=True, default=str))


def save_checkpoint(run: Path, step: int, model, config: dict, normalizer: dict, data_spec: dict,
                    train_state: dict | None, meta: dict) -> Path:
    """Write ``RUN/checkpoints/step-NNNNNN`` atomically and point ``LATEST`` at it."""
    import torch
    from safetensors.torch import save_file

    root = Path(run) / CKPT_DIR
    root.mkdir(parents=True, exist_ok=True)
    for stale in root.glob(".tmp-*"):
        shutil.rmtree(stale, ignore_errors=True)
    name = f"step-{step:06d}"
    tmp = root / f".tmp-{name}"
    tmp.mkdir()
    state = {k: v.detach().contiguous().cpu() for k, v in model.state_dict().items()}
    save_file(state, str(tmp / "model.safetensors"))
    _write_json(tmp / "config.json", config)
    _write_json(tmp / "normalizer.json", normalizer)
    _write_json(tmp / "data_spec.json", data_spec)
    if train_state is not None:
        torch.save(train_state, tmp / "train_state.pt")
    _write_json(tmp / "meta.json", {**meta, "step": step, "complete": True})
    for f in tmp.iterdir():
        atomic.fsync_file(f)
    final = root / name
    if final.exists():
        shutil.rmtree(final)
    tmp.rename(final)
    atomic.fsync_dir(root)
    atomic.atomic_write_bytes(root / "LATEST", name.encode())
    return final


def latest_checkpoint(run: Path) -> Path | None:
    """The newest complete checkpoint of ``run`` (``LATEST``, else the highest complete step folder)."""
    root = Path(run) / CKPT_DIR
    if not root.is_dir():
        return None
    cands = sorted((p for p in root.glob("step-*") if p.is_dir()), reverse=True)  # newest step first
    for c in cands:
        meta = c / "meta.json"
        if meta.is_file():
            try:
                if json.loads(meta.read_text()).get("complete"):
                    return c
            except json.JSONDecodeError:
                continue
    return None
