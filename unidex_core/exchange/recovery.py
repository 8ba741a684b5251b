"""Reopening a dataset with ``resume=True``: what a killed writer left behind, made consistent.

A commit (:mod:`.writer`) writes the task table, the data file (temp name, then rename), the
videos, a journal line and then the episode row; rewriting the ``meta/episodes`` file is the commit
point. So the episodes table is the truth, and :func:`recover` brings the folder back to it:

1. :func:`remove_temp_files`: the spools and temp files of the killed run;
2. :func:`read_claimed_rows` and :func:`claimed_files`: the episode rows, contiguous, each with its
   data file (of the claimed length) and its videos;
3. :func:`trim_journal`: only journal lines of claimed episodes stay (they hold the episode keys);
4. :func:`remove_orphans`: data and video files renamed into place but never claimed;
5. the in-memory state of the writer: the task table (:func:`read_tasks`), the statistics folded
   from the episode rows (:func:`fold_stats`) and the rows of the last, not yet full, episodes file
   (:func:`read_tail`).

The writer then rewrites ``stats.json``, ``info.json`` and ``unidex.json`` from that state.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core import atomic as _io
from unidex_core.errors import InputError
from unidex_core.exchange._stats import STAT_KEYS, StatsAggregate
from unidex_core.exchange.features import FeatureSpec
from unidex_core.exchange.layout import (
    DATA_PATH,
    FORMAT_NAME,
    INFO_PATH,
    JOURNAL_PATH,
    TASKS_PATH,
    UNIDEX_PATH,
    VIDEO_PATH,
    episode_meta_files,
    read_episode_rows,
)

__all__ = ["Recovered", "read_metadata", "recover", "remove_temp_files"]


@dataclass
class Recovered:
    """The committed state of a reopened dataset (the statistics go into the caller's aggregate)."""

    keys: dict[str, int]
    """Episode key -> episode_index, from the journal."""
    lengths: list[int]
    """Frames per episode, by episode_index."""
    tasks: dict[str, int]
    """Task string -> task_index."""
    tail: Any
    """pyarrow Table: the rows of the last, not yet full, episodes file (None when it is full)."""


def read_metadata(root: Path) -> tuple[dict, dict]:
    """``(meta/unidex.json, meta/info.json)`` of a dataset written by unidex, or a clear error."""
    where = str(root)
    try:
        unidex = json.loads((root / UNIDEX_PATH).read_text())
        info = json.loads((root / INFO_PATH).read_text())
    except FileNotFoundError as err:
        raise InputError(f"{where}: holds a dataset not written by unidex (missing {err.filename}); "
                         f"it cannot be resumed; pass overwrite=True to replace it") from None
    except json.JSONDecodeError as err:
        raise InputError(f"{where}: unreadable metadata ({err}); pass overwrite=True to replace it") from None
    if unidex.get("format") != FORMAT_NAME:
        raise InputError(f"{where}/{UNIDEX_PATH}: not a unidex dataset (format={unidex.get('format')!r})")
    return unidex, info


def recover(root: Path, spool_dir: Path, *, video_keys, all_specs: Mapping[str, FeatureSpec], ep_schema,
            rows_per_file: int, agg: StatsAggregate, durable: bool) -> Recovered:
    """Make ``root`` hold exactly its committed episodes (module docstring) and return their state.

    Args:
        video_keys: the dataset's video features.
        all_specs: every feature, the LeRobot bookkeeping columns included (their stats columns are read).
        ep_schema: the episodes table's Arrow schema (the tail is cast to it).
        rows_per_file: episode rows per ``meta/episodes`` file.
        agg: the statistics aggregate the committed episodes are folded into.
    """
    where = str(root)
    remove_temp_files(root, spool_dir)
    meta_files = episode_meta_files(root)
    rows = read_claimed_rows(meta_files, where)
    referenced = claimed_files(root, rows, video_keys, where)
    n = len(rows)
    keys = trim_journal(root, n, durable, where)
    remove_orphans(root, referenced)
    tasks = read_tasks(root)
    fold_stats(agg, meta_files, all_specs)
    tail = read_tail(root, meta_files, n, rows_per_file, ep_schema, where)
    return Recovered(keys=keys, lengths=[int(r["length"]) for r in rows], tasks=tasks, tail=tail)


def remove_temp_files(root: Path, spool_dir: Path) -> None:
    """Step 1: the spool folder and every temp file (:mod:`unidex_core.atomic`) under ``root``."""
    shutil.rmtree(spool_dir, ignore_errors=True)
    for p in list(root.rglob("*")):
        if _io.is_tmp_name(p.name) and p.is_file():
            p.unlink()


def read_claimed_rows(meta_files: list[Path], where: str) -> list[dict]:
    """Step 2: the episode rows (without their stats, folded file by file in :func:`fold_stats`),
    which must run 0..n-1 without a gap."""
    rows = read_episode_rows(meta_files)
    for i, row in enumerate(rows):
        if row["episode_index"] != i:
            raise InputError(f"{where}: episodes table is not contiguous at row {i} "
                             f"(episode_index {row['episode_index']}); cannot resume")
    return rows


def claimed_files(root: Path, rows: list[dict], video_keys, where: str) -> set[Path]:
    """Step 2: the resolved data and video files the ``rows`` claim; each must exist, a data file
    with the claimed number of rows."""
    import pyarrow.parquet as pq

    referenced = set()
    for row in rows:
        rel = DATA_PATH.format(chunk_index=row["data/chunk_index"], file_index=row["data/file_index"])
        path = root / rel
        if not path.is_file() or pq.read_metadata(path).num_rows != row["length"]:
            raise InputError(f"{where}: episode {row['episode_index']} claims {rel}, which is missing or "
                             f"has the wrong length; cannot resume")
        referenced.add(path.resolve())
        for vkey in video_keys:
            vrel = VIDEO_PATH.format(video_key=vkey, chunk_index=row[f"videos/{vkey}/chunk_index"],
                                     file_index=row[f"videos/{vkey}/file_index"])
            if not (root / vrel).is_file():
                raise InputError(f"{where}: episode {row['episode_index']} claims {vrel}, which is missing; "
                                 f"cannot resume")
            referenced.add((root / vrel).resolve())
    return referenced


def trim_journal(root: Path, n: int, durable: bool, where: str) -> dict[str, int]:
    """Step 3: keep the journal lines of the ``n`` claimed episodes (the first line per key);
    returns ``{key: episode_index}``, which must cover every claimed episode."""
    keys: dict[str, int] = {}
    jpath = root / JOURNAL_PATH
    kept: list[str] = []
    dropped = False
    if jpath.is_file():
        for line in jpath.read_text().splitlines():
            try:
                rec = json.loads(line)
                idx = int(rec["episode_index"])
                key = rec["key"]
            except (json.JSONDecodeError, KeyError, TypeError, ValueError):
                dropped = True
                continue
            if idx < n and key not in keys:
                keys[key] = idx
                kept.append(json.dumps(rec))
            else:
                dropped = True
    if sorted(keys.values()) != list(range(n)):
        raise InputError(f"{where}: the journal {JOURNAL_PATH} lacks the keys of some committed episodes; "
                         f"cannot resume")
    if dropped:
        _io.atomic_write_bytes(jpath, ("\n".join(kept) + "\n" if kept else "").encode(), durable)
    return keys


def remove_orphans(root: Path, referenced: set[Path]) -> None:
    """Step 4: data and video files renamed into place but never claimed by an episode row."""
    for p in [*(root / "data").glob("*/*.parquet"), *(root / "videos").glob("*/*/*.mp4")]:
        if p.resolve() not in referenced:
            p.unlink()


def read_tasks(root: Path) -> dict[str, int]:
    """Step 5: ``meta/tasks.parquet`` as ``{task: task_index}`` in task_index order (``{}`` when absent)."""
    import pyarrow.parquet as pq

    if not (root / TASKS_PATH).is_file():
        return {}
    tasks = pq.read_table(root / TASKS_PATH).to_pydict()
    return {str(t): int(i) for t, i in sorted(zip(tasks["__index_level_0__"], tasks["task_index"], strict=True),
                                              key=lambda ti: ti[1])}


def fold_stats(agg: StatsAggregate, meta_files: list[Path], all_specs: Mapping[str, FeatureSpec]) -> None:
    """Step 5: add every episode row's ``stats/<feature>/<stat>`` columns to ``agg``, file by file."""
    import pyarrow.parquet as pq

    for path in meta_files:
        table = pq.read_table(path)
        cols = {f"stats/{name}/{k}": _list_column_to_numpy(table.column(f"stats/{name}/{k}"))
                for name in all_specs for k in STAT_KEYS}
        for j in range(table.num_rows):
            agg.add({name: {k: cols[f"stats/{name}/{k}"][j] for k in STAT_KEYS} for name in all_specs})


def read_tail(root: Path, meta_files: list[Path], n: int, rows_per_file: int, ep_schema, where: str):
    """Step 5: the rows of the last episodes file when it is not full (later commits rewrite it with
    them), else None; the file must hold exactly the episodes after the last full file."""
    import pyarrow.parquet as pq

    r = rows_per_file
    if not n % r:
        return None
    tail = pq.read_table(meta_files[-1]).cast(ep_schema)
    if tail.column("episode_index").to_pylist() != list(range((n // r) * r, n)):
        raise InputError(f"{where}: {meta_files[-1].relative_to(root)} does not hold episodes "
                         f"{(n // r) * r}..{n - 1}; cannot resume")
    return tail


def _list_column_to_numpy(column) -> np.ndarray:
    """A ``list<T>`` column (or nested lists, e.g. a video's (3, 1, 1)) of C values per row -> (rows, C)."""
    import pyarrow as pa

    arr = column.combine_chunks() if column.num_chunks != 1 else column.chunk(0)
    rows = len(arr)
    values = arr
    while pa.types.is_list(values.type) or pa.types.is_large_list(values.type) \
            or pa.types.is_fixed_size_list(values.type):
        values = values.flatten()
    values = values.to_numpy(zero_copy_only=False)
    return values.reshape(rows, -1) if rows else values.reshape(0, 0)
