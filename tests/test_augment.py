"""``unidex augment`` (DemoGen-style spatial augmentation) on synthetic table-box-grasp scenes.

The scenes (:mod:`unidex_core.testing.scene_data`) are made like ``convert`` makes clouds: a ray-cast table and
box, the posed robot hand rendered and z-merged, back-projected, farthest-point sampled. Every expectation comes
from the scene's own geometry, not from the augmentation code: the box's true position per frame (which source
points are box points), the table axes written out by hand (world z up, the first camera's x-axis projected),
the smoothstep ramp written out, forward kinematics of the scene's joints and wrist for the fingertips and the
moved hand's mesh (exact point-to-mesh distances with trimesh), and the action rule of docs/dataset.md.
"""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_lerobot_compat import run_lerobot_checks  # noqa: E402

HAND = "inspire"
TRANSLATE = (0.03, 0.06, -0.04, 0.04)
COPIES = 2
SEED = 3
FRAMES = 10
POINTS = 1536
FOREARM = 60  # points of a forearm hovering behind the wrist: not an object, never moved


def smooth(u):
    u = np.clip(u, 0.0, 1.0)
    return 3 * u ** 2 - 2 * u ** 3


def pose9(p):
    """FAAS 9-D pose -> 4x4, written out (Gram-Schmidt of the two stored columns)."""
    p = np.asarray(p, float)
    x = p[:3] / np.linalg.norm(p[:3])
    y = p[3:6] - (p[3:6] @ x) * x
    y /= np.linalg.norm(y)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, np.cross(x, y), p[6:9]
    return T


def world_points(cloud, T_world_camera):
    return cloud[:, :3].astype(float) @ T_world_camera[:3, :3].T + T_world_camera[:3, 3]


@pytest.fixture(scope="module")
def hands_registry():
    from unidex_core import registry

    return registry.build_registry(discover=True)


@pytest.fixture
def reg(hands_registry):
    from unidex_core import registry

    prev = registry.set_registry(hands_registry)
    yield hands_registry
    registry.set_registry(prev)


@pytest.fixture(scope="module")
def run(tmp_path_factory, hands_registry):
    """Two scene episodes, augmented with K = 2 copies each."""
    from unidex_core import registry
    from unidex_core.augment import AugmentOptions, augment_dataset
    from unidex_core.exchange import load_dataset
    from unidex_core.testing.scene_data import write_scene_dataset

    tmp = tmp_path_factory.mktemp("augment")
    prev = registry.set_registry(hands_registry)
    try:
        spec = hands_registry.hands.get(HAND)
        src, truths = write_scene_dataset(tmp / "src", spec, episodes=2, frames=FRAMES, points=POINTS, forearm=FOREARM)
        summary = augment_dataset(AugmentOptions(str(src), str(tmp / "out"), TRANSLATE, COPIES, seed=SEED))
    finally:
        registry.set_registry(prev)
    return types.SimpleNamespace(tmp=tmp, spec=spec, src=load_dataset(src), out=load_dataset(tmp / "out"),
                                 truths=truths, summary=summary)


def _records(run):
    return run.out.unidex["augmentation"]["episodes"]


def _box_points(cloud_world, truth, t, min_height=1.5e-3):
    """Source points on the box at frame ``t`` (its lowest 1.5 mm are indistinguishable from the table)."""
    c, s = truth.box_centre[t], truth.box_size
    inside = ((cloud_world >= c - s / 2 - 1e-3) & (cloud_world <= c + s / 2 + 1e-3)).all(axis=1)
    return inside & (cloud_world[:, 2] > min_height), inside


def _moved_hand_mesh(spec, truth, t, d_world, s_t, T_world_camera):
    import trimesh

    from unidex_core.kinematics.meshes import posed_vertices
    from unidex_core.kinematics.numpy_fk import link_poses_numpy
    from unidex_core.pipeline.episode import wrist_link_in_base

    info = spec.urdf_info("right")
    poses = link_poses_numpy(info, {n: truth.q[k:k + 1] for k, n in enumerate(info.actuated_joints)}, 1)
    T_world_wrist = truth.T_world_wrist[t].copy()
    T_world_wrist[:3, 3] += s_t * d_world
    T_camera_base = np.linalg.inv(T_world_camera) @ T_world_wrist @ np.linalg.inv(wrist_link_in_base(spec, "right"))
    verts, faces = posed_vertices(spec, "right", {k: T_camera_base @ v[0] for k, v in poses.items()})
    return trimesh.Trimesh(verts, faces, process=False)


def _table_axes(T_wc0):
    x = T_wc0[:3, 0].copy()
    x[2] = 0.0
    x /= np.linalg.norm(x)
    return x, np.cross([0.0, 0.0, 1.0], x)


# --- the point clouds ----------------------------------------------------------------------------------------------
def test_objects_move_by_exactly_the_offset_and_nothing_else_does(run):
    from scipy.spatial import cKDTree

    moved_total = box_total = kept_total = scene_total = 0
    for rec in _records(run):
        k, i = rec["source_episode"], rec["episode_index"]
        truth = run.truths[k]
        a, b = run.src.episode(k), run.out.episode(i)
        X, Y = _table_axes(truth.T_world_camera[0])
        d = rec["offset_m"][0] * X + rec["offset_m"][1] * Y
        assert np.allclose(rec["offset_world_m"], d, atol=2e-4)  # the fitted table's axes vs the true ones
        d = np.asarray(rec["offset_world_m"])
        c = rec["contact_frame"]
        for t in range(FRAMES):
            T_world_camera = truth.T_world_camera[t]
            P, Q = a["observation.pointcloud"][t], b["observation.pointcloud"][t]
            assert Q.shape == (POINTS, 6)
            box, inside = _box_points(world_points(P, T_world_camera), truth, t)
            src_rows = {r.tobytes() for r in P}
            unchanged = np.array([r.tobytes() in src_rows for r in Q])
            out_rows = {r.tobytes() for r in Q}
            arm_kept = sum(r.tobytes() in out_rows for r in P[-FOREARM:])
            assert arm_kept >= 0.9 * FOREARM, (i, t, arm_kept)  # the forearm stays (a few fall behind the hand)
            # no box point stays where it was; every unchanged point is a scene point off the box
            box_rows = {r.tobytes() for r in P[box]}
            assert not any(r.tobytes() in box_rows for r in Q[unchanged])
            # moved points: a source box point + the offset in this frame's camera, colour kept
            d_cam = T_world_camera[:3, :3].T @ d
            moved_src = P[inside].astype(float)
            moved_src[:, :3] += d_cam
            dist, j = cKDTree(moved_src[:, :3]).query(Q[:, :3].astype(float))
            moved = (dist < 2e-6) & (np.abs(moved_src[j, 3:] - Q[:, 3:]) < 1e-7).all(axis=1) & ~unchanged
            # everything else is the re-rendered hand: black, on the moved hand's surface
            rest = ~unchanged & ~moved
            assert (Q[rest, 3:] == 0).all()
            if not rest.any() or t % 2:  # the exact mesh distance on every other frame (trimesh is slow)
                continue
            s_t = float(smooth(t / c))
            mesh = _moved_hand_mesh(run.spec, truth, t, d, s_t, T_world_camera)
            _, dist_mesh, _ = mesh.nearest.on_surface(Q[rest, :3].astype(float))
            assert dist_mesh.max() < 1e-3, (i, t, dist_mesh.max())
            moved_total += int(moved.sum())
            box_total += int(box.sum())
            black = (P[:, 3:] == 0).all(axis=1)
            kept_total += int(unchanged.sum())
            scene_total += int((~black & ~inside).sum())
    # most box points survive (a few touch the hand or fall behind it) and most scene points are kept
    assert moved_total >= 0.8 * box_total, (moved_total, box_total)
    assert kept_total >= 0.8 * scene_total, (kept_total, scene_total)


# --- the trajectory -------------------------------------------------------------------------------------------------
def _fingertips_world(spec, truth):
    from unidex_core.kinematics.numpy_fk import link_poses_numpy
    from unidex_core.pipeline.episode import wrist_link_in_base

    info = spec.urdf_info("right")
    poses = link_poses_numpy(info, {n: truth.q[k:k + 1] for k, n in enumerate(info.actuated_joints)}, 1)
    tips = np.stack([poses[lk][0, :3, 3] for lk in spec.side("right").fingertip_links])
    T_w_base = truth.T_world_wrist @ np.linalg.inv(wrist_link_in_base(spec, "right"))
    return np.einsum("tij,fj->tfi", T_w_base[:, :3, :3], tips) + T_w_base[:, None, :3, 3]


def test_contact_frame_is_the_first_fingertip_within_2cm_of_the_object(run):
    from scipy.spatial import cKDTree

    for k, truth in enumerate(run.truths):
        a = run.src.episode(k)
        tips = _fingertips_world(run.spec, truth)
        first = None
        for t in range(FRAMES):
            W = world_points(a["observation.pointcloud"][t], truth.T_world_camera[t])
            box, _ = _box_points(W, truth, t)
            if cKDTree(W[box]).query(tips[t])[0].min() < 0.02:
                first = t
                break
        assert first is not None and 0 < first < FRAMES - 1
        for rec in _records(run):
            if rec["source_episode"] == k:
                assert rec["contact_frame"] == first


def test_trajectory_ramps_before_contact_and_moves_rigidly_with_the_object_after(run):
    from unidex_core import faas

    W = faas.WRIST["right"]
    for rec in _records(run):
        k, i = rec["source_episode"], rec["episode_index"]
        truth = run.truths[k]
        a, b = run.src.episode(k), run.out.episode(i)
        d = np.asarray(rec["offset_world_m"])
        c = rec["contact_frame"]
        T_world_camera = np.stack([pose9(p) for p in b["observation.T_world_camera"]])
        assert np.array_equal(a["observation.T_world_camera"], b["observation.T_world_camera"])
        wrist_new = np.stack([T_world_camera[t] @ pose9(b["observation.state"][t, W]) for t in range(FRAMES)])
        wrist_old = truth.T_world_wrist
        # starts where the original starts
        assert np.allclose(b["observation.state"][0], a["observation.state"][0], atol=1e-6)
        for t in range(FRAMES):
            s_t = smooth(t / c)  # 1 from the contact frame on
            assert np.allclose(wrist_new[t][:3, 3], wrist_old[t][:3, 3] + s_t * d, atol=2e-5), (i, t)
            assert np.allclose(wrist_new[t][:3, :3], wrist_old[t][:3, :3], atol=2e-5)
            if t >= c:  # hand-object relative pose unchanged: the box moved by d, the wrist too
                T_box_old, T_box_new = np.eye(4), np.eye(4)
                T_box_old[:3, 3] = truth.box_centre[t]
                T_box_new[:3, 3] = truth.box_centre[t] + d
                assert np.allclose(np.linalg.inv(T_box_new) @ wrist_new[t], np.linalg.inv(T_box_old) @ wrist_old[t],
                                   atol=2e-5)
        # continuous: no step larger than the original's plus the ramp's steepest slope (1.5 |d| / c)
        step_new = np.linalg.norm(np.diff(wrist_new[:, :3, 3], axis=0), axis=1)
        step_old = np.linalg.norm(np.diff(wrist_old[:, :3, 3], axis=0), axis=1)
        assert step_new.max() <= step_old.max() + 1.5 * np.linalg.norm(d) / c + 1e-5
        assert np.all(step_new <= step_old + 1.5 * np.linalg.norm(d) / c + 1e-5)
        # joints and mask unchanged
        right = faas.JOINTS["right"]
        assert np.array_equal(b["observation.state"][:, right], a["observation.state"][:, right])
        assert np.array_equal(b["observation.faas_mask"], a["observation.faas_mask"])
        # action (docs/dataset.md): the next frame's state, wrist T_world_wrist (the last frame: its own)
        for t in range(FRAMES):
            n = min(t + 1, FRAMES - 1)
            assert np.allclose(pose9(b["action"][t, W]), wrist_new[n], atol=2e-5)
            assert np.array_equal(b["action"][t, faas.JOINTS["right"]], b["observation.state"][n, faas.JOINTS["right"]])


# --- the dataset ---------------------------------------------------------------------------------------------------
def test_counts_episode_metadata_and_flags(run):
    src, out = run.src, run.out
    assert out.validate() == []
    assert out.num_episodes == src.num_episodes * COPIES
    assert out.info["features"] == src.info["features"]
    assert out.fps == src.fps and out.info["robot_type"] == src.info["robot_type"]
    src_keys = {i: k for k, i in src.keys.items()}
    aug = out.unidex["augmentation"]
    assert aug["copies"] == COPIES and aug["seed"] == SEED and aug["translate_m"] == list(TRANSLATE)
    assert aug["source_episodes"] == src.num_episodes and aug["images"] is None  # no image feature here
    assert out.unidex["hands"] == [HAND] and out.unidex["frames"]["state"] == "camera"
    recs = aug["episodes"]
    assert [r["episode_index"] for r in recs] == list(range(out.num_episodes))
    for r in recs:
        k, c = divmod(r["episode_index"], COPIES)
        assert (r["source_episode"], r["copy"]) == (k, c)
        assert r["source_key"] == src_keys[k] and r["key"] == f"{src_keys[k]}/aug{c:03d}"
        assert out.keys[r["key"]] == r["episode_index"]
        assert out.episodes[r["episode_index"]]["length"] == src.episodes[k]["length"]
        assert out.episode_task(r["episode_index"]) == src.episode_task(k)
        assert TRANSLATE[0] <= r["offset_m"][0] <= TRANSLATE[1] and TRANSLATE[2] <= r["offset_m"][1] <= TRANSLATE[3]
        assert r["object_points"] == "clusters" and r["images_augmented"] is None and r["action"] == "next-frame"
        assert abs(r["table"]["normal_world"][2] - 1.0) < 1e-6
    offsets = np.array([r["offset_m"] for r in recs])
    assert len({tuple(o) for o in offsets.tolist()}) == len(offsets)  # one draw per copy
    # residuals and convergence are the source's
    for r in recs:
        a, b = src.episode(r["source_episode"]), out.episode(r["episode_index"])
        assert np.array_equal(a["retarget.converged"], b["retarget.converged"])
        assert np.array_equal(a["retarget.residual_mm"], b["retarget.residual_mm"], equal_nan=True)


def test_an_action_off_the_next_frame_rule_is_shifted_by_the_next_frames_share():
    """Actions that are not the next frame's state (e.g. commands) keep their content, shifted by s(t+1) d."""
    from unidex_core import faas
    from unidex_core.augment.trajectory import follows_next_frame_rule, shift_action

    rng = np.random.default_rng(0)
    n = 5
    action = rng.standard_normal((n, faas.DIM))
    mask = np.zeros((n, faas.DIM), bool)
    mask[:, faas.WRIST["left"]] = True
    s = np.array([0.0, 0.25, 0.5, 1.0, 1.0])
    d = np.array([0.1, -0.2, 0.0])
    assert not follows_next_frame_rule(rng.standard_normal((n, faas.DIM)), action, mask, np.tile(np.eye(4), (n, 1, 1)))
    out = shift_action(action, mask, s, d)
    expect = action.copy()
    for t in range(n):
        expect[t, 15:18] += s[min(t + 1, n - 1)] * d  # the left wrist's translation (dims 9..17, t at 15..17)
    assert np.allclose(out, expect) and np.array_equal(out[:, :9], action[:, :9])


def test_offsets_are_uniform_and_seeded():
    from unidex_core.augment import sample_offsets

    a = sample_offsets((-0.1, 0.1, 0.0, 0.05), 500, 4, seed=7)
    assert a.shape == (2000, 2)
    assert a[:, 0].min() >= -0.1 and a[:, 0].max() <= 0.1 and a[:, 1].min() >= 0 and a[:, 1].max() <= 0.05
    assert abs(a[:, 0].mean()) < 0.01 and abs(a[:, 1].mean() - 0.025) < 0.002  # uniform: mean at the centre
    assert abs(a[:, 0].std() - 0.2 / np.sqrt(12)) < 0.005  # and the uniform's std
    assert np.array_equal(a, sample_offsets((-0.1, 0.1, 0.0, 0.05), 500, 4, seed=7))
    assert not np.array_equal(a, sample_offsets((-0.1, 0.1, 0.0, 0.05), 500, 4, seed=8))


def test_the_seed_makes_the_run_deterministic(run, reg):
    from unidex_core.cli import cli
    from unidex_core.exchange import load_dataset

    out2 = run.tmp / "again"
    res = CliRunner().invoke(cli, [
        "augment", "--dataset", str(run.src.root), "--output", str(out2), "--translate", *map(str, TRANSLATE),
        "--copies", str(COPIES), "--seed", str(SEED), "--json"])
    assert res.exit_code == 0, res.output
    again = load_dataset(out2)
    assert again.unidex["augmentation"]["episodes"] == run.out.unidex["augmentation"]["episodes"]
    for i in range(run.out.num_episodes):
        e1, e2 = run.out.episode(i), again.episode(i)
        for key in e1:
            assert np.array_equal(e1[key], e2[key], equal_nan=True), key


def test_object_mask_of_the_source_replaces_the_clustering(tmp_path, reg):
    """A source mask that flags only the box's upper half: only those points move (the hook, not the clusters)."""
    from scipy.spatial import cKDTree

    from unidex_core.augment import OBJECT_MASK, AugmentOptions, augment_dataset
    from unidex_core.exchange import load_dataset
    from unidex_core.testing.scene_data import write_scene_dataset

    spec = reg.hands.get(HAND)
    src, truths = write_scene_dataset(tmp_path / "src", spec, episodes=1, frames=6, points=1024, object_mask="top")
    augment_dataset(AugmentOptions(str(src), str(tmp_path / "out"), (0.05, 0.05, 0.0, 0.0), 1))
    a, b = load_dataset(src).episode(0), load_dataset(tmp_path / "out").episode(0)
    rec = load_dataset(tmp_path / "out").unidex["augmentation"]["episodes"][0]
    assert rec["object_points"] == OBJECT_MASK
    for t in range(6):
        P, Q = a["observation.pointcloud"][t], b["observation.pointcloud"][t]
        W = world_points(P, truths[0].T_world_camera[t])
        box, _ = _box_points(W, truths[0], t)
        top = a[OBJECT_MASK][t]
        lower = box & ~top
        out_rows = {r.tobytes() for r in Q}
        kept_lower = sum(r.tobytes() in out_rows for r in P[lower])
        kept_top = sum(r.tobytes() in out_rows for r in P[top])
        assert kept_lower >= 0.8 * lower.sum() and kept_top == 0
        # the output mask marks the moved points (the source's flagged ones, shifted)
        assert b[OBJECT_MASK][t].sum() >= 0.8 * top.sum()
        d_cam = truths[0].T_world_camera[t][:3, :3].T @ np.asarray(rec["offset_world_m"])
        moved = Q[b[OBJECT_MASK][t], :3].astype(float) - d_cam
        assert cKDTree(P[top, :3].astype(float)).query(moved)[0].max() < 2e-6


def test_images_are_copied_and_flagged_not_augmented(tmp_path, reg):
    from unidex_core.cli import cli
    from unidex_core.exchange import load_dataset
    from unidex_core.testing.scene_data import IMAGE_KEY, write_scene_dataset

    spec = reg.hands.get(HAND)
    src, _ = write_scene_dataset(tmp_path / "src", spec, episodes=1, frames=5, points=768, images=32)
    res = CliRunner().invoke(cli, ["augment", "--dataset", str(src), "--output", str(tmp_path / "out"),
                                   "--translate", "0.02", "0.04", "0", "0", "--copies", "2"])
    assert res.exit_code == 0, res.output
    assert "2 episode(s) (1 x 2 copies), 10 frames" in res.output
    out = load_dataset(tmp_path / "out")
    aug = out.unidex["augmentation"]
    assert aug["images"]["augmented"] is False and aug["images"]["features"] == [IMAGE_KEY]
    assert [r["images_augmented"] for r in aug["episodes"]] == [False, False]
    ref = load_dataset(src).episode_video(0, IMAGE_KEY).astype(float)
    for i in range(2):
        got = out.episode_video(i, IMAGE_KEY).astype(float)
        psnr = 10 * np.log10(255.0 ** 2 / max(np.mean((got - ref) ** 2), 1e-9))
        assert got.shape == ref.shape and psnr > 30, psnr


@pytest.mark.parametrize("args, message", [
    (["--translate", "0.1", "0.0", "0", "0", "--copies", "1"], "XMIN 0.1 > XMAX 0.0"),
    (["--translate", "0", "0.1", "0.05", "-0.05", "--copies", "1"], "YMIN 0.05 > YMAX -0.05"),
    (["--translate", "0", "0.1", "0", "0", "--copies", "0"], "--copies must be an integer >= 1"),
])
def test_bad_arguments_give_clear_errors(run, reg, tmp_path, args, message):
    from unidex_core.cli import cli

    res = CliRunner().invoke(cli, ["augment", "--dataset", str(run.src.root), "--output", str(tmp_path / "o"), *args])
    assert res.exit_code != 0 and message in res.output, res.output
    assert not (tmp_path / "o").exists()


def test_a_dataset_without_point_clouds_is_refused(tmp_path, reg):
    from unidex_core.cli import cli
    from unidex_core.testing.scene_data import write_scene_dataset

    spec = reg.hands.get(HAND)
    src, _ = write_scene_dataset(tmp_path / "src", spec, episodes=1, frames=3, points=256, pointcloud=False)
    res = CliRunner().invoke(cli, ["augment", "--dataset", str(src), "--output", str(tmp_path / "o"),
                                   "--translate", "0", "0.1", "0", "0", "--copies", "1"])
    assert res.exit_code != 0
    assert "meta/info.json" in res.output and "no 'observation.pointcloud' feature" in res.output, res.output
    res = CliRunner().invoke(cli, ["augment", "--dataset", str(tmp_path), "--output", str(tmp_path / "o"),
                                   "--translate", "0", "0.1", "0", "0", "--copies", "1"])
    assert res.exit_code != 0 and "not a dataset folder (no meta/info.json)" in res.output, res.output


def test_clouds_outside_the_camera_frame_are_refused(tmp_path, reg):
    """Robot data stored in its base frame (import-robot without --extrinsics): no camera centre to render from."""
    from unidex_core.cli import cli
    from unidex_core.testing.scene_data import write_scene_dataset

    spec = reg.hands.get(HAND)
    src, _ = write_scene_dataset(tmp_path / "src", spec, episodes=1, frames=2, points=256,
                                 info_extra={"frames": {"state": "base", "action": "world"}})
    res = CliRunner().invoke(cli, ["augment", "--dataset", str(src), "--output", str(tmp_path / "o"),
                                   "--translate", "0", "0.1", "0", "0", "--copies", "1"])
    assert res.exit_code != 0 and "frames.state is 'base'" in res.output and "--extrinsics" in res.output, res.output
    assert not (tmp_path / "o").exists()


# --- lerobot ---------------------------------------------------------------------------------------------------------
@pytest.mark.lerobot
def test_lerobot_reads_the_augmented_dataset(run, tmp_path, lerobot):
    from unidex_core.exchange.features import DEFAULT_KEYS

    root = run.out.root
    info = json.loads((root / "meta" / "info.json").read_text())
    features = {k: v for k, v in info["features"].items() if k not in DEFAULT_KEYS}
    episodes = [{k: v for k, v in run.out.episode(i).items() if k in features} for i in range(run.out.num_episodes)]
    meta = {"fps": run.out.fps, "tasks": [run.out.episode_task(i) for i in range(run.out.num_episodes)],
            "features": features}
    report = run_lerobot_checks(lerobot, root, meta, episodes, tmp_path / "lerobot_written", info["robot_type"])
    assert report.ok, f"lerobot {lerobot.version}:\n" + "\n".join(report.failed)
