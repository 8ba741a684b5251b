"""Video features of a UniDex dataset: LeRobot v3.0 ``dtype: "video"`` columns encoded with PyAV.

LeRobot stores a camera as an MP4 file per ``videos/<key>/chunk-CCC/file-FFF.mp4`` (``info.json``'s
``video_path``), not in the data parquet; an episode finds its frames through the
``videos/<key>/{chunk_index,file_index,from_timestamp,to_timestamp}`` columns of ``meta/episodes``.
The feature entry carries an ``info`` block describing the stream (codec, size, fps, pix_fmt and
the encoder settings), as lerobot 0.6.1's writer records it.

The encoder settings are lerobot 0.6.1's defaults (``lerobot.configs.video.RGBEncoderConfig``):
SVT-AV1 (``libsvtav1``), ``yuv420p``, GOP 2, CRF 30, preset 12, ``fast-decode=0``. lerobot is not
imported: the values are copied here, and ``tests/test_convert_images.py`` checks them against the
installed lerobot. Where the installed PyAV has no ``libsvtav1``, ``h264`` (libx264) is used with
the same GOP and CRF (one of the codecs lerobot accepts); the ``info`` block then says so.

UniDex writes **one MP4 per episode** (``file index = episode index % chunks_size``, like the data
files): the file is encoded while the episode is recorded (a spool file under ``.unidex-spool/``),
then renamed into place at commit, so a commit stays atomic and a killed run leaves no partial
video. lerobot's own writer concatenates episodes into shared files of up to 200 MB; its reader
accepts either (``from_timestamp`` is 0 for every UniDex episode).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core.errors import InputError
from unidex_core.exchange.layout import VIDEO_PATH

__all__ = ["VIDEO_PATH", "IMAGE_PREFIX", "VideoEncoder", "default_encoder", "video_info", "VideoStreamWriter",
           "decode_video", "VideoFrameReader", "video_duration_s", "video_stats_sample"]

IMAGE_PREFIX = "observation.images."
STATS_STRIDE = 4
"""Image statistics use every ``STATS_STRIDE``-th pixel in both directions of every frame."""


@dataclass(frozen=True)
class VideoEncoder:
    """Encoder settings (the fields lerobot records as ``video.<name>`` in a feature's ``info``)."""

    vcodec: str = "libsvtav1"
    pix_fmt: str = "yuv420p"
    g: int | None = 2
    crf: int | None = 30
    preset: int | str | None = 12
    fast_decode: int = 0
    extra_options: dict[str, Any] = field(default_factory=dict)

    @property
    def codec_name(self) -> str:
        """The stream's canonical codec name, as lerobot's ``get_video_info`` records it."""
        return {"libsvtav1": "av1", "libaom-av1": "av1", "h264": "h264", "libx264": "h264", "hevc": "hevc"}.get(
            self.vcodec, self.vcodec)

    def options(self) -> dict[str, str]:
        """The codec options, as ``lerobot.configs.video.VideoEncoderConfig.get_codec_options`` builds them."""
        opts: dict[str, str] = {}
        if self.g is not None:
            opts["g"] = str(self.g)
        if self.crf is not None:
            opts["crf"] = str(self.crf)
        if self.preset is not None:
            opts["preset"] = str(self.preset)
        if self.vcodec == "libsvtav1":
            opts["svtav1-params"] = f"fast-decode={max(0, min(2, self.fast_decode))}"
        elif self.vcodec in ("h264", "hevc") and self.fast_decode:
            opts["tune"] = "fastdecode"
        for k, v in self.extra_options.items():
            opts.setdefault(k, str(v))
        return opts


def default_encoder() -> VideoEncoder:
    """lerobot's default RGB encoder, or ``h264`` (preset ``medium``) where PyAV has no ``libsvtav1``."""
    from unidex_core._optional import require

    av = require("av", "video features (--images)")
    if "libsvtav1" in av.codecs_available:
        return VideoEncoder()
    if "libx264" in av.codecs_available or "h264" in av.codecs_available:
        return VideoEncoder(vcodec="h264", preset=None)
    raise InputError("the installed PyAV has neither libsvtav1 nor an h264 encoder; install a PyAV wheel "
                     "from PyPI (pip install av), which has both")


def video_info(height: int, width: int, fps: int, encoder: VideoEncoder) -> dict:
    """The feature's ``info`` block, key for key what lerobot 0.6.1 writes after its first episode."""
    return {
        "video.height": int(height),
        "video.width": int(width),
        "video.codec": encoder.codec_name,
        "video.pix_fmt": encoder.pix_fmt,
        "video.fps": int(fps),
        "video.channels": 3,
        "has_audio": False,
        "video.g": encoder.g,
        "video.crf": encoder.crf,
        "video.preset": encoder.preset,
        "video.fast_decode": encoder.fast_decode,
        "video.video_backend": "pyav",
        "video.extra_options": dict(encoder.extra_options),
        "is_depth_map": False,
    }


def encoder_from_info(info: dict | None) -> VideoEncoder:
    """The encoder a feature's ``info`` block describes."""
    info = info or {}
    codec = info.get("video.codec", "av1")
    vcodec = {"av1": "libsvtav1"}.get(codec, codec)
    return VideoEncoder(vcodec=vcodec, pix_fmt=info.get("video.pix_fmt", "yuv420p"), g=info.get("video.g", 2),
                        crf=info.get("video.crf", 30), preset=info.get("video.preset"),
                        fast_decode=int(info.get("video.fast_decode", 0) or 0),
                        extra_options=dict(info.get("video.extra_options") or {}))


class VideoStreamWriter:
    """Encodes ``(T, H, W, 3) uint8`` frames into one MP4 file as they come (bounded memory).

    One encoder thread (``lp=1`` / ``threads=1``): the conversion's parallelism is its worker
    processes, and a single-threaded encoder gives the same bytes on every run.
    """

    def __init__(self, path: str | Path, fps: int, width: int, height: int, encoder: VideoEncoder):
        from unidex_core._optional import require

        av = require("av", "video features (--images)")
        import os

        os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints its configuration on stderr at level 3 (info)
        self.path = Path(path)
        self.width, self.height = int(width), int(height)
        self.frames = 0
        opts = encoder.options()
        if encoder.vcodec == "libsvtav1":
            opts["svtav1-params"] = opts.get("svtav1-params", "") + ":lp=1"
        else:
            opts.setdefault("threads", "1")
        self._container = av.open(str(self.path), "w", format="mp4")
        self._stream = self._container.add_stream(encoder.vcodec, rate=Fraction(int(fps), 1), options=opts)
        self._stream.pix_fmt = encoder.pix_fmt
        self._stream.width = self.width
        self._stream.height = self.height
        self._av = av

    def add(self, frames: np.ndarray) -> None:
        frames = np.asarray(frames)
        if frames.ndim != 4 or frames.shape[1:] != (self.height, self.width, 3) or frames.dtype != np.uint8:
            raise InputError(f"video {self.path.name}: frames must be (T, {self.height}, {self.width}, 3) uint8, "
                             f"got {frames.shape} {frames.dtype}")
        for img in frames:
            vf = self._av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")
            vf.pts = self.frames
            for packet in self._stream.encode(vf):
                self._container.mux(packet)
            self.frames += 1

    def close(self) -> None:
        if self._container is None:
            return
        try:
            for packet in self._stream.encode():
                self._container.mux(packet)
        finally:
            self._container.close()
            self._container = None

    def abort(self) -> None:
        try:
            if self._container is not None:
                self._container.close()
        except Exception:  # pragma: no cover - a half-written file is deleted anyway
            pass
        self._container = None
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass


def decode_video(path: str | Path, start_s: float = 0.0, end_s: float | None = None) -> np.ndarray:
    """All frames of an MP4 (between ``start_s`` and ``end_s`` seconds) as ``(T, H, W, 3) uint8``."""
    from unidex_core._optional import require

    av = require("av", "reading video features")
    out = []
    with av.open(str(path)) as c:
        stream = c.streams.video[0]
        for frame in c.decode(stream):
            t = float(frame.pts * stream.time_base) if frame.pts is not None else 0.0
            if t + 1e-6 < start_s or (end_s is not None and t >= end_s - 1e-6):
                continue
            out.append(frame.to_ndarray(format="rgb24"))
    if not out:
        return np.zeros((0, 0, 0, 3), np.uint8)
    return np.stack(out)


class VideoFrameReader:
    """Random access to single frames of one MP4 (the training windows' image reads).

    ``frame(t_s)`` seeks to the key frame at or before ``t_s`` and decodes forward to the frame whose
    timestamp is nearest ``t_s``, as lerobot's PyAV decoder does (``decode_video_frames_torchvision``:
    seek backward, keep the closest frame, refuse one further than ``tolerance_s``). The container stays
    open between calls; with lerobot's GOP of 2 a read decodes at most a few frames.
    """

    def __init__(self, path: str | Path, tolerance_s: float = 1e-4):
        from unidex_core._optional import require

        self._av = require("av", "reading video features")
        self.path = Path(path)
        self.tolerance_s = float(tolerance_s)
        self._c = self._av.open(str(self.path))
        self._stream = self._c.streams.video[0]

    def frame(self, t_s: float, fps: float) -> np.ndarray:
        """The frame nearest ``t_s`` seconds, ``(H, W, 3) uint8``; an error if none lies within half a frame
        (plus ``tolerance_s``) of it."""
        stream, tb = self._stream, self._stream.time_base
        self._c.seek(max(0, int(t_s / tb)), stream=stream, backward=True, any_frame=False)
        best, best_dt = None, None
        for fr in self._c.decode(stream):
            t = float(fr.pts * tb) if fr.pts is not None else 0.0
            dt = abs(t - t_s)
            if best_dt is None or dt < best_dt:
                best, best_dt = fr, dt
            if t > t_s + 1e-9:
                break
        if best is None or best_dt is None or best_dt > 0.5 / fps + self.tolerance_s:
            raise InputError(f"{self.path}: no frame within half a frame of {t_s:.4f} s "
                             f"(nearest {'none' if best_dt is None else f'{best_dt:.4f} s away'})")
        return best.to_ndarray(format="rgb24")

    def close(self) -> None:
        self._c.close()


def video_duration_s(path: str | Path) -> float:
    """The stream's duration in seconds, computed as lerobot's ``get_video_duration_in_s`` does."""
    from unidex_core._optional import require

    av = require("av", "reading video features")
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        if s.duration is not None:
            return float(s.duration * s.time_base)
        return float(c.duration / av.time_base)


def video_stats_sample(frames: np.ndarray) -> np.ndarray:
    """The pixels image statistics are computed over: ``(T, h, w, 3)`` float32 in [0, 1], every
    :data:`STATS_STRIDE`-th pixel (lerobot also reduces images before its stats, to about 150 px)."""
    return frames[:, ::STATS_STRIDE, ::STATS_STRIDE, :].astype(np.float32) / np.float32(255)
