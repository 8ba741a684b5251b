"""Render a posed robot-hand surface into a camera as a depth z-buffer (numpy, no GPU, no window).

:func:`render_depth` projects the vertices with the pinhole model and hands the triangles to the
scanline rasteriser :func:`unidex_core.raster.rasterize` with the key ``1/z``, which keeps the nearest
surface per pixel. ``1/z`` is affine in screen space over a planar triangle, so the depth is exact for
planes, not an approximation, and occlusion is per-pixel correct. Pixels on an edge shared by two
triangles are covered by both (no cracks). About 4 ms (15 ms on a busy machine) for the 5,260-triangle
Shadow hand covering ~20k pixels at 640x480 (``benchmarks/pointcloud.py``).

Conventions: vertices in the **OpenCV camera frame** (x right, y down, z forward), metres;
``K`` ``(3, 3)``; ``size = (width, height)``; pixel centres at integer coordinates, so pixel
``(u, v)`` samples the ray through ``((u - cx) / fx, (v - cy) / fy, 1)``. The output is
``(H, W) float32`` metres along the optical axis (z, as a depth camera reports), ``inf`` where no
triangle covers the pixel. Triangles with a vertex nearer than ``near`` are dropped (not clipped):
a hand mesh is always well in front of an egocentric camera.

Posed hand meshes come from :func:`unidex_core.kinematics.meshes.posed_vertices` (give it link
poses in the camera frame, ``T_camera_link``); several hands are rendered together by
concatenating them with :func:`concat_meshes`.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from unidex_core.errors import InputError
from unidex_core.raster import rasterize

__all__ = ["render_depth", "concat_meshes"]


def concat_meshes(meshes: Iterable[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Join ``[(vertices (V_i, 3), faces (F_i, 3)), ...]`` into one ``(V, 3), (F, 3)`` mesh."""
    verts, faces, off = [], [], 0
    for v, f in meshes:
        v = np.asarray(v, dtype=np.float64).reshape(-1, 3)
        f = np.asarray(f, dtype=np.int64).reshape(-1, 3)
        verts.append(v)
        faces.append(f + off)
        off += len(v)
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(verts), np.concatenate(faces)


def render_depth(
    vertices,
    faces,
    K,
    size: tuple[int, int],
    *,
    near: float = 1e-3,
    max_candidates: int = 2_000_000,
) -> np.ndarray:
    """Depth z-buffer of a triangle mesh seen by a pinhole camera.

    Args:
        vertices: ``(V, 3)`` in the OpenCV camera frame, metres.
        faces: ``(F, 3)`` vertex indices (any winding; no back-face culling).
        K: ``(3, 3)`` intrinsics.
        size: ``(width, height)``.
        near: triangles with any vertex at ``z < near`` metres are skipped.
        max_candidates: pixel tests per batch (memory bound: ~100 bytes each).

    Returns:
        ``(H, W) float32`` depth in metres (z), ``inf`` where empty.
    """
    try:
        w, h = (int(s) for s in size)
    except (TypeError, ValueError) as err:
        raise InputError(f"render_depth: size must be (width, height), got {size!r}") from err
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces)
    K = np.asarray(K, dtype=np.float64)
    if V.ndim != 2 or V.shape[1] != 3:
        raise InputError(f"render_depth: vertices must have shape (V, 3), got {V.shape}")
    if F.ndim != 2 or F.shape[1] != 3 or (F.size and (F.min() < 0 or F.max() >= len(V))):
        raise InputError(f"render_depth: faces must be (F, 3) indices into {len(V)} vertices, got shape {F.shape}")
    if K.shape != (3, 3):
        raise InputError(f"render_depth: K must have shape (3, 3), got {K.shape}")
    F = F.astype(np.int64)
    from unidex_core.pointcloud.fps import numba_available

    compiled = numba_available()
    if compiled:  # the same arithmetic, compiled
        from unidex_core.pointcloud import _kernels

        u, v, iz = _kernels.project_faces(V, F, K, near)
    else:
        z = V[:, 2]
        tri = F[(z[F] >= near).all(axis=1)] if len(F) else F
        zi = z[tri]  # (F, 3)
        u = K[0, 0] * V[tri, 0] / zi + K[0, 2]
        v = K[1, 1] * V[tri, 1] / zi + K[1, 2]
        iz = 1.0 / zi
    # the key 1/z is affine in screen space over a planar triangle; the largest is the nearest surface
    izbuf, _ = rasterize(u, v, iz, (w, h), background=0.0, max_candidates=max_candidates)
    izbuf = izbuf.reshape(-1)
    if compiled:
        return _kernels.depth_from_inverse(izbuf).reshape(h, w)
    depth = np.full(h * w, np.inf, dtype=np.float32)
    hit = izbuf > 0
    depth[hit] = (1.0 / izbuf[hit]).astype(np.float32)
    return depth.reshape(h, w)
