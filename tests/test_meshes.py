"""Posed hand meshes and surface samples (unidex_core.kinematics.meshes), for every installed hand."""

from __future__ import annotations

import os
import textwrap

import numpy as np
import pytest

from kinematics_support import hand_side_params
from unidex_core.errors import InputError, SpecError
from unidex_core.geometry import transform_from_xyz_rpy, transform_points
from unidex_core.kinematics.meshes import (
    hand_geometry,
    load_urdf_geometry,
    posed_mesh,
    posed_vertices,
    sample_surface,
)
from unidex_core.kinematics.numpy_fk import link_poses_numpy
from unidex_core.pictures import preview_configurations

trimesh = pytest.importorskip("trimesh")


def _poses(spec, side, qs):
    """Link poses ``(B, 4, 4)`` for joint vectors ``qs`` ``(B, n_actuated)``."""
    info = spec.urdf_info(side)
    qs = np.atleast_2d(qs)
    return link_poses_numpy(info, dict(zip(info.actuated_joints, qs.T, strict=True)), len(qs))


def _moving_link(spec, side):
    """The link with geometry nearest the first fingertip (it moves when that finger closes)."""
    info = spec.urdf_info(side)
    parent = {j.child: j.parent for j in info.joints}
    names = set(hand_geometry(spec, side).link_names)
    lk = spec.side(side).fingertip_links[-1]
    while lk not in names:
        lk = parent[lk]
    return lk


@pytest.mark.parametrize(("spec", "side"), hand_side_params())
def test_posed_mesh_moves_with_the_joints(spec, side):
    geo = hand_geometry(spec, side)
    assert geo.links, f"{spec.name}/{side}: no visual geometry"
    q_open, q_half = preview_configurations(spec, side)
    poses = _poses(spec, side, np.stack([q_open, q_half]))
    verts, faces = posed_vertices(spec, side, poses)
    assert verts.shape == (2, len(geo.vertices), 3) and faces.shape == (len(geo.faces), 3)
    assert np.isfinite(verts).all()

    root = spec.urdf_info(side).root_link
    names = geo.link_names
    if root in names:  # the base link does not move
        sel = geo.vertex_link == names.index(root)
        np.testing.assert_array_equal(verts[0, sel], verts[1, sel])
    moving = geo.vertex_link == names.index(_moving_link(spec, side))
    assert np.linalg.norm(verts[1, moving] - verts[0, moving], axis=1).max() > 0.005

    # each link's vertices are its unposed vertices moved by its pose
    for i, g in enumerate(geo.links):
        np.testing.assert_allclose(verts[1, geo.vertex_link == i], transform_points(poses[g.link][1], g.vertices),
                                   atol=1e-12)

    mesh = posed_mesh(spec, side, poses, index=1)
    assert isinstance(mesh, trimesh.Trimesh)
    np.testing.assert_allclose(mesh.vertices, verts[1])
    assert mesh.metadata["links"] == list(names) and len(mesh.metadata["face_link"]) == len(faces)


def test_output_is_in_the_frame_of_the_poses(example_spec):
    poses = _poses(example_spec, "right", preview_configurations(example_spec, "right")[1])
    T = transform_from_xyz_rpy([0.1, -0.2, 0.3], [0.4, -0.5, 0.6])
    moved = {k: T @ v for k, v in poses.items()}
    v0, _ = posed_vertices(example_spec, "right", poses)
    v1, _ = posed_vertices(example_spec, "right", moved)
    np.testing.assert_allclose(v1, transform_points(T, v0), atol=1e-12)
    p0 = sample_surface(example_spec, "right", poses, 64, seed=3)
    p1 = sample_surface(example_spec, "right", moved, 64, seed=3)
    np.testing.assert_allclose(p1, transform_points(T, p0), atol=1e-12)


@pytest.mark.parametrize(("spec", "side"), hand_side_params())
def test_sample_surface_is_deterministic_and_on_the_surface(spec, side):
    q = preview_configurations(spec, side)[1]
    poses = _poses(spec, side, q)
    single = {k: v[0] for k, v in poses.items()}
    a = sample_surface(spec, side, single, 300, seed=7)
    b = sample_surface(spec, side, single, 300, seed=7)
    c = sample_surface(spec, side, single, 300, seed=8)
    assert a.shape == (300, 3)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    batched = sample_surface(spec, side, poses, 300, seed=7)
    assert batched.shape == (1, 300, 3)
    np.testing.assert_allclose(batched[0], a, atol=1e-12)

    # every point lies on a triangle of the posed mesh
    mesh = posed_mesh(spec, side, single)
    _, dist, _ = trimesh.proximity.closest_point(mesh, a[:100])
    assert dist.max() < 1e-7


def test_sample_surface_is_area_weighted(example_spec):
    poses = {k: v[0] for k, v in _poses(example_spec, "right", np.zeros(6)).items()}
    n = 20000
    pts, link = sample_surface(example_spec, "right", poses, n, seed=0, return_links=True)
    assert pts.shape == (n, 3) and link.shape == (n,)
    geo = hand_geometry(example_spec, "right")
    area = np.array([g.area for g in geo.links])
    share = np.bincount(link, minlength=len(area)) / n
    np.testing.assert_allclose(share, area / area.sum(), atol=0.015)
    # the box palm (0.02 x 0.07 x 0.08): its two large faces carry their share of its points
    palm = pts[link == geo.link_names.index("palm")]
    on_large = np.isclose(np.abs(palm[:, 0]), 0.01, atol=1e-9).mean()
    assert on_large == pytest.approx(2 * 0.07 * 0.08 / (2 * (0.07 * 0.08 + 0.02 * 0.08 + 0.02 * 0.07)), abs=0.03)


def test_sample_counts_and_bad_input(example_spec):
    poses = {k: v[0] for k, v in _poses(example_spec, "right", np.zeros(6)).items()}
    assert sample_surface(example_spec, "right", poses, 0).shape == (0, 3)
    assert sample_surface(example_spec, "right", poses, 1).shape == (1, 3)
    for bad in (-1, 2.5, True):
        with pytest.raises(InputError, match="non-negative integer"):
            sample_surface(example_spec, "right", poses, bad)
    with pytest.raises(InputError, match="lacks link"):
        posed_vertices(example_spec, "right", {"palm": np.eye(4)})
    with pytest.raises(InputError, match=r"\(4, 4\) or \(B, 4, 4\)"):
        posed_vertices(example_spec, "right", {k: np.eye(3) for k in poses})
    with pytest.raises(InputError, match="outside the batch"):
        posed_mesh(example_spec, "right", _poses(example_spec, "right", np.zeros(6)), index=3)


def test_geometry_is_cached_and_reloaded_when_the_file_changes(tmp_path):
    urdf = tmp_path / "h.urdf"
    urdf.write_text('<robot name="h"><link name="a"><visual><geometry><sphere radius="0.01"/></geometry>'
                    '</visual></link></robot>')
    g1 = load_urdf_geometry(urdf)
    assert load_urdf_geometry(urdf) is g1
    urdf.write_text('<robot name="h"><link name="a"><visual><geometry><sphere radius="0.02"/></geometry>'
                    '</visual></link></robot>')
    st = os.stat(urdf)
    os.utime(urdf, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    g2 = load_urdf_geometry(urdf)
    assert g2 is not g1
    assert np.abs(g2.vertices).max() == pytest.approx(0.02, rel=1e-6)


def test_primitives_and_mesh_files(tmp_path):
    (tmp_path / "meshes").mkdir()
    trimesh.creation.box(extents=(1.0, 2.0, 3.0)).export(tmp_path / "meshes" / "block.obj")
    urdf = tmp_path / "h.urdf"
    urdf.write_text(textwrap.dedent("""\
        <robot name="h">
          <link name="a">
            <visual><origin xyz="0 0 0.5"/><geometry><box size="0.1 0.2 0.3"/></geometry></visual>
            <visual><origin xyz="1 0 0" rpy="0 1.5707963267948966 0"/>
              <geometry><cylinder radius="0.05" length="0.4"/></geometry></visual>
          </link>
          <link name="b"><visual><geometry><capsule radius="0.01" length="0.1"/></geometry></visual></link>
          <link name="c"><visual><geometry><mesh filename="meshes/block.obj" scale="0.01 0.01 0.01"/></geometry>
            </visual></link>
          <link name="d"><visual><geometry><mesh filename="package://anything/meshes/block.obj"/></geometry>
            </visual></link>
          <link name="tip"/>
        </robot>"""))
    geo = load_urdf_geometry(urdf)
    assert geo.link_names == ("a", "b", "c", "d")
    a, b, c, d = geo.links
    box = a.vertices[: 8]
    np.testing.assert_allclose(box.min(0), [-0.05, -0.1, 0.35], atol=1e-12)
    np.testing.assert_allclose(a.vertices[8:].max(0)[0], 1.2, atol=1e-9)  # cylinder laid along x by its rpy
    np.testing.assert_allclose(np.ptp(b.vertices, axis=0), [0.02, 0.02, 0.12], atol=1e-3)
    np.testing.assert_allclose(np.ptp(c.vertices, axis=0), [0.01, 0.02, 0.03], atol=1e-12)
    np.testing.assert_allclose(np.ptp(d.vertices, axis=0), [1.0, 2.0, 3.0], atol=1e-12)
    assert all(g.closed for g in geo.links)
    assert a.area == pytest.approx(2 * (0.02 + 0.03 + 0.06) + 2 * np.pi * 0.05 * 0.4 + 2 * np.pi * 0.05**2, rel=0.02)


@pytest.mark.parametrize(("geometry", "message"), [
    ('<mesh filename="missing.obj"/>', "mesh file 'missing.obj' not found"),
    ('<box size="0.1 0.2"/>', "expected 3 numbers"),
    ('<sphere/>', "needs the attribute 'radius'"),
    ('<cylinder radius="-1" length="1"/>', "must be a positive number"),
    ('<cone radius="1"/>', "needs exactly one of box, cylinder, sphere, capsule, mesh"),
])
def test_bad_geometry_names_the_file_and_link(tmp_path, geometry, message):
    urdf = tmp_path / "bad.urdf"
    urdf.write_text(f'<robot name="h"><link name="palm"><visual><geometry>{geometry}</geometry></visual></link>'
                    '</robot>')
    with pytest.raises(SpecError, match=message) as err:
        load_urdf_geometry(urdf)
    assert "bad.urdf" in str(err.value) and "link 'palm'" in str(err.value)


def test_a_urdf_without_visuals_has_no_surface(toy_specs):
    spec = toy_specs["toy4"]
    assert hand_geometry(spec, "right").links == ()
    poses = {k: v[0] for k, v in _poses(spec, "right", np.zeros(len(spec.actuated_joints("right")))).items()}
    verts, faces = posed_vertices(spec, "right", poses)
    assert verts.shape == (0, 3) and faces.shape == (0, 3)
    with pytest.raises(SpecError, match="no link has <visual> geometry"):
        sample_surface(spec, "right", poses, 10)
    with pytest.raises(SpecError, match="no link has <visual> geometry"):
        posed_mesh(spec, "right", poses)


def test_torch_link_poses_from_the_hand_model(example_spec):
    torch = pytest.importorskip("torch")
    pytest.importorskip("pytorch_kinematics")
    from unidex_core.kinematics import load_hand_model

    q = preview_configurations(example_spec, "right")[1]
    model = load_hand_model(example_spec, "right")
    tq = torch.tensor(q[None], dtype=torch.float64, requires_grad=True)
    from_torch = posed_vertices(example_spec, "right", model.link_poses(tq))[0]
    from_numpy = posed_vertices(example_spec, "right", _poses(example_spec, "right", q))[0]
    np.testing.assert_allclose(from_torch, from_numpy, atol=1e-9)
