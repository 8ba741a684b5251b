"""Robot demonstrations as UniDex datasets (post-training data; docs/robot_data.md).

Robot demonstrations already hold the robot hand's own joint values and wrist (end-effector) pose,
so they need no retargeting: they are *imported*, not converted. This is why they do not go through
the source protocol (:mod:`unidex_core.sources`), whose contract is human hand keypoints for the
retargeter: an importer here maps the recorded joints straight into FAAS and writes an ordinary
UniDex dataset with the same writer as ``unidex convert``, flagged ``"data": "robot"`` in
``meta/unidex.json``.

- :mod:`~unidex_core.robot.dataset`: :class:`RobotEpisode` (one episode in the robot base frame),
  :func:`write_robot_dataset` (FAAS state/action/mask, camera pose, clouds, images; the frames),
  :func:`load_extrinsics` (``T_base_camera`` from JSON/TOML/npy), :func:`load_map` (``--map``);
- :mod:`~unidex_core.robot.official_zarr`: the official post-training replay buffers (Zarr format 2,
  the ``teleop`` and ``retarget`` variants);
- :mod:`~unidex_core.robot.lerobot_input`: LeRobot v3.0 datasets recorded on a robot.
"""

from unidex_core.robot.dataset import (
    FRAME_BASE,
    FRAME_CAMERA,
    ImportSummary,
    RobotEpisode,
    RobotMap,
    load_extrinsics,
    load_map,
    write_robot_dataset,
)

__all__ = ["FRAME_BASE", "FRAME_CAMERA", "ImportSummary", "RobotEpisode", "RobotMap", "load_extrinsics",
           "load_map", "write_robot_dataset"]
