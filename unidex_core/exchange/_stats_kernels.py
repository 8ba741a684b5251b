"""The per-batch moments of :class:`._stats.RunningStats`, compiled with numba (used when numba imports).

numpy's axis-0 reductions of a ``(rows, C)`` array with few channels walk it row by row, 5-25x slower than one
compiled pass (a point-cloud batch of 50,000 x 6: 8 ms against 0.3 ms). The sums are float64 and sequential in
row order, as numpy's axis-0 sum of a C-ordered array; min and max are exact.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["moments"]


@numba.njit(cache=True, nogil=True)
def _moments(x):
    n, c = x.shape
    s1 = np.zeros(c)
    s2 = np.zeros(c)
    lo = np.empty(c)
    hi = np.empty(c)
    for j in range(c):
        lo[j] = np.inf
        hi[j] = -np.inf
    for i in range(n):
        for j in range(c):
            v = np.float64(x[i, j])
            if not np.isfinite(v):
                return False, s1, s2, lo, hi
            s1[j] += v
            s2[j] += v * v
            if v < lo[j]:
                lo[j] = v
            if v > hi[j]:
                hi[j] = v
    return True, s1, s2, lo, hi


def moments(x: np.ndarray) -> tuple[bool, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(all finite, sum, sum of squares, min, max)`` per column of ``x (rows, C)`` float32 / float64 (float64
    results); when a value is not finite the others are partial and must not be used."""
    ok, s1, s2, lo, hi = _moments(x)
    return bool(ok), s1, s2, lo, hi
