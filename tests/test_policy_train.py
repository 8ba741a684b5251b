"""``unidex train`` / ``unidex eval`` end to end, in real processes.

- resume after a real ``kill -9`` ends with the weights of an uninterrupted run (and one metrics line a step);
- two processes (``torchrun``, gloo on the CPU) end with identical weights on both ranks;
- the real ``lerobot-train --policy.type=unidex_vla`` trains, and LeRobot's own factory loads its checkpoint;
- ``unidex eval --json``: its fields, held-out episodes, and the fingertip metric against pytorch-kinematics;
- the loss falls on a one-episode dataset.

Subprocesses of ``.venv/bin/unidex`` see the installed plugins (entry points); in-process tests ask for them
with ``build_registry(discover=True)`` (tests/conftest.py blocks discovery by default).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from policy_support import write_policy_dataset

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
UNIDEX = BIN / "unidex"
HAND = "leap"  # no mimic joints: pytorch-kinematics is an honest reference
SMALL = ["--set", "pc_groups=8", "--set", "pc_group_size=8", "--set", "chunk_size=8"]
SMALL_OVERRIDES = {"pc_groups": 8, "pc_group_size": 8, "chunk_size": 8}
POLICY = "unidex-vla"


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("UNIDEX_LOAD_PLUGINS",)}
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", HF_HUB_OFFLINE="1", WANDB_MODE="disabled",
               MPLBACKEND="Agg", TOKENIZERS_PARALLELISM="false")
    env.update(extra)
    return env


def _train_args(dataset: Path, out: Path, *more: str) -> list[str]:
    return [str(UNIDEX), "train", "--policy", POLICY, "--preset", "tiny", "--dataset", str(dataset),
            "--out", str(out), "--no-progress", *SMALL, *more]


def _run(cmd, timeout: float = 240, **kw) -> subprocess.CompletedProcess:
    res = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=kw.pop("env", _env()),
                         timeout=timeout, **kw)
    assert res.returncode == 0, f"{cmd[:2]} failed ({res.returncode}):\n{res.stdout[-3000:]}\n{res.stderr[-6000:]}"
    return res


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _metrics(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines() if line.strip()]


# --- fixtures ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def reg():
    from unidex_core.registry import build_registry

    r = build_registry(discover=True)
    if HAND not in r.hands.names() or POLICY not in r.policies.names():
        pytest.skip(f"needs the installed hand '{HAND}' and policy '{POLICY}'")
    return r


@pytest.fixture
def use_reg(reg):
    """The installed plugins as the process-wide registry (conftest restores the previous one)."""
    from unidex_core import registry

    registry.set_registry(reg)
    return reg


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("policy_train")


@pytest.fixture(scope="module")
def ds2(reg, work) -> Path:
    """Two episodes: ``val_fraction`` 0.1 holds one of them out."""
    return write_policy_dataset(work / "ds2", reg.hands.get(HAND), lengths=(32, 30), points=64)


@pytest.fixture(scope="module")
def ds1(reg, work) -> Path:
    """One episode: nothing held out."""
    return write_policy_dataset(work / "ds1", reg.hands.get(HAND), lengths=(40,), points=64, seed=3)


@pytest.fixture(scope="module")
def resumed(ds2, work):
    """Run A (killed with SIGKILL after its step-8 checkpoint, then resumed) and run B (uninterrupted)."""
    from unidex_core.policy.checkpoint import latest_checkpoint

    a, b = work / "A", work / "B"
    args = ["--steps", "16", "--save-every", "4", "--batch-size", "2"]
    t0 = time.time()
    proc_b = subprocess.Popen([str(c) for c in _train_args(ds2, b, *args)], env=_env(), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    proc_a = subprocess.Popen([str(c) for c in _train_args(ds2, a, *args)], env=_env(), stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True)
    marker = a / "checkpoints" / "step-000008" / "meta.json"
    try:
        while not marker.is_file():
            if proc_a.poll() is not None:
                pytest.fail(f"run A ended ({proc_a.returncode}) before its step-8 checkpoint:\n{proc_a.stderr.read()}")
            if time.time() - t0 > 240:
                pytest.fail("run A: no step-8 checkpoint after 240 s")
            time.sleep(0.02)
        os.kill(proc_a.pid, signal.SIGKILL)
        proc_a.wait(timeout=30)
    finally:
        if proc_a.poll() is None:
            proc_a.kill()
            proc_a.wait()
    assert proc_a.returncode == -signal.SIGKILL
    killed_at = latest_checkpoint(a)
    assert killed_at is not None and killed_at.name in ("step-000008", "step-000012"), killed_at
    assert not (a / "checkpoints" / "step-000016").exists(), "run A finished before it was killed"
    logged_before = [r["step"] for r in _metrics(a)]
    resume = _run(_train_args(ds2, a, *args, "--resume"))
    out_b, err_b = proc_b.communicate(timeout=300)
    assert proc_b.returncode == 0, err_b[-6000:]
    return {"A": a, "B": b, "killed_at": killed_at.name, "logged_before": logged_before,
            "resume_out": resume.stdout, "seconds": time.time() - t0}


@pytest.fixture(scope="module")
def loss_run(ds1, work) -> Path:
    run = work / "L"
    # the tiny preset's "short" recipe at lr 1e-3 and batch 4 only takes the loss from ~1.3 to ~0.95 in 60 steps
    # (cosine decay: the last third barely moves); a larger step and batch show the fall within this budget
    _run(_train_args(ds1, run, "--steps", "80", "--batch-size", "8", "--lr", "3e-3", "--save-every", "80"),
         timeout=300)
    return run


# --- 1. resume after kill -9 ---------------------------------------------------------------------
@pytest.mark.integration
def test_resume_after_sigkill_matches_uninterrupted_run(resumed):
    from safetensors.torch import load_file

    a, b = resumed["A"], resumed["B"]
    assert "trained 16 steps" in resumed["resume_out"]
    wa = load_file(str(a / "checkpoints" / "step-000016" / "model.safetensors"))
    wb = load_file(str(b / "checkpoints" / "step-000016" / "model.safetensors"))
    assert wa.keys() == wb.keys()
    import torch

    for k in wa:
        assert wa[k].shape == wb[k].shape, k
        if wa[k].is_floating_point():
            torch.testing.assert_close(wa[k], wb[k], rtol=1e-5, atol=1e-7, msg=lambda m, k=k: f"{k}: {m}")
        else:
            assert torch.equal(wa[k], wb[k]), k
    # the weights moved: the comparison is not between two untrained models
    w4 = load_file(str(b / "checkpoints" / "step-000004" / "model.safetensors"))
    assert any(not torch.equal(w4[k], wb[k]) for k in wb if wb[k].is_floating_point())
    rows = _metrics(a)
    assert [r["step"] for r in rows] == list(range(1, 17)), (resumed["logged_before"], [r["step"] for r in rows])
    assert all(isinstance(r["loss"], float) and np.isfinite(r["loss"]) for r in rows)
    # and the resumed run logged the same losses as the uninterrupted one
    np.testing.assert_allclose([r["loss"] for r in rows], [r["loss"] for r in _metrics(b)], rtol=1e-4)
    assert (a / "checkpoints" / "LATEST").read_text().strip() == "step-000016"
    assert not list((a / "checkpoints").glob(".tmp-*"))


def test_latest_checkpoint_skips_temporary_and_incomplete_folders(tmp_path):
    from unidex_core.policy.checkpoint import latest_checkpoint

    assert latest_checkpoint(tmp_path) is None
    root = tmp_path / "checkpoints"
    good = root / "step-000004"
    good.mkdir(parents=True)
    (good / "model.safetensors").write_bytes(b"")
    (good / "meta.json").write_text(json.dumps({"step": 4, "complete": True}))
    assert latest_checkpoint(tmp_path) == good
    no_meta = root / "step-000008"  # killed while writing: every file but meta.json
    no_meta.mkdir()
    (no_meta / "model.safetensors").write_bytes(b"")
    tmp = root / ".tmp-step-000012"  # a complete-looking folder not yet renamed
    tmp.mkdir()
    (tmp / "meta.json").write_text(json.dumps({"step": 12, "complete": True}))
    torn = root / "step-000016"  # meta.json cut short
    torn.mkdir()
    (torn / "meta.json").write_text('{"step": 16, "comp')
    not_done = root / "step-000020"
    not_done.mkdir()
    (not_done / "meta.json").write_text(json.dumps({"step": 20, "complete": False}))
    (root / "LATEST").write_text("step-000008")  # even when LATEST names an incomplete one
    assert latest_checkpoint(tmp_path) == good


def test_train_refuses_a_non_empty_out_without_resume(ds2, tmp_path):
    from click.testing import CliRunner

    from unidex_core.cli import cli

    out = tmp_path / "run"
    out.mkdir()
    (out / "something").write_text("x")
    res = CliRunner().invoke(cli, ["train", "--policy", POLICY, "--dataset", str(ds2), "--out", str(out),
                                   "--steps", "1", "--no-progress"])
    assert res.exit_code == 1, res.output
    assert "exists and is not empty" in res.output and "--resume" in res.output, res.output
    assert "Traceback" not in res.output
    assert sorted(p.name for p in out.iterdir()) == ["something"]


# --- 2. two processes ----------------------------------------------------------------------------
@pytest.mark.integration
def test_two_processes_end_with_identical_weights(ds2, tmp_path):
    from safetensors import safe_open
    from safetensors.torch import load_file

    run, wdir = tmp_path / "D", tmp_path / "weights"
    port = _free_port()
    cmd = [BIN / "torchrun", "--nproc_per_node", "2", "--master_addr", "127.0.0.1", "--master_port", str(port),
           REPO / "tests" / "policy_ddp_worker.py", ds2, run, wdir]
    _run(cmd, timeout=300, env=_env(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port)), cwd=tmp_path)
    r0, r1 = load_file(str(wdir / "rank0.safetensors")), load_file(str(wdir / "rank1.safetensors"))
    for f in ("rank0", "rank1"):
        with safe_open(str(wdir / f"{f}.safetensors"), "pt") as h:
            meta = h.metadata()
        assert meta["world_size"] == "2" and meta["wrapper"] == "DistributedDataParallel", meta
    assert r0.keys() == r1.keys()
    import torch

    differ = sorted(k for k in r0 if not torch.equal(r0[k], r1[k]))
    # parameters are identical on both ranks; BatchNorm running statistics are per rank by DDP's design (each
    # rank's last forward updates them from its own samples; rank 0's are the ones saved)
    assert all(k.endswith(("running_mean", "running_var")) for k in differ), differ
    ckpt = load_file(str(run / "checkpoints" / "step-000004" / "model.safetensors"))
    assert all(torch.equal(ckpt[k], r0[k]) for k in r0)
    info = json.loads((run / "run.json").read_text())
    spec = json.loads((run / "checkpoints" / "step-000004" / "data_spec.json").read_text())
    assert info["data"]["world_size"] == 2 and spec["world_size"] == 2
    assert [r["step"] for r in _metrics(run)] == [1, 2, 3, 4]


# --- 3. lerobot-train ----------------------------------------------------------------------------
@pytest.mark.integration
@pytest.mark.lerobot
def test_lerobot_train_and_lerobot_factory_load(ds2, tmp_path, use_reg):
    pytest.importorskip("lerobot")
    if not (BIN / "lerobot-train").is_file():
        pytest.skip("lerobot-train is not installed in this environment")
    # lerobot's own policy types, before any UniDex module is imported (a fresh interpreter)
    probe = ("import json, sys; import lerobot.policies; from lerobot.configs.policies import PreTrainedConfig; "
             "print(json.dumps({'choices': sorted(PreTrainedConfig.get_known_choices()), "
             "'ours': sorted(m for m in sys.modules if m.startswith('unidex'))}))")
    probe_proc = subprocess.Popen([sys.executable, "-c", probe], env=_env(), stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    out = tmp_path / "OUT"
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    _run([BIN / "lerobot-train", "--policy.type=unidex_vla", "--policy.preset=tiny", "--dataset.repo_id=local/x",
          f"--dataset.root={ds2}", "--steps=3", "--batch_size=2", "--policy.device=cpu", "--policy.push_to_hub=false",
          f"--output_dir={out}", "--save_freq=3", "--num_workers=0", "--wandb.enable=false",
          "--policy.pc_groups=8", "--policy.pc_group_size=8", "--policy.chunk_size=8"], timeout=300, cwd=cwd)
    p_out, p_err = probe_proc.communicate(timeout=120)
    assert probe_proc.returncode == 0, p_err[-3000:]
    probe_res = json.loads(p_out.strip().splitlines()[-1])
    assert "act" in probe_res["choices"] and "unidex_vla" not in probe_res["choices"], probe_res["choices"]
    assert probe_res["ours"] == [], probe_res["ours"]

    pretrained = out / "checkpoints" / "last" / "pretrained_model"
    assert (out / "checkpoints" / "000003" / "pretrained_model" / "model.safetensors").is_file()
    assert (pretrained / "config.json").is_file() and (pretrained / "model.safetensors").is_file()
    assert json.loads((pretrained / "config.json").read_text())["type"] == "unidex_vla"

    import torch
    from lerobot.policies.factory import get_policy_class
    from safetensors.torch import load_file

    import unidex_policies.unidex_vla.configuration_unidex_vla  # noqa: F401  (registers the type)

    cls = get_policy_class("unidex_vla")
    assert cls.__module__ == "unidex_policies.unidex_vla.modeling_unidex_vla"
    policy = cls.from_pretrained(str(pretrained))
    assert policy.config.chunk_size == 8 and policy.config.pc_groups == 8 and policy.config.preset == "tiny"
    saved = load_file(str(pretrained / "model.safetensors"))
    loaded = policy.state_dict()
    assert saved.keys() == loaded.keys()
    for k in saved:
        assert torch.equal(saved[k], loaded[k].cpu()), k

    # a prediction from the loaded policy equals one of the inner UniDex policy built from the same weights
    from unidex_core.policy.batch import STATE, prepare_observation
    from unidex_core.policy.chunks import absolute_chunk
    from unidex_core.policy.data import DatasetView, WindowDataset, collate
    from unidex_core.policy.train import make_normalizer
    from unidex_policies.unidex_vla.policy import FAMILY

    view = DatasetView(ds2)
    wins = WindowDataset(view, policy.chunk)
    raw = collate([wins[i] for i in (0, 17, 40)])
    obs = {k: v for k, v in raw.items() if k.startswith("observation.") or k == "task"}
    policy.eval()
    pred = policy.predict_action_chunk(obs, generator=torch.Generator().manual_seed(7))
    again = policy.predict_action_chunk(obs, generator=torch.Generator().manual_seed(7))
    assert pred.shape == (3, 8, 82) and torch.isfinite(pred).all()
    assert torch.equal(pred, again)
    inner = FAMILY.build(policy.config.to_unidex(), make_normalizer())
    inner.load_state_dict({k[len("inner."):]: v for k, v in saved.items() if k.startswith("inner.")})
    inner.eval()
    o = prepare_observation(obs, inner.normalizer)
    predicted = inner.predict_chunk(o, generator=torch.Generator().manual_seed(7))
    ref = absolute_chunk(inner.normalizer.unnormalize(predicted),
                         raw[STATE])
    torch.testing.assert_close(pred, ref, rtol=1e-5, atol=1e-6)


# --- 4. unidex eval ------------------------------------------------------------------------------
@pytest.mark.integration
def test_eval_json_on_held_out_episodes(resumed, ds2, use_reg):
    from click.testing import CliRunner

    from unidex_core.cli import cli

    run = resumed["B"]
    info = json.loads((run / "run.json").read_text())
    held = info["data"]["datasets"][0]["held_out_episodes"]
    assert len(held) == 1
    res = CliRunner().invoke(cli, ["eval", "--run", str(run), "--json", "--max-windows", "12"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert isinstance(out["fingertip_error_mm"], float) and np.isfinite(out["fingertip_error_mm"])
    assert out["fingertip_error_mm"] > 0
    assert isinstance(out["action_mse"], float) and out["action_mse"] > 0
    assert set(out["action_mse_by_group"]) == {"wrist_rotation", "wrist_translation", "joints"}
    assert set(out["fingertip_error_mm_by_side"]) == {"right"}
    assert out["evaluated"] == f"held-out episodes {held}"
    assert out["windows"] == 12 and out["checkpoint"] == "step-000016"


@pytest.mark.integration
def test_eval_without_held_out_episodes_needs_a_dataset(loss_run, ds1, use_reg):
    from click.testing import CliRunner

    from unidex_core.cli import cli

    res = CliRunner().invoke(cli, ["eval", "--run", str(loss_run), "--json"])
    assert res.exit_code == 1, res.output
    assert "held out no episode" in res.output and "--dataset" in res.output, res.output
    assert "Traceback" not in res.output
    res = CliRunner().invoke(cli, ["eval", "--run", str(loss_run), "--dataset", str(ds1), "--json",
                                   "--max-windows", "6"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["evaluated"] == "all episodes of the dataset" and isinstance(out["fingertip_error_mm"], float)


@pytest.mark.integration
def test_eval_of_a_perfect_prediction_is_zero_mm(resumed, use_reg, monkeypatch):
    from unidex_core.policy.evaluate import EvalOptions, evaluate
    from unidex_policies.unidex_vla.policy import UniDexVLAPolicy

    monkeypatch.setattr(UniDexVLAPolicy, "predict_chunk", lambda self, batch, generator=None, **kw: batch["actions"])
    out = evaluate(EvalOptions(run=str(resumed["B"]), max_windows=16))
    assert out["fingertip_error_mm"] == pytest.approx(0.0, abs=1e-3)
    assert out["fingertip_error_mm_by_side"]["right"] == pytest.approx(0.0, abs=1e-3)
    assert out["action_mse"] == pytest.approx(0.0, abs=1e-12)
    joint = out.get("joint_abs_error", out.get("joint_abs_error_rad"))
    assert joint is None or joint == pytest.approx(0.0, abs=1e-5)


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def test_fingertips_in_camera_match_pytorch_kinematics(reg):
    pk = pytest.importorskip("pytorch_kinematics")
    import torch

    from unidex_core import faas
    from unidex_core.pipeline.episode import wrist_link_in_base
    from unidex_core.policy.evaluate import fingertips_in_camera

    spec = reg.hands.get(HAND)
    side = "right"
    info = spec.urdf_info(side)
    assert not info.mimic, "the reference needs a hand without mimic joints"
    names = list(spec.actuated_joints(side))
    lim = info.limits()
    lo = np.array([lim[j][0] for j in names])
    hi = np.array([lim[j][1] for j in names])
    rng = np.random.default_rng(11)
    M = 5
    q = lo + (hi - lo) * rng.uniform(0.1, 0.9, size=(M, len(names)))
    T_cam_wrist = np.tile(np.eye(4), (M, 1, 1))
    for m in range(M):
        T_cam_wrist[m, :3, :3] = _rot(rng.normal(size=3), rng.uniform(-2.5, 2.5))
        T_cam_wrist[m, :3, 3] = rng.uniform(-0.3, 0.3, size=3) + [0, 0, 0.5]
    vec, mask = faas.encode(spec, {side: q}, {side: T_cam_wrist})
    got = fingertips_in_camera(spec, side, vec.astype(np.float64))

    chain = pk.build_chain_from_urdf(spec.urdf_path(side).read_text().encode()).to(dtype=torch.float64)
    tips = list(spec.side(side).fingertip_links)
    fk = chain.forward_kinematics({n: torch.as_tensor(q[:, i], dtype=torch.float64) for i, n in enumerate(names)})
    p_base = np.stack([fk[t].get_matrix()[:, :3, 3].numpy() for t in tips], axis=1)  # (M, F, 3)
    T_cam_base = T_cam_wrist @ np.linalg.inv(wrist_link_in_base(spec, side))
    ref = np.einsum("mij,mfj->mfi", T_cam_base[:, :3, :3], p_base) + T_cam_base[:, None, :3, 3]
    assert got.shape == (M, len(tips), 3)
    np.testing.assert_allclose(got, ref, atol=1e-6, rtol=0)
    # and the tips moved with the joints (not a constant)
    assert np.ptp(p_base, axis=0).max() > 1e-3


# --- 5. the loss falls ---------------------------------------------------------------------------
@pytest.mark.integration
def test_loss_falls_on_one_episode(loss_run):
    rows = _metrics(loss_run)
    assert [r["step"] for r in rows] == list(range(1, 81))
    losses = np.array([r["loss"] for r in rows])
    assert np.isfinite(losses).all()
    first, last = losses[:10].mean(), losses[-10:].mean()
    assert last < 0.5 * first, (first, last)
    assert (loss_run / "loss.png").is_file() and (loss_run / "checkpoints" / "step-000080" / "meta.json").is_file()
