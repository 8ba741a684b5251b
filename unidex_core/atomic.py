"""Small crash-safe file helpers (temp name + fsync + os.replace), shared by the dataset writer, calibration files
and npz outputs."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

__all__ = ["TMP_MARK", "tmp_path", "fsync_dir", "atomic_write_bytes", "atomic_write_json", "is_tmp_name"]

TMP_MARK = ".unidex-tmp-"
"""Temp files are ``<final name>.unidex-tmp-<pid>``: never matched by LeRobot's ``*.parquet`` globs."""


def tmp_path(final: Path) -> Path:
    return final.with_name(f"{final.name}{TMP_MARK}{os.getpid()}")


def is_tmp_name(name: str) -> bool:
    return TMP_MARK in name


def fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (no-op where directories cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def replace_durably(tmp: Path, final: Path, durable: bool = True) -> None:
    """``os.replace(tmp, final)``; with ``durable`` the data and the rename are fsynced."""
    if durable:
        fsync_file(tmp)
    os.replace(tmp, final)
    if durable:
        fsync_dir(final.parent)


def atomic_write_bytes(path: Path, data: bytes, durable: bool = True) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = tmp_path(path)
    with open(tmp, "wb") as fh:
        fh.write(data)
    replace_durably(tmp, path, durable)


def atomic_write_json(path: Path, obj: Any, durable: bool = True, indent: int | None = 4) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=indent) + "\n").encode(), durable)
