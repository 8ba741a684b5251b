"""Public helpers for commands, the built-in ones and those plugins add (hook ``register_commands``).

    from unidex_core.cli.helpers import emit_json, parse_options

    @click.command("my-cmd")
    @click.option("--option", "options", multiple=True, metavar="KEY=VALUE")
    @click.option("--json", "as_json", is_flag=True)
    def my_cmd(options, as_json):
        kwargs = parse_options(options)       # {"max_skew": "0.03"}
        ...
        if as_json:
            emit_json(result)

This module imports nothing of the command line itself, so any command module can import it.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from typing import Any

import click

__all__ = ["emit_json", "parse_options", "fit_or_serve"]


def emit_json(data: Any) -> None:
    """Print ``data`` as indented JSON with sorted keys (anything JSON lacks, e.g. a Path, as ``str``)."""
    click.echo(json.dumps(data, indent=2, sort_keys=True, default=str))


def parse_options(pairs: Iterable[str], param_hint: str = "--option") -> dict[str, str]:
    """``KEY=VALUE`` strings -> ``{key: value}``; dashes in a key become underscores (``max-skew`` -> ``max_skew``).

    Raises:
        click.BadParameter: a string without ``=`` or with an empty key (named with ``param_hint``).
    """
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise click.BadParameter(f"'{pair}' is not KEY=VALUE", param_hint=param_hint)
        out[key.strip().replace("-", "_")] = value
    return out


def fit_or_serve(auto: bool, fit: Callable[[], tuple[dict[str, Any], str]], make_app: Callable[[], Any], host: str,
                 label: str, as_json: bool = False) -> None:
    """The two ways of a calibration command: with ``auto``, ``fit()`` (the automatic fit, saved) gives its result
    and a one-line summary, printed as JSON with ``as_json`` and as the line otherwise; without, serve the GUI
    ``make_app()`` on ``host`` (:func:`unidex_core.gui.sliders.serve_gui`, ``label`` names it)."""
    if auto:
        out, line = fit()
        if as_json:
            emit_json(out)
        else:
            click.echo(line)
        return
    from unidex_core.gui.sliders import serve_gui

    serve_gui(make_app, host, label)
