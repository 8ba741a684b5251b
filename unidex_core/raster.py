"""Scanline rasteriser of screen-space triangles: the one triangle setup, coverage, interpolation and z-test.

:func:`rasterize` serves the robot depth render of conversion (:func:`unidex_core.pointcloud.render.render_depth`,
a pinhole camera: the key is ``1/z``) and the hand pictures (:mod:`unidex_core.pictures`, an orthographic view: the
key is the depth toward the viewer). Each triangle carries a per-vertex **key** that is affine in screen space over
the triangle; every pixel keeps the largest key of the triangles covering it (larger = nearer) and, if asked, the
index of the triangle that gave it.

How: for every (triangle, pixel row) of the triangle's bounding box the covered span of pixel centres is solved
from the three barycentric edge functions at once (no per-pixel inside test); the key is interpolated along the
span from its screen-space plane. Pixels on an edge shared by two triangles are covered by both (no cracks). When
numba imports (and ``UNIDEX_NUMBA`` is not ``0``) the fill runs compiled
(:func:`unidex_core.pointcloud._kernels.raster_spans`: the same arithmetic, so the same buffers); otherwise numpy
expands the spans into pixels with ``np.repeat`` and keeps the nearest with ``np.maximum.at``, in batches of at
most ``max_candidates`` pixels.

Conventions: pixel centres at integer coordinates, so pixel ``(x, y)`` (column ``x``, row ``y``) is covered when
the point ``(x, y)`` is inside the triangle; ``size = (width, height)``. Ties (two triangles giving a pixel the
same key) go to the triangle that comes first.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["rasterize"]

_TOL = 1e-9  # coverage slack (pixels) on each edge bound; the compiled fill uses the same


class _Setup(NamedTuple):
    """Per drawable triangle ``(T,)``: pixel box, barycentric edge functions ``(T, 3)`` and the key's plane ``(T, 3)``.

    ``drawn``: the triangles' positions ``(T,)`` in the input.
    """

    x0: np.ndarray
    y0: np.ndarray
    bw: np.ndarray
    bh: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    plane: np.ndarray
    drawn: np.ndarray


def _triangle_setup(u: np.ndarray, v: np.ndarray, key: np.ndarray, w: int, h: int) -> _Setup | None:
    """Screen positions ``u``, ``v`` and keys ``(F, 3)`` -> the setup of the triangles that cover a pixel box."""
    # per-triangle min / max / sums written over the three columns: numpy's axis-1 reductions of (F, 3)
    # arrays walk the rows one by one (5x slower); the sums keep numpy's order ((x0 + x1) + x2)
    def col_min(m):
        return np.minimum(np.minimum(m[:, 0], m[:, 1]), m[:, 2])

    def col_max(m):
        return np.maximum(np.maximum(m[:, 0], m[:, 1]), m[:, 2])

    def col_sum(m):
        return m[:, 0] + m[:, 1] + m[:, 2]

    x0 = np.maximum(np.ceil(col_min(u)), 0).astype(np.int64)
    x1 = np.minimum(np.floor(col_max(u)), w - 1).astype(np.int64)
    y0 = np.maximum(np.ceil(col_min(v)), 0).astype(np.int64)
    y1 = np.minimum(np.floor(col_max(v)), h - 1).astype(np.int64)
    # edge functions: lambda_i(x, y) = a_i x + b_i y + c_i, for the edge opposite vertex i
    j, k = [1, 2, 0], [2, 0, 1]
    a = v[:, j] - v[:, k]
    b = u[:, k] - u[:, j]
    c = u[:, j] * v[:, k] - u[:, k] * v[:, j]
    area = col_sum(c)  # twice the signed area
    keep = (x1 >= x0) & (y1 >= y0) & (np.abs(area) > 1e-12)
    if not keep.any():
        return None
    inv = 1.0 / area[keep]
    a, b, c = a[keep] * inv[:, None], b[keep] * inv[:, None], c[keep] * inv[:, None]
    kk = key[keep]
    plane = np.stack([col_sum(a * kk), col_sum(b * kk), col_sum(c * kk)], axis=1)  # key = p0 x + p1 y + p2
    return _Setup(x0[keep], y0[keep], (x1 - x0 + 1)[keep], (y1 - y0 + 1)[keep], a, b, c, plane,
                  np.flatnonzero(keep))


def rasterize(u, v, key, size: tuple[int, int], *, background: float = -np.inf, with_faces: bool = False,
              max_candidates: int = 2_000_000) -> tuple[np.ndarray, np.ndarray | None]:
    """The nearest key per pixel of triangles given in screen space.

    Args:
        u, v: ``(F, 3)`` the triangles' vertex columns and rows (pixel units, pixel centres at integers).
        key: ``(F, 3)`` per-vertex value, affine in screen space over each triangle; larger = nearer.
        size: ``(width, height)``.
        background: the buffer's value where no triangle reaches (a pixel keeps a key only above it).
        with_faces: also return the index (into ``F``) of the triangle seen at each pixel.
        max_candidates: pixels per numpy batch (memory bound: ~100 bytes each); the compiled fill needs none.

    Returns:
        ``(buffer (H, W) float64, faces (H, W) int64 or None)``: the largest key per pixel (``background`` where
        none), and the triangle that gave it (``-1`` where none; ties: the first triangle).
    """
    w, h = (int(s) for s in size)
    buf = np.full(h * w, background, dtype=np.float64)
    face = np.full(h * w, -1, dtype=np.int64) if with_faces else None
    U, Vv, Z = (np.asarray(x, dtype=np.float64).reshape(-1, 3) for x in (u, v, key))
    from unidex_core.pointcloud.fps import numba_available

    compiled = numba_available()
    if compiled:
        from unidex_core.pointcloud import _kernels
    s = None
    if len(U) and compiled:  # the same set-up, compiled
        arrays = _kernels.triangle_setup(U, Vv, Z, w, h)
        s = None if arrays is None else _Setup(*arrays)
    elif len(U):
        s = _triangle_setup(U, Vv, Z, w, h)
    if s is not None:
        if compiled:  # the same fill, compiled: no per-pixel temporaries, so no batching
            _kernels.raster_spans(buf, w, s.x0, s.y0, s.bw, s.bh, s.a, s.b, s.c, s.plane, face)
        else:
            ends = np.cumsum(s.bw * s.bh)
            start = 0
            while start < len(ends):  # batches of triangles with at most max_candidates pixels
                base = ends[start - 1] if start else 0
                stop = max(int(np.searchsorted(ends, base + max_candidates, side="right")), start + 1)
                sl = slice(start, stop)
                _fill_batch(buf, w, s.x0[sl], s.y0[sl], s.bw[sl], s.bh[sl], s.a[sl], s.b[sl], s.c[sl],
                            s.plane[sl], face, start)
                start = stop
        if face is not None:
            hit = face >= 0
            face[hit] = s.drawn[face[hit]]
    return buf.reshape(h, w), (None if face is None else face.reshape(h, w))


def _fill_batch(buf, w, x0, y0, bw, bh, a, b, c, plane, face, first) -> None:
    """Scanline fill of a batch of triangles (``first``: the batch's first triangle): one span per (triangle,
    row), then its pixels; ``face`` (or ``None``) gets the first triangle that raised a pixel's key."""
    tid = np.repeat(np.arange(len(bh)), bh)
    y = (y0[tid] + np.arange(len(tid)) - np.repeat(np.cumsum(bh) - bh, bh)).astype(np.float64)
    lo = x0[tid].astype(np.float64)
    hi = lo + (bw[tid] - 1)
    empty = np.zeros(len(tid), dtype=bool)
    at, bt, ct = a[tid], b[tid], c[tid]
    tol = _TOL
    for i in range(3):  # lambda_i = a_i x + b_i y + c_i >= 0  <=>  a_i x >= r
        ai = at[:, i]
        r = -(bt[:, i] * y + ct[:, i])
        pos, neg = ai > tol, ai < -tol
        bound = np.divide(r, ai, out=np.zeros_like(r), where=pos | neg)
        np.maximum(lo, bound - tol, out=lo, where=pos)
        np.minimum(hi, bound + tol, out=hi, where=neg)
        empty |= ~pos & ~neg & (r > tol)
    xs = np.ceil(lo).astype(np.int64)
    n = np.floor(hi).astype(np.int64) - xs + 1
    n[empty] = 0
    np.maximum(n, 0, out=n)
    keep = n > 0
    tid, y, xs, n = tid[keep], y[keep], xs[keep], n[keep]
    # the key along the span: key(x) = key(xs) + p0 * (x - xs)
    k0 = plane[tid, 0] * xs + plane[tid, 1] * y + plane[tid, 2]
    rid = np.repeat(np.arange(len(n)), n)
    k = np.arange(len(rid)) - np.repeat(np.cumsum(n) - n, n)
    key = k0[rid] + plane[tid, 0][rid] * k
    pix = (y.astype(np.int64) * w + xs)[rid] + k
    if face is None:
        np.maximum.at(buf, pix, key)
        return
    old = buf[pix]
    np.maximum.at(buf, pix, key)
    new = buf[pix]
    raised = new > old  # this batch holds the pixel's nearest key: its first triangle reaching it wins
    face[pix[raised]] = np.iinfo(np.int64).max
    won = raised & (key == new)
    np.minimum.at(face, pix[won], tid[rid][won] + first)
