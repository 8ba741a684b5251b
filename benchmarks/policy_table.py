"""The four-policy table of docs/policies.md: every registered policy trained on one converted dataset and
evaluated in the same units, one loop over ``unidex train`` / ``unidex eval --json``.

    python benchmarks/policy_table.py                  # the docs' table: tiny presets, 300 steps, batch 8
    python benchmarks/policy_table.py --steps 30       # a quicker look
    python benchmarks/policy_table.py --policy dp --policy pi0

The dataset is ``unidex demo --hand inspire --frames 90 --points 2000 --images`` (90 frames, one Inspire hand,
2,000-point clouds, 224x224 egocentric video). Each policy is trained for ``--steps`` steps and for 1 step (the
reference it must beat); both are evaluated with ``unidex eval --dataset`` on the same dataset (45 windows). The
loss ratio is the mean of the first tenth of the logged steps over the mean of the last tenth, as in
tests/test_policy_acceptance.py. Printed as a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _unidex(*args) -> str:
    proc = subprocess.run([sys.executable, "-c", "from unidex_core.cli import main; main()", *map(str, args)],
                          capture_output=True, text=True, env={**os.environ, "HF_HUB_OFFLINE": "1"})
    if proc.returncode != 0:
        raise SystemExit(f"unidex {' '.join(map(str, args))} failed:\n{proc.stderr[-4000:]}")
    return proc.stdout


def row(policy: str, data: Path, tmp: Path, steps: int) -> dict:
    out: dict = {"policy": policy}
    for n in (steps, 1):
        run = tmp / f"{policy}-{n}"
        t = time.perf_counter()
        _unidex("train", "--policy", policy, "--preset", "tiny", "--dataset", data, "--steps", n, "--batch-size", 8,
                "--out", run, "--no-progress")
        if n == steps:
            out["train_s"] = time.perf_counter() - t
            rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
            k = max(1, len(rows) // 10)
            out["loss_ratio"] = (sum(r["loss"] for r in rows[:k]) / k) / (sum(r["loss"] for r in rows[-k:]) / k)
            out["params"] = json.loads((run / "run.json").read_text()).get("parameters")
        res = json.loads(_unidex("eval", "--run", run, "--dataset", data, "--json", "--max-windows", 45))
        out["err" if n == steps else "err1"] = res["fingertip_error_mm"]
        if n == steps:
            out["eval"] = res
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--policy", action="append", help="default: every registered policy")
    args = ap.parse_args()
    from unidex_core.registry import get_registry

    reg = get_registry()
    names = args.policy or reg.policies.names()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        _unidex("demo", "--hand", "inspire", "--frames", 90, "--points", 2000, "--images", "--output", tmp / "demo")
        data = tmp / "demo" / "dataset"
        rows = [row(n, data, tmp, args.steps) for n in names]
    print(f"| policy | inputs | action space | tiny parameters | loss first/last tenth | fingertip error, "
          f"{args.steps} steps (mm) | 1 step (mm) | ratio | train time (s) |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        spec = reg.policies.get(r["policy"])
        params = r["params"]
        params = f"{params:,d}" if isinstance(params, int) else "-"
        print(f"| {spec.display_name} (`{r['policy']}`) | {', '.join(spec.inputs)} | {spec.action_space} | {params} | "
              f"{r['loss_ratio']:.1f}x | {r['err']:.1f} | {r['err1']:.1f} | {r['err'] / r['err1']:.3f} | "
              f"{r['train_s']:.0f} |")
    print(f"\n(torch threads {os.environ.get('OMP_NUM_THREADS', 'default')}, {os.cpu_count()} CPUs; per-hand errors "
          "in `unidex eval --json`)")


if __name__ == "__main__":
    main()
