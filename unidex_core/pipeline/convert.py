"""``unidex convert``: plan per-(clip, hand) tasks, run them on an executor, commit episodes atomically.

A task (:class:`Task`) names one clip of one sequence and one hand; the tasks of one clip (its
hands) form a job (:func:`plan_jobs`). :func:`run_job` is the whole job and runs wherever the
executor puts it: it re-opens the source reader (cached per process, one sequence's clips at a
time), retargets the clip for each hand (:func:`~.episode.retarget_clip`) and streams its frames
once for all of them (:func:`~.episode.stream_episodes`: images decoded, the human hand masked and
the scene sampled once per frame), point clouds computed batch by batch, into one
:class:`~unidex_core.exchange.EpisodeSpool` file per hand under the dataset's spool folder. It
returns small picklable :class:`TaskResult` objects (the
:class:`~unidex_core.exchange.SpooledEpisode`, drop counts, residuals); the driving process alone
owns the :class:`~unidex_core.exchange.DatasetWriter` and commits each spooled episode with
``commit_spooled``.

Executors: ``"local"`` (in-process), ``"processes"`` (``workers > 1``: a spawn
``ProcessPoolExecutor``) and ``"ray"`` (the same function as a Ray remote task; optional extra
``ray``; the spool folder must be visible to every Ray node, i.e. the output on a shared file
system for a multi-node cluster). Results are committed in plan order with at most
``2 * workers`` jobs in flight, so memory stays bounded and the dataset (episode order, indices,
arrays) is the same whatever the executor. Re-running with ``resume=True`` skips the episodes the
dataset's journal says are committed; a killed run leaves only complete episodes behind.
"""

from __future__ import annotations

import contextlib
import json
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core.errors import InputError, UnidexError
from unidex_core.pipeline.episode import EpisodeOptions, retarget_clip, stream_episodes
from unidex_core.specs import Offset

__all__ = ["ConvertConfig", "ConvertSummary", "Task", "TaskResult", "ResidualStats", "convert", "plan_tasks",
           "run_task", "run_job", "plan_jobs", "spacing_warning", "EXECUTORS"]


@dataclass(frozen=True)
class ConvertConfig:
    source: str
    hands: tuple[str, ...]
    input: str
    output: str
    reader_options: dict[str, Any] = field(default_factory=dict)
    calibrations: dict[str, dict[str, Offset]] = field(default_factory=dict)
    """hand -> side -> offset (from calibration files); missing: the hand's per-source default."""
    calibration_ik: dict[str, dict[str, dict[str, float]]] = field(default_factory=dict)
    """hand -> side -> retargeting weights tuned with the calibration (its ``ik`` field)."""
    calibration_files: dict[str, str] = field(default_factory=dict)
    episode: EpisodeOptions = EpisodeOptions()
    workers: int = 1
    executor: str = "local"
    resume: bool = False
    overwrite: bool = False
    fps: float | None = None
    """Dataset frame rate; default: the first clip's, rounded to an integer (LeRobot stores an int)."""


@dataclass(frozen=True)
class Task:
    """One unit of work: a clip of a sequence, for one hand (picklable)."""

    sequence: str
    clip_id: str
    hand: str
    frames: int = 0
    """Frames of the clip (for progress; the episode may keep fewer)."""

    @property
    def key(self) -> str:
        return f"{self.sequence}/{self.clip_id}/{self.hand}"


@dataclass
class TaskResult:
    """What a task sends back to the driving process (small and picklable)."""

    key: str
    hand: str
    spooled: Any = None
    """The :class:`~unidex_core.exchange.SpooledEpisode`, or ``None`` (no valid frame, or an error)."""
    frames: int = 0
    dropped: dict[str, int] = field(default_factory=dict)
    masked: dict[str, int] = field(default_factory=dict)
    residual_mm: np.ndarray | None = None
    """``(T, 10)`` float32 per-fingertip residuals of the written frames (NaN where absent)."""
    error: str | None = None
    spacing: str | None = None
    """A warning when the clip's frames are not evenly spaced in time (see :func:`spacing_warning`)."""

    @classmethod
    def failed(cls, key: str, hand: str, err: BaseException) -> TaskResult:
        """The result of a task that raised a data error (kept in ``error``; nothing committed)."""
        return cls(key, hand, error=f"{type(err).__name__}: {err}")


def spacing_warning(timestamps_s, fps: float) -> str | None:
    """A warning when frame intervals stray from even spacing (some < 0.5x or > 1.5x the median).

    LeRobot's timestamps are ``frame_index / fps``; uneven source frames (interleaved camera streams,
    dropped frames) would be stored at the wrong times.
    """
    d = np.diff(np.asarray(timestamps_s, dtype=np.float64))
    if len(d) < 2:
        return None
    med = float(np.median(d))
    if med <= 0 or (d.min() >= 0.5 * med and d.max() <= 1.5 * med):
        return None
    return (f"uneven frame spacing: intervals {1e3 * d.min():.2f}..{1e3 * d.max():.2f} ms, median {1e3 * med:.2f} ms "
            f"(stored at {1e3 / fps:.2f} ms: timestamps are frame_index / fps); a reader option may select one "
            f"evenly sampled stream")


@dataclass
class ConvertSummary:
    episodes: int = 0
    skipped_existing: int = 0
    tasks: int = 0
    frames: int = 0
    dropped: dict[str, int] = field(default_factory=dict)
    """Reason -> frames not written."""
    masked: dict[str, int] = field(default_factory=dict)
    """Reason -> frames written with the mask off."""
    skipped_clips: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    """Tasks that raised a data error (not committed; ``--resume`` retries them)."""
    per_hand: dict[str, dict[str, Any]] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    fps: float = 0.0
    seconds: float = 0.0
    output: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


class ResidualStats:
    """Bounded-memory residual statistics (count, mean, max, histogram quantiles at 0.05 mm)."""

    STEP, TOP = 0.05, 2000.0

    def __init__(self) -> None:
        self.hist = np.zeros(int(self.TOP / self.STEP) + 1, dtype=np.int64)
        self.n, self.total, self.max = 0, 0.0, 0.0

    def add(self, r: np.ndarray | None) -> None:
        if r is None:
            return
        r = np.asarray(r, dtype=np.float64)
        r = r[np.isfinite(r)]
        if not len(r):
            return
        self.n += len(r)
        self.total += float(r.sum())
        self.max = max(self.max, float(r.max()))
        np.add.at(self.hist, np.minimum((r / self.STEP).astype(np.int64), len(self.hist) - 1), 1)

    def quantile(self, q: float) -> float | None:
        if not self.n:
            return None
        k = int(np.searchsorted(np.cumsum(self.hist), q * self.n, side="left"))
        return min((k + 0.5) * self.STEP, self.max)

    def result(self) -> dict[str, float | None]:
        return {"residual_mm_mean": self.total / self.n if self.n else None,
                "residual_mm_p95": self.quantile(0.95), "residual_mm_max": self.max if self.n else None}


def _open_reader(source: str, options: dict):
    from unidex_core.sources import open_reader

    return open_reader(source, **{k: v for k, v in options.items() if v is not None})


@dataclass
class _Plan:
    tasks: list[Task]
    fps: float | None = None
    fps_values: dict[float, int] = field(default_factory=dict)
    has_depth: bool = False
    sequence_meta: dict[str, dict] = field(default_factory=dict)
    reference_frames: dict[str, str] = field(default_factory=dict)
    """sequence id -> what its ``Frame.T_world_camera`` is (:func:`~unidex_core.sources.reference_frame`)."""

    @property
    def reference_frame(self) -> str:
        """The FAAS reference frame of every sequence, or a pointer to the per-sequence names when they differ."""
        from unidex_core.sources.records import CAMERA_FRAME

        names = sorted(set(self.reference_frames.values()))
        if len(names) == 1:
            return names[0]
        return "per sequence (sequences.<id>.reference_frame)" if names else CAMERA_FRAME


def plan_tasks(reader, root: str, hands: Iterable[str], problems: list | None = None) -> _Plan:
    """All (clip, hand) tasks under ``root`` in a deterministic order (sequence id, clip order, hand order).

    No clip is kept: a task is re-resolved by :func:`run_task` from (sequence id, clip id).
    ``problems``: when given, ``reader.problems(root)`` is added to it; a
    :class:`~unidex_core.sources.BaseSourceReader` (with its own ``problems``) checks each sequence right before
    its clips are listed, so a sequence is parsed once for both (its parse cache keeps only the last few).
    """
    from unidex_core.sources import BaseSourceReader
    from unidex_core.sources.records import reference_frame

    hands = list(hands)
    plan = _Plan([])
    found: list = [] if problems is None else problems
    # a reader that writes its own problems() may check only a root: ask it for the root, as before
    per_sequence = problems is not None and isinstance(reader, BaseSourceReader) \
        and type(reader).problems is BaseSourceReader.problems
    if problems is not None and not per_sequence:
        found.extend(reader.problems(root))
    sequences = reader.sequences(root)
    if per_sequence and not sequences:
        found.extend(reader.problems(root))  # what the reader says of a root without sequences
    for seq in sequences:
        if per_sequence:
            found.extend(reader.problems(seq))
        for clip in reader.clips(seq):
            meta = clip.sequence.meta or seq.meta  # a clip's sequence carries what reading it found out
            plan.reference_frames[seq.id] = reference_frame(reader, clip)
            if meta:
                plan.sequence_meta[seq.id] = dict(meta)
            fps = float(clip.fps)
            plan.fps = fps if plan.fps is None else plan.fps
            plan.fps_values[round(fps, 3)] = plan.fps_values.get(round(fps, 3), 0) + 1
            if not plan.has_depth:
                first = next(iter(clip.frames()), None)
                plan.has_depth = first is not None and first.depth is not None
            for hand in hands:
                plan.tasks.append(Task(seq.id, clip.clip_id, hand, clip.num_frames))
    if len(set(plan.reference_frames.values())) > 1:  # name each sequence's frame where they differ
        for sid, name in plan.reference_frames.items():
            plan.sequence_meta.setdefault(sid, {})["reference_frame"] = name
    return plan


# -- the task function (runs in workers) --------------------------------------------------------
_cache: dict = {}


def _reader_key(cfg: ConvertConfig) -> tuple:
    return cfg.source, cfg.input, json.dumps(cfg.reader_options, sort_keys=True, default=str)


def _use_reader(cfg: ConvertConfig, reader) -> None:
    """Make ``reader`` (open on ``cfg``'s source and options) this process's cached reader of ``cfg.input``.

    The driving process runs the local executor's tasks with the reader that planned them, so the
    sequences it parsed while checking and planning are not parsed again.
    """
    _cache.clear()
    _cache.update(rkey=_reader_key(cfg), reader=reader, sequences={s.id: s for s in reader.sequences(cfg.input)})


def _clip_for(cfg: ConvertConfig, task: Task):
    """``(clip, frames)`` of a task; the reader, its sequences and one sequence's clips are cached per process."""
    if _cache.get("rkey") != _reader_key(cfg):
        _use_reader(cfg, _open_reader(cfg.source, cfg.reader_options))
    if _cache.get("seq") != task.sequence:
        seq = _cache["sequences"].get(task.sequence)
        if seq is None:
            raise InputError(f"sequence '{task.sequence}' is no longer found under {cfg.input}")
        _cache.update(seq=task.sequence, clips={c.clip_id: c for c in _cache["reader"].clips(seq)}, frames=None)
    clip = _cache["clips"].get(task.clip_id)
    if clip is None:
        raise InputError(f"clip '{task.clip_id}' of sequence '{task.sequence}' is no longer found under {cfg.input}")
    cached = _cache.get("frames")
    if cached is None or cached[0] != task.clip_id:  # frames hold lazy loaders: cheap to keep for the next hand
        cached = (task.clip_id, list(clip.frames()))
        _cache["frames"] = cached
    return clip, cached[1]


def run_task(cfg: ConvertConfig, task: Task, spool_args: dict) -> TaskResult:
    """Build one episode into a spool file (``EpisodeSpool(**spool_args, key=task.key)``): :func:`run_job` of one
    task."""
    return run_job(cfg, [task], spool_args)[0]


def run_job(cfg: ConvertConfig, tasks: list[Task], spool_args: dict) -> list[TaskResult]:
    """Build the episodes of several hands of ONE clip, each into its spool file, reading the clip once.

    Every hand is retargeted, then the clip's frames are streamed once for all of them
    (:func:`~.episode.stream_episodes`): decoding, the human-hand mask and the scene's point sample are
    shared, each hand adds its own robot (:mod:`unidex_core.pointcloud.shared`). Data errors
    (:class:`~unidex_core.errors.UnidexError`, ``OSError``) are returned in ``TaskResult.error`` (per
    hand for the retargeting; for every hand of the job when reading a frame fails), so one broken
    clip does not stop the conversion; anything else raises, leaving no spool file behind.
    """
    from unidex_core.exchange import POINTCLOUD, EpisodeSpool
    from unidex_core.registry import get_registry

    if len({(t.sequence, t.clip_id) for t in tasks}) > 1:
        raise ValueError("run_job: the tasks of a job must share one clip")
    try:
        clip, frames = _clip_for(cfg, tasks[0])
    except (UnidexError, OSError) as err:
        return [TaskResult.failed(t.key, t.hand, err) for t in tasks]
    with_video = any(f.get("dtype") == "video" for f in spool_args["features"].values())
    with_pc = POINTCLOUD in spool_args["features"]
    # the conversion's hands, not the job's tasks, decide the sampling: a hand resumed alone in a job of its
    # own (its clip's other hands committed before a kill) is sampled as in the uninterrupted run
    options = replace(cfg.episode, fps=_job_sampling(cfg.episode, len(cfg.hands)))
    results: list[TaskResult] = []
    live: list[tuple[int, Any, Any]] = []  # (result index, retargeted clip, frame function)
    for task in tasks:
        try:
            spec = get_registry().hands.get(task.hand)
            rc = retarget_clip(clip, spec, offsets=cfg.calibrations.get(task.hand), source=cfg.source,
                               options=cfg.episode, key=task.key, frames=frames,
                               retarget_overrides=cfg.calibration_ik.get(task.hand))
            results.append(TaskResult(task.key, task.hand, frames=rc.num_frames, dropped=dict(rc.dropped),
                                      masked=dict(rc.masked), residual_mm=rc.frames["retarget.residual_mm"],
                                      spacing=spacing_warning(rc.stats["source_timestamps"], round(clip.fps) or 1)))
            if rc.num_frames == 0:
                continue
            fn = None
            if with_video or with_pc:  # point cloud and images from one robot render per frame
                from unidex_core.pipeline.alignment import make_frame_fn

                fn = make_frame_fn(spec, cfg.source, options, pointcloud=with_pc, warm_start=True)  # frames in order
            live.append((len(results) - 1, rc, fn))
        except (UnidexError, OSError) as err:
            results.append(TaskResult.failed(task.key, task.hand, err))
    if not live:
        return results
    spools = [EpisodeSpool(**spool_args, key=results[i].key) for i, _, _ in live]
    try:
        stream_episodes([rc for _, rc, _ in live], frames, spools, [fn for _, _, fn in live], options)
        for (i, rc, _), spool in zip(live, spools, strict=True):
            results[i].spooled = spool.finish(rc.task)
    except (UnidexError, OSError) as err:
        for spool in spools:
            spool.abort()
        for i, _, _ in live:
            results[i] = TaskResult.failed(results[i].key, results[i].hand, err)
    except BaseException:
        for spool in spools:
            spool.abort()
        raise
    return results


def plan_jobs(tasks: list[Task]) -> list[list[Task]]:
    """Consecutive tasks of one clip (its hands, in plan order) as one job: the clip is read once for them."""
    jobs: list[list[Task]] = []
    for t in tasks:
        if jobs and (jobs[-1][0].sequence, jobs[-1][0].clip_id) == (t.sequence, t.clip_id):
            jobs[-1].append(t)
        else:
            jobs.append([t])
    return jobs


def _image_plan(reader, root: str, cfg: ConvertConfig, fps: int) -> tuple[list, dict | None, ConvertConfig]:
    """The video features, the ``images`` block of ``meta/unidex.json`` and the task config for ``--images``.

    The first frame of each sequence gives its image size and intrinsics; a source without colour
    images gets no image feature (a problem line says so).
    """
    from unidex_core.exchange import video_feature
    from unidex_core.pipeline.alignment import image_keys
    from unidex_core.pointcloud.image import ROBOT_ALBEDO, square_crop_box, square_intrinsics

    size = int(cfg.episode.image_size)
    camera = str(getattr(reader, "camera_name", None) or cfg.episode.camera)
    intr: dict[str, dict] = {}
    for seq in reader.sequences(root):
        for clip in reader.clips(seq):
            first = next(iter(clip.frames()), None)
            if first is None or first.rgb is None:
                continue
            w, h = (int(v) for v in first.image_size)
            intr[seq.id] = {"source_size": [w, h], "crop": list(square_crop_box(w, h)),
                            "K_source": np.asarray(first.K, dtype=float).round(9).tolist(),
                            "K": square_intrinsics(first.K, w, h, size).round(9).tolist()}
            break
    if not intr:
        return [], None, replace(cfg, episode=replace(cfg.episode, image_size=0, raw_images=False))
    task_cfg = replace(cfg, episode=replace(cfg.episode, camera=camera))
    keys = [k for k in image_keys(task_cfg.episode) if k]
    features = [video_feature(k, size, size, fps) for k in keys]
    ks = {json.dumps(v["K"]) for v in intr.values()}
    block = {
        "camera": camera, "features": keys, "size": [size, size],
        "content": {keys[0]: "after visual alignment: human hand removed (nearest-pixel fill), robot hand "
                             "z-merged with the scene depth and Lambert-shaded (head light)",
                    **({keys[1]: "the source frame"} if len(keys) > 1 else {})},
        "square": "centre crop to the largest square, then area-average resize to size x size "
                  "(no padding, no stretching)",
        "robot_albedo": list(ROBOT_ALBEDO),
        "K": json.loads(next(iter(ks))) if len(ks) == 1 else "per sequence (images.intrinsics.<id>.K)",
        "intrinsics": intr,
        "codec": features[0].info["video.codec"],
        "files": "one mp4 per episode per feature",
    }
    return features, block, task_cfg


def _worker_init() -> None:
    """Worker processes: one intra-op thread each (the processes are the parallelism)."""
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - torch is a hard need of retargeting anyway
        pass


# -- executors: (cfg, jobs, window, spool_args) -> iterator of (task, result) in task order -----------
def _run_local(cfg, jobs, window, spool_args) -> Iterator[tuple[Task, TaskResult]]:
    for job in jobs:
        yield from zip(job, run_job(cfg, job, spool_args), strict=True)


def _run_processes(cfg, jobs, window, spool_args):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(max_workers=cfg.workers, mp_context=mp.get_context("spawn"), initializer=_worker_init)
    try:
        yield from _in_flight(jobs, window, lambda j: pool.submit(run_job, cfg, j, spool_args), lambda f: f.result())
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _in_flight(jobs, window: int, submit: Callable, result: Callable) -> Iterator[tuple[Task, TaskResult]]:
    """Run ``jobs`` with at most ``window`` submitted at once (``submit(job) -> handle``, ``result(handle) ->
    [TaskResult]``); yields ``(task, result)`` in job order, so commits stay in plan order."""
    pending: deque = deque()
    it = iter(jobs)
    for j in it:
        pending.append((j, submit(j)))
        if len(pending) >= window:
            break
    while pending:
        j, handle = pending.popleft()
        res = result(handle)
        nxt = next(it, None)
        if nxt is not None:
            pending.append((nxt, submit(nxt)))
        yield from zip(j, res, strict=True)


def _ray_task(cwd: str, cfg: ConvertConfig, job: list[Task], spool_args: dict) -> list[TaskResult]:
    """:func:`run_job` in the driver's working directory ``cwd`` where the node has it.

    A Ray worker starts in its raylet's folder, not the driver's, so a relative path left in the
    config (a reader option such as ``mano_dir``) would name another file there.
    """
    import os

    with contextlib.suppress(OSError):
        os.chdir(cwd)
    return run_job(cfg, job, spool_args)


def _run_ray(cfg, jobs, window, spool_args):
    import os
    import sys

    from unidex_core._optional import require

    ray = require("ray", "the Ray executor (--executor ray)")
    # the input, output and spool folder as absolute paths: every node opens them (a shared file system)
    cfg = replace(cfg, input=os.path.abspath(cfg.input), output=os.path.abspath(cfg.output))
    spool_args = {**spool_args, "spool_dir": os.path.abspath(spool_args["spool_dir"])}
    with contextlib.ExitStack() as stack:
        if not ray.is_initialized():
            # this driver's Ray prints the raylet's messages ("A worker died ...") on stdout: they go to
            # stderr while it runs, since stdout is the command's (``--json``)
            stack.enter_context(contextlib.redirect_stdout(sys.stderr))
            address = os.environ.get("RAY_ADDRESS")
            if address:  # an existing cluster (e.g. RAY_ADDRESS=auto or ray://head:10001)
                ray.init(address=address, log_to_driver=False)
            else:  # a local Ray with --workers CPUs
                ray.init(num_cpus=max(1, cfg.workers), include_dashboard=False, log_to_driver=False)
            stack.callback(ray.shutdown)  # before stdout is given back
        # a task whose worker process or node dies is run again, up to 3 times (Ray's default, stated):
        # the attempt that died leaves at most a spool file, which no result names and close() removes
        remote = ray.remote(num_cpus=1, max_retries=3, name="run_task")(_ray_task)
        cwd = os.getcwd()
        cfg_ref = ray.put(cfg)
        yield from _in_flight(jobs, window, lambda j: remote.remote(cwd, cfg_ref, j, spool_args), ray.get)


EXECUTORS: dict[str, Callable] = {"local": _run_local, "processes": _run_processes, "ray": _run_ray}


def _job_sampling(options: EpisodeOptions, hands: int) -> str:
    """``shared``, ``cover`` or ``exact`` for a conversion of ``hands`` hands
    (:func:`~.alignment.sampling_mode`)."""
    from unidex_core.pipeline.alignment import sampling_mode

    return sampling_mode(options.fps, hands)


def _sampling(options: EpisodeOptions, hands: int) -> str:
    """How the clouds are sampled, as ``meta/unidex.json`` records it (``pointcloud.sampling``)."""
    mode = _job_sampling(options, hands)
    if mode == "shared":
        return ("shared: the scene FPS-sampled once per frame, each hand continuing FPS over what it changes, "
                "warm-started through each clip")
    if mode == "cover":
        return "cover: near-exact FPS of each hand's merged cloud (a greedy cover, then exact FPS)"
    return "exact: exact FPS of each hand's merged cloud"


def _fold(summary: ConvertSummary, residuals: ResidualStats, writer, task: Task, res: TaskResult) -> None:
    """Commit one task's episode (if any) and add its counts to the summary."""
    hs = summary.per_hand.setdefault(task.hand, {"episodes": 0, "frames": 0})
    if res.spacing:
        line = f"warning: {task.sequence}/{task.clip_id}: {res.spacing}"
        if line not in summary.problems:  # once per clip, not per hand
            summary.problems.append(line)
    for reason, k in res.dropped.items():
        summary.dropped[reason] = summary.dropped.get(reason, 0) + k
    if res.error is not None:
        summary.failed.append(f"{task.key}: {res.error}")
        return
    if res.spooled is None:
        summary.skipped_clips.append(f"{task.key}: no valid hand frames")
        return
    writer.commit_spooled(res.spooled)
    for reason, k in res.masked.items():
        summary.masked[reason] = summary.masked.get(reason, 0) + k
    summary.episodes += 1
    summary.frames += res.frames
    hs["episodes"] += 1
    hs["frames"] += res.frames
    residuals.add(res.residual_mm)


def convert(cfg: ConvertConfig, progress: Callable[[dict], None] | None = None) -> ConvertSummary:
    """Run a conversion; returns the summary. The dataset is finalised when every task ran.

    Raises :class:`~unidex_core.errors.InputError` for an unreadable input folder, a source that
    finds no clip, or an output folder the writer refuses (another dataset without
    ``resume``/``overwrite``).
    """
    from unidex_core import __version__
    from unidex_core.errors import UnknownNameError
    from unidex_core.exchange import DatasetWriter, faas_features
    from unidex_core.registry import get_registry

    t0 = time.perf_counter()
    reg = get_registry()
    specs = [reg.hands.get(h) for h in cfg.hands]
    reg.sources.get(cfg.source)
    root = Path(cfg.input)
    if not root.is_dir():
        raise InputError(f"--input {cfg.input}: not a readable folder")
    try:
        next(root.iterdir(), None)
    except OSError as err:
        raise InputError(f"--input {cfg.input}: not a readable folder ({err.strerror})") from None
    executor = cfg.executor if cfg.executor != "local" or cfg.workers <= 1 else "processes"
    if executor not in EXECUTORS:
        raise UnknownNameError("executor", executor, EXECUTORS)
    reader = _open_reader(cfg.source, cfg.reader_options)
    summary = ConvertSummary(output=cfg.output)
    problems: list = []
    plan = plan_tasks(reader, cfg.input, cfg.hands, problems)
    summary.problems = [str(p) for p in problems]
    tasks = plan.tasks
    if not tasks:
        raise InputError(f"--input {cfg.input}: the {cfg.source} reader found no clips"
                         + (f" ({len(summary.problems)} problem(s): {summary.problems[0]})"
                            if summary.problems else ""))
    assert plan.fps is not None  # set with the first clip, and there are clips
    source_fps = float(cfg.fps or plan.fps)
    fps = max(1, int(round(source_fps)))
    if abs(fps - source_fps) > 1e-3:
        summary.problems.append(f"warning: the source's {source_fps:.3f} fps is stored as {fps} fps (LeRobot "
                                f"stores an integer rate; timestamps are frame_index / {fps})")
    other = {f: k for f, k in plan.fps_values.items() if abs(f - source_fps) > 1e-3}
    if other:
        summary.problems.append(f"warning: {sum(other.values())} clip(s) have another frame rate "
                                f"({', '.join(f'{f:g}' for f in sorted(other))} fps) than the dataset's {fps}")
    summary.fps = fps
    with_pc = cfg.episode.points > 0 and plan.has_depth
    features = faas_features(pointcloud_points=cfg.episode.points if with_pc else None, camera_pose=True)
    task_cfg = cfg if with_pc or cfg.episode.points == 0 else replace(cfg, episode=replace(cfg.episode, points=0))
    images_meta = None
    if cfg.episode.image_size > 0:
        video_features, images_meta, task_cfg = _image_plan(reader, cfg.input, task_cfg, fps)
        features += video_features
        if images_meta is None:
            summary.problems.append(f"warning: --images: the {cfg.source} reader gives no colour images here; "
                                    f"no image feature is written")
    info_extra = {
        "unidex_version": __version__,
        "source": cfg.source,
        "hands": list(cfg.hands),
        "sides": sorted({s for sp in specs for s in sp.sides}),
        "calibration": {h: {s: o.as_vector() for s, o in d.items()} for h, d in cfg.calibrations.items()},
        "calibration_ik": cfg.calibration_ik,
        "calibration_files": cfg.calibration_files,
        "default_offsets": {sp.name: {s: sp.resolve_offset(s, cfg.source).as_vector() for s in sp.sides}
                            for sp in specs},
        "pointcloud": {"points": cfg.episode.points if with_pc else 0, "max_depth": cfg.episode.max_depth,
                       "frame": plan.reference_frame, "sampling": _sampling(cfg.episode, len(cfg.hands))},
        # what observation.T_world_camera places: the source camera, or what the reader says it is
        "faas_reference_frame": plan.reference_frame,
        # observation.state wrists: T_camera_wrist; action wrists: T_world_wrist (next frame); camera: T_world_camera
        "frames": {"state": "camera", "action": "world", "camera_pose": "observation.T_world_camera"},
        "data": "human",
        "source_fps": source_fps,
        "reader_options": cfg.reader_options,
        "retarget": cfg.episode.retarget,
        # what each source reader knows of its sequences (subject, task ids, capture settings ...)
        "sequences": plan.sequence_meta,
    }
    if images_meta is not None:
        info_extra["images"] = images_meta
    info_extra = json.loads(json.dumps(info_extra, default=str))  # tuples -> lists, as stored: resume compares them
    writer = DatasetWriter(cfg.output, fps=fps, features=features, robot_type="+".join(cfg.hands),
                           info_extra=info_extra, resume=cfg.resume, overwrite=cfg.overwrite)
    try:
        done = set(writer.committed_keys)
        todo = [t for t in tasks if t.key not in done]
        summary.tasks = len(tasks)
        summary.skipped_existing = len(tasks) - len(todo)
        frames_total = sum(t.frames for t in todo)
        window = max(1, 2 * max(1, cfg.workers))
        residuals = {h: ResidualStats() for h in cfg.hands}
        n_done = frames_seen = 0
        if executor == "local":
            _use_reader(task_cfg, reader)
        stream = EXECUTORS[executor](task_cfg, plan_jobs(todo), window, writer.spool_args())
        with contextlib.closing(stream):  # closing it stops the workers before the writer lets go of the folder
            for task, res in stream:
                n_done += 1
                frames_seen += task.frames
                _fold(summary, residuals[task.hand], writer, task, res)
                if progress is not None:
                    progress({"done": n_done, "total": len(todo), "task": task.key, "frames": summary.frames,
                              "frames_seen": frames_seen, "frames_total": frames_total,
                              "elapsed": time.perf_counter() - t0})
        if writer.num_episodes:
            writer.finalize()
        else:
            writer.close()
            first = (summary.failed or summary.skipped_clips or ["?"])[0]
            raise InputError(f"--input {cfg.input}: no episode could be written ({len(summary.skipped_clips)} "
                             f"task(s) without a valid hand frame, {len(summary.failed)} failed; first: {first})")
    finally:
        writer.close()
    for hand in cfg.hands:
        summary.per_hand.setdefault(hand, {"episodes": 0, "frames": 0}).update(residuals[hand].result())
    summary.seconds = time.perf_counter() - t0
    return summary
