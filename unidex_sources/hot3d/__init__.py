"""HOT3D source plugin (entry point ``hot3d``): hands from UmeTrack poses, headset trajectory, world frame.

Registers the ``hot3d`` source and answers ``unidex detect`` for folders holding HOT3D sequences.
The reader itself (:mod:`unidex_sources.hot3d.reader`) is imported only when the source is used.
"""

from __future__ import annotations

from unidex_core.specs import SourceSpec, source_plugin_hooks

SPEC = SourceSpec(
    name="hot3d",
    display_name="HOT3D",
    description="Meta HOT3D egocentric hand-object tracking (Aria / Quest 3); UmeTrack hand poses, no depth",
    modalities=("hands", "rgb", "language"),
    homepage="https://facebookresearch.github.io/hot3d/",
    license="CC-BY-SA-4.0 (hand annotations CC-BY-NC-SA-4.0)",
    reader="unidex_sources.hot3d.reader:Hot3DReader",
)


register_sources, detect_source = source_plugin_hooks(SPEC)
