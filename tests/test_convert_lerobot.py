"""The dataset ``unidex demo`` converts is read by the real ``lerobot`` (0.6.x, in this process).

Same fixture and skip rules as tests/test_lerobot_compat.py (skipped when lerobot is not
importable, unless ``UNIDEX_REQUIRE_LEROBOT=1``). :func:`run_lerobot_checks` opens the converted
dataset offline with ``LeRobotDataset(repo_id, root=...)`` and compares every frame (FAAS state,
action, mask, point cloud, residuals) and the features with what our reader returns, runs a
``delta_timestamps`` window query (action and point cloud) and a DataLoader batch, and writes the
same frames with LeRobot's own writer to compare the layouts.
"""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

pytest.importorskip("pyarrow")
pytest.importorskip("torch")

from test_lerobot_compat import run_lerobot_checks  # noqa: E402

pytestmark = [pytest.mark.integration, pytest.mark.lerobot]


def test_lerobot_reads_the_converted_demo(tmp_path, installed, lerobot):
    from unidex_core.cli import cli
    from unidex_core.exchange import load_dataset
    from unidex_core.exchange.features import DEFAULT_KEYS

    res = CliRunner().invoke(cli, ["demo", "--output", str(tmp_path / "demo"), "--hand", "shadow", "--hand",
                                   "inspire", "--frames", "8", "--points", "256", "--two-hands"])
    assert res.exit_code == 0, res.output
    root = tmp_path / "demo" / "dataset"
    ds = load_dataset(root)
    assert ds.validate() == [] and ds.num_episodes == 2
    info = json.loads((root / "meta" / "info.json").read_text())
    features = {k: v for k, v in info["features"].items() if k not in DEFAULT_KEYS}
    assert features["observation.pointcloud"]["shape"] == [256, 6]
    episodes = [{k: v for k, v in ds.episode(i).items() if k in features} for i in range(ds.num_episodes)]
    assert all(ep["observation.faas_mask"][:, [0, 9]].all() for ep in episodes)  # both hands, every frame
    meta = {"fps": ds.fps, "tasks": [ds.episode_task(i) for i in range(ds.num_episodes)], "features": features}
    report = run_lerobot_checks(lerobot, root, meta, episodes, tmp_path / "lerobot_written", info["robot_type"])
    assert report.ok, f"lerobot {lerobot.version}:\n" + "\n".join(report.failed)
    names = {c["check"] for c in report.checks}
    assert {"dataset: every frame equals what was written", "dataset: delta_timestamps windows and *_is_pad",
            "metadata: features dtype/shape"} <= names
