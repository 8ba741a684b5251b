"""Deployment API: load a run, predict action chunks from observations.

::

    from unidex_core.policy import load_runner
    runner = load_runner("runs/inspire")                 # latest checkpoint, CPU or CUDA
    out = runner.predict({"state": state_82, "pointcloud": cloud_N6, "prompt": "Use Inspire hands to grab cocoa."})
    out.faas            # (H, 82) absolute FAAS, wrists T_camera_wrist in the current camera frame
    out.T_camera_wrist  # {"right": (H, 4, 4), ...} absolute wrist poses of the present sides
    out.joints          # {"inspire": {"right": (H, n_actuated)}}: each hand's joint vectors (mimic applied)

``hands=[...]`` decodes for other hands too (zero-shot cross-hand transfer). Real-time chunking (the
official guided inference, §4.4) is an option: ``predict(obs, prev_chunk=out.faas, delay=d,
execution_horizon=s)`` inpaints the still-executing part of the previous chunk.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core import faas

__all__ = ["Runner", "Prediction", "load_runner"]


@dataclass
class Prediction:
    faas: np.ndarray
    """``(H, 82)`` absolute FAAS chunk in the current camera frame."""
    relative: np.ndarray
    """``(H, 82)`` the chunk as the policy predicts it: wrists relative to the current wrist."""
    T_camera_wrist: dict[str, np.ndarray]
    joints: dict[str, dict[str, np.ndarray]]


class Runner:
    def __init__(self, model, normalizer, config, device: str = "cpu", seed: int = 0):
        import torch

        from unidex_core.policy.batch import TorchNormalizer

        self.model = model.to(device).eval()
        self.norm = TorchNormalizer(normalizer).to(device)
        self.config = config
        self.device = device
        self.generator = torch.Generator(device="cpu").manual_seed(seed)

    def predict(self, observation: dict[str, Any], hands: list[str] | None = None,
                prev_chunk: np.ndarray | None = None, delay: int = 0, execution_horizon: int | None = None,
                **options: Any) -> Prediction:
        """One chunk for one observation: ``state`` (82,), ``pointcloud`` (N, 6) and/or ``images``
        (``{camera: (H, W, 3) uint8}`` or ``(3, H, W)`` float in [0, 1]; camera ``ego`` for converted datasets),
        ``prompt``, optional ``mask`` (82,) (present sides; default: sides whose wrist is not the identity).

        ``prev_chunk`` (H, 82): the previous absolute chunk re-indexed to this chunk's steps, for real-time chunking.
        """
        import torch

        from unidex_core.policy.batch import prepare_observation
        from unidex_core.policy.chunks import absolute_chunk, relative_chunk
        from unidex_core.registry import get_registry

        state = np.asarray(observation["state"], dtype=np.float32).reshape(1, faas.DIM)
        raw: dict[str, Any] = {"observation.state": torch.as_tensor(state, device=self.device),
                               "task": [observation.get("prompt", "")]}
        if observation.get("pointcloud") is not None:
            pc = np.asarray(observation["pointcloud"], dtype=np.float32)
            raw["observation.pointcloud"] = torch.as_tensor(pc[None], device=self.device)
        for cam, img in (observation.get("images") or {}).items():
            raw[f"observation.images.{cam}"] = torch.as_tensor(_chw_float(img)[None], device=self.device)
        obs = prepare_observation(raw, self.norm)
        if prev_chunk is not None:
            prev = torch.as_tensor(np.asarray(prev_chunk, np.float32)[None], device=self.device)
            options.update(prev_chunk=self.norm.normalize(relative_chunk(prev, obs["state_raw"])), delay=delay,
                           execution_horizon=execution_horizon)
        rel = self.model.predict_chunk(obs, generator=self.generator, **options)
        rel_raw = self.norm.unnormalize(rel)
        absolute = absolute_chunk(rel_raw, obs["state_raw"])[0].double().cpu().numpy()
        present = [s for s in faas.SIDE_ORDER
                   if not np.allclose(state[0, faas.WRIST[s]], faas.UNSEEN_POSE9)]
        if observation.get("mask") is not None:
            m = np.asarray(observation["mask"], bool)
            present = [s for s in faas.SIDE_ORDER if m[faas.WRIST[s].start]]
        reg = get_registry()
        joints: dict[str, dict[str, np.ndarray]] = {}
        for name in hands or []:
            spec = reg.hands.get(name)
            dec = faas.decode(spec, absolute, sides=[s for s in present if s in spec.sides])
            joints[name] = {s: q for s, (q, _T) in dec.items()}
        wrists: dict[str, np.ndarray] = {s: faas.matrix_from_pose9d(absolute[:, faas.WRIST[s]]) for s in present}
        return Prediction(absolute, rel_raw[0].double().cpu().numpy(), wrists, joints)


def _chw_float(img: Any) -> np.ndarray:
    """An image as ``(3, H, W)`` float32 in [0, 1] (LeRobot's layout): ``(H, W, 3)`` uint8 is converted."""
    a = np.asarray(img)
    if a.dtype == np.uint8:
        a = a.astype(np.float32) / np.float32(255)
    if a.ndim == 3 and a.shape[-1] == 3 and a.shape[0] != 3:
        a = a.transpose(2, 0, 1)
    if a.ndim != 3 or a.shape[0] != 3:
        raise ValueError(f"image of shape {a.shape}: expected (H, W, 3) uint8 or (3, H, W) float")
    return np.ascontiguousarray(a, dtype=np.float32)


def load_runner(run: str | Path, checkpoint: str | Path | None = None, device: str | None = None,
                seed: int = 0) -> Runner:
    """A :class:`Runner` for the run's latest (or given) checkpoint."""
    import torch

    from unidex_core.policy.train import load_run_policy

    _family, cfg, model, norm, _info, _ckpt = load_run_policy(run, checkpoint)
    dev = device or ("cuda" if torch.cuda.is_available() else "cpu")
    return Runner(model, norm, cfg, dev, seed)
