"""HandSpec.resolve_offset, the one rule for which dummy-base offset applies, against the documented precedence
(user override > the hand's entry for the source > the source's entry for the hand > the hand's ``default``)
and the example hand's TOML values; the source's entries are written here by hand."""

from __future__ import annotations

import pytest

from unidex_core.errors import UnknownNameError
from unidex_core.retarget.config import RetargetConfig
from unidex_core.specs import Offset

# plugins/unidex-hands-example/hand.toml, [sides.right.retarget]
HOT3D = Offset(xyz=(0.01, 0.0, 0.0), rpy=(0.0, 0.0, 1.5708))
DEFAULT = Offset(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0))


def test_the_source_entry_then_the_default(example_spec):
    assert example_spec.resolve_offset("right", "hot3d") == HOT3D
    assert example_spec.resolve_offset("right", "taco") == DEFAULT  # no entry for taco
    assert example_spec.resolve_offset("right") == DEFAULT
    assert example_spec.resolve_offset("left", "hot3d") == DEFAULT  # the left side declares only a default


def test_an_override_wins_even_when_it_is_zero(example_spec):
    user = Offset(xyz=(0.0, 0.02, 0.0), rpy=(0.1, 0.0, 0.0))
    assert example_spec.resolve_offset("right", "hot3d", user) == user
    assert example_spec.resolve_offset("right", "hot3d", Offset()) == Offset()  # not skipped for being zero


def test_retarget_config_uses_the_same_rule(example_spec):
    assert RetargetConfig(hand=example_spec, side="right", source="hot3d").resolved_offset() == HOT3D
    user = Offset(xyz=(0.0, 0.0, 0.01))
    assert RetargetConfig(hand=example_spec, side="right", source="hot3d", offset=user).resolved_offset() == user


def test_an_unknown_side_names_the_valid_ones(example_spec):
    with pytest.raises(UnknownNameError, match="Unknown side 'middle' of hand 'example'.*left, right"):
        example_spec.resolve_offset("middle", "hot3d")


# --- offsets a source contributes for hands it knows (SourceSpec.hand_offsets) --------------------
CONTRIBUTED = Offset(xyz=(0.1, 0.2, 0.3), rpy=(0.0, 0.0, 0.5))


def _registry(*hand_specs, sources=()):
    import types

    from unidex_core import hookimpl
    from unidex_core.registry import build_registry

    hands, srcs = types.ModuleType("hands"), types.ModuleType("srcs")

    @hookimpl
    def register_hands(register):
        for s in hand_specs:
            register(s)

    @hookimpl
    def register_sources(register):
        for s in sources:
            register(s)

    hands.register_hands, srcs.register_sources = register_hands, register_sources
    return build_registry(discover=False, extra_plugins=[("hands", hands), ("srcs", srcs)])


def _source(name, hand_offsets):
    from unidex_core.specs import SourceSpec

    return SourceSpec(name=name, display_name=name, reader="json:loads", hand_offsets=hand_offsets)


def test_a_source_contributes_an_offset_for_a_known_hand(example_spec):
    src = _source("foo", {"example": {"right": {"xyz": [0.1, 0.2, 0.3], "rpy": [0.0, 0.0, 0.5]}},
                          "not_installed": {"left": {}}})  # unused: that hand is not installed
    reg = _registry(example_spec, sources=[src])
    assert reg.failures == []
    spec = reg.hands.get("example")
    assert spec.resolve_offset("right", "foo") == CONTRIBUTED
    assert spec.offset_origin("right", "foo") == (CONTRIBUTED, "source 'foo' (plugin 'srcs' (distribution unknown))",
                                                  None)
    assert spec.offset_origin("right", "taco") == (DEFAULT, "hand 'example'", "default")
    assert spec.resolve_offset("left", "foo") == DEFAULT  # none given for the left side: the hand's default
    assert spec.resolve_offset("right", "taco") == DEFAULT  # other sources unchanged
    user = Offset(xyz=(0.0, 0.0, 0.01))
    assert spec.resolve_offset("right", "foo", user) == user  # an override still wins
    assert RetargetConfig(hand=spec, side="right", source="foo").resolved_offset() == CONTRIBUTED


def test_the_hands_own_entry_wins_over_the_sources(example_spec):
    # the example hand's right side has its own hot3d entry, its left side none
    src = _source("hot3d", {"example": {"right": CONTRIBUTED, "left": CONTRIBUTED}})
    spec = _registry(example_spec, sources=[src]).hands.get("example")
    assert spec.resolve_offset("right", "hot3d") == HOT3D
    assert spec.offset_origin("right", "hot3d").describe() == "hand 'example' entry 'hot3d'"
    assert spec.resolve_offset("left", "hot3d") == CONTRIBUTED
    assert spec.offset_origin("left", "hot3d").by.startswith("source 'hot3d'")


def test_show_hand_says_which_offset_is_used_and_where_it_comes_from(example_spec, unidex_registry):
    import json

    from click.testing import CliRunner

    from unidex_core import registry
    from unidex_core.cli import cli

    registry.set_registry(_registry(example_spec, sources=[
        _source("hot3d", {"example": {"right": CONTRIBUTED, "left": CONTRIBUTED}})]))
    res = CliRunner().invoke(cli, ["show-hand", "example", "--json"])
    assert res.exit_code == 0, res.output
    sides = json.loads(res.output)["sides"]
    right, left = sides["right"]["calibrations"], sides["left"]["calibrations"]
    assert right["hot3d"]["xyz"] == list(HOT3D.xyz) and right["hot3d"]["from"].startswith("hand 'example'")
    assert right["hot3d"]["overrides"].startswith("source 'hot3d'")
    assert left["hot3d"]["xyz"] == list(CONTRIBUTED.xyz) and left["hot3d"]["from"].startswith("source 'hot3d'")
    text = CliRunner().invoke(cli, ["show-hand", "example"]).output
    assert "(the hand's entry; source 'hot3d'" in text and "from source 'hot3d'" in text


def test_offsets_for_a_side_the_hand_lacks_are_a_recorded_failure(toy_specs):
    # toy4 has only a right side
    src = _source("foo", {"toy4": {"right": CONTRIBUTED, "left": CONTRIBUTED}})
    reg = _registry(toy_specs["toy4"], sources=[src])
    (fail,) = reg.failures
    assert (fail.name, fail.stage) == ("srcs", "hand_offsets")
    assert "side(s) ['left'] of hand 'toy4', which has only right" in fail.error
    assert reg.hands.get("toy4").resolve_offset("right", "foo") == CONTRIBUTED  # the valid entry is used
    assert reg.sources.names() == ["foo"]  # the source itself still loads


def test_an_exported_urdf_uses_and_names_the_sources_offset(example_spec):
    from unidex_core.kinematics.urdf_export import export_urdf, source_choices
    from unidex_core.urdf_info import parse_urdf_info

    spec = _registry(example_spec, sources=[_source("foo", {"example": {"right": CONTRIBUTED}})]).hands.get("example")
    assert source_choices(spec, "right") == ["default", "foo", "hot3d"]
    assert source_choices(spec, "left") == ["default"]
    xml = export_urdf(spec, "right", "foo")
    joint = parse_urdf_info(xml).joint("dummy_base_joint")
    assert (joint.xyz, joint.rpy) == (CONTRIBUTED.xyz, CONTRIBUTED.rpy)
    assert "dummy base offset of source 'foo' (given by source 'foo'" in xml
