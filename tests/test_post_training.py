"""Issue 13 acceptance: the paper's post-training loop from files alone, through the CLI, at tiny sizes on the CPU
(docs/policies.md "Post-training").

1. Robot demonstrations in the official zarr teleop layout (:func:`unidex_core.testing.robot_data.write_teleop_zarr`
   with ``scene=True``: a fixed camera, a table, a box, the Inspire right hand coming down on the box and lifting
   it, 512-point clouds) -> ``unidex import-robot --extrinsics T_base_camera`` -> a robot dataset: 4 post-training
   demos, and 2 more recorded the same way (other box positions) in a second store -> the held-out robot dataset.
   The held-out demos are a separate recording on purpose: ``unidex augment`` copies every episode of its input,
   so a demo held out of training inside the augmented dataset would still be trained on through its DemoGen
   copies (the recipe augments only the demos it trains on).
2. A UniDex-Cap session pair from its fixtures -> ``unidex convert --source unidex-cap --hand inspire --points 512
   --option speed=0.5 --option robot_camera=FILE`` -> a human dataset of the same hand, the same point count,
   the same frame rate (the 30 fps capture at teleoperation speed, 15 fps) and the same frame convention
   (``frames.state`` = ``camera``, clouds in the camera frame, OpenCV axes). The cameras are not the same
   physical camera: the robot's is fixed in its base, the human data is re-rendered from a robot-like camera
   rigidly offset from the head-mounted RealSense (``robot_camera``), so it moves with the head. That is what the
   frames mean in every UniDex dataset (the state in the current observation's camera, actions made relative to
   it by the policies), so mixing them is consistent; the world frames (robot base, Vision Pro world) differ
   and never enter a training sample.
3. ``unidex augment --copies 2`` on the robot dataset -> 8 augmented episodes (episode ``2k + c`` is copy ``c`` of
   demo ``k``).
4. ``unidex train --policy dp3 --preset tiny`` (point clouds + state, native joints) on human, robot, augmented
   with ``--episodes 2 3 6``: the 2 human demos, the first 3 robot demos and exactly their 6 copies (``h:r`` =
   2:3); ``--val-fraction 0`` (the held-out demos are the separate dataset); ``target_fps=5`` (the paper's 15 ->
   5 fps stride, 3 for every dataset).
5. ``unidex eval --json --dataset HELD_OUT``: finite fingertip errors per hand and side on the held-out demos.

Reference for the learning check: the same command run for 1 step. The 40-step run must at least halve the mean
loss (last 10 logged steps against the first 10) and at least halve the 1-step run's fingertip error on the
held-out demos. Measured with seeds 0, 1, 2 (CPU): loss 0.152 -> 0.011, 0.100 -> 0.020, 0.143 -> 0.022; held-out
fingertip error 60.7 / 69.1 / 58.9 mm after 40 steps against 493 / 658 / 796 mm after 1 step; factor 2 leaves a
wide margin. The absolute error is not asserted (40 steps of a tiny model).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("lerobot")
pytest.importorskip("zarr")
pytest.importorskip("unidex_sources.unidex_cap", reason="the unidex-sources-unidex-cap plugin is not importable")

HAND = "inspire"
POINTS = 512
COPIES = 2
H, R = 2, 3  # human demos, robot demos trained on (of 4)
STEPS = 40


def _unidex(*args, timeout=600) -> str:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")}
    proc = subprocess.run([sys.executable, "-c", "from unidex_core.cli import main; main()", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=env)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    return proc.stdout


def _meta(root: Path) -> dict:
    return json.loads((root / "meta" / "unidex.json").read_text())


def _info(root: Path) -> dict:
    return json.loads((root / "meta" / "info.json").read_text())


def test_scene_teleop_zarr_reads_back_as_the_scene(tmp_path):
    """``write_teleop_zarr(scene=True)`` in the official layout: the importer's reader gives back the scene's wrist,
    joints and camera-frame cloud (the reference: :func:`scene_data.scene_episode` of the same seed)."""
    from convert_support import installed_registry
    from unidex_core.errors import InputError
    from unidex_core.geometry import invert_transform, transform_points
    from unidex_core.robot.official_zarr import read_official_zarr
    from unidex_core.testing.robot_data import write_teleop_zarr
    from unidex_core.testing.scene_data import scene_episode

    reg = installed_registry()
    if HAND not in reg.hands.names():
        pytest.skip(f"needs the installed hand '{HAND}'")
    spec = reg.hands.get(HAND)
    fx = write_teleop_zarr(tmp_path / "s.zarr", spec, episodes=1, frames=5, points=128, image=24, seed=3, scene=True)
    n_j = len(fx.joint_names)
    shapes = {k: (v.shape, v.dtype) for k, v in fx.arrays.items()}
    assert shapes["camera0_pointcloud"] == ((5, 128, 6), np.float32) and shapes["camera0_rgb"] == ((5, 24, 24, 3),
                                                                                                  np.uint8)
    assert shapes["gripper0_gripper_pose"][0] == (5, n_j) and shapes["robot0_eef_pos"][0] == (5, 3)
    assert shapes["robot0_eef_rot_axis_angle"][0] == (5, 3) and shapes["camera0_intrinsic"][0] == (5, 3, 3)
    ref, truth = scene_episode(spec, frames=5, points=128, seed=3, moving_camera=False)
    (ep,) = list(read_official_zarr(fx.path, spec, "right").episodes())
    np.testing.assert_allclose(ep.T_base_wrist, truth.T_world_wrist, atol=1e-6)
    np.testing.assert_allclose(ep.q, np.tile(truth.q, (5, 1)), atol=1e-9)
    cloud = ep.frames(ep.cloud, 0, 5)
    cam = transform_points(invert_transform(fx.T_base_camera), cloud[..., :3])
    np.testing.assert_allclose(cam, ref["observation.pointcloud"][..., :3], atol=1e-5)  # float32 storage
    np.testing.assert_allclose(cloud[..., 3:], ref["observation.pointcloud"][..., 3:], atol=1e-6)
    np.testing.assert_allclose(fx.T_base_camera, truth.T_world_camera[0], atol=1e-12)
    with pytest.raises(InputError, match="right hand"):
        write_teleop_zarr(tmp_path / "l.zarr", spec, side="left", episodes=1, frames=3, scene=True)


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> dict[str, Path]:
    """The four datasets of the loop, each made by the CLI from files."""
    from convert_support import installed_registry
    from unidex_core import registry
    from unidex_core.testing.robot_data import write_teleop_zarr
    from unidex_sources.unidex_cap.synthetic import SIZE, write_cap_session

    reg = installed_registry()
    if HAND not in reg.hands.names() or "dp3" not in reg.policies.names():
        pytest.skip(f"needs the installed hand '{HAND}' and policy 'dp3'")
    tmp = tmp_path_factory.mktemp("post_training")
    prev = registry.set_registry(reg)
    try:
        spec = reg.hands.get(HAND)
        demos = write_teleop_zarr(tmp / "demos.zarr", spec, episodes=4, frames=12, points=POINTS, seed=0, scene=True)
        held = write_teleop_zarr(tmp / "held_out.zarr", spec, episodes=2, frames=12, points=POINTS, seed=10,
                                 scene=True)
    finally:
        registry.set_registry(prev)
    np.testing.assert_array_equal(held.T_base_camera, demos.T_base_camera)  # one robot camera
    assert demos.T_base_camera is not None
    (tmp / "T_base_camera.json").write_text(json.dumps({"T_base_camera": demos.T_base_camera.tolist()}))
    out = {"robot": tmp / "robot", "held_out": tmp / "robot_held_out", "augmented": tmp / "robot_aug",
           "human": tmp / "human"}
    for store, ds in ((demos.path, out["robot"]), (held.path, out["held_out"])):
        _unidex("import-robot", "--hand", HAND, "--side", "right", "--input", store, "--output", ds,
                "--extrinsics", tmp / "T_base_camera.json", "--task", "pick up the box", "--json")
    _unidex("augment", "--dataset", out["robot"], "--output", out["augmented"], "--translate", -0.04, 0.04, -0.03,
            0.03, "--copies", COPIES, "--seed", 0, "--json")
    for k in range(H):  # two capture sessions of the right hand below one root: two episodes
        write_cap_session(tmp / "cap" / f"session{k}", sides=("right",), missing_left_at=None, seed=k,
                          language="pick up the box")
    w, h = SIZE
    cam = {"T_RS_camera": [[1, 0, 0, 0.03], [0, 1, 0, -0.02], [0, 0, 1, 0.0], [0, 0, 0, 1]],
           "K": [[0.9 * w, 0, (w - 1) / 2], [0, 0.9 * w, (h - 1) / 2], [0, 0, 1]], "width": w, "height": h}
    (tmp / "robot_camera.json").write_text(json.dumps(cam))
    _unidex("convert", "--source", "unidex-cap", "--hand", HAND, "--input", tmp / "cap", "--output", out["human"],
            "--points", POINTS, "--option", "speed=0.5", "--option", f"robot_camera={tmp / 'robot_camera.json'}",
            "--json", "--quiet")
    return out


@pytest.mark.integration
def test_the_datasets_agree_in_hand_points_rate_and_frames(data):
    info = {k: _info(v) for k, v in data.items()}
    meta = {k: _meta(v) for k, v in data.items()}
    for k in data:
        assert info[k]["robot_type"] == HAND, k
        assert info[k]["features"]["observation.pointcloud"]["shape"] == [POINTS, 6], k
        assert info[k]["fps"] == 15, k  # the robot's 15 fps; the 30 fps capture at speed 0.5
        assert meta[k]["frames"]["state"] == "camera" and meta[k]["frames"]["action"] == "world", k
        # the same frame, named by two owners: convert writes "source camera (OpenCV)", import-robot "camera"
        assert meta[k]["pointcloud"]["frame"] == ("source camera (OpenCV)" if k == "human" else "camera"), k
    assert meta["human"]["data"] == "human" and meta["robot"]["data"] == "robot"
    assert meta["augmented"]["data"] == "robot"
    assert [info[k]["total_episodes"] for k in ("robot", "held_out", "augmented", "human")] == [4, 2, 4 * COPIES, H]


@pytest.mark.integration
def test_cotrain_human_robot_augmented_then_eval_on_held_out_robot_demos(data, tmp_path):
    from unidex_core.exchange import load_dataset

    sets = [data["human"], data["robot"], data["augmented"]]
    counts = [H, R, R * COPIES]
    runs = {}
    for steps in (STEPS, 1):
        runs[steps] = tmp_path / f"run{steps}"
        _unidex("train", "--policy", "dp3", "--preset", "tiny", *[a for d in sets for a in ("--dataset", d)],
                *[a for n in counts for a in ("--episodes", n)], "--val-fraction", 0, "--set", "target_fps=5",
                "--steps", steps, "--batch-size", 8, "--out", runs[steps], "--no-progress")
    run = json.loads((runs[STEPS] / "run.json").read_text())["data"]
    assert [d["dataset"] for d in run["datasets"]] == [str(d) for d in sets]
    assert [d["train_episodes"] for d in run["datasets"]] == [list(range(n)) for n in counts]
    assert all(d["held_out_episodes"] == [] for d in run["datasets"])
    assert run["episodes_per_dataset"] == counts
    assert [c["stride"] for c in run["chunks"]] == [3, 3, 3]  # 15 -> 5 fps
    # the augmented episodes trained on are copies of exactly the robot demos trained on (augment's records)
    source = {r["episode_index"]: r["source_episode"] for r in _meta(data["augmented"])["augmentation"]["episodes"]}
    sources = [source[e] for e in run["datasets"][2]["train_episodes"]]
    assert sorted(set(sources)) == run["datasets"][1]["train_episodes"]
    # the held-out demos are neither a training dataset nor a copy of a training demo
    assert str(data["held_out"]) not in {d["dataset"] for d in run["datasets"]}
    held, robot = load_dataset(data["held_out"]), load_dataset(data["robot"])
    for e in range(held.num_episodes):
        s = held.episode(e)["observation.state"]
        for r in range(robot.num_episodes):
            assert not np.allclose(s, robot.episode(r)["observation.state"], atol=1e-3), (e, r)

    rows = [json.loads(line) for line in (runs[STEPS] / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == list(range(1, STEPS + 1))
    first, last = (float(np.mean([r["loss"] for r in part])) for part in (rows[:10], rows[-10:]))
    assert last <= 0.5 * first, (first, last)
    err = {}
    for steps, path in runs.items():
        res = json.loads(_unidex("eval", "--run", path, "--dataset", data["held_out"], "--json"))
        assert res["dataset"] == str(data["held_out"]) and res["evaluated"] == "all episodes of the dataset"
        assert res["windows"] == 24 and res["dataset_hands"] == [HAND]  # every frame of the 2 x 12-frame demos
        assert set(res["fingertip_error_mm_by_hand"]) == {HAND} and set(res["fingertip_error_mm_by_side"]) == {"right"}
        assert all(math.isfinite(v) for v in (res["fingertip_error_mm"], res["fingertip_error_mm_by_hand"][HAND],
                                              res["fingertip_error_mm_by_side"]["right"], res["action_mse"]))
        err[steps] = res["fingertip_error_mm"]
    assert err[STEPS] <= 0.5 * err[1], err
