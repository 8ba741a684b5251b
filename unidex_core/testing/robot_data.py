"""Fixtures in the official post-training zarr layout (Zarr format 2; :mod:`unidex_core.robot.official_zarr`).

:func:`write_teleop_zarr` and :func:`write_retarget_zarr` write small replay buffers with the exact array
names, shapes and dtypes of the official ``Real.py`` loader (``meta/window_ends`` episode ends), and
return the values they wrote (:class:`ZarrFixture`) so tests can compute what the importer must produce
on their own.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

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


def fixture_joints(spec, side: str, order, n: int, seed: int) -> np.ndarray:
    """``(n, len(order))`` smooth joint values inside the URDF limits (mimic joints follow their masters)."""
    rng = np.random.default_rng(seed)
    info = spec.urdf_info(side)
    lim = info.limits()
    lo = np.array([lim[j][0] for j in order])
    hi = np.array([lim[j][1] for j in order])
    u = np.linspace(0, 1, n)[:, None]
    q = lo + (hi - lo) * (0.5 + 0.4 * np.sin(2 * np.pi * u + rng.uniform(0, np.pi, size=lo.shape)))
    order = list(order)
    for j, m in info.mimic.items():
        q[:, order.index(j)] = m.multiplier * q[:, order.index(m.master)] + m.offset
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
                      seed: int = 0) -> ZarrFixture:
    """The ``teleop`` variant: eef position + rotation vector, joints, cloud (RGB), camera0 images."""
    from unidex_core.robot.official_zarr import official_joint_order

    path = Path(path)
    lengths = _lengths(episodes, frames)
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
