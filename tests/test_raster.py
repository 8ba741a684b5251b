"""The scanline rasteriser (unidex_core.raster) against a per-pixel brute force, and its numpy and compiled fills."""

from __future__ import annotations

import numpy as np
import pytest

from unidex_core.raster import rasterize


def _triangles(seed, n=200, size=(64, 48)):
    rng = np.random.default_rng(seed)
    c = rng.uniform([-5, -5], [size[0] + 5, size[1] + 5], (n, 1, 2))
    uv = c + rng.normal(0, 6.0, (n, 3, 2))
    key = rng.uniform(-1.0, 1.0, (n, 1)) + rng.normal(0, 0.05, (n, 3))  # overlapping, tilted
    return uv[..., 0], uv[..., 1], key


def _brute_force(u, v, key, size):
    """Per pixel centre: barycentrics of every triangle, inside test, the largest interpolated key."""
    w, h = size
    y, x = np.mgrid[0:h, 0:w].astype(float)
    p = np.stack([x.ravel(), y.ravel()], 1)[:, None, :]  # (P, 1, 2)
    a = np.stack([u[:, 0], v[:, 0]], 1)
    e1 = np.stack([u[:, 1] - u[:, 0], v[:, 1] - v[:, 0]], 1)
    e2 = np.stack([u[:, 2] - u[:, 0], v[:, 2] - v[:, 0]], 1)
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    d = p - a[None]
    s = (d[..., 0] * e2[:, 1] - d[..., 1] * e2[:, 0]) / det
    t = (e1[:, 0] * d[..., 1] - e1[:, 1] * d[..., 0]) / det
    bary = np.stack([1 - s - t, s, t], -1)  # (P, F, 3)
    inside = (bary >= 0).all(-1)
    margin = np.abs(bary).min(-1)  # distance (in barycentrics) from the nearest edge
    z = (bary * key[None]).sum(-1)
    z = np.where(inside, z, -np.inf)
    best = np.argmax(z, 1)
    top = np.sort(z, 1)
    with np.errstate(invalid="ignore"):  # -inf - -inf where no triangle covers a pixel
        apart = ~np.isfinite(top[:, -2]) | (top[:, -1] - top[:, -2] > 1e-6)
    clear = apart & (np.where(inside, margin, 1.0).min(1) > 1e-6)  # one winner, no pixel centre on an edge
    zmax = z[np.arange(len(z)), best]
    return zmax.reshape(h, w), np.where(np.isfinite(zmax), best, -1).reshape(h, w), clear.reshape(h, w)


@pytest.mark.parametrize("seed", [0, 1])
def test_rasterize_equals_the_brute_force(seed, monkeypatch):
    monkeypatch.setenv("UNIDEX_NUMBA", "0")
    u, v, key = _triangles(seed)
    size = (64, 48)
    buf, face = rasterize(u, v, key, size, with_faces=True)
    ref_buf, ref_face, clear = _brute_force(u, v, key, size)
    assert clear.mean() > 0.9 and (ref_face >= 0).mean() > 0.5
    np.testing.assert_array_equal(face[clear], ref_face[clear])
    np.testing.assert_allclose(buf[clear], ref_buf[clear], rtol=0, atol=1e-12)
    assert np.isneginf(buf[face < 0]).all() and (face[np.isfinite(buf)] >= 0).all()


@pytest.mark.parametrize("numba", ["0", "1"])
def test_ties_go_to_the_first_triangle_and_batches_change_nothing(numba, monkeypatch):
    if numba == "1":
        pytest.importorskip("numba", reason="numba (extra 'pointcloud') compiles the fill")
    monkeypatch.setenv("UNIDEX_NUMBA", numba)
    # the same triangle three times at the same key, then once nearer over its corner
    u = np.array([[0, 20, 0], [0, 20, 0], [0, 20, 0], [0, 5, 0.0]])
    v = np.array([[0, 0, 20], [0, 0, 20], [0, 0, 20], [0, 0, 5.0]])
    key = np.array([[1, 1, 1], [1, 1, 1], [1, 1, 1], [2, 2, 2.0]])
    for m in (1, 50, 10_000):
        buf, face = rasterize(u, v, key, (24, 24), with_faces=True, max_candidates=m)
        assert face[10, 2] == 0 and face[1, 1] == 3 and face[23, 23] == -1 and buf[1, 1] == 2.0


def test_compiled_fill_equals_the_numpy_fill(monkeypatch):
    pytest.importorskip("numba", reason="numba (extra 'pointcloud') compiles the fill")
    u, v, key = _triangles(2, n=400, size=(160, 120))
    fast = rasterize(u, v, key, (160, 120), with_faces=True)
    monkeypatch.setenv("UNIDEX_NUMBA", "0")
    slow = rasterize(u, v, key, (160, 120), with_faces=True)
    small = rasterize(u, v, key, (160, 120), with_faces=True, max_candidates=500)
    assert (fast[1] >= 0).sum() > 5000
    for a, b in zip(fast, slow, strict=True):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(small, slow, strict=True):
        np.testing.assert_array_equal(a, b)


def test_compiled_triangle_setup_equals_the_numpy_setup():
    """The compiled set-up gives numpy's arrays bit for bit, with off-screen, degenerate and sliver triangles."""
    pytest.importorskip("numba", reason="numba (extra 'pointcloud') compiles the set-up")
    from unidex_core.pointcloud._kernels import triangle_setup
    from unidex_core.raster import _triangle_setup

    u, v, key = _triangles(3, n=300, size=(160, 120))
    u, v = u.copy(), v.copy()
    u[:20] -= 400  # off screen
    v[20:30, 1] = v[20:30, 0]  # slivers
    u[20:30, 1] = u[20:30, 0] + 1e-14
    u[30:40] = u[30:40, :1]  # zero area
    ref = _triangle_setup(u, v, key, 160, 120)
    got = triangle_setup(u, v, key, 160, 120)
    assert len(ref.drawn) < 280
    for name, a, b in zip(ref._fields, ref, got, strict=True):
        np.testing.assert_array_equal(a, b, err_msg=name)
    assert triangle_setup(u[:20], v[:20], key[:20], 160, 120) is None
