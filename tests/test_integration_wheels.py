"""Distribution test: wheels of unidex-core and ONE hand plugin, installed into a fresh venv.

``unidex list-hands --json`` there must show exactly that hand: first-party plugins are found
through entry points like any third-party one, and the core ships no hand of its own.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from conftest import REPO

pytestmark = pytest.mark.integration


def _plugin_dir() -> Path:
    wuji = REPO / "plugins" / "unidex-hands-wuji"
    return wuji if (wuji / "pyproject.toml").exists() else REPO / "plugins" / "unidex-hands-example"


def _run(cmd, **kw):
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=300, **kw)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


def test_core_plus_one_hand_wheel_in_a_fresh_venv(tmp_path):
    plugin = _plugin_dir()
    hand = plugin.name.removeprefix("unidex-hands-")
    wheels = tmp_path / "wheels"
    # no build isolation: hatchling comes from this environment (the dev extra), no download needed
    for src in (REPO, plugin):
        _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", wheels, src])
    built = sorted(p.name for p in wheels.glob("*.whl"))
    assert len(built) == 2, built
    core_whl = next(wheels.glob("unidex_core-*.whl"))
    tops = {n.split("/")[0] for n in zipfile.ZipFile(core_whl).namelist()}
    assert not any(t.startswith("unidex_hands") for t in tops), f"the core wheel ships a hand: {sorted(tops)}"

    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", venv])  # no --system-site-packages: only what the wheels pull in
    bindir = venv / ("Scripts" if os.name == "nt" else "bin")
    py = bindir / "python"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "UNIDEX_LOAD_PLUGINS")}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    _run([py, "-m", "pip", "install", "-q", *sorted(wheels.glob("*.whl"))], env=env)

    out = _run([bindir / "unidex", "list-hands", "--json"], env=env, cwd=tmp_path)
    rows = json.loads(out.stdout)
    assert [r["name"] for r in rows] == [hand], rows
    assert rows[0]["distribution"] == plugin.name
    plugins = json.loads(_run([bindir / "unidex", "plugins", "--json"], env=env, cwd=tmp_path).stdout)
    assert plugins["failed"] == []
    assert [p["distribution"] for p in plugins["loaded"]] == [plugin.name]
    # the light install has no torch, and listing did not need it
    probe = subprocess.run([py, "-c", "import importlib.util as u; print(u.find_spec('torch') is None)"],
                           capture_output=True, text=True, env=env)
    assert probe.stdout.strip() == "True"
    assert _run([bindir / "unidex", "--version"], env=env).stdout.startswith("unidex ")
