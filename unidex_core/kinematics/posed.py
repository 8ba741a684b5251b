"""The robot hand a stored FAAS state describes: joints and the hand's base pose (one owner for every reader of
a converted dataset: ``unidex eval``'s fingertips, ``unidex augment``'s re-rendering, ``unidex view``).

A state holds, per present side, the canonical wrist ``T_camera_wrist`` and the joint slots. Decoding them
(:func:`unidex_core.faas.decode`: joints in URDF order, mimic joints re-derived) and removing the wrist link's own
pose in the hand's base (:func:`unidex_core.pipeline.episode.wrist_link_in_base`, the inverse of what conversion
stored) gives the base pose ``T_camera_base = T_camera_wrist @ inv(T_base_wrist)``; the links then follow from the
URDF's forward kinematics at ``q`` (``T_camera_link = T_camera_base @ T_base_link``).
"""

from __future__ import annotations

import numpy as np

from unidex_core import faas
from unidex_core.geometry import invert_transform

__all__ = ["base_from_state"]


def base_from_state(spec, state: np.ndarray, side: str) -> tuple[np.ndarray, np.ndarray]:
    """``(q (T, n), T_camera_base (T, 4, 4))`` of ``side`` in FAAS states ``state`` ``(T, 82)``.

    ``q`` is in ``spec.actuated_joints(side)`` (URDF) order. Frames where the side is absent decode to whatever
    the unused slots hold; callers mask them with the FAAS mask.
    """
    from unidex_core.pipeline.episode import wrist_link_in_base

    q, T_camera_wrist = faas.decode(spec, np.asarray(state, dtype=np.float64), sides=[side])[side]
    return q, T_camera_wrist @ invert_transform(wrist_link_in_base(spec, side))
