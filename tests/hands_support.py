"""Helpers shared by the hand tests: the installed hands and FK in a hand's canonical wrist frame.

The hands come from the installed plugins (``build_registry(discover=True)``: the suite's conftest
blocks discovery by default). Nothing here runs at import; the registry is built on first use.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from unidex_core import faas
from unidex_core.kinematics.numpy_fk import link_poses_numpy
from unidex_core.specs import HandSpec, Side

# SPEC section 3: all joints (mimic included) / independent joints, the same on both sides
FIRST_PARTY_DOF: dict[str, tuple[int, int]] = {
    "inspire": (12, 6),
    "leap": (16, 16),
    "shadow": (22, 22),
    "allegro": (16, 16),
    "ability": (10, 6),
    "oymotion": (11, 6),
    "xhand": (12, 12),
    "wuji": (20, 20),
}

# (hand, side) whose shipped ``hot3d`` offset is refit on the real HOT3D sample (tools/hot3d_offsets.py, the
# provenance comment next to it in hand.toml) instead of the official UniDex value, which misses 10 mm there or
# sits within 1 mm of it (docs/retargeting.md); every other (source, hand, side) offset is the reference release's.
HOT3D_REFIT: frozenset[tuple[str, str]] = frozenset({
    ("ability", "left"), ("ability", "right"), ("inspire", "left"), ("inspire", "right"),
    ("oymotion", "left"), ("oymotion", "right"), ("shadow", "left"), ("shadow", "right"), ("xhand", "left"),
    ("xhand", "right"),
})


@lru_cache(maxsize=1)
def registry():
    from unidex_core.registry import build_registry

    return build_registry(discover=True)


def hands(first_party_only: bool = False) -> list[HandSpec]:
    reg = registry()
    names = [n for n in reg.hands.names() if not first_party_only or n in FIRST_PARTY_DOF]
    return [reg.hands.get(n) for n in names]


def hand_params(first_party_only: bool = False) -> list:
    return [pytest.param(s, id=s.name) for s in hands(first_party_only)]


def hand_side_params(first_party_only: bool = False) -> list:
    return [pytest.param(s, side, id=f"{s.name}-{side}") for s in hands(first_party_only) for side in s.sides]


def limits(spec: HandSpec, side: Side) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits ``(n,)`` of the actuated joints in ``q`` order."""
    lim = spec.urdf_info(side).limits()
    names = faas.faas_map(spec, side).joint_names
    return np.array([lim[n][0] for n in names]), np.array([lim[n][1] for n in names])


def decode_slots(spec: HandSpec, side: Side, slots, enforce_mimic: bool = True) -> np.ndarray:
    """Joint slots ``(B, 32)`` -> joint values ``(B, n)`` via :func:`unidex_core.faas.decode`, clipped to the limits."""
    slots = np.atleast_2d(np.asarray(slots, dtype=float))
    vec = np.zeros((len(slots), faas.DIM))
    vec[:, faas.WRIST[side]] = faas.UNSEEN_POSE9
    vec[:, faas.JOINTS[side]] = slots
    q, _ = faas.decode(spec, vec, sides=[side], enforce_mimic=enforce_mimic)[side]
    lo, hi = limits(spec, side)
    return np.clip(q, lo, hi)


def open_pose(spec: HandSpec, side: Side) -> np.ndarray:
    """``(n,)``: the all-zero FAAS joint slots ("0 = open"), clipped to the joint limits."""
    return decode_slots(spec, side, np.zeros(faas.SLOTS_PER_HAND))[0]


def link_positions(spec: HandSpec, side: Side, q, links, canonical: bool = False) -> np.ndarray:
    """Positions ``(B, len(links), 3)`` of ``links`` for joint values ``q`` ``(B, n)``.

    In the URDF root frame, or with ``canonical`` in the hand's canonical FAAS wrist frame
    (``T_root_canonical = T_root_wrist @ R_wrist_canonical``).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    names = faas.faas_map(spec, side).joint_names
    poses = link_poses_numpy(spec.urdf_info(side), {n: q[:, i] for i, n in enumerate(names)}, len(q))
    pts = np.stack([poses[lk][:, :3, 3] for lk in links], axis=1)
    if not canonical:
        return pts
    T = poses[spec.wrist_link].copy()
    T[:, :3, :3] = T[:, :3, :3] @ np.asarray(spec.side(side).R_wrist_canonical, dtype=float)
    R, t = T[:, :3, :3], T[:, :3, 3]
    return np.einsum("bji,bnj->bni", R, pts - t[:, None, :])


def finger_chain(spec: HandSpec, side: Side, tip: str) -> list[str]:
    """Movable joints from the root to ``tip``, root first."""
    info = spec.urdf_info(side)
    by_child = {j.child: j for j in info.joints}
    chain, link = [], tip
    while link in by_child:
        j = by_child[link]
        if j.movable:
            chain.append(j.name)
        link = j.parent
    return chain[::-1]
