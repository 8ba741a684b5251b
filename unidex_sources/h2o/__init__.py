"""H2O source plugin (entry point ``h2o``): egocentric cam4 RGB-D, 21 keypoints per hand, action labels.

Registers the ``h2o`` source and answers ``unidex detect`` for folders holding H2O sequences.
The reader itself (:mod:`unidex_sources.h2o.reader`) is imported only when the source is used.
"""

from __future__ import annotations

from unidex_core.specs import SourceSpec, source_plugin_hooks

SPEC = SourceSpec(
    name="h2o",
    display_name="H2O",
    description="ETH H2O two-hand manipulation, egocentric cam4: RGB-D, 21 keypoints per hand, action labels",
    modalities=("rgb", "depth", "hands", "language"),
    homepage="https://taeinkwon.com/projects/h2o/",
    license="research only (registration at h2odataset.ethz.ch)",
    reader="unidex_sources.h2o.reader:H2OReader",
    # the official crop box (x [-1.0, 0.6], y [-0.3, 0.5], z [-1.0, 0.3] in the OpenGL camera frame), in the OpenCV
    # camera frame
    crop_box=((-1.0, -0.5, -0.3), (0.6, 0.3, 1.0)),
    synthetic="unidex_sources.h2o.synthetic:write_synthetic",
)


register_sources, detect_source = source_plugin_hooks(SPEC)
