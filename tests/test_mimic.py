"""MimicMap, the one owner of applying URDF mimic relations, against values computed by hand from the URDF."""

from __future__ import annotations

import numpy as np
import pytest

from unidex_core import faas
from unidex_core.kinematics import MimicMap, link_poses_numpy
from unidex_core.testing.conformance import random_configurations
from unidex_core.urdf_info import parse_urdf_info

# a -> b (b = -1.3 a + 0.2), a -> c (c = 0.5 a), d independent; joint order in the file: a, b, d, c
URDF = """<?xml version="1.0"?>
<robot name="m">
  <link name="base"/><link name="la"/><link name="lb"/><link name="ld"/><link name="lc"/>
  <joint name="a" type="revolute"><parent link="base"/><child link="la"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="b" type="revolute"><parent link="la"/><child link="lb"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="1" velocity="1"/><mimic joint="a" multiplier="-1.3" offset="0.2"/></joint>
  <joint name="d" type="prismatic"><parent link="base"/><child link="ld"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.1" effort="1" velocity="1"/></joint>
  <joint name="c" type="revolute"><parent link="lb"/><child link="lc"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="a" multiplier="0.5"/></joint>
</robot>
"""


@pytest.fixture
def mm():
    return MimicMap.from_urdf_info(parse_urdf_info(URDF))


def test_relations_and_expand_follow_the_urdf(mm):
    assert mm.actuated == ("a", "b", "d", "c") and mm.independent == ("a", "d")
    assert mm.relations == ((1, 0, -1.3, 0.2), (3, 0, 0.5, 0.0))
    q = mm.expand([[0.4, 0.05], [-1.0, 0.0]])
    np.testing.assert_allclose(q, [[0.4, -1.3 * 0.4 + 0.2, 0.05, 0.2], [-1.0, 1.5, 0.0, -0.5]], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(mm.reduce(q), [[0.4, 0.05], [-1.0, 0.0]])
    # the affine form holds the same relations
    np.testing.assert_allclose(np.array([0.4, 0.05]) @ mm.A.T + mm.b, q[0], atol=1e-15)


def test_enforce_recomputes_only_the_mimic_joints(mm):
    q = np.array([[0.4, 9.0, 0.03, -9.0]])
    out = mm.enforce(q)
    np.testing.assert_allclose(out, [[0.4, -0.32, 0.03, 0.2]], atol=1e-15)
    assert q[0, 1] == 9.0  # a copy: the input is untouched


def test_independent_limits_keep_every_slave_in_its_own_limits(mm):
    lo, hi = mm.independent_limits(parse_urdf_info(URDF))
    # b = -1.3 a + 0.2 in [-0.5, 0.5] -> a in [-0.3/1.3, 0.7/1.3]; c = 0.5 a in [-1, 1] -> a in [-2, 2]; a's own [-1, 1]
    np.testing.assert_allclose(lo, [-0.3 / 1.3, 0.0], atol=1e-15)
    np.testing.assert_allclose(hi, [0.7 / 1.3, 0.1], atol=1e-15)


def test_reference_fk_lets_missing_mimic_joints_follow_their_master():
    info = parse_urdf_info(URDF)
    a = np.array([0.4, -0.7])
    poses = link_poses_numpy(info, {"a": a}, batch=2)
    # rotations about z add up along a -> b -> c: a + (-1.3 a + 0.2) + 0.5 a
    total = a + (-1.3 * a + 0.2) + 0.5 * a
    np.testing.assert_allclose(np.arctan2(poses["lc"][:, 1, 0], poses["lc"][:, 0, 0]), total, atol=1e-12)
    # a mimic joint given explicitly is used as given
    given = link_poses_numpy(info, {"a": a, "b": np.zeros(2)}, batch=2)
    np.testing.assert_allclose(np.arctan2(given["lc"][:, 1, 0], given["lc"][:, 0, 0]), 1.5 * a, atol=1e-12)


def test_faas_decode_and_conformance_draws_use_the_toy_urdf_relation(toy_specs):
    spec = toy_specs["toy5"]  # every pip mimics its mcp: pip = 0.9 mcp + 0.05 (conftest's URDF)
    fm = faas.faas_map(spec, "right")
    mcp, pip = fm.joint_names.index("index_mcp"), fm.joint_names.index("index_pip")
    q = np.zeros(len(fm.joint_names))
    q[mcp], q[pip] = 0.7, 1.5  # pip off its relation
    back = fm.decode_joints(fm.encode_joints(q))
    assert back[pip] == pytest.approx(0.9 * 0.7 + 0.05, abs=1e-15) and back[mcp] == pytest.approx(0.7)
    assert fm.decode_joints(fm.encode_joints(q), enforce_mimic=False)[pip] == pytest.approx(1.5)
    draws = random_configurations(spec, "right", 16)
    np.testing.assert_allclose(draws[:, pip], 0.9 * draws[:, mcp] + 0.05, atol=1e-15)
