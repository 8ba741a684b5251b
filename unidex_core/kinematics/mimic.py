"""The mimic map: independent joints <-> all actuated joints, from the URDF's ``<mimic>`` tags."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from unidex_core.urdf_info import UrdfInfo

__all__ = ["MimicMap"]


@dataclass(frozen=True)
class MimicMap:
    """``q_full = A @ q_ind + b``: the affine map from independent to actuated joints.

    Attributes:
        actuated: names of all actuated joints (URDF order), ``(n,)``.
        independent: names of the independent joints (URDF order), ``(m,)``.
        A: ``(n, m)``; b: ``(n,)``.
        independent_index: position of each independent joint in ``actuated``, ``(m,)``.
    """

    actuated: tuple[str, ...]
    independent: tuple[str, ...]
    A: np.ndarray
    b: np.ndarray
    independent_index: np.ndarray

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
        return cls(act, ind, A, b, np.array([act.index(n) for n in ind], dtype=np.int64))

    def expand(self, q_ind) -> np.ndarray:
        """``(..., m)`` independent -> ``(..., n)`` actuated values (mimic constraints exact)."""
        return np.asarray(q_ind, dtype=np.float64) @ self.A.T + self.b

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
