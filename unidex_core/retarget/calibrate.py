"""Automatic calibration of the dummy-base offset ``T_offset`` (6 numbers) for a (source, hand) pair.

Jointly fits the offset and every sample frame's joints (Levenberg-Marquardt; the per-frame joint
blocks are eliminated with a Schur complement, so the cost is linear in the number of frames),
with a prior pulling the offset toward its starting value. The result seeds the GUI.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from unidex_core.geometry import transform_from_xyz_rpy
from unidex_core.retarget.solver import Retargeter
from unidex_core.specs import Offset

__all__ = ["calibrate_offset", "CalibrationResult"]


@dataclass
class CalibrationResult:
    offset: Offset
    initial: Offset
    residual_before_mm: float
    """Mean fingertip error (mm) with the initial offset (joints solved)."""
    residual_after_mm: float
    iterations: int
    n_frames: int
    history: list[float] = field(default_factory=list)


def _world_tips(T_wh, xi, p_base):
    T = T_wh @ transform_from_xyz_rpy(xi[:3], xi[3:])
    return np.einsum("fij,fnj->fni", T[:, :3, :3], p_base) + T[:, None, :3, 3]


def calibrate_offset(
    retargeter: Retargeter,
    tips_world,
    T_world_hand,
    initial: Offset | None = None,
    prior_weight: tuple[float, float] = (1e-3, 1e-4),
    iters: int = 40,
    max_frames: int = 400,
    seed: int = 0,
) -> CalibrationResult:
    """Fit ``T_offset`` over sample frames.

    Args:
        retargeter: a built retargeter of the (hand, side); its offset is the default start.
        tips_world: ``(F, m, 3)`` human fingertips (world, metres); ``T_world_hand``: ``(F, 4, 4)``.
        initial: start (and prior centre); default: the retargeter's offset.
        prior_weight: ``(w_xyz, w_rpy)`` weights of the prior, per m^2 / rad^2, against the summed squared
            fingertip error per frame (so ``1e-3`` means 3 cm of offset costs like 1 mm at every tip).
        iters: outer LM iterations. ``max_frames``: frames sampled (evenly) from valid ones.
    """
    torch = retargeter._torch
    tips, T_wh = retargeter.check_inputs(tips_world, T_world_hand)
    ok = np.isfinite(tips).all(axis=(1, 2)) & np.isfinite(T_wh).all(axis=(1, 2))
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        from unidex_core.errors import InputError

        raise InputError("calibration needs at least one frame with finite fingertips and wrist pose")
    if len(idx) > max_frames:
        idx = idx[np.linspace(0, len(idx) - 1, max_frames).round().astype(int)]
    x, T_wh = tips[idx], T_wh[idx]
    init = initial if initial is not None else retargeter.config.resolved_offset()
    xi0 = np.array(init.as_vector(), dtype=float)
    wp = np.array([prior_weight[0]] * 3 + [prior_weight[1]] * 3) * len(idx)
    model = retargeter.model
    A = model.mimic.A
    F, m = x.shape[:2]
    lo, hi = model.lower_ind, model.upper_ind

    def solve_joints(xi, z_init):
        y = retargeter.targets_in_base(x, T_wh, transform_from_xyz_rpy(xi[:3], xi[3:]))
        r = retargeter.solve_base(y, q_init=None if z_init is None else model.mimic.expand(z_init))
        return model.mimic.reduce(r.q), float(np.nanmean(r.residual) * 1000)

    def state(xi, z):
        q = torch.as_tensor(model.mimic.expand(z), dtype=torch.float64)
        p, J = model.tips_and_jacobian(q)
        p, J = p.numpy(), J.numpy()
        xw = _world_tips(T_wh, xi, p)
        r = (xw - x).reshape(F, -1)
        R = (T_wh[:, :3, :3] @ transform_from_xyz_rpy(xi[:3], xi[3:])[:3, :3])  # (F, 3, 3)
        Jq = np.einsum("fij,fnjk->fnik", R, J).reshape(F, -1, J.shape[-1]) @ A  # (F, 3m, k)
        h = 1e-6
        Jxi = np.empty((F, 3 * m, 6))
        for d in range(6):
            e = np.zeros(6)
            e[d] = h
            Jxi[:, :, d] = ((_world_tips(T_wh, xi + e, p) - _world_tips(T_wh, xi - e, p)) / (2 * h)).reshape(F, -1)
        cost = float((r ** 2).sum() + (wp * (xi - xi0) ** 2).sum() + retargeter.config.w_rest * ((z - retargeter.z_rest) ** 2).sum())
        return r, Jq, Jxi, cost

    z, before = solve_joints(xi0, None)
    xi = xi0.copy()
    r, Jq, Jxi, cost = state(xi, z)
    lam = 1e-3
    history = [cost]
    w_rest = retargeter.config.w_rest
    k = Jq.shape[-1]
    it = 0
    for it in range(1, iters + 1):
        gq = np.einsum("fek,fe->fk", Jq, r) + w_rest * (z - retargeter.z_rest)
        held = ((z <= lo) & (gq > 0)) | ((z >= hi) & (gq < 0))
        free = (~held).astype(float)
        Hqq = np.einsum("fek,fel->fkl", Jq, Jq) + w_rest * np.eye(k)
        Hqq = Hqq + lam * np.einsum("fkk->fk", Hqq)[..., None] * np.eye(k)
        Hqq = Hqq * free[:, :, None] * free[:, None, :] + np.einsum("fk,kl->fkl", 1 - free, np.eye(k))
        Hqx = np.einsum("fek,fed->fkd", Jq, Jxi) * free[:, :, None]
        gq = gq * free
        Hxx = np.einsum("fed,feg->dg", Jxi, Jxi) + np.diag(wp)
        Hxx = Hxx + lam * np.diag(np.diag(Hxx))
        gx = np.einsum("fed,fe->d", Jxi, r) + wp * (xi - xi0)
        Hinv_Hqx = np.linalg.solve(Hqq, Hqx)  # (F, k, 6)
        Hinv_gq = np.linalg.solve(Hqq, gq[..., None])[..., 0]
        S = Hxx - np.einsum("fkd,fkg->dg", Hqx, Hinv_Hqx)
        dxi = np.linalg.solve(S, -gx + np.einsum("fkd,fk->d", Hqx, Hinv_gq))
        dz = -Hinv_gq - np.einsum("fkd,d->fk", Hinv_Hqx, dxi)
        xi_c = xi + dxi
        z_c = np.clip(z + dz, lo, hi)
        r_c, Jq_c, Jxi_c, cost_c = state(xi_c, z_c)
        if cost_c < cost:
            done = cost - cost_c < 1e-10 * max(cost, 1e-12) + 1e-14
            xi, z, r, Jq, Jxi, cost = xi_c, z_c, r_c, Jq_c, Jxi_c, cost_c
            lam = max(lam * 0.3, 1e-9)
            history.append(cost)
            if done:
                break
        else:
            lam = min(lam * 10, 1e8)
            if lam >= 1e8:
                break
    _, after = solve_joints(xi, z)
    return CalibrationResult(Offset.from_vector(xi), init, before, after, it, F, history)
