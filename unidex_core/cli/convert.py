"""``unidex convert``: a human source -> a LeRobot dataset for one or more hands."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from unidex_core import hookimpl
from unidex_core.cli.helpers import emit_json, parse_options


def _progress_printer(enabled: bool):
    """A one-line progress bar on stderr: episodes, frames, frames/s, ETA (by frames)."""

    def show(p: dict) -> None:
        if not enabled:
            return
        el = p["elapsed"]
        fps = p["frames"] / el if el > 0 else 0.0
        seen, total = p.get("frames_seen", 0), p.get("frames_total", 0)
        if seen and total:
            eta = el / seen * (total - seen)
        else:
            eta = el / p["done"] * (p["total"] - p["done"]) if p["done"] else 0.0
        width = 24
        fill = int(width * p["done"] / max(1, p["total"]))
        click.echo(f"\r[{'#' * fill}{'.' * (width - fill)}] {p['done']}/{p['total']} tasks, {p['frames']} frames, "
                   f"{fps:.1f} frames/s, ETA {eta:.0f}s  ", nl=False, err=True)
        if p["done"] == p["total"]:
            click.echo("", err=True)

    return show


def print_summary(s) -> None:
    click.echo(f"{s.episodes} episode(s), {s.frames} frames written to {s.output} in {s.seconds:.1f}s"
               + (f" ({s.skipped_existing} already present, resumed)" if s.skipped_existing else ""))
    for reason, k in sorted(s.dropped.items()):
        click.echo(f"  dropped {k} frame(s): {reason}")
    for reason, k in sorted(s.masked.items()):
        click.echo(f"  {k} frame(s) written with the mask off: {reason}")
    for c in s.skipped_clips:
        click.echo(f"  skipped {c}")
    for c in s.failed:
        click.echo(f"  FAILED {c}")
    for hand, h in sorted(s.per_hand.items()):
        if h.get("residual_mm_mean") is None:
            click.echo(f"  {hand}: {h['episodes']} episode(s), {h['frames']} frames")
        else:
            click.echo(f"  {hand}: {h['episodes']} episode(s), {h['frames']} frames; fingertip residual mean "
                       f"{h['residual_mm_mean']:.1f} mm, p95 {h['residual_mm_p95']:.1f} mm, "
                       f"max {h['residual_mm_max']:.1f} mm")
    for p in s.problems[:20]:
        click.echo(f"  problem: {p}")


@click.command("convert")
@click.option("--source", required=True, help="Registered source (unidex list-sources).")
@click.option("--hand", "hands", required=True, multiple=True,
              help="Hand name; repeat or comma-separate for several, or 'all'.")
@click.option("--input", "input_dir", required=True, type=click.Path(), help="Source data folder.")
@click.option("--output", required=True, type=click.Path(), help="Output LeRobot dataset folder.")
@click.option("--calibration", "calibration_files", multiple=True, type=click.Path(dir_okay=False),
              help="Calibration file (unidex calibrate); repeatable, one per (hand, side).")
@click.option("--points", type=click.IntRange(min=0), default=10000, show_default=True,
              help="Points per frame (0 = no point clouds).")
@click.option("--fps", "fps_mode", type=click.Choice(["auto", "shared", "cover", "exact"]), default="auto",
              show_default=True,
              help="Point-cloud sampling: shared = the scene FPS-sampled once per frame for every hand, each adding "
                   "its own (coverage within 5% of exact); cover = near-exact FPS of each hand's merged cloud (a "
                   "greedy cover, then exact FPS; coverage within 1.5% of exact); exact = exact FPS of each hand's "
                   "merged cloud; auto = shared with several --hand, else cover.")
@click.option("--images/--no-images", default=False, show_default=True,
              help="Write the aligned egocentric colour frame as the video feature observation.images.<camera>.")
@click.option("--image-size", type=click.IntRange(min=16), default=224, show_default=True,
              help="Side of the square image frames (centre crop, then resize).")
@click.option("--raw-images", is_flag=True,
              help="With --images: also the source frame (observation.images.<camera>_raw).")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Worker processes (with --executor ray: the CPUs of the local Ray it starts, if none is running).")
@click.option("--executor", type=click.Choice(["local", "ray"]), default="local", show_default=True,
              help="local: this machine's processes; ray: Ray tasks (pip install 'unidex-core[ray]').")
@click.option("--resume", is_flag=True, help="Continue an interrupted conversion into OUTPUT.")
@click.option("--overwrite", is_flag=True, help="Replace a dataset already in OUTPUT.")
@click.option("--mano-dir", type=click.Path(file_okay=False), default=None,
              help="Folder with MANO_RIGHT.pkl / MANO_LEFT.pkl (HOI4D, TACO).")
@click.option("--option", "options", multiple=True, metavar="KEY=VALUE",
              help="A reader option (repeatable), e.g. --option speed=0.5 for unidex-cap.")
@click.option("--report", type=click.Path(dir_okay=False), default=None, help="Write an HTML report here.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def convert_cmd(source, hands, input_dir, output, calibration_files, points, fps_mode, images, image_size, raw_images,
                workers,
                executor, resume, overwrite, mano_dir, options, report, as_json, quiet):
    """Convert a human source into a LeRobot dataset for one or more hands."""
    from unidex_core.calibration import default_calibration_path, find_user_calibrations, load_calibration
    from unidex_core.errors import SpecError
    from unidex_core.pipeline import ConvertConfig, EpisodeOptions, convert
    from unidex_core.registry import get_registry

    reg = get_registry()
    reg.sources.get(source)
    names: list[str] = []
    for h in hands:
        names += [x.strip() for x in h.split(",") if x.strip()]
    if "all" in names:
        names = reg.hands.names()
    for n in names:
        reg.hands.get(n)
    names = list(dict.fromkeys(names))
    # calibrations: the user's saved ones, then --calibration files (which win); offset + ik weights
    calibs: dict = {}
    ik: dict = {}
    files: dict = {}

    from unidex_core.retarget.config import IK_FIELDS  # what a calibration's "ik" may set (smoothing: read as _s)

    def use(cal, path) -> None:
        bad = sorted(set(cal.ik) - set(IK_FIELDS))
        if bad:
            raise SpecError(str(path), f"field 'ik' has unknown weight(s) {bad}; "
                                       f"valid: {', '.join(sorted(IK_FIELDS))}")
        calibs.setdefault(cal.hand, {})[cal.side] = cal.offset
        ik.setdefault(cal.hand, {}).pop(cal.side, None)
        if cal.ik:
            ik[cal.hand][cal.side] = dict(cal.ik)
        files[f"{cal.hand}/{cal.side}"] = str(Path(path).resolve())

    for n in names:
        for side, cal in find_user_calibrations(source, n).items():
            use(cal, default_calibration_path(source, n, side))
    for f in calibration_files:
        cal = load_calibration(f, source=source)
        if cal.hand not in names:
            raise SpecError(f, f"field 'hand' is '{cal.hand}', which is not among --hand {', '.join(names)}")
        use(cal, f)
    cfg = ConvertConfig(
        source=source, hands=tuple(names), input=input_dir, output=output,
        reader_options={**parse_options(options), **({"mano_dir": mano_dir} if mano_dir else {})},
        calibrations=calibs, calibration_ik={h: d for h, d in ik.items() if d}, calibration_files=files,
        episode=EpisodeOptions(points=points, image_size=image_size if images else 0, raw_images=images and raw_images,
                               fps=fps_mode),
        workers=workers, executor=executor, resume=resume, overwrite=overwrite,
    )
    summary = convert(cfg, progress=_progress_printer(not quiet and not as_json and sys.stderr.isatty() or False))
    if report:
        from unidex_core.pipeline.report import write_report

        write_report(output, report)
    if as_json:
        emit_json(summary.to_dict())
    else:
        print_summary(summary)
        if report:
            click.echo(f"report: {report}")
    if summary.failed:
        click.echo(f"Error: {len(summary.failed)} task(s) failed (listed above); the dataset holds the others. "
                   f"Fix the input and rerun with --resume to convert them.", err=True)
        sys.exit(1)


@hookimpl
def register_commands(cli):
    """The built-in commands of this module, added through the plugins' hook."""
    cli.add_command(convert_cmd)
