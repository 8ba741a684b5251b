"""Commands the plugin adds to ``unidex`` (through the ``register_commands`` hook): ``cap-calibrate``,
``cap-extract-bag`` and ``cap-record``."""

from __future__ import annotations

import click

__all__ = ["add_commands"]


def _options(pairs) -> dict:
    from unidex_core.cli.helpers import parse_options

    return parse_options(pairs)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"'{text}' is not WIDTHxHEIGHT (e.g. 640x480)") from None
    return w, h


@click.command("cap-calibrate")
@click.option("--input", "input_dir", required=True, type=click.Path(exists=True, file_okay=False),
              help="A capture session folder (or a folder of sessions; see --session).")
@click.option("--session", default=None, help="Session id under --input (default: the first).")
@click.option("--auto", "auto", is_flag=True, help="Fit T_RS_VP to the hand's depth points without a GUI, and save.")
@click.option("--init", "init", type=click.Path(exists=True, dir_okay=False), default=None,
              help="Rig calibration file to start from (default: the one the reader uses).")
@click.option("--save-to", type=click.Path(dir_okay=False), default=None,
              help="Calibration file to write (default: unidex-cap__T_RS_VP.json in the user's calibration folder).")
@click.option("--frames", default=None, help="Range a:b of synchronised frames to use (default: 12 spread frames).")
@click.option("--max-frames", type=int, default=12, show_default=True)
@click.option("--option", "options", multiple=True, metavar="KEY=VALUE",
              help="A reader option (repeatable), e.g. --option max_skew=0.03 or --option mount=world.")
@click.option("--host", default="127.0.0.1", show_default=True)
@click.option("--port", default=8080, show_default=True, type=int)
@click.option("--json", "as_json", is_flag=True)
def cap_calibrate(input_dir, session, auto, init, save_to, frames, max_frames, options, host, port, as_json):
    """Estimate the rig calibration T_RS_VP: sliders move the Vision Pro skeleton onto the RealSense hand points
    in a web GUI, or --auto fits it (robust, coarse-to-fine ICP)."""
    from unidex_core.cli.helpers import fit_or_serve
    from unidex_sources.unidex_cap.calib_session import open_session

    s = open_session(input_dir, _options(options), init=init, frames=frames, max_frames=max_frames, sequence=session)

    def fit():
        before = s.residual()[0]
        s.auto()
        after, inl = s.residual()
        path = s.save(save_to)
        out = {"saved": str(path), "T_RS_VP": s.T.tolist(), "xyz_rpy": s.pose.tolist(), "mount": s.mount,
               "frames": s.stems, "residual_before_mm": before, "residual_after_mm": after, "inlier_fraction": inl}
        return out, (f"rig calibration fitted on {len(s.stems)} frame(s): median distance {before:.2f} -> "
                     f"{after:.2f} mm ({inl * 100:.0f}% within 5 mm); saved {path}")

    def make_app():
        from unidex_sources.unidex_cap.app import RigCalibrationApp

        return RigCalibrationApp(s, host=host, port=port, save_to=save_to)

    fit_or_serve(auto, fit, make_app, host, "rig calibration GUI", as_json)


@click.command("cap-extract-bag")
@click.option("--bag", required=True, type=click.Path(exists=True, dir_okay=False), help="RealSense .bag recording.")
@click.option("--output", required=True, type=click.Path(file_okay=False),
              help="Session folder to write color/, depth/, intrinsics.json, timestamps.csv into.")
@click.option("--max-frames", type=int, default=None)
def cap_extract_bag(bag, output, max_frames):
    """Turn a RealSense .bag into the saved-frames layout (needs pyrealsense2; L515 bags with current SDKs are
    not verified)."""
    from unidex_sources.unidex_cap.realsense import extract_bag

    out = extract_bag(bag, output, max_frames=max_frames)
    click.echo(f"wrote {out}; put the Vision Pro recording next to it")


@click.command("cap-record")
@click.option("--output", required=True, type=click.Path(file_okay=False), help="New session folder.")
@click.option("--avp-ip", required=True, help="IP address of the Vision Pro running the Tracking Streamer app.")
@click.option("--duration", type=float, default=None, help="Seconds to record (default: until Ctrl+C or --max-frames).")
@click.option("--max-frames", type=int, default=None)
@click.option("--color-size", default="1280x720", show_default=True)
@click.option("--depth-size", default="640x480", show_default=True)
@click.option("--fps", type=int, default=30, show_default=True)
@click.option("--language", default=None, help="Instruction stored as task.txt.")
def cap_record(output, avp_ip, duration, max_frames, color_size, depth_size, fps, language):
    """Record a capture session from a live avp_stream client and a RealSense camera (needs avp_stream and
    pyrealsense2, and both devices)."""
    from unidex_sources.unidex_cap.record import record_session

    stop_on_ctrl_c = None if (duration or max_frames) else (lambda: False)
    s = record_session(output, avp_ip, duration_s=duration, max_frames=max_frames, color_size=_size(color_size),
                       depth_size=_size(depth_size), fps=fps, language=language, should_stop=stop_on_ctrl_c)
    click.echo(f"recorded {s['frames']} RealSense frame(s) and {s['vision_pro_samples']} Vision Pro sample(s) "
               f"in {s['seconds']:.1f}s to {s['output']}")


def add_commands(cli: click.Group) -> None:
    for cmd in (cap_calibrate, cap_extract_bag, cap_record):
        cli.add_command(cmd)
