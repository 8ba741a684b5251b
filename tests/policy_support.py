"""The policy tests' shared pieces: datasets from the author kit (:mod:`unidex_core.testing.policy_data`), the
installed registry, and ``lerobot-train`` run as a user runs it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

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
