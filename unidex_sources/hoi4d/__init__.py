"""UniDex source plugin: HOI4D (egocentric RGB-D, MANO hand poses, category/task labels).

The reader is imported only when the source is used (``SourceSpec.reader``).
"""

from __future__ import annotations

from pathlib import Path

from unidex_core import hookimpl
from unidex_core.hookspecs import RegisterSource
from unidex_core.specs import SourceSpec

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


@hookimpl
def register_sources(register: RegisterSource) -> None:
    register(SPEC)


@hookimpl
def detect_source(path: Path):
    from unidex_sources.hoi4d.reader import looks_like_hoi4d

    return SPEC.name if looks_like_hoi4d(path) else None
