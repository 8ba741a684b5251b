"""The near-exact ``"cover"`` FPS backend (greedy cover, then exact FPS; issue 16) against exact FPS.

References: exact FPS by the numpy loop (pick by pick, ``np.argmax``) and, for the coverage (the largest
distance from any input point to the sample), scipy's KD-tree; the clouds are a depth camera's view of a slanted
table with a box, back-projected by the module's numpy path, a uniform volume and degenerate inputs.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba", reason="the cover backend is compiled (extra 'pointcloud')")

from scipy.spatial import cKDTree  # noqa: E402

from unidex_core.pointcloud import backproject, farthest_point_indices, farthest_point_sample  # noqa: E402
from unidex_core.pointcloud._cover import cover_around, cover_indices, cover_sample  # noqa: E402


def _coverage(xyz, idx):
    return float(cKDTree(xyz[idx]).query(xyz)[0].max())


def _camera_cloud(seed, w=320, h=240):
    """A depth camera's cloud (camera frame): a slanted table, a box standing on it, 1 mm depth noise."""
    rng = np.random.default_rng(seed)
    K = np.array([[280.0, 0, (w - 1) / 2], [0, 280.0, (h - 1) / 2], [0, 0, 1]])
    v, u = np.mgrid[0:h, 0:w]
    ray_y = (v - K[1, 2]) / K[1, 1]
    depth = np.where(ray_y > -0.2, 0.9 / np.maximum(ray_y + 0.8, 0.3), 1.4).astype(np.float32)
    box = (abs(u - 200 - 10 * seed) < 30) & (abs(v - 150) < 25)
    depth[box] = 0.55 + 0.0005 * (u[box] - 200)
    depth += rng.normal(0, 0.001, depth.shape).astype(np.float32)
    rgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    return backproject(depth, rgb, K)[:, :3].astype(np.float32)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cover_covers_like_exact_fps_on_a_camera_cloud(seed):
    xyz = _camera_cloud(seed)
    n = 3000
    exact = farthest_point_indices(xyz, n, backend="numpy")
    idx, R = cover_indices(xyz, n)
    assert idx.shape == (n,) and idx.dtype == np.int64 and len(np.unique(idx)) == n
    assert idx.min() >= 0 and idx.max() < len(xyz)
    ce, cc = _coverage(xyz, exact), _coverage(xyz, idx)
    assert cc <= 1.03 * ce, (cc, ce)  # the criterion is 5 %; measured 1.00-1.01x
    # every point was within R of the cover alone; the exact continuation only brings the sample nearer
    assert cc <= R * (1 + 1e-6)
    np.testing.assert_array_equal(idx, cover_indices(xyz, n)[0])  # deterministic


def test_cover_on_a_volume_and_small_samples():
    """No surface (points stacked along z in every column): the count law differs, the result does not."""
    rng = np.random.default_rng(5)
    xyz = rng.uniform(-1, 1, (20000, 3)).astype(np.float32)
    for n in (1, 7, 500):
        idx = farthest_point_indices(xyz, n, backend="cover")
        assert len(np.unique(idx)) == n
        if n == 500:
            ce = _coverage(xyz, farthest_point_indices(xyz, n, backend="numpy"))
            assert _coverage(xyz, idx) <= 1.05 * ce


def test_cover_on_degenerate_clouds():
    xyz = np.zeros((1000, 3), np.float32)
    xyz[:10] = np.arange(30).reshape(10, 3)  # 11 distinct positions, 990 coincident points
    idx, R = cover_indices(xyz, 50)
    assert len(np.unique(idx)) == 50 and _coverage(xyz, idx) == 0.0  # every position sampled, as FPS does
    # two far clusters of coincident points: the radius shrinks until the grid would outgrow the cloud, then
    # the last cover stands and FPS adds the rest (no memory blow-up)
    far = np.zeros((3000, 3), np.float32)
    far[1500:] = 1000.0
    far[:3] += np.float32(1e-3) * np.arange(9, dtype=np.float32).reshape(3, 3)
    idx, R = cover_indices(far, 40)
    assert len(np.unique(idx)) == 40 and _coverage(far, idx) == 0.0
    # a flat line: zero extent in two axes
    line = np.zeros((5000, 3), np.float32)
    line[:, 0] = np.linspace(0, 1, 5000)
    idx, _ = cover_indices(line, 100)
    assert _coverage(line, idx) <= 1.05 * _coverage(line, farthest_point_indices(line, 100, backend="numpy"))


def test_cover_backend_through_farthest_point_sample():
    xyz = _camera_cloud(0)
    pts = np.concatenate([xyz, np.ones_like(xyz)], 1)
    out, real = farthest_point_sample(pts, 800, backend="cover")
    assert out.shape == (800, 6) and real == 800
    out, real = farthest_point_sample(pts[:300], 800, backend="cover")  # fewer points than asked: all, repeated
    assert real == 300 and out.shape == (800, 6)
    with pytest.raises(ValueError, match="need 1 <= n"):
        cover_indices(xyz[:10], 10)


@pytest.mark.parametrize("seed", [0, 2])
def test_cover_sample_distances_owners_and_prefixes_against_a_kd_tree(seed):
    """What the shared scene sample relies on, each checked against scipy's KD-tree: every point's owner is its
    nearest pick, each pick's distance is its distance to the picks before it (the cover's radius as a lower
    bound for the cover samples), and a prefix reaching into the exact part covers within the next pick's
    distance."""
    xyz = _camera_cloud(seed)
    n = 3000
    cs = cover_sample(xyz, n)
    idx = cs.indices
    assert idx.shape == (n,) and len(np.unique(idx)) == n
    assert 0.45 * n <= cs.n_cover <= 0.7 * n  # SCENE_ACCEPT
    picks = xyz[idx]
    dist, nearest = cKDTree(picks).query(xyz)
    own_d = np.linalg.norm(xyz - picks[cs.owner], axis=1)
    np.testing.assert_allclose(own_d, dist, atol=1e-6)  # the owner is a nearest pick (ties aside)
    assert (cs.owner[idx] == np.arange(n)).all()  # a pick owns itself
    R2 = np.float32(cs.radius) ** 2
    assert (cs.d2[:cs.n_cover] == R2).all()
    for k in range(1, n):  # the distance of pick k to the picks before it
        before = cKDTree(picks[:k]).query(picks[k])[0] if k % 97 == 0 or k == cs.n_cover else None
        if before is None:
            continue
        if k < cs.n_cover:
            assert before ** 2 >= R2 * (1 - 1e-5)
        else:
            assert before ** 2 == pytest.approx(float(cs.d2[k]), rel=1e-4)
    assert (np.diff(cs.d2[cs.n_cover:]) <= 0).all()
    for k in (cs.n_cover, (cs.n_cover + n) // 2, n - 1):
        cov = cKDTree(picks[:k]).query(xyz)[0].max()
        assert cov <= np.sqrt(cs.d2[k]) * (1 + 1e-5)
    # as spread as exact FPS (the larger exact part covers at least as well as cover_indices)
    assert _coverage(xyz, idx) <= 1.03 * _coverage(xyz, farthest_point_indices(xyz, n, backend="numpy"))


def test_cover_sample_of_coincident_points():
    xyz = np.zeros((1000, 3), np.float32)
    xyz[:10] = np.arange(30).reshape(10, 3)  # 11 distinct positions: no cover reaches the accepted share
    cs = cover_sample(xyz, 50)
    assert len(np.unique(cs.indices)) == 50 and cs.n_cover <= 11 and _coverage(xyz, cs.indices) == 0.0
    picks = xyz[cs.indices]
    np.testing.assert_allclose(np.linalg.norm(xyz - picks[cs.owner], axis=1), cKDTree(picks).query(xyz)[0])


def test_cover_around_fixed_samples_against_a_kd_tree():
    """The cover of one hand's open points beside the scene picks it keeps: exactly k picks, every point within
    the radius of them or of the fixed samples, the cover's samples at least the radius from those and from one
    another, then exact FPS picks (each the farthest point at its turn, checked by brute force)."""
    xyz = _camera_cloud(1)
    rng = np.random.default_rng(3)
    cand = xyz[(xyz[:, 0] > -0.1) & (xyz[:, 0] < 0.25)]
    fixed = xyz[(xyz[:, 0] > 0.2) & (xyz[:, 0] < 0.35)][rng.permutation(4000)[:300]]
    radius = 0.03
    _, m = cover_around(cand, fixed, radius, None)  # the count alone
    assert m > 20
    idx, m2 = cover_around(cand, fixed, radius, m + 40)
    assert m2 == m and idx.shape == (m + 40,) and len(np.unique(idx)) == m + 40
    picks = cand[idx]
    allp = np.concatenate([fixed, picks[:m]])
    assert cKDTree(allp).query(cand)[0].max() <= radius  # the cover covers
    assert cKDTree(fixed).query(picks[:m])[0].min() >= radius * (1 - 1e-6)
    pair = cKDTree(picks[:m]).query(picks[:m], k=2)[0][:, 1]
    assert pair.min() >= radius * (1 - 1e-6)
    ref = np.concatenate([fixed, picks[:m]])
    for t in range(m, m + 40):  # the FPS picks: each the farthest candidate from everything before it
        d = cKDTree(ref).query(cand)[0]
        assert d[idx[t]] == pytest.approx(d.max(), rel=1e-5)
        ref = np.concatenate([ref, picks[t:t + 1]])
    assert cover_around(cand, fixed, radius, m - 1) == (None, m)  # the cover alone needs more
    assert cover_around(cand[:0], fixed, radius, 10)[0].shape == (0,)
