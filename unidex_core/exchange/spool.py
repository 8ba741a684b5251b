"""One episode being recorded: frames spooled to an Arrow IPC file with streaming statistics.

:class:`EpisodeSpool` buffers frames (``add_frame``/``add_frames``), writes them batch by batch
into ``<spool_dir>/<key slug>-<pid>-<id>.arrow`` (videos are encoded into MP4 spool files beside
it as the frames arrive), so memory does not grow with the episode's length.
``finish(task)`` closes the files and returns a picklable :class:`SpooledEpisode` that
:meth:`DatasetWriter.commit_spooled <unidex_core.exchange.writer.DatasetWriter.commit_spooled>`
commits; worker processes build spools with ``EpisodeSpool(**writer.spool_args(), key=key)``.

Frames hold exactly the declared features (numpy arrays of the declared shape; dtypes are cast
within their kind, e.g. float64 -> float32, 0/1 -> bool).
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core.errors import InputError
from unidex_core.exchange._arrow import arrow_flat
from unidex_core.exchange._stats import RunningStats
from unidex_core.exchange.features import DEFAULT_KEYS, FeatureSpec, arrow_schema, feature_specs, lerobot_features
from unidex_core.exchange.video import VideoStreamWriter, encoder_from_info, video_stats_sample

__all__ = ["EpisodeSpool", "SpooledEpisode"]


def _slug(key: str) -> str:
    import hashlib

    h = hashlib.blake2b(key.encode(), digest_size=6).hexdigest()
    return f"{re.sub(r'[^A-Za-z0-9_.-]+', '_', key)[:48]}-{h}"


def _check_key(key: Any) -> str:
    if not isinstance(key, str) or not key or "\n" in key:
        raise InputError(f"episode key {key!r} must be a non-empty one-line string (e.g. 'clip03/shadow')")
    return key


def _check_task(task: Any, key: str) -> str:
    if not isinstance(task, str) or not task.strip():
        raise InputError(f"episode '{key}': task must be a non-empty string (the language instruction), "
                         f"got {task!r}")
    return task


def _coerce(spec: FeatureSpec, value: Any, batched: bool, where: str) -> np.ndarray:
    """``value`` as an array of ``spec``'s dtype, shape ``(T, *shape)`` (batched) or ``(1, *shape)``."""
    arr = np.asarray(value)
    want = spec.shape
    if spec.is_scalar:
        if batched and arr.ndim == 1:
            arr = arr[:, None]
        elif not batched and arr.ndim == 0:
            arr = arr.reshape(1)
    if not batched:
        arr = arr[None]
    if arr.shape[1:] != want:
        exp = f"(T, {', '.join(map(str, want))})" if batched else str(want)
        got = arr.shape if batched else arr.shape[1:]
        raise InputError(f"{where}: feature '{spec.name}' has shape {tuple(got)}, expected {exp}")
    dt = spec.np_dtype
    if arr.dtype == dt:
        return arr
    if dt.kind == "b" and arr.dtype.kind in "iuf":
        if np.isin(arr, (0, 1)).all():
            return arr.astype(bool)
        raise InputError(f"{where}: feature '{spec.name}' is bool; got {arr.dtype} values other than 0/1")
    if arr.dtype.kind in "biuf" and np.can_cast(arr.dtype, dt, casting="same_kind"):
        return arr.astype(dt)
    raise InputError(f"{where}: feature '{spec.name}' is {spec.dtype}; cannot store {arr.dtype} values in it")


def _to_arrow(spec: FeatureSpec, arr: np.ndarray):
    """(T, *shape) numpy -> the Arrow array of ``spec``'s storage type."""
    import pyarrow as pa

    t = arr.shape[0]
    flat = arrow_flat(arr)
    if spec.is_scalar:
        return flat
    if len(spec.shape) == 1:
        return pa.FixedSizeListArray.from_arrays(flat, spec.shape[0])
    out = flat
    n = t * spec.size
    for dim in reversed(spec.shape):
        n //= dim
        out = pa.ListArray.from_arrays(arrow_flat(np.arange(0, n * dim + 1, dim, dtype=np.int32)), out)
    return out


@dataclass
class SpooledEpisode:
    """A finished, not yet committed episode: its spool file, task and statistics (picklable)."""

    key: str
    task: str
    length: int
    path: str
    features: dict
    stats: dict = field(repr=False)
    videos: dict = field(default_factory=dict)
    """Video feature -> its encoded MP4 spool file."""


class EpisodeSpool:
    """Records one episode's frames into an Arrow IPC spool file with streaming statistics.

    Args:
        spool_dir: where the spool file goes (``DatasetWriter.spool_args()`` gives it).
        features: the dataset's features (FeatureSpec list or LeRobot dict, defaults excluded).
        key: the episode key (stable across reruns: it seeds the quantile subsample).
        batch_bytes: frames are buffered up to about this many bytes, then written as one batch.
    """

    def __init__(self, spool_dir: str | Path, features, key: str, batch_bytes: int = 8 << 20):
        self.key = _check_key(key)
        self.specs = feature_specs(features)
        self._features_json = lerobot_features(self.specs, include_defaults=False)
        self._data_specs = {n: s for n, s in self.specs.items() if not s.is_video}
        self._video_specs = {n: s for n, s in self.specs.items() if s.is_video}
        spool = Path(spool_dir)
        spool.mkdir(parents=True, exist_ok=True)
        self.path = spool / f"{_slug(key)}-{os.getpid()}-{id(self):x}.arrow"
        row_bytes = sum(s.size * s.np_dtype.itemsize for s in self._data_specs.values())
        self._batch_rows = max(1, int(batch_bytes) // max(row_bytes, 1))
        self._buf: dict[str, list[np.ndarray]] = {n: [] for n in self._data_specs}
        self._buf_rows = 0
        self._rows = 0
        self._stats = {n: RunningStats(s.stats_spec, key) for n, s in self.specs.items()}
        self._videos: dict[str, VideoStreamWriter] = {}
        self._video_frames = 0
        self._sink: Any = None  # pyarrow.OSFile, once the first batch is written
        self._ipc: Any = None  # pyarrow.ipc.RecordBatchFileWriter on _sink
        self.state = "open"

    def __len__(self) -> int:
        return self._rows + self._buf_rows

    def _video_writer(self, name: str) -> VideoStreamWriter:
        vw = self._videos.get(name)
        if vw is None:
            spec = self._video_specs[name]
            info = spec.info or {}
            fps = int(info.get("video.fps") or 30)
            path = self.path.with_name(f"{self.path.stem}.{re.sub(r'[^A-Za-z0-9_.-]+', '_', name)}.mp4")
            vw = self._videos[name] = VideoStreamWriter(path, fps, spec.shape[1], spec.shape[0],
                                                        encoder_from_info(info))
        return vw

    # -- adding frames ------------------------------------------------------------------------
    def _check_keys(self, frame: Mapping, what: str) -> None:
        if self.state != "open":
            raise InputError(f"episode '{self.key}' is {self.state}; no more frames can be added")
        if not isinstance(frame, Mapping):
            raise InputError(f"episode '{self.key}': {what} must be a dict of feature name -> array")
        got, want = set(frame), set(self.specs)
        if got != want:
            parts = []
            if want - got:
                parts.append(f"missing {', '.join(sorted(want - got))}")
            extra = got - want
            if extra:
                bad = sorted(extra)
                hint = " (timestamp/indices are written by the writer; the task goes to commit())" \
                    if extra & (set(DEFAULT_KEYS) | {"task"}) else ""
                parts.append(f"unknown {', '.join(bad)}{hint}")
            raise InputError(f"episode '{self.key}': {what} keys do not match the dataset features: "
                             f"{'; '.join(parts)}. Declared: {', '.join(self.specs)}")

    def add_frame(self, frame: Mapping[str, Any]) -> None:
        """Add one frame: ``{feature: array of the feature's shape}``."""
        self._check_keys(frame, "frame")
        where = f"episode '{self.key}' frame {len(self)}"
        arrays = {n: _coerce(s, frame[n], False, where) for n, s in self.specs.items()}
        self._append(arrays, 1)

    def add_frames(self, frames: Mapping[str, Any]) -> None:
        """Add T frames at once: ``{feature: array (T, *shape)}`` (scalars may be (T,))."""
        self._check_keys(frames, "frames")
        where = f"episode '{self.key}' frames from {len(self)}"
        arrays = {n: _coerce(s, frames[n], True, where) for n, s in self.specs.items()}
        lengths = {n: a.shape[0] for n, a in arrays.items()}
        if len(set(lengths.values())) != 1:
            raise InputError(f"{where}: features have different frame counts: {lengths}")
        t = next(iter(lengths.values()))
        if t:
            self._append(arrays, t)

    def _append(self, arrays: dict[str, np.ndarray], t: int) -> None:
        for n in self._video_specs:  # encoded now: frames are never buffered
            self._video_writer(n).add(arrays[n])
            self._stats[n].update(video_stats_sample(arrays[n]))
        self._video_frames += t
        for n in self._data_specs:
            self._buf[n].append(arrays[n])
        self._buf_rows += t
        if self._buf_rows >= self._batch_rows:
            self._flush()

    def _flush(self) -> None:
        if not self._buf_rows:
            return
        import pyarrow as pa

        cols = {n: (np.concatenate(parts) if len(parts) > 1 else parts[0]) for n, parts in self._buf.items()}
        for n, a in cols.items():
            self._stats[n].update(a)
        if self._ipc is None:
            self._schema = arrow_schema(self._data_specs, with_defaults=False)
            self._sink = pa.OSFile(str(self.path), "wb")
            self._ipc = pa.ipc.new_file(self._sink, self._schema)
        batch = pa.RecordBatch.from_arrays([_to_arrow(self._data_specs[n], cols[n]) for n in self._data_specs],
                                           schema=self._schema)
        self._ipc.write_batch(batch)
        self._rows += self._buf_rows
        self._buf = {n: [] for n in self._data_specs}
        self._buf_rows = 0

    def _close_files(self) -> None:
        if self._ipc is not None:
            self._ipc.close()
            self._sink.close()
            self._ipc = self._sink = None

    # -- ending ---------------------------------------------------------------------------------
    def finish(self, task: str) -> SpooledEpisode:
        """Close the spool; the episode must have at least one frame."""
        task = _check_task(task, self.key)
        if self.state != "open":
            raise InputError(f"episode '{self.key}' is already {self.state}")
        if len(self) == 0:
            raise InputError(f"episode '{self.key}' has no frames; skip it instead of committing it")
        self._flush()
        self._close_files()
        videos = {}
        for n in self._video_specs:
            vw = self._video_writer(n)
            vw.close()
            if vw.frames != self._rows:
                raise InputError(f"episode '{self.key}': video '{n}' has {vw.frames} frames, expected {self._rows}")
            videos[n] = str(vw.path)
        self.state = "finished"
        stats = {n: rs.result() for n, rs in self._stats.items()}
        return SpooledEpisode(self.key, task, self._rows, str(self.path), self._features_json, stats, videos)

    def abort(self) -> None:
        """Discard the episode and its spool file."""
        if self.state in ("aborted", "committed"):
            return
        self._close_files()
        self.state = "aborted"
        self._buf = {n: [] for n in self._data_specs}
        for vw in self._videos.values():
            vw.abort()
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass
