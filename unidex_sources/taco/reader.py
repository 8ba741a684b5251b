"""TACO reader on the release layout (Liu et al., CVPR 2024, ``leolyliu/TACO-Instructions``).

Layout (``<triplet>`` is literally ``"(action, tool, target)"``, e.g. ``"(stir, spoon, bowl)"``)::

    <root>/Egocentric_RGB_Videos/<triplet>/<seq>/color.mp4           + colorframes/00000.jpg ... (decoded)
    <root>/Egocentric_Depth_Videos/<triplet>/<seq>/egocentric_depth.avi + depthframes/00000.png ... (decoded)
    <root>/Egocentric_Camera_Parameters/<triplet>/<seq>/egocentric_intrinsic.txt      3x3 K (np.loadtxt)
                                                      /egocentric_frame_extrinsic.npy  (N, 4, 4) world -> camera
    <root>/Hand_Poses/<triplet>/<seq>/{left,right}_hand.pkl        {"00001": {"hand_pose" (48), "hand_trans" (3)}, ...}
                                     /{left,right}_hand_shape.pkl  {"hand_shape": (10)}

Frames are numbered by the extrinsics (0-based, one per egocentric video frame); hand-pose keys are
5-digit **1-based** (``"%05d" % (i + 1)``). Hand parameters are in the mocap world frame, metres,
and may be torch tensors (reading those needs torch). Keypoints come from the MANO layer with
manopth's ``use_pca=False, flat_hand_mean=True, center_idx=0`` (the wrist lands on ``hand_trans``).
Depth PNGs are uint16 in 0.25 mm (4000 per metre). Decoded frames are what the reader consumes;
decode the videos with the official ffmpeg commands (TACO README) into ``colorframes/`` and
``depthframes/`` next to them.

``T_world_hand`` follows the wrist convention of the official UniDex code for TACO
(:func:`taco_wrist_frame`), the frame the shipped per-(TACO, hand) dummy-base offsets were
calibrated against, rather than MANO's global orient.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, overload

import numpy as np

from unidex_core.errors import InputError, UnidexError
from unidex_core.geometry import frame_from_directions, invert_transform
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
from unidex_sources.taco import SPEC


def taco_wrist_frame(keypoints: np.ndarray) -> np.ndarray:
    """``(..., 21, 3)`` keypoints -> ``(..., 4, 4)`` wrist poses, the official UniDex TACO convention.

    ``x = n(mean(J8, J11, J14) - J0)``, ``z = n(x cross (J11 - J8))``, ``y = n(z cross x)``, origin ``J0``
    (manopth order: J8 index tip, J11 middle DIP, J14 ring PIP — reproduced as the official code has it):
    :func:`~unidex_core.geometry.frame_from_directions` with x along the first direction and y in its plane
    with ``J11 - J8``.
    """
    kp = np.asarray(keypoints, dtype=np.float64)
    j0 = kp[..., 0, :]
    return frame_from_directions(j0, kp[..., [8, 11, 14], :].mean(axis=-2) - j0, kp[..., 11, :] - kp[..., 8, :],
                                 axes="xy")


__all__ = ["TacoReader", "MANO_SETTINGS", "DEPTH_UNITS_PER_METRE", "DOCUMENTED_FPS", "looks_like_taco",
           "parse_triplet"]

NAME = SPEC.name  # the source id has one owner: the spec in unidex_sources/taco/__init__.py
MANO_SETTINGS = {"use_pca": False, "ncomps": 45, "flat_hand_mean": True, "center_idx": 0}
"""TACO's layer (``dataset_utils/hand_pose_loader.py``): full pose, manopth's default flat hand mean, centre joint 0."""
DEPTH_UNITS_PER_METRE = 4000.0
DOCUMENTED_FPS = 30.0
"""TACO's egocentric frame rate, used when ``color.mp4`` is absent or unreadable."""
DEFAULT_SIZE = (1920, 1080)
TREES = {
    "rgb": "Egocentric_RGB_Videos",
    "depth": "Egocentric_Depth_Videos",
    "camera": "Egocentric_Camera_Parameters",
    "hands": "Hand_Poses",
}


def looks_like_taco(root: str | Path) -> bool:
    """Cheap check: ``root`` holds ``Hand_Poses/`` or ``Egocentric_Camera_Parameters/``."""
    p = Path(root)
    return (p / TREES["hands"]).is_dir() or (p / TREES["camera"]).is_dir()


def parse_triplet(name: str) -> tuple[str, str, str] | None:
    """``"(stir, spoon, bowl)"`` -> ``("stir", "spoon", "bowl")`` = (action, tool, target), else None."""
    m = re.fullmatch(r"\s*\(\s*([^,()]+?)\s*,\s*([^,()]+?)\s*,\s*([^,()]+?)\s*\)\s*", name)
    return (m.group(1), m.group(2), m.group(3)) if m else None


def instruction(triplet: str) -> str:
    """The clip's language: ``"(stir, spoon, bowl)"`` -> ``"stir the bowl with the spoon"``."""
    t = parse_triplet(triplet)
    if t is None:
        return triplet.strip("() ")
    action, tool, target = t
    return f"{action} the {target} with the {tool}"


@dataclass
class _SeqFiles:
    triplet: str
    name: str
    dirs: dict[str, Path | None]
    rgb: dict[int, Path]
    depth: dict[int, Path]
    cache: dict = field(default_factory=dict)

    def file(self, tree: str, name: str) -> Path | None:
        d = self.dirs.get(tree)
        return d / name if d is not None and (d / name).exists() else None


class TacoReader(BaseSourceReader):
    """Reads TACO sequences (see the module docstring for the layout).

    Options:
        mano_dir: folder with ``MANO_RIGHT.pkl``/``MANO_LEFT.pkl`` (default ``$UNIDEX_MANO_DIR``); required.
    """

    name = NAME
    options = ("mano_dir",)

    def __init__(self, **options: Any) -> None:
        super().__init__(**options)
        self.mano_dir = resolve_mano_dir(self.config.get("mano_dir"))  # fails early, saying where to get MANO

    # -- protocol ---------------------------------------------------------------------------------
    def can_read(self, root: str | Path) -> bool:
        return looks_like_taco(root)

    def find_sequences(self, root: Path) -> list[Sequence]:
        keys: dict[tuple[str, str], dict[str, Path]] = {}
        for tree, folder in TREES.items():
            for trip_dir in subdirs(root / folder):
                for seq_dir in subdirs(trip_dir):
                    keys.setdefault((trip_dir.name, seq_dir.name), {})[tree] = seq_dir
        out = []
        for (trip, name), dirs in keys.items():
            files = self._list_files(trip, name, dirs)
            main = next(dirs[t] for t in ("hands", "camera", "rgb", "depth") if t in dirs)
            sid = self.relative_id(root, main)
            action = parse_triplet(trip)
            meta = {"triplet": trip, "session": name, "root": str(root),
                    **({"action": action[0], "tool": action[1], "target": action[2]} if action else {})}
            n = self._num_frames(files, quiet=True)
            seq = Sequence(sid, main, NAME, n, self._video(files)[0], meta)
            self.keep_parsed(seq, files)  # bounded like every parsed sequence (parse_cache_size)
            out.append(seq)
        return out

    @staticmethod
    def _list_files(trip: str, name: str, dirs: dict[str, Path]) -> _SeqFiles:
        rgb_dir = dirs.get("rgb")
        depth_dir = dirs.get("depth")
        return _SeqFiles(
            trip, name, dict(dirs),
            numbered_files(rgb_dir / "colorframes", ("jpg", "png")) if rgb_dir else {},
            numbered_files(depth_dir / "depthframes", ("png",)) if depth_dir else {},
        )

    def sequence_clips(self, seq: Sequence) -> Iterator[Clip]:
        files = self._seq_files(seq)
        n = self._num_frames(files)
        fps = self._video(files)[0]
        yield Clip(seq, "000", 0, n, instruction(files.triplet), fps, lambda: self._frames(seq, files))

    def check_sequence(self, seq: Sequence) -> list[Problem]:
        files = self._seq_files(seq)
        sid = seq.id
        out: list[Problem] = []

        def err(msg: str, sev: str = "error") -> None:
            out.append(Problem(sid, sev, msg))  # type: ignore[arg-type]

        if parse_triplet(files.triplet) is None:
            err(f"folder name '{files.triplet}' is not an '(action, tool, target)' triplet; language is the raw name",
                "warning")
        try:
            n = self._num_frames(files)
        except InputError as e:
            return out + [Problem(sid, "error", str(e))]
        try:
            self._K(files)
        except InputError as e:
            err(str(e))
        _, video_problem = self._video(files)
        if video_problem:
            err(video_problem, "warning")
        for kind, frames, what in (("rgb", files.rgb, "colorframes"), ("depth", files.depth, "depthframes")):
            if not frames:
                src = files.file(kind, "color.mp4" if kind == "rgb" else "egocentric_depth.avi")
                hint = f" ({src.name} present: decode it with the ffmpeg command of the TACO README)" if src else ""
                err(f"no decoded {what}/ frames{hint}", "warning")
            elif set(frames) != set(range(n)):
                err(f"{what}/ has {len(frames)} frames (indices {min(frames)}..{max(frames)}) but the camera has {n} "
                    f"extrinsics; like the official toolkit the images of this sequence are not used (lost frames)")
        if files.depth and set(files.depth) == set(range(n)):
            out.extend(self._check_depth_unit(sid, files.depth[0]))

        def side_params(side: str):
            (params, _), problems = self._hand_params(files, side, n)
            return params, problems

        return out + mano_hand_problems(sid, side_params, self.mano_dir)

    # -- files --------------------------------------------------------------------------------------
    def _seq_files(self, seq: Sequence) -> _SeqFiles:
        """The sequence's files and parsed arrays, kept for the ``parse_cache_size`` sequences used last."""
        return self.per_sequence(seq, self._locate)

    def _locate(self, seq: Sequence) -> _SeqFiles:
        """List one sequence's files again (it was pushed out of the cache, or comes from another process)."""
        meta = self.sequence_meta(seq, ("root", "triplet", "session"))
        root, trip, name = Path(meta["root"]), str(meta["triplet"]), str(meta["session"])
        dirs = {tree: root / folder / trip / name for tree, folder in TREES.items()
                if (root / folder / trip / name).is_dir()}
        if not dirs:
            raise InputError(f"taco: sequence '{seq.id}' is no longer under {root}")
        return self._list_files(trip, name, dirs)

    def _extrinsics(self, files: _SeqFiles) -> np.ndarray:
        """``(n, 4, 4)`` world -> camera, validated."""
        if "ext" in files.cache:
            return files.cache["ext"]
        p = files.file("camera", "egocentric_frame_extrinsic.npy")
        if p is None:
            raise InputError(f"{TREES['camera']}/{files.triplet}/{files.name}/egocentric_frame_extrinsic.npy not found "
                             "(per-frame world -> camera extrinsics)")
        try:
            E = np.asarray(np.load(p, allow_pickle=False), dtype=np.float64)
        except (OSError, ValueError) as e:
            raise InputError(f"{p}: not a readable .npy array ({e})") from e
        if E.ndim != 3 or E.shape[1:] != (4, 4) or len(E) == 0:
            raise InputError(f"{p}: expected (N, 4, 4) world -> camera matrices, got shape {E.shape}")
        R = E[:, :3, :3]
        if not np.isfinite(E).all() or not np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-4):
            raise InputError(f"{p}: the rotations are not orthonormal (wrong file or unit?)")
        if np.abs(E[:, :3, 3]).max() > 100.0:
            raise InputError(f"{p}: camera translations up to {np.abs(E[:, :3, 3]).max():.4g}; TACO stores metres "
                             "(wrong unit?)")
        files.cache["ext"] = E
        return E

    @overload
    def _num_frames(self, files: _SeqFiles, quiet: Literal[False] = False) -> int: ...
    @overload
    def _num_frames(self, files: _SeqFiles, quiet: Literal[True]) -> int | None: ...
    def _num_frames(self, files: _SeqFiles, quiet: bool = False) -> int | None:
        try:
            return len(self._extrinsics(files))
        except InputError:
            if quiet:
                return None
            raise

    def _video(self, files: _SeqFiles) -> tuple[float, str | None]:
        """(fps, problem): the frame rate from ``color.mp4``'s headers, else TACO's documented 30 fps."""
        if "video" in files.cache:
            return files.cache["video"]
        from unidex_core.sources.mp4 import mp4_info

        p = files.file("rgb", "color.mp4")
        res: tuple[float, str | None] = (DOCUMENTED_FPS, None)
        if p is not None:
            try:
                info = mp4_info(p)
                files.cache["video_info"] = info
                res = (info.fps, None)
            except InputError as e:
                res = (DOCUMENTED_FPS, f"{e}; using TACO's documented {DOCUMENTED_FPS:g} fps")
        files.cache["video"] = res
        return res

    def _K(self, files: _SeqFiles) -> np.ndarray:
        p = files.file("camera", "egocentric_intrinsic.txt")
        if p is None:
            raise InputError(f"{TREES['camera']}/{files.triplet}/{files.name}/egocentric_intrinsic.txt not found")
        try:
            K = np.loadtxt(p, dtype=np.float64)
        except (OSError, ValueError) as e:
            raise InputError(f"{p}: not a 3x3 matrix of numbers ({e})") from e
        if K.shape != (3, 3) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise InputError(f"{p}: expected a 3x3 intrinsics matrix with positive focal lengths, got shape {K.shape}")
        return K

    @staticmethod
    def _check_depth_unit(sid: str, path: Path) -> list[Problem]:
        from unidex_core.sources.images import check_depth_unit

        return check_depth_unit(sid, path, DEPTH_UNITS_PER_METRE, "uint16 in 0.25 mm", "TACO")

    # -- hands --------------------------------------------------------------------------------------
    def _hand_params(self, files: _SeqFiles, side: str, n: int):
        """Per frame ``(pose48, trans3)`` or None, the betas, and ``[(severity, message)]``."""
        key = ("params", side, n)
        if key in files.cache:
            return files.cache[key]
        params: list[tuple[np.ndarray, np.ndarray] | None] = [None] * n
        problems: list[tuple[str, str]] = []
        result: tuple[tuple[list[tuple[np.ndarray, np.ndarray] | None], np.ndarray | None], list[tuple[str, str]]]
        result = ((params, None), problems)
        pose_file = files.file("hands", f"{side}_hand.pkl")
        shape_file = files.file("hands", f"{side}_hand_shape.pkl")
        if pose_file is None:
            problems.append(("warning", f"no {side}_hand.pkl: the {side} hand is absent"))
            files.cache[key] = result
            return result
        try:
            data = read_param_pickle(pose_file, allow_torch=True)
            if not isinstance(data, dict):
                raise InputError(f"{pose_file}: expected a dict keyed by 5-digit frame numbers, "
                                 f"got {type(data).__name__}")
            if shape_file is None:
                raise InputError(f"{side}_hand_shape.pkl not found (the hand's MANO shape)")
            shape = read_param_pickle(shape_file, allow_torch=True)
            if not isinstance(shape, dict) or "hand_shape" not in shape:
                raise InputError(f"{shape_file}: expected a dict with 'hand_shape'")
            betas = as_float_array(shape["hand_shape"], 10, f"{shape_file}: hand_shape")
        except UnidexError as e:
            problems.append(("error", f"{side} hand: {e}"))
            files.cache[key] = result
            return result
        bad: list[str] = []
        for i in range(n):
            entry = data.get(f"{i + 1:05d}")  # 1-based keys
            if entry is None:
                continue
            try:
                pose = as_float_array(entry["hand_pose"], 48, f"frame {i + 1:05d} hand_pose")
                trans = as_float_array(entry["hand_trans"], 3, f"frame {i + 1:05d} hand_trans")
            except (KeyError, TypeError, UnidexError) as e:
                bad.append(f"{e}")
                continue
            if np.linalg.norm(trans) > 50.0:
                bad.append(f"frame {i + 1:05d} hand_trans {trans.round(2).tolist()} is far from the origin; "
                           "TACO stores metres (wrong unit?)")
                continue
            params[i] = (pose, trans)
        if bad:
            problems.append(("error", f"{pose_file.name}: {len(bad)} bad frame(s), first: {bad[0]}"))
        extra = [k for k in data if not (isinstance(k, str) and k.isdigit() and 1 <= int(k) <= n)]
        if extra:
            problems.append(("warning", f"{pose_file.name}: {len(extra)} key(s) outside frames 00001..{n:05d} "
                                        f"(e.g. {extra[0]!r}); they are ignored"))
        result = ((params, betas), problems)
        files.cache[key] = result
        return result

    def _hands_world(self, files: _SeqFiles, side: str, n: int):
        (params, betas), _ = self._hand_params(files, side, n)
        kp, T, valid = mano_frames(side, self.mano_dir, MANO_SETTINGS,
                                   [None if p is None else (p[0], betas, p[1]) for p in params])
        T[valid] = taco_wrist_frame(kp[valid])  # TACO's wrist convention, not MANO's global orient
        return kp, T, valid

    # -- frames -------------------------------------------------------------------------------------
    def _frames(self, seq: Sequence, files: _SeqFiles) -> Iterator[Frame]:
        from unidex_core.sources.images import image_size

        E = self._extrinsics(files)
        n = len(E)
        T_world_camera = invert_transform(E)
        fps = self._video(files)[0]
        use_rgb = bool(files.rgb) and set(files.rgb) == set(range(n))
        use_depth = bool(files.depth) and set(files.depth) == set(range(n))
        if use_rgb:
            size = image_size(files.rgb[0])
        elif use_depth:
            size = image_size(files.depth[0])
        else:
            size = files.cache["video_info"].size if "video_info" in files.cache else DEFAULT_SIZE
        K = self._K(files)
        native = files.cache["video_info"].size if "video_info" in files.cache else None
        if native and all(native) and tuple(native) != tuple(size):
            K = scale_intrinsics(K, native, size)  # frames decoded at another size than the video
        hands = {side: self._hands_world(files, side, n) for side in ("left", "right")}
        for i in range(n):
            obs = {s: (HandObs(kp[i], T[i], True) if v[i] else HandObs.missing()) for s, (kp, T, v) in hands.items()}
            yield Frame(
                index=i,
                timestamp_s=i / fps,
                T_world_camera=T_world_camera[i],
                K=K,
                image_size=size,
                hands=obs,
                rgb=rgb_loader(files.rgb[i]) if use_rgb else None,
                # resized to the colour image as UniDex's loader does
                depth=depth_loader(files.depth[i], DEPTH_UNITS_PER_METRE, size) if use_depth else None,
                key=f"{i:05d}",
            )
