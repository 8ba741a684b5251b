"""The stateless, batched fingertip IK (projected Levenberg-Marquardt over the independent joints).

Model (paper eq. 2-3): fingertip ``i`` sits at
``x_i(q) = trans(T_world_hand @ T_hand_base @ T_base_tip_i(q))``; we minimise, per frame,

    sum_i ||x_i(q) - x_i*||^2 + w_rest ||z - z_rest||^2 + w_prev ||z - z_prev||^2

over the independent joints ``z`` (``q = A z + b`` through the mimic map, so mimic constraints hold
exactly) inside their limits: every iterate is projected onto the box, and joints resting on a
bound with the gradient pointing outward are held (active set), so limits act inside the solve.
Targets are moved into the base frame once (the cost is invariant under that rigid change).

Every frame is independent (its own damping, its own accept/reject), the iteration count is
fixed, so results do not depend on batch size or order. Failures are data: NaN input frames come
back with NaN joints and ``converged = False``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from unidex_core._optional import require
from unidex_core.errors import InputError
from unidex_core.faas import FINGERS
from unidex_core.geometry import invert_transform
from unidex_core.kinematics import load_hand_model

__all__ = ["Retargeter", "RetargetResult"]


@dataclass
class RetargetResult:
    """Per-frame output of a solve (numpy).

    Attributes:
        q: ``(B, n)`` all actuated joints (mimic included), URDF order; NaN for invalid frames.
        residual: ``(B, m)`` fingertip distance to target, metres.
        converged: ``(B,)`` the solver reached a stationary point (not "the target was reachable").
        valid: ``(B,)`` the input frame was finite.
        iterations: iterations run.
    """

    q: np.ndarray
    residual: np.ndarray
    converged: np.ndarray
    valid: np.ndarray
    joint_names: tuple[str, ...]
    iterations: int

    @property
    def residual_mm(self) -> np.ndarray:
        return self.residual * 1000.0


class Retargeter:
    """Built from a :class:`~unidex_core.retarget.config.RetargetConfig`; call :meth:`solve`."""

    def __init__(self, config):
        self.config = config
        self.model = load_hand_model(config.hand, config.side)
        self.T_hand_base = config.resolved_offset().matrix()
        torch = require("torch")
        self._torch = torch
        self.dtype = torch.float64 if config.dtype == "float64" else torch.float32
        self.device = torch.device(config.device)
        lo, hi = self.model.lower_ind, self.model.upper_ind
        self._lo = torch.as_tensor(lo, dtype=self.dtype, device=self.device)
        self._hi = torch.as_tensor(hi, dtype=self.dtype, device=self.device)
        self.z_rest = np.clip(0.0, lo, hi)
        # the model's cached torch constants, built here, outside the solves' inference mode: tensors made in
        # inference mode cannot take part in autograd later (the models are shared, lru-cached)
        self.model._consts(self.dtype, self.device)
        if self.model.finger_chains.decoupled:
            self.model.finger_chains.consts(self.dtype, self.device)
        from unidex_core.pointcloud.fps import numba_available

        # the per-finger LM compiled (numba, float64 on the CPU; UNIDEX_NUMBA=0: the torch path)
        self._compiled_fingers = (self.model.finger_chains.decoupled and self.dtype == torch.float64
                                  and self.device.type == "cpu" and numba_available())

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.model.joint_names

    @property
    def n_tips(self) -> int:
        return self.model.n_tips

    def targets_in_base(self, tips_world, T_world_hand, T_hand_base=None) -> np.ndarray:
        """``(B, m, 3)`` world targets -> the hand base frame: ``inv(T_world_hand @ T_hand_base) @ x``."""
        T_hand_base = self.T_hand_base if T_hand_base is None else T_hand_base
        with np.errstate(invalid="ignore", over="ignore"):  # NaN/inf frames become NaN targets (marked invalid)
            T_world_base = np.asarray(T_world_hand, float) @ T_hand_base
            T_base_world = invert_transform(T_world_base)
            x = np.asarray(tips_world, float)
            return np.einsum("bij,bnj->bni", T_base_world[:, :3, :3], x) + T_base_world[:, None, :3, 3]

    def check_inputs(self, tips_world, T_world_hand) -> tuple[np.ndarray, np.ndarray]:
        tips = np.asarray(tips_world, dtype=np.float64)
        T = np.asarray(T_world_hand, dtype=np.float64)
        m = self.n_tips
        if tips.ndim != 3 or tips.shape[2] != 3 or tips.shape[1] not in (m, 5):
            raise InputError(f"tips: expected shape (N, {m}, 3) (or (N, 5, 3)), got {tips.shape}")
        if tips.shape[1] == 5 and m != 5:
            # five human fingertips (thumb..little): keep the fingers this hand has (4-finger hands drop the little)
            tips = tips[:, [FINGERS.index(f) for f in self.config.hand.fingers]]
        if T.shape != (tips.shape[0], 4, 4):
            raise InputError(f"T_world_hand: expected shape ({tips.shape[0]}, 4, 4), got {T.shape}")
        return tips, T

    def solve(self, tips_world, T_world_hand, q_init=None, q_prev=None, T_hand_base=None) -> RetargetResult:
        """Retarget a batch of frames.

        Args:
            tips_world: ``(B, m, 3)`` human fingertip targets in the world frame, metres, in the hand's finger
                order; or ``(B, 5, 3)`` thumb -> little, of which the hand's fingers are taken (4-finger hands
                drop the little finger).
            T_world_hand: ``(B, 4, 4)`` human wrist poses.
            q_init: ``(B, n)`` initial guess (actuated joints); default: the rest pose.
            q_prev: ``(B, n)`` previous-frame solutions for the temporal term (``w_prev``); default: none.
            T_hand_base: ``(4, 4)`` dummy-base offset overriding the config's.
        """
        tips, T = self.check_inputs(tips_world, T_world_hand)
        y = self.targets_in_base(tips, T, T_hand_base)
        return self.solve_base(y, q_init=q_init, q_prev=q_prev)

    def start_poses(self, n_starts: int) -> np.ndarray:
        """``(S, k)`` the cold-start joint seeds (independent joints): the rest pose, mid-range, then points of a
        fixed scrambled Halton sequence over 5-95 % of every range (deterministic, the same for every frame)."""
        lo, hi = self.model.lower_ind, self.model.upper_ind
        seeds = [self.z_rest, lo + 0.5 * (hi - lo)]
        if n_starts > 2:
            seeds += list(lo + (0.05 + 0.9 * _halton(len(lo), n_starts - 2)) * (hi - lo))
        return np.stack(seeds[:n_starts])

    def solve_base(self, targets_base, q_init=None, q_prev=None, iters: int | None = None,
                   n_starts: int | None = None) -> RetargetResult:
        """Like :meth:`solve` with targets ``(B, m, 3)`` already in the hand's base frame.

        Without ``q_init`` every frame is solved from ``n_starts`` seeds (default ``config.n_starts``,
        :meth:`start_poses`) in one batch, and the lowest-cost solution is kept, per frame (per finger and
        frame where the fingers are decoupled: the cost is a sum of per-finger terms). With ``q_init`` one
        start, from it.
        """
        torch = self._torch
        y_np = np.asarray(targets_base, dtype=np.float64)
        B = y_np.shape[0]
        valid = np.all(np.isfinite(y_np), axis=(1, 2))  # (B,)
        if q_init is not None:
            valid &= np.all(np.isfinite(np.asarray(q_init)), axis=1)
        cfg = self.config
        td = dict(dtype=self.dtype, device=self.device)
        S = 1 if q_init is not None else max(1, int(n_starts or cfg.n_starts))
        y = torch.as_tensor(np.where(valid[:, None, None], y_np, 0.0), **td).repeat(S, 1, 1)  # (S*B, m, 3)
        z_rest = torch.as_tensor(self.z_rest, **td).expand(S * B, -1)
        if q_init is None:
            seeds = torch.as_tensor(self.start_poses(S), **td)  # (S, k)
            z = seeds[:, None, :].expand(S, B, -1).reshape(S * B, -1).clone()
        else:
            z = torch.as_tensor(self.model.mimic.reduce(np.where(valid[:, None], q_init, 0.0)), **td)
            z = torch.minimum(torch.maximum(z, self._lo), self._hi)
        if q_prev is not None:
            qp = np.asarray(q_prev, dtype=np.float64)
            has_prev = np.all(np.isfinite(qp), axis=1)
            z_prev = torch.as_tensor(self.model.mimic.reduce(np.where(has_prev[:, None], qp, 0.0)), **td).repeat(S, 1)
            w_prev = torch.as_tensor(np.where(has_prev, cfg.w_prev, 0.0), **td)[:, None].repeat(S, 1)
        else:
            z_prev, w_prev = z_rest, torch.zeros((S * B, 1), **td)
        n_iter = iters or cfg.max_iters
        solve = self._solve_fingers if self.model.finger_chains.decoupled else self._solve_coupled
        with torch.inference_mode():  # no autograd bookkeeping: ~10-25 % of a small batch's solve
            z, res_t, converged = solve(y, z, z_rest, z_prev, w_prev, n_iter, S)
            return self._result(z, res_t, converged, valid, n_iter)

    def _solve_coupled(self, y, z, z_rest, z_prev, w_prev, n_iter, S):
        """Projected LM over all independent joints of a frame at once; ``S`` starts stacked start-major in the
        batch (``(S*B, ...)``), the lowest-cost one kept per frame. Returns ``z (B, k)``, residuals ``(B, m)``,
        converged ``(B,)``."""
        torch = self._torch
        cfg = self.config
        td = dict(dtype=self.dtype, device=self.device)
        SB = y.shape[0]
        w_rest = cfg.w_rest
        A = torch.as_tensor(self.model.mimic.A, **td)
        k = A.shape[1]
        eye = torch.eye(k, **td)

        def evaluate(zz):
            p, J = self.model.tips_and_jacobian(self.model.expand(zz))
            r = (p - y).reshape(SB, -1)  # (SB, 3m)
            Jz = J.reshape(SB, -1, J.shape[-1]) @ A  # (SB, 3m, k)
            cost = (r * r).sum(-1) + w_rest * ((zz - z_rest) ** 2).sum(-1) + (w_prev * (zz - z_prev) ** 2).sum(-1)
            return r, Jz, cost

        r, Jz, cost = evaluate(z)
        lam = torch.full((SB, 1), 1e-4, **td)
        converged = torch.zeros(SB, dtype=torch.bool, device=self.device)
        for _ in range(n_iter):
            JtJ = Jz.transpose(1, 2) @ Jz
            g = (Jz.transpose(1, 2) @ r.unsqueeze(-1)).squeeze(-1) + w_rest * (z - z_rest) + w_prev * (z - z_prev)
            # active set: joints on a bound whose descent direction leaves the box are held
            held = ((z <= self._lo) & (g > 0)) | ((z >= self._hi) & (g < 0))
            free = (~held).to(self.dtype)
            H = JtJ + (w_rest + w_prev).unsqueeze(-1) * eye
            diag = torch.diagonal(JtJ, dim1=1, dim2=2)
            H = H + torch.diag_embed(lam * (diag + 1e-9))
            H = H * free[:, :, None] * free[:, None, :] + torch.diag_embed(1.0 - free)
            rhs = -(g * free)
            step = torch.linalg.solve(H, rhs.unsqueeze(-1)).squeeze(-1)
            z_c = torch.minimum(torch.maximum(z + step, self._lo), self._hi)
            z, r, Jz, cost, lam, converged = _lm_accept(torch, (z, r, Jz, cost), (z_c, *evaluate(z_c)), lam,
                                                        converged, cfg.tol, cfg.rtol)
        B = SB // S
        best = cost.reshape(S, B).argmin(0)  # (B,)
        cols = torch.arange(B, device=self.device)

        def pick(t):  # (S*B, ...) -> (B, ...), the best start of each frame
            return t.reshape((S, B) + t.shape[1:])[best, cols]

        return pick(z), torch.linalg.vector_norm(pick(r).reshape(B, -1, 3), dim=-1), pick(converged)

    def _result(self, z, res_t, converged, valid, n_iter) -> RetargetResult:
        q = self.model.expand(z).cpu().numpy().astype(np.float64)
        res = res_t.cpu().numpy().astype(np.float64)
        q[~valid] = np.nan
        res[~valid] = np.nan
        conv = converged.cpu().numpy() & valid
        return RetargetResult(q, res, conv, valid, self.joint_names, n_iter)

    def _solve_fingers(self, y, z0, z_rest, z_prev, w_prev, n_iter, S=1):
        """The same projected LM, decoupled per finger (each independent joint moves one tip).

        Exactly the minimiser of the full problem, since the cost is a sum of per-finger terms; every
        (frame, finger) keeps its own damping and accept/reject. ``S`` starts are stacked start-major in the
        batch (``(S*B, ...)``); the lowest-cost one is kept per (finger, frame). Returns ``z (B, k)``,
        residuals ``(B, m)`` and the per-frame convergence ``(B,)``.
        """
        torch = self._torch
        ch = self.model.finger_chains
        td = dict(dtype=self.dtype, device=self.device)
        SB, k = z0.shape
        zidx = torch.as_tensor(ch.zidx, device=self.device)
        zval = torch.as_tensor(ch.zvalid, **td)[:, None, :]  # (m, 1, S)

        def to_f(zz):  # (B, k) -> (m, B, S); padding entries 0
            return torch.cat([zz, zz.new_zeros(zz.shape[0], 1)], 1)[:, zidx].permute(1, 0, 2) * zval

        lo, hi = to_f(self._lo[None]), to_f(self._hi[None])  # (m, 1, S)
        z, zr, zp = to_f(z0), to_f(z_rest), to_f(z_prev)
        wp = w_prev.reshape(1, SB, 1)
        w_rest = self.config.w_rest
        y_f = y.permute(1, 0, 2)  # (m, B, 3)
        m, _, n_s = z.shape
        pad = zval <= 0
        if self._compiled_fingers:  # the same iteration, compiled: one small problem at a time
            from unidex_core.retarget._fingers_numba import solve_fingers

            zn, rn, cn, vn = solve_fingers(ch.arrays(), y_f.numpy(), z.numpy(), zr.numpy(), zp.numpy(),
                                           wp.reshape(SB).numpy(), lo[:, 0].numpy(), hi[:, 0].numpy(),
                                           pad[:, 0].numpy(), w_rest, n_iter, self.config.tol, self.config.rtol)
            z, r, cost, converged = (torch.from_numpy(a) for a in (zn, rn, cn, vn))
        else:
            eye = torch.eye(n_s, **td)

            def evaluate(zz):
                tips, J = ch.tips_and_jacobian(zz)
                r = tips - y_f
                cost = (r * r).sum(-1) + w_rest * ((zz - zr) ** 2).sum(-1) + (wp * (zz - zp) ** 2).sum(-1)
                return r, J, cost

            r, J, cost = evaluate(z)
            lam = torch.full(cost.shape + (1,), 1e-4, **td)
            converged = torch.zeros(cost.shape, dtype=torch.bool, device=self.device)
            for _ in range(n_iter):
                JtJ = torch.einsum("mbxs,mbxt->mbst", J, J)
                g = torch.einsum("mbxs,mbx->mbs", J, r) + w_rest * (z - zr) + wp * (z - zp)
                held = ((z <= lo) & (g > 0)) | ((z >= hi) & (g < 0)) | pad
                free = (~held).to(self.dtype)
                diag = torch.diagonal(JtJ, dim1=-2, dim2=-1)
                H = JtJ + (w_rest + wp)[..., None] * eye + torch.diag_embed(lam * (diag + 1e-9))
                H = H * free[..., :, None] * free[..., None, :] + torch.diag_embed(1.0 - free)
                step = torch.linalg.solve(H, (-g * free).unsqueeze(-1)).squeeze(-1)
                z_c = torch.minimum(torch.maximum(z + step, lo), hi)
                z, r, J, cost, lam, converged = _lm_accept(torch, (z, r, J, cost), (z_c, *evaluate(z_c)), lam,
                                                           converged, self.config.tol, self.config.rtol)
        B = SB // S
        best = cost.reshape(m, S, B).argmin(1)  # (m, B): per finger and frame, the best start
        mi, bi = torch.meshgrid(torch.arange(m, device=self.device), torch.arange(B, device=self.device),
                                indexing="ij")
        z = z.reshape(m, S, B, -1)[mi, best, bi]  # (m, B, S_dim)
        r = r.reshape(m, S, B, -1)[mi, best, bi]
        converged = converged.reshape(m, S, B)[mi, best, bi]
        # back to (B, k): each independent joint belongs to exactly one finger entry
        fi, si = np.nonzero(ch.zvalid)
        out = z0.new_zeros((B, k))
        out[:, torch.as_tensor(ch.zidx[fi, si], device=self.device)] = z[fi, :, si].T
        res = torch.linalg.vector_norm(r, dim=-1).T  # (B, m)
        return out, res, converged.all(dim=0)


@functools.lru_cache(maxsize=64)
def _halton(d: int, n: int) -> np.ndarray:
    """``(n, d)`` the first ``n`` points of the fixed scrambled Halton sequence in ``[0, 1)^d`` (scipy, seed 0),
    read-only; kept per ``(d, n)``: scipy takes about 1 ms to scramble them, at every cold solve otherwise."""
    from scipy.stats import qmc

    u = qmc.Halton(d=d, scramble=True, seed=0).random(n)
    u.setflags(write=False)
    return u


def _lm_accept(torch, current, candidate, lam, converged, tol: float, rtol: float):
    """One accept/reject of the projected Levenberg-Marquardt loops (whole hand and per finger).

    ``current`` and ``candidate`` are ``(z (..., n), r (..., x), J (..., x, n), cost (...))``; where the candidate
    lowers the cost it is taken and the damping ``lam (..., 1)`` shrinks (x0.3), elsewhere the current point is
    kept and ``lam`` grows (x10), clamped to [1e-9, 1e6]. ``converged (...)`` turns true on an accepted step that
    lowers the cost by less than ``tol + rtol * cost``, or a step under 1e-10. Returns ``(z, r, J, cost, lam,
    converged)``.
    """
    z, r, J, cost = current
    z_c, r_c, J_c, cost_c = candidate
    accept = cost_c < cost
    decrease = torch.where(accept, cost - cost_c, torch.zeros_like(cost))
    tiny_step = (z_c - z).abs().amax(-1) < 1e-10
    converged = converged | (accept & (decrease < tol + rtol * cost_c)) | tiny_step
    a = accept[..., None]
    return (torch.where(a, z_c, z), torch.where(a, r_c, r), torch.where(a[..., None], J_c, J),
            torch.where(accept, cost_c, cost), torch.where(a, lam * 0.3, lam * 10.0).clamp(1e-9, 1e6), converged)
