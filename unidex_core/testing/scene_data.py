"""Small reach-and-grasp scenes with real point clouds, for augmentation tests (``unidex augment``).

A camera (OpenCV, moving a little per frame) looks down at a table (world z = 0) with an axis-aligned box.
One registered hand's right side comes down on the box from above, palm down (canonical wrist: X into the palm =
world -z, Z along the fingers = world +x), stops with its lowest fingertip ``gap`` metres above the box's top,
then lifts together with the box. Each frame's cloud is made the way ``convert`` makes it: the table and
box ray-cast into a depth image (:func:`unidex_core.synthetic._raycast_scene`), the posed robot hand rendered
and z-merged (:func:`unidex_core.pointcloud.align_frame`), back-projected, cropped to a world box around the
workspace and farthest-point sampled (:func:`unidex_core.pointcloud.points_from_aligned`), stored in the camera
frame. State, action and camera pose follow docs/dataset.md. The returned truth (box centre per frame, box size,
camera poses, the planned contact) lets a test check the augmentation against the geometry, not against itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from unidex_core import faas
from unidex_core.exchange import DatasetWriter, FeatureSpec, faas_features
from unidex_core.geometry import invert_transform

__all__ = ["SceneTruth", "scene_episode", "write_scene_dataset", "BOX_SIZE", "IMAGE_KEY", "WORLD_CROP"]

IMAGE_KEY = "observation.images.ego"

BOX_SIZE = np.array([0.06, 0.06, 0.08])
WORLD_CROP = (np.array([-0.2, 0.05, -0.01]), np.array([0.35, 0.5, 0.4]))
"""The cloud's crop box in the world frame (lo, hi), metres: the table around the box, the hand's path."""


@dataclass
class SceneTruth:
    """The geometry an episode was made from (``T`` frames)."""

    box_centre: np.ndarray  # (T, 3) world
    box_size: np.ndarray  # (3,)
    T_world_camera: np.ndarray  # (T, 4, 4)
    T_world_wrist: np.ndarray  # (T, 4, 4) canonical wrist
    q: np.ndarray  # (n,) joints (constant)
    approach_frames: int  # frames 0 .. approach_frames - 1 move toward the box; the hand then holds still, lifts
    forearm_points: int = 0  # the last forearm_points points of every cloud are the forearm (0: none)


def _smooth(u):
    u = np.clip(u, 0.0, 1.0)
    return 3 * u ** 2 - 2 * u ** 3


def scene_episode(spec, frames: int = 12, points: int = 1536, size: tuple[int, int] = (160, 120), seed: int = 0,
                  gap: float = 0.0, moving_camera: bool = True, object_mask: str | None = None, images: int = 0,
                  forearm: int = 0):
    """``({feature: (T, ...)}, SceneTruth)`` of one episode of ``spec``'s right hand.

    ``object_mask``: ``None`` (no mask feature), ``"box"`` (True on the box's points) or ``"top"`` (only the
    box points above its centre: a mask that is not the geometric segmentation). ``images = S > 0`` adds the
    aligned colour frame as ``observation.images.ego`` ``(S, S, 3) uint8``. ``forearm = M > 0`` replaces the last
    ``M`` points of every cloud (the last farthest-point picks) by points on a forearm: a 2.5 cm cylinder from 3 to
    25 cm from the wrist toward the viewer (world -y), hovering with the hand (what a human's arm or a robot's
    arm leaves in a cloud).
    """
    from unidex_core.kinematics.mimic import MimicMap
    from unidex_core.kinematics.numpy_fk import link_poses_numpy
    from unidex_core.pipeline.alignment import robot_meshes_in_camera
    from unidex_core.pipeline.episode import wrist_link_in_base
    from unidex_core.pointcloud import align_frame, points_from_aligned, transform
    from unidex_core.synthetic import _raycast_scene, look_at

    rng = np.random.default_rng(seed)
    w, h = size
    f = 0.9 * w
    K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]])
    info = spec.urdf_info("right")
    names = list(info.actuated_joints)
    lim = info.limits()
    q = np.array([lim[j][0] + 0.25 * (lim[j][1] - lim[j][0]) for j in names])
    q = MimicMap.from_urdf_info(info).enforce(q)  # mimic joints follow their masters
    box0 = np.array([rng.uniform(-0.02, 0.02), 0.25 + rng.uniform(-0.02, 0.02), BOX_SIZE[2] / 2])
    R = np.stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]], axis=1)  # canonical wrist X, Y, Z: palm down, fingers +x
    T_base_wrist = wrist_link_in_base(spec, "right")
    poses = link_poses_numpy(info, {n: q[k:k + 1] for k, n in enumerate(names)}, 1)
    tips_base = np.stack([poses[lk][0, :3, 3] for lk in spec.side("right").fingertip_links])
    T_wrist_base = invert_transform(T_base_wrist)
    tips_wrist = tips_base @ T_wrist_base[:3, :3].T + T_wrist_base[:3, 3]  # fingertips in the wrist frame
    rel = tips_wrist @ R.T  # world offsets of the fingertips from the wrist
    goal = np.array([box0[0] - rel[:, 0].mean(), box0[1] - rel[:, 1].mean(),
                     box0[2] + BOX_SIZE[2] / 2 + gap - rel[:, 2].min()])
    start = goal + np.array([-0.12, -0.08, 0.10])
    approach = max(2, int(round(0.6 * frames)))
    arrays: dict[str, list[np.ndarray]] = {k: [] for k in ("pc", "mask_obj", "img")}
    T_world_wrists, box_c, T_world_cameras = [], [], []
    for t in range(frames):
        lift = 0.006 * max(0, t - approach + 1)
        pos = start + (goal - start) * _smooth(t / (approach - 1)) + np.array([0, 0, lift])
        c = box0 + np.array([0, 0, lift])
        a = t / max(1, frames - 1)
        eye = np.array([0.05, -0.2, 0.5]) + (0.02 * np.array([np.sin(2 * a), 0.3 * a, -0.5 * a]) if moving_camera
                                             else 0.0)
        T_world_camera = look_at(eye, [0.0, 0.25, 0.0])
        T_world_wrist = np.eye(4)
        T_world_wrist[:3, :3], T_world_wrist[:3, 3] = R, pos
        T_camera_base = invert_transform(T_world_camera) @ T_world_wrist @ T_wrist_base
        depth, colour = _raycast_scene(K, T_world_camera, size, c, BOX_SIZE)
        depth = np.where(np.isfinite(depth), depth, 0.0).astype(np.float32)
        rgb = np.clip(colour * 255, 0, 255).astype(np.uint8)
        aligned = align_frame(depth, rgb, K, robot_meshes=robot_meshes_in_camera(
            spec, {"right": {"q": q, "T_camera_base": T_camera_base}}))
        world = points_from_aligned(aligned, K, T_out_camera=T_world_camera, box=WORLD_CROP, n_points=points, start=0)
        lo, hi = c - BOX_SIZE / 2 - 1e-4, c + BOX_SIZE / 2 + 1e-4
        in_box = ((world[:, :3] >= lo) & (world[:, :3] <= hi)).all(axis=1)
        if object_mask == "top":
            in_box &= world[:, 2] > c[2]
        if forearm:
            u = np.random.default_rng(1000 + t).random((forearm, 2))
            axis = np.array([0.0, 1.0, 0.0])  # the arm comes from the viewer's side (world -y) to the wrist
            e1, e2 = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
            ang = 2 * np.pi * u[:, 1]
            arm = (pos - (0.03 + 0.22 * u[:, :1]) * axis
                   + 0.025 * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2))
            world[-forearm:, :3] = arm
            world[-forearm:, 3:] = np.array([0.85, 0.65, 0.55])
        arrays["pc"].append(transform(world, invert_transform(T_world_camera)).astype(np.float32))
        arrays["mask_obj"].append(in_box)
        if images:
            from unidex_core.pointcloud import aligned_image

            arrays["img"].append(aligned_image(aligned, K, images))
        T_world_wrists.append(T_world_wrist)
        box_c.append(c)
        T_world_cameras.append(T_world_camera)
    T_world_camera = np.stack(T_world_cameras)
    T_world_wrist = np.stack(T_world_wrists)
    T_camera_world = invert_transform(T_world_camera)
    vec, mask = faas.encode(spec, {"right": np.tile(q, (frames, 1))}, {"right": T_camera_world @ T_world_wrist})
    nxt = np.minimum(np.arange(frames) + 1, frames - 1)
    action = vec[nxt].copy()
    action[:, faas.WRIST["right"]] = faas.pose9d_from_matrix(T_world_wrist[nxt])
    res = np.full((frames, 10), np.nan, np.float32)
    res[:, :5] = 1.0
    out = {
        "observation.state": vec.astype(np.float32),
        "action": action.astype(np.float32),
        "observation.faas_mask": mask,
        "observation.T_world_camera": faas.pose9d_from_matrix(T_world_camera).astype(np.float32),
        "observation.pointcloud": np.stack(arrays["pc"]),
        "retarget.residual_mm": res,
        "retarget.converged": np.stack([np.ones(frames, bool), np.zeros(frames, bool)], axis=1),
    }
    if images:
        out[IMAGE_KEY] = np.stack(arrays["img"])
    if object_mask is not None:
        from unidex_core.augment.scene import OBJECT_MASK

        out[OBJECT_MASK] = np.stack(arrays["mask_obj"])
    return out, SceneTruth(np.stack(box_c), BOX_SIZE.copy(), T_world_camera, T_world_wrist, q, approach, int(forearm))


def write_scene_dataset(root: Path, spec, episodes: int = 2, frames: int = 12, points: int = 1536, fps: int = 10,
                        seed: int = 0, object_mask: str | None = None, moving_camera: bool = True,
                        pointcloud: bool = True, images: int = 0,
                        info_extra: dict | None = None, forearm: int = 0) -> tuple[Path, list[SceneTruth]]:
    """A finalized UniDex dataset of ``episodes`` scenes (``pointcloud=False``: the same without clouds;
    ``images = S``: with a video feature of ``S x S`` frames; ``info_extra``: entries of ``meta/unidex.json``
    to replace)."""
    from unidex_core.exchange import video_feature

    feats = faas_features(pointcloud_points=points if pointcloud else None, camera_pose=True)
    if images:
        feats.append(video_feature(IMAGE_KEY, images, images, fps))
    if object_mask is not None and pointcloud:
        from unidex_core.augment.scene import OBJECT_MASK

        feats.append(FeatureSpec(OBJECT_MASK, "bool", (points,)))
    w = DatasetWriter(root, fps=fps, features=feats, robot_type=spec.name,
                      info_extra={"hands": [spec.name], "sides": ["right"], "source": "tests",
                                  "frames": {"state": "camera", "action": "world",
                                             "camera_pose": "observation.T_world_camera"},
                                  "pointcloud": {"points": points, "max_depth": 1.15, "frame": "camera"},
                                  "data": "human", **(info_extra or {})})
    truths = []
    for e in range(episodes):
        arrays, truth = scene_episode(spec, frames, points, seed=seed + e, object_mask=object_mask,
                                      moving_camera=moving_camera, images=images, forearm=forearm)
        if not pointcloud:
            arrays.pop("observation.pointcloud")
        with w.begin_episode(f"scene{e}/{spec.name}") as rec:
            rec.add_frames(arrays)
            rec.commit(f"Use {spec.name.capitalize()} hands to pick up the box.")
        truths.append(truth)
    w.finalize()
    return root, truths
