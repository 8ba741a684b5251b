"""UniDex source plugin: HOI4D (egocentric RGB-D, MANO hand poses, category/task labels).

The reader is imported only when the source is used (``SourceSpec.reader``).
"""

from __future__ import annotations

from unidex_core.specs import SourceSpec, source_plugin_hooks

SPEC = SourceSpec(
    name="hoi4d",
    display_name="HOI4D",
    description="Egocentric RGB-D videos of category-level hand-object interaction (Liu et al., CVPR 2022); "
                "MANO hand poses in the camera frame; needs the MANO model (--mano-dir).",
    modalities=("rgb", "depth", "hands", "mask", "language"),
    homepage="https://hoi4d.github.io",
    license="research use (see the HOI4D site); MANO: MPI MANO licence",
    reader="unidex_sources.hoi4d.reader:Hoi4dReader",
    # the official crop box (x [-0.4, 0.4], y [-0.3, 0.2], z [-1.2, -0.4] in the OpenGL camera frame), in the OpenCV
    # camera frame
    crop_box=((-0.4, -0.2, 0.4), (0.4, 0.3, 1.2)),
)


register_sources, detect_source = source_plugin_hooks(SPEC, detect="unidex_sources.hoi4d.reader:looks_like_hoi4d")
