"""``unidex cap-record``: record a session from a live ``avp_stream`` client and a RealSense camera.

Both streams are stamped with the **host clock at arrival** (``time.time()``), so they share one clock and
the reader's defaults (``vp_clock``, ``clock_offset = 0``) apply; the constant network / USB latency
difference can be measured once and passed as ``clock_offset``. Vision Pro samples are polled from
``VisionProStreamer.get_latest()`` on a thread (a sample is new when the streamer's object changes);
RealSense framesets are aligned to colour and written as JPEG + 16-bit PNG (:class:`.realsense.SessionWriter`).
At the end ``avp_recording.pkl`` (the streamer's dicts plus ``timestamp``) is written.

Needs ``avp_stream`` and ``pyrealsense2`` (the L515 is no longer supported by current librealsense; a D4xx
works the same way). The device modules can be passed in, which is how the tests run it against stand-ins.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from unidex_core.errors import InputError, MissingDependencyError

__all__ = ["record_session"]


def _import(name: str, purpose: str, install: str):
    import importlib

    try:
        return importlib.import_module(name)
    except ImportError as err:
        raise MissingDependencyError(name, None, purpose, install=install) from err


def _copy_sample(sample: dict, t: float) -> dict:
    out = {k: (float(v) if isinstance(v, (int, float, np.number, np.bool_)) else np.array(v, dtype=np.float64))
           for k, v in sample.items() if not isinstance(v, (str, bytes))}
    out["timestamp"] = float(t)
    return out


class _VisionProPoller:
    def __init__(self, streamer, clock: Callable[[], float], rate_hz: float = 500.0):
        self.streamer, self.clock, self.period = streamer, clock, 1.0 / rate_hz
        self.samples: list[dict] = []
        self.errors: list[str] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _latest(self):
        get = getattr(self.streamer, "get_latest", None)
        return get() if get is not None else getattr(self.streamer, "latest", None)

    def _run(self):
        last = None
        while not self._stop.is_set():
            try:
                cur = self._latest()
                if cur is not None and cur is not last:
                    self.samples.append(_copy_sample(cur, self.clock()))
                    last = cur
            except Exception as err:  # keep recording the camera; report at the end
                self.errors.append(f"{type(err).__name__}: {err}")
                if len(self.errors) > 100:
                    break
            time.sleep(self.period)

    def start(self):
        self._thread.start()

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=2.0)


def record_session(output: str | Path, avp_ip: str, duration_s: float | None = None, max_frames: int | None = None,
                   color_size: tuple[int, int] = (1280, 720), depth_size: tuple[int, int] = (640, 480),
                   fps: int = 30, language: str | None = None, avp=None, rs=None,
                   clock: Callable[[], float] = time.time, should_stop: Callable[[], bool] | None = None) -> dict:
    """Record until ``duration_s`` or ``max_frames`` (or ``should_stop()`` / Ctrl+C); returns a summary dict."""
    if duration_s is None and max_frames is None and should_stop is None:
        raise InputError("cap-record needs --duration or --max-frames")
    avp = avp or _import("avp_stream", "live Vision Pro recording", "pip install avp_stream")
    rs = rs or _import("pyrealsense2", "live RealSense recording",
                       "pip install pyrealsense2 (the L515 needs librealsense <= 2.54)")
    from unidex_sources.unidex_cap.realsense import _aligned_pair, _session_writer
    from unidex_sources.unidex_cap.vision_pro import write_streamer_recording

    out = Path(output)
    if out.exists() and any(out.iterdir()):
        raise InputError(f"--output {out}: folder exists and is not empty; choose a new session folder")
    streamer = avp.VisionProStreamer(ip=avp_ip, record=False)
    pipe, cfg = rs.pipeline(), rs.config()
    cfg.enable_stream(rs.stream.color, color_size[0], color_size[1], rs.format.rgb8, fps)
    cfg.enable_stream(rs.stream.depth, depth_size[0], depth_size[1], rs.format.z16, fps)
    profile = pipe.start(cfg)
    poller = _VisionProPoller(streamer, clock)
    writer = None
    t0 = clock()
    try:
        writer = _session_writer(rs, profile, out)
        align = rs.align(rs.stream.color)
        poller.start()
        while True:
            if max_frames is not None and len(writer.rows) >= max_frames:
                break
            if duration_s is not None and clock() - t0 >= duration_s:
                break
            if should_stop is not None and should_stop():
                break
            ok, frames = pipe.try_wait_for_frames(1000)
            t = clock()
            if not ok:
                continue
            pair = _aligned_pair(rs, align, frames)
            if pair is not None:
                writer.add(*pair, t)
    except KeyboardInterrupt:
        pass
    finally:
        poller.stop()
        pipe.stop()
    if writer is None or not writer.rows:
        raise InputError("cap-record: the RealSense delivered no colour + depth frame")
    writer.close()
    if not poller.samples:
        raise InputError("cap-record: no Vision Pro sample arrived (is the Tracking Streamer app running?); "
                         f"the RealSense frames are in {out}")
    write_streamer_recording(out / "avp_recording.pkl", poller.samples)
    if language:
        (out / "task.txt").write_text(language + "\n", encoding="utf-8")
    return {"output": str(out), "frames": len(writer.rows), "vision_pro_samples": len(poller.samples),
            "seconds": float(clock() - t0), "vision_pro_errors": poller.errors[:5]}
