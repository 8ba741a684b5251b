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
   are seen (back-projected in ``ROBOT_COLOR``, depth cut and crop as the scene). The hand keeps a prefix of
   the scene picks it still sees, which covers the scene within the prefix's radius ``r`` except where the
   robot is. The open points are the robot's and the scene points still seen that the prefix no longer
   covers (their nearest pick is hidden, or dropped near the robot). They are covered greedily at ``r``
   beside the prefix (:func:`._cover.cover_around`), and exact FPS over them takes the rest of the N picks:
   the prefix length is corrected until that cover takes between :data:`COVER_SHARE` and all of what the
   prefix leaves (a :class:`ContinuationHint` carries the count from frame to frame). The cloud is the
   prefix, then the open points' picks. A hand that would keep fewer scene picks than the cover's (a robot
   taking a large share of the picks) has its merged cloud sampled on its own (the ``"cover"`` FPS backend).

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

__all__ = ["SceneSample", "sample_scene", "hand_cloud", "ContinuationHint", "SCENE_EXTRA", "COVER_SHARE"]

SCENE_EXTRA = 0.0
"""Scene picks beyond N, as a fraction of N. None are needed: a hand keeps a prefix of the first N scene picks
(the robot's points take the place of the rest), and the points of the dropped picks are found through
``SceneSample.owner``; 0.25 gave the same clouds at 1.25x the scene's sampling cost."""


COVER_SHARE = 0.9
"""A hand's open points (its robot's, and the scene points its robot uncovers) are covered greedily at the
covering radius of the scene picks it keeps; the cover is kept when it takes at least this share of the picks
left to them (exact FPS over them takes the rest), else the count is corrected and it is redone."""
_ROUNDS = 6
"""Corrections of the count before the hand's merged cloud is sampled on its own instead (measured: one round
a frame with a warm start, two or three without)."""


@dataclass
class ContinuationHint:
    """How many picks the last frame left to the open points, carried to the next frame of the same hand and clip.

    With a hint, :func:`hand_cloud` starts from that count instead of counting first, and on consecutive frames
    the count it starts from is usually kept (the cover of the open points takes between :data:`COVER_SHARE`
    and all of it). Like the retargeter's previous frame, it makes a frame's cloud depend on the frames before it
    in the clip; a clip is always sampled from its first frame, so the result is the same whatever the executor
    or worker count.
    """

    picks: int | None = None
    """The picks to leave to the open points next (``None``: no estimate yet)."""
    tried: int = 0
    """Frames that started from a count."""
    kept: int = 0
    """Frames whose starting count was kept."""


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
    """Step 1 of the module: the scene of one RGB-D frame, sampled once (near-exactly) for every hand.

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
    from unidex_core.pointcloud._cover import cover_around

    n = scene.n_points
    h, w = scene.depth.shape
    rd = None if robot_depth is None else np.asarray(robot_depth, dtype=np.float32)
    if rd is not None and rd.shape != (h, w):
        raise InputError(f"hand_cloud: robot_depth has shape {rd.shape}, expected {(h, w)}")
    if rd is None:
        return _pad(scene.points[:n], n, return_count)
    wins, bbox, z_robot = _kernels.robot_wins(rd, scene.depth)  # the merge_depth rule, pixel by pixel
    if bbox is None:
        return _pad(scene.points[:n], n, return_count)  # nothing changed: the scene's picks
    kept = ~wins.ravel()[scene.pixels]
    ks, kd = scene.points[kept], scene.d2[kept]
    # the window: the robot's pixels, grown by 5 covering radii at its nearest depth
    r_n = float(np.sqrt(kd[min(n, len(kd)) - 1])) if len(kd) else 0.0
    z_near = max(z_robot - 5 * r_n, 0.05)
    m_px = int(np.ceil(max(scene.K[0, 0], scene.K[1, 1]) * 5 * r_n / z_near)) + 1 if np.isfinite(r_n) else max(h, w)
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
    rank = np.full(len(scene.points), -1, np.int32)  # each pick's place among the kept ones (-1: hidden)
    rank[kept] = np.arange(len(ks), dtype=np.int32)

    # Open points: the robot's, and the scene points still seen (in the window) that the chosen scene picks no
    # longer cover: their nearest pick is hidden, or dropped near the robot (a prefix of the picks that reaches
    # into the exact FPS part covers all its other points within its last pick distance)
    def open_points(n_chosen: int) -> np.ndarray:
        margin = 3.0 * float(np.sqrt(kd[n_chosen - 1])) if n_chosen else 0.0
        return _kernels.open_points(scene.cloud, scene.cloud_pixels, scene.owner, rank, n_chosen, wins,
                                    (v0, v1, u0, u1), robot_pts, margin)

    n_full = int(kept[:n].sum())
    n_least = min(int(kept[:scene.n_cover].sum()), n_full)  # a shorter prefix of the kept picks does not cover
    if n_full == 0 or not 0 < kd[n_full - 1] < np.inf:  # nothing kept, or no radius to cover at (one pick left)
        return _own_cloud(scene, wins, rd, robot_pts, n, return_count)
    warm = hint is not None and hint.picks is not None and 0 < hint.picks < n
    m: int
    if hint is not None and hint.picks is not None and warm:
        hint.tried += 1
        m = hint.picks
    else:  # a first count: the open points covered at the radius of all kept picks among the first N
        r0 = float(np.sqrt(kd[n_full - 1]))
        cand = open_points(n_full)
        m = n - n_full + _cover_count(cand, ks[:n_full], r0)
    for attempt in range(_ROUNDS):
        # The prefix of n - m kept scene picks covers the scene within r; the open points are covered at r,
        # and the rest of the budget (at most 1 - COVER_SHARE of it) goes to exact FPS over them
        n_scene = min(max(n - m, n_least), n_full)
        if n_scene == 0:
            break
        budget = n - n_scene
        r = float(np.sqrt(kd[n_scene - 1]))
        if not 0 < r < np.inf:
            break
        cand = open_points(n_scene)
        idx, m_cover = cover_around(cand, ks[:n_scene], r, budget)
        if idx is not None and (m_cover >= COVER_SHARE * budget or budget <= _aim(m_cover) or n_scene == n_full):
            if hint is not None:
                hint.kept += warm and attempt == 0
                hint.picks = _aim(m_cover) if budget > 0 else None
            out = np.concatenate([ks[:n_scene], np.take(cand, idx, axis=0)])
            return _pad(out, n, return_count)
        if idx is None and n_scene == n_least:
            break  # the robot needs more picks than the scene's exact part leaves
        m = _aim(m_cover)
    if hint is not None:
        hint.picks = None
    return _own_cloud(scene, wins, rd, robot_pts, n, return_count)


def _aim(m_cover: int) -> int:
    """The picks to leave to open points that a cover took ``m_cover`` of: a little more, so that the next cover
    (at the radius of a slightly shorter prefix, or of the next frame) fits and takes most of them."""
    return int(np.ceil(m_cover * 1.03)) + 2


def _cover_count(cand: np.ndarray, fixed: np.ndarray, r: float) -> int:
    """How many samples the greedy cover of ``cand (C, 6)`` at ``r`` takes beside the picks ``fixed (K, 6)``."""
    from unidex_core.pointcloud._cover import cover_around

    return cover_around(cand, fixed, r, None)[1]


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
