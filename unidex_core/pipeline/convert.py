"""``unidex convert``: plan per-(clip, hand) tasks, run them on an executor, commit episodes atomically.

Executors: ``"local"`` (in-process), ``"processes"`` (``--workers N`` local processes) and
``"ray"`` (the same task function as a Ray remote; the optional ``ray`` extra). The writer lives in
the driving process only; results are committed in plan order, with at most ``2 * workers`` tasks
in flight, so memory stays bounded and the dataset is the same whatever the executor.
Re-running with ``resume=True`` skips the episodes the dataset's journal says are committed.
"""

from __future__ import annotations

import json
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core.errors import InputError
from unidex_core.pipeline.episode import EpisodeData, EpisodeOptions, build_episode
from unidex_core.specs import Offset

__all__ = ["ConvertConfig", "ConvertSummary", "Task", "convert", "plan_tasks", "run_task"]


@dataclass(frozen=True)
class ConvertConfig:
    source: str
    hands: tuple[str, ...]
    input: str
    output: str
    reader_options: dict[str, Any] = field(default_factory=dict)
    calibrations: dict[str, dict[str, Offset]] = field(default_factory=dict)
    """hand -> side -> offset (from calibration files); missing: the hand's per-source default."""
    calibration_files: dict[str, str] = field(default_factory=dict)
    episode: EpisodeOptions = EpisodeOptions()
    workers: int = 1
    executor: str = "local"
    resume: bool = False
    overwrite: bool = False
    fps: float | None = None


@dataclass(frozen=True)
class Task:
    """One unit of work: a clip of a sequence, for one hand (picklable)."""

    sequence: str
    clip_id: str
    hand: str

    @property
    def key(self) -> str:
        return f"{self.sequence}/{self.clip_id}/{self.hand}"


@dataclass
class ConvertSummary:
    episodes: int = 0
    skipped_existing: int = 0
    frames: int = 0
    dropped: dict[str, int] = field(default_factory=dict)
    skipped_clips: list[str] = field(default_factory=list)
    per_hand: dict[str, dict[str, Any]] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    seconds: float = 0.0
    output: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


def _open_reader(source: str, options: dict):
    from unidex_core.registry import get_registry

    spec = get_registry().sources.get(source)
    factory = spec.load()
    return factory(**{k: v for k, v in options.items() if v is not None})


def plan_tasks(reader, root: str, hands: Iterable[str]) -> tuple[list[Task], dict[tuple[str, str], Any]]:
    """All (clip, hand) tasks under ``root`` in a deterministic order, and the clips by (sequence, clip_id)."""
    clips = {}
    tasks = []
    for clip in reader.clips(root):
        clips[(clip.sequence.id, clip.clip_id)] = clip
        for hand in hands:
            tasks.append(Task(clip.sequence.id, clip.clip_id, hand))
    return tasks, clips


# -- the task function (runs in workers) --------------------------------------------------------
_worker_cache: dict = {}


def run_task(cfg: ConvertConfig, task: Task) -> EpisodeData:
    """Build the episode of one task; re-opens the reader (cached per process)."""
    from unidex_core.registry import get_registry

    key = (cfg.source, cfg.input, json.dumps(cfg.reader_options, sort_keys=True, default=str))
    if key not in _worker_cache:
        reader = _open_reader(cfg.source, cfg.reader_options)
        _, clips = plan_tasks(reader, cfg.input, [])
        _worker_cache.clear()
        _worker_cache[key] = (reader, clips)
    reader, clips = _worker_cache[key]
    clip = clips[(task.sequence, task.clip_id)]
    spec = get_registry().hands.get(task.hand)
    pc_fn = None
    if cfg.episode.points > 0:
        from unidex_core.pipeline.alignment import make_pointcloud_fn

        pc_fn = make_pointcloud_fn(spec, cfg.source, cfg.episode)
    return build_episode(clip, spec, offsets=cfg.calibrations.get(task.hand), source=cfg.source,
                         options=cfg.episode, pointcloud_fn=pc_fn, key=task.key)


def _run_ray(cfg, tasks, window):
    from unidex_core._optional import require

    ray = require("ray", "the Ray executor")
    if not ray.is_initialized():
        ray.init(num_cpus=max(1, cfg.workers), include_dashboard=False, log_to_driver=False)
    remote = ray.remote(run_task)
    pending: deque = deque()
    it = iter(tasks)
    for t in it:
        pending.append((t, remote.remote(cfg, t)))
        if len(pending) >= window:
            break
    while pending:
        t, ref = pending.popleft()
        yield t, ray.get(ref)
        nxt = next(it, None)
        if nxt is not None:
            pending.append((nxt, remote.remote(cfg, nxt)))


def _run_processes(cfg, tasks, window):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(max_workers=cfg.workers, mp_context=ctx) as pool:
        pending: deque = deque()
        it = iter(tasks)
        for t in it:
            pending.append((t, pool.submit(run_task, cfg, t)))
            if len(pending) >= window:
                break
        while pending:
            t, fut = pending.popleft()
            yield t, fut.result()
            nxt = next(it, None)
            if nxt is not None:
                pending.append((nxt, pool.submit(run_task, cfg, nxt)))


def _run_local(cfg, tasks, window):
    for t in tasks:
        yield t, run_task(cfg, t)


EXECUTORS: dict[str, Callable] = {"local": _run_local, "processes": _run_processes, "ray": _run_ray}


def convert(cfg: ConvertConfig, progress: Callable[[dict], None] | None = None) -> ConvertSummary:
    """Run a conversion; returns the summary. The dataset is finalised only when every task ran."""
    from unidex_core import __version__
    from unidex_core.exchange import DatasetWriter, faas_features
    from unidex_core.registry import get_registry

    t0 = time.perf_counter()
    reg = get_registry()
    specs = [reg.hands.get(h) for h in cfg.hands]
    reg.sources.get(cfg.source)
    root = Path(cfg.input)
    if not root.is_dir():
        raise InputError(f"--input {cfg.input}: not a readable folder")
    executor = cfg.executor if cfg.executor != "local" or cfg.workers <= 1 else "processes"
    if executor not in EXECUTORS:
        from unidex_core.errors import UnknownNameError

        raise UnknownNameError("executor", executor, EXECUTORS)
    reader = _open_reader(cfg.source, cfg.reader_options)
    summary = ConvertSummary(output=cfg.output)
    summary.problems = [str(p) for p in reader.problems(root)]
    tasks, clips = plan_tasks(reader, cfg.input, cfg.hands)
    if not tasks:
        raise InputError(f"--input {cfg.input}: the {cfg.source} reader found no clips"
                         + (f" ({len(summary.problems)} problem(s): {summary.problems[0]})" if summary.problems else ""))
    fps = cfg.fps or float(next(iter(clips.values())).fps)
    with_pc = cfg.episode.points > 0 and any(_clip_has_depth(c) for c in clips.values())
    features = faas_features(pointcloud_points=cfg.episode.points if with_pc else None)
    episode_cfg = cfg if with_pc or cfg.episode.points == 0 else _without_points(cfg)
    info_extra = {
        "unidex_version": __version__,
        "source": cfg.source,
        "hands": list(cfg.hands),
        "sides": sorted({s for sp in specs for s in sp.sides}),
        "calibration": {h: {s: o.as_vector() for s, o in d.items()} for h, d in cfg.calibrations.items()},
        "calibration_files": cfg.calibration_files,
        "default_offsets": {sp.name: {s: sp.side(s).offset_for(cfg.source).as_vector() for s in sp.sides}
                            for sp in specs},
        "pointcloud": {"points": cfg.episode.points if with_pc else 0, "max_depth": cfg.episode.max_depth},
    }
    writer = DatasetWriter(cfg.output, fps=fps, features=features, robot_type="+".join(cfg.hands),
                           info_extra=info_extra, resume=cfg.resume, overwrite=cfg.overwrite)
    done = set(writer.committed_keys)
    todo = [t for t in tasks if t.key not in done]
    summary.skipped_existing = len(tasks) - len(todo)
    window = max(1, 2 * max(1, cfg.workers))
    n_done = 0
    for task, ep in EXECUTORS[executor](episode_cfg, todo, window):
        n_done += 1
        hs = summary.per_hand.setdefault(task.hand, {"episodes": 0, "frames": 0, "residual_mm": []})
        for reason, k in ep.dropped.items():
            summary.dropped[reason] = summary.dropped.get(reason, 0) + k
        if ep.num_frames == 0:
            summary.skipped_clips.append(f"{task.key}: no valid hand frames")
        else:
            ew = writer.begin_episode(task.key)
            ew.add_frames(ep.frames)
            ew.commit(ep.task)
            summary.episodes += 1
            summary.frames += ep.num_frames
            hs["episodes"] += 1
            hs["frames"] += ep.num_frames
            r = ep.frames["retarget.residual_mm"]  # (T, 10): right then left fingers
            if np.isfinite(r).any():
                hs["residual_mm"].append(r[np.isfinite(r)])
        if progress is not None:
            progress({"done": n_done, "total": len(todo), "task": task.key, "frames": summary.frames,
                      "elapsed": time.perf_counter() - t0})
    writer.finalize()
    for hs in summary.per_hand.values():
        r = np.concatenate(hs.pop("residual_mm")) if hs["residual_mm"] else np.zeros(0)
        hs["residual_mm_mean"] = float(r.mean()) if len(r) else None
        hs["residual_mm_p95"] = float(np.percentile(r, 95)) if len(r) else None
        hs["residual_mm_max"] = float(r.max()) if len(r) else None
    summary.seconds = time.perf_counter() - t0
    return summary


def _clip_has_depth(clip) -> bool:
    for f in clip.frames():
        return f.depth is not None
    return False


def _without_points(cfg: ConvertConfig) -> ConvertConfig:
    from dataclasses import replace

    return replace(cfg, episode=replace(cfg.episode, points=0))
