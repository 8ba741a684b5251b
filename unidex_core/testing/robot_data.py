"""Fixtures in the official post-training zarr layout (Zarr format 2; :mod:`unidex_core.robot.official_zarr`).

:func:`write_teleop_zarr` and :func:`write_retarget_zarr` write small replay buffers with the exact array
names, shapes and dtypes of the official ``Real.py`` loader (``meta/window_ends`` episode ends), and
return the values they wrote (:class:`ZarrFixture`) so tests can compute what the importer must produce
on their own.

``write_teleop_zarr(..., scene=True)`` records table-box-grasp scenes instead of random clouds: each episode is
one :func:`unidex_core.testing.scene_data.scene_episode` (a fixed camera looking at a table and a box, the right
hand coming down on the box and lifting it, its surface rendered into the cloud), with the scene's world as the
robot base. Eef pose, joints, cloud and images then describe the same scene, so ``unidex import-robot
--extrinsics`` (with the returned ``T_base_camera``) and ``unidex augment`` can run on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from unidex_core.kinematics.mimic import MimicMap

__all__ = ["ZarrFixture", "write_teleop_zarr", "write_retarget_zarr", "fixture_joints"]


@dataclass
class ZarrFixture:
    path: Path
    joint_names: tuple[str, ...]
    """The column order of the joint array (the official joint_map order of the hand)."""
    joints: np.ndarray
    """``(N, n)`` the joint array as written."""
    window_ends: np.ndarray
    arrays: dict[str, np.ndarray]
    """Every ``data/<name>`` array as written."""
    T_base_camera: np.ndarray | None = None
    """``(4, 4)`` the camera in the robot base (``scene=True`` only: the ``--extrinsics`` of the recording)."""
    truths: list | None = None
    """``scene=True`` only: the :class:`~unidex_core.testing.scene_data.SceneTruth` of each episode (base = world)."""


def fixture_joints(spec, side: str, order, n: int, seed: int) -> np.ndarray:
    """``(n, len(order))`` smooth joint values inside the URDF limits (mimic joints follow their masters)."""
    rng = np.random.default_rng(seed)
    info = spec.urdf_info(side)
    lim = info.limits()
    lo = np.array([lim[j][0] for j in order])
    hi = np.array([lim[j][1] for j in order])
    u = np.linspace(0, 1, n)[:, None]
    q = lo + (hi - lo) * (0.5 + 0.4 * np.sin(2 * np.pi * u + rng.uniform(0, np.pi, size=lo.shape)))
    at = [list(order).index(j) for j in info.actuated_joints]  # mimic joints follow their masters
    q[:, at] = MimicMap.from_urdf_info(info).enforce(q[:, at])
    return q


def _open_v2(path: Path):
    import zarr

    if int(zarr.__version__.split(".")[0]) >= 3:  # zarr 3 writes format 3 unless told
        return zarr.open_group(str(path), mode="w", zarr_format=2)
    return zarr.open_group(str(path), mode="w")


def _write(path: Path, data: dict[str, np.ndarray], window_ends: np.ndarray) -> None:
    root = _open_v2(path)
    d, m = root.require_group("data"), root.require_group("meta")
    for k, v in data.items():
        d.create_dataset(k, data=v, chunks=(min(len(v), 8),) + v.shape[1:])
    m.create_dataset("window_ends", data=np.asarray(window_ends, dtype=np.int64))


def _cloud(rng, n: int, points: int) -> np.ndarray:
    c = rng.random((n, points, 6)).astype(np.float32)
    c[..., :3] = c[..., :3] * 0.4 + np.array([-0.2, -0.2, 0.5], np.float32)
    return c


def _lengths(episodes: int, frames: int | tuple[int, ...]) -> list[int]:
    return list(frames) if isinstance(frames, (tuple, list)) else [int(frames)] * episodes


def write_teleop_zarr(path: str | Path, spec, side: str = "right", episodes: int = 2,
                      frames: int | tuple[int, ...] = 12, points: int = 256, image: int = 32, fps: float = 15.0,
                      seed: int = 0, scene: bool = False) -> ZarrFixture:
    """The ``teleop`` variant: eef position + rotation vector, joints, cloud (RGB), camera0 images.

    ``scene=False``: smooth joints and wrist paths with random clouds and gradient images. ``scene=True``: the
    module doc's grasp scenes (right side only; episode ``e`` is the scene of seed ``seed + e``).
    """
    from unidex_core.robot.official_zarr import official_joint_order

    path = Path(path)
    lengths = _lengths(episodes, frames)
    if scene:
        return _write_scene_teleop(path, spec, side, lengths, points, image, fps, seed)
    n = sum(lengths)
    rng = np.random.default_rng(seed)
    order = official_joint_order(spec, side)
    joints = np.concatenate([fixture_joints(spec, side, order, k, seed + e) for e, k in enumerate(lengths)])
    t = np.concatenate([np.linspace(0, 1, k) for k in lengths])[:, None]
    pos = np.concatenate([0.4 + 0.1 * t, -0.05 + 0.2 * t, 0.3 - 0.1 * t], axis=1)
    rotvec = np.concatenate([0.3 + 1.2 * t, -0.5 + 0.8 * t, 1.0 + 0.4 * np.sin(3 * t)], axis=1)
    rgb = np.zeros((n, image, image, 3), np.uint8)
    yy, xx = np.mgrid[0:image, 0:image]
    for i in range(n):
        rgb[i, ..., 0] = (xx * 255 // max(1, image - 1)).astype(np.uint8)
        rgb[i, ..., 1] = (yy * 255 // max(1, image - 1)).astype(np.uint8)
        rgb[i, ..., 2] = (i * 17) % 256
    K = np.tile(np.array([[image * 0.9, 0, image / 2], [0, image * 0.9, image / 2], [0, 0, 1]]), (n, 1, 1))
    ts = np.concatenate([np.arange(k) / fps for k in lengths]) + 1000.0
    data = {
        "action": rng.normal(size=(n, 26)),
        "camera0_intrinsic": K,
        "camera0_pointcloud": _cloud(rng, n, points),
        "camera0_real_timestamp": ts.copy(),
        "camera0_rgb": rgb,
        "gripper0_gripper_pose": joints,
        "robot0_eef_pos": pos,
        "robot0_eef_rot_axis_angle": rotvec,
        "timestamp": ts,
    }
    ends = np.cumsum(lengths)
    _write(path, data, ends)
    return ZarrFixture(path, tuple(order), joints, ends, data)


def _write_scene_teleop(path: Path, spec, side: str, lengths: list[int], points: int, image: int, fps: float,
                        seed: int) -> ZarrFixture:
    """:func:`write_teleop_zarr` with ``scene=True``: the base is the scene's world, the camera fixed in it.

    What the official loader reads back (:func:`unidex_core.robot.official_zarr.read_official_zarr`): the eef
    ``[Rotvec(aa) | pos]`` is the canonical wrist ``T_base_wrist``; the cloud is stored in the official flipped
    frame ``CV_TO_CAM @ p_base``, colours RGB in [0, 1]; joints in the official joint order.
    """
    from scipy.spatial.transform import Rotation

    from unidex_core.errors import InputError
    from unidex_core.geometry import transform_points
    from unidex_core.robot.official_zarr import CV_TO_CAM, official_joint_order
    from unidex_core.testing.scene_data import IMAGE_KEY, scene_episode

    if side != "right":
        raise InputError(f"write_teleop_zarr(scene=True): the grasp scenes hold a right hand; side {side!r} given")
    order = official_joint_order(spec, side)
    urdf = list(spec.urdf_info(side).actuated_joints)
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("joints", "pos", "rotvec", "cloud", "rgb")}
    truths = []
    for e, k in enumerate(lengths):
        arrays, truth = scene_episode(spec, frames=k, points=points, seed=seed + e, moving_camera=False,
                                      images=image)
        q = dict(zip(urdf, truth.q, strict=True))
        cols["joints"].append(np.tile([q[j] for j in order], (k, 1)))
        cols["pos"].append(truth.T_world_wrist[:, :3, 3])
        cols["rotvec"].append(Rotation.from_matrix(truth.T_world_wrist[:, :3, :3]).as_rotvec())
        pc = arrays["observation.pointcloud"].astype(np.float64)
        xyz_base = transform_points(truth.T_world_camera, pc[..., :3])  # (k, P, 3) camera -> base (world)
        cols["cloud"].append(np.concatenate([xyz_base @ CV_TO_CAM[:3, :3].T, pc[..., 3:6]], axis=-1))
        cols["rgb"].append(arrays[IMAGE_KEY])
        truths.append(truth)
    T_base_camera = truths[0].T_world_camera[0]
    if not all(np.allclose(t.T_world_camera, T_base_camera, atol=1e-12) for t in truths):
        raise RuntimeError("scene_data.scene_episode moved its camera with the seed: the robot camera must be fixed")
    n = sum(lengths)
    joints = np.concatenate(cols["joints"])
    K = np.tile(np.array([[image * 0.9, 0, image / 2], [0, image * 0.9, image / 2], [0, 0, 1]]), (n, 1, 1))
    ts = np.concatenate([np.arange(k) / fps for k in lengths]) + 1000.0
    data = {
        "action": np.random.default_rng(seed).normal(size=(n, 26)),  # not read: the action is the next state
        "camera0_intrinsic": K,  # nominal (the image is the scene's frame squared and resized); kept as metadata
        "camera0_pointcloud": np.concatenate(cols["cloud"]).astype(np.float32),
        "camera0_real_timestamp": ts.copy(),
        "camera0_rgb": np.concatenate(cols["rgb"]),
        "gripper0_gripper_pose": joints,
        "robot0_eef_pos": np.concatenate(cols["pos"]),
        "robot0_eef_rot_axis_angle": np.concatenate(cols["rotvec"]),
        "timestamp": ts,
    }
    ends = np.cumsum(lengths)
    _write(path, data, ends)
    return ZarrFixture(path, tuple(order), joints, ends, data, T_base_camera=T_base_camera, truths=truths)


def write_retarget_zarr(path: str | Path, spec, side: str = "right", episodes: int = 2,
                        frames: int | tuple[int, ...] = 12, points: int = 256, seed: int = 1) -> ZarrFixture:
    """The ``retarget`` variant: ``right_joint_poses`` (N, 4, 4), ``right_joint_values``, a BGR cloud."""
    from scipy.spatial.transform import Rotation

    from unidex_core.robot.official_zarr import official_joint_order

    path = Path(path)
    lengths = _lengths(episodes, frames)
    n = sum(lengths)
    rng = np.random.default_rng(seed)
    order = official_joint_order(spec, side)
    joints = np.concatenate([fixture_joints(spec, side, order, k, seed + e) for e, k in enumerate(lengths)])
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.from_rotvec(rng.normal(size=(n, 3)) * 0.5).as_matrix()
    poses[:, :3, 3] = rng.normal(size=(n, 3)) * 0.1 + np.array([0.0, 0.0, -0.6])
    data = {"pointcloud": _cloud(rng, n, points), "right_joint_poses": poses, "right_joint_values": joints}
    ends = np.cumsum(lengths)
    _write(path, data, ends)
    return ZarrFixture(path, tuple(order), joints, ends, data)
