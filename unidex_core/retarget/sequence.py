"""Sequence retargeting: warm starts and temporal smoothing kept apart from the per-frame solve."""

from __future__ import annotations

import numpy as np

from unidex_core.retarget.solver import Retargeter, RetargetResult

__all__ = ["SequenceRetargeter", "gaussian_smooth"]


def gaussian_smooth(x: np.ndarray, sigma: float, valid: np.ndarray | None = None) -> np.ndarray:
    """Gaussian-filter ``(T, d)`` along time (std ``sigma`` frames), ignoring invalid frames.

    Edges are handled by renormalising the kernel over the frames that exist, so the result is a
    convex combination of valid inputs (it stays inside any box the inputs are in).
    """
    if sigma <= 0 or len(x) < 2:
        return x.copy()
    valid = np.isfinite(x).all(axis=1) if valid is None else valid
    radius = int(np.ceil(3 * sigma))
    t = np.arange(-radius, radius + 1)
    kern = np.exp(-0.5 * (t / sigma) ** 2)
    xv = np.where(valid[:, None], x, 0.0)
    w = valid.astype(float)
    num = np.stack([np.convolve(xv[:, j], kern, mode="same") for j in range(x.shape[1])], axis=1)
    den = np.convolve(w, kern, mode="same")[:, None]
    out = num / np.maximum(den, 1e-12)
    out[~valid] = np.nan
    return out


class SequenceRetargeter:
    """Retarget whole sequences frame-coherently.

    Pass 1 solves every frame independently from the rest pose (batched, order-free). Pass 2
    re-solves each frame from its pass-1 solution with the temporal term toward the pass-1
    solution of the frame before (``w_prev``), which removes solution flips and noise-driven
    jitter without a sequential loop. Optional Gaussian smoothing (``config.smoothing``) follows.
    The last solution is kept as :attr:`q_last` so a long sequence can be fed in pieces.
    """

    def __init__(self, retargeter: Retargeter, chunk: int = 4096, refine_iters: int | None = None):
        self.retargeter = retargeter
        self.chunk = chunk
        self.refine_iters = refine_iters or max(4, retargeter.config.max_iters // 2)
        self.q_last: np.ndarray | None = None

    def reset(self) -> None:
        self.q_last = None

    def process(self, tips_world, T_world_hand, T_offset=None) -> RetargetResult:
        """Retarget ``T`` consecutive frames: tips ``(T, m, 3)``, wrist poses ``(T, 4, 4)``."""
        rt = self.retargeter
        tips, T = rt.check_inputs(tips_world, T_world_hand)
        y = rt.targets_in_base(tips, T, T_offset)
        n = len(y)
        q1 = np.empty((n, rt.model.n_joints))
        for s in range(0, n, self.chunk):
            q1[s:s + self.chunk] = rt.solve_base(y[s:s + self.chunk]).q
        prev = np.concatenate([self.q_last[None] if self.q_last is not None else np.full((1, q1.shape[1]), np.nan),
                               q1[:-1]])
        qs, conv = [], []
        for s in range(0, n, self.chunk):
            sl = slice(s, s + self.chunk)
            init = np.where(np.isfinite(q1[sl]), q1[sl], 0.0)
            r = rt.solve_base(y[sl], q_init=init, q_prev=prev[sl], iters=self.refine_iters)
            qs.append(r.q)
            conv.append(r.converged)
        q = np.concatenate(qs) if qs else q1
        converged = np.concatenate(conv) if conv else np.zeros(0, bool)
        valid = np.isfinite(y).all(axis=(1, 2))
        if rt.config.smoothing > 0:
            mm = rt.model.mimic
            z = gaussian_smooth(mm.reduce(q), rt.config.smoothing, valid)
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
            p = self.retargeter.model.fingertips(torch.as_tensor(q[valid], dtype=torch.float64)).numpy()
            res[valid] = np.linalg.norm(p - y[valid], axis=-1)
        return res
