"""Point-cloud benchmark (issue 6): per-step cost of the visual alignment at 640x480, and FPS backends.

One synthetic egocentric frame: a tilted table at 0.55-0.95 m with two boxes on it, a human hand
(21 keypoints, open, ~0.4 m from the camera), and a robot hand rendered where the human hand is
(the first installed of shadow / allegro / the template's example hand, posed half-closed; a
latitude-longitude sphere of 5,120 triangles when no hand geometry loads). Steps, each timed
alone (median of ``--repeats`` runs):

* ``mask``: :func:`hand_mask_from_keypoints` (20 capsules + palm, dilate 6 px), with and without
  the depth gate;
* ``render``: :func:`render_depth` of the robot hand mesh;
* ``merge``, ``backproject`` (1.15 m cut), ``transform+crop``;
* ``fps``: 10,000 points from the full-resolution cloud (and from stride 2) for every FPS backend
  that loads, with its ratio to the numpy baseline measured in the same run;
* ``scene_point_cloud``: the whole chain with the ``auto`` backend.

Usage::

    python benchmarks/pointcloud.py            # full: includes the ~5-10 s numpy/open3d FPS runs
    python benchmarks/pointcloud.py --quick    # fewer repeats; FPS baselines on the stride-2 cloud only
    python benchmarks/pointcloud.py --json out.json
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

REPO = Path(__file__).resolve().parents[1]
W, H = 640, 480
K = np.array([[600.0, 0.0, 319.5], [0.0, 600.0, 239.5], [0.0, 0.0, 1.0]])


Result = TypeVar("Result")


def timed(fn: Callable[[], Result], repeats: int) -> tuple[float, Result]:
    """Median wall time in ms over ``repeats`` calls (at least one), and the last result."""
    times: list[float] = []
    for _ in range(max(1, repeats)):
        t = time.perf_counter()
        out = fn()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times), out


def scene():
    """Depth (H, W) float32 metres and RGB (H, W, 3) uint8 of a table with two boxes."""
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    n, d0 = np.array([0.0, -0.6, 0.8]), 0.55  # table plane n . p = d0, tilted towards the camera
    depth = d0 / (rays @ n)
    rng = np.random.default_rng(0)
    rgb = np.empty((H, W, 3), np.uint8)
    rgb[:] = (150, 120, 90)
    for (u0, v0, w, h, z) in ((120, 220, 90, 80, 0.62), (430, 260, 110, 70, 0.66)):
        depth[v0:v0 + h, u0:u0 + w] = z
        rgb[v0:v0 + h, u0:u0 + w] = rng.integers(0, 255, 3)
    depth += rng.normal(0, 0.001, depth.shape)
    depth[depth > 3] = 0
    return depth.astype(np.float32), rgb


def human_keypoints(wrist=(0.02, 0.10, 0.42)):
    w = np.asarray(wrist)
    kp = np.zeros((21, 3))
    kp[0] = w
    for f, x in enumerate((-0.03, -0.01, 0.01, 0.03)):
        for j in range(4):
            kp[5 + 4 * f + j] = w + (x, -0.08 - 0.025 * j, 0.01 * j)
    for j in range(4):
        kp[1 + j] = w + (-0.03 - 0.02 * j, -0.02 - 0.015 * j, 0.005 * j)
    return kp


def robot_mesh(wrist):
    """(name, vertices (V, 3) camera frame, faces (F, 3)) of a posed robot hand at ``wrist``."""
    try:
        from unidex_core.geometry import make_transform, rotation_from_rpy
        from unidex_core.kinematics.meshes import posed_vertices
        from unidex_core.kinematics.numpy_fk import link_poses_numpy
        from unidex_core.pictures import preview_configurations
        from unidex_core.registry import build_registry

        reg = build_registry(discover=True)
        names = [n for n in ("shadow", "allegro") if n in reg.hands.names()]
        if names:
            spec = reg.hands.get(names[0])
        else:
            from unidex_core.specs import load_hand_spec

            spec = load_hand_spec(REPO / "plugins/unidex-hands-example/src/unidex_hands_example/hand.toml")
        info = spec.urdf_info("right")
        _, q = preview_configurations(spec, "right")
        poses = link_poses_numpy(info, dict(zip(info.actuated_joints, q[:, None], strict=True)), 1)
        T = make_transform(rotation_from_rpy([np.pi / 2, 0.0, 0.0]), wrist)
        verts, faces = posed_vertices(spec, "right", {k: T @ v for k, v in poses.items()})
        return spec.name, verts[0], faces
    except Exception as err:  # no hand geometry here: a sphere of comparable size and triangle count
        print(f"(no hand mesh: {type(err).__name__}: {err}; using a sphere)", file=sys.stderr)
        th = np.linspace(0, np.pi, 42)[1:-1]
        ph = np.linspace(0, 2 * np.pi, 64, endpoint=False)
        ring = np.stack([np.outer(np.sin(th), np.cos(ph)), np.outer(np.sin(th), np.sin(ph)),
                         np.repeat(np.cos(th)[:, None], 64, 1)], -1).reshape(-1, 3)
        verts = np.concatenate([[[0, 0, 1]], ring, [[0, 0, -1]]]) * 0.06 + wrist
        tris: list[list[int]] = []
        last, n = len(verts) - 1, 64
        for j in range(n):
            k = (j + 1) % n
            tris += [[0, 1 + j, 1 + k], [last, 1 + 39 * n + k, 1 + 39 * n + j]]
            for i in range(39):
                a, b = 1 + i * n, 1 + (i + 1) * n
                tris += [[a + j, b + j, b + k], [a + j, b + k, a + k]]
        return "sphere", verts, np.array(tris)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="3 repeats; FPS baselines on the stride-2 cloud only")
    ap.add_argument("--repeats", type=int, default=None, help="timing repeats per step (default 15, quick 3)")
    ap.add_argument("--points", type=int, default=10_000)
    ap.add_argument("--json", type=Path, default=None, help="also write the figures as JSON")
    args = ap.parse_args(argv)
    reps = args.repeats or (3 if args.quick else 15)

    from unidex_core.geometry import make_transform
    from unidex_core.pointcloud import (
        available_fps_backends,
        backproject,
        crop_box,
        farthest_point_indices,
        hand_mask_from_keypoints,
        merge_depth,
        render_depth,
        scene_point_cloud,
        transform,
    )

    depth, rgb = scene()
    kp = human_keypoints()
    name, V, F = robot_mesh(kp[0])
    res: dict = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                             "loadavg_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None},
                 "image": [W, H], "robot_mesh": {"name": name, "faces": int(len(F))}, "ms": {}}
    ms = res["ms"]
    ms["mask"], mask = timed(lambda: hand_mask_from_keypoints(kp, K, (W, H)), reps)
    ms["mask+depth_gate"], _ = timed(lambda: hand_mask_from_keypoints(kp, K, (W, H), scene_depth=depth), reps)
    ms["render"], robot = timed(lambda: render_depth(V, F, K, (W, H)), reps)
    ms["merge"], (md, mrgb) = timed(lambda: merge_depth(depth, rgb, mask, robot), reps)
    ms["backproject"], pts = timed(lambda: backproject(md, mrgb, K), reps)
    T = make_transform(None, [0.0, 0.0, 0.0])
    ms["transform+crop"], cropped = timed(
        lambda: crop_box(transform(pts, T), [-1.0, -1.0, 0.0], [1.0, 1.0, 1.15]), reps)
    pts2 = backproject(md, mrgb, K, stride=2)
    res["pixels"] = {"mask": int(mask.sum()), "robot": int(np.isfinite(robot).sum()),
                     "points": int(len(pts)), "points_stride2": int(len(pts2))}

    fps: dict = {}
    backends = available_fps_backends()
    for label, cloud in (("full", pts), ("stride2", pts2)):
        row: dict[str, float] = {}
        for b in backends:
            if args.quick and label == "full" and b != "fpsample":
                continue
            run = functools.partial(farthest_point_indices, cloud, args.points, backend=b)
            row[b] = timed(run, 1 if b != "fpsample" else reps)[0]
        if "numpy" in row:
            fps[label] = {b: {"ms": t, "speedup_vs_numpy": row["numpy"] / t} for b, t in row.items()}
        else:
            fps[label] = {b: {"ms": t} for b, t in row.items()}
    res["fps"] = fps
    ms["scene_point_cloud(auto)"], _ = timed(
        lambda: scene_point_cloud(depth, rgb, K, human_mask=mask, robot_meshes=[(V, F)], n_points=args.points),
        max(1, reps // 3))
    ms["scene_point_cloud(auto, stride 2)"], _ = timed(
        lambda: scene_point_cloud(depth, rgb, K, human_mask=mask, robot_meshes=[(V, F)], n_points=args.points,
                                  stride=2), max(1, reps // 3))

    m = res["machine"]
    print(f"point-cloud benchmark: {W}x{H}, python {m['python']}, {m['cpus']} cpus, load {m['loadavg_1min']}")
    px = res["pixels"]
    print(f"robot mesh: {name} ({len(F)} triangles, {px['robot']} px); human mask "
          f"{px['mask']} px; cloud {px['points']} points ({px['points_stride2']} at stride 2)")
    print(f"{'step':36s} {'ms':>10s}")
    for k, t in ms.items():
        print(f"{k:36s} {t:10.1f}")
    print(f"\nFPS -> {args.points} points")
    for label, by_backend in fps.items():
        n = res["pixels"]["points" if label == "full" else "points_stride2"]
        for b, r in by_backend.items():
            ratio = f"  x{r['speedup_vs_numpy']:.1f} vs numpy" if "speedup_vs_numpy" in r else ""
            print(f"  {label:8s} ({n:6d} pts) {b:9s} {r['ms']:10.1f} ms{ratio}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
