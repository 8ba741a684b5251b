"""Forward kinematics in numpy, straight from :class:`UrdfInfo` (no torch).

The FK that poses hands wherever no gradient is needed: the conversion pipeline (point clouds and
camera alignment), the dataset viewer, the calibration GUI, hand augmentation, policy evaluation,
mesh posing and the hand pictures. A plain recursive walk of the URDF tree, so obviously correct
that it is also the reference the batched torch model (:mod:`unidex_core.kinematics.model`) is
tested against, and what compares a hand's URDF with another URDF of the same hand.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from unidex_core.geometry import make_transform, rotation_about_axis, transform_from_xyz_rpy
from unidex_core.kinematics.mimic import MimicMap
from unidex_core.urdf_info import UrdfInfo

__all__ = ["fk_numpy", "link_poses_numpy"]


def link_poses_numpy(info: UrdfInfo, q: Mapping[str, np.ndarray], batch: int) -> dict[str, np.ndarray]:
    """Poses ``T_root_link`` ``(B, 4, 4)`` of every link for joint values ``q[name]`` ``(B,)``.

    Joints missing from ``q`` are at 0; mimic joints missing from ``q`` follow their master.
    """
    vals = {k: np.broadcast_to(np.asarray(v, float), (batch,)) for k, v in q.items()}
    mm = MimicMap.from_urdf_info(info)
    q_full = mm.enforce(np.stack([vals.get(n, np.zeros(batch)) for n in mm.actuated], axis=-1))  # (B, n)
    for i, _, _, _ in mm.relations:
        vals.setdefault(mm.actuated[i], q_full[:, i])
    by_parent: dict[str, list] = {}
    for j in info.joints:
        by_parent.setdefault(j.parent, []).append(j)
    poses = {info.root_link: np.broadcast_to(np.eye(4), (batch, 4, 4)).copy()}
    stack = [info.root_link]
    while stack:
        parent = stack.pop()
        for j in by_parent.get(parent, []):
            T = poses[parent] @ transform_from_xyz_rpy(j.xyz, j.rpy)
            if j.movable:
                v = vals.get(j.name, np.zeros(batch))
                if j.type in ("revolute", "continuous"):
                    ax = np.asarray(j.axis, float) / np.linalg.norm(j.axis)
                    M = make_transform(rotation_about_axis(ax, v))
                else:
                    ax = np.asarray(j.axis, float) / np.linalg.norm(j.axis)
                    M = make_transform(None, v[:, None] * ax)
                T = T @ M
            poses[j.child] = T
            stack.append(j.child)
    return poses


def fk_numpy(info: UrdfInfo, q: Mapping[str, np.ndarray], links, batch: int, base: str | None = None) -> np.ndarray:
    """Positions ``(B, len(links), 3)`` of ``links`` expressed in the frame of link ``base`` (default root)."""
    poses = link_poses_numpy(info, q, batch)
    out = np.stack([poses[lk][:, :3, 3] for lk in links], axis=1)
    if base is not None and base != info.root_link:
        T_root_base = poses[base]
        R, t = T_root_base[:, :3, :3], T_root_base[:, :3, 3]
        out = np.einsum("bji,bnj->bni", R, out - t[:, None, :])
    return out
