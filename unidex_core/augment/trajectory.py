"""DemoGen's trajectory adaptation for a translated object: free motion re-targeted, in-contact motion rigid.

An episode splits at its **contact frame** ``c``, the first frame in which a fingertip (forward kinematics of the
stored state) comes within ``threshold`` of an object point. The object moves by the offset ``d`` (world frame,
on the table plane) in every frame. The wrist translation gets ``s(t) * d``:

- ``s(t) = 3 u^2 - 2 u^3`` with ``u = t / c`` for ``t < c``: 0 at the first frame (the motion starts where the
  original starts), 1 at contact, zero slope at both ends, at most ``1.5 |d| / c`` of extra motion per frame;
- ``s(t) = 1`` from contact on: hand and object move together, so their relative pose is the original one.

Without contact the ramp runs to the last frame. Joints and wrist rotations are unchanged (a translation on
the table plane does not change the grasp).

State and action are rewritten in their own frames (docs/dataset.md): the state's wrist ``T_camera_wrist``
gets ``s(t) * R_camera_world[t] @ d``. The action is rebuilt from the new state by the rule's owner
(:func:`unidex_core.pipeline.episode.world_actions`: the next frame's state, wrists ``T_world_wrist``, absent
sides held) when the input's action follows that rule (:func:`follows_next_frame_rule`: what ``convert`` and
``import-robot`` write); otherwise its wrist translation is shifted by ``s(t + 1) * d`` (:func:`shift_action`).
"""

from __future__ import annotations

import numpy as np

from unidex_core import faas

__all__ = ["contact_frame", "ramp", "shift_state", "shift_action", "next_frame_actions", "follows_next_frame_rule"]


def contact_frame(fingertips_world: list[np.ndarray], objects_world: list[np.ndarray], threshold: float) -> int | None:
    """The first frame whose fingertips come within ``threshold`` of an object point, or ``None``.

    Args:
        fingertips_world: per frame ``(F, 3)`` fingertips of the present sides (world).
        objects_world: per frame ``(P_t, 3)`` object points (world).
    """
    from scipy.spatial import cKDTree

    for t, (tips, obj) in enumerate(zip(fingertips_world, objects_world, strict=True)):
        if len(tips) == 0 or len(obj) == 0:
            continue
        d, _ = cKDTree(obj).query(tips, distance_upper_bound=threshold)
        if np.isfinite(d).any():
            return t
    return None


def ramp(n: int, contact: int | None) -> np.ndarray:
    """``(n,)`` the share ``s(t)`` of the offset applied to the wrist (module docstring)."""
    end = (n - 1) if contact is None else int(contact)
    if end <= 0:
        return np.ones(n)
    u = np.clip(np.arange(n) / end, 0.0, 1.0)
    return 3 * u ** 2 - 2 * u ** 3


def _sides_with(mask: np.ndarray) -> list[str]:
    return [s for s in faas.SIDE_ORDER if mask[:, faas.WRIST[s].start].any()]


def shift_state(state: np.ndarray, mask: np.ndarray, T_world_camera: np.ndarray, s: np.ndarray,
                d_world: np.ndarray) -> np.ndarray:
    """``(T, 82)`` the state with each present wrist moved by ``s(t) d`` (world), expressed in its camera.

    Args:
        state, mask: ``(T, 82)``; T_world_camera: ``(T, 4, 4)``; s: ``(T,)``; d_world: ``(3,)``.
    """
    out = np.array(state, dtype=np.float64, copy=True)
    d_cam = np.einsum("tji,j->ti", T_world_camera[:, :3, :3], d_world)  # R_camera_world @ d
    for side in _sides_with(mask):
        ok = mask[:, faas.WRIST[side].start]
        sl = slice(faas.WRIST[side].start + 6, faas.WRIST[side].stop)
        out[ok, sl] += (s[:, None] * d_cam)[ok]
    return out


def shift_action(action: np.ndarray, mask: np.ndarray, s: np.ndarray, d_world: np.ndarray) -> np.ndarray:
    """``(T, 82)`` world-frame actions (the next frame's wrist) moved by ``s(t + 1) d`` for the sides present."""
    out = np.array(action, dtype=np.float64, copy=True)
    n = len(out)
    s_next = s[np.minimum(np.arange(n) + 1, n - 1)]
    for side in _sides_with(mask):
        sl = slice(faas.WRIST[side].start + 6, faas.WRIST[side].stop)
        out[:, sl] += s_next[:, None] * d_world
    return out


def next_frame_actions(state: np.ndarray, mask: np.ndarray, T_world_camera: np.ndarray) -> np.ndarray:
    """``(T, 82)`` the actions of docs/dataset.md for ``state`` / ``mask`` ``(T, 82)``, ``T_world_camera``
    ``(T, 4, 4)``."""
    from unidex_core.pipeline.episode import world_actions

    valid = {s: mask[:, faas.WRIST[s].start] for s in _sides_with(mask)}
    return world_actions(np.asarray(state, dtype=np.float64), T_world_camera, valid)


def follows_next_frame_rule(state: np.ndarray, action: np.ndarray, mask: np.ndarray, T_world_camera: np.ndarray,
                            atol: float = 1e-4) -> bool:
    """Whether ``action`` is :func:`next_frame_actions` of the state (within ``atol``, float32 storage)."""
    return bool(np.allclose(next_frame_actions(state, mask, T_world_camera), action, atol=atol))
