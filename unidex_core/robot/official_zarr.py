"""The official post-training replay buffers: Zarr (format 2) ``teleop`` and ``retarget`` variants.

Layout (research notes ``official_unidex.md`` §3.5; the official ``Real.py`` calls them zarr "v1" and
"v2": layout variants, both Zarr format 2)::

    teleop    data/action (N, 26)                      (not read: the action is the next frame's state)
              data/camera0_intrinsic (N, 3, 3)         (kept in meta/unidex.json)
              data/camera0_pointcloud (N, P, 6)        xyz + rgb
              data/camera0_rgb (N, H, W, 3) uint8      -> observation.images.camera0
              data/gripper0_gripper_pose (N, n)        joint values in the hand's official joint_map order
              data/robot0_eef_pos (N, 3)               the wrist position, metres
              data/robot0_eef_rot_axis_angle (N, 3)    the wrist rotation, rotation vector (radians)
              meta/window_ends (E,)                    exclusive end frame of each episode
    retarget  data/pointcloud (N, P, 6)                colour channels stored BGR (reversed to RGB here)
              data/right_joint_poses (N, 4, 4)         the wrist pose
              data/right_joint_values (N, n)           joint values in the official joint_map order
              meta/window_ends (E,)

Frames. The official loader builds the teleop wrist as ``CV_TO_CAM @ [Rotvec(aa) | pos]`` with
``CV_TO_CAM = diag(1, -1, -1, 1)`` (:func:`official_wrist`): the recorded pose is in an OpenCV-style robot
base frame, and the official code works in the flipped (OpenGL-style) frame, as it does for its human
sources. Our library never flips (OpenCV everywhere, docs/sources.md), so the base-frame wrist is
``T_base_wrist = CV_TO_CAM @ official`` = ``[Rotvec(aa) | pos]``. The official code pairs that flipped
wrist with the stored point cloud (and, in the retarget variant, with ``right_joint_poses``) as they are,
so those are read in the official frame as well and flipped back the same way. The recorded pose is the
canonical FAAS wrist (the official loader applies no ``hand_transforms`` to it).

Frame rate: the recordings are 15 fps and the official config samples every 3rd frame (5 fps). The
dataset keeps the true rate; a policy's ``target_fps`` (``--set target_fps=5``) gives the stride
(:func:`unidex_core.policy.data.stride_for`). A ``data/timestamp`` array, when present, gives the rate.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from unidex_core.errors import InputError
from unidex_core.geometry import rotation_from_axis_angle
from unidex_core.robot.dataset import RobotEpisode, RobotMap, RobotRecording, map_joint_columns, robot_task

__all__ = ["CV_TO_CAM", "VARIANTS", "TELEOP_KEYS", "RETARGET_KEYS", "OFFICIAL_JOINT_ORDER", "DEFAULT_FPS",
           "official_joint_order", "official_wrist", "open_zarr", "detect_variant", "read_official_zarr"]

CV_TO_CAM = np.diag([1.0, -1.0, -1.0, 1.0])
"""The official loader's flip, applied on the left of the recorded wrist pose (its own inverse: our way back)."""

DEFAULT_FPS = 15
VARIANTS = ("teleop", "retarget")
TELEOP_KEYS = ("action", "camera0_intrinsic", "camera0_pointcloud", "camera0_rgb", "gripper0_gripper_pose",
               "robot0_eef_pos", "robot0_eef_rot_axis_angle")
RETARGET_KEYS = ("pointcloud", "right_joint_poses", "right_joint_values")

OFFICIAL_JOINT_ORDER: dict[str, tuple[str, ...]] = {
    # the official joint_map key order where it differs from one side's URDF joint order (docs/hands.md:
    # our Leap left and Oymotion right URDFs list their joints in another order); every other first-party
    # hand's official order is its URDF order (tests/test_source_robot_zarr.py checks all of them against
    # hand_utils.json)
    "leap": tuple(str(i) for i in range(16)),
    "oymotion": ("ff_proximal_joint", "ff_distal_joint", "mf_proximal_joint", "mf_distal_joint",
                 "rf_proximal_joint", "rf_distal_joint", "lf_proximal_joint", "lf_distal_joint",
                 "th_joint_1", "th_joint_2", "th_joint_3"),
}


def official_joint_order(spec, side: str) -> tuple[str, ...]:
    """The joint names of the columns of ``gripper0_gripper_pose`` / ``right_joint_values`` for ``spec``."""
    from unidex_core import faas

    names = faas.faas_map(spec, side).joint_names
    order = OFFICIAL_JOINT_ORDER.get(spec.name)
    return order if order is not None and set(order) == set(names) else tuple(names)


def official_wrist(pos, rotvec) -> np.ndarray:
    """The official loader's teleop wrist ``CV_TO_CAM @ [Rotvec(rotvec) | pos]``: ``(N, 3), (N, 3) -> (N, 4, 4)``."""
    pos = np.asarray(pos, dtype=np.float64)
    T = np.zeros(pos.shape[:-1] + (4, 4))
    T[..., :3, :3] = rotation_from_axis_angle(rotvec)
    T[..., :3, 3] = pos
    T[..., 3, 3] = 1.0
    return CV_TO_CAM @ T


def open_zarr(path: str | Path):
    """The root group of a Zarr format 2 store, read-only (InputError when zarr is missing or it is not one)."""
    try:
        import zarr
    except ImportError as err:
        raise InputError("reading the official zarr layout needs the zarr package: pip install 'unidex-core[robot]' "
                         f"(zarr>=2.16,<3) ({err})") from None
    p = Path(path)
    if not p.exists():
        raise InputError(f"--input {p}: no such file or folder")
    try:
        root = zarr.open_group(str(p), mode="r")
    except Exception as err:  # zarr raises its own error types per version
        raise InputError(f"--input {p}: not a Zarr (format 2) group ({type(err).__name__}: {err})") from None
    return root


def _keys(group, name: str) -> set[str]:
    return set(group[name].keys()) if name in group else set()


def detect_variant(root, where: str) -> str:
    """``teleop`` or ``retarget`` from the arrays present (the official loader's test, teleop first)."""
    data = _keys(root, "data")
    if set(TELEOP_KEYS) <= data:
        return "teleop"
    if set(RETARGET_KEYS) <= data:
        return "retarget"
    raise InputError(f"{where}: not an official post-training zarr: data/ lacks "
                     f"{sorted(set(TELEOP_KEYS) - data)} (teleop) and {sorted(set(RETARGET_KEYS) - data)} "
                     f"(retarget); it holds {sorted(data) or 'nothing'}")


def _episode_bounds(root, n: int, where: str) -> list[tuple[int, int]]:
    if "window_ends" not in _keys(root, "meta"):
        raise InputError(f"{where}: meta/window_ends is missing (the exclusive end frame of each episode)")
    ends = np.asarray(root["meta/window_ends"][:]).astype(np.int64).reshape(-1)
    if len(ends) == 0 or np.any(np.diff(ends) <= 0) or ends[0] <= 0 or ends[-1] != n:
        raise InputError(f"{where}: meta/window_ends {ends.tolist()[:8]}{'...' if len(ends) > 8 else ''} must be "
                         f"increasing episode ends, the last = the {n} frames of data/")
    starts = np.concatenate([[0], ends[:-1]])
    return [(int(a), int(b)) for a, b in zip(starts, ends, strict=True)]


def _fps(root, bounds, fps: int | None, where: str, notes: list[str]) -> int:
    if fps is not None:
        return int(fps)
    for key in ("timestamp", "camera0_real_timestamp"):
        if key in _keys(root, "data"):
            ts = np.asarray(root[f"data/{key}"][:], dtype=np.float64).reshape(-1)
            dts = np.concatenate([np.diff(ts[a:b]) for a, b in bounds if b - a > 1] or [np.zeros(0)])
            dts = dts[dts > 0]
            if len(dts):
                est = 1.0 / float(np.median(dts))
                out = max(1, int(round(est)))
                if abs(est - out) > 0.05 * out:
                    notes.append(f"warning: data/{key} gives {est:.2f} fps; stored as {out} fps")
                return out
    notes.append(f"{where}: no data/timestamp; the official teleop rate {DEFAULT_FPS} fps is assumed (--fps to set it)")
    return DEFAULT_FPS


def _colour_scale(array, first: tuple[int, int]) -> float:
    """1/255 when the cloud's colours are 0..255 (uint8, or values above 1 in the first episode), else 1."""
    if np.dtype(array.dtype) == np.uint8:
        return 1.0 / 255.0
    c = np.asarray(array[first[0]:first[1]])[..., 3:6]
    return 1.0 / 255.0 if c.size and float(np.nanmax(c)) > 1.0 + 1e-6 else 1.0


def read_official_zarr(path: str | Path, spec, side: str, variant: str | None = None, task: str | None = None,
                       fps: int | None = None, rmap: RobotMap | None = None) -> RobotRecording:
    """Read an official post-training zarr as a :class:`~unidex_core.robot.dataset.RobotRecording`.

    Args:
        variant: ``teleop`` / ``retarget`` (``None``: detected from the arrays present).
        task: the task text (the official config's ``action``); the prompt is ``"Use <Hand> hands to <task>."``.
        fps: the recording rate (``None``: from ``data/timestamp``, else 15).
        rmap: ``joint_order`` overrides the column order of the joint array (default :func:`official_joint_order`).
    """
    where = str(path)
    root = open_zarr(path)
    found = detect_variant(root, where)
    if variant is not None and variant != found:
        need = TELEOP_KEYS if variant == "teleop" else RETARGET_KEYS
        missing = sorted(set(need) - _keys(root, "data"))
        raise InputError(f"{where}: --format zarr-{variant} but the store is the {found} variant (data/ lacks "
                         f"{missing})")
    rmap = rmap or RobotMap()
    jkey = "gripper0_gripper_pose" if found == "teleop" else "right_joint_values"
    ckey = "camera0_pointcloud" if found == "teleop" else "pointcloud"
    joints = root[f"data/{jkey}"]
    n = int(joints.shape[0])
    order = list(rmap.joint_order) if rmap.joint_order is not None else list(official_joint_order(spec, side))
    if len(joints.shape) != 2 or joints.shape[1] != len(order):
        raise InputError(f"{where}: data/{jkey} has shape {tuple(joints.shape)}; {spec.name}/{side} needs (N, "
                         f"{len(order)}) in the joint order {', '.join(order)} (another order: --map FILE with "
                         f"joint_order = [...])")
    cols = map_joint_columns(spec, side, order, rmap, f"{where}: data/{jkey} columns")
    bounds = _episode_bounds(root, n, where)
    notes: list[str] = []
    rate = _fps(root, bounds, fps, where, notes)
    data_keys = _keys(root, "data")
    for key in (ckey, "camera0_rgb", "robot0_eef_pos", "robot0_eef_rot_axis_angle", "right_joint_poses"):
        if key in data_keys and int(root[f"data/{key}"].shape[0]) != n:
            raise InputError(f"{where}: data/{key} has {root[f'data/{key}'].shape[0]} frames, data/{jkey} has {n}")
    cloud_shape = tuple(root[f"data/{ckey}"].shape)
    if len(cloud_shape) != 3 or cloud_shape[2] < 6:
        raise InputError(f"{where}: data/{ckey} has shape {cloud_shape}; expected (N, P, 6) xyz + rgb")
    images: dict[str, tuple[int, int]] = {}
    if found == "teleop":
        s = tuple(root["data/camera0_rgb"].shape)
        if len(s) != 4 or s[3] != 3:
            raise InputError(f"{where}: data/camera0_rgb has shape {s}; expected (N, H, W, 3) uint8")
        images["camera0"] = (int(s[1]), int(s[2]))
    info: dict[str, Any] = {
        "variant": found,
        "joint_array": f"data/{jkey}",
        "joint_columns": order,
        "cloud_array": f"data/{ckey}",
        "cloud_frame_assumed": "official (CV_TO_CAM-flipped base), flipped back to the base frame",
        "cloud_colour_order": "BGR in the file, reversed to RGB" if found == "retarget" else "RGB",
        "episode_ends": [b for _, b in bounds],
        "not_read": sorted(data_keys - {jkey, ckey, "camera0_rgb", "robot0_eef_pos", "robot0_eef_rot_axis_angle",
                                        "right_joint_poses", "camera0_intrinsic", "timestamp"}),
    }
    scale = _colour_scale(root[f"data/{ckey}"], bounds[0])
    if scale != 1.0:
        info["cloud_rgb"] = f"data/{ckey} colours are 0..255: divided by 255"
    if "camera0_intrinsic" in data_keys:
        K = np.asarray(root["data/camera0_intrinsic"][:1], dtype=np.float64).reshape(-1, 3, 3)
        info["camera0_intrinsic"] = K[0].tolist() if len(K) else None
    prompt = robot_task(spec, task) if task else robot_task(spec, "")

    def episodes():
        for e, (a, b) in enumerate(bounds):
            q = cols.to_urdf(np.asarray(joints[a:b], dtype=np.float64), spec, side)
            if found == "teleop":
                off = official_wrist(root["data/robot0_eef_pos"][a:b], root["data/robot0_eef_rot_axis_angle"][a:b])
            else:
                off = np.asarray(root["data/right_joint_poses"][a:b], dtype=np.float64)
                if off.shape[1:] != (4, 4):
                    raise InputError(f"{where}: data/right_joint_poses has frames of shape {off.shape[1:]}, not (4, 4)")
            T_base_wrist = CV_TO_CAM @ off

            def cloud_frames(lo: int, hi: int, a: int = a) -> np.ndarray:
                return _cloud(a + lo, a + hi)

            def rgb_frames(lo: int, hi: int, a: int = a) -> np.ndarray:
                return root["data/camera0_rgb"][a + lo:a + hi]

            yield RobotEpisode(key=f"{Path(where).name}/ep{e:04d}", task=prompt, q=q, T_base_wrist=T_base_wrist,
                               cloud=cloud_frames, images={"camera0": rgb_frames} if found == "teleop" else {})

    def _cloud(lo: int, hi: int) -> np.ndarray:
        """Frames lo:hi of the stored cloud in the base frame: xyz flipped back, colours RGB in [0, 1]."""
        raw = np.asarray(root[f"data/{ckey}"][lo:hi], dtype=np.float64)[..., :6]
        rgb = raw[..., 3:6][..., ::-1] if found == "retarget" else raw[..., 3:6]  # retarget stores BGR
        xyz = np.einsum("ij,tpj->tpi", CV_TO_CAM[:3, :3], raw[..., :3])
        return np.concatenate([xyz, rgb * scale], axis=-1)

    return RobotRecording(format=f"zarr-{found}", input=where, fps=rate, episodes=episodes,
                          num_episodes=len(bounds), cloud_points=int(cloud_shape[1]), image_shapes=images,
                          info=info, notes=notes)
