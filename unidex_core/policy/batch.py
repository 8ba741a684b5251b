"""Raw LeRobot-style batches -> the batch every UniDex policy trains on (one owner for both trainers).

``unidex train`` (through :class:`unidex_core.policy.data.WindowDataset`) and ``lerobot-train`` (through
``LeRobotDataset`` with the policy config's delta indices) produce the same raw batch::

    observation.state (B, 82) | observation.faas_mask (B, 82) bool | observation.T_world_camera (B, 9)
    observation.pointcloud (B, N, 6) (when the dataset has clouds) | action (B, H, 82) | action_is_pad (B, H)
    observation.images.<camera> (B, 3, H, W) float in [0, 1] (when the dataset has videos) | task: list[str]

and :func:`prepare_batch` turns it into::

    state (B, 82) normalised | state_mask (B, 82) bool | actions (B, H, 82) normalised relative chunk
    action_mask (B, H, 82) bool (present slots, not padding) or None (official, unmasked loss)
    points (B, N, 6) | prompts list[str] | chunk_abs (B, H, 82) the absolute chunk in the current camera
    images {camera: (B, 3, H, W) float in [0, 1]} (as stored: resizing and normalising are the policy's)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from unidex_core import faas
from unidex_core.policy.chunks import chunk_in_current_camera, relative_chunk

__all__ = ["ChunkSpec", "masked_mean", "prepare_batch", "prepare_observation", "TorchNormalizer", "STATE", "ACTION",
           "MASK", "CAMERA", "POINTS", "IMAGES", "CHUNK_CAMERA"]

STATE, ACTION, MASK = "observation.state", "action", "observation.faas_mask"
CAMERA, POINTS = "observation.T_world_camera", "observation.pointcloud"
IMAGES = "observation.images."
CHUNK_CAMERA = "chunk.T_world_camera"


@dataclass(frozen=True)
class ChunkSpec:
    """How windows become chunks: ``horizon`` steps every ``stride`` frames, in ``frame`` convention."""

    horizon: int = 30
    stride: int = 1
    frame: str = "camera"
    mask_loss: bool = True

    def action_delta_indices(self) -> list[int]:
        """``action[t + d]`` holds frame ``t + d + 1``: the chunk's frames are ``t + s, t + 2s, ..., t + H s``."""
        return [k * self.stride - 1 for k in range(1, self.horizon + 1)]

    def to_dict(self) -> dict[str, Any]:
        return {"horizon": self.horizon, "stride": self.stride, "frame": self.frame, "mask_loss": self.mask_loss}


class TorchNormalizer(torch.nn.Module):
    """:class:`unidex_core.faas.Normalizer` as buffers (so it travels with the weights and the device)."""

    low: torch.Tensor
    high: torch.Tensor

    def __init__(self, norm: faas.Normalizer):
        super().__init__()
        self.register_buffer("low", torch.as_tensor(norm.low, dtype=torch.float32))
        self.register_buffer("high", torch.as_tensor(norm.high, dtype=torch.float32))
        self.eps = float(norm.eps)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        span, mid = self.high - self.low, (self.high + self.low) / 2
        ok = span > self.eps
        return torch.where(ok, 2.0 * (x - mid) / torch.where(ok, span, torch.ones_like(span)), torch.zeros_like(x))

    def unnormalize(self, y: torch.Tensor) -> torch.Tensor:
        return y * (self.high - self.low) / 2.0 + (self.high + self.low) / 2


def _squeeze_time(x: torch.Tensor, ndim: int) -> torch.Tensor:
    """``(B, T, *feature)`` (an observation window) -> its last step ``(B, *feature)``; ``(B, *feature)`` as is."""
    return x[:, -1] if x.dim() == ndim + 2 else x


def prepare_batch(raw: dict, normalizer: TorchNormalizer, spec: ChunkSpec) -> dict[str, Any]:
    """The policy batch of a raw window batch (module docstring). Pure; no randomness."""
    for key in (STATE, MASK, CAMERA, ACTION):
        if key not in raw:
            raise KeyError(f"batch has no '{key}' (a UniDex dataset written by `unidex convert` has it; "
                           f"keys present: {sorted(k for k in raw if isinstance(k, str))})")
    state = _squeeze_time(raw[STATE].float(), 1)
    mask = _squeeze_time(raw[MASK].bool(), 1)
    cam = _squeeze_time(raw[CAMERA].float(), 1)
    action = raw[ACTION].float()
    if action.dim() == 2:
        action = action[:, None]
    pad = raw.get("action_is_pad")
    pad = torch.zeros(action.shape[:2], dtype=torch.bool, device=action.device) if pad is None else pad.bool()
    chunk_abs = chunk_in_current_camera(action, cam, spec.frame, raw.get(CHUNK_CAMERA))
    rel = relative_chunk(chunk_abs, state)
    out: dict[str, Any] = {
        "state": normalizer.normalize(state),
        "state_mask": mask,
        "actions": normalizer.normalize(rel),
        "action_is_pad": pad,
        "action_mask": (mask[:, None, :] & ~pad[:, :, None]) if spec.mask_loss else None,
        "chunk_abs": chunk_abs,
        "state_raw": state,
        "prompts": _prompts(raw, len(state)),
    }
    _add_sensors(raw, out)
    return out


def _add_sensors(raw: dict, out: dict[str, Any]) -> None:
    """``points`` and ``images`` of a raw batch (an observation window's last step)."""
    if POINTS in raw:
        out["points"] = _squeeze_time(raw[POINTS].float(), 2)
    images = {k[len(IMAGES):]: _squeeze_time(v.float(), 3) for k, v in raw.items()
              if isinstance(k, str) and k.startswith(IMAGES) and not k.endswith("_is_pad")}
    if images:
        out["images"] = images


def _prompts(raw: dict, n: int) -> list[str]:
    """``raw["task"]`` as ``n`` prompts: a list as is, one string for every row (not split into characters)."""
    task = raw.get("task", "")
    return [task] * n if isinstance(task, str) else list(task)


def prepare_observation(raw: dict, normalizer: TorchNormalizer) -> dict[str, Any]:
    """The observation part of :func:`prepare_batch` (inference: no ``action`` in ``raw``)."""
    state = _squeeze_time(raw[STATE].float(), 1)
    out: dict[str, Any] = {
        "state": normalizer.normalize(state),
        "state_raw": state,
        "state_mask": _squeeze_time(raw[MASK].bool(), 1) if MASK in raw else None,
        "prompts": _prompts(raw, len(state)),
    }
    _add_sensors(raw, out)
    return out


def masked_mean(err: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    """The loss of a chunk: the mean of ``err`` (B, H, D) over the entries ``mask`` (broadcastable to it, e.g. the
    slot mask (B, 1, D) or (B, H, D)) keeps, the mean of all of ``err`` without a mask; a mask that keeps
    nothing gives 0 (the divisor is at least 1)."""
    if mask is None:
        return err.mean()
    m = mask.to(err.dtype)
    return (err * m).sum() / m.sum().clamp(min=1.0)
