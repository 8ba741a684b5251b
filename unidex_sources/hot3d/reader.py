"""HOT3D reader: the official per-sequence release layout, hands from UmeTrack (no MANO needed).

A sequence is a folder (``<participant>_<hash>/``, e.g. ``Aria/P0003_c701bd11``) with::

    metadata.json                              headset "Aria" | "Quest3", participant, ...
    headset_trajectory.csv                     T_world_device per timestamp (ns, metres, quaternion wxyz)
    umetrack_hand_pose_trajectory.jsonl        per line: timestamp_ns, hand_poses {"0": left, "1": right}
                                               each {wrist_xform{t_xyz, q_wxyz}, joint_angles[22], hand_confidence}
    umetrack_hand_user_profile.json            the subject's hand model (mm)
    prompt.txt                                 optional: "<instruction> <start_ns> <end_ns>" per line
    RGB/<timestamp_ns>.jpg|png                 optional pre-extracted images (recording.vrs is not read)
    intrinsics/intrinsics.txt                  optional, with RGB/: "<name>: [fx fy]" / "[cx cy]" / "[w h]"
    cam_extrinsic/<timestamp_ns>.txt           optional, with RGB/: 4x4 T_world_camera (OpenCV camera)

Frames are the hand-trajectory timestamps of one camera stream (default the Aria RGB stream
``214-1``, option ``stream``; see :class:`Hot3DReader`). Keypoints and wrist poses are in the HOT3D world frame
(metres). ``T_world_hand`` is the UmeTrack wrist transform as stored. Without pre-extracted images
there is no camera calibration (it lives in ``recording.vrs``): ``T_world_camera`` is then the
headset pose ``T_world_device`` and ``K`` is NaN, and the clip's ``sequence.meta["reference_frame"]``
says so (:data:`HEADSET_FRAME`; the camera frame only where ``cam_extrinsic/`` covers every frame).
HOT3D has no depth.
"""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from unidex_core.errors import InputError
from unidex_core.geometry import make_transform, rotation_from_quaternion
from unidex_core.sources import (
    BaseSourceReader,
    Clip,
    Frame,
    HandObs,
    Problem,
    Sequence,
    intrinsics_matrix,
    walk_dirs,
)
from unidex_sources.hot3d import SPEC, umetrack

__all__ = ["Hot3DReader", "HAND_KEYS", "HEADSET_FRAME", "rotation_from_quat_wxyz", "MAX_DEPTH"]

NAME = SPEC.name  # the source id has one owner: the spec in unidex_sources/hot3d/__init__.py
HAND_KEYS = {"0": "left", "1": "right"}
UMETRACK_FILE = "umetrack_hand_pose_trajectory.jsonl"
MANO_FILE = "mano_hand_pose_trajectory.jsonl"
PROFILE_FILE = "umetrack_hand_user_profile.json"
HEADSET_FILE = "headset_trajectory.csv"
HEADSET_HEADER = ("object_uid", "timestamp[ns]", "t_wo_x[m]", "t_wo_y[m]", "t_wo_z[m]",
                  "q_wo_w", "q_wo_x", "q_wo_y", "q_wo_z")
MAX_DEPTH = 4
"""How many folder levels below the root are searched for sequences."""
STREAM_FILE = "masks/mask_hand_pose_available.csv"
DEFAULT_STREAM = "214-1"
"""The Aria RGB camera stream: the default (a Quest 3 sequence, which has none, takes its first stream)."""
HEADSET_FRAME = "HOT3D headset device frame (T_world_device of headset_trajectory.csv; not a camera)"
"""What ``Frame.T_world_camera`` is without ``cam_extrinsic/`` (the camera calibration lives in recording.vrs)."""
MIXED_FRAME = "source camera (OpenCV) where cam_extrinsic/<timestamp_ns>.txt exists, else " + HEADSET_FRAME
ALL_STREAMS = "all"
"""Option value keeping every hand-pose timestamp (every camera stream interleaved)."""
HEADSET_TOLERANCE_NS = 20_000_000
"""A headset pose further than this (20 ms) from a hand timestamp counts as missing."""
_IMAGE_EXT = (".jpg", ".jpeg", ".png")


def rotation_from_quat_wxyz(q) -> np.ndarray:
    """``(..., 4)`` quaternions (w, x, y, z: HOT3D's order; normalised) -> ``(..., 3, 3)`` rotations."""
    return rotation_from_quaternion(q, order="wxyz")


@dataclass
class _HandTrack:
    present: np.ndarray  # (N,) bool
    T_world_wrist: np.ndarray  # (N, 4, 4), NaN where absent
    angles: np.ndarray  # (N, 22), NaN where absent
    confidence: np.ndarray  # (N,), NaN where absent
    keypoints: np.ndarray | None = None  # (N, 21, 3)


@dataclass
class _Loaded:
    timestamps_ns: np.ndarray  # (N,) int64
    hands: dict[str, _HandTrack]
    T_world_device: np.ndarray  # (N, 4, 4), NaN where no headset pose
    problems: list[Problem] = field(default_factory=list)
    images: dict[int, Path] = field(default_factory=dict)
    K: np.ndarray | None = None
    image_size: tuple[int, int] = (0, 0)
    cam_dir: Path | None = None
    stream: str = "all"


def _is_sequence(d: Path) -> bool:
    return (d / UMETRACK_FILE).is_file() or (d / MANO_FILE).is_file() or (
        (d / "metadata.json").is_file() and (d / HEADSET_FILE).is_file()
    )


class Hot3DReader(BaseSourceReader):
    """Reader for HOT3D sequences (Aria or Quest 3) in the official release layout.

    Frames follow ``umetrack_hand_pose_trajectory.jsonl`` at the timestamps of one camera stream
    (the hand poses are sampled at the timestamps of every stream, e.g. Aria RGB ``214-1`` and SLAM
    ``1201-1``/``1201-2`` about 0.1 ms apart, which interleaved would look like one 61 fps clip with
    frame pairs 0.1 ms apart); clips follow ``prompt.txt`` when present (else one clip per sequence,
    no language); fps is the mean sample rate of the timestamps kept (30 for Aria RGB).

    Options:
        stream: the camera stream whose timestamps are kept, from
            ``masks/mask_hand_pose_available.csv``; default ``"214-1"`` (Aria RGB; a sequence without
            it takes its first stream, e.g. Quest 3's ``1201-1``); ``"1201-1"`` etc. for another;
            ``"all"`` keeps every timestamp (streams interleaved). Without that file every timestamp
            is kept, with a warning. The stream used is in the clip's ``sequence.meta["stream"]``.
    """

    name = NAME
    options = ("stream",)

    # -- discovery ------------------------------------------------------------------------------
    def can_read(self, root) -> bool:
        root = Path(root)
        if not root.is_dir():
            return False
        return any((d / UMETRACK_FILE).is_file() or (d / MANO_FILE).is_file() for d in walk_dirs(root, MAX_DEPTH))

    def find_sequences(self, root: Path) -> list[Sequence]:
        out = []
        for d in walk_dirs(root, MAX_DEPTH):
            if not _is_sequence(d):
                continue
            meta = {}
            try:
                meta = json.loads((d / "metadata.json").read_text(encoding="utf-8"))
            except (OSError, ValueError):
                pass
            info = {k: meta.get(k) for k in ("headset", "participant_id", "recording_name") if k in meta}
            out.append(Sequence(self.relative_id(root, d), d.resolve(), NAME, meta=info))
        return out

    # -- parsing --------------------------------------------------------------------------------
    def _load(self, seq: Sequence) -> _Loaded:
        return self.per_sequence(seq, self._parse)

    def _parse(self, seq: Sequence) -> _Loaded:
        d = Path(seq.path)
        problems: list[Problem] = []
        hands_file = d / UMETRACK_FILE
        if not hands_file.is_file():
            if (d / MANO_FILE).is_file():
                raise InputError(
                    f"{d}: has {MANO_FILE} but no {UMETRACK_FILE}; the hot3d reader computes keypoints from "
                    "UmeTrack poses (no MANO model needed) - download the sequence's UmeTrack annotations"
                )
            raise InputError(f"{d}: {UMETRACK_FILE} is missing (the hand poses)")
        profile = umetrack.load_profile(d / PROFILE_FILE)
        records = self._read_jsonl(seq, hands_file, problems)
        if not records:
            raise InputError(f"{hands_file}: no readable hand pose line")
        records.sort(key=lambda r: r[0])
        stream, keep = self._select_stream(seq, d, problems)
        if keep is not None:
            records = [r for r in records if r[0] in keep]
            if not records:
                raise InputError(f"{hands_file}: no hand pose at a timestamp of stream '{stream}'")
        ts = np.array([r[0] for r in records], dtype=np.int64)
        n = len(ts)
        hands: dict[str, _HandTrack] = {}
        for hkey, side in HAND_KEYS.items():
            tr = _HandTrack(np.zeros(n, bool), np.full((n, 4, 4), np.nan), np.full((n, umetrack.NUM_JOINTS), np.nan),
                            np.full(n, np.nan))
            for i, (_, poses, line_no) in enumerate(records):
                h = poses.get(hkey)
                if h is None:
                    continue
                try:
                    T, q, conf = self._hand_entry(h)
                except InputError as err:
                    problems.append(Problem(seq.id, "error", f"{hands_file.name} line {line_no}, hand {side}: {err}"))
                    continue
                tr.present[i], tr.T_world_wrist[i], tr.angles[i], tr.confidence[i] = True, T, q, conf
            if tr.present.any():
                far = np.abs(tr.T_world_wrist[tr.present][:, :3, 3]).max()
                if far > 100.0:
                    problems.append(Problem(seq.id, "error",
                                            f"{hands_file.name}: {side} wrist translations reach {far:.3g}; "
                                            "expected metres (this looks like millimetres)"))
                kp = np.full((n, 21, 3), np.nan)
                m = tr.present
                kp[m] = umetrack.unified_keypoints(profile, tr.angles[m], tr.T_world_wrist[m], side)
                tr.keypoints = kp
            hands[side] = tr
        T_world_device = self._headset(seq, d / HEADSET_FILE, ts, problems)
        loaded = _Loaded(ts, hands, T_world_device, problems, stream=stream)
        self._images(seq, d, loaded)
        return loaded

    def _select_stream(self, seq: Sequence, d: Path, problems: list[Problem]) -> tuple[str, set[int] | None]:
        """``(stream name, its timestamps)``; ``None`` timestamps: keep every hand-pose timestamp."""
        stream = self.config.get("stream")
        stream = None if stream is None else str(stream).strip()
        if stream == ALL_STREAMS:
            return ALL_STREAMS, None
        path = d / STREAM_FILE
        if stream is None and not path.is_file():
            problems.append(Problem(seq.id, "warning", f"{STREAM_FILE} is missing, so the camera streams cannot be "
                                                       "told apart: every hand-pose timestamp is kept (streams may "
                                                       "interleave)"))
            return ALL_STREAMS, None
        streams = self._streams(path, stream)
        if stream is None:
            stream = DEFAULT_STREAM if DEFAULT_STREAM in streams else min(streams)
        if stream not in streams:
            from unidex_core.errors import did_you_mean

            raise InputError(f"{path}: no camera stream '{stream}'; streams there: "
                             f"{', '.join(sorted(streams))}{did_you_mean(stream, streams)} (or '{ALL_STREAMS}')")
        return stream, streams[stream]

    @staticmethod
    def _streams(path: Path, stream: str | None) -> dict[str, set[int]]:
        """stream id -> its timestamps, from ``masks/mask_hand_pose_available.csv``."""
        if not path.is_file():
            raise InputError(f"{path} is missing: it maps timestamps to camera streams (option stream='{stream}')")
        out: dict[str, set[int]] = {}
        with open(path, newline="", encoding="utf-8") as f:
            for row in csv.DictReader(f):
                sid = (row.get("stream_id") or "").strip()
                try:
                    t = int(row["timestamp[ns]"])
                except (KeyError, TypeError, ValueError):
                    continue
                if sid:
                    out.setdefault(sid, set()).add(t)
        if not out:
            raise InputError(f"{path}: no 'timestamp[ns],stream_id' rows")
        return out

    @staticmethod
    def _hand_entry(h) -> tuple[np.ndarray, np.ndarray, float]:
        try:
            wx = h["wrist_xform"]
            t = np.asarray(wx["t_xyz"], dtype=np.float64)
            q = np.asarray(wx["q_wxyz"], dtype=np.float64)
            angles = np.asarray(h["joint_angles"], dtype=np.float64)
        except (KeyError, TypeError, ValueError) as err:
            raise InputError(f"needs wrist_xform.t_xyz, wrist_xform.q_wxyz and joint_angles ({err!r})") from None
        if t.shape != (3,) or q.shape != (4,) or np.linalg.norm(q) < 1e-9:
            raise InputError(f"wrist_xform needs 3 translations and a non-zero wxyz quaternion, "
                             f"got {t.shape}/{q.shape}")
        if angles.shape != (umetrack.NUM_JOINTS,):
            raise InputError(f"joint_angles has {angles.size} values, expected {umetrack.NUM_JOINTS}")
        if not (np.isfinite(t).all() and np.isfinite(q).all() and np.isfinite(angles).all()):
            raise InputError("non-finite values")
        conf = float(h.get("hand_confidence", 1.0))
        return make_transform(rotation_from_quat_wxyz(q), t), angles, conf

    @staticmethod
    def _read_jsonl(seq: Sequence, path: Path, problems: list[Problem]) -> list[tuple[int, dict, int]]:
        out = []
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as err:
            raise InputError(f"{path}: cannot read ({err.strerror})") from err
        for line_no, line in enumerate(text.splitlines(), 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
                ts = int(rec["timestamp_ns"])
                poses = rec.get("hand_poses", {})
                if not isinstance(poses, dict):
                    raise TypeError("hand_poses is not an object")
            except (ValueError, KeyError, TypeError) as err:
                kind = "truncated or not valid JSON" if isinstance(err, json.JSONDecodeError) else repr(err)
                problems.append(Problem(seq.id, "error", f"{path.name} line {line_no}: {kind}; line skipped"))
                continue
            out.append((ts, poses, line_no))
        return out

    @staticmethod
    def _headset(seq: Sequence, path: Path, ts: np.ndarray, problems: list[Problem]) -> np.ndarray:
        n = len(ts)
        out = np.full((n, 4, 4), np.nan)
        if not path.is_file():
            problems.append(Problem(seq.id, "warning", f"{path.name} is missing: no headset/camera poses"))
            return out
        rows_t, rows_v = [], []
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header is None or tuple(h.strip() for h in header) != HEADSET_HEADER:
                problems.append(Problem(seq.id, "error", f"{path.name}: header {header} is not "
                                                         f"{','.join(HEADSET_HEADER)}"))
                return out
            for line_no, row in enumerate(reader, 2):
                try:
                    t, vals = int(row[1]), [float(x) for x in row[2:9]]
                    if len(vals) != 7:
                        raise ValueError(f"{len(row)} columns, expected {len(HEADSET_HEADER)}")
                except (ValueError, IndexError) as err:
                    problems.append(Problem(seq.id, "error", f"{path.name} line {line_no}: {err}; row skipped"))
                    continue
                rows_t.append(t)
                rows_v.append(vals)
        if not rows_t:
            problems.append(Problem(seq.id, "error", f"{path.name}: no headset pose rows"))
            return out
        order = np.argsort(rows_t)
        ht = np.asarray(rows_t, dtype=np.int64)[order]
        hv = np.asarray(rows_v, dtype=np.float64)[order]
        T = make_transform(rotation_from_quat_wxyz(hv[:, 3:7]), hv[:, :3])
        j = np.clip(np.searchsorted(ht, ts), 1, len(ht) - 1) if len(ht) > 1 else np.zeros(n, int)
        if len(ht) > 1:
            j = np.where(np.abs(ht[j - 1] - ts) <= np.abs(ht[j] - ts), j - 1, j)
        ok = np.abs(ht[j] - ts) <= HEADSET_TOLERANCE_NS
        out[ok] = T[j[ok]]
        if not ok.all():
            problems.append(Problem(seq.id, "warning", f"{path.name}: no headset pose within 20 ms of "
                                                       f"{int((~ok).sum())} of {n} hand timestamps"))
        return out

    def _images(self, seq: Sequence, d: Path, loaded: _Loaded) -> None:
        rgb = d / "RGB"
        if not rgb.is_dir():
            loaded.problems.append(Problem(seq.id, "warning", "no pre-extracted RGB/ images (recording.vrs is not "
                                                              "read): hands only; T_world_camera is the headset "
                                                              "pose and K is unknown"))
            return
        files = {}
        for p in rgb.iterdir():
            if p.suffix.lower() in _IMAGE_EXT and p.stem.isdigit():
                files[int(p.stem)] = p
        index = {int(t): i for i, t in enumerate(loaded.timestamps_ns)}
        loaded.images = {index[t]: p for t, p in files.items() if t in index}
        missing = len(loaded.timestamps_ns) - len(loaded.images)
        if missing:
            loaded.problems.append(Problem(seq.id, "warning", f"RGB/ has no image for {missing} of "
                                                              f"{len(loaded.timestamps_ns)} hand timestamps"))
        intr = d / "intrinsics" / "intrinsics.txt"
        if intr.is_file():
            try:
                vals = [float(x) for x in re.findall(r"[-+0-9.eE]+", " ".join(
                    line.split(":", 1)[-1] for line in intr.read_text().splitlines() if line.strip()))]
                fx, fy, cx, cy, w, h = vals[:6]
                loaded.K = intrinsics_matrix(fx, fy, cx, cy)
                loaded.image_size = (int(w), int(h))
            except (ValueError, OSError) as err:
                loaded.problems.append(Problem(seq.id, "error", f"{intr}: expected 'name: [fx fy]', "
                                                                f"'name: [cx cy]', 'name: [w h]' lines ({err})"))
        else:
            loaded.problems.append(Problem(seq.id, "warning", "RGB/ without intrinsics/intrinsics.txt: K unknown"))
        if loaded.images and loaded.image_size != (0, 0):
            from unidex_core.sources.images import image_size

            first = loaded.images[min(loaded.images)]
            actual = image_size(first)
            if actual != loaded.image_size:
                from unidex_core.sources import scale_intrinsics

                loaded.K = scale_intrinsics(loaded.K, loaded.image_size, actual)
                loaded.image_size = actual
        cam = d / "cam_extrinsic"
        loaded.cam_dir = cam if cam.is_dir() else None

    # -- frames and clips -----------------------------------------------------------------------
    def _camera(self, loaded: _Loaded, i: int) -> np.ndarray:
        if loaded.cam_dir is not None:
            p = loaded.cam_dir / f"{int(loaded.timestamps_ns[i])}.txt"
            if p.is_file():
                try:
                    T = np.loadtxt(p, dtype=np.float64).reshape(4, 4)
                    return T
                except ValueError:
                    pass
        return loaded.T_world_device[i]

    @staticmethod
    def _reference_frame(loaded: _Loaded) -> str:
        """What ``Frame.T_world_camera`` is: the camera where every frame has its extrinsics, else the headset."""
        from unidex_core.sources import CAMERA_FRAME

        if loaded.cam_dir is None:
            return HEADSET_FRAME
        have = sum((loaded.cam_dir / f"{int(t)}.txt").is_file() for t in loaded.timestamps_ns)
        if have == len(loaded.timestamps_ns):
            return CAMERA_FRAME
        return MIXED_FRAME if have else HEADSET_FRAME

    def _frame(self, loaded: _Loaded, i: int) -> Frame:
        hands = {}
        for side, tr in loaded.hands.items():
            if tr.present[i] and tr.keypoints is not None:
                conf = float(tr.confidence[i])
                hands[side] = HandObs(tr.keypoints[i], tr.T_world_wrist[i], True,
                                      conf if math.isfinite(conf) else None)
            else:
                hands[side] = HandObs.missing()
        rgb = None
        if i in loaded.images:
            from unidex_core.sources.images import read_rgb

            rgb = partial(read_rgb, loaded.images[i])
        K = loaded.K if loaded.K is not None else np.full((3, 3), np.nan)
        return Frame(
            index=i,
            timestamp_s=float(loaded.timestamps_ns[i]) * 1e-9,
            T_world_camera=self._camera(loaded, i),
            K=K,
            image_size=loaded.image_size,
            hands=hands,
            rgb=rgb,
            key=str(int(loaded.timestamps_ns[i])),
        )

    @staticmethod
    def _fps(ts: np.ndarray) -> float:
        if len(ts) < 2:
            return 0.0
        span = float(ts[-1] - ts[0]) * 1e-9
        return (len(ts) - 1) / span if span > 0 else 0.0

    def _prompts(self, seq: Sequence, ts: np.ndarray, problems: list[Problem] | None = None):
        p = Path(seq.path) / "prompt.txt"
        if not p.is_file():
            return None
        out = []
        for line_no, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
            if not line.strip():
                continue
            parts = line.strip().rsplit(" ", 2)
            try:
                text, t0, t1 = parts[0].strip(), int(parts[1]), int(parts[2])
            except (IndexError, ValueError):
                if problems is not None:
                    problems.append(Problem(seq.id, "error", f"prompt.txt line {line_no}: expected "
                                                             "'<instruction> <start_ns> <end_ns>'"))
                continue
            start = int(np.searchsorted(ts, t0, side="left"))
            end = int(np.searchsorted(ts, t1, side="right"))
            if end <= start:
                if problems is not None:
                    problems.append(Problem(seq.id, "warning", f"prompt.txt line {line_no}: no frame between "
                                                               f"{t0} and {t1}"))
                continue
            out.append((text, start, end))
        return out

    def sequence_clips(self, seq: Sequence) -> Iterator[Clip]:
        loaded = self._load(seq)
        ts = loaded.timestamps_ns
        fps = self._fps(ts)
        n = len(ts)
        seq = Sequence(seq.id, seq.path, seq.source, n, fps,
                       {**seq.meta, "stream": loaded.stream, "reference_frame": self._reference_frame(loaded)})
        prompts = self._prompts(seq, ts)
        spans = prompts if prompts else [(None, 0, n)]

        def frames(start: int, end: int) -> Iterator[Frame]:
            for i in range(start, end):
                yield self._frame(loaded, i)

        for k, (text, start, end) in enumerate(spans):
            yield Clip(seq, f"{k:03d}", start, end, text, fps, partial(frames, start, end))

    def check_sequence(self, seq: Sequence) -> list[Problem]:
        loaded = self._load(seq)
        out = list(loaded.problems)
        self._prompts(seq, loaded.timestamps_ns, out)
        for side, tr in loaded.hands.items():
            if not tr.present.any():
                out.append(Problem(seq.id, "warning", f"the {side} hand is never annotated"))
        return out
