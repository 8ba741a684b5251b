"""The one hand keypoint order every source converts to, and what is computed from the keypoints.

21 keypoints per hand (:data:`KEYPOINT_NAMES`): wrist 0, thumb 1-4, index 5-8, middle 9-12,
ring 13-16, little 17-20 (proximal -> tip inside each finger); fingertips :data:`FINGERTIPS`.
A source whose wrist has no rotation of its own gets one from :func:`wrist_frame_from_keypoints`.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from unidex_core.errors import InputError
from unidex_core.faas import SIDE_ORDER

__all__ = [
    "KEYPOINT_NAMES",
    "NUM_KEYPOINTS",
    "WRIST",
    "FINGER_KEYPOINTS",
    "FINGERTIPS",
    "KEYPOINT_PARENTS",
    "BONES",
    "HAND_SIDES",
    "wrist_frame_from_keypoints",
    "bone_lengths",
    "reorder_keypoints",
]

KEYPOINT_NAMES: tuple[str, ...] = (
    "wrist",
    "thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip",
    "index_mcp", "index_pip", "index_dip", "index_tip",
    "middle_mcp", "middle_pip", "middle_dip", "middle_tip",
    "ring_mcp", "ring_pip", "ring_dip", "ring_tip",
    "little_mcp", "little_pip", "little_dip", "little_tip",
)
"""Names of the 21 unified keypoints, in index order."""
NUM_KEYPOINTS = 21
WRIST = 0
FINGER_KEYPOINTS: dict[str, tuple[int, int, int, int]] = {
    "thumb": (1, 2, 3, 4),
    "index": (5, 6, 7, 8),
    "middle": (9, 10, 11, 12),
    "ring": (13, 14, 15, 16),
    "little": (17, 18, 19, 20),
}
"""Per finger (thumb -> little), its four keypoints from proximal to tip."""
FINGERTIPS: tuple[int, int, int, int, int] = (4, 8, 12, 16, 20)
"""Fingertip keypoints, thumb -> little (the order of ``HandSpec.fingers``)."""
KEYPOINT_PARENTS: tuple[int, ...] = (-1, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 10, 11, 0, 13, 14, 15, 0, 17, 18, 19)
"""Parent of each keypoint in the hand tree (-1 for the wrist)."""
BONES: tuple[tuple[int, int], ...] = tuple((p, c) for c, p in enumerate(KEYPOINT_PARENTS) if p >= 0)
"""The 20 ``(parent, child)`` bones."""
HAND_SIDES: tuple[str, str] = SIDE_ORDER
"""The hand sides a source may carry: the FAAS order (:data:`unidex_core.faas.SIDE_ORDER`, right first)."""


def wrist_frame_from_keypoints(keypoints, side: str) -> np.ndarray:
    """A wrist pose from the 21 unified keypoints, for sources that give no wrist rotation.

    Origin at the wrist keypoint; **z** along the fingers (wrist -> middle MCP, made orthogonal to x);
    **x** the palm normal pointing out of the palm (the grasping side), from the plane of wrist, index
    MCP and little MCP (mirrored for the left hand, so x means the same on both sides); ``y = z x x``
    (towards the thumb on the right hand, towards the little finger on the left).

    Args:
        keypoints: ``(..., 21, 3)``.
        side: ``"left"`` or ``"right"``.

    Returns:
        ``(..., 4, 4)`` ``T_world_hand`` (NaN where the keypoints are NaN or degenerate).
    """
    if side not in HAND_SIDES:
        from unidex_core.errors import UnknownNameError

        raise UnknownNameError("hand side", side, HAND_SIDES)
    kp = np.asarray(keypoints, dtype=np.float64)
    if kp.shape[-2:] != (NUM_KEYPOINTS, 3):
        raise InputError(f"keypoints must have shape (..., 21, 3), got {kp.shape}")
    from unidex_core.geometry import frame_from_directions

    w = kp[..., WRIST, :]
    palm_normal = np.cross(kp[..., 5, :] - w, kp[..., 17, :] - w) * (1.0 if side == "right" else -1.0)
    return frame_from_directions(w, palm_normal, kp[..., 9, :] - w, axes="xz")


def bone_lengths(keypoints) -> np.ndarray:
    """``(..., 21, 3)`` -> ``(..., 20)`` lengths of :data:`BONES` (metres)."""
    kp = np.asarray(keypoints, dtype=np.float64)
    p = np.array([b[0] for b in BONES])
    c = np.array([b[1] for b in BONES])
    return np.linalg.norm(kp[..., c, :] - kp[..., p, :], axis=-1)


def reorder_keypoints(points, unified_from_source: Iterable[int]) -> np.ndarray:
    """Put a source's keypoints into the unified order.

    Args:
        points: ``(..., N, 3)`` in the source's order.
        unified_from_source: 21 indices; entry ``i`` is the source index of unified keypoint ``i``.

    Returns:
        ``(..., 21, 3)``.
    """
    idx = np.asarray(list(unified_from_source), dtype=int)
    pts = np.asarray(points, dtype=np.float64)
    if idx.shape != (NUM_KEYPOINTS,) or len(set(idx.tolist())) != NUM_KEYPOINTS:
        raise InputError(f"a keypoint map needs 21 distinct indices, got {idx.tolist()}")
    if idx.max() >= pts.shape[-2] or idx.min() < 0:
        raise InputError(f"keypoint map index out of range for {pts.shape[-2]} source points")
    return pts[..., idx, :]
