"""The official post-training zarr layout (teleop / retarget variants) imported by ``unidex import-robot``.

References, independent of the code under test: the official joint_map and scale/offset tables of
``../shared/reference/unidex-official/hand_utils.json`` (skipped when absent), scipy's ``Rotation`` for the
rotation vectors, the wrist convention ``diag(1, -1, -1, 1) @ [Rotvec(aa) | pos]`` written out by hand, the
FAAS 9-D layout of docs/faas.md (first two rotation columns, then the translation) read off the raw vector,
and numpy's own channel reversal for the retarget variant's BGR colours. Fixtures are written by
:mod:`unidex_core.testing.robot_data` through the ``zarr`` package (format 2).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

zarr = pytest.importorskip("zarr")
Rotation = pytest.importorskip("scipy.spatial.transform").Rotation


M = np.diag([1.0, -1.0, -1.0, 1.0])
T_BASE_CAMERA = np.array([[0.0, -1.0, 0.0, 0.1], [-0.6, 0.0, -0.8, 0.5], [0.8, 0.0, -0.6, 0.9], [0, 0, 0, 1.0]])


def _pose9_matrix(p9: np.ndarray) -> np.ndarray:
    """The FAAS 9-D layout by hand: columns x, y of R, then t (docs/faas.md); z = x cross y."""
    T = np.tile(np.eye(4), (len(p9), 1, 1))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 3] = p9[:, 0:3], p9[:, 3:6], p9[:, 6:9]
    T[:, :3, 2] = np.cross(p9[:, 0:3], p9[:, 3:6])
    return T


def _import(tmp_path, hand, side, src, name, *extra):
    from unidex_core.cli import cli

    out = tmp_path / name
    res = CliRunner().invoke(cli, ["import-robot", "--hand", hand, "--side", side, "--input", str(src), "--output",
                                   str(out), *extra])
    return out, res


def _ext(tmp_path):
    p = tmp_path / "T_base_camera.json"
    p.write_text(json.dumps({"T_base_camera": T_BASE_CAMERA.tolist()}))
    return p


def test_official_joint_order_is_hand_utils_joint_map(installed, reference_dir):
    from unidex_core.robot.official_zarr import official_joint_order

    table = json.loads((reference_dir / "unidex-official" / "hand_utils.json").read_text())
    checked = 0
    for hand, jm in table["joint_map"].items():
        spec = installed.hands.get(hand.lower())
        for side in spec.sides:
            assert official_joint_order(spec, side) == tuple(jm), (hand, side)
            checked += 1
    assert checked == 16


@pytest.mark.parametrize("hand,side", [("inspire", "right"), ("oymotion", "right"), ("wuji", "left")])
def test_teleop_joints_land_in_the_official_slots(installed, reference_dir, tmp_path, hand, side):
    from unidex_core import faas
    from unidex_core.exchange import load_dataset
    from unidex_core.testing.robot_data import write_teleop_zarr

    table = json.loads((reference_dir / "unidex-official" / "hand_utils.json").read_text())
    H = {k.lower(): k for k in table["joint_map"]}[hand]
    spec = installed.hands.get(hand)
    fx = write_teleop_zarr(tmp_path / "t.zarr", spec, side=side, frames=(12, 9))
    out, res = _import(tmp_path, hand, side, fx.path, "ds", "--task", "pour water")
    assert res.exit_code == 0, res.output
    ds = load_dataset(out)
    assert ds.validate() == [] and ds.num_episodes == 2 and [e["length"] for e in ds.episodes] == [12, 9]
    state = np.concatenate([ds.episode(i, ["observation.state"])["observation.state"] for i in range(2)])
    mask = np.concatenate([ds.episode(i, ["observation.faas_mask"])["observation.faas_mask"] for i in range(2)])
    base = 18 if side == "right" else 50
    scale, offset = table["retarget_joint_map_scale"][H][side], table["retarget_joint_map_offset"][H][side]
    used = []
    for c, (name, slot) in enumerate(table["joint_map"][H].items()):  # columns in joint_map order
        want = fx.joints[:, c] * scale[name] + offset[name]
        np.testing.assert_allclose(state[:, base + slot], want, atol=2e-6, err_msg=name)
        used.append(base + slot)
    others = np.setdiff1d(np.arange(18, 82), used)
    assert np.all(state[:, others] == 0) and mask[:, used].all() and not mask[:, others].any()
    other_wrist = slice(9, 18) if side == "right" else slice(0, 9)
    np.testing.assert_array_equal(state[:, other_wrist], np.tile([1, 0, 0, 0, 1, 0, 0, 0, 0], (len(state), 1)))
    # FAAS decode gives the joints back in URDF order
    q = faas.decode(spec, state, sides=[side])[side][0]
    urdf = list(faas.faas_map(spec, side).joint_names)
    np.testing.assert_allclose(q, fx.joints[:, [list(fx.joint_names).index(j) for j in urdf]], atol=2e-5)
    assert ds.episode_task(0) == f"Use {hand.capitalize()} hands to pour water."
    assert ds.unidex["data"] == "robot" and ds.unidex["sides"] == [side]


def test_teleop_wrist_convention_hand_computed(installed, tmp_path):
    from unidex_core.exchange import load_dataset
    from unidex_core.robot.official_zarr import official_wrist
    from unidex_core.testing.robot_data import write_teleop_zarr

    spec = installed.hands.get("inspire")
    fx = write_teleop_zarr(tmp_path / "t.zarr", spec, frames=(10, 8))
    pos, aa = fx.arrays["robot0_eef_pos"], fx.arrays["robot0_eef_rot_axis_angle"]
    rb = np.tile(np.eye(4), (len(pos), 1, 1))
    rb[:, :3, :3], rb[:, :3, 3] = Rotation.from_rotvec(aa).as_matrix(), pos
    official = M @ rb  # diag(1, -1, -1, 1) x [Rotvec(aa) | pos]
    np.testing.assert_allclose(official_wrist(pos, aa), official, atol=1e-12)
    assert np.allclose(official[:, 1:3, :], -rb[:, 1:3, :])  # rows y and z flipped, by hand

    base, res = _import(tmp_path, "inspire", "right", fx.path, "base")
    assert res.exit_code == 0, res.output
    assert "robot base frame" in res.output  # the user is told
    cam, res = _import(tmp_path, "inspire", "right", fx.path, "cam", "--extrinsics", str(_ext(tmp_path)))
    assert res.exit_code == 0, res.output
    T_camera_base = np.linalg.inv(T_BASE_CAMERA)
    for root, T_ref in ((base, np.eye(4)), (cam, T_camera_base)):
        ds = load_dataset(root)
        ep = [ds.episode(i) for i in range(2)]
        st = np.concatenate([e["observation.state"] for e in ep])
        want = T_ref @ M @ official  # the base frame undoes the official flip
        np.testing.assert_allclose(_pose9_matrix(st[:, 0:9].astype(np.float64)), want, atol=2e-6)
        # action = next frame's wrist in the world (the robot base), the last frame held
        for e, (a, b) in zip(ep, ((0, 10), (10, 18)), strict=True):
            nxt = np.minimum(np.arange(a, b) + 1, b - 1)
            np.testing.assert_allclose(_pose9_matrix(e["action"][:, 0:9].astype(np.float64)), rb[nxt], atol=2e-6)
            np.testing.assert_allclose(_pose9_matrix(e["observation.T_world_camera"].astype(np.float64)),
                                       np.broadcast_to(np.linalg.inv(T_ref), (b - a, 4, 4)), atol=2e-6)
            # the cloud: official frame -> base (flip) -> reference frame
            raw = fx.arrays["camera0_pointcloud"][a:b].astype(np.float64)
            xyz = np.einsum("ij,tpj->tpi", (T_ref @ M)[:3, :3], raw[..., :3]) + (T_ref @ M)[:3, 3]
            np.testing.assert_allclose(e["observation.pointcloud"][..., :3], xyz, atol=2e-6)
            np.testing.assert_allclose(e["observation.pointcloud"][..., 3:], raw[..., 3:], atol=1e-6)
        assert ds.unidex["frames"]["state"] == ("base" if root == base else "camera")
    u = load_dataset(cam).unidex
    np.testing.assert_allclose(u["robot"]["T_base_camera"], T_BASE_CAMERA)
    assert u["robot"]["variant"] == "teleop" and u["robot"]["episode_ends"] == [10, 18]


def test_teleop_images_fps_and_intrinsics(installed, tmp_path):
    from unidex_core.exchange import load_dataset
    from unidex_core.testing.robot_data import write_teleop_zarr

    fx = write_teleop_zarr(tmp_path / "t.zarr", installed.hands.get("inspire"), frames=(12, 12), fps=30.0, image=32)
    out, res = _import(tmp_path, "inspire", "right", fx.path, "ds")
    assert res.exit_code == 0, res.output
    ds = load_dataset(out)
    assert ds.fps == 30  # from data/timestamp (the official stride is the policy's target_fps)
    assert ds.video_keys == ["observation.images.camera0"]
    got = ds.episode_video(1, "observation.images.camera0").astype(np.float64)
    ref = fx.arrays["camera0_rgb"][12:].astype(np.float64)
    psnr = 10 * np.log10(255.0 ** 2 / np.mean((got - ref) ** 2))
    assert got.shape == ref.shape and psnr > 30, psnr
    np.testing.assert_allclose(ds.unidex["robot"]["camera0_intrinsic"], fx.arrays["camera0_intrinsic"][0])
    # --fps wins over data/timestamp; --points resamples the clouds
    out2, res = _import(tmp_path, "inspire", "right", fx.path, "ds2", "--fps", "15", "--points", "64")
    assert res.exit_code == 0 and load_dataset(out2).fps == 15
    assert load_dataset(out2).features["observation.pointcloud"].shape == (64, 6)


def test_retarget_variant_reverses_bgr_and_uses_the_pose(installed, tmp_path):
    from unidex_core.exchange import load_dataset
    from unidex_core.testing.robot_data import write_retarget_zarr

    fx = write_retarget_zarr(tmp_path / "r.zarr", installed.hands.get("wuji"), frames=(7, 6))
    out, res = _import(tmp_path, "wuji", "right", fx.path, "ds", "--extrinsics", str(_ext(tmp_path)),
                       "--format", "zarr-retarget")
    assert res.exit_code == 0, res.output
    ds = load_dataset(out)
    cloud = np.concatenate([ds.episode(i)["observation.pointcloud"] for i in range(2)]).astype(np.float64)
    raw = fx.arrays["pointcloud"].astype(np.float64)
    np.testing.assert_allclose(cloud[..., 3:6], raw[..., [5, 4, 3]], atol=1e-6)  # B, G, R -> R, G, B
    T = np.linalg.inv(T_BASE_CAMERA) @ M
    np.testing.assert_allclose(cloud[..., :3], raw[..., :3] @ T[:3, :3].T + T[:3, 3], atol=2e-6)
    st = np.concatenate([ds.episode(i)["observation.state"] for i in range(2)]).astype(np.float64)
    np.testing.assert_allclose(_pose9_matrix(st[:, 0:9]), T @ fx.arrays["right_joint_poses"], atol=2e-6)
    assert ds.unidex["robot"]["variant"] == "retarget" and ds.video_keys == []


def test_bad_stores_get_clear_errors(installed, tmp_path):
    from unidex_core.testing.robot_data import write_retarget_zarr, write_teleop_zarr

    spec = installed.hands.get("inspire")
    fx = write_teleop_zarr(tmp_path / "t.zarr", spec)
    _, res = _import(tmp_path, "inspire", "right", fx.path, "a", "--format", "zarr-retarget")
    assert res.exit_code != 0 and "teleop variant" in res.output and "right_joint_poses" in res.output
    _, res = _import(tmp_path, "wuji", "right", fx.path, "b")  # 12 Inspire columns for a 20-joint hand
    assert res.exit_code != 0 and "(N, 20)" in res.output and "F1J1" in res.output
    zarr.open_group(str(fx.path), mode="r+")["meta/window_ends"][-1] = 5
    _, res = _import(tmp_path, "inspire", "right", fx.path, "c")
    assert res.exit_code != 0 and "meta/window_ends" in res.output
    r = write_retarget_zarr(tmp_path / "r.zarr", spec)
    del zarr.open_group(str(r.path), mode="r+")["data/right_joint_poses"]
    _, res = _import(tmp_path, "inspire", "right", r.path, "d")
    assert res.exit_code != 0 and "not an official post-training zarr" in res.output
    assert "right_joint_poses" in res.output
