"""Compiled (numba) inner loops of the point-cloud steps, used when numba imports (extra ``pointcloud``).

Each kernel does exactly the arithmetic of its numpy counterpart, in the same order and precision,
so the output is the same array (tests/test_pointcloud_kernels.py compares them):

* :func:`backproject_crop`: :func:`.merge.backproject` then :func:`.merge.crop_box` in one pass over
  the pixels, without the ``(H W, 6)`` intermediate (float32 throughout; the box and the depth cut
  compared in float32, as numpy compares a float32 array with a Python float);
* :func:`merge`: the z-merge of :func:`.merge.merge_depth` (human hand removed, robot in front), one pass;
* :func:`all_finite`: ``np.isfinite(points[:, :3]).all()`` without the temporary;
* :func:`project_faces` and :func:`depth_from_inverse`: :func:`.render.render_depth`'s projection of the faces
  and its depth from the ``1/z`` buffer;
* :func:`triangle_setup`: the triangle set-up of :func:`unidex_core.raster.rasterize` (pixel boxes, edge
  functions, the key's plane), the same float64 operations in the same order;
* :func:`raster_spans`: the scanline fill of :func:`unidex_core.raster.rasterize` (float64 edge
  functions, the same tolerance and rounding), keeping the largest key per pixel and, if asked, the
  first triangle that gave it.

Importing this module imports numba: callers check :func:`available` (in :mod:`unidex_core.pointcloud`)
first and fall back to numpy otherwise. The kernels compile on first use and are cached on disk
(numba's ``cache=True``: next to this file, else the user's cache folder).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["backproject_crop", "raster_spans", "robot_wins", "bbox", "merge", "all_finite", "open_points",
           "triangle_setup", "project_faces", "depth_from_inverse"]

@numba.njit(cache=True, nogil=True)
def _bp_crop(depth, rgb, fx, fy, cx, cy, max_depth, use_max, stride, lo, hi, use_box, out, pix):
    h, w = depth.shape
    n = 0
    inv255 = np.float32(255)
    for v in range(0, h, stride):
        vf = np.float32(v)
        for u in range(0, w, stride):
            z = depth[v, u]
            if not (np.isfinite(z) and z > 0):
                continue
            if use_max and z > max_depth:
                continue
            uf = np.float32(u)
            x = (uf - cx) * z / fx
            y = (vf - cy) * z / fy
            if use_box:
                if x < lo[0] or x > hi[0] or y < lo[1] or y > hi[1] or z < lo[2] or z > hi[2]:
                    continue
            out[n, 0] = x
            out[n, 1] = y
            out[n, 2] = z
            out[n, 3] = np.float32(rgb[v, u, 0]) / inv255
            out[n, 4] = np.float32(rgb[v, u, 1]) / inv255
            out[n, 5] = np.float32(rgb[v, u, 2]) / inv255
            pix[n] = v * w + u
            n += 1
    return n

@numba.njit(cache=True, nogil=True)
def _spans(izbuf, w, x0, y0, bw, bh, a, b, c, plane, face, track):
    tol = 1e-9
    for t in range(len(bh)):
        for r in range(bh[t]):
            y = np.float64(y0[t] + r)
            lo = np.float64(x0[t])
            hi = lo + (bw[t] - 1)
            empty = False
            for i in range(3):
                ai = a[t, i]
                rr = -(b[t, i] * y + c[t, i])
                if ai > tol:
                    bound = rr / ai
                    lo = max(lo, bound - tol)
                elif ai < -tol:
                    bound = rr / ai
                    hi = min(hi, bound + tol)
                elif rr > tol:
                    empty = True
            if empty:
                continue
            xs = np.int64(np.ceil(lo))
            cnt = np.int64(np.floor(hi)) - xs + 1
            if cnt <= 0:
                continue
            iz0 = plane[t, 0] * xs + plane[t, 1] * y + plane[t, 2]
            row = np.int64(y) * w + xs
            p0 = plane[t, 0]
            for k in range(cnt):
                iz = iz0 + p0 * k
                if iz > izbuf[row + k]:
                    izbuf[row + k] = iz
                    if track:
                        face[row + k] = t


def backproject_crop(depth: np.ndarray, rgb: np.ndarray | None, K: np.ndarray, max_depth: float | None,
                     stride: int, box, *, return_pixels: bool = False):
    """``(P, 6) float32`` points of the valid pixels inside ``box`` (``(lo, hi)`` camera frame, or ``None``).

    Same result as ``crop_box(backproject(depth, rgb, K, max_depth, stride=stride), *box)``; with
    ``return_pixels``, also each point's flat pixel index ``v * W + u`` (``(P,) int64``).
    """
    d = np.ascontiguousarray(depth, dtype=np.float32)
    h, w = d.shape
    col = np.zeros((h, w, 3), np.uint8) if rgb is None else np.ascontiguousarray(rgb)
    K = np.asarray(K, dtype=np.float64)
    f32 = np.float32
    lo = np.zeros(3, np.float32) if box is None else np.asarray(box[0], dtype=np.float64).astype(np.float32)
    hi = np.zeros(3, np.float32) if box is None else np.asarray(box[1], dtype=np.float64).astype(np.float32)
    s = int(stride)
    size = ((h + s - 1) // s) * ((w + s - 1) // s)
    out = np.empty((size, 6), np.float32)
    pix = np.empty(size, np.int64)
    n = _bp_crop(d, col, f32(K[0, 0]), f32(K[1, 1]), f32(K[0, 2]), f32(K[1, 2]),
                 f32(0 if max_depth is None else max_depth), max_depth is not None, s, lo, hi, box is not None, out,
                 pix)
    return (out[:n], pix[:n]) if return_pixels else out[:n]


def raster_spans(izbuf: np.ndarray, w: int, x0, y0, bw, bh, a, b, c, plane, face: np.ndarray | None = None) -> None:
    """In place: ``izbuf`` ``(H W,) float64`` keeps the largest key of every covered pixel, and ``face``
    ``(H W,) int64`` (if given) the first triangle that gave it (see the module)."""
    track = face is not None
    _spans(izbuf, int(w), np.ascontiguousarray(x0, np.int64), np.ascontiguousarray(y0, np.int64),
           np.ascontiguousarray(bw, np.int64), np.ascontiguousarray(bh, np.int64),
           np.ascontiguousarray(a, np.float64), np.ascontiguousarray(b, np.float64),
           np.ascontiguousarray(c, np.float64), np.ascontiguousarray(plane, np.float64),
           face if face is not None else np.zeros(0, np.int64), track)


@numba.njit(cache=True, nogil=True)
def _robot_wins(rd, sd, wins):
    h, w = rd.shape
    v0, v1, u0, u1 = h, -1, w, -1
    zmin = np.float32(np.inf)
    for v in range(h):
        for u in range(w):
            r = rd[v, u]
            s = sd[v, u]
            if np.isfinite(r) and r > 0 and (s == 0 or r < s):
                wins[v, u] = True
                v0 = min(v0, v)
                v1 = max(v1, v)
                u0 = min(u0, u)
                u1 = max(u1, u)
                zmin = min(zmin, r)
            else:
                wins[v, u] = False
    return v0, v1, u0, u1, zmin


def robot_wins(robot_depth: np.ndarray, scene_depth: np.ndarray):
    """The pixels the robot takes by the z-merge rule of :func:`.merge.merge_depth` (robot depth valid, and the
    scene empty (0) or farther), in one pass: ``(wins (H, W) bool, (v0, v1, u0, u1) or None, nearest robot depth)``."""
    rd = np.ascontiguousarray(robot_depth, dtype=np.float32)
    sd = np.ascontiguousarray(scene_depth, dtype=np.float32)
    wins = np.empty(rd.shape, np.bool_)
    v0, v1, u0, u1, zmin = _robot_wins(rd, sd, wins)
    return wins, ((int(v0), int(v1), int(u0), int(u1)) if v1 >= 0 else None), float(zmin)


@numba.njit(cache=True, nogil=True)
def _bbox(p):
    lo = np.full(3, np.inf, np.float64)
    hi = np.full(3, -np.inf, np.float64)
    for i in range(p.shape[0]):
        for a in range(3):
            x = p[i, a]
            if x < lo[a]:
                lo[a] = x
            if x > hi[a]:
                hi[a] = x
    return lo, hi


def bbox(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(lo (3,), hi (3,))`` float64 of the xyz of ``points (P, >=3)`` (numpy's axis-0 min/max on a (P, 3) array
    walks row by row: 30x slower)."""
    p = np.asarray(points)
    if p.dtype != np.float32 and p.dtype != np.float64:
        p = p.astype(np.float64)
    return _bbox(p)


@numba.njit(cache=True, nogil=True)
def _merge(depth, rgb, human, use_human, rd, use_robot, color, out_d, out_rgb, robot):
    h, w = depth.shape
    for v in range(h):
        for u in range(w):
            z = depth[v, u]
            if not (np.isfinite(z) and z > 0):
                z = np.float32(0)
            r0, r1, r2 = rgb[v, u, 0], rgb[v, u, 1], rgb[v, u, 2]
            if use_human and human[v, u]:
                z = np.float32(0)
                r0 = r1 = r2 = np.uint8(0)
            took = False
            if use_robot:
                zr = rd[v, u]
                if np.isfinite(zr) and zr > 0 and (z == 0 or zr < z):
                    z = zr
                    r0, r1, r2 = color[0], color[1], color[2]
                    took = True
            out_d[v, u] = z
            out_rgb[v, u, 0] = r0
            out_rgb[v, u, 1] = r1
            out_rgb[v, u, 2] = r2
            robot[v, u] = took


def merge(depth: np.ndarray, rgb: np.ndarray, human_mask: np.ndarray | None, robot_depth: np.ndarray | None,
          color: np.ndarray):
    """:func:`.merge.merge_depth` on checked inputs (``depth (H, W) float32``, ``rgb (H, W, 3) uint8``, the mask
    ``(H, W) bool`` or ``None``, ``robot_depth (H, W) float32`` or ``None``, ``color (3,) uint8``): ``(depth, rgb,
    robot mask)``, the same arrays."""
    h, w = depth.shape
    out_d = np.empty((h, w), np.float32)
    out_rgb = np.empty((h, w, 3), np.uint8)
    robot = np.empty((h, w), np.bool_)
    hm = human_mask if human_mask is not None else np.zeros((1, 1), np.bool_)
    rd = robot_depth if robot_depth is not None else np.zeros((1, 1), np.float32)
    _merge(depth, rgb, hm, human_mask is not None, rd, robot_depth is not None, color, out_d, out_rgb, robot)
    return out_d, out_rgb, robot


@numba.njit(cache=True, nogil=True)
def _all_finite(p):
    for i in range(p.shape[0]):
        for a in range(3):
            if not np.isfinite(p[i, a]):
                return False
    return True


def all_finite(points: np.ndarray) -> bool:
    """Whether the xyz of ``points (P, >=3)`` float32 / float64 are all finite."""
    return bool(_all_finite(points))


@numba.njit(cache=True, nogil=True)
def _open_points(cloud, cloud_pixels, owner, rank, n_chosen, wins, w, v0, v1, u0, u1, robot, margin, out):
    p_lo, p_hi = _bbox(robot)
    starts = np.empty(v1 - v0 + 1, np.int64)
    ends = np.empty(v1 - v0 + 1, np.int64)
    for v in range(v0, v1 + 1):
        starts[v - v0] = np.searchsorted(cloud_pixels, v * w + u0)
        ends[v - v0] = np.searchsorted(cloud_pixels, v * w + u1 + 1)
    for r in range(starts.shape[0]):  # pass 1: the box of the seen points whose nearest pick is hidden
        for j in range(starts[r], ends[r]):
            if not wins[cloud_pixels[j]] and rank[owner[j]] < 0:
                for a in range(3):
                    p_lo[a] = min(p_lo[a], cloud[j, a])
                    p_hi[a] = max(p_hi[a], cloud[j, a])
    tail = n_chosen > 0 and p_lo[0] <= p_hi[0]
    for a in range(3):
        p_lo[a] -= margin
        p_hi[a] += margin
    n = 0
    for r in range(starts.shape[0]):  # pass 2: those, and the tail within the box
        for j in range(starts[r], ends[r]):
            if wins[cloud_pixels[j]]:
                continue
            k = rank[owner[j]]
            take = k < 0
            if not take and tail and k >= n_chosen:
                take = True
                for a in range(3):
                    x = cloud[j, a]
                    if x < p_lo[a] or x > p_hi[a]:
                        take = False
            if take:
                for a in range(6):
                    out[n, a] = cloud[j, a]
                n += 1
    for i in range(robot.shape[0]):
        for a in range(6):
            out[n, a] = robot[i, a]
        n += 1
    return n


def open_points(cloud: np.ndarray, cloud_pixels: np.ndarray, owner: np.ndarray, rank: np.ndarray, n_chosen: int,
                wins: np.ndarray, window: tuple[int, int, int, int], robot: np.ndarray, margin: float) -> np.ndarray:
    """The open points of :func:`.shared.hand_cloud` in one pass: ``(O, 6) float32``.

    Of the scene points (``cloud (P, 6)``, ``cloud_pixels (P,)`` sorted, ``owner (P,)`` their nearest pick) in the
    pixel ``window (v0, v1, u0, u1)`` (inclusive) that the robot does not hide (``wins (H, W) bool``): those whose
    nearest pick is hidden (``rank[pick] < 0``), and, when ``n_chosen > 0``, those whose nearest pick is not among
    the first ``n_chosen`` kept (``rank >= n_chosen``) inside the box of the former and the ``robot (R, 6)``
    points grown by ``margin``; then the robot points. Same points as the numpy expression, in the same order.
    """
    v0, v1, u0, u1 = (int(a) for a in window)
    h, w = wins.shape
    c0 = int(np.searchsorted(cloud_pixels, v0 * w + u0))
    c1 = int(np.searchsorted(cloud_pixels, v1 * w + u1 + 1))
    out = np.empty((max(c1 - c0, 0) + len(robot), 6), np.float32)
    n = _open_points(cloud, cloud_pixels, owner, rank, int(n_chosen), wins.reshape(-1), w, v0, v1, u0, u1,
                     np.ascontiguousarray(robot, np.float32), float(margin), out)
    return out[:n]


@numba.njit(cache=True, nogil=True)
def _setup(u, v, key, w, h, x0, y0, bw, bh, a, b, c, plane, drawn):
    n = 0
    for t in range(u.shape[0]):
        umin = min(min(u[t, 0], u[t, 1]), u[t, 2])
        umax = max(max(u[t, 0], u[t, 1]), u[t, 2])
        vmin = min(min(v[t, 0], v[t, 1]), v[t, 2])
        vmax = max(max(v[t, 0], v[t, 1]), v[t, 2])
        tx0 = np.int64(max(np.ceil(umin), 0.0))
        tx1 = np.int64(min(np.floor(umax), np.float64(w - 1)))
        ty0 = np.int64(max(np.ceil(vmin), 0.0))
        ty1 = np.int64(min(np.floor(vmax), np.float64(h - 1)))
        # the edge opposite vertex i joins vertices j = i + 1 and k = i + 2 (mod 3)
        u0, u1, u2 = u[t, 0], u[t, 1], u[t, 2]
        v0, v1, v2 = v[t, 0], v[t, 1], v[t, 2]
        c0 = u1 * v2 - u2 * v1
        c1 = u2 * v0 - u0 * v2
        c2 = u0 * v1 - u1 * v0
        area = c0 + c1 + c2
        if not (tx1 >= tx0 and ty1 >= ty0 and abs(area) > 1e-12):
            continue
        inv = 1.0 / area
        a0, a1, a2 = (v1 - v2) * inv, (v2 - v0) * inv, (v0 - v1) * inv
        b0, b1, b2 = (u2 - u1) * inv, (u0 - u2) * inv, (u1 - u0) * inv
        c0, c1, c2 = c0 * inv, c1 * inv, c2 * inv
        a[n, 0], a[n, 1], a[n, 2] = a0, a1, a2
        b[n, 0], b[n, 1], b[n, 2] = b0, b1, b2
        c[n, 0], c[n, 1], c[n, 2] = c0, c1, c2
        k0, k1, k2 = key[t, 0], key[t, 1], key[t, 2]
        plane[n, 0] = a0 * k0 + a1 * k1 + a2 * k2
        plane[n, 1] = b0 * k0 + b1 * k1 + b2 * k2
        plane[n, 2] = c0 * k0 + c1 * k1 + c2 * k2
        x0[n] = tx0
        y0[n] = ty0
        bw[n] = tx1 - tx0 + 1
        bh[n] = ty1 - ty0 + 1
        drawn[n] = t
        n += 1
    return n


def triangle_setup(u: np.ndarray, v: np.ndarray, key: np.ndarray, w: int, h: int):
    """:func:`unidex_core.raster._triangle_setup` compiled (``u``, ``v``, ``key`` ``(F, 3) float64``): the same
    arrays, ``(x0, y0, bw, bh, a, b, c, plane, drawn)`` of the drawable triangles, or ``None`` when none is."""
    f = u.shape[0]
    x0, y0, bw, bh, drawn = (np.empty(f, np.int64) for _ in range(5))
    a, b, c, plane = (np.empty((f, 3), np.float64) for _ in range(4))
    n = _setup(np.ascontiguousarray(u, np.float64), np.ascontiguousarray(v, np.float64),
               np.ascontiguousarray(key, np.float64), int(w), int(h), x0, y0, bw, bh, a, b, c, plane, drawn)
    if n == 0:
        return None
    return x0[:n], y0[:n], bw[:n], bh[:n], a[:n], b[:n], c[:n], plane[:n], drawn[:n]


@numba.njit(cache=True, nogil=True)
def _project(V, F, fx, fy, cx, cy, near, u, v, key):
    n = 0
    for t in range(F.shape[0]):
        i0, i1, i2 = F[t, 0], F[t, 1], F[t, 2]
        if not (V[i0, 2] >= near and V[i1, 2] >= near and V[i2, 2] >= near):
            continue
        for s in range(3):
            i = F[t, s]
            z = V[i, 2]
            u[n, s] = fx * V[i, 0] / z + cx
            v[n, s] = fy * V[i, 1] / z + cy
            key[n, s] = 1.0 / z
        n += 1
    return n


def project_faces(V: np.ndarray, F: np.ndarray, K: np.ndarray, near: float):
    """The screen triangles of :func:`.render.render_depth`: ``(u, v, 1/z)`` ``(T, 3) float64`` of the faces
    ``F (F, 3) int64`` of ``V (V, 3) float64`` (camera frame) with every vertex at ``z >= near``, the same
    arithmetic as its numpy expression."""
    f = F.shape[0]
    u, v, key = (np.empty((f, 3), np.float64) for _ in range(3))
    n = _project(np.ascontiguousarray(V, np.float64), np.ascontiguousarray(F, np.int64), float(K[0, 0]),
                 float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), float(near), u, v, key)
    return u[:n], v[:n], key[:n]


@numba.njit(cache=True, nogil=True)
def _depth_of(izbuf, out):
    for i in range(izbuf.shape[0]):
        iz = izbuf[i]
        out[i] = np.float32(1.0 / iz) if iz > 0 else np.float32(np.inf)


def depth_from_inverse(izbuf: np.ndarray) -> np.ndarray:
    """``(N,) float32`` depth ``1 / izbuf`` (float64 division, then float32) where ``izbuf (N,) float64 > 0``,
    else ``inf``."""
    out = np.empty(izbuf.shape[0], np.float32)
    _depth_of(np.ascontiguousarray(izbuf, np.float64), out)
    return out
