"""``unidex demo``: the README's main job, and ``unidex faas-demo``.

``demo`` renders a synthetic egocentric RGB-D reach-and-grasp recording
(:mod:`unidex_core.synthetic`), stores it in the real on-disk layout of an installed source that
offers a synthetic writer (``SourceSpec.synthetic``; H2O by default), converts it with the real
reader for every installed hand into one LeRobot dataset, prints the summary and writes the report.
No network, no licensed files.

``faas-demo`` lists the installed hands and round-trips random in-limit joints and wrist poses
through FAAS encode -> decode for each.
"""

from __future__ import annotations

import textwrap

import click
import numpy as np

from unidex_core import hookimpl


@click.command("demo")
@click.option("--output", "out_dir", default="unidex-demo", show_default=True, type=click.Path(file_okay=False),
              help="Folder for the synthetic input, the dataset and the report (replaced if it holds an earlier demo).")
@click.option("--source", default=None, help="Source layout to write (default: h2o if installed, else the first "
                                             "source offering a synthetic writer).")
@click.option("--hand", "hands", multiple=True, help="Only this hand (repeatable). Default: every installed hand.")
@click.option("--frames", default=30, show_default=True, help="Frames of the synthetic recording.")
@click.option("--points", default=4000, show_default=True, help="Points per frame in the point clouds.")
@click.option("--two-hands", is_flag=True, help="Record both hands.")
@click.option("--images/--no-images", default=False, show_default=True,
              help="Write the aligned colour frame as the video feature observation.images.ego.")
@click.option("--image-size", type=click.IntRange(min=16), default=224, show_default=True,
              help="Side of the square image frames (centre crop, then resize).")
@click.option("--raw-images", is_flag=True, help="With --images: also the rendered frame (observation.images.ego_raw).")
@click.option("--workers", default=1, show_default=True, help="Local worker processes.")
def demo(out_dir, source, hands, frames, points, two_hands, images, image_size, raw_images, workers) -> None:
    """Convert a synthetic egocentric recording for every installed hand into a LeRobot dataset."""
    import shutil
    from pathlib import Path

    from unidex_core.cli.convert import print_summary
    from unidex_core.errors import InputError
    from unidex_core.pipeline import ConvertConfig, EpisodeOptions, convert
    from unidex_core.pipeline.report import write_report
    from unidex_core.registry import get_registry
    from unidex_core.specs import import_object
    from unidex_core.synthetic import make_recording

    reg = get_registry()
    names = list(hands) or reg.hands.names()
    if not names:
        raise InputError("no hands are installed; 'make demo' installs the first-party hands, "
                         "or: pip install unidex-hands-inspire")
    for n in names:
        reg.hands.get(n)
    offering = [n for n in reg.sources.names() if reg.sources.get(n).synthetic]
    if source is None:
        if not offering:
            raise InputError("no installed source can store a synthetic recording; install one, "
                             "e.g.: pip install unidex-sources-h2o")
        source = "h2o" if "h2o" in offering else offering[0]
    spec = reg.sources.get(source)
    if not spec.synthetic:
        raise InputError(f"source '{source}' offers no synthetic writer; "
                         f"sources that do: {', '.join(offering) or '(none)'}")
    out = Path(out_dir)
    marker = out / ".unidex-demo"
    if out.exists() and any(out.iterdir()) and not marker.exists():
        raise InputError(f"--output {out}: folder exists and does not hold an earlier demo; choose another folder")
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    marker.write_text("written by unidex demo\n")
    click.echo(f"1/3 rendering a synthetic {frames}-frame RGB-D recording "
               f"({'both hands' if two_hands else 'right hand'}) "
               f"in the {spec.display_name} layout -> {out / 'input'}")
    rec = make_recording(frames=frames, two_hands=two_hands)
    import_object(spec.synthetic, f"synthetic writer of source '{source}'")(rec, out / "input")
    click.echo(f"2/3 converting for {len(names)} hand(s): {', '.join(names)}")
    summary = convert(ConvertConfig(source=source, hands=tuple(names), input=str(out / "input"),
                                    output=str(out / "dataset"),
                                    episode=EpisodeOptions(points=points, image_size=image_size if images else 0,
                                                           raw_images=images and raw_images),
                                    workers=workers))
    print_summary(summary)
    report = write_report(out / "dataset", out / "report.html")
    click.echo(f"3/3 report: {report}")
    click.echo(f"\nRead it with: python -c \"from unidex_core.exchange import load_dataset; "
               f"print(load_dataset('{out / 'dataset'}'))\"")


@click.command("faas-demo")
@click.option("--hand", "hands", multiple=True, help="Only this hand (repeatable). Default: every installed hand.")
@click.option("--seed", default=0, show_default=True, help="Seed of the random joints and wrist poses.")
@click.option("--samples", default=64, show_default=True, help="Random configurations per hand and side.")
def faas_demo(hands: tuple[str, ...], seed: int, samples: int) -> None:
    """List the installed hands and round-trip random FAAS vectors for each."""
    from unidex_core import faas
    from unidex_core.cli.listing import hand_summary
    from unidex_core.errors import InputError
    from unidex_core.geometry import make_transform, rotation_from_rpy
    from unidex_core.registry import get_registry
    from unidex_core.testing.conformance import random_configurations

    reg = get_registry()
    names = list(hands) or reg.hands.names()
    if not names:
        raise InputError("no hands are installed; 'make demo' installs the first-party hands, "
                         "or: pip install unidex-hands-inspire")
    specs = [reg.hands.get(n) for n in names]

    click.echo(f"{len(specs)} hand(s) installed:")
    for s in specs:
        d = hand_summary(s)
        click.echo(f"  {d['name']:<10} {d['display_name']:<28} sides {','.join(d['sides']):<10} "
                   f"{d['joints']:>2} joints ({d['active_dof']} active), {len(d['fingers'])} fingers")

    click.echo(f"\nFAAS round trip ({samples} random in-limit configurations and wrist poses per side, seed {seed}):")
    click.echo(f"  {'hand':<10} {'side':<6} {'joints':>6} {'slots':>5} {'mimic':>5}  {'max |dq|':>10}  "
               f"{'max |dT|':>10}")
    rng = np.random.default_rng(seed)
    worst = 0.0
    example = None
    for spec in specs:
        for side in (s for s in faas.SIDE_ORDER if s in spec.sides):
            q = random_configurations(spec, side, samples, seed=int(rng.integers(1 << 31)))
            T = make_transform(rotation_from_rpy(rng.uniform(-np.pi, np.pi, (samples, 3))),
                               rng.normal(0.0, 0.3, (samples, 3)))
            vec, mask = faas.encode(spec, {side: q}, {side: T})
            q_back, T_back = faas.decode(spec, vec, sides=[side])[side]
            dq, dT = float(np.abs(q_back - q).max()), float(np.abs(T_back - T).max())
            worst = max(worst, dq, dT)
            fm = faas.faas_map(spec, side)
            click.echo(f"  {spec.name:<10} {side:<6} {len(fm.joint_names):>6} {int(fm.mask.sum()):>5} "
                       f"{len(fm.mimic):>5}  {dq:>10.2e}  {dT:>10.2e}")
            if example is None:
                example = (spec, side, q[0], vec[0], mask[0])

    assert example is not None  # at least one hand is installed and every hand has a side
    spec, side, q0, v0, m0 = example
    names82 = faas.dim_names()
    click.echo(f"\nOne FAAS vector ({spec.name}/{side}, {int(m0.sum())} of 82 dims driven, the rest masked):")
    fm = faas.faas_map(spec, side)
    joint_of_dim = {faas.JOINTS[side].start + int(s): k for k, s in enumerate(fm.slots)}
    for i in np.flatnonzero(m0):
        k = joint_of_dim.get(int(i))
        src = f"  <- {fm.joint_names[k]} = {q0[k]:+.4f}" if k is not None else ""
        click.echo(f"  [{i:2d}] {names82[i]:<30} {v0[i]:+.4f}{src}")
    if len(specs) > 1:
        other = specs[1]
        o_side = side if side in other.sides else next(iter(other.sides))
        q_o, _ = faas.decode(other, v0, sides=[o_side])[o_side]
        click.echo(f"\nThe same vector decoded for {other.name}/{o_side} (cross-hand transfer, mimic enforced):")
        pairs = ", ".join(f"{n}={v:+.3f}" for n, v in zip(faas.faas_map(other, o_side).joint_names, q_o, strict=True))
        click.echo(textwrap.fill(pairs, width=100, initial_indent="  ", subsequent_indent="  "))
    status = "ok" if worst < 1e-9 else "FAILED"
    click.echo(f"\nround trip {status}: largest error {worst:.2e}")
    if worst >= 1e-9:
        raise SystemExit(1)


@hookimpl
def register_commands(cli):
    """The built-in commands of this module, added through the plugins' hook."""
    cli.add_command(demo)
    cli.add_command(faas_demo)
