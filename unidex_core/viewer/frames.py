"""One frame of a UniDex dataset at a time: the data behind ``unidex view``.

:class:`DatasetFrames` opens a dataset's metadata (``meta/info.json``, the episodes table, the tasks)
and reads frames on demand. A frame's Parquet columns come from the one row group that holds it
(only that row group is kept, so memory is one row group: at most the writer's ``batch_bytes``,
about 8 MB, for datasets written by unidex). A row group larger than :attr:`DatasetFrames.max_row_group_bytes`
(uncompressed; e.g. a LeRobot-written file) is streamed in batches of :attr:`DatasetFrames.stream_rows`
rows and only the batch holding the frame is kept (moving forward continues the stream, moving back
restarts it). Its camera images from the episode's MP4 through
:class:`~unidex_core.exchange.video.VideoFrameReader` (seek to the key frame, decode forward; one open
file per video feature). Nothing is read for the whole dataset or a whole episode.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from unidex_core import faas
from unidex_core.errors import InputError
from unidex_core.exchange.features import CAMERA_POSE as CAMERA
from unidex_core.exchange.features import CONVERGED, RESIDUAL, STATE
from unidex_core.exchange.features import FAAS_MASK as MASK
from unidex_core.exchange.features import POINTCLOUD as POINTS

if TYPE_CHECKING:
    from unidex_core.exchange.video import VideoFrameReader

__all__ = ["DatasetFrames", "ViewFrame"]

_REQUIRED = (STATE, MASK)
_OPTIONAL = (CAMERA, POINTS, RESIDUAL, CONVERGED)


@dataclass
class ViewFrame:
    """Frame ``frame`` (0-based, inside the episode) of episode ``episode``.

    Attributes:
        state: ``(82,)`` FAAS state (wrists ``T_camera_wrist`` in the frame's camera, docs/conversion.md).
        mask: ``(82,)`` bool FAAS mask (a side is present where its wrist dims are True).
        T_world_camera: ``(4, 4)`` the frame's camera in the world (identity when the dataset has no
            ``observation.T_world_camera``: the world is then the camera frame).
        timestamp: seconds from the episode start (the ``timestamp`` column).
        cloud: ``(N, 6)`` xyz (camera frame, m) + rgb in [0, 1], or None without ``observation.pointcloud``.
        residual_mm: ``(10,)`` per-fingertip residual (NaN where absent), or None.
        converged: ``(2,)`` bool (right, left), or None.
        images: video feature -> ``(H, W, 3) uint8`` (empty without video features or when not asked).
    """

    episode: int
    frame: int
    state: np.ndarray
    mask: np.ndarray
    T_world_camera: np.ndarray
    timestamp: float
    cloud: np.ndarray | None = None
    residual_mm: np.ndarray | None = None
    converged: np.ndarray | None = None
    images: dict[str, np.ndarray] = field(default_factory=dict)

    def present(self, side: str) -> bool:
        """The FAAS mask marks ``side`` present in this frame."""
        return bool(self.mask[faas.WRIST[side].start])


class DatasetFrames:
    """Random access to single frames of a UniDex (LeRobot v3.0) dataset folder (module docstring)."""

    max_row_group_bytes: int = 32 << 20
    """A row group up to this size (uncompressed) is read whole and kept; a larger one is streamed."""
    stream_rows: int = 16
    """Rows per batch when a large row group is streamed."""

    def __init__(self, root: str | Path):
        from unidex_core.exchange import load_dataset

        self.root = Path(root)
        if not self.root.is_dir():
            raise InputError(f"{self.root}: no such dataset folder")
        self.ds = load_dataset(self.root)
        missing = [k for k in _REQUIRED if k not in self.ds.features]
        if missing:
            raise InputError(f"{self.root / 'meta/info.json'}: features {missing} missing; the viewer needs "
                             f"{list(_REQUIRED)} (a dataset written by `unidex convert`)")
        self.fps = float(self.ds.fps)
        self.columns = [k for k in (*_REQUIRED, *_OPTIONAL) if k in self.ds.features]
        self.has_cloud = POINTS in self.ds.features
        self.video_keys = list(self.ds.video_keys)
        self.residual_names = (list(self.ds.features[RESIDUAL].names or [])
                               if RESIDUAL in self.ds.features else [])
        self._rows = self.ds.episodes
        self._key_of = {i: k for k, i in self.ds.keys.items()}
        self._where: tuple[int, Path, np.ndarray, np.ndarray] | None = None  # episode, file, rows, rg starts
        self._rg: tuple | None = None  # the one cached table: (path, row group, first row, table, stream, next row)
        self._pf: tuple[Path, object] | None = None
        self._videos: dict[str, tuple[Path, VideoFrameReader]] = {}

    # -- episodes --------------------------------------------------------------------------------
    @property
    def num_episodes(self) -> int:
        return len(self._rows)

    def check_episode(self, episode: int) -> int:
        """``episode`` as an int, or an :class:`InputError` naming the dataset and the valid range."""
        n = self.num_episodes
        if not isinstance(episode, (int, np.integer)) or not 0 <= int(episode) < n:
            valid = f"0..{n - 1}" if n else "none: the dataset has no episodes"
            raise InputError(f"{self.root}: episode {episode} does not exist; valid episodes: {valid}")
        return int(episode)

    def length(self, episode: int) -> int:
        return int(self._rows[self.check_episode(episode)]["length"])

    def task(self, episode: int) -> str:
        tasks = self._rows[self.check_episode(episode)].get("tasks") or [""]
        return str(tasks[0])

    def key(self, episode: int) -> str | None:
        """The episode's key (``<sequence>/<clip>/<hand>`` for converted datasets), if recorded."""
        return self._key_of.get(self.check_episode(episode))

    def hand_of(self, episode: int, registered) -> str | None:
        """The robot hand of ``episode`` (:meth:`unidex_core.exchange.reader.LocalDataset.episode_hand`)."""
        return self.ds.episode_hand(self.check_episode(episode), registered)

    # -- frames ----------------------------------------------------------------------------------
    def _parquet(self, path: Path):
        import pyarrow.parquet as pq

        if self._pf is None or self._pf[0] != path:
            self._pf = (path, pq.ParquetFile(path))
        return self._pf[1]

    def _locate(self, episode: int) -> tuple[Path, np.ndarray, np.ndarray]:
        """The episode's data file, its rows in that file in frame order ``(T,)``, and the row-group starts."""
        if self._where is None or self._where[0] != episode:
            path = self.ds.data_file(episode)
            pf = self._parquet(path)
            t = pf.read(columns=["episode_index", "frame_index"])
            ep = t.column("episode_index").to_numpy()
            fi = t.column("frame_index").to_numpy()
            rows = np.flatnonzero(ep == episode)
            rows = rows[np.argsort(fi[rows], kind="stable")]
            sizes = [pf.metadata.row_group(i).num_rows for i in range(pf.num_row_groups)]
            self._where = (episode, path, rows, np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64))
        return self._where[1], self._where[2], self._where[3]

    def frame(self, episode: int, frame: int, images: bool = True) -> ViewFrame:
        """Frame ``frame`` of ``episode`` (``images``: also decode its camera images)."""
        from unidex_core.exchange.reader import column_to_numpy

        episode = self.check_episode(episode)
        n = self.length(episode)
        if not isinstance(frame, (int, np.integer)) or not 0 <= int(frame) < n:
            raise InputError(f"{self.root}: episode {episode} has frames 0..{n - 1}, not {frame}")
        path, rows, starts = self._locate(episode)
        if len(rows) != n:
            raise InputError(f"{path}: episode {episode} has {len(rows)} rows but meta/episodes says {n}")
        row = int(rows[int(frame)])
        rg = int(np.searchsorted(starts, row, side="right") - 1)
        table, first = self._table(path, rg, row - int(starts[rg]))
        one = table.slice(row - int(starts[rg]) - first, 1)
        get = {c: column_to_numpy(one.column(c), self.ds.features[c])[0] for c in self.columns}
        T = faas.matrix_from_pose9d(get[CAMERA].astype(np.float64)) if CAMERA in get else np.eye(4)
        out = ViewFrame(episode, int(frame), get[STATE], get[MASK].astype(bool), T,
                        float(one.column("timestamp").to_numpy()[0]), cloud=get.get(POINTS),
                        residual_mm=get.get(RESIDUAL), converged=get.get(CONVERGED))
        if images:
            out.images = {k: self.image(episode, out.timestamp, k) for k in self.video_keys}
        return out

    def _table(self, path: Path, rg: int, offset: int):
        """A table holding row ``offset`` of row group ``rg`` of ``path``, and the offset of its first row."""
        import pyarrow as pa

        c = self._rg
        if c is not None and c[:2] == (path, rg) and c[2] <= offset < c[2] + c[3].num_rows:
            return c[3], c[2]
        pf = self._parquet(path)
        cols = [*self.columns, "timestamp"]
        if pf.metadata.row_group(rg).total_byte_size <= self.max_row_group_bytes:
            self._rg = None  # drop the previous table before reading the next
            table = pf.read_row_group(rg, columns=cols)
            self._rg = (path, rg, 0, table, None, table.num_rows)
            return table, 0
        if c is not None and c[:2] == (path, rg) and c[4] is not None and offset >= c[5]:
            stream, first = c[4], c[5]  # forward: continue the stream
        else:
            stream, first = pf.iter_batches(batch_size=int(self.stream_rows), row_groups=[rg], columns=cols), 0
        self._rg = None
        for batch in stream:
            if offset < first + batch.num_rows:
                table = pa.Table.from_batches([batch])
                self._rg = (path, rg, first, table, stream, first + batch.num_rows)
                return table, first
            first += batch.num_rows
        raise InputError(f"{path}: row group {rg} has no row {offset}")  # pragma: no cover - consistent files

    def image(self, episode: int, timestamp: float, key: str) -> np.ndarray:
        """``(H, W, 3) uint8``: video feature ``key`` of ``episode`` at ``timestamp`` s from the episode start."""
        from unidex_core.exchange.video import VideoFrameReader

        path = self.ds.video_file(episode, key)
        cur = self._videos.get(key)
        if cur is None or cur[0] != path:
            if cur is not None:
                cur[1].close()
            self._videos[key] = cur = (path, VideoFrameReader(path))
        start = float(self._rows[episode][f"videos/{key}/from_timestamp"])
        return cur[1].frame(start + timestamp, self.fps)

    def close(self) -> None:
        for _, reader in self._videos.values():
            reader.close()
        self._videos.clear()
        self._rg = self._pf = self._where = None
