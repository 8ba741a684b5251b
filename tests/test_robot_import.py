"""``unidex import-robot`` on robot-recorded LeRobot datasets, the frame rule of ``unidex train``, co-training.

References, independent of the code under test: the input dataset is written by **lerobot 0.6.1's own
recorder API** (``LeRobotDataset.create`` / ``add_frame`` / ``save_episode``) and the output is read back by
lerobot; joint slots, scales and offsets come from ``../shared/reference/unidex-official/hand_utils.json``
(skipped when absent), mimic joints from the URDF's ``<mimic>`` tags parsed here with ElementTree, wrist
rotations from scipy's ``Rotation``, and the FAAS 9-D layout (two rotation columns, then t) is read off the
raw vector by hand.
"""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from click.testing import CliRunner

torch = pytest.importorskip("torch")
Rotation = pytest.importorskip("scipy.spatial.transform").Rotation

from policy_support import write_policy_dataset  # noqa: E402

HAND = "inspire"
SOURCE = {  # a robot driver's names for the six actuated Inspire joints
    "R_thumb_yaw": "thumb_proximal_yaw_joint", "R_thumb_pitch": "thumb_proximal_pitch_joint",
    "R_index": "index_proximal_joint", "R_middle": "middle_proximal_joint", "R_ring": "ring_proximal_joint",
    "R_pinky": "pinky_proximal_joint",
}
POSE = ["x", "y", "z", "qx", "qy", "qz", "qw"]
# the camera looking along -y_base
T_BASE_CAMERA = np.array([[1.0, 0, 0, 0.05], [0, 0, 1.0, -0.4], [0, -1.0, 0, 0.3], [0, 0, 0, 1]])
LENGTHS = (10, 8)
IMG = 32


def _cli(*args):
    from unidex_core.cli import cli

    return CliRunner().invoke(cli, list(args))


def _mimic_from_urdf(path) -> dict[str, tuple[str, float, float]]:
    out = {}
    for j in ET.parse(path).getroot().iter("joint"):
        m = j.find("mimic")
        if m is not None:
            out[j.get("name", "")] = (m.get("joint", ""), float(m.get("multiplier", 1)), float(m.get("offset", 0)))
    return out


def _recording(n: int, seed: int):
    rng = np.random.default_rng(seed)
    u = np.linspace(0, 1, n)[:, None]
    q = 0.2 + 0.9 * u * rng.uniform(0.5, 1.0, size=(1, len(SOURCE)))  # inside the Inspire limits
    q[:, 0] = 0.1 + 0.8 * u[:, 0]
    pos = np.concatenate([0.3 + 0.1 * u, -0.1 * u, 0.2 + 0.05 * np.sin(4 * u)], axis=1)
    quat = Rotation.from_rotvec(np.concatenate([0.2 + u, 0.5 * u, -0.3 + 0.2 * u], axis=1)).as_quat()  # xyzw
    force = rng.normal(size=(n, 1))
    img = np.zeros((n, IMG, IMG, 3), np.uint8)
    img[..., 0] = np.linspace(0, 255, IMG).astype(np.uint8)[None, None, :]
    img[..., 2] = (np.arange(n) * 20 % 255).astype(np.uint8)[:, None, None]
    return q, pos, quat, force, img


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A robot dataset written by lerobot's own recorder API: joints by name, an eef pose, a camera."""
    pytest.importorskip("lerobot")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path_factory.mktemp("rec") / "inspire_rec"
    names = list(SOURCE) + ["gripper_force"] + POSE
    feats = {"observation.state": {"dtype": "float32", "shape": [len(names)], "names": names},
             "action": {"dtype": "float32", "shape": [len(names)], "names": names},
             "observation.images.front": {"dtype": "video", "shape": [IMG, IMG, 3],
                                          "names": ["height", "width", "channels"]}}
    ds = LeRobotDataset.create("robot/inspire", fps=15, features=feats, root=root, robot_type="inspire_arm")
    truth = []
    for e, n in enumerate(LENGTHS):
        q, pos, quat, force, img = _recording(n, e)
        row = np.concatenate([q, force, pos, quat], axis=1).astype(np.float32)
        for t in range(n):
            ds.add_frame({"observation.state": row[t], "action": row[min(t + 1, n - 1)],
                          "observation.images.front": img[t], "task": "lift the cube"})
        ds.save_episode()
        truth.append((q, pos, quat, img))
    ds.finalize()
    return root, truth


def _map(tmp_path, **extra) -> str:
    p = tmp_path / "map.toml"
    lines = ["ignore = [\"gripper_force\"]", "[joints]"] + [f'{k} = "{v}"' for k, v in SOURCE.items()]
    for k, v in extra.items():
        lines.append(f"{k} = {v}")
    p.write_text("\n".join(lines) + "\n")
    return str(p)


def _extrinsics(tmp_path) -> str:
    p = tmp_path / "T.npy"
    np.save(p, T_BASE_CAMERA)
    return str(p)


def test_lerobot_recording_maps_into_faas_and_lerobot_reads_it(installed, reference_dir, recorded, tmp_path,
                                                               monkeypatch):
    from unidex_core.exchange import load_dataset

    root, truth = recorded
    out = tmp_path / "robot_ds"
    res = _cli("import-robot", "--hand", HAND, "--side", "right", "--input", str(root), "--output", str(out),
               "--map", _map(tmp_path), "--extrinsics", _extrinsics(tmp_path))
    assert res.exit_code == 0, res.output
    ds = load_dataset(out)
    assert ds.validate() == [] and ds.num_episodes == 2 and ds.fps == 15
    assert ds.unidex["data"] == "robot" and ds.unidex["frames"]["state"] == "camera"
    assert ds.episode_task(0) == "lift the cube"
    table = json.loads((reference_dir / "unidex-official" / "hand_utils.json").read_text())
    jm = table["joint_map"]["Inspire"]
    scale = table["retarget_joint_map_scale"]["Inspire"]["right"]
    offset = table["retarget_joint_map_offset"]["Inspire"]["right"]
    mimic = _mimic_from_urdf(installed.hands.get(HAND).urdf_path("right"))
    T_camera_base = np.linalg.inv(T_BASE_CAMERA)
    for e, (q, pos, quat, img) in enumerate(truth):
        ep = ds.episode(e)
        st = ep["observation.state"].astype(np.float64)
        vals = {SOURCE[k]: q[:, i] for i, k in enumerate(SOURCE)}
        for j, (master, mult, off) in mimic.items():
            vals[j] = mult * vals[master] + off
        assert set(vals) == set(jm)
        for j, slot in jm.items():
            np.testing.assert_allclose(st[:, 18 + slot], vals[j] * scale[j] + offset[j], atol=2e-6, err_msg=j)
        T_base_wrist = np.tile(np.eye(4), (len(pos), 1, 1))
        T_base_wrist[:, :3, :3], T_base_wrist[:, :3, 3] = Rotation.from_quat(quat).as_matrix(), pos
        want = T_camera_base @ T_base_wrist
        np.testing.assert_allclose(st[:, 0:3], want[:, :3, 0], atol=2e-6)
        np.testing.assert_allclose(st[:, 3:6], want[:, :3, 1], atol=2e-6)
        np.testing.assert_allclose(st[:, 6:9], want[:, :3, 3], atol=2e-6)
        nxt = np.minimum(np.arange(len(pos)) + 1, len(pos) - 1)
        np.testing.assert_allclose(ep["action"][:, 6:9], pos[nxt], atol=2e-6)  # world = the robot base
        np.testing.assert_allclose(ep["action"][:, 18 + jm["index_proximal_joint"]], vals["index_proximal_joint"][nxt],
                                   atol=2e-6)
        got = ds.episode_video(e, "observation.images.front").astype(np.float64)
        psnr = 10 * np.log10(255.0 ** 2 / np.mean((got - img.astype(np.float64)) ** 2))
        assert psnr > 30, psnr

    # lerobot 0.6.1 reads the imported dataset (offline)
    import huggingface_hub.constants
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_OFFLINE", True)
    lr = LeRobotDataset("unidex/robot", root=out)
    assert lr.num_episodes == 2 and len(lr) == sum(LENGTHS) and lr.meta.video_keys == ["observation.images.front"]
    ours = np.concatenate([ds.episode(e, ["observation.state"])["observation.state"] for e in range(2)])
    theirs = np.stack([lr[i]["observation.state"].numpy() for i in range(len(lr))])
    np.testing.assert_allclose(theirs, ours, atol=0)
    assert tuple(lr[3]["observation.images.front"].shape) == (3, IMG, IMG)


def test_unmappable_joints_one_clear_error(installed, recorded, tmp_path):
    root, _ = recorded
    res = _cli("import-robot", "--hand", HAND, "--side", "right", "--input", str(root), "--output", str(tmp_path / "o"))
    assert res.exit_code != 0
    msg = res.output
    for name in [*SOURCE, "gripper_force"]:  # every unmapped source name, in one message
        assert name in msg, name
    assert "missing joint(s): thumb_proximal_yaw_joint" in msg and "Valid joint names of inspire/right:" in msg
    assert "pinky_intermediate_joint" in msg and "--map" in msg
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
    # a map that renames to a wrong URDF name is named with its target
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"joints": {**SOURCE, "R_index": "index_joint"}, "ignore": ["gripper_force"]}))
    res = _cli("import-robot", "--hand", HAND, "--side", "right", "--input", str(root), "--output", str(tmp_path / "p"),
               "--map", str(bad))
    assert res.exit_code != 0 and "R_index -> index_joint" in res.output and "index_proximal_joint" in res.output


def test_extrinsics_and_map_files_are_checked(installed, recorded, tmp_path):
    root, _ = recorded
    p = tmp_path / "T.toml"
    p.write_text("T_base_camera = [[1, 0, 0, 0], [0, 2, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]\n")
    res = _cli("import-robot", "--hand", HAND, "--side", "right", "--input", str(root), "--output", str(tmp_path / "o"),
               "--map", _map(tmp_path), "--extrinsics", str(p))
    assert res.exit_code != 0 and "not a rigid transform" in res.output and str(p) in res.output
    pk = tmp_path / "T_obj.npy"
    np.save(pk, np.array([{"T": 1}], dtype=object), allow_pickle=True)
    res = _cli("import-robot", "--hand", HAND, "--side", "right", "--input", str(root), "--output", str(tmp_path / "o"),
               "--map", _map(tmp_path), "--extrinsics", str(pk))
    assert res.exit_code != 0 and "pickled files are refused" in res.output
    m = tmp_path / "m.toml"
    m.write_text("[joints]\n[posse]\n")
    res = _cli("import-robot", "--hand", HAND, "--side", "right", "--input", str(root), "--output", str(tmp_path / "o"),
               "--map", str(m))
    assert res.exit_code != 0 and "unknown key(s) ['posse']" in res.output and "joint_order" in res.output


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """A robot dataset (official zarr -> import, with extrinsics, 64 points) and a human one of the same hand."""
    pytest.importorskip("zarr")
    from convert_support import installed_registry
    from unidex_core import registry
    from unidex_core.testing.robot_data import write_teleop_zarr

    reg = installed_registry()
    if HAND not in reg.hands.names() or "dp3" not in reg.policies.names():
        pytest.skip(f"needs the installed hand '{HAND}' and policy 'dp3'")
    tmp = tmp_path_factory.mktemp("pair")
    prev = registry.set_registry(reg)
    try:
        spec = reg.hands.get(HAND)
        fx = write_teleop_zarr(tmp / "teleop.zarr", spec, episodes=4, frames=12, points=96)
        np.save(tmp / "T.npy", T_BASE_CAMERA)
        robot, base = tmp / "robot", tmp / "robot_base"
        for out, extra in ((robot, ["--extrinsics", str(tmp / "T.npy")]), (base, [])):
            res = _cli("import-robot", "--hand", HAND, "--side", "right", "--input", str(fx.path), "--output",
                       str(out), "--task", "lift the cube", "--points", "64", *extra)
            assert res.exit_code == 0, res.output
        human = write_policy_dataset(tmp / "human", spec, lengths=(14, 12, 13), points=64, fps=15)
    finally:
        registry.set_registry(prev)
    return reg, robot, base, human


def test_train_refuses_mixed_frames(pair, tmp_path):
    from unidex_core import registry

    reg, robot, base, human = pair
    registry.set_registry(reg)
    res = _cli("train", "--policy", "dp3", "--preset", "tiny", "--dataset", str(human), "--dataset", str(base),
               "--steps", "1", "--batch-size", "2", "--out", str(tmp_path / "run"), "--no-progress")
    assert res.exit_code != 0
    assert "reference frames differ" in res.output and '"base"' in res.output and '"camera"' in res.output
    assert "--extrinsics" in res.output


def test_cotrain_human_and_robot_then_eval_on_robot(pair, tmp_path):
    from unidex_core import registry

    reg, robot, base, human = pair
    registry.set_registry(reg)
    run = tmp_path / "run"
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    res = _cli("train", "--policy", "dp3", "--preset", "tiny", "--dataset", str(robot), "--dataset", str(human),
               "--episodes", "2", "--episodes", "1", "--steps", "3", "--batch-size", "2", "--out", str(run),
               "--set", "target_fps=5", "--no-progress")
    assert res.exit_code == 0, res.output
    info = json.loads((run / "run.json").read_text())
    sets = info["data"]["datasets"]
    assert [s["dataset"] for s in sets] == [str(robot), str(human)]
    assert len(sets[0]["train_episodes"]) == 2 and len(sets[1]["train_episodes"]) == 1
    assert sets[0]["held_out_episodes"] and not set(sets[0]["train_episodes"]) & set(sets[0]["held_out_episodes"])
    assert info["data"]["episodes_per_dataset"] == [2, 1]
    assert [c["stride"] for c in info["data"]["chunks"]] == [3, 3]  # the official 15 -> 5 fps stride
    # eval without --dataset: the first dataset's held-out episodes, i.e. the robot's
    res = _cli("eval", "--run", str(run), "--json", "--max-windows", "4")
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["dataset"] == str(robot) and np.isfinite(out["action_mse"])
    assert str(sets[0]["held_out_episodes"]) in out["evaluated"]
    res = _cli("eval", "--run", str(run), "--dataset", str(robot), "--json", "--max-windows", "4")
    assert res.exit_code == 0, res.output
    assert np.isfinite(json.loads(res.output)["fingertip_error_mm"])


@pytest.mark.parametrize("kind", ["rotvec", "quat_xyzw", "quat_wxyz", "rpy"])
def test_pose_rotations_match_scipy(kind):
    from unidex_core.robot.lerobot_input import pose_matrices

    rng = np.random.default_rng(3)
    rot = Rotation.from_rotvec(rng.normal(size=(6, 3)))
    pos = rng.normal(size=(6, 3))
    cols = {"rotvec": rot.as_rotvec(), "quat_xyzw": rot.as_quat(), "quat_wxyz": rot.as_quat()[:, [3, 0, 1, 2]],
            "rpy": rot.as_euler("xyz")}[kind]  # scipy 'xyz' (extrinsic) = Rz(yaw) Ry(pitch) Rx(roll)
    T = pose_matrices(pos, cols, kind)
    np.testing.assert_allclose(T[:, :3, :3], rot.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(T[:, :3, 3], pos, atol=0)


def test_pose_in_its_own_feature_names_as_dict_all_joints_and_resume(installed, tmp_path):
    """Names in lerobot's dict style, every URDF joint recorded (mimic included), the pose in another feature."""
    from unidex_core import faas
    from unidex_core.exchange import DatasetWriter, FeatureSpec, load_dataset

    spec = installed.hands.get(HAND)
    joints = list(faas.faas_map(spec, "left").joint_names)
    n = 9
    rng = np.random.default_rng(0)
    q = rng.uniform(0.1, 0.5, size=(n, len(joints)))
    pose = np.concatenate([rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) * 0.3], axis=1)
    src = tmp_path / "src"
    w = DatasetWriter(src, fps=10, robot_type="arm", features=[
        FeatureSpec("observation.state", "float32", (len(joints),), {"motors": joints}),
        FeatureSpec("observation.ee", "float32", (6,), ["ee_x", "ee_y", "ee_z", "ee_rx", "ee_ry", "ee_rz"])])
    with w.begin_episode("e0") as rec:
        rec.add_frames({"observation.state": q, "observation.ee": pose})
        rec.commit("wipe")
    w.finalize()
    out = tmp_path / "out"
    res = _cli("import-robot", "--hand", HAND, "--side", "left", "--input", str(src), "--output", str(out), "--json")
    assert res.exit_code == 0, res.output
    ds = load_dataset(out)
    st = ds.episode(0)["observation.state"].astype(np.float64)
    fm = faas.faas_map(spec, "left")
    np.testing.assert_allclose(st[:, 50 + fm.slots], q.astype(np.float32) * fm.scale + fm.offset, atol=2e-6)
    R = Rotation.from_rotvec(pose[:, 3:].astype(np.float32)).as_matrix()
    np.testing.assert_allclose(st[:, 9:12], R[:, :, 0], atol=2e-6)
    np.testing.assert_allclose(st[:, 15:18], pose[:, :3], atol=2e-6)
    assert ds.unidex["robot"]["pose"] == {"feature": "observation.ee", "position": ["ee_x", "ee_y", "ee_z"],
                                          "rotvec": ["ee_rx", "ee_ry", "ee_rz"]}
    res = _cli("import-robot", "--hand", HAND, "--side", "left", "--input", str(src), "--output", str(out), "--json",
               "--resume")
    assert res.exit_code == 0 and json.loads(res.output)["skipped_existing"] == 1
    res = _cli("import-robot", "--hand", HAND, "--side", "left", "--input", str(src), "--output", str(out))
    assert res.exit_code != 0 and "--resume" in res.output and "--overwrite" in res.output
