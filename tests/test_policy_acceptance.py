"""Issue acceptance, end to end through the CLI: the one-hand 90-frame demo dataset, `unidex train --policy
unidex-vla --preset tiny --steps 300 --batch-size 8`, the loss falls at least 10x (mean of the last tenth of the
logged steps against the first tenth) and `unidex eval --dataset` on the same dataset reports a fingertip error
at most half that of a 1-step run.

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
    proc = subprocess.run([sys.executable, "-c", "from unidex_core.cli import main; main()", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env={**os.environ, "HF_HUB_OFFLINE": "1"})
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    return proc.stdout


def test_tiny_vla_learns_the_demo(tmp_path: Path):
    _unidex("demo", "--hand", "inspire", "--frames", 90, "--points", 2000, "--output", tmp_path / "demo")
    data = tmp_path / "demo" / "dataset"
    runs = {}
    for steps in (300, 1):
        out = tmp_path / f"run{steps}"
        _unidex("train", "--policy", "unidex-vla", "--preset", "tiny", "--dataset", data, "--steps", steps,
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
        res = json.loads(_unidex("eval", "--run", run, "--dataset", data, "--json", "--max-windows", 45))
        assert res["windows"] == 45 and res["checkpoint"] == f"step-{steps:06d}"
        err[steps] = res["fingertip_error_mm"]
    assert err[300] <= 0.5 * err[1], err
