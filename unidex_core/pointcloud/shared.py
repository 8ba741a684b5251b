"""Point clouds of one frame for several robot hands, the scene sampled once (the default of ``convert``).

Exact FPS (:func:`.pipeline.scene_point_cloud`) samples each hand's merged cloud from scratch, so
eight hands cost eight samplings of the whole scene. Here the hand-independent part is done once
per frame and each hand only changes what it touches:

1. :func:`sample_scene` (once): the human hand removed, the scene back-projected and cropped, and
   ``(1 + extra) N`` scene points sampled near-exactly (:func:`._cover.cover_sample`: a greedy cover of about
   60 % of the picks, then exact FPS), with each pick's distance to the picks before it, each scene point's
   nearest pick, and each pick's pixel. Every prefix of the picks that reaches into the exact FPS part covers
   the scene within its next pick's distance.
2. :func:`hand_cloud` (per hand): the robot depth decides, pixel by pixel with the z-merge rule of
   :func:`.merge.merge_depth`, which scene samples the robot hides (dropped) and which robot pixels
   are seen (back-projected in ``ROBOT_COLOR``, depth cut and crop as the scene). The open points are
   the robot's and the scene points still seen that the chosen scene picks no longer cover. FPS
   continues over them from the scene picks (start distances from a grid nearest-neighbour search,
   exact up to 4 covering radii): a first pass counts the picks they need to reach the covering
   radius of the scene's first N kept picks, a second keeps that many fewer scene picks (a prefix of
   the FPS sequence, which covers its other points) and takes exactly the rest from the open
   points. The cloud is both, ordered by pick distance (FPS-like order). A hand that would keep fewer scene
   picks than the cover's (a robot taking a large share of the picks) has its merged cloud sampled on its own
   (the ``"cover"`` FPS backend).

Compared with exact FPS of each hand's merged cloud, the result covers the cloud as well within
the criterion of ``benchmarks/convert.py`` (coverage, the largest distance from any point of the
merged cloud to the sample, within 5 % of exact FPS; measured in docs/conversion.md). It is not the
same set of points; ``convert --fps exact`` keeps the per-hand exact sampling. Needs the compiled
kernels (numba); without them ``convert`` uses the exact path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from unidex_core.errors import InputError
from unidex_core.pointcloud.merge import MAX_DEPTH_M, ROBOT_COLOR, check_box, merge_depth, unit_rgb

__all__ = ["SceneSample", "sample_scene", "hand_cloud", "ContinuationHint", "SCENE_EXTRA", "HINT_BAND"]

SCENE_EXTRA = 0.0
"""Scene picks beyond N, as a fraction of N. None are needed: a hand keeps a prefix of the first N scene picks
(the robot's points take the place of the rest), and the points of the dropped picks are found through
``SceneSample.owner``; 0.25 gave the same clouds at 1.25x the scene's sampling cost."""


HINT_BAND = (0.95, 1.02)
"""A warm start (:class:`ContinuationHint`) is kept when the continuation's last pick distance is within this band
of the kept scene picks' covering radius (the two passes themselves land within 0.90-1.01 on the benchmark's clip),
or when it keeps every kept scene pick and ends inside their covering radius (then it is the passes' cloud)."""


@dataclass
class ContinuationHint:
    """How many picks the last frame's continuation took, carried to the next frame of the same hand and clip.

    With a hint, :func:`hand_cloud` runs one continuation instead of two: it keeps that many fewer scene
    picks and continues exactly that many, and it keeps the result when the continuation's last pick distance
    lands within :data:`HINT_BAND` of the kept scene picks' covering radius, the balance the counting pass
    aims at; otherwise it takes the two passes. Either way the hint is then updated for the next frame (on a
    surface the picks grow as the inverse square of the distance they reach). Like the retargeter's previous
    frame, it makes a frame's cloud depend on the frames before it in the clip; a clip is always sampled
    from its first frame, so the result is the same whatever the executor or worker count.
    """

    picks: int | None = None
    """The continuation picks to try next (``None``: no estimate yet)."""
    all_scene: bool = False
    """The last frame kept all its kept scene picks (the robot hid more scene picks than it needed): try that."""
    tried: int = 0
    kept: int = 0


@dataclass(frozen=True)
class SceneSample:
    """The hand-independent part of one frame's clouds (camera frame, metres)."""

    points: np.ndarray
    """``(M, 6) float32`` scene FPS picks in pick order (xyz + rgb in [0, 1]), human hand removed, cropped."""
    pixels: np.ndarray
    """``(M,) int64`` flat pixel index ``v * W + u`` of each pick."""
    d2: np.ndarray
    """``(M,) float32`` squared distance of each pick to the picks before it: the cover's radius squared for the
    first ``n_cover`` (a lower bound), then non-increasing (``inf`` for the first pick of an exact sample)."""
    depth: np.ndarray
    """``(H, W) float32`` the scene depth with the human hand removed (0 = empty)."""
    cloud: np.ndarray
    """``(P, 6) float32`` every scene point (back-projected, cropped), of which ``points`` are the picks."""
    cloud_pixels: np.ndarray
    """``(P,) int64`` their pixels."""
    owner: np.ndarray
    """``(P,) int32`` the pick nearest to each scene point (index into ``points``)."""
    K: np.ndarray
    box: tuple | None
    max_depth: float | None
    n_points: int
    n_cover: int = 0
    """How many of the first picks the cover took: a prefix of the picks covers the scene within its last
    pick's distance only when it holds at least these (0: every prefix does)."""


def sample_scene(depth, rgb, K, *, human_mask=None, box=None, n_points: int = 10_000,
                 max_depth: float | None = MAX_DEPTH_M, extra: float = SCENE_EXTRA) -> SceneSample:
    """Step 1 of the module: the scene of one RGB-D frame, FPS-sampled once for every hand.

    Args: as :func:`.pipeline.scene_point_cloud` (``box`` in the camera frame); ``extra``: picks beyond
    ``n_points``, as a fraction of it.
    """
    from unidex_core.pointcloud import _kernels
    from unidex_core.pointcloud._cover import cover_sample
    from unidex_core.pointcloud._fps_grid import grid_fps

    d = np.asarray(depth)
    if d.ndim != 2:
        raise InputError(f"sample_scene: depth must be (H, W), got {d.shape}")
    if box is not None:
        check_box(*box)
    if n_points < 1:
        raise InputError(f"sample_scene: n_points must be >= 1, got {n_points}")
    scene_d, scene_rgb = merge_depth(d, rgb, human_mask, None)
    pts, pix = _kernels.backproject_crop(scene_d, scene_rgb, K, max_depth, 1, box, return_pixels=True)
    m = min(len(pts), int(np.ceil(n_points * (1 + extra))))
    n_cover = 0
    if m == 0:
        idx, d2, own = np.zeros(0, np.int64), np.zeros(0, np.float32), np.zeros(0, np.int32)
    elif m < len(pts):
        cs = cover_sample(pts[:, :3], m)
        idx, d2, own, n_cover = cs.indices, cs.d2, cs.owner, cs.n_cover
    else:  # every point is a pick
        idx, d2, own = grid_fps(pts[:, :3], m, [0], return_distances=True, return_owner=True)
        own = own.astype(np.int32)
    return SceneSample(pts[idx], pix[idx], d2, scene_d, pts, pix, own, np.asarray(K, dtype=np.float64), box,
                       max_depth, int(n_points), int(n_cover))


def _continue(cand: np.ndarray, picks: np.ndarray, n: int, stop: float, radius: float):
    """FPS over ``cand (C, 6)`` continued from ``picks (K, 6)``: ``(indices into cand, squared pick distances)``.

    The start distances are exact below ``4 radius`` (``radius``: the covering radius of ``picks``) and clamped
    there (at 2 radius, ties among the clamped points made the continuation pick in raster order and cover
    up to 8 % worse; at 4, within 1 % of exact FPS on the test frames).
    """
    from unidex_core.pointcloud._fps_grid import grid_fps, nearest_distance2

    lim = 4.0 * radius if np.isfinite(radius) and radius > 0 else None
    if lim is None or len(picks) == 0:
        d0 = np.full(len(cand), np.inf, np.float32)
    else:
        from unidex_core.pointcloud._kernels import bbox

        lo, hi = bbox(cand)
        lo, hi = lo - lim, hi + lim  # farther picks cannot be nearer than lim
        p = picks[:, :3]
        near = (p[:, 0] >= lo[0]) & (p[:, 0] <= hi[0]) & (p[:, 1] >= lo[1]) & (p[:, 1] <= hi[1]) \
            & (p[:, 2] >= lo[2]) & (p[:, 2] <= hi[2])
        d0 = nearest_distance2(cand[:, :3], p[near], lim)
    n = min(n, len(cand))
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.float32)
    return grid_fps(cand[:, :3], n, np.zeros(0, np.int64), stop_below=stop, return_distances=True, initial=d0)


def _ranges(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The concatenation of ``arange(a[i], b[i])`` (``a <= b``, int64)."""
    lens = b - a
    total = int(lens.sum())
    if total == 0:
        return np.zeros(0, np.int64)
    offs = np.repeat(a - np.concatenate([[0], np.cumsum(lens)[:-1]]), lens)
    return offs + np.arange(total)


def hand_cloud(scene: SceneSample, robot_depth: np.ndarray | None, robot_color=ROBOT_COLOR, *,
               return_count: bool = False, hint: ContinuationHint | None = None):
    """Step 2 of the module: the ``(N, 6) float32`` cloud of one hand (``robot_depth`` ``(H, W)``, inf = none).

    Only the scene near the robot is looked at: the robot's pixel box, grown by the image size of 5
    covering radii at the robot's nearest depth (every scene point farther out keeps its nearest pick).

    Returns the cloud, with ``return_count`` also how many of the N points are real (fewer real
    points are padded by cyclic repetition, as :func:`.fps.farthest_point_sample` does). ``hint``: the
    hand's :class:`ContinuationHint` for consecutive frames of one clip (updated in place).
    """
    from unidex_core.pointcloud import _kernels

    n = scene.n_points
    h, w = scene.depth.shape
    rd = None if robot_depth is None else np.asarray(robot_depth, dtype=np.float32)
    if rd is not None and rd.shape != (h, w):
        raise InputError(f"hand_cloud: robot_depth has shape {rd.shape}, expected {(h, w)}")
    if rd is None:
        return _pad(scene.points[:n], n, return_count)
    wins, bbox, z_robot = _kernels.robot_wins(rd, scene.depth)  # the merge_depth rule, pixel by pixel
    if bbox is None:
        return _pad(scene.points[:n], n, return_count)  # nothing changed: the picks are in FPS order already
    kept = ~wins.ravel()[scene.pixels]
    ks, kd = scene.points[kept], scene.d2[kept]
    # the window: the robot's pixels, grown by 5 covering radii at its nearest depth
    r_n = float(np.sqrt(kd[min(n, len(kd)) - 1])) if len(kd) else 0.0
    z_near = max(z_robot - 5 * r_n, 0.05)
    m_px = int(np.ceil(max(scene.K[0, 0], scene.K[1, 1]) * 5 * r_n / z_near)) + 1
    rv0, rv1, ru0, ru1 = bbox[0], bbox[1] + 1, bbox[2], bbox[3] + 1
    v0, v1 = max(rv0 - m_px, 0), min(rv1 - 1 + m_px, h - 1)
    u0, u1 = max(ru0 - m_px, 0), min(ru1 - 1 + m_px, w - 1)
    # the robot's points (its pixel box only)
    win = wins[rv0:rv1, ru0:ru1]
    K_win = scene.K.copy()
    K_win[0, 2] -= ru0
    K_win[1, 2] -= rv0
    robot_pts = _kernels.backproject_crop(np.where(win, rd[rv0:rv1, ru0:ru1], np.float32(0)), None, K_win,
                                          scene.max_depth, 1, scene.box)
    robot_pts[:, 3:] = unit_rgb(robot_color)
    # the scene points in the window (the cloud is in raster order)
    vs = np.arange(v0, v1 + 1, dtype=np.int64) * w
    local = _ranges(np.searchsorted(scene.cloud_pixels, vs + u0), np.searchsorted(scene.cloud_pixels, vs + u1 + 1))
    l_pts = np.take(scene.cloud, local, axis=0)  # (take: 4x faster than indexing rows)
    l_own = scene.owner[local]
    l_seen = ~wins.ravel()[scene.cloud_pixels[local]]
    kept_idx = np.flatnonzero(kept)

    # Open points: the robot's, and the scene points still seen that the chosen scene picks no longer
    # cover (their nearest pick is hidden, or dropped near the robot; a prefix of an FPS sequence
    # covers all its other points within its last pick distance). FPS continues over them.
    hidden_owner = l_seen & ~kept[l_own]

    def open_points(n_chosen: int) -> np.ndarray:
        chosen = np.zeros(len(scene.points), bool)
        chosen[kept_idx[:n_chosen]] = True
        tail = l_seen & ~chosen[l_own] & ~hidden_owner
        if tail.any():
            ref = np.concatenate([np.compress(hidden_owner, l_pts[:, :3], axis=0), robot_pts[:, :3]])
            if len(ref) and n_chosen:
                margin = 3.0 * float(np.sqrt(kd[n_chosen - 1]))
                lo, hi = _kernels.bbox(ref)
                lo, hi = lo - margin, hi + margin
                for a in range(3):
                    tail &= (l_pts[:, a] >= lo[a]) & (l_pts[:, a] <= hi[a])
            else:
                tail[:] = False
        return np.concatenate([np.compress(hidden_owner | tail, l_pts, axis=0), robot_pts])

    def finish(n_scene: int, cand2: np.ndarray):
        """The kept scene picks' prefix and exactly the rest continued over ``cand2``; and the balance (the
        continuation's last pick distance over the prefix's covering radius; NaN when there is none)."""
        m = n - n_scene
        prefix, pd = ks[:n_scene], kd[:n_scene]
        if m <= 0 or not len(cand2):
            return prefix, float("nan")
        r_c = float(np.sqrt(pd[-1])) if n_scene else np.inf
        idx, d2 = _continue(cand2, prefix, min(m, len(cand2)), 0.0, r_c)
        allp, alld = np.concatenate([prefix, np.take(cand2, idx, axis=0)]), np.concatenate([pd, d2])
        balance = float(np.sqrt(d2[-1])) / r_c if len(d2) and np.isfinite(r_c) and r_c > 0 else float("nan")
        return np.take(allp, np.argsort(-alld, kind="stable"), axis=0), balance  # FPS-like order: by pick distance

    n_full = int(kept[:n].sum())
    n_least = int(kept[:scene.n_cover].sum())  # a shorter prefix of the kept picks does not cover its points
    warm, cand = False, None  # cand: open_points(n_full) once made
    if hint is not None and hint.picks is not None and 0 < hint.picks < n:
        hint.tried += 1  # one pass: the continuation the last frame needed
        n_scene = n_full if hint.all_scene else max(min(n_full, n - hint.picks), min(n_least, n_full))
        cand_warm = open_points(n_scene)
        cand = cand_warm if n_scene == n_full else None
        out, balance = finish(n_scene, cand_warm)
        # all kept scene picks and a continuation that ends inside their covering radius: the passes would
        # count fewer picks than this one continued and so keep the same prefix: this very cloud
        warm = (n_scene == n_full and balance < 1.0) or HINT_BAND[0] <= balance <= HINT_BAND[1]
        hint.kept += warm
    if not warm:
        # pass 1: how many picks the open points need to reach the covering radius of the kept picks among
        # the first N scene picks; pass 2: that many fewer scene picks, and exactly the rest from them
        n_scene = n_full
        cand = open_points(n_scene) if cand is None else cand
        if len(cand) and n_scene:
            r_s = float(np.sqrt(kd[n_scene - 1]))
            idx, _ = _continue(cand, ks[:n_scene], n, r_s, r_s)
            n_scene = max(0, min(n_scene, n - len(idx)))
        if n_scene < n_least:  # the robot needs more picks than the scene's exact part leaves: on its own
            if hint is not None:
                hint.picks = None
            return _own_cloud(scene, wins, rd, robot_pts, n, return_count)
        out, balance = finish(n_scene, open_points(n_scene) if n_scene != n_full else cand)
    if hint is not None:  # after the passes, the count they chose; after a kept warm start, corrected by its balance
        m = n - n_scene
        corrected = warm and n_scene < n_full and np.isfinite(balance)
        hint.picks = None if m <= 0 else int(round(m * balance ** 2)) if corrected else m
        hint.all_scene = n_scene == n_full
    return _pad(out, n, return_count)


def _own_cloud(scene: SceneSample, wins: np.ndarray, robot_depth: np.ndarray, robot_pts: np.ndarray, n: int,
               return_count: bool):
    """The hand's merged cloud (the scene points still seen and ``robot_pts``) sampled on its own by the
    ``"cover"`` FPS backend (``wins (H, W) bool``: the robot's pixels)."""
    from unidex_core.pointcloud.fps import farthest_point_sample

    merged = np.concatenate([np.compress(~wins.ravel()[scene.cloud_pixels], scene.cloud, axis=0), robot_pts])
    out, real = farthest_point_sample(merged, n, backend="cover")
    return _pad(out[:real], n, return_count)


def _pad(out: np.ndarray, n: int, return_count: bool):
    real = len(out)
    if real == 0:
        out = np.zeros((n, 6), np.float32)
    elif real < n:
        out = out[np.resize(np.arange(real), n)]
    out = np.ascontiguousarray(out, dtype=np.float32)
    return (out, real) if return_count else out
