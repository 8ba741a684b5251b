"""Tiny UniDex-Cap sessions built from known world joints, for tests and the demo.

:func:`write_cap_session` renders a head-mounted (or fixed) RealSense looking at one or two hands above a
table: the hands are the capsules of :data:`unidex_sources.unidex_cap.fit.HAND_CAPSULES` around 25 Vision
Pro joints, ray-cast exactly into a depth image (0.25 mm units, optional noise and flying-pixel
outliers) and a JPEG colour image. The Vision Pro stream (90 Hz, in one of the three formats) is
written from the same world joints through a known ``T_RS_VP``; RealSense frames (30 fps) are stamped a
few milliseconds after a Vision Pro sample, and around one frame the Vision Pro samples are removed, so
that frame has no sample within the default ``max_skew`` and must be dropped. The returned
:class:`CapFixture` holds the truth a correct reader has to produce.

:func:`write_synthetic` stores a :class:`unidex_core.synthetic.SyntheticRecording` as a session
(``SourceSpec.synthetic``, for ``unidex demo --source unidex-cap``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from unidex_core.geometry import invert_transform, make_transform, rotation_from_rpy, transform_from_xyz_rpy

__all__ = ["CapFixture", "write_cap_session", "write_synthetic", "vp_joints_from_keypoints", "render_hand_depth",
           "TRUE_T_RS_VP", "SIZE", "VP_RATE", "RS_RATE"]

SIZE = (160, 120)
VP_RATE = 90.0
RS_RATE = 30.0
RS_LAG_S = 0.003
"""RealSense stamps lag the matching Vision Pro sample by 3 ms."""
TRUE_T_RS_VP = transform_from_xyz_rpy([0.03, -0.09, 0.06], [-1.45, 0.06, 0.12])
"""The rig calibration the fixtures are generated with (RealSense a little below and in front of the head)."""
METACARPAL_FRACTION = 0.3
"""Where the Vision Pro metacarpal joint sits between the wrist and the knuckle."""


def vp_joints_from_keypoints(kp21, T_world_hand) -> np.ndarray:
    """``(21, 3)`` unified keypoints + the wrist pose -> ``(27, 4, 4)`` world joint poses of the Vision Pro layout.

    Metacarpal joints are put at 30% from the wrist to each knuckle; forearm joints at the wrist and 25 cm
    back along the wrist's first axis; each joint's x axis points along its bone toward the tip.
    """
    from unidex_sources.unidex_cap.vision_pro import UNIFIED_FROM_VP

    kp = np.asarray(kp21, dtype=np.float64)
    W = np.asarray(T_world_hand, dtype=np.float64)
    pos = np.zeros((27, 3))
    for u, v in enumerate(UNIFIED_FROM_VP):
        pos[v] = kp[u]
    for base, knuckle in ((5, 6), (10, 11), (15, 16), (20, 21)):
        pos[base] = pos[0] + METACARPAL_FRACTION * (pos[knuckle] - pos[0])
    pos[25] = pos[0]
    pos[26] = pos[0] - 0.25 * W[:3, 0]
    child: dict[int, int | None] = {0: None, 25: None, 26: None}
    for j in range(1, 25):
        child[j] = j + 1 if j not in (4, 9, 14, 19, 24) else None
    out = np.repeat(W[None], 27, axis=0)
    for j in range(1, 25):
        c = child[j]
        x = pos[c] - pos[j] if c is not None else pos[j] - pos[j - 1]
        x = x / max(np.linalg.norm(x), 1e-12)
        z = W[:3, 2] - np.dot(W[:3, 2], x) * x
        if np.linalg.norm(z) < 1e-6:
            z = np.cross(x, [1.0, 0.0, 0.0]) if abs(x[0]) < 0.9 else np.cross(x, [0.0, 1.0, 0.0])
        z /= np.linalg.norm(z)
        out[j] = make_transform(np.stack([x, np.cross(z, x), z], axis=1), pos[j])
    out[0] = W.copy()
    out[0][:3, 3] = pos[0]
    out[25][:3, 3], out[26][:3, 3] = pos[25], pos[26]
    return out


def _ray_capsules(dirs, A, B, r) -> np.ndarray:
    """Distance along unit rays ``dirs (P, 3)`` from the origin to the first hit of any capsule (inf if none)."""
    best = np.full(len(dirs), np.inf)
    for a, b, rad in zip(A, B, r, strict=True):
        ba = b - a
        oa = -a
        baba = ba @ ba
        bard = dirs @ ba
        baoa = ba @ oa
        rdoa = dirs @ oa
        oaoa = oa @ oa
        qa = baba - bard ** 2
        qb = baba * rdoa - baoa * bard
        qc = baba * oaoa - baoa ** 2 - rad ** 2 * baba
        h = qb ** 2 - qa * qc
        t: np.ndarray = np.full(len(dirs), np.inf)
        with np.errstate(invalid="ignore", divide="ignore"):
            tc = (-qb - np.sqrt(h)) / qa
            y = baoa + tc * bard
            body = (h >= 0) & (qa > 1e-12) & (y > 0) & (y < baba) & (tc > 0)
            t[body] = tc[body]
            for centre in (a, b):  # the two end spheres
                oc = -centre
                sb = dirs @ oc
                sc = oc @ oc - rad ** 2
                sh = sb ** 2 - sc
                ts = -sb - np.sqrt(np.where(sh >= 0, sh, np.nan))
                hit = (sh >= 0) & (ts > 0)
                t = np.where(hit & (ts < t), ts, t)
        best = np.minimum(best, t)
    return best


def render_hand_depth(K, size, T_camera_world, hands_joints, table_z: float | None = 0.0):
    """Exact depth ``(H, W)`` metres (inf = empty) and a hand mask of capsule hands (+ a table plane ``z = table_z``).

    ``hands_joints``: list of ``(25 or 27, 4, 4)`` world joint poses.
    """
    from unidex_core.geometry import transform_points
    from unidex_sources.unidex_cap.fit import capsules

    w, h = size
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1).reshape(-1, 3)
    norm = np.linalg.norm(rays, axis=1)
    dirs = rays / norm[:, None]
    J = np.stack([transform_points(T_camera_world, np.asarray(j)[:25, :3, 3][None])[0] for j in hands_joints]) \
        if hands_joints else np.zeros((0, 25, 3))
    A, B, r = capsules(J) if len(J) else (np.zeros((0, 3)),) * 2 + (np.zeros(0),)
    t_hand = _ray_capsules(dirs, A, B, r)
    z_hand = t_hand / norm
    z = z_hand.copy()
    if table_z is not None:
        T_world_camera = invert_transform(T_camera_world)
        d_world = dirs @ T_world_camera[:3, :3].T
        o = T_world_camera[:3, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            tt = (table_z - o[2]) / d_world[:, 2]
        z_table = np.where(tt > 0, tt / norm, np.inf)
        z = np.minimum(z, z_table)
    mask = np.isfinite(z_hand) & (z_hand <= z)
    return z.reshape(h, w), mask.reshape(h, w)


@dataclass
class CapFixture:
    root: Path
    """The session folder."""
    vp_file: Path
    T_RS_VP: np.ndarray
    mount: str
    K: np.ndarray
    size: tuple[int, int]
    rs_stems: list[str]
    rs_times: np.ndarray
    vp_times: np.ndarray
    head: np.ndarray
    """``(M, 4, 4)`` avp_stream head poses of the Vision Pro samples."""
    joints: dict[str, np.ndarray] = field(default_factory=dict)
    """side -> ``(M, 27, 4, 4)`` world joint poses (NaN where the hand is absent)."""
    rs_vp_sample: dict[str, int] = field(default_factory=dict)
    """RealSense stem -> the Vision Pro sample it was rendered from."""
    skewed_stem: str | None = None
    T_world_RS: dict[str, np.ndarray] = field(default_factory=dict)
    """RealSense stem -> camera pose in the avp world."""

    def keypoints(self, side: str, sample: int) -> np.ndarray:
        from unidex_sources.unidex_cap.vision_pro import keypoints_from_joints

        return keypoints_from_joints(self.joints[side][sample])


def _hand_pose(side: str, a: float, centre) -> np.ndarray:
    """Hand frame of :func:`unidex_core.synthetic.human_hand_keypoints` (x along the fingers, z out of the back)."""
    sgn = 1.0 if side == "right" else -1.0
    pos = np.asarray(centre, float) + np.array([0.07 * sgn + 0.02 * np.sin(2 * a), 0.03 * a, 0.12 + 0.02 * a])
    R = rotation_from_rpy([sgn * (2.6 + 0.3 * a), 0.25 * np.sin(3 * a), np.pi / 2 + sgn * 0.3 - 0.2 * a])
    return make_transform(R, pos)


def write_cap_session(root: str | Path, vp_format: str = "pickle", frames: int = 8, size: tuple[int, int] = SIZE,
                      mount: str = "head", sides: tuple[str, ...] = ("right", "left"), skewed: bool = True,
                      T_RS_VP=None, write_calibration: bool = True, with_arm: bool = False,
                      depth_noise_m: float = 0.0005, outlier_fraction: float = 0.01, epoch: float = 0.0,
                      rs_clock_shift: float = 0.0, missing_left_at: int | None = 1, seed: int = 0,
                      language: str | None = "pick up the red box") -> CapFixture:
    """Write one capture session; see the module doc.

    Args:
        vp_format: ``"pickle"`` (list of avp_stream dicts), ``"pickle-stacked"``, ``"npz"`` or ``"jsonl"``.
        mount: ``"head"`` (RealSense on the headset: it moves with the head) or ``"world"`` (fixed camera).
        skewed: remove the Vision Pro samples around RealSense frame 3 (that frame must be dropped).
        epoch: added to every RealSense timestamp and to the jsonl ``systemTime`` (unix-time clocks).
        rs_clock_shift: added to the RealSense timestamps only (a constant clock offset to undo).
        missing_left_at: a Vision Pro sample index range start where the left hand is not tracked (the
            RealSense frame rendered from it has no left hand), or ``None``.
    """
    from unidex_core.sources import intrinsics_matrix
    from unidex_core.synthetic import human_hand_keypoints, look_at
    from unidex_sources.unidex_cap.calibration import CapCalibration, save_cap_calibration
    from unidex_sources.unidex_cap.realsense import SessionWriter
    from unidex_sources.unidex_cap.vision_pro import (
        make_sample,
        write_streamer_recording,
        write_tracking_jsonl,
    )

    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    T_RS_VP = TRUE_T_RS_VP if T_RS_VP is None else np.asarray(T_RS_VP, float)
    w, h = size
    f = 0.9 * w
    K = intrinsics_matrix(f, f, (w - 1) / 2, (h - 1) / 2)
    per_rs = int(round(VP_RATE / RS_RATE))
    m = frames * per_rs + per_rs
    vp_t = np.arange(m) / VP_RATE
    table = np.array([0.0, 0.25, 0.0])
    head = np.zeros((m, 4, 4))
    joints = {s: np.full((m, 27, 4, 4), np.nan) for s in ("left", "right")}
    T_world_RS = np.zeros((m, 4, 4))
    for j, t in enumerate(vp_t):
        a = t * RS_RATE / max(1, frames - 1)
        if mount == "head":
            eye = np.array([0.02 * np.sin(2 * a), -0.28 + 0.02 * a, 0.52 - 0.02 * np.cos(3 * a)])
            T_world_RS[j] = look_at(eye, table + [0.01 * np.sin(a), 0.0, 0.0])
            head[j] = T_world_RS[j] @ T_RS_VP
        else:
            T_world_RS[j] = look_at([0.0, -0.28, 0.52], table)
            head[j] = look_at([0.03 * np.sin(a), -0.3, 0.6 + 0.01 * a], table) @ transform_from_xyz_rpy(
                [0, 0, 0], [-np.pi / 2, 0, 0])  # a head pose the world mount does not use
        for side in sides:
            if (side == "left" and missing_left_at is not None
                    and missing_left_at * per_rs <= j < (missing_left_at + 1) * per_rs):
                continue
            T_world_hand = _hand_pose(side, a, table)
            kp = human_hand_keypoints(T_world_hand, 0.2 + 0.6 * a, side)
            joints[side][j] = vp_joints_from_keypoints(kp, T_world_hand)
    if mount == "world":
        T_world_RS[:] = invert_transform(T_RS_VP)
    # RealSense frames: rendered from the sample at their time, stamped RS_LAG_S later
    writer = SessionWriter(root, K, size)
    rs_stems, rs_times, rs_sample, rs_pose = [], [], {}, {}
    for k in range(frames):
        j = k * per_rs
        T_camera_world = invert_transform(T_world_RS[j])
        hj = [joints[s][j] for s in ("left", "right") if np.isfinite(joints[s][j]).all()]
        z, mask = render_hand_depth(K, size, T_camera_world, hj)
        d = np.where(np.isfinite(z), z, 0.0)
        if depth_noise_m:
            d = np.where(d > 0, d + rng.normal(scale=depth_noise_m, size=d.shape), 0.0)
        if outlier_fraction:
            hit = (rng.random(d.shape) < outlier_fraction) & (d > 0)
            d = np.where(hit, d + rng.uniform(-0.08, 0.08, size=d.shape), d)
        yy, xx = np.mgrid[0:h, 0:w]
        table_rgb = np.stack([140 + 20 * ((xx // 8 + yy // 8) % 2), 105 + 0 * xx, 75 + 0 * xx], -1)
        rgb = np.where(mask[..., None], np.array([222, 170, 140]), table_rgb).astype(np.uint8)
        t_rs = vp_t[j] + RS_LAG_S + epoch + rs_clock_shift
        stem = writer.add(rgb, d, t_rs, depth_in_metres=True)
        rs_stems.append(stem)
        rs_times.append(t_rs)
        rs_sample[stem] = j
        rs_pose[stem] = T_world_RS[j]
    writer.close()
    # Vision Pro stream, minus the samples around RealSense frame 3
    keep = np.ones(m, bool)
    skewed_stem = None
    if skewed and frames > 3:
        j3 = 3 * per_rs
        keep[max(0, j3 - per_rs + 1):j3 + per_rs] = False
        skewed_stem = rs_stems[3]
    samples = []
    for j in np.flatnonzero(keep):
        wrist = {s: joints[s][j][0] for s in ("left", "right") if np.isfinite(joints[s][j]).all()}
        world = {s: joints[s][j] for s in wrist}
        samples.append(make_sample(head[j], wrist, world, t=float(vp_t[j]), with_arm=with_arm))
    if vp_format in ("npz", "pickle-stacked"):
        # stacked arrays need every key in every sample: untracked hands get avp_stream's identity placeholders
        for x in samples:
            for side in sides:
                if f"{side}_wrist" not in x:
                    x[f"{side}_wrist"] = np.eye(4)[None]
                    x[f"{side}_fingers"] = np.repeat(np.eye(4)[None], 25, axis=0)
                    if with_arm:
                        x[f"{side}_arm"] = np.repeat(np.eye(4)[None], 27, axis=0)
    if vp_format == "jsonl":
        vp_file = write_tracking_jsonl(root / "tracking.jsonl", samples, start_time=epoch)
        (root / "metadata.json").write_text(json.dumps({"frameCount": len(samples), "hasVideo": False}) + "\n")
    elif vp_format in ("pickle", "pickle-stacked"):
        vp_file = write_streamer_recording(root / "avp_recording.pkl", samples, stacked=vp_format == "pickle-stacked")
    elif vp_format == "npz":
        vp_file = write_streamer_recording(root / "avp_recording.npz", samples)
    else:
        raise ValueError(f"vp_format {vp_format!r}: use pickle, pickle-stacked, npz or jsonl")
    if write_calibration:
        save_cap_calibration(CapCalibration.from_matrix(T_RS_VP, mount=mount, method="fixture"),
                             root / "calibration.json")
    if language:
        (root / "task.txt").write_text(language + "\n", encoding="utf-8")
    return CapFixture(root, vp_file, T_RS_VP, mount, K, size, rs_stems, np.asarray(rs_times), vp_t, head, joints,
                      rs_sample, skewed_stem, rs_pose)


def write_synthetic(recording, root: str | Path) -> Path:
    """``SourceSpec.synthetic`` writer: a synthetic recording as one head-mounted capture session ``<root>/session``.

    The recording's camera is the RealSense; the head follows it through :data:`TRUE_T_RS_VP` (written as the
    session's ``calibration.json``); one Vision Pro sample per frame at the frame's time. Returns ``root``.
    """
    from unidex_sources.unidex_cap.calibration import CapCalibration, save_cap_calibration
    from unidex_sources.unidex_cap.realsense import SessionWriter
    from unidex_sources.unidex_cap.vision_pro import make_sample, write_streamer_recording

    root = Path(root)
    sess = root / "session"
    T = recording.rgb.shape[0]
    size = (recording.rgb.shape[2], recording.rgb.shape[1])
    writer = SessionWriter(sess, recording.K, size)
    samples = []
    for t in range(T):
        ts = t / recording.fps
        writer.add(recording.rgb[t], recording.depth[t], ts, depth_in_metres=True)
        wrist, world = {}, {}
        for side, kp in recording.keypoints.items():
            if np.isfinite(kp[t]).all() and np.isfinite(recording.T_world_hand[side][t]).all():
                world[side] = vp_joints_from_keypoints(kp[t], recording.T_world_hand[side][t])
                wrist[side] = world[side][0]
        samples.append(make_sample(recording.T_world_camera[t] @ TRUE_T_RS_VP, wrist, world, t=ts))
    writer.close()
    write_streamer_recording(sess / "avp_recording.pkl", samples)
    save_cap_calibration(CapCalibration.from_matrix(TRUE_T_RS_VP, mount="head", method="fixture"),
                         sess / "calibration.json")
    (sess / "task.txt").write_text(recording.language + "\n", encoding="utf-8")
    return root
