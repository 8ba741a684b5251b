"""Deliberately broken plugins for ``unidex validate-plugin`` (tests/test_cli_validate_plugin.py)."""

from __future__ import annotations

import dataclasses
import types

import numpy as np

from unidex_core import hookimpl
from unidex_core.specs import SourceSpec


class FaultyH2OReader:
    """H2O's reader with one deliberate bug, applied by :meth:`fault` to each clip's frames."""

    name = "broken-h2o"

    def __init__(self, **options):
        from unidex_sources.h2o.reader import H2OReader

        self._inner = H2OReader(**options)

    def can_read(self, root):
        return self._inner.can_read(root)

    def sequences(self, root):
        return self._inner.sequences(root)

    def problems(self, target):
        return self._inner.problems(target)

    def clips(self, target):
        for clip in self._inner.clips(target):
            yield dataclasses.replace(clip, frames=lambda c=clip: iter(self.fault(list(c.frames()))))

    def fault(self, frames: list) -> list:
        return frames


def _with_hands(frame, change):
    from unidex_core.sources import HandObs

    hands = {s: HandObs(*change(h.keypoints, h.T_world_hand), h.valid, h.confidence) for s, h in frame.hands.items()}
    return dataclasses.replace(frame, hands=hands)


class MillimetreReader(FaultyH2OReader):
    """The classic unit bug: keypoints in millimetres instead of metres."""

    def fault(self, frames):
        return [_with_hands(f, lambda kp, T: (kp * 1000.0, T)) for f in frames]


class MirroredWristReader(FaultyH2OReader):
    """A wrist frame mirrored (y flipped) instead of rotated: a reflection, not a pose."""

    def fault(self, frames):
        return [_with_hands(f, lambda kp, T: (kp, T @ np.diag([1.0, -1.0, 1.0, 1.0]))) for f in frames]


class ClockResetReader(FaultyH2OReader):
    """Timestamps that restart half-way (e.g. two files' clocks concatenated)."""

    def fault(self, frames):
        half = len(frames) // 2
        return [dataclasses.replace(f, timestamp_s=f.timestamp_s - (frames[half].timestamp_s if i >= half else 0.0))
                for i, f in enumerate(frames)]


class DroppedFrameReader(FaultyH2OReader):
    """An off-by-one that loses the last frame."""

    def fault(self, frames):
        return frames[:-1]


def faulty_spec(reader: str) -> SourceSpec:
    """The h2o source with the reader ``validate_support:<reader>`` (and H2O's own synthetic writer)."""
    from unidex_sources.h2o import SPEC

    return SPEC.model_copy(update={"name": "broken-h2o", "display_name": "H2O with a bug",
                                   "reader": f"validate_support:{reader}"})


BROKEN_SOURCE = faulty_spec("MillimetreReader")


def broken_source_plugin() -> types.ModuleType:
    mod = types.ModuleType("broken-h2o")

    @hookimpl
    def register_sources(register):
        register(BROKEN_SOURCE)

    mod.__dict__.update(register_sources=register_sources)
    return mod


def raising_plugin() -> types.ModuleType:
    mod = types.ModuleType("raising-hands")

    @hookimpl
    def register_hands(register):
        raise RuntimeError("hand.toml not found next to the package")

    mod.__dict__.update(register_hands=register_hands)
    return mod


def blind_detect_plugin() -> types.ModuleType:
    """The real h2o source, with a detect_source that recognises nothing (e.g. it looks for the wrong file)."""
    from unidex_sources.h2o import SPEC

    mod = types.ModuleType("blind-h2o")

    @hookimpl
    def register_sources(register):
        register(SPEC)

    @hookimpl
    def detect_source(path):
        return SPEC.name if (path / "cam4" / "rgb").is_dir() else None  # H2O's cam4 is a level further down

    mod.__dict__.update(register_sources=register_sources, detect_source=detect_source)
    return mod
