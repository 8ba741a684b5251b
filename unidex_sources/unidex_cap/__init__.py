"""UniDex-Cap source plugin (entry point ``unidex-cap``): the capture rig as a source.

Apple Vision Pro hand and head tracking (avp_stream samples or the Tracking Streamer app's
``tracking.jsonl``) + RealSense (L515) RGB-D frames, synchronised by timestamp, moved into the RealSense
frame with the rig calibration ``T_RS_VP``, optionally to a robot camera's viewpoint, and resampled
to teleoperation speed. Registers the ``unidex-cap`` source, answers ``unidex detect`` for capture
sessions, and adds the ``cap-calibrate``, ``cap-extract-bag`` and ``cap-record`` commands. Nothing
heavy is imported until a command or the reader runs. See docs/unidex-cap.md.
"""

from __future__ import annotations

from unidex_core import hookimpl
from unidex_core.specs import SourceSpec, source_plugin_hooks

SPEC = SourceSpec(
    name="unidex-cap",
    display_name="UniDex-Cap",
    description="capture rig: Apple Vision Pro hand/head tracking + RealSense L515 RGB-D, calibrated (T_RS_VP) "
                "and time-synchronised",
    modalities=("rgb", "depth", "hands", "language"),
    homepage="https://github.com/Improbable-AI/VisionProTeleop",
    license="your own recordings",
    reader="unidex_sources.unidex_cap.reader:UnidexCapReader",
    synthetic="unidex_sources.unidex_cap.synthetic:write_synthetic",
)


register_sources, detect_source = source_plugin_hooks(SPEC)


@hookimpl
def register_commands(cli):
    from unidex_sources.unidex_cap.cli import add_commands

    add_commands(cli)
