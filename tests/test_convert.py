"""``unidex convert`` end to end: every source fixture -> a LeRobot dataset (features, shapes, FAAS masks,
episode counts, language), the point clouds (robot hand in, human hand out), frames without a hand,
``--hand all``, bad input, ``--calibration`` and ``--report``.

Executors, kill -9 / resume: tests/test_convert_executors.py; the real lerobot: tests/test_convert_lerobot.py.
"""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest
from click.testing import CliRunner

pytest.importorskip("pyarrow")
pytest.importorskip("torch")

from convert_support import HOT3D_SAMPLE, check_episodes, write_synthetic_h2o  # noqa: E402
from unidex_core import faas  # noqa: E402


def _convert(source, hands, inp, out, points=64, **kw):
    from unidex_core.pipeline import ConvertConfig, EpisodeOptions, convert

    return convert(ConvertConfig(source=source, hands=tuple(hands), input=str(inp), output=str(out),
                                 episode=EpisodeOptions(points=points), **kw))


def _cli(*args):
    from unidex_core.cli import cli

    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=True)


# -- every source ------------------------------------------------------------------------------------
def test_h2o_fixture(tmp_path, installed):
    from unidex_sources.h2o.synthetic import write_h2o

    fx = write_h2o(tmp_path / "h2o")
    s = _convert("h2o", ["shadow", "inspire"], fx.root, tmp_path / "out")
    reader = installed.sources.get("h2o").load()()
    got = check_episodes(tmp_path / "out", reader, fx.root, ["shadow", "inspire"], 64, installed)
    assert s.episodes == 2 and s.frames == 4 and not s.skipped_clips and not s.failed
    assert not any("uneven" in p for p in s.problems)
    clip, ep = got["subject1/h1/0/000/shadow"]
    assert clip.language == "pour milk"
    # the clip covers frames 1-2; the left hand is missing in frame 1: off in the first frame only
    m = ep["observation.faas_mask"]
    assert m[:, 0].all() and m[:, 9].tolist() == [False, True]
    assert json.loads((tmp_path / "out" / "meta" / "info.json").read_text())["fps"] == 30
    meta = json.loads((tmp_path / "out" / "meta" / "unidex.json").read_text())
    assert meta["faas_reference_frame"] == meta["pointcloud"]["frame"] == "source camera (OpenCV)"


def test_problems_of_many_sequences_and_each_parsed_once_to_plan(tmp_path, installed, monkeypatch):
    """The summary lists the reader's problems of the input (in sequence order); checking and planning a
    sequence parse it once, running its clips once more (6 sequences, more than the parse cache keeps)."""
    import shutil

    from unidex_sources.h2o.reader import H2OReader
    from unidex_sources.h2o.synthetic import write_h2o

    fx = write_h2o(tmp_path / "fx")
    root = tmp_path / "h2o"
    for i in range(6):
        shutil.copytree(fx.cam4.parent, root / "subject1" / "h1" / str(i))
    (root / "subject1/h1/1/cam4/depth/000001.png").unlink()
    pose = root / "subject1/h1/4/cam4/hand_pose/000002.txt"
    pose.write_text(" ".join(pose.read_text().split()[:70]))
    want = [str(p) for p in H2OReader().problems(root)]
    assert len(want) == 2 and H2OReader.parse_cache_size < 6
    parsed = []
    parse = H2OReader._parse
    monkeypatch.setattr(H2OReader, "_parse", lambda self, seq: parsed.append(seq.id) or parse(self, seq))
    s = _convert("h2o", ["shadow"], root, tmp_path / "out", points=0)
    assert s.problems == want and s.episodes == 6
    ids = [f"subject1/h1/{i}" for i in range(6)]
    assert parsed == ids + ids  # planning (problems and clips), then running


def test_reference_frame_names_what_the_reader_gives(tmp_path, installed):
    """HOT3D without camera extrinsics places the headset (T_world_device), not a camera: say so."""
    from unidex_sources.hot3d.reader import HEADSET_FRAME
    from unidex_sources.hot3d.synthetic import TIMESTAMPS_NS, write_hot3d

    fx = write_hot3d(tmp_path / "hot3d")
    _convert("hot3d", ["inspire"], fx.root, tmp_path / "out")
    meta = json.loads((tmp_path / "out" / "meta" / "unidex.json").read_text())
    assert meta["faas_reference_frame"] == meta["pointcloud"]["frame"] == HEADSET_FRAME
    assert "headset" in HEADSET_FRAME and "OpenCV" not in HEADSET_FRAME and "camera (" not in HEADSET_FRAME
    assert meta["sequences"][fx.sequence]["reference_frame"] == HEADSET_FRAME
    # with images and a camera pose for every frame: the camera
    fx2 = write_hot3d(tmp_path / "hot3d_cam", with_images=True)
    (fx2.path / "cam_extrinsic").mkdir()
    for t in TIMESTAMPS_NS:
        np.savetxt(fx2.path / "cam_extrinsic" / f"{t}.txt", np.eye(4))
    _convert("hot3d", ["inspire"], fx2.root, tmp_path / "out_cam")
    meta = json.loads((tmp_path / "out_cam" / "meta" / "unidex.json").read_text())
    assert meta["faas_reference_frame"] == "source camera (OpenCV)"
    # images but no extrinsics: T_world_camera is still the headset pose, and so labelled
    fx3 = write_hot3d(tmp_path / "hot3d_rgb", with_images=True)
    _convert("hot3d", ["inspire"], fx3.root, tmp_path / "out_rgb")
    meta = json.loads((tmp_path / "out_rgb" / "meta" / "unidex.json").read_text())
    assert meta["faas_reference_frame"] == HEADSET_FRAME


def test_plan_with_sequences_in_different_frames_names_each():
    from unidex_core.pipeline.convert import _Plan

    plan = _Plan([], reference_frames={"a": "source camera (OpenCV)", "b": "headset"})
    assert plan.reference_frame == "per sequence (sequences.<id>.reference_frame)"
    assert _Plan([], reference_frames={"a": "headset", "b": "headset"}).reference_frame == "headset"


def test_hoi4d_fixture(tmp_path, installed):
    from unidex_sources.hoi4d.synthetic import write_hoi4d

    fx = write_hoi4d(tmp_path / "hoi4d")
    s = _convert("hoi4d", ["shadow"], fx.root, tmp_path / "out", reader_options={"mano_dir": str(fx.mano_dir)})
    reader = installed.sources.get("hoi4d").load()(mano_dir=str(fx.mano_dir))
    got = check_episodes(tmp_path / "out", reader, fx.root, ["shadow"], 64, installed)
    assert s.episodes == len(got) == 2
    ep = got["HOI4D_release/ZY20210800001/H1/C2/N01/S1/s01/T4/000/shadow"][1]
    assert ep["observation.faas_mask"][:, 9].tolist() == [True, False, True]  # left hand lacks 1.pickle
    assert all("Use Shadow" in t for t in __import__("unidex_core.exchange", fromlist=["x"]).load_dataset(
        tmp_path / "out").tasks)


def test_taco_fixture(tmp_path, installed):
    from unidex_sources.taco.synthetic import write_taco

    fx = write_taco(tmp_path / "taco")
    s = _convert("taco", ["inspire"], fx.root, tmp_path / "out", reader_options={"mano_dir": str(fx.mano_dir)})
    reader = installed.sources.get("taco").load()(mano_dir=str(fx.mano_dir))
    got = check_episodes(tmp_path / "out", reader, fx.root, ["inspire"], 64, installed)
    assert s.episodes == 2
    clip, ep = got["Hand_Poses/(dust, roller, pan)/20230927_032/000/inspire"]
    assert clip.language == "dust the pan with the roller"
    assert ep["observation.faas_mask"][:, 9].tolist() == [True, False, True]


def test_hot3d_sample_trajectory_only(tmp_path, installed):
    if not HOT3D_SAMPLE.is_dir():
        pytest.skip(f"the real HOT3D sample is not at {HOT3D_SAMPLE} (clone the repo next to shared/)")
    s = _convert("hot3d", ["shadow", "inspire"], HOT3D_SAMPLE, tmp_path / "out", points=10000)
    reader = installed.sources.get("hot3d").load()()
    got = check_episodes(tmp_path / "out", reader, HOT3D_SAMPLE, ["shadow", "inspire"], None, installed)
    # the default reads one camera stream (Aria RGB 214-1): 34 evenly spaced frames at 30 fps, no warning
    assert s.episodes == 2 and s.frames == 2 * 34
    meta = json.loads((tmp_path / "out" / "meta" / "unidex.json").read_text())
    assert meta["pointcloud"]["points"] == 0  # no depth in the sample: no point-cloud feature
    assert abs(meta["source_fps"] - 30.0) < 0.1 and s.fps == 30
    assert meta["sequences"]["Aria/P0003_c701bd11"]["stream"] == "214-1"
    assert meta["faas_reference_frame"].startswith("HOT3D headset device frame")  # no cam_extrinsic/ in the sample
    assert not any("uneven" in p or "stored as" in p for p in s.problems)
    for _, ep in got.values():
        assert ep["observation.faas_mask"][:, [0, 9]].all()  # both hands tracked throughout
        assert np.isfinite(ep["retarget.residual_mm"]).all()
    # every timestamp (stream=all) interleaves two camera streams 0.1 ms apart: flagged, stored as 61 fps
    every = _convert("hot3d", ["shadow"], HOT3D_SAMPLE, tmp_path / "all", reader_options={"stream": "all"})
    assert every.fps == 61 and every.frames == 68
    assert any("uneven frame spacing" in p for p in every.problems)
    assert any("stored as 61 fps" in p for p in every.problems)


# -- point clouds: the robot hand in, the human hand out ----------------------------------------------
def _robot_fingertips_camera(spec, state):
    """``(T, 5, 3)`` fingertips of the right robot hand that ``state`` describes, in the camera frame."""
    from unidex_core import faas
    from unidex_core.geometry import invert_transform
    from unidex_core.kinematics.numpy_fk import fk_numpy
    from unidex_core.pipeline.episode import wrist_link_in_base

    info = spec.urdf_info("right")
    q, T_cam_wrist = faas.decode(spec, state, sides=["right"])["right"]
    T_cam_base = T_cam_wrist @ invert_transform(wrist_link_in_base(spec, "right"))
    tips = fk_numpy(info, {n: q[:, k] for k, n in enumerate(info.actuated_joints)},
                    spec.side("right").fingertip_links, len(q))
    return np.einsum("bij,bnj->bni", T_cam_base[:, :3, :3], tips) + T_cam_base[:, None, :3, 3]


@pytest.mark.parametrize("with_mask", [True, False], ids=["precomputed-mask", "geometric-mask"])
def test_point_cloud_shows_robot_not_human(tmp_path, installed, with_mask):
    from unidex_core.exchange import load_dataset
    from unidex_core.geometry import invert_transform, transform_points
    from unidex_core.pointcloud import scene_point_cloud
    from unidex_core.sources import BONES

    root = write_synthetic_h2o(tmp_path / "in", frames=8, size=(128, 96), with_mask=with_mask)
    _convert("h2o", ["shadow"], root, tmp_path / "out", points=2000)
    spec = installed.hands.get("shadow")
    ep = load_dataset(tmp_path / "out").episode(0)
    tips = _robot_fingertips_camera(spec, ep["observation.state"])
    frames = list(next(installed.sources.get("h2o").load()().clips(root)).frames())
    assert len(frames) == len(ep["observation.state"]) == 8
    box = installed.sources.get("h2o").crop_box
    for t, f in enumerate(frames):
        P = ep["observation.pointcloud"][t]
        robot = (P[:, 3:] == 0).all(axis=1)  # the robot is rendered in ROBOT_COLOR (black)
        assert robot.sum() > 50, f"frame {t}: only {robot.sum()} robot points"
        # the robot fingertips (as the state poses them, camera frame) have robot points nearby: within
        # 2 cm for all but at most one (a tip can hide behind the hand's own fingers), within 3 cm for all
        d_tip = np.linalg.norm(P[robot][:, None, :3] - tips[t][None], axis=-1).min(axis=0)
        assert (d_tip < 0.02).sum() >= len(d_tip) - 1 and (d_tip < 0.03).all(), \
            f"frame {t}: fingertip distances {np.round(d_tip, 3)}"
        # no scene point within 14 mm of the human hand's bones (capsules of radius 9 mm) ...
        kp = transform_points(invert_transform(f.T_world_camera), f.hand("right").keypoints[None])[0]
        bones = np.concatenate([kp[a] + (kp[b] - kp[a]) * np.linspace(0, 1, 8)[:, None] for a, b in BONES])

        def near_human(X, bones=bones):
            return int((np.linalg.norm(X[:, None, :3] - bones[None], axis=-1).min(axis=1) < 0.014).sum())

        assert near_human(P[~robot]) == 0, f"frame {t}: human-hand points left in the cloud"
        # ... while the raw RGB-D cloud (same crop and size) has plenty there
        raw = scene_point_cloud(f.depth(), f.rgb(), f.K, box=box, n_points=2000)
        assert near_human(raw) > 5


# -- which frames are kept ----------------------------------------------------------------------------
def test_frames_without_hand_trimmed_at_edges_masked_inside_clip_skipped(tmp_path, installed):
    from unidex_core.exchange import load_dataset
    from unidex_core.pipeline.episode import DROP_CLIP, DROP_EDGES, MASKED_NO_HAND

    root = write_synthetic_h2o(tmp_path / "in", sequences=2, frames=10, size=(48, 36), no_hand=(1,),
                               hide={0: np.r_[0, 1, 5, 6]})
    s = _convert("h2o", ["inspire"], root, tmp_path / "out", points=0)
    assert s.episodes == 1
    assert s.skipped_clips == ["subject1/h1/1/000/inspire: no valid hand frames"]
    assert s.dropped == {DROP_EDGES: 2, DROP_CLIP: 10} and s.masked == {MASKED_NO_HAND: 2}
    ds = load_dataset(tmp_path / "out")
    ep = ds.episode(0)
    assert len(ep["observation.state"]) == 8  # frames 2..9
    assert ep["observation.faas_mask"][:, 0].tolist() == [True, True, True, False, False, True, True, True]
    np.testing.assert_allclose(ep["timestamp"], np.arange(8) / s.fps, atol=1e-6)  # the source clock, no gap collapsed
    # the action holds the last present state where the next frame has no hand, and follows it otherwise
    # (joints as stored, wrists in the world frame: T_world_camera @ T_camera_wrist)
    st, act = ep["observation.state"], ep["action"]
    T_world_camera = faas.matrix_from_pose9d(ep["observation.T_world_camera"])
    W = faas.WRIST["right"]

    def world(t):
        return faas.pose9d_from_matrix(T_world_camera[t] @ faas.matrix_from_pose9d(st[t, W]))

    for t, src in ((0, 1), (2, 2), (3, 2), (4, 5), (7, 7)):
        np.testing.assert_array_equal(act[t, faas.JOINTS["right"]], st[src, faas.JOINTS["right"]])
        np.testing.assert_allclose(act[t, W], world(src), atol=1e-5)
    # reported on the command line too
    res = _cli("convert", "--source", "h2o", "--hand", "inspire", "--input", root, "--output", tmp_path / "o2",
               "--points", "0")
    assert res.exit_code == 0, res.output
    assert "skipped subject1/h1/1/000/inspire: no valid hand frames" in res.output
    assert f"dropped 2 frame(s): {DROP_EDGES}" in res.output
    assert f"2 frame(s) written with the mask off: {MASKED_NO_HAND}" in res.output


def test_hand_all(tmp_path, installed):
    from unidex_sources.h2o.synthetic import write_h2o

    fx = write_h2o(tmp_path / "h2o")
    res = _cli("convert", "--source", "h2o", "--hand", "all", "--input", fx.root, "--output", tmp_path / "out",
               "--points", "0", "--json")
    assert res.exit_code == 0, res.output
    summary = json.loads(res.output)
    names = installed.hands.names()
    assert summary["episodes"] == len(names) and sorted(summary["per_hand"]) == names
    reader = installed.sources.get("h2o").load()()
    check_episodes(tmp_path / "out", reader, fx.root, names, None, installed)


# -- bad input ------------------------------------------------------------------------------------------
def test_bad_input(tmp_path, installed):
    from unidex_sources.h2o.synthetic import write_h2o

    fx = write_h2o(tmp_path / "h2o")
    out = tmp_path / "out"
    base = ["convert", "--input", fx.root, "--output", out, "--points", "0"]
    res = _cli(*base, "--source", "h2", "--hand", "shadow")
    assert res.exit_code != 0 and "Unknown source 'h2'" in res.output and "did you mean 'h2o'" in res.output
    res = _cli(*base, "--source", "h2o", "--hand", "shadw")
    assert res.exit_code != 0 and "Unknown hand 'shadw'" in res.output and "did you mean 'shadow'" in res.output
    for bad in (tmp_path / "missing", fx.root / "subject1" / "h1" / "0" / "cam4" / "cam_intrinsics.txt"):
        res = _cli("convert", "--source", "h2o", "--hand", "shadow", "--input", bad, "--output", out)
        assert res.exit_code != 0 and "not a readable folder" in res.output, res.output
    empty = tmp_path / "empty"
    empty.mkdir()
    res = _cli("convert", "--source", "h2o", "--hand", "shadow", "--input", empty, "--output", out)
    assert res.exit_code != 0 and "found no clips" in res.output
    assert not out.exists()
    # the output folder
    assert _cli(*base, "--source", "h2o", "--hand", "shadow").exit_code == 0
    res = _cli(*base, "--source", "h2o", "--hand", "inspire")
    assert res.exit_code != 0 and "already holds a dataset" in res.output and "--resume" in res.output
    res = _cli(*base, "--source", "h2o", "--hand", "inspire", "--resume")
    assert res.exit_code != 0 and "cannot resume" in res.output
    # the refused writer released the folder's lock: the next run may take it at once
    res = _cli(*base, "--source", "h2o", "--hand", "inspire", "--overwrite")
    assert res.exit_code == 0, res.output
    from unidex_core.exchange import load_dataset

    assert list(load_dataset(out).keys) == ["subject1/h1/0/000/inspire"]
    res = _cli(*base, "--source", "h2o", "--hand", "inspire", "--resume")  # nothing left to do
    assert res.exit_code == 0 and "1 already present, resumed" in res.output
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    res = _cli("convert", "--source", "h2o", "--hand", "shadow", "--input", fx.root, "--output", other, "--overwrite")
    assert res.exit_code != 0 and "holds no dataset" in res.output
    assert (other / "notes.txt").read_text() == "mine"


# -- calibration and report ------------------------------------------------------------------------
def test_calibration_file_is_used_and_recorded(tmp_path, installed):
    from unidex_core.calibration import Calibration, save_calibration
    from unidex_core.exchange import load_dataset
    from unidex_core.pipeline.episode import retarget_clip
    from unidex_core.specs import Offset
    from unidex_sources.h2o.synthetic import write_h2o

    fx = write_h2o(tmp_path / "h2o")
    spec = installed.hands.get("inspire")
    default = spec.side("right").offset_for("h2o")
    off = Offset(xyz=tuple(np.add(default.xyz, (0.02, -0.01, 0.03))), rpy=default.rpy)
    cal = save_calibration(Calibration(source="h2o", hand="inspire", side="right", offset=off,
                                       ik={"w_rest": 2e-6}), tmp_path / "cal.json")
    args = ["convert", "--source", "h2o", "--hand", "inspire", "--input", fx.root, "--points", "0"]
    assert _cli(*args, "--output", tmp_path / "default").exit_code == 0
    res = _cli(*args, "--output", tmp_path / "cal", "--calibration", cal)
    assert res.exit_code == 0, res.output
    meta = json.loads((tmp_path / "cal" / "meta" / "unidex.json").read_text())
    assert meta["calibration_files"] == {"inspire/right": str(cal.resolve())}
    np.testing.assert_allclose(meta["calibration"]["inspire"]["right"], off.as_vector())
    assert meta["calibration_ik"] == {"inspire": {"right": {"w_rest": 2e-6}}}
    a = load_dataset(tmp_path / "default").episode(0)["observation.state"]
    b = load_dataset(tmp_path / "cal").episode(0)["observation.state"]
    assert not np.allclose(a[:, :9], b[:, :9])  # the right wrist moved with the offset
    clip = next(installed.sources.get("h2o").load()().clips(fx.root))
    rc = retarget_clip(clip, spec, offsets={"right": off}, source="h2o",
                       retarget_overrides={"right": {"w_rest": 2e-6}})
    np.testing.assert_array_equal(b, rc.frames["observation.state"])
    # a calibration for a hand that is not converted, and one with unknown weights, are refused
    bad = save_calibration(Calibration(source="h2o", hand="shadow", side="right", offset=off), tmp_path / "s.json")
    res = _cli(*args, "--output", tmp_path / "x", "--calibration", bad)
    assert res.exit_code != 0 and "not among --hand inspire" in res.output
    data = json.loads(cal.read_text())
    data["ik"] = {"w_bogus": 1.0}
    (tmp_path / "bogus.json").write_text(json.dumps(data))
    res = _cli(*args, "--output", tmp_path / "y", "--calibration", tmp_path / "bogus.json")
    assert res.exit_code != 0 and "w_bogus" in res.output and "w_rest" in res.output


def test_report_html(tmp_path, installed):
    root = write_synthetic_h2o(tmp_path / "in", frames=6, size=(64, 48))
    res = _cli("convert", "--source", "h2o", "--hand", "shadow,inspire", "--input", root, "--output",
               tmp_path / "out", "--points", "256", "--report", tmp_path / "r" / "report.html")
    assert res.exit_code == 0, res.output
    html = (tmp_path / "r" / "report.html").read_text()
    assert "<h2>inspire</h2>" in html and "<h2>shadow</h2>" in html
    imgs = html.split("src='data:image/png;base64,")[1:]
    assert len(imgs) == 2
    for img in imgs:
        assert base64.b64decode(img.split("'", 1)[0])[:8] == b"\x89PNG\r\n\x1a\n"
    assert "subject1/h1/0/000/shadow" in html and "report:" in res.output
