"""Small pure functions on rigid transforms (numpy, float64).

Conventions: ``T_a_b`` is the 4x4 pose of frame b in frame a (it maps points in b to points in a).
Roll-pitch-yaw is the URDF fixed-axis convention ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.
Axis-angle is a rotation vector ``w = angle * unit_axis`` (radians, right-handed: positive angles turn
counter-clockwise looking down the axis), as scipy's ``Rotation.from_rotvec``. Quaternions are unit
Hamilton quaternions; their component order is always named by the caller (``order="wxyz"``, scalar
first, or ``order="xyzw"``, scalar last as scipy's ``Rotation.from_quat``).
Rotations act on column vectors (``p_a = R_a_b @ p_b``). Batch dimensions come first: ``(..., 4, 4)``.
"""

from __future__ import annotations

import numpy as np

from unidex_core.errors import InputError

__all__ = [
    "rotation_from_rpy",
    "rpy_from_rotation",
    "transform_from_xyz_rpy",
    "xyz_rpy_from_transform",
    "make_transform",
    "invert_transform",
    "transform_points",
    "rotation_angle",
    "skew",
    "rotation_about_axis",
    "rotation_from_axis_angle",
    "rotation_from_quaternion",
    "frame_from_directions",
]


def rotation_from_rpy(rpy) -> np.ndarray:
    """``(..., 3)`` roll, pitch, yaw -> ``(..., 3, 3)`` rotation matrices."""
    rpy = np.asarray(rpy, dtype=np.float64)
    r, p, y = rpy[..., 0], rpy[..., 1], rpy[..., 2]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    R = np.empty(rpy.shape[:-1] + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def rpy_from_rotation(R) -> np.ndarray:
    """``(..., 3, 3)`` -> ``(..., 3)`` roll, pitch, yaw with pitch in [-pi/2, pi/2]."""
    R = np.asarray(R, dtype=np.float64)
    pitch = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    # gimbal lock: put everything into yaw
    lock = np.abs(np.cos(pitch)) < 1e-9
    if np.any(lock):
        roll = np.where(lock, 0.0, roll)
        yaw = np.where(lock, np.arctan2(-R[..., 0, 1], R[..., 1, 1]), yaw)
    return np.stack([roll, pitch, yaw], axis=-1)


def make_transform(R=None, t=None) -> np.ndarray:
    """Assemble ``(..., 4, 4)`` from rotation ``(..., 3, 3)`` and translation ``(..., 3)``."""
    R = np.eye(3) if R is None else np.asarray(R, dtype=np.float64)
    t = np.zeros(3) if t is None else np.asarray(t, dtype=np.float64)
    batch = np.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    T = np.zeros(batch + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def transform_from_xyz_rpy(xyz, rpy) -> np.ndarray:
    """``(..., 3)`` xyz and ``(..., 3)`` rpy -> ``(..., 4, 4)``."""
    return make_transform(rotation_from_rpy(rpy), xyz)


def xyz_rpy_from_transform(T) -> np.ndarray:
    """``(..., 4, 4)`` -> ``(..., 6)`` = x, y, z, roll, pitch, yaw."""
    T = np.asarray(T, dtype=np.float64)
    return np.concatenate([T[..., :3, 3], rpy_from_rotation(T[..., :3, :3])], axis=-1)


def invert_transform(T) -> np.ndarray:
    """Inverse of rigid transforms ``(..., 4, 4)``."""
    T = np.asarray(T, dtype=np.float64)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    return make_transform(Rt, -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3]))


def transform_points(T_a_b, p_b) -> np.ndarray:
    """Map points ``(..., N, 3)`` given in frame b into frame a with ``T_a_b`` ``(..., 4, 4)``."""
    T = np.asarray(T_a_b, dtype=np.float64)
    p = np.asarray(p_b, dtype=np.float64)
    return np.einsum("...ij,...nj->...ni", T[..., :3, :3], p) + T[..., None, :3, 3]


def rotation_angle(R_a, R_b) -> np.ndarray:
    """Geodesic angle (radians) between rotations ``(..., 3, 3)``."""
    R = np.einsum("...ji,...jk->...ik", np.asarray(R_a, float), np.asarray(R_b, float))
    c = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(c, -1.0, 1.0))


def skew(v) -> np.ndarray:
    """``(..., 3)`` -> ``(..., 3, 3)`` cross-product matrices: ``skew(v) @ u == np.cross(v, u)``."""
    v = np.asarray(v, dtype=np.float64)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    zero = np.zeros_like(x)
    return np.stack([zero, -z, y, z, zero, -x, -y, x, zero], axis=-1).reshape(v.shape[:-1] + (3, 3))


def rotation_about_axis(axis, angle) -> np.ndarray:
    """Rodrigues: rotations by ``angle`` (radians) about unit ``axis``.

    Args:
        axis: ``(..., 3)`` unit axes (used as given, not normalised here).
        angle: ``(...)`` angles; broadcast against ``axis.shape[:-1]``.

    Returns:
        ``(..., 3, 3)`` = ``I + sin(angle) K + (1 - cos(angle)) K @ K`` with ``K = skew(axis)``.
    """
    K = skew(axis)
    K2 = K @ K  # at the axes' own shape: one product per axis, however many angles share it
    th = np.asarray(angle, dtype=np.float64)[..., None, None]
    return np.eye(3) + np.sin(th) * K + (1.0 - np.cos(th)) * K2


def rotation_from_axis_angle(rotvec) -> np.ndarray:
    """``(..., 3)`` rotation vectors (axis * angle, radians) -> ``(..., 3, 3)`` rotation matrices.

    Below an angle of 1e-12 rad the first-order ``I + skew(rotvec)`` is returned (exact to float64 there).
    """
    w = np.asarray(rotvec, dtype=np.float64)
    theta = np.linalg.norm(w, axis=-1, keepdims=True)
    small = theta < 1e-12
    R = rotation_about_axis(w / np.where(small, 1.0, theta), theta[..., 0])
    return np.where(small[..., None], np.eye(3) + skew(w), R)


def rotation_from_quaternion(q, *, order: str) -> np.ndarray:
    """``(..., 4)`` quaternions -> ``(..., 3, 3)`` rotation matrices.

    Args:
        q: quaternions in the component ``order``; normalised here (any non-zero scale).
        order: ``"wxyz"`` (scalar first) or ``"xyzw"`` (scalar last); no default, so every caller says which.
    """
    q = np.asarray(q, dtype=np.float64)
    if order == "xyzw":
        q = q[..., [3, 0, 1, 2]]
    elif order != "wxyz":
        raise InputError(f"quaternion order '{order}' is not valid; valid: wxyz, xyzw")
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def frame_from_directions(origin, primary, secondary, axes: str = "xy") -> np.ndarray:
    """A right-handed frame built from two directions by Gram-Schmidt: ``T_a_f`` ``(..., 4, 4)``.

    Axis ``axes[0]`` of frame f points along ``primary``; axis ``axes[1]`` is ``secondary`` made orthogonal
    to it (on secondary's side); the third axis completes a right-handed frame; f's origin is ``origin``.
    Computed as ``u = n(primary)``, ``c = n(u x n(secondary))``, ``v = c x u`` (``n`` makes unit length);
    the third axis is ``c`` when ``axes`` is in cyclic order (xy, yz, zx), else ``-c``.

    Args:
        origin: ``(..., 3)`` in frame a.
        primary: ``(..., 3)`` direction in frame a (any non-zero length).
        secondary: ``(..., 3)`` direction in frame a, not parallel to ``primary``.
        axes: two distinct letters of ``"xyz"``: the axes along ``primary`` and in its plane with ``secondary``.

    Returns:
        ``(..., 4, 4)`` ``T_a_f`` (NaN where an input is NaN, a direction is zero or the two are parallel).
    """
    if len(axes) != 2 or axes[0] == axes[1] or not set(axes) <= set("xyz"):
        raise InputError(f"axes '{axes}' is not valid; valid: two distinct letters of xyz (e.g. xy, xz)")
    i, j = "xyz".index(axes[0]), "xyz".index(axes[1])
    with np.errstate(invalid="ignore", divide="ignore"):
        u = _unit(np.asarray(primary, dtype=np.float64))
        c = _unit(np.cross(u, _unit(np.asarray(secondary, dtype=np.float64))))
    cols = [c if (j - i) % 3 == 1 else -c] * 3  # the third axis; the two named ones replace theirs
    cols[i], cols[j] = u, np.cross(c, u)
    return make_transform(np.stack(cols, axis=-1), origin)
