"""Fit the rig calibration ``T_RS_VP``: move the Vision Pro hand skeleton onto the RealSense hand's depth points.

The hand is modelled as capsules around the bones of the 25-joint Vision Pro skeleton
(:data:`HAND_CAPSULES`: phalanges 8 mm, thumb 9 mm, metacarpals and the knuckle line 11 mm radius). Each
depth point near the transformed skeleton has a signed distance to the nearest capsule surface; the fit
minimises the sum of their Huber losses over ``T_RS_VP`` (Gauss-Newton on a left-multiplied twist about the
points' centroid, so rotation and translation stay well conditioned).

Robustness: **coarse to fine** gates (points farther than 50, 25, 12, then 6 mm from the model surface are
ignored, so the table, objects and the other hand's far points drop out as the fit closes in), a Huber
loss inside each gate (half the gate), and only points in the skeleton's bounding box are considered.
**Visibility**: depth sees the camera side of each finger, so a point matched to a capsule's far side
counts as lying ``d + r`` away (through the capsule), which removes the "skeleton floats in front of the
points" minimum. When the result still looks wrong (few points within 5 mm, or much of the model in front
of the measured depth: :func:`free_space_fraction`), the fit restarts from 9 shifted starts and keeps the
best. On the fixtures a start 5 cm / 15 degrees off (about the hand) is recovered to 0.2 mm / 0.02 degrees;
the GUI's sliders get a real start that close. The result is reported as the median surface distance of
the points within 20 mm, before and after.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from unidex_core.errors import InputError
from unidex_core.geometry import rotation_from_axis_angle

__all__ = ["HAND_CAPSULES", "capsules", "FitResult", "fit_rig_transform", "surface_residuals", "residual_mm",
           "free_space_fraction"]

_FINGER_R, _THUMB_R, _PALM_R = 0.008, 0.009, 0.011


def _build_capsules() -> tuple[tuple[int, int, float], ...]:
    caps = [(0, 1, _PALM_R), (1, 2, _THUMB_R), (2, 3, _THUMB_R), (3, 4, _THUMB_R)]
    for base in (5, 10, 15, 20):  # metacarpal, knuckle, intermediate base, intermediate tip, tip
        caps += [(0, base, _PALM_R), (base, base + 1, _PALM_R)]
        caps += [(base + 1, base + 2, _FINGER_R), (base + 2, base + 3, _FINGER_R), (base + 3, base + 4, _FINGER_R)]
    caps += [(6, 11, _PALM_R), (11, 16, _PALM_R), (16, 21, _PALM_R)]
    return tuple(caps)


HAND_CAPSULES: tuple[tuple[int, int, float], ...] = _build_capsules()
"""``(joint a, joint b, radius m)`` over the 25 Vision Pro joints."""


def capsules(joints) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(25, 3)`` joint positions (or several hands ``(H, 25, 3)``) -> segment ends ``A, B (S, 3)`` and radii ``(S,)``.

    Hands with non-finite joints are skipped.
    """
    J = np.asarray(joints, dtype=np.float64)
    J = J[None] if J.ndim == 2 else J
    a_idx = np.array([c[0] for c in HAND_CAPSULES])
    b_idx = np.array([c[1] for c in HAND_CAPSULES])
    r = np.array([c[2] for c in HAND_CAPSULES])
    A, B, R = [], [], []
    for h in J:
        if not np.isfinite(h[:25]).all():
            continue
        A.append(h[a_idx])
        B.append(h[b_idx])
        R.append(r)
    if not A:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    return np.concatenate(A), np.concatenate(B), np.concatenate(R)


def surface_residuals(points, A, B, r, camera=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance of each point to the nearest capsule's **visible** surface.

    A depth point can only lie on the side of a capsule that faces the camera. For a point matched to the far
    side (its normal points away from ``camera``) the residual is ``d + r`` (the way through the capsule to
    its front) instead of ``d - r``, so a skeleton sitting in front of the points, with them on its back
    surfaces, is pushed back instead of staying there.

    Args:
        points: ``(P, 3)``; A, B: ``(S, 3)`` segment ends; r: ``(S,)`` radii; camera: ``(3,)`` its position
            (``None``: ignore visibility).

    Returns:
        ``e (P,)`` (negative inside), the closest axis points ``c (P, 3)`` and unit normals ``n (P, 3)``
        (from ``c`` toward the point).
    """
    q = np.asarray(points, dtype=np.float64)
    ab = B - A
    L2 = np.maximum((ab * ab).sum(-1), 1e-12)
    t = np.clip(np.einsum("psk,sk->ps", q[:, None, :] - A[None], ab) / L2, 0.0, 1.0)
    c = A[None] + t[..., None] * ab[None]
    dv = q[:, None, :] - c
    dist = np.linalg.norm(dv, axis=-1)
    e_all = dist - r[None]
    s = np.argmin(e_all, axis=1)
    rows = np.arange(len(q))
    e, cc, d = e_all[rows, s], c[rows, s], dist[rows, s]
    n = dv[rows, s] / np.maximum(d, 1e-12)[:, None]
    if camera is not None:
        back = np.einsum("pk,pk->p", n, np.asarray(camera, dtype=np.float64) - cc) < 0
        e = np.where(back, d + r[s], e)
    return e, cc, n


def _transform(T, p):
    return p @ T[:3, :3].T + T[:3, 3]


def _near_box(points, A, B, margin):
    lo = np.minimum(A.min(0), B.min(0)) - margin
    hi = np.maximum(A.max(0), B.max(0)) + margin
    return np.all((points >= lo) & (points <= hi), axis=1)


def residual_mm(T, clouds, skeletons, within: float = 0.02) -> tuple[float, float]:
    """Median surface distance (mm) of the points within ``within`` m of the model, and the fraction of
    those within 5 mm. ``clouds``: per frame ``(P, 3)`` RealSense points; ``skeletons``: per frame
    ``(H, 25, 3)`` Vision Pro joints (VP frame)."""
    es = []
    for q, J in zip(clouds, skeletons, strict=True):
        A, B, r = capsules(J)
        if len(A) == 0:
            continue
        A, B = _transform(T, A), _transform(T, B)
        q = q[_near_box(q, A, B, within + r.max())]
        if len(q) == 0:
            continue
        e, _, _ = surface_residuals(q, A, B, r)
        es.append(np.abs(e[np.abs(e) < within]))
    e = np.concatenate(es) if es else np.zeros(0)
    if len(e) == 0:
        return float("nan"), 0.0
    return float(np.median(e) * 1e3), float((e < 0.005).mean())


@dataclass
class FitResult:
    T: np.ndarray
    """``(4, 4)`` fitted ``T_RS_VP``."""
    residual_before_mm: float
    residual_after_mm: float
    inlier_fraction: float
    iterations: int
    points: int
    """Points inside the final gate."""
    history: list[tuple[float, float]] = field(default_factory=list)
    """``(gate m, robust cost)`` per iteration."""


def _axis_samples(A, B, r, step: float = 0.005):
    """Points every ``step`` along each capsule axis, with their radii."""
    pts, rad = [], []
    for a, b, rr in zip(A, B, r, strict=True):
        k = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        t = np.linspace(0.0, 1.0, k)[:, None]
        pts.append(a + t * (b - a))
        rad.append(np.full(k, rr))
    return np.concatenate(pts), np.concatenate(rad)


def free_space_fraction(T, depths, K, skeletons, margin: float = 0.015) -> float:
    """Fraction of the model's visible surface samples that float in front of the measured depth by more than
    ``margin`` (the depth image sees through them: the skeleton is where there is no hand). Samples that
    project outside the image or onto unknown depth are not counted."""
    bad = tot = 0
    for d, J in zip(depths, skeletons, strict=True):
        if d is None:
            continue
        A, B, r = capsules(J)
        if len(A) == 0:
            continue
        p, rad = _axis_samples(_transform(T, A), _transform(T, B), r)
        surf = p - rad[:, None] * p / np.maximum(np.linalg.norm(p, axis=1, keepdims=True), 1e-9)
        z = surf[:, 2]
        ok = z > 0.05
        u = np.round(K[0, 0] * surf[ok, 0] / z[ok] + K[0, 2]).astype(int)
        v = np.round(K[1, 1] * surf[ok, 1] / z[ok] + K[1, 2]).astype(int)
        h, w = d.shape
        inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
        zm = d[v[inside], u[inside]]
        known = np.isfinite(zm) & (zm > 0)
        bad += int((zm[known] > z[ok][inside][known] + margin).sum())
        tot += int(known.sum())
    return bad / tot if tot else 0.0


def _score(T, clouds, models, skeletons, depths, K, cap: float = 0.02) -> float:
    """Lower is better: mean truncated surface distance of ``clouds`` (fixed point sets) + ``cap`` x the
    free-space fraction (when depth images are given)."""
    tot, n = 0.0, 0
    for q, (A0, B0, r) in zip(clouds, models, strict=True):
        if len(A0) == 0 or len(q) == 0:
            continue
        e, _, _ = surface_residuals(q, _transform(T, A0), _transform(T, B0), r)
        tot += float(np.minimum(np.abs(e), cap).sum())
        n += len(q)
    sc = tot / n if n else float("inf")
    if depths is not None and K is not None:
        sc += cap * free_space_fraction(T, depths, K, skeletons)
    return sc


def _gn_stage(T, clouds, models, gate, iters, max_points, rng, history):
    delta = gate / 2
    n_in, it = 0, 0
    while it < iters:
        it += 1
        rows_e, rows_c, rows_n = [], [], []
        for q, (A0, B0, r) in zip(clouds, models, strict=True):
            if len(A0) == 0:
                continue
            A, B = _transform(T, A0), _transform(T, B0)
            near = q[_near_box(q, A, B, gate + r.max())]
            if len(near) > max_points:
                near = near[rng.choice(len(near), max_points, replace=False)]
            if len(near) == 0:
                continue
            e, c, n = surface_residuals(near, A, B, r)
            keep = np.abs(e) < gate
            rows_e.append(e[keep])
            rows_c.append(c[keep])
            rows_n.append(n[keep])
        e = np.concatenate(rows_e) if rows_e else np.zeros(0)
        if len(e) < 6:
            raise InputError(f"fit_rig_transform: only {len(e)} depth points within {gate * 1e3:.0f} mm of the "
                             "skeleton; start closer (GUI sliders or --init) or check the clocks")
        c, n = np.concatenate(rows_c), np.concatenate(rows_n)
        pivot = c.mean(0)
        J = -np.concatenate([np.cross(c - pivot, n), n], axis=1)  # de/d(w, v) of a left twist about pivot
        a = np.abs(e)
        w = np.where(a <= delta, 1.0, delta / np.maximum(a, 1e-12))
        history.append((gate, float(np.sum(np.where(a <= delta, 0.5 * a ** 2, delta * (a - 0.5 * delta))))))
        H = (J * w[:, None]).T @ J
        g = (J * w[:, None]).T @ e
        xi = np.linalg.solve(H + 1e-9 * np.trace(H) * np.eye(6) + 1e-12 * np.eye(6), -g)
        R = rotation_from_axis_angle(xi[:3])
        step = np.eye(4)
        step[:3, :3] = R
        step[:3, 3] = pivot + xi[3:] - R @ pivot
        T = step @ T
        n_in = len(e)
        if np.linalg.norm(xi[:3]) < 1e-5 and np.linalg.norm(xi[3:]) < 1e-5:
            break
    return T, it, n_in


def fit_rig_transform(clouds, skeletons, T_init, gates=(0.05, 0.025, 0.012, 0.006), iters: int = 15,
                      max_points_per_frame: int = 1500, starts: float | None = None, depths=None, K=None,
                      keep: int = 3, seed: int = 0) -> FitResult:
    """Fit ``T_RS_VP`` so the skeletons' capsules sit on the depth points.

    Args:
        clouds: per frame ``(P, 3)`` points in the RealSense camera frame (metres).
        skeletons: per frame ``(H, 25, 3)`` (or ``(25, 3)``) Vision Pro joints in the VP frame; a hand with
            NaN joints is ignored.
        T_init: ``(4, 4)`` start.
        gates: the coarse-to-fine distance gates (metres).
        iters: Gauss-Newton iterations per gate (a stage ends early when the step is below 1e-5).
        max_points_per_frame: random subset of each frame's near points (speed).
        starts: besides ``T_init``, the coarse stage also starts from the skeleton shifted by +-``starts`` m
            along each camera axis and by +-1.5 ``starts`` along the hand's long axis (9 starts; 0 = only
            ``T_init``); the ``keep`` best go through the fine stages and the best of those wins. ``None``
            (default): one start, and the 9 starts with 0.02 m only when that result looks wrong (fewer than
            85% of the near points within 5 mm, or more than 10% of the model in free space). "Best" is
            the mean truncated surface distance of a fixed set of points, plus, with ``depths`` (per frame
            ``(H, W)`` metres) and ``K`` (3, 3), the fraction of the model that floats in free space, so a
            skeleton one finger or one phalanx off does not lock in.
    """
    if starts is None:
        kw = dict(gates=gates, iters=iters, max_points_per_frame=max_points_per_frame, depths=depths, K=K, keep=keep,
                  seed=seed)
        try:
            res = fit_rig_transform(clouds, skeletons, T_init, starts=0.0, **kw)
            fs = free_space_fraction(res.T, depths, K, [np.asarray(x, float) for x in skeletons]) \
                if depths is not None and K is not None else 0.0
            if res.inlier_fraction >= 0.85 and fs <= 0.1:
                return res
        except InputError:
            pass
        return fit_rig_transform(clouds, skeletons, T_init, starts=0.02, **kw)
    clouds = [np.asarray(c, dtype=np.float64)[:, :3] for c in clouds]
    skeletons = [np.asarray(s, dtype=np.float64) for s in skeletons]
    if len(clouds) != len(skeletons) or not clouds:
        raise InputError(f"fit_rig_transform needs as many clouds as skeletons "
                         f"(got {len(clouds)} and {len(skeletons)})")
    if depths is not None and len(depths) != len(clouds):
        raise InputError(f"fit_rig_transform: {len(depths)} depth images for {len(clouds)} clouds")
    models = [capsules(s) for s in skeletons]
    if not any(len(m[0]) for m in models):
        raise InputError("fit_rig_transform: no frame has a tracked hand")
    T0 = np.asarray(T_init, dtype=np.float64).copy()
    # only points within 15 cm of the starting skeleton can ever be used: crop once (full frames are 300k points)
    clouds = [q[_near_box(q, _transform(T0, A), _transform(T0, B), 0.15)] if len(A) else q[:0]
              for q, (A, B, _) in zip(clouds, models, strict=True)]
    before, _ = residual_mm(T0, clouds, skeletons)
    rng = np.random.default_rng(seed)
    history: list[tuple[float, float]] = []
    # fixed point sets for comparing candidates: everything near the starting skeleton
    score_sets = []
    for q, (A0, B0, _r) in zip(clouds, models, strict=True):
        if len(A0) == 0:
            score_sets.append(q[:0])
            continue
        near = q[_near_box(q, _transform(T0, A0), _transform(T0, B0), 0.08)]
        if len(near) > max_points_per_frame:
            near = near[rng.choice(len(near), max_points_per_frame, replace=False)]
        score_sets.append(near)
    shifts = [np.zeros(3)]
    if starts > 0:
        shifts += [s * starts * np.eye(3)[k] for k in range(3) for s in (1, -1)]
        J = np.concatenate([_transform(T0, m[0]) for m in models if len(m[0])] +
                           [_transform(T0, m[1]) for m in models if len(m[0])])
        axis = np.linalg.svd(J - J.mean(0), full_matrices=False)[2][0]
        shifts += [s * 1.5 * starts * axis for s in (1, -1)]
    coarse, fine = gates[:1], gates[1:]
    cands, total = [], 0

    def stages(T, gate_list):
        """Gauss-Newton through ``gate_list`` from ``T`` -> (T, points in the last gate); counts iterations."""
        nonlocal total
        n = 0
        for gate in gate_list:
            T, it, n = _gn_stage(T, clouds, models, gate, iters, max_points_per_frame, rng, history)
            total += it
        return T, n

    for d in shifts:
        Ts = T0.copy()
        Ts[:3, 3] += d
        try:
            Ts, _ = stages(Ts, coarse)
        except InputError:
            continue
        cands.append((_score(Ts, score_sets, models, skeletons, depths, K), Ts))
    if not cands:
        raise InputError("fit_rig_transform: no start found depth points near the skeleton; start closer "
                         "(GUI sliders or --init) or check the clocks")
    cands.sort(key=lambda c: c[0])
    picked: list[np.ndarray] = []
    for _, Tc in cands:
        if all(np.linalg.norm(Tc[:3, 3] - P[:3, 3]) > 0.005 for P in picked):
            picked.append(Tc)
        if len(picked) >= max(1, keep):
            break
    best, best_score, n_in = None, np.inf, 0
    for T in picked:
        try:
            T, n = stages(T, fine)
        except InputError:
            continue
        sc = _score(T, score_sets, models, skeletons, depths, K)
        if sc < best_score:
            best, best_score, n_in = T, sc, n
    if best is None:
        raise InputError("fit_rig_transform: every candidate lost the depth points in the fine stages")
    T = best
    U, _, Vt = np.linalg.svd(T[:3, :3])
    T[:3, :3] = U @ Vt
    after, inl = residual_mm(T, clouds, skeletons)
    return FitResult(T, before, after, inl, total, n_in, history)
