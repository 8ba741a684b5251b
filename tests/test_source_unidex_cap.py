"""The UniDex-Cap reader on sessions built from known world joints: Vision Pro formats and axis conventions,
the 25 -> 21 map, synchronisation, calibration frames, robot-camera viewpoint, speed / fps resampling."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

pytest.importorskip("unidex_sources.unidex_cap", reason="the unidex-sources-unidex-cap plugin is not importable")

from unidex_core.errors import InputError, SpecError  # noqa: E402
from unidex_core.geometry import invert_transform, transform_from_xyz_rpy, transform_points  # noqa: E402
from unidex_core.sources import KEYPOINT_NAMES, SourceReader  # noqa: E402
from unidex_sources.unidex_cap import vision_pro as vpm  # noqa: E402
from unidex_sources.unidex_cap.calibration import (  # noqa: E402
    CapCalibration,
    load_cap_calibration,
    save_cap_calibration,
)
from unidex_sources.unidex_cap.reader import UnidexCapReader  # noqa: E402
from unidex_sources.unidex_cap.synthetic import VP_RATE, write_cap_session  # noqa: E402

FORMATS = ("pickle", "pickle-stacked", "npz", "jsonl")


@pytest.fixture(autouse=True)
def _no_user_calibration(tmp_path, monkeypatch):
    monkeypatch.setenv("UNIDEX_CALIBRATION_DIR", str(tmp_path / "user-calibrations"))


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    root = tmp_path_factory.mktemp("cap")
    return {fmt: write_cap_session(root / fmt, vp_format=fmt, with_arm=fmt == "pickle") for fmt in FORMATS}


def frames_of(reader, root):
    (clip,) = list(reader.clips(root))
    return clip, list(clip.frames())


def sample_index(t: float) -> int:
    return int(round(t * VP_RATE))


# -- Vision Pro ----------------------------------------------------------------------------------
@pytest.mark.parametrize("fmt", FORMATS)
def test_world_joints_are_wrist_at_local_in_every_format(sessions, fmt):
    fx = sessions[fmt]
    tr = vpm.load_vision_pro(fx.vp_file)
    assert tr.format == fmt.split("-")[0] and len(tr) == len(tr.timestamp_s)
    for i, t in enumerate(tr.timestamp_s):
        j = sample_index(t)
        np.testing.assert_allclose(tr.head[i], fx.head[j], atol=1e-9)
        for side in ("left", "right"):
            truth = fx.joints[side][j]
            if np.isnan(truth).all():
                assert not tr.valid(side)[i], (fmt, side, j)
                continue
            assert tr.valid(side)[i]
            np.testing.assert_allclose(tr.joints[side][i], truth[:25], atol=1e-9)
            np.testing.assert_allclose(tr.keypoints(side)[i], vpm.keypoints_from_joints(truth), atol=1e-12)
    assert not tr.valid("left")[[sample_index(t) for t in tr.timestamp_s].index(3)]  # the left hand's gap


def test_streamer_files_hold_wrist_local_fingers(sessions):
    fx = sessions["pickle"]
    with open(fx.vp_file, "rb") as fh:
        raw = pickle.load(fh)
    s = raw[0]
    assert s["right_wrist"].shape == (1, 4, 4) and s["right_fingers"].shape == (25, 4, 4)
    assert s["right_arm"].shape == (27, 4, 4) and s["head"].shape == (1, 4, 4)
    j = sample_index(s["timestamp"])
    world = fx.joints["right"][j]
    np.testing.assert_allclose(s["right_wrist"][0] @ s["right_fingers"], world[:25], atol=1e-12)
    np.testing.assert_allclose(s["right_fingers"][9][:3, 3],  # index tip in the wrist frame
                               transform_points(invert_transform(world[0]), world[9][None, :3, 3])[0], atol=1e-12)
    np.testing.assert_allclose(s["right_arm"][:25], s["right_fingers"], atol=0)


def test_axis_conversions_of_the_app_recording(sessions):
    # ARKit is Y-up: "up" (0, 1, 0) becomes avp_stream's Z-up (0, 0, 1); forward -Z becomes +Y
    up = vpm.avp_from_arkit(np.eye(4) @ np.diag([1.0, 1, 1, 1]))
    np.testing.assert_allclose(up[:3, :3] @ [0, 1, 0], [0, 0, 1])
    np.testing.assert_allclose(vpm.YUP2ZUP[:3, :3] @ [0, 0, -1], [0, 1, 0])
    # the head gets avp_stream's extra rotate_head: Rx(-90 deg) on the right
    H = vpm.avp_head_from_arkit(np.eye(4))
    np.testing.assert_allclose(H[:3, :3], vpm.YUP2ZUP[:3, :3] @ np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]]),
                               atol=1e-12)
    T = transform_from_xyz_rpy([0.1, 1.5, -0.3], [0.3, -0.2, 1.0])
    np.testing.assert_allclose(vpm.arkit_head_from_avp(vpm.avp_head_from_arkit(T)), T, atol=1e-12)
    np.testing.assert_allclose(vpm.arkit_from_avp(vpm.avp_from_arkit(T)), T, atol=1e-12)
    # the jsonl stores the raw ARKit matrices column-major; the reader applies YUP2ZUP to the wrist only
    fx = sessions["jsonl"]
    line = json.loads(fx.vp_file.read_text().splitlines()[0])
    raw_wrist = np.array(line["rightHand"]["wrist"]).reshape(4, 4).T
    raw_tip = np.array(line["rightHand"]["indexTip"]).reshape(4, 4).T
    raw_head = np.array(line["headMatrix"]).reshape(4, 4).T
    assert raw_wrist[3].tolist() == [0, 0, 0, 1]  # column-major decoding gives a proper homogeneous row
    tr = vpm.load_vision_pro(fx.vp_file)
    np.testing.assert_allclose(tr.wrist["right"][0], vpm.YUP2ZUP @ raw_wrist, atol=1e-12)
    np.testing.assert_allclose(tr.joints["right"][0, 9], vpm.YUP2ZUP @ raw_wrist @ raw_tip, atol=1e-12)
    np.testing.assert_allclose(tr.head[0], vpm.YUP2ZUP @ raw_head @ vpm.HEAD_ROTATION, atol=1e-12)
    # the raw head is in the Y-up world: its height is the second coordinate
    assert raw_head[1, 3] == pytest.approx(tr.head[0][2, 3])


def test_25_to_21_keypoint_map():
    names = [vpm.VP_JOINT_NAMES[i] for i in vpm.UNIFIED_FROM_VP]
    assert names[0] == "wrist" and len(set(vpm.UNIFIED_FROM_VP)) == 21
    assert not any("Metacarpal" in n for n in names)
    finger = {"thumb": "thumb", "index": "index", "middle": "middle", "ring": "ring", "little": "little"}
    for unified, vp in zip(KEYPOINT_NAMES[1:], names[1:], strict=True):
        assert vp.startswith(finger[unified.split("_")[0]])
    tips = [vpm.UNIFIED_FROM_VP[i] for i in (4, 8, 12, 16, 20)]
    assert tips == list(vpm.VP_TIPS) and all(vpm.VP_JOINT_NAMES[t].endswith("Tip") for t in tips)
    J = np.zeros((25, 4, 4))
    J[:, :3, 3] = np.arange(75).reshape(25, 3)
    kp = vpm.keypoints_from_joints(J)
    np.testing.assert_array_equal(kp[:, 0] / 3, vpm.UNIFIED_FROM_VP)


def test_pickles_cannot_run_code(tmp_path):
    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    p = tmp_path / "avp_recording.pkl"
    p.write_bytes(pickle.dumps([{"head": Evil()}]))
    with pytest.raises(InputError, match=r"avp_recording\.pkl: refused to load global 'builtins\.print': a Vision Pro"):
        vpm.load_vision_pro(p)


# -- the reader ----------------------------------------------------------------------------------
@pytest.mark.parametrize("fmt", FORMATS)
def test_frames_carry_calibrated_poses(sessions, fmt):
    fx = sessions[fmt]
    reader = UnidexCapReader()
    assert isinstance(reader, SourceReader) and reader.can_read(fx.root)
    clip, fr = frames_of(reader, fx.root)
    assert clip.language == "pick up the red box" and clip.fps == pytest.approx(30.0)
    assert [f.key for f in fr] == [s for s in fx.rs_stems if s != fx.skewed_stem]
    for f in fr:
        j = fx.rs_vp_sample[f.key]
        np.testing.assert_allclose(f.T_world_camera, fx.T_world_RS[f.key], atol=1e-9)
        np.testing.assert_allclose(f.K, fx.K)
        assert f.image_size == fx.size and f.rgb().shape == (fx.size[1], fx.size[0], 3)
        T_camera_world = invert_transform(f.T_world_camera)
        for side in ("left", "right"):
            h = f.hand(side)
            if np.isnan(fx.joints[side][j]).all():
                assert not h.valid
                continue
            kp = fx.keypoints(side, j)
            np.testing.assert_allclose(h.keypoints, kp, atol=1e-9)
            # P_RS = T_RS_VP @ P_VP, P_VP in the head frame
            p_vp = transform_points(invert_transform(fx.head[j]), kp[None])[0]
            np.testing.assert_allclose(transform_points(T_camera_world, h.keypoints[None])[0],
                                       transform_points(fx.T_RS_VP, p_vp[None])[0], atol=1e-9)
            assert np.allclose(h.T_world_hand[:3, 3], kp[0])  # palm frame on the wrist keypoint
    assert not fr[1].hand("left").valid and fr[0].hand("left").valid
    meta = clip.sequence.meta
    assert meta["mount"] == "head" and meta["calibration"]["method"] == "fixture"
    assert meta["frames_dropped_unsynchronised"] == 1 and meta["fps"] == pytest.approx(30.0)


def test_depth_sees_the_hand_where_the_keypoints_are(sessions):
    fx = sessions["pickle"]
    _, fr = frames_of(UnidexCapReader(), fx.root)
    f = fr[0]
    d = f.depth()
    assert d.dtype == np.float32 and d.shape == (fx.size[1], fx.size[0])
    kp_c = transform_points(invert_transform(f.T_world_camera), f.hand("right").keypoints[None])[0]
    u = np.round(f.K[0, 0] * kp_c[:, 0] / kp_c[:, 2] + f.K[0, 2]).astype(int)
    v = np.round(f.K[1, 1] * kp_c[:, 1] / kp_c[:, 2] + f.K[1, 2]).astype(int)
    inside = (u >= 0) & (u < fx.size[0]) & (v >= 0) & (v < fx.size[1])
    assert inside.sum() >= 15
    gap = d[v[inside], u[inside]] - kp_c[inside, 2]
    assert np.median(np.abs(gap)) < 0.015  # the surface is within a finger radius of the joints


def test_world_mount(tmp_path):
    fx = write_cap_session(tmp_path / "w", mount="world", frames=5, skewed=False)
    clip, fr = frames_of(UnidexCapReader(), fx.root)
    assert clip.sequence.meta["mount"] == "world" and len(fr) == 5
    for f in fr:
        np.testing.assert_allclose(f.T_world_camera, invert_transform(fx.T_RS_VP), atol=1e-12)
        kp = fx.keypoints("right", fx.rs_vp_sample[f.key])
        kp_camera = transform_points(invert_transform(f.T_world_camera), f.hand("right").keypoints[None])[0]
        np.testing.assert_allclose(kp_camera, transform_points(fx.T_RS_VP, kp[None])[0], atol=1e-9)


def test_synchronisation_drops_and_reports_skewed_frames(sessions, tmp_path):
    fx = sessions["pickle"]
    probs = UnidexCapReader().problems(fx.root)
    (p,) = [p for p in probs if "dropped" in p.message]
    assert p.severity == "warning" and fx.skewed_stem in p.message and "max_skew 20 ms" in p.message
    _, fr = frames_of(UnidexCapReader(max_skew="0.05"), fx.root)
    assert fx.skewed_stem in [f.key for f in fr]
    # a constant clock offset: nothing matches until it is passed
    shifted = write_cap_session(tmp_path / "shift", frames=5, skewed=False, rs_clock_shift=0.5)
    (err,) = [p for p in UnidexCapReader().problems(shifted.root) if p.severity == "error"]
    assert "clock_offset=0.50" in err.message
    assert list(UnidexCapReader().clips(shifted.root)) == []
    _, fr = frames_of(UnidexCapReader(clock_offset=0.5), shifted.root)
    assert [f.key for f in fr] == shifted.rs_stems
    np.testing.assert_allclose(fr[2].hand("right").keypoints,
                               shifted.keypoints("right", shifted.rs_vp_sample[fr[2].key]))


def test_jsonl_system_time_is_used_with_unix_camera_stamps(tmp_path):
    fx = write_cap_session(tmp_path / "epoch", vp_format="jsonl", frames=5, skewed=False, epoch=1.7e9)
    clip, fr = frames_of(UnidexCapReader(), fx.root)
    assert clip.sequence.meta["vision_pro_clock"] == "systemTime" and len(fr) == 5
    assert UnidexCapReader(vp_clock="relative").problems(fx.root)[0].severity == "error"


def test_speed_and_fps_resampling(sessions):
    fx = sessions["pickle"]
    clip, fr = frames_of(UnidexCapReader(speed="0.5"), fx.root)
    assert clip.fps == pytest.approx(15.0) and len(fr) == 7  # every frame, half the rate: 2x slower
    assert clip.sequence.meta["speed"] == 0.5 and clip.sequence.meta["fps"] == pytest.approx(15.0)
    clip, fr = frames_of(UnidexCapReader(fps=15), fx.root)
    assert clip.fps == pytest.approx(15.0) and [f.key for f in fr] == ["000000", "000002", "000004", "000006"]
    clip, fr = frames_of(UnidexCapReader(speed=0.5, fps=7.5), fx.root)
    assert [f.key for f in fr] == ["000000", "000002", "000004", "000006"]
    with pytest.raises(InputError, match="frames would repeat"):
        list(UnidexCapReader(fps=60).clips(fx.root))
    with pytest.raises(InputError, match="option 'speed'"):
        UnidexCapReader(speed="fast")


def test_robot_camera_viewpoint(sessions, tmp_path):
    fx = sessions["pickle"]
    base_clip, base = frames_of(UnidexCapReader(), fx.root)
    same = tmp_path / "same.json"
    same.write_text(json.dumps(np.eye(4).tolist()))
    _, fr = frames_of(UnidexCapReader(robot_camera=str(same)), fx.root)
    d0, d1 = base[0].depth(), fr[0].depth()
    np.testing.assert_allclose(d1, d0, atol=1e-6)  # the identity view re-renders the same image
    T = transform_from_xyz_rpy([0.05, -0.10, -0.08], [0.15, -0.1, 0.05])  # robot camera in the RealSense frame
    K = np.array([[100.0, 0, 60], [0, 100.0, 45], [0, 0, 1]])
    rc = tmp_path / "robot.json"
    rc.write_text(json.dumps({"T_RS_camera": T.tolist(), "K": K.tolist(), "width": 120, "height": 90}))
    clip, fr = frames_of(UnidexCapReader(robot_camera=str(rc)), fx.root)
    assert clip.sequence.meta["robot_camera"]["image_size"] == [120, 90] or \
        tuple(clip.sequence.meta["robot_camera"]["image_size"]) == (120, 90)
    f, b = fr[0], base[0]
    np.testing.assert_allclose(f.T_world_camera, b.T_world_camera @ T, atol=1e-12)
    assert f.image_size == (120, 90) and f.depth().shape == (90, 120) and f.rgb().shape == (90, 120, 3)
    # every re-rendered pixel is a RealSense point seen from the robot camera
    from unidex_core.pointcloud import backproject

    pts = backproject(f.depth(), None, K, max_depth=None)[:, :3].astype(float)
    world = transform_points(f.T_world_camera, pts[None])[0]
    cloud = backproject(b.depth(), None, b.K, max_depth=None)[None, :, :3].astype(float)
    src = transform_points(b.T_world_camera, cloud)[0]
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(src).query(world[::7])
    assert np.percentile(dist, 95) < 0.01
    # keypoints are unchanged in the world, so in the robot camera they are T^-1 @ P_RS
    np.testing.assert_allclose(f.hand("right").keypoints, b.hand("right").keypoints)
    with pytest.raises(InputError, match="not a rigid transform"):
        bad = tmp_path / "bad.json"
        bad.write_text(json.dumps((2 * np.eye(4)).tolist()))
        UnidexCapReader(robot_camera=str(bad))


def test_calibration_files(tmp_path, sessions):
    T = transform_from_xyz_rpy([0.01, 0.02, 0.03], [0.1, 0.2, 0.3])
    cal = CapCalibration.from_matrix(T, mount="world", method="auto", residual_after_mm=0.4)
    p = save_cap_calibration(cal, tmp_path / "rig.json")
    back = load_cap_calibration(p)
    assert back == cal and np.allclose(back.matrix(), T)
    data = json.loads(p.read_text())
    assert data["format"] == "unidex-cap-calibration" and data["version"] == 1
    for field, value, msg in (("format", "unidex-calibration", "field 'format'"),
                              ("version", 9, "field 'version' is 9"),
                              ("T_RS_VP", (2 * np.eye(4)).tolist(), "T_RS_VP: must be a rigid transform"),
                              ("mount", "belt", "mount")):
        bad = dict(data, **{field: value})
        (tmp_path / "bad.json").write_text(json.dumps(bad))
        with pytest.raises(SpecError, match=msg):
            load_cap_calibration(tmp_path / "bad.json")
    # the option wins over the session's calibration.json; a mount that disagrees is refused
    fx = sessions["pickle"]
    clip, fr = frames_of(UnidexCapReader(calibration=str(p)), fx.root)
    assert clip.sequence.meta["calibration"]["file"] == str(p) and clip.sequence.meta["mount"] == "world"
    np.testing.assert_allclose(fr[0].T_world_camera, invert_transform(T), atol=1e-12)
    with pytest.raises(InputError, match="mount 'world'"):
        list(UnidexCapReader(calibration=str(p), mount="head").clips(fx.root))


def test_missing_calibration_and_bad_files_are_reported(tmp_path):
    fx = write_cap_session(tmp_path / "s", frames=4, skewed=False, write_calibration=False)
    probs = UnidexCapReader().problems(fx.root)
    assert any("no rig calibration" in p.message and p.severity == "warning" for p in probs)
    (fx.root / "timestamps.csv").write_text("frame,when\n000000,0.1\n")
    (p,) = UnidexCapReader().problems(fx.root)
    assert p.severity == "error" and "no timestamp column" in p.message and "timestamp_ms" in p.message
    (fx.root / "timestamps.csv").write_text("frame,timestamp_ms\n0,3\n1,36.3\n")
    _, fr = frames_of(UnidexCapReader(), fx.root)
    assert [f.key for f in fr] == ["000000", "000001"]  # integer frame ids and milliseconds
    msgs = [p.message for p in UnidexCapReader().problems(fx.root)]
    assert any("no row for 2 frame(s)" in m for m in msgs)
    intr = json.loads((fx.root / "intrinsics.json").read_text())
    del intr["fx"]
    (fx.root / "intrinsics.json").write_text(json.dumps(intr))
    (p,) = UnidexCapReader().problems(fx.root)
    assert "missing field(s) ['fx']" in p.message
    with pytest.raises(InputError, match="no option"):
        UnidexCapReader(mano_dir="x")


def test_synthetic_writer_round_trip(tmp_path):
    from unidex_core.synthetic import make_recording
    from unidex_sources.unidex_cap.synthetic import write_synthetic

    rec = make_recording(frames=4, size=(64, 48))
    root = write_synthetic(rec, tmp_path / "demo")
    clip, fr = frames_of(UnidexCapReader(), root)
    assert len(fr) == 4 and clip.language == rec.language
    for t, f in enumerate(fr):
        np.testing.assert_allclose(f.hand("right").keypoints, rec.keypoints["right"][t], atol=1e-9)
        np.testing.assert_allclose(f.T_world_camera, rec.T_world_camera[t], atol=1e-9)
        np.testing.assert_allclose(f.depth(), rec.depth[t], atol=2.6e-4)


def test_source_spec_conforms_and_detects(sessions, tmp_path):
    import unidex_sources.unidex_cap as plugin
    from unidex_core.testing.conformance import check_source

    rt = check_source(plugin.SPEC)["round_trip"]  # the reader on its own synthetic writer's session
    assert rt["frames"] == 6 and rt["max_keypoint_error_m"] < 1e-9 and rt["max_depth_error_m"] < 2.6e-4
    assert plugin.detect_source(sessions["npz"].root.parent) == "unidex-cap"  # sessions found below a root
    assert plugin.detect_source(tmp_path) is None
    reader = UnidexCapReader()
    ids = [s.id for s in reader.sequences(sessions["npz"].root.parent)]
    assert ids == sorted(FORMATS)
    meta = reader.dataset_metadata(sessions["npz"].root.parent)
    assert set(meta) == set(FORMATS) and meta["jsonl"]["vision_pro_format"] == "jsonl"
