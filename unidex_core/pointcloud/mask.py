"""Human-hand masks: which pixels of an RGB-D frame show the human hand (to be removed).

Three ways to get a mask, in the order :func:`human_hand_mask` tries them:

1. a **learned segmenter** passed as a plain function (the hook: ``segmenter(rgb, keypoints_cam, K)
   -> (H, W) bool``, e.g. a wrapper around WiLoR + SAM2; the library ships none because their
   weights cannot be fetched here);
2. a **precomputed mask** the dataset ships (:func:`load_mask_file` reads it with a named rule);
3. a **geometric mask** from the posed hand keypoints (:func:`hand_mask_from_keypoints`): every bone
   is a tapered capsule of finger-like radius, the palm a filled polygon (as wide as the wrist at
   the wrist), both projected with the pinhole model and grown by ``dilate_px``. Optionally gated
   by the measured depth, so that the dilation does not eat background or foreground pixels far
   from the hand.

Conventions: keypoints in the **OpenCV camera frame** (x right, y down, z forward), metres, the 21
unified keypoints of :mod:`unidex_core.sources.keypoints`; ``K`` ``(3, 3)``; ``size = (width, height)``;
pixel centres at integer coordinates. Masks are ``(H, W) bool``, **True on human-hand pixels**
(the convention of ``Frame.mask``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from unidex_core.errors import InputError, UnknownNameError
from unidex_core.sources.keypoints import BONES, NUM_KEYPOINTS

__all__ = [
    "Segmenter",
    "PALM_KEYPOINTS",
    "MASK_RULES",
    "hand_mask_from_keypoints",
    "load_mask_file",
    "human_hand_mask",
]

Segmenter = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""The learned-segmenter hook: ``(rgb (H, W, 3) uint8, keypoints_cam (k, 21, 3) OpenCV camera metres
(NaN rows for absent hands), K (3, 3)) -> (H, W) bool`` (True = human hand)."""

PALM_KEYPOINTS: tuple[int, ...] = (0, 1, 2, 5, 9, 13, 17)
"""Keypoints whose projected convex hull is filled as the palm (wrist, thumb CMC/MCP, four MCPs)."""

WRIST_HALF_WIDTH: float = 0.25
"""The palm polygon also holds two points beside the wrist, ``J0 +- WRIST_HALF_WIDTH * (J5 - J17)``: the wrist
is about as wide as the knuckles, not a point (with the palm rim they give a half-width of about
``0.25 * 62 mm + palm_radius_m`` = 30 mm). Without them the palm narrows to the 15 mm rim around ``J0`` and a
hand seen from the side kept 5-6 % of its pixels (tests/test_hand_mask_honest.py)."""

_NEAR = 1e-3  # metres: capsule ends nearer than this are clipped to it


# --------------------------------------------------------------------------------------------
# Geometric mask
# --------------------------------------------------------------------------------------------
def _check_size(size) -> tuple[int, int]:
    try:
        w, h = (int(s) for s in size)
    except (TypeError, ValueError) as err:
        raise InputError(f"size must be (width, height) in pixels, got {size!r}") from err
    if w <= 0 or h <= 0:
        raise InputError(f"size must be positive (width, height), got {size!r}")
    return w, h


def _check_K(K) -> np.ndarray:
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"K must be a (3, 3) pinhole matrix with fx, fy > 0, got shape {K.shape}")
    return K


def _project(K: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``(N, 3)`` camera points (z > 0) -> ``(N, 2)`` pixel coordinates."""
    return np.stack([K[0, 0] * p[:, 0] / p[:, 2] + K[0, 2], K[1, 1] * p[:, 1] / p[:, 2] + K[1, 2]], axis=1)


def _bbox(lo: np.ndarray, hi: np.ndarray, w: int, h: int) -> tuple[int, int, int, int] | None:
    x0, y0 = max(int(np.ceil(lo[0])), 0), max(int(np.ceil(lo[1])), 0)
    x1, y1 = min(int(np.floor(hi[0])), w - 1), min(int(np.floor(hi[1])), h - 1)
    if x1 < x0 or y1 < y0:
        return None
    return x0, y0, x1, y1


def _depth_ok(depth_win: np.ndarray | None, z_ref: np.ndarray | float, tol: np.ndarray | float):
    """True where the measured depth is unknown or within ``tol`` of ``z_ref``."""
    if depth_win is None:
        return True
    unknown = ~np.isfinite(depth_win) | (depth_win <= 0)
    return unknown | (np.abs(depth_win - z_ref) <= tol)


def _paint_capsule(out, a, b, K, r_m, dil, depth, margin):
    """Tapered capsule between camera points ``a`` and ``b`` (radius ``r_m`` metres + ``dil`` px)."""
    h, w = out.shape
    if a[2] < _NEAR and b[2] < _NEAR:
        return
    if a[2] < _NEAR or b[2] < _NEAR:  # clip the segment to the near plane
        s = (_NEAR - a[2]) / (b[2] - a[2])
        c = a + s * (b - a)
        a, b = (c, b) if a[2] < _NEAR else (a, c)
    f = 0.5 * (K[0, 0] + K[1, 1])
    ends = _project(K, np.stack([a, b]))
    ra, rb = f * r_m / a[2] + dil, f * r_m / b[2] + dil
    rmax = max(ra, rb)
    box = _bbox(ends.min(0) - rmax, ends.max(0) + rmax, w, h)
    if box is None:
        return
    x0, y0, x1, y1 = box
    ys, xs = np.mgrid[y0:y1 + 1, x0:x1 + 1]
    d = ends[1] - ends[0]
    L2 = float(d @ d)
    if L2 > 1e-12:
        t = np.clip(((xs - ends[0, 0]) * d[0] + (ys - ends[0, 1]) * d[1]) / L2, 0.0, 1.0)
    else:
        t = np.zeros(xs.shape)
    dist2 = (xs - ends[0, 0] - t * d[0]) ** 2 + (ys - ends[0, 1] - t * d[1]) ** 2
    inside = dist2 <= (ra + t * (rb - ra)) ** 2
    if depth is not None:
        z_ref = a[2] + t * (b[2] - a[2])
        inside &= _depth_ok(depth[y0:y1 + 1, x0:x1 + 1], z_ref, r_m + margin)
    out[y0:y1 + 1, x0:x1 + 1] |= inside


def _convex_hull(p: np.ndarray) -> np.ndarray:
    """Indices of the 2-D convex hull of ``p (N, 2)``, counter-clockwise (monotone chain)."""
    order = np.lexsort((p[:, 1], p[:, 0]))

    def cross(o, a, b):
        return (p[a, 0] - p[o, 0]) * (p[b, 1] - p[o, 1]) - (p[a, 1] - p[o, 1]) * (p[b, 0] - p[o, 0])

    lower: list[int] = []
    for i in order:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], i) <= 0:
            lower.pop()
        lower.append(int(i))
    upper: list[int] = []
    for i in order[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], i) <= 0:
            upper.pop()
        upper.append(int(i))
    return np.array(lower[:-1] + upper[:-1], dtype=np.int64)


def _paint_polygon(out, pts_cam, K, r_m, dil, depth, margin):
    """Filled convex hull of the projected ``pts_cam (N, 3)`` plus capsules along its edges."""
    h, w = out.shape
    pts_cam = pts_cam[pts_cam[:, 2] >= _NEAR]
    if len(pts_cam) < 3:
        return
    uv = _project(K, pts_cam)
    hull = _convex_hull(uv)
    for i in range(len(hull)):  # the rim, with the palm's thickness and the dilation
        _paint_capsule(out, pts_cam[hull[i]], pts_cam[hull[(i + 1) % len(hull)]], K, r_m, dil, depth, margin)
    if len(hull) < 3:
        return
    poly = uv[hull]
    box = _bbox(poly.min(0), poly.max(0), w, h)
    if box is None:
        return
    x0, y0, x1, y1 = box
    ys, xs = np.mgrid[y0:y1 + 1, x0:x1 + 1]
    inside = np.ones(xs.shape, dtype=bool)
    for i in range(len(poly)):  # counter-clockwise in (x, y): left of every edge
        p, q = poly[i], poly[(i + 1) % len(poly)]
        inside &= (q[0] - p[0]) * (ys - p[1]) - (q[1] - p[1]) * (xs - p[0]) >= 0
    if depth is not None:
        z = pts_cam[:, 2]
        mid, half = 0.5 * (z.min() + z.max()), 0.5 * (z.max() - z.min())
        inside &= _depth_ok(depth[y0:y1 + 1, x0:x1 + 1], mid, half + r_m + margin)
    out[y0:y1 + 1, x0:x1 + 1] |= inside


def hand_mask_from_keypoints(
    keypoints_cam,
    K,
    size: tuple[int, int],
    radius_m: float = 0.011,
    dilate_px: int = 6,
    *,
    palm_radius_m: float = 0.015,
    scene_depth: np.ndarray | None = None,
    depth_margin_m: float = 0.05,
) -> np.ndarray:
    """Geometric mask of one or several posed human hands.

    Args:
        keypoints_cam: ``(21, 3)`` or ``(k, 21, 3)`` keypoints in the OpenCV camera frame, metres
            (unified order). A hand with any non-finite keypoint is skipped (absent hand).
        K: ``(3, 3)`` intrinsics.
        size: ``(width, height)`` of the image.
        radius_m: bone capsule radius in metres (a finger is ~16-22 mm thick).
        dilate_px: extra pixels added around every capsule and the palm (covers keypoint error
            and the fingers' flesh beyond the skeleton).
        palm_radius_m: half-thickness of the palm, grown around the palm polygon's rim.
        scene_depth: optional ``(H, W)`` measured depth in metres (0 / non-finite = unknown). When
            given, a pixel is only masked if its depth is unknown or within
            ``radius + depth_margin_m`` of the skeleton's depth there, so the dilation keeps the
            table behind the fingers and an object in front of them.
        depth_margin_m: tolerance of that depth gate (keypoint depth error + flesh).

    Returns:
        ``(H, W) bool``, True on the human hand. Bones that lie (partly) behind the camera are
        clipped at z = 1 mm; a hand entirely behind the camera paints nothing.
    """
    w, h = _check_size(size)
    K = _check_K(K)
    kp = np.asarray(keypoints_cam, dtype=np.float64)
    if kp.ndim == 2:
        kp = kp[None]
    if kp.ndim != 3 or kp.shape[1:] != (NUM_KEYPOINTS, 3):
        raise InputError(f"keypoints_cam must have shape (21, 3) or (k, 21, 3), got {np.shape(keypoints_cam)}")
    depth = None
    if scene_depth is not None:
        depth = np.asarray(scene_depth)
        if depth.shape != (h, w):
            raise InputError(f"scene_depth has shape {depth.shape}, expected (H, W) = ({h}, {w}) from size")
    out = np.zeros((h, w), dtype=bool)
    for hand in kp:
        if not np.isfinite(hand).all():
            continue
        for p, c in BONES:
            _paint_capsule(out, hand[p], hand[c], K, radius_m, float(dilate_px), depth, depth_margin_m)
        lateral = WRIST_HALF_WIDTH * (hand[5] - hand[17])
        palm = np.vstack([hand[list(PALM_KEYPOINTS)], hand[0] + lateral, hand[0] - lateral])
        _paint_polygon(out, palm, K, palm_radius_m, float(dilate_px), depth, depth_margin_m)
    return out


# --------------------------------------------------------------------------------------------
# Precomputed masks
# --------------------------------------------------------------------------------------------
def _rule_zero_is_hand(a: np.ndarray) -> np.ndarray:
    g = a if a.ndim == 2 else a[..., :3].max(axis=-1)
    return g == 0


def _rule_dark_is_hand(a: np.ndarray) -> np.ndarray:  # lossy (JPEG) masks: mid-grey threshold
    g = a if a.ndim == 2 else a[..., :3].max(axis=-1)
    half = (int(np.iinfo(g.dtype).max) + 1) // 2 if g.dtype.kind in "ui" else 0.5
    return g < half


def _rule_nonzero_is_hand(a: np.ndarray) -> np.ndarray:
    g = a if a.ndim == 2 else a[..., :3].max(axis=-1)
    return g != 0


MASK_RULES: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "zero_is_hand": _rule_zero_is_hand,
    "dark_is_hand": _rule_dark_is_hand,
    "nonzero_is_hand": _rule_nonzero_is_hand,
}
"""How a dataset's mask image encodes the hand -> ``(H, W) bool`` True = remove:

* ``zero_is_hand``: grey (or colour, max over channels) value 0 = hand, anything else kept
  (the official H2O and TACO masks: 0 = hand, 255 = background).
* ``dark_is_hand``: the same with a mid-grey threshold, for lossy (JPEG) masks such as HOT3D's.
* ``nonzero_is_hand``: any non-zero value = hand (binary hand segmentations).

Dataset-specific encodings (e.g. HOI4D's colour palette) belong to that source's reader, which
returns ``Frame.mask`` already as a bool hand mask.
"""


def load_mask_file(path: str | Path, rule: str | Callable[[np.ndarray], np.ndarray] = "zero_is_hand") -> np.ndarray:
    """Read a precomputed mask image and turn it into ``(H, W) bool`` (True = human hand).

    Args:
        path: PNG/JPEG mask file.
        rule: a name from :data:`MASK_RULES` or a function ``(array as stored) -> (H, W) bool``.

    Raises:
        InputError: unreadable file or a rule that does not fit the image.
        UnknownNameError: unknown rule name (lists the valid ones).
    """
    from unidex_core.sources.images import read_gray

    if isinstance(rule, str):
        if rule not in MASK_RULES:
            raise UnknownNameError("mask rule", rule, MASK_RULES)
        fn = MASK_RULES[rule]
    else:
        fn = rule
    a = read_gray(path)
    try:
        m = np.asarray(fn(a), dtype=bool)
    except InputError as err:
        raise InputError(f"{path}: {err}") from err
    if m.shape != a.shape[:2]:
        raise InputError(f"{path}: mask rule returned shape {m.shape}, expected {a.shape[:2]}")
    return m


# --------------------------------------------------------------------------------------------
# One entry point
# --------------------------------------------------------------------------------------------
def human_hand_mask(
    size: tuple[int, int],
    K,
    keypoints_cam=None,
    *,
    precomputed: np.ndarray | None = None,
    segmenter: Segmenter | None = None,
    rgb: np.ndarray | None = None,
    scene_depth: np.ndarray | None = None,
    **geometric,
) -> np.ndarray:
    """The human-hand mask of one frame: segmenter, else precomputed mask, else geometric.

    Args:
        size: ``(width, height)``.
        K: ``(3, 3)`` intrinsics.
        keypoints_cam: ``(k, 21, 3)`` (or ``(21, 3)``) OpenCV camera keypoints; NaN = absent hand.
        precomputed: ``(H, W) bool`` mask the dataset ships (e.g. ``frame.mask()`` or
            :func:`load_mask_file`), True = hand.
        segmenter: the learned-segmenter hook (:data:`Segmenter`); needs ``rgb``.
        rgb: ``(H, W, 3) uint8`` image, for the segmenter.
        scene_depth: depth gate for the geometric mask (see :func:`hand_mask_from_keypoints`).
        **geometric: ``radius_m``, ``dilate_px``, ``palm_radius_m``, ``depth_margin_m``.

    Returns:
        ``(H, W) bool``. All False when no method applies (no keypoints, no mask, no segmenter).
    """
    w, h = _check_size(size)
    kp = None
    if keypoints_cam is not None:
        kp = np.asarray(keypoints_cam, dtype=np.float64)
        if kp.shape[-2:] != (NUM_KEYPOINTS, 3) or kp.ndim not in (2, 3):
            raise InputError(f"keypoints_cam must have shape (21, 3) or (k, 21, 3), got {kp.shape}")
        kp = kp.reshape(-1, NUM_KEYPOINTS, 3)
    if segmenter is not None:
        if rgb is None:
            raise InputError("human_hand_mask: a segmenter needs the rgb image")
        if kp is None:
            kp = np.zeros((0, NUM_KEYPOINTS, 3))
        m = np.asarray(segmenter(np.asarray(rgb), kp, _check_K(K)), dtype=bool)
        where = f"segmenter {getattr(segmenter, '__name__', segmenter)!r}"
    elif precomputed is not None:
        m, where = np.asarray(precomputed, dtype=bool), "precomputed mask"
    elif kp is not None:
        return hand_mask_from_keypoints(kp, K, (w, h), scene_depth=scene_depth, **geometric)
    else:
        return np.zeros((h, w), dtype=bool)
    if m.shape != (h, w):
        raise InputError(f"{where} has shape {m.shape}, expected (H, W) = ({h}, {w})")
    return m
