"""LeRobot v3.0 datasets recorded on a robot (lerobot's recorder or any writer of the format).

What is read (docs/robot_data.md):

- the joints: the columns of ``observation.state`` (``--map``: ``state_feature``) named in the feature's
  ``names`` (a list, or lerobot's ``{"motors": [...]}`` style dict), renamed to the hand's URDF joint names
  through ``[joints]`` of the ``--map`` file; mimic joints may be absent (derived from their masters);
- the wrist (end-effector) pose in the robot base frame: three position columns and one rotation
  (``rotvec``, ``quat_xyzw``, ``quat_wxyz`` or ``rpy``), named in ``[pose]`` of the map, or found
  under the default names ``x y z`` + ``rx ry rz`` / ``qx qy qz qw`` / ``roll pitch yaw`` (optionally
  prefixed ``eef_``, ``ee_`` or ``wrist_``), in the joints' feature or any other 1-D feature. The pose is
  taken as the hand's canonical FAAS wrist, as the official teleop data does;
- ``observation.pointcloud`` ``(P, 6)`` when present (xyz in the base frame, rgb in [0, 1]);
- every video feature (decoded, re-encoded as ``observation.images.<camera>``).

The recording's own ``action`` is not read: the UniDex action is the next frame's state (docs/dataset.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from unidex_core.errors import InputError
from unidex_core.geometry import rotation_from_axis_angle, rotation_from_quaternion, rotation_from_rpy
from unidex_core.robot.dataset import RobotEpisode, RobotMap, RobotRecording, map_joint_columns, robot_task

__all__ = ["DEFAULT_POSES", "feature_names", "find_pose", "pose_matrices", "read_lerobot_robot"]

_PREFIXES = ("", "eef_", "ee_", "wrist_")
DEFAULT_POSES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("rotvec", ("rx", "ry", "rz")),
    ("quat_xyzw", ("qx", "qy", "qz", "qw")),
    ("rpy", ("roll", "pitch", "yaw")),
)


def feature_names(entry: dict) -> list[str]:
    """The flat column names of a LeRobot feature entry (``names`` as a list or a dict of lists)."""
    names = entry.get("names")
    if isinstance(names, dict):
        out: list[str] = []
        for v in names.values():
            out.extend(v if isinstance(v, list) else [v])
        return [str(x) for x in out]
    return [str(x) for x in names] if isinstance(names, list) else []


def find_pose(info_features: dict, rmap: RobotMap, where: str) -> tuple[str, list[str], str, list[str]]:
    """``(feature, position names, rotation kind, rotation names)`` of the wrist pose columns."""
    pose = dict(rmap.pose)
    feats = [rmap.state_feature] + [k for k, v in info_features.items()
                                    if k != rmap.state_feature and v.get("dtype") in ("float32", "float64")
                                    and len(v.get("shape", [])) == 1]
    if pose.get("feature"):
        if pose["feature"] not in info_features:
            raise InputError(f"{where}: --map pose.feature '{pose['feature']}' is not a feature; features: "
                             f"{', '.join(sorted(info_features))}")
        feats = [pose["feature"]]
    rot = next((k for k in ("rotvec", "quat_xyzw", "quat_wxyz", "rpy") if k in pose), None)
    for f in feats:
        names = feature_names(info_features.get(f, {}))
        if "position" in pose and rot is not None:
            if set(pose["position"]) | set(pose[rot]) <= set(names):
                return f, list(pose["position"]), rot, list(pose[rot])
            continue
        for pre in _PREFIXES:
            pos = list(pose.get("position") or [pre + "x", pre + "y", pre + "z"])
            if not set(pos) <= set(names):
                continue
            cands = [(rot, list(pose[rot]))] if rot else [(k, [pre + c for c in cs]) for k, cs in DEFAULT_POSES]
            for kind, rnames in cands:
                if set(rnames) <= set(names):
                    return f, pos, kind, rnames
    listed = "; ".join(f"{f}: {', '.join(feature_names(info_features.get(f, {}))) or '(no names)'}" for f in feats)
    raise InputError(f"{where}: no wrist pose columns found (looked for x y z with rx ry rz, qx qy qz qw or roll pitch "
                     f"yaw, optionally prefixed {', '.join(p for p in _PREFIXES if p)}) in {listed}. Name them in "
                     "--map FILE: [pose] position = [..3], rotvec|quat_xyzw|quat_wxyz|rpy = [...]")


def pose_matrices(pos: np.ndarray, rot: np.ndarray, kind: str) -> np.ndarray:
    """``(T, 3)`` positions and ``(T, 3|4)`` rotations of ``kind`` -> ``(T, 4, 4)`` ``T_base_wrist``."""
    if kind == "rotvec":
        R = rotation_from_axis_angle(rot)
    elif kind in ("quat_xyzw", "quat_wxyz"):
        R = rotation_from_quaternion(rot, order=kind[5:])
    elif kind == "rpy":
        R = rotation_from_rpy(rot)
    else:
        raise InputError(f"pose rotation '{kind}' is not valid; valid: rotvec, quat_xyzw, quat_wxyz, rpy")
    T = np.zeros(pos.shape[:-1] + (4, 4))
    T[..., :3, :3], T[..., :3, 3], T[..., 3, 3] = R, pos, 1.0
    return T


def read_lerobot_robot(path: str | Path, spec, side: str, rmap: RobotMap | None = None,
                       task: str | None = None) -> RobotRecording:
    """Read a robot-recorded LeRobot v3.0 dataset as a :class:`~unidex_core.robot.dataset.RobotRecording`."""
    from unidex_core.exchange import load_dataset

    rmap = rmap or RobotMap()
    where = str(path)
    ds = load_dataset(path)
    feats = ds.info.get("features", {})
    if rmap.state_feature not in ds.features:
        raise InputError(f"{where}/meta/info.json: no feature '{rmap.state_feature}' for the joints; features: "
                         f"{', '.join(sorted(feats))} (choose one with --map FILE: state_feature = \"...\")")
    names = feature_names(feats[rmap.state_feature])
    if len(names) != int(np.prod(ds.features[rmap.state_feature].shape)):
        raise InputError(f"{where}/meta/info.json: feature '{rmap.state_feature}' has {len(names)} names for shape "
                         f"{list(ds.features[rmap.state_feature].shape)}: the joints are found by name")
    pose_feat, pos_names, kind, rot_names = find_pose(feats, rmap, f"{where}/meta/info.json")
    pose_cols = set(pos_names) | set(rot_names) if pose_feat == rmap.state_feature else set()
    cols = map_joint_columns(spec, side, names, rmap, f"{where}/meta/info.json: feature '{rmap.state_feature}'",
                             pose_columns=pose_cols)
    pnames = feature_names(feats[pose_feat])
    pos_idx = [pnames.index(n) for n in pos_names]
    rot_idx = [pnames.index(n) for n in rot_names]
    cloud_points = None
    if "observation.pointcloud" in ds.features:
        shape = ds.features["observation.pointcloud"].shape
        if len(shape) != 2 or shape[1] < 6:
            raise InputError(f"{where}/meta/info.json: observation.pointcloud has shape {list(shape)}; expected (P, 6)")
        cloud_points = int(shape[0])
    videos = {k: ds.video_features[k].shape for k in ds.video_keys}
    cams = {k: (k[len("observation.images."):] if k.startswith("observation.images.") else k.replace(".", "_"))
            for k in videos}
    notes = []
    skipped = sorted(k for k, v in feats.items() if v.get("dtype") == "image")
    if skipped:
        notes.append(f"image features stored in the parquet (dtype image) are not kept: {', '.join(skipped)}")
    info: dict[str, Any] = {
        "joint_feature": rmap.state_feature,
        "joint_columns": list(cols.source_names),
        "urdf_joints": list(cols.joint_names),
        "pose": {"feature": pose_feat, "position": pos_names, kind: rot_names},
        "images": {cams[k]: k for k in videos},
        "source_robot_type": ds.info.get("robot_type"),
    }
    columns = list(dict.fromkeys([rmap.state_feature, pose_feat]
                                 + (["observation.pointcloud"] if cloud_points else [])))

    def episodes():
        for e in range(ds.num_episodes):
            arr = ds.episode(e, columns)
            v = np.asarray(arr[rmap.state_feature], dtype=np.float64).reshape(len(arr[rmap.state_feature]), -1)
            p = np.asarray(arr[pose_feat], dtype=np.float64).reshape(len(arr[pose_feat]), -1)
            cloud = None
            if cloud_points:
                cloud = np.asarray(arr["observation.pointcloud"], dtype=np.float64)[..., :6]
            imgs = {cams[k]: ds.episode_video(e, k) for k in videos}
            for cam, frames in imgs.items():
                if len(frames) != len(v):
                    raise InputError(f"{where}: episode {e}: video {cam} decodes to {len(frames)} frames for "
                                     f"{len(v)} rows")
            yield RobotEpisode(key=f"{Path(where).name}/ep{e:04d}",
                               task=robot_task(spec, task) if task else ds.episode_task(e),
                               q=cols.to_urdf(v, spec, side),
                               T_base_wrist=pose_matrices(p[:, pos_idx], p[:, rot_idx], kind), cloud=cloud,
                               images={**imgs})

    return RobotRecording(format="lerobot", input=where, fps=int(ds.fps), episodes=episodes,
                          num_episodes=ds.num_episodes, cloud_points=cloud_points,
                          image_shapes={cams[k]: (int(s[0]), int(s[1])) for k, s in videos.items()},
                          info=info, notes=notes)
