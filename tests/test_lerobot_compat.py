"""Datasets written by UniDex are read by the real ``lerobot`` (0.4.4, in its own venv).

The venv is built once by tools/lerobot_venv.sh under ``$UNIDEX_LEROBOT_VENV`` (default
``<repo>/.venv-lerobot``, gitignored; about 1.4 GB, 2-4 minutes from PyPI). Without network the
test is skipped, unless ``UNIDEX_REQUIRE_LEROBOT=1`` (CI), which turns the skip into a failure.

In that venv tools/lerobot_check.py opens our dataset with ``LeRobotDataset(repo_id, root=...)``
offline, compares every frame, the features, stats shapes, a ``delta_timestamps`` window query and
a DataLoader batch, then writes the same frames with LeRobot's own writer and compares the layouts.
Back here our reader reads LeRobot's dataset (several episodes per data file).
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyarrow")

from unidex_core.exchange import DatasetWriter, faas_features, load_dataset  # noqa: E402

pytestmark = [pytest.mark.integration, pytest.mark.lerobot]

REPO = Path(__file__).resolve().parents[1]
POINTS = 32


def _venv() -> Path:
    return Path(os.environ.get("UNIDEX_LEROBOT_VENV") or REPO / ".venv-lerobot")


def _skip_or_fail(reason: str):
    if os.environ.get("UNIDEX_REQUIRE_LEROBOT") == "1":
        pytest.fail(reason)
    pytest.skip(reason)


@pytest.fixture(scope="module")
def lerobot_python() -> Path:
    venv = _venv()
    script = REPO / "tools" / "lerobot_venv.sh"
    try:
        proc = subprocess.run(["bash", str(script), str(venv)], capture_output=True, text=True, timeout=1200)
    except subprocess.TimeoutExpired:
        _skip_or_fail(f"building the lerobot venv at {venv} took more than 20 minutes")
    if proc.returncode != 0:
        tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-8:])
        _skip_or_fail(f"could not build the lerobot venv at {venv} with {script} (no network?):\n{tail}")
    return venv / "bin" / "python"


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


def test_lerobot_reads_our_dataset(tmp_path, lerobot_python):
    features = faas_features(pointcloud_points=POINTS)
    episodes = [_frames(1, 6), _frames(2, 9), _frames(3, 4)]
    tasks = ["pick up the mug", "pour water", "pick up the mug"]
    root = tmp_path / "ours"
    w = DatasetWriter(root, fps=30, features=features, robot_type="shadow",
                      info_extra={"hands": ["shadow"], "source": "tests"})
    for e, (ep, task) in enumerate(zip(episodes, tasks)):
        with w.begin_episode(f"clip{e}") as rec:
            rec.add_frames(ep)
            rec.commit(task)
    w.finalize()
    assert load_dataset(root).validate() == []

    expected = tmp_path / "expected.npz"
    meta = {"fps": 30, "tasks": tasks, "features": {f.name: f.to_lerobot() for f in features}}
    np.savez(expected, meta=json.dumps(meta),
             **{f"ep{e}/{k}": v for e, ep in enumerate(episodes) for k, v in ep.items()})
    ref = tmp_path / "lerobot_written"
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1", "HF_HOME": str(tmp_path / "hf"),
           "HF_LEROBOT_HOME": str(tmp_path / "hf_lerobot"), "PYTHONPATH": ""}
    proc = subprocess.run([str(lerobot_python), str(REPO / "tools" / "lerobot_check.py"), "--root", str(root),
                           "--expected", str(expected), "--reference-out", str(ref), "--robot-type", "shadow"],
                          capture_output=True, text=True, timeout=600, env=env)
    try:
        report = json.loads(proc.stdout)
    except json.JSONDecodeError:
        pytest.fail(f"lerobot_check.py printed no report (rc {proc.returncode}):\n{proc.stderr[-3000:]}")
    failed = [f"{c['check']}: {c['detail']}" for c in report["checks"] if not c["ok"]]
    assert report["ok"] and not failed, "\n".join(failed)
    assert report["lerobot"].startswith("0.4")
    assert len(report["checks"]) >= 15

    # our reader on LeRobot's own output (episodes share one data file there)
    theirs = load_dataset(ref)
    assert theirs.validate() == []
    assert theirs.num_episodes == 3 and theirs.tasks == ["pick up the mug", "pour water"]
    for e, ep in enumerate(episodes):
        got = theirs.episode(e)
        for k, v in ep.items():
            np.testing.assert_array_equal(got[k], v, err_msg=f"episode {e} {k}")
