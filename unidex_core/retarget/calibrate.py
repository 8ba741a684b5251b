"""Automatic calibration of the dummy-base offset ``T_hand_base`` for a (source, hand) pair.

A maximum-a-posteriori fit of the offset and every sample frame's joints, jointly:

    sum_f,i ||R_off p_i(q_f) + t_off - y_fi||^2 / noise^2          fingertips (wrist frame)
  + w_joint / noise^2 * sum_f ||z_f - z_rest||^2                    a tiny joint regulariser
  (fingertip terms under a Huber loss beyond 3 noise sigmas)
  + ||t_off - t_0||^2 / sigma_xyz^2 + ||log(R_0^T R_off)||^2 / sigma_rot^2     Gaussian prior
  + ||mean_f log(R_palm,f^T R_wh,f R_off R_canon)||^2 / sigma_palm^2           optional palm orientation

``T_0`` (the start, ``--offset`` or the source's default) is also the prior's centre. The offset's
rotation moves on SO(3) by a local step ``R <- R exp([delta]x)`` (no Euler angles, so offsets at pitch
+-pi/2 are no special case), its translation additively; every Jacobian is analytic (the fingertip
kernel's own joint Jacobian; ``d(R p)/d delta = -R [p]x``). Levenberg-Marquardt, with the per-frame
joint blocks eliminated by a Schur complement (cost linear in the number of frames).

At the optimum the Schur complement of the Gauss-Newton Hessian is the offset's marginal
information; its inverse is the posterior covariance, reported as 1-sigma per tangent axis
(``x y z`` of the translation in the wrist frame, rotations about the offset frame's own axes).
A direction the data do not determine keeps the prior's sigma and is reported as undetermined.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from unidex_core.geometry import make_transform, rotation_angle, rotation_from_axis_angle, rpy_from_rotation, skew
from unidex_core.retarget.solver import Retargeter
from unidex_core.specs import Offset

__all__ = ["calibrate_offset", "CalibrationResult", "DEFAULT_PRIOR_SIGMA", "DEFAULT_NOISE", "prior_vector"]

DEFAULT_PRIOR_SIGMA = (0.01, float(np.deg2rad(5.0)))
"""Prior 1-sigma of the offset: 1 cm per translation axis, 5 degrees per rotation axis. A move of
5 cm / 30 degrees costs 12.5 / 18 (in units of one noise-sized residual squared), which a few
frames of data that demand it outweigh; a well-determined fit is biased by ``(sigma_data/sigma_prior)^2``
of its move (micrometres here)."""
DEFAULT_NOISE = 0.003
"""Assumed fingertip noise per coordinate (m): the scale that weighs data against the prior."""
UNDETERMINED = 0.5
"""A direction is reported undetermined when its posterior sigma is above this fraction of the prior's."""
AXES = ("x", "y", "z", "roll", "pitch", "yaw")


def prior_vector(prior_sigma) -> np.ndarray:
    """``(6,)`` prior 1-sigma per tangent axis from ``(sigma_xyz, sigma_rot)`` or six values (``x y z`` m,
    ``roll pitch yaw`` rad); a tiny sigma holds that axis at the prior's centre, ``inf`` leaves it free."""
    v: np.ndarray = np.asarray(prior_sigma, dtype=float).ravel()
    if v.shape == (2,):
        v = np.repeat(v, 3)
    if v.shape != (6,) or not (v > 0).all():
        raise ValueError(f"prior_sigma must be (sigma_xyz, sigma_rot) or 6 positive values, got {prior_sigma!r}")
    return v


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
    T: np.ndarray | None = None
    """``(4, 4)`` the fitted offset."""
    covariance: np.ndarray | None = None
    """``(6, 6)`` posterior covariance in the tangent space at the fit: ``[dt (m), delta (rad)]``."""
    prior_sigma: tuple[float, ...] = DEFAULT_PRIOR_SIGMA
    """``(sigma_xyz, sigma_rot)`` or six values per tangent axis (:func:`prior_vector`)."""
    noise: float = DEFAULT_NOISE
    """The noise scale the covariance was computed with (the assumed one, or the rms residual if larger)."""

    @property
    def uncertainty(self) -> np.ndarray:
        """1-sigma per tangent axis ``x y z`` (m) and ``roll pitch yaw`` (rad, about the offset's own axes)."""
        if self.covariance is None:
            raise ValueError("this calibration result holds no covariance")
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    @property
    def determined(self) -> np.ndarray:
        """``(6,)`` bool: the data (not only the prior) pin this axis."""
        return self.uncertainty < UNDETERMINED * prior_vector(self.prior_sigma)

    @property
    def moved(self) -> tuple[float, float]:
        """How far the fit moved from the start: (mm, degrees)."""
        T0 = self.initial.matrix()
        if self.T is None:
            raise ValueError("this calibration result holds no fitted transform")
        return (float(np.linalg.norm(self.T[:3, 3] - T0[:3, 3]) * 1000),
                float(np.rad2deg(rotation_angle(self.T[:3, :3], T0[:3, :3]))))

    def summary(self) -> dict:
        """JSON-ready: offset (x y z roll pitch yaw), T, uncertainty per axis (mm / deg), what is undetermined."""
        u = self.uncertainty
        return {
            "offset": list(self.offset.as_vector()),
            "T": np.asarray(self.T).tolist(),
            "uncertainty": {a: float(v * 1000 if i < 3 else np.rad2deg(v)) for i, (a, v) in enumerate(zip(AXES, u))},
            "uncertainty_units": "mm (x y z, wrist frame), deg (about the offset's own axes)",
            "undetermined": [a for a, d in zip(AXES, self.determined) if not d],
            "moved_mm": self.moved[0], "moved_deg": self.moved[1],
            "before_mm": self.residual_before_mm, "after_mm": self.residual_after_mm,
            "iterations": self.iterations, "frames": self.n_frames,
        }


so3_exp = rotation_from_axis_angle
"""The exponential map of SO(3): ``(..., 3)`` rotation vectors -> ``(..., 3, 3)`` (:mod:`unidex_core.geometry`)."""


def so3_log(R) -> np.ndarray:
    """``(..., 3, 3)`` -> ``(..., 3)`` rotation vectors (scipy's, stable near 0 and pi)."""
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, float)
    return Rotation.from_matrix(R.reshape(-1, 3, 3)).as_rotvec().reshape(R.shape[:-2] + (3,))


def so3_jr_inv(phi) -> np.ndarray:
    """``(..., 3)`` -> ``(..., 3, 3)`` inverse right Jacobian: ``log(R exp(d)) ~ phi + Jr^-1(phi) d``."""
    phi = np.asarray(phi, float)
    th = np.linalg.norm(phi, axis=-1)[..., None, None]
    K = skew(phi)
    small = th < 1e-6
    ths = np.where(small, 1.0, th)
    coef = np.where(small, 1 / 12, (1 / ths**2) - (1 + np.cos(ths)) / (2 * ths * np.sin(ths)))
    return np.eye(3) + 0.5 * K + coef * K @ K


def calibrate_offset(
    retargeter: Retargeter,
    tips_world,
    T_world_hand,
    initial: Offset | None = None,
    prior_sigma: tuple[float, ...] = DEFAULT_PRIOR_SIGMA,
    noise: float = DEFAULT_NOISE,
    palm_world=None,
    palm_sigma: float = float(np.deg2rad(15.0)),
    w_joint: float = 1e-9,
    huber: float = 3.0,
    n_starts: int = 8,
    iters: int = 60,
    max_frames: int = 400,
) -> CalibrationResult:
    """Fit ``T_hand_base`` over sample frames (a MAP estimate, see the module docstring).

    Args:
        retargeter: a built retargeter of the (hand, side); its offset is the default start.
        tips_world: ``(F, m, 3)`` (or ``(F, 5, 3)``) human fingertips (world, metres); ``T_world_hand``: ``(F, 4, 4)``.
        initial: start and prior centre; default: the retargeter's offset.
        prior_sigma: ``(sigma_xyz m, sigma_rot rad)`` of the Gaussian prior, or six values, one per tangent axis
            (``x y z`` m, ``roll pitch yaw`` rad; a tiny value holds that axis at the start); ``inf`` switches it off.
        noise: fingertip noise per coordinate (m) the data are weighed with.
        palm_world: optional ``(F, 3, 3)`` human palm orientations in the canonical wrist convention
            (:func:`unidex_core.sources.keypoints.wrist_frame_from_keypoints`); adds one residual between their
            mean and the robot's canonical wrist frame, with ``palm_sigma`` (rad). Off by default.
        w_joint: weight (m^2 per rad^2) pulling the fitted joints toward the rest pose. Much smaller than
            the solver's ``w_rest``: a rest-pose pull would move the offset toward relaxed joints wherever the
            fingertips do not pin it (many-joint fingers), so those directions are left to the prior.
        huber: fingertip errors above ``huber * noise`` count linearly (Huber loss).
        n_starts: IK starts per frame for the joints (:meth:`Retargeter.start_poses`; the best per finger).
        iters: outer LM iterations. ``max_frames``: frames sampled (evenly) from valid ones.
    """
    torch = retargeter._torch
    tips, T_world_hand = retargeter.check_inputs(tips_world, T_world_hand)
    ok = np.isfinite(tips).all(axis=(1, 2)) & np.isfinite(T_world_hand).all(axis=(1, 2))
    palm = None
    if palm_world is not None:
        palm = np.asarray(palm_world, float)
        ok &= np.isfinite(palm).all(axis=(1, 2))
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        from unidex_core.errors import InputError

        raise InputError("calibration needs at least one frame with finite fingertips and wrist pose")
    if len(idx) > max_frames:
        idx = idx[np.linspace(0, len(idx) - 1, max_frames).round().astype(int)]
    x, T_world_hand = tips[idx], T_world_hand[idx]
    init = initial if initial is not None else retargeter.config.resolved_offset()
    T0 = init.matrix()
    R0, t0 = T0[:3, :3].copy(), T0[:3, 3].copy()
    model = retargeter.model
    A = model.mimic.A
    F, m = x.shape[:2]
    k = A.shape[1]
    lo, hi = model.lower_ind, model.upper_ind
    z_rest = retargeter.z_rest
    w_rest = w_joint
    # targets in the wrist frame: ||T_world_hand T_hand_base p - x|| = ||T_hand_base p - inv(T_world_hand) x||
    y = np.einsum("fji,fnj->fni", T_world_hand[:, :3, :3], x - T_world_hand[:, None, :3, 3])
    s_n = 1.0 / noise
    inv_sig = 1.0 / prior_vector(prior_sigma)  # 0 where sigma = inf
    palm_A = palm_B = None
    if palm is not None:
        from unidex_core.pipeline.episode import wrist_link_in_base

        palm = palm[idx]
        palm_A = np.einsum("fji,fjk->fik", palm, T_world_hand[:, :3, :3])  # R_palm^T R_wh, (F, 3, 3)
        palm_B = wrist_link_in_base(retargeter.config.hand, retargeter.config.side)[:3, :3]

    def evaluate(R, t, z):
        q = torch.as_tensor(model.mimic.expand(z), dtype=torch.float64)
        p, J = model.tips_and_jacobian(q)
        p, J = p.numpy(), J.numpy()
        e = s_n * (np.einsum("ij,fnj->fni", R, p) + t - y)  # (F, m, 3) whitened
        # Huber per fingertip (IRLS): a frame whose IK sits in a local minimum must not drag the offset
        a = np.linalg.norm(e, axis=-1)
        w = np.where(a > huber, huber / np.maximum(a, 1e-300), 1.0)[..., None]  # (F, m, 1)
        data_cost = float(np.where(a > huber, 2 * huber * a - huber ** 2, a ** 2).sum())
        sw = np.sqrt(w)
        r = (sw * e).reshape(F, -1)  # (F, 3m)
        Jq = (sw[..., None] * s_n * np.einsum("ij,fnjk->fnik", R, J) @ A).reshape(F, 3 * m, -1)  # (F, 3m, k)
        Jx = np.empty((F, m, 3, 6))
        Jx[..., :3] = s_n * np.eye(3)
        Jx[..., 3:] = -s_n * np.einsum("ij,fnjk->fnik", R, skew(p))
        Jx = (sw[..., None] * Jx).reshape(F, 3 * m, 6)
        # prior on the offset (tangent residuals) and the palm term: small dense blocks
        phi = so3_log(R0.T @ R)
        rp = np.concatenate([(t - t0), phi]) * inv_sig
        Jp = np.zeros((6, 6))
        Jp[:3, :3] = np.eye(3) * inv_sig[:3, None]
        Jp[3:, 3:] = so3_jr_inv(phi) * inv_sig[3:, None]
        if palm_A is not None:
            M = palm_A @ R @ palm_B  # (F, 3, 3)
            ph = so3_log(M)
            d = (so3_jr_inv(ph) @ palm_B.T).mean(0)  # d mean(phi) / d delta
            rp = np.concatenate([rp, ph.mean(0) / palm_sigma])
            Jp = np.vstack([Jp, np.hstack([np.zeros((3, 3)), d / palm_sigma])])
        rz = s_n * np.sqrt(w_rest) * (z - z_rest)
        cost = float(data_cost + (rp ** 2).sum() + (rz ** 2).sum())
        return r, Jq, Jx, rp, Jp, cost

    ch = model.finger_chains
    groups = None  # per fingertip: its independent joints (decoupled hands), else one group of all
    if ch.decoupled:
        groups = [(i, ch.zidx[i][ch.zvalid[i] > 0]) for i in range(m)]

    def solve_joints(T_hand_base, z_init):
        """Per-frame joints: the solver's multi-start (``n_starts`` seeds, the best per finger; from the rest pose
        alone the IK ends in local minima on far-flexed many-joint fingers, and the offset would then absorb their
        error), and ``z_init`` as one more start when given."""
        yy = retargeter.targets_in_base(x, T_world_hand, T_hand_base)
        res = retargeter.solve_base(yy, n_starts=n_starts)
        best_z, best_r = model.mimic.reduce(res.q), res.residual
        if z_init is not None:
            res = retargeter.solve_base(yy, q_init=model.mimic.expand(np.array(z_init)))
            zz, rr = model.mimic.reduce(res.q), res.residual
            if groups is None:
                better = np.nansum(rr ** 2, 1) < np.nansum(best_r ** 2, 1)
                best_z[better], best_r[better] = zz[better], rr[better]
            else:
                for i, cols in groups:
                    b = rr[:, i] < best_r[:, i]
                    best_z[np.ix_(b, cols)] = zz[np.ix_(b, cols)]
                    best_r[b, i] = rr[b, i]
        return best_z, float(np.nanmean(best_r) * 1000)

    def normal_equations(z, r, Jq, Jx, rp, Jp, lam):
        gq = np.einsum("fek,fe->fk", Jq, r) + (s_n ** 2) * w_rest * (z - z_rest)
        held = ((z <= lo) & (gq > 0)) | ((z >= hi) & (gq < 0))
        free = (~held).astype(float)
        Hqq = np.einsum("fek,fel->fkl", Jq, Jq) + (s_n ** 2) * w_rest * np.eye(k)
        Hqq = Hqq + lam * np.einsum("fkk->fk", Hqq)[..., None] * np.eye(k)
        Hqq = Hqq * free[:, :, None] * free[:, None, :] + np.einsum("fk,kl->fkl", 1 - free, np.eye(k))
        Hqx = np.einsum("fek,fed->fkd", Jq, Jx) * free[:, :, None]
        gq = gq * free
        Hxx_data = np.einsum("fed,feg->dg", Jx, Jx)
        Hxx = Hxx_data + Jp.T @ Jp
        gx = np.einsum("fed,fe->d", Jx, r) + Jp.T @ rp
        Hinv_Hqx = np.linalg.solve(Hqq, Hqx)  # (F, k, 6)
        Hinv_gq = np.linalg.solve(Hqq, gq[..., None])[..., 0]
        S_data = Hxx_data - np.einsum("fkd,fkg->dg", Hqx, Hinv_Hqx)
        return gx, Hxx, Hqx, Hinv_Hqx, Hinv_gq, S_data

    z, before = solve_joints(T0, None)
    R, t = R0.copy(), t0.copy()
    st = evaluate(R, t, z)
    cost = st[-1]
    lam = 1e-3
    history = [cost]
    it = 0
    while it < iters:
        it += 1
        r, Jq, Jx, rp, Jp, _ = st
        gx, Hxx, Hqx, Hinv_Hqx, Hinv_gq, S_data = normal_equations(z, r, Jq, Jx, rp, Jp, lam)
        S = S_data + Jp.T @ Jp
        S = S + lam * np.diag(np.diag(S)) + 1e-12 * np.eye(6)
        dx = np.linalg.solve(S, -gx + np.einsum("fkd,fk->d", Hqx, Hinv_gq))
        dz = -Hinv_gq - np.einsum("fkd,d->fk", Hinv_Hqx, dx)
        R_c, t_c = R @ so3_exp(dx[3:]), t + dx[:3]
        z_c = np.clip(z + dz, lo, hi)
        st_c = evaluate(R_c, t_c, z_c)
        if st_c[-1] < cost:
            done = cost - st_c[-1] < 1e-10 * max(cost, 1e-12) + 1e-14
            R, t, z, st, cost = R_c, t_c, z_c, st_c, st_c[-1]
            lam = max(lam * 0.3, 1e-9)
            history.append(cost)
            if done:
                break
        else:
            lam = min(lam * 10, 1e8)
            if lam >= 1e8:
                break
    # posterior covariance at the optimum (undamped Gauss-Newton), noise scale at least the rms residual
    r, Jq, Jx, rp, Jp, _ = st
    rms = float(np.sqrt((r ** 2).mean())) * noise
    scale = max(noise, rms)
    _, _, _, _, _, S_data = normal_equations(z, r, Jq, Jx, rp, Jp, 0.0)
    S = S_data * (noise / scale) ** 2 + Jp.T @ Jp
    try:
        cov = np.linalg.inv(S)
    except np.linalg.LinAlgError:
        cov = np.linalg.pinv(S, hermitian=True)
    T = make_transform(R, t)
    off = Offset.from_vector(np.concatenate([t, rpy_from_rotation(R)]))
    _, after = solve_joints(T, z)
    return CalibrationResult(off, init, before, after, it, F, history, T=T, covariance=cov,
                             prior_sigma=tuple(prior_sigma), noise=scale)
