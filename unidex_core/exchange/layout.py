"""Where each file of a UniDex/LeRobot v3.0 dataset lives: the paths and names the writer, the
recovery on resume and the reader share (docs/dataset.md).

- ``data/chunk-CCC/file-FFF.parquet``: one episode's frames (:data:`DATA_PATH`);
- ``videos/<key>/chunk-CCC/file-FFF.mp4``: one episode's video of one feature (:data:`VIDEO_PATH`);
- ``meta/episodes/chunk-CCC/file-MMM.parquet``: the episode rows (:data:`EPISODES_PATH`);
- ``meta/info.json``, ``meta/stats.json``, ``meta/tasks.parquet``: LeRobot's metadata;
- ``meta/unidex.json`` (ours, :data:`FORMAT_NAME`) and ``meta/unidex_progress.jsonl`` (the journal);
- ``.unidex-spool/`` (episodes being recorded) and ``.unidex.lock`` (the writer's lock).
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "CODEBASE_VERSION",
    "DATA_PATH",
    "VIDEO_PATH",
    "EPISODES_PATH",
    "INFO_PATH",
    "STATS_PATH",
    "TASKS_PATH",
    "UNIDEX_PATH",
    "JOURNAL_PATH",
    "SPOOL_DIR",
    "LOCK_NAME",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "RESERVED_UNIDEX_KEYS",
    "episode_meta_files",
    "read_episode_rows",
]

CODEBASE_VERSION = "v3.0"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
UNIDEX_PATH = "meta/unidex.json"
JOURNAL_PATH = "meta/unidex_progress.jsonl"
SPOOL_DIR = ".unidex-spool"
LOCK_NAME = ".unidex.lock"
FORMAT_NAME = "unidex-lerobot"
FORMAT_VERSION = 1
RESERVED_UNIDEX_KEYS = ("format", "format_version", "complete", "library", "library_version",
                        "codebase_version", "writer", "episodes_committed", "episode_keys")
"""The keys of ``meta/unidex.json`` the writer owns (``info_extra`` may not use them)."""


def episode_meta_files(root: str | Path) -> list[Path]:
    """The ``meta/episodes`` parquet files of the dataset in ``root``, in episode order."""
    return sorted((Path(root) / "meta" / "episodes").glob("*/*.parquet"))


def read_episode_rows(files: list[Path]) -> list[dict]:
    """The rows of the ``meta/episodes`` ``files`` without their ``stats/...`` columns."""
    import pyarrow.parquet as pq

    rows: list[dict] = []
    for path in files:
        table = pq.read_table(path)
        rows.extend(table.select([c for c in table.column_names if not c.startswith("stats/")]).to_pylist())
    return rows
