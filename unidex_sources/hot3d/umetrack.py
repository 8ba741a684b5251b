"""UmeTrack hand model: 21 unified keypoints from joint angles, a wrist pose and a user profile.

The profile (``umetrack_hand_user_profile.json`` -> ``hand_model``) describes a **left** hand at
rest in its wrist frame, in millimetres: 22 one-DoF joints (``joint_rest_positions``,
``joint_rotation_axes``, ``joint_parent`` with 255 = root) and 21 landmarks skinned to 17 joint
frames (``landmark_rest_bone_indices`` / ``_weights``; ``joint_frame_index`` gives the frame a joint
drives, 255 = none; frames no joint drives stay at the wrist).

Forward kinematics: each joint turns by its angle about its axis through its rest position, and
the turns compose from the root outwards, ``G_j = G_parent(j) @ Rot(axis_j, angle_j about rest_j)``.
A right hand is the mirrored left hand: ``T_world_wrist @ diag(-1, 1, 1, 1)`` (the profile's x
axis flipped), the convention of the HOT3D toolkit.

HOT3D landmark order: 0-4 fingertips thumb..little, 5 wrist, 6-7 thumb intermediate/distal,
8-10 index proximal/intermediate/distal, 11-13 middle, 14-16 ring, 17-19 little, 20 palm centre.
The unified order needs a fourth thumb point (the MANO/manopth "thumb 1"): the position of the
thumb's second joint (joint 1, the base of the bone that carries landmark 6). The palm centre is
dropped.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from unidex_core.errors import InputError
from unidex_core.geometry import rotation_about_axis
from unidex_core.sources.files import read_json_file

__all__ = [
    "NUM_JOINTS",
    "NUM_FRAMES",
    "HOT3D_LANDMARK_NAMES",
    "UNIFIED_FROM_HOT3D",
    "THUMB_BASE_JOINT",
    "UmeTrackProfile",
    "load_profile",
    "posed_points",
    "unified_keypoints",
    "mirror_for_side",
]

NUM_JOINTS = 22
NUM_FRAMES = 17
NONE = 255
HOT3D_LANDMARK_NAMES = (
    "thumb_tip", "index_tip", "middle_tip", "ring_tip", "little_tip", "wrist",
    "thumb_intermediate", "thumb_distal",
    "index_proximal", "index_intermediate", "index_distal",
    "middle_proximal", "middle_intermediate", "middle_distal",
    "ring_proximal", "ring_intermediate", "ring_distal",
    "little_proximal", "little_intermediate", "little_distal",
    "palm_center",
)
THUMB_BASE_JOINT = 1
"""Joint whose position becomes unified keypoint 1 (thumb CMC/"thumb 1")."""
UNIFIED_FROM_HOT3D = (5, None, 6, 7, 0, 8, 9, 10, 1, 11, 12, 13, 2, 14, 15, 16, 3, 17, 18, 19, 4)
"""Unified keypoint i <- HOT3D landmark ``UNIFIED_FROM_HOT3D[i]`` (``None``: the thumb base joint)."""

_MIRROR_X = np.diag([-1.0, 1.0, 1.0, 1.0])


@dataclass(frozen=True)
class UmeTrackProfile:
    """A hand profile in metres (rest pose of a left hand in its wrist frame).

    Attributes:
        joint_rest_positions: ``(22, 3)``.
        joint_rotation_axes: ``(22, 3)`` unit axes.
        joint_parent: ``(22,)`` int, -1 for roots (parents come before children).
        joint_frame_index: ``(22,)`` int, -1 when the joint drives no skinning frame.
        landmark_rest_positions: ``(21, 3)``.
        landmark_weights: ``(21, 17)`` skinning weights over the joint frames.
        source: file it came from (for messages).
    """

    joint_rest_positions: np.ndarray
    joint_rotation_axes: np.ndarray
    joint_parent: np.ndarray
    joint_frame_index: np.ndarray
    landmark_rest_positions: np.ndarray
    landmark_weights: np.ndarray
    source: str = "<memory>"


def _array(hm: dict, key: str, shape: tuple[int, ...], where: str) -> np.ndarray:
    if key not in hm:
        raise InputError(f"{where}: hand_model has no '{key}'")
    a = np.asarray(hm[key], dtype=np.float64)
    if a.shape != shape:
        raise InputError(f"{where}: hand_model.{key} has shape {a.shape}, expected {shape}")
    if not np.isfinite(a).all():
        raise InputError(f"{where}: hand_model.{key} has non-finite values")
    return a


def _index(a: np.ndarray) -> np.ndarray:
    i = a.astype(int)
    return np.where(i == NONE, -1, i)


def profile_from_dict(data: dict, where: str = "<memory>") -> UmeTrackProfile:
    """Validate a parsed profile JSON (``{"hand_model": {...}}``, lengths in millimetres)."""
    hm = data.get("hand_model", data) if isinstance(data, dict) else None
    if not isinstance(hm, dict):
        raise InputError(f"{where}: expected a JSON object with a 'hand_model' object")
    rest = _array(hm, "joint_rest_positions", (NUM_JOINTS, 3), where)
    axes = _array(hm, "joint_rotation_axes", (NUM_JOINTS, 3), where)
    parent = _index(_array(hm, "joint_parent", (NUM_JOINTS,), where))
    frame = _index(_array(hm, "joint_frame_index", (NUM_JOINTS,), where))
    lm = _array(hm, "landmark_rest_positions", (21, 3), where)
    w = _array(hm, "landmark_rest_bone_weights", (21, 3), where)
    bi = _array(hm, "landmark_rest_bone_indices", (21, 3), where).astype(int)
    scale = float(hm.get("hand_scale", 1.0))
    if not np.isfinite(scale) or scale <= 0:
        raise InputError(f"{where}: hand_model.hand_scale must be positive, got {scale}")
    extent = float(np.abs(lm).max())
    if extent < 1.0:
        raise InputError(
            f"{where}: landmark_rest_positions span only {extent:.3g} units; the profile must be in "
            "millimetres (a hand is ~180 mm long) - it looks like metres"
        )
    for j, p in enumerate(parent):
        if p >= j:
            raise InputError(f"{where}: joint_parent[{j}] = {p}; parents must come before their children")
    if (bi < 0).any() or (bi >= NUM_FRAMES).any() or (frame >= NUM_FRAMES).any():
        raise InputError(f"{where}: bone/frame indices must be in 0..{NUM_FRAMES - 1}")
    norms = np.linalg.norm(axes, axis=1, keepdims=True)
    if (norms < 1e-9).any():
        raise InputError(f"{where}: hand_model.joint_rotation_axes has a zero axis")
    weights = np.zeros((21, NUM_FRAMES))
    for k in range(bi.shape[1]):
        np.add.at(weights, (np.arange(21), bi[:, k]), w[:, k])
    mm = 1e-3 * scale
    return UmeTrackProfile(rest * mm, axes / norms, parent, frame, lm * mm, weights, where)


def load_profile(path: str | Path) -> UmeTrackProfile:
    """Read ``umetrack_hand_user_profile.json``.

    Raises:
        InputError: missing or unreadable file, wrong shapes, or lengths that are not millimetres.
    """
    p = Path(path)
    data = read_json_file(p, "the hand profile, needed to turn UmeTrack joint angles into keypoints")
    return profile_from_dict(data, str(p))


def joint_transforms(profile: UmeTrackProfile, joint_angles) -> np.ndarray:
    """``(..., 22)`` angles -> ``(..., 22, 4, 4)`` posed-from-rest transforms ``G_j`` in the wrist frame."""
    q = np.asarray(joint_angles, dtype=np.float64)
    if q.shape[-1] != NUM_JOINTS:
        raise InputError(f"UmeTrack joint_angles must have {NUM_JOINTS} values, got {q.shape[-1]}")
    R = rotation_about_axis(profile.joint_rotation_axes, q)  # (J, 3) unit axes, (..., J) angles
    rest = profile.joint_rest_positions
    L = np.zeros(q.shape + (4, 4))
    L[..., :3, :3] = R
    L[..., :3, 3] = rest - np.einsum("...ij,...j->...i", R, np.broadcast_to(rest, q.shape + (3,)))
    L[..., 3, 3] = 1.0
    G = np.empty_like(L)
    for j in range(NUM_JOINTS):
        p = profile.joint_parent[j]
        G[..., j, :, :] = L[..., j, :, :] if p < 0 else G[..., p, :, :] @ L[..., j, :, :]
    return G


def posed_points(profile: UmeTrackProfile, joint_angles) -> tuple[np.ndarray, np.ndarray]:
    """Posed landmarks and joint positions of the (left) profile hand in its wrist frame.

    Returns:
        ``(landmarks (..., 21, 3), joints (..., 22, 3))`` in metres.
    """
    G = joint_transforms(profile, joint_angles)
    frames = np.broadcast_to(np.eye(4), G.shape[:-3] + (NUM_FRAMES, 4, 4)).copy()
    for j in range(NUM_JOINTS):
        f = profile.joint_frame_index[j]
        if f >= 0:
            frames[..., f, :, :] = G[..., j, :, :]
    blend = np.einsum("lf,...fij->...lij", profile.landmark_weights, frames)
    lm = np.einsum("...lij,lj->...li", blend[..., :3, :3], profile.landmark_rest_positions) + blend[..., :3, 3]
    joints = np.einsum("...jik,jk->...ji", G[..., :3, :3], profile.joint_rest_positions) + G[..., :3, 3]
    return lm, joints


def mirror_for_side(T_world_wrist, side: str) -> np.ndarray:
    """The transform that places the left-hand profile: ``T`` for the left, ``T @ diag(-1,1,1,1)`` for the right."""
    T = np.asarray(T_world_wrist, dtype=np.float64)
    return T @ _MIRROR_X if side == "right" else T


def unified_keypoints(profile: UmeTrackProfile, joint_angles, T_world_wrist, side: str) -> np.ndarray:
    """``(..., 22)`` angles and ``(..., 4, 4)`` world wrist poses -> ``(..., 21, 3)`` unified keypoints (m)."""
    lm, joints = posed_points(profile, joint_angles)
    local = np.empty(lm.shape[:-2] + (21, 3))
    for i, src in enumerate(UNIFIED_FROM_HOT3D):
        local[..., i, :] = joints[..., THUMB_BASE_JOINT, :] if src is None else lm[..., src, :]
    T = mirror_for_side(T_world_wrist, side)
    return np.einsum("...ij,...kj->...ki", T[..., :3, :3], local) + T[..., None, :3, 3]
