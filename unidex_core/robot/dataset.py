"""One owner for turning robot demonstrations into UniDex datasets (docs/robot_data.md).

Every importer (:mod:`~unidex_core.robot.official_zarr`, :mod:`~unidex_core.robot.lerobot_input`)
reads its files into :class:`RobotEpisode` s in the **robot base frame** (our OpenCV-style convention,
no OpenGL flip) and hands them to :func:`write_robot_dataset`, which writes the same features as
``unidex convert``:

- ``observation.state`` (82,): FAAS, the active side's joints and canonical wrist ``T_ref_wrist``;
- ``action`` (82,): the next frame's state with the wrist in the world frame (the robot base), built
  by the pipeline's own :func:`unidex_core.pipeline.episode.world_actions`;
- ``observation.T_world_camera`` (9,): ``T_base_camera`` (constant: the robot camera is fixed);
- ``observation.faas_mask``, optionally ``observation.pointcloud`` (in the reference frame) and
  ``observation.images.<camera>`` video features (kept as recorded).

The reference frame ``ref`` of the state and the clouds is the robot camera (OpenCV) when the user
gives the extrinsic ``T_base_camera`` (``--extrinsics``), as human datasets are in their camera, and
the robot base otherwise. ``meta/unidex.json`` records it (``frames.state``: ``camera`` or ``base``),
and ``unidex train`` refuses to mix datasets whose frames differ.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core import faas
from unidex_core.errors import InputError
from unidex_core.geometry import invert_transform, transform_points

__all__ = ["FRAME_BASE", "FRAME_CAMERA", "RobotEpisode", "RobotRecording", "RobotMap", "ImportSummary",
           "JointColumns", "load_map", "load_extrinsics", "map_joint_columns", "episode_features", "episode_sensors",
           "write_robot_dataset", "robot_task"]

FRAME_CAMERA = "camera"
FRAME_BASE = "base"


@dataclass
class RobotEpisode:
    """One robot demonstration, ``T`` frames, in the robot base frame.

    Attributes:
        key: stable episode key (resume skips committed keys).
        task: the language task.
        q: ``(T, n)`` joint values of the active side in the hand's URDF actuated order (mimic included).
        T_base_wrist: ``(T, 4, 4)`` the canonical FAAS wrist pose in the robot base frame.
        cloud: ``(T, P, 6)`` xyz (metres, base frame) + rgb in [0, 1], or ``None``; an array, or a function
            ``(lo, hi) -> (hi - lo, P, 6)`` so that a long episode is read a batch of frames at a time.
        images: camera name -> ``(T, H, W, 3)`` uint8 frames (kept as recorded), an array or such a function.
    """

    key: str
    task: str
    q: np.ndarray
    T_base_wrist: np.ndarray
    cloud: np.ndarray | Callable[[int, int], np.ndarray] | None = None
    images: dict[str, np.ndarray | Callable[[int, int], np.ndarray]] = field(default_factory=dict)

    def frames(self, what, lo: int, hi: int) -> np.ndarray:
        """Frames ``lo:hi`` of ``self.cloud`` or of an image entry (array or function)."""
        return np.asarray(what(lo, hi) if callable(what) else what[lo:hi])


@dataclass
class RobotRecording:
    """What an importer read: the dataset-level facts, then the episodes one at a time."""

    format: str
    input: str
    fps: int
    episodes: Callable[[], Iterator[RobotEpisode]]
    num_episodes: int
    cloud_points: int | None = None
    image_shapes: dict[str, tuple[int, int]] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    """Importer facts for ``meta/unidex.json`` (``robot.*``): joint columns, ignored arrays, intrinsics ..."""
    notes: list[str] = field(default_factory=list)


@dataclass
class ImportSummary:
    output: str
    episodes: int
    frames: int
    skipped_existing: int
    frame: str
    fps: int
    notes: list[str]
    seconds: float


def robot_task(spec, text: str) -> str:
    """The official post-training prompt ``"Use <Hand> hands to <text>."`` (the same owner as convert)."""
    from types import SimpleNamespace

    from unidex_core.pipeline.episode import episode_task

    return episode_task(SimpleNamespace(language=text.strip().rstrip(".")), spec)


# --------------------------------------------------------------------------------------------
# --map FILE
# --------------------------------------------------------------------------------------------
_MAP_KEYS = ("joints", "ignore", "pose", "state_feature", "joint_order")
_POSE_KEYS = ("feature", "position", "rotvec", "quat_xyzw", "quat_wxyz", "rpy")
_ROTATIONS = ("rotvec", "quat_xyzw", "quat_wxyz", "rpy")


@dataclass(frozen=True)
class RobotMap:
    """The ``--map`` file: how a recording names its columns.

    Attributes:
        joints: source joint name -> the hand's URDF joint name (names not listed are used as they are).
        ignore: source names that are neither joints nor pose columns (a gripper force ...), skipped.
        pose: ``position`` (3 names), one rotation (``rotvec`` 3, ``quat_xyzw``/``quat_wxyz`` 4 or ``rpy`` 3
            names, radians, ``R = Rz(yaw) Ry(pitch) Rx(roll)``), optionally ``feature`` (where they are).
        state_feature: the LeRobot feature holding the joints (default ``observation.state``).
        joint_order: the URDF joint names of the columns of a zarr's joint array (default: the official
            joint_map order).
        path: the file read ('' when built in code).
    """

    joints: Mapping[str, str] = field(default_factory=dict)
    ignore: tuple[str, ...] = ()
    pose: Mapping[str, Any] = field(default_factory=dict)
    state_feature: str = "observation.state"
    joint_order: tuple[str, ...] | None = None
    path: str = ""


def _read_table_file(path: Path, what: str) -> Any:
    if not path.is_file():
        raise InputError(f"{what} {path}: no such file")
    suffix = path.suffix.lower()
    text = path.read_text(encoding="utf-8")
    if suffix == ".json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as err:
            raise InputError(f"{what} {path}: not valid JSON ({err})") from None
    if suffix == ".toml":
        if sys.version_info >= (3, 11):
            import tomllib
        else:  # pragma: no cover - Python 3.10
            import tomli as tomllib
        try:
            return tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise InputError(f"{what} {path}: not valid TOML ({err})") from None
    raise InputError(f"{what} {path}: unknown file type '{suffix}'; valid: .json, .toml")


def load_map(path: str | Path) -> RobotMap:
    """Read a ``--map`` file (TOML or JSON; keys in :class:`RobotMap`)."""
    p = Path(path)
    d = _read_table_file(p, "--map")
    if not isinstance(d, dict):
        raise InputError(f"--map {p}: expected a table at the top level")
    unknown = sorted(set(d) - set(_MAP_KEYS))
    if unknown:
        raise InputError(f"--map {p}: unknown key(s) {unknown}; valid: {', '.join(_MAP_KEYS)}")
    joints = d.get("joints", {})
    if not isinstance(joints, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in joints.items()):
        raise InputError(f"--map {p}: 'joints' must be a table of source name = URDF joint name")
    pose = d.get("pose", {})
    if not isinstance(pose, dict):
        raise InputError(f"--map {p}: 'pose' must be a table with keys {', '.join(_POSE_KEYS)}")
    bad = sorted(set(pose) - set(_POSE_KEYS))
    if bad:
        raise InputError(f"--map {p}: unknown pose key(s) {bad}; valid: {', '.join(_POSE_KEYS)}")
    rots = [k for k in _ROTATIONS if k in pose]
    if len(rots) > 1:
        raise InputError(f"--map {p}: give one rotation in [pose], not {rots}")
    need = {"position": 3, "rotvec": 3, "rpy": 3, "quat_xyzw": 4, "quat_wxyz": 4}
    for k, n in need.items():
        if k in pose and (not isinstance(pose[k], list) or len(pose[k]) != n):
            raise InputError(f"--map {p}: pose.{k} must list {n} column names, got {pose[k]!r}")
    order = d.get("joint_order")
    if order is not None and not (isinstance(order, list) and all(isinstance(x, str) for x in order)):
        raise InputError(f"--map {p}: 'joint_order' must be a list of URDF joint names")
    ignore = d.get("ignore", [])
    if not isinstance(ignore, list):
        raise InputError(f"--map {p}: 'ignore' must be a list of names")
    return RobotMap(joints=dict(joints), ignore=tuple(ignore), pose=dict(pose),
                    state_feature=str(d.get("state_feature", "observation.state")),
                    joint_order=tuple(order) if order is not None else None, path=str(p))


# --------------------------------------------------------------------------------------------
# --extrinsics FILE
# --------------------------------------------------------------------------------------------
def load_extrinsics(path: str | Path) -> np.ndarray:
    """``T_base_camera`` ``(4, 4)`` (the robot camera's OpenCV frame in the robot base) from a file.

    ``.npy`` (read with ``allow_pickle=False``), or ``.json``/``.toml`` holding the 4x4 rows either at the
    top level (JSON) or under the key ``T_base_camera``. The rotation must be orthonormal (1e-4) with
    determinant +1 and the last row ``0 0 0 1``.
    """
    p = Path(path)
    if p.suffix.lower() == ".npy":
        if not p.is_file():
            raise InputError(f"--extrinsics {p}: no such file")
        try:
            T = np.load(p, allow_pickle=False)
        except ValueError as err:
            raise InputError(f"--extrinsics {p}: not a plain numpy array ({err}); pickled files are refused") \
                from None
    else:
        d = _read_table_file(p, "--extrinsics")
        if isinstance(d, dict):
            if "T_base_camera" not in d:
                raise InputError(f"--extrinsics {p}: no key 'T_base_camera' (the 4x4 pose of the camera in the "
                                 f"robot base, rows); keys: {sorted(d)}")
            d = d["T_base_camera"]
        try:
            T = np.asarray(d, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"--extrinsics {p}: T_base_camera must be 4 rows of 4 numbers") from None
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise InputError(f"--extrinsics {p}: T_base_camera must be a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(T[3], [0, 0, 0, 1], atol=1e-9) or not np.allclose(R.T @ R, np.eye(3), atol=1e-4) \
            or np.linalg.det(R) < 0:
        raise InputError(f"--extrinsics {p}: T_base_camera is not a rigid transform (orthonormal rotation with "
                         "det +1, last row 0 0 0 1)")
    return T


# --------------------------------------------------------------------------------------------
# joint columns -> the hand's URDF joints
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class JointColumns:
    """Where each URDF actuated joint of one side comes from in a recording's columns."""

    joint_names: tuple[str, ...]
    """The side's actuated joints in URDF order (``faas.faas_map(spec, side).joint_names``)."""
    columns: tuple[int | None, ...]
    """Per URDF joint, its column in the source array, or ``None`` for a mimic joint derived from its master."""
    source_names: tuple[str, ...]
    """Per URDF joint, the source name it was read from (``""`` when derived)."""

    def to_urdf(self, values: np.ndarray, spec, side: str) -> np.ndarray:
        """``(T, m)`` source columns -> ``(T, n)`` joints in URDF order (derived mimic joints filled in)."""
        v = np.asarray(values, dtype=np.float64)
        q = np.zeros(v.shape[:-1] + (len(self.joint_names),))
        have = [i for i, c in enumerate(self.columns) if c is not None]
        q[..., have] = v[..., [c for c in self.columns if c is not None]]
        derived = faas.faas_map(spec, side).mimic_map.enforce(q)  # the one owner of the mimic relations
        q[..., [i for i, c in enumerate(self.columns) if c is None]] = \
            derived[..., [i for i, c in enumerate(self.columns) if c is None]]
        return q


def map_joint_columns(spec, side: str, names: list[str], rmap: RobotMap, where: str,
                      pose_columns: Iterable[str] = ()) -> JointColumns:
    """Map a recording's column ``names`` onto ``spec``'s ``side`` joints (renamed through ``rmap.joints``).

    Every name must be a joint of the hand (after renaming), a pose column or listed in ``rmap.ignore``;
    every independent joint must be present (mimic joints may be absent: derived from their masters).
    Otherwise one :class:`InputError` names all the joints it cannot map, the missing ones and the valid
    joint names.
    """
    fm = faas.faas_map(spec, side)
    valid = list(fm.joint_names)
    mimic_of = {j: m for j, m, _, _ in fm.mimic}
    skip = set(pose_columns) | set(rmap.ignore)
    where_col: dict[str, tuple[int, str]] = {}
    unmapped, dup = [], []
    for c, name in enumerate(names):
        if name in skip:
            continue
        target = rmap.joints.get(name, name)
        if target not in valid:
            unmapped.append(name if target == name else f"{name} -> {target}")
        elif target in where_col:
            dup.append(f"{target} (from {where_col[target][1]} and {name})")
        else:
            where_col[target] = (c, name)
    missing = [j for i, j in enumerate(valid) if j not in where_col and i not in mimic_of]
    if unmapped or missing or dup:
        parts = []
        if unmapped:
            parts.append(f"cannot map {len(unmapped)} joint(s) to {spec.name}/{side}: {', '.join(unmapped)}")
        if missing:
            parts.append(f"missing joint(s): {', '.join(missing)}")
        if dup:
            parts.append(f"joint(s) given twice: {', '.join(dup)}")
        mimic = [valid[j] for j in mimic_of]
        raise InputError(f"{where}: " + "; ".join(parts) + f". Valid joint names of {spec.name}/{side}: "
                         f"{', '.join(valid)}" + (f" (mimic, optional: {', '.join(mimic)})" if mimic else "") +
                         ". Rename source joints with --map FILE ([joints] source = urdf), skip other columns "
                         "with its 'ignore' list")
    return JointColumns(tuple(valid), tuple(where_col[j][0] if j in where_col else None for j in valid),
                        tuple(where_col[j][1] if j in where_col else "" for j in valid))


# --------------------------------------------------------------------------------------------
# the dataset
# --------------------------------------------------------------------------------------------
def episode_features(spec, side: str, ep: RobotEpisode, T_base_camera: np.ndarray | None) -> dict[str, np.ndarray]:
    """The per-frame vectors of one episode (module docstring); clouds and images: :func:`episode_sensors`.

    Args:
        T_base_camera: ``(4, 4)`` the camera in the robot base, or ``None`` (the reference frame is the base).

    Returns:
        ``{feature: (T, ...) array}``: state/action ``(T, 82)``, mask ``(T, 82)``, camera pose ``(T, 9)``.
    """
    from unidex_core.pipeline.episode import world_actions

    n = len(ep.q)
    if ep.T_base_wrist.shape != (n, 4, 4):
        raise InputError(f"episode {ep.key}: {n} joint frames but wrist poses of shape {ep.T_base_wrist.shape}")
    if not (np.isfinite(ep.q).all() and np.isfinite(ep.T_base_wrist).all()):
        bad = np.flatnonzero(~(np.isfinite(ep.q).all(axis=1) & np.isfinite(ep.T_base_wrist).all(axis=(1, 2))))
        raise InputError(f"episode {ep.key}: non-finite joint values or wrist poses at frame(s) {bad[:10].tolist()}")
    T_base_camera = np.eye(4) if T_base_camera is None else np.asarray(T_base_camera, dtype=np.float64)
    state, mask = faas.encode(spec, {side: ep.q}, {side: invert_transform(T_base_camera) @ ep.T_base_wrist})
    T_world_camera = np.broadcast_to(T_base_camera, (n, 4, 4))
    action = world_actions(state, T_world_camera, {side: np.ones(n, dtype=bool)})
    return {
        "observation.state": state.astype(np.float32),
        "action": action.astype(np.float32),
        "observation.faas_mask": mask,
        "observation.T_world_camera": faas.pose9d_from_matrix(T_world_camera).astype(np.float32),
    }


def episode_sensors(ep: RobotEpisode, lo: int, hi: int, T_base_camera: np.ndarray | None,
                    points: int | None = None) -> dict[str, np.ndarray]:
    """Frames ``lo:hi`` of the cloud (in the reference frame) and the images of ``ep``.

    Args:
        points: cloud size to write; clouds of another size are resampled by farthest-point sampling
            (first pick: point 0, so a rerun writes the same clouds).

    Returns:
        ``observation.pointcloud`` ``(hi - lo, P, 6)`` float32 when the episode has clouds, and
        ``observation.images.<camera>`` ``(hi - lo, H, W, 3)`` uint8 per camera.
    """
    out: dict[str, np.ndarray] = {}
    if ep.cloud is not None:
        T_ref_base = invert_transform(np.eye(4) if T_base_camera is None else np.asarray(T_base_camera, float))
        cloud = ep.frames(ep.cloud, lo, hi).astype(np.float64)
        if cloud.ndim != 3 or cloud.shape[0] != hi - lo or cloud.shape[2] < 6:
            raise InputError(f"episode {ep.key}: frames {lo}..{hi - 1} of the cloud have shape {cloud.shape}, "
                             f"expected ({hi - lo}, P, 6)")
        cloud = np.concatenate([transform_points(T_ref_base, cloud[..., :3]), cloud[..., 3:6]], axis=-1)
        if points is not None and cloud.shape[1] != points:
            from unidex_core.pointcloud.fps import farthest_point_sample

            cloud = np.stack([farthest_point_sample(c, points, start=0)[0] for c in cloud])
        out["observation.pointcloud"] = cloud.astype(np.float32)
    for cam, frames in ep.images.items():
        img = ep.frames(frames, lo, hi)
        if img.shape[0] != hi - lo:
            raise InputError(f"episode {ep.key}: camera {cam} has {img.shape[0]} frames for rows {lo}..{hi - 1}")
        out[f"observation.images.{cam}"] = img.astype(np.uint8, copy=False)
    return out


def write_robot_dataset(rec: RobotRecording, spec, side: str, output: str | Path,
                        T_base_camera: np.ndarray | None = None, points: int | None = None,
                        extra_info: Mapping[str, Any] | None = None, resume: bool = False,
                        overwrite: bool = False, progress: Callable[[int, int], None] | None = None,
                        batch_frames: int = 32) -> ImportSummary:
    """Write ``rec`` as a UniDex dataset at ``output`` (atomic per episode, resumable; docs/robot_data.md).

    Args:
        spec, side: the hand and its active side (``right``/``left``).
        T_base_camera: ``(4, 4)`` extrinsic; ``None`` stores the state and clouds in the robot base frame.
        points: cloud size in the dataset (default: the recording's own).
        extra_info: more ``meta/unidex.json`` entries (the files the command read ...).
        batch_frames: frames whose clouds and images are in memory at once.
    """
    from unidex_core._version import __version__
    from unidex_core.exchange import DatasetWriter, faas_features, video_feature

    if side not in spec.sides:
        raise InputError(f"--side {side}: the hand {spec.name} has sides {', '.join(spec.sides)}")
    t0 = time.perf_counter()
    frame = FRAME_BASE if T_base_camera is None else FRAME_CAMERA
    n_points = points if points is not None else rec.cloud_points
    features = faas_features(pointcloud_points=n_points if rec.cloud_points else None, residuals=False,
                             camera_pose=True)
    features += [video_feature(f"observation.images.{cam}", h, w, rec.fps) for cam, (h, w) in rec.image_shapes.items()]
    notes = list(rec.notes)
    if T_base_camera is None:
        notes.append("no --extrinsics: wrists and clouds are stored in the robot base frame (frames.state = 'base'); "
                     "unidex train will not mix this dataset with human data (camera frame). Give --extrinsics "
                     "FILE (T_base_camera) to store them in the robot camera's frame")
    info: dict[str, Any] = {
        "unidex_version": __version__,
        "source": f"robot:{rec.format}",
        "data": "robot",
        "hands": [spec.name],
        "sides": [side],
        # state wrists T_ref_wrist (ref = the robot camera, or the base without extrinsics); action wrists
        # T_world_wrist with world = the robot base; camera: T_world_camera = T_base_camera
        "frames": {"state": frame, "action": "world", "camera_pose": "observation.T_world_camera",
                   "world": "robot_base"},
        "faas_reference_frame": "robot_camera" if frame == FRAME_CAMERA else "robot_base",
        "pointcloud": {"points": n_points if rec.cloud_points else 0, "frame": frame,
                       "source_points": rec.cloud_points},
        "robot": {"format": rec.format, "input": rec.input, "fps": rec.fps,
                  "T_base_camera": None if T_base_camera is None else np.asarray(T_base_camera).tolist(),
                  **rec.info},
    }
    if extra_info:
        info["robot"].update(dict(extra_info))
    info = json.loads(json.dumps(info, default=str))
    writer = DatasetWriter(output, fps=rec.fps, features=features, robot_type=spec.name, info_extra=info,
                           resume=resume, overwrite=overwrite)
    episodes = frames = skipped = 0
    try:
        done = set(writer.committed_keys)
        for i, ep in enumerate(rec.episodes()):
            if ep.key in done:
                skipped += 1
                continue
            vectors = episode_features(spec, side, ep, T_base_camera)
            with writer.begin_episode(ep.key) as w:
                for lo in range(0, len(ep.q), batch_frames):  # clouds and images a batch at a time
                    hi = min(len(ep.q), lo + batch_frames)
                    w.add_frames({**{k: v[lo:hi] for k, v in vectors.items()},
                                  **episode_sensors(ep, lo, hi, T_base_camera, n_points if rec.cloud_points else None)})
                w.commit(ep.task)
            episodes += 1
            frames += len(ep.q)
            if progress is not None:
                progress(i + 1, rec.num_episodes)
        if writer.num_episodes == 0:
            raise InputError(f"--input {rec.input}: no episode to write")
        writer.finalize()
    finally:
        writer.close()
    return ImportSummary(str(output), episodes, frames, skipped, frame, rec.fps, notes, time.perf_counter() - t0)
