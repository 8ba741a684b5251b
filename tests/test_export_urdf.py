"""``unidex export-urdf`` and unidex_core.kinematics.urdf_export, for every installed hand."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from kinematics_support import hand_side_params
from unidex_core.cli import cli
from unidex_core.errors import SpecError, UnknownNameError
from unidex_core.kinematics.numpy_fk import link_poses_numpy
from unidex_core.kinematics.urdf_export import DUMMY_BASE_JOINT, DUMMY_BASE_LINK, export_urdf
from unidex_core.specs import load_hand_spec
from unidex_core.testing.conformance import random_configurations
from unidex_core.urdf_info import parse_urdf_info

yourdfpy = pytest.importorskip("yourdfpy")


def _same_kinematics(a, b):
    assert a.actuated_joints == b.actuated_joints and a.independent_joints == b.independent_joints
    jb = {j.name: j for j in b.joints}
    for j in a.joints:
        assert j == jb[j.name], f"joint {j.name} differs"


def _tip_poses(info, spec, side, q):
    """``(B, n_tips, 4, 4)`` fingertip poses in ``info``'s root frame."""
    poses = link_poses_numpy(info, dict(zip(spec.actuated_joints(side), q.T, strict=True)), len(q))
    return np.stack([poses[t] for t in spec.side(side).fingertip_links], axis=1)


def _load_yourdfpy(path):
    return yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False, build_collision_scene_graph=False)


@pytest.mark.parametrize(("spec", "side"), hand_side_params())
def test_plain_export_is_the_hand_urdf(spec, side, tmp_path):
    xml = export_urdf(spec, side)
    info = parse_urdf_info(xml, "exported")
    orig = spec.urdf_info(side)
    assert info.root_link == orig.root_link and DUMMY_BASE_LINK not in info.links
    assert set(info.links) == set(orig.links)
    _same_kinematics(info, orig)

    path = tmp_path / "hand.urdf"
    path.write_text(xml)
    model = _load_yourdfpy(path)
    assert model.base_link == orig.root_link
    assert set(model.actuated_joint_names) == set(orig.independent_joints)


@pytest.mark.parametrize(("spec", "side"), hand_side_params())
def test_source_export_hangs_the_hand_from_the_dummy_base(spec, side, tmp_path):
    q = random_configurations(spec, side, 5, seed=1)
    plain = _tip_poses(spec.urdf_info(side), spec, side, q)
    for source in sorted(spec.side(side).retarget):
        off = spec.side(side).offset_for(source)
        xml = export_urdf(spec, side, source=source)
        info = parse_urdf_info(xml, f"exported with {source}")
        assert info.root_link == DUMMY_BASE_LINK
        joint = info.joint(DUMMY_BASE_JOINT)
        assert joint.type == "fixed" and joint.parent == DUMMY_BASE_LINK
        assert joint.child == spec.urdf_info(side).root_link
        assert joint.xyz == tuple(off.xyz) and joint.rpy == tuple(off.rpy)  # exact: written with repr()
        orig = {j.name: j for j in spec.urdf_info(side).joints}
        assert {j.name for j in info.joints} == set(orig) | {DUMMY_BASE_JOINT}
        assert all(j == orig[j.name] for j in info.joints if j.name != DUMMY_BASE_JOINT)
        np.testing.assert_allclose(_tip_poses(info, spec, side, q), off.matrix() @ plain, atol=1e-12)

    # and the same through yourdfpy (which applies the mimic joints itself)
    source = sorted(spec.side(side).retarget)[-1]
    path = tmp_path / "dummy.urdf"
    path.write_text(export_urdf(spec, side, source=source))
    model = _load_yourdfpy(path)
    assert model.base_link == DUMMY_BASE_LINK
    names = spec.actuated_joints(side)
    model.update_cfg({n: float(v) for n, v in zip(names, q[0], strict=True) if n in model.actuated_joint_names})
    T_hand_base = spec.side(side).offset_for(source).matrix()
    for k, tip in enumerate(spec.side(side).fingertip_links):
        np.testing.assert_allclose(model.get_transform(tip, DUMMY_BASE_LINK), T_hand_base @ plain[0, k], atol=1e-9)


def test_unknown_and_registered_sources(example_spec):
    with pytest.raises(UnknownNameError, match="Unknown source 'nope'.*default, hot3d"):
        export_urdf(example_spec, "right", source="nope")
    # a registered source without its own entry gets the default offset
    xml = export_urdf(example_spec, "right", source="taco", known_sources=["taco"])
    assert parse_urdf_info(xml).joint(DUMMY_BASE_JOINT).xyz == tuple(example_spec.side("right").retarget["default"].xyz)
    assert "source 'taco' (entry 'default')" in xml
    with pytest.raises(UnknownNameError, match="side"):
        export_urdf(example_spec, "middle")


def _hand_with_mesh(tmp_path):
    import trimesh

    folder = tmp_path / "meshhand"
    (folder / "meshes").mkdir(parents=True)
    trimesh.creation.box(extents=(0.02, 0.07, 0.08)).export(folder / "meshes" / "palm.obj")
    src = load_hand_spec(_example_toml())
    for side in ("right", "left"):
        text = src.urdf_path(side).read_text()
        text = text.replace('<link name="palm"><visual><origin xyz="0 0 0.04"/><geometry><box size="0.02 0.07 0.08"/>',
                            '<link name="palm"><visual><origin xyz="0 0 0.04"/><geometry>'
                            '<mesh filename="meshes/palm.obj"/>')
        (folder / f"{side}.urdf").write_text(text)
    (folder / "hand.toml").write_text(_example_toml().read_text())
    return folder


def _example_toml():
    from kinematics_support import EXAMPLE_TOML

    return EXAMPLE_TOML


def test_mesh_filenames_become_absolute(tmp_path, monkeypatch):
    folder = _hand_with_mesh(tmp_path)
    spec = load_hand_spec(folder / "hand.toml")
    xml = export_urdf(spec, "right", source="hot3d")
    assert 'filename="meshes/palm.obj"' not in xml
    assert f'filename="{(folder / "meshes" / "palm.obj").resolve()}"' in xml
    # the exported file loads (meshes included) from another folder
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "x.urdf").write_text(xml)
    monkeypatch.chdir(elsewhere)
    from unidex_core.kinematics.meshes import load_urdf_geometry

    geo = load_urdf_geometry(elsewhere / "x.urdf")
    assert "palm" in geo.link_names
    np.testing.assert_allclose(np.ptp(geo.links[geo.link_names.index("palm")].vertices, axis=0), [0.02, 0.07, 0.08])


def test_a_name_clash_with_the_dummy_base_is_an_error(tmp_path):
    folder = tmp_path / "clash"
    folder.mkdir()
    src = load_hand_spec(_example_toml())
    for side in ("right", "left"):
        text = src.urdf_path(side).read_text().replace("thumb_tip", "dummy_base")
        (folder / f"{side}.urdf").write_text(text)
    toml = _example_toml().read_text().replace('"thumb_tip"', '"dummy_base"')
    (folder / "hand.toml").write_text(toml)
    spec = load_hand_spec(folder / "hand.toml")
    assert "dummy_base" in export_urdf(spec, "right")  # fine without a source
    with pytest.raises(SpecError, match="already has an element named 'dummy_base'"):
        export_urdf(spec, "right", source="default")


# --- the command line ----------------------------------------------------------------------------
@pytest.fixture
def run(unidex_registry, example_plugin):
    unidex_registry(example_plugin)
    runner = CliRunner()
    return lambda *args: runner.invoke(cli, list(args), catch_exceptions=True)


def test_cli_writes_the_file(run, tmp_path, example_spec):
    out = tmp_path / "right.urdf"
    res = run("export-urdf", "--hand", "example", "--side", "right", "-o", str(out))
    assert res.exit_code == 0, res.output
    assert out.read_text() == export_urdf(example_spec, "right")
    res = run("export-urdf", "--hand", "example", "--side", "right", "-o", str(out), "--source", "hot3d")
    assert res.exit_code == 0, res.output
    info = parse_urdf_info(out.read_text())
    assert info.root_link == DUMMY_BASE_LINK
    assert info.joint(DUMMY_BASE_JOINT).rpy == (0.0, 0.0, 1.5708)
    res = run("export-urdf", "--hand", "example", "--side", "left", "-o", "-")
    assert res.exit_code == 0 and res.output.startswith('<?xml version="1.0"?>\n<robot name="example_left">')


@pytest.mark.parametrize(("args", "message"), [
    (["--hand", "exampel", "--side", "right"],
     "Unknown hand 'exampel'. Registered hands: example (did you mean 'example'?)"),
    (["--hand", "example", "--side", "right", "--source", "h2o"],
     "Unknown source 'h2o'. Registered sources: default, hot3d"),
    (["--hand", "example", "--side", "middle"], "Invalid value for '--side'"),
])
def test_cli_errors_are_one_line(run, tmp_path, args, message):
    out = tmp_path / "x.urdf"
    res = run("export-urdf", *args, "-o", str(out))
    assert res.exit_code != 0
    assert message in res.output
    if "Unknown" in message:
        assert res.output.strip().count("\n") == 0, res.output
    assert not out.exists()


def test_cli_missing_folder(run, tmp_path):
    res = run("export-urdf", "--hand", "example", "--side", "right", "-o", str(tmp_path / "no" / "x.urdf"))
    assert res.exit_code != 0 and "does not exist" in res.output and res.output.strip().count("\n") == 0
