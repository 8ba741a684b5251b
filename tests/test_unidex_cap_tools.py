"""UniDex-Cap tools: ``cap-calibrate --auto`` recovers a known T_RS_VP, the slider GUI, the plugin's commands,
``unidex convert`` end to end, and ``cap-record`` / ``cap-extract-bag`` against stand-ins of the device APIs."""

from __future__ import annotations

import json
import pickle
import socket
import types

import numpy as np
import pytest
from click.testing import CliRunner

pytest.importorskip("unidex_sources.unidex_cap", reason="the unidex-sources-unidex-cap plugin is not importable")

from unidex_core.geometry import rotation_angle, transform_from_xyz_rpy, transform_points  # noqa: E402
from unidex_sources.unidex_cap.calibration import CapCalibration, load_cap_calibration, save_cap_calibration  # noqa: E402
from unidex_sources.unidex_cap.reader import UnidexCapReader  # noqa: E402
from unidex_sources.unidex_cap.synthetic import write_cap_session  # noqa: E402


@pytest.fixture(autouse=True)
def _no_user_calibration(tmp_path, monkeypatch):
    monkeypatch.setenv("UNIDEX_CALIBRATION_DIR", str(tmp_path / "user-calibrations"))


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    return write_cap_session(tmp_path_factory.mktemp("cap") / "session", sides=("right", "left"))


def _about_hand(fx, dxyz, drpy) -> np.ndarray:
    """``T_RS_VP`` perturbed by a motion of the hand itself (about its centroid in the RealSense frame)."""
    from unidex_core.geometry import invert_transform

    j = fx.rs_vp_sample[fx.rs_stems[0]]
    kp = fx.keypoints("right", j)
    c = transform_points(fx.T_RS_VP @ invert_transform(fx.head[j]), kp[None])[0].mean(0)
    C = transform_from_xyz_rpy(c, [0, 0, 0])
    return C @ transform_from_xyz_rpy(dxyz, drpy) @ invert_transform(C) @ fx.T_RS_VP


def _errors(T, truth) -> tuple[float, float]:
    return (float(np.linalg.norm(T[:3, 3] - truth[:3, 3]) * 1e3),
            float(np.degrees(rotation_angle(T[:3, :3], truth[:3, :3]))))


def test_auto_calibration_recovers_the_rig_transform(session, tmp_path):
    from unidex_sources.unidex_cap.cli import cap_calibrate

    start = _about_hand(session, [0.02, -0.015, 0.01], np.radians([6.0, -5.0, 4.0]))
    e0 = _errors(start, session.T_RS_VP)
    assert e0[0] > 15 and e0[1] > 8
    init = save_cap_calibration(CapCalibration.from_matrix(start), tmp_path / "init.json")
    out = tmp_path / "fitted.json"
    r = CliRunner().invoke(cap_calibrate, ["--input", str(session.root), "--auto", "--init", str(init),
                                           "--save-to", str(out), "--json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output)
    cal = load_cap_calibration(out)
    et, er = _errors(cal.matrix(), session.T_RS_VP)
    assert et < 3.0 and er < 2.0, (et, er)
    assert cal.method == "auto" and cal.mount == "head" and len(cal.frames) == 7
    assert summary["residual_after_mm"] < 1.0 < summary["residual_before_mm"]
    assert cal.inlier_fraction > 0.95
    # the reader uses the fitted file: camera-frame keypoints land where the truth puts them
    clip = next(UnidexCapReader(calibration=str(out)).clips(session.root))
    f = next(clip.frames())
    from unidex_core.geometry import invert_transform

    p_true = transform_points(invert_transform(session.T_world_RS[f.key]), f.hand("right").keypoints[None])[0]
    p_fit = transform_points(invert_transform(f.T_world_camera), f.hand("right").keypoints[None])[0]
    assert np.abs(p_fit - p_true).max() < 0.004


def test_fit_survives_table_noise_and_flying_pixels_on_one_hand(tmp_path):
    from unidex_sources.unidex_cap.calib_session import open_session

    fx = write_cap_session(tmp_path / "one", sides=("right",), frames=6, outlier_fraction=0.03, depth_noise_m=0.001,
                           seed=3)
    start = _about_hand(fx, [-0.03, 0.02, 0.02], np.radians([-8, 6, 10]))
    init = save_cap_calibration(CapCalibration.from_matrix(start), tmp_path / "init.json")
    s = open_session(fx.root, init=str(init))
    s.auto()
    et, er = _errors(s.T, fx.T_RS_VP)
    assert et < 3.0 and er < 2.0, (et, er)


def test_plugin_registers_its_commands():
    import click

    import unidex_sources.unidex_cap as plugin

    group = click.Group("unidex")
    plugin.register_commands(cli=group)
    assert {"cap-calibrate", "cap-extract-bag", "cap-record"} <= set(group.commands)
    r = CliRunner().invoke(group, ["cap-calibrate", "--help"])
    assert r.exit_code == 0 and "--auto" in r.output and "--save-to" in r.output and "--port" in r.output


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_slider_gui_moves_the_skeleton_and_saves(session, tmp_path):
    pytest.importorskip("viser", reason="the calibration GUI needs viser (pip install 'unidex-core[gui]')")
    from unidex_sources.unidex_cap.app import RigCalibrationApp
    from unidex_sources.unidex_cap.calib_session import open_session

    s = open_session(session.root, max_frames=3)
    app = RigCalibrationApp(s, port=_free_port(), save_to=str(tmp_path / "gui.json"))
    try:
        assert len(app.sliders) == 6 and app.sliders[0].value == pytest.approx(s.pose[0], abs=1e-3)
        before = s.skeleton_rs(0)["right"].copy()
        app.sliders[0].value = float(s.pose[0] + 0.05)  # server-side assignment fires the slider callback
        np.testing.assert_allclose(s.skeleton_rs(0)["right"] - before, np.tile([0.05, 0, 0], (25, 1)), atol=2e-3)
        assert "median distance" in app.status.content
        app._on_auto()  # the Auto button
        assert _errors(s.T, session.T_RS_VP)[0] < 3.0
        assert app.sliders[0].value == pytest.approx(s.pose[0], abs=1e-3)
        app._on_reset()
        np.testing.assert_allclose(s.T, session.T_RS_VP, atol=1e-9)  # the session's calibration.json
        app._on_save()
        assert load_cap_calibration(tmp_path / "gui.json").mount == "head"
    finally:
        app.stop()


def test_convert_end_to_end_for_one_hand(unidex_registry, session, tmp_path):
    pytest.importorskip("torch", reason="retargeting needs torch")
    pytest.importorskip("pyarrow", reason="the dataset writer needs pyarrow")
    import unidex_sources.unidex_cap
    from unidex_core.cli._app import cli
    from unidex_core.exchange.reader import load_dataset
    from unidex_core.registry import HandManifest

    unidex_registry(unidex_sources.unidex_cap, HandManifest("unidex_hands.inspire:hand.toml", name="inspire"))
    out = tmp_path / "ds"
    r = CliRunner().invoke(cli, ["convert", "--source", "unidex-cap", "--hand", "inspire", "--input", str(session.root),
                                 "--output", str(out), "--points", "1000", "--option", "speed=0.5", "--json",
                                 "--quiet"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output)
    assert summary["episodes"] == 1 and summary["frames"] == 7
    assert any("dropped" in p and "000003" in p for p in summary["problems"])
    ds = load_dataset(out)
    assert ds.num_episodes == 1 and ds.num_frames == 7 and ds.complete
    ep = ds.episode(0)
    assert ep["observation.pointcloud"].shape == (7, 1000, 6)
    assert ep["observation.state"].shape == (7, 82) and np.isfinite(ep["observation.state"]).all()
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["fps"] == 15  # speed 0.5: the 30 fps capture plays at 15 fps
    assert "red box" in ds.episode_task(0)
    # the capture settings (sync, rig calibration, speed) travel into the dataset metadata
    meta = json.loads((out / "meta" / "unidex.json").read_text())
    (seq_meta,) = meta["sequences"].values()
    assert seq_meta["speed"] == 0.5 and seq_meta["mount"] == "head"
    assert seq_meta["frames_dropped_unsynchronised"] == 1
    r = CliRunner().invoke(cli, ["convert", "--source", "unidex-cap", "--hand", "inspire", "--input", str(session.root),
                                 "--output", str(tmp_path / "ds2"), "--option", "speed=fast"])
    assert r.exit_code == 1 and "option 'speed'" in r.output


# -- stand-ins of the device APIs -----------------------------------------------------------------
class _FakeRS:
    """The slice of pyrealsense2 that extract_bag / record_session use, serving synthetic frames."""

    def __init__(self, fx, n: int, clock=None):
        from unidex_core.sources.images import read_gray, read_rgb

        self.fx = fx
        self.color_frames = [read_rgb(fx.root / "color" / f"{s}.jpg") for s in fx.rs_stems[:n]]
        self.depth_frames = [read_gray(fx.root / "depth" / f"{s}.png") for s in fx.rs_stems[:n]]
        self.times = list(fx.rs_times[:n])
        self.clock = clock
        self.stream = types.SimpleNamespace(color="color", depth="depth")
        self.format = types.SimpleNamespace(rgb8="rgb8", bgr8="bgr8", z16="z16")
        self.enabled: list[tuple] = []
        self.from_file, self.real_time = None, True
        rs = self

        class _Frame:
            def __init__(self, data, fmt):
                self._d, self._f = data, fmt

            def get_data(self):
                return self._d

            def get_profile(self):
                return types.SimpleNamespace(format=lambda: self._f)

            def __bool__(self):
                return True

        class _Frameset:
            def __init__(self, k):
                self.k = k

            def get_color_frame(self):
                return _Frame(rs.color_frames[self.k][..., ::-1].copy(), "bgr8")  # BGR: must be flipped

            def get_depth_frame(self):
                return _Frame(rs.depth_frames[self.k], "z16")

            def get_timestamp(self):
                return rs.times[self.k] * 1000.0

        class _Pipeline:
            def __init__(self):
                self.k = 0

            def start(self, cfg):
                K, (w, h) = rs.fx.K, rs.fx.size
                intr = types.SimpleNamespace(width=w, height=h, fx=K[0, 0], fy=K[1, 1], ppx=K[0, 2], ppy=K[1, 2],
                                             model="distortion.inverse_brown_conrady", coeffs=[0.0] * 5)
                stream = types.SimpleNamespace(as_video_stream_profile=lambda: types.SimpleNamespace(
                    get_intrinsics=lambda: intr))
                playback = types.SimpleNamespace(set_real_time=lambda v: setattr(rs, "real_time", v))
                sensor = types.SimpleNamespace(get_depth_scale=lambda: 0.00025)
                dev = types.SimpleNamespace(first_depth_sensor=lambda: sensor, as_playback=lambda: playback)
                return types.SimpleNamespace(get_device=lambda: dev, get_stream=lambda s: stream)

            def try_wait_for_frames(self, timeout_ms):
                if self.k >= len(rs.times):
                    return False, None
                self.k += 1
                if rs.clock is not None:
                    rs.clock.t = rs.times[self.k - 1]
                return True, _Frameset(self.k - 1)

            def stop(self):
                pass

        class _Config:
            def enable_device_from_file(self, path, repeat_playback=True):
                rs.from_file = (path, repeat_playback)

            def enable_stream(self, *args):
                rs.enabled.append(args)

        class _Align:
            def __init__(self, to):
                assert to == "color"

            def process(self, frames):
                return frames

        self.pipeline, self.config, self.align = _Pipeline, _Config, _Align


def test_extract_bag_with_a_stand_in(session, tmp_path):
    from unidex_sources.unidex_cap.realsense import extract_bag, load_saved_frames

    bag = tmp_path / "take.bag"
    bag.write_bytes(b"not a real bag")
    rs = _FakeRS(session, 5)
    out = extract_bag(bag, tmp_path / "extracted", rs=rs)
    assert rs.from_file == (str(bag), False) and rs.real_time is False
    got = load_saved_frames(out)
    assert len(got.stems) == 5 and got.depth_scale == 0.00025
    np.testing.assert_allclose(got.timestamp_s, session.rs_times[:5], atol=1e-9)
    np.testing.assert_allclose(got.K, session.K)
    from unidex_core.sources.images import read_gray, read_rgb

    np.testing.assert_array_equal(read_gray(out / "depth" / "000002.png"), rs.depth_frames[2])
    assert np.abs(read_rgb(out / "color" / "000002.jpg").astype(int) - rs.color_frames[2]).mean() < 4  # RGB, not BGR
    with pytest.raises(Exception, match="pyrealsense2"):
        import importlib.util

        if importlib.util.find_spec("pyrealsense2") is not None:
            pytest.skip("pyrealsense2 is installed")
        extract_bag(bag, tmp_path / "x")


def test_record_with_stand_ins_of_avp_stream_and_pyrealsense2(session, tmp_path):
    import threading

    from unidex_core.sources.inspect import sequence_frames
    from unidex_sources.unidex_cap.record import record_session
    from unidex_sources.unidex_cap.vision_pro import load_vision_pro

    src = load_vision_pro(session.vp_file)
    clock = types.SimpleNamespace(t=0.0)
    clock_fn = lambda: clock.t  # noqa: E731  # the host clock, driven by the RealSense stand-in
    rs = _FakeRS(session, 6, clock=clock)
    with open(session.vp_file, "rb") as fh:
        raw = pickle.load(fh)  # the streamer dicts, in time order
    lock = threading.Lock()

    class FakeStreamer:
        def __init__(self, ip, record=False):
            assert ip == "10.0.0.7" and record is False
            self.i = -1
            self.cache = {}

        def get_latest(self):
            with lock:
                t = clock.t
                i = max(k for k, s in enumerate(raw) if s["timestamp"] <= t) if t >= raw[0]["timestamp"] else 0
                if i not in self.cache:
                    self.cache[i] = {k: v for k, v in raw[i].items() if k != "timestamp"}
                return self.cache[i]

    avp = types.SimpleNamespace(VisionProStreamer=FakeStreamer)
    orig = rs.pipeline.try_wait_for_frames

    def slow(self, timeout_ms):
        import time

        time.sleep(0.03)  # let the poller see each sample
        return orig(self, timeout_ms)

    rs.pipeline.try_wait_for_frames = slow
    out = tmp_path / "recorded"
    s = record_session(out, "10.0.0.7", max_frames=6, avp=avp, rs=rs, clock=clock_fn, language="wave")
    assert s["frames"] == 6 and s["vision_pro_samples"] >= 3
    assert ("color", 1280, 720, "rgb8", 30) in rs.enabled and ("depth", 640, 480, "z16", 30) in rs.enabled
    reader = UnidexCapReader(max_skew=0.05)
    (seq,) = reader.sequences(out)
    fr = sequence_frames(reader, seq)
    assert len(fr) >= 4 and (out / "task.txt").read_text().strip() == "wave"
    f = fr[-1]
    assert f.hand("right").valid
    # the recorded sample is one of the source samples
    d = [np.abs(f.hand("right").keypoints - src.keypoints("right")[i]).max() for i in range(len(src))]
    assert min(d) < 1e-9
    with pytest.raises(Exception, match="not empty"):
        record_session(out, "10.0.0.7", max_frames=1, avp=avp, rs=rs, clock=clock_fn)
