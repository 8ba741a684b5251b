"""``unidex export-urdf``: write a hand's URDF, optionally hung from a source's dummy base."""

from __future__ import annotations

from pathlib import Path

import click

from unidex_core import hookimpl
from unidex_core.errors import InputError


@click.command("export-urdf")
@click.option("--hand", "hand_name", required=True, help="Registered hand (see unidex list-hands).")
@click.option("--side", type=click.Choice(["left", "right"]), required=True)
@click.option("-o", "--out", "out", required=True, type=click.Path(dir_okay=False, allow_dash=True),
              help="Output URDF file ('-' for standard output).")
@click.option("--source", default=None,
              help="Prepend a 'dummy_base' root joined by 'dummy_base_joint' at this source's dummy-base offset.")
def export_urdf_cmd(hand_name: str, side: str, out: str, source: str | None) -> None:
    """Write the hand's URDF (root = its base link), or with --source the official dummy-base form."""
    from unidex_core.kinematics.urdf_export import export_urdf
    from unidex_core.registry import get_registry

    reg = get_registry()
    spec = reg.hands.get(hand_name)
    xml = export_urdf(spec, side, source=source, known_sources=reg.sources.names())
    if out == "-":
        click.echo(xml, nl=False)
        return
    path = Path(out)
    if not path.parent.is_dir():
        raise InputError(f"cannot write '{out}': folder '{path.parent}' does not exist")
    path.write_text(xml, encoding="utf-8")
    where = f" (dummy base: {source})" if source else ""
    click.echo(f"wrote {out}{where}", err=True)


@hookimpl
def register_commands(cli):
    """The built-in commands of this module, added through the plugins' hook."""
    cli.add_command(export_urdf_cmd)
