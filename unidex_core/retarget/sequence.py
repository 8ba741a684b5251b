"""Sequence retargeting: warm starts and temporal smoothing kept apart from the per-frame solve."""

from __future__ import annotations

import numpy as np

from unidex_core.retarget.solver import Retargeter, RetargetResult

__all__ = ["SequenceRetargeter", "gaussian_smooth", "gaussian_smooth_time"]


def gaussian_smooth(x: np.ndarray, sigma: float, valid: np.ndarray | None = None) -> np.ndarray:
    """Gaussian-filter ``(T, d)`` along evenly spaced frames (std ``sigma`` frames), ignoring invalid frames.

    Edges are handled by renormalising the kernel over the frames that exist, so the result is a
    convex combination of valid inputs (it stays inside any box the inputs are in). The kernel
    reaches ``ceil(3 sigma)`` frames each side.
    """
    if sigma <= 0 or len(x) < 2:
        return x.copy()
    valid = np.isfinite(x).all(axis=1) if valid is None else valid
    radius = int(np.ceil(3 * sigma - 1e-9))
    t = np.arange(-radius, radius + 1)
    kern = np.exp(-0.5 * (t / sigma) ** 2)
    xv = np.where(valid[:, None], x, 0.0)
    w = valid.astype(float)
    T = len(x)
    # "full" convolution then the centred slice: correct also when the kernel is longer than the input
    num = np.stack([np.convolve(xv[:, j], kern)[radius:radius + T] for j in range(x.shape[1])], axis=1)
    den = np.convolve(w, kern)[radius:radius + T][:, None]
    out = num / np.maximum(den, 1e-12)
    out[~valid] = np.nan
    return out


def _check_timestamps(t_s, n: int) -> np.ndarray:
    from unidex_core.errors import InputError

    t_s = np.asarray(t_s, dtype=np.float64)
    if t_s.shape != (n,):
        raise InputError(f"timestamps have shape {t_s.shape}, expected ({n},)")
    if not np.isfinite(t_s).all() or (np.diff(t_s) <= 0).any():
        raise InputError("timestamps must be finite and strictly increasing")
    return t_s


def gaussian_smooth_time(x: np.ndarray, t_s: np.ndarray, sigma_s: float,
                         valid: np.ndarray | None = None) -> np.ndarray:
    """Gaussian-filter ``(T, d)`` in time: std ``sigma_s`` seconds over the timestamps ``t_s`` ``(T,)``.

    For frames that are not evenly spaced. Each output is the kernel-weighted mean of the valid
    inputs within ``3 sigma_s`` of its timestamp (renormalised, as :func:`gaussian_smooth`, which it
    equals on evenly spaced timestamps up to rounding).
    """
    n = len(x)
    t_s = _check_timestamps(t_s, n)
    if sigma_s <= 0 or n < 2:
        return x.copy()
    valid = np.isfinite(x).all(axis=1) if valid is None else valid
    reach = 3 * sigma_s * (1 + 1e-9)
    idx = np.arange(n)
    lo = np.searchsorted(t_s, t_s - reach, side="left")
    hi = np.searchsorted(t_s, t_s + reach, side="right") - 1
    K = int(max((idx - lo).max(), (hi - idx).max()))
    xv = np.where(valid[:, None], x, 0.0)
    num = np.zeros_like(xv, dtype=np.float64)
    den = np.zeros(n)
    for k in range(-K, K + 1):
        j = idx + k
        inside = (j >= 0) & (j < n)
        jj = np.clip(j, 0, n - 1)
        d = t_s[jj] - t_s
        w = np.where(inside & valid[jj] & (np.abs(d) <= reach), np.exp(-0.5 * (d / sigma_s) ** 2), 0.0)
        num += w[:, None] * xv[jj]
        den += w
    out = num / np.maximum(den, 1e-12)[:, None]
    out[~valid] = np.nan
    return out


class SequenceRetargeter:
    """Retarget whole sequences frame-coherently, batched.

    1. Keyframes (every ``keyframe_stride``-th valid frame, and the last) are solved independently from
       the rest pose with the full iteration budget.
    2. Every frame starts from the linear interpolation of its neighbouring keyframes' solutions.
    3. All frames are refined together for ``refine_iters`` iterations with the temporal term
       (``w_prev``) toward the starting solution of the frame before.
    4. Optional Gaussian smoothing in time (``config.smoothing_s`` seconds) of the joint trajectory,
       at the frames' rate (``process(..., fps=)``, default 30) or over their timestamps
       (``process(..., timestamps_s=)``), so its effect in time does not depend on the frame rate.

    No step loops over frames, so the cost is about ``max_iters / keyframe_stride + refine_iters``
    solver iterations per frame. The last solution is kept as :attr:`q_last`.
    """

    def __init__(self, retargeter: Retargeter, chunk: int = 4096, refine_iters: int | None = None,
                 keyframe_stride: int = 12):
        self.retargeter = retargeter
        self.chunk = chunk
        self.refine_iters = refine_iters or 3
        self.keyframe_stride = max(1, int(keyframe_stride))
        self.q_last: np.ndarray | None = None

    def reset(self) -> None:
        self.q_last = None

    def _keyframe_init(self, y: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """``(T, n)`` starting joints: keyframes solved from rest, the rest interpolated (z space)."""
        rt = self.retargeter
        mm = rt.model.mimic
        vidx = np.flatnonzero(valid)
        init = np.full((len(y), rt.model.n_joints), np.nan)
        if len(vidx) == 0:
            return init
        keys = vidx[:: self.keyframe_stride]
        if keys[-1] != vidx[-1]:
            keys = np.append(keys, vidx[-1])
        zk = np.concatenate([mm.reduce(rt.solve_base(y[keys[s:s + self.chunk]]).q)
                             for s in range(0, len(keys), self.chunk)])
        z = np.stack([np.interp(vidx, keys, zk[:, j]) for j in range(zk.shape[1])], axis=1)
        init[vidx] = mm.expand(z)
        return init

    def process(self, tips_world, T_world_hand, T_hand_base=None, *, fps: float | None = None,
                timestamps_s=None) -> RetargetResult:
        """Retarget ``T`` consecutive frames: tips ``(T, m, 3)``, wrist poses ``(T, 4, 4)``.

        The smoothing's time base: ``timestamps_s`` ``(T,)`` seconds when given (any spacing), else
        evenly spaced frames at ``fps`` (default :data:`~unidex_core.retarget.config.DEFAULT_FPS`).
        """
        from unidex_core.retarget.config import DEFAULT_FPS

        rt = self.retargeter
        tips, T = rt.check_inputs(tips_world, T_world_hand)
        y = rt.targets_in_base(tips, T, T_hand_base)
        n = len(y)
        valid = np.isfinite(y).all(axis=(1, 2))
        q1 = self._keyframe_init(y, valid)
        first = self.q_last[None] if self.q_last is not None else np.full((1, q1.shape[1]), np.nan)
        prev = np.concatenate([first, q1[:-1]]) if n else q1
        qs, conv = [], []
        for s in range(0, n, self.chunk):
            sl = slice(s, s + self.chunk)
            init = np.where(np.isfinite(q1[sl]), q1[sl], 0.0)
            r = rt.solve_base(y[sl], q_init=init, q_prev=prev[sl], iters=self.refine_iters)
            qs.append(r.q)
            conv.append(r.converged)
        q = np.concatenate(qs) if qs else q1
        converged = np.concatenate(conv) if conv else np.zeros(0, bool)
        cfg = rt.config
        if cfg.smoothing_s > 0 if cfg.smoothing is None else cfg.smoothing > 0:
            mm = rt.model.mimic
            if timestamps_s is not None:
                t_s = _check_timestamps(timestamps_s, n)
                rate = 1.0 / float(np.median(np.diff(t_s))) if len(t_s) > 1 else DEFAULT_FPS
                z = gaussian_smooth_time(mm.reduce(q), t_s, cfg.smoothing_seconds(rate), valid)
            else:
                z = gaussian_smooth(mm.reduce(q), cfg.smoothing_frames(float(fps or DEFAULT_FPS)), valid)
            q = mm.expand(z)
            q[~valid] = np.nan
        residual = self._residual(q, y, valid)
        if valid.any():
            self.q_last = q[np.flatnonzero(valid)[-1]].copy()
        return RetargetResult(q, residual, converged & valid, valid, rt.joint_names, rt.config.max_iters)

    def _residual(self, q, y, valid) -> np.ndarray:
        torch = self.retargeter._torch
        res = np.full(y.shape[:2], np.nan)
        if valid.any():
            model = self.retargeter.model
            qv = torch.as_tensor(q[valid], dtype=torch.float64)
            model._consts(qv.dtype, qv.device)  # cached outside inference mode (see Retargeter.__init__)
            with torch.inference_mode():  # as the solves
                p = model.tips_and_jacobian(qv, jacobian=False)[0].numpy()
            res[valid] = np.linalg.norm(p - y[valid], axis=-1)
        return res
