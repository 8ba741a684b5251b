"""Camera conventions: sources' OpenGL-style cameras to OpenCV, pinhole intrinsics and their resizing.

The library's camera frame is OpenCV's (x right, y down, z forward); pixel centres sit at integer
coordinates.
"""

from __future__ import annotations

import numpy as np

from unidex_core.errors import InputError

__all__ = [
    "CV_FROM_GL",
    "camera_gl_to_cv",
    "camera_cv_to_gl",
    "points_gl_to_cv",
    "intrinsics_matrix",
    "scale_intrinsics",
]

CV_FROM_GL = np.diag([1.0, -1.0, -1.0, 1.0])
"""``T_cv_gl``: OpenGL camera axes (x right, y up, z back) -> OpenCV (x right, y down, z forward).
It is its own inverse."""


def camera_gl_to_cv(T_world_camera_gl) -> np.ndarray:
    """``(..., 4, 4)`` pose of an OpenGL-convention camera -> pose of the OpenCV camera at the same place."""
    return np.asarray(T_world_camera_gl, dtype=np.float64) @ CV_FROM_GL


def camera_cv_to_gl(T_world_camera_cv) -> np.ndarray:
    """``(..., 4, 4)`` pose of an OpenCV camera -> pose of the OpenGL-convention camera."""
    return np.asarray(T_world_camera_cv, dtype=np.float64) @ CV_FROM_GL


def points_gl_to_cv(p_gl) -> np.ndarray:
    """``(..., 3)`` points in an OpenGL camera frame -> the OpenCV frame (y and z negated); also the inverse."""
    return np.asarray(p_gl, dtype=np.float64) * np.array([1.0, -1.0, -1.0])


def intrinsics_matrix(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """``(3, 3)`` pinhole intrinsics."""
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def scale_intrinsics(K, from_size: tuple[int, int], to_size: tuple[int, int]) -> np.ndarray:
    """Intrinsics for an image resized from ``from_size`` to ``to_size`` (both ``(width, height)``).

    Pixel centres sit at integer coordinates (OpenCV), so a resize by ``s`` maps ``u -> (u + 0.5) s - 0.5``:
    ``fx' = s_x fx``, ``cx' = s_x (cx + 0.5) - 0.5`` (same for y). ``K`` may be batched ``(..., 3, 3)``.
    """
    K = np.array(K, dtype=np.float64)
    (w0, h0), (w1, h1) = from_size, to_size
    if min(w0, h0, w1, h1) <= 0:
        raise InputError(f"image sizes must be positive, got {from_size} -> {to_size}")
    sx, sy = w1 / w0, h1 / h0
    K[..., 0, 0] *= sx
    K[..., 0, 1] *= sx
    K[..., 1, 1] *= sy
    K[..., 0, 2] = sx * (K[..., 0, 2] + 0.5) - 0.5
    K[..., 1, 2] = sy * (K[..., 1, 2] + 0.5) - 0.5
    return K
