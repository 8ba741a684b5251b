"""The ``unidex`` command line, through click's CliRunner (and a subprocess for the entry point)."""

from __future__ import annotations

import json
import subprocess
import sys
import types

import pytest
from click.testing import CliRunner

from unidex_core import __version__, hookimpl
from unidex_core.cli import cli
from unidex_core.specs import PolicySpec, SourceSpec


@pytest.fixture
def run():
    runner = CliRunner()

    def invoke(*args):
        return runner.invoke(cli, list(args), catch_exceptions=True)

    return invoke


@pytest.fixture
def hands(unidex_registry, example_plugin, toy_specs):
    """A registry with the example hand (as a plugin module) and the two toy hands."""
    toys = types.ModuleType("toy_hands")

    @hookimpl
    def register_hands(register):
        register(toy_specs["toy5"])  # deliberately not in name order
        register(toy_specs["toy4"])

    toys.register_hands = register_hands
    return unidex_registry(toys, example_plugin)


def test_version(run):
    res = run("--version")
    assert res.exit_code == 0 and res.output.strip() == f"unidex {__version__}"


def test_help_lists_the_builtin_commands(run):
    res = run("--help")
    assert res.exit_code == 0
    for cmd in ("list-hands", "list-sources", "list-policies", "show-hand", "plugins", "doctor", "demo", "faas-demo"):
        assert cmd in res.output
    assert run("-h").output == res.output


def test_list_hands_json_sorted(run, hands):
    res = run("list-hands", "--json")
    assert res.exit_code == 0, res.output
    rows = json.loads(res.output)
    assert [r["name"] for r in rows] == ["example", "toy4", "toy5"]
    ex = rows[0]
    assert ex["sides"] == ["left", "right"] and ex["fingers"] == ["thumb", "index", "middle"]
    assert (ex["joints"], ex["active_dof"]) == (6, 5)
    assert rows[1]["sides"] == ["right"]


def test_list_hands_table_and_empty(run, hands, unidex_registry):
    res = run("list-hands")
    lines = res.output.splitlines()
    assert lines[0].split()[:2] == ["NAME", "DISPLAY_NAME"]
    assert [ln.split()[0] for ln in lines[1:]] == ["example", "toy4", "toy5"]
    assert "6 (5 active)" in lines[1]
    unidex_registry()
    res = run("list-hands")
    assert res.exit_code == 0 and "No hands installed" in res.output
    assert json.loads(run("list-hands", "--json").output) == []


def test_list_sources_and_policies_json_sorted(run, unidex_registry):
    plug = types.ModuleType("plug")

    @hookimpl
    def register_sources(register):
        for n in ("taco", "h2o", "hot3d"):
            register(SourceSpec(name=n, display_name=n.upper(), reader="json:loads", modalities=("rgb", "hands")))

    @hookimpl
    def register_policies(register):
        for n in ("dp3", "dp"):
            register(PolicySpec(name=n, display_name=n.upper(), factory="json:loads", inputs=("state",)))

    plug.register_sources, plug.register_policies = register_sources, register_policies
    unidex_registry(plug)
    sources = json.loads(run("list-sources", "--json").output)
    assert [s["name"] for s in sources] == ["h2o", "hot3d", "taco"]
    assert sources[0]["modalities"] == ["rgb", "hands"] and sources[0]["distribution"] is None
    policies = json.loads(run("list-policies", "--json").output)
    assert [p["name"] for p in policies] == ["dp", "dp3"] and policies[0]["inputs"] == ["state"]
    assert [ln.split()[0] for ln in run("list-sources").output.splitlines()] == ["NAME", "h2o", "hot3d", "taco"]
    unidex_registry()
    assert "No sources installed" in run("list-sources").output
    assert "No policies installed" in run("list-policies").output


def test_show_hand_json(run, hands):
    res = run("show-hand", "example", "--json")
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert sorted(d["sides"]) == ["left", "right"]
    right = d["sides"]["right"]
    assert right["root_link"] == "palm"
    assert right["fingertip_links"] == {"thumb": "thumb_tip", "index": "index_tip", "middle": "middle_tip"}
    joints = {j["name"]: j for j in right["joints"]}
    assert list(joints)[:2] == ["thumb_rot", "thumb_flex"]  # URDF order
    assert joints["index_pip"]["mimic"] == {"master": "index_mcp", "multiplier": 1.05, "offset": 0.02}
    assert (joints["index_mcp"]["faas_slot"], joints["index_mcp"]["faas_label"]) == (7, "index.flex1")
    assert (joints["thumb_rot"]["lower"], joints["thumb_rot"]["upper"]) == (-0.2, 1.2)
    assert d["sides"]["left"]["joints"][0]["faas_scale"] == -1.0
    assert sorted(right["calibrations"]) == ["default", "hot3d"]
    only = json.loads(run("show-hand", "example", "--side", "left", "--json").output)
    assert list(only["sides"]) == ["left"]


def test_show_hand_text(run, hands):
    res = run("show-hand", "toy5")
    assert res.exit_code == 0
    assert "Toy toy5 (toy5) by tests; licence MIT" in res.output
    assert "0.9*index_mcp+0.05" in res.output and "25 extra25" in res.output


def test_errors_are_one_line_and_exit_1(run, hands):
    res = run("show-hand", "exampel")
    assert res.exit_code == 1
    assert res.output == ("Error: Unknown hand 'exampel'. Registered hands: example, toy4, toy5 "
                          "(did you mean 'example'?)\n")
    res = run("show-hand", "toy4", "--side", "left")
    assert res.exit_code == 1 and res.output.count("\n") == 1 \
        and "Unknown side 'left' of hand 'toy4'. Registered sides: right" in res.output


def test_debug_raises_instead(run, hands):
    res = run("--debug", "show-hand", "exampel")
    assert res.exit_code == 1
    from unidex_core.errors import UnknownNameError

    assert isinstance(res.exception, UnknownNameError)


def test_entry_point_errors_and_debug_traceback_in_a_subprocess():
    env_code = "from unidex_core.cli import main; main()"
    base = [sys.executable, "-c", env_code]
    env = {**__import__("os").environ, "UNIDEX_LOAD_PLUGINS": ""}
    plain = subprocess.run(base + ["show-hand", "nosuch"], capture_output=True, text=True, env=env, timeout=60)
    assert plain.returncode == 1
    assert plain.stderr.strip().splitlines() == ["Error: Unknown hand 'nosuch'. Registered hands: (none installed)"]
    debug = subprocess.run(base + ["--debug", "show-hand", "nosuch"], capture_output=True, text=True, env=env,
                           timeout=60)
    assert debug.returncode == 1
    assert "Traceback (most recent call last)" in debug.stderr and "UnknownNameError" in debug.stderr


def test_unknown_command_suggests(run):
    res = run("list-hand")
    assert res.exit_code == 2
    assert "No such command 'list-hand' (did you mean 'list-hands'?)" in res.output


def test_registry_error_is_one_line(run, monkeypatch, example_spec):
    """A duplicate hand name (raised while the registry is built) is reported, not a traceback."""
    from unidex_core import registry

    def broken(**kw):
        from unidex_core.errors import DuplicateNameError

        raise DuplicateNameError("hand", "example", "plugin 'a' (distribution x)", "plugin 'b' (distribution y)")

    monkeypatch.setattr(registry, "build_registry", broken)
    res = run("list-hands", "--json")
    assert res.exit_code == 1
    assert res.output.startswith("Error: hand 'example' is registered twice: by plugin 'a' (distribution x)")
    assert res.output.count("\n") == 1


def test_plugins_json_lists_loaded_and_failed(run, unidex_registry, example_plugin):
    typo = types.ModuleType("typo_plugin")

    @hookimpl
    def register_hand(register):  # misspelled hook
        pass

    typo.register_hand = register_hand
    unidex_registry(example_plugin, typo)
    res = run("plugins", "--json")
    assert res.exit_code == 0
    d = json.loads(res.output)
    assert [p["name"] for p in d["loaded"]] == ["unidex_hands_example_under_test"]
    assert d["loaded"][0]["provides"] == {"hands": ["example"]} and d["loaded"][0]["hooks"] == ["register_hands"]
    (fail,) = d["failed"]
    assert fail["name"] == "typo_plugin" and fail["stage"] == "validate" and "register_hand" in fail["error"]
    text = run("plugins").output
    assert "unidex_hands_example_under_test" in text and "FAILED typo_plugin" in text


def test_doctor_json(run, hands):
    res = run("doctor", "--json")
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert d["unidex_core"] == __version__ and d["python"] == sys.version.split()[0]
    assert d["hands"] == ["example", "toy4", "toy5"] and d["plugin_failures"] == [] and d["hand_problems"] == {}
    extras = {e["module"]: e for e in d["extras"]}
    assert list(extras) == sorted(extras)
    assert extras["lerobot"]["install"] == "pip install 'unidex-core[lerobot]'"
    assert extras["viser"]["install"] == "pip install 'unidex-core[gui]'"
    assert all(isinstance(e["present"], bool) for e in extras.values())
    text = run("doctor").output
    assert "no problems found" in text and "hands: example, toy4, toy5" in text


def test_faas_demo_round_trips_every_hand(run, hands):
    res = run("faas-demo", "--samples", "8")
    assert res.exit_code == 0, res.output
    assert "3 hand(s) installed" in res.output
    assert "round trip ok" in res.output
    for name in ("example", "toy4", "toy5"):
        assert f"  {name:<10} right" in res.output
    assert "decoded for toy4/right (cross-hand transfer" in res.output or "decoded for" in res.output


def test_demo_without_hands_fails_clearly(run, unidex_registry):
    unidex_registry()
    for cmd in ("demo", "faas-demo"):
        res = run(cmd)
        assert res.exit_code == 1 and "no hands are installed" in res.output
