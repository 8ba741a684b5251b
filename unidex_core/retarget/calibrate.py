"""Automatic calibration of the dummy-base offset ``T_offset`` for a (source, hand) pair.

A maximum-a-posteriori fit of the offset, every sample frame's joints solved by the IK at each offset
(variable projection: the joints are nuisance parameters, profiled out frame by frame):

    sum_f,i rho(|P_n e_fi|) + rho((|P_c e_fi| - d)_+)                              fingertips
        e_fi = (R_off p_i(q_f) + t_off - y_fi) / noise                            (wrist frame, whitened)
  + ||t_off - t_0||^2 / sigma_xyz^2 + ||log(R_0^T R_off)||^2 / sigma_rot^2          Gaussian prior
  + ||mean_f log(R_palm,f^T R_wh,f R_off R_canon)||^2 / sigma_palm^2                optional palm orientation

``rho`` is a Huber loss (quadratic to 3 noise sigmas). ``P_c`` projects onto the directions fingertip ``i``'s
joints move it in at ``q_f`` (the span of its Jacobian's first ``r_i`` left singular vectors, ``r_i`` its rank at
generic poses: 1 on a one-joint finger, 2 on a planar two-joint one, 3 on a finger that reaches a volume), ``P_n``
onto the rest. With the joints solved, a residual inside ``P_c`` exists only where the target is out of the
finger's reach (at the straight-finger singularity or a joint limit): a *boundary contact*. Noise pushing a target
out of reach shows there, noise pushing it in is absorbed by the joints, so under least squares the contacts move
the offset outward by a bias that grows with the number of frames (2-4 mm on four-joint fingers at 2 mm noise,
docs/retargeting.md). A contact counts only beyond a dead zone ``d`` (``boundary_deadzone``, 2 noise sigmas): one
within it is what noise alone gives; one beyond it is an offset the data demand. The regular part ``P_n e``
(normal to a one- or two-joint finger's curve or surface) is unbiased and counts in full.

``T_0`` (the start, ``--offset`` or the source's default) is also the prior's centre. The offset's
rotation moves on SO(3) by a local step ``R <- R exp([delta]x)`` (no Euler angles, so offsets at pitch
+-pi/2 are no special case), its translation additively; every Jacobian is analytic (``d(R p)/d delta = -R [p]x``;
the joints' response drops out: ``P_n`` removes the directions they move the tip in, and a contact's distance does
not change to first order with joints that cannot follow it). Levenberg-Marquardt on the six offset numbers.

At the optimum the Gauss-Newton Hessian is the offset's information; its inverse is the posterior covariance,
reported as 1-sigma per tangent axis (``x y z`` of the translation in the wrist frame, rotations about the offset
frame's own axes). A direction the data do not determine keeps the prior's sigma and is reported as undetermined:
a hand whose fingers all have three or more joints (Leap, Allegro, Wuji, Shadow) is pinned only by contacts beyond
the dead zone, and shows as undetermined once the fit has none left.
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
            "uncertainty": {a: float(v * 1000 if i < 3 else np.rad2deg(v))
                            for i, (a, v) in enumerate(zip(AXES, u, strict=True))},
            "uncertainty_units": "mm (x y z, wrist frame), deg (about the offset's own axes)",
            "undetermined": [a for a, d in zip(AXES, self.determined, strict=True) if not d],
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
    huber: float = 3.0,
    boundary_deadzone: float = 2.0,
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
        huber: fingertip errors above ``huber * noise`` count linearly (Huber loss).
        boundary_deadzone: a boundary contact (a target out of the finger's reach, see the module docstring) counts
            only beyond this many noise sigmas; 0 gives plain least squares.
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

    # the directions each fingertip moves in with its own joints: its Jacobian's rank at generic poses (1 on a
    # one-joint finger, 2 on a planar two-joint one, 3 on a finger that reaches a volume)
    seeds = retargeter.start_poses(max(int(n_starts), 3))
    _, J_s = model.tips_and_jacobian(torch.as_tensor(model.mimic.expand(seeds), dtype=torch.float64))
    sv_s = np.linalg.svd(J_s.numpy() @ A, compute_uv=False)  # (S, m, min(3, k))
    rank = (sv_s > 1e-6 * sv_s.max()).sum(-1).max(0)  # (m,)
    nominal = np.arange(sv_s.shape[-1])[None, :] < rank[:, None]  # (m, min(3, k))
    dead = boundary_deadzone

    def huber_cost(a):
        return np.where(a > huber, 2 * huber * a - huber ** 2, a ** 2), np.where(
            a > huber, huber / np.maximum(a, 1e-300), 1.0)

    def evaluate(R, t, z):
        """Cost, gradient and Gauss-Newton Hessian of the offset's tangent step, the joints ``z`` solved at
        ``(R, t)``: per fingertip, the regular residual (normal to the directions its joints move it in) and the
        boundary contact (the residual inside those directions: the target out of reach), dead-zoned."""
        q = torch.as_tensor(model.mimic.expand(z), dtype=torch.float64)
        p, J = model.tips_and_jacobian(q)
        p, J = p.numpy(), J.numpy()
        U = np.linalg.svd(np.einsum("ij,fnjk->fnik", R, J @ A), full_matrices=False)[0]  # (F, m, 3, min(3, k))
        Un = U * nominal[None, :, None, :]
        e = s_n * (np.einsum("ij,fnj->fni", R, p) + t - y)  # (F, m, 3) whitened
        e_c = np.einsum("fnij,fnkj,fnk->fni", Un, Un, e)  # contact part (inside the joints' directions)
        e_n = e - e_c  # regular part
        Jx = np.empty((F, m, 3, 6))
        Jx[..., :3] = s_n * np.eye(3)
        Jx[..., 3:] = -s_n * np.einsum("ij,fnjk->fnik", R, skew(p))
        # regular part: d e_n / d x = P_n Jx (the joints move the tip only inside P_c), Huber (IRLS)
        a_n = np.linalg.norm(e_n, axis=-1)
        c_n, w_n = huber_cost(a_n)
        Jn = Jx - np.einsum("fnij,fnkj,fnkd->fnid", Un, Un, Jx)
        sw = np.sqrt(w_n)[..., None]
        r_n, Jn = (sw * e_n).reshape(-1), (sw[..., None] * Jn).reshape(-1, 6)
        # contact: its distance beyond the dead zone, d |e_c| / d x = e_c^T Jx / |e_c| (the joints at the reach or
        # limit boundary cannot follow along e_c), Huber beyond that
        a_c = np.linalg.norm(e_c, axis=-1)
        b = np.maximum(a_c - dead, 0.0)
        c_c, w_c = huber_cost(b)
        g_c = np.einsum("fni,fnid->fnd", e_c / np.maximum(a_c, 1e-300)[..., None], Jx) * (b > 0)[..., None]
        sw = np.sqrt(w_c)
        r_c, Jc = (sw * b).reshape(-1), (sw[..., None] * g_c).reshape(-1, 6)
        # prior on the offset (tangent residuals) and the palm term: small dense blocks
        phi = so3_log(R0.T @ R)
        rp = np.concatenate([(t - t0), phi]) * inv_sig
        Jp: np.ndarray = np.zeros((6, 6))
        Jp[:3, :3] = np.eye(3) * inv_sig[:3, None]
        Jp[3:, 3:] = so3_jr_inv(phi) * inv_sig[3:, None]
        if palm_A is not None and palm_B is not None:  # set together
            M = palm_A @ R @ palm_B  # (F, 3, 3)
            ph = so3_log(M)
            d = (so3_jr_inv(ph) @ palm_B.T).mean(0)  # d mean(phi) / d delta
            rp = np.concatenate([rp, ph.mean(0) / palm_sigma])
            Jp = np.vstack([Jp, np.hstack([np.zeros((3, 3)), d / palm_sigma])])
        H_data = Jn.T @ Jn + Jc.T @ Jc
        g = Jn.T @ r_n + Jc.T @ r_c + Jp.T @ rp
        cost = float(c_n.sum() + c_c.sum() + (rp ** 2).sum())
        dof = float((3 - nominal.sum(-1)).sum() * F)
        rms = float(np.sqrt((a_n ** 2).sum() / dof)) * noise if dof > 0 else 0.0
        return H_data, Jp, g, cost, rms

    ch = model.finger_chains
    groups = None  # per fingertip: its independent joints (decoupled hands), else one group of all
    if ch.decoupled:
        groups = [(i, ch.zidx[i][ch.zvalid[i] > 0]) for i in range(m)]

    def solve_joints(T_hand_base, z_init, multi=True):
        """Per-frame joints: the solver's multi-start (``n_starts`` seeds, the best per finger; from the rest pose
        alone the IK ends in local minima on far-flexed many-joint fingers, and the offset would then absorb their
        error), and ``z_init`` as one more start when given; ``multi=False``: from ``z_init`` only."""
        yy = retargeter.targets_in_base(x, T_world_hand, T_hand_base)
        if not multi:
            res = retargeter.solve_base(yy, q_init=model.mimic.expand(np.array(z_init)))
            return model.mimic.reduce(res.q), float(np.nanmean(res.residual) * 1000)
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
                    better = rr[:, i] < best_r[:, i]
                    best_z[np.ix_(better, cols)] = zz[np.ix_(better, cols)]
                    best_r[better, i] = rr[better, i]
        return best_z, float(np.nanmean(best_r) * 1000)

    z, before = solve_joints(T0, None)
    R, t = R0.copy(), t0.copy()
    st = evaluate(R, t, z)
    cost = st[3]
    lam = 1e-3
    history = [cost]
    it = 0
    while it < iters:
        it += 1
        H_data, Jp, g, _, _ = st
        S = H_data + Jp.T @ Jp
        S = S + lam * np.diag(np.diag(S)) + 1e-12 * np.eye(6)
        dx = np.linalg.solve(S, -g)
        R_c, t_c = R @ so3_exp(dx[3:]), t + dx[:3]
        z_c, _ = solve_joints(make_transform(R_c, t_c), z, multi=False)
        st_c = evaluate(R_c, t_c, z_c)
        if st_c[3] < cost:
            done = cost - st_c[3] < 1e-10 * max(cost, 1e-12) + 1e-14
            R, t, z, st, cost = R_c, t_c, z_c, st_c, st_c[3]
            lam = max(lam * 0.3, 1e-9)
            history.append(cost)
            if done:
                break
        else:
            lam = min(lam * 10, 1e8)
            if lam >= 1e8:
                break
    # posterior covariance at the optimum (undamped Gauss-Newton), noise scale at least the rms regular residual
    H_data, Jp, _, _, rms = st
    scale = max(noise, rms)
    S = H_data * (noise / scale) ** 2 + Jp.T @ Jp
    try:
        cov = np.linalg.inv(S)
    except np.linalg.LinAlgError:
        cov = np.linalg.pinv(S, hermitian=True)
    T = make_transform(R, t)
    off = Offset.from_vector(np.concatenate([t, rpy_from_rotation(R)]))
    _, after = solve_joints(T, z)
    return CalibrationResult(off, init, before, after, it, F, history, T=T, covariance=cov,
                             prior_sigma=tuple(prior_sigma), noise=scale)
