"""UniDex-Cap reader: a capture session = Vision Pro tracking + RealSense (L515) RGB-D, calibrated and synchronised.

A session is a folder holding a Vision Pro recording (``tracking.jsonl`` of the Tracking Streamer app, or
avp_stream samples ``avp*.pkl`` / ``avp*.npz``, see :mod:`.vision_pro`) and RealSense frames in the
saved-frames layout (``color/``, ``depth/``, ``intrinsics.json``, ``timestamps.csv``, see :mod:`.realsense`).
Optional: ``calibration.json`` (the rig calibration, :mod:`.calibration`) and ``task.txt`` (the language
instruction, first line). A root may hold several sessions (found up to 3 levels down).

Per RealSense frame the reader takes the Vision Pro sample nearest in time (after adding ``clock_offset``
to the Vision Pro clock); frames with no sample within ``max_skew`` are dropped and reported. Poses go
through the rig calibration, ``P_RS = T_RS_VP @ P_VP``: the frame's world is avp_stream's Z-up world, and
the RealSense camera sits at ``T_world_RS = T_world_head(t) @ inv(T_RS_VP)`` (``mount = "head"``) or
``inv(T_RS_VP)`` (``mount = "world"``), so camera-frame keypoints are exactly ``T_RS_VP @ P_VP``.

Options (keyword, strings accepted as the CLI's ``--option KEY=VALUE`` gives them):

* ``calibration`` — rig calibration file (default: ``<session>/calibration.json``, then the user's
  ``unidex-cap__T_RS_VP.json``, else identity with a warning); ``mount`` — ``head`` / ``world``
  (default: the calibration's).
* ``robot_camera`` — JSON pose of the robot camera in the RealSense frame (:mod:`.viewpoint`): frames are
  re-rendered there and carry it as their camera.
* ``speed`` (default 1) and ``fps`` (default: RealSense rate x speed) — temporal resampling to
  teleoperation speed: output frame ``k`` shows the capture at ``t0 + k * speed / fps``; the clip's fps is
  ``fps``. ``speed=0.5`` keeps every frame and halves the frame rate (motion plays 2x slower); ``fps=15``
  on a 30 fps capture keeps every second frame. Settings that would repeat frames are refused.
* ``max_skew`` (s, default 0.02), ``clock_offset`` (s, default 0), ``vp_fps`` (for avp_stream samples
  stored without timestamps), ``vp_clock`` (``auto`` / ``relative`` / ``system``: which ``tracking.jsonl``
  clock; ``auto`` takes ``systemTime`` when the RealSense timestamps are unix times).
* ``wrist_frame`` — ``keypoints`` (default: the library's palm frame from the 21 keypoints, which the hands'
  ``default`` retargeting offsets are made for) or ``vision_pro`` (ARKit's wrist transform as tracked;
  calibrate the per-hand offsets for it).
* ``language`` — instruction for the session's clip (default: ``task.txt``).

Every choice and figure (calibration, mount, robot camera, speed, fps, skew, drops) is in
``Sequence.meta`` of the clips and in :meth:`UnidexCapReader.dataset_metadata`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core.errors import InputError
from unidex_core.geometry import invert_transform
from unidex_core.sources import (
    BaseSourceReader,
    Clip,
    Frame,
    HandObs,
    Problem,
    Sequence,
    walk_dirs,
    wrist_frame_from_keypoints,
)
from unidex_sources.unidex_cap import SPEC

__all__ = ["UnidexCapReader", "NAME", "VP_PATTERNS", "SyncedSession", "find_vision_pro_file"]

NAME = SPEC.name  # the source id has one owner: the spec in unidex_sources/unidex_cap/__init__.py
MAX_DEPTH = 3
VP_PATTERNS = ("tracking.jsonl", "avp*.pkl", "avp*.pickle", "avp*.npz", "vision_pro*.pkl", "vision_pro*.npz")
"""Vision Pro recording names, in order of preference."""
DEFAULT_MAX_SKEW_S = 0.02
WRIST_FRAMES = ("keypoints", "vision_pro")
VP_CLOCKS = ("auto", "relative", "system")


def find_vision_pro_file(d: Path) -> list[Path]:
    """Vision Pro recordings in folder ``d``, most preferred first."""
    out: list[Path] = []
    for pat in VP_PATTERNS:
        out += sorted(p for p in d.glob(pat) if p.is_file() and p not in out)
    return out


def _has_frames(d: Path) -> bool:
    return (d / "color").is_dir() or (d / "depth").is_dir()


def _few(items, k: int = 5) -> str:
    items = list(items)
    return ", ".join(map(str, items[:k])) + (f" and {len(items) - k} more" if len(items) > k else "")


@dataclass
class SyncedSession:
    """A session after synchronisation and resampling (``n`` kept frames)."""

    rs: Any  # RealSenseFrames
    vp: Any  # VisionProTrack
    rs_index: np.ndarray  # (n,) into rs.stems
    vp_index: np.ndarray  # (n,) into the Vision Pro samples
    skew_s: np.ndarray  # (n,) |t_rs - t_vp|
    calibration: Any  # CapCalibration
    calibration_source: str
    mount: str
    T_world_RS: np.ndarray  # (n, 4, 4)
    fps_source: float
    fps: float
    language: str | None
    meta: dict = field(default_factory=dict)
    problems: list[Problem] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.rs_index)

    def T_VP_world(self, k: int) -> np.ndarray:
        """``(4, 4)``: avp_stream world -> the calibrated Vision Pro frame at kept frame ``k``."""
        if self.mount == "head":
            return invert_transform(self.vp.head[self.vp_index[k]])
        return np.eye(4)

    def joints_vp(self, k: int, side: str) -> np.ndarray:
        """``(25, 3)`` Vision Pro joint positions in the calibrated VP frame (NaN when not tracked)."""
        from unidex_core.geometry import transform_points

        J = self.vp.joints[side][self.vp_index[k], :, :3, 3]
        return transform_points(self.T_VP_world(k), J[None])[0]


def _num(name: str, value, lo: float | None = None, hi: float | None = None, positive: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"option '{name}': '{value}' is not a number") from None
    if not np.isfinite(v) or (positive and v <= 0) or (lo is not None and v < lo) or (hi is not None and v > hi):
        rng = "> 0" if positive else f"in [{lo}, {hi}]"
        raise InputError(f"option '{name}': {v:g} is out of range (must be {rng})")
    return v


def _choice(name: str, value, choices) -> str:
    v = str(value)
    if v not in choices:
        from unidex_core.errors import UnknownNameError

        raise UnknownNameError(f"value of option '{name}'", v, choices)
    return v


class UnidexCapReader(BaseSourceReader):
    """Reader of UniDex-Cap capture sessions (Vision Pro + RealSense)."""

    name = NAME
    options = ("calibration", "mount", "robot_camera", "speed", "fps", "max_skew", "clock_offset", "vp_fps",
               "vp_clock", "wrist_frame", "language")

    def __init__(self, **options) -> None:
        super().__init__(**options)
        c = self.config
        self.speed = _num("speed", c.get("speed", 1.0), positive=True)
        self.fps = _num("fps", c["fps"], positive=True) if "fps" in c else None
        self.max_skew = _num("max_skew", c.get("max_skew", DEFAULT_MAX_SKEW_S), lo=0.0, hi=10.0)
        self.clock_offset = _num("clock_offset", c.get("clock_offset", 0.0))
        self.vp_fps = _num("vp_fps", c["vp_fps"], positive=True) if "vp_fps" in c else None
        self.vp_clock = _choice("vp_clock", c.get("vp_clock", "auto"), VP_CLOCKS)
        self.wrist_frame = _choice("wrist_frame", c.get("wrist_frame", "keypoints"), WRIST_FRAMES)
        from unidex_sources.unidex_cap.calibration import MOUNTS

        self.mount = _choice("mount", c["mount"], MOUNTS) if "mount" in c else None
        self.robot_camera = None
        if "robot_camera" in c:
            from unidex_sources.unidex_cap.viewpoint import load_robot_camera

            self.robot_camera = load_robot_camera(c["robot_camera"])
        self._calibration = None
        if "calibration" in c:
            from unidex_sources.unidex_cap.calibration import CapCalibration, load_cap_calibration

            cal = c["calibration"]
            self._calibration = (cal, "(given)") if isinstance(cal, CapCalibration) else \
                (load_cap_calibration(cal), str(Path(cal)))

    # -- discovery --------------------------------------------------------------------------------
    @staticmethod
    def is_session(d: Path) -> bool:
        return _has_frames(d) and bool(find_vision_pro_file(d))

    def can_read(self, root) -> bool:
        root = Path(root)
        return root.is_dir() and any(self.is_session(d) for d in walk_dirs(root, MAX_DEPTH))

    def find_sequences(self, root: Path) -> list[Sequence]:
        out = []
        for d in walk_dirs(root, MAX_DEPTH):
            if self.is_session(d):
                vp = find_vision_pro_file(d)
                out.append(Sequence(self.relative_id(root, d), d.resolve(), NAME,
                                    meta={"vision_pro_file": vp[0].name}))
        return out

    # -- loading ----------------------------------------------------------------------------------
    def _resolve_calibration(self, session: Path):
        from unidex_sources.unidex_cap.calibration import (
            default_cap_calibration_path,
            identity_calibration,
            load_cap_calibration,
        )

        if self._calibration is not None:
            return self._calibration[0], self._calibration[1], []
        own = session / "calibration.json"
        if own.is_file():
            return load_cap_calibration(own), str(own), []
        user = default_cap_calibration_path()
        if user.is_file():
            return load_cap_calibration(user), str(user), []
        cal = identity_calibration(self.mount or "head")
        return cal, "identity", [("warning", "no rig calibration (option 'calibration', calibration.json in the "
                                             f"session, or {user}): T_RS_VP = identity; run unidex cap-calibrate")]

    def synced(self, seq: Sequence) -> SyncedSession:
        """The synchronised, resampled session (cached per folder)."""
        return self.per_sequence(seq, self._sync)

    def _vp_times(self, vp, rs_times: np.ndarray) -> tuple[np.ndarray, str]:
        if vp.format == "jsonl" and vp.system_time_s is not None and (
                self.vp_clock == "system" or (self.vp_clock == "auto" and np.nanmedian(rs_times) > 1e8)):
            return vp.system_time_s, "systemTime"
        if self.vp_clock == "system":
            raise InputError(f"{vp.path}: option vp_clock=system but the recording has no systemTime")
        if vp.timestamp_s is not None:
            return vp.timestamp_s, "timestamp"
        if self.vp_fps is not None:
            return np.arange(len(vp), dtype=np.float64) / self.vp_fps, f"index / vp_fps ({self.vp_fps:g})"
        raise InputError(f"{vp.path}: the Vision Pro samples carry no timestamp; store a 'timestamp' (s) per "
                         "sample (unidex cap-record does) or pass the option vp_fps=<rate>")

    def _resample(self, t: np.ndarray, fps_src: float) -> tuple[np.ndarray, float]:
        """Indices of the RealSense frames kept for the output rate, and that rate."""
        fps_out = self.fps if self.fps is not None else fps_src * self.speed
        step = self.speed / fps_out  # capture seconds per output frame
        if step < 0.999 / fps_src:
            raise InputError(f"speed {self.speed:g} with fps {fps_out:g} needs a capture frame every "
                             f"{step * 1e3:.1f} ms "
                             f"but the RealSense gives one every {1e3 / fps_src:.1f} ms (frames would repeat); "
                             f"use fps <= {fps_src * self.speed:g}")
        if abs(step * fps_src - 1.0) < 1e-3 or len(t) < 2:
            return np.arange(len(t)), fps_out
        targets = np.arange(t[0], t[-1] + 0.5 / fps_src, step)
        j = np.clip(np.searchsorted(t, targets), 1, len(t) - 1)
        nearest = np.where(np.abs(t[j - 1] - targets) <= np.abs(t[j] - targets), j - 1, j)
        return np.unique(nearest), fps_out

    def _sync(self, seq: Sequence) -> SyncedSession:
        from unidex_sources.unidex_cap.realsense import load_saved_frames
        from unidex_sources.unidex_cap.vision_pro import load_vision_pro

        session = Path(seq.path)
        problems: list[Problem] = []

        def problem(sev: str, msg: str) -> None:
            problems.append(Problem(seq.id, sev, msg))  # type: ignore[arg-type]

        rs = load_saved_frames(session)
        for sev, msg in rs.problems:
            problem(sev, msg)
        files = find_vision_pro_file(session)
        if not files:
            raise InputError(f"{session}: no Vision Pro recording ({', '.join(VP_PATTERNS)})")
        if len(files) > 1:
            problem("warning", f"several Vision Pro recordings ({_few(p.name for p in files)}); using {files[0].name}")
        vp = load_vision_pro(files[0])
        for msg in vp.problems:
            problem("warning", msg)
        cal, cal_src, cal_probs = self._resolve_calibration(session)
        for sev, msg in cal_probs:
            problem(sev, msg)
        mount = self.mount or cal.mount
        if self.mount is not None and cal_src != "identity" and cal.mount != self.mount:
            raise InputError(f"option mount={self.mount} but the rig calibration {cal_src} was made for "
                             f"mount '{cal.mount}'")
        if len(rs.stems) == 0:
            raise InputError(f"{session}: no RealSense frame has a timestamp")
        fps_src = rs.fps or 30.0
        keep, fps_out = self._resample(rs.timestamp_s, fps_src)
        t_vp, clock = self._vp_times(vp, rs.timestamp_s)
        t_vp = t_vp + self.clock_offset
        have = np.flatnonzero(np.isfinite(t_vp))
        if len(have) == 0:
            raise InputError(f"{vp.path}: no Vision Pro sample has a usable timestamp")
        order = have[np.argsort(t_vp[have], kind="stable")]
        ts = t_vp[order]
        t_rs = rs.timestamp_s[keep]
        j = np.clip(np.searchsorted(ts, t_rs), 1, max(1, len(ts) - 1)) if len(ts) > 1 else np.zeros(len(t_rs), int)
        if len(ts) > 1:
            j = np.where(np.abs(ts[j - 1] - t_rs) <= np.abs(ts[j] - t_rs), j - 1, j)
        skew = np.abs(ts[j] - t_rs)
        vp_idx = order[j]
        ok = skew <= self.max_skew
        if (~ok).any():
            bad = [rs.stems[i] for i in keep[~ok]]
            msg = (f"{len(bad)} of {len(keep)} RealSense frame(s) dropped: no Vision Pro sample within max_skew "
                   f"{self.max_skew * 1e3:g} ms (worst {skew[~ok].max() * 1e3:.1f} ms; frames {_few(bad)})")
            if not ok.any():
                gap = float(t_rs[0] - ts[0])
                msg += (f"; the streams start {gap:.3f} s apart: if that is a clock offset, pass clock_offset={gap:.3f}"
                        + (" (or try vp_clock=system / relative)" if vp.format == "jsonl" else ""))
                problem("error", msg)
            else:
                problem("warning", msg)
        if mount == "head":
            no_head = ok & ~np.isfinite(vp.head[vp_idx]).all(axis=(1, 2))
            if no_head.any():
                problem("error", f"{int(no_head.sum())} frame(s) dropped: their Vision Pro sample has no head pose "
                                 "(mount 'head' needs it)")
                ok &= ~no_head
        keep, vp_idx, skew = keep[ok], vp_idx[ok], skew[ok]
        T_inv = invert_transform(cal.matrix())
        T_world_RS = vp.head[vp_idx] @ T_inv if mount == "head" else np.broadcast_to(T_inv, (len(keep), 4, 4)).copy()
        language = self.config.get("language")
        if language is None and (session / "task.txt").is_file():
            lines = [x.strip() for x in (session / "task.txt").read_text(encoding="utf-8").splitlines() if x.strip()]
            language = lines[0] if lines else None
        meta = {
            "vision_pro_file": files[0].name,
            "vision_pro_format": vp.format,
            "vision_pro_clock": clock,
            "mount": mount,
            "calibration": {"file": cal_src, "method": cal.method, "T_RS_VP": cal.matrix().tolist()},
            "robot_camera": None if self.robot_camera is None else self.robot_camera.describe(),
            "speed": self.speed,
            "fps": fps_out,
            "source_fps": fps_src,
            "max_skew_s": self.max_skew,
            "clock_offset_s": self.clock_offset,
            "skew_ms_max": float(skew.max() * 1e3) if len(skew) else None,
            "frames_captured": len(rs.stems),
            "frames_kept": int(len(keep)),
            "frames_dropped_unsynchronised": int((~ok).sum()),
            "wrist_frame": self.wrist_frame,
        }
        return SyncedSession(rs, vp, keep, vp_idx, skew, cal, cal_src, mount, T_world_RS, fps_src, fps_out, language,
                             meta, problems)

    # -- frames -----------------------------------------------------------------------------------
    def _camera(self, s: SyncedSession, k: int) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
        T = s.T_world_RS[k]
        if self.robot_camera is None:
            return T, s.rs.K, s.rs.image_size
        rc = self.robot_camera
        K = rc.K if rc.K is not None else s.rs.K
        size = rc.size if rc.size is not None else s.rs.image_size
        return T @ rc.T_RS_camera, K, size

    def _frame(self, s: SyncedSession, k: int) -> Frame:
        i, j = int(s.rs_index[k]), int(s.vp_index[k])
        stem = s.rs.stems[i]
        T_world_camera, K, size = self._camera(s, k)
        hands = {}
        for side in ("left", "right"):
            if not s.vp.valid(side)[j]:
                hands[side] = HandObs.missing()
                continue
            kp = s.vp.keypoints(side)[j]
            T_world_hand = (wrist_frame_from_keypoints(kp, side) if self.wrist_frame == "keypoints"
                            else s.vp.wrist[side][j])
            hands[side] = HandObs(kp, T_world_hand, True)
        cpath, dpath = s.rs.color.get(stem), s.rs.depth.get(stem)
        rgb: Callable[[], np.ndarray] | None = partial(_read_rgb, cpath) if cpath is not None else None
        depth: Callable[[], np.ndarray] | None = (partial(_read_depth, dpath, s.rs.depth_scale, s.rs.image_size)
                                                  if dpath is not None else None)
        if self.robot_camera is not None and depth is not None:
            warp = _Warp(rgb, depth, s.rs.K, invert_transform(self.robot_camera.T_RS_camera), K, size)
            rgb, depth = (warp.rgb if rgb is not None else None), warp.depth
        return Frame(index=k, timestamp_s=float(s.rs.timestamp_s[i]), T_world_camera=T_world_camera, K=K,
                     image_size=size, hands=hands, rgb=rgb, depth=depth, key=stem)

    def sequence_clips(self, seq: Sequence) -> Iterator[Clip]:
        s = self.synced(seq)
        n = len(s)
        if n == 0:
            return
        seq = Sequence(seq.id, seq.path, seq.source, n, s.fps, {**seq.meta, **s.meta})

        def frames(start: int, end: int) -> Iterator[Frame]:
            for k in range(start, end):
                yield self._frame(s, k)

        yield Clip(seq, "000", 0, n, s.language, s.fps, partial(frames, 0, n))

    def check_sequence(self, seq: Sequence) -> list[Problem]:
        s = self.synced(seq)
        out = list(s.problems)
        if len(s) and not any(s.vp.valid(side)[s.vp_index].any() for side in ("left", "right")):
            out.append(Problem(seq.id, "error", "no kept frame has a tracked hand"))
        first = next((s.rs.depth[st] for st in s.rs.stems if st in s.rs.depth), None)
        if first is not None:
            from unidex_core.sources.images import check_depth_unit

            out.extend(check_depth_unit(seq.id, first, 1.0 / s.rs.depth_scale,
                                        f"uint16 in units of depth_scale {s.rs.depth_scale:g} m", "UniDex-Cap"))
        return out

    def dataset_metadata(self, root) -> dict[str, dict]:
        """Per sequence id, the capture settings and figures (what ``Sequence.meta`` of its clips holds)."""
        out = {}
        for seq in self.sequences(root):
            try:
                out[seq.id] = dict(self.synced(seq).meta)
            except InputError as err:
                out[seq.id] = {"error": str(err)}
        return out


def _read_rgb(path: Path) -> np.ndarray:
    from unidex_core.sources.images import read_rgb

    return read_rgb(path)


def _read_depth(path: Path, scale: float, size: tuple[int, int]) -> np.ndarray:
    from unidex_core.sources.images import read_depth, resize_nearest

    d = read_depth(path, 1.0 / scale)
    return resize_nearest(d, size) if d.shape[::-1] != tuple(size) else d


class _Warp:
    """Lazy re-rendering of one frame's RGB-D into the robot camera (computed once for both loaders)."""

    def __init__(self, rgb, depth, K_src, T_dst_src, K_dst, size):
        self._rgb, self._depth = rgb, depth
        self._args = (K_src, T_dst_src, K_dst, size)
        self._out = None

    def _run(self):
        if self._out is None:
            from unidex_sources.unidex_cap.viewpoint import reproject_rgbd

            d = self._depth()
            c = self._rgb() if self._rgb is not None else None
            if c is not None and c.shape[:2] != d.shape:
                from unidex_core.sources.images import resize_nearest

                c = resize_nearest(c, d.shape[::-1])
            dd, cc, _ = reproject_rgbd(d, c, *self._args)
            self._out = (dd, cc if c is not None else None)
        return self._out

    def rgb(self):
        return self._run()[1]

    def depth(self):
        return self._run()[0]
