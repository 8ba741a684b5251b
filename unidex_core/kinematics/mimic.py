"""The mimic map: independent joints <-> all actuated joints, from the URDF's ``<mimic>`` tags."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from unidex_core.urdf_info import UrdfInfo

__all__ = ["MimicMap"]


@dataclass(frozen=True)
class MimicMap:
    """``q_full = A @ q_ind + b``: the affine map from independent to actuated joints.

    The one owner of applying the URDF's ``<mimic>`` relations, ``q[slave] = multiplier * q[master] + offset``
    (:meth:`enforce` on actuated values, :meth:`expand` from independent ones); masters are never mimic
    joints themselves (:func:`~unidex_core.urdf_info.read_urdf_info` refuses chains).

    Attributes:
        actuated: names of all actuated joints (URDF order), ``(n,)``.
        independent: names of the independent joints (URDF order), ``(m,)``.
        A: ``(n, m)``; b: ``(n,)``.
        independent_index: position of each independent joint in ``actuated``, ``(m,)``.
        relations: ``(slave, master, multiplier, offset)`` per mimic joint (URDF order), indices into
            ``actuated``.
    """

    actuated: tuple[str, ...]
    independent: tuple[str, ...]
    A: np.ndarray
    b: np.ndarray
    independent_index: np.ndarray
    relations: tuple[tuple[int, int, float, float], ...] = ()

    @classmethod
    def from_urdf_info(cls, info: UrdfInfo) -> MimicMap:
        act, ind = info.actuated_joints, info.independent_joints
        A = np.zeros((len(act), len(ind)))
        b = np.zeros(len(act))
        ind_pos = {n: k for k, n in enumerate(ind)}
        mimic = info.mimic
        for i, name in enumerate(act):
            if name in mimic:
                m = mimic[name]
                A[i, ind_pos[m.master]] = m.multiplier
                b[i] = m.offset
            else:
                A[i, ind_pos[name]] = 1.0
        relations = tuple((i, act.index(mimic[n].master), mimic[n].multiplier, mimic[n].offset)
                          for i, n in enumerate(act) if n in mimic)
        return cls(act, ind, A, b, np.array([act.index(n) for n in ind], dtype=np.int64), relations)

    @cached_property
    def _relation_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        r = self.relations
        return (np.array([x[0] for x in r], dtype=np.int64), np.array([x[1] for x in r], dtype=np.int64),
                np.array([x[2] for x in r], dtype=np.float64), np.array([x[3] for x in r], dtype=np.float64))

    def enforce(self, q_full) -> np.ndarray:
        """``(..., n)`` actuated values -> a copy in which every mimic joint is recomputed from its master
        (``multiplier * q[master] + offset``); the independent joints are kept as given."""
        q = np.array(q_full, dtype=np.float64)
        slave, master, mult, off = self._relation_arrays
        q[..., slave] = mult * q[..., master] + off
        return q

    def expand(self, q_ind) -> np.ndarray:
        """``(..., m)`` independent -> ``(..., n)`` actuated values (mimic constraints exact)."""
        q_ind = np.asarray(q_ind, dtype=np.float64)
        q = np.zeros(q_ind.shape[:-1] + (len(self.actuated),))
        q[..., self.independent_index] = q_ind
        return self.enforce(q)

    def reduce(self, q_full) -> np.ndarray:
        """``(..., n)`` actuated -> ``(..., m)`` independent values (reads the masters)."""
        return np.asarray(q_full, dtype=np.float64)[..., self.independent_index]

    def independent_limits(self, info: UrdfInfo) -> tuple[np.ndarray, np.ndarray]:
        """Limits ``(m,)`` of the independent joints such that every slave stays in its own limits."""
        lim = info.limits()
        lo = np.array([lim[n][0] for n in self.independent])
        hi = np.array([lim[n][1] for n in self.independent])
        for i, name in enumerate(self.actuated):
            if name in self.independent:
                continue
            k = int(np.flatnonzero(self.A[i])[0])
            mult, off = self.A[i, k], self.b[i]
            a, c = sorted(((lim[name][0] - off) / mult, (lim[name][1] - off) / mult))
            lo[k], hi[k] = max(lo[k], a), min(hi[k], c)
        return lo, hi
