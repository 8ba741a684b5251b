"""Near-exact farthest-point sampling: a greedy cover, then exact FPS (the ``"cover"`` FPS backend; numba).

What a point-cloud policy needs of FPS is its spread: every input point near a sample. Exact FPS reaches a
covering radius ``r`` (the largest distance from any input point to the sample) with ``n`` picks that are all
at least ``r`` apart. This backend reaches the same radius to within a few per cent, several times faster:

1. **Greedy cover.** Points are visited in a fixed pseudo-random order, blocked in space (8 x 8 columns of
   the grid at a time, a hash of the point index within a block); a point farther than ``R`` from every sample
   taken so far becomes a sample, and lowers the held distance of the points within ``R`` of it. Every point
   ends within ``R`` of a sample, the samples are ``R`` apart, and the held distances are exact. A raster order
   would pack the samples along rows (40 % more samples for the same ``R``), a random order is as good as FPS
   to 5 % but cache-hostile; blocks keep both. ``R`` is chosen so the cover takes :data:`ACCEPT` of the ``n``
   picks, aiming at :data:`FILL` (a first guess from the x-y extent, corrected by the inverse-square law when the
   count falls outside, then by the power law the last two counts show).
2. **Exact FPS continuation** for the remaining picks: each time the point farthest from all samples, over
   the farthest points (a histogram of the held distances picks enough of them; a tournament tree over them;
   a pick updates the candidates in the columns within ``R`` of it, as every point is within ``R`` of a sample).
   These picks take the covering radius below ``R``.

The grid holds x-y columns (:data:`COLUMN`: a side of ``0.4 R``, every z): a cloud of a depth camera, in its own
frame, has few points per column (one surface per ray, a few where objects stand in front of others). Any
cloud works; one with many points stacked along z is slower, not wrong.

Two more entry points serve the shared sampling of several hands (:mod:`.shared`): :func:`cover_sample`, the
same with a larger exact part, each pick's distance to the picks before it and each point's nearest pick (the
exact part's picks then update every point within their distance, not only the candidates); and
:func:`cover_around`, the cover of one hand's open points beside picks already taken, where a visited point looks
for a sample in the 3 x 3 columns of the radius around it (those points are dense: a robot's pixels at arm's
length, 30,000-70,000 for about 1,000 picks on the benchmark), then exact FPS for exactly the rest.

Measured on the 640x480 clouds of ``benchmarks/convert.py`` (250,000 points, 10,000 picks): covering radius
1.000-1.012x exact FPS's, in about 40 % of the exact grid FPS's time (docs/pointcloud.md). The result is
deterministic (no random state) but not exact FPS's picks, nor in FPS pick order: cover samples first (in the
blocked order), then the continuation in pick order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from unidex_core.pointcloud._kernels import _bbox

__all__ = ["cover_indices", "cover_sample", "cover_around", "CoverSample", "SCENE_FILL", "SCENE_ACCEPT"]

FILL = 0.75
"""The share of the picks the cover aims at; the rest are exact FPS (a larger share of FPS covers better:
1.01x exact at 0.8, 1.00x at 0.7 on the benchmark's clouds; each FPS pick costs more than a cover pick)."""
ACCEPT = (0.6, 0.92)
"""A cover whose count lands in this share of ``n`` is kept; outside it, ``R`` is corrected and it is redone."""
COLUMN = (1.5, 3.5, 0.4)
"""The column side ``c`` is ``COLUMN[2] * R``, made again when ``R / c`` leaves ``[COLUMN[0], COLUMN[1]]``."""
BLOCK = 8
"""Columns per block side of the visiting order."""


@numba.njit(cache=True, nogil=True, inline="always")
def _bucket(i):
    """A fixed hash of index ``i`` to 0..255 (splitmix64's finaliser, top byte)."""
    z = np.uint64(i) * np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return np.int64((z ^ (z >> np.uint64(31))) >> np.uint64(56))


@numba.njit(cache=True, nogil=True, inline="always")
def _column(xs, i, lo0, lo1, inv, d0, d1):
    """The x-y column ``(c0, c1)`` of point ``i`` (columns of side ``1 / inv`` from ``(lo0, lo1)``)."""
    return min(int((xs[i, 0] - lo0) * inv), d0 - 1), min(int((xs[i, 1] - lo1) * inv), d1 - 1)


@numba.njit(cache=True, nogil=True, inline="always")
def _d2(xs, j, i):
    """Squared distance of points ``j`` and ``i`` (float32, summed x, y, z)."""
    dx = xs[j, 0] - xs[i, 0]
    e = dx * dx
    dy = xs[j, 1] - xs[i, 1]
    e += dy * dy
    dz = xs[j, 2] - xs[i, 2]
    return e + dz * dz


@numba.njit(cache=True, nogil=True)
def _layout(x, c, lo0, lo1, hi0, hi1, B):
    """Counting-sort the points by x-y column (side ``c``): ``xs`` the points in column order, ``orig`` their
    input index, ``count`` the column starts; ``visit`` the visiting order (positions in ``xs``): by block of
    ``B x B`` columns, then by :func:`_bucket`, then by index."""
    p = x.shape[0]
    inv = 1.0 / c
    d0 = int((hi0 - lo0) * inv) + 1
    d1 = int((hi1 - lo1) * inv) + 1
    b1 = (d1 + B - 1) // B
    b0 = (d0 + B - 1) // B
    key = np.empty(p, np.int32)
    bkey = np.empty(p, np.int32)
    count = np.zeros(d0 * d1 + 1, np.int32)
    bcount = np.zeros(b0 * b1 * 256 + 1, np.int32)
    for i in range(p):
        c0, c1 = _column(x, i, lo0, lo1, inv, d0, d1)
        key[i] = c0 * d1 + c1
        count[key[i] + 1] += 1
        bkey[i] = ((c0 // B) * b1 + c1 // B) * 256 + _bucket(i)
        bcount[bkey[i] + 1] += 1
    for g in range(d0 * d1):
        count[g + 1] += count[g]
    for g in range(b0 * b1 * 256):
        bcount[g + 1] += bcount[g]
    fill = count[:-1].copy()
    xs = np.empty((p, 3), np.float32)
    orig = np.empty(p, np.int32)
    pos = np.empty(p, np.int32)
    for i in range(p):
        k = fill[key[i]]
        fill[key[i]] += 1
        pos[i] = k
        orig[k] = i
        xs[k, 0] = x[i, 0]
        xs[k, 1] = x[i, 1]
        xs[k, 2] = x[i, 2]
    visit = np.empty(p, np.int32)
    for i in range(p):
        k = bcount[bkey[i]]
        bcount[bkey[i]] += 1
        visit[k] = pos[i]
    return xs, orig, count, d0, d1, visit


@numba.njit(cache=True, nogil=True)
def _cover(xs, count, d0, d1, lo0, lo1, c, visit, R, d, out, own, track):
    """The greedy cover at radius ``R <= c``; ``d`` (inf on entry) gets each point's squared distance to its
    nearest sample (-1 for the samples themselves), ``out`` the samples (positions in ``xs``). Returns how many.
    ``track``: ``own`` gets each point's nearest sample (its place in ``out``)."""
    R2 = np.float32(R) * np.float32(R)
    inv = 1.0 / c
    k = int(np.ceil(R * inv - 1e-9))
    m = 0
    for t in range(visit.shape[0]):
        i = visit[t]
        if d[i] < R2:
            continue
        out[m] = i
        if track:
            own[i] = m
        m += 1
        d[i] = -1.0
        c0, c1 = _column(xs, i, lo0, lo1, inv, d0, d1)
        g1a = max(c1 - k, 0)
        g1b = min(c1 + k + 1, d1)
        for g0 in range(max(c0 - k, 0), min(c0 + k + 1, d0)):
            for j in range(count[g0 * d1 + g1a], count[g0 * d1 + g1b]):
                e = _d2(xs, j, i)
                if e < d[j]:
                    d[j] = e
                    if track:
                        own[j] = m - 1
    return m


@numba.njit(cache=True, nogil=True, inline="always")
def _better(a, b, cd):
    """The candidate of ``a`` and ``b`` (-1 = none) farther from the samples (the lower position on a tie)."""
    if b < 0:
        return a
    if a < 0:
        return b
    return a if cd[a] >= cd[b] else b


@numba.njit(cache=True, nogil=True)
def _continue(xs, count, d0, d1, lo0, lo1, c, d, out, m, n, want, R, own, pd2, track):
    """Exact FPS from the ``m`` samples in ``out`` up to ``n``, over the ``want`` or so points farthest from them
    (``d``: squared distances to the samples, -1 for a sample; ties to the lower position, a picked point is
    never picked again). Returns ``n``, or -1 when the candidates ran out before (the caller retries with more).

    ``pd2[t]`` gets pick ``t``'s squared distance to the picks before it. ``track``: every point's ``d`` and
    ``own`` (see :func:`_cover`) follow the picks too (on ``d`` and ``own`` as :func:`_cover` left them, so a
    retry starts again from those: the caller passes copies); else only the candidates' distances do."""
    p = d.shape[0]
    dmax = np.float32(0.0)
    for j in range(p):
        if d[j] > dmax:
            dmax = d[j]
    nb = 2048
    hist = np.zeros(nb, np.int64)
    scale = (nb - 1) / max(dmax, np.float32(1e-30))
    for j in range(p):
        if d[j] >= 0:
            hist[int(d[j] * scale)] += 1
    acc = 0
    thr_b = 0
    for b in range(nb - 1, -1, -1):
        acc += hist[b]
        if acc >= want:
            thr_b = b
            break
    thr = np.float32(thr_b / scale)
    cand = np.empty(p, np.int32)
    nc = 0
    for j in range(p):
        if d[j] >= thr and d[j] >= 0:
            cand[nc] = j
            nc += 1
    cd = np.empty(nc, np.float32)
    for q in range(nc):
        cd[q] = d[cand[q]]
    slot = np.empty(p if track else 0, np.int32)  # track: each point's candidate (-1: none)
    if track:
        slot[:] = -1
        for q in range(nc):
            slot[cand[q]] = q
    inv = 1.0 / c
    k = int(np.ceil(R * inv - 1e-9))  # every candidate is within R of a sample: a pick reaches k columns
    ccount = np.zeros(d0 * d1 + 1, np.int32)  # candidates per column (they are in column order)
    for q in range(nc):
        c0, c1 = _column(xs, cand[q], lo0, lo1, inv, d0, d1)
        ccount[c0 * d1 + c1 + 1] += 1
    for g in range(d0 * d1):
        ccount[g + 1] += ccount[g]
    L = 1
    while L < nc:
        L *= 2
    tree = np.full(2 * L, -1, np.int32)
    for q in range(nc):
        tree[L + q] = q
    for v in range(L - 1, 0, -1):
        tree[v] = _better(tree[2 * v], tree[2 * v + 1], cd)
    while m < n:
        q = tree[1]
        # every point outside the candidates is nearer than thr: below it, the farthest may be one of them
        if q < 0 or cd[q] < 0 or (cd[q] < thr and nc < p):
            return -1
        i = cand[q]
        out[m] = i
        pd2[m] = cd[q]
        cd[q] = -1.0  # picked
        if track:
            d[i] = -1.0
            own[i] = m
        m += 1
        v = (L + q) // 2
        while v >= 1:
            tree[v] = _better(tree[2 * v], tree[2 * v + 1], cd)
            v //= 2
        # only points nearer than the pick's own distance can get nearer to it (it is the farthest point)
        kk = min(k, int(np.ceil(np.sqrt(pd2[m - 1]) * inv - 1e-9)))
        c0, c1 = _column(xs, i, lo0, lo1, inv, d0, d1)
        g1a = max(c1 - kk, 0)
        g1b = min(c1 + kk + 1, d1)
        for g0 in range(max(c0 - kk, 0), min(c0 + kk + 1, d0)):
            if track:  # every point of the columns
                for j in range(count[g0 * d1 + g1a], count[g0 * d1 + g1b]):
                    e = _d2(xs, j, i)
                    if e < d[j]:
                        d[j] = e
                        own[j] = m - 1
                        qq = slot[j]
                        if qq >= 0:
                            _lower(tree, L, cd, qq, e)
            else:
                for qq in range(ccount[g0 * d1 + g1a], ccount[g0 * d1 + g1b]):
                    e = _d2(xs, cand[qq], i)
                    if e < cd[qq]:
                        _lower(tree, L, cd, qq, e)
    return m


@numba.njit(cache=True, nogil=True, inline="always")
def _lower(tree, L, cd, qq, e):
    """Candidate ``qq``'s distance lowered to ``e``, and the tournament tree above it mended."""
    cd[qq] = e
    v = (L + qq) // 2
    while v >= 1:
        t = _better(tree[2 * v], tree[2 * v + 1], cd)
        if tree[v] == t and t != qq:
            break
        tree[v] = t
        v //= 2


def cover_indices(xyz: np.ndarray, n: int) -> tuple[np.ndarray, float]:
    """``n`` distinct indices of ``xyz (P, 3)`` (``1 <= n < P``, finite) spread like FPS's, and the cover's radius.

    Returns ``(indices (n,) int64, R)``: the cover's samples, then the FPS continuation in pick order; every
    point is within ``R`` (metres) of the sample, and the continuation brings the covering radius below it. A
    cloud without a cover of at most ``n`` samples in eight tries (mostly coincident points) gets exact FPS
    (:func:`._fps_grid.grid_fps` from index 0) and ``R = nan``.
    """
    s = _sample(xyz, n, FILL, ACCEPT, False, "cover_indices")
    return s.indices, s.radius


SCENE_FILL = 0.6
"""The cover's share of the picks in :func:`cover_sample` as ``convert`` calls it for a scene shared by several
hands: each hand keeps a prefix of the picks that reaches into the exact FPS part (a hand re-picks up to 20 %
of them on the benchmark's clip), so that part is made larger than :data:`FILL` leaves."""
SCENE_ACCEPT = (0.45, 0.7)
"""The accepted cover share for :data:`SCENE_FILL`."""


@dataclass(frozen=True)
class CoverSample:
    """:func:`cover_sample`'s result: the picks in order, their distances and every point's nearest pick."""

    indices: np.ndarray
    """``(n,) int64`` the picks (indices into the input): ``n_cover`` cover samples, then exact FPS in pick order."""
    d2: np.ndarray
    """``(n,) float32`` squared distance of each pick to the picks before it: ``radius**2`` for the cover samples
    (a lower bound: they are at least ``radius`` apart), then non-increasing. A prefix of ``k >= n_cover`` picks
    covers every point within ``sqrt(d2[k])`` (the next pick's distance; ``k = n``: the last one's, a bound)."""
    owner: np.ndarray
    """``(P,) int32`` each input point's nearest pick (its place in ``indices``; a pick owns itself)."""
    n_cover: int
    """How many picks the cover took (0 when the sample is exact FPS: then every prefix covers as above)."""
    radius: float
    """The cover's radius ``R`` in metres (``nan`` for exact FPS)."""


def cover_sample(xyz: np.ndarray, n: int, fill: float = SCENE_FILL,
                 accept: tuple[float, float] = SCENE_ACCEPT) -> CoverSample:
    """:func:`cover_indices` with the cover's share ``fill`` (kept within ``accept``), and what a sample shared
    by several clouds needs (:mod:`unidex_core.pointcloud.shared`): each pick's distance to the picks before it
    and each point's nearest pick, both exact (``xyz (P, 3)``, ``1 <= n < P``)."""
    return _sample(xyz, n, fill, accept, True, "cover_sample")


def _sample(xyz, n: int, fill: float, accept: tuple[float, float], track: bool, name: str) -> CoverSample:
    from unidex_core.pointcloud._kernels import bbox

    x = np.asarray(xyz)
    if x.ndim != 2 or x.shape[1] < 3:
        raise ValueError(f"{name}: xyz must be (P, >=3), got {x.shape}")
    if x.dtype != np.float32 and x.dtype != np.float64:
        x = x.astype(np.float32)
    p = len(x)
    if not 1 <= n < p:
        raise ValueError(f"{name}: need 1 <= n ({n}) < points ({p})")
    lo, hi = bbox(x)
    ext = np.maximum(hi - lo, 1e-6)
    # a first radius: n discs over the x-y extent (a surface seen from the camera; the factor from the benchmark's
    # clouds), corrected below when the count falls outside ``accept``
    R = 1.45 * float(np.sqrt(ext[0] * ext[1] / (2.6 * n * fill / 0.8)))
    lay = None
    c = 0.0
    d = np.empty(p, np.float32)
    out = np.empty(p, np.int32)
    own = np.empty(p if track else 0, np.int32)
    m = -1
    last: tuple[float, int] | None = None
    for _ in range(8):
        if lay is None or R > c * COLUMN[1] or R < c * COLUMN[0]:
            c = COLUMN[2] * R
            if (ext[0] / c + 1) * (ext[1] / c + 1) > 4 * p + 4096:  # many coincident points: no sensible grid
                break
            lay = _layout(x, c, lo[0], lo[1], hi[0], hi[1], BLOCK)
        xs, orig, count, d0, d1, visit = lay
        d[:] = np.inf
        m = _cover(xs, count, d0, d1, lo[0], lo[1], c, visit, R, d, out, own, track)
        if accept[0] * n <= m <= accept[1] * n:
            break
        # the count falls as R^-k: k = 2 on a surface (the first correction), then measured from the last two
        k = 2.0
        if last is not None and last[1] != m and last[0] != R and m > 0:
            k = float(np.clip(np.log(last[1] / m) / np.log(R / last[0]), 1.0, 3.0))
        last = (R, m)
        R *= float((max(m, 1) / (fill * n)) ** (1.0 / k))
    if not 0 < m <= n:  # no cover of at most n found (degenerate clouds): exact FPS
        from unidex_core.pointcloud._fps_grid import grid_fps

        if not track:
            return CoverSample(grid_fps(x, n, [0]), np.zeros(0, np.float32), np.zeros(0, np.int32), 0, float("nan"))
        idx, d2, owner = grid_fps(x, n, [0], return_distances=True, return_owner=True)
        return CoverSample(idx, d2, owner.astype(np.int32), 0, float("nan"))
    pd2 = np.empty(n, np.float32)
    pd2[:m] = np.float32(R) * np.float32(R)
    want = 8 * (n - m) + 64
    d_cover, own_cover = (d.copy(), own.copy()) if track else (d, own)
    while _continue(xs, count, d0, d1, lo[0], lo[1], c, d, out, m, n, want, R, own, pd2, track) < 0:
        want *= 4
        if track:  # the failed try moved them
            d[:], own[:] = d_cover, own_cover
    indices = orig[out[:n]].astype(np.int64)
    owner = np.empty(p if track else 0, np.int32)
    if track:
        owner[orig] = own
    return CoverSample(indices, pd2, owner, int(m), float(R))


@numba.njit(cache=True, nogil=True)
def _cover_query(xs, d0, d1, lo0, lo1, c, visit, R, fixed, out, head, nxt):
    """The greedy cover at radius ``R <= c`` after the points with ``fixed[i]`` (positions in ``xs``) were taken as
    samples (not counted nor put in ``out``). A visited point looks for a sample within ``R`` in the 3 x 3 columns
    around it, so a dense cloud costs its points, not the points each sample covers. ``head`` (``d0 * d1``, -1 on
    entry) and ``nxt`` (one per point) get each column's samples as a linked list. Returns how many it added."""
    R2 = np.float32(R) * np.float32(R)
    inv = 1.0 / c
    p = xs.shape[0]
    for i in range(p):
        if fixed[i]:
            c0, c1 = _column(xs, i, lo0, lo1, inv, d0, d1)
            nxt[i] = head[c0 * d1 + c1]
            head[c0 * d1 + c1] = i
    m = 0
    for t in range(p):
        i = visit[t]
        if fixed[i]:
            continue
        c0, c1 = _column(xs, i, lo0, lo1, inv, d0, d1)
        near = False
        for q in range(9):  # the point's own column first: most points are covered from there
            g0 = c0 + (q // 3 + 1) % 3 - 1
            g1 = c1 + (q % 3 + 1) % 3 - 1
            if g0 < 0 or g0 >= d0 or g1 < 0 or g1 >= d1:
                continue
            s = head[g0 * d1 + g1]
            while s >= 0:
                if _d2(xs, s, i) < R2:
                    near = True
                    break
                s = nxt[s]
            if near:
                break
        if not near:
            out[m] = i
            m += 1
            nxt[i] = head[c0 * d1 + c1]
            head[c0 * d1 + c1] = i
    return m


@numba.njit(cache=True, nogil=True)
def _held(xs, d0, d1, lo0, lo1, c, head, nxt, fixed, out, m):
    """Each point's squared distance to its nearest sample within ``c`` (the samples of :func:`_cover_query`'s
    lists; -1 for the samples and the fixed points themselves)."""
    inv = 1.0 / c
    p = xs.shape[0]
    d = np.empty(p, np.float32)
    for i in range(p):
        if fixed[i]:
            d[i] = -1.0
            continue
        c0, c1 = _column(xs, i, lo0, lo1, inv, d0, d1)
        best = np.float32(np.inf)
        for g0 in range(max(c0 - 1, 0), min(c0 + 2, d0)):
            for g1 in range(max(c1 - 1, 0), min(c1 + 2, d1)):
                s = head[g0 * d1 + g1]
                while s >= 0:
                    e = _d2(xs, s, i)
                    if e < best:
                        best = e
                    s = nxt[s]
        d[i] = best
    for q in range(m):
        d[out[q]] = -1.0
    return d


@numba.njit(cache=True, nogil=True)
def _gather(cand, picks, r):
    """``(x (F + C, 3) float32, F, lo (3,), hi (3,))``: the ``picks`` within ``r`` of the box of ``cand``'s xyz,
    then ``cand``'s xyz; the box of both."""
    lo, hi = _bbox(cand)
    near = np.zeros(picks.shape[0], np.bool_)
    f = 0
    for i in range(picks.shape[0]):
        inside = True
        for a in range(3):
            if picks[i, a] < lo[a] - r or picks[i, a] > hi[a] + r:
                inside = False
        if inside:
            near[i] = True
            f += 1
    x = np.empty((f + cand.shape[0], 3), np.float32)
    n = 0
    for i in range(picks.shape[0]):
        if near[i]:
            for a in range(3):
                x[n, a] = picks[i, a]
                lo[a] = min(lo[a], picks[i, a])
                hi[a] = max(hi[a], picks[i, a])
            n += 1
    for i in range(cand.shape[0]):
        for a in range(3):
            x[n + i, a] = cand[i, a]
    return x, f, lo, hi


def cover_around(cand: np.ndarray, picks: np.ndarray, radius: float,
                 k: int | None) -> tuple[np.ndarray | None, int]:
    """Up to ``k`` points of ``cand (C, >=3)`` that, with the samples ``picks (K, >=3)`` taken before, cover
    ``cand`` within ``radius`` (metres): a greedy cover in the blocked order of :func:`cover_indices`, then exact
    FPS (farthest from the picks and the new samples) for the rest, so that exactly ``min(k, C)`` are picked. Only
    the picks within ``radius`` of ``cand``'s box are looked at (no other can cover a point of it).

    Returns ``(indices into cand (min(k, C),) int64, cover count)``: the cover's samples first (each at least
    ``radius`` from the picks and from one another), then the FPS picks in pick order; ``(None, cover count)``
    when the cover alone needs more than ``k`` (the caller takes a larger radius), or when ``k`` is ``None``
    (only the count is asked for).
    """
    c_n = len(cand)
    if c_n == 0:
        return (None if k is None else np.zeros(0, np.int64)), 0
    if not np.isfinite(radius) or radius <= 0:
        raise ValueError(f"cover_around: radius must be finite and > 0, got {radius}")
    pk = np.asarray(picks, np.float32)
    x, f_n, lo, hi = _gather(np.asarray(cand, np.float32), pk.reshape(-1, pk.shape[-1]) if pk.size else
                             np.zeros((0, 3), np.float32), float(radius))
    c = float(radius)  # columns of the radius: the 3 x 3 around a point hold every sample within it
    ext = np.maximum(hi - lo, 1e-6)
    while (ext[0] / c + 1) * (ext[1] / c + 1) > 4 * len(x) + 4096:  # a sparse spread: columns of a sensible count
        c *= 1.5
    xs, orig, count, d0, d1, visit = _layout(x, c, lo[0], lo[1], hi[0], hi[1], 3)
    fixed_mask = orig < f_n
    out = np.empty(len(x), np.int32)
    head = np.full(d0 * d1, -1, np.int32)
    nxt = np.empty(len(x), np.int32)
    m = _cover_query(xs, d0, d1, lo[0], lo[1], c, visit, float(radius), fixed_mask, out, head, nxt)
    if k is None or m > k:
        return None, int(m)
    k = min(int(k), c_n)
    if m < k:  # exact FPS for the rest, from every point's distance to the samples
        d = _held(xs, d0, d1, lo[0], lo[1], c, head, nxt, fixed_mask, out, m)
        pd2 = np.empty(k, np.float32)
        want = 8 * (k - m) + 64
        while _continue(xs, count, d0, d1, lo[0], lo[1], c, d, out, m, k, want, float(radius),
                        np.empty(0, np.int32), pd2, False) < 0:
            want *= 4
    return (orig[out[:k]] - f_n).astype(np.int64), int(m)
