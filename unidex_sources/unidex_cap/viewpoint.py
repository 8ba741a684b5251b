"""Viewpoint transform to the robot's camera: its pose in the RealSense frame, and RGB-D re-rendered there.

The robot camera file (reader option ``robot_camera``) is JSON: either a bare 4x4 (row-major) pose
``T_RS_robot`` of the robot camera (OpenCV axes) in the RealSense camera frame, or an object
``{"T_RS_camera": 4x4, "K": 3x3 (optional), "width": .., "height": .. (optional)}``; without ``K`` the
RealSense intrinsics and image size are kept. The reader then gives every frame the robot camera as its
camera (``T_world_camera = T_world_RS @ T_RS_robot``), so states, masks and point clouds come out in the
robot camera's frame, and re-renders the RealSense RGB-D into it with :func:`reproject_rgbd`
(a point z-buffer: each RealSense pixel lands on one robot-camera pixel, the nearest wins; pixels nobody
lands on get depth 0, i.e. unknown).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from unidex_core.errors import InputError

__all__ = ["RobotCamera", "load_robot_camera", "reproject_rgbd"]


@dataclass(frozen=True)
class RobotCamera:
    T_RS_camera: np.ndarray
    """``(4, 4)`` the robot camera in the RealSense camera frame."""
    K: np.ndarray | None = None
    size: tuple[int, int] | None = None
    path: str = ""

    def describe(self) -> dict:
        return {"file": self.path, "T_RS_camera": self.T_RS_camera.tolist(),
                "K": None if self.K is None else self.K.tolist(), "image_size": self.size}


def _rigid(T: np.ndarray, where: str) -> np.ndarray:
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise InputError(f"{where}: expected a 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-4 or np.linalg.det(R) <= 0 or not np.allclose(T[3], [0, 0, 0, 1]):
        raise InputError(f"{where}: not a rigid transform (orthonormal rotation with det +1, last row 0 0 0 1)")
    return T


def load_robot_camera(spec) -> RobotCamera:
    """A :class:`RobotCamera` from a JSON file path, a 4x4 array, or a dict of the file's form."""
    path = ""
    if isinstance(spec, RobotCamera):
        return spec
    if isinstance(spec, (str, Path)):
        p = Path(spec)
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except OSError as err:
            raise InputError(f"robot_camera {p}: cannot read ({err.strerror})") from None
        except ValueError as err:
            raise InputError(f"robot_camera {p}: not valid JSON ({err})") from None
        path = str(p)
    else:
        data = spec
    where = f"robot_camera {path or '(value)'}"
    if isinstance(data, dict):
        key = next((k for k in ("T_RS_camera", "T_rs_camera", "T") if k in data), None)
        if key is None:
            raise InputError(f"{where}: no 'T_RS_camera' field (the robot camera's 4x4 pose in the RealSense frame)")
        T = _rigid(np.asarray(data[key], dtype=np.float64), f"{where}: field '{key}'")
        K = None
        if data.get("K") is not None:
            K = np.asarray(data["K"], dtype=np.float64)
            if K.shape != (3, 3):
                raise InputError(f"{where}: field 'K' must be 3x3, got {K.shape}")
        size = None
        if data.get("width") is not None or data.get("height") is not None:
            if K is None:
                raise InputError(f"{where}: 'width'/'height' need 'K'")
            size = (int(data["width"]), int(data["height"]))
        elif K is not None:
            raise InputError(f"{where}: field 'K' needs 'width' and 'height' (the image size it is for)")
        return RobotCamera(T, K, size, path)
    return RobotCamera(_rigid(np.asarray(data, dtype=np.float64), where), None, None, path)


def reproject_rgbd(depth, rgb, K_src, T_dst_src, K_dst, size_dst: tuple[int, int],
                   mask=None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Re-render an RGB-D image from another pinhole camera.

    Args:
        depth: ``(H, W)`` metres (0 = unknown); rgb: ``(H, W, 3) uint8`` or ``None``.
        K_src: ``(3, 3)``; ``T_dst_src``: ``(4, 4)`` source camera in the destination camera frame.
        K_dst: ``(3, 3)`` for ``size_dst`` = (width, height). ``mask``: optional ``(H, W) bool`` carried along.

    Returns:
        depth ``(h, w) float32`` (0 where nothing lands), rgb ``(h, w, 3) uint8`` (0 there), mask or ``None``.
    """
    from unidex_core.geometry import transform_points
    from unidex_core.pointcloud import backproject

    d = np.asarray(depth, dtype=np.float32)
    h0, w0 = d.shape
    w, h = size_dst
    col = np.zeros((h0, w0, 3), np.uint8) if rgb is None else np.asarray(rgb, np.uint8)
    pts = backproject(d, col, K_src, max_depth=None)  # (P, 6) row-major over valid pixels
    if mask is not None:
        m_src = np.asarray(mask, bool)[np.isfinite(d) & (d > 0)]
    p = transform_points(np.asarray(T_dst_src, float), pts[:, :3].astype(np.float64)[None])[0]
    z = p[:, 2]
    ok = z > 1e-6
    u = np.round(K_dst[0, 0] * p[ok, 0] / z[ok] + K_dst[0, 2]).astype(np.int64)
    v = np.round(K_dst[1, 1] * p[ok, 1] / z[ok] + K_dst[1, 2]).astype(np.int64)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    idx = np.flatnonzero(ok)[inside]
    pix = v[inside] * w + u[inside]
    order = np.lexsort((z[idx], pix))  # by pixel, nearest first
    pix, idx = pix[order], idx[order]
    first = np.ones(len(pix), bool)
    first[1:] = pix[1:] != pix[:-1]
    pix, idx = pix[first], idx[first]
    out_d = np.zeros(h * w, np.float32)
    out_d[pix] = z[idx]
    out_c = np.zeros((h * w, 3), np.uint8)
    out_c[pix] = np.round(pts[idx, 3:6] * 255).astype(np.uint8)
    out_m: np.ndarray | None = None
    if mask is not None:
        flat_m = np.zeros(h * w, bool)
        flat_m[pix] = m_src[idx]
        out_m = flat_m.reshape(h, w)
    return out_d.reshape(h, w), out_c.reshape(h, w, 3), out_m
