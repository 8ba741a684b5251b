"""The IK weight fields: one owner (RetargetConfig's field marks); the CLI and the calibration GUI read them."""

from __future__ import annotations

import pytest

from unidex_core.retarget.config import IK_FIELDS, WEIGHT_FIELDS, RetargetConfig


def test_the_marked_fields_are_the_calibration_ik_settings():
    # docs/calibration: a calibration's "ik" may set the weights, the iteration budget, tol and smoothing_s
    assert IK_FIELDS == ("w_rest", "w_prev", "max_iters", "tol", "smoothing_s")
    assert WEIGHT_FIELDS == ("w_rest", "w_prev")
    assert set(IK_FIELDS) <= set(RetargetConfig.model_fields)


def test_the_retarget_cli_has_one_option_per_weight():
    from unidex_core.cli.retarget import retarget_cmd

    opts = {p.name: p for p in retarget_cmd.params}
    for name in WEIGHT_FIELDS:
        assert opts[name].opts == [f"--{name.replace('_', '-')}"] and opts[name].default is None


def test_the_gui_session_starts_from_the_config_defaults_and_refuses_other_names(monkeypatch):
    from unidex_core.errors import InputError
    from unidex_core.gui import session as gs

    monkeypatch.setattr(gs.CalibrationSession, "mean_residual_mm", lambda self: float("nan"))  # no solve here
    spec = type("Spec", (), {"resolve_offset": lambda self, side, source, override=None: override})()
    s = gs.CalibrationSession(spec, "right", "h2o", data=None)
    assert s.weights == {"w_rest": 1e-6, "w_prev": 4e-5}  # RetargetConfig's documented defaults
    assert gs.CalibrationSession(spec, "right", "h2o", data=None, weights={"w_rest": 2e-6}).weights == {
        "w_rest": 2e-6, "w_prev": 4e-5}
    s.set_weight("w_prev", 1e-3)
    assert s.weights["w_prev"] == 1e-3
    with pytest.raises(InputError, match="unknown IK weight 'w_tip'; valid: w_rest, w_prev"):
        s.set_weight("w_tip", 1.0)
