"""Per-finger kinematic chains for the retargeting hot loop.

When every independent joint moves exactly one fingertip (true of the eight first-party hands:
fingers share no joint, and mimic joints follow a master of their own finger), fingertip IK
decouples into one small problem per finger. :class:`FingerChains` lays the hand out for that:
each finger's movable joints as a serial chain padded to a common depth ``D`` (identity joints at
the root end), the finger axis first so every level is one batched matrix product. The parent
rotation is multiplied by a fused constant ``W = [C_R, C_R K, C_R K^2, C_R a, C_p]`` (3 x 11), which
yields in one product the joint's rotation terms (Rodrigues), its world axis and its position.

Shapes: ``m`` fingers, ``B`` frames, ``D`` chain depth, ``S`` independent joints per finger (padded).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from unidex_core._optional import require

__all__ = ["FingerChains"]


class FingerChains:
    """Built from a :class:`~unidex_core.kinematics.model.HandModel` (whose fingertip kernel it reuses).

    Attributes:
        decoupled: every independent joint moves exactly one fingertip (else use the coupled solver).
        zidx: ``(m, S)`` index of each finger's independent joints into the model's independent joints
            (padding: ``k``, a column of zeros).
        zvalid: ``(m, S)`` 1 for real entries, 0 for padding.
    """

    def __init__(self, model):
        k = model._kernel
        n, m = len(k.parent), len(k.tip_parent)
        chains = []
        for i in range(m):
            f, ch = int(k.tip_parent[i]), []
            while f != 0:
                ch.append(f - 1)
                f = int(k.parent[f - 1])
            chains.append(ch[::-1])
        self.m = m
        self.D = D = max(1, max(len(c) for c in chains))
        A, b = model.mimic.A, model.mimic.b
        kk = A.shape[1]
        moves = (k.ancestor.astype(float) @ (np.abs(A) > 0)) > 0  # (m, kk): finger i depends on z_j
        per_finger = [np.flatnonzero(r) for r in moves]
        counts = moves.sum(axis=0)
        self.decoupled = bool(np.all(counts == 1)) and not k.prismatic.any()
        self.S = S = max(1, max(len(z) for z in per_finger))
        zidx = np.full((m, S), kk, dtype=np.int64)
        zvalid = np.zeros((m, S))
        for i, z in enumerate(per_finger):
            zidx[i, :len(z)] = z
            zvalid[i, :len(z)] = 1.0
        ax = k.axis
        Kx = np.zeros((n, 3, 3))
        Kx[:, 0, 1], Kx[:, 0, 2], Kx[:, 1, 2] = -ax[:, 2], ax[:, 1], -ax[:, 0]
        Kx[:, 1, 0], Kx[:, 2, 0], Kx[:, 2, 1] = ax[:, 2], -ax[:, 1], ax[:, 0]
        W = np.zeros((D, m, 3, 11))
        G = np.zeros((m, D, S))  # q_chain[i, d] = sum_s G[i, d, s] z_f[i, s] + g0[i, d]
        g0 = np.zeros((m, D))
        A_pad = np.concatenate([A, np.zeros((n, 1))], axis=1)
        for i, ch in enumerate(chains):
            padded: list[int | None] = [None] * (D - len(ch)) + list(ch)
            for d, j in enumerate(padded):
                if j is None:
                    CR, Cp, K, a = np.eye(3), np.zeros(3), np.zeros((3, 3)), np.zeros(3)
                else:
                    CR, Cp, K, a = k.C[j, :3, :3], k.C[j, :3, 3], Kx[j], ax[j]
                    G[i, d] = A_pad[j, zidx[i]] * zvalid[i]
                    g0[i, d] = b[j]
                W[d, i, :, 0:3] = CR
                W[d, i, :, 3:6] = CR @ K
                W[d, i, :, 6:9] = CR @ K @ K
                W[d, i, :, 9] = CR @ a
                W[d, i, :, 10] = Cp
        self.zidx, self.zvalid = zidx, zvalid
        self._np = {"W": W, "G": G, "g0": g0, "tip_p": k.tip_C[:, :3, 3]}
        self._t: dict = {}

    def arrays(self) -> dict:
        """The chain constants as contiguous float64 numpy arrays: ``W (D, m, 3, 11)``, ``G (m, D, S)``,
        ``g0 (m, D)``, ``tip_p (m, 3)`` (for the compiled solver, :mod:`unidex_core.retarget._fingers_numba`)."""
        if "np64" not in self._t:
            self._t["np64"] = {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in self._np.items()}
        return self._t["np64"]

    def consts(self, dtype, device) -> dict:
        key = (dtype, device)
        if key not in self._t:
            torch = require("torch")
            t = lambda a: torch.as_tensor(a, dtype=dtype, device=device)  # noqa: E731
            c = self._np
            self._t[key] = {
                "W": [t(c["W"][d]) for d in range(self.D)],  # each (m, 3, 11)
                "G": t(c["G"]),  # (m, D, S)
                "g0": t(c["g0"])[:, :, None],  # (m, D, 1)
                "tip_p": t(c["tip_p"])[:, :, None],  # (m, 3, 1)
            }
        return self._t[key]

    def tips_and_jacobian(self, z_f):
        """``z_f`` ``(m, B, S)`` per-finger independent joints -> tips ``(m, B, 3)`` (base frame) and
        ``J`` ``(m, B, 3, S)`` = d tip / d z_f."""
        torch = require("torch")
        c = self.consts(z_f.dtype, z_f.device)
        m, B, S = z_f.shape
        qc = torch.bmm(c["G"], z_f.transpose(1, 2)) + c["g0"]  # (m, D, B)
        s, cc = torch.sin(qc), 1 - torch.cos(qc)
        R: Any = None  # torch.Tensor once the first joint is placed
        p: Any = None
        ps, axs = [], []
        for d in range(self.D):
            if R is None:
                M = c["W"][d][:, None].expand(m, B, 3, 11)
                p_j = M[..., 10]
            else:
                M = torch.bmm(R.reshape(m, B * 3, 3), c["W"][d]).reshape(m, B, 3, 11)
                p_j = p + M[..., 10]
            R = M[..., 0:3] + s[:, d, :, None, None] * M[..., 3:6] + cc[:, d, :, None, None] * M[..., 6:9]
            p = p_j
            ps.append(p_j)
            axs.append(M[..., 9])
        tips = p + torch.bmm(R.reshape(m, B * 3, 3), c["tip_p"]).reshape(m, B, 3)
        P = torch.stack(ps, 1)  # (m, D, B, 3)
        AX = torch.stack(axs, 1)
        lin = torch.linalg.cross(AX, tips[:, None] - P, dim=-1)  # (m, D, B, 3)
        J = torch.bmm(lin.permute(0, 2, 3, 1).reshape(m, B * 3, self.D), c["G"]).reshape(m, B, 3, S)
        return tips, J
