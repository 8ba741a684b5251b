"""HOI4D reader on the release layout (Liu et al., CVPR 2022).

Layout (the downloads may be merged into one tree or kept side by side; both are found)::

    <root>/[HOI4D_release|HOI4D_annotations|...]/ZY2021080000<c>/H*/C*/N*/S*/s*/T*/
        align_rgb/00000.jpg ...        decoded from image.mp4 (official utils/decode.py, 15 fps)
        align_depth/00000.png ...      uint16 millimetres, registered to the colour image
        2Dseg/mask/00000.png           (or 2Dseg/shift_mask/) RGB palette labels
        3Dseg/output.log               per-frame camera pose (Open3D trajectory log, camera -> world)
        action/color.json              action events (seconds), optional
    <root>/Hand_pose/handpose_{left,right}_hand/<same 7 levels>/<frame>.pickle   (0.pickle, 1.pickle ...)
    <root>/camera/ZY2021080000<c>/intrin.npy                                   3x3 K

``<root>`` may also be the folder holding the ``ZY*`` camera folders, with ``Hand_pose/`` and
``camera/`` next to it. Hand pickles hold MANO ``poseCoeff`` (48: global + 45 axis-angle), ``beta``
(10), ``trans`` (3, metres) in the **camera** frame; keypoints come from the MANO layer with
manopth's settings ``use_pca=False, flat_hand_mean=True`` and no centre joint. The world frame is
the 3Dseg reconstruction's (``output.log``); without it the world is the camera frame.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core.errors import InputError, UnidexError
from unidex_core.faas import SIDE_ORDER
from unidex_core.geometry import transform_points
from unidex_core.sources import (
    BaseSourceReader,
    Clip,
    Frame,
    HandObs,
    Problem,
    Sequence,
    numbered_files,
    scale_intrinsics,
    subdirs,
)
from unidex_core.sources.images import depth_loader, rgb_loader
from unidex_core.sources.mano import (
    as_float_array,
    mano_frames,
    mano_hand_problems,
    read_param_pickle,
    resolve_mano_dir,
)
from unidex_sources.hoi4d import SPEC
from unidex_sources.hoi4d.tasks import (
    CATEGORIES,
    LEFT_HAND_LABEL,
    RIGHT_HAND_LABEL,
    palette_colour,
    task_sentence,
)

__all__ = ["Hoi4dReader", "MANO_SETTINGS", "DEPTH_UNITS_PER_METRE", "DECODE_FPS", "looks_like_hoi4d"]

NAME = SPEC.name  # the source id has one owner: the spec in unidex_sources/hoi4d/__init__.py
MANO_SETTINGS = {"use_pca": False, "ncomps": 45, "flat_hand_mean": True, "center_idx": None}
"""The layer HOI4D's README uses (manopth): full axis-angle pose, flat hand mean, no centre joint."""
DEPTH_UNITS_PER_METRE = 1000.0
DECODE_FPS = 15.0
"""Frame rate of the official decode (``utils/decode.py``: ``-vf fps=15``), used without ``action/color.json``."""
DEFAULT_SIZE = (1920, 1080)
_LEVELS = tuple(re.compile(p) for p in (r"^ZY\d+$", r"^H\d+$", r"^C\d+$", r"^N\d+$", r"^S\d+$", r"^s\d+$", r"^T\d+$"))
_HAND_TREE = re.compile(r"hand.?pose", re.IGNORECASE)
CLIP_MODES = ("task", "events")


def _has_camera_dirs(p: Path) -> bool:
    return bool(subdirs(p, _LEVELS[0]))


def looks_like_hoi4d(root: str | Path) -> bool:
    """Cheap check: ``root`` (or a child) holds ``ZY*/H*`` folders, or ``Hand_pose/handpose_*_hand``."""
    p = Path(root)
    if not p.is_dir():
        return False
    cands = [p, *subdirs(p)]
    for c in cands:
        for zy in subdirs(c, _LEVELS[0])[:2]:
            if subdirs(zy, _LEVELS[1]):
                return True
        if _HAND_TREE.search(c.name) and (c / "handpose_right_hand").is_dir():
            return True
    return False


@dataclass
class _Layout:
    root: Path
    data_trees: list[Path]
    hand_trees: dict[str, list[Path]]
    camera_trees: list[Path]

    @classmethod
    def find(cls, root: Path) -> _Layout:
        """Data trees are ``root`` or its children holding ``ZY*`` folders; ``handpose_<side>_hand`` and
        ``camera`` folders are looked for in ``root``, its children and, when ``root`` is itself a data
        tree (e.g. ``HOI4D_release/``), next to it."""
        near = [root, *subdirs(root)]
        if _has_camera_dirs(root):
            near += [root.parent, *(c for c in subdirs(root.parent) if c != root)]
        data: list[Path] = []
        hands: dict[str, list[Path]] = {"left": [], "right": []}
        cams: list[Path] = []
        for c in near:
            for side in hands:
                if (c / f"handpose_{side}_hand").is_dir():
                    hands[side].append(c / f"handpose_{side}_hand")
            if "camera" in c.name.lower():
                if any((z / "intrin.npy").is_file() for z in subdirs(c, _LEVELS[0])):
                    cams.append(c)
            elif not _HAND_TREE.search(c.name) and (c == root or c.parent == root) and _has_camera_dirs(c):
                data.append(c)
        return cls(root, data, hands, cams)


def _walk_keys(tree: Path) -> list[tuple[str, ...]]:
    keys: list[tuple[str, ...]] = []
    level: list[tuple[Path, tuple[str, ...]]] = [(tree, ())]
    for pat in _LEVELS:
        level = [(d, key + (d.name,)) for p, key in level for d in subdirs(p, pat)]
    keys.extend(k for _, k in level)
    return keys


@dataclass
class _SeqFiles:
    """Where one sequence's files are (found once, cached)."""

    key: tuple[str, ...]
    folders: list[Path]
    rgb: dict[int, Path]
    depth: dict[int, Path]
    mask: dict[int, Path]
    hands: dict[str, Path | None]
    intrinsics: Path | None
    trajectory: Path | None
    events: Path | None
    video: Path | None
    num_frames: int
    cache: dict = field(default_factory=dict)


class Hoi4dReader(BaseSourceReader):
    """Reads HOI4D sequences (see the module docstring for the layout).

    Options:
        mano_dir: folder with ``MANO_RIGHT.pkl``/``MANO_LEFT.pkl`` (default ``$UNIDEX_MANO_DIR``); required.
        clips: ``"task"`` (default): one clip per sequence spanning its annotated action events (the
            whole sequence without ``action/color.json``), language = the HOI4D task (C, T);
            ``"events"``: one clip per action event, language = ``"<event> the <object>"``.
    """

    name = NAME
    options = ("mano_dir", "clips")

    def __init__(self, **options: Any) -> None:
        super().__init__(**options)
        self.mano_dir = resolve_mano_dir(self.config.get("mano_dir"))  # fails early, saying where to get MANO
        self.clip_mode = self.config.get("clips", "task")
        if self.clip_mode not in CLIP_MODES:
            raise InputError(f"source 'hoi4d': option clips='{self.clip_mode}' is not valid; "
                             f"valid: {', '.join(CLIP_MODES)}")

    # -- protocol ---------------------------------------------------------------------------------
    def can_read(self, root: str | Path) -> bool:
        return looks_like_hoi4d(root)

    def find_sequences(self, root: Path) -> list[Sequence]:
        layout = _Layout.find(root)
        by_key: dict[tuple[str, ...], list[Path]] = {}
        for tree in layout.data_trees:
            for key in _walk_keys(tree):
                by_key.setdefault(key, []).append(tree.joinpath(*key))
        for side in SIDE_ORDER:
            for tree in layout.hand_trees[side]:
                for key in _walk_keys(tree):
                    by_key.setdefault(key, [])
        seqs = []
        for key, folders in by_key.items():
            files = self._locate(layout, key, folders)
            main = next((f for f in folders if (f / "align_rgb").is_dir() or (f / "align_depth").is_dir()),
                        folders[0] if folders else files.hands.get("right") or files.hands.get("left"))
            assert main is not None  # a key comes from a data folder or a hand-pose file
            try:
                sid = self.relative_id(root, main)
            except ValueError:  # a hand-pose-only sequence next to the input folder
                sid = "/".join(key)
            c, t = int(key[2][1:]), int(key[6][1:])
            meta = {
                "key": "/".join(key), "camera": key[0], "human": key[1], "category": key[2], "instance": key[3],
                "room": key[4], "layout": key[5], "task": key[6], "object": CATEGORIES.get(c),
                "task_text": task_sentence(c, t),
                "world_frame": "3Dseg reconstruction" if files.trajectory else "camera (no 3Dseg/output.log)",
                "root": str(root),
            }
            seq = Sequence(sid, main, NAME, files.num_frames or None, self._fps(files)[0], meta)
            self.keep_parsed(seq, files)  # bounded like every parsed sequence (parse_cache_size)
            seqs.append(seq)
        return seqs

    def sequence_clips(self, seq: Sequence) -> Iterator[Clip]:
        files = self._seq_files(seq)
        n = files.num_frames
        if n == 0:
            raise InputError(f"hoi4d {seq.id}: no frames (no align_rgb/*.jpg, align_depth/*.png or hand pickles)")
        fps, (events, _) = self._fps(files)[0], self._events(files)
        c, t = int(files.key[2][1:]), int(files.key[6][1:])
        obj = CATEGORIES.get(c, f"object of category C{c}")
        task = task_sentence(c, t)

        def frames_fn(start: int, end: int):
            return lambda: self._frames(seq, files, start, end)

        if self.clip_mode == "events" and events:
            for i, (label, a, b) in enumerate(events):
                yield Clip(seq, f"{i:03d}", a, b, f"{label.lower()} the {obj}", fps, frames_fn(a, b))
            return
        a, b = (min(e[1] for e in events), max(e[2] for e in events)) if events else (0, n)
        yield Clip(seq, "000", a, b, task, fps, frames_fn(a, b))

    def check_sequence(self, seq: Sequence) -> list[Problem]:
        files = self._seq_files(seq)
        sid = seq.id
        _, event_problem = self._events(files)
        out = [Problem(sid, "warning", event_problem)] if event_problem else []
        n = files.num_frames
        if n == 0:
            return out + [Problem(sid, "error", "no frames: no align_rgb/*.jpg, align_depth/*.png or hand pickles")]
        if not files.rgb:
            hint = (f" ({files.video.name} present: decode it with the HOI4D toolkit's utils/decode.py)"
                    if files.video else "")
            out.append(Problem(sid, "warning", f"no decoded colour frames in align_rgb/{hint}"))
        if files.depth:
            missing = sorted(set(range(n)) - set(files.depth))
            if missing:
                out.append(Problem(sid, "error", f"align_depth: {len(missing)} of {n} depth frames missing "
                                                 f"(first: {missing[0]:05d}.png)"))
            out.extend(self._check_depth_unit(sid, files.depth[min(files.depth)]))
        else:
            out.append(Problem(sid, "warning", "no decoded depth frames in align_depth/"))
        if files.rgb and len(files.rgb) < n:
            missing = sorted(set(range(n)) - set(files.rgb))
            out.append(Problem(sid, "error", f"align_rgb: {len(missing)} of {n} colour frames missing "
                                             f"(first: {missing[0]:05d}.jpg)"))
        if files.depth and max(files.depth) >= n:
            out.append(Problem(sid, "warning", f"align_depth has frames up to {max(files.depth):05d}.png but the "
                                               f"sequence has {n} colour frames; the extra depth frames are ignored"))
        if files.intrinsics is None:
            out.append(Problem(sid, "error", f"camera/{files.key[0]}/intrin.npy not found (intrinsics)"))
        else:
            try:
                self._K(files)
            except InputError as err:
                out.append(Problem(sid, "error", str(err)))
        try:
            self._camera_poses(files)
        except InputError as err:
            out.append(Problem(sid, "error", str(err)))
        if not any(files.hands.values()):
            out.append(Problem(sid, "error", "no hand pose folder (Hand_pose/handpose_{left,right}_hand/...)"))
        return out + mano_hand_problems(sid, lambda side: self._hand_params(files, side), self.mano_dir)

    # -- files --------------------------------------------------------------------------------------
    def _seq_files(self, seq: Sequence) -> _SeqFiles:
        """The sequence's files and parsed arrays, kept for the ``parse_cache_size`` sequences used last."""
        return self.per_sequence(seq, self._relocate)

    def _relocate(self, seq: Sequence) -> _SeqFiles:
        """Find one sequence's files again (pushed out of the cache, or a Sequence sent to another process)."""
        meta = self.sequence_meta(seq, ("root", "key"))
        layout = _Layout.find(Path(meta["root"]))
        key = tuple(str(meta["key"]).split("/"))
        folders = [tree.joinpath(*key) for tree in layout.data_trees if tree.joinpath(*key).is_dir()]
        return self._locate(layout, key, folders)

    def _locate(self, layout: _Layout, key: tuple[str, ...], folders: list[Path]) -> _SeqFiles:
        def first(rel: str) -> Path | None:
            return next((f / rel for f in folders if (f / rel).exists()), None)

        rgb = numbered_files(first("align_rgb"), "jpg") or numbered_files(first("align_rgb"), "png")
        depth = numbered_files(first("align_depth"), "png")
        mask_dir = first("2Dseg/mask") if key[0].endswith("1") else first("2Dseg/shift_mask")
        mask_dir = mask_dir or first("2Dseg/shift_mask") or first("2Dseg/mask")
        mask = numbered_files(mask_dir, "png")
        hands: dict[str, Path | None] = {}
        for side, trees in layout.hand_trees.items():
            hands[side] = next((t.joinpath(*key) for t in trees if t.joinpath(*key).is_dir()), None)
        intr = next((c / key[0] / "intrin.npy" for c in layout.camera_trees if (c / key[0] / "intrin.npy").is_file()),
                    None)
        hand_max = max((max(numbered_files(h, "pickle"), default=-1) for h in hands.values() if h), default=-1)
        n = (max(rgb) + 1) if rgb else (max(depth) + 1) if depth else hand_max + 1
        video = first("align_rgb/image.mp4")
        return _SeqFiles(key, folders, rgb, depth, mask, hands, intr, first("3Dseg/output.log"),
                         first("action/color.json"), video, n)

    @staticmethod
    def _video_info(files: _SeqFiles):
        """Headers of ``align_rgb/image.mp4`` (None when absent or unreadable)."""
        if "video" not in files.cache:
            from unidex_core.sources.mp4 import mp4_info

            try:
                files.cache["video"] = mp4_info(files.video) if files.video else None
            except InputError:
                files.cache["video"] = None
        return files.cache["video"]

    def _fps(self, files: _SeqFiles) -> tuple[float, float | None]:
        """(fps, duration_s) of the decoded frames: their count over the recording's duration, taken from
        ``action/color.json`` or else the ``image.mp4`` headers; the official decode rate without either."""
        dur = _duration(files.events) if files.events else None
        if dur is None:
            info = self._video_info(files)
            dur = info.num_frames / info.fps if info and info.fps > 0 else None
        if dur and files.num_frames:
            return files.num_frames / dur, dur
        return DECODE_FPS, dur

    def _events(self, files: _SeqFiles) -> tuple[list[tuple[str, int, int]], str | None]:
        """``(label, start, end)`` frame ranges (end exclusive) of the action events, and a problem or None."""
        if files.events is None:
            return [], None
        try:
            data = json.loads(files.events.read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            return [], f"{files.events}: unreadable ({err}); the clip is the whole sequence"
        evs = data.get("events") if isinstance(data, dict) else None
        if evs is None and isinstance(data, dict):
            evs = (data.get("markResult") or {}).get("marks")
        if not isinstance(evs, list):
            return [], f"{files.events}: no 'events' list; the clip is the whole sequence"
        fps, n = self._fps(files)[0], files.num_frames
        out = []
        for e in evs:
            try:
                a = int(round(float(e["startTime"]) * fps))
                b = int(round(float(e["endTime"]) * fps))
            except (KeyError, TypeError, ValueError):
                continue
            a, b = max(0, min(a, n)), max(0, min(b, n))
            if b > a:
                out.append((str(e.get("event", "action")), a, b))
        return sorted(out, key=lambda x: x[1]), None

    @staticmethod
    def _check_depth_unit(sid: str, path: Path) -> list[Problem]:
        from unidex_core.sources.images import check_depth_unit

        return check_depth_unit(sid, path, DEPTH_UNITS_PER_METRE, "uint16 millimetres", "HOI4D")

    # -- cameras ------------------------------------------------------------------------------------
    def _K(self, files: _SeqFiles) -> np.ndarray:
        if files.intrinsics is None:
            raise InputError(f"hoi4d: camera/{files.key[0]}/intrin.npy not found (intrinsics)")
        return _load_K(str(files.intrinsics))

    def _camera_poses(self, files: _SeqFiles) -> np.ndarray:
        """``(n, 4, 4)`` T_world_camera; identity when the sequence has no 3Dseg/output.log."""
        n = files.num_frames
        if files.trajectory is None:
            return np.broadcast_to(np.eye(4), (n, 4, 4))
        poses = _load_log(str(files.trajectory))
        if len(poses) < n:
            raise InputError(f"{files.trajectory}: {len(poses)} camera poses for {n} frames")
        return poses[:n]

    # -- hands --------------------------------------------------------------------------------------
    def _hand_params(self, files: _SeqFiles, side: str):
        """Per frame ``(pose48, beta10, trans3)`` or None, plus ``[(severity, message)]``."""
        if ("params", side) in files.cache:
            return files.cache[("params", side)]
        folder = files.hands.get(side)
        n = files.num_frames
        params: list[tuple[np.ndarray, np.ndarray, np.ndarray] | None] = [None] * n
        problems: list[tuple[str, str]] = []
        if folder is None:
            files.cache[("params", side)] = (params, problems)
            return params, problems
        found = numbered_files(folder, "pickle")
        for i in range(n):
            p = found.get(i)
            if p is None:
                continue
            try:
                d = read_param_pickle(p)
                if not isinstance(d, dict):
                    raise InputError(f"{p}: expected a dict with poseCoeff/beta/trans, got {type(d).__name__}")
                missing = [k for k in ("poseCoeff", "beta", "trans") if k not in d]
                if missing:
                    raise InputError(f"{p}: missing key(s) {missing} (has {sorted(d)})")
                pose = as_float_array(d["poseCoeff"], 48, f"{p}: poseCoeff")
                beta = as_float_array(d["beta"], 10, f"{p}: beta")
                trans = as_float_array(d["trans"], 3, f"{p}: trans")
            except UnidexError as err:
                problems.append(("error", f"{side} hand frame {i}: {err}"))
                continue
            if np.linalg.norm(trans) > 10.0:
                problems.append(("error", f"{p}: trans {trans.round(3).tolist()} is over 10 m from the camera; HOI4D "
                                          "stores metres (wrong unit?)"))
                continue
            params[i] = (pose, beta, trans)
        files.cache[("params", side)] = (params, problems)
        return params, problems

    def _hands_camera(self, files: _SeqFiles, side: str):
        """``(keypoints (n,21,3), T_camera_hand (n,4,4), valid (n,))`` in the camera frame."""
        params, _ = self._hand_params(files, side)
        return mano_frames(side, self.mano_dir, MANO_SETTINGS, params)

    # -- frames -------------------------------------------------------------------------------------
    def _frames(self, seq: Sequence, files: _SeqFiles, start: int, end: int) -> Iterator[Frame]:
        from unidex_core.sources.images import image_size

        K = self._K(files)
        try:
            T_world_camera = self._camera_poses(files)
        except InputError:
            T_world_camera = np.broadcast_to(np.eye(4), (files.num_frames, 4, 4))  # reported by problems()
        fps = self._fps(files)[0]
        probe = files.rgb[min(files.rgb)] if files.rgb else (files.depth[min(files.depth)] if files.depth else None)
        size = image_size(probe) if probe is not None else DEFAULT_SIZE
        info = self._video_info(files)
        if info is not None and all(info.size) and tuple(info.size) != tuple(size):
            K = scale_intrinsics(K, info.size, size)  # intrin.npy is for the video; frames were decoded smaller
        hands = {}
        for side in ("left", "right"):
            kp_c, T_c, valid = self._hands_camera(files, side)
            kp_w = transform_points(T_world_camera, kp_c)
            hands[side] = (kp_w, T_world_camera @ T_c, valid)
        c = int(files.key[2][1:])
        colours = [palette_colour(RIGHT_HAND_LABEL)]
        if c in LEFT_HAND_LABEL:
            colours.append(palette_colour(LEFT_HAND_LABEL[c]))
        for i in range(start, end):
            obs = {side: (HandObs(kp[i], T[i], True) if v[i] else HandObs.missing())
                   for side, (kp, T, v) in hands.items()}
            yield Frame(
                index=i,
                timestamp_s=i / fps,
                T_world_camera=T_world_camera[i],
                K=K,
                image_size=size,
                hands=obs,
                rgb=rgb_loader(files.rgb.get(i)),
                depth=depth_loader(files.depth.get(i), DEPTH_UNITS_PER_METRE, size),
                mask=_mask_loader(files.mask.get(i), colours),
                key=f"{i:05d}",
            )


# -- small cached readers ------------------------------------------------------------------------------
def _duration(path: Path) -> float | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        dur = float((data.get("info") or {}).get("duration") or data.get("duration") or 0)
    except (OSError, ValueError, AttributeError, TypeError):
        return None
    return dur if dur > 0 else None


@lru_cache(maxsize=64)
def _load_K(path: str) -> np.ndarray:
    try:
        K = np.asarray(np.load(path, allow_pickle=False), dtype=np.float64)
    except (OSError, ValueError) as err:
        raise InputError(f"{path}: not a readable .npy 3x3 intrinsics matrix ({err})") from err
    if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"{path}: expected a 3x3 intrinsics matrix with positive focal lengths, got shape {K.shape}")
    return K


@lru_cache(maxsize=64)
def _load_log(path: str) -> np.ndarray:
    """An Open3D/Redwood trajectory ``.log``: per entry one metadata line and a 4x4 camera -> world pose."""
    try:
        lines = [ln.split() for ln in Path(path).read_text(encoding="utf-8").splitlines() if ln.strip()]
    except OSError as err:
        raise InputError(f"{path}: cannot read camera trajectory ({err.strerror})") from err
    if len(lines) % 5:
        raise InputError(f"{path}: {len(lines)} non-empty lines; a trajectory log has 5 per frame (metadata + 4x4)")
    try:
        poses = np.array([[[float(x) for x in lines[k + r]] for r in range(1, 5)] for k in range(0, len(lines), 5)])
    except ValueError as err:
        raise InputError(f"{path}: camera pose is not numeric ({err})") from err
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise InputError(f"{path}: camera poses must be 4x4, got {poses.shape[1:]}")
    return poses


def _mask_loader(path: Path | None, colours: list[tuple[int, int, int]]):
    if path is None:
        return None

    def load():
        from unidex_core.sources.images import read_gray

        if not path.exists():
            return None
        a = read_gray(path)
        if a.ndim != 3:
            raise InputError(f"{path}: 2D segmentation must be an RGB palette image, got shape {a.shape}")
        rgb = a[..., :3].astype(np.int32)
        m = np.zeros(rgb.shape[:2], dtype=bool)
        for col in colours:
            m |= np.all(rgb == np.array(col), axis=-1)
        return m

    return load

