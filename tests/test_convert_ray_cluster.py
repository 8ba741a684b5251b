"""``unidex convert --executor ray`` on a Ray cluster, run as a user runs it.

- a cluster started with ``ray start --head`` (loopback only, 2 CPUs, no dashboard, its own temp dir);
- the CLI in a subprocess joins it through ``RAY_ADDRESS``, from the user's folder with relative
  ``--input``/``--output`` (the Ray workers start in another folder);
- one Ray worker process is killed with SIGKILL while it runs a conversion task, and Ray runs the
  task again (the session's worker logs hold one task start more than there are tasks);
- the dataset equals the one ``--executor local`` writes from the same input: the same episodes
  in the same order, the data and episode parquet files equal as pyarrow reads them, the same
  statistics and tasks; nothing lost or duplicated (global indices 0..N-1, each (episode, frame)
  once) and no spool or temp file left.

The reference is the local executor's run of the same command (the default sampler and the
retargeting are deterministic whatever the executor, worker or thread count).
The cluster is stopped by signalling the processes of its session (those ``ray start`` spawned), not
with ``ray stop``, which kills every Ray process of the machine.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyarrow")
pytest.importorskip("torch")

from convert_support import assert_same_datasets, write_synthetic_h2o  # noqa: E402
from optional_support import in_ci, require_optional  # noqa: E402

pytestmark = pytest.mark.integration

HAND = "shadow"
CLIPS = 4
FRAMES = 30
POINTS = 128
TASK_TITLE = "ray::run_task"  # the process title of a Ray worker while it runs the task (named in _run_ray)
TASK_MARK = ":task_name:run_task"  # what a Ray worker writes into its log file as a task starts
CLI = [sys.executable, "-c", "from unidex_core.cli import main; main()"]


def _session_procs(sid: int) -> dict[int, str]:
    """pid -> command line (or process title) of the live processes in session ``sid`` (Linux ``/proc``)."""
    out = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            fields = stat[stat.rindex(")") + 2:].split()  # after "pid (comm) ": state ppid pgrp session ...
            if int(fields[3]) != sid or fields[0] == "Z":
                continue
            out[int(d.name)] = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
        except (OSError, ValueError, IndexError):
            continue
    return out


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Cluster:
    """A one-node Ray cluster from ``ray start --head`` in its own process group and temp dir."""

    def __init__(self, ray_cli: Path, env: dict):
        # short: Ray's unix sockets live under it (at most 107 bytes a path)
        self.temp = Path(tempfile.mkdtemp(prefix="unidex-ray-"))
        self.port = _free_port()
        self.address = f"127.0.0.1:{self.port}"
        self.proc = subprocess.Popen(
            [str(ray_cli), "start", "--head", "--node-ip-address", "127.0.0.1", "--port", str(self.port),
             "--num-cpus", "2", "--include-dashboard=false", "--temp-dir", str(self.temp), "--disable-usage-stats"],
            env=env, cwd=self.temp, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            start_new_session=True)
        # the daemons it spawns, and the workers the raylet spawns (each in a process group of its own), stay
        # in its session
        self.sid = self.proc.pid

    def wait_ready(self, timeout: float = 90) -> None:
        try:
            log, _ = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            pytest.fail(f"ray start --head did not return within {timeout:.0f} s")
        assert self.proc.returncode == 0, f"ray start --head failed:\n{log[-3000:]}"

    def workers_running_task(self) -> list[int]:
        return [pid for pid, cmd in _session_procs(self.sid).items() if cmd.startswith(TASK_TITLE)]

    def task_starts(self) -> dict[int, int]:
        """Worker pid -> tasks it started, from the session's worker logs (``worker-<id>-<job>-<pid>.out``)."""
        starts = {}
        for f in (self.temp / "session_latest" / "logs").glob("worker-*.out"):
            starts[int(f.stem.rsplit("-", 1)[1])] = f.read_text(errors="replace").count(TASK_MARK)
        return starts

    def stop(self) -> None:
        """SIGKILL to every process of the cluster's session (what ``ray stop --force`` sends), then its temp dir."""
        deadline = time.monotonic() + 10
        while (procs := _session_procs(self.sid)) and time.monotonic() < deadline:
            for pid in procs:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            time.sleep(0.1)
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        shutil.rmtree(self.temp, ignore_errors=True)


def _ray_cli() -> Path:
    """The ``ray`` command of this environment (next to the Python running the tests)."""
    require_optional("ray", "the Ray cluster test needs Ray (optional extra: pip install 'unidex-core[ray]')")
    cli = Path(sys.executable).with_name("ray")
    if not cli.exists():
        msg = f"Ray is importable but its command is not at {cli}"
        if in_ci():
            pytest.fail(f"{msg}; CI is set, so this is a failure, not a skip", pytrace=False)
        pytest.skip(msg)
    return cli


def _convert_args(out: str, executor: str) -> list[str]:
    # relative paths: resolved by the CLI's working directory, which a Ray worker does not share
    return ["convert", "--source", "h2o", "--hand", HAND, "--input", "in", "--output", out, "--points", str(POINTS),
            "--executor", executor, "--json"]


def _finish(proc: subprocess.Popen, what: str, timeout: float) -> dict:
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate()
        pytest.fail(f"{what} did not end within {timeout:.0f} s; stderr:\n{stderr[-3000:]}")
    assert proc.returncode == 0, f"{what} exited {proc.returncode}; stderr:\n{stderr[-3000:]}"
    return json.loads(stdout)


def _parquet_tables(root: Path, pattern: str) -> dict[str, object]:
    import pyarrow.parquet as pq

    return {str(f.relative_to(root)): pq.read_table(f) for f in sorted(root.glob(pattern))}


def _assert_same_table(ta, tb, what: str) -> None:
    """Equal schemas (with metadata) and columns, NaN equal to NaN (``Table.equals`` says NaN != NaN)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    assert ta.schema.equals(tb.schema, check_metadata=True), what
    assert ta.num_rows == tb.num_rows, what
    for name in ta.column_names:
        ca, cb = ta.column(name).combine_chunks(), tb.column(name).combine_chunks()
        while pa.types.is_list(ca.type) or pa.types.is_fixed_size_list(ca.type) or pa.types.is_large_list(ca.type):
            assert pc.list_value_length(ca).equals(pc.list_value_length(cb)), f"{what}: {name}"
            ca, cb = ca.flatten(), cb.flatten()
        assert ca.null_count == cb.null_count, f"{what}: {name}"
        np.testing.assert_array_equal(ca.to_numpy(zero_copy_only=False), cb.to_numpy(zero_copy_only=False),
                                      err_msg=f"{what}: {name}")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds the Ray worker processes in Linux /proc")
def test_cli_on_ray_cluster_survives_a_killed_worker_and_equals_local(tmp_path, installed):
    import pyarrow as pa

    from unidex_core.exchange import load_dataset

    ray_cli = _ray_cli()
    t0 = time.monotonic()
    write_synthetic_h2o(tmp_path / "in", sequences=CLIPS, frames=FRAMES, size=(64, 48))
    t_input = time.monotonic() - t0
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    # loopback only: without this Ray swaps 127.0.0.1 for the machine's routable address (ENABLE_RAY_CLUSTER off)
    env.update(RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER="0", RAY_USAGE_STATS_ENABLED="0", OMP_NUM_THREADS="1",
               UNIDEX_CALIBRATION_DIR=os.environ["UNIDEX_CALIBRATION_DIR"])
    local = on_ray = None
    cluster = _Cluster(ray_cli, env)
    try:
        # the reference run overlaps the cluster's start (which mostly waits)
        local = subprocess.Popen([*CLI, *_convert_args("local", "local")], cwd=tmp_path, env=env, text=True,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
        cluster.wait_ready()
        t_ready = time.monotonic() - t0
        on_ray = subprocess.Popen([*CLI, *_convert_args("ray", "ray")], cwd=tmp_path,
                                  env={**env, "RAY_ADDRESS": cluster.address}, text=True,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
        # kill a worker 1 s into a task: a worker's first task runs for seconds (imports, the hand's meshes,
        # then the clip), and the worker is checked to be still in it when the signal goes
        killed = None
        seen: dict[int, float] = {}
        deadline = time.monotonic() + 150
        while killed is None and on_ray.poll() is None and time.monotonic() < deadline:
            now = time.monotonic()
            running = cluster.workers_running_task()
            seen = {pid: seen.get(pid, now) for pid in running}
            for pid, since in seen.items():
                if now - since >= 1.0 and pid in cluster.workers_running_task():
                    os.kill(pid, signal.SIGKILL)
                    killed = pid
                    break
            time.sleep(0.05)
        t_kill = time.monotonic() - t0
        if killed is None:
            out, err = on_ray.communicate(timeout=60) if on_ray.poll() is not None else ("", "(still running)")
            pytest.fail(f"no Ray worker was seen running a task for 1 s before the conversion ended "
                        f"(exit {on_ray.returncode}):\n{out[-2000:]}\n{err[-2000:]}")
        summary_ray = _finish(on_ray, "unidex convert --executor ray", timeout=180)
        summary_local = _finish(local, "unidex convert --executor local", timeout=120)
        t_done = time.monotonic() - t0
        # the killed attempt and its retry: one task start more than tasks, one of them in the killed worker
        starts = cluster.task_starts()
        assert starts.get(killed, 0) >= 1, f"the killed worker {killed} never started a task: {starts}"
        assert sum(starts.values()) == CLIPS + 1, f"task starts per worker: {starts} (expected {CLIPS} + 1 retry)"
    finally:
        for proc in (local, on_ray):
            if proc is not None and proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        cluster.stop()
    t_stop = time.monotonic() - t0
    assert not _session_procs(cluster.sid), "Ray processes outlived the cluster's stop"

    # the summaries: every task committed once, none failed
    for s in (summary_local, summary_ray):
        assert s["tasks"] == CLIPS and s["episodes"] == CLIPS and not s["failed"] and not s["skipped_clips"]
    assert summary_ray["frames"] == summary_local["frames"] and summary_ray["dropped"] == summary_local["dropped"]
    assert summary_ray["per_hand"] == summary_local["per_hand"]  # residual mean / p95 / max per hand

    a, b = tmp_path / "local", tmp_path / "ray"
    ds = load_dataset(b)
    assert ds.complete and ds.validate() == []
    assert sorted(ds.keys) == sorted(f"subject1/h1/{i}/000/{HAND}" for i in range(CLIPS))
    assert_same_datasets(a, b)  # keys, order, tasks and every array, through our reader
    # the files as pyarrow reads them: data, the episodes table (lengths, index ranges, per-episode stats), tasks
    for pattern in ("data/**/*.parquet", "meta/episodes/**/*.parquet", "meta/tasks.parquet"):
        ta, tb = _parquet_tables(a, pattern), _parquet_tables(b, pattern)
        assert ta and list(ta) == list(tb), pattern
        for name in ta:
            _assert_same_table(ta[name], tb[name], name)
    assert json.loads((a / "meta" / "stats.json").read_text()) == json.loads((b / "meta" / "stats.json").read_text())
    info_a, info_b = (json.loads((d / "meta" / "info.json").read_text()) for d in (a, b))
    assert info_a == info_b
    # nothing lost or duplicated: each global index once, each (episode, frame) once, lengths add up
    data = pa.concat_tables(_parquet_tables(b, "data/**/*.parquet").values())
    index = data.column("index").to_numpy()
    np.testing.assert_array_equal(np.sort(index), np.arange(info_b["total_frames"]))
    pairs = set(zip(data.column("episode_index").to_pylist(), data.column("frame_index").to_pylist(), strict=True))
    assert len(pairs) == data.num_rows == summary_ray["frames"]
    assert info_b["total_episodes"] == CLIPS
    # the killed attempt's spool and temp files are gone
    assert not (b / ".unidex-spool").exists() and not list(b.rglob("*.tmp*"))
    print(f"\ninput {t_input:.1f} s, ray ready at {t_ready:.1f} s, worker killed at {t_kill:.1f} s, "
          f"both runs done at {t_done:.1f} s, cluster stopped at {t_stop:.1f} s")
