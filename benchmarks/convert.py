"""Benchmark of ``unidex convert``: throughput with and without point clouds at 640x480, and peak memory.

    python benchmarks/convert.py                      # figures of docs/conversion.md
    python benchmarks/convert.py --quick              # a smaller run (CI smoke)

Input: a synthetic RGB-D reach-and-grasp recording (:mod:`unidex_core.synthetic`) rendered once at
640x480 and stored in the H2O layout; the sequence folder is copied to make more clips (one clip
per sequence). Every measurement runs in a fresh subprocess (``--child``), so peak RSS
(``VmHWM`` of /proc, Linux) is that run's own, and CPU time covers the conversion only (imports and the reader
warm-up happen before the clock starts).

Printed: frames/s (wall), frames/s per core (frames / CPU seconds of the process and its workers),
ms per frame; peak RSS of the driving process (and of the largest worker) for 1x and 10x the
number of clips and for 5x and 10x longer clips, with the ratios.
"""

from __future__ import annotations

import argparse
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
    """``clips`` copies of one synthetic sequence (``frames`` frames) under ``root`` in the H2O layout."""
    from unidex_core.synthetic import make_recording
    from unidex_sources.h2o.synthetic import write_h2o_recording

    key = (frames, size)
    if key not in cache:
        src = root.parent / f"_seq_{frames}_{size[0]}x{size[1]}"
        if not src.exists():
            rec = make_recording(frames=frames, size=size)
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


def child(args) -> None:
    """One conversion in this process; prints a JSON line of its measurements."""
    import torch  # noqa: F401  (imported before the clock starts, as the workers do in their initializer)

    from unidex_core.pipeline import ConvertConfig, EpisodeOptions, convert
    from unidex_core.pipeline.convert import _open_reader

    if args.workers == 1:
        torch.set_num_threads(1)  # one core: the per-core figure is the single-process one
    _open_reader("h2o", {})  # plugin discovery, imports and mesh loading before the clock
    import unidex_core.pointcloud  # noqa: F401
    import unidex_core.retarget  # noqa: F401
    from unidex_core.kinematics.meshes import hand_geometry
    from unidex_core.registry import get_registry

    for h in args.hand:
        spec = get_registry().hands.get(h)
        for side in spec.sides:
            hand_geometry(spec, side)
    cfg = ConvertConfig(source="h2o", hands=tuple(args.hand), input=args.input, output=args.output,
                        episode=EpisodeOptions(points=args.points), workers=args.workers)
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


def run_child(inp: Path, out: Path, hands, points: int, workers: int) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, __file__, "--child", "--input", str(inp), "--output", str(out), "--points", str(points),
           "--workers", str(workers)] + [a for h in hands for a in ("--hand", h)]
    env = {**os.environ, "OMP_NUM_THREADS": "1" if workers > 1 else os.environ.get("OMP_NUM_THREADS", "1")}
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise SystemExit(f"child failed ({' '.join(cmd)}):\n{proc.stderr[-3000:]}")
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    shutil.rmtree(out, ignore_errors=True)
    return res


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--input")
    ap.add_argument("--output")
    ap.add_argument("--hand", action="append", default=None, help="hand(s) (default: shadow)")
    ap.add_argument("--points", type=int, default=10000)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--frames", type=int, default=20, help="frames per clip")
    ap.add_argument("--clips", type=int, default=2, help="clips of the 1x memory run (10x runs 10 times as many)")
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--quick", action="store_true", help="8-frame clips, 1 clip in the 1x run")
    ap.add_argument("--keep", help="work folder to keep (default: a temporary one)")
    args = ap.parse_args(argv)
    args.hand = args.hand or ["shadow"]
    if args.child:
        child(args)
        return
    if args.quick:
        args.frames, args.clips = 8, 1
    width, height = (int(v) for v in args.size.split("x"))
    size = (width, height)
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="unidex-bench-convert-"))
    work.mkdir(parents=True, exist_ok=True)
    cache: dict = {}
    cores = os.cpu_count() or 1
    print(f"unidex convert benchmark: synthetic H2O recording {size[0]}x{size[1]}, {args.frames} frames/clip, "
          f"hand {','.join(args.hand)}, {args.points} points; {cores} CPU core(s) (python {sys.version.split()[0]})")
    t = time.perf_counter()
    n_through = 2 * max(2, args.clips)
    through = make_input(work / "through", n_through, args.frames, size, cache)
    print(f"input rendered and written in {time.perf_counter() - t:.1f} s\n")

    print("throughput")
    print(f"  {'run':<34} {'frames':>6} {'wall s':>7} {'frames/s':>9} {'frames/s/core':>14} {'ms/frame/core':>14}")
    rows = [("no point clouds, 1 process", 0, 1), (f"{args.points} points, 1 process", args.points, 1)]
    if cores >= 2:
        rows.append((f"{args.points} points, --workers 2", args.points, 2))
    tput = {}
    for name, pts, workers in rows:
        r = run_child(through, work / "out", args.hand, pts, workers)
        fps_core = r["frames"] / r["cpu_s"]
        tput[name] = r
        print(f"  {name:<34} {r['frames']:>6} {r['wall_s']:>7.2f} {r['frames'] / r['wall_s']:>9.1f} "
              f"{fps_core:>14.1f} {1000 / fps_core:>14.1f}")

    print(f"  ({n_through} clips; --workers 2 includes the workers' start-up: spawn, imports, mesh loading)")
    print("\npeak RSS (driving process; with point clouds, 1 process)")
    mem = []
    for name, clips, frames in (("1x clips", args.clips, args.frames), ("10x clips", 10 * args.clips, args.frames),
                                ("1 clip, 5x longer", 1, 5 * args.frames), ("1 clip, 10x longer", 1, 10 * args.frames)):
        inp = make_input(work / f"mem_{clips}_{frames}", clips, frames, size, cache)
        r = run_child(inp, work / "out", args.hand, args.points, 1)
        mem.append((name, clips, frames, r))
        print(f"  {name:<20} {clips:>3} clip(s) x {frames:>3} frames: {r['rss_mb']:7.0f} MB")
    base = mem[0][3]["rss_mb"]
    print(f"  ratio 10x clips / 1x: {mem[1][3]['rss_mb'] / base:.2f}; 5x longer clip / 1x: "
          f"{mem[2][3]['rss_mb'] / base:.2f}; 10x longer / 5x longer: {mem[3][3]['rss_mb'] / mem[2][3]['rss_mb']:.2f}")
    if cores >= 2:
        r = run_child(work / f"mem_{10 * args.clips}_{args.frames}", work / "out", args.hand, args.points, 2)
        print(f"  10x clips, --workers 2: driver {r['rss_mb']:.0f} MB, largest worker {r['worker_rss_mb']:.0f} MB")
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
