"""The command line has no import cycle: command modules never import the app that adds them.

unidex-core's own commands are added the way a plugin adds its commands, through the
``register_commands`` hook (``unidex_core.cli._app.BUILTIN_COMMAND_MODULES``); shared helpers live
in the public ``unidex_core.cli.helpers``, which imports nothing of the command line.
"""

from __future__ import annotations

import ast
from pathlib import Path

import click

CLI_DIR = Path(__file__).resolve().parents[1] / "unidex_core" / "cli"
PACKAGE = "unidex_core.cli"


def _modules() -> dict[str, Path]:
    return {(PACKAGE if p.stem == "__init__" else f"{PACKAGE}.{p.stem}"): p for p in sorted(CLI_DIR.glob("*.py"))}


def _imports(path: Path, modules: set[str]) -> set[str]:
    """The ``unidex_core.cli`` modules ``path`` imports, anywhere in the file (top level or in functions)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name in modules}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == PACKAGE:  # from unidex_core.cli import listing / cli
                for a in node.names:
                    out.add(f"{PACKAGE}.{a.name}" if f"{PACKAGE}.{a.name}" in modules else PACKAGE)
            elif node.module in modules:
                out.add(node.module)
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {m: _imports(p, set(mods)) for m, p in mods.items()}


def test_no_command_module_imports_the_app():
    graph = _graph()
    app = {PACKAGE, f"{PACKAGE}._app"}
    offenders = {m: sorted(deps & app) for m, deps in graph.items() if m not in app and deps & app}
    # gendoc renders the app's help, it is not a command module and nothing imports it
    offenders.pop(f"{PACKAGE}.gendoc", None)
    assert offenders == {}


def test_the_cli_import_graph_has_no_cycle():
    graph = _graph()
    state: dict[str, int] = {}
    cycles = []

    def visit(m, path):
        state[m] = 1
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                cycles.append(path[path.index(d):] + [d])
            elif d not in state:
                visit(d, path + [d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert cycles == []


def test_helpers_import_nothing_of_the_cli():
    assert _graph()[f"{PACKAGE}.helpers"] == set()


def test_every_command_module_is_a_builtin_plugin():
    """A module that defines commands is listed (else its commands would silently be missing) and
    implements ``register_commands``, adding each command it defines."""
    import importlib

    from unidex_core.cli import cli
    from unidex_core.cli._app import BUILTIN_COMMAND_MODULES

    defining = set()
    for name in _modules():
        mod = importlib.import_module(name)
        own = [v for v in vars(mod).values() if isinstance(v, click.Command)
               and getattr(v, "callback", None) is not None and v.callback.__module__ == name]
        top = [c for c in own if not any(c in getattr(g, "commands", {}).values() for g in own)]
        if top and name != f"{PACKAGE}._app":
            defining.add(name)
            assert callable(getattr(mod, "register_commands", None)), f"{name} has no register_commands hook"
            for c in top:
                assert cli.commands.get(c.name) is c, f"{name}: command '{c.name}' is not added to unidex"
    assert defining == set(BUILTIN_COMMAND_MODULES)

