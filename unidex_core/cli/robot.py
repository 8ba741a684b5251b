"""``unidex import-robot``: robot demonstrations -> a UniDex dataset (docs/robot_data.md)."""

from __future__ import annotations

from pathlib import Path

import click

from unidex_core import hookimpl
from unidex_core.cli.helpers import emit_json

FORMATS = ("lerobot", "zarr-teleop", "zarr-retarget")


def _detect_format(path: Path) -> str | None:
    if (path / "meta" / "info.json").is_file():
        return "lerobot"
    if (path / ".zgroup").is_file():
        return None  # a zarr: the variant comes from its arrays
    from unidex_core.errors import InputError

    raise InputError(f"--input {path}: neither a LeRobot dataset (meta/info.json) nor a Zarr format 2 store (.zgroup); "
                     f"give --format ({', '.join(FORMATS)})")


@click.command("import-robot")
@click.option("--hand", required=True, help="The robot hand (unidex list-hands), e.g. inspire, wuji.")
@click.option("--side", required=True, type=click.Choice(["right", "left"], case_sensitive=False),
              help="The active side (one hand per dataset).")
@click.option("--input", "input_path", required=True, type=click.Path(), help="The recording: a LeRobot dataset "
              "folder or an official post-training .zarr.")
@click.option("--output", required=True, type=click.Path(), help="Output UniDex dataset folder.")
@click.option("--format", "fmt", type=click.Choice(FORMATS), default=None,
              help="Input layout (default: detected: meta/info.json -> lerobot, a zarr -> its variant).")
@click.option("--map", "map_file", type=click.Path(dir_okay=False), default=None,
              help="TOML/JSON: [joints] source = URDF joint names, [pose] columns, ignore, state_feature, joint_order.")
@click.option("--extrinsics", type=click.Path(dir_okay=False), default=None,
              help="T_base_camera (the robot camera in the robot base; 4x4 in JSON/TOML/.npy): wrists and clouds are "
                   "stored in the camera frame, like human data. Without it they stay in the base frame.")
@click.option("--task", default=None, help="Task text; the prompt becomes 'Use <Hand> hands to <task>.' "
              "(zarr: required for a useful prompt; LeRobot: default = the recorded task).")
@click.option("--fps", type=click.IntRange(min=1), default=None,
              help="zarr: the recording rate (default: from data/timestamp, else 15).")
@click.option("--points", type=click.IntRange(min=1), default=None,
              help="Points per cloud in the dataset (default: as recorded; others by farthest-point sampling).")
@click.option("--resume", is_flag=True, help="Continue an interrupted import into OUTPUT.")
@click.option("--overwrite", is_flag=True, help="Replace a dataset already in OUTPUT.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def import_robot_cmd(hand, side, input_path, output, fmt, map_file, extrinsics, task, fps, points, resume, overwrite,
                     as_json):
    """Import robot demonstrations (LeRobot or the official zarr) as a UniDex dataset flagged as robot data."""
    from unidex_core.errors import InputError
    from unidex_core.registry import get_registry
    from unidex_core.robot import load_extrinsics, load_map, write_robot_dataset

    spec = get_registry().hands.get(hand.lower())
    side = side.lower()
    if side not in spec.sides:
        raise InputError(f"--side {side}: the hand {spec.name} has sides {', '.join(spec.sides)}")
    rmap = load_map(map_file) if map_file else None
    T = load_extrinsics(extrinsics) if extrinsics else None
    src = Path(input_path)
    if not src.exists():
        raise InputError(f"--input {src}: no such file or folder")
    fmt = fmt or _detect_format(src)
    if fmt == "lerobot":
        from unidex_core.robot.lerobot_input import read_lerobot_robot

        if fps is not None:
            raise InputError("--fps is for zarr inputs: a LeRobot dataset records its rate in meta/info.json")
        rec = read_lerobot_robot(src, spec, side, rmap=rmap, task=task)
    else:
        from unidex_core.robot.official_zarr import read_official_zarr

        variant = fmt.split("-", 1)[1] if fmt else None
        rec = read_official_zarr(src, spec, side, variant=variant, task=task, fps=fps, rmap=rmap)
    extra = {"map_file": str(Path(map_file).resolve()) if map_file else None,
             "extrinsics_file": str(Path(extrinsics).resolve()) if extrinsics else None}
    summary = write_robot_dataset(rec, spec, side, output, T_base_camera=T, points=points, extra_info=extra,
                                  resume=resume, overwrite=overwrite)
    if as_json:
        emit_json(summary.__dict__)
        return
    click.echo(f"wrote {summary.output}: {summary.episodes} episode(s), {summary.frames} frames at {summary.fps} fps "
               f"({rec.format}, {spec.name}/{side}, frame '{summary.frame}')"
               + (f"; {summary.skipped_existing} already there" if summary.skipped_existing else ""))
    for note in summary.notes:
        click.echo(f"note: {note}", err=True)


@hookimpl
def register_commands(cli):
    """The built-in commands of this module, added through the plugins' hook."""
    cli.add_command(import_robot_cmd)
