"""H2O source plugin (entry point ``h2o``): egocentric cam4 RGB-D, 21 keypoints per hand, action labels.

Registers the ``h2o`` source and answers ``unidex detect`` for folders holding H2O sequences.
The reader itself (:mod:`unidex_sources.h2o.reader`) is imported only when the source is used.
"""

from __future__ import annotations

from pathlib import Path

from unidex_core import hookimpl
from unidex_core.specs import SourceSpec

SPEC = SourceSpec(
    name="h2o",
    display_name="H2O",
    description="ETH H2O two-hand manipulation, egocentric cam4: RGB-D, 21 keypoints per hand, action labels",
    modalities=("rgb", "depth", "hands", "language"),
    homepage="https://taeinkwon.com/projects/h2o/",
    license="research only (registration at h2odataset.ethz.ch)",
    reader="unidex_sources.h2o.reader:H2OReader",
    synthetic="unidex_core.testing.fixtures.h2o:write_synthetic",
)


@hookimpl
def register_sources(register):
    register(SPEC)


@hookimpl
def detect_source(path):
    from unidex_sources.h2o.reader import H2OReader

    return SPEC.name if H2OReader().can_read(Path(path)) else None
