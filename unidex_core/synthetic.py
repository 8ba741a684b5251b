"""A synthetic egocentric hand-object recording (no data files, no network): the demo's input.

A head-mounted RGB-D camera looks down at a table with a red (cocoa) box; a right hand (and
optionally a left one) reaches for the box and closes its fingers. Everything is rendered analytically (ray casting
for the table and box, a z-buffered splat of capsule surfaces for the hand), so the 21 keypoints,
the human-hand mask, RGB and depth are exactly consistent. Source plugins turn this into their own
on-disk layout (``SourceSpec.synthetic``), so the demo runs the real reader.

World frame: z up, table top at z = 0, metres. Camera: OpenCV convention.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from unidex_core.faas import SIDE_ORDER
from unidex_core.geometry import make_transform, rotation_from_rpy, transform_points

__all__ = ["SyntheticRecording", "make_recording", "human_hand_keypoints", "look_at"]

# finger bases in the hand frame (x along the fingers, y toward the thumb for a right hand, z out of the back)
_BASES = {"index": (0.090, 0.025, 0.0), "middle": (0.095, 0.003, 0.0), "ring": (0.088, -0.018, 0.0),
          "little": (0.080, -0.036, 0.0)}
_LENGTHS = {"index": (0.042, 0.025, 0.020), "middle": (0.046, 0.028, 0.021), "ring": (0.043, 0.026, 0.020),
            "little": (0.034, 0.020, 0.018)}
_THUMB = ((0.025, 0.022, -0.012), (0.040, 0.032, 0.028))


@dataclass
class SyntheticRecording:
    """Arrays of one synthetic recording (``T`` frames, images ``(H, W)``)."""

    rgb: np.ndarray  # (T, H, W, 3) uint8
    depth: np.ndarray  # (T, H, W) float32 metres, 0 = no return
    hand_mask: np.ndarray  # (T, H, W) bool, True on human-hand pixels
    K: np.ndarray  # (3, 3)
    T_world_camera: np.ndarray  # (T, 4, 4)
    keypoints: dict[str, np.ndarray]  # side -> (T, 21, 3) world metres (NaN where absent)
    T_world_hand: dict[str, np.ndarray]  # side -> (T, 4, 4)
    fps: float
    language: str
    box_center: np.ndarray  # (3,) world
    box_size: np.ndarray  # (3,)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``T_world_camera`` of an OpenCV camera at ``eye`` looking at ``target``."""
    # geometry.frame_from_directions(eye, target - eye, -up, axes="zy") gives the same values, but flips the sign of
    # exact zeros (its third axis is -c): the demo's first camera pose file and meta/stats.json would change
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_transform(np.stack([x, y, z], axis=1), eye)


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def human_hand_keypoints(T_world_hand: np.ndarray, flex: float, side: str = "right") -> np.ndarray:
    """``(21, 3)`` keypoints (unified order) of a simple human hand with all fingers flexed by ``flex`` rad/joint."""
    mirror = np.diag([1.0, 1.0 if side == "right" else -1.0, 1.0])
    pts = np.zeros((21, 3))
    # thumb: CMC, MCP, IP, TIP along a direction rotating toward the palm with flex
    d = np.array([0.62, 0.74, -0.26])
    d /= np.linalg.norm(d)
    R_t = rotation_from_rpy([0.0, 0.0, -0.9 * flex]) @ rotation_from_rpy([-0.6 * flex, 0.0, 0.0])
    p = np.asarray(_THUMB[0], float)
    pts[1] = p
    for k, L in enumerate((0.038, 0.032, 0.028)):
        bend = _rot_y(0.5 * flex * (k + 1) / 3)
        p = p + L * (R_t @ bend @ d)
        pts[2 + k] = p
    for fi, finger in enumerate(("index", "middle", "ring", "little")):
        base = np.asarray(_BASES[finger], float)
        spread = {"index": 0.08, "middle": 0.0, "ring": -0.07, "little": -0.14}[finger] * (1 - flex)
        R = rotation_from_rpy([0.0, 0.0, spread])
        p, ang = base, 0.0
        pts[5 + 4 * fi] = p
        for k, L in enumerate(_LENGTHS[finger]):
            ang += flex * (1.0, 1.1, 0.8)[k]
            p = p + L * (R @ _rot_y(ang) @ np.array([1.0, 0.0, 0.0]))
            pts[6 + 4 * fi + k] = p
    pts = pts @ mirror.T
    return transform_points(T_world_hand, pts[None])[0]


def _raycast_scene(K, T_world_camera, size, box_c, box_s):
    w, h = size
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    rays_c = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1)  # z = 1
    R, o = T_world_camera[:3, :3], T_world_camera[:3, 3]
    d = rays_c @ R.T  # world directions, scaled so camera-z = 1 -> t is the camera depth
    depth = np.full((h, w), np.inf)
    color = np.zeros((h, w, 3))
    # table z = 0 (within |x| < 0.6, -0.3 < y < 0.7)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -o[2] / d[..., 2]
    hit = t > 0
    p = o + t[..., None] * d
    hit &= (np.abs(p[..., 0]) < 0.6) & (p[..., 1] > -0.3) & (p[..., 1] < 0.7)
    depth[hit] = t[hit]
    checker = ((np.floor(p[..., 0] / 0.05) + np.floor(p[..., 1] / 0.05)) % 2)[..., None]
    color[hit] = (np.array([0.55, 0.42, 0.30]) + 0.08 * checker)[hit]
    # box (axis-aligned slab test)
    lo, hi = box_c - box_s / 2, box_c + box_s / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - o) / d, (hi - o) / d
    tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
    hitb = (tmax >= tmin) & (tmin > 0) & (tmin < depth)
    depth[hitb] = tmin[hitb]
    pb = o + tmin[..., None] * d
    top = np.abs(pb[..., 2] - hi[2]) < 1e-4
    color[hitb] = np.where(top[hitb][:, None], [0.85, 0.2, 0.15], [0.65, 0.12, 0.1])
    return depth, color


def _splat_hand(kp_c, K, size, radius=0.009, samples=10):
    """Depth (H, W) of the hand's capsule surfaces (inf where empty), camera-frame keypoints ``(21, 3)``."""
    from unidex_core.sources.keypoints import BONES

    w, h = size
    rng = np.random.default_rng(0)
    dirs = rng.normal(size=(48, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    pts = []
    for a, b in list(BONES) + [(5, 9), (9, 13), (13, 17), (0, 17), (2, 5)]:
        for s in np.linspace(0, 1, samples):
            c = kp_c[a] * (1 - s) + kp_c[b] * s
            pts.append(c + radius * dirs)
    P = np.concatenate(pts)
    P = P[P[:, 2] > 0.05]
    uv = P[:, :2] / P[:, 2:3] * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    depth = np.full(h * w, np.inf)
    r = max(1, int(np.ceil(radius * K[0, 0] / max(np.median(P[:, 2]), 0.1) * 0.6)))
    for du in range(-r, r + 1):
        for dv in range(-r, r + 1):
            ui = np.round(uv[:, 0]).astype(int) + du
            vi = np.round(uv[:, 1]).astype(int) + dv
            ok = (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)
            np.minimum.at(depth, vi[ok] * w + ui[ok], P[ok, 2])
    return depth.reshape(h, w)


def make_recording(frames: int = 30, size: tuple[int, int] = (320, 240), fps: float = 15.0,
                   two_hands: bool = False, seed: int = 0) -> SyntheticRecording:
    """Render a synthetic reach-and-grasp recording (deterministic for a given ``seed``)."""
    rng = np.random.default_rng(seed)
    w, h = size
    f = 0.9 * w
    K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]])
    # a red cocoa box on the table (H2O's action classes have "grab cocoa", so the demo's label is exact)
    box_c = np.array([0.02, 0.25, 0.04]) + rng.normal(scale=0.005, size=3) * [1, 1, 0]
    box_s = np.array([0.07, 0.07, 0.08])
    sides = SIDE_ORDER if two_hands else ("right",)
    rgb = np.zeros((frames, h, w, 3), np.uint8)
    depth = np.zeros((frames, h, w), np.float32)
    mask = np.zeros((frames, h, w), bool)
    T_world_camera = np.zeros((frames, 4, 4))
    kps: dict[str, np.ndarray] = {s: np.full((frames, 21, 3), np.nan) for s in SIDE_ORDER}
    T_world_hand: dict[str, np.ndarray] = {s: np.full((frames, 4, 4), np.nan) for s in SIDE_ORDER}
    for t in range(frames):
        a = t / max(1, frames - 1)
        eye = np.array([0.0, -0.25, 0.50]) + 0.01 * np.array([np.sin(3 * a), 0.0, np.cos(2 * a) - 1])
        T_world_camera[t] = look_at(eye, [0.0, 0.25, 0.0])
        scene_d, scene_c = _raycast_scene(K, T_world_camera[t], size, box_c, box_s)
        hand_d = np.full((h, w), np.inf)
        for side in sides:
            sgn = 1.0 if side == "right" else -1.0
            reach = min(1.0, a / 0.6)
            grasp = max(0.0, (a - 0.55) / 0.45)
            start = np.array([0.18 * sgn, 0.02, 0.16])
            goal = box_c + np.array([0.075 * sgn, -0.02, 0.02])
            pos = start + (goal - start) * (3 * reach**2 - 2 * reach**3)
            # hand frame: fingers (x) toward the box's side, palm (-z) facing it
            R = rotation_from_rpy([sgn * 1.5, 0.0, np.pi / 2 + sgn * np.pi / 2 * 0.95]) if side == "right" else \
                rotation_from_rpy([sgn * 1.5, 0.0, np.pi / 2 + sgn * np.pi / 2 * 0.95])
            T = make_transform(R, pos)
            T_world_hand[side][t] = T
            kps[side][t] = human_hand_keypoints(T, 0.15 + 0.95 * grasp, side)
            kp_c = transform_points(np.linalg.inv(T_world_camera[t]), kps[side][t][None])[0]
            hand_d = np.minimum(hand_d, _splat_hand(kp_c, K, size))
        hm = hand_d < scene_d
        d = np.where(hm, hand_d, scene_d)
        c = np.where(hm[..., None], [0.87, 0.67, 0.55], scene_c)
        noise = rng.normal(scale=0.01, size=c.shape)
        rgb[t] = np.clip((c + noise) * 255, 0, 255).astype(np.uint8)
        depth[t] = np.where(np.isfinite(d), d, 0.0).astype(np.float32)
        mask[t] = hm
    return SyntheticRecording(rgb, depth, mask, K, T_world_camera, kps, T_world_hand, fps, "grab cocoa", box_c, box_s)
