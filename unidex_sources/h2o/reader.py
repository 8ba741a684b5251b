"""H2O reader: the official release layout, egocentric camera ``cam4`` only.

A sequence is ``<subject>/<env>/<n>/`` (e.g. ``subject1/h1/0``; the ego archives unpack to
``subject1_ego/...``) with, in ``cam4/``::

    rgb/000000.png              1280x720 colour (6-digit, 0-based frame keys)
    depth/000000.png            uint16 millimetres, registered to rgb
    cam_pose/000000.txt         16 numbers: row-major 4x4 camera-to-world (T_world_camera)
    hand_pose/000000.txt        128 numbers: [left_valid, left 21x3, right_valid, right 21x3], metres, camera frame
    action_label/000000.txt     one int per frame (0 = background, 1..36 = verb + object)
    cam_intrinsics.txt          "fx fy cx cy width height"
    mask/000000.png             optional (not in the release): grey, 0 = human hand

Keypoints are already in the unified (manopth) order; the reader moves them to the world with
``cam_pose``. H2O stores no wrist rotation, so ``T_world_hand`` is built from the keypoints with the
convention the official UniDex code uses for H2O (:func:`h2o_wrist_frame`: x towards the index MCP,
z = x cross (little MCP - wrist), y = z cross x, origin at the wrist), because the per-(H2O, hand)
dummy-base offsets shipped with the hands were calibrated against exactly that frame. Clips are the maximal runs of one
non-zero action label, with the label's text as language; without labels a sequence is one clip
without language. Frame rate 30 fps (the capture rate; H2O stores no timestamps).
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core.errors import InputError
from unidex_core.geometry import frame_from_directions, transform_points
from unidex_core.sources import (
    BaseSourceReader,
    Clip,
    Frame,
    HandObs,
    Problem,
    Sequence,
    intrinsics_matrix,
    read_text_file,
    scale_intrinsics,
    walk_dirs,
)
from unidex_sources.h2o import SPEC


def h2o_wrist_frame(keypoints: np.ndarray) -> np.ndarray:
    """``T_world_hand`` (4, 4) from ``(21, 3)`` keypoints, the official UniDex H2O convention (both sides alike).

    ``x = n(J5 - J0)``, ``y' = n(J17 - J0)``, ``z = n(x cross y')``, ``y = z cross x``, origin ``J0``
    (:func:`~unidex_core.geometry.frame_from_directions` with x along ``J5 - J0``, y in the plane of ``J17 - J0``).
    """
    kp = np.asarray(keypoints, dtype=np.float64)
    j0 = kp[..., 0, :]
    return frame_from_directions(j0, kp[..., 5, :] - j0, kp[..., 17, :] - j0, axes="xy")


__all__ = ["H2OReader", "h2o_wrist_frame", "ACTION_LABELS", "VERBS", "OBJECTS", "FPS", "DEPTH_UNITS_PER_METRE"]

NAME = SPEC.name  # the source id has one owner: the spec in unidex_sources/h2o/__init__.py
CAMERA = "cam4"
FPS = 30.0
DEPTH_UNITS_PER_METRE = 1000.0
POSE_LEN = 128
MAX_DEPTH = 5
MAX_CAMERA_DISTANCE_M = 10.0
"""Keypoints further than this from the camera are taken as a unit error (millimetres stored as metres)."""

OBJECTS = ("background", "book", "espresso", "lotion", "spray", "milk", "cocoa", "chips", "cappuccino")
VERBS = ("background", "grab", "place", "open", "close", "pour", "take out", "put in", "apply", "read", "spray",
         "squeeze")
ACTION_LABELS: tuple[str, ...] = (
    "background",
    *(f"grab {o}" for o in OBJECTS[1:]),
    *(f"place {o}" for o in OBJECTS[1:]),
    "open lotion", "open milk", "open chips",
    "close lotion", "close milk", "close chips",
    "pour milk",
    "take out espresso", "take out cocoa", "take out chips", "take out cappuccino",
    "put in espresso", "put in cocoa", "put in cappuccino",
    "apply lotion", "apply spray",
    "read book", "read espresso",
    "spray spray",
    "squeeze lotion",
)
"""H2O action classes 0..36 (README "Action labels")."""

_SEQ_RE = re.compile(r"^(subject\d+)(?:_ego|_pose)?/([a-z]\d+)/(\d+)$")


@dataclass
class _Loaded:
    keys: list[str]  # 6-digit frame stems, sorted
    T_world_camera: np.ndarray  # (N, 4, 4)
    hands: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]
    """side -> (valid (N,), keypoints world (N, 21, 3), T_world_hand (N, 4, 4))"""
    K: np.ndarray
    image_size: tuple[int, int]
    labels: np.ndarray | None  # (N,) int, -1 where the label file is missing
    problems: list[Problem] = field(default_factory=list)
    files: dict[str, set[str]] = field(default_factory=dict)
    """image folder (rgb, depth, mask) -> the names of the files in it"""


def _read_bytes(path: str | Path) -> bytes:
    """A source file's bytes (plain ``open``: a frame's files are read by the hundred); a missing or unreadable
    file raises :func:`~unidex_core.sources.read_text_file`'s error."""
    try:
        with open(path, "rb") as fh:
            return fh.read()
    except OSError:
        read_text_file(path)  # raises the source kit's InputError naming the file
        raise


def _floats(path: str | Path) -> np.ndarray:
    data = _read_bytes(path)
    words = data.split()
    try:
        return np.array(words, dtype=np.float64)
    except ValueError:
        bad = next((w for w in words if not _is_float(w)), b"?")
        raise InputError(f"{path}: not a list of numbers (could not convert string to float: "
                         f"{bad.decode(errors='replace')!r})") from None


def _is_float(word: bytes) -> bool:
    try:
        float(word)
        return True
    except ValueError:
        return False


def _file_names(d: Path) -> set[str]:
    """Names of the files in folder ``d`` (empty when it is not a folder)."""
    try:
        with os.scandir(d) as it:
            return {e.name for e in it if e.is_file()}
    except (FileNotFoundError, NotADirectoryError):
        return set()


def _stems(names: set[str], suffix: str) -> set[str]:
    """The numbered frame stems among file ``names`` with ``suffix`` (any case)."""
    out = set()
    for name in names:
        stem, ext = os.path.splitext(name)
        if ext.lower() == suffix and stem.isdigit():
            out.add(stem)
    return out


def _few(names) -> str:
    names = sorted(names)
    return ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")


class H2OReader(BaseSourceReader):
    """Reader for H2O sequences (egocentric ``cam4``), official release layout."""

    name = NAME
    options = ()

    # -- discovery ------------------------------------------------------------------------------
    @staticmethod
    def _is_cam4(d: Path) -> bool:
        return d.name == CAMERA and ((d / "hand_pose").is_dir() or (d / "rgb").is_dir())

    def can_read(self, root) -> bool:
        root = Path(root)
        return root.is_dir() and any(self._is_cam4(d / CAMERA) for d in walk_dirs(root, MAX_DEPTH - 1))

    def find_sequences(self, root: Path) -> list[Sequence]:
        out = []
        if self._is_cam4(root):  # the user pointed at cam4 itself
            root = root.parent
        for d in walk_dirs(root, MAX_DEPTH - 1):
            if not self._is_cam4(d / CAMERA):
                continue
            sid = self.relative_id(root, d)
            meta: dict[str, Any] = {"camera": CAMERA}
            m = _SEQ_RE.match(sid)
            if m:
                meta.update(subject=m.group(1), environment=m.group(2), take=int(m.group(3)))
            out.append(Sequence(sid, d.resolve(), NAME, fps=FPS, meta=meta))
        return out

    # -- parsing --------------------------------------------------------------------------------
    def _load(self, seq: Sequence) -> _Loaded:
        return self.per_sequence(seq, self._parse)

    def _parse(self, seq: Sequence) -> _Loaded:
        cam = Path(seq.path) / CAMERA
        problems: list[Problem] = []

        def problem(sev: str, msg: str) -> None:
            problems.append(Problem(seq.id, sev, msg))  # type: ignore[arg-type]

        pose_dir = cam / "hand_pose"
        if not pose_dir.is_dir():
            raise InputError(f"{pose_dir} is missing (the 21x3 hand keypoints per frame)")
        keys = sorted(_stems(_file_names(pose_dir), ".txt"))
        if not keys:
            raise InputError(f"{pose_dir} holds no NNNNNN.txt pose file")
        n = len(keys)
        # camera
        K, size = self._intrinsics(cam, keys, problem)
        T_world_camera = np.full((n, 4, 4), np.nan)
        bad_cam: list[str] = []
        cam_pose_dir, pose_dir_s = os.path.join(cam, "cam_pose"), str(pose_dir)
        for i, k in enumerate(keys):
            try:
                v = _floats(os.path.join(cam_pose_dir, f"{k}.txt"))
                if v.size != 16:
                    raise InputError(f"has {v.size} numbers, expected 16")
                T_world_camera[i] = v.reshape(4, 4)
            except InputError:
                bad_cam.append(k)
        if bad_cam:
            problem("error", f"cam_pose/ is missing or malformed for frame(s) {_few(bad_cam)}: those frames have "
                             "no camera pose and no hands")
        # hands: the pose files read frame by frame, the checks and the move to the world all frames at once
        poses = np.full((n, POSE_LEN), np.nan)
        has_pose = np.zeros(n, bool)
        truncated, far = [], []
        for i, k in enumerate(keys):
            try:
                v = _floats(os.path.join(pose_dir_s, f"{k}.txt"))
            except InputError as err:
                problem("error", str(err))
                continue
            if v.size != POSE_LEN:
                truncated.append(f"{k}.txt ({v.size} numbers)")
                continue
            poses[i], has_pose[i] = v, True
        has_pose &= np.isfinite(T_world_camera).all(axis=(1, 2))
        valid, kp = {}, {}
        for side, flag, sl in (("left", 0, slice(1, 64)), ("right", 64, slice(65, 128))):
            p_cam = poses[:, sl].reshape(n, 21, 3)
            present = has_pose & (poses[:, flag] == 1)
            too_far = present & (np.linalg.norm(p_cam, axis=2).max(axis=1) > MAX_CAMERA_DISTANCE_M)
            far += [f"{keys[i]} {side}" for i in np.flatnonzero(too_far)]
            valid[side] = present & ~too_far
            kp[side] = np.full((n, 21, 3), np.nan)
            kp[side][valid[side]] = transform_points(T_world_camera[valid[side]], p_cam[valid[side]])
        if truncated:
            problem("error", f"hand_pose/ file(s) without the {POSE_LEN} numbers "
                             f"[left_valid, 63, right_valid, 63]: {_few(truncated)}; those frames have no hands")
        if far:
            problem("error", f"hand_pose/ keypoints more than {MAX_CAMERA_DISTANCE_M:g} m from the camera in "
                             f"{_few(far)}: expected metres (millimetres?); those hands are marked invalid")
        # the wrist frames, all frames at once (NaN where a hand is not valid)
        T_world_hand = {s: h2o_wrist_frame(kp[s]) for s in kp}
        # other modalities: report gaps
        files = {sub: _file_names(cam / sub) for sub in ("rgb", "depth", "mask")}
        for sub, suffix in (("rgb", ".png"), ("depth", ".png")):
            have = _stems(files[sub], suffix)
            if not have:
                problem("warning", f"{CAMERA}/{sub}/ is missing or empty: frames carry no {sub}")
                continue
            missing = set(keys) - have
            if missing:
                problem("error", f"{sub}/ lacks frame(s) {_few(f'{m}{suffix}' for m in missing)} "
                                 f"({len(missing)} of {n}); those frames carry no {sub}")
            extra = have - set(keys)
            if extra:
                problem("warning", f"{sub}/ has {len(extra)} frame(s) without a hand pose: {_few(extra)}")
        labels = self._labels(cam, keys, problem)
        return _Loaded(keys, T_world_camera, {s: (valid[s], kp[s], T_world_hand[s]) for s in valid}, K, size, labels,
                       problems, files)

    @staticmethod
    def _intrinsics(cam: Path, keys: list[str], problem) -> tuple[np.ndarray, tuple[int, int]]:
        from unidex_core.sources.images import image_size

        K, size = np.full((3, 3), np.nan), (0, 0)
        path = cam / "cam_intrinsics.txt"
        try:
            v = _floats(path)
            if v.size != 6:
                raise InputError(f"{path}: has {v.size} numbers, expected 6 (fx fy cx cy width height)")
            K, size = intrinsics_matrix(*v[:4]), (int(v[4]), int(v[5]))
        except InputError as err:
            problem("error", f"{err}; K unknown")
        first = next((cam / "rgb" / f"{k}.png" for k in keys if (cam / "rgb" / f"{k}.png").is_file()), None)
        if first is not None:
            actual = image_size(first)
            if size != (0, 0) and actual != size:
                K = scale_intrinsics(K, size, actual)
            size = actual
        return K, size

    @staticmethod
    def _labels(cam: Path, keys: list[str], problem) -> np.ndarray | None:
        d = cam / "action_label"
        if not d.is_dir():
            return None
        out = np.full(len(keys), -1, dtype=int)
        missing, bad = [], []
        folder = str(d)
        for i, k in enumerate(keys):
            try:
                with open(os.path.join(folder, f"{k}.txt"), "rb") as fh:
                    out[i] = int(fh.read())  # int() of bytes strips the whitespace around the number
            except FileNotFoundError:
                missing.append(k)
            except (OSError, ValueError):
                bad.append(k)
        if missing:
            problem("warning", f"action_label/ lacks frame(s) {_few(missing)}: taken as background")
        if bad:
            problem("error", f"action_label/ file(s) {_few(bad)} do not hold one integer: taken as background")
        unknown = sorted({int(x) for x in out if x >= len(ACTION_LABELS)})
        if unknown:
            problem("warning", f"action_label/ uses unknown action id(s) {unknown} (valid 0..{len(ACTION_LABELS) - 1})")
        return out

    # -- frames and clips -----------------------------------------------------------------------
    def _frame(self, seq: Sequence, loaded: _Loaded, i: int) -> Frame:
        from unidex_core.sources.images import read_depth, read_gray, read_rgb

        cam = Path(seq.path) / CAMERA
        k = loaded.keys[i]
        hands = {}
        for side, (valid, kp, T_world_hand) in loaded.hands.items():
            if valid[i]:
                hands[side] = HandObs(kp[i], T_world_hand[i], True)
            else:
                hands[side] = HandObs.missing()
        name = f"{k}.png"
        rgb_p, depth_p, mask_p = ((cam / sub / name) if name in loaded.files[sub] else None
                                  for sub in ("rgb", "depth", "mask"))
        return Frame(
            index=i,
            timestamp_s=int(k) / FPS,
            T_world_camera=loaded.T_world_camera[i],
            K=loaded.K,
            image_size=loaded.image_size,
            hands=hands,
            rgb=partial(read_rgb, rgb_p) if rgb_p is not None else None,
            depth=partial(read_depth, depth_p, DEPTH_UNITS_PER_METRE) if depth_p is not None else None,
            mask=partial(_hand_mask, read_gray, mask_p) if mask_p is not None else None,
            key=k,
        )

    @staticmethod
    def _spans(labels: np.ndarray | None, n: int) -> list[tuple[str | None, int, int]]:
        if labels is None:
            return [(None, 0, n)]
        spans: list[tuple[str | None, int, int]] = []
        start = 0
        for i in range(1, n + 1):
            if i == n or labels[i] != labels[start]:
                a = int(labels[start])
                if a > 0:
                    text = ACTION_LABELS[a] if a < len(ACTION_LABELS) else f"action {a}"
                    spans.append((text, start, i))
                start = i
        return spans

    def sequence_clips(self, seq: Sequence) -> Iterator[Clip]:
        loaded = self._load(seq)
        n = len(loaded.keys)
        seq = Sequence(seq.id, seq.path, seq.source, n, FPS, seq.meta)

        def frames(start: int, end: int) -> Iterator[Frame]:
            for i in range(start, end):
                yield self._frame(seq, loaded, i)

        for k, (text, start, end) in enumerate(self._spans(loaded.labels, n)):
            yield Clip(seq, f"{k:03d}", start, end, text, FPS, partial(frames, start, end))

    def check_sequence(self, seq: Sequence) -> list[Problem]:
        loaded = self._load(seq)
        out = list(loaded.problems)
        cam = Path(seq.path) / CAMERA
        first = next((cam / "depth" / f"{k}.png" for k in loaded.keys if (cam / "depth" / f"{k}.png").is_file()), None)
        if first is not None:
            from unidex_core.sources.images import read_gray

            try:
                raw = read_gray(first)
                if raw.dtype != np.uint16 or raw.ndim != 2:
                    out.append(Problem(seq.id, "error", f"{first.name} in depth/ is {raw.dtype} with shape "
                                                        f"{raw.shape}; expected single-channel uint16 millimetres"))
                else:
                    nz = raw[raw > 0]
                    if nz.size and np.median(nz) < 20:
                        out.append(Problem(seq.id, "error", f"depth/{first.name}: median {np.median(nz):g} units; "
                                                            "H2O depth is in millimetres (this looks like metres)"))
            except InputError as err:
                out.append(Problem(seq.id, "error", str(err)))
        if loaded.labels is not None and not (loaded.labels > 0).any():
            out.append(Problem(seq.id, "warning", "every frame is labelled background: no clip"))
        return out


def _hand_mask(read_gray, path: Path) -> np.ndarray:
    g = read_gray(path)
    if g.ndim == 3:
        g = g[..., 0]
    return g == 0
