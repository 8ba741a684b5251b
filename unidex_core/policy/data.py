"""Training windows from one or more UniDex datasets, with LeRobot's window semantics and bounded memory.

:class:`WindowDataset` returns, for a global frame index, exactly what ``LeRobotDataset(root,
delta_timestamps=...)`` returns for the same frame (tested against lerobot): the current observation
(state, mask, camera pose, point cloud, camera images), ``action`` windowed at the chunk's delta indices with
``action_is_pad`` (indices outside the episode are clamped to its first/last frame and flagged), and
the task string. ``chunk.T_world_camera`` is added for the ``official`` chunk convention.

Memory: the small per-frame columns (state, action, mask, camera pose: about 1 KB a frame) are held
in memory; point clouds are read on demand one Parquet row group at a time through a small LRU cache,
so peak memory does not grow with the number of episodes. Camera images (``observation.images.<camera>``,
LeRobot video features) are decoded a frame at a time on demand (:class:`~unidex_core.exchange.video.VideoFrameReader`,
a few open files) and returned as LeRobotDataset returns them: float32 ``(3, H, W)`` in [0, 1].

:class:`Mixture` samples frames from several datasets by weight (``--weight``) or by episode counts
(``--episodes``), deterministically from ``(seed, step)`` alone, so a resumed run draws the same batches.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core.errors import InputError
from unidex_core.policy.batch import ACTION, CAMERA, CHUNK_CAMERA, MASK, POINTS, STATE, ChunkSpec

__all__ = ["DatasetView", "WindowDataset", "Mixture", "stride_for", "split_episodes", "collate"]

_SMALL = (STATE, ACTION, MASK, CAMERA)


def stride_for(fps: float, target_fps: float | None, where: str) -> int:
    """Frames between chunk steps for a dataset at ``fps`` sampled at ``target_fps`` (``None``: 1)."""
    if target_fps is None:
        return 1
    s = fps / float(target_fps)
    if s < 1 or abs(s - round(s)) > 1e-6:
        raise InputError(f"{where}: {fps:g} fps is not a whole multiple of the target {target_fps:g} fps "
                         f"(choose a target of {fps:g}/k fps)")
    return int(round(s))


def split_episodes(n: int, fraction: float, seed: int) -> tuple[list[int], list[int], str]:
    """Train and held-out episode indices: ``ceil(fraction * n)`` held out when ``n >= 2`` (at least 1)."""
    if n < 2 or fraction <= 0:
        return list(range(n)), [], f"{n} episode(s): nothing held out" if n < 2 else "held-out fraction 0"
    k = min(n - 1, max(1, math.ceil(fraction * n)))
    held = sorted(np.random.default_rng(seed).choice(n, size=k, replace=False).tolist())
    return [i for i in range(n) if i not in held], held, f"{k} of {n} episodes held out"


class DatasetView:
    """One UniDex dataset folder: small columns in memory, point clouds read per row group."""

    def __init__(self, root: str | Path, cache_row_groups: int = 4):
        from unidex_core.exchange import load_dataset

        self.root = Path(root)
        self.ds = load_dataset(self.root)
        if not self.ds.complete:
            raise InputError(f"{self.root}: the dataset is not complete (conversion still running or interrupted; "
                             "finish it with `unidex convert --resume`)")
        missing = [k for k in _SMALL if k not in self.ds.features]
        if missing:
            raise InputError(f"{self.root / 'meta/info.json'}: features {missing} missing; policies need "
                             f"{list(_SMALL)} (datasets written by `unidex convert` >= 0.2 have them; re-convert)")
        self.fps = float(self.ds.fps)
        self.has_points = POINTS in self.ds.features
        self.tasks = self.ds.tasks
        cols: dict[str, list[np.ndarray]] = {
            k: [] for k in (*_SMALL, "episode_index", "index", "task_index", "timestamp")}
        self._files: dict[int, tuple[Path, np.ndarray, np.ndarray]] = {}
        for e in range(self.ds.num_episodes):
            ep = self.ds.episode(e, columns=[*_SMALL, "index", "task_index", "timestamp"])
            for k in cols:
                if k == "episode_index":
                    cols[k].append(np.full(len(ep[STATE]), e, dtype=np.int64))
                else:
                    cols[k].append(ep[k])
        self.cols = {k: np.concatenate(v) if v else np.zeros((0,)) for k, v in cols.items()}
        self.num_frames = len(self.cols[STATE])
        rows = self.ds.episodes
        self.ep_from = np.array([int(r["dataset_from_index"]) for r in rows], dtype=np.int64)
        self.ep_to = np.array([int(r["dataset_to_index"]) for r in rows], dtype=np.int64)
        # global index -> position in self.cols (they coincide for our datasets; LeRobot's too)
        if not np.array_equal(self.cols["index"], np.arange(self.num_frames)):
            raise InputError(f"{self.root}: frame 'index' column is not 0..{self.num_frames - 1} in episode order")
        self._rg_cache: OrderedDict = OrderedDict()
        self._cache_size = int(cache_row_groups)
        self._pq: dict[Path, Any] = {}
        self.video_keys = list(self.ds.video_keys)
        # per video feature, each episode's start time in its MP4 (read once: ``ds.episodes`` copies every row)
        self._video_from = {k: np.array([float(r[f"videos/{k}/from_timestamp"]) for r in rows])
                            for k in self.video_keys}
        self._videos: OrderedDict = OrderedDict()

    @property
    def num_episodes(self) -> int:
        return len(self.ep_from)

    def episode_of(self, index: int) -> int:
        return int(self.cols["episode_index"][index])

    def frames_of(self, episodes: list[int]) -> np.ndarray:
        return np.concatenate([np.arange(self.ep_from[e], self.ep_to[e]) for e in episodes]) if episodes else \
            np.zeros(0, dtype=np.int64)

    # -- point clouds, one row group at a time --------------------------------------------------
    def _row_groups(self, e: int):
        if e not in self._files:
            import pyarrow.parquet as pq

            path = self.ds.data_file(e)
            f = self._pq.get(path) or pq.ParquetFile(path)
            self._pq = {path: f}  # keep one open file
            idx = f.read(columns=["index"]).column("index").to_numpy()
            sizes = [f.metadata.row_group(i).num_rows for i in range(f.num_row_groups)]
            starts = np.concatenate([[0], np.cumsum(sizes)])
            self._files[e] = (path, idx, starts)
            if len(self._files) > 64:
                self._files.pop(next(iter(self._files)))
        return self._files[e]

    def pointcloud(self, index: int) -> np.ndarray:
        """``(N, 6)`` float32 cloud of global frame ``index``."""
        import pyarrow.parquet as pq

        from unidex_core.exchange.reader import column_to_numpy

        e = self.episode_of(index)
        path, idx, starts = self._row_groups(e)
        row = int(np.searchsorted(idx, index))
        rg = int(np.searchsorted(starts, row, side="right") - 1)
        key = (str(path), rg)
        if key not in self._rg_cache:
            f = self._pq.get(path) or pq.ParquetFile(path)
            table = f.read_row_group(rg, columns=[POINTS])
            self._rg_cache[key] = column_to_numpy(table.column(POINTS), self.ds.features[POINTS])
            while len(self._rg_cache) > self._cache_size:
                self._rg_cache.popitem(last=False)
        self._rg_cache.move_to_end(key)
        return np.array(self._rg_cache[key][row - starts[rg]], dtype=np.float32)


    # -- camera images, one frame at a time ----------------------------------------------------------
    def image(self, index: int, key: str) -> np.ndarray:
        """``(3, H, W)`` float32 in [0, 1]: video feature ``key`` at global frame ``index`` (LeRobot's layout)."""
        from unidex_core.exchange.video import VideoFrameReader

        if key not in self.video_keys:
            raise InputError(f"{self.root / 'meta/info.json'}: no video feature '{key}' "
                             f"(video features: {self.video_keys or 'none; convert with --images'})")
        e = self.episode_of(index)
        path = self.ds.video_file(e, key)
        reader = self._videos.get(path)
        if reader is None:
            reader = self._videos[path] = VideoFrameReader(path)
            while len(self._videos) > max(2, 2 * len(self.video_keys)):
                self._videos.popitem(last=False)[1].close()
        self._videos.move_to_end(path)
        t = float(self._video_from[key][e]) + float(self.cols["timestamp"][index])
        rgb = reader.frame(t, self.fps)
        return np.ascontiguousarray(rgb.transpose(2, 0, 1), dtype=np.float32) / np.float32(255)


@dataclass
class WindowDataset:
    """Windows of one dataset with LeRobot's ``delta_timestamps`` semantics (module docstring)."""

    view: DatasetView
    chunk: ChunkSpec
    with_points: bool = True
    with_images: bool = False

    def __len__(self) -> int:
        return self.view.num_frames

    def _query(self, index: int, deltas: list[int]) -> tuple[np.ndarray, np.ndarray]:
        e = self.view.episode_of(index)
        lo, hi = int(self.view.ep_from[e]), int(self.view.ep_to[e])
        q = index + np.asarray(deltas, dtype=np.int64)
        return np.clip(q, lo, hi - 1), (q < lo) | (q >= hi)

    def __getitem__(self, index: int) -> dict[str, Any]:
        v, c = self.view, self.view.cols
        index = int(index)
        deltas = self.chunk.action_delta_indices()
        q, pad = self._query(index, deltas)
        item: dict[str, Any] = {
            STATE: c[STATE][index].astype(np.float32),
            MASK: c[MASK][index].astype(bool),
            CAMERA: c[CAMERA][index].astype(np.float32),
            ACTION: c[ACTION][q].astype(np.float32),
            "action_is_pad": pad,
            "index": index,
            "episode_index": v.episode_of(index),
            "task": v.tasks[int(c["task_index"][index])] if v.tasks else "",
        }
        if self.chunk.frame == "official":
            qc, _ = self._query(index, [d + 1 for d in deltas])  # the frame each action belongs to
            item[CHUNK_CAMERA] = c[CAMERA][qc].astype(np.float32)
        if self.with_points and v.has_points:
            item[POINTS] = v.pointcloud(index)
        if self.with_images:
            for key in v.video_keys:
                item[key] = v.image(index, key)
        return item


def collate(items: list[dict[str, Any]]) -> dict[str, Any]:
    """Stack a list of items into a batch of torch tensors (strings stay lists)."""
    import torch

    out: dict[str, Any] = {}
    for k in items[0]:
        vals = [it[k] for it in items]
        if isinstance(vals[0], str):
            out[k] = vals
        else:
            out[k] = torch.as_tensor(np.stack([np.asarray(x) for x in vals]))
    return out


@dataclass
class Mixture:
    """Frames of several window datasets, sampled by weight, reproducibly from ``(seed, step)``."""

    datasets: list[WindowDataset]
    frames: list[np.ndarray]
    """Per dataset, the global frame indices it may sample (its training episodes)."""
    weights: list[float] = field(default_factory=list)
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.weights:
            self.weights = [float(len(f)) for f in self.frames]  # proportional to frames, as a concatenation
        if len(self.weights) != len(self.datasets):
            raise InputError(f"{len(self.weights)} weights for {len(self.datasets)} datasets: give one --weight "
                             "per --dataset, in order, or none")
        w = np.asarray(self.weights, dtype=np.float64)
        if (w < 0).any() or not np.isfinite(w).all():
            raise InputError(f"--weight values must be finite and >= 0, got {self.weights}")
        w = np.where([len(f) > 0 for f in self.frames], w, 0.0)
        if w.sum() <= 0:
            raise InputError("no frames to train on (every dataset is empty, held out or has weight 0)")
        self.p = w / w.sum()

    def indices(self, step: int, batch_size: int) -> list[tuple[int, int]]:
        """``batch_size`` (dataset, frame index) pairs for training step ``step``."""
        rng = np.random.default_rng([self.seed, step])
        ds = rng.choice(len(self.datasets), size=batch_size, p=self.p)
        return [(int(d), int(self.frames[d][rng.integers(len(self.frames[d]))])) for d in ds]

    def batch(self, step: int, batch_size: int) -> dict[str, Any]:
        return collate([self.datasets[d][i] for d, i in self.indices(step, batch_size)])
