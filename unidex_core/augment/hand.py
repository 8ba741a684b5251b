"""The robot hand of a stored episode, re-posed from its FAAS state: fingertips, its own cloud points, re-rendering.

The state holds per side the canonical wrist ``T_camera_wrist`` and the joint slots (docs/faas.md). It is decoded
with :func:`unidex_core.faas.decode`, the hand's base is ``T_camera_base = T_camera_wrist @ inv(T_base_wrist)``
(:func:`unidex_core.pipeline.episode.wrist_link_in_base`, the inverse of what conversion stored) and the links
come from the numpy forward kinematics (:func:`unidex_core.kinematics.numpy_fk.link_poses_numpy`), as
``convert`` poses them (:func:`unidex_core.pipeline.alignment.robot_meshes_in_camera`).

- :func:`hand_point_mask`: which cloud points lie on the posed hand's surface (distance to dense, area-uniform
  surface samples, :func:`unidex_core.kinematics.meshes.sample_surface`), i.e. the hand found by geometry, not
  by colour;
- :func:`render_hand`: the posed hand through ``convert``'s renderer (:func:`unidex_core.pointcloud.render_depth`
  z-buffer, :func:`unidex_core.pointcloud.backproject`, robot colour :data:`~unidex_core.pointcloud.merge.ROBOT_COLOR`)
  with a virtual pinhole camera at the cloud's camera centre fitted to the hand (the dataset stores no
  intrinsics; what is visible from the camera centre does not depend on them, only the pixel density does).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from unidex_core import faas
from unidex_core.specs import HandSpec

__all__ = ["PosedHand", "pose_hands", "hand_point_mask", "render_hand", "VirtualView"]

SURFACE_PITCH_M = 0.0015
"""Spacing of the surface samples the hand-point test measures distances to (about 1 mm error)."""
MAX_SURFACE_SAMPLES = 60_000


@dataclass
class PosedHand:
    """One side of an episode's robot hand, ``T`` frames.

    Attributes:
        valid: ``(T,)`` bool, the side is present (its wrist dims are in the FAAS mask).
        q: ``(T, n)`` joints in URDF order (mimic joints re-derived).
        T_camera_base: ``(T, 4, 4)`` the hand's root link in the camera frame (identity where not valid).
        link_poses: link -> ``(T, 4, 4)`` ``T_base_link``.
    """

    side: str
    valid: np.ndarray
    q: np.ndarray
    T_camera_base: np.ndarray
    link_poses: dict[str, np.ndarray]

    def links_in_camera(self, t: int, T_camera_base: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """link -> ``(4, 4)`` ``T_camera_link`` at frame ``t`` (optionally with another base pose)."""
        T = self.T_camera_base[t] if T_camera_base is None else T_camera_base
        return {k: T @ v[t] for k, v in self.link_poses.items()}

    def fingertips_camera(self, spec: HandSpec, T_camera_base: np.ndarray | None = None) -> np.ndarray:
        """``(T, F, 3)`` fingertip link origins in the camera frame (``T_camera_base`` ``(T, 4, 4)`` to override)."""
        Tb = self.T_camera_base if T_camera_base is None else T_camera_base
        tips = np.stack([self.link_poses[lk][:, :3, 3] for lk in spec.side(self.side).fingertip_links], axis=1)
        return np.einsum("tij,tfj->tfi", Tb[:, :3, :3], tips) + Tb[:, None, :3, 3]


def pose_hands(spec: HandSpec, state: np.ndarray, mask: np.ndarray) -> dict[str, PosedHand]:
    """The sides of ``spec`` present in at least one frame of ``state`` ``(T, 82)`` / ``mask`` ``(T, 82)``."""
    from unidex_core.kinematics.numpy_fk import link_poses_numpy
    from unidex_core.kinematics.posed import base_from_state

    state = np.asarray(state, dtype=np.float64)
    mask = np.asarray(mask, dtype=bool)
    n = len(state)
    out: dict[str, PosedHand] = {}
    for side in faas.SIDE_ORDER:
        if side not in spec.sides:
            continue
        valid = mask[:, faas.WRIST[side].start].copy()
        if not valid.any():
            continue
        q, T_camera_base = base_from_state(spec, state, side)
        T_camera_base = np.where(valid[:, None, None], T_camera_base, np.eye(4))
        info = spec.urdf_info(side)
        poses = link_poses_numpy(info, {name: q[:, k] for k, name in enumerate(info.actuated_joints)}, n)
        out[side] = PosedHand(side, valid, q, T_camera_base, poses)
    return out


def _surface_samples(spec: HandSpec, side: str, links_cam: dict[str, np.ndarray]) -> np.ndarray:
    from unidex_core.kinematics.meshes import hand_geometry, sample_surface

    area = float(hand_geometry(spec, side).face_area.sum())
    n = int(np.clip(np.ceil(area / SURFACE_PITCH_M ** 2), 1000, MAX_SURFACE_SAMPLES))
    return sample_surface(spec, side, links_cam, n, seed=0)


def hand_point_mask(spec: HandSpec, hands: dict[str, PosedHand], t: int, xyz: np.ndarray, tolerance: float,
                    T_camera_base: dict[str, np.ndarray] | None = None) -> np.ndarray:
    """``(N,)`` bool: the points ``xyz`` ``(N, 3)`` (camera frame) within ``tolerance`` m of a present hand's surface.

    ``T_camera_base``: side -> ``(4, 4)`` to pose the hand elsewhere than the stored state (frame ``t``).
    """
    from scipy.spatial import cKDTree

    xyz = np.asarray(xyz, dtype=np.float64)
    out = np.zeros(len(xyz), dtype=bool)
    for side, h in hands.items():
        if not h.valid[t]:
            continue
        base = None if T_camera_base is None else T_camera_base[side]
        surf = _surface_samples(spec, side, h.links_in_camera(t, base))
        lo, hi = surf.min(0) - tolerance, surf.max(0) + tolerance
        near = np.flatnonzero(((xyz >= lo) & (xyz <= hi)).all(axis=1))
        if not len(near):
            continue
        d, _ = cKDTree(surf).query(xyz[near], distance_upper_bound=tolerance)
        out[near[np.isfinite(d)]] = True
    return out


@dataclass
class VirtualView:
    """A pinhole camera at the camera centre (OpenCV frame) and a z-buffer of the hand seen through it.

    Attributes:
        K: ``(3, 3)``; size: ``(width, height)``; depth: ``(H, W) float32`` robot depth (inf = none).
    """

    K: np.ndarray
    size: tuple[int, int]
    depth: np.ndarray

    def pixels(self, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(P, 3)`` camera points -> nearest pixel ``(u (P,), v (P,))`` int64 and ``in_front (P,)`` bool."""
        z = xyz[:, 2]
        ok = z > 1e-6
        zs = np.where(ok, z, 1.0)
        u = np.rint(self.K[0, 0] * xyz[:, 0] / zs + self.K[0, 2]).astype(np.int64)
        v = np.rint(self.K[1, 1] * xyz[:, 1] / zs + self.K[1, 2]).astype(np.int64)
        return u, v, ok

    def project(self, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(P, 3)`` camera points -> ``(flat pixel index (P,), inside (P,) bool)`` (nearest pixel)."""
        w, h = self.size
        u, v, ok = self.pixels(xyz)
        ok &= (u >= 0) & (u < w) & (v >= 0) & (v < h)
        return np.where(ok, v * w + u, 0), ok

    def splat_nearest(self, xyz: np.ndarray, radius_px: int) -> np.ndarray:
        """``(H*W,)`` the nearest depth of points ``xyz`` ``(P, 3)`` drawn as squares of ``2 radius_px + 1`` pixels."""
        w, h = self.size
        buf = np.full(w * h, np.inf)
        u, v, ok = self.pixels(xyz)
        z = xyz[:, 2]
        for du in range(-radius_px, radius_px + 1):
            for dv in range(-radius_px, radius_px + 1):
                uu, vv = u + du, v + dv
                inside = ok & (uu >= 0) & (uu < w) & (vv >= 0) & (vv < h)
                np.minimum.at(buf, vv[inside] * w + uu[inside], z[inside])
        return buf


def _fit_view(vertices: np.ndarray, pitch: float, max_pixels: int) -> tuple[np.ndarray, tuple[int, int]] | None:
    """``K`` and ``(w, h)`` of a camera whose image just covers ``vertices`` ``(V, 3)`` at ``pitch`` m per pixel."""
    front = vertices[vertices[:, 2] > 1e-3]
    if not len(front):
        return None
    uv = front[:, :2] / front[:, 2:3]
    lo, hi = uv.min(0), uv.max(0)
    f = float(front[:, 2].min()) / pitch
    span = np.maximum(hi - lo, 1e-6)
    if span[0] * span[1] * f * f > max_pixels:
        f = float(np.sqrt(max_pixels / (span[0] * span[1])))
    w, h = (int(np.ceil(s * f)) + 3 for s in span)
    K = np.array([[f, 0.0, 1.0 - lo[0] * f], [0.0, f, 1.0 - lo[1] * f], [0.0, 0.0, 1.0]])
    return K, (w, h)


def render_hand(spec: HandSpec, robot: dict[str, dict[str, np.ndarray]], *, pitch: float = 0.0015,
                max_pixels: int = 400_000, max_depth: float | None = None) -> tuple[np.ndarray, VirtualView | None]:
    """The hand's visible surface as ``convert`` renders it into a cloud.

    Args:
        robot: side -> ``{"q": (n,), "T_camera_base": (4, 4)}`` (the input of
            :func:`~unidex_core.pipeline.alignment.robot_meshes_in_camera`).
        pitch: pixel footprint at the hand's nearest depth, metres.
        max_depth: drop rendered depth above it (the conversion's ``max_depth``), ``None`` for none.

    Returns:
        ``(points (P, 6) float32`` camera xyz + rgb of :data:`~unidex_core.pointcloud.merge.ROBOT_COLOR`, the
        :class:`VirtualView` (``None`` when nothing is in front of the camera)).
    """
    from unidex_core.pipeline.alignment import robot_meshes_in_camera
    from unidex_core.pointcloud import backproject, concat_meshes, render_depth
    from unidex_core.pointcloud.merge import ROBOT_COLOR

    meshes = [m for m in robot_meshes_in_camera(spec, robot) if len(m[1])]
    if not meshes:
        return np.zeros((0, 6), np.float32), None
    V, F = concat_meshes(meshes)
    fit = _fit_view(V, pitch, max_pixels)
    if fit is None:
        return np.zeros((0, 6), np.float32), None
    K, (w, h) = fit
    depth = render_depth(V, F, K, (w, h))
    rgb = np.empty((h, w, 3), np.uint8)
    rgb[:] = np.asarray(ROBOT_COLOR, np.uint8)
    pts = backproject(np.where(np.isfinite(depth), depth, 0.0), rgb, K, max_depth)
    return pts, VirtualView(K, (w, h), depth)
