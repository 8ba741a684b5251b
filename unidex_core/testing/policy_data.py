"""Small UniDex datasets for policy tests and benchmarks, written in the real layout by the real writer.

Each episode is a smooth, physically consistent trajectory of one registered hand (right side): joints
sweep inside their limits, the wrist moves in the world, the camera moves (egocentric head motion), the
state holds ``T_camera_wrist`` and the action the next frame's ``T_world_wrist`` (docs/dataset.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from unidex_core import faas
from unidex_core.exchange import DatasetWriter, faas_features
from unidex_core.geometry import invert_transform
from unidex_core.kinematics.mimic import MimicMap


def _rot(axis: str, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    R = {"x": [[1, 0, 0], [0, c, -s], [0, s, c]], "y": [[c, 0, s], [0, 1, 0], [-s, 0, c]],
         "z": [[c, -s, 0], [s, c, 0], [0, 0, 1]]}[axis]
    return np.asarray(R, float)


def _T(R, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def episode_arrays(spec, n: int, seed: int, points: int = 64, moving_camera: bool = True,
                   absent: slice | None = None) -> dict[str, np.ndarray]:
    """Arrays of one episode of ``n`` frames for ``spec``'s right hand (``absent``: frames without the hand)."""
    rng = np.random.default_rng(seed)
    info = spec.urdf_info("right")
    lim = info.limits()
    lo = np.array([lim[j][0] for j in spec.actuated_joints("right")])
    hi = np.array([lim[j][1] for j in spec.actuated_joints("right")])
    u = np.linspace(0, 1, n)[:, None]
    phase = rng.uniform(0, np.pi, size=lo.shape)
    q = lo + (hi - lo) * (0.5 + 0.4 * np.sin(2 * np.pi * u + phase))
    q = MimicMap.from_urdf_info(info).enforce(q)  # mimic joints follow their masters exactly
    T_world_wrist = np.stack([_T(_rot("z", 0.5 * k) @ _rot("x", 0.3 * k), [0.3 * k, 0.1 * np.sin(3 * k), 0.5])
                              for k in u[:, 0]])
    T_world_cam = np.stack([_T(_rot("y", 0.4 * k if moving_camera else 0.0), [0.05 * k if moving_camera else 0, 0, 0])
                            for k in u[:, 0]])
    T_cam_wrist = invert_transform(T_world_cam) @ T_world_wrist
    vec, mask = faas.encode(spec, {"right": q}, {"right": T_cam_wrist})
    state = vec.copy()
    if absent is not None:
        state[absent] = faas.encode(spec, {}, {})[0]
        mask[absent] = False
    valid = mask[:, faas.WRIST["right"].start]
    world = state.copy()
    world[:, faas.WRIST["right"]] = faas.pose9d_from_matrix(T_world_cam @ faas.matrix_from_pose9d(
        state[:, faas.WRIST["right"]]))
    # next frame, held where absent (last valid at or before t+1, else the first valid)
    idx = np.where(valid, np.arange(n), -1)
    last = np.maximum.accumulate(idx)
    nxt = np.minimum(np.arange(n) + 1, n - 1)
    src = np.where(last[nxt] >= 0, last[nxt], int(np.flatnonzero(valid)[0]))
    action = state.copy()
    action[:, faas.WRIST["right"]] = world[src][:, faas.WRIST["right"]]
    action[:, faas.JOINTS["right"]] = state[src][:, faas.JOINTS["right"]]
    cloud = rng.random((n, points, 6)).astype(np.float32)
    cloud[..., :3] = cloud[..., :3] * 0.4 + np.array([0.0, 0.0, 0.4], np.float32)
    res = np.full((n, 10), np.nan, np.float32)
    res[:, :5] = 1.0
    return {
        "observation.state": state.astype(np.float32),
        "action": action.astype(np.float32),
        "observation.faas_mask": mask,
        "observation.T_world_camera": faas.pose9d_from_matrix(T_world_cam).astype(np.float32),
        "observation.pointcloud": cloud,
        "retarget.residual_mm": res,
        "retarget.converged": np.stack([valid, np.zeros(n, bool)], axis=1),
    }


def state_image(state: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``(T, H, W, 3) uint8`` frames that show the state: a disc at the wrist's image position (a pinhole view of
    ``T_camera_wrist``'s translation) whose radius and colour follow the first two joint slots, on a fixed
    gradient. An image policy can read the state back from it, so it can learn from these frames."""
    h, w = size
    t = state[:, faas.WRIST["right"]][:, :3]
    j = state[:, faas.JOINTS["right"]][:, :2]
    z = np.maximum(t[:, 2], 0.1)
    u = (0.5 + 0.6 * t[:, 0] / z) * w
    v = (0.5 + 0.6 * t[:, 1] / z) * h
    rad = (0.12 + 0.06 * np.tanh(j[:, 0])) * min(h, w)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    base = np.stack([xx / w * 120 + 40, yy / h * 120 + 40, np.full_like(xx, 90.0)], axis=-1)
    out = np.empty((len(state), h, w, 3), np.uint8)
    for k in range(len(state)):
        inside = ((xx - u[k]) ** 2 + (yy - v[k]) ** 2) <= rad[k] ** 2
        img = base.copy()
        img[inside] = [230.0, 128 + 100 * np.tanh(j[k, 1]), 40.0]
        out[k] = np.clip(img, 0, 255).astype(np.uint8)
    return out


def write_policy_dataset(root: Path, spec, lengths=(40, 35), points: int = 64, fps: int = 30, seed: int = 0,
                         tasks=None, moving_camera: bool = True, image_size: tuple[int, int] | None = None) -> Path:
    """A finalized UniDex dataset of ``len(lengths)`` episodes for ``spec`` (right hand) at ``root``;
    ``image_size=(H, W)`` adds the video feature ``observation.images.ego`` (:func:`state_image` frames)."""
    from unidex_core.exchange.features import video_feature

    tasks = tasks or [f"Use {spec.name.capitalize()} hands to grab the mug."] * len(lengths)
    features = faas_features(pointcloud_points=points, camera_pose=True)
    if image_size is not None:
        features.append(video_feature("observation.images.ego", int(image_size[0]), int(image_size[1]), fps))
    w = DatasetWriter(root, fps=fps, features=features,
                      robot_type=spec.name, info_extra={"hands": [spec.name], "source": "tests", "sides": ["right"],
                                                        "frames": {"state": "camera", "action": "world"},
                                                        "data": "human"})
    for e, (n, task) in enumerate(zip(lengths, tasks, strict=True)):
        with w.begin_episode(f"clip{e}/{spec.name}") as rec:
            arrays = episode_arrays(spec, n, seed + e, points, moving_camera)
            if image_size is not None:
                arrays["observation.images.ego"] = state_image(arrays["observation.state"],
                                                                        (int(image_size[0]), int(image_size[1])))
            rec.add_frames(arrays)
            rec.commit(task)
    w.finalize()
    return root
