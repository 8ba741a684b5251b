"""Conversion: human source -> retargeting -> visual alignment -> FAAS -> LeRobot dataset.

:func:`build_episode` is the pure per-(clip, hand) step; :func:`convert` plans the tasks, runs them
on an executor (in-process, local processes or Ray) and commits each episode atomically.
"""

from unidex_core.pipeline.convert import ConvertConfig, ConvertSummary, convert
from unidex_core.pipeline.episode import EpisodeData, EpisodeOptions, build_episode

__all__ = ["EpisodeData", "EpisodeOptions", "build_episode", "ConvertConfig", "ConvertSummary", "convert"]
