"""Exact farthest-point sampling on a uniform grid, compiled with numba (the ``"grid"`` FPS backend).

The same picks as the numpy loop of :mod:`.fps` (float32 squared distances summed x, y, z in that
order, ties to the lowest index), in a fraction of its time and of fpsample's: the points are
counting-sorted into cubic cells; a pick only visits the cells within the current largest distance
of the new sample, and skips a cell whose box is farther from the sample than the largest distance
held in the cell (no point there can get nearer). The largest distance of every cell is kept
with its point in a tournament tree over the cells, so the next pick is the tree's root and a
changed cell costs ``log2`` of the cells.

Cost: building is linear in the points; a pick costs the points within the current covering
radius of the sample, so the whole run is about ``P log n`` distance updates instead of the
loop's ``P n`` (``benchmarks/pointcloud.py``, ``benchmarks/convert.py``).

Only :func:`grid_fps` is meant to be called (from :func:`.fps.farthest_point_indices`); it needs
numba (extra ``pointcloud``).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["grid_fps"]


@numba.njit(cache=True, nogil=True)
def _pick(a, b, cmax, cbest):
    """The better of cells ``a`` and ``b`` (-1 = none): larger distance, then lower point index."""
    if b < 0:
        return a
    if a < 0:
        return b
    if cmax[a] > cmax[b] or (cmax[a] == cmax[b] and cbest[a] < cbest[b]):
        return a
    return b

@numba.njit(cache=True, nogil=True)
def _grid_fps(xyz, n, starts, cell, stop2, d0, track):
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
    c = 0
    for g in range(ncell):
        if grid[g] >= 0:
            first[c + 1] = first[c] + count[g + 1]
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
    d = np.empty(p, np.float32)  # squared distance to the picks (the given start distances d0 at first)
    for j in range(p):
        d[j] = d0[order[j]]
    own = np.full(p, -1, np.int64)  # the pick that is nearest to each point (sorted positions)
    cmax = np.empty(nz, np.float32)
    carg = np.empty(nz, np.int64)  # the sorted position of the cell's farthest point
    cbest = np.empty(nz, np.int64)  # and its original index (ties between cells)
    for cc in range(nz):
        mx = d[first[cc]]
        marg = first[cc]
        for j in range(first[cc] + 1, first[cc + 1]):
            if d[j] > mx:
                mx = d[j]
                marg = j
        cmax[cc] = mx
        carg[cc] = marg
        cbest[cc] = order[marg]
    # a tournament tree over the cells: tree[i] is the best cell of its subtree (leaves at m + cell)
    m = 1
    while m < nz:
        m *= 2
    tree = np.empty(2 * m, np.int64)
    for i in range(m):
        tree[m + i] = i if i < nz else -1
    for i in range(m - 1, 0, -1):
        tree[i] = _pick(tree[2 * i], tree[2 * i + 1], cmax, cbest)
    out = np.empty(n, np.int64)
    dist = np.empty(n, np.float32)
    inv = np.empty(p, np.int64)  # original index -> sorted position
    for j in range(p):
        inv[order[j]] = j
    big = np.float32(np.inf)
    g0 = np.empty(3, np.int64)
    g1 = np.empty(3, np.int64)
    touched = np.empty(nz, np.int64)
    for k in range(n):
        nt = 0
        # the farthest point is the best cell's; its distance bounds every point's
        far = carg[tree[1]]
        radius2 = d[far]
        if k < starts.shape[0]:
            s = inv[starts[k]]
            dist[k] = d[s]
        else:
            if radius2 < stop2:  # every point is nearer than the stop distance
                return out[:k], dist[:k], _unsort(own, order)
            s = far
            dist[k] = radius2
        out[k] = order[s]
        sx, sy, sz = px[s], py[s], pz[s]
        # cells that can change: within sqrt(radius2) of the sample (all of them when it is inf)
        if radius2 == big:
            for a in range(3):
                g0[a] = 0
                g1[a] = dims[a] - 1
        else:
            r = np.sqrt(radius2)
            sv = (sx, sy, sz)
            for a in range(3):
                g0[a] = max(int((sv[a] - r - lo[a]) / cell), 0)
                g1[a] = min(int((sv[a] + r - lo[a]) / cell), dims[a] - 1)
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
                    mx = np.float32(-1)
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
                            if track:
                                own[j] = k
                        if d[j] > mx:  # strict: the lowest index among equal distances (index order)
                            mx = d[j]
                            marg = j
                    if mx != cmax[cc] or marg != carg[cc]:
                        cmax[cc] = mx
                        carg[cc] = marg
                        cbest[cc] = order[marg]
                        touched[nt] = cc
                        nt += 1
        # the tree: whole when many cells changed (the first picks), else the changed cells' paths
        if nt * 16 > m:
            for i in range(m - 1, 0, -1):
                tree[i] = _pick(tree[2 * i], tree[2 * i + 1], cmax, cbest)
        else:
            for t in range(nt):
                i = (m + touched[t]) // 2
                while i >= 1:
                    tree[i] = _pick(tree[2 * i], tree[2 * i + 1], cmax, cbest)
                    i //= 2
    return out, dist, _unsort(own, order)


@numba.njit(cache=True, nogil=True)
def _unsort(a, order):
    out = np.empty_like(a)
    for j in range(len(a)):
        out[order[j]] = a[j]
    return out


def grid_fps(xyz: np.ndarray, n: int, starts, cell: float | None = None, *,
             return_distances: bool = False, return_owner: bool = False):
    """Indices of ``n`` exact farthest-point samples of ``xyz (P, 3)``, in pick order.

    Args:
        xyz: ``(P, 3)`` finite coordinates (cast to float32, as the numpy loop does).
        n: picks, ``1 <= len(starts) <= n <= P``.
        starts: ``(S,)`` the first picks, in order (one start index for plain FPS; a start set when
            continuing from samples already taken).
        cell: grid cell (metres); default ``2 (volume of the box / P) ** (1/3)``, at least 1 mm; grown
            until the grid has at most about ``2 P`` cells.
        return_distances: also return each pick's squared distance to the picks before it
            (``(n,) float32``; for a start, to the starts before it; ``inf`` for the first).
        return_owner: also return, for every point, which pick (position in the returned indices)
            is nearest to it (``(P,) int64``; the first of equally near picks).

    Returns:
        ``(n,) int64`` indices into ``xyz``: ``starts`` first, then each time the point farthest from
        all picked (float32 squared distances, ties to the lowest index); then the distances and the
        owners when asked for, in that order.
    """
    pts = np.ascontiguousarray(xyz, dtype=np.float32)
    st = np.asarray(starts, dtype=np.int64).reshape(-1)
    if not 1 <= len(st) <= n <= len(pts):
        raise ValueError(f"grid_fps: need 1 <= starts ({len(st)}) <= n ({n}) <= points ({len(pts)})")
    d0 = np.full(len(pts), np.inf, np.float32)  # (the kernel also continues from given distances: unused)
    from unidex_core.pointcloud._kernels import bbox

    lo, hi = bbox(pts)
    ext = np.maximum(hi - lo, 1e-3)
    if cell is None:
        cell = max(2.0 * float(np.prod(ext) / len(pts)) ** (1 / 3), 1e-3)  # 2x: measured fastest (1x-4x)
    cell = float(cell)
    while np.prod(np.floor(ext / cell) + 1) > 2 * len(pts) + 4096:  # a grid of about P cells at most
        cell *= 1.25
    idx, dist, own = _grid_fps(pts, int(n), st, float(cell), np.float32(0.0), d0, bool(return_owner))
    extra = ((dist,) if return_distances else ()) + ((own,) if return_owner else ())
    return (idx, *extra) if extra else idx
