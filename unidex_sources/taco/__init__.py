"""UniDex source plugin: TACO (egocentric RGB-D of tool-action-object triplets, MANO hand poses).

The reader is imported only when the source is used (``SourceSpec.reader``).
"""

from __future__ import annotations

from unidex_core.specs import SourceSpec, source_plugin_hooks

SPEC = SourceSpec(
    name="taco",
    display_name="TACO",
    description="Egocentric RGB-D of bimanual tool use, one (action, tool, target) triplet per folder "
                "(Liu et al., CVPR 2024); MANO hands in the mocap world; needs the MANO model (--mano-dir) "
                "and torch to read the hand-pose pickles.",
    modalities=("rgb", "depth", "hands", "language"),
    homepage="https://taco2024.github.io",
    license="CC-BY-4.0 (dataset); MANO: MPI MANO licence",
    reader="unidex_sources.taco.reader:TacoReader",
    # the official crop box (x [-0.4, 0.3], y [-0.3, 0.4], z [-0.9, -0.45] in the OpenGL camera frame), in the OpenCV
    # camera frame
    crop_box=((-0.4, -0.4, 0.45), (0.3, 0.3, 0.9)),
)


register_sources, detect_source = source_plugin_hooks(SPEC, detect="unidex_sources.taco.reader:looks_like_taco")
