"""``unidex validate-plugin NAME``: the conformance kit on an installed plugin."""

from __future__ import annotations

import json
from importlib import metadata

import pytest
from click.testing import CliRunner

from unidex_core import registry
from unidex_core.cli import cli
from validate_support import blind_detect_plugin, broken_source_plugin, raising_plugin


def run(*args):
    return CliRunner().invoke(cli, ["validate-plugin", *args])


@pytest.fixture
def installed():
    """The registry of the installed first-party h2o source and ability hand (real entry points)."""
    dists = ["unidex-sources-h2o", "unidex-hands-ability"]
    for dist in dists:
        try:
            metadata.distribution(dist)
        except metadata.PackageNotFoundError:
            pytest.skip(f"the first-party plugin {dist} is not installed")
    reg = registry.build_registry(discover=True, allow=dists)
    assert reg.sources.names() == ["h2o"] and reg.hands.names() == ["ability"], reg.failures
    registry.set_registry(reg)
    return reg


def test_a_first_party_source_passes_by_distribution_name(installed):
    res = run("unidex-sources-h2o")
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    assert lines[0].startswith("plugin h2o (distribution unidex-sources-h2o ")
    assert any(ln.startswith("  ok    source h2o: reader read back its synthetic writer's 6 frame(s)") for ln in lines)
    assert "  ok    detect h2o: detect_source recognises the folder its synthetic writer wrote" in lines
    assert lines[-1] == "3 of 3 check(s) passed"


def test_a_first_party_hand_passes_by_entry_point_name_as_json(installed):
    res = run("ability", "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["ok"] is True
    assert [(c["kind"], c["name"], c["ok"]) for c in out["checks"]] == [("load", "ability", True),
                                                                        ("hand", "ability", True)]
    assert set(out["checks"][1]["report"]["sides"]) == {"left", "right"}


def test_the_source_round_trip_measures_the_writer_s_values(installed):
    out = json.loads(run("h2o", "--json").output)
    (src,) = [c for c in out["checks"] if c["kind"] == "source"]
    rt = src["report"]["round_trip"]
    # H2O stores keypoints as text and depth as uint16 millimetres: the documented losses
    assert rt["frames"] == 6 and rt["clips"] == 1
    assert rt["max_keypoint_error_m"] < 1e-5
    assert 0 < rt["max_depth_error_m"] <= 0.0005 + 1e-6
    assert rt["min_mask_agreement"] == 1.0


def test_a_broken_source_fails_naming_the_problem(unidex_registry):
    unidex_registry(broken_source_plugin())
    res = run("broken-h2o")
    assert res.exit_code == 1
    assert "  FAIL  source broken-h2o:" in res.output
    # the unit bug: every keypoint 1000x too far from the camera
    (line,) = [ln for ln in res.output.splitlines() if "keypoints (camera frame) differ" in ln]
    value = float(line.split("by up to ")[1].split(" m")[0])
    assert value > 100  # metres: a 0.1..1 m keypoint times 999
    assert res.output.splitlines()[-1] == "1 of 2 check(s) passed, 1 failed"
    out = json.loads(run("broken-h2o", "--json").output)
    assert out["ok"] is False and [c["ok"] for c in out["checks"]] == [True, False]


def test_a_plugin_whose_hook_raises_fails_with_the_error(unidex_registry):
    unidex_registry(raising_plugin())
    res = run("raising-hands")
    assert res.exit_code == 1
    assert "  FAIL  load raising-hands:" in res.output
    assert "register_hands: RuntimeError: hand.toml not found next to the package" in res.output


def test_an_unknown_name_lists_the_valid_ones(unidex_registry):
    unidex_registry(broken_source_plugin(), raising_plugin())
    res = run("broken-h20")
    assert res.exit_code == 1
    assert "Unknown plugin 'broken-h20'" in res.output
    assert "broken-h2o, raising-hands" in res.output and "did you mean 'broken-h2o'?" in res.output


def test_a_plugin_that_implements_no_hook_fails(unidex_registry):
    import types

    unidex_registry(types.ModuleType("hookless"))  # e.g. an entry point naming the wrong module
    res = run("hookless")
    assert res.exit_code == 1
    assert "  FAIL  load hookless:\n        implements no unidex hook" in res.output


def test_a_detect_hook_blind_to_its_own_layout_fails(unidex_registry):
    unidex_registry(blind_detect_plugin())
    res = run("blind-h2o")
    assert res.exit_code == 1
    assert "  ok    source h2o:" in res.output
    assert ("  FAIL  detect h2o:\n        detect_source answered None for the folder the synthetic writer wrote, "
            "not 'h2o'") in res.output
