"""Exact farthest-point sampling on a uniform grid, compiled with numba (the ``"grid"`` FPS backend).

The same picks as the numpy loop of :mod:`.fps` (float32 squared distances summed x, y, z in that
order, ties to the lowest index), in a fraction of its time and of fpsample's: the points are
counting-sorted into cubic cells; a pick only visits the cells within the current largest distance
of the new sample, and skips a cell whose box is farther from the sample than the largest distance
held in the cell (no point there can get nearer). The largest distance of every cell is kept
with its point, and the cells are grouped in blocks of :data:`BLOCK` with the block's largest, so
finding the next pick scans blocks, then one block's cells.

Cost: building is linear in the points; a pick costs the points within the current covering
radius of the sample, so the whole run is about ``P log n`` distance updates instead of the
loop's ``P n`` (``benchmarks/pointcloud.py``, ``benchmarks/convert.py``).

Only :func:`grid_fps` is meant to be called (from :func:`.fps.farthest_point_indices`); it needs
numba (extra ``pointcloud``).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["grid_fps", "BLOCK"]

BLOCK = 32
"""Cells per block of the two-level search for the farthest point."""


@numba.njit(cache=True, nogil=True)
def _better(d1, i1, d2, i2):
    return d1 > d2 or (d1 == d2 and i1 < i2)

@numba.njit(cache=True, nogil=True)
def _grid_fps(xyz, n, starts, cell):
    p = xyz.shape[0]
    x = np.ascontiguousarray(xyz[:, 0])
    y = np.ascontiguousarray(xyz[:, 1])
    z = np.ascontiguousarray(xyz[:, 2])
    lo = np.empty(3, np.float64)
    hi = np.empty(3, np.float64)
    lo[0], lo[1], lo[2] = x.min(), y.min(), z.min()
    hi[0], hi[1], hi[2] = x.max(), y.max(), z.max()
    dims = np.empty(3, np.int64)
    for k in range(3):
        dims[k] = int((hi[k] - lo[k]) / cell) + 1
    ncell = dims[0] * dims[1] * dims[2]
    # cell of every point, and a stable counting sort of the points by cell
    key = np.empty(p, np.int64)
    for i in range(p):
        cx = min(int((x[i] - lo[0]) / cell), dims[0] - 1)
        cy = min(int((y[i] - lo[1]) / cell), dims[1] - 1)
        cz = min(int((z[i] - lo[2]) / cell), dims[2] - 1)
        key[i] = (cx * dims[1] + cy) * dims[2] + cz
    count = np.zeros(ncell + 1, np.int64)
    for i in range(p):
        count[key[i] + 1] += 1
    grid = np.full(ncell, -1, np.int64)  # grid cell -> compact cell id
    nz = 0
    for g in range(ncell):
        if count[g + 1] > 0:
            grid[g] = nz
            nz += 1
    first = np.zeros(nz + 1, np.int64)  # compact cell -> its points order[first[c]:first[c + 1]]
    coord = np.empty((nz, 3), np.int64)
    c = 0
    for g in range(ncell):
        if grid[g] >= 0:
            first[c + 1] = first[c] + count[g + 1]
            coord[c, 0] = g // (dims[1] * dims[2])
            coord[c, 1] = (g // dims[2]) % dims[1]
            coord[c, 2] = g % dims[2]
            c += 1
    fill = first[:-1].copy()
    order = np.empty(p, np.int64)
    for i in range(p):  # increasing i: each cell's points in index order (ties to the lowest index)
        cc = grid[key[i]]
        order[fill[cc]] = i
        fill[cc] += 1
    px = np.empty(p, np.float32)
    py = np.empty(p, np.float32)
    pz = np.empty(p, np.float32)
    for j in range(p):
        px[j], py[j], pz[j] = x[order[j]], y[order[j]], z[order[j]]
    # the box of each cell's points (tighter than the cell)
    blo = np.empty((nz, 3), np.float32)
    bhi = np.empty((nz, 3), np.float32)
    for cc in range(nz):
        a, b = first[cc], first[cc + 1]
        blo[cc, 0], blo[cc, 1], blo[cc, 2] = px[a:b].min(), py[a:b].min(), pz[a:b].min()
        bhi[cc, 0], bhi[cc, 1], bhi[cc, 2] = px[a:b].max(), py[a:b].max(), pz[a:b].max()
    d = np.full(p, np.inf, np.float32)
    cmax = np.full(nz, np.inf, np.float32)
    carg = np.empty(nz, np.int64)  # the sorted position of the cell's farthest point
    for cc in range(nz):
        carg[cc] = first[cc]
    nblock = (nz + 31) // 32
    bmax = np.full(nblock, np.inf, np.float32)
    barg = np.empty(nblock, np.int64)  # the block's best cell
    for bb in range(nblock):
        barg[bb] = bb * 32
    out = np.empty(n, np.int64)
    inv = np.empty(p, np.int64)  # original index -> sorted position
    for j in range(p):
        inv[order[j]] = j
    big = np.float32(np.inf)
    for k in range(n):
        # the farthest point: best block, then its best cell; its distance bounds every point's
        bb_best = 0
        for bb in range(1, nblock):
            cb, cbest = barg[bb], barg[bb_best]
            if _better(bmax[bb], order[carg[cb]], bmax[bb_best], order[carg[cbest]]):
                bb_best = bb
        far = carg[barg[bb_best]]
        radius2 = d[far]
        s = inv[starts[k]] if k < starts.shape[0] else far
        out[k] = order[s]
        sx, sy, sz = px[s], py[s], pz[s]
        # cells that can change: within sqrt(radius2) of the sample (all of them when it is inf)
        if radius2 == big:
            g0 = np.zeros(3, np.int64)
            g1 = dims - 1
        else:
            r = np.sqrt(radius2)
            g0 = np.empty(3, np.int64)
            g1 = np.empty(3, np.int64)
            sv = (sx, sy, sz)
            for a in range(3):
                g0[a] = max(int((sv[a] - r - lo[a]) / cell), 0)
                g1[a] = min(int((sv[a] + r - lo[a]) / cell), dims[a] - 1)
        touched_blocks = np.zeros(nblock, np.bool_)
        for gx in range(g0[0], g1[0] + 1):
            for gy in range(g0[1], g1[1] + 1):
                base = (gx * dims[1] + gy) * dims[2]
                for gz in range(g0[2], g1[2] + 1):
                    cc = grid[base + gz]
                    if cc < 0:
                        continue
                    # squared distance from the sample to the cell's box (a lower bound)
                    lb = np.float32(0)
                    for a, sa in ((0, sx), (1, sy), (2, sz)):
                        if sa < blo[cc, a]:
                            t = blo[cc, a] - sa
                            lb += t * t
                        elif sa > bhi[cc, a]:
                            t = sa - bhi[cc, a]
                            lb += t * t
                    if lb >= cmax[cc]:
                        continue
                    m = np.float32(-1)
                    marg = first[cc]
                    for j in range(first[cc], first[cc + 1]):
                        dx = px[j] - sx
                        acc = dx * dx
                        dy = py[j] - sy
                        acc += dy * dy
                        dz = pz[j] - sz
                        acc += dz * dz
                        if acc < d[j]:
                            d[j] = acc
                        if d[j] > m:  # strict: the lowest index among equal distances (index order)
                            m = d[j]
                            marg = j
                    cmax[cc] = m
                    carg[cc] = marg
                    touched_blocks[cc // 32] = True
        for bb in range(nblock):
            if touched_blocks[bb]:
                best = bb * 32
                for cc in range(bb * 32 + 1, min(nz, bb * 32 + 32)):
                    if _better(cmax[cc], order[carg[cc]], cmax[best], order[carg[best]]):
                        best = cc
                bmax[bb] = cmax[best]
                barg[bb] = best
    return out


def grid_fps(xyz: np.ndarray, n: int, starts, cell: float | None = None) -> np.ndarray:
    """Indices of ``n`` exact farthest-point samples of ``xyz (P, 3)``, in pick order.

    Args:
        xyz: ``(P, 3)`` finite coordinates (cast to float32, as the numpy loop does).
        n: picks, ``len(starts) <= n <= P``.
        starts: ``(S,)`` the first picks, in order (one start index for plain FPS; a start set when
            continuing from samples already taken).
        cell: grid cell (metres); default ``2 (volume of the box / P) ** (1/3)``, at least 1 mm; grown
            until the grid has at most about ``2 P`` cells.

    Returns:
        ``(n,) int64`` indices into ``xyz``: ``starts`` first, then each time the point farthest from
        all picked (float32 squared distances, ties to the lowest index).
    """
    pts = np.ascontiguousarray(xyz, dtype=np.float32)
    st = np.asarray(starts, dtype=np.int64).reshape(-1)
    if cell is None:
        ext = np.maximum(pts.max(0) - pts.min(0), 1e-3).astype(np.float64)
        cell = max(2.0 * float(np.prod(ext) / len(pts)) ** (1 / 3), 1e-3)  # 2x: measured fastest (1x-4x)
    cell = float(cell)
    ext = np.maximum(pts.max(0) - pts.min(0), 1e-3).astype(np.float64)
    while np.prod(np.floor(ext / cell) + 1) > 2 * len(pts) + 4096:  # a grid of about P cells at most
        cell *= 1.25
    return _grid_fps(pts, int(n), st, float(cell))
