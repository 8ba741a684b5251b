"""Check, with the real ``lerobot`` package, that a dataset written by UniDex reads correctly.

Runs inside the separate lerobot venv (tools/lerobot_venv.sh); it imports nothing from UniDex.

    python tools/lerobot_check.py --import-only
    python tools/lerobot_check.py --root DS --expected frames.npz [--reference-out REF]

``frames.npz`` holds what was given to the UniDex writer: ``meta`` (a JSON string: fps, tasks per
episode, feature specs) and ``ep{e}/{feature}`` arrays ``(T, *shape)``. The check:

1. opens ``DS`` offline with ``LeRobotDatasetMetadata`` and ``LeRobotDataset(repo_id, root=DS)``;
2. compares every frame of every episode with the expected arrays (NaN == NaN), plus ``task``;
3. compares ``meta.features``, totals, tasks and the shapes of ``meta.stats``;
4. runs a ``delta_timestamps`` window query and checks values and ``*_is_pad`` at episode edges;
5. batches with a torch DataLoader and loads a subset (``episodes=[...]``);
6. with ``--reference-out``, writes the same frames with LeRobot's own writer and compares the two
   datasets' info.json, parquet schemas, episode columns and stats layout.

Prints one JSON report; exit status 0 when every check passed.

lerobot 0.4.4 imports torchvision at module level but uses it only for image/video features; the
venv has no torchvision (no build matches torch 2.13 CPU), so a minimal test-only stand-in is put
into ``sys.modules`` when the real one is absent.
"""

from __future__ import annotations

import argparse
import importlib.machinery
import importlib.util
import json
import os
import sys
import traceback
import types
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")


def install_torchvision_stub() -> bool:
    """Put a minimal ``torchvision`` (``transforms.ToTensor``) into sys.modules if none is installed."""
    if importlib.util.find_spec("torchvision") is not None:
        return False
    tv = types.ModuleType("torchvision")
    tr = types.ModuleType("torchvision.transforms")

    class ToTensor:  # PIL/ndarray HWC uint8 -> CHW float in [0, 1], as torchvision does
        def __call__(self, pic):
            import numpy as np
            import torch

            a = np.asarray(pic, dtype=np.float32) / 255.0
            if a.ndim == 2:
                a = a[:, :, None]
            return torch.from_numpy(a).permute(2, 0, 1).contiguous()

    tr.ToTensor = ToTensor
    tv.transforms = tr
    tv.__version__ = "0.0+unidex-test-stub"
    tv.__spec__ = importlib.machinery.ModuleSpec("torchvision", None)
    tr.__spec__ = importlib.machinery.ModuleSpec("torchvision.transforms", None)
    sys.modules["torchvision"] = tv
    sys.modules["torchvision.transforms"] = tr
    return True


class Report:
    def __init__(self):
        self.checks: list[dict] = []

    def check(self, name: str, ok: bool, detail: str = "") -> bool:
        self.checks.append({"check": name, "ok": bool(ok), "detail": detail})
        return bool(ok)

    @property
    def ok(self) -> bool:
        return all(c["ok"] for c in self.checks)


def _equal(a, b) -> bool:
    import numpy as np

    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return False
    if a.dtype.kind == "f" or b.dtype.kind == "f":
        return bool(np.allclose(a.astype(np.float64), b.astype(np.float64), rtol=0, atol=1e-6, equal_nan=True))
    return bool(np.array_equal(a, b))


def load_expected(path: Path):
    import numpy as np

    z = np.load(path, allow_pickle=False)
    meta = json.loads(str(z["meta"]))
    episodes = []
    for e in range(len(meta["tasks"])):
        episodes.append({k.split("/", 1)[1]: z[k] for k in z.files if k.startswith(f"ep{e}/")})
    return meta, episodes


def check_dataset(root: Path, meta: dict, episodes: list[dict], rep: Report) -> None:
    import numpy as np
    import torch

    try:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
    except ImportError:  # lerobot >= 0.5 moved the metadata class
        from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata  # type: ignore
        from lerobot.datasets.lerobot_dataset import LeRobotDataset  # type: ignore

    repo_id = "unidex/compat-check"
    fps = meta["fps"]
    specs = meta["features"]
    lengths = [len(next(iter(ep.values()))) for ep in episodes]
    starts = np.concatenate([[0], np.cumsum(lengths)]).astype(int)

    md = LeRobotDatasetMetadata(repo_id, root=root)
    rep.check("metadata: total_episodes", md.total_episodes == len(episodes), f"{md.total_episodes}")
    rep.check("metadata: total_frames", md.total_frames == int(starts[-1]), f"{md.total_frames}")
    rep.check("metadata: fps", md.fps == fps, f"{md.fps}")
    want_tasks = list(dict.fromkeys(meta["tasks"]))
    got_tasks = list(md.tasks.sort_values("task_index").index)
    rep.check("metadata: tasks", got_tasks == want_tasks, f"{got_tasks}")
    feats_ok = all(
        k in md.features and md.features[k]["dtype"] == v["dtype"] and list(md.features[k]["shape"]) == v["shape"]
        for k, v in specs.items()
    )
    rep.check("metadata: features dtype/shape", feats_ok, json.dumps({k: md.features.get(k) for k in specs})[:400])
    stats_ok, bad = True, []
    for k, v in specs.items():
        st = md.stats.get(k) if md.stats else None
        if st is None or any(s not in st for s in ("min", "max", "mean", "std", "count", "q01", "q99")):
            stats_ok = False
            bad.append(k)
            continue
        if tuple(np.asarray(st["mean"]).shape) != (v["shape"][-1],):
            stats_ok = False
            bad.append(f"{k}{np.asarray(st['mean']).shape}")
    rep.check("metadata: stats per feature (C,)", stats_ok, ", ".join(bad))

    ds = LeRobotDataset(repo_id, root=root)
    rep.check("dataset: len == total frames", len(ds) == int(starts[-1]), f"{len(ds)}")
    rep.check("dataset: num_episodes", ds.num_episodes == len(episodes), f"{ds.num_episodes}")
    mismatches = []
    for e, ep in enumerate(episodes):
        for t in range(lengths[e]):
            item = ds[int(starts[e] + t)]
            if int(item["episode_index"]) != e or int(item["frame_index"]) != t:
                mismatches.append(f"ep{e}/t{t}: episode/frame index {int(item['episode_index'])}/"
                                  f"{int(item['frame_index'])}")
            if abs(float(item["timestamp"]) - t / fps) > 1e-4:
                mismatches.append(f"ep{e}/t{t}: timestamp {float(item['timestamp'])}")
            if item["task"] != meta["tasks"][e]:
                mismatches.append(f"ep{e}/t{t}: task {item['task']!r}")
            for k, arr in ep.items():
                got = item[k].numpy()
                want = arr[t]
                if got.shape != want.shape or not _equal(got, want):
                    mismatches.append(f"ep{e}/t{t}/{k}: got {got.shape} {got.dtype}, want {want.shape} {want.dtype}")
    rep.check("dataset: every frame equals what was written", not mismatches, "; ".join(mismatches[:5]))

    # time windows: the previous, current and next action; the current and next point cloud
    dt = 1.0 / fps
    window = {"action": [-dt, 0.0, dt]}
    pc = next((k for k, v in specs.items() if len(v["shape"]) == 2), None)
    if pc:
        window[pc] = [0.0, dt]
    dsw = LeRobotDataset(repo_id, root=root, delta_timestamps=window)
    problems = []
    for e in range(len(episodes)):
        for t in (0, lengths[e] - 1):
            item = dsw[int(starts[e] + t)]
            act = item["action"].numpy()
            pad = item["action_is_pad"].numpy()
            if act.shape != (3, *specs["action"]["shape"]):
                problems.append(f"action window shape {act.shape}")
                continue
            for j, off in enumerate((-1, 0, 1)):
                src = t + off
                inside = 0 <= src < lengths[e]
                if bool(pad[j]) == inside:
                    problems.append(f"ep{e}/t{t}: action_is_pad[{j}]={bool(pad[j])}")
                if inside and not _equal(act[j], episodes[e]["action"][src]):
                    problems.append(f"ep{e}/t{t}: action window[{j}] != frame {src}")
            if pc:
                cloud = item[pc].numpy()
                if cloud.shape != (2, *specs[pc]["shape"]):
                    problems.append(f"{pc} window shape {cloud.shape}")
                elif not _equal(cloud[0], episodes[e][pc][t]):
                    problems.append(f"ep{e}/t{t}: {pc} window[0] != frame {t}")
    rep.check("dataset: delta_timestamps windows and *_is_pad", not problems, "; ".join(problems[:5]))

    loader = torch.utils.data.DataLoader(ds, batch_size=4, shuffle=False)
    batch = next(iter(loader))
    shape_ok = tuple(batch["action"].shape) == (min(4, len(ds)), *specs["action"]["shape"])
    if pc:
        shape_ok = shape_ok and tuple(batch[pc].shape) == (min(4, len(ds)), *specs[pc]["shape"])
    rep.check("dataset: DataLoader batches", shape_ok, f"action {tuple(batch['action'].shape)}")

    last = len(episodes) - 1
    sub = LeRobotDataset(repo_id, root=root, episodes=[last])
    item = sub[0]
    rep.check("dataset: episodes=[last] subset", len(sub) == lengths[last] and int(item["episode_index"]) == last
              and _equal(item["action"].numpy(), episodes[last]["action"][0]), f"len {len(sub)}")


def write_reference(out: Path, meta: dict, episodes: list[dict], robot_type: str | None) -> None:
    """The same frames written by LeRobot's own ``LeRobotDataset.create`` (for layout comparison)."""
    import shutil

    import numpy as np
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    shutil.rmtree(out, ignore_errors=True)
    features = {k: {"dtype": v["dtype"], "shape": tuple(v["shape"]), "names": v["names"]}
                for k, v in meta["features"].items()}
    ds = LeRobotDataset.create("unidex/reference", fps=meta["fps"], features=features, root=out,
                               robot_type=robot_type, use_videos=False)
    for e, ep in enumerate(episodes):
        n = len(next(iter(ep.values())))
        for t in range(n):
            frame = {k: np.ascontiguousarray(v[t]) for k, v in ep.items()}
            frame = {k: (v.reshape(1) if v.ndim == 0 else v) for k, v in frame.items()}
            frame["task"] = meta["tasks"][e]
            ds.add_frame(frame)
        ds.save_episode()
    ds.finalize()


def compare_layouts(ours: Path, ref: Path, rep: Report) -> None:
    import numpy as np
    import pyarrow.parquet as pq

    a = json.loads((ours / "meta/info.json").read_text())
    b = json.loads((ref / "meta/info.json").read_text())
    same_keys = set(a) == set(b)
    rep.check("layout: info.json keys equal", same_keys, f"ours-only {sorted(set(a) - set(b))}, "
              f"theirs-only {sorted(set(b) - set(a))}")
    differing = [k for k in b if k in a and a[k] != b[k] and k not in ("robot_type",)]
    rep.check("layout: info.json values equal", not differing,
              "; ".join(f"{k}: {str(a[k])[:120]} vs {str(b[k])[:120]}" for k in differing))

    def first(root: Path, pattern: str) -> Path:
        return sorted(root.glob(pattern))[0]

    sa = pq.read_schema(first(ours, "data/*/*.parquet"))
    sb = pq.read_schema(first(ref, "data/*/*.parquet"))
    fields_equal = [f.name for f in sa] == [f.name for f in sb] and all(
        fa.type == fb.type and (fa.metadata or {}) == (fb.metadata or {}) for fa, fb in zip(sa, sb))
    rep.check("layout: data parquet fields (names, types, extension metadata)", fields_equal,
              f"ours {sa.to_string(show_schema_metadata=False)[:300]} | theirs "
              f"{sb.to_string(show_schema_metadata=False)[:300]}")
    ha = json.loads(sa.metadata[b"huggingface"])["info"]["features"]
    hb = json.loads(sb.metadata[b"huggingface"])["info"]["features"]
    rep.check("layout: data parquet 'huggingface' features", ha == hb, "")
    ea = pq.read_schema(first(ours, "meta/episodes/*/*.parquet"))
    eb = pq.read_schema(first(ref, "meta/episodes/*/*.parquet"))
    missing = [f.name for f in eb if f.name not in ea.names]
    wrong = [f.name for f in eb if f.name in ea.names and ea.field(f.name).type != f.type]
    rep.check("layout: episodes table has LeRobot's columns and types", not missing and not wrong,
              f"missing {missing[:6]}, wrong types {wrong[:6]}")
    ta = pq.read_table(ours / "meta/tasks.parquet").to_pandas()
    tb = pq.read_table(ref / "meta/tasks.parquet").to_pandas()
    rep.check("layout: tasks.parquet equal", list(ta.index) == list(tb.index)
              and list(ta["task_index"]) == list(tb["task_index"]), "")
    st_a = json.loads((ours / "meta/stats.json").read_text())
    st_b = json.loads((ref / "meta/stats.json").read_text())
    shapes_ok, close_ok, notes = set(st_a) == set(st_b), True, []
    for k in st_b:
        for s in st_b[k]:
            va, vb = np.asarray(st_a.get(k, {}).get(s)), np.asarray(st_b[k][s])
            kinds_differ = va.dtype.kind != vb.dtype.kind and not {va.dtype.kind, vb.dtype.kind} <= set("fi")
            if va.shape != vb.shape or kinds_differ:
                shapes_ok = False
                notes.append(f"{k}/{s}: {va.shape}{va.dtype} vs {vb.shape}{vb.dtype}")
            elif s in ("min", "max", "mean", "std", "count") and not np.allclose(
                    va.astype(float), vb.astype(float), rtol=1e-4, atol=1e-5, equal_nan=True):
                close_ok = False
                notes.append(f"{k}/{s} differs")
    rep.check("layout: stats.json features, keys, shapes and kinds equal", shapes_ok, "; ".join(notes[:6]))
    rep.check("layout: stats min/max/mean/std/count agree with LeRobot's", close_ok, "; ".join(notes[:6]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--import-only", action="store_true", help="only check that lerobot's dataset classes import")
    ap.add_argument("--root", type=Path, help="the dataset written by UniDex")
    ap.add_argument("--expected", type=Path, help="npz of the frames given to the writer")
    ap.add_argument("--reference-out", type=Path, help="also write the frames with LeRobot's writer here and "
                    "compare layouts")
    ap.add_argument("--robot-type", default=None)
    args = ap.parse_args(argv)
    stub = install_torchvision_stub()
    import lerobot
    from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: F401

    version = getattr(lerobot, "__version__", None)
    if version is None:
        from importlib.metadata import version as _v

        version = _v("lerobot")
    if args.import_only:
        print(json.dumps({"lerobot": version, "torchvision_stub": stub}))
        return 0
    if args.root is None or args.expected is None:
        ap.error("--root and --expected are required")
    rep = Report()
    meta, episodes = load_expected(args.expected)
    for step, fn in (("read", lambda: check_dataset(args.root, meta, episodes, rep)),
                     ("reference", lambda: args.reference_out and (
                         write_reference(args.reference_out, meta, episodes, args.robot_type),
                         compare_layouts(args.root, args.reference_out, rep)))):
        try:
            fn()
        except Exception:  # noqa: BLE001 - report it as a failed check
            rep.check(f"{step}: no exception", False, traceback.format_exc()[-1500:])
    print(json.dumps({"lerobot": version, "torchvision_stub": stub, "ok": rep.ok, "checks": rep.checks}, indent=1))
    return 0 if rep.ok else 1


if __name__ == "__main__":
    sys.exit(main())
