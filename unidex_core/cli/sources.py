"""``inspect`` and ``detect``: what an installed source makes of a folder."""

from __future__ import annotations

from pathlib import Path

import click

from unidex_core import hookimpl
from unidex_core.cli.helpers import emit_json, parse_options


def _registry():
    from unidex_core.registry import get_registry

    return get_registry()


def _fmt_size(report_row: dict) -> str:
    K = report_row.get("intrinsics")
    if not K:
        return "K unknown"
    w, h = report_row.get("image_size") or (0, 0)
    return f"K fx={K[0][0]:.2f} fy={K[1][1]:.2f} cx={K[0][2]:.2f} cy={K[1][2]:.2f} for {w}x{h}"


@click.command("detect")
@click.argument("directory", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def detect(directory: Path, as_json: bool) -> None:
    """Say which installed source can read DIRECTORY (exit status 1 when none can)."""
    reg = _registry()
    name = reg.detect_source(directory)
    if as_json:
        emit_json({"input": str(directory), "source": name, "installed": reg.sources.names()})
    elif name:
        click.echo(name)
    if not name:
        if not as_json:
            installed = ", ".join(reg.sources.names()) or "(none installed)"
            click.echo(f"no installed source recognises {directory}; installed sources: {installed}", err=True)
        raise SystemExit(1)


@click.command("inspect")
@click.option("--source", "source", default=None, metavar="NAME",
              help="Source name (see 'unidex list-sources'); detected from the folder when omitted.")
@click.option("--input", "input_dir", required=True, metavar="DIR",
              type=click.Path(exists=True, file_okay=False, path_type=Path), help="Folder holding the data.")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
@click.option("--keypoints-out", type=click.Path(dir_okay=False, path_type=Path), default=None, metavar="FILE.npz",
              help="Also export timestamps, keypoints, wrist and camera poses per sequence to this .npz.")
@click.option("--mano-dir", type=click.Path(exists=True, file_okay=False, path_type=Path), default=None,
              help="Folder with MANO_RIGHT.pkl / MANO_LEFT.pkl, for sources that need MANO.")
@click.option("--option", "options", multiple=True, metavar="KEY=VALUE",
              help="A reader option (repeatable), e.g. --option stream=1201-1 for hot3d.")
def inspect_cmd(source: str | None, input_dir: Path, as_json: bool, keypoints_out: Path | None,
                mano_dir: Path | None, options: tuple[str, ...]) -> None:
    """Show what a source reads from a folder: sequences, clips, frames, modalities, hands, problems."""
    from unidex_core.errors import InputError
    from unidex_core.sources import open_reader
    from unidex_core.sources.inspect import export_keypoints, inspect_source

    reg = _registry()
    if source is None:
        source = reg.detect_source(input_dir)
        if source is None:
            installed = ", ".join(reg.sources.names()) or "(none installed)"
            raise InputError(f"no installed source recognises {input_dir}; pass --source NAME "
                             f"(installed: {installed})")
    else:
        reg.sources.get(source)  # UnknownNameError with did-you-mean
    kwargs = parse_options(options)
    if mano_dir is not None:
        kwargs["mano_dir"] = str(mano_dir)
    if keypoints_out is not None and keypoints_out.suffix != ".npz":
        raise InputError(f"--keypoints-out {keypoints_out}: the file name must end in .npz")
    reader = open_reader(source, **kwargs)
    report = inspect_source(reader, input_dir)
    if keypoints_out is not None:
        report["keypoints_out"] = {"file": str(keypoints_out),
                                   "frames": export_keypoints(reader, input_dir, keypoints_out)}
    if as_json:
        emit_json(report)
        return
    seqs = report["sequences"]
    n_clips = sum(len(s["clips"]) for s in seqs)
    n_frames = sum(s["num_frames"] for s in seqs)
    click.echo(f"source {source}, input {input_dir}: {len(seqs)} sequence(s), {n_clips} clip(s), {n_frames} frame(s)")
    problems = [f"{p['severity']}: (root): {p['message']}" for p in report["problems"]]
    for s in seqs:
        fps = f"{s['fps']:.2f} fps" if s.get("fps") else "fps unknown"
        hands = ", ".join(f"{k} {v}" for k, v in s.get("hands", {}).items())
        total = s.get("sequence_frames")
        frames = f"{s['num_frames']} frames in clips" + (f" (of {total})" if total is not None else "")
        click.echo(f"\n{s['id']}: {frames} at {fps}; hands: {hands}; "
                   f"modalities: {', '.join(s.get('modalities', [])) or '-'}; {_fmt_size(s)}")
        for c in s["clips"]:
            lang = c["language"] if c["language"] else "-"
            click.echo(f"  clip {c['clip_id']}  frames [{c['start']}, {c['end']})  {c['num_frames']} frames  "
                       f"language: {lang}")
        problems += [f"{p['severity']}: {s['id']}: {p['message']}" for p in s.get("problems", [])]
    if problems:
        click.echo(f"\nproblems ({len(problems)}):")
        for p in problems:
            click.echo(f"  {p}")
    else:
        click.echo("\nno problems found")
    if keypoints_out is not None:
        click.echo(f"wrote {keypoints_out} ({len(report['keypoints_out']['frames'])} sequence(s))", err=True)


@hookimpl
def register_commands(cli):
    """The built-in commands of this module, added through the plugins' hook."""
    cli.add_command(detect)
    cli.add_command(inspect_cmd)
