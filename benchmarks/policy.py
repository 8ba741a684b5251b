"""Benchmark of the policy half: parameters per preset, chunk latency, the KV-cache speed-up, training
throughput and peak memory for 1x and 10x data.

    python benchmarks/policy.py             # figures of docs/policies.md
    python benchmarks/policy.py --quick     # fewer repeats

- Parameters: ``param_counts`` of every preset (``paper`` is also built on the meta device and counted).
- Chunk latency (UniDex-VLA ``tiny`` and ``small``, batch 1, 10 Euler steps, 2,048-point cloud): the
  KV-cached path (vlm + proprio prefilled once, each step runs the action expert only) against the
  uncached path (the whole sequence every step), measured in the same run. Two ratios: the whole chunk,
  and "the 10 steps": both minus the observation encoding (Uni3D + text embedding), which both paths
  run once.
- Training: samples/s of ``unidex train --preset tiny`` (batch 8) and peak RSS (``VmHWM``) of the training
  process for a dataset of E episodes and one of 10 E episodes, each in a fresh subprocess.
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

HERE = Path(__file__).resolve().parent


def _vmhwm_kb() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    return -1


def params() -> list[dict]:
    import torch

    from unidex_policies.unidex_vla.config import PRESETS, UniDexVLAConfig, param_counts
    from unidex_policies.unidex_vla.model import UniDexVLAModel

    rows = []
    for name in PRESETS:
        cfg = UniDexVLAConfig(preset=name)
        counts = param_counts(cfg)
        with torch.device("meta"):
            built = sum(p.numel() for p in UniDexVLAModel(cfg).parameters())
        rows.append({"preset": name, "formula": counts["total"], "built": built, "uni3d": counts["uni3d"],
                     "backbone": counts["backbone"]})
    return rows


def latency(preset: str, repeats: int) -> dict:
    import torch

    from unidex_core.policy.train import make_normalizer
    from unidex_policies.unidex_vla.config import UniDexVLAConfig
    from unidex_policies.unidex_vla.policy import FAMILY

    torch.manual_seed(0)
    cfg = UniDexVLAConfig(preset=preset)
    pol = FAMILY.build(cfg, make_normalizer()).eval()
    g = torch.Generator().manual_seed(0)
    batch = {"points": torch.rand(1, 2048, 6, generator=g), "state": torch.zeros(1, 82),
             "prompts": ["Use Inspire hands to grab cocoa."]}
    out = {}
    for mode in (True, False):
        pol.predict_chunk(batch, use_kv_cache=mode)  # warm-up
        ts = []
        for _ in range(repeats):
            t = time.perf_counter()
            pol.predict_chunk(batch, use_kv_cache=mode)
            ts.append(time.perf_counter() - t)
        ts.sort()
        out["cached" if mode else "uncached"] = ts[len(ts) // 2]
    # the observation encoding (Uni3D on the cloud, text embedding) runs once in both paths: time it alone,
    # so the speed-up of "the 10 steps" (prefill + 10 action-expert steps vs 10 full passes) is reported too
    m = pol.model
    ids, mask = pol.tokenizer.encode(batch["prompts"])
    with torch.no_grad():
        m._prefix_embeds(batch["points"], ids, batch["state"])
        ts = []
        for _ in range(repeats):
            t = time.perf_counter()
            m._prefix_embeds(batch["points"], ids, batch["state"])
            ts.append(time.perf_counter() - t)
    ts.sort()
    out["encode"] = ts[len(ts) // 2]
    out["steps_speedup"] = (out["uncached"] - out["encode"]) / max(out["cached"] - out["encode"], 1e-9)
    noise = torch.randn(1, cfg.chunk_size, cfg.action_dim, generator=g)
    a = pol.predict_chunk(batch, use_kv_cache=True, noise=noise)
    b = pol.predict_chunk(batch, use_kv_cache=False, noise=noise)
    out["max_diff"] = float((a - b).abs().max())
    out["speedup"] = out["uncached"] / out["cached"]
    return out


def _child_train(data: str, steps: int, out: str) -> None:
    from unidex_core.policy.train import TrainOptions, train

    t = time.perf_counter()
    train(TrainOptions(policy="unidex-vla", datasets=[data], out=out, steps=steps, batch_size=8,
                       save_every=10_000, progress=False))
    dt = time.perf_counter() - t
    print(json.dumps({"seconds": dt, "samples_per_s": steps * 8 / dt, "vmhwm_kb": _vmhwm_kb()}))


def training(episodes: int, steps: int, tmp: Path) -> list[dict]:
    from unidex_core.registry import get_registry
    from unidex_core.testing.policy_data import write_policy_dataset

    spec = get_registry().hands.get("inspire")
    rows = []
    for mult in (1, 10):
        root = tmp / f"data{mult}"
        write_policy_dataset(root, spec, lengths=[90] * (episodes * mult), points=4000)
        out = tmp / f"run{mult}"
        proc = subprocess.run([sys.executable, __file__, "--child-train", str(root), str(steps), str(out)],
                              capture_output=True, text=True, check=True)
        res = json.loads(proc.stdout.strip().splitlines()[-1])
        rows.append({"data": f"{mult}x ({episodes * mult} episodes, {episodes * mult * 90} frames)", **res})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--child-train", nargs=3)
    args = ap.parse_args()
    if args.child_train:
        _child_train(args.child_train[0], int(args.child_train[1]), args.child_train[2])
        return
    repeats = 3 if args.quick else 7
    print("== parameters (UniDex-VLA)")
    for r in params():
        print(f"  {r['preset']:6s} total {r['formula']:>14,d}  built {r['built']:>14,d}  uni3d {r['uni3d']:>12,d}  "
              f"backbone {r['backbone']:>14,d}")
    print("== chunk latency, batch 1, 10 Euler steps (median of %d)" % repeats)
    for preset in ("tiny", "small"):
        r = latency(preset, repeats)
        print(f"  {preset:6s} cached {r['cached'] * 1000:8.1f} ms   uncached {r['uncached'] * 1000:8.1f} ms   "
              f"(observation encoding {r['encode'] * 1000:6.1f} ms, shared)   KV-cache speed-up: chunk "
              f"{r['speedup']:.2f}x, the 10 steps {r['steps_speedup']:.2f}x   max |cached - uncached| {r['max_diff']:.1e}")
    print("== training, unidex-vla tiny, batch 8")
    with tempfile.TemporaryDirectory() as d:
        rows = training(2, 10 if args.quick else 30, Path(d))
    for r in rows:
        print(f"  {r['data']:32s} {r['samples_per_s']:6.1f} samples/s   peak RSS {r['vmhwm_kb'] / 1024:7.1f} MB")
    print(f"  peak RSS 10x / 1x: {rows[1]['vmhwm_kb'] / rows[0]['vmhwm_kb']:.3f}")
    print(f"  (torch threads {os.environ.get('OMP_NUM_THREADS', 'default')}, {os.cpu_count()} CPUs)")


if __name__ == "__main__":
    main()
