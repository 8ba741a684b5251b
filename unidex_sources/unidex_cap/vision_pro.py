"""Apple Vision Pro hand and head tracking as recorded by ``avp_stream`` (VisionProTeleop).

Two recording formats are read into one :class:`VisionProTrack` (avp_stream's **Z-up world**, metres):

* **streamer samples** — what ``VisionProStreamer.get_latest()`` returns, saved as a pickle (a list of
  per-sample dicts, or one dict of stacked arrays) or an ``.npz`` of stacked arrays: ``head`` (1, 4, 4),
  ``right_wrist`` / ``left_wrist`` (1, 4, 4) in the Z-up world, ``right_fingers`` / ``left_fingers``
  (25, 4, 4) **wrist-local** (optionally ``*_arm`` (27, 4, 4), the same 25 plus two forearm joints),
  and a ``timestamp`` in seconds (avp_stream itself stores none: add it when recording; without it
  pass the reader option ``vp_fps``). avp_stream has already applied its axis conversions here.
* **the app's own recordings** — ``tracking.jsonl``: one JSON object per line with ``timestamp``
  (s since start), ``systemTime`` (unix s), ``headMatrix`` (16 floats) and ``leftHand`` / ``rightHand``
  (joint name -> 16 floats); every matrix is **column-major**, in ARKit's **Y-up** world; ``wrist``
  is the world wrist pose, every other joint wrist-local. The reader applies avp_stream's fixed
  conversions: ``wrist = YUP2ZUP @ wrist_arkit``, ``head = YUP2ZUP @ head_arkit @ Rx(-90 deg)``
  (avp_stream's ``rotate_head``), finger joints unchanged.

World joint poses are ``wrist @ local`` (what avp_stream's ``TrackingData`` returns); the 25 joints
map to the library's 21 keypoints by dropping the four metacarpals (:data:`UNIFIED_FROM_VP`).
Pickles are read with a restricted unpickler (numpy arrays and plain containers only).
"""

from __future__ import annotations

import json
import pickle
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core.errors import InputError
from unidex_core.faas import SIDE_ORDER

__all__ = [
    "VP_JOINT_NAMES",
    "NUM_VP_JOINTS",
    "UNIFIED_FROM_VP",
    "VP_TIPS",
    "YUP2ZUP",
    "HEAD_ROTATION",
    "VisionProTrack",
    "load_vision_pro",
    "avp_from_arkit",
    "arkit_from_avp",
    "avp_head_from_arkit",
    "arkit_head_from_avp",
    "keypoints_from_joints",
    "write_streamer_recording",
    "write_tracking_jsonl",
]

VP_JOINT_NAMES: tuple[str, ...] = (
    "wrist",
    "thumbKnuckle", "thumbIntermediateBase", "thumbIntermediateTip", "thumbTip",
    "indexMetacarpal", "indexKnuckle", "indexIntermediateBase", "indexIntermediateTip", "indexTip",
    "middleMetacarpal", "middleKnuckle", "middleIntermediateBase", "middleIntermediateTip", "middleTip",
    "ringMetacarpal", "ringKnuckle", "ringIntermediateBase", "ringIntermediateTip", "ringTip",
    "littleMetacarpal", "littleKnuckle", "littleIntermediateBase", "littleIntermediateTip", "littleTip",
    "forearmWrist", "forearmArm",
)
"""The 27 joints of avp_stream's layout (indices 0-24 are the same in the 25-joint layout)."""
NUM_VP_JOINTS = 25
UNIFIED_FROM_VP: tuple[int, ...] = (0, 1, 2, 3, 4, 6, 7, 8, 9, 11, 12, 13, 14, 16, 17, 18, 19, 21, 22, 23, 24)
"""Entry ``i`` is the Vision Pro joint of unified keypoint ``i`` (wrist, thumb knuckle..tip, then per finger
knuckle, intermediate base, intermediate tip, tip; the metacarpals 5, 10, 15, 20 are dropped)."""
VP_TIPS = (4, 9, 14, 19, 24)

YUP2ZUP = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
"""avp_stream's fixed change of world axes, ARKit (Y up) -> Z up: ``T_zup = YUP2ZUP @ T_arkit``."""
HEAD_ROTATION = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])
"""``Rx(-90 deg)``, right-multiplied onto the head pose by avp_stream's ``rotate_head``."""

SIDES = SIDE_ORDER  # the hand sides, in the library's (FAAS) order


def avp_from_arkit(T_arkit) -> np.ndarray:
    """``(..., 4, 4)`` world pose in ARKit's Y-up world -> avp_stream's Z-up world (wrists)."""
    return YUP2ZUP @ np.asarray(T_arkit, dtype=np.float64)


def arkit_from_avp(T_avp) -> np.ndarray:
    """Inverse of :func:`avp_from_arkit`."""
    return YUP2ZUP.T @ np.asarray(T_avp, dtype=np.float64)


def avp_head_from_arkit(T_arkit) -> np.ndarray:
    """``(..., 4, 4)`` ARKit device pose -> avp_stream's ``head`` (``YUP2ZUP @ T @ Rx(-90 deg)``)."""
    return YUP2ZUP @ np.asarray(T_arkit, dtype=np.float64) @ HEAD_ROTATION


def arkit_head_from_avp(T_avp) -> np.ndarray:
    """Inverse of :func:`avp_head_from_arkit`."""
    return YUP2ZUP.T @ np.asarray(T_avp, dtype=np.float64) @ HEAD_ROTATION.T


@dataclass
class VisionProTrack:
    """``N`` Vision Pro samples in avp_stream's Z-up world, metres, float64.

    Attributes:
        path: the recording file.
        format: ``"pickle"``, ``"npz"`` or ``"jsonl"``.
        timestamp_s: ``(N,)`` seconds, or ``None`` when the recording has none.
        system_time_s: ``(N,)`` unix seconds (``tracking.jsonl``'s ``systemTime``), or ``None``.
        head: ``(N, 4, 4)`` avp_stream ``head`` pose (NaN where absent).
        wrist: side -> ``(N, 4, 4)`` world wrist pose (NaN where the hand is not tracked).
        joints: side -> ``(N, 25, 4, 4)`` world joint poses ``wrist @ local`` (NaN where not tracked).
        problems: messages about samples that could not be used.
    """

    path: Path
    format: str
    timestamp_s: np.ndarray | None
    system_time_s: np.ndarray | None
    head: np.ndarray
    wrist: dict[str, np.ndarray]
    joints: dict[str, np.ndarray]
    problems: list[str] = field(default_factory=list)
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __len__(self) -> int:
        return len(self.head)

    def valid(self, side: str) -> np.ndarray:
        """``(N,) bool``: samples where ``side`` is tracked."""
        key = ("valid", side)
        if key not in self._cache:
            self._cache[key] = np.isfinite(self.joints[side]).all(axis=(1, 2, 3))
        return self._cache[key]

    def keypoints(self, side: str) -> np.ndarray:
        """``(N, 21, 3)`` world keypoints in the unified order."""
        key = ("keypoints", side)
        if key not in self._cache:
            self._cache[key] = keypoints_from_joints(self.joints[side])
        return self._cache[key]


def keypoints_from_joints(joints) -> np.ndarray:
    """``(..., 25 or 27, 4, 4)`` joint poses (or ``(..., 25, 3)`` positions) -> ``(..., 21, 3)`` unified keypoints."""
    from unidex_core.sources import reorder_keypoints

    j = np.asarray(joints, dtype=np.float64)
    pos = j[..., :3, 3] if j.shape[-2:] == (4, 4) else j
    return reorder_keypoints(pos, UNIFIED_FROM_VP)


# --------------------------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------------------------
def _rigid_ok(T: np.ndarray, tol: float = 1e-3) -> np.ndarray:
    """``(..., 4, 4)`` -> bool: finite, proper rotation."""
    T = np.asarray(T, dtype=np.float64)
    fin = np.isfinite(T).all(axis=(-2, -1))
    R = np.where(fin[..., None, None], T[..., :3, :3], np.eye(3))
    orth = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max(axis=(-2, -1)) < tol
    return fin & orth & (np.linalg.det(R) > 0)


def _stack(samples: list[dict], key: str, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample arrays under ``key`` -> ``(N, *shape)`` (NaN where absent or mis-shaped) and the present mask."""
    out = np.full((len(samples), *shape), np.nan)
    have = np.zeros(len(samples), bool)
    for i, s in enumerate(samples):
        v = s.get(key) if isinstance(s, dict) else None
        if v is None:
            continue
        a = np.asarray(v, dtype=np.float64)
        if a.size == int(np.prod(shape)):
            out[i] = a.reshape(shape)
            have[i] = True
    return out, have


def _from_samples(path: Path, fmt: str, samples: list[dict]) -> VisionProTrack:
    """Streamer-format samples (already in the Z-up world) -> a track."""
    problems: list[str] = []
    n = len(samples)
    head, _ = _stack(samples, "head", (4, 4))
    wrist: dict[str, np.ndarray] = {}
    joints: dict[str, np.ndarray] = {}
    for side in SIDES:
        W, _ = _stack(samples, f"{side}_wrist", (4, 4))
        L, have = _stack(samples, f"{side}_fingers", (NUM_VP_JOINTS, 4, 4))
        if not have.all():
            arm, have_arm = _stack(samples, f"{side}_arm", (27, 4, 4))
            use = ~have & have_arm
            L[use] = arm[use, :NUM_VP_JOINTS]
            have |= have_arm
        ok = _rigid_ok(W) & have & _rigid_ok(L).all(axis=1)
        # avp_stream fills untracked hands with identity matrices: a wrist exactly at the origin is not a hand
        placeholder = np.all(W == np.eye(4), axis=(1, 2))
        tracked = np.ones(n, bool)
        for s_i, s in enumerate(samples):
            flag = s.get(f"{side}_tracked", s.get(f"{side}_is_tracked")) if isinstance(s, dict) else None
            if flag is not None and not bool(np.asarray(flag).reshape(-1)[0]):
                tracked[s_i] = False
        bad = have & ~(ok | placeholder)
        if bad.any():
            problems.append(f"{path.name}: {int(bad.sum())} {side}-hand sample(s) with a non-rigid or non-finite "
                            "wrist/joint matrix; taken as not tracked")
        keep = ok & ~placeholder & tracked
        W = np.where(keep[:, None, None], W, np.nan)
        J = np.where(keep[:, None, None, None], W[:, None] @ np.nan_to_num(L), np.nan)
        wrist[side], joints[side] = W, J
    ts = None
    vals = []
    for s in samples:
        t = None
        if isinstance(s, dict):
            for k in ("timestamp", "timestamp_s", "time", "t"):
                if s.get(k) is not None:
                    t = s[k]
                    break
        vals.append(np.nan if t is None else float(np.asarray(t).reshape(-1)[0]))
    if np.isfinite(vals).any():
        ts = np.asarray(vals, dtype=np.float64)
        if not np.isfinite(ts).all():
            problems.append(f"{path.name}: {int((~np.isfinite(ts)).sum())} sample(s) without a timestamp; not used")
    return VisionProTrack(path, fmt, ts, None, head, wrist, joints, problems)


def _columns_to_samples(data) -> list[dict]:
    """A dict of stacked arrays (``head`` (N, 1, 4, 4) ...) -> per-sample dicts."""
    keys = [k for k in data.keys()]
    lengths = {len(np.asarray(data[k])) for k in keys if np.asarray(data[k]).ndim >= 1}
    if len(lengths) != 1:
        raise InputError(f"stacked Vision Pro arrays have different lengths {sorted(lengths)} (keys {keys})")
    n = lengths.pop()
    arrays = {k: np.asarray(data[k]) for k in keys}
    return [{k: a[i] for k, a in arrays.items() if a.ndim >= 1 and len(a) == n} for i in range(n)]


def _load_pickle(path: Path) -> VisionProTrack:
    from unidex_core.sources.mano import read_param_pickle

    # the one restricted unpickler (unidex_core.sources.mano): exact numpy constructors and plain containers
    data = read_param_pickle(path, what="Vision Pro (avp_stream) recording")
    if isinstance(data, dict) and "head" in data and np.asarray(data["head"]).ndim >= 3:
        samples = _columns_to_samples(data)
    elif isinstance(data, dict) and isinstance(recorded := data.get("samples", data.get("recording")), list):
        samples = recorded
    elif isinstance(data, (list, tuple)):
        samples = list(data)
    else:
        raise InputError(f"{path}: expected a list of avp_stream sample dicts (head, right_wrist, right_fingers, ...) "
                         f"or a dict of stacked arrays, got {type(data).__name__}")
    if not samples or not all(isinstance(s, dict) for s in samples):
        raise InputError(f"{path}: holds no avp_stream sample dicts")
    return _from_samples(path, "pickle", samples)


def _load_npz(path: Path) -> VisionProTrack:
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as err:
        raise InputError(f"{path}: not a readable .npz of stacked avp_stream arrays ({err})") from None
    if "head" not in data:
        raise InputError(f"{path}: no 'head' array; expected keys head, right_wrist, right_fingers, ... , timestamp")
    if "timestamps" in data and "timestamp" not in data:
        data["timestamp"] = data.pop("timestamps")
    return _from_samples(path, "npz", _columns_to_samples(data))


def _matrix_cm(flat, where: str) -> np.ndarray:
    a = np.asarray(flat, dtype=np.float64)
    if a.size != 16:
        raise ValueError(f"{where}: {a.size} numbers, expected 16 (column-major 4x4)")
    return a.reshape(4, 4).T


def _load_jsonl(path: Path) -> VisionProTrack:
    problems: list[str] = []
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as err:
        raise InputError(f"{path}: cannot read ({err.strerror})") from err
    rows, bad_lines = [], []
    for k, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
            if not isinstance(obj, dict):
                raise ValueError("not an object")
            rows.append(obj)
        except ValueError:
            bad_lines.append(k)
    if bad_lines:
        problems.append(f"{path.name}: line(s) {bad_lines[:5]} are not JSON objects; skipped")
    if not rows:
        raise InputError(f"{path}: no JSON line with headMatrix / leftHand / rightHand")
    n = len(rows)
    head = np.full((n, 4, 4), np.nan)
    ts = np.full(n, np.nan)
    st = np.full(n, np.nan)
    wrist: dict[str, np.ndarray] = {s: np.full((n, 4, 4), np.nan) for s in SIDES}
    joints: dict[str, np.ndarray] = {s: np.full((n, NUM_VP_JOINTS, 4, 4), np.nan) for s in SIDES}
    incomplete: dict[str, int] = {s: 0 for s in SIDES}
    malformed = 0
    for i, r in enumerate(rows):
        try:
            if r.get("headMatrix") is not None:
                head[i] = avp_head_from_arkit(_matrix_cm(r["headMatrix"], "headMatrix"))
            if r.get("timestamp") is not None:
                ts[i] = float(r["timestamp"])
            if r.get("systemTime") is not None:
                st[i] = float(r["systemTime"])
            for side, key in (("left", "leftHand"), ("right", "rightHand")):
                hand = r.get(key)
                if not isinstance(hand, dict) or hand.get("wrist") is None:
                    continue
                if hand.get("isTracked") is False:
                    continue
                names = VP_JOINT_NAMES[1:NUM_VP_JOINTS]
                if any(hand.get(nm) is None for nm in names):
                    incomplete[side] += 1
                    continue
                W = avp_from_arkit(_matrix_cm(hand["wrist"], f"{key}.wrist"))
                L = np.stack([np.eye(4)] + [_matrix_cm(hand[nm], f"{key}.{nm}") for nm in names])
                if not (_rigid_ok(W) and _rigid_ok(L).all()):
                    malformed += 1
                    continue
                wrist[side][i] = W
                joints[side][i] = W @ L
        except (TypeError, ValueError):
            malformed += 1
    for side, k in incomplete.items():
        if k:
            problems.append(f"{path.name}: {k} {side}-hand sample(s) lack some of the 25 joints; taken as not tracked")
    if malformed:
        problems.append(f"{path.name}: {malformed} sample(s) with a malformed or non-rigid matrix; skipped")
    return VisionProTrack(path, "jsonl", ts if np.isfinite(ts).any() else None,
                          st if np.isfinite(st).any() else None, head, wrist, joints, problems)


def load_vision_pro(path: str | Path) -> VisionProTrack:
    """Read a Vision Pro recording (``.pkl`` / ``.pickle``, ``.npz`` or ``.jsonl``, by suffix)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: Vision Pro recording is missing")
    suffix = p.suffix.lower()
    if suffix in (".pkl", ".pickle"):
        return _load_pickle(p)
    if suffix == ".npz":
        return _load_npz(p)
    if suffix == ".jsonl":
        return _load_jsonl(p)
    raise InputError(f"{p}: unknown Vision Pro recording type '{suffix}'; valid: .pkl, .pickle, .npz, .jsonl")


# --------------------------------------------------------------------------------------------
# writing (fixtures, cap-record)
# --------------------------------------------------------------------------------------------
def _sample_arrays(head, wrist: dict, local: dict, arm: dict | None, t: float | None) -> dict:
    out: dict[str, np.ndarray | float] = {"head": np.asarray(head, float).reshape(1, 4, 4)}
    for side in SIDES:
        if side in wrist:
            out[f"{side}_wrist"] = np.asarray(wrist[side], float).reshape(1, 4, 4)
            out[f"{side}_fingers"] = np.asarray(local[side], float)[:NUM_VP_JOINTS]
            if arm is not None and side in arm:
                out[f"{side}_arm"] = np.asarray(arm[side], float)
    if t is not None:
        out["timestamp"] = float(t)
    return out


def write_streamer_recording(path: str | Path, samples: list[dict], stacked: bool = False) -> Path:
    """Save avp_stream samples (``get_latest()`` dicts, plus ``timestamp``) as ``.pkl`` or ``.npz`` (by suffix).

    A pickle holds the list of dicts (``stacked=False``, as ``pickle.dump(s.get_recording())``) or one dict of
    stacked arrays; an ``.npz`` always holds stacked arrays (every sample must then have the same keys).
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    if p.suffix.lower() == ".npz" or stacked:
        keys = list(samples[0].keys())
        cols = {k: np.stack([np.asarray(s[k], dtype=np.float64) for s in samples]) for k in keys}
        if p.suffix.lower() == ".npz":
            np.savez(p, allow_pickle=True, **cols)  # allow_pickle: numpy's default, named for mypy
            return p
        data: dict[str, np.ndarray] | list[dict[str, Any]] = cols
    else:
        data = [{k: (np.asarray(v) if not isinstance(v, float) else v) for k, v in s.items()} for s in samples]
    with open(p, "wb") as fh:
        pickle.dump(data, fh, protocol=pickle.HIGHEST_PROTOCOL)
    return p


def _flat_cm(T) -> list[float]:
    return [float(x) for x in np.asarray(T, dtype=np.float64).T.reshape(-1)]


def write_tracking_jsonl(path: str | Path, samples: list[dict], start_time: float = 0.0) -> Path:
    """Write samples in the Tracking Streamer app's ``tracking.jsonl`` form (ARKit Y-up, column-major).

    ``samples`` are avp_stream dicts (Z-up ``head`` / ``*_wrist``, wrist-local ``*_fingers``, optional
    ``*_arm`` (27) and ``timestamp``); the conversions of :func:`avp_from_arkit` / :func:`avp_head_from_arkit`
    are undone. ``systemTime`` = ``start_time + timestamp``.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    lines = []
    for k, s in enumerate(samples):
        t = float(s.get("timestamp", k / 90.0))
        row = {"timestamp": t, "systemTime": start_time + t,
               "headMatrix": _flat_cm(arkit_head_from_avp(np.asarray(s["head"]).reshape(4, 4))),
               "videoFrameIndex": k, "videoWidth": 0, "videoHeight": 0}
        for side, key in (("left", "leftHand"), ("right", "rightHand")):
            if f"{side}_wrist" not in s:
                row[key] = None
                continue
            W = arkit_from_avp(np.asarray(s[f"{side}_wrist"]).reshape(4, 4))
            local = np.asarray(s.get(f"{side}_arm", s[f"{side}_fingers"]))
            hand = {"wrist": _flat_cm(W)}
            for j in range(1, len(local)):
                hand[VP_JOINT_NAMES[j]] = _flat_cm(local[j])
            row[key] = hand
        lines.append(json.dumps(row))
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


def make_sample(head, wrist: dict, joints_world: dict, t: float | None = None, with_arm: bool = False) -> dict:
    """An avp_stream sample dict from world poses: ``head`` (4, 4), side -> wrist (4, 4), side -> ``(25 or 27, 4, 4)``
    world joint poses (entry 0 = the wrist). Finger matrices are made wrist-local: ``inv(wrist) @ joint``."""
    from unidex_core.geometry import invert_transform

    local, arm = {}, {}
    for side, W in wrist.items():
        L = invert_transform(np.asarray(W, float))[None] @ np.asarray(joints_world[side], float)
        L[0] = np.eye(4)
        local[side] = L[:NUM_VP_JOINTS]
        if with_arm:
            if len(L) < 27:
                raise InputError("with_arm needs 27 world joints per hand")
            arm[side] = L[:27]
    return _sample_arrays(head, wrist, local, arm if with_arm else None, t)
