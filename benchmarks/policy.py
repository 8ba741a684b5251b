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
- Every registered policy (UniDex-VLA, DP, DP3, π0, ...), ``tiny`` preset, on one ``unidex demo --images``
  dataset (Inspire, 224x224 egocentric video, 2,000-point clouds): chunk latency at batch 1 (default sampling
  steps, a real prepared batch) and training samples/s (batch 8, a fresh subprocess each).
- Video cost per frame on that dataset: bytes per frame of the AV1 video against the point-cloud column, and the
  time to decode one random frame (:class:`~unidex_core.exchange.video.VideoFrameReader`) against reading one
  frame's cloud.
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
from typing import Any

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
    batch: dict[str, Any] = {"points": torch.rand(1, 2048, 6, generator=g), "state": torch.zeros(1, 82),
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


def _child_train(data: str, steps: int, out: str, policy: str = "unidex-vla") -> None:
    from unidex_core.policy.train import TrainOptions, train

    t = time.perf_counter()
    train(TrainOptions(policy=policy, datasets=[data], out=out, steps=steps, batch_size=8,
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


def demo_dataset(tmp: Path) -> Path:
    """``unidex demo --images`` (Inspire, 90 frames, 2,000 points): the dataset every policy row uses."""
    out = tmp / "demo"
    subprocess.run([sys.executable, "-c", "from unidex_core.cli import main; main()", "demo", "--hand", "inspire",
                    "--frames", "90", "--points", "2000", "--images", "--output", str(out)],
                   check=True, capture_output=True, text=True)
    return out / "dataset"


def _median_s(fn, repeats: int) -> float:
    fn()  # warm-up
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return sorted(ts)[len(ts) // 2]


def policy_latency(name: str, data: Path, repeats: int) -> float:
    """Seconds for one chunk at batch 1 (the policy's default sampling steps) on the demo dataset's frame 30."""
    import torch

    from unidex_core.policy.batch import ChunkSpec, TorchNormalizer, prepare_observation
    from unidex_core.policy.data import DatasetView, WindowDataset, collate, stride_for
    from unidex_core.policy.train import make_normalizer, window_sensors
    from unidex_core.registry import get_registry

    torch.manual_seed(0)
    family = get_registry().policies.get(name).load()
    view = DatasetView(data)
    cfg = family.make_config("tiny")
    if hasattr(family, "configure_for_data"):
        cfg = family.configure_for_data(cfg, [dict(view.ds.unidex or {})])
    norm = make_normalizer()
    model = family.build(cfg, norm).eval()
    chunk = ChunkSpec(cfg.chunk_size, stride_for(view.fps, cfg.target_fps, "demo"), cfg.chunk_frame, cfg.mask_loss)
    raw = collate([WindowDataset(view, chunk, **window_sensors(name))[30]])
    obs = prepare_observation(raw, TorchNormalizer(norm))
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        return _median_s(lambda: model.predict_chunk(obs, generator=g), repeats)


def video_cost(data: Path, repeats: int) -> dict:
    import numpy as np

    from unidex_core.policy.data import DatasetView

    view = DatasetView(data)
    video_bytes = sum(f.stat().st_size for f in (data / "videos").rglob("*.mp4"))
    parquet_bytes = sum(f.stat().st_size for f in (data / "data").rglob("*.parquet"))
    key = view.video_keys[0]
    rng = np.random.default_rng(0)
    idx = iter(rng.integers(0, view.num_frames, size=10 * repeats + 10).tolist())
    t_img = _median_s(lambda: view.image(next(idx), key), 5 * repeats)
    def cloud_uncached():
        view._rg_cache.clear()  # a random frame of a large dataset misses the row-group cache
        return view.pointcloud(next(idx))

    t_pc = _median_s(cloud_uncached, 5 * repeats)
    h, w = view.ds.video_features[key].shape[:2]
    return {"frames": view.num_frames, "size": f"{w}x{h}", "video_bytes_per_frame": video_bytes / view.num_frames,
            "data_bytes_per_frame": parquet_bytes / view.num_frames, "decode_ms": t_img * 1000,
            "cloud_ms": t_pc * 1000}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--child-train", nargs="+")
    ap.add_argument("--only-policies", action="store_true", help="just the every-policy rows and the video cost")
    args = ap.parse_args()
    if args.child_train:
        _child_train(args.child_train[0], int(args.child_train[1]), args.child_train[2], *args.child_train[3:])
        return
    if args.only_policies:
        every_policy(3 if args.quick else 7, 10 if args.quick else 30)
        return
    repeats = 3 if args.quick else 7
    print("== parameters (UniDex-VLA)")
    for r in params():
        print(f"  {r['preset']:6s} total {r['formula']:>14,d}  built {r['built']:>14,d}  uni3d {r['uni3d']:>12,d}  "
              f"backbone {r['backbone']:>14,d}")
    print(f"== chunk latency, batch 1, 10 Euler steps (median of {repeats})")
    for preset in ("tiny", "small"):
        r = latency(preset, repeats)
        print(f"  {preset:6s} cached {r['cached'] * 1000:8.1f} ms   uncached {r['uncached'] * 1000:8.1f} ms   "
              f"(observation encoding {r['encode'] * 1000:6.1f} ms, shared)   KV-cache speed-up: chunk "
              f"{r['speedup']:.2f}x, the 10 steps {r['steps_speedup']:.2f}x   "
              f"max |cached - uncached| {r['max_diff']:.1e}")
    print("== training, unidex-vla tiny, batch 8")
    with tempfile.TemporaryDirectory() as d:
        rows = training(2, 10 if args.quick else 30, Path(d))
    for r in rows:
        print(f"  {r['data']:32s} {r['samples_per_s']:6.1f} samples/s   peak RSS {r['vmhwm_kb'] / 1024:7.1f} MB")
    print(f"  peak RSS 10x / 1x: {rows[1]['vmhwm_kb'] / rows[0]['vmhwm_kb']:.3f}")
    print(f"  (torch threads {os.environ.get('OMP_NUM_THREADS', 'default')}, {os.cpu_count()} CPUs)")
    every_policy(repeats, 10 if args.quick else 30)


def every_policy(repeats: int, steps: int) -> None:
    from unidex_core.registry import get_registry

    names = get_registry().policies.names()
    with tempfile.TemporaryDirectory() as d:
        data = demo_dataset(Path(d))
        v = video_cost(data, repeats)
        print(f"== video cost per frame (unidex demo --images: {v['frames']} frames, {v['size']})")
        print(f"  video {v['video_bytes_per_frame'] / 1024:7.1f} KiB/frame   data parquet (state, action, 2,000-point "
              f"cloud, ...) {v['data_bytes_per_frame'] / 1024:7.1f} KiB/frame   ratio "
              f"{v['video_bytes_per_frame'] / v['data_bytes_per_frame']:.2f}")
        print(f"  decode one random frame {v['decode_ms']:6.2f} ms   "
              f"read one frame's cloud (row group not cached) {v['cloud_ms']:6.2f} ms   "
              f"ratio {v['decode_ms'] / max(v['cloud_ms'], 1e-9):.2f}")
        print(f"== every policy, tiny preset, on that dataset (chunk: batch 1, median of {repeats}; training: batch 8, "
              f"{steps} steps)")
        for name in names:
            lat = policy_latency(name, data, repeats)
            proc = subprocess.run([sys.executable, __file__, "--child-train", str(data), str(steps),
                                   str(Path(d) / f"run-{name}"), name], capture_output=True, text=True, check=True)
            res = json.loads(proc.stdout.strip().splitlines()[-1])
            print(f"  {name:12s} chunk {lat * 1000:8.1f} ms   training {res['samples_per_s']:6.1f} samples/s   "
                  f"peak RSS {res['vmhwm_kb'] / 1024:7.1f} MB")


if __name__ == "__main__":
    main()
