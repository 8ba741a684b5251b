"""Render a posed robot-hand surface into a camera as a depth z-buffer (numpy, no GPU, no window).

:func:`render_depth` is a vectorised scanline rasteriser: vertices are projected with the pinhole
model; for every (triangle, pixel row) of the triangle's bounding box the covered span of pixel
centres is solved from the three barycentric edge functions at once (no per-pixel inside test);
the spans are expanded into pixels with ``np.repeat`` and the nearest surface per pixel is kept
with ``np.maximum.at`` on ``1/z``. ``1/z`` is affine in screen space over a planar triangle, so
the depth is exact for planes, not an approximation, and occlusion is per-pixel correct. Pixels
on an edge shared by two triangles are covered by both (no cracks). About 4 ms (15 ms on a busy
machine) for the 5,260-triangle Shadow hand covering ~20k pixels at 640x480
(``benchmarks/pointcloud.py``).

Conventions: vertices in the **OpenCV camera frame** (x right, y down, z forward), metres;
``K`` ``(3, 3)``; ``size = (width, height)``; pixel centres at integer coordinates, so pixel
``(u, v)`` samples the ray through ``((u - cx) / fx, (v - cy) / fy, 1)``. The output is
``(H, W) float32`` metres along the optical axis (z, as a depth camera reports), ``inf`` where no
triangle covers the pixel. Triangles with a vertex nearer than ``near`` are dropped (not clipped):
a hand mesh is always well in front of an egocentric camera.

Posed hand meshes come from :func:`unidex_core.kinematics.meshes.posed_vertices` (give it link
poses in the camera frame, ``T_camera_link``); several hands are rendered together by
concatenating them with :func:`concat_meshes`.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from unidex_core.errors import InputError

__all__ = ["render_depth", "concat_meshes"]


def concat_meshes(meshes: Iterable[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Join ``[(vertices (V_i, 3), faces (F_i, 3)), ...]`` into one ``(V, 3), (F, 3)`` mesh."""
    verts, faces, off = [], [], 0
    for v, f in meshes:
        v = np.asarray(v, dtype=np.float64).reshape(-1, 3)
        f = np.asarray(f, dtype=np.int64).reshape(-1, 3)
        verts.append(v)
        faces.append(f + off)
        off += len(v)
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(verts), np.concatenate(faces)


def _triangle_setup(vertices, faces, K, w, h, near):
    """Per visible triangle: pixel box and the screen-space planes of the 3 barycentrics and 1/z."""
    z = vertices[:, 2]
    tri = faces[(z[faces] >= near).all(axis=1)]
    if len(tri) == 0:
        return None
    zi = z[tri]  # (F, 3)
    u = K[0, 0] * vertices[tri, 0] / zi + K[0, 2]
    v = K[1, 1] * vertices[tri, 1] / zi + K[1, 2]
    x0 = np.maximum(np.ceil(u.min(1)), 0).astype(np.int64)
    x1 = np.minimum(np.floor(u.max(1)), w - 1).astype(np.int64)
    y0 = np.maximum(np.ceil(v.min(1)), 0).astype(np.int64)
    y1 = np.minimum(np.floor(v.max(1)), h - 1).astype(np.int64)
    # edge functions: lambda_i(x, y) = a_i x + b_i y + c_i, for the edge opposite vertex i
    j, k = [1, 2, 0], [2, 0, 1]
    a = v[:, j] - v[:, k]
    b = u[:, k] - u[:, j]
    c = u[:, j] * v[:, k] - u[:, k] * v[:, j]
    area = c.sum(axis=1)  # twice the signed area
    keep = (x1 >= x0) & (y1 >= y0) & (np.abs(area) > 1e-12)
    if not keep.any():
        return None
    inv = 1.0 / area[keep]
    a, b, c = a[keep] * inv[:, None], b[keep] * inv[:, None], c[keep] * inv[:, None]
    iz = 1.0 / zi[keep]
    plane = np.stack([(a * iz).sum(1), (b * iz).sum(1), (c * iz).sum(1)], axis=1)  # 1/z = p0 x + p1 y + p2
    return x0[keep], y0[keep], (x1 - x0 + 1)[keep], (y1 - y0 + 1)[keep], a, b, c, plane


def render_depth(
    vertices,
    faces,
    K,
    size: tuple[int, int],
    *,
    near: float = 1e-3,
    max_candidates: int = 2_000_000,
) -> np.ndarray:
    """Depth z-buffer of a triangle mesh seen by a pinhole camera.

    Args:
        vertices: ``(V, 3)`` in the OpenCV camera frame, metres.
        faces: ``(F, 3)`` vertex indices (any winding; no back-face culling).
        K: ``(3, 3)`` intrinsics.
        size: ``(width, height)``.
        near: triangles with any vertex at ``z < near`` metres are skipped.
        max_candidates: pixel tests per batch (memory bound: ~100 bytes each).

    Returns:
        ``(H, W) float32`` depth in metres (z), ``inf`` where empty.
    """
    try:
        w, h = (int(s) for s in size)
    except (TypeError, ValueError) as err:
        raise InputError(f"render_depth: size must be (width, height), got {size!r}") from err
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces)
    K = np.asarray(K, dtype=np.float64)
    if V.ndim != 2 or V.shape[1] != 3:
        raise InputError(f"render_depth: vertices must have shape (V, 3), got {V.shape}")
    if F.ndim != 2 or F.shape[1] != 3 or (F.size and (F.min() < 0 or F.max() >= len(V))):
        raise InputError(f"render_depth: faces must be (F, 3) indices into {len(V)} vertices, got shape {F.shape}")
    if K.shape != (3, 3):
        raise InputError(f"render_depth: K must have shape (3, 3), got {K.shape}")
    izbuf = np.zeros(h * w, dtype=np.float64)
    setup = _triangle_setup(V, F.astype(np.int64), K, w, h, near) if len(F) else None
    if setup is not None:
        x0, y0, bw, bh, a, b, c, plane = setup
        from unidex_core.pointcloud.fps import numba_available

        if numba_available():  # the same fill, compiled: no per-pixel temporaries, so no batching
            from unidex_core.pointcloud import _kernels

            _kernels.raster_spans(izbuf, w, x0, y0, bw, bh, a, b, c, plane)
            setup = None
    if setup is not None:
        x0, y0, bw, bh, a, b, c, plane = setup
        counts = bw * bh
        ends = np.cumsum(counts)
        start = 0
        while start < len(counts):  # batches of triangles with at most max_candidates pixels
            base = ends[start - 1] if start else 0
            stop = max(int(np.searchsorted(ends, base + max_candidates, side="right")), start + 1)
            sl = slice(start, stop)
            _raster_batch(izbuf, w, x0[sl], y0[sl], bw[sl], bh[sl], a[sl], b[sl], c[sl], plane[sl])
            start = stop
    depth = np.full(h * w, np.inf, dtype=np.float32)
    hit = izbuf > 0
    depth[hit] = (1.0 / izbuf[hit]).astype(np.float32)
    return depth.reshape(h, w)


def _raster_batch(izbuf, w, x0, y0, bw, bh, a, b, c, plane):
    """Scanline fill of a batch of triangles: one span per (triangle, row), then its pixels."""
    tid = np.repeat(np.arange(len(bh)), bh)
    y = (y0[tid] + np.arange(len(tid)) - np.repeat(np.cumsum(bh) - bh, bh)).astype(np.float64)
    lo = x0[tid].astype(np.float64)
    hi = lo + (bw[tid] - 1)
    empty = np.zeros(len(tid), dtype=bool)
    at, bt, ct = a[tid], b[tid], c[tid]
    tol = 1e-9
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
    # 1/z along the span: iz(x) = iz(xs) + p0 * (x - xs)
    iz0 = plane[tid, 0] * xs + plane[tid, 1] * y + plane[tid, 2]
    rid = np.repeat(np.arange(len(n)), n)
    k = np.arange(len(rid)) - np.repeat(np.cumsum(n) - n, n)
    iz = iz0[rid] + plane[tid, 0][rid] * k  # > 0: a convex combination of the vertices' 1/z
    pix = (y.astype(np.int64) * w + xs)[rid] + k
    np.maximum.at(izbuf, pix, iz)
