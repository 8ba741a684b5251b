"""Benchmark of ``unidex convert``: the per-step costs, the three speed targets of issue #16, the shared
sampling's coverage, and peak memory.

    python benchmarks/convert.py                      # figures of docs/conversion.md
    python benchmarks/convert.py --quick              # a smaller run (CI smoke)

Input: a synthetic two-hand RGB-D reach-and-grasp recording (:mod:`unidex_core.synthetic`) rendered once at
640x480 and stored in the H2O layout (a 150-frame clip by default: a HOT3D-Clips clip); the sequence folder is
copied to make more clips. Every measurement runs in a fresh subprocess (``--child``), so peak RSS (``VmHWM``
of /proc, Linux) is that run's own, and CPU time (user + system of the process and its workers) covers the
conversion only: imports, the reader, the meshes and the compiled kernels are loaded before the clock.

The baseline is the path of before, measured in the same run: ``UNIDEX_NUMBA=0`` (numpy kernels,
fpsample FPS), ``--fps exact`` and one run per hand (each hand re-reads and re-decodes the clip).

Printed: the per-step CPU of one hand (baseline, ``--fps exact``, ``--fps cover``: what ``auto`` takes for one
hand, ``--fps shared``); frames per CPU-second with clouds (one clip) and without (ten clips: per-clip costs weigh
there), and the CPU of eight hands over one hand's, each against its target; the coverage over exact FPS per hand
of the shared sampling (sampled as ``convert`` samples, the warm start carried through the clip) and of the cover
sampling; peak RSS for 1x and 10x the clips and 5x and 10x longer clips. Before the clock: imports (pyarrow too),
the reader, the meshes, the retargeting models, the kernels.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def make_input(root: Path, clips: int, frames: int, size: tuple[int, int], cache: dict) -> Path:
    """``clips`` copies of one synthetic two-hand sequence (``frames`` frames) under ``root`` in the H2O layout."""
    from unidex_core.synthetic import make_recording
    from unidex_sources.h2o.synthetic import write_h2o_recording

    key = (frames, size)
    if key not in cache:
        src = root.parent / f"_seq2_{frames}_{size[0]}x{size[1]}"
        if not src.exists():
            rec = make_recording(frames=frames, size=size, two_hands=True)
            import numpy as np

            write_h2o_recording(src, rec.rgb, rec.depth, rec.K, rec.T_world_camera, rec.keypoints,
                                labels=np.ones(frames, int), mask=rec.hand_mask, sequence="s/h/0")
        cache[key] = src / "s" / "h" / "0"
    for i in range(clips):
        dst = root / "subject1" / "h1" / str(i)
        if not dst.exists():
            shutil.copytree(cache[key], dst)
    return root


def _vm_hwm_mb(pid: str = "self") -> float:
    """Peak RSS of a process's own address space (``VmHWM``; unlike ``ru_maxrss`` it is not inherited
    across fork + exec from a bigger parent)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


class _ChildWatcher:
    """Polls the peak RSS of this process's children (the worker processes) while they live."""

    def __init__(self, period: float = 0.1):
        import threading

        self.peak = 0.0
        self._stop = threading.Event()
        self._period = period
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            for task in Path("/proc/self/task").glob("*/children"):
                try:
                    pids = task.read_text().split()
                except OSError:
                    continue
                for pid in pids:
                    v = _vm_hwm_mb(pid)
                    if v == v:
                        self.peak = max(self.peak, v)
            self._stop.wait(self._period)

    def stop(self) -> float:
        self._stop.set()
        self._thread.join()
        return self.peak


def _warm_kernels() -> None:
    """Load (or compile, the first time) the numba kernels before the clock, as a long conversion amortises it."""
    import numpy as np
    import scipy.stats  # noqa: F401  (the retargeter's multi-start seeds import it on first use: 3.4 s, once a process)

    from unidex_core.pointcloud.fps import numba_available

    if not numba_available():
        return
    from unidex_core.pointcloud import _kernels
    from unidex_core.pointcloud._fps_grid import grid_fps
    from unidex_core.pointcloud.render import render_depth

    rng = np.random.default_rng(0)
    x = rng.random((200, 3)).astype(np.float32)
    grid_fps(x, 20, [0])
    from unidex_core.pointcloud._cover import cover_around, cover_indices, cover_sample

    cover_indices(x, 20)
    cover_indices(rng.random((200, 6)).astype(np.float32)[:, :3], 20)  # the xyz view of a cloud, as convert passes
    cover_sample(rng.random((200, 6)).astype(np.float32)[:, :3], 20)  # the shared scene sample
    cover_around(x[20:], x[:20], 0.2, 30)  # a hand's open points (cover, then the FPS rest)
    grid_fps(x, 20, [0], return_distances=True, return_owner=True)
    cloud = rng.random((16, 6)).astype(np.float32)
    _kernels.open_points(cloud, np.arange(16, dtype=np.int64), np.zeros(16, np.int32), np.zeros(1, np.int32), 0,
                         np.zeros((4, 4), bool), (0, 3, 0, 3), cloud[:2], 0.0)
    _kernels.backproject_crop(np.ones((4, 4), np.float32), np.zeros((4, 4, 3), np.uint8), np.eye(3), 1.0, 1, None,
                              return_pixels=True)
    render_depth(np.array([[0, 0, 1.0], [0.1, 0, 1], [0, 0.1, 1]]), np.array([[0, 1, 2]]), np.eye(3) * 10, (8, 8))
    _kernels.merge(np.ones((4, 4), np.float32), np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4), bool),
                   np.ones((4, 4), np.float32), np.zeros(3, np.uint8))
    _kernels.all_finite(rng.random((20, 6)).astype(np.float32)[:, :3])
    from unidex_core.exchange._stats_kernels import moments

    moments(rng.random((20, 6)).astype(np.float32))
    moments(rng.random((20, 6)))
    from unidex_core.retarget._fingers_numba import solve_fingers

    c = {"W": np.zeros((1, 1, 3, 11)), "G": np.zeros((1, 1, 1)), "g0": np.zeros((1, 1)), "tip_p": np.zeros((1, 3))}
    z = np.zeros((1, 1, 1))
    solve_fingers(c, np.zeros((1, 1, 3)), z, z, z, np.zeros(1), np.zeros((1, 1)), np.ones((1, 1)),
                  np.zeros((1, 1), bool), 0.0, 1, 0.0, 0.0)


def steps_child(args) -> None:
    """Per-step CPU time of one hand's clouds (the in-process chain of ``convert``), as JSON."""
    import torch

    from unidex_core.pipeline.alignment import FrameInputs, _crop_box, robot_meshes_in_camera
    from unidex_core.pipeline.convert import _open_reader
    from unidex_core.pipeline.episode import EpisodeOptions, retarget_clip
    from unidex_core.pointcloud import align_frame
    from unidex_core.pointcloud.fps import farthest_point_sample, numba_available
    from unidex_core.pointcloud.merge import backproject, crop_box
    from unidex_core.pointcloud.pipeline import robot_depth_image
    from unidex_core.registry import get_registry

    torch.set_num_threads(1)
    _warm_kernels()
    reader = _open_reader("h2o", {})
    seq = next(iter(reader.sequences(args.input)))
    clip = next(iter(reader.clips(seq)))
    frames = list(clip.frames())
    spec = get_registry().hands.get(args.hand[0])
    opts = EpisodeOptions(points=args.points, fps=args.fps)
    box = _crop_box(None, opts, "h2o")
    t: dict[str, float] = {}

    @contextlib.contextmanager
    def clock(name):
        c = time.process_time()
        yield
        t[name] = t.get(name, 0.0) + time.process_time() - c

    retarget_clip(clip, spec, source="h2o", options=opts, frames=frames).robots(0, 1)  # one-time: model, meshes
    with clock("retarget (both sides)"):
        rc = retarget_clip(clip, spec, source="h2o", options=opts, frames=frames)
    with clock("pose robot meshes (batched FK)"):
        robots = rc.robots(0, rc.num_frames)
    shared = args.fps == "shared" and numba_available()
    from unidex_core.pointcloud.shared import ContinuationHint

    hint = ContinuationHint()  # as convert carries it through a clip's frames
    K, size = frames[0].K, frames[0].image_size
    for i in range(rc.num_frames):
        inp = FrameInputs(frames[int(rc.kept[i])])
        with clock("decode depth"):
            depth = inp.depth
        with clock("decode rgb"):
            rgb = inp.rgb
        with clock("human-hand mask"):
            mask = inp.mask
        with clock("render robot depth"):
            rd = robot_depth_image(robot_meshes_in_camera(spec, robots[i]), K, size)
        if shared:
            from unidex_core.pointcloud.shared import hand_cloud

            with clock("scene: merge, back-project, crop, cover + FPS (shared)"):
                sc = inp.scene(box, args.points, opts.max_depth)
            with clock("hand: hide, add robot, cover + FPS of open points"):
                hand_cloud(sc, rd, hint=hint)
        else:
            with clock("merge (z-buffer)"):
                al = align_frame(depth, rgb, K, human_mask=mask, robot_depth=rd)
            if numba_available():
                from unidex_core.pointcloud import _kernels

                with clock("back-project + crop (one compiled pass)"):
                    pts = _kernels.backproject_crop(al["depth"], al["rgb"], K, opts.max_depth, 1, box)
                if args.fps == "cover":
                    with clock("FPS (near-exact: cover, then exact FPS)"):
                        farthest_point_sample(pts, args.points, backend="cover")
                else:
                    with clock("FPS (exact, grid)"):
                        farthest_point_sample(pts, args.points)
            else:
                with clock("back-project"):
                    pts = backproject(al["depth"], al["rgb"], K, opts.max_depth)
                with clock("crop"):
                    pts = crop_box(pts, *box) if box is not None else pts
                with clock("FPS (exact, fpsample)"):
                    farthest_point_sample(pts, args.points)
    print(json.dumps({"frames": rc.num_frames, "steps_s": t}))


def child(args) -> None:
    """One conversion in this process; prints a JSON line of its measurements."""
    import torch  # noqa: F401  (imported before the clock starts, as the workers do in their initializer)

    from unidex_core.pipeline import ConvertConfig, EpisodeOptions, convert
    from unidex_core.pipeline.convert import _open_reader

    if args.workers == 1:
        torch.set_num_threads(1)  # one core: the per-core figure is the single-process one
    _open_reader("h2o", {})  # plugin discovery, imports and mesh loading before the clock
    import pyarrow  # noqa: F401  (the writer's imports)
    import pyarrow.parquet  # noqa: F401

    import unidex_core.pointcloud  # noqa: F401
    import unidex_core.retarget  # noqa: F401
    from unidex_core.kinematics import load_hand_model
    from unidex_core.kinematics.meshes import hand_geometry
    from unidex_core.registry import get_registry

    for h in args.hand:
        spec = get_registry().hands.get(h)
        for side in spec.sides:
            hand_geometry(spec, side)
            _ = load_hand_model(spec, side).finger_chains  # the retargeting model, once a process
    _warm_kernels()
    cfg = ConvertConfig(source="h2o", hands=tuple(args.hand), input=args.input, output=args.output,
                        episode=EpisodeOptions(points=args.points, fps=args.fps), workers=args.workers)
    c0 = time.process_time()
    ch0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    watcher = _ChildWatcher() if args.workers > 1 else None
    w0 = time.perf_counter()
    s = convert(cfg)
    wall = time.perf_counter() - w0
    worker_peak = watcher.stop() if watcher else None
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = time.process_time() - c0 + (ch.ru_utime - ch0.ru_utime) + (ch.ru_stime - ch0.ru_stime)
    print(json.dumps({"frames": s.frames, "episodes": s.episodes, "wall_s": wall, "cpu_s": cpu,
                      "rss_mb": _vm_hwm_mb(), "worker_rss_mb": worker_peak}))


def run_child(inp: Path, out: Path, hands, points: int, workers: int, fps: str = "shared", baseline: bool = False,
              mode: str = "--child") -> dict:
    """One measurement in a fresh process; ``baseline``: today's path (numpy kernels, fpsample, ``--fps exact``)."""
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, __file__, mode, "--input", str(inp), "--output", str(out), "--points", str(points),
           "--workers", str(workers), "--fps", "exact" if baseline else fps] + [a for h in hands for a in ("--hand", h)]
    env = {**os.environ, "OMP_NUM_THREADS": "1" if workers > 1 else os.environ.get("OMP_NUM_THREADS", "1")}
    if baseline:
        env["UNIDEX_NUMBA"] = "0"
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise SystemExit(f"child failed ({' '.join(cmd)}):\n{proc.stderr[-3000:]}")
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    shutil.rmtree(out, ignore_errors=True)
    return res


ALL_HANDS = ("ability", "allegro", "inspire", "leap", "oymotion", "shadow", "wuji", "xhand")
TARGETS = {"clouds": 20.0, "no_clouds": 1000.0, "eight_hands": 3.0}
"""The targets of issue #16 on this benchmark: frames per CPU-second with 10k-point clouds and without clouds
(one hand, two-hand 640x480 recordings), and the CPU of eight hands in one run over one hand."""


def coverage_check(inp: Path, hands, points: int, frames: int = 3) -> list[tuple[str, float, float, str, float]]:
    """Per hand, the worst ratio over ``frames`` frames of the shared cloud's coverage (largest distance from
    any point of the hand's merged cloud to the sample, scipy's KD-tree) to exact FPS's coverage; and the same
    worst ratio of the one-hand path's near-exact sampling (``--fps cover``) of the merged cloud.

    The shared clouds are sampled as ``convert`` samples them: every frame of the clip in order, with the
    warm start (``ContinuationHint``) carried from frame to frame; the ratio is measured on ``frames`` of them.
    Also returned: on how many frames the warm start was kept.
    """
    import numpy as np
    from scipy.spatial import cKDTree

    from unidex_core.pipeline.alignment import FrameInputs, _crop_box, robot_meshes_in_camera
    from unidex_core.pipeline.convert import _open_reader
    from unidex_core.pipeline.episode import EpisodeOptions, retarget_clip
    from unidex_core.pointcloud import _kernels, align_frame, farthest_point_sample, points_from_aligned
    from unidex_core.pointcloud.pipeline import robot_depth_image
    from unidex_core.pointcloud.shared import ContinuationHint, hand_cloud
    from unidex_core.registry import get_registry

    reader = _open_reader("h2o", {})
    clip = next(iter(reader.clips(next(iter(reader.sequences(str(inp)))))))
    fr = list(clip.frames())
    opts = EpisodeOptions(points=points)
    box = _crop_box(None, opts, "h2o")
    out = []
    for hand in hands:
        spec = get_registry().hands.get(hand)
        rc = retarget_clip(clip, spec, source="h2o", options=opts, frames=fr)
        picks = np.linspace(0, rc.num_frames - 1, min(frames, rc.num_frames)).round().astype(int)
        robots = rc.robots(0, rc.num_frames)
        worst, cov_exact, worst_cover = 0.0, 0.0, 0.0
        hint = ContinuationHint()
        for t in range(int(picks[-1]) + 1):
            f = fr[int(rc.kept[t])]
            inp_f = FrameInputs(f)
            rd = robot_depth_image(robot_meshes_in_camera(spec, robots[t]), f.K, f.image_size)
            shared = hand_cloud(inp_f.scene(box, points, opts.max_depth), rd, hint=hint)
            if t not in picks:
                continue
            al = align_frame(inp_f.depth, inp_f.rgb, f.K, human_mask=inp_f.mask, robot_depth=rd)
            merged = _kernels.backproject_crop(al["depth"], al["rgb"], f.K, opts.max_depth, 1, box)
            exact = points_from_aligned(al, f.K, box=box, n_points=points)
            ce = cKDTree(exact[:, :3]).query(merged[:, :3])[0].max()
            cs = cKDTree(shared[:, :3]).query(merged[:, :3])[0].max()
            cover = farthest_point_sample(merged, points, backend="cover")[0]
            cc = cKDTree(cover[:, :3]).query(merged[:, :3])[0].max()
            worst_cover = max(worst_cover, cc / ce)
            if cs / ce > worst:
                worst, cov_exact = cs / ce, ce
        out.append((hand, worst, cov_exact, f"warm start kept on {hint.kept} of {hint.tried} frames", worst_cover))
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--steps-child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--input")
    ap.add_argument("--output")
    ap.add_argument("--hand", action="append", default=None, help="hand(s) of the one-hand runs (default: shadow)")
    ap.add_argument("--points", type=int, default=10000)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--fps", default="auto", choices=["auto", "shared", "cover", "exact"], help=argparse.SUPPRESS)
    ap.add_argument("--frames", type=int, default=150,
                    help="frames of the throughput clip (two-hand recording; 150 = a HOT3D-Clips clip, 5 s at 30 fps)")
    ap.add_argument("--mem-frames", type=int, default=20, help="frames per clip of the memory runs")
    ap.add_argument("--clips", type=int, default=2, help="clips of the 1x memory run (10x runs 10 times as many)")
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--quick", action="store_true", help="8-frame clips, 1 clip in the 1x run, no memory section")
    ap.add_argument("--no-memory", action="store_true", help="skip the peak-RSS section")
    ap.add_argument("--keep", help="work folder to keep (default: a temporary one)")
    args = ap.parse_args(argv)
    args.hand = args.hand or ["shadow"]
    if args.child:
        child(args)
        return
    if args.steps_child:
        steps_child(args)
        return
    if args.quick:
        args.frames, args.mem_frames, args.clips, args.no_memory = 8, 8, 1, True
    width, height = (int(v) for v in args.size.split("x"))
    size = (width, height)
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="unidex-bench-convert-"))
    work.mkdir(parents=True, exist_ok=True)
    cache: dict = {}
    cores = os.cpu_count() or 1
    print(f"unidex convert benchmark: synthetic two-hand H2O recording {size[0]}x{size[1]}, a {args.frames}-frame "
          f"clip, "
          f"hand {','.join(args.hand)}, {args.points} points; {cores} CPU core(s) (python {sys.version.split()[0]})")
    print("baseline = the exact-FPS, hand-by-hand path of before (UNIDEX_NUMBA=0: numpy kernels and fpsample; "
          "--fps exact; one run per hand)")
    t = time.perf_counter()
    n_through = 1
    through = make_input(work / "through", n_through, args.frames, size, cache)
    print(f"input rendered and written in {time.perf_counter() - t:.1f} s\n")

    def per_core(r):
        return r["frames"] / r["cpu_s"]

    print("per-step CPU, ms per frame (one hand, one clip; one-time model and mesh loading excluded)")
    clip0 = through / "subject1" / "h1" / "0"
    st_old = run_child(clip0, work / "out", args.hand, args.points, 1, baseline=True, mode="--steps-child")
    st_exact = run_child(clip0, work / "out", args.hand, args.points, 1, fps="exact", mode="--steps-child")
    st_cover = run_child(clip0, work / "out", args.hand, args.points, 1, fps="cover", mode="--steps-child")
    st_shared = run_child(clip0, work / "out", args.hand, args.points, 1, fps="shared", mode="--steps-child")
    for label, st in (("baseline (numpy kernels, fpsample)", st_old),
                      ("new, --fps exact", st_exact),
                      ("new, --fps cover (what auto takes for one hand)", st_cover),
                      ("new, --fps shared (auto with several hands; the scene part is paid once per frame)",
                       st_shared)):
        print(f"  {label}:")
        for k, v in st["steps_s"].items():
            print(f"    {k:<48} {1e3 * v / st['frames']:8.2f}")
        print(f"    {'sum':<48} {1e3 * sum(st['steps_s'].values()) / st['frames']:8.2f}")

    print("\nthroughput (frames per CPU-second: user + system time of the process and its workers)")
    print(f"  {'run':<46} {'frames':>6} {'CPU s':>7} {'baseline':>9} {'new':>9} {'ratio':>6} {'target':>7}")
    res = {}
    # without clouds a frame costs well under a millisecond, so the per-clip costs weigh: measured on 10 clips
    # (each its own sequence), as a dataset has many
    n_many = 1 if args.quick else 10
    many = make_input(work / "through_many", n_many, args.frames, size, cache)
    # CPU time on a shared VM varies by up to a third from run to run: the cloud runs, one hand and eight hands,
    # are repeated in turn and each target takes the median
    reps = 1 if args.quick else 3
    old = run_child(many, work / "out", args.hand, 0, 1, baseline=True)
    new = run_child(many, work / "out", args.hand, 0, 1, fps="auto")
    res["no_clouds"] = (old, new)
    old1 = run_child(through, work / "out", args.hand, args.points, 1, baseline=True)
    ones, eights = [], []
    for _ in range(reps):
        ones.append(run_child(through, work / "out", args.hand, args.points, 1, fps="auto"))
        eights.append(run_child(through, work / "out", list(ALL_HANDS), args.points, 1, fps="auto"))
    one_new = sorted(ones, key=lambda r: r["cpu_s"])[len(ones) // 2]
    res["clouds"] = (old1, one_new)
    for name, key in ((f"no point clouds, 1 hand, {n_many} clip(s)", "no_clouds"),
                      (f"{args.points} points, 1 hand" + (f" (median of {reps})" if reps > 1 else ""), "clouds")):
        old, new = res[key]
        print(f"  {name:<46} {new['frames']:>6} {new['cpu_s']:>7.2f} {per_core(old):>9.1f} {per_core(new):>9.1f} "
              f"{per_core(new) / per_core(old):>6.2f} {TARGETS[key]:>7.0f}  "
              f"{'met' if per_core(new) >= TARGETS[key] else 'NOT met'}")
    if reps > 1:
        print("    one hand, each run: " + ", ".join(f"{per_core(r):.1f}" for r in ones) + " frames/CPU-s")
    one = res["clouds"]
    old8 = sum(run_child(through, work / "out", [h], args.points, 1, baseline=True)["cpu_s"] for h in ALL_HANDS)
    ratios = [e["cpu_s"] / o["cpu_s"] for o, e in zip(ones, eights, strict=True)]
    r_old, r_new = old8 / one[0]["cpu_s"], sorted(ratios)[len(ratios) // 2]
    new8 = sorted(eights, key=lambda r: r["cpu_s"])[len(eights) // 2]
    print(f"  eight hands with clouds, CPU over one hand's: baseline {r_old:.2f}x, new {r_new:.2f}x"
          f"{f' (median of {reps} runs in turn: ' + ', '.join(f'{r:.2f}' for r in ratios) + ')' if reps > 1 else ''} "
          f"(target <= {TARGETS['eight_hands']:.0f}x: {'met' if r_new <= TARGETS['eight_hands'] else 'NOT met'}); "
          f"new eight-hand run {new8['frames'] / new8['cpu_s']:.1f} frames/CPU-s over all hands")

    print("\ncoverage (largest distance from any merged-cloud point to the sample), worst of 3 frames, over exact "
          "FPS's (target <= 1.05): the shared sampling (several hands), and cover (one hand)")
    for hand, ratio, ce, warm, rc in coverage_check(through, ALL_HANDS, args.points):
        print(f"  {hand:<9} shared {ratio:6.3f}  cover {rc:6.3f}  (exact {1e3 * ce:.2f} mm; shared: {warm})")

    if not args.no_memory:
        print("\npeak RSS (driving process; with point clouds, 1 process)")
        mem = []
        mf = args.mem_frames
        for name, clips, frames in (("1x clips", args.clips, mf), ("10x clips", 10 * args.clips, mf),
                                    ("1 clip, 5x longer", 1, 5 * mf), ("1 clip, 10x longer", 1, 10 * mf)):
            inp = make_input(work / f"mem_{clips}_{frames}", clips, frames, size, cache)
            r = run_child(inp, work / "out", args.hand, args.points, 1)
            mem.append((name, clips, frames, r))
            print(f"  {name:<20} {clips:>3} clip(s) x {frames:>3} frames: {r['rss_mb']:7.0f} MB")
        base = mem[0][3]["rss_mb"]
        print(f"  ratio 10x clips / 1x: {mem[1][3]['rss_mb'] / base:.2f}; 5x longer clip / 1x: "
              f"{mem[2][3]['rss_mb'] / base:.2f}; 10x longer / 5x longer: "
              f"{mem[3][3]['rss_mb'] / mem[2][3]['rss_mb']:.2f}")
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
