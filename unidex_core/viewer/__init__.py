"""``unidex view``: a browser viewer of converted datasets, read one frame at a time.

- :mod:`unidex_core.viewer.frames`: :class:`DatasetFrames`, single frames (Parquet row group, video frame);
- :mod:`unidex_core.viewer.pose`: the robot hand posed in the world from a frame's FAAS state;
- :mod:`unidex_core.viewer.app`: :class:`DatasetViewer`, the viser app (imported lazily: it needs viser).
"""

from unidex_core.viewer.frames import DatasetFrames, ViewFrame
from unidex_core.viewer.pose import PosedSide, pose_frame

__all__ = ["DatasetFrames", "ViewFrame", "PosedSide", "pose_frame", "DatasetViewer"]


def __getattr__(name):
    if name == "DatasetViewer":
        from unidex_core.viewer.app import DatasetViewer

        return DatasetViewer
    raise AttributeError(name)
