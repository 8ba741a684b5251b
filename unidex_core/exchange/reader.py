"""A small native reader of LeRobot v3.0 datasets (ours or LeRobot's), numpy out, pyarrow inside.

::

    ds = load_dataset(root)
    ds.num_episodes, ds.num_frames, ds.fps, ds.features, ds.tasks, ds.unidex
    ep = ds.episode(0)                 # {feature: array (T, *shape)}; (1,) features come as (T,)
    ep = ds.episode_by_key("clip03/shadow")
    for row, arrays in ds.iter_episodes(columns=["action", "observation.state"]): ...
    ds.validate()                      # [] or a list of problems (layout, indices, files, stats)

Video features (``observation.images.*``) are listed in ``ds.video_keys`` and decoded with PyAV
by ``ds.episode_video(index, key)`` (``(T, H, W, 3) uint8``); ``ds.episode()`` returns the parquet
features only. An episode is located through its row in
``meta/episodes`` (data file, then a filter on ``episode_index``), so files holding several
episodes (as LeRobot writes them) work as well as one file per episode (as UniDex writes them).
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from unidex_core import atomic as _io
from unidex_core.errors import InputError, UnknownNameError
from unidex_core.exchange.features import DEFAULT_KEYS, FeatureSpec
from unidex_core.exchange.layout import (
    CODEBASE_VERSION,
    INFO_PATH,
    JOURNAL_PATH,
    STATS_PATH,
    TASKS_PATH,
    UNIDEX_PATH,
    episode_meta_files,
    read_episode_rows,
)

__all__ = ["LocalDataset", "load_dataset", "column_to_numpy"]


def column_to_numpy(column, spec: FeatureSpec) -> np.ndarray:
    """An Arrow column of ``spec`` -> numpy ``(T, *shape)`` (``(T,)`` for (1,) features)."""
    import pyarrow as pa

    if isinstance(column, pa.ChunkedArray):
        column = column.combine_chunks() if column.num_chunks != 1 else column.chunk(0)
    if isinstance(column.type, pa.ExtensionType):
        column = column.storage
    t = len(column)
    if spec.is_scalar:
        return column.to_numpy(zero_copy_only=False).astype(spec.np_dtype, copy=False)
    values = column
    for _ in spec.shape:
        values = values.flatten()
    arr = values.to_numpy(zero_copy_only=False).astype(spec.np_dtype, copy=False)
    return arr.reshape((t, *spec.shape))


class LocalDataset:
    """A LeRobot v3.0 dataset folder, read with pyarrow (see the module docstring)."""

    def __init__(self, root: str | Path):
        import pyarrow.parquet as pq

        self.root = Path(root)
        info_path = self.root / INFO_PATH
        if not info_path.is_file():
            raise InputError(f"{self.root}: not a LeRobot dataset (no {INFO_PATH})")
        self.info: dict = json.loads(info_path.read_text())
        if self.info.get("codebase_version") != CODEBASE_VERSION:
            raise InputError(f"{info_path}: codebase_version {self.info.get('codebase_version')!r}; "
                             f"this reader handles {CODEBASE_VERSION}")
        self.features: dict[str, FeatureSpec] = {
            k: FeatureSpec.from_lerobot(k, v) for k, v in self.info["features"].items()
            if v.get("dtype") not in ("image", "video", "string")
        }
        self.video_features: dict[str, FeatureSpec] = {
            k: FeatureSpec.from_lerobot(k, v) for k, v in self.info["features"].items() if v.get("dtype") == "video"
        }
        self.fps: int = self.info["fps"]
        stats_path = self.root / STATS_PATH
        self.stats: dict = json.loads(stats_path.read_text()) if stats_path.is_file() else {}
        self.tasks: list[str] = []
        if (self.root / TASKS_PATH).is_file():
            t = pq.read_table(self.root / TASKS_PATH).to_pydict()
            index, names = t.get("task_index", []), t.get("__index_level_0__") or t.get("task") or []
            if len(index) != len(names):
                raise InputError(f"{self.root / TASKS_PATH}: {len(index)} task_index values but {len(names)} task "
                                 "names (column __index_level_0__ or task)")
            order = sorted(zip(index, names, strict=True))
            self.tasks = [name for _, name in order]
        self._episodes: list[dict] = read_episode_rows(episode_meta_files(self.root))
        upath = self.root / UNIDEX_PATH
        self.unidex: dict | None = json.loads(upath.read_text()) if upath.is_file() else None
        self.keys: dict[str, int] = self._load_keys()
        self._key_of_index: dict[int, str] = {i: k for k, i in self.keys.items()}

    def _load_keys(self) -> dict[str, int]:
        if self.unidex is None:
            return {}
        if self.unidex.get("complete") and "episode_keys" in self.unidex:
            return {k: i for i, k in enumerate(self.unidex["episode_keys"])}
        keys: dict[str, int] = {}
        jpath = self.root / JOURNAL_PATH
        if jpath.is_file():
            for line in jpath.read_text().splitlines():
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    continue
                if int(rec.get("episode_index", 1 << 62)) < len(self._episodes):
                    keys.setdefault(rec["key"], int(rec["episode_index"]))
        return keys

    # -- summary -------------------------------------------------------------------------------
    @property
    def num_episodes(self) -> int:
        return len(self._episodes)

    @property
    def num_frames(self) -> int:
        return int(sum(e["length"] for e in self._episodes))

    @property
    def complete(self) -> bool:
        """True when written by unidex and finalized (LeRobot-written datasets: always True)."""
        return True if self.unidex is None else bool(self.unidex.get("complete"))

    @property
    def episodes(self) -> list[dict]:
        """The rows of ``meta/episodes`` without the ``stats/...`` columns."""
        return [dict(e) for e in self._episodes]

    def __len__(self) -> int:
        return self.num_episodes

    def __repr__(self) -> str:
        return (f"LocalDataset({str(self.root)!r}, episodes={self.num_episodes}, frames={self.num_frames}, "
                f"fps={self.fps}, features={list(self.features)})")

    # -- episodes ------------------------------------------------------------------------------
    def data_file(self, index: int) -> Path:
        row = self._row(index)
        return self.root / self.info["data_path"].format(chunk_index=row["data/chunk_index"],
                                                         file_index=row["data/file_index"])

    @property
    def video_keys(self) -> list[str]:
        return list(self.video_features)

    def video_file(self, index: int, key: str) -> Path:
        """The MP4 holding episode ``index``'s frames of video feature ``key``."""
        if key not in self.video_features:
            raise UnknownNameError("video feature", key, self.video_features)
        row = self._row(index)
        return self.root / self.info["video_path"].format(video_key=key, chunk_index=row[f"videos/{key}/chunk_index"],
                                                          file_index=row[f"videos/{key}/file_index"])

    def episode_video(self, index: int, key: str) -> np.ndarray:
        """The decoded frames ``(T, H, W, 3) uint8`` of video feature ``key`` in episode ``index``."""
        from unidex_core.exchange.video import decode_video

        row = self._row(index)
        start = float(row[f"videos/{key}/from_timestamp"])
        return decode_video(self.video_file(index, key), start, start + row["length"] / self.fps)

    def _row(self, index: int) -> dict:
        if not 0 <= index < len(self._episodes):
            raise InputError(f"{self.root}: episode {index} out of range 0..{len(self._episodes) - 1}")
        return self._episodes[index]

    def episode_table(self, index: int, columns: Sequence[str] | None = None):
        """The episode's frames as a pyarrow Table."""
        import pyarrow.parquet as pq

        self._row(index)
        if columns is not None:
            unknown = [c for c in columns if c not in self.features]
            if unknown:
                raise UnknownNameError("feature", unknown[0], self.features)
            columns = list(dict.fromkeys([*columns, "episode_index"]))
        table = pq.read_table(self.data_file(index), columns=columns, filters=[("episode_index", "=", index)])
        return table

    def episode(self, index: int, columns: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """``{feature: array (T, *shape)}`` of one episode (all features unless ``columns``)."""
        table = self.episode_table(index, columns)
        names = columns if columns is not None else [c for c in table.column_names if c in self.features]
        return {n: column_to_numpy(table.column(n), self.features[n]) for n in names}

    def episode_by_key(self, key: str, columns: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        if key not in self.keys:
            raise UnknownNameError("episode key", key, self.keys)
        return self.episode(self.keys[key], columns)

    def episode_hand(self, index: int, registered) -> str | None:
        """The robot hand of episode ``index``: the key's last part (``<sequence>/<clip>/<hand>``) when it names a
        hand in ``registered``, else the dataset's only hand (``meta/unidex.json`` ``hands``), else its
        ``robot_type``; ``None`` when none of them is a registered hand."""
        registered = set(registered)
        last = self._key_of_index.get(index, "").rsplit("/", 1)[-1]
        if last in registered:
            return last
        hands = list((self.unidex or {}).get("hands") or [])
        if len(hands) == 1 and hands[0] in registered:
            return hands[0]
        robot = self.info.get("robot_type")
        return robot if robot in registered else None

    def episode_task(self, index: int) -> str:
        return self._row(index)["tasks"][0]

    def iter_episodes(self, columns: Sequence[str] | None = None) -> Iterator[tuple[dict, dict[str, np.ndarray]]]:
        """Yield ``(episode row, arrays)`` one episode at a time."""
        for i in range(self.num_episodes):
            yield dict(self._episodes[i]), self.episode(i, columns)

    def to_pandas(self, index: int):
        """One episode as a pandas DataFrame (array features as cells of nested lists)."""
        return self.episode_table(index).to_pandas()

    def episode_stats(self, index: int) -> dict[str, dict[str, np.ndarray]]:
        """The episode's ``stats/<feature>/<stat>`` columns as arrays."""
        import pyarrow.parquet as pq

        self._row(index)
        for path in episode_meta_files(self.root):
            t = pq.read_table(path, filters=[("episode_index", "=", index)])
            if t.num_rows:
                row = t.to_pylist()[0]
                out: dict[str, dict[str, np.ndarray]] = {}
                for col, v in row.items():
                    if col.startswith("stats/"):
                        _, feat, stat = col.split("/", 2)
                        out.setdefault(feat, {})[stat] = np.asarray(v)
                return out
        raise InputError(f"{self.root}: episode {index} has no stats row")

    # -- checks ----------------------------------------------------------------------------------
    def validate(self) -> list[str]:
        """Consistency problems (empty list: the dataset is consistent)."""
        import pyarrow.parquet as pq

        problems: list[str] = []
        info = self.info
        n, frames = self.num_episodes, self.num_frames
        if info.get("total_episodes") != n:
            problems.append(f"info.total_episodes={info.get('total_episodes')} but meta/episodes has {n} rows")
        if info.get("total_frames") != frames:
            problems.append(f"info.total_frames={info.get('total_frames')} but episode lengths sum to {frames}")
        if info.get("total_tasks") != len(self.tasks):
            problems.append(f"info.total_tasks={info.get('total_tasks')} but tasks.parquet has {len(self.tasks)}")
        for k in DEFAULT_KEYS:
            if k not in self.features:
                problems.append(f"feature '{k}' missing from info.features")
        missing_stats = [k for k in [*self.features, *self.video_features] if k not in self.stats]
        if missing_stats and n:
            problems.append(f"stats.json lacks {', '.join(missing_stats)}")
        referenced = set()
        start = 0
        for i, row in enumerate(self._episodes):
            if row["episode_index"] != i:
                problems.append(f"meta/episodes row {i} has episode_index {row['episode_index']}")
                continue
            if row["dataset_from_index"] != start or row["dataset_to_index"] != start + row["length"]:
                problems.append(f"episode {i}: dataset_from/to_index {row['dataset_from_index']}.."
                                f"{row['dataset_to_index']} != {start}..{start + row['length']}")
            for t in row["tasks"]:
                if t not in self.tasks:
                    problems.append(f"episode {i}: task {t!r} not in tasks.parquet")
            path = self.data_file(i)
            referenced.add(path.resolve())
            if not path.is_file():
                problems.append(f"episode {i}: data file {path.relative_to(self.root)} is missing")
                start += row["length"]
                continue
            try:
                t = pq.read_table(path, columns=list(DEFAULT_KEYS), filters=[("episode_index", "=", i)])
            except Exception as err:  # noqa: BLE001 - report any unreadable file
                problems.append(f"episode {i}: cannot read {path.relative_to(self.root)}: {err}")
                start += row["length"]
                continue
            d = {k: t.column(k).to_numpy() for k in DEFAULT_KEYS}
            length = row["length"]
            if t.num_rows != length:
                problems.append(f"episode {i}: {t.num_rows} frames in the data file, length says {length}")
            else:
                fi = np.arange(length)
                if not np.array_equal(d["frame_index"], fi):
                    problems.append(f"episode {i}: frame_index is not 0..{length - 1}")
                if not np.array_equal(d["index"], fi + start):
                    problems.append(f"episode {i}: index is not {start}..{start + length - 1}")
                if not np.allclose(d["timestamp"], fi / self.fps, atol=1e-4):
                    problems.append(f"episode {i}: timestamps are not frame_index / fps")
                bad = set(np.unique(d["task_index"]).tolist()) - set(range(len(self.tasks)))
                if bad:
                    problems.append(f"episode {i}: task_index {sorted(bad)} not in tasks.parquet")
            schema_names = set(pq.read_schema(path).names)
            absent = [k for k in self.features if k not in schema_names]
            if absent:
                problems.append(f"episode {i}: data file lacks columns {', '.join(absent)}")
            for key in self.video_features:
                try:
                    vpath = self.video_file(i, key)
                except KeyError:
                    problems.append(f"episode {i}: meta/episodes lacks the videos/{key}/* columns")
                    continue
                referenced.add(vpath.resolve())
                if not vpath.is_file():
                    problems.append(f"episode {i}: video {vpath.relative_to(self.root)} is missing")
            start += row["length"]
        data_dir = self.root / "data"
        if data_dir.is_dir():
            for p in sorted(data_dir.glob("*/*.parquet")):
                if p.resolve() not in referenced:
                    problems.append(f"orphan data file {p.relative_to(self.root)} (no episode refers to it)")
        for p in sorted((self.root / "videos").glob("*/*/*.mp4")) if (self.root / "videos").is_dir() else []:
            if p.resolve() not in referenced:
                problems.append(f"orphan video file {p.relative_to(self.root)} (no episode refers to it)")
        leftovers = [p for p in self.root.rglob("*") if _io.is_tmp_name(p.name)]
        if leftovers:
            problems.append(f"temp files left ({len(leftovers)}), e.g. {leftovers[0].relative_to(self.root)}")
        if self.unidex is not None:
            if not self.unidex.get("complete"):
                problems.append("meta/unidex.json: the dataset is not finalized (complete=false)")
            if sorted(self.keys.values()) != list(range(n)):
                problems.append(f"episode keys cover {len(self.keys)} of {n} episodes")
        return problems


def load_dataset(root: str | Path) -> LocalDataset:
    """Open a LeRobot v3.0 dataset folder (metadata is read now, frames on demand)."""
    return LocalDataset(root)

