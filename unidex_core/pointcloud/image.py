"""The aligned colour image of a frame (SPEC §6 for pixels): the z-merged RGB of the point cloud,
with the robot hand shaded and the removed human pixels filled, cropped and resized to a square.

:func:`aligned_image` takes what :func:`.pipeline.align_frame` returns, the same z-buffer merge the
point cloud is built from (human hand out, robot hand in where it is nearer):

- **Robot pixels** are shaded with a Lambert model from the renderer's depth: the renderer gives no
  normals, so each robot pixel's normal is the cross product of the back-projected depth gradients
  (one-sided at silhouette edges; a gradient across a depth jump of more than ``edge_m`` is not
  used). The light is a head light (from the camera): ``albedo * (ambient + (1 - ambient) * max(0,
  n . l))``. The point cloud keeps the official flat black (:data:`.merge.ROBOT_COLOR`).
- **Removed human pixels** that the robot does not cover are filled with the colour of the nearest
  kept pixel (nearest-neighbour inpainting, ``scipy.ndimage.distance_transform_edt``), so the human
  hand's silhouette does not stay in the image as a black hole. The point cloud drops them instead.

Square output (:func:`square_crop_box`, :func:`square_intrinsics`): the largest centred square is
cropped (no padding, no stretching: pixels stay square and the focal lengths equal), then resized
to ``size x size`` with exact area averaging (fractional pixel coverage). A 640x480 frame loses 80 columns on each side.
The intrinsics of the result follow from the crop offset and the scale, with pixel centres at
integer coordinates: ``f' = f * s``, ``c' = (c - offset + 0.5) * s - 0.5``.
"""

from __future__ import annotations

import numpy as np

from unidex_core.errors import InputError

__all__ = ["ROBOT_ALBEDO", "shade_robot", "fill_removed", "square_crop_box", "square_intrinsics", "to_square",
           "aligned_image"]

ROBOT_ALBEDO = (200, 200, 205)
"""uint8 RGB of a fully lit robot pixel in the image (light grey, like a bare aluminium hand)."""


def _depth_normals(depth: np.ndarray, K: np.ndarray, edge_m: float) -> np.ndarray:
    """Unit normals ``(H, W, 3)`` (towards the camera) of a depth image (``nan`` = empty)."""
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    z = depth.astype(np.float64)
    P = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], axis=-1)

    def grad(axis: int) -> np.ndarray:
        fwd = np.full_like(P, np.nan)
        bwd = np.full_like(P, np.nan)
        if axis == 1:
            fwd[:, :-1] = P[:, 1:] - P[:, :-1]
            bwd[:, 1:] = P[:, 1:] - P[:, :-1]
        else:
            fwd[:-1] = P[1:] - P[:-1]
            bwd[1:] = P[1:] - P[:-1]
        for d in (fwd, bwd):
            d[np.abs(d[..., 2]) > edge_m] = np.nan
        both = np.all(np.isfinite(fwd), axis=-1) & np.all(np.isfinite(bwd), axis=-1)
        g = np.where(np.all(np.isfinite(fwd), axis=-1)[..., None], fwd, bwd)
        g = np.where(both[..., None], 0.5 * (fwd + bwd), g)
        return g

    n = np.cross(grad(1), grad(0))
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    ok = np.isfinite(norm[..., 0]) & (norm[..., 0] > 0)
    n = np.where(ok[..., None], n / np.where(ok[..., None], norm, 1.0), 0.0)
    view = -P / np.maximum(np.linalg.norm(P, axis=-1, keepdims=True), 1e-12)  # towards the camera
    flip = (n * view).sum(-1) < 0
    n[flip] *= -1
    n[~ok] = np.nan
    return n


def shade_robot(rgb: np.ndarray, robot_mask: np.ndarray, robot_depth: np.ndarray, K, *,
                albedo=ROBOT_ALBEDO, ambient: float = 0.3, edge_m: float = 0.01) -> np.ndarray:
    """``rgb`` with the ``robot_mask`` pixels Lambert-shaded from ``robot_depth`` (head light)."""
    out = np.asarray(rgb).copy()
    full = np.asarray(robot_mask, dtype=bool)
    if not full.any():
        return out
    ys, xs = np.nonzero(full)
    y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1  # the robot's bounding box only
    m = full[y0:y1, x0:x1]
    K = np.array(K, dtype=np.float64)
    K[0, 2] -= x0
    K[1, 2] -= y0
    rd = np.asarray(robot_depth)[y0:y1, x0:x1]
    d = np.where(m & np.isfinite(rd) & (rd > 0), rd, np.nan)
    n = _depth_normals(d, K, edge_m)
    h, w = d.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    ray = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    light = -ray / np.linalg.norm(ray, axis=-1, keepdims=True)
    lam = np.clip((n * light).sum(-1), 0.0, 1.0)
    lam = np.where(np.isfinite(lam), lam, 1.0)  # an isolated pixel without a normal: fully lit
    shade = ambient + (1.0 - ambient) * lam
    col = np.asarray(albedo, dtype=np.float64)[None, :] * shade[m][:, None]
    box = out[y0:y1, x0:x1]
    box[m] = np.clip(np.rint(col), 0, 255).astype(np.uint8)
    return out


def fill_removed(rgb: np.ndarray, removed: np.ndarray, exclude: np.ndarray | None = None,
                 margin: int = 16) -> np.ndarray:
    """``rgb`` with the ``removed`` pixels set to the colour of the nearest pixel that is neither
    removed nor in ``exclude`` (e.g. the robot's pixels), searched within the removed pixels'
    bounding box plus ``margin`` pixels (the exact nearest one unless a nearer pixel lies outside)."""
    m_full = np.asarray(removed, dtype=bool)
    bad_full = m_full | (np.asarray(exclude, dtype=bool) if exclude is not None else False)
    out = np.asarray(rgb).copy()
    if not m_full.any() or bad_full.all():
        return out
    from scipy.ndimage import distance_transform_edt

    h, w = m_full.shape
    ys, xs = np.nonzero(m_full)
    pad = margin
    while True:  # the removed pixels' bounding box plus a margin (widened until it holds a kept pixel)
        y0, y1 = max(0, ys.min() - pad), min(h, ys.max() + 1 + pad)
        x0, x1 = max(0, xs.min() - pad), min(w, xs.max() + 1 + pad)
        bad = bad_full[y0:y1, x0:x1]
        if not bad.all() or (y0, x0, y1, x1) == (0, 0, h, w):
            break
        pad *= 2
    m = m_full[y0:y1, x0:x1]
    _, (iy, ix) = distance_transform_edt(bad, return_indices=True)
    box = out[y0:y1, x0:x1]
    box[m] = np.asarray(rgb)[y0:y1, x0:x1][iy[m], ix[m]]
    return out


def square_crop_box(width: int, height: int) -> tuple[int, int, int, int]:
    """``(x0, y0, side, side)``: the largest centred square of a ``width x height`` image."""
    side = min(int(width), int(height))
    return (int(width) - side) // 2, (int(height) - side) // 2, side, side


def square_intrinsics(K, width: int, height: int, size: int) -> np.ndarray:
    """The ``(3, 3)`` intrinsics of :func:`to_square`'s ``size x size`` image of a ``width x height`` frame."""
    x0, y0, side, _ = square_crop_box(width, height)
    s = float(size) / side
    K = np.asarray(K, dtype=np.float64)
    out = np.array(K, copy=True)
    out[0, 0], out[1, 1], out[0, 1] = K[0, 0] * s, K[1, 1] * s, K[0, 1] * s
    out[0, 2] = (K[0, 2] - x0 + 0.5) * s - 0.5
    out[1, 2] = (K[1, 2] - y0 + 0.5) * s - 0.5
    return out


_AREA_CACHE: dict[tuple[int, int], np.ndarray] = {}


def _area_matrix(n_in: int, n_out: int) -> np.ndarray:
    """``(n_out, n_in)`` weights of an exact area resample: output pixel ``i`` averages the input
    interval ``[i, i + 1) * n_in / n_out`` with fractional coverage at its ends (so the pixel-centre
    mapping ``c' = (c + 0.5) * s - 0.5`` holds exactly; PIL's ``BOX`` rounds the ends to whole pixels)."""
    key = (n_in, n_out)
    if key not in _AREA_CACHE:
        edges = np.arange(n_out + 1) * (n_in / n_out)
        lo, hi = edges[:-1, None], edges[1:, None]
        j = np.arange(n_in)[None, :]
        overlap = np.clip(np.minimum(hi, j + 1) - np.maximum(lo, j), 0.0, None)
        _AREA_CACHE[key] = overlap / overlap.sum(axis=1, keepdims=True)
    return _AREA_CACHE[key]


def to_square(rgb: np.ndarray, size: int) -> np.ndarray:
    """Centre-crop ``rgb`` ``(H, W, 3) uint8`` to a square and resize it to ``(size, size, 3)`` (area average)."""
    img = np.asarray(rgb)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise InputError(f"to_square: expected an (H, W, 3) uint8 image, got {img.shape} {img.dtype}")
    h, w = img.shape[:2]
    x0, y0, side, _ = square_crop_box(w, h)
    crop = img[y0:y0 + side, x0:x0 + side]
    if side == size:
        return np.ascontiguousarray(crop)
    n = int(size)
    A = _area_matrix(side, n).astype(np.float32)
    rows = (A @ crop.astype(np.float32).reshape(side, -1)).reshape(n, side, 3)  # two plain GEMMs
    out = (A @ np.ascontiguousarray(rows.transpose(1, 0, 2)).reshape(side, -1)).reshape(n, n, 3).transpose(1, 0, 2)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def aligned_image(aligned: dict, K, size: int, *, albedo=ROBOT_ALBEDO) -> np.ndarray:
    """The ``(size, size, 3) uint8`` image of :func:`.pipeline.align_frame`'s result (module docstring)."""
    rgb = aligned["rgb"]
    robot = aligned["robot_mask"]
    removed = aligned["human_mask"] & ~robot if aligned["human_mask"] is not None else np.zeros_like(robot)
    img = fill_removed(rgb, removed, exclude=robot)
    img = shade_robot(img, robot, aligned["robot_depth"], K, albedo=albedo)
    return to_square(img, size)
