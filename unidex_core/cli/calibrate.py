"""``unidex calibrate`` (web GUI or ``--auto``) and ``unidex calibrations`` (list, export, import)."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import click

from unidex_core import hookimpl
from unidex_core.cli.helpers import emit_json, fit_or_serve


def _session(source, hand, input_dir, side, clip, frames, mano_dir):
    from unidex_core.gui.session import CalibrationSession, load_session_frames
    from unidex_core.registry import get_registry
    from unidex_core.sources import open_reader

    reg = get_registry()
    spec = reg.hands.get(hand)
    spec.side(side)
    reg.sources.get(source)
    if not Path(input_dir).is_dir():
        from unidex_core.errors import InputError

        raise InputError(f"--input {input_dir}: not a readable folder")
    reader = open_reader(source, mano_dir=mano_dir)
    data = load_session_frames(reader, input_dir, side, clip, frames)
    return CalibrationSession(spec, side, source, data)


@click.command("calibrate")
@click.option("--source", required=True)
@click.option("--hand", required=True)
@click.option("--input", "input_dir", required=True, type=click.Path())
@click.option("--side", type=click.Choice(["left", "right"]), default="right", show_default=True)
@click.option("--clip", default=None, help="Clip id ('<sequence>/<clip>' as listed by unidex inspect).")
@click.option("--frames", default=None, help="Frame range a:b within the clip (default: up to 60 spread frames).")
@click.option("--host", default="127.0.0.1", show_default=True)
@click.option("--port", default=8080, show_default=True, type=int)
@click.option("--save-to", type=click.Path(dir_okay=False), default=None,
              help="Calibration file to write (default: the user's calibration folder).")
@click.option("--auto", "auto", is_flag=True, help="Run the automatic calibration without a GUI and save.")
@click.option("--mano-dir", type=click.Path(file_okay=False), default=None)
@click.option("--json", "as_json", is_flag=True)
def calibrate_cmd(source, hand, input_dir, side, clip, frames, host, port, save_to, auto, mano_dir, as_json):
    """Tune a (source, hand) dummy-base offset with sliders in a web GUI, or automatically (--auto)."""
    session = _session(source, hand, input_dir, side, clip, frames, mano_dir)

    def fit():
        before = session.mean_residual_mm()
        session.auto()
        path = session.save(save_to)
        out = {"saved": str(path), "offset": list(session.offset.as_vector()), "residual_before_mm": before,
               "residual_after_mm": session.mean_residual_mm()}
        return out, (f"automatic calibration: mean residual {before:.2f} -> {out['residual_after_mm']:.2f} mm; "
                     f"saved {path}")

    def make_app():
        from unidex_core.gui.app import CalibrationApp

        return CalibrationApp(session, host=host, port=port, save_to=save_to)

    fit_or_serve(auto, fit, make_app, host, "calibration GUI", as_json)


@click.group("calibrations")
def calibrations_group():
    """List, export and import saved calibrations."""


@calibrations_group.command("list")
@click.option("--json", "as_json", is_flag=True)
def calibrations_list(as_json):
    """List the calibrations in the user's folder."""
    from unidex_core.calibration import load_calibration, user_calibration_dir

    rows: list[dict[str, Any]] = []
    d = user_calibration_dir()
    for p in sorted(d.glob("*.json")) if d.exists() else []:
        try:
            c = load_calibration(p)
            rows.append({"file": str(p), "source": c.source, "hand": c.hand, "side": c.side,
                         "offset": list(c.offset.as_vector()), "method": c.method,
                         "residual_after_mm": c.residual_after_mm})
        except Exception as err:  # a corrupt file is listed as such, not fatal
            rows.append({"file": str(p), "error": str(err)})
    if as_json:
        emit_json(rows)
        return
    if not rows:
        click.echo(f"no calibrations in {d}")
    for r in rows:
        if "error" in r:
            click.echo(f"INVALID {r['file']}: {r['error']}")
        else:
            click.echo(f"{r['source']:<8} {r['hand']:<9} {r['side']:<5} {r['method']:<6} "
                       f"{[round(v, 4) for v in r['offset']]}  {r['file']}")


@calibrations_group.command("export")
@click.option("--source", required=True)
@click.option("--hand", required=True)
@click.option("--side", type=click.Choice(["left", "right"]), required=True)
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False))
def calibrations_export(source, hand, side, output):
    """Copy a saved calibration out of the user's folder."""
    from unidex_core.calibration import default_calibration_path, load_calibration

    src = default_calibration_path(source, hand, side)
    if not src.exists():
        from unidex_core.errors import InputError

        raise InputError(f"no calibration saved for source '{source}', hand '{hand}', side '{side}' ({src})")
    load_calibration(src)
    shutil.copyfile(src, output)
    click.echo(f"wrote {output}")


@calibrations_group.command("import")
@click.argument("file", type=click.Path(dir_okay=False, exists=True))
def calibrations_import(file):
    """Validate a calibration file and store it in the user's folder (used by convert by default)."""
    from unidex_core.calibration import default_calibration_path, load_calibration, save_calibration

    c = load_calibration(file)
    p = save_calibration(c, default_calibration_path(c.source, c.hand, c.side))
    click.echo(f"imported {file} -> {p}")


@hookimpl
def register_commands(cli):
    """The built-in commands of this module, added through the plugins' hook."""
    cli.add_command(calibrate_cmd)
    cli.add_command(calibrations_group)
