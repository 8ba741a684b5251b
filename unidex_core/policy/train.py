"""``unidex train``: train any registered policy on one or more UniDex datasets.

The loop (one owner for every policy): windows from :mod:`unidex_core.policy.data`, batches from
:func:`unidex_core.policy.batch.prepare_batch`, AdamW with the recipe's schedule, gradient clipping,
gradient accumulation, atomic checkpoints, exact resume, ``metrics.jsonl`` and a loss-curve PNG.
Multi-process and multi-node through ``accelerate`` (``accelerate launch`` or ``torchrun``; gloo on CPUs).

Determinism: the frames of step ``k`` and the policy's noise of step ``k`` are drawn from generators
seeded with ``(seed, k)`` (and the rank), so a run resumed from a checkpoint draws exactly what the
uninterrupted run would have, and on the CPU ends with the same weights within float tolerance.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from unidex_core._version import __version__
from unidex_core.errors import InputError

__all__ = ["TrainOptions", "train", "load_run_policy", "make_normalizer"]


@dataclass
class TrainOptions:
    policy: str
    datasets: list[str]
    out: str
    preset: str = "tiny"
    steps: int = 300
    batch_size: int = 8
    weights: list[float] = field(default_factory=list)
    episodes: list[int] = field(default_factory=list)
    """Per dataset, use only this many (training) episodes (co-training grids); empty = all."""
    seed: int = 0
    resume: bool = False
    recipe: str | None = None
    lr: float | None = None
    grad_accum: int = 1
    save_every: int = 100
    log_every: int = 1
    val_fraction: float = 0.1
    overrides: dict[str, Any] = field(default_factory=dict)
    """Extra policy config fields (``--set KEY=VALUE``)."""
    progress: bool = True
    init_from: str | None = None
    """A run folder (its latest checkpoint) or a checkpoint folder whose weights start this run (post-training
    a pre-trained policy): same policy and architecture; the recipe, data and step count are this run's."""


def init_checkpoint(path: str | Path) -> Path:
    """The complete checkpoint ``path`` names: a checkpoint folder, or a run folder's latest checkpoint."""
    from unidex_core.policy.checkpoint import latest_checkpoint, read_json

    p = Path(path)
    if (p / "meta.json").is_file() and (p / "model.safetensors").is_file():
        if not read_json(p / "meta.json").get("complete"):
            raise InputError(f"{p}: the checkpoint is not complete (meta.json has no \"complete\": true)")
        return p
    ckpt = latest_checkpoint(p) if p.is_dir() else None
    if ckpt is None:
        raise InputError(f"--init-from {p}: neither a checkpoint folder (meta.json + model.safetensors) nor a run "
                         f"folder with a complete checkpoint under {p / 'checkpoints'}")
    return ckpt


def _initial_config(family, opts: TrainOptions, init: Path | None):
    """The config of a new run: the preset with the overrides, or (``--init-from``) the pre-trained run's config
    with the overrides (a new ``--recipe`` replaces the old recipe's values, not only its name)."""
    from unidex_core.policy.checkpoint import read_json
    from unidex_core.policy.config import RECIPE_FIELDS

    over = dict(opts.overrides)
    if opts.recipe:
        over["recipe"] = opts.recipe
    if opts.lr is not None:
        over["lr"] = opts.lr
    if init is None:
        return family.make_config(opts.preset, **over)
    meta = read_json(init / "meta.json")
    if meta.get("policy") != opts.policy:
        raise InputError(f"--init-from {init}: a '{meta.get('policy')}' checkpoint, not '{opts.policy}'")
    base = dict(read_json(init / "config.json"))
    if "recipe" in over:
        for k in RECIPE_FIELDS:
            base.pop(k, None)
    return family.config_from_dict({**base, **over})


def make_normalizer():
    """The FAAS normaliser from every registered hand's joint limits (identical for every dataset)."""
    from unidex_core import faas
    from unidex_core.registry import get_registry

    reg = get_registry()
    specs = [reg.hands.get(n) for n in reg.hands.names()]
    if not specs:
        raise InputError("no hand is installed: the FAAS normaliser needs the hands' joint limits")
    return faas.Normalizer.from_hands(specs)


def _family(name: str):
    from unidex_core.registry import get_registry

    return get_registry().policies.get(name).load()


def window_sensors(policy: str) -> dict[str, bool]:
    """Which sensors a policy's windows decode (``WindowDataset`` keyword arguments), from its spec's ``inputs``."""
    from unidex_core.registry import get_registry

    inputs = set(get_registry().policies.get(policy).inputs)
    return {"with_points": "pointcloud" in inputs, "with_images": "image" in inputs}


def _data_frames(opts: TrainOptions, views, seed: int) -> tuple[list, list, list[dict]]:
    from unidex_core.policy.data import split_episodes

    train_eps, held_eps, notes = [], [], []
    for d, v in enumerate(views):
        tr, held, note = split_episodes(v.num_episodes, opts.val_fraction, seed + d)
        if opts.episodes:
            n = opts.episodes[d]
            if n > len(tr):
                raise InputError(f"--episodes {n} for {v.root}: only {len(tr)} training episodes there")
            tr = tr[:n]
        train_eps.append(tr)
        held_eps.append(held)
        notes.append({"dataset": str(v.root), "train_episodes": tr, "held_out_episodes": held, "note": note})
    return train_eps, held_eps, notes


def _check_frames(views) -> None:
    frames = set()
    for v in views:
        u = v.ds.unidex or {}
        f = u.get("frames", {})  # the state's reference frame (camera, or a robot's base) and the action's
        frames.add(json.dumps([f.get("state", "camera"), f.get("action", "world")]))
    if len(frames) > 1:
        raise InputError("the datasets' reference frames differ (" + "; ".join(sorted(frames)) +
                         "): mixing them would mix wrists in different frames (a robot dataset imported without "
                         "--extrinsics is in the robot base frame: re-import it with --extrinsics T_base_camera)")


def _check_sensors(views, sensors: dict[str, bool], policy: str) -> None:
    """Every dataset has the sensors the policy reads, in shapes that stack into one batch."""
    from unidex_core.policy.batch import POINTS
    shapes: dict[str, dict[str, tuple]] = {}
    for v in views:
        if sensors["with_points"]:
            if not v.has_points:
                raise InputError(f"{v.root}: policy '{policy}' needs point clouds and the dataset has none "
                                 "(convert with --points N)")
            shapes.setdefault("observation.pointcloud", {})[str(v.root)] = tuple(v.ds.features[POINTS].shape)
        if sensors["with_images"]:
            if not v.video_keys:
                raise InputError(f"{v.root}: policy '{policy}' needs camera images and the dataset has no "
                                 "video feature (convert with --images)")
            shapes.setdefault("video features", {})[str(v.root)] = tuple(
                (k, *v.ds.video_features[k].shape) for k in v.video_keys)
    for what, per in shapes.items():
        if len(set(per.values())) > 1:
            raise InputError(f"the datasets' {what} differ in shape ({'; '.join(f'{r}: {s}' for r, s in per.items())})"
                             ": a batch mixes them, so convert or import them with the same --points / --image-size")


def train(opts: TrainOptions) -> dict[str, Any]:
    """Train (or resume) a run; returns the final summary (also in ``RUN/run.json``)."""
    import torch

    from unidex_core.policy.batch import ChunkSpec, TorchNormalizer, prepare_batch
    from unidex_core.policy.checkpoint import latest_checkpoint, read_json, save_checkpoint
    from unidex_core.policy.data import DatasetView, Mixture, WindowDataset, collate, stride_for
    from unidex_core.policy.schedule import lr_multiplier, resolve_steps

    try:
        from accelerate import Accelerator, DistributedDataParallelKwargs
    except ImportError as err:  # pragma: no cover - accelerate comes with the policy extras
        raise InputError("unidex train needs accelerate (pip install accelerate)") from err

    # find_unused_parameters: a policy may hold parameters that take no part in the loss by construction
    # (UniDex-VLA: the last layer's vlm/proprio queries, o_proj and MLP, whose outputs no expert reads);
    # without it DDP stops at the second step ("Expected to have finished reduction in the prior iteration")
    acc = Accelerator(gradient_accumulation_steps=1, cpu=not torch.cuda.is_available(),
                      kwargs_handlers=[DistributedDataParallelKwargs(find_unused_parameters=True)])
    run = Path(opts.out)
    if opts.weights and opts.episodes:
        raise InputError("give --weight or --episodes, not both")
    for name, vals in (("--weight", opts.weights), ("--episodes", opts.episodes)):
        if vals and len(vals) != len(opts.datasets):
            raise InputError(f"{len(vals)} {name} value(s) for {len(opts.datasets)} --dataset(s): give one per "
                             "--dataset, in order, or none")
    if opts.steps < 1 or opts.batch_size < 1 or opts.grad_accum < 1:
        raise InputError("--steps, --batch-size and --grad-accum must be >= 1")
    ckpt = latest_checkpoint(run) if opts.resume else None
    if run.exists() and any(run.iterdir()) and not opts.resume:
        raise InputError(f"{run} exists and is not empty: use --resume to continue it, or another --out")
    family = _family(opts.policy)
    init = init_checkpoint(opts.init_from) if opts.init_from and ckpt is None else None
    if ckpt is not None:
        cfg = family.config_from_dict(read_json(ckpt / "config.json"))
    else:
        cfg = _initial_config(family, opts, init)
    if init is not None:  # the pre-trained weights hold their normaliser's buffers: keep the same one
        from unidex_core import faas

        norm = faas.Normalizer.from_dict(read_json(init / "normalizer.json"))
    else:
        norm = make_normalizer()
    views = [DatasetView(d) for d in opts.datasets]
    _check_frames(views)
    configure = getattr(family, "configure_for_data", None)
    if configure is not None and ckpt is None:
        # optional hook: a policy whose config depends on the data (a native-action policy needs the hand)
        cfg = configure(cfg, [dict(v.ds.unidex or {}) for v in views])
    train_eps, held_eps, split_notes = _data_frames(opts, views, opts.seed)
    chunks = [ChunkSpec(cfg.chunk_size, stride_for(v.fps, cfg.target_fps, str(v.root)), cfg.chunk_frame,
                        cfg.mask_loss) for v in views]
    sensors = window_sensors(opts.policy)
    _check_sensors(views, sensors, opts.policy)
    windows = [WindowDataset(v, c, **sensors) for v, c in zip(views, chunks, strict=True)]
    mix = Mixture(windows, [v.frames_of(e) for v, e in zip(views, train_eps, strict=True)], list(opts.weights),
                  opts.seed)

    torch.manual_seed(opts.seed)
    model = family.build(cfg, norm)
    tnorm = TorchNormalizer(norm)
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.AdamW(params, lr=cfg.lr, betas=tuple(cfg.betas), eps=cfg.eps, weight_decay=cfg.weight_decay)
    warm = resolve_steps(cfg.warmup_steps, opts.steps)
    decay = resolve_steps(cfg.decay_steps, opts.steps)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: lr_multiplier(s, cfg.schedule, warm, decay, cfg.decay_lr_ratio))
    start = 0
    if init is not None:
        from safetensors.torch import load_file

        try:
            model.load_state_dict(load_file(str(init / "model.safetensors")))
        except RuntimeError as err:
            raise InputError(f"--init-from {init}: its weights do not fit the model built from the config "
                             f"({str(err).splitlines()[0]}); the config may change the recipe and data fields, "
                             "not the architecture") from None
    if ckpt is not None:
        from safetensors.torch import load_file

        model.load_state_dict(load_file(str(ckpt / "model.safetensors")))
        state = torch.load(ckpt / "train_state.pt", map_location="cpu", weights_only=True)
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        start = int(state["step"])
    model, opt = acc.prepare(model, opt)
    raw_model = acc.unwrap_model(model)
    tnorm = tnorm.to(acc.device)
    data_spec = {"datasets": split_notes, "chunks": [c.to_dict() for c in chunks], "weights": list(mix.p),
                 "episodes_per_dataset": list(opts.episodes), "seed": opts.seed, "batch_size": opts.batch_size,
                 "grad_accum": opts.grad_accum, "world_size": acc.num_processes}
    run_info = {"policy": opts.policy, "preset": cfg.preset, "lerobot_type": getattr(family, "lerobot_type", None),
                "config": cfg.to_dict(), "data": data_spec, "steps": opts.steps, "unidex_version": __version__,
                "init_from": None if init is None else {"checkpoint": str(init.resolve()),
                                                        "step": read_json(init / "meta.json").get("step")},
                "parameters": sum(p.numel() for p in raw_model.parameters()),
                "trainable_parameters": sum(p.numel() for p in raw_model.parameters() if p.requires_grad),
                "recipe": {"lr": cfg.lr, "betas": list(cfg.betas), "eps": cfg.eps, "weight_decay": cfg.weight_decay,
                           "warmup_steps": warm, "decay_steps": decay, "decay_lr_ratio": cfg.decay_lr_ratio,
                           "schedule": cfg.schedule, "grad_clip_norm": cfg.grad_clip_norm}}
    metrics_path = run / "metrics.jsonl"
    if acc.is_main_process:
        run.mkdir(parents=True, exist_ok=True)
        (run / "run.json").write_text(json.dumps(run_info, indent=2, default=str))
        _truncate_metrics(metrics_path, start)
    world, rank = acc.num_processes, acc.process_index
    per_rank = opts.batch_size
    bar = _progress(opts, start, acc.is_main_process)
    t0, seen = time.time(), 0
    model.train()
    last_loss = math.nan
    for step in range(start, opts.steps):
        opt.zero_grad(set_to_none=True)
        total = 0.0
        for micro in range(opts.grad_accum):
            pairs = mix.indices(step * opts.grad_accum + micro, per_rank * world)[rank::world]
            raw = collate([mix.datasets[d][i] for d, i in pairs])
            raw = {k: (v.to(acc.device) if hasattr(v, "to") else v) for k, v in raw.items()}
            batch = prepare_batch(raw, tnorm, chunks[0])
            g = torch.Generator(device="cpu").manual_seed(_seed(opts.seed, step, micro, rank))
            loss = raw_model_loss(model, raw_model, batch, g) / opts.grad_accum
            acc.backward(loss)
            total += float(loss.detach())
        if cfg.grad_clip_norm:
            acc.clip_grad_norm_(model.parameters(), cfg.grad_clip_norm)
        opt.step()
        sched.step()
        seen += per_rank * world * opts.grad_accum
        loss_all = float(acc.gather(torch.tensor([total], device=acc.device)).mean())
        last_loss = loss_all
        done = step + 1
        if acc.is_main_process:
            lr = sched.get_last_lr()[0]
            rate = seen / max(time.time() - t0, 1e-9)
            if step % max(1, opts.log_every) == 0 or done == opts.steps:
                with metrics_path.open("a") as f:
                    f.write(json.dumps({"step": done, "loss": loss_all, "lr": lr, "samples_per_s": rate}) + "\n")
            if bar is not None:
                bar.set_postfix(loss=f"{loss_all:.4g}", lr=f"{lr:.2e}", samples_s=f"{rate:.1f}")
                bar.update(1)
        if done % max(1, opts.save_every) == 0 or done == opts.steps:
            acc.wait_for_everyone()
            if acc.is_main_process:
                save_checkpoint(run, done, raw_model, cfg.to_dict(), norm.to_dict(), data_spec,
                                {"optimizer": opt.state_dict(), "scheduler": sched.state_dict(), "step": done},
                                {"policy": opts.policy, "unidex_version": __version__,
                                 "lerobot_type": getattr(family, "lerobot_type", None)})
    if bar is not None:
        bar.close()
    acc.wait_for_everyone()
    summary = {"run": str(run), "steps": opts.steps, "final_loss": last_loss, "held_out": split_notes}
    if acc.is_main_process:
        _plot(metrics_path, run / "loss.png")
    acc.end_training()
    return summary


def raw_model_loss(model, raw_model, batch, g):
    """Call the policy's loss through the (possibly DDP-wrapped) module so gradients synchronise."""
    if model is raw_model:
        return raw_model.loss(batch, generator=g)
    return model(batch, generator=g)  # DDP wrapper: the policy's forward is its loss


def _seed(seed: int, step: int, micro: int, rank: int) -> int:
    import numpy as np

    return int(np.random.SeedSequence([seed, step, micro, rank]).generate_state(1)[0])


def _truncate_metrics(path: Path, step: int) -> None:
    """Keep the logged lines of steps <= ``step`` (a resumed run logs each later step once)."""
    if not path.is_file():
        return
    keep = []
    for line in path.read_text().splitlines():
        try:
            if json.loads(line)["step"] <= step:
                keep.append(line)
        except (json.JSONDecodeError, KeyError, TypeError):
            continue
    path.write_text("".join(k + "\n" for k in keep))


def _progress(opts: TrainOptions, start: int, main: bool):
    if not (opts.progress and main):
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=opts.steps, initial=start, desc="train", unit="step", dynamic_ncols=True)


def _plot(metrics: Path, out: Path) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    rows = [json.loads(line) for line in metrics.read_text().splitlines() if line.strip()]
    if not rows:
        return
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    ax.plot([r["step"] for r in rows], [r["loss"] for r in rows], lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("loss")
    ax.set_title(metrics.parent.name)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


def load_run_policy(run: str | Path, checkpoint: str | Path | None = None):
    """``(family, config, model, normalizer, run_info, checkpoint_dir)`` of a run's latest (or given) checkpoint."""
    from safetensors.torch import load_file

    from unidex_core import faas
    from unidex_core.policy.checkpoint import latest_checkpoint, read_json

    run = Path(run)
    ckpt = Path(checkpoint) if checkpoint else latest_checkpoint(run)
    if ckpt is None:
        raise InputError(f"{run}: no complete checkpoint under {run / 'checkpoints'}")
    meta = read_json(ckpt / "meta.json")
    family = _family(meta["policy"])
    cfg = family.config_from_dict(read_json(ckpt / "config.json"))
    norm = faas.Normalizer.from_dict(read_json(ckpt / "normalizer.json"))
    model = family.build(cfg, norm)
    model.load_state_dict(load_file(str(ckpt / "model.safetensors")))
    model.eval()
    info = read_json(run / "run.json") if (run / "run.json").is_file() else {}
    return family, cfg, model, norm, info, ckpt
