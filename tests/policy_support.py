"""The policy tests' shared pieces: datasets from the author kit (:mod:`unidex_core.testing.policy_data`), the
installed registry and the fixtures on it, a short training loop, ``unidex train``/``unidex eval`` and
``lerobot-train`` run as a user runs them."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from unidex_core.testing.policy_data import episode_arrays, write_policy_dataset  # noqa: F401

BIN = Path(sys.executable).parent


def installed_registry(policy: str, hand: str = "inspire"):
    """The registry of the installed plugins; skips when ``hand`` or ``policy`` is not installed."""
    from unidex_core.registry import build_registry

    r = build_registry(discover=True)
    if hand not in r.hands.names() or policy not in r.policies.names():
        pytest.skip(f"needs the installed hand '{hand}' and policy '{policy}'")
    return r


def use_registry(reg):
    from unidex_core import registry

    registry.set_registry(reg)
    return reg


def hands_normalizer(reg):
    """The FAAS normaliser over every registered hand (what ``unidex train`` uses)."""
    from unidex_core import faas

    return faas.Normalizer.from_hands([reg.hands.get(n) for n in reg.hands.names()])


def policy_fixtures(policy: str, hand: str) -> tuple[Any, Any, Any]:
    """A policy test module's fixtures ``reg`` (module scope: :func:`installed_registry` of ``policy`` and ``hand``),
    ``use_reg`` (that registry as the process-wide one for the test) and ``norm`` (module scope:
    :func:`hands_normalizer`): ``reg, use_reg, norm = policy_fixtures("dp", HAND)``."""

    @pytest.fixture(scope="module", name="reg")
    def reg_fixture():
        return installed_registry(policy, hand)

    @pytest.fixture(name="use_reg")
    def use_reg_fixture(reg):
        return use_registry(reg)

    @pytest.fixture(scope="module", name="norm")
    def norm_fixture(reg):
        return hands_normalizer(reg)

    return reg_fixture, use_reg_fixture, norm_fixture


def train_losses(model, loss: Callable[[], Any], steps: int, lr: float = 3e-3, optimizer: Any = None) -> list[float]:
    """The losses of ``steps`` steps of ``optimizer`` (default AdamW) at ``lr`` on ``model``'s trainable parameters,
    each step minimising ``loss()`` (a closure over the batch and the random draws)."""
    import torch

    params = [p for p in model.parameters() if p.requires_grad]
    opt = (optimizer or torch.optim.AdamW)(params, lr=lr)
    losses = []
    for _ in range(steps):
        value = loss()
        opt.zero_grad()
        value.backward()
        opt.step()
        losses.append(float(value.detach()))
    return losses


def unidex_train_and_eval(policy: str, hand: str, ds: Path, tmp_path: Path, *options: str) -> tuple[dict, dict]:
    """``unidex train --policy POLICY --preset tiny`` for 3 steps of batch 2 on ``ds`` (``options`` appended, e.g.
    ``--set k=v``), then ``unidex eval --json`` of the run on 4 windows of ``ds``: the run's config (``run.json``)
    and the evaluation, checked to name ``policy``, to cover 4 windows and to give a finite fingertip error for
    ``hand`` alone."""
    import numpy as np
    from click.testing import CliRunner

    from unidex_core.cli import cli

    run = tmp_path / "run"
    res = CliRunner().invoke(cli, ["train", "--policy", policy, "--preset", "tiny", "--dataset", str(ds), "--steps",
                                   "3", "--batch-size", "2", "--out", str(run), "--no-progress", *options],
                             catch_exceptions=False)
    assert res.exit_code == 0, res.output
    cfg = json.loads((run / "run.json").read_text())["config"]
    res = CliRunner().invoke(cli, ["eval", "--run", str(run), "--dataset", str(ds), "--json", "--max-windows", "4"],
                             catch_exceptions=False)
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["policy"] == policy and out["windows"] == 4
    assert np.isfinite(out["fingertip_error_mm"]) and out["fingertip_error_mm_by_hand"].keys() == {hand}
    return cfg, out


def lerobot_train(policy_type: str, dataset: Path, tmp_path: Path, steps: int = 2, batch_size: int = 2,
                  extra: tuple[str, ...] = ()) -> Path:
    """Run ``lerobot-train --policy.type=POLICY_TYPE --policy.preset=tiny`` on ``dataset`` in a subprocess (CPU,
    offline, no wandb) and return its last ``pretrained_model`` folder; skips without ``lerobot-train``."""
    if not (BIN / "lerobot-train").is_file():
        pytest.skip("lerobot-train is not installed in this environment")
    env = {k: v for k, v in os.environ.items() if k != "UNIDEX_LOAD_PLUGINS"}
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", HF_HUB_OFFLINE="1", WANDB_MODE="disabled", MPLBACKEND="Agg")
    out = tmp_path / "OUT"
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    cmd = [BIN / "lerobot-train", f"--policy.type={policy_type}", "--policy.preset=tiny", "--dataset.repo_id=local/x",
           f"--dataset.root={dataset}", f"--steps={steps}", f"--batch_size={batch_size}", "--policy.device=cpu",
           "--policy.push_to_hub=false", f"--output_dir={out}", f"--save_freq={steps}", "--num_workers=0",
           "--wandb.enable=false", *extra]
    res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=env, timeout=300, cwd=cwd)
    assert res.returncode == 0, f"{res.stdout[-3000:]}\n{res.stderr[-6000:]}"
    return out / "checkpoints" / "last" / "pretrained_model"


def load_lerobot_policy(policy_type: str, pretrained: Path, reg):
    """``get_policy_class(policy_type).from_pretrained(pretrained)`` with ``reg`` as the registry (the plugin's
    ``lerobot_policy_<type>`` module imported first, as LeRobot's plugin discovery does)."""
    import importlib

    from lerobot.policies.factory import get_policy_class

    importlib.import_module(f"lerobot_policy_{policy_type}")

    use_registry(reg)
    return get_policy_class(policy_type).from_pretrained(str(pretrained))


def lerobot_train_and_load(policy_type: str, dataset: Path, tmp_path: Path, reg) -> tuple[dict, Any]:
    """:func:`lerobot_train` on ``dataset``, then :func:`load_lerobot_policy` of its checkpoint: the saved
    ``config.json`` (checked to name ``policy_type``) and the loaded policy."""
    pretrained = lerobot_train(policy_type, dataset, tmp_path)
    saved = json.loads((pretrained / "config.json").read_text())
    assert saved["type"] == policy_type
    return saved, load_lerobot_policy(policy_type, pretrained, reg)
