"""The docs that list things stay true: the CLI reference, the hooks, the FAAS layout, the README."""

from __future__ import annotations

import re
import subprocess
import sys

from conftest import REPO
from unidex_core import faas, hookspecs

DOCS = REPO / "docs"


def test_cli_reference_is_up_to_date():
    proc = subprocess.run(
        [sys.executable, "-m", "unidex_core.cli.gendoc", "--check", "--output", str(DOCS / "cli.md")],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr


def test_cli_reference_covers_every_builtin_command():
    from unidex_core.cli.gendoc import render

    text = render()
    from unidex_core.cli import cli

    for name in cli.commands:
        assert f"## unidex {name}\n" in text, name


def test_gendoc_check_detects_a_stale_page(tmp_path):
    stale = tmp_path / "cli.md"
    stale.write_text("# CLI reference\n")
    proc = subprocess.run([sys.executable, "-m", "unidex_core.cli.gendoc", "--check", "--output", str(stale)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and "is stale" in proc.stderr
    fresh = subprocess.run([sys.executable, "-m", "unidex_core.cli.gendoc", "--output", str(stale)],
                           capture_output=True, text=True, timeout=120)
    assert fresh.returncode == 0 and "## unidex list-hands" in stale.read_text()


def test_plugins_page_documents_every_hook():
    text = (DOCS / "plugins.md").read_text()
    hooks = [n for n in dir(hookspecs) if hasattr(getattr(hookspecs, n), "unidex_spec")]
    assert sorted(hooks) == ["detect_source", "register_commands", "register_hands", "register_policies",
                             "register_sources"]
    for hook in hooks:
        assert f"`{hook}(" in text, hook
    assert "UNIDEX_LOAD_PLUGINS" in text and "unidex_registry" in text


def test_faas_page_layout_table_matches_the_constants():
    text = (DOCS / "faas.md").read_text()
    rows = dict(re.findall(r"^\| `\[(\d+:\d+)\]` \| ([^|]+?) \|", text, flags=re.M))
    expected = {
        f"{faas.WRIST['right'].start}:{faas.WRIST['right'].stop}": "right wrist",
        f"{faas.WRIST['left'].start}:{faas.WRIST['left'].stop}": "left wrist",
        f"{faas.JOINTS['right'].start}:{faas.JOINTS['right'].stop}": "right joint slots 0-31",
        f"{faas.JOINTS['left'].start}:{faas.JOINTS['left'].stop}": "left joint slots 0-31",
    }
    assert rows == expected


def test_readme_commands_are_make_targets():
    readme = (REPO / "README.md").read_text()
    makefile = (REPO / "Makefile").read_text()
    commands = re.findall(r"^make (\w+)$", readme, flags=re.M)
    assert commands == ["demo", "test"]
    for target in commands:
        assert re.search(rf"^{target}:", makefile, flags=re.M), target
    for link in re.findall(r"\]\((docs/[^)#]+)", readme):
        assert (REPO / link).exists(), link
