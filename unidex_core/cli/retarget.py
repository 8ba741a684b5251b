"""``unidex retarget``: fingertip keypoints (npz) -> robot joints (npz)."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from unidex_core import hookimpl
from unidex_core.cli.helpers import emit_json
from unidex_core.errors import InputError


def load_keypoints_npz(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read ``tips`` (N, 5, 3) and ``T_world_hand`` (N, 4, 4) from an npz, with errors naming file and field."""
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as err:
        raise InputError(f"{path}: cannot read as .npz ({err})") from None
    for key in ("tips", "T_world_hand"):
        if key not in data.files:
            raise InputError(f"{path}: missing array '{key}'; found: {', '.join(data.files) or '(none)'}; "
                             f"expected tips (N, 5, 3) and T_world_hand (N, 4, 4)")
    tips, T = np.asarray(data["tips"], dtype=np.float64), np.asarray(data["T_world_hand"], dtype=np.float64)
    if tips.ndim != 3 or tips.shape[1:] not in ((5, 3), (4, 3)):
        raise InputError(f"{path}: field 'tips' has shape {tips.shape}, expected (N, 5, 3)")
    if T.shape != (tips.shape[0], 4, 4):
        raise InputError(f"{path}: field 'T_world_hand' has shape {T.shape}, expected ({tips.shape[0]}, 4, 4)")
    return tips, T


def load_timestamps_npz(path: str | Path, n: int) -> np.ndarray | None:
    """The optional ``timestamps`` (N,) seconds of a keypoints npz (strictly increasing), else ``None``."""
    data = np.load(path, allow_pickle=False)
    if "timestamps" not in data.files:
        return None
    t = np.asarray(data["timestamps"], dtype=np.float64).reshape(-1)
    if t.shape != (n,) or not np.isfinite(t).all() or (np.diff(t) <= 0).any():
        raise InputError(f"{path}: field 'timestamps' must be ({n},) strictly increasing seconds, got shape {t.shape}")
    return t


def save_npz_atomic(path: str | Path, **arrays) -> None:
    """Write an npz next to ``path`` and rename it into place (never a half-written file)."""
    import io

    from unidex_core.atomic import atomic_write_bytes

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def _weight_options(f):
    """One ``--w-...`` option per IK weight of RetargetConfig (:data:`~unidex_core.retarget.config.WEIGHT_FIELDS`)."""
    from unidex_core.retarget.config import WEIGHT_FIELDS, field_help

    for name in reversed(WEIGHT_FIELDS):  # click lists the last-applied first
        f = click.option(f"--{name.replace('_', '-')}", name, type=float, default=None, help=field_help(name))(f)
    return f


@click.command("retarget")
@click.option("--hand", "hand_name", required=True, help="Registered hand (see unidex list-hands).")
@click.option("--side", type=click.Choice(["left", "right"]), required=True)
@click.option("--keypoints", "keypoints", required=True, type=click.Path(dir_okay=False),
              help="npz with tips (N, 5, 3) world metres thumb..little and T_world_hand (N, 4, 4).")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False), help="Output npz.")
@click.option("--source", default=None, help="Use this source's default dummy-base offset.")
@click.option("--offset", nargs=6, type=float, default=None, metavar="X Y Z ROLL PITCH YAW",
              help="Dummy-base offset (m, rad), overrides --source.")
@click.option("--calibrate", is_flag=True,
              help="Fit the offset on these frames first (MAP fit; --offset or the source default is the start and "
                   "prior centre).")
@_weight_options
@click.option("--smoothing-s", "smoothing_s", type=float, default=None,
              help="Gaussian smoothing std in seconds (default 2/30; 0 = off).")
@click.option("--smoothing", type=float, default=None,
              help="Deprecated: the smoothing std in frames, read as SIGMA / fps seconds; use --smoothing-s.")
@click.option("--fps", type=float, default=None,
              help="Frame rate of the keypoints when the file has no 'timestamps' (default 30).")
@click.option("--iters", type=int, default=None, help="Solver iterations per pass.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def retarget_cmd(hand_name, side, keypoints, out, source, offset, calibrate, smoothing_s, smoothing, fps, iters,
                 as_json, **weights):
    """Retarget human fingertips to a robot hand (batched IK, limits inside the solve, exact mimic)."""
    from unidex_core.registry import get_registry
    from unidex_core.retarget import RetargetConfig, SequenceRetargeter, calibrate_offset
    from unidex_core.specs import Offset

    reg = get_registry()
    spec = reg.hands.get(hand_name)
    spec.side(side)
    if source is not None and offset is None:
        known = set(reg.sources.names()) | set(spec.side(side).retarget)
        if source not in known:
            from unidex_core.errors import UnknownNameError

            raise UnknownNameError("source", source, known)
    tips, T = load_keypoints_npz(keypoints)
    timestamps = load_timestamps_npz(keypoints, len(tips))
    if timestamps is not None and fps is not None:
        raise InputError(f"{keypoints} has 'timestamps': --fps is not needed (drop one)")
    from unidex_core.retarget.config import DEFAULT_FPS

    rate = fps or (1.0 / float(np.median(np.diff(timestamps))) if timestamps is not None and len(timestamps) > 1
                   else DEFAULT_FPS)
    if smoothing is not None:
        click.echo(f"warning: --smoothing (frames) is deprecated: read as {smoothing:g}/{rate:g} fps = "
                   f"{smoothing / rate:.4g} s; use --smoothing-s", err=True)
        if smoothing_s is None:
            smoothing_s = smoothing / rate
    overrides = {k: v for k, v in dict(**weights, smoothing_s=smoothing_s, max_iters=iters).items() if v is not None}
    cfg = RetargetConfig(hand=spec, side=side, source=source,
                         offset=Offset.from_vector(offset) if offset else None, **overrides)
    rt = cfg.build()
    calib = None
    if calibrate:
        # --offset (else the source's default) is the start and the centre of the prior
        calib = calibrate_offset(rt, tips, T, initial=cfg.resolved_offset())
        cfg = cfg.model_copy(update={"offset": calib.offset})
        rt = cfg.build()
    res = SequenceRetargeter(rt).process(tips, T, fps=rate if timestamps is None else None, timestamps_s=timestamps)
    used = cfg.resolved_offset()
    save_npz_atomic(
        out,
        q=res.q,
        joint_names=np.array(res.joint_names),
        residual_mm=res.residual_mm,
        converged=res.converged,
        valid=res.valid,
        offset=np.array(used.as_vector()),
        **({} if calib is None else {"offset_T": calib.T, "offset_uncertainty": calib.uncertainty,
                                      "offset_initial": np.array(calib.initial.as_vector())}),
    )
    summary = {
        "hand": spec.name, "side": side, "frames": int(len(res.q)), "valid_frames": int(res.valid.sum()),
        "converged_frames": int(res.converged.sum()),
        "residual_mm_mean": float(np.nanmean(res.residual_mm)) if res.valid.any() else None,
        "residual_mm_p95": float(np.nanpercentile(res.residual_mm, 95)) if res.valid.any() else None,
        "offset": list(used.as_vector()), "out": str(out),
    }
    if calib is not None:
        summary["calibration"] = calib.summary()
    if as_json:
        emit_json(summary)
        return
    click.echo(f"{spec.name}/{side}: {summary['frames']} frames, {summary['valid_frames']} valid, "
               f"{summary['converged_frames']} converged; residual mean {summary['residual_mm_mean']:.2f} mm, "
               f"p95 {summary['residual_mm_p95']:.2f} mm" if res.valid.any() else
               f"{spec.name}/{side}: {summary['frames']} frames, none valid")
    if calib is not None:
        cs = calib.summary()
        u = cs["uncertainty"]
        click.echo(f"calibrated offset {np.round(used.as_vector(), 4).tolist()}: mean residual "
                   f"{calib.residual_before_mm:.2f} -> {calib.residual_after_mm:.2f} mm; moved "
                   f"{cs['moved_mm']:.1f} mm / {cs['moved_deg']:.1f} deg")
        click.echo("1-sigma: " + ", ".join(f"{a} {u[a]:.1f} {'mm' if a in 'xyz' else 'deg'}" for a in u)
                   + (f"; undetermined (prior only): {' '.join(cs['undetermined'])}" if cs["undetermined"] else ""))
    click.echo(f"wrote {out}")


@hookimpl
def register_commands(cli):
    """The built-in commands of this module, added through the plugins' hook."""
    cli.add_command(retarget_cmd)
