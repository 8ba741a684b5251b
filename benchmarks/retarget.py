"""Retargeting benchmark (issue 4): our batched fingertip IK against PyBullet and dex-retargeting.

Every method solves the same targets in one run: a smooth random joint trajectory inside the joint
limits (each independent joint a sum of three low-frequency sines mapped into the central 90 % of
its range; mimic joints follow their masters), fingertips through our FK
(:func:`unidex_core.kinematics.load_hand_model`), plus Gaussian noise (sigma 2 mm per axis, about
3.2 mm mean magnitude). Targets are in the hand's base frame (zero dummy-base offset, identity wrist).

Methods:

* ``ours``: :class:`~unidex_core.retarget.SequenceRetargeter` with the default
  :class:`~unidex_core.retarget.RetargetConfig` (``ours-frame``: the stateless per-frame
  :meth:`Retargeter.solve` on the same batch; ``ours-raw``: the sequence pass with
  ``smoothing_s=0``, which fits the noisy targets, noise included; ``ours-1start``: the sequence pass
  with ``n_starts=1``, keyframes from the rest pose only, the in-run baseline of the multi-start's cost);
* ``pybullet``: ``calculateInverseKinematics2`` with the official UniDex settings (1000 iterations,
  residual 1e-3, damping 0.1, warm start from the previous frame, clip afterwards; hands with mimic
  joints use the official loop: 50 outer x 5 inner iterations, slaves overwritten, best kept);
* ``dex``: dex-retargeting's position optimizer (``RetargetingConfig(type="position")``, its default
  Huber loss / ``norm_delta`` / NLopt SLSQP settings, no low-pass filter as in its offline position
  configs; mimic joints through its ``MimicJointKinematicAdaptor``, so the independent joints are
  its ``target_joint_names``).

One evaluator scores every method: our float64 FK on the full joint vector each method returned.
Peers are optional (``pip install 'unidex-core[bench]'``); a missing one is reported and skipped.

Usage::

    python benchmarks/retarget.py                    # 2,000 frames, allegro inspire shadow
    python benchmarks/retarget.py --quick            # 300 frames, one timing run
    python benchmarks/retarget.py --hands allegro --frames 500 --methods ours,pybullet
    python benchmarks/retarget.py --hand-toml path/to/hand.toml --hands myhand   # a hand not installed
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
REFERENCE_URDF = REPO.parent / "shared" / "reference" / "unidex-official" / "urdf" / "base"
METHODS = ("ours", "ours-1start", "ours-frame", "ours-raw", "pybullet", "dex")
FPS = 30.0


# --- targets ---------------------------------------------------------------------------------------
@dataclass
class Problem:
    hand: str
    side: str
    q_gt: np.ndarray  # (N, n) actuated joints, mimic included
    tips_gt: np.ndarray  # (N, m, 3) base frame, metres
    tips: np.ndarray  # (N, m, 3) noisy targets
    joint_names: tuple[str, ...]
    tip_links: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    n_independent: int


def smooth_trajectory(lo: np.ndarray, hi: np.ndarray, frames: int, rng: np.random.Generator,
                      n_sines: int = 3, f_range: tuple[float, float] = (0.05, 0.6), fill: float = 0.9) -> np.ndarray:
    """``(frames, k)`` joint values: a sum of ``n_sines`` random sines per joint (30 fps) in the central ``fill``."""
    k = len(lo)
    t = np.arange(frames)[:, None] / FPS
    s = np.zeros((frames, k))
    for _ in range(n_sines):
        f = rng.uniform(f_range[0], f_range[1], k)
        phase = rng.uniform(0, 2 * np.pi, k)
        w = rng.uniform(0.3, 1.0, k)
        s += w * np.sin(2 * np.pi * f * t + phase)
    s /= np.maximum(np.abs(s).max(axis=0), 1e-12)  # in [-1, 1]
    return (lo + hi) / 2 + fill / 2 * (hi - lo) * s


def make_problem(spec, side: str, frames: int, seed: int, noise_mm: float) -> Problem:
    import torch

    from unidex_core.kinematics import load_hand_model

    model = load_hand_model(spec, side)
    z = smooth_trajectory(model.lower_ind, model.upper_ind, frames, np.random.default_rng(seed))
    q = model.mimic.expand(z)
    tips_gt = model.fingertips(torch.as_tensor(q, dtype=torch.float64)).numpy()
    noise = np.random.default_rng(seed + 1000).normal(0.0, noise_mm / 1000.0, tips_gt.shape)
    return Problem(spec.name, side, q, tips_gt, tips_gt + noise, model.joint_names, model.tip_links,
                   model.lower.copy(), model.upper.copy(), model.n_independent)


# --- scoring ---------------------------------------------------------------------------------------
@dataclass
class Row:
    method: str
    hand: str
    fps: float | None = None  # frames / median wall-clock seconds
    fps_cpu: float | None = None  # frames / median process CPU seconds (robust to other jobs on the machine)
    err_mm: tuple[float, float, float] | None = None  # mean, p95, max vs noisy targets
    gt_err_mm: tuple[float, float, float] | None = None  # vs noise-free tips
    limit_viol: tuple[int, float] | None = None  # entries beyond a limit by > 1e-9 rad, largest excess
    mimic_err: float | None = None
    jitter: float | None = None  # mean |q_t - q_{t-1}|, rad/frame
    note: str = ""
    skipped: str | None = None
    timings: list[float] = field(default_factory=list)
    cpu_timings: list[float] = field(default_factory=list)


def score(row: Row, prob: Problem, q: np.ndarray, spec, seconds: tuple[list[float], list[float]]) -> Row:
    import torch

    from unidex_core.kinematics import load_hand_model

    model = load_hand_model(spec, prob.side)
    q = np.asarray(q, dtype=np.float64)
    ok = np.isfinite(q).all(axis=1)
    p = np.full(prob.tips.shape, np.nan)
    p[ok] = model.fingertips(torch.as_tensor(q[ok], dtype=torch.float64)).numpy()
    e = np.linalg.norm(p - prob.tips, axis=-1) * 1000
    eg = np.linalg.norm(p - prob.tips_gt, axis=-1) * 1000
    stats = lambda a: (float(np.nanmean(a)), float(np.nanpercentile(a, 95)), float(np.nanmax(a)))  # noqa: E731
    excess = np.maximum(prob.lower - q, q - prob.upper)
    excess = np.where(np.isfinite(excess), excess, 0.0)
    mimic = np.abs(q - model.mimic.expand(model.mimic.reduce(q)))
    wall, cpu = seconds
    row.fps, row.fps_cpu = len(q) / float(np.median(wall)), len(q) / float(np.median(cpu))
    row.timings, row.cpu_timings = [float(s) for s in wall], [float(s) for s in cpu]
    row.err_mm, row.gt_err_mm = stats(e), stats(eg)
    row.limit_viol = (int((excess > 1e-9).sum()), float(max(excess.max(), 0.0)))
    row.mimic_err = float(np.nanmax(mimic)) if ok.any() else float("nan")
    row.jitter = float(np.nanmean(np.abs(np.diff(q, axis=0))))
    if not ok.all():
        row.note = (row.note + f" {int((~ok).sum())} frames without a solution").strip()
    return row


def timed(fn, repeats: int):
    """Run ``fn`` ``repeats`` times; returns (last result, (wall seconds, process CPU seconds) per run)."""
    out, wall, cpu = None, [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return out, (wall, cpu)


# --- ours ------------------------------------------------------------------------------------------
def run_ours(spec, prob: Problem, repeats: int, per_frame: bool = False, **config):
    from unidex_core.retarget import RetargetConfig, SequenceRetargeter
    from unidex_core.specs import Offset

    rt = RetargetConfig(hand=spec, side=prob.side, offset=Offset(), **config).build()
    T = np.broadcast_to(np.eye(4), (len(prob.tips), 4, 4))
    rt.solve(prob.tips[:8], T[:8])  # warm-up: torch kernels, constants (setup, not timed)
    if per_frame:
        res, secs = timed(lambda: rt.solve(prob.tips, T), repeats)
        note = f"Retargeter.solve (stateless, {rt.config.n_starts} starts)"
    else:
        res, secs = timed(lambda: SequenceRetargeter(rt).process(prob.tips, T), repeats)
        note = "SequenceRetargeter, " + (", ".join(f"{k}={v}" for k, v in config.items()) or "default config")
    conv = float(res.converged.mean() * 100)
    return res.q, secs, f"{note}; {conv:.1f} % converged"


# --- PyBullet --------------------------------------------------------------------------------------
class _quiet_fds:
    """Silence C-level stdout/stderr (pybullet's URDF importer prints a warning per link without inertia)."""

    def __enter__(self):
        sys.stdout.flush()
        sys.stderr.flush()
        self._saved = [os.dup(1), os.dup(2)]
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.dup2(null, 2)
        os.close(null)

    def __exit__(self, *exc):
        for fd, saved in zip((1, 2), self._saved, strict=True):
            os.dup2(saved, fd)
            os.close(saved)


def peer_urdf(spec, side: str) -> tuple[Path, str]:
    """Our URDF for the peers; the reference URDF only if ours is missing (kinematics are identical)."""
    ours = spec.urdf_path(side)
    if ours.is_file():
        return ours, "our URDF"
    ref = REFERENCE_URDF / spec.name.capitalize() / side / "main.urdf"
    if ref.is_file():
        return ref, "reference URDF (ours missing)"
    raise FileNotFoundError(f"no URDF for {spec.name}/{side}: {ours} is missing")


def run_pybullet(spec, prob: Problem, repeats: int):
    import pybullet as pb

    urdf, which = peer_urdf(spec, prob.side)
    with _quiet_fds():
        cid = pb.connect(pb.DIRECT)
    try:
        with _quiet_fds():
            body = pb.loadURDF(str(urdf), useFixedBase=True, physicsClientId=cid)
        nj = pb.getNumJoints(body, physicsClientId=cid)
        infos = [pb.getJointInfo(body, j, physicsClientId=cid) for j in range(nj)]
        movable = [j for j in range(nj) if infos[j][2] in (pb.JOINT_REVOLUTE, pb.JOINT_PRISMATIC)]
        name_of = {j: infos[j][1].decode() for j in range(nj)}
        link_of = {infos[j][12].decode(): j for j in range(nj)}
        order = [prob.joint_names.index(name_of[j]) for j in movable]  # pybullet DoF k -> our joint index
        tips = [link_of[t] for t in prob.tip_links]
        lower = np.array([infos[j][8] for j in movable])
        upper = np.array([infos[j][9] for j in movable])
        ranges = np.where(np.isfinite(upper - lower), upper - lower, 2.0).tolist()
        damping = [0.1] * nj
        # mimic relations (pybullet ignores <mimic>): slave DoF -> (master DoF, multiplier, offset)
        mm = spec.urdf_info(prob.side).mimic
        dof_of = {name_of[j]: k for k, j in enumerate(movable)}
        mimic = [(dof_of[s], dof_of[m.master], m.multiplier, m.offset) for s, m in mm.items()]

        def set_q(q):
            for k, j in enumerate(movable):
                pb.resetJointState(body, j, float(q[k]), physicsClientId=cid)

        def ik(target, iters):
            rest = [pb.getJointState(body, j, physicsClientId=cid)[0] for j in range(nj)]
            return np.array(pb.calculateInverseKinematics2(
                body, tips, target, lowerLimits=lower.tolist(), upperLimits=upper.tolist(), jointRanges=ranges,
                restPoses=rest, jointDamping=damping, maxNumIterations=iters, residualThreshold=1e-3,
                physicsClientId=cid))

        def tip_error(target):
            st = pb.getLinkStates(body, tips, computeForwardKinematics=True, physicsClientId=cid)
            return float(sum(np.linalg.norm(np.array(s[4]) - t) for s, t in zip(st, target, strict=True)))

        # FK agreement check (not timed): our FK vs pybullet's at ground-truth frame 0
        set_q(prob.q_gt[0][order])
        st = pb.getLinkStates(body, tips, computeForwardKinematics=True, physicsClientId=cid)
        fk_gap = float(np.abs(np.array([s[4] for s in st]) - prob.tips_gt[0]).max())

        def solve_all():
            out = np.empty((len(prob.tips), len(movable)))
            set_q(np.clip(np.zeros(len(movable)), lower, upper))
            for f, target in enumerate(prob.tips):
                target = target.tolist()
                if not mimic:
                    q = np.clip(ik(target, 1000), lower, upper)
                else:
                    best, best_err = None, np.inf
                    for _ in range(50):
                        q = np.clip(ik(target, 5), lower, upper)
                        for s, m, mult, off in mimic:
                            q[s] = q[m] * mult + off
                        q = np.clip(q, lower, upper)
                        set_q(q)
                        err = tip_error(target)
                        if err < best_err:
                            best, best_err = q.copy(), err
                        if err < 1e-3 * len(tips):
                            break
                    q = best
                set_q(q)  # warm start of the next frame
                out[f] = q
            return out

        q_pb, secs = timed(solve_all, repeats)
    finally:
        pb.disconnect(cid)
    q = np.empty_like(q_pb)
    q[:, order] = q_pb
    loop = "official mimic loop 50x5" if mimic else "1000 iterations"
    return q, secs, f"{which}; {loop}; FK gap vs ours {fk_gap * 1000:.1e} mm"


# --- dex-retargeting -------------------------------------------------------------------------------
def run_dex(spec, prob: Problem, repeats: int):
    import warnings

    from dex_retargeting.retargeting_config import RetargetingConfig

    urdf, which = peer_urdf(spec, prob.side)
    info = spec.urdf_info(prob.side)
    kwargs = dict(type="position", urdf_path=str(urdf), target_link_names=list(prob.tip_links),
                  target_link_human_indices=np.arange(len(prob.tip_links)), add_dummy_free_joint=False,
                  low_pass_alpha=1.0)  # 1 = no filter (its offline position configs); 0.1 lags 14-23 mm
    if info.mimic:  # dex-retargeting optimises the independent joints and fills slaves by its adaptor
        kwargs["target_joint_names"] = list(info.independent_joints)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cfg = RetargetingConfig(**kwargs)

        def solve_all():
            rt = cfg.build()  # fresh state: starts at mid-range like every first frame
            return np.stack([rt.retarget(t) for t in prob.tips.astype(np.float32)]), rt.joint_names

        cfg.build()  # warm-up (URDF parse, pinocchio model): setup, not timed
        (q_dex, names), secs = timed(solve_all, repeats)
    order = [list(names).index(n) for n in prob.joint_names]
    return q_dex[:, order], secs, f"{which}; SLSQP ftol_abs 1e-5, Huber 0.02, norm_delta 4e-3, no low-pass"


# --- FK bound --------------------------------------------------------------------------------------
def fk_bound(spec, prob: Problem, repeats: int = 5) -> tuple[float, float]:
    """Frames/s of our batched fingertip kernel (positions only; positions + Jacobian) on the whole batch."""
    import torch

    from unidex_core.kinematics import load_hand_model

    model = load_hand_model(spec, prob.side)
    q = torch.as_tensor(prob.q_gt, dtype=torch.float64)
    model.tips_and_jacobian(q[:8])
    _, (_, s1) = timed(lambda: model.tips_and_jacobian(q, jacobian=False), repeats)
    _, (_, s2) = timed(lambda: model.tips_and_jacobian(q), repeats)
    return len(q) / float(np.median(s1)), len(q) / float(np.median(s2))


# --- report ----------------------------------------------------------------------------------------
def _values(r: Row) -> tuple[float, float, tuple[float, float, float], tuple[float, float, float], tuple[int, float],
                             float, float]:
    """``(fps, fps_cpu, err_mm, gt_err_mm, limit_viol, mimic_err, jitter)`` of a row that ran (not skipped)."""
    if (r.fps is None or r.fps_cpu is None or r.err_mm is None or r.gt_err_mm is None or r.limit_viol is None
            or r.mimic_err is None or r.jitter is None):
        raise ValueError(f"{r.method}: not measured ({r.skipped or 'no scores'})")
    return r.fps, r.fps_cpu, r.err_mm, r.gt_err_mm, r.limit_viol, r.mimic_err, r.jitter


def fmt3(t):
    return "-" if t is None else f"{t[0]:6.2f} {t[1]:6.2f} {t[2]:7.2f}"


def print_hand(prob: Problem, rows: list[Row], bound, out=sys.stdout):
    gt_jit = float(np.abs(np.diff(prob.q_gt, axis=0)).mean())
    n = len(prob.joint_names)
    print(f"\n== {prob.hand}/{prob.side}: {n} joints ({prob.n_independent} independent), {len(prob.tip_links)} tips, "
          f"{len(prob.tips)} frames; "
          f"noise mean {np.linalg.norm(prob.tips - prob.tips_gt, axis=-1).mean() * 1000:.2f} mm; "
          f"ground-truth jitter {gt_jit:.4f} rad/frame", file=out)
    if bound:
        print(f"   FK bound (our kernel, one call on batch {len(prob.tips)}, CPU time): {bound[0]:,.0f} frames/s "
              f"positions, {bound[1]:,.0f} frames/s positions + Jacobian", file=out)
    print(f"   {'method':<12}{'frames/s':>17}  {'err vs noisy mm':>22}  {'err vs clean GT mm':>22}  "
          f"{'limit viol':>16}  {'mimic err':>9}  {'jitter (GT)':>16}", file=out)
    print(f"   {'':<12}{'wall     CPU':>17}  {'mean    p95     max':>22}  {'mean    p95     max':>22}  "
          f"{'n / max rad':>16}  {'rad':>9}  {'rad/frame':>16}", file=out)
    for r in rows:
        if r.skipped:
            print(f"   {r.method:<12}skipped: {r.skipped}", file=out)
            continue
        fps, fps_cpu, err, gt_err, viol, mimic_err, jitter = _values(r)
        lv = f"{viol[0]} / {viol[1]:.1e}"
        print(f"   {r.method:<12}{fps:>8,.0f} {fps_cpu:>8,.0f}  {fmt3(err):>22}  {fmt3(gt_err):>22}  "
              f"{lv:>16}  {mimic_err:9.1e}  {jitter:.4f} ({gt_jit:.4f})", file=out)
    for r in rows:
        if r.note and not r.skipped:
            print(f"     {r.method}: {r.note}", file=out)
    ours = next((r for r in rows if r.method == "ours" and not r.skipped), None)
    peers = [r for r in rows if r.method in ("pybullet", "dex") and not r.skipped]
    if ours is None:
        return
    o_fps, o_cpu, o_err, o_gt, o_lv, o_mimic, o_jit = _values(ours)
    for p in peers:
        p_fps, p_cpu, p_err, p_gt, _, _, p_jit = _values(p)
        print(f"   ours/{p.method}: speed x{o_fps / p_fps:,.1f} (CPU time x{o_cpu / p_cpu:,.1f}), mean err (noisy) "
              f"x{o_err[0] / p_err[0]:.2f}, mean err (clean) x{o_gt[0] / p_gt[0]:.2f}, jitter x{o_jit / p_jit:.2f}",
              file=out)
    checks = [
        ("zero limit violations", o_lv[0] == 0),
        ("mimic err < 1e-6", not o_mimic > 1e-6),
        (f"jitter <= 1.2 x GT ({o_jit / gt_jit:.2f} x)", o_jit <= 1.2 * gt_jit),
    ]
    need = {"pybullet": 50.0, "dex": 10.0}
    for p in peers:
        p_fps = _values(p)[0]
        checks.append((f"speed >= {need[p.method]:.0f} x {p.method} ({o_fps / p_fps:.1f} x)",
                       o_fps >= need[p.method] * p_fps))
    if peers:
        # accuracy is judged against the noise-free fingertips (the motion to recover); the error to the
        # noisy targets is printed above: a method can only beat it by fitting the noise, i.e. by jitter
        best = min(_values(p)[3][0] for p in peers)
        checks.append((f"mean err to clean tips <= best peer ({o_gt[0]:.2f} vs {best:.2f} mm)", o_gt[0] <= best))
    print("   targets: " + "; ".join(f"{name} {'PASS' if ok else 'FAIL'}" for name, ok in checks), file=out)


def resolve_hands(names, tomls):
    from unidex_core.registry import build_registry
    from unidex_core.specs import load_hand_spec

    extra = {}
    for path in tomls:
        spec = load_hand_spec(path)
        extra[spec.name] = spec
    reg = None
    out = {}
    for name in names:
        if name in extra:
            out[name] = extra[name]
            continue
        if reg is None:
            reg = build_registry(discover=True)
        out[name] = reg.hands.get(name)  # UnknownNameError lists the registered hands
    return out


def machine_line(threads: int) -> str:
    import torch

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    cpu = platform.processor() or platform.machine()
    return (f"machine: {cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, torch {torch.__version__} "
            f"({threads} thread{'s' if threads != 1 else ''}); 1-min load {load:.2f} at start")


def peer_versions() -> str:
    from importlib import metadata

    parts = []
    for dist in ("pybullet", "dex-retargeting", "pin", "nlopt"):
        try:
            parts.append(f"{dist} {metadata.version(dist)}")
        except metadata.PackageNotFoundError:
            parts.append(f"{dist} (not installed)")
    return ", ".join(parts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=2000, help="frames per hand (default 2000)")
    ap.add_argument("--hands", default="allegro,inspire,shadow", help="comma-separated hand names")
    ap.add_argument("--side", default="right", choices=["left", "right"])
    ap.add_argument("--methods", default=",".join(METHODS), help=f"comma-separated subset of {','.join(METHODS)}")
    ap.add_argument("--quick", action="store_true", help="300 frames and one timing run per method")
    ap.add_argument("--repeats", type=int, default=None, help="timing runs per method, median reported "
                    "(default 3 for ours, 1 for the peers; --quick: 1)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default 1: the peers are single-threaded)")
    ap.add_argument("--noise-mm", type=float, default=2.0, help="noise std per axis in mm (default 2 = ~3.2 mm mean)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--hand-toml", action="append", default=[], help="load a hand spec from this TOML (repeatable)")
    ap.add_argument("--json", dest="json_out", default=None, help="also write all rows to this JSON file")
    args = ap.parse_args(argv)

    import torch

    torch.set_num_threads(args.threads)
    frames = 300 if args.quick and args.frames == 2000 else args.frames
    rep_ours = args.repeats or (1 if args.quick else 3)
    rep_peer = args.repeats or 1
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHODS]
    if bad:
        ap.error(f"unknown method(s) {bad}; valid: {', '.join(METHODS)}")
    hands = resolve_hands([h.strip() for h in args.hands.split(",") if h.strip()], args.hand_toml)

    print(machine_line(args.threads))
    print(f"peers: {peer_versions()}")
    print(f"{frames} frames per hand at 30 fps, seed {args.seed}, noise sigma {args.noise_mm} mm per axis; timing: "
          f"median of {rep_ours} run(s) for ours, {rep_peer} for the peers (setup not timed)")
    runners = {
        "ours": lambda s, p, r: run_ours(s, p, r),
        "ours-frame": lambda s, p, r: run_ours(s, p, r, per_frame=True),
        "ours-1start": lambda s, p, r: run_ours(s, p, r, n_starts=1),
        "ours-raw": lambda s, p, r: run_ours(s, p, r, smoothing_s=0.0),
        "pybullet": run_pybullet,
        "dex": run_dex,
    }
    modules = {"pybullet": ("pybullet", "pybullet"), "dex": ("dex_retargeting", "dex-retargeting + pin")}
    all_rows = []
    for name, spec in hands.items():
        prob = make_problem(spec, args.side, frames, args.seed, args.noise_mm)
        rows = []
        for m in methods:
            row = Row(m, name)
            if m in modules:
                import importlib

                try:
                    importlib.import_module(modules[m][0])
                except Exception as err:  # noqa: BLE001 - any import failure means "skip this peer"
                    row.skipped = (f"{modules[m][1]} not importable ({type(err).__name__}: {err}); "
                                   f"pip install 'unidex-core[bench]'")
                    rows.append(row)
                    continue
            reps = rep_ours if m.startswith("ours") else rep_peer
            try:
                q, secs, note = runners[m](spec, prob, reps)
            except Exception as err:  # noqa: BLE001 - a peer failing on a hand is a result, not a crash
                row.skipped = f"failed: {type(err).__name__}: {err}"
                rows.append(row)
                continue
            row.note = note
            rows.append(score(row, prob, q, spec, secs))
        bound = fk_bound(spec, prob) if "ours" in methods else None
        print_hand(prob, rows, bound)
        all_rows += rows
        sys.stdout.flush()
    print(f"\n1-min load at end: {os.getloadavg()[0]:.2f}" if hasattr(os, "getloadavg") else "")
    if args.json_out:
        Path(args.json_out).write_text(json.dumps([asdict(r) for r in all_rows], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
