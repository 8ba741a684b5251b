"""The LeRobot v3.0 exchange: features, writer round trip, stats, refusal, crash (kill -9) and resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyarrow")
pytest.importorskip("pandas")

from unidex_core import faas  # noqa: E402
from unidex_core.errors import InputError, SpecError  # noqa: E402
from unidex_core.exchange import (  # noqa: E402
    ACTION,
    CONVERGED,
    FAAS_MASK,
    POINTCLOUD,
    RESIDUAL,
    STATE,
    DatasetWriter,
    EpisodeSpool,
    FeatureSpec,
    faas_features,
    lerobot_features,
    load_dataset,
)

REPO = Path(__file__).resolve().parents[1]
POINTS = 16


def make_episode(seed: int, length: int, points: int = POINTS) -> dict[str, np.ndarray]:
    """Deterministic frames of one episode; the left hand is absent (NaN residuals, mask off)."""
    rng = np.random.default_rng(seed)
    res = (rng.random((length, 10)) * 4).astype(np.float32)
    res[:, 5:] = np.nan
    res[0, 4] = np.nan  # a missing finger on one frame
    mask = np.zeros((length, faas.DIM), dtype=bool)
    mask[:, faas.WRIST["right"]] = True
    mask[:, 18:30] = rng.random((length, 12)) > 0.3
    return {
        STATE: rng.standard_normal((length, faas.DIM)).astype(np.float32),
        ACTION: rng.standard_normal((length, faas.DIM)).astype(np.float32),
        FAAS_MASK: mask,
        POINTCLOUD: rng.random((length, points, 6)).astype(np.float32),
        RESIDUAL: res,
        CONVERGED: np.stack([rng.random(length) > 0.2, np.zeros(length, bool)], axis=1),
    }


def assert_same(a: np.ndarray, b: np.ndarray, what: str) -> None:
    assert a.shape == b.shape, f"{what}: shape {a.shape} != {b.shape}"
    assert a.dtype == b.dtype, f"{what}: dtype {a.dtype} != {b.dtype}"
    if a.dtype.kind == "f":
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=what)
        np.testing.assert_array_equal(np.nan_to_num(a), np.nan_to_num(b), err_msg=what)
    else:
        np.testing.assert_array_equal(a, b, err_msg=what)


def write_dataset(root: Path, episodes: list[dict], tasks: list[str], **kw) -> DatasetWriter:
    w = DatasetWriter(root, fps=30, features=faas_features(pointcloud_points=POINTS), robot_type="toy5",
                      info_extra={"hands": ["toy5"], "sides": ["right"], "source": "tests"}, **kw)
    for e, (ep, task) in enumerate(zip(episodes, tasks, strict=True)):
        with w.begin_episode(f"clip{e:02d}/toy5", batch_bytes=4096) as rec:
            if e % 2:  # frame by frame
                n = len(ep[STATE])
                for t in range(n):
                    rec.add_frame({k: v[t] for k, v in ep.items()})
            else:  # in two slabs
                rec.add_frames({k: v[:2] for k, v in ep.items()})
                rec.add_frames({k: v[2:] for k, v in ep.items()})
            rec.commit(task)
    return w


# --- features -------------------------------------------------------------------------------------
def test_faas_features_layout():
    specs = {s.name: s for s in faas_features(pointcloud_points=100)}
    assert specs[STATE].shape == (82,) and specs[STATE].dtype == "float32"
    assert specs[STATE].names == faas.dim_names() == specs[ACTION].names
    assert specs[FAAS_MASK].dtype == "bool" and specs[FAAS_MASK].shape == (82,)
    assert specs[POINTCLOUD].shape == (100, 6) and specs[POINTCLOUD].dtype == "float32"
    assert specs[RESIDUAL].shape == (10,) and specs[RESIDUAL].names[0] == "right.thumb"
    assert specs[RESIDUAL].names[-1] == "left.little"
    assert specs[CONVERGED].names == ["right", "left"]
    lf = lerobot_features(specs.values())
    assert list(lf)[-5:] == ["timestamp", "frame_index", "episode_index", "index", "task_index"]
    assert lf["timestamp"] == {"dtype": "float32", "shape": [1], "names": None}
    assert POINTCLOUD not in {s.name for s in faas_features()}


def test_feature_spec_errors():
    with pytest.raises(SpecError, match="dtype 'image'.*choose one of"):
        FeatureSpec("cam", "image", (4, 4, 3))
    with pytest.raises(SpecError, match="video feature has shape"):
        FeatureSpec("cam", "video", (4, 4))
    assert FeatureSpec("cam", "video", (4, 4, 3)).is_video
    with pytest.raises(SpecError, match="shape"):
        FeatureSpec("x", "float32", ())
    with pytest.raises(SpecError, match="names has 2 entries"):
        FeatureSpec("x", "float32", (3,), ["a", "b"])
    with pytest.raises(SpecError, match="LeRobot default"):
        lerobot_features([FeatureSpec("timestamp", "float64", (1,))])
    with pytest.raises(SpecError, match="reserved"):
        lerobot_features([FeatureSpec("task", "int64", (1,))])


def test_arrow_builders_equal_pyarrow_conversion(tmp_path):
    """The buffer-built arrays (no pandas import) are the arrays pyarrow's own conversion makes."""
    import pyarrow as pa

    from unidex_core.exchange._arrow import arrow_flat, arrow_row, arrow_values

    rng = np.random.default_rng(0)
    f32 = rng.standard_normal((3, 5)).astype(np.float32)
    f32[1, 2] = np.nan
    for a in (f32, rng.random(13) > 0.5, np.arange(7, dtype=np.int64)[::2], np.arange(9, dtype=np.int32),
              np.zeros(0, bool)):
        got, want = arrow_flat(a), pa.array(np.ascontiguousarray(a).reshape(-1))
        assert got.type == want.type and got.null_count == 0 == want.null_count, a.dtype
        np.testing.assert_array_equal(got.to_numpy(zero_copy_only=False), want.to_numpy(zero_copy_only=False))
    cases = [(pa.list_(pa.string()), [["pick the mug"], [], ["", "é ☕"]]),
             (pa.list_(pa.bool_()), [[True, False, True] * 3, []]),
             (pa.list_(pa.list_(pa.list_(pa.float64()))), [[[[0.5]], [[1.0]], [[float("nan")]]]]),
             (pa.int64(), [3, -1]), (pa.float64(), [0.25]), (pa.string(), ["a", "bc"])]
    for typ, vals in cases:
        got, want = arrow_values(typ, vals), pa.array(vals, typ)
        assert got.type == want.type and repr(got.to_pylist()) == repr(want.to_pylist()), typ
    w = DatasetWriter(tmp_path / "ds", fps=30, features=faas_features(pointcloud_points=POINTS))
    schema = w._ep_schema  # the episodes table: ints, floats, lists of bool/int/float, a list of strings
    w.close()
    row = {f.name: _example_value(f.type, rng) for f in schema}
    assert arrow_row(row, schema).equals(pa.Table.from_pylist([row], schema=schema))
    # list values given as numpy arrays (the stats rows): the same arrays
    as_np = {k: np.asarray(v) if isinstance(v, list) and v and not isinstance(v[0], str) else v
             for k, v in row.items()}
    assert arrow_row(as_np, schema).equals(pa.Table.from_pylist([row], schema=schema))
    nested = np.arange(6, dtype=np.float32).reshape(2, 3, 1)  # two lists of three one-item lists
    got = arrow_values(pa.list_(pa.list_(pa.float64())), nested)
    assert got.type == pa.list_(pa.list_(pa.float64())) and got.to_pylist() == nested.tolist()
    # a number in a string column: refused, as pyarrow refuses it
    with pytest.raises(pa.ArrowTypeError):
        pa.array([3], pa.string())
    with pytest.raises(TypeError):
        arrow_values(pa.string(), [3])
    # stricter than pyarrow, which writes None as a null and truncates 1.5 to 1: refused rather than written as
    # the text "None" or a silently truncated number (no caller passes either)
    assert pa.array([1.5], pa.int64()).to_pylist() == [1]
    for typ, vals in ((pa.string(), ["a", None]), (pa.int64(), [1.5]), (pa.list_(pa.int64()), [[1, 2.25]])):
        with pytest.raises(TypeError):
            arrow_values(typ, vals)
    assert arrow_values(pa.int64(), [2.0, -3.0]).to_pylist() == [2, -3] == pa.array([2.0, -3.0], pa.int64()).to_pylist()


def _example_value(typ, rng):
    import pyarrow as pa

    if pa.types.is_list(typ):
        return [_example_value(typ.value_type, rng) for _ in range(int(rng.integers(0, 4)))]
    if pa.types.is_string(typ):
        return "task"
    if pa.types.is_boolean(typ):
        return bool(rng.random() > 0.5)
    if pa.types.is_integer(typ):
        return int(rng.integers(-5, 5))
    return float(rng.standard_normal())


def test_writing_a_dataset_does_not_import_pandas(tmp_path):
    """pyarrow's conversions import pandas on first use (0.5 s a process): spools and commits avoid them."""
    code = textwrap.dedent("""
        import sys
        import numpy as np
        from unidex_core.exchange import DatasetWriter, faas_features
        w = DatasetWriter(sys.argv[1], fps=30, features=faas_features(pointcloud_points=4))
        for e, n in enumerate((5, 3)):
            with w.begin_episode(f"clip{e}") as rec:
                rec.add_frames({f.name: np.zeros((n, *f.shape), f.dtype) for f in faas_features(pointcloud_points=4)})
                rec.commit("pick" if e else "pour")
        w.finalize()
        print("pandas" in sys.modules)
    """)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "ds")], env=env, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "False"
    assert load_dataset(tmp_path / "ds").validate() == []


# --- round trip -------------------------------------------------------------------------------------
def test_round_trip_values_shapes_and_metadata(tmp_path):
    episodes = [make_episode(s, n) for s, n in ((1, 5), (2, 7), (3, 4))]
    tasks = ["pick the mug", "pour", "pick the mug"]
    root = tmp_path / "ds"
    w = write_dataset(root, episodes, tasks)
    assert (w.num_episodes, w.num_frames) == (3, 16)
    w.finalize()

    ds = load_dataset(root)
    assert ds.validate() == []
    assert (ds.num_episodes, ds.num_frames, ds.fps) == (3, 16, 30)
    assert ds.tasks == ["pick the mug", "pour"]
    assert ds.keys == {"clip00/toy5": 0, "clip01/toy5": 1, "clip02/toy5": 2}
    start = 0
    for e, ep in enumerate(episodes):
        got = ds.episode_by_key(f"clip{e:02d}/toy5")
        for k, v in ep.items():
            assert_same(got[k], v, f"episode {e} {k}")
        n = len(ep[STATE])
        np.testing.assert_array_equal(got["frame_index"], np.arange(n))
        np.testing.assert_array_equal(got["index"], np.arange(start, start + n))
        np.testing.assert_array_equal(got["episode_index"], np.full(n, e))
        np.testing.assert_allclose(got["timestamp"], np.arange(n) / 30, atol=1e-6)
        assert ds.episode_task(e) == tasks[e]
        np.testing.assert_array_equal(got["task_index"], np.full(n, ds.tasks.index(tasks[e])))
        start += n

    info = json.loads((root / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["robot_type"] == "toy5"
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (3, 16, 2)
    assert info["splits"] == {"train": "0:3"} and info["video_path"] is None
    assert info["features"][POINTCLOUD] == {"dtype": "float32", "shape": [POINTS, 6], "names": ["point", "xyzrgb"]}
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    unidex = json.loads((root / "meta/unidex.json").read_text())
    assert unidex["complete"] is True and unidex["hands"] == ["toy5"] and unidex["source"] == "tests"
    assert unidex["episode_keys"] == ["clip00/toy5", "clip01/toy5", "clip02/toy5"]
    assert unidex["library_version"]
    # one data file per episode, several row groups (small spool batches), no leftovers
    import pyarrow.parquet as pq

    files = sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file())
    assert [f for f in files if f.startswith("data/")] == [f"data/chunk-000/file-00{i}.parquet" for i in range(3)]
    assert not (root / ".unidex-spool").exists() and not (root / ".unidex.lock").exists()
    assert pq.ParquetFile(root / "data/chunk-000/file-001.parquet").metadata.num_row_groups > 1
    ep_cols = pq.read_schema(root / "meta/episodes/chunk-000/file-000.parquet").names
    for col in ("episode_index", "tasks", "length", "data/chunk_index", "data/file_index", "dataset_from_index",
                "dataset_to_index", "meta/episodes/chunk_index", f"stats/{POINTCLOUD}/q99", "stats/index/count"):
        assert col in ep_cols
    tasks_df = pq.read_table(root / "meta/tasks.parquet").to_pandas()
    assert list(tasks_df.index) == ["pick the mug", "pour"] and list(tasks_df["task_index"]) == [0, 1]


def test_chunk_and_meta_file_rollover(tmp_path):
    episodes = [make_episode(s, 3) for s in range(5)]
    w = DatasetWriter(tmp_path / "ds", fps=10, features=faas_features(pointcloud_points=POINTS), chunks_size=2,
                      meta_rows_per_file=2)
    for e, ep in enumerate(episodes):
        with w.begin_episode(f"e{e}") as rec:
            rec.add_frames(ep)
            rec.commit("t")
    w.finalize()
    root = tmp_path / "ds"
    data = sorted(p.relative_to(root).as_posix() for p in (root / "data").rglob("*.parquet"))
    assert data == ["data/chunk-000/file-000.parquet", "data/chunk-000/file-001.parquet",
                    "data/chunk-001/file-000.parquet", "data/chunk-001/file-001.parquet",
                    "data/chunk-002/file-000.parquet"]
    assert len(list((root / "meta/episodes").rglob("*.parquet"))) == 3
    ds = load_dataset(root)
    assert ds.validate() == [] and ds.num_episodes == 5
    assert_same(ds.episode(4)[ACTION], episodes[4][ACTION], "episode 4")


def test_frame_validation_messages(tmp_path):
    w = DatasetWriter(tmp_path / "ds", fps=30, features=faas_features())
    ep = make_episode(0, 2)
    del ep[POINTCLOUD]
    rec = w.begin_episode("a")
    frame = {k: v[0] for k, v in ep.items()}
    with pytest.raises(InputError, match=r"missing observation\.state"):
        rec.add_frame({k: v for k, v in frame.items() if k != STATE})
    with pytest.raises(InputError, match="unknown timestamp.*written by the writer"):
        rec.add_frame({**frame, "timestamp": 0.0})
    with pytest.raises(InputError, match=r"'action' has shape \(81,\), expected \(82,\)"):
        rec.add_frame({**frame, ACTION: np.zeros(81)})
    with pytest.raises(InputError, match="is bool"):
        rec.add_frame({**frame, FAAS_MASK: np.full(82, 0.5)})
    with pytest.raises(InputError, match="cannot store"):
        rec.add_frame({**frame, CONVERGED: np.array(["a", "b"])})
    with pytest.raises(InputError, match="has no frames"):
        rec.commit("t")
    # float64 and 0/1 ints are cast within their kind
    rec.add_frame({**frame, ACTION: frame[ACTION].astype(np.float64), FAAS_MASK: frame[FAAS_MASK].astype(np.uint8)})
    with pytest.raises(InputError, match="different frame counts"):
        rec.add_frames({**{k: v for k, v in ep.items()}, STATE: ep[STATE][:1]})
    with pytest.raises(InputError, match="task must be a non-empty string"):
        rec.commit("")
    with pytest.raises(InputError, match="already being recorded"):
        w.begin_episode("a")
    assert rec.commit("t") == 0
    with pytest.raises(InputError, match="already committed.*is_committed"):
        w.begin_episode("a")
    with pytest.raises(InputError, match="an empty dataset|no episode"):
        DatasetWriter(tmp_path / "empty", fps=30, features=faas_features()).finalize()
    w.close()


def test_aborted_episode_leaves_nothing(tmp_path):
    w = DatasetWriter(tmp_path / "ds", fps=30, features=faas_features(pointcloud_points=POINTS))
    with pytest.raises(RuntimeError):
        with w.begin_episode("bad", batch_bytes=1024) as rec:
            rec.add_frames(make_episode(0, 6))
            raise RuntimeError("source failed")
    assert list((tmp_path / "ds" / ".unidex-spool").glob("*")) == []
    with w.begin_episode("bad") as rec:  # the key is free again
        rec.add_frames(make_episode(0, 2))
        rec.commit("t")
    w.finalize()
    assert load_dataset(tmp_path / "ds").num_frames == 2


# --- stats ---------------------------------------------------------------------------------------------
def _present_only(x: np.ndarray, mask: np.ndarray, fn, neutral: float) -> np.ndarray:
    """``fn`` (a nan-aware numpy reduction) per dim over the entries the mask marks present."""
    xm = np.where(mask, x, np.nan)
    has = mask.any(0)
    return np.where(has, fn(np.where(has, xm, 0.0), 0), neutral)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_stats_episode_and_aggregate(tmp_path):
    from unidex_core.exchange._stats import MASKS, NEUTRAL

    episodes = [make_episode(s, n) for s, n in ((5, 6), (6, 9))]
    root = tmp_path / "ds"
    write_dataset(root, episodes, ["a", "b"]).finalize()
    ds = load_dataset(root)
    assert MASKS == {STATE: FAAS_MASK, ACTION: FAAS_MASK}
    for e, ep in enumerate(episodes):
        st = ds.episode_stats(e)
        for k in (STATE, ACTION, RESIDUAL, POINTCLOUD, FAAS_MASK):
            x = ep[k].reshape(-1, ep[k].shape[-1]).astype(np.float64)
            if k in MASKS:  # over present entries only; never present in the episode: neutral
                m = ep[FAAS_MASK]
                exp = {"mean": _present_only(x, m, np.nanmean, 0.0), "std": _present_only(x, m, np.nanstd, 1.0),
                       "min": _present_only(x, m, np.nanmin, -1.0),
                       "q50": _present_only(x, m, lambda a, ax: np.nanquantile(a, 0.5, axis=ax), 0.0)}
            else:
                exp = {"mean": np.nanmean(x, 0), "std": np.nanstd(x, 0), "min": np.nanmin(x, 0),
                       "q50": np.nanquantile(x, 0.5, axis=0)}
            np.testing.assert_allclose(st[k]["mean"], exp["mean"], rtol=1e-9, equal_nan=True)
            np.testing.assert_allclose(st[k]["std"], exp["std"], rtol=1e-7, atol=1e-12, equal_nan=True)
            np.testing.assert_allclose(st[k]["min"].astype(float), exp["min"], equal_nan=True)
            np.testing.assert_allclose(st[k]["q50"], exp["q50"], rtol=1e-9, equal_nan=True)
            assert st[k]["count"].tolist() == [len(ep[STATE])]
        assert st[FAAS_MASK]["min"].dtype == bool
        np.testing.assert_array_equal(st["frame_index"]["max"], [len(ep[STATE]) - 1])
    stats = json.loads((root / "meta/stats.json").read_text())
    assert set(stats) == set(ds.features)
    allm = np.concatenate([ep[FAAS_MASK] for ep in episodes])
    for k in (STATE, ACTION, RESIDUAL, POINTCLOUD):
        allx = np.concatenate([ep[k].reshape(-1, ep[k].shape[-1]) for ep in episodes]).astype(np.float64)
        if k in MASKS:  # episodes weigh by their present entries: exact over the present entries
            np.testing.assert_allclose(stats[k]["mean"], _present_only(allx, allm, np.nanmean, 0.0), rtol=1e-6)
            np.testing.assert_allclose(stats[k]["std"], _present_only(allx, allm, np.nanstd, 1.0), rtol=1e-5)
            np.testing.assert_allclose(stats[k]["max"], _present_only(allx, allm, np.nanmax, 1.0))
            never = ~allm.any(0)
            assert never.sum() == 82 - 9 - 12
            for key, v in NEUTRAL.items():
                np.testing.assert_allclose(np.asarray(stats[k][key])[never], v)
            assert stats[k]["count"] == [15]
            continue
        # episodes are weighted by frames (LeRobot's count), so a channel that is NaN on some frames
        # (residual 4: frame 0 of each episode) is only approximately the NaN-mean of all frames
        exact = [c for c in range(allx.shape[1]) if np.isfinite(allx[:, c]).all()]
        np.testing.assert_allclose(np.asarray(stats[k]["mean"])[exact], allx[:, exact].mean(0), rtol=1e-6)
        np.testing.assert_allclose(np.asarray(stats[k]["std"])[exact], allx[:, exact].std(0), rtol=1e-5)
        np.testing.assert_allclose(np.asarray(stats[k]["max"])[exact], allx[:, exact].max(0))
        assert stats[k]["count"] == [15]
    np.testing.assert_allclose(stats[RESIDUAL]["mean"][4], np.nanmean(allx_res := np.concatenate(
        [ep[RESIDUAL][:, 4] for ep in episodes])), rtol=0.1)
    assert stats[RESIDUAL]["min"][4] == np.nanmin(allx_res)
    assert len(stats[POINTCLOUD]["mean"]) == 6  # per channel, as LeRobot
    assert np.isnan(stats[RESIDUAL]["mean"][7])  # the absent left hand
    # stats.json: float64 (lerobot 0.6's normaliser cannot subtract bools); episode rows keep bool
    assert stats[FAAS_MASK]["min"][0] == 1.0 and isinstance(stats[FAAS_MASK]["min"][0], float)
    assert stats["index"]["max"] == [14]


def test_tasks_file_without_task_names_is_refused(tmp_path):
    """meta/tasks.parquet whose task_index has no name column (__index_level_0__ or task) beside it: an InputError
    naming the file and the columns, not a dataset with no tasks."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    root = tmp_path / "ds"
    write_dataset(root, [make_episode(0, 3), make_episode(1, 3)], ["a", "b"]).finalize()
    assert load_dataset(root).tasks == ["a", "b"]
    pq.write_table(pa.table({"task_index": [0, 1]}), root / "meta/tasks.parquet")
    with pytest.raises(InputError, match=r"tasks\.parquet: 2 task_index values but 0 task names \(column "
                                         r"__index_level_0__ or task\)"):
        load_dataset(root)


# --- refusing an existing dataset / resume settings -------------------------------------------------------
def test_refuses_existing_dataset_unless_resume_or_overwrite(tmp_path):
    root = tmp_path / "out"
    write_dataset(root, [make_episode(0, 3)], ["t"]).finalize()
    with pytest.raises(InputError) as err:
        write_dataset(root, [make_episode(1, 3)], ["t"])
    assert str(root) in str(err.value) and "resume=True" in str(err.value) and "overwrite=True" in str(err.value)
    with pytest.raises(InputError, match="fps 25 != 30"):
        DatasetWriter(root, fps=25, resume=True)
    with pytest.raises(InputError, match=r"info_extra\['source'\]"):
        DatasetWriter(root, resume=True, info_extra={"source": "other"})
    # overwrite replaces it
    write_dataset(root, [make_episode(2, 4)], ["u"], overwrite=True).finalize()
    ds = load_dataset(root)
    assert ds.num_frames == 4 and ds.tasks == ["u"]
    # resume appends; complete only again after finalize
    w = DatasetWriter(root, resume=True)
    assert w.is_committed("clip00/toy5") and json.loads((root / "meta/unidex.json").read_text())["complete"] is False
    with w.begin_episode("more") as rec:
        rec.add_frames(make_episode(3, 2))
        rec.commit("u")
    w.finalize()
    assert load_dataset(root).validate() == [] and load_dataset(root).num_episodes == 2
    # a non-empty folder that is no dataset is never touched
    other = tmp_path / "notes"
    other.mkdir()
    (other / "keep.txt").write_text("mine")
    for kw in ({}, {"overwrite": True}, {"resume": True}):
        with pytest.raises(InputError, match="not empty and holds no dataset"):
            DatasetWriter(other, fps=30, features=faas_features(), **kw)
    assert (other / "keep.txt").read_text() == "mine"


def test_second_writer_is_locked_out(tmp_path):
    root = tmp_path / "ds"
    w = DatasetWriter(root, fps=30, features=faas_features())
    with pytest.raises(InputError, match="another process"):
        DatasetWriter(root, resume=True)
    w.close()
    DatasetWriter(root, resume=True).close()


# --- workers: spools recorded in other processes --------------------------------------------------------
def _spool_in_worker(args: dict, key: str, seed: int):
    ep = make_episode(seed, 4)
    spool = EpisodeSpool(**args, key=key)
    spool.add_frames(ep)
    return spool.finish(f"task {seed % 2}")


def test_spools_from_worker_processes(tmp_path):
    import concurrent.futures as cf
    import multiprocessing as mp

    w = DatasetWriter(tmp_path / "ds", fps=30, features=faas_features(pointcloud_points=POINTS))
    with cf.ProcessPoolExecutor(2, mp_context=mp.get_context("fork")) as pool:
        futures = [pool.submit(_spool_in_worker, w.spool_args(), f"k{s}", s) for s in range(4)]
        for f in futures:
            w.commit_spooled(f.result())
    w.finalize()
    ds = load_dataset(tmp_path / "ds")
    assert ds.validate() == []
    for s in range(4):
        assert_same(ds.episode_by_key(f"k{s}")[POINTCLOUD], make_episode(s, 4)[POINTCLOUD], f"k{s}")


# --- kill -9 and resume -------------------------------------------------------------------------------------
CHILD = textwrap.dedent("""
    import os, signal, sys
    sys.path.insert(0, {tests!r})
    from test_exchange import make_episode, POINTS
    from unidex_core import atomic as _io
    from unidex_core.exchange import DatasetWriter, EpisodeSpool, faas_features

    root, n, crash = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    if crash != "none":  # kill -9 ourselves at the k-th call of a commit step
        where, k = crash.split(":"); k = int(k); calls = [0]
        owner = {{"replace": _io, "journal": DatasetWriter, "flush": EpisodeSpool}}[where]
        name = {{"replace": "replace_durably", "journal": "_journal", "flush": "_flush"}}[where]
        orig = getattr(owner, name)
        def hooked(*a, **kw):
            calls[0] += 1
            if calls[0] == k:
                os.kill(os.getpid(), signal.SIGKILL)
            return orig(*a, **kw)
        setattr(owner, name, hooked)
    w = DatasetWriter(root, fps=30, features=faas_features(pointcloud_points=POINTS), robot_type="toy5",
                      info_extra={{"source": "tests"}}, resume=True, chunks_size=3, meta_rows_per_file=2,
                      durable=False)  # fsync is irrelevant to kill -9 (the page cache survives)
    for e in range(n):
        key = f"clip{{e:02d}}"
        if w.is_committed(key):
            continue
        with w.begin_episode(key, batch_bytes=8192) as rec:
            rec.add_frames(make_episode(100 + e, 3 + e % 3))
            rec.commit(f"task {{e % 3}}")
        print("committed", key, flush=True)
    w.finalize()
""")


def _run_child(script: Path, root: Path, n: int, crash: str) -> int:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, str(script), str(root), str(n), crash], env=env,
                          capture_output=True, text=True, timeout=120)
    if crash == "none":
        assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.returncode


def _snapshot(root: Path) -> dict:
    import pyarrow.parquet as pq

    ds = load_dataset(root)
    eps = {}
    for key, i in ds.keys.items():
        eps[key] = ds.episode(i)
    rows = []
    for p in sorted((root / "meta/episodes").glob("*/*.parquet")):
        rows += pq.read_table(p).to_pylist()
    meta = {name: (root / "meta" / name).read_text() for name in ("info.json", "stats.json", "unidex.json")}
    return {"episodes": eps, "rows": json.dumps(rows, default=str), "meta": meta,
            "data_files": sorted(p.relative_to(root).as_posix() for p in (root / "data").rglob("*.parquet"))}


# (where, k): k-th call. replace_durably runs per commit: tasks (new task only), data, episodes
# row, stats, info (+ unidex.json at creation); journal once per commit; flush per spool batch.
CRASHES = ["replace:1", "replace:2", "flush:3", "replace:4", "replace:5", "replace:7", "journal:2", "replace:10",
           "replace:15", "replace:22"]


@pytest.fixture(scope="module")
def crash_reference(tmp_path_factory):
    base = tmp_path_factory.mktemp("crash")
    script = base / "child.py"
    script.write_text(CHILD.format(tests=str(Path(__file__).parent)))
    ref = base / "reference"
    _run_child(script, ref, 7, "none")
    return script, _snapshot(ref)


@pytest.mark.parametrize("crash", CRASHES)
def test_kill9_then_resume_equals_uninterrupted_run(tmp_path, crash_reference, crash):
    script, reference = crash_reference
    root = tmp_path / "ds"
    rc = _run_child(script, root, 7, crash)
    assert rc == -signal.SIGKILL, f"the child was meant to die at {crash} (rc {rc})"
    # the crashed folder: everything the metadata claims is there and complete
    if (root / "meta/info.json").is_file():
        ds = load_dataset(root)
        allowed = ("meta/unidex.json: the dataset is not finalized", "orphan data file", "temp files left",
                   "info.total_", "episode keys cover")
        bad = [p for p in ds.validate() if not p.startswith(allowed)]
        assert bad == [], bad
        assert not ds.complete
        for i in range(ds.num_episodes):
            assert len(ds.episode(i, [ACTION])[ACTION]) == ds.episodes[i]["length"]
        # without resume the folder is refused
        with pytest.raises(InputError, match="resume=True"):
            DatasetWriter(root, fps=30, features=faas_features(pointcloud_points=POINTS))
    _run_child(script, root, 7, "none")  # the same command again (it always passes resume=True)
    got = _snapshot(root)
    assert load_dataset(root).validate() == []
    assert got["data_files"] == reference["data_files"]
    assert set(got["episodes"]) == set(reference["episodes"])
    for key, arrays in reference["episodes"].items():
        for k, v in arrays.items():
            assert_same(got["episodes"][key][k], v, f"{key} {k}")
    assert got["rows"] == reference["rows"]
    assert got["meta"] == reference["meta"]
