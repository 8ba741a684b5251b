"""The robot hand of one stored frame, posed in the world, and the per-frame tables the viewer shows.

Per present side (the FAAS mask's wrist dims): the state is decoded with :func:`unidex_core.faas.decode`
(joints in URDF order, mimic joints re-derived; ``T_camera_wrist``), the hand's base is
``T_camera_base = T_camera_wrist @ inv(T_base_wrist)`` (:func:`unidex_core.pipeline.episode.wrist_link_in_base`,
the inverse of what conversion stored), and the links come from the numpy forward kinematics of the URDF
(:func:`unidex_core.kinematics.numpy_fk.link_poses_numpy`, as the calibration GUI poses its meshes; no torch
import, so the viewer starts fast). Everything is put in the world with the frame's camera pose:
``T_world_link = T_world_camera @ T_camera_base @ T_base_link``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from unidex_core import faas
from unidex_core.specs import HandSpec

__all__ = ["PosedSide", "pose_frame", "slot_table", "residual_table"]


@dataclass
class PosedSide:
    """One side of the robot hand at one frame.

    Attributes:
        joint_names: ``(n,)`` actuated joints (URDF order); ``q``: ``(n,)`` their values (rad or m).
        T_world_base: ``(4, 4)`` the hand's root link in the world.
        T_world_link: link -> ``(4, 4)`` every link in the world.
        tips_world: ``(F, 3)`` fingertip link origins in the world, in ``spec.fingers`` order.
    """

    side: str
    joint_names: tuple[str, ...]
    q: np.ndarray
    T_world_base: np.ndarray
    T_world_link: dict[str, np.ndarray]
    tips_world: np.ndarray


def pose_frame(spec: HandSpec, state: np.ndarray, mask: np.ndarray, T_world_camera: np.ndarray) -> dict[str, PosedSide]:
    """The sides of ``spec`` present in one frame (``state``, ``mask`` ``(82,)``, ``T_world_camera`` ``(4, 4)``)."""
    from unidex_core.kinematics.numpy_fk import link_poses_numpy
    from unidex_core.kinematics.posed import base_from_state

    mask = np.asarray(mask, dtype=bool)
    sides = [s for s in faas.SIDE_ORDER if s in spec.sides and mask[faas.WRIST[s].start]]
    out: dict[str, PosedSide] = {}
    for side in sides:
        q, T_camera_base = base_from_state(spec, np.asarray(state, np.float64)[None], side)
        q = q[0]
        info = spec.urdf_info(side)
        names = tuple(info.actuated_joints)
        T_world_base = np.asarray(T_world_camera, np.float64) @ T_camera_base[0]
        poses = link_poses_numpy(info, {n: q[k:k + 1] for k, n in enumerate(names)}, 1)
        T_world_link = {k: T_world_base @ v[0] for k, v in poses.items()}
        tips = np.stack([T_world_link[lk][:3, 3] for lk in spec.side(side).fingertip_links])
        out[side] = PosedSide(side, names, np.asarray(q, np.float64), T_world_base, T_world_link, tips)
    return out


def slot_table(spec: HandSpec, state: np.ndarray, mask: np.ndarray) -> list[tuple[str, str, str]]:
    """Rows ``(slot label, right value, left value)`` of the joint slots ``spec`` drives, values as text
    (``"-"`` where that side does not drive the slot or is absent in this frame)."""
    state = np.asarray(state, dtype=np.float64)
    mask = np.asarray(mask, dtype=bool)
    used = sorted({int(s) for side in spec.sides for s in faas.faas_map(spec, side).slots})
    rows = []
    for slot in used:
        vals = []
        for side in faas.SIDE_ORDER:
            d = faas.JOINTS[side].start + slot
            vals.append(f"{state[d]:+.3f}" if mask[d] else "-")
        rows.append((f"{slot:02d} {faas.slot_label(slot)}", vals[0], vals[1]))
    return rows


def residual_table(names: list[str], residual_mm: np.ndarray | None) -> dict[str, float]:
    """``{'right.thumb': mm, ...}`` for the finite entries of a frame's ``retarget.residual_mm``."""
    if residual_mm is None:
        return {}
    return {n: float(v) for n, v in zip(names, np.asarray(residual_mm, np.float64), strict=True) if np.isfinite(v)}
