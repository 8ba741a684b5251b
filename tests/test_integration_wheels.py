"""Distribution test: wheels of unidex-core and ONE hand plugin, installed into a fresh venv.

``unidex list-hands --json`` there must show exactly that hand: first-party plugins are found
through entry points like any third-party one, and the core ships no hand of its own.

The fresh venv uses an OLDER Python than the development venv (3.12, for lerobot): the first of
3.10, 3.11 found (``$UNIDEX_OTHER_PYTHON`` overrides), so that the ``requires-python >= 3.10`` of
unidex-core and the plugins stays true. Without one the test is skipped, or fails when ``CI=true``.
"""

from __future__ import annotations

import glob
import json
import os
import shutil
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


OTHER_PYTHONS = ("3.10", "3.11")  # oldest first: the floor of requires-python is the stronger check


def _python_version(exe: str) -> str | None:
    """``"3.X"`` when ``exe`` runs and can make a venv with pip (pyenv shims exist but may fail)."""
    try:
        proc = subprocess.run([exe, "-c", "import ensurepip, sys, venv; print('%d.%d' % sys.version_info[:2])"],
                              capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return proc.stdout.strip() if proc.returncode == 0 else None


def _candidates(version: str):
    yield shutil.which(f"python{version}")
    try:
        root = subprocess.run(["pyenv", "root"], capture_output=True, text=True, timeout=30).stdout.strip()
    except (OSError, subprocess.TimeoutExpired):
        root = ""
    for r in dict.fromkeys([root, os.environ.get("PYENV_ROOT", ""), str(Path.home() / ".pyenv")]):
        if r:
            yield from sorted(glob.glob(f"{r}/versions/{version}*/bin/python{version}"), reverse=True)
    yield from (f"/usr/bin/python{version}", f"/usr/local/bin/python{version}")
    if shutil.which("uv"):
        try:
            yield subprocess.run(["uv", "python", "find", version], capture_output=True, text=True,
                                 timeout=60).stdout.strip()
        except (OSError, subprocess.TimeoutExpired):
            pass


@pytest.fixture(scope="module")
def other_python() -> str:
    """A Python other than the running one (3.10 or 3.11) that can create a venv."""
    given = os.environ.get("UNIDEX_OTHER_PYTHON")
    if given:
        assert _python_version(given), f"UNIDEX_OTHER_PYTHON={given} does not run or has no venv/ensurepip"
        return given
    running = "{}.{}".format(*sys.version_info[:2])
    for version in (v for v in OTHER_PYTHONS if v != running):
        for exe in _candidates(version):
            if exe and _python_version(exe) == version:
                return exe
    reason = (f"no working Python {' or '.join(OTHER_PYTHONS)} with venv found (python3.X on PATH, pyenv, "
              "/usr/bin, uv); set UNIDEX_OTHER_PYTHON")
    if os.environ.get("CI") == "true":
        pytest.fail(reason)
    pytest.skip(reason)


def _run(cmd, **kw):
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=300, **kw)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


def test_core_plus_one_hand_wheel_in_a_fresh_venv(tmp_path, other_python):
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
    # another Python than this venv's; no --system-site-packages: only what the wheels pull in
    _run([other_python, "-m", "venv", venv])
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
    ran = _run([py, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"], env=env).stdout.strip()
    assert ran == _python_version(other_python) != "{}.{}".format(*sys.version_info[:2]), ran
