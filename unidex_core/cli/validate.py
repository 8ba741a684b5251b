"""``validate-plugin``: the conformance kit on an installed plugin (:mod:`unidex_core.testing.validate`)."""

from __future__ import annotations

import click

from unidex_core import hookimpl
from unidex_core.cli.helpers import emit_json


def _summary(c: dict) -> str:
    r = c["report"]
    if c["kind"] == "load":
        return f"loaded; hooks: {', '.join(r.get('hooks', [])) or '-'}"
    if c["kind"] == "hand":
        return "; ".join(f"{side}: {s['joints']} joints, {s['mimic']} mimic, FAAS round trip exact"
                         for side, s in r.get("sides", {}).items())
    if c["kind"] == "source":
        rt = r.get("round_trip")
        if not rt:
            return "reader conforms"
        return (f"reader read back its synthetic writer's {rt['frames']} frame(s) in {rt['clips']} clip(s): "
                f"keypoints within {rt['max_keypoint_error_m']:.1e} m, depth within {rt['max_depth_error_m']:.1e} m")
    if c["kind"] == "detect":
        return "detect_source recognises the folder its synthetic writer wrote"
    if c["kind"] == "policy":
        return ", ".join(f"preset {k}: {v:,} parameters, loss and prediction finite" for k, v in
                         r.get("parameters", {}).items())
    return ""


@click.command("validate-plugin")
@click.argument("name")
@click.option("--kinematics", is_flag=True,
              help="Also build each hand's kinematic model and check fingertip FK (needs the kinematics extra).")
@click.option("--json", "as_json", is_flag=True, help="Print the checks as JSON.")
def validate_plugin_cmd(name: str, kinematics: bool, as_json: bool) -> None:
    """Run the conformance kit on the installed plugin NAME (exit status 1 when a check fails).

    NAME is an entry-point name (the NAME column of 'unidex plugins', e.g. inspire) or a distribution
    name (e.g. unidex-hands-inspire: every plugin of that distribution). Each hand, source and policy
    the plugin registers gets its check; a plugin that failed to load fails with its error.
    """
    from unidex_core.testing.validate import validate_plugin

    result = validate_plugin(name, kinematics=kinematics)
    if as_json:
        emit_json(result)
    else:
        for p in result["plugins"]:
            dist = f" (distribution {p['distribution']} {p['version'] or ''})".rstrip(" )") + ")" \
                if p["distribution"] else ""
            click.echo(f"plugin {p['name']}{dist}")
        for c in result["checks"]:
            label = f"{c['kind']} {c['name']}"
            if c["ok"]:
                click.echo(f"  ok    {label}: {_summary(c)}")
                if c["note"]:
                    click.echo(f"        note: {c['note']}")
            else:
                click.echo(f"  FAIL  {label}:")
                for problem in c["problems"]:
                    click.echo(f"        {problem}")
        failed = sum(not c["ok"] for c in result["checks"])
        n = len(result["checks"])
        click.echo(f"{n - failed} of {n} check(s) passed" + (f", {failed} failed" if failed else ""))
    if not result["ok"]:
        raise SystemExit(1)


@hookimpl
def register_commands(cli):
    """The built-in commands of this module, added through the plugins' hook."""
    cli.add_command(validate_plugin_cmd)
