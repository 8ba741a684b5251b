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
    T = len(x)
    # "full" convolution then the centred slice: correct also when the kernel is longer than the input
    num = np.stack([np.convolve(xv[:, j], kern)[radius:radius + T] for j in range(x.shape[1])], axis=1)
    den = np.convolve(w, kern)[radius:radius + T][:, None]
    out = num / np.maximum(den, 1e-12)
    out[~valid] = np.nan
    return out


class SequenceRetargeter:
    """Retarget whole sequences frame-coherently, batched.

    1. Keyframes (every ``keyframe_stride``-th valid frame, and the last) are solved independently from
       the rest pose with the full iteration budget.
    2. Every frame starts from the linear interpolation of its neighbouring keyframes' solutions.
    3. All frames are refined together for ``refine_iters`` iterations with the temporal term
       (``w_prev``) toward the starting solution of the frame before.
    4. Optional Gaussian smoothing (``config.smoothing`` frames) of the joint trajectory.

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

    def process(self, tips_world, T_world_hand, T_offset=None) -> RetargetResult:
        """Retarget ``T`` consecutive frames: tips ``(T, m, 3)``, wrist poses ``(T, 4, 4)``."""
        rt = self.retargeter
        tips, T = rt.check_inputs(tips_world, T_world_hand)
        y = rt.targets_in_base(tips, T, T_offset)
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
            model = self.retargeter.model
            qv = torch.as_tensor(q[valid], dtype=torch.float64)
            p = model.tips_and_jacobian(qv, jacobian=False)[0].numpy()
            res[valid] = np.linalg.norm(p - y[valid], axis=-1)
        return res
