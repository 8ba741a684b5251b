"""Action chunks for training and inference, in torch (batched), from a dataset's raw windows.

A UniDex dataset stores per frame (docs/dataset.md): ``observation.state`` (FAAS, wrists ``T_camera_wrist``
in the frame's own camera), ``observation.T_world_camera`` (9-D pose) and ``action`` (the next frame's
FAAS state with the wrists ``T_world_wrist``). A training window at frame ``t`` holds the current
frame's observation and ``action[t + d]`` for the policy's action delta indices ``d``. From that alone:

- ``camera`` convention (default, SPEC §2/§9): every future wrist in the **current** camera,
  ``T_cam_k = inv(T_world_camera[t]) @ T_world_wrist_k``, then relative to the current wrist,
  ``T_rel_k = inv(T_cam_wrist[t]) @ T_cam_k``. Head motion of egocentric recordings cancels.
- ``official`` convention (the official code): each future wrist in its own frame's camera,
  ``T_cam_k = inv(T_world_camera[t + d_k + 1]) @ T_world_wrist_k``; it needs the camera poses of the
  chunk's frames (``chunk.T_world_camera``, windowed by ``unidex train``; lerobot-train cannot window it).

Joint slots stay absolute. Absent sides (mask off at the current frame) are masked out of the whole chunk.
"""

from __future__ import annotations

import torch

from unidex_core import faas

__all__ = ["matrix_from_pose9d", "pose9d_from_matrix", "invert", "chunk_in_current_camera", "relative_chunk",
           "absolute_chunk", "CHUNK_FRAMES"]

CHUNK_FRAMES = ("camera", "official")
_WRISTS = [faas.WRIST[s] for s in faas.SIDE_ORDER]


def matrix_from_pose9d(p: torch.Tensor) -> torch.Tensor:
    """``(..., 9)`` FAAS pose (6-D rotation by columns + translation) -> ``(..., 4, 4)`` (Gram-Schmidt)."""
    a, b, t = p[..., 0:3], p[..., 3:6], p[..., 6:9]
    x = a / a.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    b = b - (x * b).sum(-1, keepdim=True) * x
    y = b / b.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    z = torch.cross(x, y, dim=-1)
    T = torch.zeros(*p.shape[:-1], 4, 4, dtype=p.dtype, device=p.device)
    T[..., :3, 0], T[..., :3, 1], T[..., :3, 2], T[..., :3, 3] = x, y, z, t
    T[..., 3, 3] = 1.0
    return T


def pose9d_from_matrix(T: torch.Tensor) -> torch.Tensor:
    """``(..., 4, 4)`` -> ``(..., 9)``: the first two rotation columns, then the translation."""
    return torch.cat([T[..., :3, 0], T[..., :3, 1], T[..., :3, 3]], dim=-1)


def invert(T: torch.Tensor) -> torch.Tensor:
    """Inverse of rigid transforms ``(..., 4, 4)``."""
    R = T[..., :3, :3].transpose(-1, -2)
    out = torch.zeros_like(T)
    out[..., :3, :3] = R
    out[..., :3, 3] = -(R @ T[..., :3, 3:4])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def chunk_in_current_camera(action: torch.Tensor, T_world_camera: torch.Tensor, frame: str = "camera",
                            chunk_T_world_camera: torch.Tensor | None = None) -> torch.Tensor:
    """Absolute chunk with every wrist ``T_cam_wrist_k`` in the current camera.

    Args:
        action: ``(B, H, 82)`` dataset actions (wrists in the world frame).
        T_world_camera: ``(B, 9)`` the current frame's camera pose.
        frame: ``camera`` or ``official`` (module docstring).
        chunk_T_world_camera: ``(B, H, 9)`` camera poses of the chunk's frames (``official`` only).
    Returns:
        ``(B, H, 82)``.
    """
    if frame not in CHUNK_FRAMES:
        raise ValueError(f"chunk frame '{frame}' is not one of: {', '.join(CHUNK_FRAMES)}")
    out = action.clone()
    if frame == "official":
        if chunk_T_world_camera is None:
            raise ValueError("the 'official' chunk frame needs the chunk's camera poses (chunk.T_world_camera); "
                             "train with `unidex train`, which windows them")
        T_camera_world = invert(matrix_from_pose9d(chunk_T_world_camera))  # (B, H, 4, 4)
    else:
        T_camera_world = invert(matrix_from_pose9d(T_world_camera))[:, None]  # (B, 1, 4, 4)
    for sl in _WRISTS:
        out[..., sl] = pose9d_from_matrix(T_camera_world @ matrix_from_pose9d(action[..., sl]))
    return out


def relative_chunk(chunk_cam: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
    """``T_rel_k = inv(T_cam_wrist) @ T_cam_k`` per side; ``chunk_cam`` ``(B, H, 82)``, ``state`` ``(B, 82)``."""
    out = chunk_cam.clone()
    for sl in _WRISTS:
        T_cur = matrix_from_pose9d(state[..., sl])[:, None]
        out[..., sl] = pose9d_from_matrix(invert(T_cur) @ matrix_from_pose9d(chunk_cam[..., sl]))
    return out


def absolute_chunk(rel: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`relative_chunk`: ``T_cam_k = T_cam_wrist @ T_rel_k``."""
    out = rel.clone()
    for sl in _WRISTS:
        T_cur = matrix_from_pose9d(state[..., sl])[:, None]
        out[..., sl] = pose9d_from_matrix(T_cur @ matrix_from_pose9d(rel[..., sl]))
    return out
