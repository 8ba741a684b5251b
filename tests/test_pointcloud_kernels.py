"""The compiled point-cloud kernels (numba) against the numpy implementations they replace.

Each kernel promises the same array as its numpy counterpart (same arithmetic, order and precision):
the exact grid FPS against the O(P n) numpy loop (pick order, ties to the lowest index), the fused
back-projection + crop against ``backproject`` then ``crop_box``, and the compiled scanline fill against
the numpy rasteriser.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba (extra 'pointcloud') compiles the kernels")

from unidex_core.pointcloud import _kernels  # noqa: E402
from unidex_core.pointcloud._fps_grid import grid_fps  # noqa: E402
from unidex_core.pointcloud.fps import _fps_numpy, _resolve, farthest_point_indices  # noqa: E402
from unidex_core.pointcloud.merge import backproject, crop_box  # noqa: E402
from unidex_core.pointcloud.render import render_depth  # noqa: E402


@pytest.mark.parametrize("p,n,seed", [(50, 10, 0), (3000, 300, 1), (20000, 2000, 2)])
def test_grid_fps_equals_the_numpy_loop(p, n, seed):
    rng = np.random.default_rng(seed)
    # a surface-like cloud: a noisy plane, a sphere and a far cluster (cells from dense to empty)
    a = np.c_[rng.uniform(-1, 1, (p // 2, 2)), rng.normal(0, 0.002, p // 2)]
    b = rng.normal(size=(p // 3, 3))
    b = 0.2 * b / np.linalg.norm(b, axis=1, keepdims=True) + [0.3, 0.1, 0.5]
    c = rng.normal([3.0, -2.0, 1.0], 0.01, (p - len(a) - len(b), 3))
    xyz = np.concatenate([a, b, c]).astype(np.float32)
    start = int(rng.integers(p))
    np.testing.assert_array_equal(grid_fps(xyz, n, [start]), _fps_numpy(xyz, n, start))


def test_grid_fps_ties_go_to_the_lowest_index_like_numpy():
    g = np.stack(np.meshgrid(np.arange(12), np.arange(9), np.arange(4), indexing="ij"), -1).reshape(-1, 3)
    xyz = (g * 0.01).astype(np.float32)  # a lattice: every distance is tied many times
    for start in (0, 17, len(xyz) - 1):
        np.testing.assert_array_equal(grid_fps(xyz, 200, [start]), _fps_numpy(xyz, 200, start))
    dup = np.repeat(xyz[:40], 3, axis=0)  # duplicated points (distance 0)
    np.testing.assert_array_equal(grid_fps(dup, 60, [5]), _fps_numpy(dup, 60, 5))


def test_grid_fps_with_a_start_set_continues_exact_fps():
    rng = np.random.default_rng(3)
    xyz = rng.uniform(0, 1, (4000, 3)).astype(np.float32)
    full = _fps_numpy(xyz, 400, 11)
    # starting from the first 150 picks of exact FPS must give the rest of the same sequence
    np.testing.assert_array_equal(grid_fps(xyz, 400, full[:150]), full)


def test_grid_fps_cell_size_does_not_change_the_picks():
    rng = np.random.default_rng(4)
    xyz = rng.normal(size=(5000, 3)).astype(np.float32)
    ref = _fps_numpy(xyz, 500, 0)
    for cell in (0.01, 0.2, 5.0):
        np.testing.assert_array_equal(grid_fps(xyz, 500, [0], cell=cell), ref)


def test_auto_backend_is_grid_and_matches_numpy(monkeypatch):
    assert _resolve("auto") == "grid"
    monkeypatch.setenv("UNIDEX_NUMBA", "0")
    assert _resolve("auto") == "fpsample"
    monkeypatch.delenv("UNIDEX_NUMBA")
    rng = np.random.default_rng(5)
    pts = rng.normal(size=(3000, 6)).astype(np.float32)
    np.testing.assert_array_equal(farthest_point_indices(pts, 256), farthest_point_indices(pts, 256, backend="numpy"))


def _depth_rgb(seed, h=48, w=64):
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.2, 1.6, (h, w)).astype(np.float32)
    d[rng.random((h, w)) < 0.1] = 0
    d[rng.random((h, w)) < 0.03] = np.nan
    d[rng.random((h, w)) < 0.03] = np.inf
    rgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    K = np.array([[55.0, 0, 31.5], [0, 57.0, 23.5], [0, 0, 1]])
    return d, rgb, K


@pytest.mark.parametrize("stride", [1, 2, 3])
@pytest.mark.parametrize("box", [None, ((-0.3, -0.2, 0.3), (0.25, 0.4, 1.1))])
@pytest.mark.parametrize("max_depth", [1.15, None])
def test_backproject_crop_equals_numpy(stride, box, max_depth):
    d, rgb, K = _depth_rgb(stride)
    ref = backproject(d, rgb, K, max_depth, stride=stride)
    if box is not None:
        ref = crop_box(ref, *box)
    got = _kernels.backproject_crop(d, rgb, K, max_depth, stride, box)
    assert got.dtype == np.float32 and len(got) > 0
    np.testing.assert_array_equal(got, ref)


def test_compiled_raster_equals_the_numpy_raster(monkeypatch):
    rng = np.random.default_rng(6)
    # a few hundred random small triangles in front of the camera, overlapping
    c = rng.uniform([-0.2, -0.15, 0.3], [0.2, 0.15, 0.9], (300, 1, 3))
    V = (c + rng.normal(0, 0.03, (300, 3, 3))).reshape(-1, 3)
    V[:30, 2] = rng.uniform(-0.1, 2e-3, 30)  # some triangles cross the near plane (1 mm): skipped on both paths
    F = np.arange(len(V)).reshape(-1, 3)
    K = np.array([[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]])
    fast = render_depth(V, F, K, (320, 240))
    monkeypatch.setenv("UNIDEX_NUMBA", "0")
    slow = render_depth(V, F, K, (320, 240))
    assert np.isfinite(fast).sum() > 5000
    np.testing.assert_array_equal(fast, slow)


@pytest.mark.parametrize("human, robot", [(True, True), (False, True), (True, False), (False, False)])
def test_compiled_merge_equals_the_numpy_merge(monkeypatch, human, robot):
    from unidex_core.pointcloud.merge import merge_depth

    rng = np.random.default_rng(9)
    d, rgb, _ = _depth_rgb(1)
    d = d.copy()
    d[rng.random(d.shape) < 0.05] = np.nan  # unknown depth: NaN, inf and 0
    d[rng.random(d.shape) < 0.05] = np.inf
    d[rng.random(d.shape) < 0.05] = 0.0
    mask = rng.random(d.shape) < 0.3 if human else None
    rd = None
    if robot:
        rd = np.where(rng.random(d.shape) < 0.4, rng.uniform(0.2, 1.5, d.shape), np.inf).astype(np.float32)
        rd[rng.random(d.shape) < 0.02] = 0.0
    got = merge_depth(d, rgb, mask, rd, (10, 200, 30), return_robot_mask=True)
    monkeypatch.setenv("UNIDEX_NUMBA", "0")
    ref = merge_depth(d, rgb, mask, rd, (10, 200, 30), return_robot_mask=True)
    for a, b in zip(got, ref, strict=True):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    assert got[2].any() == robot


def test_all_finite_is_numpys():
    x = np.random.default_rng(2).random((500, 6)).astype(np.float32)
    assert _kernels.all_finite(x[:, :3])
    for bad in (np.nan, np.inf, -np.inf):
        y = x.copy()
        y[321, 2] = bad
        assert not _kernels.all_finite(y[:, :3]) and not np.isfinite(y[:, :3]).all()
    y = x.copy()
    y[5, 4] = np.nan  # a colour column: not checked
    assert _kernels.all_finite(y[:, :3])
