"""Issue acceptance, end to end through the CLI, for every first-party policy (UniDex-VLA, DP3, DP, π0): one
converted dataset (the one-hand 90-frame `unidex demo --images` dataset: 2,000-point clouds and the 224x224
egocentric video), `unidex train --policy P --preset tiny --steps 300 --batch-size 8`, the loss falls at least 10x
(mean of the last tenth of the logged steps against the first tenth) and `unidex eval --dataset` on the same
dataset reports a fingertip error at most half that of a 1-step run, with the same fields for every policy.

The fingertip error is computed by FAAS decoding and the numpy reference FK (independent of the training code);
the 1-step run is the reference the trained model must beat.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("torch")
pytest.importorskip("lerobot")

pytestmark = pytest.mark.integration


def _unidex(*args, timeout=1500) -> str:
    """``unidex ARGS`` in a fresh process (the demo: rendering and conversion, as a user runs it)."""
    proc = subprocess.run([sys.executable, "-c", "from unidex_core.cli import main; main()", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env={**os.environ, "HF_HUB_OFFLINE": "1"})
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    return proc.stdout


def _cli(*args) -> str:
    """``unidex ARGS`` through the same click app in this process (train and eval: saves a torch/lerobot import
    per command; the registry is the installed plugins')."""
    from click.testing import CliRunner

    from unidex_core import registry
    from unidex_core.cli import cli

    registry.set_registry(registry.build_registry(discover=True))
    res = CliRunner().invoke(cli, [str(a) for a in args])
    assert res.exit_code == 0, res.output[-4000:] + repr(res.exception)
    return res.stdout


POLICIES = ("unidex-vla", "dp3", "dp", "pi0")
EVAL_FIELDS = {"policy", "checkpoint", "windows", "fingertip_error_mm"}


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("acceptance") / "demo"
    _unidex("demo", "--hand", "inspire", "--frames", 90, "--points", 2000, "--images", "--output", out)
    return out / "dataset"


@pytest.mark.parametrize("policy", POLICIES)
def test_tiny_policy_learns_the_demo(policy: str, demo: Path, tmp_path: Path):
    data = demo
    runs = {}
    for steps in (300, 1):
        out = tmp_path / f"run{steps}"
        _cli("train", "--policy", policy, "--preset", "tiny", "--dataset", data, "--steps", steps,
                "--batch-size", 8, "--out", out, "--no-progress")
        runs[steps] = out
    rows = [json.loads(line) for line in (runs[300] / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows] == list(range(1, 301))
    tenth = len(rows) // 10
    first = sum(r["loss"] for r in rows[:tenth]) / tenth
    last = sum(r["loss"] for r in rows[-tenth:]) / tenth
    assert first / last >= 10, (first, last)
    assert (runs[300] / "loss.png").stat().st_size > 1000
    err = {}
    for steps, run in runs.items():
        res = json.loads(_cli("eval", "--run", run, "--dataset", data, "--json", "--max-windows", 45))
        assert res["windows"] == 45 and res["checkpoint"] == f"step-{steps:06d}"
        assert EVAL_FIELDS <= set(res), sorted(res)
        err[steps] = res["fingertip_error_mm"]
    assert err[300] <= 0.5 * err[1], err
