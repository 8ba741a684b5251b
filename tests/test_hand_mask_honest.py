"""The geometric human-hand mask on a hand whose shape is independent of the mask's model (issue 14).

The mask (``pointcloud/mask.py``) paints projected 2-D capsules of one radius (11 mm + 6 px) along the
bones and a filled polygon for the palm. The hand here is a MANO-like *surface*, ray-cast analytically
in 3-D: one ellipsoid per phalanx (widths 7-12 mm, flattened dorsally-palmarly), knuckle ellipsoids,
a thenar pad, and a trapezoidal palm slab 26 mm thick, 56 mm wide at the wrist and 9 mm beyond the
index and little knuckles. Its depth is composited with a table plane (and a box next to the fingers);
the mask gets the keypoints and that depth (its depth gate), as in conversion.

Measured: the fraction of hand pixels the mask removes (>= 95 %) and of scene pixels it keeps
(>= 98 %) per frame, over three flexions and four orientations, with the table well behind the hand
(a reaching hand) and with a box beside the fingers at the hand's depth. Numbers (640x480, f = 600,
wrist at 0.42 m): removed 99.5-100 %; kept 100 % (table behind), 99.2-99.7 % (box). Before the
mask's palm got the wrist's width, side views lost 4-6 % of the hand (removed 94.5-96.2 %).

With the table 5 cm behind the keypoints (a hand about to touch it) the depth gate cannot tell them
apart and only the capsules' excess width matters: kept 95.0-98.6 %, so that case is bounded at 94 %
(an open point: 98 % there needs a tighter radius/dilation or depth margin, a trade against keypoint
error on real data).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from unidex_core.geometry import make_transform, rotation_from_rpy
from unidex_core.pointcloud import human_hand_mask
from unidex_core.synthetic import human_hand_keypoints

W, H = 640, 480  # a RealSense-like camera, hand at about 0.42 m
K = np.array([[600.0, 0.0, (W - 1) / 2], [0.0, 600.0, (H - 1) / 2], [0.0, 0.0, 1.0]])

# (width, thickness-before-flattening) radius per phalanx, metres: proximal, middle, distal
RADII = {"thumb": (0.012, 0.011, 0.010), "index": (0.0105, 0.0095, 0.0085), "middle": (0.011, 0.0095, 0.0085),
         "ring": (0.0105, 0.009, 0.008), "little": (0.009, 0.008, 0.007)}
CHAINS = {"thumb": (1, 2, 3, 4), "index": (5, 6, 7, 8), "middle": (9, 10, 11, 12), "ring": (13, 14, 15, 16),
          "little": (17, 18, 19, 20)}
FLATTEN = 0.85  # dorsal-palmar / lateral
PALM_HALF_THICKNESS = 0.013
WRIST_HALF_WIDTH = 0.028
KNUCKLE_MARGIN = 0.009  # palm edge beyond the index / little MCP centres

ORIENTATIONS = {  # hand-frame rpy in the camera: back of the hand to the camera, tilted, side-on, edge-on
    "back": (np.pi, 0.0, -np.pi / 2),
    "tilted": (np.pi, 0.4, -np.pi / 2 + 0.5),
    "side": (np.pi - 0.6, 0.0, -2.0),
    "edge": (np.pi / 2 + 0.2, 0.2, -1.8),
}
FLEX = (0.15, 0.6, 1.0)
WRIST_AT = (0.0, 0.05, 0.42)


class _Rays:
    """Camera rays (z = 1, so the ray parameter is the depth) of the pixels inside ``box``."""

    def __init__(self, box):
        x0, y0, x1, y1 = box
        v, u = np.mgrid[y0:y1, x0:x1]
        self.index = (v.ravel(), u.ravel())
        self.d = np.stack([(u.ravel() - K[0, 2]) / K[0, 0], (v.ravel() - K[1, 2]) / K[1, 1],
                           np.ones(u.size)], 1)

    def ellipsoid(self, c, R, s):
        """First hit of the ellipsoid ``{c + R (s * e) : |e| = 1}``."""
        o = (-np.asarray(c)) @ R / s
        d = (self.d @ R) / s
        a, b, cc = (d * d).sum(1), 2 * (d @ o), o @ o - 1
        disc = b * b - 4 * a * cc
        t = np.full(len(d), np.inf)
        ok = disc >= 0
        t0 = (-b[ok] - np.sqrt(disc[ok])) / (2 * a[ok])
        t[ok] = np.where(t0 > 0, t0, np.inf)
        return t

    def convex(self, normals, offsets):
        """First hit of the convex polyhedron ``{p : n_i . p <= d_i}`` (camera at the origin, outside)."""
        nd = self.d @ np.asarray(normals).T
        with np.errstate(divide="ignore", invalid="ignore"):
            tt = np.asarray(offsets)[None] / nd
        enter = np.where(nd < 0, tt, -np.inf).max(1)
        leave = np.where(nd > 0, tt, np.inf).min(1)
        return np.where((enter <= leave) & (enter > 0), enter, np.inf)


def _frame(a, b, back):
    """Rotation with x along ``a -> b``, z toward ``back`` (the back of the hand); and the length."""
    x = b - a
    L = np.linalg.norm(x)
    x = x / L
    y = np.cross(back, x)
    y /= np.linalg.norm(y)
    return np.stack([x, y, np.cross(x, y)], 1), L


def render_hand(rays, kp, back) -> np.ndarray:
    """Depth of the hand surface along ``rays`` (inf where the ray misses the hand)."""
    t = np.full(len(rays.d), np.inf)
    for name, ch in CHAINS.items():
        for k in range(3):
            a, b = kp[ch[k]], kp[ch[k + 1]]
            R, L = _frame(a, b, back)
            r = RADII[name][k]
            if k < 2:
                c, half = (a + b) / 2, L / 2 + 0.6 * r
            else:  # the skin ends at the tip keypoint (a fingertip vertex in MANO)
                c, half = (a + b) / 2 - 0.25 * r * R[:, 0], L / 2 + 0.25 * r
            t = np.minimum(t, rays.ellipsoid(c, R, np.array([half, r, FLATTEN * r])))
            # the knuckle at the segment's base, as wide as the segment
            t = np.minimum(t, rays.ellipsoid(a, R, np.array([0.8 * r, r, FLATTEN * r])))
    R, L = _frame(kp[0], kp[2], back)  # thenar pad, wrist -> thumb MCP
    t = np.minimum(t, rays.ellipsoid((kp[0] + kp[2]) / 2, R, np.array([L / 2, 0.015, 0.012])))
    # palm: a trapezoidal slab between the wrist line and the knuckle line
    mcp = kp[[5, 9, 13, 17]]
    x = mcp.mean(0) - kp[0]
    x /= np.linalg.norm(x)
    y = mcp[0] - mcp[3]
    y -= (y @ x) * x
    y /= np.linalg.norm(y)
    z = np.cross(x, y)
    Rp = np.stack([x, y, z], 1)
    loc = (mcp - kp[0]) @ Rp
    poly = np.array([[0.0, -WRIST_HALF_WIDTH], [loc[3, 0], loc[3, 1] - KNUCKLE_MARGIN],
                     [loc[0, 0], loc[0, 1] + KNUCKLE_MARGIN], [0.0, WRIST_HALF_WIDTH]])
    normals, offsets = [], []
    centre = poly.mean(0)
    for i in range(4):
        p, q = poly[i], poly[(i + 1) % 4]
        n2 = np.array([q[1] - p[1], p[0] - q[0]])
        n2 = -n2 if n2 @ (centre - p) > 0 else n2
        n = Rp @ np.r_[n2 / np.linalg.norm(n2), 0.0]
        normals.append(n)
        offsets.append(n @ (kp[0] + Rp @ np.r_[p, 0.0]))
    for s in (1.0, -1.0):
        normals.append(s * z)
        offsets.append(s * z @ kp[0] + PALM_HALF_THICKNESS)
    return np.minimum(t, rays.convex(normals, offsets))


def render_scene(rays, table_z, box) -> np.ndarray:
    t = np.full(len(rays.d), float(table_z))  # the table, facing the camera
    if box is not None:
        lo, hi = np.asarray(box[0]), np.asarray(box[1])
        t = np.minimum(t, rays.convex(np.vstack([np.eye(3), -np.eye(3)]), np.r_[hi, -lo]))
    return t


@lru_cache(maxsize=4)
def _full_scene(table_z, box):
    return render_scene(_Rays((0, 0, W, H)), table_z, box).reshape(H, W)


def measure(flex, orientation, table_z, box=None):
    """``(hand pixels, fraction of them removed, fraction of scene pixels kept)`` of one frame."""
    T = make_transform(rotation_from_rpy(ORIENTATIONS[orientation]), WRIST_AT)
    kp = human_hand_keypoints(T, flex, "right")  # camera frame (OpenCV): the camera is the world here
    uv = kp[:, :2] / kp[:, 2:] * K[[0, 1], [0, 1]] + K[:2, 2]
    lo, hi = np.floor(uv.min(0) - 90).astype(int), np.ceil(uv.max(0) + 90).astype(int)
    box_px = (max(lo[0], 0), max(lo[1], 0), min(hi[0], W), min(hi[1], H))
    rays = _Rays(box_px)  # the hand lies inside this window; outside it only the scene is seen
    hand_t = render_hand(rays, kp, T[:3, 2])
    scene_t = render_scene(rays, table_z, box)
    hand = np.zeros((H, W), bool)
    depth = np.full((H, W), table_z, np.float32)
    hand[rays.index] = hand_t < scene_t
    depth[rays.index] = np.minimum(hand_t, scene_t)
    if box is not None:  # the box may reach outside the window: the scene of the full image
        depth = np.where(hand, depth, _full_scene(table_z, box)).astype(np.float32)
    assert 0.02 < hand.mean() < 0.2, "the hand should fill a good part of the picture"
    mask = human_hand_mask((W, H), K, kp[None], scene_depth=depth)
    removed = (mask & hand).sum() / hand.sum()
    kept = (~mask & ~hand).sum() / (~hand).sum()
    return int(hand.sum()), float(removed), float(kept)


CASES = [pytest.param(f, o, id=f"flex{f}-{o}") for f in FLEX for o in ORIENTATIONS]
OBJECT = ((-0.035, -0.09, 0.44), (0.035, -0.03, 0.50))  # a box beside the fingers, at the hand's depth


@pytest.mark.parametrize(("flex", "orientation"), CASES)
def test_mask_removes_an_independent_hand_and_keeps_the_scene(flex, orientation, record_property):
    n, removed, kept = measure(flex, orientation, table_z=0.60)
    record_property("removed", removed)
    record_property("kept", kept)
    assert removed >= 0.95, f"{n} hand pixels, {removed:.2%} removed"
    assert kept >= 0.98, f"scene kept {kept:.2%}"


@pytest.mark.parametrize(("flex", "orientation"), CASES)
def test_mask_next_to_an_object(flex, orientation):
    n, removed, kept = measure(flex, orientation, table_z=0.60, box=OBJECT)
    assert removed >= 0.95, f"{n} hand pixels, {removed:.2%} removed"
    assert kept >= 0.98, f"scene kept {kept:.2%}"


@pytest.mark.parametrize(("flex", "orientation"), CASES)
def test_mask_with_the_table_just_behind_the_hand(flex, orientation):
    """Table 5 cm behind the keypoints (3.7 cm behind the palm): the depth gate (radius + 5 cm) passes it,
    so the capsules' excess width (11 mm + 6 px against 7-12 mm fingers) is what the scene loses.
    Measured: removed 99.5-100 %, kept 95.0-98.6 % (the lowest: the open hand seen from the back)."""
    n, removed, kept = measure(flex, orientation, table_z=0.47)
    assert removed >= 0.95, f"{n} hand pixels, {removed:.2%} removed"
    assert kept >= 0.94, f"scene kept {kept:.2%}"
