"""Streaming, atomic and resumable writer of LeRobot v3.0 datasets (native pyarrow, no lerobot import).

Usage::

    from unidex_core.exchange import DatasetWriter, faas_features

    w = DatasetWriter(out, fps=30, features=faas_features(pointcloud_points=10_000),
                      robot_type="shadow", info_extra={"hands": ["shadow"], "source": "hot3d"})
    for key, frames in clips:                      # key: a stable id, e.g. "P0001/clip03/shadow"
        if w.is_committed(key):                    # after resume=True
            continue
        with w.begin_episode(key) as ep:           # leaving the block without commit() discards it
            for f in frames:
                ep.add_frame({"observation.state": ..., "action": ..., ...})   # or ep.add_frames(arrays)
            ep.commit("pick up the mug")
    w.finalize()                                   # marks the dataset complete

    DatasetWriter(out, resume=True)                # after a crash: fps/features come from the folder

Frames hold exactly the declared features (numpy arrays of the declared shape; dtypes are cast
within their kind, e.g. float64 -> float32, 0/1 -> bool). The LeRobot bookkeeping columns
(``timestamp = frame_index / fps``, ``frame_index``, ``episode_index``, ``index``, ``task_index``)
are written by the writer.

Workers (other processes) can build episodes without the writer: ``EpisodeSpool(**w.spool_args(),
key=key)`` ... ``spool.finish(task)`` returns a picklable :class:`SpooledEpisode` that the parent
commits with ``w.commit_spooled(spooled)``.

This module holds the dataset writer and its commit; the paths are :mod:`.layout`'s, an episode
being recorded is :mod:`.spool`'s and reopening after a crash (``resume=True``) is :mod:`.recovery`'s.

Layout and guarantees (docs/dataset.md):

- every committed episode becomes its own ``data/chunk-CCC/file-FFF.parquet`` (episode ``i`` in
  chunk ``i // chunks_size``, file ``i % chunks_size``); frames are spooled to an Arrow IPC file
  under ``.unidex-spool/`` while the episode is recorded, so memory does not grow with its length;
- ``meta/episodes/chunk-CCC/file-MMM.parquet`` hold the episode rows (``meta_rows_per_file`` rows
  each, the last one rewritten per commit), ``meta/tasks.parquet``, ``meta/info.json``,
  ``meta/stats.json`` and our ``meta/unidex.json``; ``meta/unidex_progress.jsonl`` is the journal;
- commit order: task table -> data file (temp + rename) -> journal line -> episode row (the commit
  point: the episodes table is rewritten atomically) -> stats.json, info.json. A kill at any
  moment leaves metadata that claims only episodes whose data file is complete; ``resume=True``
  deletes temp files, spools and orphan data files, drops journal lines of unclaimed episodes and
  rebuilds info/stats from the episodes table;
- ``finalize()`` writes ``"complete": true`` and the episode keys into ``meta/unidex.json``;
- a ``"video"`` feature (:mod:`.video`) is encoded into an MP4 spool file while the episode is
  recorded; at commit it is renamed to ``videos/<key>/chunk-CCC/file-FFF.mp4`` (one file per
  episode, same indices as the data file) right after the data file, before the journal line, so
  the same guarantees hold (an unclaimed video is an orphan that ``resume=True`` deletes).
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from unidex_core import atomic as _io
from unidex_core._version import __version__
from unidex_core.errors import InputError
from unidex_core.exchange import recovery
from unidex_core.exchange._arrow import arrow_flat, arrow_row, arrow_values
from unidex_core.exchange._stats import (
    STAT_KEYS,
    StatsAggregate,
    episode_stats_for_indices,
    stats_to_json,
)
from unidex_core.exchange.features import (
    DEFAULT_KEYS,
    FeatureSpec,
    arrow_schema,
    default_features,
    feature_specs,
    lerobot_features,
)
from unidex_core.exchange.layout import (
    CODEBASE_VERSION,
    DATA_PATH,
    EPISODES_PATH,
    FORMAT_NAME,
    FORMAT_VERSION,
    INFO_PATH,
    JOURNAL_PATH,
    LOCK_NAME,
    RESERVED_UNIDEX_KEYS,
    SPOOL_DIR,
    STATS_PATH,
    TASKS_PATH,
    UNIDEX_PATH,
    VIDEO_PATH,
)
from unidex_core.exchange.spool import EpisodeSpool, SpooledEpisode, _check_key
from unidex_core.exchange.video import video_duration_s

__all__ = ["DatasetWriter", "EpisodeWriter"]

_META_FILE_BUDGET = 1 << 20  # bytes of stats per episodes-meta file before rolling over


class EpisodeWriter(EpisodeSpool):
    """An :class:`EpisodeSpool` bound to its :class:`DatasetWriter`; ``commit(task)`` writes it.

    As a context manager, leaving the block without ``commit()`` (or with an exception) aborts it.
    """

    def __init__(self, writer: DatasetWriter, key: str, batch_bytes: int = 8 << 20):
        super().__init__(writer.spool_dir, writer.specs, key, batch_bytes=batch_bytes)
        self._writer = writer

    def commit(self, task: str) -> int:
        """Write the episode into the dataset; returns its ``episode_index``."""
        spooled = self.finish(task)  # raises (episode still open) on a bad task or no frames
        try:
            index = self._writer.commit_spooled(spooled)
        except BaseException:
            self.abort()
            raise
        self._writer._open_keys.discard(self.key)
        self.state = "committed"
        return index

    def abort(self) -> None:
        super().abort()
        self._writer._open_keys.discard(self.key)

    def __enter__(self) -> EpisodeWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self.state != "committed":
            self.abort()


def _stats_columns_schema(specs: Mapping[str, FeatureSpec]):
    import pyarrow as pa

    fields = []
    for name, spec in specs.items():
        kind = spec.stats_spec.np_dtype.kind
        ext = pa.bool_() if kind == "b" else pa.int64() if kind in "iu" else pa.float64()
        for k in STAT_KEYS:
            t = ext if k in ("min", "max") else pa.int64() if k == "count" else pa.float64()
            lt = pa.list_(t)
            if spec.is_video and k != "count":  # (3, 1, 1), as lerobot stores image stats
                lt = pa.list_(pa.list_(pa.list_(t)))
            fields.append(pa.field(f"stats/{name}/{k}", lt))
    return fields


def _episodes_schema(specs: Mapping[str, FeatureSpec]):
    import pyarrow as pa

    head = [
        pa.field("episode_index", pa.int64()), pa.field("tasks", pa.list_(pa.string())),
        pa.field("length", pa.int64()), pa.field("data/chunk_index", pa.int64()),
        pa.field("data/file_index", pa.int64()), pa.field("dataset_from_index", pa.int64()),
        pa.field("dataset_to_index", pa.int64()),
    ]
    for name, spec in specs.items():  # lerobot's order: after the data columns, before the stats
        if spec.is_video:
            head += [pa.field(f"videos/{name}/chunk_index", pa.int64()),
                     pa.field(f"videos/{name}/file_index", pa.int64()),
                     pa.field(f"videos/{name}/from_timestamp", pa.float64()),
                     pa.field(f"videos/{name}/to_timestamp", pa.float64())]
    tail = [pa.field("meta/episodes/chunk_index", pa.int64()), pa.field("meta/episodes/file_index", pa.int64())]
    return pa.schema(head + _stats_columns_schema(specs) + tail)


def _stats_row(ep_stats: Mapping[str, Mapping[str, np.ndarray]], specs: Mapping[str, FeatureSpec]) -> dict:
    row = {}
    for name, spec in specs.items():
        st = ep_stats[name]
        for k in STAT_KEYS:
            v: np.ndarray = np.asarray(st[k]).reshape(-1)
            if k in ("min", "max") and spec.stats_spec.np_dtype.kind in "biu" \
                    and not np.isfinite(v.astype(float)).all():
                raise InputError(f"stats of '{name}': {k} is not finite")
            if spec.is_video and k != "count":
                v = v.reshape(spec.stats_shape)
            row[f"stats/{name}/{k}"] = v  # a list of numbers (arrow_row takes the array as it is)
    return row


def _stats_json(stats: Mapping[str, Mapping[str, np.ndarray]], specs: Mapping[str, FeatureSpec]) -> dict:
    """``meta/stats.json``: every statistic but ``count`` as float64 (as lerobot 0.6 writes them: its
    normaliser computes ``max - min``, which fails on bool tensors), video stats shaped (3, 1, 1)."""
    out = {}
    for name, st in stats.items():
        spec = specs.get(name)
        st = {k: (np.asarray(v, dtype=np.float64) if k != "count" else v) for k, v in st.items()}
        if spec is not None and spec.is_video:
            st = {k: (v.reshape(spec.stats_shape) if k != "count" else v) for k, v in st.items()}
        out[name] = st
    return stats_to_json(out)


class DatasetWriter:
    """Writes a LeRobot v3.0 dataset episode by episode (module docstring).

    Args:
        root: the dataset folder (created; it must be empty or absent unless ``resume``/``overwrite``).
        fps: frames per second (an integer, as LeRobot stores it). Optional with ``resume``.
        features: :class:`FeatureSpec` list or LeRobot features dict (without the 5 defaults).
            Optional with ``resume``; when given it must match the folder's.
        robot_type: ``info.json``'s robot_type (e.g. the hand name).
        info_extra: JSON-serialisable provenance stored at the top level of ``meta/unidex.json``
            (hands, sides, source, calibration ...). With ``resume`` its keys must agree with the
            stored ones (new keys are added).
        resume: continue the dataset in ``root`` (after a crash, or to add episodes).
        overwrite: delete the dataset in ``root`` and start a new one.
        chunks_size: files per ``chunk-XXX`` folder (LeRobot's default 1000).
        meta_rows_per_file: episode rows per ``meta/episodes`` file (default: about 1 MB of stats
            per file, at most 1000 rows); the last file is rewritten at each commit.
        durable: fsync files and renames (survives power loss, not only a killed process).
    """

    def __init__(self, root: str | Path, fps: float | None = None, features=None, robot_type: str | None = None,
                 info_extra: Mapping[str, Any] | None = None, *, resume: bool = False, overwrite: bool = False,
                 chunks_size: int = 1000, meta_rows_per_file: int | None = None, durable: bool = True):
        import pyarrow  # noqa: F401  (fail early with a clear message when missing)

        if resume and overwrite:
            raise InputError("choose one of resume=True (continue the dataset) and overwrite=True (replace it)")
        self.root = Path(root)
        self.durable = durable
        self._open_keys: set[str] = set()
        self._lock_fh: IO[str] | None = None
        self._broken: BaseException | None = None
        self._closed = False
        extra = dict(info_extra or {})
        try:
            json.dumps(extra)
        except (TypeError, ValueError) as err:
            raise InputError(f"info_extra must be JSON-serialisable: {err}") from None
        clash = sorted(set(extra) & set(RESERVED_UNIDEX_KEYS))
        if clash:
            raise InputError(f"info_extra keys {clash} are reserved in meta/unidex.json; "
                             f"reserved: {', '.join(RESERVED_UNIDEX_KEYS)}")

        if self.root.exists() and not self.root.is_dir():
            raise InputError(f"output {self.root} exists and is not a folder")
        try:
            if self._unfinished_creation():  # a run killed while creating the folder: start it again
                self._lock()
                self._clear_dataset()
            holds = self._holds_dataset()
            if self.root.exists() and not self.root.is_dir():
                raise InputError(f"output {self.root} exists and is not a folder")
            if holds and not (resume or overwrite):
                raise InputError(f"output folder {self.root} already holds a dataset; pass resume=True (--resume) "
                                 f"to continue it or overwrite=True (--overwrite) to replace it")
            if not holds and self._non_empty():
                raise InputError(f"output folder {self.root} is not empty and holds no dataset; "
                                 f"choose an empty or new folder (it is never deleted, even with overwrite=True)")
            if holds and overwrite:
                self._lock()
                self._clear_dataset()
                holds = False
            if holds:  # resume
                self._lock()
                self._open_existing(fps, features, robot_type, extra)
            else:
                # (resume=True on an absent or empty folder starts a new dataset: the first run died early)
                if fps is None or features is None:
                    raise InputError(f"new dataset {self.root}: fps and features are required")
                self.root.mkdir(parents=True, exist_ok=True)
                self._lock()
                self._create(fps, features, robot_type, extra, chunks_size, meta_rows_per_file)
        except BaseException:
            self._unlock()  # a refused or failed open never keeps the folder locked
            raise

    # -- folder checks ------------------------------------------------------------------------
    def _holds_dataset(self) -> bool:
        return (self.root / INFO_PATH).is_file() or (self.root / UNIDEX_PATH).is_file()

    def _unfinished_creation(self) -> bool:
        """Only our lock, temp files and at most one of unidex.json/info.json: a creation cut short."""
        if not self.root.is_dir():
            return False
        real = [p for p in self.root.rglob("*")
                if p.is_file() and p.name != LOCK_NAME and not _io.is_tmp_name(p.name)]
        rel = {p.relative_to(self.root).as_posix() for p in real}
        if not rel or not rel <= {UNIDEX_PATH, INFO_PATH} or rel == {UNIDEX_PATH, INFO_PATH}:
            return False
        if rel == {INFO_PATH}:  # info.json alone could be somebody else's dataset
            return False
        return True

    def _non_empty(self) -> bool:
        """Anything but our lock file and temp files."""
        if not self.root.is_dir():
            return False
        return any(p.is_file() and p.name != LOCK_NAME and not _io.is_tmp_name(p.name)
                   for p in self.root.rglob("*"))

    def _clear_dataset(self) -> None:
        for p in self.root.iterdir():
            if p.name == LOCK_NAME:
                continue
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()

    def _lock(self) -> None:
        if self._lock_fh is not None:
            return
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return
        self.root.mkdir(parents=True, exist_ok=True)
        fh = open(self.root / LOCK_NAME, "a+")
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            raise InputError(f"output folder {self.root} is being written by another process "
                             f"(lock {self.root / LOCK_NAME}); wait for it or stop it first") from None
        self._lock_fh = fh

    def _unlock(self) -> None:
        if self._lock_fh is not None:
            try:
                (self.root / LOCK_NAME).unlink()
            except FileNotFoundError:
                pass
            self._lock_fh.close()
            self._lock_fh = None

    # -- creation / reopening -----------------------------------------------------------------
    def _init_state(self, fps, specs, robot_type, extra, chunks_size, rows_per_file) -> None:
        self.fps = fps
        self.specs: dict[str, FeatureSpec] = specs
        self.robot_type = robot_type
        self.info_extra = extra
        self.chunks_size = int(chunks_size)
        self.meta_rows_per_file = int(rows_per_file)
        self.spool_dir = self.root / SPOOL_DIR
        self._all_specs = {**specs, **default_features()}
        self._video_specs = {n: s for n, s in specs.items() if s.is_video}
        self._ep_schema = _episodes_schema(self._all_specs)
        self._data_schema = arrow_schema(specs)
        # dictionary encoding only pays for discrete columns; on float arrays it is slow and useless
        self._dictionary_columns = [n for n, s in self._all_specs.items()
                                    if not s.is_video and s.np_dtype.kind in "biu"]
        self._keys: dict[str, int] = {}
        self._lengths: list[int] = []
        self._tasks: dict[str, int] = {}
        self._tail = None  # pyarrow Table: the rows of the last, not yet full, episodes file
        self._n = 0
        self._frames = 0
        self._agg = StatsAggregate({n: s.stats_spec for n, s in self._all_specs.items()})

    @staticmethod
    def _check_fps(fps) -> int:
        try:
            f = float(fps)
        except (TypeError, ValueError):
            raise InputError(f"fps must be a positive integer, got {fps!r}") from None
        if not f > 0 or f != int(f):
            raise InputError(f"fps must be a positive integer (LeRobot stores an int), got {fps!r}")
        return int(f)

    def _create(self, fps, features, robot_type, extra, chunks_size, rows_per_file=None) -> None:
        specs = feature_specs(features)
        if int(chunks_size) < 1:
            raise InputError(f"chunks_size must be >= 1, got {chunks_size}")
        n_channels = sum(s.shape[-1] for s in {**specs, **default_features()}.values())
        rows = max(1, min(1000, _META_FILE_BUDGET // (n_channels * len(STAT_KEYS) * 8)))
        if rows_per_file is not None:
            if int(rows_per_file) < 1:
                raise InputError(f"meta_rows_per_file must be >= 1, got {rows_per_file}")
            rows = int(rows_per_file)
        self._init_state(self._check_fps(fps), specs, robot_type, extra, chunks_size, rows)
        recovery.remove_temp_files(self.root, self.spool_dir)  # those of a creation cut short
        self._write_unidex(complete=False)
        self._write_info()

    def _open_existing(self, fps, features, robot_type, extra) -> None:
        unidex, info = recovery.read_metadata(self.root)
        specs = feature_specs({k: v for k, v in info["features"].items() if k not in DEFAULT_KEYS})
        stored_extra = {k: v for k, v in unidex.items() if k not in RESERVED_UNIDEX_KEYS}
        self._check_same_run(info, specs, stored_extra, fps, features, robot_type, extra)
        stored_extra.update(extra)
        self._init_state(info["fps"], specs, info.get("robot_type"), stored_extra, info.get("chunks_size", 1000),
                         unidex.get("writer", {}).get("meta_rows_per_file", 100))
        state = recovery.recover(self.root, self.spool_dir, video_keys=list(self._video_specs),
                                 all_specs=self._all_specs, ep_schema=self._ep_schema,
                                 rows_per_file=self.meta_rows_per_file, agg=self._agg, durable=self.durable)
        self._tasks = state.tasks
        self._keys = state.keys
        self._n = len(state.lengths)
        self._lengths = state.lengths
        self._frames = int(sum(self._lengths))
        self._tail = state.tail
        self._write_stats()
        self._write_info()
        self._write_unidex(complete=False)

    def _check_same_run(self, info: dict, specs: dict[str, FeatureSpec], stored_extra: dict, fps, features,
                        robot_type, extra: dict) -> None:
        """The run's settings (those given) must be the stored dataset's."""
        problems = []
        if fps is not None and self._check_fps(fps) != info["fps"]:
            problems.append(f"fps {fps} != {info['fps']}")
        if features is not None:
            given = feature_specs(features)
            if lerobot_features(given, False) != lerobot_features(specs, False):
                diff = sorted(set(given) ^ set(specs)) or [
                    n for n in given if given[n].to_lerobot() != specs[n].to_lerobot()]
                problems.append(f"features differ ({', '.join(diff)})")
        if robot_type is not None and robot_type != info.get("robot_type"):
            problems.append(f"robot_type {robot_type!r} != {info.get('robot_type')!r}")
        for k, v in extra.items():
            if k in stored_extra and stored_extra[k] != v:
                problems.append(f"info_extra['{k}'] {v!r} != stored {stored_extra[k]!r}")
        if problems:
            raise InputError(f"cannot resume {self.root}: the run differs from the dataset: {'; '.join(problems)}. "
                             f"Use the same settings, or overwrite=True to start again")

    # -- public state -------------------------------------------------------------------------
    @property
    def num_episodes(self) -> int:
        return self._n

    @property
    def num_frames(self) -> int:
        return self._frames

    @property
    def committed_keys(self) -> dict[str, int]:
        """``{episode key: episode_index}`` of the committed episodes."""
        return dict(self._keys)

    def is_committed(self, key: str) -> bool:
        return key in self._keys

    def __contains__(self, key: str) -> bool:
        return key in self._keys

    def spool_args(self) -> dict:
        """Keyword arguments for an :class:`EpisodeSpool` in another process (add ``key=``)."""
        return {"spool_dir": str(self.spool_dir), "features": lerobot_features(self.specs, include_defaults=False)}

    # -- episodes ------------------------------------------------------------------------------
    def _check_usable(self) -> None:
        if self._closed:
            raise InputError(f"dataset writer for {self.root} is closed (finalized or closed)")
        if self._broken is not None:
            raise InputError(f"dataset writer for {self.root} failed earlier ({self._broken}); reopen it with "
                             f"resume=True") from self._broken

    def begin_episode(self, key: str, batch_bytes: int = 8 << 20) -> EpisodeWriter:
        """Start recording the episode ``key`` (unique in the dataset)."""
        self._check_usable()
        key = _check_key(key)
        if key in self._keys:
            raise InputError(f"episode '{key}' is already committed (episode {self._keys[key]}) in {self.root}; "
                             f"check writer.is_committed(key) to skip it")
        if key in self._open_keys:
            raise InputError(f"episode '{key}' is already being recorded")
        ep = EpisodeWriter(self, key, batch_bytes=batch_bytes)
        self._open_keys.add(key)
        return ep

    def commit_spooled(self, ep: SpooledEpisode) -> int:
        """Commit a finished :class:`SpooledEpisode`; returns its ``episode_index``."""
        self._check_usable()
        if ep.key in self._keys:
            raise InputError(f"episode '{ep.key}' is already committed (episode {self._keys[ep.key]})")
        if ep.features != lerobot_features(self.specs, include_defaults=False):
            raise InputError(f"episode '{ep.key}' was recorded with other features than the dataset's")
        try:
            index = self._commit(ep)
        except BaseException as err:
            self._broken = err
            raise
        try:
            os.unlink(ep.path)
        except FileNotFoundError:
            pass
        return index

    def _commit(self, ep: SpooledEpisode) -> int:
        import pyarrow as pa
        import pyarrow.parquet as pq

        i, length = self._n, int(ep.length)
        start = self._frames
        task_index = self._task_index(ep.task)  # (a) the task table, before anything refers to it
        chunk, fidx = divmod(i, self.chunks_size)
        rel = DATA_PATH.format(chunk_index=chunk, file_index=fidx)
        final = self.root / rel
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = _io.tmp_path(final)
        # (b) the data file: spool batches + bookkeeping columns, temp name then rename
        with pa.OSFile(ep.path, "rb") as src:  # read batch by batch (a memory map would stay resident)
            reader = pa.ipc.open_file(src)
            if reader.num_record_batches == 0 and length:
                raise InputError(f"episode '{ep.key}': spool {ep.path} is empty")
            with pq.ParquetWriter(tmp, self._data_schema, compression="snappy",
                                  use_dictionary=self._dictionary_columns) as out:
                done = 0
                for b in range(reader.num_record_batches):
                    batch = reader.get_batch(b)
                    t = batch.num_rows
                    fi = np.arange(done, done + t, dtype=np.int64)
                    cols = [c.storage if isinstance(c.type, pa.ExtensionType) else c for c in batch.columns]
                    cols += [
                        arrow_flat((fi / self.fps).astype(np.float32)),
                        arrow_flat(fi),
                        arrow_flat(np.full(t, i, dtype=np.int64)),
                        arrow_flat(fi + start),
                        arrow_flat(np.full(t, task_index, dtype=np.int64)),
                    ]
                    out.write_batch(pa.RecordBatch.from_arrays(cols, schema=self._data_schema))
                    done += t
        if done != length:
            tmp.unlink()
            raise InputError(f"episode '{ep.key}': spool holds {done} frames, expected {length}")
        _io.replace_durably(tmp, final, self.durable)
        # (b') the videos: encoded in the spool, renamed into place (same indices as the data file)
        video_cols = {}
        for vkey in self._video_specs:
            src = Path(ep.videos[vkey]) if vkey in ep.videos else None
            if src is None or not src.is_file():
                raise InputError(f"episode '{ep.key}': the video of '{vkey}' is missing from the spool")
            vrel = VIDEO_PATH.format(video_key=vkey, chunk_index=chunk, file_index=fidx)
            vfinal = self.root / vrel
            vfinal.parent.mkdir(parents=True, exist_ok=True)
            _io.replace_durably(src, vfinal, self.durable)
            video_cols.update({f"videos/{vkey}/chunk_index": chunk, f"videos/{vkey}/file_index": fidx,
                               f"videos/{vkey}/from_timestamp": 0.0,
                               f"videos/{vkey}/to_timestamp": video_duration_s(vfinal)})
        # (c) the journal line (a line past the episodes table is dropped on resume)
        self._journal({"key": ep.key, "episode_index": i, "length": length, "task": ep.task, "data_file": rel})
        # (d) the episode row: rewriting the last episodes file is the commit point
        fi = np.arange(length, dtype=np.int64)
        stats = dict(ep.stats)
        d = default_features()
        stats["timestamp"] = episode_stats_for_indices(d["timestamp"], (fi / self.fps).astype(np.float32), ep.key)
        stats["frame_index"] = episode_stats_for_indices(d["frame_index"], fi, ep.key)
        stats["episode_index"] = episode_stats_for_indices(d["episode_index"], np.full(length, i), ep.key)
        stats["index"] = episode_stats_for_indices(d["index"], fi + start, ep.key)
        stats["task_index"] = episode_stats_for_indices(d["task_index"], np.full(length, task_index), ep.key)
        m = i // self.meta_rows_per_file
        mchunk, mfile = divmod(m, self.chunks_size)
        row = {
            "episode_index": i, "tasks": [ep.task], "length": length,
            "data/chunk_index": chunk, "data/file_index": fidx,
            "dataset_from_index": start, "dataset_to_index": start + length,
            **video_cols,
            **_stats_row(stats, self._all_specs),
            "meta/episodes/chunk_index": mchunk, "meta/episodes/file_index": mfile,
        }
        new = arrow_row(row, self._ep_schema)
        rows = new if self._tail is None else pa.concat_tables([self._tail, new]).combine_chunks()
        mpath = self.root / EPISODES_PATH.format(chunk_index=mchunk, file_index=mfile)
        mpath.parent.mkdir(parents=True, exist_ok=True)
        mtmp = _io.tmp_path(mpath)
        pq.write_table(rows, mtmp, compression="snappy")
        _io.replace_durably(mtmp, mpath, self.durable)
        # committed
        self._tail = rows if rows.num_rows < self.meta_rows_per_file else None
        self._n += 1
        self._frames += length
        self._lengths.append(length)
        self._keys[ep.key] = i
        self._agg.add(stats)
        # (e) derived metadata
        self._write_stats()
        self._write_info()
        return i

    def _task_index(self, task: str) -> int:
        if task not in self._tasks:
            self._tasks[task] = len(self._tasks)
            self._write_tasks()
        return self._tasks[task]

    def _journal(self, rec: dict) -> None:
        path = self.root / JOURNAL_PATH
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "a") as fh:
            fh.write(json.dumps(rec) + "\n")
            fh.flush()
            if self.durable:
                os.fsync(fh.fileno())

    # -- metadata files --------------------------------------------------------------------------
    def info(self) -> dict:
        """The current ``meta/info.json`` content."""
        return {
            "codebase_version": CODEBASE_VERSION,
            "robot_type": self.robot_type,
            "total_episodes": self._n,
            "total_frames": self._frames,
            "total_tasks": len(self._tasks),
            "chunks_size": self.chunks_size,
            "data_files_size_in_mb": 100,
            "video_files_size_in_mb": 200,
            "fps": self.fps,
            "splits": {"train": f"0:{self._n}"} if self._n else {},
            "data_path": DATA_PATH,
            "video_path": VIDEO_PATH if self._video_specs else None,
            "features": lerobot_features(self.specs),
        }

    def _write_info(self, indent: int | None = None) -> None:
        _io.atomic_write_json(self.root / INFO_PATH, self.info(), self.durable, indent=indent)

    def _write_stats(self, indent: int | None = None) -> None:
        # compact while writing (json's C encoder), indented as LeRobot's by finalize()
        _io.atomic_write_json(self.root / STATS_PATH, _stats_json(self._agg.result(), self._all_specs),
                              self.durable, indent=indent)

    def _write_tasks(self) -> None:
        """``meta/tasks.parquet`` as pandas writes it (index = task string), with pyarrow alone."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        path = self.root / TASKS_PATH
        path.parent.mkdir(parents=True, exist_ok=True)
        names = list(self._tasks)
        pandas_meta = {
            "index_columns": ["__index_level_0__"],
            "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                                "metadata": {"encoding": "UTF-8"}}],
            "columns": [
                {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
                 "metadata": None},
                {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode", "numpy_type": "object",
                 "metadata": None},
            ],
            "creator": {"library": "pyarrow", "version": pa.__version__},
            "pandas_version": "2.2.0",
        }
        schema = pa.schema([pa.field("task_index", pa.int64()), pa.field("__index_level_0__", pa.string())],
                           metadata={b"pandas": json.dumps(pandas_meta).encode()})
        table = pa.Table.from_arrays([arrow_values(pa.int64(), [self._tasks[t] for t in names]),
                                      arrow_values(pa.string(), names)],
                                     schema=schema)
        tmp = _io.tmp_path(path)
        pq.write_table(table, tmp)
        _io.replace_durably(tmp, path, self.durable)

    def _write_unidex(self, complete: bool) -> None:
        doc = {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "complete": complete,
            "library": "unidex-core",
            "library_version": __version__,
            "codebase_version": CODEBASE_VERSION,
            "writer": {"meta_rows_per_file": self.meta_rows_per_file, "journal": JOURNAL_PATH},
            **self.info_extra,
            "episodes_committed": self._n,
        }
        if complete:
            by_index = sorted(self._keys.items(), key=lambda kv: kv[1])
            doc["episode_keys"] = [k for k, _ in by_index]
        _io.atomic_write_json(self.root / UNIDEX_PATH, doc, self.durable)

    # -- ending ------------------------------------------------------------------------------------
    def finalize(self) -> None:
        """Mark the dataset complete (``meta/unidex.json``) and close the writer."""
        self._check_usable()
        if self._open_keys:
            raise InputError(f"episodes still being recorded: {', '.join(sorted(self._open_keys))}; "
                             f"commit or abort them before finalize()")
        if self._n == 0:
            raise InputError(f"no episode was committed to {self.root}; an empty dataset cannot be finalized")
        self._write_stats(indent=4)
        self._write_info(indent=4)
        self._write_unidex(complete=True)
        self.close()

    def close(self) -> None:
        """Release the folder without marking it complete (resume later with ``resume=True``)."""
        if self._closed:
            return
        self._closed = True
        shutil.rmtree(getattr(self, "spool_dir", self.root / SPOOL_DIR), ignore_errors=True)
        self._unlock()

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    def __del__(self):  # pragma: no cover - best effort
        try:
            if self._lock_fh is not None:
                self._lock_fh.close()
        except Exception:
            pass

