"""Frame count, frame rate and size of an MP4/MOV video from its headers (no decoder needed).

Only the ``moov`` box is read (ISO/IEC 14496-12): for the first video track (``hdlr`` = ``vide``),
``tkhd`` gives the display size, ``mdhd`` the time scale and ``stts`` the sample durations, so
``fps = samples * timescale / sum(durations)``. Readers use it to take a dataset's frame rate and
native image size from the data rather than from documentation.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

from unidex_core.errors import InputError

__all__ = ["VideoInfo", "mp4_info"]

_CONTAINERS = {b"moov", b"trak", b"mdia", b"minf", b"stbl", b"edts"}


@dataclass(frozen=True)
class VideoInfo:
    """``num_frames``, ``fps`` and ``size`` = (width, height) of a video track."""

    num_frames: int
    fps: float
    size: tuple[int, int]


def _boxes(buf: bytes, start: int = 0, end: int | None = None):
    end = len(buf) if end is None else end
    i = start
    while i + 8 <= end:
        size, kind = struct.unpack(">I4s", buf[i:i + 8])
        head = 8
        if size == 1:
            size = struct.unpack(">Q", buf[i + 8:i + 16])[0]
            head = 16
        elif size == 0:
            size = end - i
        if size < head or i + size > end:
            raise ValueError(f"box '{kind.decode('latin1')}' at {i} overruns its parent")
        yield kind, i + head, i + size
        i += size


def _read_moov(path: Path) -> bytes:
    with open(path, "rb") as f:
        pos = 0
        while True:
            f.seek(pos)
            head = f.read(16)
            if len(head) < 8:
                raise ValueError("no 'moov' box")
            size, kind = struct.unpack(">I4s", head[:8])
            hsize = 8
            if size == 1:
                size, hsize = struct.unpack(">Q", head[8:16])[0], 16
            elif size == 0:
                f.seek(0, 2)
                size = f.tell() - pos
            if size < hsize:
                raise ValueError(f"bad box size {size} at {pos}")
            if kind == b"moov":
                f.seek(pos)
                return f.read(size)
            pos += size


def mp4_info(path: str | Path) -> VideoInfo:
    """Read :class:`VideoInfo` from an MP4/MOV file.

    Raises:
        InputError: not an MP4, no video track, or malformed headers.
    """
    p = Path(path)
    try:
        moov = _read_moov(p)
        tracks = []

        def walk(s: int, e: int, track: dict | None) -> None:
            for kind, a, b in _boxes(moov, s, e):
                if kind == b"trak":
                    t: dict = {}
                    walk(a, b, t)
                    tracks.append(t)
                elif kind in _CONTAINERS:
                    walk(a, b, track)
                elif track is None:
                    continue
                elif kind == b"tkhd":
                    w, h = struct.unpack(">II", moov[b - 8:b])
                    track["size"] = (w >> 16, h >> 16)
                elif kind == b"mdhd":
                    version = moov[a]
                    off = a + 4 + (16 if version == 1 else 8)
                    track["timescale"] = struct.unpack(">I", moov[off:off + 4])[0]
                elif kind == b"hdlr":
                    track["handler"] = moov[a + 8:a + 12]
                elif kind == b"stts":
                    n = struct.unpack(">I", moov[a + 4:a + 8])[0]
                    entries = struct.unpack(f">{2 * n}I", moov[a + 8:a + 8 + 8 * n])
                    track["samples"] = sum(entries[0::2])
                    track["ticks"] = sum(c * d for c, d in zip(entries[0::2], entries[1::2], strict=True))

        walk(8, len(moov), None)
    except (OSError, ValueError, struct.error, IndexError) as err:
        raise InputError(f"{p}: cannot read MP4 headers ({err})") from err
    for t in tracks:
        if t.get("handler") == b"vide" and t.get("ticks") and t.get("timescale"):
            fps = t["samples"] * t["timescale"] / t["ticks"]
            return VideoInfo(int(t["samples"]), float(fps), tuple(t.get("size", (0, 0))))
    raise InputError(f"{p}: no video track with timing in the MP4 headers")


def write_mp4_header(path: str | Path, num_frames: int, fps: float, size: tuple[int, int],
                     timescale: int | None = None) -> Path:
    """Write an MP4 that has real headers for ``num_frames`` frames at ``fps`` but no media data.

    For tests: it carries exactly what :func:`mp4_info` reads (a decoder would reject it).
    """
    def box(kind: bytes, payload: bytes) -> bytes:
        return struct.pack(">I4s", 8 + len(payload), kind) + payload

    def full(kind: bytes, payload: bytes, version: int = 0) -> bytes:
        return box(kind, struct.pack(">I", version << 24) + payload)

    timescale = int(round(fps * 512)) if timescale is None else timescale  # ffmpeg's default for whole fps
    delta = int(round(timescale / fps))
    w, h = size
    tkhd = full(b"tkhd", struct.pack(">IIIII", 0, 0, 1, 0, num_frames * delta) + b"\0" * 8 +
                struct.pack(">hhhh", 0, 0, 0, 0) + struct.pack(">9I", 0x10000, 0, 0, 0, 0x10000, 0, 0, 0, 0x40000000)
                + struct.pack(">II", w << 16, h << 16))
    mdhd = full(b"mdhd", struct.pack(">IIII", 0, 0, timescale, num_frames * delta) + struct.pack(">HH", 0x55C4, 0))
    hdlr = full(b"hdlr", struct.pack(">I", 0) + b"vide" + b"\0" * 12 + b"VideoHandler\0")
    stts = full(b"stts", struct.pack(">III", 1, num_frames, delta))
    stsz = full(b"stsz", struct.pack(">II", 0, num_frames) + struct.pack(f">{num_frames}I", *([0] * num_frames)))
    stbl = box(b"stbl", stts + stsz)
    minf = box(b"minf", stbl)
    mdia = box(b"mdia", mdhd + hdlr + minf)
    trak = box(b"trak", tkhd + mdia)
    mvhd = full(b"mvhd", struct.pack(">IIII", 0, 0, 1000, int(1000 * num_frames / fps)) + b"\0" * 80)
    data = box(b"ftyp", b"isom\0\0\2\0isomiso2avc1mp41") + box(b"moov", mvhd + trak) + box(b"mdat", b"")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(data)
    return p
