"""The rotation owners of unidex_core.geometry against scipy.spatial.transform.Rotation (an independent
implementation)."""

from __future__ import annotations

import numpy as np
import pytest

from unidex_core.errors import InputError
from unidex_core.geometry import (
    rotation_about_axis,
    rotation_from_axis_angle,
    rotation_from_quaternion,
    rotation_from_rpy,
    skew,
)

Rotation = pytest.importorskip("scipy.spatial.transform").Rotation


def _unit(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_axis_angle_matches_scipy_rotvec_batched_with_tiny_angles_and_pi():
    rng = np.random.default_rng(0)
    axes = _unit(rng, 9)
    angles = np.array([0.0, 1e-14, 1e-9, 1e-4, 0.7, -2.1, np.pi - 1e-9, np.pi, -np.pi])
    w = axes * angles[:, None]
    R = rotation_from_axis_angle(w.reshape(3, 3, 3))  # any batch shape
    assert R.shape == (3, 3, 3, 3)
    np.testing.assert_allclose(R.reshape(9, 3, 3), Rotation.from_rotvec(w).as_matrix(), atol=1e-14)
    # the tiny ones stay orthonormal to float64
    for r in R.reshape(9, 3, 3):
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-15)


def test_rotation_about_axis_broadcasts_axes_against_angles_and_matches_scipy():
    rng = np.random.default_rng(1)
    axes = _unit(rng, 4)  # (J, 3)
    angles = rng.uniform(-np.pi, np.pi, size=(5, 4))  # (..., J)
    R = rotation_about_axis(axes, angles)
    assert R.shape == (5, 4, 3, 3)
    ref = Rotation.from_rotvec((angles[..., None] * axes).reshape(-1, 3)).as_matrix().reshape(5, 4, 3, 3)
    np.testing.assert_allclose(R, ref, atol=1e-14)
    # one axis, a batch of angles (a revolute joint)
    np.testing.assert_allclose(rotation_about_axis(axes[0], angles[:, 0]), ref[:, 0], atol=1e-14)


def test_right_handed_about_z():
    # 90 deg about +z takes +x to +y (counter-clockwise looking down the axis)
    np.testing.assert_allclose(rotation_from_axis_angle([0, 0, np.pi / 2]) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(rotation_from_axis_angle([0, 0, 0.3]), rotation_from_rpy([0, 0, 0.3]), atol=1e-15)


def test_quaternion_orders_match_scipy():
    rng = np.random.default_rng(2)
    q_xyzw = rng.normal(size=(7, 4)) * rng.uniform(0.1, 5, size=(7, 1))  # not unit: normalised by both
    q_xyzw[0] = [0, 0, 0, 1]  # identity
    q_xyzw[1] = [1, 0, 0, 0]  # pi about x
    ref = Rotation.from_quat(q_xyzw).as_matrix()  # scipy's default order is scalar-last (x, y, z, w)
    np.testing.assert_allclose(rotation_from_quaternion(q_xyzw, order="xyzw"), ref, atol=1e-14)
    q_wxyz = q_xyzw[:, [3, 0, 1, 2]]
    np.testing.assert_allclose(rotation_from_quaternion(q_wxyz, order="wxyz"), ref, atol=1e-14)
    np.testing.assert_allclose(rotation_from_quaternion(-q_wxyz, order="wxyz"), ref, atol=1e-14)  # q ~ -q
    with pytest.raises(InputError, match="quaternion order 'wzyx' is not valid; valid: wxyz, xyzw"):
        rotation_from_quaternion(q_wxyz, order="wzyx")
    with pytest.raises(TypeError):
        rotation_from_quaternion(q_wxyz)  # the order is always named


def test_skew_is_the_cross_product():
    rng = np.random.default_rng(3)
    v, u = rng.normal(size=(2, 6, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", skew(v), u), np.cross(v, u), atol=1e-15)
