"""Image files for source readers: sizes without decoding, RGB / depth / mask reading, PNG writing.

Decoding needs Pillow (imported inside the functions). Depth images are returned in metres as
``(H, W) float32`` with 0 where the sensor gave nothing; the caller says the file's unit
(``units_per_metre``: 1000 for millimetre PNGs, 4000 for 0.25 mm PNGs).
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from pathlib import Path

import numpy as np

from unidex_core.errors import InputError, MissingDependencyError

__all__ = ["image_size", "read_rgb", "read_depth", "read_gray", "write_png", "write_jpeg", "resize_nearest",
           "rgb_loader", "depth_loader"]

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _pil():
    try:
        from PIL import Image
    except ImportError as err:  # pragma: no cover - Pillow is a dependency of every image source plugin
        raise MissingDependencyError("pillow", "viz", "reading or writing images") from err
    return Image


def image_size(path: str | Path) -> tuple[int, int]:
    """``(width, height)`` of an image file; PNG headers are parsed directly (no decoding)."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            head = f.read(24)
    except OSError as err:
        raise InputError(f"{p}: cannot read image ({err.strerror})") from err
    if head[:8] == _PNG_MAGIC and head[12:16] == b"IHDR":
        w, h = struct.unpack(">II", head[16:24])
        return int(w), int(h)
    Image = _pil()
    try:
        with Image.open(p) as im:
            return int(im.width), int(im.height)
    except Exception as err:  # PIL raises many types for bad files
        raise InputError(f"{p}: not a readable image ({err})") from err


def _open_array(p: Path) -> np.ndarray:
    Image = _pil()
    try:
        with Image.open(p) as im:
            im.load()
            if im.mode in ("I;16", "I;16B", "I;16L"):
                return np.asarray(im, dtype=np.uint16).copy()
            return np.asarray(im).copy()
    except FileNotFoundError as err:
        raise InputError(f"{p}: image file is missing") from err
    except Exception as err:
        raise InputError(f"{p}: not a readable image ({err})") from err


def read_rgb(path: str | Path) -> np.ndarray:
    """``(H, W, 3) uint8`` colour image (grey or RGBA inputs are converted)."""
    p = Path(path)
    a = _open_array(p)
    if a.dtype != np.uint8:
        raise InputError(f"{p}: expected an 8-bit colour image, got {a.dtype}")
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    return np.ascontiguousarray(a[..., :3])


def read_gray(path: str | Path) -> np.ndarray:
    """``(H, W)`` single-channel array as stored (uint8 or uint16); colour images keep their channels."""
    return _open_array(Path(path))


def read_depth(path: str | Path, units_per_metre: float) -> np.ndarray:
    """A 16-bit depth image -> ``(H, W) float32`` metres.

    Raises:
        InputError: the file is not a single-channel 16-bit image (an 8-bit PNG is almost always a
            visualisation, not depth).
    """
    p = Path(path)
    a = _open_array(p)
    if a.ndim != 2 or a.dtype != np.uint16:
        raise InputError(
            f"{p}: depth must be a single-channel 16-bit image in units of 1/{units_per_metre:g} m, "
            f"got dtype {a.dtype} with shape {a.shape}"
        )
    return (a.astype(np.float32) / np.float32(units_per_metre)).astype(np.float32)


def resize_nearest(a, size: tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour resize of ``(H, W, ...)`` to ``size`` = (width, height) (a no-op when equal).

    Pixel centres map to pixel centres, like ``cv2.INTER_NEAREST`` on exact ratios; suited to depth
    and label images, where interpolating would invent values.
    """
    a = np.asarray(a)
    w, h = size
    if a.shape[:2] == (h, w):
        return a
    ys = np.minimum(((np.arange(h) + 0.5) * a.shape[0] / h).astype(int), a.shape[0] - 1)
    xs = np.minimum(((np.arange(w) + 0.5) * a.shape[1] / w).astype(int), a.shape[1] - 1)
    return a[ys][:, xs]


def rgb_loader(path: Path | None) -> Callable[[], np.ndarray | None] | None:
    """A frame's colour loader: :func:`read_rgb` of ``path`` when called, ``None`` if the file is missing by then;
    no loader (``None``) where there is no ``path``."""
    if path is None:
        return None

    def load() -> np.ndarray | None:
        return read_rgb(path) if path.exists() else None

    return load


def depth_loader(path: Path | None, units_per_metre: float,
                 size: tuple[int, int]) -> Callable[[], np.ndarray | None] | None:
    """A frame's depth loader: :func:`read_depth` of ``path`` (in ``units_per_metre``), nearest-resized to ``size``
    (width, height, the colour image's), when called; ``None`` if the file is missing by then; no loader
    (``None``) where there is no ``path``."""
    if path is None:
        return None

    def load() -> np.ndarray | None:
        return resize_nearest(read_depth(path, units_per_metre), size) if path.exists() else None

    return load


def write_png(path: str | Path, array) -> Path:
    """Write ``(H, W, 3) uint8``, ``(H, W) uint8`` or ``(H, W) uint16`` as PNG (parents created)."""
    Image = _pil()
    a = np.asarray(array)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    if (a.dtype == np.uint16 and a.ndim == 2) or (a.dtype == np.uint8 and a.ndim in (2, 3)):
        Image.fromarray(a).save(p)
    else:
        raise InputError(f"{p}: cannot write an image of dtype {a.dtype} and shape {a.shape}")
    return p


def write_jpeg(path: str | Path, array, quality: int = 95) -> Path:
    """Write ``(H, W, 3) uint8`` as JPEG."""
    Image = _pil()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.asarray(array, dtype=np.uint8)).save(p, quality=quality)
    return p



def check_depth_unit(sequence: str, path, units_per_metre: float, unit: str, source: str):
    """Problems (empty list: fine) of one depth image read with ``units_per_metre``.

    A median depth outside 0.05-10 m means the unit is wrong (or the file is not depth): reported
    as an error naming the file, the median and the unit expected (e.g. ``"uint16 millimetres"``).
    """
    from pathlib import Path

    from unidex_core.sources.records import Problem

    path = Path(path)
    try:
        d = read_depth(path, units_per_metre)
    except InputError as err:
        return [Problem(sequence, "error", f"{err} ({source} depth is {unit})")]
    nz = d[d > 0]
    if nz.size and not 0.05 <= float(np.median(nz)) <= 10.0:
        return [Problem(sequence, "error", f"{path.name}: median depth {float(np.median(nz)):.4g} m with {source}'s "
                                           f"unit ({unit}) is implausible (wrong unit?)")]
    return []
