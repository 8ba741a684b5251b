"""``unidex eval``: action error and fingertip error in millimetres of a trained run.

For every window (one per frame of the evaluated episodes, LeRobot semantics), the policy predicts a
chunk (sampling noise seeded). Both the predicted and the dataset's chunk are un-normalised, made absolute
in the current camera frame (``T_cam_wrist_k = T_cam_wrist_t @ T_rel_k``), decoded through FAAS to the
evaluated hand's joints (mimic applied) and posed by forward kinematics (the independent numpy FK,
:func:`unidex_core.kinematics.numpy_fk.fk_numpy`) at the decoded wrist:
``p_cam = T_cam_wrist @ inv(T_base_wrist) @ p_base``. The error is the distance between predicted and
dataset fingertips, averaged over windows, unpadded chunk steps, present sides and fingertips.

``--hand OTHER`` decodes the prediction for another hand (zero-shot cross-hand transfer) and compares it
with that hand's own trajectory where the dataset has it (episodes converted for that hand, matched by
clip key); otherwise only the hand's own prediction is reported.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from unidex_core import faas
from unidex_core.errors import InputError

__all__ = ["EvalOptions", "evaluate", "fingertips_in_camera", "SLOT_GROUPS"]

SLOT_GROUPS = {
    "wrist_rotation": [i for s in faas.SIDE_ORDER for i in range(faas.WRIST[s].start, faas.WRIST[s].start + 6)],
    "wrist_translation": [i for s in faas.SIDE_ORDER for i in range(faas.WRIST[s].start + 6, faas.WRIST[s].stop)],
    "joints": [i for s in faas.SIDE_ORDER for i in range(faas.JOINTS[s].start, faas.JOINTS[s].stop)],
}


@dataclass
class EvalOptions:
    run: str
    dataset: str | None = None
    hand: str | None = None
    batch_size: int = 16
    seed: int = 0
    max_windows: int | None = None
    checkpoint: str | None = None


def fingertips_in_camera(spec, side: str, vec: np.ndarray) -> np.ndarray:
    """Fingertips ``(M, F, 3)`` in the camera frame of FAAS vectors ``vec`` ``(M, 82)`` (wrists T_cam_wrist)."""
    from unidex_core.kinematics.numpy_fk import fk_numpy
    from unidex_core.kinematics.posed import base_from_state

    q, T_cam_base = base_from_state(spec, vec, side)
    info = spec.urdf_info(side)
    names = spec.actuated_joints(side)
    tips_base = fk_numpy(info, {n: q[:, i] for i, n in enumerate(names)}, list(spec.side(side).fingertip_links),
                         len(vec))
    return np.einsum("mij,mfj->mfi", T_cam_base[:, :3, :3], tips_base) + T_cam_base[:, None, :3, 3]


def _episode_hands(view, registered) -> list[str]:
    """The hand of every episode (:meth:`unidex_core.exchange.reader.LocalDataset.episode_hand`)."""
    out = []
    for e in range(view.num_episodes):
        hand = view.ds.episode_hand(e, registered)
        if hand is None:
            key = {i: k for k, i in view.ds.keys.items()}.get(e)
            raise InputError(f"{view.root}: cannot tell the hand of episode {e} (key {key!r}, dataset hands "
                             f"{(view.ds.unidex or {}).get('hands') or []}, "
                             f"robot_type {view.ds.info.get('robot_type')!r})")
        out.append(hand)
    return out


def _twin_episode(view, e: int, hand: str) -> int | None:
    """The episode of the same clip converted for ``hand`` with the same frames, if the dataset has it."""
    by_index = {i: k for k, i in view.ds.keys.items()}
    key = by_index.get(e)
    if not key or "/" not in key:
        return None
    twin = view.ds.keys.get(key.rsplit("/", 1)[0] + "/" + hand)
    if twin is None or (view.ep_to[twin] - view.ep_from[twin]) != (view.ep_to[e] - view.ep_from[e]):
        return None
    return int(twin)


def evaluate(opts: EvalOptions) -> dict[str, Any]:
    import torch

    from unidex_core.policy.batch import ChunkSpec, TorchNormalizer, prepare_batch
    from unidex_core.policy.chunks import absolute_chunk
    from unidex_core.policy.data import DatasetView, WindowDataset, collate, stride_for
    from unidex_core.policy.train import load_run_policy, window_sensors
    from unidex_core.registry import get_registry

    family, cfg, model, norm, info, ckpt = load_run_policy(opts.run, opts.checkpoint)
    tnorm = TorchNormalizer(norm)
    if opts.dataset:
        view = DatasetView(opts.dataset)
        episodes = list(range(view.num_episodes))
        which = "all episodes of the dataset"
    else:
        sets = info.get("data", {}).get("datasets", [])
        held = [(d["dataset"], d["held_out_episodes"]) for d in sets if d["held_out_episodes"]]
        if not held:
            raise InputError(f"{opts.run}: the run held out no episode ({'; '.join(d['note'] for d in sets)}); "
                             "pass --dataset DIR")
        view = DatasetView(held[0][0])
        episodes = list(held[0][1])
        which = f"held-out episodes {episodes}"
    chunk = ChunkSpec(cfg.chunk_size, stride_for(view.fps, cfg.target_fps, str(view.root)), cfg.chunk_frame,
                      cfg.mask_loss)
    windows = WindowDataset(view, chunk, **window_sensors(info.get("policy") or family.name))
    reg = get_registry()
    registered = set(reg.hands.names())
    ep_hand = _episode_hands(view, registered)
    if opts.hand:
        reg.hands.get(opts.hand)  # a clear error for an unknown hand
    frames = view.frames_of(episodes)
    if opts.max_windows:
        frames = frames[np.linspace(0, len(frames) - 1, min(opts.max_windows, len(frames))).astype(int)]
    g = torch.Generator().manual_seed(opts.seed)
    sq_err, n_err = np.zeros(faas.DIM), np.zeros(faas.DIM)
    tip_err: dict[str, list[float]] = {}
    tip_err_hand: dict[str, list[float]] = {}
    joint_err: list[float] = []
    compared_cross = 0
    for lo in range(0, len(frames), opts.batch_size):
        idx = [int(i) for i in frames[lo:lo + opts.batch_size]]
        raw = collate([windows[i] for i in idx])
        batch = prepare_batch(raw, tnorm, chunk)
        pred = model.predict_chunk(batch, generator=g)
        m = batch["action_mask"] if batch["action_mask"] is not None else \
            (batch["state_mask"][:, None, :] & ~batch["action_is_pad"][:, :, None])
        d = ((pred - batch["actions"]) ** 2) * m
        sq_err += d.sum(dim=(0, 1)).double().numpy()
        n_err += m.sum(dim=(0, 1)).double().numpy()
        p_abs = absolute_chunk(tnorm.unnormalize(pred), batch["state_raw"]).double().numpy()
        t_abs = batch["chunk_abs"].double().numpy()
        valid = (~batch["action_is_pad"]).numpy()
        smask = batch["state_mask"].numpy()
        for b, i in enumerate(idx):
            e = view.episode_of(i)
            own = reg.hands.get(ep_hand[e])
            target, truth = own, t_abs[b]
            if opts.hand and opts.hand != own.name:
                target = reg.hands.get(opts.hand)
                twin = _twin_episode(view, e, target.name)
                if twin is None:
                    continue
                tw = collate([windows[int(view.ep_from[twin] + i - view.ep_from[e])]])
                truth = prepare_batch(tw, tnorm, chunk)["chunk_abs"][0].double().numpy()
                compared_cross += 1
            for side in faas.SIDE_ORDER:
                if side not in target.sides or side not in own.sides or not smask[b, faas.WRIST[side].start]:
                    continue
                sel = valid[b]
                if not sel.any():
                    continue
                P, T = p_abs[b][sel], truth[sel]
                err = np.linalg.norm(fingertips_in_camera(target, side, P) - fingertips_in_camera(target, side, T),
                                     axis=-1) * 1000
                tip_err.setdefault(side, []).extend(err.ravel().tolist())
                tip_err_hand.setdefault(target.name, []).extend(err.ravel().tolist())
                jm = faas.faas_map(target, side).mask
                js = faas.JOINTS[side]
                joint_err.extend(np.abs(P[:, js][:, jm] - T[:, js][:, jm]).ravel().tolist())
    mse = np.where(n_err > 0, sq_err / np.maximum(n_err, 1), np.nan)
    groups = {k: float(np.nanmean(mse[v])) if np.isfinite(mse[v]).any() else None for k, v in SLOT_GROUPS.items()}
    all_tips = [x for v in tip_err.values() for x in v]
    out: dict[str, Any] = {
        "run": str(opts.run), "checkpoint": ckpt.name, "policy": info.get("policy"), "dataset": str(view.root),
        "evaluated": which, "windows": int(len(frames)), "hand": opts.hand or "(each episode's own)",
        "dataset_hands": sorted({ep_hand[e] for e in episodes}),
        "action_mse": float(np.nansum(sq_err) / max(n_err.sum(), 1)),
        "action_mse_by_group": groups,
        "fingertip_error_mm": float(np.mean(all_tips)) if all_tips else None,
        "fingertip_error_mm_by_side": {s: float(np.mean(v)) for s, v in tip_err.items()},
        "fingertip_error_mm_by_hand": {h: float(np.mean(v)) for h, v in tip_err_hand.items()},
        "joint_abs_error": float(np.mean(joint_err)) if joint_err else None,
        "seed": opts.seed,
    }
    if opts.hand and not all_tips:
        out["note"] = (f"decoded for {opts.hand}; the dataset holds no episode of {opts.hand} for the same clips, "
                       "so there is no trajectory to compare with")
    elif opts.hand:
        out["cross_hand_windows"] = compared_cross
    return out
