"""RealSense (L515) frames saved to disk, the writer used by fixtures / ``cap-record``, and ``.bag`` extraction.

The saved-frames layout of a capture session::

    color/000000.jpg      colour, aligned with depth (RGB; any size: K is rescaled to it)
    depth/000000.png      uint16, units of ``depth_scale`` metres (L515: 0.00025 m = 0.25 mm, 4000 = 1 m)
    intrinsics.json       {"width", "height", "fx", "fy", "ppx", "ppy", "model", "coeffs", "depth_scale"}
                          (librealsense's rs2_intrinsics of the colour stream; a nested {"color": {...}} works too)
    timestamps.csv        header + one row per frame: frame (stem or index), timestamp in seconds
                          (columns named timestamp / timestamp_s / time; timestamp_ms / timestamp_us /
                          timestamp_ns are scaled), on the clock the Vision Pro samples are compared with

Lens distortion is ignored (pinhole model); the L515 colour stream's coefficients are small, and a
non-zero set is reported. ``.bag`` files (ROS bag v2 from ``rs2::recorder`` / RealSense Viewer) are turned
into this layout by :func:`extract_bag`, which needs ``pyrealsense2``: L515 live support was removed from
librealsense after 2.54 and playing L515 bags with current SDKs is not verified.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from unidex_core.errors import InputError
from unidex_core.sources.files import read_json_file

__all__ = ["L515_DEPTH_SCALE", "RealSenseFrames", "load_saved_frames", "SessionWriter", "extract_bag",
           "read_intrinsics"]

L515_DEPTH_SCALE = 0.00025
"""Metres per depth unit of the L515 (0.25 mm)."""
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")
_TIME_COLUMNS = {"timestamp": 1.0, "timestamp_s": 1.0, "time": 1.0, "time_s": 1.0, "t": 1.0,
                 "timestamp_ms": 1e-3, "time_ms": 1e-3, "timestamp_us": 1e-6, "timestamp_ns": 1e-9, "time_ns": 1e-9}
_FRAME_COLUMNS = ("frame", "index", "frame_index", "name", "stem", "file")


@dataclass
class RealSenseFrames:
    """Frames of one session that have a timestamp and at least one image (sorted by stem)."""

    root: Path
    stems: list[str]
    color: dict[str, Path]
    depth: dict[str, Path]
    timestamp_s: np.ndarray
    """``(n,)`` seconds."""
    K: np.ndarray
    """``(3, 3)`` for ``image_size``."""
    image_size: tuple[int, int]
    depth_scale: float
    """Metres per depth unit."""
    problems: list[tuple[str, str]] = field(default_factory=list)
    """``(severity, message)``."""

    @property
    def fps(self) -> float | None:
        if len(self.timestamp_s) < 2:
            return None
        dt = np.diff(self.timestamp_s)
        dt = dt[dt > 0]
        return float(1.0 / np.median(dt)) if len(dt) else None


def _images(d: Path) -> dict[str, Path]:
    if not d.is_dir():
        return {}
    out: dict[str, Path] = {}
    for p in sorted(d.iterdir()):
        if p.suffix.lower() in IMAGE_SUFFIXES and not p.name.startswith("."):
            out.setdefault(p.stem, p)
    return out


def read_intrinsics(path: Path) -> tuple[np.ndarray, tuple[int, int], float, list[tuple[str, str]]]:
    """``intrinsics.json`` -> K, (width, height), depth scale (m/unit), problems."""
    from unidex_core.sources import intrinsics_matrix

    problems: list[tuple[str, str]] = []
    data = read_json_file(path, "the colour stream's intrinsics: width, height, fx, fy, ppx, ppy")
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a JSON object")
    intr = data.get("color", data) if isinstance(data.get("color"), dict) else data
    missing = [k for k in ("width", "height", "fx", "fy", "ppx", "ppy") if k not in intr]
    if missing:
        raise InputError(f"{path}: missing field(s) {missing}; expected width, height, fx, fy, ppx, ppy "
                         "(librealsense rs2_intrinsics of the colour stream)")
    try:
        K = intrinsics_matrix(float(intr["fx"]), float(intr["fy"]), float(intr["ppx"]), float(intr["ppy"]))
        size = (int(intr["width"]), int(intr["height"]))
    except (TypeError, ValueError) as err:
        raise InputError(f"{path}: width/height/fx/fy/ppx/ppy must be numbers ({err})") from None
    scale = data.get("depth_scale", intr.get("depth_scale"))
    if scale is None:
        problems.append(("warning",
                         f"{path.name}: no 'depth_scale'; assuming the L515's {L515_DEPTH_SCALE} m per unit"))
        scale = L515_DEPTH_SCALE
    scale = float(scale)
    if not 1e-6 <= scale <= 0.01:
        raise InputError(f"{path}: depth_scale {scale} m/unit is implausible (L515: 0.00025, D4xx: 0.001)")
    coeffs = intr.get("coeffs") or []
    if any(abs(float(c)) > 1e-6 for c in coeffs):
        problems.append(("warning", f"{path.name}: distortion model '{intr.get('model', '?')}' with non-zero "
                                    "coefficients is ignored (pinhole back-projection)"))
    return K, size, scale, problems


def _read_timestamps(path: Path, stems: list[str]) -> tuple[dict[str, float], list[tuple[str, str]]]:
    from unidex_core.sources import read_text_file

    problems: list[tuple[str, str]] = []
    text = read_text_file(path, missing="one row per frame: frame, timestamp in seconds")
    rows = list(csv.reader(line for line in text.splitlines() if line.strip()))
    if not rows:
        raise InputError(f"{path}: empty; expected a header (frame,timestamp) and one row per frame")
    header = [h.strip().lower() for h in rows[0]]
    tcol = next((i for i, h in enumerate(header) if h in _TIME_COLUMNS), None)
    if tcol is None:
        raise InputError(f"{path}: no timestamp column in header {rows[0]}; valid names: "
                         f"{', '.join(_TIME_COLUMNS)}")
    unit = _TIME_COLUMNS[header[tcol]]
    fcol = next((i for i, h in enumerate(header) if h in _FRAME_COLUMNS), None)
    body = rows[1:]
    by_key: dict[str, float] = {}
    bad = 0
    if fcol is None:
        if len(body) != len(stems):
            raise InputError(f"{path}: no frame column and {len(body)} rows for {len(stems)} frames; add a "
                             f"'frame' column ({', '.join(_FRAME_COLUMNS)})")
        keys = stems
    else:
        keys = [r[fcol].strip() if len(r) > fcol else "" for r in body]
    numeric = {int(s): s for s in stems if s.isdigit()}
    for k, r in zip(keys, body, strict=True):
        try:
            t = float(r[tcol]) * unit
        except (IndexError, ValueError):
            bad += 1
            continue
        stem = Path(k).stem if Path(k).suffix.lower() in IMAGE_SUFFIXES else k
        if stem not in stems and stem.isdigit() and int(stem) in numeric:
            stem = numeric[int(stem)]
        by_key[stem] = t
    if bad:
        problems.append(("error", f"{path.name}: {bad} row(s) without a number in column '{rows[0][tcol]}'"))
    return by_key, problems


def load_saved_frames(session: str | Path) -> RealSenseFrames:
    """Read the saved-frames layout of one session (see the module doc)."""
    from unidex_core.sources import scale_intrinsics
    from unidex_core.sources.images import image_size

    root = Path(session)
    color, depth = _images(root / "color"), _images(root / "depth")
    stems_all = sorted(set(color) | set(depth))
    if not stems_all:
        raise InputError(f"{root}: no color/*.jpg or depth/*.png frames")
    K, size, scale, problems = read_intrinsics(root / "intrinsics.json")
    first = next((color[s] for s in stems_all if s in color), None) or next(depth[s] for s in stems_all if s in depth)
    actual = image_size(first)
    if actual != size:
        K = scale_intrinsics(K, size, actual)
        size = actual
    only_c = sorted(set(color) - set(depth))
    only_d = sorted(set(depth) - set(color))
    if color and only_c:
        problems.append(("warning",
                         f"{len(only_c)} frame(s) have colour but no depth (e.g. {only_c[0]}): no depth there"))
    if depth and only_d:
        problems.append(("warning",
                         f"{len(only_d)} frame(s) have depth but no colour (e.g. {only_d[0]}): no colour there"))
    times, tprob = _read_timestamps(root / "timestamps.csv", stems_all)
    problems += tprob
    untimed = [s for s in stems_all if s not in times]
    if untimed:
        problems.append(("error", f"timestamps.csv has no row for {len(untimed)} frame(s) (e.g. {untimed[0]}); "
                                  "those frames are dropped"))
    stems = [s for s in stems_all if s in times]
    ts = np.array([times[s] for s in stems], dtype=np.float64)
    order = np.argsort(ts, kind="stable")
    if (np.diff(ts) < 0).any():
        problems.append(("warning", "timestamps.csv is not increasing in frame order; frames are taken in time order"))
    stems = [stems[i] for i in order]
    return RealSenseFrames(root, stems, color, depth, ts[order], K, size, scale, problems)


class SessionWriter:
    """Write RealSense frames in the saved-frames layout (used by fixtures, ``cap-record`` and :func:`extract_bag`).

    ``add(rgb, depth, timestamp_s)`` stores ``color/NNNNNN.jpg`` and ``depth/NNNNNN.png``; ``close()``
    writes ``timestamps.csv`` and ``intrinsics.json``.

    Args:
        K: ``(3, 3)`` colour intrinsics for ``size`` = (width, height).
        depth_scale: metres per stored depth unit.
        color_format: ``"jpg"`` or ``"png"``.
    """

    def __init__(self, root: str | Path, K, size: tuple[int, int], depth_scale: float = L515_DEPTH_SCALE,
                 color_format: str = "jpg", model: str = "none", coeffs=(0.0, 0.0, 0.0, 0.0, 0.0)):
        self.root = Path(root)
        (self.root / "color").mkdir(parents=True, exist_ok=True)
        (self.root / "depth").mkdir(parents=True, exist_ok=True)
        self.K = np.asarray(K, dtype=np.float64)
        self.size = (int(size[0]), int(size[1]))
        self.depth_scale = float(depth_scale)
        self.color_format = color_format
        self.model, self.coeffs = model, [float(c) for c in coeffs]
        self.rows: list[tuple[str, float]] = []

    def add(self, rgb, depth, timestamp_s: float, depth_in_metres: bool = False) -> str:
        """Store one frame; ``depth`` is uint16 in ``depth_scale`` units, or metres with ``depth_in_metres``."""
        from unidex_core.sources.images import write_jpeg, write_png

        stem = f"{len(self.rows):06d}"
        if rgb is not None:
            if self.color_format == "jpg":
                write_jpeg(self.root / "color" / f"{stem}.jpg", rgb)
            else:
                write_png(self.root / "color" / f"{stem}.png", np.asarray(rgb, np.uint8))
        if depth is not None:
            d = np.asarray(depth)
            if depth_in_metres:
                d = np.clip(np.round(np.nan_to_num(d) / self.depth_scale), 0, 65535).astype(np.uint16)
            write_png(self.root / "depth" / f"{stem}.png", d.astype(np.uint16))
        self.rows.append((stem, float(timestamp_s)))
        return stem

    def close(self) -> Path:
        with open(self.root / "timestamps.csv", "w", encoding="utf-8", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["frame", "timestamp"])
            for stem, t in self.rows:
                w.writerow([stem, repr(t)])
        K = self.K
        intr = {"width": self.size[0], "height": self.size[1], "fx": K[0, 0], "fy": K[1, 1], "ppx": K[0, 2],
                "ppy": K[1, 2], "model": self.model, "coeffs": self.coeffs, "depth_scale": self.depth_scale}
        (self.root / "intrinsics.json").write_text(json.dumps(intr, indent=2) + "\n", encoding="utf-8")
        return self.root


def _intrinsics_of(profile) -> tuple[np.ndarray, tuple[int, int], str, list[float]]:
    from unidex_core.sources import intrinsics_matrix

    i = profile.as_video_stream_profile().get_intrinsics()
    return (intrinsics_matrix(i.fx, i.fy, i.ppx, i.ppy), (int(i.width), int(i.height)), str(i.model),
            [float(c) for c in i.coeffs])


def _color_array(rs, frame) -> np.ndarray:
    a = np.asanyarray(frame.get_data())
    fmt = frame.get_profile().format()
    if fmt == rs.format.bgr8:
        a = a[..., ::-1]
    elif fmt not in (rs.format.rgb8,):
        raise InputError(f"colour frames in format {fmt}; extract_bag reads rgb8 or bgr8")
    return np.ascontiguousarray(a)


def _session_writer(rs, profile, output: str | Path) -> SessionWriter:
    """A :class:`SessionWriter` for a started pipeline's ``profile``: its colour stream's intrinsics, its depth
    sensor's scale."""
    scale = float(profile.get_device().first_depth_sensor().get_depth_scale())
    K, size, model, coeffs = _intrinsics_of(profile.get_stream(rs.stream.color))
    return SessionWriter(output, K, size, depth_scale=scale, model=model, coeffs=coeffs)


def _aligned_pair(rs, align, frames) -> tuple[np.ndarray, np.ndarray] | None:
    """One frameset's colour ``(H, W, 3)`` uint8 RGB and depth ``(H, W)`` uint16 registered to it (``align``: the
    ``rs.align`` of depth onto colour), or ``None`` where the frameset lacks either."""
    aligned = align.process(frames)
    c, d = aligned.get_color_frame(), aligned.get_depth_frame()
    if not c or not d:
        return None
    return _color_array(rs, c), np.asanyarray(d.get_data()).astype(np.uint16)


def extract_bag(bag: str | Path, output: str | Path, max_frames: int | None = None, rs=None) -> Path:
    """Play a RealSense ``.bag`` (non-real-time), align depth to colour, and write the saved-frames layout.

    Timestamps are the frameset's (``get_timestamp()``, milliseconds -> seconds). Needs ``pyrealsense2``
    (``rs`` may be given, e.g. a stand-in in tests). Returns ``output``.
    """
    if rs is None:
        try:
            import pyrealsense2 as rs  # type: ignore[no-redef]
        except ImportError as err:
            from unidex_core.errors import MissingDependencyError

            raise MissingDependencyError("pyrealsense2", None, "reading RealSense .bag files",
                                         install="pip install pyrealsense2 (L515 support ended with librealsense "
                                                 "2.54; bag playback with newer SDKs is not verified)") from err
    bag = Path(bag)
    if not bag.is_file():
        raise InputError(f"{bag}: .bag file is missing")
    pipe, cfg = rs.pipeline(), rs.config()
    cfg.enable_device_from_file(str(bag), repeat_playback=False)
    profile = pipe.start(cfg)
    writer = None
    try:
        profile.get_device().as_playback().set_real_time(False)
        writer = _session_writer(rs, profile, output)
        align = rs.align(rs.stream.color)
        while max_frames is None or len(writer.rows) < max_frames:
            ok, frames = pipe.try_wait_for_frames(1000)
            if not ok:
                break
            pair = _aligned_pair(rs, align, frames)
            if pair is not None:
                writer.add(*pair, float(frames.get_timestamp()) / 1000.0)
    finally:
        pipe.stop()
    if writer is None or not writer.rows:
        raise InputError(f"{bag}: no colour + depth frame pairs could be read")
    return writer.close()
