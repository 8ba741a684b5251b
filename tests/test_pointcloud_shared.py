"""The shared-scene point clouds (one scene sample per frame, each hand adding its own) against exact FPS.

References: exact FPS of each hand's merged cloud (the numpy loop's picks, through the grid kernel)
and scipy's KD-tree for the coverage (largest distance from any point of the merged cloud to the
sample); a conversion of one hand alone against the same hand converted beside others.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

pytest.importorskip("numba", reason="the shared sampling needs the compiled kernels (extra 'pointcloud')")
pytest.importorskip("pyarrow")
pytest.importorskip("torch")

from scipy.spatial import cKDTree  # noqa: E402

from unidex_core.pointcloud import _kernels, align_frame, points_from_aligned  # noqa: E402
from unidex_core.pointcloud.render import render_depth  # noqa: E402
from unidex_core.pointcloud.shared import ContinuationHint, hand_cloud, sample_scene  # noqa: E402


def _frame(seed=0, w=320, h=240, robot_shift=(0.0, 0.0), robot_scale=1.0):
    """A table plane, a box and a 'human hand' blob to remove; a robot box elsewhere in front of the table
    (moved by ``robot_shift`` metres in camera x and y, ``robot_scale`` times its size)."""
    rng = np.random.default_rng(seed)
    K = np.array([[280.0, 0, (w - 1) / 2], [0, 280.0, (h - 1) / 2], [0, 0, 1]])
    v, u = np.mgrid[0:h, 0:w]
    ray_y = (v - K[1, 2]) / K[1, 1]
    depth = np.where(ray_y > -0.2, 0.9 / np.maximum(ray_y + 0.8, 0.3), 1.4).astype(np.float32)  # slanted table
    box = (abs(u - 200) < 30) & (abs(v - 150) < 25)
    depth[box] = 0.55 + 0.0005 * (u[box] - 200)
    depth += rng.normal(0, 0.001, depth.shape).astype(np.float32)
    human = ((u - 110) ** 2 / 900 + (v - 140) ** 2 / 500) < 1
    depth[human] = 0.45
    rgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    # the robot: a small closed box (12 triangles) where the human hand was, a bit larger than it
    c = np.array([(110 - K[0, 2]) / K[0, 0] * 0.47 + robot_shift[0], (140 - K[1, 2]) / K[1, 1] * 0.47
                  + robot_shift[1], 0.47])
    s = np.array([0.07, 0.045, 0.03]) * robot_scale
    corners = c + s * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) / 2
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    rd = render_depth(corners, faces, K, (w, h))
    return depth, rgb, K, human, rd


def _coverage(sample, cloud):
    d, _ = cKDTree(sample[:, :3]).query(cloud[:, :3])
    return float(d.max())


@pytest.mark.parametrize("seed", [0, 1])
def test_shared_cloud_covers_like_exact_fps(seed):
    depth, rgb, K, human, rd = _frame(seed)
    n, box = 2000, ((-1.0, -0.8, 0.2), (1.0, 0.8, 1.3))
    aligned = align_frame(depth, rgb, K, human_mask=human, robot_depth=rd)
    exact = points_from_aligned(aligned, K, box=box, n_points=n)
    merged = _kernels.backproject_crop(aligned["depth"], aligned["rgb"], K, 1.15, 1, box)
    got = hand_cloud(sample_scene(depth, rgb, K, human_mask=human, box=box, n_points=n), rd)
    assert got.shape == (n, 6) and got.dtype == np.float32
    assert len(np.unique(got, axis=0)) == n  # N distinct points of the merged cloud
    assert (cKDTree(merged[:, :3]).query(got[:, :3])[0] < 1e-6).all()
    robot = (got[:, 3:] == 0).all(1)
    assert robot.sum() > 20 and (aligned["robot_mask"].sum() > 0)
    # the criterion of benchmarks/convert.py: coverage within 5 % of exact FPS
    assert _coverage(got, merged) <= 1.05 * _coverage(exact, merged)
    # no human pixel survives: every point lies on the merged (human-free) cloud, checked above; and the
    # robot's share matches exact FPS's within a few points per hundred
    assert abs(robot.sum() - (exact[:, 3:] == 0).all(1).sum()) <= 0.05 * n


def test_a_warm_start_over_a_clip_covers_like_a_cold_start_and_exact_fps():
    """The robot moves a little from frame to frame; with a ContinuationHint most frames keep the count they start
    from, and every frame still covers its merged cloud within 5 % of exact FPS (and within 2 % of a cold start)."""
    n, box = 4000, ((-1.0, -0.8, 0.2), (1.0, 0.8, 1.3))
    hint = ContinuationHint()
    for t in range(8):
        depth, rgb, K, human, rd = _frame(3, robot_shift=(0.002 * t, -0.001 * t), robot_scale=2.0)
        aligned = align_frame(depth, rgb, K, human_mask=human, robot_depth=rd)
        merged = _kernels.backproject_crop(aligned["depth"], aligned["rgb"], K, 1.15, 1, box)
        scene = sample_scene(depth, rgb, K, human_mask=human, box=box, n_points=n)
        warm = hand_cloud(scene, rd, hint=hint)
        cold = hand_cloud(scene, rd)
        exact = points_from_aligned(aligned, K, box=box, n_points=n)
        assert warm.shape == (n, 6) and len(np.unique(warm, axis=0)) == n
        assert (cKDTree(merged[:, :3]).query(warm[:, :3])[0] < 1e-6).all()  # points of the merged cloud
        assert _coverage(warm, merged) <= 1.05 * _coverage(exact, merged)
        assert _coverage(warm, merged) <= 1.02 * _coverage(cold, merged)
    assert hint.tried == 7  # every frame after the first starts from the last one's count
    assert hint.kept >= 5, hint.kept


def test_a_warm_start_far_off_is_corrected():
    depth, rgb, K, human, rd = _frame(4)
    n, box = 2000, ((-1.0, -0.8, 0.2), (1.0, 0.8, 1.3))
    aligned = align_frame(depth, rgb, K, human_mask=human, robot_depth=rd)
    merged = _kernels.backproject_crop(aligned["depth"], aligned["rgb"], K, 1.15, 1, box)
    exact = points_from_aligned(aligned, K, box=box, n_points=n)
    scene = sample_scene(depth, rgb, K, human_mask=human, box=box, n_points=n)
    hint = ContinuationHint(picks=n // 2)  # far more than the robot needs
    got = hand_cloud(scene, rd, hint=hint)
    assert (hint.tried, hint.kept) == (1, 0) and 0 < hint.picks < n // 4
    assert len(np.unique(got, axis=0)) == n
    assert _coverage(got, merged) <= 1.05 * _coverage(exact, merged)
    assert _coverage(got, merged) <= 1.02 * _coverage(hand_cloud(scene, rd), merged)


def test_the_open_points_kernel_selects_what_the_numpy_expression_selects():
    """The compiled selection of hand_cloud's open points against the same selection written in numpy."""
    from unidex_core.pointcloud._kernels import open_points

    depth, rgb, K, human, rd = _frame(6, robot_scale=2.0)
    n, box = 1500, ((-1.0, -0.8, 0.2), (1.0, 0.8, 1.3))
    scene = sample_scene(depth, rgb, K, human_mask=human, box=box, n_points=n)
    wins, bb, _ = _kernels.robot_wins(rd, scene.depth)
    kept = ~wins.ravel()[scene.pixels]
    rank = np.full(len(scene.points), -1, np.int32)
    rank[kept] = np.arange(kept.sum(), dtype=np.int32)
    robot = np.random.default_rng(0).random((50, 6)).astype(np.float32) * 0.2 + 0.4
    v0, v1, u0, u1 = max(bb[0] - 20, 0), min(bb[1] + 20, 239), max(bb[2] - 20, 0), min(bb[3] + 20, 319)
    pv, pu = np.divmod(scene.cloud_pixels, 320)
    inwin = (pv >= v0) & (pv <= v1) & (pu >= u0) & (pu <= u1) & ~wins.ravel()[scene.cloud_pixels]
    r = rank[scene.owner]
    for n_chosen, margin in ((int(kept.sum()) - 100, 0.02), (0, 0.02), (300, 0.0)):
        hidden = inwin & (r < 0)
        ref = np.concatenate([scene.cloud[hidden, :3], robot[:, :3]]).astype(np.float64)
        lo, hi = ref.min(0) - margin, ref.max(0) + margin
        inbox = ((scene.cloud[:, :3] >= lo) & (scene.cloud[:, :3] <= hi)).all(1)
        tail = inwin & (r >= n_chosen) & inbox & (n_chosen > 0)
        want = np.concatenate([scene.cloud[hidden | tail], robot])
        got = open_points(scene.cloud, scene.cloud_pixels, scene.owner, rank, n_chosen, wins, (v0, v1, u0, u1),
                          robot, margin)
        np.testing.assert_array_equal(got, want)


def test_without_a_robot_the_shared_cloud_is_the_scene_sample_and_covers_like_exact_fps():
    depth, rgb, K, human, _ = _frame(2)
    n, box = 1500, ((-1.0, -0.8, 0.2), (1.0, 0.8, 1.3))
    aligned = align_frame(depth, rgb, K, human_mask=human)
    merged = _kernels.backproject_crop(aligned["depth"], aligned["rgb"], K, 1.15, 1, box)
    exact = points_from_aligned(aligned, K, box=box, n_points=n)
    scene = sample_scene(depth, rgb, K, human_mask=human, box=box, n_points=n)
    got = hand_cloud(scene, None)
    np.testing.assert_array_equal(got, scene.points)  # nothing to change: the scene's picks
    assert len(np.unique(got, axis=0)) == n and (cKDTree(merged[:, :3]).query(got[:, :3])[0] < 1e-6).all()
    assert _coverage(got, merged) <= 1.03 * _coverage(exact, merged)


def test_a_robot_that_needs_more_picks_than_the_exact_part_is_sampled_on_its_own():
    """When a hand would keep fewer scene picks than the cover took, a prefix of the scene picks would not cover:
    its merged cloud is sampled on its own. (A robot hides the cover picks behind it, so on real frames the
    exact part is rarely too short; here the robot stands before the background that the depth cut removes, so it
    hides no scene pick, and the scene sample is declared all cover.)"""
    import dataclasses

    depth, rgb, K, human, rd = _frame(5, robot_scale=3.0, robot_shift=(0.0, -0.2))
    n, box = 2000, ((-1.0, -0.8, 0.2), (1.0, 0.8, 1.3))
    aligned = align_frame(depth, rgb, K, human_mask=human, robot_depth=rd)
    merged = _kernels.backproject_crop(aligned["depth"], aligned["rgb"], K, 1.15, 1, box)
    exact = points_from_aligned(aligned, K, box=box, n_points=n)
    scene = sample_scene(depth, rgb, K, human_mask=human, box=box, n_points=n)
    assert 0 < scene.n_cover < n
    hint = ContinuationHint()
    got = hand_cloud(dataclasses.replace(scene, n_cover=n), rd, hint=hint)
    assert hint.picks is None  # nothing to carry to the next frame
    shared = hand_cloud(scene, rd)
    assert not np.array_equal(np.sort(got, axis=0), np.sort(shared, axis=0))  # another path ran
    assert len(np.unique(got, axis=0)) == n and (cKDTree(merged[:, :3]).query(got[:, :3])[0] < 1e-6).all()
    assert _coverage(got, merged) <= 1.05 * _coverage(exact, merged)
    robot = (got[:, 3:] == 0).all(1)
    assert abs(robot.sum() - (exact[:, 3:] == 0).all(1).sum()) <= 0.05 * n


def test_a_hand_converted_beside_others_equals_it_converted_alone(tmp_path, installed):
    """One pass for several hands shares the scene sample; each hand's episode is what it would be alone."""
    from convert_support import write_synthetic_h2o
    from unidex_core.exchange import LocalDataset
    from unidex_core.pipeline import ConvertConfig, EpisodeOptions, convert

    src = write_synthetic_h2o(tmp_path / "in", sequences=1, frames=6, size=(128, 96), two_hands=True)
    opts = EpisodeOptions(points=512, fps="shared")  # alone, "auto" would take exact FPS
    convert(ConvertConfig(source="h2o", hands=("inspire", "shadow"), input=str(src), output=str(tmp_path / "both"),
                          episode=opts))
    convert(ConvertConfig(source="h2o", hands=("shadow",), input=str(src), output=str(tmp_path / "one"),
                          episode=opts))
    both, one = LocalDataset(tmp_path / "both"), LocalDataset(tmp_path / "one")
    assert both.num_episodes == 2 and one.num_episodes == 1
    key = next(k for k in both.keys if k.endswith("/shadow"))
    a, b = both.episode_by_key(key), one.episode_by_key(key)
    for k in ("observation.pointcloud", "observation.state", "action"):
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]), err_msg=k)


def test_a_hand_in_a_job_of_its_own_is_sampled_as_beside_the_others(tmp_path, installed, monkeypatch):
    """--resume runs the hands of a clip that a kill left unconverted in a job of their own: with --fps auto
    their clouds must still be sampled as in the uninterrupted run (the conversion's hands decide, not the job's)."""
    from convert_support import assert_same_datasets, write_synthetic_h2o
    from unidex_core.pipeline import ConvertConfig, EpisodeOptions, convert

    convert_module = importlib.import_module("unidex_core.pipeline.convert")  # the module, not the function
    src = write_synthetic_h2o(tmp_path / "in", sequences=1, frames=6, size=(128, 96), two_hands=True)
    cfg = dict(source="h2o", hands=("inspire", "shadow"), input=str(src), episode=EpisodeOptions(points=512))
    convert(ConvertConfig(**cfg, output=str(tmp_path / "together")))
    monkeypatch.setattr(convert_module, "plan_jobs", lambda tasks: [[t] for t in tasks])
    convert(ConvertConfig(**cfg, output=str(tmp_path / "apart")))
    assert_same_datasets(tmp_path / "together", tmp_path / "apart")


def test_auto_sampling_is_shared_for_several_hands_and_cover_for_one():
    from unidex_core.pipeline.convert import _job_sampling
    from unidex_core.pipeline.episode import EpisodeOptions

    assert _job_sampling(EpisodeOptions(), 1) == "cover"
    assert _job_sampling(EpisodeOptions(fps="cover"), 8) == "cover"
    assert _job_sampling(EpisodeOptions(), 8) == "shared"
    assert _job_sampling(EpisodeOptions(fps="shared"), 1) == "shared"
    assert _job_sampling(EpisodeOptions(fps="exact"), 8) == "exact"


def test_a_scene_smaller_than_the_sample_and_a_prefix_without_a_radius():
    """Fewer scene points than N (every point a pick, exact FPS, the first at an infinite distance), a robot
    hiding most of them: the hand gets every merged point. A prefix with no finite radius to cover at (here the
    picks' distances made infinite, as an exact sample's first pick alone would be) takes the hand's own cloud
    instead of failing."""
    import dataclasses

    depth, rgb, K, human, rd = _frame(7, w=40, h=30, robot_scale=9.5)
    n, box = 2000, ((-1.0, -0.8, 0.2), (1.0, 0.8, 1.3))
    aligned = align_frame(depth, rgb, K, human_mask=human, robot_depth=rd)
    merged = _kernels.backproject_crop(aligned["depth"], aligned["rgb"], K, 1.15, 1, box)
    scene = sample_scene(depth, rgb, K, human_mask=human, box=box, n_points=n)
    assert len(scene.points) < n and scene.n_cover == 0 and np.isinf(scene.d2[0])
    for sc in (scene, dataclasses.replace(scene, d2=np.full_like(scene.d2, np.inf))):
        got, real = hand_cloud(sc, rd, return_count=True, hint=ContinuationHint())
        assert got.shape == (n, 6) and real == len(merged)  # every merged point, then repeated
        assert (cKDTree(merged[:, :3]).query(got[:, :3])[0] < 1e-6).all()
        assert len(np.unique(got[:real], axis=0)) == real
