"""DemoGen-style spatial augmentation of UniDex datasets (``unidex augment``; docs/augment.md).

* :mod:`.scene`: the table plane (RANSAC) and the task objects (clusters above it, or a source's mask);
* :mod:`.hand`: the robot hand re-posed from the FAAS state: fingertips, its own cloud points, re-rendering;
* :mod:`.trajectory`: the contact frame, the pre-contact ramp, state and action rewriting;
* :mod:`.dataset`: :func:`augment_dataset`, the whole run, written with the real dataset writer.
"""

from unidex_core.augment.dataset import AugmentOptions, augment_dataset, sample_offsets
from unidex_core.augment.scene import OBJECT_MASK

__all__ = ["AugmentOptions", "OBJECT_MASK", "augment_dataset", "sample_offsets"]
