"""``unidex convert`` executors and crash safety: ``--workers 2`` == ``--workers 1``, the Ray executor
(local Ray) == local, and a ``kill -9`` mid-run followed by ``--resume`` == an uninterrupted run.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("pyarrow")
pytest.importorskip("torch")

from convert_support import assert_same_datasets, run_cli, write_synthetic_h2o  # noqa: E402

HANDS = ("shadow", "inspire")
POINTS = 128


def _config(inp, out, **kw):
    from unidex_core.pipeline import ConvertConfig, EpisodeOptions

    return ConvertConfig(source="h2o", hands=HANDS, input=str(inp), output=str(out),
                         episode=EpisodeOptions(points=POINTS, batch_frames=4), **kw)


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    """Three synthetic sequences and their in-process, single-worker conversion."""
    from convert_support import installed_registry
    from unidex_core import registry
    from unidex_core.pipeline import convert

    base = tmp_path_factory.mktemp("executors")
    inp = write_synthetic_h2o(base / "in", sequences=3, frames=6, size=(48, 36))
    prev = registry.set_registry(installed_registry())
    try:
        if "shadow" not in registry.get_registry().hands.names():
            pytest.skip("first-party hands not installed (make install)")
        s = convert(_config(inp, base / "local"))
    finally:
        registry.set_registry(prev)
    assert s.episodes == 6
    return inp, base / "local"


def test_workers_2_equals_workers_1(tmp_path, installed, baseline):
    from unidex_core.pipeline import convert

    inp, local = baseline
    s = convert(_config(inp, tmp_path / "w2", workers=2))
    assert s.episodes == 6 and not s.failed
    assert_same_datasets(local, tmp_path / "w2")
    assert not (tmp_path / "w2" / ".unidex-spool").exists()


def test_ray_executor_equals_local(tmp_path, installed, baseline):
    ray = pytest.importorskip("ray", reason="Ray is not installed (optional extra: pip install 'unidex-core[ray]')")
    from unidex_core.pipeline import convert

    inp, local = baseline
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"UNIDEX_CALIBRATION_DIR": os.environ["UNIDEX_CALIBRATION_DIR"]}})
    try:
        s = convert(_config(inp, tmp_path / "ray", executor="ray", workers=2))
    finally:
        ray.shutdown()
    assert s.episodes == 6 and not s.failed
    assert_same_datasets(local, tmp_path / "ray")


def _journal_lines(out: Path) -> int:
    try:
        return len((out / "meta" / "unidex_progress.jsonl").read_text().splitlines())
    except FileNotFoundError:
        return 0


@pytest.mark.parametrize("workers,images", [(1, False), (2, False), (1, True)],
                         ids=["workers1", "workers2", "workers1-images"])
def test_kill_9_then_resume_equals_uninterrupted(tmp_path, installed, workers, images):
    from unidex_core.exchange import load_dataset

    if images:
        pytest.importorskip("av")
    inp = write_synthetic_h2o(tmp_path / "in", sequences=6, frames=8, size=(64, 48))
    env = {"UNIDEX_CALIBRATION_DIR": os.environ["UNIDEX_CALIBRATION_DIR"], "OMP_NUM_THREADS": "1"}
    args = ["convert", "--source", "h2o", "--hand", ",".join(HANDS), "--input", inp, "--points", POINTS,
            "--workers", workers, "--quiet", *(["--images", "--raw-images", "--image-size", "64"] if images else [])]
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-c", "from unidex_core.cli import main; main()",
                             *map(str, args), "--output", str(out)], env={**os.environ, **env},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while _journal_lines(out) < 3 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert proc.poll() is None, f"the conversion ended before it could be killed: {proc.communicate()}"
        os.killpg(proc.pid, signal.SIGKILL)  # the CLI and its worker processes
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL
    # what the killed run left: only complete episodes, and a dataset that says it is unfinished
    ds = load_dataset(out)
    assert not ds.complete and 2 <= ds.num_episodes < 12  # (the 3rd journal line may precede its commit point)
    # leftovers of the step that was cut short are allowed (an orphan data file, a temp file, info.json
    # totals one commit behind the episodes table): --resume removes or rebuilds them
    allowed = ("orphan data file", "orphan video file", "temp files left",
               "meta/unidex.json: the dataset is not finalized",
               "info.total_episodes=", "info.total_frames=")
    assert [p for p in ds.validate() if not p.startswith(allowed)] == []
    for i in range(ds.num_episodes):
        assert len(ds.episode(i)["observation.pointcloud"]) == 8
        for key in ds.video_keys:  # every claimed video is complete
            assert ds.episode_video(i, key).shape == (8, 64, 64, 3)
    assert ds.video_keys == (["observation.images.ego", "observation.images.ego_raw"] if images else [])
    refused = run_cli(*args, "--output", out, env=env)
    assert refused.returncode != 0 and "already holds a dataset" in refused.stderr + refused.stdout
    resumed = run_cli(*args, "--output", out, "--resume", "--json", env=env)
    assert resumed.returncode == 0, resumed.stderr
    summary = json.loads(resumed.stdout)
    assert summary["skipped_existing"] == ds.num_episodes and summary["skipped_existing"] + summary["episodes"] == 12
    clean = run_cli(*args, "--output", tmp_path / "clean", env=env)
    assert clean.returncode == 0, clean.stderr
    assert load_dataset(out).complete
    assert_same_datasets(tmp_path / "clean", out)
    assert not list(out.rglob("*.tmp*")) and not (out / ".unidex-spool").exists()
    assert load_dataset(out).validate() == []
