"""The generic six-slider viser app and the retargeting calibration app built on it (no browser: server-side
slider assignments fire the same callbacks a browser does)."""

from __future__ import annotations

import socket

import numpy as np
import pytest

pytest.importorskip("viser", reason="the calibration GUI needs viser (pip install 'unidex-core[gui]')")

from unidex_core.errors import InputError  # noqa: E402
from unidex_core.gui.sliders import PoseSliderApp  # noqa: E402


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Toy(PoseSliderApp):
    def __init__(self, **kw):
        self.applied, self.drawn, self.saved = [], [], 0
        super().__init__("### toy", [(n, -1.0, 1.0, 0.01) for n in "abcdef"], [0.1, 0, 0, 0, 0, 5.0], 4,
                         port=_free_port(), **kw)

    def apply_pose(self, pose):
        self.applied.append(np.array(pose))

    def auto_pose(self):
        return [0.5] * 6

    def reset_pose(self):
        return [0.0] * 6

    def save(self):
        self.saved += 1
        return "/dev/null"

    def redraw(self, extra=""):
        self.drawn.append(self.frame)
        self.status.content = f"frame {self.frame}{extra}"


def test_pose_slider_app_contract():
    app = _Toy()
    try:
        assert app.sliders[5].value == 1.0  # clipped into its range for display
        app.sliders[1].value = 0.3
        assert app.applied and app.applied[-1][1] == pytest.approx(0.3)
        n = len(app.applied)
        app._on_auto()
        np.testing.assert_allclose(app.pose, 0.5)
        assert len(app.applied) == n  # moving the sliders to a fitted pose does not re-apply it
        app.scrubber.value = 3
        assert app.frame == 3 and app.drawn[-1] == 3
        app._on_save()
        assert app.saved == 1 and "saved to" in app.status.content
    finally:
        app.stop()
    with pytest.raises(InputError, match="6 axes"):
        PoseSliderApp("x", [("a", 0, 1, 0.1)], [0.0], 1, port=_free_port())


def test_retargeting_calibration_app_on_the_generic_base(unidex_registry, tmp_path):
    pytest.importorskip("torch", reason="retargeting needs torch")
    h2o = pytest.importorskip("unidex_sources.h2o", reason="needs the h2o source plugin")
    pytest.importorskip("unidex_hands.inspire", reason="needs the inspire hand plugin")
    from unidex_core.registry import HandManifest

    inspire = HandManifest("unidex_hands.inspire:hand.toml", name="inspire")
    from unidex_core.calibration import load_calibration
    from unidex_core.gui.app import CalibrationApp
    from unidex_core.gui.session import CalibrationSession, load_session_frames
    from unidex_core.sources import open_reader
    from unidex_core.synthetic import make_recording
    from unidex_sources.h2o.synthetic import write_synthetic

    reg = unidex_registry(h2o, inspire)
    root = write_synthetic(make_recording(frames=6, size=(80, 60)), tmp_path / "h2o")
    data = load_session_frames(open_reader("h2o"), root, "right", frames="0:4")
    s = CalibrationSession(reg.hands.get("inspire"), "right", "h2o", data)
    app = CalibrationApp(s, port=_free_port(), save_to=str(tmp_path / "c.json"))
    try:
        x0 = s.offset.xyz[0]
        app.sliders[0].value = float(x0 + 0.02)
        assert s.offset.xyz[0] == pytest.approx(x0 + 0.02, abs=1e-3)
        app.w_rest.value = -4.0
        assert s.weights["w_rest"] == pytest.approx(1e-4)
        assert "mean residual" in app.status.content
        app._on_save()
        assert load_calibration(tmp_path / "c.json", hand="inspire").offset.xyz[0] == pytest.approx(s.offset.xyz[0])
        app._on_reset()
        assert s.offset == s.default_offset and app.sliders[0].value == pytest.approx(s.default_offset.xyz[0], abs=1e-3)
    finally:
        app.stop()
