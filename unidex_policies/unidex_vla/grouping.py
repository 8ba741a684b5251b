"""Point-cloud grouping of the Uni3D encoder: farthest-point sampling, k nearest neighbours, patches.

Pure batched torch functions (no custom kernels, any device). Distances are squared Euclidean distances
computed exactly (differences, not the ``a² - 2ab + b²`` expansion), so the selections match a brute-force
reference up to float rounding. Index tensors never carry gradients; the gathered values do.
"""

from __future__ import annotations

import torch

__all__ = ["farthest_point_sample", "knn", "group", "gather"]


def gather(values: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Pick rows of ``values`` per batch.

    Args:
        values: (B, N, C).
        idx: (B, *S) int64 indices into N.

    Returns:
        (B, *S, C) with ``out[b, s] = values[b, idx[b, s]]``.
    """
    b, n, c = values.shape
    flat = idx.reshape(b, -1)
    out = torch.gather(values, 1, flat.unsqueeze(-1).expand(-1, -1, c))
    return out.reshape(*idx.shape, c)


def farthest_point_sample(xyz: torch.Tensor, k: int) -> torch.Tensor:
    """Deterministic farthest-point sampling (pytorch3d's ``sample_farthest_points`` with ``random_start_point=False``).

    The first sample is point 0; each next sample is the point whose squared distance to the samples so
    far is largest (ties: the lowest index).

    Args:
        xyz: (B, N, 3) coordinates (any float dtype; the caller picks the precision).
        k: number of samples, 1 <= k <= N.

    Returns:
        (B, k) int64 indices into N, in selection order.
    """
    if xyz.ndim != 3 or xyz.shape[-1] != 3:
        raise ValueError(f"farthest_point_sample: xyz must be (B, N, 3), got {tuple(xyz.shape)}")
    b, n, _ = xyz.shape
    if not 1 <= k <= n:
        raise ValueError(f"farthest_point_sample: cannot take {k} samples from {n} points")
    with torch.no_grad():
        idx = torch.zeros(b, k, dtype=torch.long, device=xyz.device)
        dist = torch.full((b, n), float("inf"), dtype=xyz.dtype, device=xyz.device)
        rows = torch.arange(b, device=xyz.device)
        cur = torch.zeros(b, dtype=torch.long, device=xyz.device)
        for i in range(k):
            idx[:, i] = cur
            d = ((xyz - xyz[rows, cur].unsqueeze(1)) ** 2).sum(-1)  # (B, N)
            dist = torch.minimum(dist, d)
            cur = torch.argmax(dist, dim=1)  # first maximal value = lowest index on ties
    return idx


def knn(xyz: torch.Tensor, centres: torch.Tensor, k: int) -> torch.Tensor:
    """The ``k`` points of ``xyz`` nearest to each centre (smallest squared distance, nearest first).

    A centre that is itself a point of ``xyz`` is its own first neighbour (distance 0).

    Args:
        xyz: (B, N, 3).
        centres: (B, G, 3).
        k: neighbours per centre, 1 <= k <= N.

    Returns:
        (B, G, k) int64 indices into N.
    """
    n = xyz.shape[1]
    if not 1 <= k <= n:
        raise ValueError(f"knn: cannot take {k} neighbours from {n} points")
    with torch.no_grad():
        d = torch.cdist(centres, xyz, compute_mode="donot_use_mm_for_euclid_dist")  # (B, G, N), exact
        return torch.topk(d, k, dim=-1, largest=False, sorted=True).indices


def group(points: torch.Tensor, groups: int, group_size: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Split a cloud into ``groups`` local patches of ``group_size`` points (Uni3D's group divider).

    Centres = FPS of the xyz (starting at point 0); each patch = the kNN of its centre (the centre
    included), with xyz made relative to the centre; the other channels (e.g. rgb) are copied unchanged.

    Args:
        points: (B, N, C), C >= 3, xyz first.
        groups: G, number of centres.
        group_size: K, points per patch.

    Returns:
        neighbourhood (B, G, K, C) and centres (B, G, 3).
    """
    if points.ndim != 3 or points.shape[-1] < 3:
        raise ValueError(f"group: points must be (B, N, C>=3), got {tuple(points.shape)}")
    xyz = points[..., :3]
    centres = gather(xyz, farthest_point_sample(xyz, groups))  # (B, G, 3)
    neighbourhood = gather(points, knn(xyz, centres, group_size))  # (B, G, K, C)
    rel = neighbourhood[..., :3] - centres.unsqueeze(2)
    neighbourhood = torch.cat([rel, neighbourhood[..., 3:]], dim=-1)
    return neighbourhood, centres
