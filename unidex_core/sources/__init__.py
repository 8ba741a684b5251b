"""Human-data sources: the reader protocol (:mod:`unidex_core.sources.base`) and the helpers readers share.

Concrete readers live in plugins (``unidex_sources.<name>``) registered through the ``unidex``
entry-point group; this package names no dataset. Typical use::

    from unidex_core.sources import open_reader

    reader = open_reader("hot3d")
    for clip in reader.clips("/data/hot3d"):
        for frame in clip.frames():
            tips = frame.hand("right").fingertips      # (5, 3) world metres
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from unidex_core.sources.base import BaseSourceReader, SourceReader
from unidex_core.sources.camera import (
    CV_FROM_GL,
    camera_cv_to_gl,
    camera_gl_to_cv,
    intrinsics_matrix,
    points_gl_to_cv,
    scale_intrinsics,
)
from unidex_core.sources.files import numbered_files, read_json_file, read_text_file, subdirs, walk_dirs
from unidex_core.sources.keypoints import (
    BONES,
    FINGER_KEYPOINTS,
    FINGERTIPS,
    HAND_SIDES,
    KEYPOINT_NAMES,
    KEYPOINT_PARENTS,
    NUM_KEYPOINTS,
    WRIST,
    bone_lengths,
    reorder_keypoints,
    wrist_frame_from_keypoints,
)
from unidex_core.sources.records import (
    CAMERA_FRAME,
    Clip,
    Frame,
    HandObs,
    Loader,
    Problem,
    Sequence,
    reference_frame,
)

if TYPE_CHECKING:
    from unidex_core.specs import SourceSpec

__all__ = [
    "BONES",
    "CAMERA_FRAME",
    "CV_FROM_GL",
    "FINGER_KEYPOINTS",
    "FINGERTIPS",
    "HAND_SIDES",
    "KEYPOINT_NAMES",
    "KEYPOINT_PARENTS",
    "NUM_KEYPOINTS",
    "WRIST",
    "BaseSourceReader",
    "Clip",
    "Frame",
    "HandObs",
    "Loader",
    "Problem",
    "Sequence",
    "SourceReader",
    "bone_lengths",
    "camera_cv_to_gl",
    "camera_gl_to_cv",
    "intrinsics_matrix",
    "numbered_files",
    "open_reader",
    "points_gl_to_cv",
    "read_json_file",
    "read_text_file",
    "reader_from_spec",
    "reference_frame",
    "reorder_keypoints",
    "scale_intrinsics",
    "walk_dirs",
    "subdirs",
    "wrist_frame_from_keypoints",
]


def open_reader(name: str, **options: Any) -> SourceReader:
    """Build the reader of the registered source ``name`` with keyword ``options`` (``None`` = unset).

    Raises:
        UnknownNameError: ``name`` is not registered (with a did-you-mean).
        SpecError: the source's ``reader`` target cannot be imported, or its reader's ``name`` is not the spec's.
        InputError: an option the reader does not take.
    """
    from unidex_core.registry import get_source

    return reader_from_spec(get_source(name), **options)


def reader_from_spec(spec: SourceSpec, **options: Any) -> SourceReader:
    """Build the reader of the source ``spec`` (registered or not) with keyword ``options``.

    Raises:
        SpecError: the ``reader`` target cannot be imported, returns no :class:`SourceReader`, or its reader's
            ``name`` is not the spec's.
        InputError: an option the reader does not take.
    """
    from unidex_core.errors import SpecError

    factory = spec.load()
    reader = factory(**options)
    if not isinstance(reader, SourceReader):
        raise SpecError(f"source '{spec.name}'", f"reader {spec.reader} returned {type(reader).__name__}, "
                        "which lacks sequences/clips/problems/can_read")
    if reader.name != spec.name:
        raise SpecError(f"source '{spec.name}'", f"reader {spec.reader} is named '{reader.name}', the spec "
                        f"'{spec.name}'; the spec owns the id: set the reader's name from it (NAME = SPEC.name)")
    return reader
