"""Calibration files, the calibration session (same engine as convert) and the web GUI in a real browser."""

from __future__ import annotations

import json
import shutil
import socket
import time
from pathlib import Path

import numpy as np
import pytest

from unidex_core.calibration import Calibration, load_calibration, save_calibration
from unidex_core.errors import SpecError
from unidex_core.specs import Offset


@pytest.fixture(scope="module")
def _installed():
    from unidex_core import registry as reg_mod

    reg = reg_mod.build_registry(discover=True)
    if "h2o" not in reg.sources.names() or "inspire" not in reg.hands.names():
        pytest.skip("needs the h2o source and inspire hand plugins installed (make test installs them)")
    return reg


@pytest.fixture
def registry(_installed):
    from unidex_core import registry as reg_mod

    prev = reg_mod.set_registry(_installed)
    yield _installed
    reg_mod.set_registry(prev)


@pytest.fixture(scope="module")
def h2o_root(tmp_path_factory):
    from unidex_core.synthetic import make_recording
    from unidex_sources.h2o.synthetic import write_synthetic

    root = tmp_path_factory.mktemp("h2o")
    write_synthetic(make_recording(frames=12, size=(160, 120)), root)
    return root


def _session(registry, root, hand="inspire", frames="0:8"):
    from unidex_core.gui.session import CalibrationSession, load_session_frames
    from unidex_core.sources import open_reader

    data = load_session_frames(open_reader("h2o"), root, "right", frames=frames)
    return CalibrationSession(registry.hands.get(hand), "right", "h2o", data)


def test_calibration_file_round_trip_and_rejections(tmp_path):
    cal = Calibration(source="h2o", hand="inspire", side="right", offset=Offset(xyz=(0.01, 0, 0), rpy=(0, 0.1, 0)))
    p = save_calibration(cal, tmp_path / "c.json")
    assert load_calibration(p, hand="inspire", side="right", source="h2o") == cal
    with pytest.raises(SpecError, match="field 'hand' is 'inspire' but this run needs 'shadow'"):
        load_calibration(p, hand="shadow")
    data = json.loads(p.read_text())
    data["version"] = 99
    (tmp_path / "v.json").write_text(json.dumps(data))
    with pytest.raises(SpecError, match="field 'version' is 99"):
        load_calibration(tmp_path / "v.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(SpecError, match="not valid JSON"):
        load_calibration(tmp_path / "bad.json")
    data["version"] = 1
    data["offset"] = {"xyz": [0, 0], "rpy": [0, 0, 0]}
    (tmp_path / "o.json").write_text(json.dumps(data))
    with pytest.raises(SpecError, match="offset.xyz"):
        load_calibration(tmp_path / "o.json")


def _v1_file(path, **extra):
    """A calibration file as version 1 wrote it: smoothing in frames, no fps."""
    data = {"format": "unidex-calibration", "version": 1, "source": "h2o", "hand": "inspire", "side": "right",
            "offset": {"xyz": [0.01, 0.0, 0.0], "rpy": [0.0, 0.1, 0.0]},
            "ik": {"w_rest": 2e-6, "smoothing": 3.0}, "library_version": "0.1.0", "frames": ["s/000:0-7"],
            "residual_before_mm": 4.0, "residual_after_mm": 2.0, "method": "auto", **extra}
    path.write_text(json.dumps(data))
    return path


def test_old_frame_based_calibration_file_converts_on_read(tmp_path):
    from unidex_core.calibration import VERSION

    assert VERSION == 2
    with pytest.warns(UserWarning, match="no fps: assuming 30 fps"):
        cal = load_calibration(_v1_file(tmp_path / "v1.json"), hand="inspire", side="right", source="h2o")
    assert cal.version == 2 and cal.ik == {"w_rest": 2e-6, "smoothing_s": pytest.approx(3.0 / 30)}
    assert cal.fps is None and cal.offset.xyz == (0.01, 0.0, 0.0) and cal.method == "auto"
    # a frame rate in the file is used (no warning)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cal60 = load_calibration(_v1_file(tmp_path / "v1_60.json", fps=60))
    assert cal60.ik["smoothing_s"] == pytest.approx(3.0 / 60) and cal60.fps == 60
    # saved again it is a version 2 file in seconds, read without conversion
    p = save_calibration(cal, tmp_path / "v2.json")
    data = json.loads(p.read_text())
    assert data["version"] == 2 and data["ik"]["smoothing_s"] == pytest.approx(0.1) and "smoothing" not in data["ik"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_calibration(p) == cal
    # a smoothing that is not a number is an error naming the field
    bad = json.loads(_v1_file(tmp_path / "b.json").read_text())
    bad["ik"]["smoothing"] = "three"
    (tmp_path / "b.json").write_text(json.dumps(bad))
    with pytest.raises(SpecError, match="ik.smoothing"), pytest.warns(UserWarning):
        load_calibration(tmp_path / "b.json")


def test_old_calibration_file_smoothing_reaches_the_retargeter(registry, tmp_path):
    from unidex_core.retarget import RetargetConfig

    with pytest.warns(UserWarning, match="assuming 30 fps"):
        cal = load_calibration(_v1_file(tmp_path / "v1.json"))
    cfg = RetargetConfig(hand=registry.hands.get("inspire"), side="right", **cal.ik)
    assert cfg.smoothing_frames(30) == pytest.approx(3.0) and cfg.smoothing_frames(60) == pytest.approx(6.0)


def test_session_resolves_through_retargeter_and_auto_lowers_residual(registry, h2o_root, tmp_path):
    s = _session(registry, h2o_root)
    r0 = s.mean_residual_mm()
    s.set_offset(Offset(xyz=(0.05, 0.0, 0.0), rpy=s.offset.rpy))
    assert s.mean_residual_mm() != pytest.approx(r0)
    s.reset()
    assert s.mean_residual_mm() == pytest.approx(r0)
    s.auto()
    assert s.mean_residual_mm() < r0
    p = s.save(tmp_path / "auto.json")
    cal = load_calibration(p, hand="inspire", side="right", source="h2o")
    assert cal.method == "auto" and cal.residual_after_mm < cal.residual_before_mm
    assert cal.fps == pytest.approx(30.0)  # the clip's frame rate, for what ik settings mean in time
    assert cal.frames == ["subject1/h1/0/000:0-7"] or cal.frames[0].endswith(":0-7")
    verts, faces = s.robot_mesh(0)
    assert verts.shape[1] == 3 and faces.shape[1] == 3 and np.isfinite(verts).all()


def test_calibrate_auto_cli_writes_file(registry, h2o_root, tmp_path):
    from click.testing import CliRunner

    from unidex_core.cli import cli

    out = tmp_path / "cli.json"
    r = CliRunner().invoke(cli, ["calibrate", "--source", "h2o", "--hand", "inspire", "--input", str(h2o_root),
                                 "--frames", "0:6", "--auto", "--save-to", str(out), "--json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output)
    assert summary["residual_after_mm"] < summary["residual_before_mm"]
    assert load_calibration(out).hand == "inspire"
    r = CliRunner().invoke(cli, ["calibrate", "--source", "h2o", "--hand", "inspre", "--input", str(h2o_root),
                                 "--auto"])
    assert r.exit_code == 1 and "did you mean 'inspire'" in r.output


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.integration
def test_gui_slider_moves_hand_and_save_writes_file(registry, h2o_root, tmp_path):
    pytest.importorskip("viser", reason="the calibration GUI needs viser (pip install 'unidex-core[gui]')")
    sync_api = pytest.importorskip("playwright.sync_api", reason="the browser test needs playwright")
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("the browser test needs Debian's chromium (apt-get install chromium)")
    from unidex_core.gui.app import CalibrationApp

    s = _session(registry, h2o_root, frames="0:6")
    save_to = tmp_path / "gui.json"
    app = CalibrationApp(s, port=_free_port(), save_to=str(save_to))
    try:
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=[
                "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"])
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(f"http://127.0.0.1:{app.port}/")
            page.get_by_text("mean residual").first.wait_for(timeout=60000)
            q0, off0 = s.solve().q.copy(), s.offset
            slider = page.get_by_role("slider").first
            slider.focus()
            for _ in range(25):
                page.keyboard.press("ArrowRight")
            shown = float(slider.get_attribute("aria-valuenow"))
            assert shown > off0.xyz[0] + 0.02, "the x slider did not move"
            deadline = time.time() + 60  # every step re-solves; the server catches up with the browser
            while time.time() < deadline and abs(s.offset.xyz[0] - shown) > 1e-9:
                time.sleep(0.2)
            assert s.offset.xyz[0] == pytest.approx(shown), "moving the x slider did not change the offset"
            assert not np.allclose(s.solve().q, q0, equal_nan=True), "the robot hand did not move"
            page.screenshot(path=str(tmp_path / "calibration-gui.png"))
            page.get_by_role("button", name="Save").click()
            deadline = time.time() + 20
            while time.time() < deadline and not save_to.exists():
                time.sleep(0.2)
            browser.close()
        cal = load_calibration(save_to, hand="inspire", side="right", source="h2o")
        assert cal.offset.xyz[0] == pytest.approx(s.offset.xyz[0])
        art = Path(__file__).parent / "artifacts"
        art.mkdir(exist_ok=True)
        shutil.copyfile(tmp_path / "calibration-gui.png", art / "calibration-gui.png")
    finally:
        app.stop()
