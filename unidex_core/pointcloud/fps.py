"""Farthest-point sampling (FPS): deterministic, with interchangeable backends (grid, numpy, fpsample, open3d).

``farthest_point_indices(xyz, n)`` returns the indices FPS picks: the start point, then each time
the point farthest (Euclidean, xyz only) from all points picked so far. Backends:

* ``"grid"``: exact FPS on a uniform grid compiled with numba (:mod:`._fps_grid`): the same indices
  as the numpy loop (float32 distances, ties to the lowest index), 3-4x faster than fpsample on a
  640x480 scene (10,000 of 260,000 points: building is linear in the points, a pick only visits the
  cells within the current covering radius); needs numba;
* ``"cover"``: near-exact, compiled with numba (:mod:`._cover`): a greedy cover of about three quarters of the
  picks, then exact FPS for the rest. Its covering radius (the largest distance from any point to the sample)
  is within 1.5 % of exact FPS's on the 640x480 clouds of ``benchmarks/convert.py``, in about 40 % of the grid
  backend's time; deterministic, but not exact FPS's picks and not in pick order, and ``start`` / ``rng`` do
  not apply. ``unidex convert`` takes it for one hand (``--fps auto``); never chosen by ``backend="auto"``;
* ``"numpy"``: the exact O(P n) loop in pick order, ties to the lowest index; always available;
* ``"fpsample"``: `fpsample <https://pypi.org/project/fpsample/>`_'s bucket KD-line FPS (QuickFPS),
  by far the fastest on CPU (two orders of magnitude over the loop). Deterministic for a given
  input, with the spread of the exact loop (the same minimum spacing and covering radius on the
  benchmark scene, within 1 % on uniform noise), but not the same indices: in fpsample 1.0.2 the
  bucket variants do not honour ``start`` and may order near-ties differently;
* ``"open3d"``: ``PointCloud.farthest_point_down_sample`` (open3d-cpu), exact FPS from ``start``,
  returned in index order rather than pick order; kept for comparison: it is within +-40 % of the
  float32 numpy loop on 2 cores, needs ``libusb-1.0`` to load, and its import costs ~1 s.

``backend="auto"`` takes grid when numba imports, else fpsample when it imports, else numpy (measured in
``benchmarks/pointcloud.py``; see docs/pointcloud.md). ``farthest_point_sample`` pads by
repetition when there are fewer than ``n`` points and returns how many are real.
"""

from __future__ import annotations

import importlib.util
import os
from functools import cache

import numpy as np

from unidex_core.errors import InputError, UnknownNameError

__all__ = ["FPS_BACKENDS", "available_fps_backends", "farthest_point_indices", "farthest_point_sample",
           "numba_available"]

FPS_BACKENDS = ("grid", "fpsample", "numpy", "open3d", "cover")
"""Names accepted by ``backend`` (besides ``"auto"``): the exact ones fastest first, then the near-exact one."""
_NEEDS = {"grid": ("numba", "numba"), "cover": ("numba", "numba"), "fpsample": ("fpsample", "fpsample"),
          "open3d": ("open3d", "open3d-cpu")}
"""What a backend other than numpy needs: ``(module to import, package to pip install)``."""


@cache
def _importable(module: str) -> bool:
    try:
        if importlib.util.find_spec(module) is None:
            return False
        importlib.import_module(module)  # open3d can be installed yet fail to load its shared libraries
        return True
    except Exception:
        return False


def numba_available() -> bool:
    """Whether the compiled kernels run (numba imports, and ``UNIDEX_NUMBA`` is not ``0``).

    ``UNIDEX_NUMBA=0`` takes the numpy implementations everywhere (the same arrays, slower; the
    baseline of ``benchmarks/convert.py``), and makes ``backend="auto"`` skip the grid FPS.
    """
    return os.environ.get("UNIDEX_NUMBA", "1") != "0" and _importable("numba")


def available_fps_backends() -> tuple[str, ...]:
    """The backends that work in this environment, fastest first (``"numpy"`` is always there)."""
    return tuple(b for b in FPS_BACKENDS if b == "numpy" or _importable(_NEEDS[b][0]))


def _resolve(backend: str) -> str:
    if backend == "auto":
        return "grid" if numba_available() else "fpsample" if _importable("fpsample") else "numpy"
    if backend not in FPS_BACKENDS:
        raise UnknownNameError("FPS backend", backend, ("auto", *FPS_BACKENDS))
    if backend != "numpy" and not _importable(_NEEDS[backend][0]):
        from unidex_core.errors import MissingDependencyError

        package = _NEEDS[backend][1]
        hint = " (and the system library libusb-1.0)" if backend == "open3d" else ""
        raise MissingDependencyError(package, "pointcloud", f"farthest-point sampling with backend '{backend}'",
                                     install=f"install it with: pip install {package}{hint}, "
                                             f"or use backend='auto' / 'numpy'")
    return backend


def _fps_numpy(xyz: np.ndarray, n: int, start: int) -> np.ndarray:
    # float32 halves the memory traffic of this memory-bound loop (squared distances of metre-scale
    # points keep ~7 significant digits: ties aside, the same picks as float64)
    cols = [np.ascontiguousarray(xyz[:, k], dtype=np.float32) for k in range(3)]
    d = np.full(len(xyz), np.inf, dtype=np.float32)
    tmp, acc = np.empty_like(d), np.empty_like(d)
    idx = np.empty(n, dtype=np.int64)
    j = start
    for i in range(n):
        idx[i] = j
        np.subtract(cols[0], cols[0][j], out=acc)
        np.multiply(acc, acc, out=acc)
        for c in cols[1:]:
            np.subtract(c, c[j], out=tmp)
            np.multiply(tmp, tmp, out=tmp)
            acc += tmp
        np.minimum(d, acc, out=d)
        j = int(d.argmax())
    return idx


def _fpsample_height(p: int) -> int:
    """KD-line tree height: buckets of ~512 points (h = 9 at 307k points, 7 at 77k)."""
    return int(np.clip(np.floor(np.log2(max(p, 2))) - 9, 1, 9))


def _fps_fpsample(xyz: np.ndarray, n: int, start: int) -> np.ndarray:
    import fpsample

    pc = np.ascontiguousarray(xyz, dtype=np.float32)
    h = _fpsample_height(len(pc))
    if 2 ** h > len(pc) or len(pc) < 64:
        return np.asarray(fpsample.fps_sampling(pc, n, start_idx=start), dtype=np.int64)
    return np.asarray(fpsample.bucket_fps_kdline_sampling(pc, n, h=h, start_idx=start), dtype=np.int64)


def _fps_open3d(xyz: np.ndarray, n: int, start: int) -> np.ndarray:
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(xyz, dtype=np.float64)))
    # open3d returns points, not indices: carry each point's index in its colour channel (exact < 2**53)
    tag = np.zeros((len(xyz), 3))
    tag[:, 0] = np.arange(len(xyz))
    pcd.colors = o3d.utility.Vector3dVector(tag)
    out = pcd.farthest_point_down_sample(n, start)
    return np.asarray(out.colors)[:, 0].round().astype(np.int64)


def _fps_grid(xyz: np.ndarray, n: int, start: int) -> np.ndarray:
    from unidex_core.pointcloud._fps_grid import grid_fps

    return grid_fps(xyz, n, [start])


def _fps_cover(xyz: np.ndarray, n: int, start: int) -> np.ndarray:
    from unidex_core.pointcloud._cover import cover_indices

    return cover_indices(xyz, n)[0]


_IMPL = {"grid": _fps_grid, "numpy": _fps_numpy, "fpsample": _fps_fpsample, "open3d": _fps_open3d,
         "cover": _fps_cover}


def _xyz_of(points) -> np.ndarray:
    p = np.asarray(points)
    if p.ndim != 2 or p.shape[1] < 3:
        raise InputError(f"points must have shape (P, D) with D >= 3 (xyz first), got {p.shape}")
    return p[:, :3]


def _finite(xyz: np.ndarray) -> bool:
    if numba_available() and xyz.dtype in (np.float32, np.float64):  # no (P, 3) temporary
        from unidex_core.pointcloud._kernels import all_finite

        return all_finite(xyz)
    return bool(np.isfinite(xyz).all())


def _start_index(p: int, start: int | None, rng) -> int:
    if rng is not None:
        return int(np.random.default_rng(rng).integers(p))
    s = 0 if start is None else int(start)
    if not 0 <= s < p:
        raise InputError(f"FPS start index {s} is outside [0, {p})")
    return s


def farthest_point_indices(points, n: int, *, start: int | None = 0, rng=None, backend: str = "auto") -> np.ndarray:
    """Indices of ``min(n, P)`` farthest-point samples, in pick order.

    Args:
        points: ``(P, D)``, xyz in the first three columns (other columns are ignored).
        n: how many to pick.
        start: index of the first pick (deterministic default 0; not used by ``"cover"``).
        rng: a seed or ``np.random.Generator``; when given, the start index is drawn from it instead.
        backend: ``"auto"`` or one of :data:`FPS_BACKENDS`.

    Returns:
        ``(min(n, P),) int64`` distinct indices (pick order for grid and numpy; see the module docstring
        for the others). When ``P <= n`` every point is returned in its original order.
    """
    xyz = _xyz_of(points)
    if n < 1:
        raise InputError(f"FPS needs n >= 1 points, got {n}")
    p = len(xyz)
    if p <= n:
        return np.arange(p, dtype=np.int64)
    if not _finite(xyz):
        raise InputError("points contain NaN or inf coordinates; drop them before FPS")
    name = _resolve(backend)
    return _IMPL[name](xyz, int(n), _start_index(p, start, rng))


def farthest_point_sample(points, n: int, *, start: int | None = 0, rng=None,
                          backend: str = "auto") -> tuple[np.ndarray, int]:
    """Exactly ``n`` points chosen by FPS, padded by repetition when there are fewer.

    Args: as :func:`farthest_point_indices`.

    Returns:
        ``(samples (n, D) with the dtype of points, n_real)``: ``n_real = min(n, P)`` distinct
        points first, then (when ``P < n``) the same points repeated cyclically. With ``P = 0`` the
        samples are zeros and ``n_real = 0``.
    """
    pts = np.asarray(points)
    _xyz_of(pts)
    idx = farthest_point_indices(pts, n, start=start, rng=rng, backend=backend)
    if len(idx) == 0:
        return np.zeros((n, pts.shape[1]), dtype=pts.dtype), 0
    real = len(idx)
    if real < n:
        idx = np.resize(idx, n)  # cyclic repetition
    return np.take(pts, idx, axis=0), real
