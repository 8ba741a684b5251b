"""``unidex augment``: DemoGen-style copies of a dataset with the objects moved on the table (docs/augment.md)."""

from __future__ import annotations

import click

from unidex_core import hookimpl
from unidex_core.cli.helpers import emit_json


@click.command("augment")
@click.option("--dataset", required=True, type=click.Path(file_okay=False),
              help="Input UniDex dataset (with point clouds).")
@click.option("--output", required=True, type=click.Path(file_okay=False),
              help="New dataset: the augmented episodes only.")
@click.option("--translate", required=True, nargs=4, type=float, metavar="XMIN XMAX YMIN YMAX",
              help="Offset range in metres along the table's X axis (the camera x-axis projected onto the table) "
                   "and Y axis; one offset is drawn uniformly per copy.")
@click.option("--copies", required=True, type=int, help="Augmented copies per input episode (K >= 1).")
@click.option("--seed", default=0, show_default=True, type=int, help="Seed of the offsets (and of the plane fit).")
@click.option("--contact-threshold", default=0.02, show_default=True, type=float,
              help="Contact: a fingertip within this many metres of an object point.")
@click.option("--overwrite", is_flag=True, help="Replace an existing dataset in --output.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def augment_cmd(dataset, output, translate, copies, seed, contact_threshold, overwrite, as_json) -> None:
    """Augment a dataset: move the task objects on the table, adapt the trajectory, re-render the hand."""
    from unidex_core.augment import AugmentOptions, augment_dataset

    def show(p: dict) -> None:
        if not as_json:
            c = p["contact_frame"]
            click.echo(f"  [{p['done']}/{p['total']}] {p['episode']}: contact at frame "
                       f"{c if c is not None else 'none (ramp to the last frame)'}", err=True)

    summary = augment_dataset(AugmentOptions(dataset=dataset, output=output, translate=tuple(translate),
                                             copies=copies, seed=seed, contact_threshold_m=contact_threshold,
                                             overwrite=overwrite), progress=show)
    if as_json:
        emit_json(summary)
        return
    click.echo(f"{summary['episodes']} episode(s) ({summary['source_episodes']} x {summary['copies']} copies), "
               f"{summary['frames']} frames written to {summary['output']} in {summary['seconds']:.1f}s")


@hookimpl
def register_commands(cli):
    """The built-in commands of this module, added through the plugins' hook."""
    cli.add_command(augment_cmd)
