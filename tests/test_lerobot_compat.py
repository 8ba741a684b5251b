"""Datasets written by UniDex are read by the real ``lerobot`` (0.6.x), imported in this process.

lerobot comes with the development venv (the ``lerobot`` extra of pyproject.toml, which the
Makefile installs first; it needs Python >= 3.12). Where it is not importable the tests here are
skipped, unless ``UNIDEX_REQUIRE_LEROBOT=1`` (CI, .ci/run), which turns the skip into a failure.

:func:`run_lerobot_checks` opens our dataset with ``LeRobotDatasetMetadata`` and
``LeRobotDataset(repo_id, root=...)`` with every Hub download blocked, compares every frame, the
features, the stats shapes, a ``delta_timestamps`` window query (values and ``*_is_pad``) and a
DataLoader batch, then writes the same frames with LeRobot's own writer and compares the layouts.
Back here our reader reads LeRobot's dataset (several episodes per data file).
tests/test_convert_lerobot.py runs the same checks on the dataset ``unidex demo`` converts.
"""

from __future__ import annotations

import json
import shutil
import traceback
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyarrow")

from unidex_core.exchange import DatasetWriter, faas_features, load_dataset  # noqa: E402

pytestmark = [pytest.mark.integration, pytest.mark.lerobot]

REPO = Path(__file__).resolve().parents[1]
POINTS = 32


# --- the checks ------------------------------------------------------------------------------------
class Report:
    def __init__(self):
        self.checks: list[dict] = []

    def check(self, name: str, ok: bool, detail: str = "") -> bool:
        self.checks.append({"check": name, "ok": bool(ok), "detail": detail})
        return bool(ok)

    @property
    def ok(self) -> bool:
        return all(c["ok"] for c in self.checks)

    @property
    def failed(self) -> list[str]:
        return [f"{c['check']}: {c['detail']}" for c in self.checks if not c["ok"]]


def _equal(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return False
    if a.dtype.kind == "f" or b.dtype.kind == "f":
        return bool(np.allclose(a.astype(np.float64), b.astype(np.float64), rtol=0, atol=1e-6, equal_nan=True))
    return bool(np.array_equal(a, b))


def check_dataset(lr, root: Path, meta: dict, episodes: list[dict], rep: Report) -> None:
    """Open ``root`` with lerobot and compare it with what was given to our writer.

    ``meta``: ``fps``, ``tasks`` (one per episode), ``features`` (LeRobot feature entries);
    ``episodes``: per episode ``{feature: (T, *shape) array}``.
    """
    import torch

    repo_id = "unidex/compat-check"
    fps = meta["fps"]
    specs = meta["features"]
    lengths = [len(next(iter(ep.values()))) for ep in episodes]
    starts = np.concatenate([[0], np.cumsum(lengths)]).astype(int)

    md = lr.LeRobotDatasetMetadata(repo_id, root=root)
    rep.check("metadata: total_episodes", md.total_episodes == len(episodes), f"{md.total_episodes}")
    rep.check("metadata: total_frames", md.total_frames == int(starts[-1]), f"{md.total_frames}")
    rep.check("metadata: fps", md.fps == fps, f"{md.fps}")
    want_tasks = list(dict.fromkeys(meta["tasks"]))
    got_tasks = list(md.tasks.sort_values("task_index").index)
    rep.check("metadata: tasks", got_tasks == want_tasks, f"{got_tasks}")
    feats_ok = all(
        k in md.features and md.features[k]["dtype"] == v["dtype"] and list(md.features[k]["shape"]) == list(v["shape"])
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

    ds = lr.LeRobotDataset(repo_id, root=root)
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
    dsw = lr.LeRobotDataset(repo_id, root=root, delta_timestamps=window)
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
    sub = lr.LeRobotDataset(repo_id, root=root, episodes=[last])
    item = sub[0]
    rep.check("dataset: episodes=[last] subset", len(sub) == lengths[last] and int(item["episode_index"]) == last
              and _equal(item["action"].numpy(), episodes[last]["action"][0]), f"len {len(sub)}")


def write_reference(lr, out: Path, meta: dict, episodes: list[dict], robot_type: str | None) -> None:
    """The same frames written by LeRobot's own ``LeRobotDataset.create`` (for layout comparison)."""
    shutil.rmtree(out, ignore_errors=True)
    features = {k: {"dtype": v["dtype"], "shape": tuple(v["shape"]), "names": v["names"]}
                for k, v in meta["features"].items()}
    ds = lr.LeRobotDataset.create("unidex/reference", fps=meta["fps"], features=features, root=out,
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


# lerobot >= 0.5 stores every statistic as float64; 0.4.4 (and our writer) keep min/max of bool and
# int features in the feature's type. Both read either, so stats may differ in numeric kind only.
NUMERIC_KINDS = "bif"


def _numeric_lists(a, b) -> bool:
    import pyarrow as pa

    def numeric(t):
        return pa.types.is_boolean(t) or pa.types.is_integer(t) or pa.types.is_floating(t)

    return (pa.types.is_list(a) and pa.types.is_list(b) and numeric(a.value_type) and numeric(b.value_type))


def _stat_atol(stat: str, theirs: dict):
    """lerobot 0.6 computes std as sqrt(E[x^2] - E[x]^2) in float32: where the spread is tiny next to
    the mean (a camera pose that hardly moves) its std is off by up to about sqrt(eps32) * |mean|."""
    if stat != "std":
        return 1e-5
    mean = np.abs(np.asarray(theirs["mean"], dtype=np.float64))
    return 1e-5 + np.sqrt(8 * np.finfo(np.float32).eps) * mean


def _masked_features() -> set[str]:
    """Features whose stats UniDex takes over the entries their mask marks present (by design not
    LeRobot's numbers: their values are not compared, their layout is)."""
    try:
        from unidex_core.exchange._stats import MASKS
    except ImportError:
        return set()
    return set(MASKS)


def compare_layouts(ours: Path, ref: Path, rep: Report) -> None:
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
        fa.type == fb.type and (fa.metadata or {}) == (fb.metadata or {}) for fa, fb in zip(sa, sb, strict=True))
    rep.check("layout: data parquet fields (names, types, extension metadata)", fields_equal,
              f"ours {sa.to_string(show_schema_metadata=False)[:300]} | theirs "
              f"{sb.to_string(show_schema_metadata=False)[:300]}")
    ha = json.loads(sa.metadata[b"huggingface"])["info"]["features"]
    hb = json.loads(sb.metadata[b"huggingface"])["info"]["features"]
    rep.check("layout: data parquet 'huggingface' features", ha == hb, "")
    ea = pq.read_schema(first(ours, "meta/episodes/*/*.parquet"))
    eb = pq.read_schema(first(ref, "meta/episodes/*/*.parquet"))
    missing = [f.name for f in eb if f.name not in ea.names]
    wrong = [f.name for f in eb if f.name in ea.names and ea.field(f.name).type != f.type
             and not (f.name.startswith("stats/") and _numeric_lists(ea.field(f.name).type, f.type))]
    rep.check("layout: episodes table has LeRobot's columns and types", not missing and not wrong,
              f"missing {missing[:6]}, wrong types {wrong[:6]}")
    ta = pq.read_table(ours / "meta/tasks.parquet").to_pandas()
    tb = pq.read_table(ref / "meta/tasks.parquet").to_pandas()
    rep.check("layout: tasks.parquet equal", list(ta.index) == list(tb.index)
              and list(ta["task_index"]) == list(tb["task_index"]), "")
    st_a = json.loads((ours / "meta/stats.json").read_text())
    st_b = json.loads((ref / "meta/stats.json").read_text())
    shapes_ok, close_ok, notes = set(st_a) == set(st_b), True, []
    masked = _masked_features()
    for k in st_b:
        for s in st_b[k]:
            va, vb = np.asarray(st_a.get(k, {}).get(s)), np.asarray(st_b[k][s])
            kinds_differ = va.dtype.kind != vb.dtype.kind and not {va.dtype.kind, vb.dtype.kind} <= set(NUMERIC_KINDS)
            if va.shape != vb.shape or kinds_differ:
                shapes_ok = False
                notes.append(f"{k}/{s}: {va.shape}{va.dtype} vs {vb.shape}{vb.dtype}")
            elif s in ("min", "max", "mean", "std", "count") and k not in masked and not np.allclose(
                    va.astype(float), vb.astype(float), rtol=1e-4, atol=_stat_atol(s, st_b[k]), equal_nan=True):
                close_ok = False
                notes.append(f"{k}/{s} differs")
    rep.check("layout: stats.json features, keys, shapes and kinds equal", shapes_ok, "; ".join(notes[:6]))
    rep.check("layout: stats min/max/mean/std/count agree with LeRobot's", close_ok, "; ".join(notes[:6]))


def run_lerobot_checks(lr, root: Path, meta: dict, episodes: list[dict], reference_out: Path,
                       robot_type: str | None) -> Report:
    """Every check above; an exception in a step is reported as a failed check of that step."""
    rep = Report()

    def reference() -> None:
        write_reference(lr, reference_out, meta, episodes, robot_type)
        compare_layouts(root, reference_out, rep)

    for step, fn in (("read", lambda: check_dataset(lr, root, meta, episodes, rep)), ("reference", reference)):
        try:
            fn()
        except Exception:  # noqa: BLE001 - report it as a failed check
            rep.check(f"{step}: no exception", False, traceback.format_exc()[-2500:])
    return rep


# --- the test ----------------------------------------------------------------------------------------
def _frames(seed: int, n: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    res = (rng.random((n, 10)) * 3).astype(np.float32)
    res[:, 5:] = np.nan  # left hand absent
    return {
        "observation.state": rng.standard_normal((n, 82)).astype(np.float32),
        "action": rng.standard_normal((n, 82)).astype(np.float32),
        "observation.faas_mask": np.tile(np.arange(82) < 50, (n, 1)),
        "observation.pointcloud": rng.random((n, POINTS, 6)).astype(np.float32),
        "retarget.residual_mm": res,
        "retarget.converged": np.stack([np.ones(n, bool), np.zeros(n, bool)], axis=1),
    }


def test_lerobot_reads_our_dataset(tmp_path, lerobot):
    features = faas_features(pointcloud_points=POINTS)
    episodes = [_frames(1, 6), _frames(2, 9), _frames(3, 4)]
    tasks = ["pick up the mug", "pour water", "pick up the mug"]
    root = tmp_path / "ours"
    w = DatasetWriter(root, fps=30, features=features, robot_type="shadow",
                      info_extra={"hands": ["shadow"], "source": "tests"})
    for e, (ep, task) in enumerate(zip(episodes, tasks, strict=True)):
        with w.begin_episode(f"clip{e}") as rec:
            rec.add_frames(ep)
            rec.commit(task)
    w.finalize()
    assert load_dataset(root).validate() == []

    meta = {"fps": 30, "tasks": tasks, "features": {f.name: f.to_lerobot() for f in features}}
    ref = tmp_path / "lerobot_written"
    report = run_lerobot_checks(lerobot, root, meta, episodes, ref, robot_type="shadow")
    assert report.ok, f"lerobot {lerobot.version}:\n" + "\n".join(report.failed)
    assert len(report.checks) >= 15

    # our reader on LeRobot's own output (episodes share one data file there)
    theirs = load_dataset(ref)
    assert theirs.validate() == []
    assert theirs.num_episodes == 3 and theirs.tasks == ["pick up the mug", "pour water"]
    for e, ep in enumerate(episodes):
        got = theirs.episode(e)
        for k, v in ep.items():
            np.testing.assert_array_equal(got[k], v, err_msg=f"episode {e} {k}")
