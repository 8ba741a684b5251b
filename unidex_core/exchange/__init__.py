"""Exchange: UniDex datasets in the LeRobot v3.0 format (SPEC §7; docs/dataset.md).

- :mod:`~unidex_core.exchange.features`: feature specs and their LeRobot/Arrow encodings, the
  UniDex features (:func:`faas_features`);
- :mod:`~unidex_core.exchange.writer`: :class:`DatasetWriter` (streaming, atomic, resumable),
  ``begin_episode(key) -> EpisodeWriter``, ``add_frame``/``add_frames``, ``commit(task)``,
  ``finalize()``; ``commit_spooled`` for worker processes;
- :mod:`~unidex_core.exchange.spool`: :class:`EpisodeSpool` (an episode being recorded, in any
  process) and the :class:`SpooledEpisode` it finishes into;
- :mod:`~unidex_core.exchange.recovery`: reopening a dataset after a crash (``resume=True``);
- :mod:`~unidex_core.exchange.layout`: the paths and names of the dataset's files;
- :mod:`~unidex_core.exchange.reader`: :func:`load_dataset` (numpy per episode, ``validate()``).

Written natively with pyarrow (no ``lerobot`` import: its torch pins conflict with ours) and proven
readable by ``lerobot.datasets.LeRobotDataset`` in tests/test_lerobot_compat.py. pyarrow and
pandas are imported inside the functions that need them.
"""

from unidex_core.exchange.features import (
    ACTION,
    CONVERGED,
    FAAS_MASK,
    POINTCLOUD,
    RESIDUAL,
    STATE,
    FeatureSpec,
    faas_features,
    lerobot_features,
    residual_names,
    video_feature,
)
from unidex_core.exchange.reader import LocalDataset, load_dataset
from unidex_core.exchange.spool import EpisodeSpool, SpooledEpisode
from unidex_core.exchange.writer import DatasetWriter, EpisodeWriter

__all__ = [
    "ACTION",
    "CONVERGED",
    "FAAS_MASK",
    "POINTCLOUD",
    "RESIDUAL",
    "STATE",
    "FeatureSpec",
    "faas_features",
    "lerobot_features",
    "residual_names",
    "video_feature",
    "DatasetWriter",
    "EpisodeSpool",
    "EpisodeWriter",
    "SpooledEpisode",
    "LocalDataset",
    "load_dataset",
]
