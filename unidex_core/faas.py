"""FAAS, the function-aligned action space: one 82-dim vector for any dexterous hand.

Layout (right hand first, as the official code)::

    [ 0: 9]  right wrist   6D rotation (first two COLUMNS of R) + translation (m)
    [ 9:18]  left wrist    same
    [18:50]  right joint slots 0..31
    [50:82]  left joint slots 0..31

Joint slots: 5 per finger, base ``b = 5 * finger`` (thumb 0, index 1, middle 2, ring 3, little 4).
Inside a block: ``b+0`` extra (thumb CMC rotation), ``b+1`` ab/adduction or thumb rotation,
``b+2 .. b+4`` proximal -> distal flexion (flexion positive, 0 = open). Slots 25-26 hold extra
wrist/metacarpal joints (Shadow LFJ5, THJ3); 27-31 are reserved.

Every vector travels with a boolean *slot mask* of the same shape: which dims this hand
drives and which hands are present, so losses and metrics can ignore the rest.

All functions are numpy, batch dimensions first (``(..., 82)``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Literal

import numpy as np

from unidex_core.kinematics.mimic import MimicMap

if TYPE_CHECKING:
    from unidex_core.specs import HandSpec

__all__ = [
    "DIM",
    "WRIST_DIM",
    "SLOTS_PER_HAND",
    "FINGERS",
    "FINGER_BASE",
    "EXTRA_SLOTS",
    "RESERVED_SLOTS",
    "WRIST",
    "JOINTS",
    "UNSEEN_POSE9",
    "finger_of_slot",
    "dim_names",
    "rot6d_from_matrix",
    "matrix_from_rot6d",
    "pose9d_from_matrix",
    "matrix_from_pose9d",
    "pose9d_to_official",
    "pose9d_from_official",
    "FaasMap",
    "faas_map",
    "encode",
    "decode",
    "slot_mask",
    "relative_chunk",
    "absolute_chunk",
    "slot_ranges",
    "Normalizer",
]

DIM = 82
WRIST_DIM = 9
SLOTS_PER_HAND = 32
FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")
FINGER_BASE: dict[str, int] = {f: 5 * i for i, f in enumerate(FINGERS)}
EXTRA_SLOTS: tuple[int, ...] = (25, 26)
RESERVED_SLOTS: tuple[int, ...] = tuple(range(27, 32))
WRIST: dict[str, slice] = {"right": slice(0, 9), "left": slice(9, 18)}
JOINTS: dict[str, slice] = {"right": slice(18, 50), "left": slice(50, 82)}
SIDE_ORDER: tuple[Literal["right"], Literal["left"]] = ("right", "left")
"""The hand sides in FAAS order (right first): the official 82-D layout. Every side loop and list of sides uses it."""
UNSEEN_POSE9 = np.array([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
"""The 9D pose of a missing hand: identity rotation, zero translation."""

_SLOT_ROLE = ("extra", "abduction", "flex1", "flex2", "flex3")


def finger_of_slot(slot: int) -> str:
    """``'thumb'``..``'little'`` for slots 0-24, ``'extra'`` for 25-26, ``'reserved'`` for 27-31."""
    if not 0 <= slot < SLOTS_PER_HAND:
        raise ValueError(f"slot {slot} is outside 0..{SLOTS_PER_HAND - 1}")
    if slot < 25:
        return FINGERS[slot // 5]
    return "extra" if slot in EXTRA_SLOTS else "reserved"


def slot_label(slot: int) -> str:
    """A readable name of a joint slot, e.g. ``'index.flex1'`` or ``'extra25'``."""
    f = finger_of_slot(slot)
    if slot < 25:
        return f"{f}.{_SLOT_ROLE[slot % 5]}"
    return f"{f}{slot}"


def dim_names() -> list[str]:
    """Names of the 82 dims, e.g. ``right.wrist.rot0`` .. ``left.slot31.reserved31``."""
    names: list[str] = []
    for side in SIDE_ORDER:
        names += [f"{side}.wrist.rot{i}" for i in range(6)] + [f"{side}.wrist.{a}" for a in "xyz"]
    for side in SIDE_ORDER:
        names += [f"{side}.slot{s:02d}.{slot_label(s)}" for s in range(SLOTS_PER_HAND)]
    return names


# --- rotations -----------------------------------------------------------------------------------
def rot6d_from_matrix(R) -> np.ndarray:
    """``(..., 3, 3)`` -> ``(..., 6)``: the first two columns of R (local x and y axes), x first."""
    R = np.asarray(R, dtype=np.float64)
    return np.concatenate([R[..., :, 0], R[..., :, 1]], axis=-1)


def matrix_from_rot6d(d6) -> np.ndarray:
    """``(..., 6)`` -> ``(..., 3, 3)`` by Gram-Schmidt; the third column is ``x cross y``."""
    d6 = np.asarray(d6, dtype=np.float64)
    a, b = d6[..., 0:3], d6[..., 3:6]
    x = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-12)
    b = b - np.sum(x * b, axis=-1, keepdims=True) * x
    y = b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), 1e-12)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


def pose9d_from_matrix(T) -> np.ndarray:
    """``(..., 4, 4)`` -> ``(..., 9)`` = 6D rotation (columns) followed by translation."""
    T = np.asarray(T, dtype=np.float64)
    return np.concatenate([rot6d_from_matrix(T[..., :3, :3]), T[..., :3, 3]], axis=-1)


def matrix_from_pose9d(p9) -> np.ndarray:
    """``(..., 9)`` -> ``(..., 4, 4)``."""
    p9 = np.asarray(p9, dtype=np.float64)
    T = np.zeros(p9.shape[:-1] + (4, 4))
    T[..., :3, :3] = matrix_from_rot6d(p9[..., :6])
    T[..., :3, 3] = p9[..., 6:9]
    T[..., 3, 3] = 1.0
    return T


def pose9d_to_official(p9) -> np.ndarray:
    """Ours (6D columns, then t) -> the official code's order (t, then the first two ROWS of R)."""
    R = matrix_from_rot6d(np.asarray(p9, dtype=np.float64)[..., :6])
    t = np.asarray(p9, dtype=np.float64)[..., 6:9]
    return np.concatenate([t, R[..., 0, :], R[..., 1, :]], axis=-1)


def pose9d_from_official(o9) -> np.ndarray:
    """The official order (t, row 0, row 1; rows Gram-Schmidt'ed) -> ours."""
    o9 = np.asarray(o9, dtype=np.float64)
    R_T = matrix_from_rot6d(o9[..., 3:9])  # columns of R^T are the rows of R
    return np.concatenate([rot6d_from_matrix(np.swapaxes(R_T, -1, -2)), o9[..., 0:3]], axis=-1)


# --- per-hand joint maps -------------------------------------------------------------------------
@dataclass(frozen=True)
class FaasMap:
    """How one side of one hand fills the 32 joint slots.

    Attributes:
        joint_names: actuated joints in URDF order (the order of ``q``), shape ``(n,)``.
        slots, scale, offset: per joint, ``slot_value = scale * q + offset``; shapes ``(n,)``.
        mimic_map: the side's :class:`~unidex_core.kinematics.mimic.MimicMap` (the URDF's mimic relations).
    """

    hand: str
    side: str
    joint_names: tuple[str, ...]
    slots: np.ndarray
    scale: np.ndarray
    offset: np.ndarray
    mimic_map: MimicMap

    @property
    def mimic(self) -> tuple[tuple[int, int, float, float], ...]:
        """``(joint index, master index, multiplier, offset)`` per mimic joint (:attr:`MimicMap.relations`)."""
        return self.mimic_map.relations

    def encode_joints(self, q) -> np.ndarray:
        """``(..., n)`` joint values -> ``(..., 32)`` slot values (unused slots 0)."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape[-1] != len(self.joint_names):
            raise ValueError(
                f"{self.hand}/{self.side}: q has {q.shape[-1]} values, expected {len(self.joint_names)} "
                f"({', '.join(self.joint_names)})"
            )
        out = np.zeros(q.shape[:-1] + (SLOTS_PER_HAND,))
        out[..., self.slots] = q * self.scale + self.offset
        return out

    def decode_joints(self, slots, enforce_mimic: bool = True) -> np.ndarray:
        """``(..., 32)`` slot values -> ``(..., n)`` joint values.

        With ``enforce_mimic`` every mimic joint is recomputed from its master, so the result
        satisfies the URDF's constraints exactly even when the vector came from another hand.
        """
        s = np.asarray(slots, dtype=np.float64)
        q = (s[..., self.slots] - self.offset) / self.scale
        return self.mimic_map.enforce(q) if enforce_mimic else q

    @property
    def mask(self) -> np.ndarray:
        """``(32,)`` bool: the slots this side drives."""
        m = np.zeros(SLOTS_PER_HAND, dtype=bool)
        m[self.slots] = True
        return m


@cache
def _faas_map_cached(spec: HandSpec, side: str) -> FaasMap:
    hs = spec.side(side)
    info = spec.urdf_info(side)  # type: ignore[arg-type]
    names = info.actuated_joints
    return FaasMap(
        hand=spec.name,
        side=side,
        joint_names=names,
        slots=np.array([hs.faas[n].slot for n in names], dtype=np.int64),
        scale=np.array([hs.faas[n].scale for n in names]),
        offset=np.array([hs.faas[n].offset for n in names]),
        mimic_map=MimicMap.from_urdf_info(info),
    )


def faas_map(spec: HandSpec, side: str) -> FaasMap:
    """The :class:`FaasMap` of ``spec``'s ``side`` (cached)."""
    return _faas_map_cached(spec, side)


def encode(
    spec: HandSpec,
    q: Mapping[str, np.ndarray | None],
    T_ref_wrist: Mapping[str, np.ndarray | None],
) -> tuple[np.ndarray, np.ndarray]:
    """Hand joints and canonical wrist poses -> FAAS vectors and slot masks.

    Args:
        spec: the hand.
        q: per side (``"left"``/``"right"``) joint values ``(..., n_actuated)`` in URDF order, or
            ``None``/missing when that hand is absent.
        T_ref_wrist: per side the canonical wrist pose ``(..., 4, 4)`` in the reference frame
            (e.g. the camera); ``None``/missing when absent.

    Returns:
        ``(vec, mask)``, both ``(..., 82)``; an absent hand gets the identity wrist and zero joints,
        and its dims are ``False`` in the mask.
    """
    batch: tuple[int, ...] | None = None
    for side in SIDE_ORDER:
        for src in (q.get(side), T_ref_wrist.get(side)):
            if src is not None:
                shape = np.shape(src)[:-1] if src is q.get(side) else np.shape(src)[:-2]
                if batch is not None and tuple(shape) != batch:
                    raise ValueError(f"batch shapes differ between sides/inputs: {batch} vs {tuple(shape)}")
                batch = tuple(shape)
    batch = batch or ()
    vec = np.zeros(batch + (DIM,))
    mask = np.zeros(batch + (DIM,), dtype=bool)
    for side in SIDE_ORDER:
        qs, Ts = q.get(side), T_ref_wrist.get(side)
        if (qs is None) != (Ts is None):
            raise ValueError(f"side '{side}': give both q and T_ref_wrist, or neither")
        if qs is None:
            vec[..., WRIST[side]] = UNSEEN_POSE9
            continue
        fm = faas_map(spec, side)
        vec[..., WRIST[side]] = pose9d_from_matrix(Ts)
        vec[..., JOINTS[side]] = fm.encode_joints(qs)
        mask[..., WRIST[side]] = True
        mask[..., JOINTS[side]] = fm.mask
    return vec, mask


def decode(
    spec: HandSpec,
    vec,
    sides: Iterable[str] | None = None,
    enforce_mimic: bool = True,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """FAAS vectors ``(..., 82)`` -> ``{side: (q (..., n_actuated), T_ref_wrist (..., 4, 4))}``.

    Works for a vector produced from any hand (cross-embodiment transfer): the target hand
    reads its own slots, and mimic joints are re-derived from their masters.
    """
    vec = np.asarray(vec, dtype=np.float64)
    if vec.shape[-1] != DIM:
        raise ValueError(f"FAAS vectors have {DIM} dims, got shape {vec.shape}")
    out = {}
    for side in sides if sides is not None else [s for s in SIDE_ORDER if s in spec.sides]:
        fm = faas_map(spec, side)
        out[side] = (
            fm.decode_joints(vec[..., JOINTS[side]], enforce_mimic=enforce_mimic),
            matrix_from_pose9d(vec[..., WRIST[side]]),
        )
    return out


def slot_mask(spec: HandSpec, present: Iterable[str]) -> np.ndarray:
    """``(82,)`` bool mask for ``spec`` with the hands in ``present`` (e.g. ``["right"]``)."""
    m = np.zeros(DIM, dtype=bool)
    for side in present:
        m[WRIST[side]] = True
        m[JOINTS[side]] = faas_map(spec, side).mask
    return m


# --- action chunks -------------------------------------------------------------------------------
def _map_wrists(vec_chunk, vec_cur, fn) -> np.ndarray:
    chunk = np.array(vec_chunk, dtype=np.float64, copy=True)
    cur = np.asarray(vec_cur, dtype=np.float64)
    for side in SIDE_ORDER:
        T_cur = matrix_from_pose9d(cur[..., WRIST[side]])[..., None, :, :]
        T_k = matrix_from_pose9d(chunk[..., WRIST[side]])
        chunk[..., WRIST[side]] = pose9d_from_matrix(fn(T_cur, T_k))
    return chunk


def relative_chunk(vec_chunk, vec_cur) -> np.ndarray:
    """Absolute chunk ``(..., H, 82)`` -> wrists relative to the current wrist, ``T_rel = inv(T_cur) @ T_k``.

    ``vec_cur`` is the current state ``(..., 82)``. Joint slots stay absolute.
    """
    from unidex_core.geometry import invert_transform

    return _map_wrists(vec_chunk, vec_cur, lambda T_cur, T_k: invert_transform(T_cur) @ T_k)


def absolute_chunk(rel_chunk, vec_cur) -> np.ndarray:
    """Inverse of :func:`relative_chunk`: ``T_k = T_cur @ T_rel``."""
    return _map_wrists(rel_chunk, vec_cur, lambda T_cur, T_rel: T_cur @ T_rel)


# --- normalisation -------------------------------------------------------------------------------
def slot_ranges(specs: Iterable[HandSpec]) -> tuple[np.ndarray, np.ndarray]:
    """Per joint slot ``(32,)`` min and max of ``scale * [lower, upper] + offset`` over hands and sides.

    Slots no hand drives get ``(0, 0)``.
    """
    lo = np.full(SLOTS_PER_HAND, np.inf)
    hi = np.full(SLOTS_PER_HAND, -np.inf)
    for spec in specs:
        for side in spec.sides:
            fm = faas_map(spec, side)
            limits = spec.urdf_info(side).limits()
            for j, name in enumerate(fm.joint_names):
                a, b = (fm.scale[j] * v + fm.offset[j] for v in limits[name])
                s = fm.slots[j]
                lo[s], hi[s] = min(lo[s], a, b), max(hi[s], a, b)
    unused = ~np.isfinite(lo)
    lo[unused], hi[unused] = 0.0, 0.0
    return lo, hi


@dataclass(frozen=True)
class Normalizer:
    """Min-max normalisation of FAAS vectors to [-1, 1]: ``x_n = 2 (x - mid) / (max - min)``.

    Dims whose range is (near) zero map to 0 and back to their midpoint, never divide by ~0.
    Wrist dims default to the range [-1, 1] (6D entries are unit-bounded; translations in metres).
    """

    low: np.ndarray
    high: np.ndarray
    eps: float = 1e-6

    @classmethod
    def from_hands(cls, specs: Iterable[HandSpec], wrist_range: tuple[float, float] = (-1.0, 1.0)) -> Normalizer:
        slo, shi = slot_ranges(list(specs))
        low = np.concatenate([np.full(18, wrist_range[0]), slo, slo])
        high = np.concatenate([np.full(18, wrist_range[1]), shi, shi])
        return cls(low, high)

    @property
    def _span(self) -> np.ndarray:
        return self.high - self.low

    def normalize(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        span, mid = self._span, (self.high + self.low) / 2
        ok = span > self.eps
        return np.where(ok, 2.0 * (x - mid) / np.where(ok, span, 1.0), 0.0)

    def unnormalize(self, y) -> np.ndarray:
        y = np.asarray(y, dtype=np.float64)
        return y * self._span / 2.0 + (self.high + self.low) / 2

    def to_dict(self) -> dict:
        return {"low": self.low.tolist(), "high": self.high.tolist(), "eps": self.eps}

    @classmethod
    def from_dict(cls, d: Mapping) -> Normalizer:
        return cls(np.asarray(d["low"], float), np.asarray(d["high"], float), float(d.get("eps", 1e-6)))
