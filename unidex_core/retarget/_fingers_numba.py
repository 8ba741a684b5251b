"""The per-finger projected Levenberg-Marquardt of :meth:`.solver.Retargeter._solve_fingers`, compiled with numba.

The same iteration as the torch path, one (finger, start x frame) problem at a time with its ``S`` independent
joints held in small arrays instead of batched tensors: the torch path spends most of its time dispatching small
kernels (about 30 per iteration over ``(m, S*B, S)`` tensors).
Every step is the torch path's: the chain forward kinematics of :class:`~unidex_core.kinematics.chains.
FingerChains` (``W``, ``G``, ``g0``, ``tip_p``), the cost, the active set, the damped normal equations
(solved by Gaussian elimination with partial pivoting, as LAPACK's ``gesv``), the clamp and
:func:`.solver._lm_accept`'s accept/reject and convergence rule. Sums run in another order, so results agree
with the torch path to rounding (``tests/test_retarget_numba.py``), not bit for bit.

Only :func:`solve_fingers` is meant to be called; it needs numba (extra ``pointcloud``).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["solve_fingers"]


@numba.njit(cache=True, nogil=True, inline="always")
def _fk(W, G, g0, tip_p, i, z, S, D, tips, J, P, AX, R, Rn, p, row):
    """Fingertip ``tips (3,)`` and ``J (3, S)`` of finger ``i`` at its joints ``z (S,)`` (base frame);
    scratch: ``P``, ``AX`` ``(D, 3)`` each level's joint position and world axis, ``R``, ``Rn`` ``(3, 3)``,
    ``p (3,)``, ``row (11,)``."""
    for d in range(D):
        q = g0[i, d]
        for s in range(S):
            q += G[i, d, s] * z[s]
        sq = np.sin(q)
        cq = 1.0 - np.cos(q)
        for a in range(3):
            if d == 0:
                for c in range(11):
                    row[c] = W[0, i, a, c]
            else:
                for c in range(11):
                    acc = 0.0
                    for e in range(3):
                        acc += R[a, e] * W[d, i, e, c]
                    row[c] = acc
            for c in range(3):
                Rn[a, c] = row[c] + sq * row[3 + c] + cq * row[6 + c]
            AX[d, a] = row[9]
            p[a] = (row[10] if d == 0 else p[a] + row[10])
            P[d, a] = p[a]
        for a in range(3):
            for c in range(3):
                R[a, c] = Rn[a, c]
    for a in range(3):
        acc = p[a]
        for e in range(3):
            acc += R[a, e] * tip_p[i, e]
        tips[a] = acc
    for a in range(3):
        for s in range(S):
            J[a, s] = 0.0
    for d in range(D):
        vx = tips[0] - P[d, 0]
        vy = tips[1] - P[d, 1]
        vz = tips[2] - P[d, 2]
        lx = AX[d, 1] * vz - AX[d, 2] * vy
        ly = AX[d, 2] * vx - AX[d, 0] * vz
        lz = AX[d, 0] * vy - AX[d, 1] * vx
        for s in range(S):
            gs = G[i, d, s]
            J[0, s] += lx * gs
            J[1, s] += ly * gs
            J[2, s] += lz * gs


@numba.njit(cache=True, nogil=True, inline="always")
def _cost(tips, y, z, zr, zp, w_rest, wp, S, r):
    """Residual ``r = tips - y`` and the cost ``|r|^2 + w_rest |z - zr|^2 + wp |z - zp|^2``."""
    c = 0.0
    for a in range(3):
        r[a] = tips[a] - y[a]
        c += r[a] * r[a]
    c1 = 0.0
    c2 = 0.0
    for s in range(S):
        c1 += (z[s] - zr[s]) ** 2
        c2 += wp * (z[s] - zp[s]) ** 2
    return c + w_rest * c1 + c2


@numba.njit(cache=True, nogil=True, inline="always")
def _gesv(H, x, S):
    """Solve ``H x = b`` in place (``x`` holds ``b``) by Gaussian elimination with partial pivoting."""
    for c in range(S):
        piv = c
        best = abs(H[c, c])
        for rr in range(c + 1, S):
            if abs(H[rr, c]) > best:
                best = abs(H[rr, c])
                piv = rr
        if piv != c:
            for cc in range(S):
                t = H[c, cc]
                H[c, cc] = H[piv, cc]
                H[piv, cc] = t
            t = x[c]
            x[c] = x[piv]
            x[piv] = t
        for rr in range(c + 1, S):
            f = H[rr, c] / H[c, c]
            for cc in range(c, S):
                H[rr, cc] -= f * H[c, cc]
            x[rr] -= f * x[c]
    for c in range(S - 1, -1, -1):
        acc = x[c]
        for cc in range(c + 1, S):
            acc -= H[c, cc] * x[cc]
        x[c] = acc / H[c, c]


@numba.njit(cache=True, nogil=True)
def _solve(W, G, g0, tip_p, y, z0, zr, zp, wp, lo, hi, pad, w_rest, n_iter, tol, rtol):
    m, SB, S = z0.shape
    D = W.shape[0]
    z_out = np.empty((m, SB, S))
    r_out = np.empty((m, SB, 3))
    cost_out = np.empty((m, SB))
    conv_out = np.zeros((m, SB), np.bool_)
    tips = np.empty(3)
    J = np.empty((3, S))
    Jc = np.empty((3, S))
    P = np.empty((D, 3))
    AX = np.empty((D, 3))
    r = np.empty(3)
    rc = np.empty(3)
    z = np.empty(S)
    zc = np.empty(S)
    g = np.empty(S)
    free = np.empty(S)
    H = np.empty((S, S))
    x = np.empty(S)
    R = np.empty((3, 3))
    Rn = np.empty((3, 3))
    p = np.empty(3)
    row = np.empty(11)
    for i in range(m):
        for b in range(SB):
            w = wp[b]
            for s in range(S):
                z[s] = z0[i, b, s]
            _fk(W, G, g0, tip_p, i, z, S, D, tips, J, P, AX, R, Rn, p, row)
            cost = _cost(tips, y[i, b], z, zr[i, b], zp[i, b], w_rest, w, S, r)
            lam = 1e-4
            conv = False
            for _ in range(n_iter):
                for s in range(S):
                    acc = 0.0
                    for a in range(3):
                        acc += J[a, s] * r[a]
                    g[s] = acc + w_rest * (z[s] - zr[i, b, s]) + w * (z[s] - zp[i, b, s])
                    held = ((z[s] <= lo[i, s]) and (g[s] > 0)) or ((z[s] >= hi[i, s]) and (g[s] < 0)) or pad[i, s]
                    free[s] = 0.0 if held else 1.0
                for s in range(S):
                    for t in range(S):
                        acc = 0.0
                        for a in range(3):
                            acc += J[a, s] * J[a, t]
                        H[s, t] = acc
                for s in range(S):
                    H[s, s] += (w_rest + w) + lam * (H[s, s] + 1e-9)
                for s in range(S):
                    for t in range(S):
                        H[s, t] *= free[s] * free[t]
                    H[s, s] += 1.0 - free[s]
                    x[s] = -g[s] * free[s]
                _gesv(H, x, S)
                step_max = 0.0
                for s in range(S):
                    v = min(max(z[s] + x[s], lo[i, s]), hi[i, s])
                    zc[s] = v
                    step_max = max(step_max, abs(v - z[s]))
                _fk(W, G, g0, tip_p, i, zc, S, D, tips, Jc, P, AX, R, Rn, p, row)
                cost_c = _cost(tips, y[i, b], zc, zr[i, b], zp[i, b], w_rest, w, S, rc)
                accept = cost_c < cost
                decrease = cost - cost_c if accept else 0.0
                if (accept and decrease < tol + rtol * cost_c) or step_max < 1e-10:
                    conv = True
                if accept:
                    for s in range(S):
                        z[s] = zc[s]
                        for a in range(3):
                            J[a, s] = Jc[a, s]
                    for a in range(3):
                        r[a] = rc[a]
                    cost = cost_c
                    lam = lam * 0.3
                else:
                    lam = lam * 10.0
                lam = min(max(lam, 1e-9), 1e6)
            for s in range(S):
                z_out[i, b, s] = z[s]
            for a in range(3):
                r_out[i, b, a] = r[a]
            cost_out[i, b] = cost
            conv_out[i, b] = conv
    return z_out, r_out, cost_out, conv_out


def solve_fingers(consts: dict, y, z0, zr, zp, wp, lo, hi, pad, w_rest: float, n_iter: int, tol: float,
                  rtol: float):
    """Run the per-finger LM; every array is float64 numpy (``pad`` bool).

    Args:
        consts: :meth:`FingerChains.arrays` (``W (D, m, 3, 11)``, ``G (m, D, S)``, ``g0 (m, D)``,
            ``tip_p (m, 3)``).
        y: ``(m, SB, 3)`` targets per finger; ``z0``, ``zr``, ``zp``: ``(m, SB, S)`` start, rest and previous
            joints (padding entries 0); ``wp``: ``(SB,)`` temporal weights; ``lo``, ``hi``, ``pad``: ``(m, S)``.

    Returns:
        ``z (m, SB, S)``, residual vectors ``r (m, SB, 3)``, ``cost (m, SB)``, ``converged (m, SB)`` after
        ``n_iter`` iterations.
    """
    c = consts
    return _solve(c["W"], c["G"], c["g0"], c["tip_p"], np.ascontiguousarray(y), np.ascontiguousarray(z0),
                  np.ascontiguousarray(zr), np.ascontiguousarray(zp), np.ascontiguousarray(wp),
                  np.ascontiguousarray(lo), np.ascontiguousarray(hi), np.ascontiguousarray(pad), float(w_rest),
                  int(n_iter), float(tol), float(rtol))
