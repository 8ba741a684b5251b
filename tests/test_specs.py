"""Hand specs: validation messages name the field, the value and what was expected."""

from __future__ import annotations

import pytest

from conftest import EXAMPLE_TOML, write_toy_hand
from unidex_core.errors import SpecError, UnknownNameError
from unidex_core.specs import HandSpec, Offset, load_hand_spec


def _spec_error(path) -> str:
    with pytest.raises(SpecError) as info:
        load_hand_spec(path)
    assert str(path) in str(info.value)  # every message names the file
    return str(info.value)


def _toy_error(tmp_path, *edits: tuple[str, str], extra: bool = True) -> str:
    """The load error of the one-side toy hand after replacing, in its manifest, each ``old`` (which must be there)
    by ``new`` (first occurrence)."""
    path = write_toy_hand(tmp_path, sides=("right",), extra=extra)
    text = path.read_text()
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    path.write_text(text)
    return _spec_error(path)


def test_example_hand_loads_with_facts_from_its_urdf(example_spec):
    assert example_spec.name == "example"
    assert example_spec.fingers == ("thumb", "index", "middle")
    assert example_spec.dof == {"joints": 6, "active": 5}  # index_pip mimics index_mcp
    assert example_spec.actuated_joints("right")[0] == "thumb_rot"
    assert example_spec.independent_joints("left") == ("thumb_rot", "thumb_flex", "index_mcp", "middle_mcp",
                                                       "middle_pip")
    assert example_spec.source_file == str(EXAMPLE_TOML)
    assert example_spec.side("right").offset_for("hot3d").rpy[2] == pytest.approx(1.5708)
    assert example_spec.side("right").offset_for("taco") == example_spec.side("right").offset_for(None)
    assert example_spec.check_assets() == []


def test_unknown_side_lists_the_valid_ones(toy_specs):
    with pytest.raises(UnknownNameError, match=r"Unknown side 'left' of hand 'toy4'. Registered sides: right$"):
        toy_specs["toy4"].side("left")


def test_fingertips_and_faas_must_agree_on_the_fingers(tmp_path):
    # fingers lists 5, the faas map drives only 4 of them (no little-finger joints)
    path = write_toy_hand(tmp_path, sides=("right",), extra=False)
    text = path.read_text()
    for j in ("little_abd", "little_mcp", "little_pip"):
        text = "\n".join(line for line in text.splitlines() if not line.startswith(j))
    path.write_text(text)
    msg = _spec_error(path)
    assert "sides.right.fingertip_links has 5 entries but sides.right.faas drives 4 fingers" in msg
    assert "(thumb, index, middle, ring)" in msg


def test_fingertip_count_must_match_fingers(tmp_path):
    msg = _toy_error(tmp_path, ('"little_tip"]', "]"), (', ]', "]"))
    assert "sides.right.fingertip_links has 4 entries but fingers lists 5" in msg


@pytest.mark.parametrize(
    "old, new, expected",
    [
        ('index_mcp = { slot = 7, offset = 0.0 }', 'index_mcp = { slot = 28 }',
         "sides.right.faas.index_mcp.slot: slot 28 is reserved (27-31 are kept for future hands) (got 28)"),
        ('index_mcp = { slot = 7, offset = 0.0 }', 'index_mcp = { slot = 40 }',
         "sides.right.faas.index_mcp.slot: Input should be less than 32 (got 40)"),
        ('index_mcp = { slot = 7, offset = 0.0 }', 'index_mcp = { slot = 7, scale = 0.0 }',
         "sides.right.faas.index_mcp.scale: scale must be finite and non-zero, got 0.0 (got 0.0)"),
        ('index_mcp = { slot = 7, offset = 0.0 }', 'index_mcp = { slot = 6 }',
         "faas: joints 'index_abd' and 'index_mcp' both use slot 6"),
        ('name = "toy5"', 'name = "Toy Five"',
         "name: 'Toy Five' is not a lower-case id (letters, digits, '-', '_') (got 'Toy Five')"),
        ('fingers = ["thumb", "index", "middle", "ring", "little"]',
         'fingers = ["index", "thumb", "middle", "ring", "little"]', "fingers: must be in the order thumb,"),
        ('fingers = ["thumb", "index", "middle", "ring", "little"]',
         'fingers = ["thumb", "pointer", "middle", "ring", "little"]', "fingers: unknown finger(s) ['pointer']"),
        ('license = "MIT"\n', "", "license: Field required"),
        ('urdf = "right.urdf"', 'urdf = "right.urdf"\ncolour = "red"',
         "sides.right.colour: Extra inputs are not permitted"),
        ('default = { xyz = [0.0, 0.0, 0.0], rpy = [0.0, 0.0, 0.0] }', 'hot3d = { xyz = [0.0, 0.0, 0.0] }',
         "sides.right.retarget: needs a 'default' entry; has: ['hot3d']"),
        ('urdf = "right.urdf"', 'urdf = "right.urdf"\nR_wrist_canonical = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]',
         "sides.right.R_wrist_canonical: is not a rotation matrix"),
    ],
)
def test_field_errors_name_field_value_and_expectation(tmp_path, old, new, expected):
    assert expected in _toy_error(tmp_path, (old, new))


def test_all_problems_are_reported_at_once(tmp_path):
    msg = _toy_error(tmp_path, ('vendor = "tests"\n', ""), ("slot = 7, ", "slot = 29, "))
    assert "vendor: Field required" in msg and "slot 29 is reserved" in msg


def test_bad_toml_and_missing_file(tmp_path):
    bad = tmp_path / "hand.toml"
    bad.write_text('name = "x"\nfingers = [thumb]\n')
    assert "not valid TOML" in _spec_error(bad)
    assert "cannot read hand spec" in _spec_error(tmp_path / "nope.toml")


def test_links_and_joints_are_checked_against_the_urdf(tmp_path):
    msg = _toy_error(tmp_path, ('"index_tip"', '"index_tipp"'), ('wrist_link = "palm"', 'wrist_link = "hand_base"'))
    assert "sides.right: link 'index_tipp' is not in right.urdf" in msg
    assert "sides.right: link 'hand_base' is not in right.urdf" in msg


def test_faas_map_must_cover_exactly_the_actuated_joints(tmp_path):
    msg = _toy_error(tmp_path, ("metacarpal = { slot = 25 }", "wrist_roll = { slot = 26 }"))
    assert "sides.right.faas misses actuated joint(s) ['metacarpal'] of right.urdf" in msg
    assert "sides.right.faas names joint(s) ['wrist_roll'] that are not actuated in right.urdf" in msg


def test_missing_and_broken_urdf(tmp_path):
    path = write_toy_hand(tmp_path, sides=("right",))
    (tmp_path / "right.urdf").unlink()
    assert "cannot read URDF" in _spec_error(path)
    (tmp_path / "right.urdf").write_text("<robot name='x'><link name='a'/><joint name='j' type='ball'/></robot>")
    assert "type 'ball' is not supported; valid: fixed, revolute, prismatic, continuous" in _spec_error(path)


def test_specs_are_frozen_and_hashable(example_spec):
    with pytest.raises(Exception, match="frozen"):
        example_spec.name = "other"
    assert hash(example_spec) == hash(example_spec.model_copy())
    assert {example_spec: 1}[example_spec] == 1


def test_offset_vector_round_trip():
    o = Offset.from_vector([0.1, 0.2, 0.3, 0.0, 0.0, 1.0])
    assert o.as_vector() == (0.1, 0.2, 0.3, 0.0, 0.0, 1.0)
    assert o.matrix()[:3, 3].tolist() == pytest.approx([0.1, 0.2, 0.3])
    with pytest.raises(SpecError, match="expected 6 numbers"):
        Offset.from_vector([1, 2, 3])


def test_model_validate_without_loader(example_spec):
    data = example_spec.model_dump()
    data["fingers"] = ["thumb", "index"]
    with pytest.raises(Exception, match="fingertip_links has 3 entries but fingers lists 2"):
        HandSpec.model_validate(data)


class _DirReader:
    """A reader factory for the test below: it can read exactly the folders that hold ``toy.marker``."""

    def can_read(self, root) -> bool:
        return (root / "toy.marker").is_file()


@pytest.mark.parametrize("detect", [None, "os.path:isdir"])
def test_source_plugin_hooks_register_the_spec_and_detect(tmp_path, unidex_registry, detect):
    import types

    from unidex_core.specs import SourceSpec, source_plugin_hooks

    spec = SourceSpec(name="toy", display_name="Toy", reader=f"{__name__}:_DirReader")
    plugin = types.ModuleType("toy_source")
    plugin.register_sources, plugin.detect_source = source_plugin_hooks(spec, detect=detect)
    reg = unidex_registry(plugin)
    assert reg.sources.names() == ["toy"] and reg.sources.get("toy").reader == spec.reader
    (tmp_path / "toy.marker").write_text("")
    assert reg.detect_source(tmp_path) == "toy"
    other = tmp_path / "other"
    other.mkdir()
    # the reader's can_read refuses a folder without the marker; os.path.isdir takes any folder
    assert reg.detect_source(other) == (None if detect is None else "toy")
    assert reg.detect_source(tmp_path / "missing") is None


def test_policy_inputs_must_be_known():
    from pydantic import ValidationError

    from unidex_core.specs import PolicySpec

    with pytest.raises(ValidationError, match=r"unknown input\(s\) \['lidar'\]; valid: pointcloud, image, state, "
                                              r"language"):
        PolicySpec(name="p", display_name="P", factory="json:loads", inputs=("pointcloud", "lidar"))
    assert PolicySpec(name="p", display_name="P", factory="json:loads", inputs=("state",)).inputs == ("state",)
