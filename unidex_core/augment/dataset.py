"""``unidex augment``: DemoGen-style spatial augmentation of a UniDex dataset (docs/augment.md).

For every input episode ``k`` and copy ``c`` (output episode ``k * K + c``) an offset ``(dx, dy)`` on the table
plane is drawn uniformly from ``--translate XMIN XMAX YMIN YMAX`` (one generator seeded by ``--seed``, draws in
output-episode order), then:

1. the clouds are segmented (:mod:`.scene`): the robot hand's own points by re-posing the stored state
   (:func:`.hand.hand_point_mask`), the table by RANSAC, the objects as the clusters above it (or the
   dataset's :data:`~.scene.OBJECT_MASK`);
2. the objects move rigidly by the offset, fixed in the table's frame, in every frame (through each frame's
   ``observation.T_world_camera``); the table and everything else keep their points bit for bit;
3. the trajectory is adapted (:mod:`.trajectory`): the wrist ramps smoothly to the offset until the contact
   frame and moves with the object from there; state and action are rewritten in their frames;
4. the old hand points are removed and the hand is re-rendered at its new pose with ``convert``'s renderer
   (:func:`.hand.render_hand`); scene points the new hand hides are dropped, hand pixels hidden by the scene
   are dropped, and the freed slots (``N`` points per frame) are filled with the farthest-point samples
   (:func:`unidex_core.pointcloud.farthest_point_sample`) of the new hand's points.

Images (video features) are copied from the source episode, **not augmented**: they still show the object and
the hand where they were; ``meta/unidex.json`` says so (``augmentation.images`` and per episode
``images_augmented: false``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from unidex_core import faas
from unidex_core.augment.hand import hand_point_mask, pose_hands, render_hand
from unidex_core.augment.scene import OBJECT_MASK, TablePlane, object_mask, table_plane
from unidex_core.augment.trajectory import (
    contact_frame,
    follows_next_frame_rule,
    next_frame_actions,
    ramp,
    shift_action,
    shift_state,
)
from unidex_core.errors import InputError
from unidex_core.exchange.features import ACTION, FAAS_MASK, POINTCLOUD, STATE

__all__ = ["AugmentOptions", "EpisodeScene", "augment_dataset", "analyse_episode", "augment_episode",
           "sample_offsets"]

CAMERA_POSE = "observation.T_world_camera"
METHOD = "demogen-translate"


@dataclass(frozen=True)
class AugmentOptions:
    dataset: str
    output: str
    translate: tuple[float, float, float, float]
    """``(xmin, xmax, ymin, ymax)`` metres along the table's X and Y axes."""
    copies: int
    seed: int = 0
    contact_threshold_m: float = 0.02
    """Contact: a fingertip (FK) within this distance of an object point."""
    table_tolerance_m: float = 0.01
    """Half-width of the table band (RANSAC inliers; points above it are object candidates)."""
    hand_tolerance_m: float = 0.004
    """Cloud points within this distance of the posed hand's surface are the hand's own points."""
    cluster_radius_m: float = 0.03
    min_cluster_points: int = 10
    render_pitch_m: float = 0.0015
    """Pixel footprint of the re-rendering camera at the hand's nearest depth."""
    occlusion_margin_m: float = 0.005
    overwrite: bool = False


def sample_offsets(translate, n_episodes: int, copies: int, seed: int) -> np.ndarray:
    """``(n_episodes * copies, 2)`` offsets ``(dx, dy)``, row ``k * copies + c`` for copy ``c`` of episode ``k``."""
    xmin, xmax, ymin, ymax = (float(v) for v in translate)
    u = np.random.default_rng(int(seed)).random((n_episodes * copies, 2))
    return np.stack([xmin + u[:, 0] * (xmax - xmin), ymin + u[:, 1] * (ymax - ymin)], axis=1)


def _check_options(o: AugmentOptions) -> None:
    t = tuple(o.translate)
    if len(t) != 4 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in t):
        raise InputError(f"--translate takes 4 finite numbers XMIN XMAX YMIN YMAX (metres), got {list(t)}")
    if t[0] > t[1]:
        raise InputError(f"--translate: XMIN {t[0]} > XMAX {t[1]}; give XMIN XMAX YMIN YMAX with XMIN <= XMAX")
    if t[2] > t[3]:
        raise InputError(f"--translate: YMIN {t[2]} > YMAX {t[3]}; give XMIN XMAX YMIN YMAX with YMIN <= YMAX")
    if isinstance(o.copies, bool) or int(o.copies) != o.copies or o.copies < 1:
        raise InputError(f"--copies must be an integer >= 1 (augmented copies per episode), got {o.copies!r}")
    for name in ("contact_threshold_m", "table_tolerance_m", "hand_tolerance_m", "cluster_radius_m",
                 "render_pitch_m"):
        v = getattr(o, name)
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"augment option {name} must be > 0, got {v}")
    if Path(o.output).resolve() == Path(o.dataset).resolve():
        raise InputError(f"--output {o.output} is the input dataset; write the augmented copies elsewhere")


def _open_input(path: str):
    from unidex_core.exchange import load_dataset

    root = Path(path)
    if not (root / "meta" / "info.json").is_file():
        raise InputError(f"--dataset {path}: not a dataset folder (no meta/info.json)")
    ds = load_dataset(root)
    info_path = root / "meta" / "info.json"
    if POINTCLOUD not in ds.features:
        raise InputError(f"{info_path}: the dataset has no '{POINTCLOUD}' feature; augmentation moves objects in "
                         f"the point clouds (convert with --points N > 0). Features: {', '.join(ds.features)}")
    for need in (STATE, ACTION, FAAS_MASK):
        if need not in ds.features:
            raise InputError(f"{info_path}: feature '{need}' is missing; not a UniDex FAAS dataset")
    if ds.unidex is None:
        raise InputError(f"--dataset {path}: no meta/unidex.json; not a UniDex dataset (its hand and frames "
                         f"are unknown)")
    if not ds.complete:
        raise InputError(f"{root / 'meta' / 'unidex.json'}: the dataset is not finalized (complete=false); resume "
                         f"its conversion first")
    frames = ds.unidex.get("frames") or {}
    if frames.get("state", "camera") != "camera":
        raise InputError(f"{root / 'meta' / 'unidex.json'}: frames.state is {frames.get('state')!r}; augmentation "
                         f"needs the state and clouds in the camera frame ('camera'): the hand is re-rendered from "
                         f"the camera centre (robot data: import it with --extrinsics FILE)")
    if frames.get("action", "world") != "world":
        raise InputError(f"{root / 'meta' / 'unidex.json'}: frames.action is {frames.get('action')!r}; "
                         f"augmentation rewrites world-frame actions ('world')")
    return ds


def _episode_hand(key: str, hands: list[str], where: str) -> str:
    if len(hands) == 1:
        return hands[0]
    last = key.rsplit("/", 1)[-1]
    if last in hands:
        return last
    raise InputError(f"{where}: episode key {key!r} does not end with one of the dataset's hands {hands}")


@dataclass
class EpisodeScene:
    """What one source episode's analysis found (``T`` frames, ``N`` points)."""

    T_world_camera: np.ndarray
    """``(T, 4, 4)``."""
    hands: dict
    """side -> :class:`~.hand.PosedHand`."""
    hand_points: np.ndarray
    """``(T, N)`` bool, the robot hand's own points."""
    objects: np.ndarray
    """``(T, N)`` bool, the task objects' points."""
    empty: np.ndarray
    """``(T,)`` bool, frames without a point (all zeros: no depth)."""
    table: TablePlane
    contact: int | None
    object_source: str
    """``"clusters"`` or the mask feature's name."""
    action_rule: str
    """``"next-frame"`` (the action is rebuilt from the new state) or ``"shifted"`` (see :mod:`.trajectory`)."""


def analyse_episode(spec, arrays: dict[str, np.ndarray], o: AugmentOptions, where: str) -> EpisodeScene:
    """Segment one episode's clouds and find its contact frame (module docstring, steps 1 and 3)."""
    state, mask = arrays[STATE], arrays[FAAS_MASK].astype(bool)
    pc = np.asarray(arrays[POINTCLOUD])
    n = len(state)
    if CAMERA_POSE in arrays:
        T_world_camera = faas.matrix_from_pose9d(arrays[CAMERA_POSE])
    else:
        T_world_camera = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    xyz = pc[..., :3].astype(np.float64)
    empty = ~np.any(xyz != 0, axis=(1, 2))
    hands = pose_hands(spec, state, mask)
    hand_pts = np.zeros(pc.shape[:2], dtype=bool)
    for t in range(n):
        if not empty[t]:
            hand_pts[t] = hand_point_mask(spec, hands, t, xyz[t], o.hand_tolerance_m)
    world = np.einsum("tij,tpj->tpi", T_world_camera[:, :3, :3], xyz) + T_world_camera[:, None, :3, 3]
    full = np.flatnonzero(~empty)
    if not len(full):
        raise InputError(f"{where}: every point cloud is empty (no depth); nothing to augment")
    fit_frames = full[np.unique(np.linspace(0, len(full) - 1, min(5, len(full))).round().astype(int))]
    fit_pts = np.concatenate([world[t][~hand_pts[t]] for t in fit_frames])
    rng = np.random.default_rng(o.seed)
    if len(fit_pts) > 20_000:
        fit_pts = fit_pts[np.sort(rng.choice(len(fit_pts), 20_000, replace=False))]
    t0 = int(full[0])
    table = table_plane(fit_pts, T_world_camera[t0][:3, 0], T_world_camera[t0][:3, 3], tolerance=o.table_tolerance_m,
                        seed=o.seed, where=where)
    objects = np.zeros_like(hand_pts)
    if OBJECT_MASK in arrays:
        objects = np.asarray(arrays[OBJECT_MASK], dtype=bool) & ~hand_pts
        objects[empty] = False
        source = OBJECT_MASK
    else:
        previous = None  # the objects' points in the last frame that showed them (None: not found yet)
        for t in full:
            objects[t] = object_mask(world[t], table, hand_pts[t], band=o.table_tolerance_m,
                                     cluster_radius=o.cluster_radius_m, min_points=o.min_cluster_points,
                                     previous=previous, hand_world=world[t][hand_pts[t]])
            if objects[t].any():
                previous = world[t][objects[t]]
        source = "clusters"
    tips = []
    tips_cam = {side: h.fingertips_camera(spec) for side, h in hands.items()}  # (T, F, 3) per side
    for t in range(n):
        per = [tips_cam[side][t] for side, h in hands.items() if h.valid[t]]
        tips.append(np.concatenate(per) @ T_world_camera[t][:3, :3].T + T_world_camera[t][:3, 3] if per
                    else np.zeros((0, 3)))
    contact = contact_frame(tips, [world[t][objects[t]] for t in range(n)], o.contact_threshold_m)
    rule = "next-frame" if follows_next_frame_rule(state, arrays[ACTION], mask, T_world_camera) else "shifted"
    return EpisodeScene(T_world_camera, hands, hand_pts, objects, empty, table, contact, source, rule)


def _composite(spec, scene_pts: np.ndarray, robot: dict, n_points: int, o: AugmentOptions,
               max_depth: float | None, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """The kept scene points (``(P, 6)``, minus those the new hand hides) + the new hand's points, ``N`` in all.

    Returns ``(cloud (N, 6) float32, kept (P,) bool over scene_pts)``.
    """
    from unidex_core.pointcloud import farthest_point_sample

    kept = np.ones(len(scene_pts), dtype=bool)
    hand = np.zeros((0, 6), np.float32)
    if robot:
        hand, view = render_hand(spec, robot, pitch=o.render_pitch_m, max_depth=max_depth)
        if view is not None and len(hand):
            rd = view.depth.ravel().astype(np.float64)
            pix, inside = view.project(scene_pts[:, :3].astype(np.float64))
            kept &= ~(inside & (rd[pix] < scene_pts[:, 2] - o.occlusion_margin_m))
            f = view.K[0, 0]
            z_med = float(np.median(hand[:, 2]))
            radius = int(np.clip(np.ceil(0.5 * spacing * f / max(z_med, 1e-3)), 0, 8))
            near = view.splat_nearest(scene_pts[kept, :3].astype(np.float64), radius)
            hpix, hin = view.project(hand[:, :3].astype(np.float64))
            visible = ~(hin & (near[hpix] < hand[:, 2] - o.occlusion_margin_m))
            hand = hand[visible]
    scene = scene_pts[kept]
    need = n_points - len(scene)
    if need <= 0:
        return scene[:n_points].astype(np.float32), kept
    if len(hand):
        fill, _ = farthest_point_sample(hand, need, start=0)
        return np.concatenate([scene, fill]).astype(np.float32), kept
    out, _ = farthest_point_sample(scene, n_points, start=0)  # no hand to add: repeat scene points, as convert pads
    return out.astype(np.float32), kept


def augment_episode(spec, arrays: dict[str, np.ndarray], scene: EpisodeScene, offset_xy, o: AugmentOptions,
                    max_depth: float | None) -> tuple[dict[str, np.ndarray], dict]:
    """One augmented copy: ``({feature: (T, ...)}, record)`` for the offset ``(dx, dy)`` (table frame, metres)."""
    from scipy.spatial import cKDTree

    state, mask, pc = arrays[STATE], arrays[FAAS_MASK].astype(bool), np.asarray(arrays[POINTCLOUD])
    n, n_points = pc.shape[:2]
    T_world_camera = scene.T_world_camera
    d_world = scene.table.offset_world(float(offset_xy[0]), float(offset_xy[1]))
    d_cam = np.einsum("tji,j->ti", T_world_camera[:, :3, :3], d_world)
    s = ramp(n, scene.contact)
    out = dict(arrays)
    out[STATE] = shift_state(state, mask, T_world_camera, s, d_world).astype(np.float32)
    if scene.action_rule == "next-frame":
        out[ACTION] = next_frame_actions(out[STATE], mask, T_world_camera).astype(np.float32)
    else:
        out[ACTION] = shift_action(arrays[ACTION], mask, s, d_world).astype(np.float32)
    bases = {side: h.T_camera_base.copy() for side, h in scene.hands.items()}
    for T in bases.values():
        T[:, :3, 3] += s[:, None] * d_cam
    clouds = np.array(pc, dtype=np.float32, copy=True)
    obj_out = np.zeros((n, n_points), dtype=bool)
    for t in range(n):
        if scene.empty[t]:
            continue
        pts = pc[t].copy()
        pts[scene.objects[t], :3] += d_cam[t].astype(np.float32)
        keep = ~scene.hand_points[t]
        scene_pts = pts[keep]
        if len(scene_pts) >= 2:
            spacing = float(np.median(cKDTree(scene_pts[:, :3]).query(scene_pts[:, :3], k=2)[0][:, 1]))
        else:
            spacing = 0.0
        robot = {side: {"q": h.q[t], "T_camera_base": bases[side][t]} for side, h in scene.hands.items()
                 if h.valid[t]}
        cloud, kept = _composite(spec, scene_pts, robot, n_points, o, max_depth, spacing)
        clouds[t] = cloud
        obj_kept = scene.objects[t][keep][kept]
        m = min(len(obj_kept), n_points)
        obj_out[t, :m] = obj_kept[:m]
    out[POINTCLOUD] = clouds
    if OBJECT_MASK in out:
        out[OBJECT_MASK] = obj_out
    record = {"offset_m": [float(offset_xy[0]), float(offset_xy[1])], "offset_world_m": d_world.round(9).tolist(),
              "contact_frame": scene.contact, "action": scene.action_rule}
    return out, record


def augment_dataset(o: AugmentOptions, progress: Callable[[dict], None] | None = None) -> dict:
    """Write the augmented dataset; returns a summary (episodes, frames, per-episode records, seconds)."""
    from unidex_core.exchange import DatasetWriter
    from unidex_core.exchange.features import DEFAULT_KEYS
    from unidex_core.exchange.layout import RESERVED_UNIDEX_KEYS
    from unidex_core.registry import get_registry

    t_start = time.perf_counter()
    _check_options(o)
    ds = _open_input(o.dataset)
    reg = get_registry()
    hands = list(ds.unidex.get("hands") or ([ds.info["robot_type"]] if ds.info.get("robot_type") else []))
    if not hands:
        raise InputError(f"{Path(o.dataset) / 'meta' / 'unidex.json'}: no 'hands' entry; the robot hand is unknown")
    specs = {h: reg.hands.get(h) for h in hands}
    keys = {i: k for k, i in ds.keys.items()}
    n_src = ds.num_episodes
    if n_src == 0:
        raise InputError(f"--dataset {o.dataset}: the dataset has no episodes")
    copies = int(o.copies)
    offsets = sample_offsets(o.translate, n_src, copies, o.seed)
    features = {k: v for k, v in ds.info["features"].items() if k not in DEFAULT_KEYS}
    videos = list(ds.video_keys)
    max_depth = (ds.unidex.get("pointcloud") or {}).get("max_depth")
    images_note = None if not videos else {
        "augmented": False, "features": videos,
        "note": "copied from the source episode (decoded and re-encoded): they show the objects and the hand "
                "at their original positions; only the point clouds, state and action are augmented"}
    augmentation = {
        "method": METHOD,
        "source_dataset": str(Path(o.dataset).resolve()),
        "source_episodes": n_src,
        "copies": copies,
        "seed": int(o.seed),
        "translate_m": [float(v) for v in o.translate],
        "offset_frame": "table: X = the first frame's camera x-axis projected onto the table plane (RANSAC), "
                        "Z = the plane normal toward the camera, Y = Z x X",
        "contact": {"threshold_m": o.contact_threshold_m,
                    "rule": "first frame where a fingertip (forward kinematics of the state) is within the "
                            "threshold of an object point"},
        "trajectory": "wrist translation + s(t) d, s = smoothstep(t / contact) before contact, 1 from contact on; "
                      "joints and wrist rotations unchanged",
        "segmentation": {"table_tolerance_m": o.table_tolerance_m, "hand_tolerance_m": o.hand_tolerance_m,
                         "cluster_radius_m": o.cluster_radius_m, "min_cluster_points": o.min_cluster_points},
        "hand_render": "render_depth + backproject (convert's renderer), virtual pinhole at the camera centre",
        "images": images_note,
        "episodes": [],
    }
    extra = {k: v for k, v in ds.unidex.items() if k not in RESERVED_UNIDEX_KEYS}
    extra["augmentation"] = augmentation
    writer = DatasetWriter(o.output, fps=ds.fps, features=features, robot_type=ds.info.get("robot_type"),
                           info_extra=extra, overwrite=o.overwrite)
    frames_total = 0
    try:
        for k in range(n_src):
            src_key = keys.get(k, f"episode{k:06d}")
            where = f"{o.dataset} episode {k} ({src_key})"
            spec = specs[_episode_hand(src_key, hands, where)]
            arrays = ds.episode(k)
            arrays = {n: a for n, a in arrays.items() if n in features}
            for v in videos:
                arrays[v] = ds.episode_video(k, v)
            scene = analyse_episode(spec, arrays, o, where)
            task = ds.episode_task(k)
            for c in range(copies):
                out, rec = augment_episode(spec, arrays, scene, offsets[k * copies + c], o, max_depth)
                key = f"{src_key}/aug{c:03d}"
                with writer.begin_episode(key) as ep:
                    ep.add_frames(out)
                    index = ep.commit(task)
                rec = {"episode_index": index, "key": key, "source_episode": k, "source_key": src_key, "copy": c,
                       **rec, "object_points": scene.object_source, "table": scene.table.to_json(),
                       "images_augmented": False if videos else None}
                augmentation["episodes"].append(rec)
                frames_total += len(out[STATE])
            if progress is not None:
                progress({"done": k + 1, "total": n_src, "episode": src_key, "contact_frame": scene.contact})
        writer.info_extra["augmentation"] = augmentation  # with the per-episode records, written by finalize()
        writer.finalize()
    finally:
        writer.close()
    return {"output": str(o.output), "episodes": n_src * copies, "frames": frames_total,
            "source_episodes": n_src, "copies": copies, "seconds": time.perf_counter() - t_start,
            "records": augmentation["episodes"]}
