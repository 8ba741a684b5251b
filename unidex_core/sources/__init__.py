"""Human-data sources: the protocol every reader implements (:mod:`unidex_core.sources.base`).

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

from unidex_core.sources.base import (
    BONES,
    CV_FROM_GL,
    FINGER_KEYPOINTS,
    FINGERTIPS,
    HAND_SIDES,
    KEYPOINT_NAMES,
    KEYPOINT_PARENTS,
    NUM_KEYPOINTS,
    WRIST,
    BaseSourceReader,
    Clip,
    Frame,
    HandObs,
    Loader,
    Problem,
    Sequence,
    SourceReader,
    bone_lengths,
    camera_cv_to_gl,
    camera_gl_to_cv,
    intrinsics_matrix,
    points_gl_to_cv,
    reorder_keypoints,
    scale_intrinsics,
    walk_dirs,
    wrist_frame_from_keypoints,
)

if TYPE_CHECKING:
    from unidex_core.specs import SourceSpec

__all__ = [
    "BONES",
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
    "open_reader",
    "reader_from_spec",
    "points_gl_to_cv",
    "reorder_keypoints",
    "scale_intrinsics",
    "walk_dirs",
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
