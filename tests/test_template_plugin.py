"""The template hand plugin (plugins/unidex-hands-example) carries its own tests, which call the
conformance kit; they run here in their own pytest process, from the template's folder, without the
template being installed (the Makefile does not install it)."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys

from conftest import EXAMPLE_PLUGIN_DIR


def test_the_templates_own_tests_pass():
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "UNIDEX_LOAD_PLUGINS")}
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rs"],
                          cwd=EXAMPLE_PLUGIN_DIR, env=env, capture_output=True, text=True, timeout=300)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    counts = dict((k, int(n)) for n, k in re.findall(r"(\d+) (passed|skipped|failed)", out))
    assert counts.get("passed", 0) + counts.get("skipped", 0) == 3 and not counts.get("failed"), out[-2000:]
    if importlib.util.find_spec("pytorch_kinematics") is not None:  # the kinematics check ran too
        assert counts.get("passed") == 3, out[-2000:]
