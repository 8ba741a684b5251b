"""The plugin registry: discovery through entry points, isolation of broken plugins, names.

Entry points are faked by monkeypatching ``importlib.metadata.entry_points``; plugins are small
in-process modules.
"""

from __future__ import annotations

import json
import subprocess
import sys
import types
from dataclasses import dataclass
from importlib import metadata

import pytest

from unidex_core import hookimpl, registry
from unidex_core.errors import DuplicateNameError, UnknownNameError
from unidex_core.specs import PolicySpec, SourceSpec


def hand_plugin(*specs, name="plugin"):
    mod = types.ModuleType(name)

    @hookimpl
    def register_hands(register):
        for s in specs:
            register(s)

    mod.register_hands = register_hands
    return mod


@dataclass
class FakeDist:
    name: str
    version: str = "1.0"


class FakeEntryPoint:
    def __init__(self, name, obj, dist, group="unidex", value=None):
        self.name, self.group, self.dist, self._obj = name, group, FakeDist(dist) if dist else None, obj
        self.value = value or f"{name}_module"

    def load(self):
        if isinstance(self._obj, BaseException):
            raise self._obj
        return self._obj


@pytest.fixture
def fake_entry_points(monkeypatch):
    """``install(*eps)`` makes ``importlib.metadata.entry_points(group=G)`` return those of ``eps`` in group G."""

    def install(*eps):
        def entry_points(**kw):
            assert set(kw) == {"group"} and kw["group"] in ("unidex", "unidex.manifests"), kw
            return [ep for ep in eps if ep.group == kw["group"]]

        monkeypatch.setattr(metadata, "entry_points", entry_points)

    return install


def test_discovery_is_blocked_in_the_test_suite(fake_entry_points, example_spec):
    fake_entry_points(FakeEntryPoint("a", hand_plugin(example_spec), "dist-a"))
    assert registry.discovery_blocked()
    assert registry.get_registry().hands.names() == []  # default: no discovery in tests
    assert registry.build_registry(discover=True).hands.names() == ["example"]


def test_discovered_specs_are_stamped_with_plugin_and_distribution(fake_entry_points, example_spec):
    fake_entry_points(FakeEntryPoint("a", hand_plugin(example_spec), "dist-a"))
    reg = registry.build_registry(discover=True)
    spec = reg.hands.get("example")
    assert (spec.plugin, spec.distribution) == ("a", "dist-a")
    (info,) = reg.plugins()
    assert (info.name, info.distribution, info.version) == ("a", "dist-a", "1.0")
    assert info.hooks == ("register_hands",) and info.provides == {"hands": ("example",)}


def test_broken_plugin_is_recorded_and_others_still_load(fake_entry_points, example_spec, toy_specs):
    fake_entry_points(
        FakeEntryPoint("aaa", hand_plugin(toy_specs["toy4"]), "dist-aaa"),
        FakeEntryPoint("broken", ModuleNotFoundError("No module named 'missing_dependency'"), "dist-broken"),
        FakeEntryPoint("zzz", hand_plugin(example_spec), "dist-zzz"),
    )
    reg = registry.build_registry(discover=True)
    assert reg.hands.names() == ["example", "toy4"]
    (fail,) = reg.failures
    assert (fail.name, fail.distribution, fail.stage) == ("broken", "dist-broken", "import")
    assert fail.error == "ModuleNotFoundError: No module named 'missing_dependency'"
    assert "Traceback" in fail.traceback


def test_hook_that_raises_is_isolated(fake_entry_points, example_spec):
    bad = types.ModuleType("bad")

    @hookimpl
    def register_hands(register):
        raise RuntimeError("hand.toml is missing")

    bad.register_hands = register_hands

    @hookimpl
    def register_sources(register):
        register("not a spec")

    bad2 = types.ModuleType("bad2")
    bad2.register_sources = register_sources
    fake_entry_points(FakeEntryPoint("bad", bad, "dist-bad"), FakeEntryPoint("bad2", bad2, None),
                      FakeEntryPoint("good", hand_plugin(example_spec), "dist-good"))
    reg = registry.build_registry(discover=True)
    assert reg.hands.names() == ["example"]
    stages = {f.name: (f.stage, f.error) for f in reg.failures}
    assert stages["bad"] == ("register_hands", "RuntimeError: hand.toml is missing")
    assert stages["bad2"] == ("register_sources", "TypeError: plugin 'bad2': the register() of register_sources "
                                                  "takes a SourceSpec, got str")


def test_a_spec_of_the_wrong_kind_is_a_type_error_naming_the_plugin(fake_entry_points, example_spec):
    """A source registered through the hands hook: the plugin fails (none of its hands is added), the others load."""
    source = SourceSpec(name="acme-cap", display_name="Acme", reader="json:loads", modalities=("rgb",))
    other = example_spec.model_copy(update={"name": "other"})
    mixed = types.ModuleType("mixed")

    @hookimpl
    def register_hands(register):
        register(example_spec)
        register(source)

    mixed.register_hands = register_hands
    fake_entry_points(FakeEntryPoint("mixed", mixed, "dist-mixed"),
                      FakeEntryPoint("good", hand_plugin(other), "dist-good"))
    reg = registry.build_registry(discover=True)
    assert reg.hands.names() == ["other"] and reg.sources.names() == []
    (fail,) = reg.failures
    assert (fail.name, fail.distribution, fail.stage) == ("mixed", "dist-mixed", "register_hands")
    assert fail.error == ("TypeError: plugin 'mixed': the register() of register_hands takes a HandSpec, got "
                          "SourceSpec 'acme-cap'; register a SourceSpec from the register_sources hook")


WRONG_HOOK = """\
from unidex_core import hookimpl
from unidex_core.hookspecs import RegisterHand, RegisterSource
from unidex_core.specs import SourceSpec

SPEC = SourceSpec(name="acme-cap", display_name="Acme", reader="json:loads", modalities=("rgb",))


@hookimpl
def register_hands(register: RegisterHand) -> None:
    register(SPEC)


@hookimpl
def register_sources(register: RegisterSource) -> None:
    register(SPEC)
"""


def test_mypy_reports_a_source_registered_through_the_hands_hook(tmp_path, request):
    """The hooks' ``register`` protocols are typed: mypy flags the hands hook given a SourceSpec (line 10) and
    accepts the same spec given to the sources hook."""
    api = pytest.importorskip("mypy.api")
    plugin = tmp_path / "wrong_hook.py"
    plugin.write_text(WRONG_HOOK)
    cache = request.config.cache.mkdir("mypy") if request.config.cache else tmp_path / "mypy-cache"
    out, err, status = api.run(["--cache-dir", str(cache), "--follow-imports=silent", "--no-error-summary",
                                "--show-error-codes", str(plugin)])
    assert status == 1, (out, err)
    # the path as mypy's cache recorded it (the same module may have been checked from another tmp_path before)
    assert [line.split("wrong_hook.py:", 1)[-1] for line in out.splitlines()] == [
        '10: error: Argument 1 to "__call__" of "RegisterHand" has incompatible type "SourceSpec"; expected "HandSpec"'
        "  [arg-type]"], out


def test_misspelled_hook_fails_validation(fake_entry_points, example_spec):
    typo = types.ModuleType("typo")

    @hookimpl
    def register_hand(register):  # singular: not a hook
        register(example_spec)

    typo.register_hand = register_hand
    fake_entry_points(FakeEntryPoint("typo", typo, "dist-typo"))
    reg = registry.build_registry(discover=True)
    (fail,) = reg.failures
    assert (fail.name, fail.stage) == ("typo", "validate")
    assert "register_hand" in fail.error
    assert reg.hands.names() == [] and reg.plugins() == []


def test_duplicate_hand_names_raise_naming_both_distributions(fake_entry_points, example_spec):
    fake_entry_points(FakeEntryPoint("first", hand_plugin(example_spec), "unidex-hands-example"),
                      FakeEntryPoint("second", hand_plugin(example_spec), "acme-hands"))
    with pytest.raises(DuplicateNameError) as info:
        registry.build_registry(discover=True)
    msg = str(info.value)
    # the first one loaded (entry points load in name order) is named first
    assert ("hand 'example' is registered twice: by plugin 'first' (distribution unidex-hands-example) "
            "and by plugin 'second' (distribution acme-hands)") in msg
    assert "UNIDEX_LOAD_PLUGINS" in msg


def test_duplicate_entry_point_name_is_recorded(fake_entry_points, example_spec, toy_specs):
    fake_entry_points(FakeEntryPoint("same", hand_plugin(example_spec), "dist-1"),
                      FakeEntryPoint("same", hand_plugin(toy_specs["toy4"]), "dist-2"))
    reg = registry.build_registry(discover=True)
    assert reg.hands.names() == ["example"]
    (fail,) = reg.failures
    assert fail.distribution == "dist-2" and "already used by distribution dist-1" in fail.error


def test_unknown_name_lists_choices_and_suggests(example_spec, toy_specs):
    reg = registry.build_registry(discover=False, extra_plugins=[("p", hand_plugin(example_spec, toy_specs["toy5"]))])
    with pytest.raises(UnknownNameError) as info:
        reg.hands.get("exampel")
    assert str(info.value) == "Unknown hand 'exampel'. Registered hands: example, toy5 (did you mean 'example'?)"
    with pytest.raises(KeyError):  # also a KeyError for callers that expect one
        reg.hands.get("wuji")
    with pytest.raises(UnknownNameError, match=r"Registered sources: \(none installed\)$"):
        reg.sources.get("hot3d")


def test_allow_list_environment_variable(monkeypatch, fake_entry_points, example_spec, toy_specs):
    fake_entry_points(FakeEntryPoint("a", hand_plugin(example_spec), "dist-a"),
                      FakeEntryPoint("b", hand_plugin(toy_specs["toy4"]), "unidex-hands-b"),
                      FakeEntryPoint("c", ImportError("never loaded"), "dist-c"))
    monkeypatch.setenv(registry.ENV_ALLOW, "a")
    reg = registry.build_registry(discover=True)
    assert reg.hands.names() == ["example"] and reg.failures == []  # c is not even imported
    monkeypatch.setenv(registry.ENV_ALLOW, " unidex-hands-b , a")  # distribution names work too
    assert registry.build_registry(discover=True).hands.names() == ["example", "toy4"]
    monkeypatch.setenv(registry.ENV_ALLOW, "")  # empty: load none
    reg = registry.build_registry(discover=True)
    assert reg.hands.names() == [] and reg.failures == []
    monkeypatch.delenv(registry.ENV_ALLOW)  # unset: all of them
    reg = registry.build_registry(discover=True)
    assert reg.hands.names() == ["example", "toy4"] and [f.name for f in reg.failures] == ["c"]


def test_sources_and_policies_register_and_load_lazily():
    plug = types.ModuleType("plug")

    @hookimpl
    def register_sources(register):
        register(SourceSpec(name="fake", display_name="Fake", reader="json:loads", modalities=("rgb",)))

    @hookimpl
    def register_policies(register):
        register(PolicySpec(name="dp", display_name="DP", factory="json:nope"))

    plug.register_sources, plug.register_policies = register_sources, register_policies
    reg = registry.build_registry(discover=False, extra_plugins=[("plug", plug)])
    assert reg.sources.names() == ["fake"] and reg.policies.names() == ["dp"]
    import json

    assert reg.sources.get("fake").load() is json.loads
    with pytest.raises(Exception, match="module 'json' has no attribute 'nope'"):
        reg.policies.get("dp").load()


def test_process_registry_helpers(unidex_registry, example_plugin):
    reg = unidex_registry(example_plugin)
    assert registry.get_registry() is reg
    assert registry.get_hand("example").plugin == "unidex_hands_example_under_test"
    with pytest.raises(UnknownNameError):
        registry.get_source("hot3d")
    with pytest.raises(UnknownNameError):
        registry.get_policy("dp")


def test_pytest_plugin_fixture_restores_the_previous_registry(unidex_registry, example_plugin):
    unidex_registry(example_plugin)
    assert registry.get_registry().hands.names() == ["example"]
    unidex_registry()  # a second call replaces it
    assert registry.get_registry().hands.names() == []


def test_conformance_check_on_the_example_hand(example_spec, toy_specs):
    from unidex_core.testing import check_hand

    report = check_hand(example_spec, n_samples=16)
    assert report["sides"]["right"] == {"joints": 6, "mimic": 1, "extra_slots": []}
    assert check_hand(toy_specs["toy5"])["sides"]["left"]["extra_slots"] == [25]


def test_listing_does_not_import_torch():
    """``unidex list-hands`` with every installed plugin loads no torch (checked with -X importtime)."""
    code = "from unidex_core.cli import main; main(['list-hands', '--json'])"
    proc = subprocess.run([sys.executable, "-X", "importtime", "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    modules = [line.rsplit("|", 1)[-1].strip() for line in proc.stderr.splitlines() if line.startswith("import time:")]
    assert "unidex_core.registry" in modules  # the check itself works
    heavy = [m for m in modules if m.split(".")[0] in ("torch", "pytorch_kinematics", "trimesh", "yourdfpy",
                                                       "matplotlib")]
    assert heavy == [], f"list-hands imported {heavy[:5]}"
    # and it listed the hands: exactly the eight first-party ones, each from its own distribution (a
    # listing with no plugin loaded, or one that failed to load, would pass the import check above)
    from hands_support import FIRST_PARTY_DOF

    listed = json.loads(proc.stdout)
    assert sorted(h["name"] for h in listed) == sorted(FIRST_PARTY_DOF), proc.stdout[-2000:]
    for h in listed:
        assert h["distribution"] == f"unidex-hands-{h['name']}"
        assert (h["joints"], h["active_dof"]) == FIRST_PARTY_DOF[h["name"]], h
        assert sorted(h["sides"]) == ["left", "right"]


def test_unknown_policy_message_is_plural_correct():
    reg = registry.build_registry(discover=False)
    with pytest.raises(UnknownNameError, match=r"^Unknown policy 'dp'. Registered policies: \(none installed\)$"):
        reg.policies.get("dp")


# --- hand manifests: entry points of the group unidex.manifests ----------------------------------
@pytest.fixture
def manifest_package(tmp_path, monkeypatch):
    """``make(text) -> (package, path)``: an importable package folder (no Python in it) holding
    ``hand.toml`` = ``text`` and the two-finger URDFs of tests/test_manifests.py."""
    from test_manifests import write_hand

    made = []

    def make(text):
        package = f"acme_hands_{len(made)}_{tmp_path.name.replace('-', '_')}"
        path = write_hand(tmp_path / package / "twin", text)
        made.append(package)
        return f"{package}.twin", path

    monkeypatch.syspath_prepend(str(tmp_path))
    yield make
    for package in made:
        for mod in [m for m in sys.modules if m == package or m.startswith(package + ".")]:
            del sys.modules[mod]


def test_a_manifest_entry_point_registers_a_hand_without_python(fake_entry_points, manifest_package):
    from test_manifests import SHARED

    package, path = manifest_package(SHARED)
    fake_entry_points(FakeEntryPoint("twin", None, "acme-hands", group="unidex.manifests",
                                     value=f"{package}:hand.toml"))
    reg = registry.build_registry(discover=True)
    assert reg.failures == []
    spec = reg.hands.get("twin")
    assert (spec.plugin, spec.distribution, spec.source_file) == ("twin", "acme-hands", str(path))
    assert spec.side("left").faas["index_abd"].scale == -1.0  # the manifest's per-side override
    (info,) = reg.plugins()
    assert (info.name, info.distribution, info.hooks, info.provides) == (
        "twin", "acme-hands", ("register_hands",), {"hands": ("twin",)})


def test_a_bad_manifest_names_distribution_file_field_and_choices(fake_entry_points, manifest_package,
                                                                  example_spec):
    from test_manifests import SHARED

    package, path = manifest_package(SHARED.replace('fingers = ["thumb", "index"]', 'fingers = ["thumb", "pinky"]'))
    fake_entry_points(FakeEntryPoint("twin", None, "acme-hands", group="unidex.manifests",
                                     value=f"{package}:hand.toml"),
                      FakeEntryPoint("other", hand_plugin(example_spec), "dist-other"))
    reg = registry.build_registry(discover=True)
    assert reg.hands.names() == ["example"]  # the others still load
    (fail,) = reg.failures
    assert (fail.name, fail.distribution, fail.stage) == ("twin", "acme-hands", "register_hands")
    assert fail.error.startswith(f"SpecError: {path}, the hand manifest '{package}:hand.toml' (entry point "
                                 "'twin' (group unidex.manifests) of distribution acme-hands): "), fail.error
    assert "fingers: unknown finger(s) ['pinky']; valid: thumb, index, middle, ring, little" in fail.error


@pytest.mark.parametrize("value, expected", [
    ("{package}", "is not of the form 'package:file.toml'"),
    ("no_such_package_xyz:hand.toml", "package 'no_such_package_xyz' of 'no_such_package_xyz:hand.toml' cannot be "
                                      "imported (No module named 'no_such_package_xyz')"),
    ("{package}:hands.toml", "has no file 'hands.toml' ({folder}/hands.toml); TOML files there: hand.toml"),
])
def test_a_manifest_entry_point_that_names_no_manifest(fake_entry_points, manifest_package, value, expected):
    from test_manifests import SHARED

    package, path = manifest_package(SHARED)
    fake_entry_points(FakeEntryPoint("twin", None, "acme-hands", group="unidex.manifests",
                                     value=value.format(package=package)))
    (fail,) = registry.build_registry(discover=True).failures
    assert "entry point 'twin' (group unidex.manifests) of distribution acme-hands" in fail.error
    assert expected.format(folder=path.parent) in fail.error, fail.error


def test_manifest_and_hook_entry_points_share_one_name_space(fake_entry_points, manifest_package, example_spec):
    from test_manifests import SHARED

    package, _ = manifest_package(SHARED)
    fake_entry_points(FakeEntryPoint("same", hand_plugin(example_spec), "dist-hook"),
                      FakeEntryPoint("same", None, "dist-manifest", group="unidex.manifests",
                                     value=f"{package}:hand.toml"))
    reg = registry.build_registry(discover=True)
    assert reg.hands.names() == ["example"]
    (fail,) = reg.failures
    assert fail.distribution == "dist-manifest" and "already used by distribution dist-hook" in fail.error


def test_the_allow_list_applies_to_manifests(fake_entry_points, manifest_package):
    from test_manifests import SHARED

    package, _ = manifest_package(SHARED)
    fake_entry_points(FakeEntryPoint("twin", None, "acme-hands", group="unidex.manifests",
                                     value=f"{package}:hand.toml"))
    assert registry.build_registry(discover=True, allow=["other"]).hands.names() == []
    assert registry.build_registry(discover=True, allow=["acme-hands"]).hands.names() == ["twin"]
