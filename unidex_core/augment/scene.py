"""The table and the task objects of an episode's point clouds (the segmentation DemoGen starts from).

- :func:`fit_plane_ransac`: the dominant plane of a point set (numpy RANSAC, fixed seed, then a least-squares
  refit on the inliers). open3d's ``segment_plane`` does the same job; open3d is not a dependency here.
- :func:`table_plane`: the table of an episode, fitted once in the **world** frame on a few frames' non-hand
  points (the table is static while the camera moves), with its frame ``T_world_table``: Z the plane normal
  toward the camera, X the first frame's camera x-axis projected onto the plane, Y = Z x X.
- :func:`object_mask`: per frame, the task objects among the points above the table band, within the table's
  extent, grouped by Euclidean clustering (a DBSCAN with ``min_samples = 1``: points closer than
  ``cluster_radius`` are linked; scipy's KD-tree and connected components): in the first frame the clusters
  of at least ``min_points`` points that rest on the table away from the hand, then followed frame to frame
  (clusters touching the objects' last points), grown by the table-band points that touch them and stand
  above the table's noise (an object's lowest millimetres).

A source that knows its objects can store a per-point mask :data:`OBJECT_MASK` ``(N,) bool`` in the dataset;
:mod:`unidex_core.augment.dataset` then uses it instead of the clustering (no source writes it today).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from unidex_core.errors import InputError
from unidex_core.geometry import frame_from_directions

__all__ = ["OBJECT_MASK", "TablePlane", "fit_plane_ransac", "table_plane", "object_mask"]

OBJECT_MASK = "observation.pointcloud_object_mask"
"""Optional dataset feature ``(N,) bool``: True on the task objects' points of ``observation.pointcloud``."""


@dataclass(frozen=True)
class TablePlane:
    """The table: ``height(p) = normal . p + offset`` (world metres), its frame and extent.

    Attributes:
        normal: ``(3,)`` unit normal in the world, toward the camera.
        offset: the plane's ``d``.
        T_world_table: ``(4, 4)``; origin on the plane under the inliers' centroid.
        extent: ``(2, 2)`` ``[[xmin, ymin], [xmax, ymax]]`` of the table points in the table frame (1st/99th
            percentiles).
        noise_m: RMS height of the inliers.
        inliers: inlier count of the fit.
    """

    normal: np.ndarray
    offset: float
    T_world_table: np.ndarray
    extent: np.ndarray
    noise_m: float
    inliers: int

    def height(self, p_world: np.ndarray) -> np.ndarray:
        """``(P, 3)`` world points -> ``(P,)`` signed height above the table (metres)."""
        return np.asarray(p_world, dtype=np.float64) @ self.normal + self.offset

    def in_table(self, p_world: np.ndarray) -> np.ndarray:
        """``(P, 3)`` -> ``(P, 2)`` table-frame X, Y."""
        R, o = self.T_world_table[:3, :3], self.T_world_table[:3, 3]
        return (np.asarray(p_world, dtype=np.float64) - o) @ R[:, :2]

    def offset_world(self, dx: float, dy: float) -> np.ndarray:
        """``(3,)``: an offset ``(dx, dy)`` along the table's X and Y axes, in the world frame."""
        return dx * self.T_world_table[:3, 0] + dy * self.T_world_table[:3, 1]

    def to_json(self) -> dict:
        return {"normal_world": self.normal.round(9).tolist(), "offset": round(float(self.offset), 9),
                "T_world_table": self.T_world_table.round(9).tolist(), "extent": self.extent.round(6).tolist(),
                "noise_m": round(float(self.noise_m), 9), "inliers": int(self.inliers)}


def fit_plane_ransac(points: np.ndarray, tolerance: float, iterations: int = 256,
                     seed: int = 0) -> tuple[np.ndarray, float, np.ndarray]:
    """The plane with the most points within ``tolerance`` of it.

    Args:
        points: ``(P, 3)``.

    Returns:
        ``(normal (3,), offset, inliers (P,) bool)`` with ``normal . p + offset = 0`` on the plane, refitted by
        least squares (SVD) on the inliers.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 3:
        raise InputError(f"plane fit needs (P >= 3, 3) points, got {p.shape}")
    rng = np.random.default_rng(seed)
    best, best_count = None, -1
    tri = rng.integers(0, len(p), size=(iterations, 3))
    a, b, c = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
    n = np.cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1)
    for k in np.flatnonzero(norm > 1e-9):
        nk = n[k] / norm[k]
        count = int((np.abs((p - a[k]) @ nk) < tolerance).sum())
        if count > best_count:
            best, best_count = (nk, -float(nk @ a[k])), count
    if best is None:
        raise InputError("plane fit: the points are collinear")
    inl = np.abs(p @ best[0] + best[1]) < tolerance
    for _ in range(2):  # least-squares refit, then re-select the inliers
        q = p[inl]
        centre = q.mean(0)
        normal = np.linalg.svd(q - centre, full_matrices=False)[2][-1]
        offset = -float(normal @ centre)
        inl = np.abs(p @ normal + offset) < tolerance
    return normal, offset, inl


def table_plane(points_world: np.ndarray, camera_x_world: np.ndarray, camera_centre_world: np.ndarray, *,
                tolerance: float, seed: int = 0, where: str = "episode") -> TablePlane:
    """Fit the table to ``points_world`` ``(P, 3)`` (non-hand points of a few frames).

    Args:
        camera_x_world: ``(3,)`` the first frame's camera x-axis in the world (the table's X is its projection).
        camera_centre_world: ``(3,)`` the first frame's camera centre (the normal points toward it).
        tolerance: inlier band half-width, metres.
    """
    normal, offset, inl = fit_plane_ransac(points_world, tolerance, seed=seed)
    if inl.sum() < max(10, 0.1 * len(points_world)):
        raise InputError(f"{where}: no table plane in the point clouds (the best plane holds {int(inl.sum())} of "
                         f"{len(points_world)} points within {tolerance} m)")
    if normal @ camera_centre_world + offset < 0:
        normal, offset = -normal, -offset
    camera_x = np.asarray(camera_x_world, dtype=np.float64)
    if np.linalg.norm(np.cross(normal, camera_x)) < 1e-6:  # the length of its part along the table
        raise InputError(f"{where}: the camera's x-axis is perpendicular to the table; the table's X axis is "
                         f"undefined")
    q = points_world[inl]
    centre = q.mean(0)
    origin = centre - (centre @ normal + offset) * normal
    T = frame_from_directions(origin, normal, camera_x, axes="zx")  # Z: the normal; X: the camera's x on the table
    x, y = T[:3, 0], T[:3, 1]
    xy = (q - origin) @ np.stack([x, y], axis=1)
    extent = np.stack([np.percentile(xy, 1, axis=0), np.percentile(xy, 99, axis=0)])
    noise = float(np.sqrt(np.mean((q @ normal + offset) ** 2)))
    return TablePlane(normal, offset, T, extent, noise, int(inl.sum()))


def object_mask(points_world: np.ndarray, table: TablePlane, exclude: np.ndarray | None = None, *,
                band: float, cluster_radius: float, min_points: int, previous: np.ndarray | None = None,
                hand_world: np.ndarray | None = None, rest_height: float = 0.02, margin: float = 0.02,
                max_height: float = 0.6) -> np.ndarray:
    """``(N,) bool``: the task objects among ``points_world`` ``(N, 3)`` (module docstring).

    The objects are found once and then followed, as DemoGen segments them in the first frame:

    - first frame (``previous is None``): clusters of at least ``min_points`` points that rest on the table
      (lowest point within ``band + rest_height`` of it) and do not touch the hand (no point within
      ``cluster_radius`` of ``hand_world``); a forearm or a robot arm hovers, and is attached to the hand. When no
      cluster qualifies, the hand condition is dropped (the episode starts in contact);
    - later frames: the clusters with a point within ``cluster_radius`` of ``previous`` (the objects' points in
      the last frame where any were seen), whatever their size or height (held, partly hidden).

    Args:
        exclude: ``(N,) bool`` points that are never objects (the robot hand's own points).
        band: half-width of the table band (metres); points higher than it are object candidates.
        cluster_radius: points closer than this are in the same cluster.
        min_points: smaller clusters are not seeds (noise).
        previous: ``(P, 3)`` world points of the objects in an earlier frame, or ``None`` for the first frame.
        hand_world: ``(H, 3)`` world points of the hand in this frame (first frame only).
        margin: the table's extent is widened by this (metres) for the candidates' footprint.
        max_height: candidates higher than this above the table are not objects (walls, people).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    p = np.asarray(points_world, dtype=np.float64)
    n = len(p)
    out = np.zeros(n, dtype=bool)
    free = np.ones(n, dtype=bool) if exclude is None else ~np.asarray(exclude, dtype=bool)
    h = table.height(p)
    xy = table.in_table(p)
    inside = ((xy >= table.extent[0] - margin) & (xy <= table.extent[1] + margin)).all(axis=1)
    cand = np.flatnonzero(free & inside & (h >= band) & (h <= max_height))
    if not len(cand):
        return out
    pairs = cKDTree(p[cand]).query_pairs(cluster_radius, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(cand), len(cand)))
    k, labels = connected_components(graph, directed=False)

    def near(ref) -> np.ndarray:
        """(k,) bool: the clusters with a point within cluster_radius of ``ref`` (M, 3)."""
        hit = np.zeros(k, dtype=bool)
        if ref is not None and len(ref):
            d, _ = cKDTree(np.asarray(ref, dtype=np.float64)).query(p[cand], distance_upper_bound=cluster_radius)
            hit[np.unique(labels[np.isfinite(d)])] = True
        return hit

    if previous is None:
        sizes = np.bincount(labels, minlength=k)
        lowest = np.full(k, np.inf)
        np.minimum.at(lowest, labels, h[cand])
        seeds = (sizes >= min_points) & (lowest <= band + rest_height)
        touching = near(hand_world)
        keep = seeds & ~touching if (seeds & ~touching).any() else seeds
    else:
        keep = near(previous)
    out[cand[keep[labels]]] = True
    # grow into the table band: an object's lowest millimetres stand above the table's noise
    low = np.flatnonzero(free & inside & ~out & (h > max(3.0 * table.noise_m, 1e-3)) & (h < band))
    if len(low) and out.any():
        d, _ = cKDTree(p[out]).query(p[low], distance_upper_bound=cluster_radius)
        out[low[np.isfinite(d)]] = True
    return out
