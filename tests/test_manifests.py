"""Hand manifests: fields of a side written once at the top level, ``[sides.<side>]`` tables that override
them, and errors that name the shared field or the side. Each manifest is written here by hand; the expected
values are the ones written in it."""

from __future__ import annotations

import pytest

from conftest import _toy_urdf
from unidex_core.errors import SpecError
from unidex_core.specs import FaasJoint, Offset, load_hand_spec

HEAD = """
name = "twin"
display_name = "Twin"
vendor = "tests"
license = "MIT"
upstream = "written by the tests"
fingers = ["thumb", "index"]
wrist_link = "palm"
"""

SHARED = HEAD + """
fingertip_links = ["thumb_tip", "index_tip"]
R_wrist_canonical = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]

[faas]
thumb_cmc = { slot = 0 }
thumb_abd = { slot = 1 }
thumb_mcp = { slot = 2 }
thumb_pip = { slot = 3 }
index_abd = { slot = 6 }
index_mcp = { slot = 7 }
index_pip = { slot = 8 }

[retarget]
default = { xyz = [0.01, 0.0, 0.09] }
h2o = { xyz = [0.1, 0.2, 0.3], rpy = [0.0, 0.0, 1.0] }

[sides.right]
urdf = "right.urdf"
R_wrist_canonical = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]

[sides.left]
urdf = "left.urdf"

[sides.left.faas]
index_abd = { slot = 6, scale = -1.0 }
thumb_mcp = { slot = 2, offset = 0.1 }

[sides.left.retarget]
h2o = { xyz = [-0.1, 0.2, 0.3] }
"""

# the same hand with every side written out in full (the format before shared fields)
FULL = HEAD + """
[sides.right]
urdf = "right.urdf"
fingertip_links = ["thumb_tip", "index_tip"]
R_wrist_canonical = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
[sides.right.faas]
thumb_cmc = { slot = 0 }
thumb_abd = { slot = 1 }
thumb_mcp = { slot = 2 }
thumb_pip = { slot = 3 }
index_abd = { slot = 6 }
index_mcp = { slot = 7 }
index_pip = { slot = 8 }
[sides.right.retarget]
default = { xyz = [0.01, 0.0, 0.09] }
h2o = { xyz = [0.1, 0.2, 0.3], rpy = [0.0, 0.0, 1.0] }

[sides.left]
urdf = "left.urdf"
fingertip_links = ["thumb_tip", "index_tip"]
[sides.left.faas]
thumb_cmc = { slot = 0 }
thumb_abd = { slot = 1 }
thumb_mcp = { slot = 2, offset = 0.1 }
thumb_pip = { slot = 3 }
index_abd = { slot = 6, scale = -1.0 }
index_mcp = { slot = 7 }
index_pip = { slot = 8 }
[sides.left.retarget]
default = { xyz = [0.01, 0.0, 0.09] }
h2o = { xyz = [-0.1, 0.2, 0.3] }
"""


def write_hand(folder, text: str):
    """``folder/hand.toml`` = ``text`` and a two-finger URDF per side (joints thumb_cmc/abd/mcp/pip and
    index_abd/mcp/pip)."""
    folder.mkdir(parents=True, exist_ok=True)
    for side in ("right", "left"):
        (folder / f"{side}.urdf").write_text(_toy_urdf(f"twin_{side}", ("thumb", "index"), mimic=False, extra=False))
    path = folder / "hand.toml"
    path.write_text(text)
    return path


def test_shared_fields_once_with_per_side_overrides(tmp_path):
    spec = load_hand_spec(write_hand(tmp_path, SHARED))
    right, left = spec.side("right"), spec.side("left")
    assert right.fingertip_links == left.fingertip_links == ("thumb_tip", "index_tip")
    assert right.R_wrist_canonical == ((0, 0, 1), (0, 1, 0), (-1, 0, 0))  # the side's own value replaces it
    assert left.R_wrist_canonical == ((1, 0, 0), (0, 1, 0), (0, 0, 1))  # the shared one
    slots = {"thumb_cmc": 0, "thumb_abd": 1, "thumb_mcp": 2, "thumb_pip": 3, "index_abd": 6, "index_mcp": 7,
             "index_pip": 8}
    assert right.faas == {j: FaasJoint(slot=s) for j, s in slots.items()}
    # a side's faas table overrides the shared one joint by joint
    assert left.faas == {**{j: FaasJoint(slot=s) for j, s in slots.items()},
                         "index_abd": FaasJoint(slot=6, scale=-1.0), "thumb_mcp": FaasJoint(slot=2, offset=0.1)}
    # and its retarget table source by source
    assert right.retarget == {"default": Offset(xyz=(0.01, 0.0, 0.09)),
                              "h2o": Offset(xyz=(0.1, 0.2, 0.3), rpy=(0.0, 0.0, 1.0))}
    assert left.retarget == {"default": Offset(xyz=(0.01, 0.0, 0.09)), "h2o": Offset(xyz=(-0.1, 0.2, 0.3))}
    assert spec.resolve_offset("left", "h2o") == Offset(xyz=(-0.1, 0.2, 0.3))
    assert spec.resolve_offset("left", "taco") == Offset(xyz=(0.01, 0.0, 0.09))


def test_the_same_hand_written_out_in_full_is_the_same_spec(tmp_path):
    shared = load_hand_spec(write_hand(tmp_path / "shared", SHARED))
    full = load_hand_spec(write_hand(tmp_path / "full", FULL))
    ignore = {"source_file", "asset_dir"}
    assert shared.model_dump(exclude=ignore) == full.model_dump(exclude=ignore)


def test_an_error_in_a_shared_field_names_the_shared_field_once(tmp_path):
    text = SHARED.replace("index_mcp = { slot = 7 }", "index_mcp = { slot = 27 }")
    with pytest.raises(SpecError) as info:
        load_hand_spec(write_hand(tmp_path, text))
    msg = str(info.value)
    assert msg.startswith(str(tmp_path / "hand.toml") + ": ")
    assert msg.count("faas.index_mcp.slot (shared by the sides): slot 27 is reserved (27-31 are kept for "
                     "future hands)") == 1, msg
    assert "sides.right.faas.index_mcp" not in msg


def test_an_error_in_a_side_override_names_the_side(tmp_path):
    text = SHARED.replace("index_abd = { slot = 6, scale = -1.0 }", "index_abd = { slot = 6, scale = 0.0 }")
    with pytest.raises(SpecError, match=r"sides\.left\.faas\.index_abd\.scale: scale must be finite and non-zero, "
                                        r"got 0\.0") as info:
        load_hand_spec(write_hand(tmp_path, text))
    assert "shared" not in str(info.value)


def test_a_side_table_must_be_a_known_side(tmp_path):
    text = SHARED.replace("[sides.left]", "[sides.middle]").replace("[sides.left.", "[sides.middle.")
    with pytest.raises(SpecError, match=r"sides\.middle\.\[key\]: Input should be 'left' or 'right'"):
        load_hand_spec(write_hand(tmp_path, text))


def test_a_side_missing_its_urdf_is_named(tmp_path):
    text = SHARED.replace('urdf = "left.urdf"\n', "")
    with pytest.raises(SpecError, match=r"sides\.left\.urdf: Field required"):
        load_hand_spec(write_hand(tmp_path, text))


def test_shared_fields_without_any_side(tmp_path):
    text = SHARED.split("[sides.right]")[0]
    with pytest.raises(SpecError) as info:
        load_hand_spec(write_hand(tmp_path, text))
    assert "sides: Field required" in str(info.value)


def test_a_manifest_cannot_set_the_source_contributed_offsets(tmp_path):
    text = SHARED.replace("[faas]", "[source_offsets.foo]\nby = \"me\"\n\n[faas]")
    with pytest.raises(SpecError, match="source_offsets: is set by the registry"):
        load_hand_spec(write_hand(tmp_path, text))


def test_the_third_party_hand_in_the_docs_is_whole_and_conforms(tmp_path):
    """docs/plugins.md shows a whole hand plugin (pyproject, manifest, right URDF): it loads, its entry point
    names the manifest, and it passes the conformance kit (the left URDF is the template's, renamed)."""
    import re

    from conftest import EXAMPLE_PACKAGE, REPO
    from unidex_core.testing import check_hand

    doc = (REPO / "docs" / "plugins.md").read_text()
    blocks = re.findall(r"```(toml|xml)\n(.*?)```", doc, flags=re.S)
    pyproject = next(text for lang, text in blocks if lang == "toml" and "[project]" in text)
    manifest = next(text for lang, text in blocks if lang == "toml" and 'name = "acme"' in text)
    right = next(text for lang, text in blocks if lang == "xml" and "acme_right" in text)
    assert '[project.entry-points."unidex.manifests"]\nacme = "unidex_hands_acme:hand.toml"' in pyproject
    template_right = (EXAMPLE_PACKAGE / "right.urdf").read_text()
    assert right == template_right.replace("example_right", "acme_right")
    (tmp_path / "hand.toml").write_text(manifest)
    (tmp_path / "right.urdf").write_text(right)
    (tmp_path / "left.urdf").write_text((EXAMPLE_PACKAGE / "left.urdf").read_text().replace("example_", "acme_"))
    spec = load_hand_spec(tmp_path / "hand.toml")
    assert spec.name == "acme" and sorted(spec.sides) == ["left", "right"]
    assert spec.side("left").faas["thumb_rot"].scale == -1.0 and spec.side("right").faas["thumb_rot"].scale == 1.0
    check_hand(spec, n_samples=8)
