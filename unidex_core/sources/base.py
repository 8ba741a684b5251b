"""The human-source protocol: what every dataset or capture reader yields, in one convention.

A *source* enumerates :class:`Sequence` s under a root folder, splits each into :class:`Clip` s (a
trajectory with a language instruction) and yields :class:`Frame` s. Whatever the files store, a
reader converts it to these conventions (the core never names a dataset):

* **World frame, metres, float64** for every position and pose. ``T_a_b`` is the 4x4 pose of frame b
  in frame a (maps points in b to points in a).
* **Camera frame: OpenCV** (x right, y down, z forward). ``Frame.T_world_camera`` is the pose of that
  camera in the world; ``Frame.K`` its 3x3 pinhole intrinsics for images of ``Frame.image_size``
  ``(width, height)`` in pixels, pixel centres at integer coordinates. Sources stored in an
  OpenGL-style camera frame (x right, y up, z backward) convert with :func:`camera_gl_to_cv`.
* **21 hand keypoints per hand** in the order of :data:`KEYPOINT_NAMES`: wrist 0, thumb 1-4,
  index 5-8, middle 9-12, ring 13-16, little 17-20 (proximal -> tip inside each finger);
  fingertips :data:`FINGERTIPS` = 4, 8, 12, 16, 20.
* **Wrist pose** ``HandObs.T_world_hand``: the source's own wrist frame when it has one (e.g. a
  tracker's wrist transform), else :func:`wrist_frame_from_keypoints`. Retargeting absorbs the
  per-source difference in the per-(source, hand) dummy-base offset.
* **Depth** ``(H, W) float32`` metres, 0 where unknown; **RGB** ``(H, W, 3) uint8``; **mask**
  ``(H, W) bool``, True on human-hand pixels. All three are lazy: ``frame.rgb()`` reads the file
  only when called; a field is ``None`` when the source has no such modality for that frame.
* A hand that is not annotated in a frame is present in ``Frame.hands`` with ``valid=False`` and NaN
  keypoints / pose (:meth:`HandObs.missing`), so arrays stay aligned over time.

Readers are built by a factory named in :attr:`unidex_core.specs.SourceSpec.reader`
(``"module:attr"``), called with keyword options (e.g. ``mano_dir``); see :func:`open_reader`.
Most readers subclass :class:`BaseSourceReader`, which turns per-sequence failures into
:class:`Problem` records so one broken sequence never hides the others.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal, Protocol, runtime_checkable

import numpy as np

from unidex_core.errors import InputError, UnidexError
from unidex_core.faas import SIDE_ORDER

__all__ = [
    "KEYPOINT_NAMES",
    "NUM_KEYPOINTS",
    "WRIST",
    "FINGER_KEYPOINTS",
    "FINGERTIPS",
    "KEYPOINT_PARENTS",
    "BONES",
    "HAND_SIDES",
    "Loader",
    "HandObs",
    "Frame",
    "Sequence",
    "Clip",
    "Problem",
    "SourceReader",
    "BaseSourceReader",
    "CAMERA_FRAME",
    "reference_frame",
    "CV_FROM_GL",
    "camera_gl_to_cv",
    "camera_cv_to_gl",
    "points_gl_to_cv",
    "scale_intrinsics",
    "intrinsics_matrix",
    "wrist_frame_from_keypoints",
    "bone_lengths",
    "reorder_keypoints",
    "numbered_files",
    "walk_dirs",
    "read_text_file",
]

# --------------------------------------------------------------------------------------------
# The one keypoint order
# --------------------------------------------------------------------------------------------
KEYPOINT_NAMES: tuple[str, ...] = (
    "wrist",
    "thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip",
    "index_mcp", "index_pip", "index_dip", "index_tip",
    "middle_mcp", "middle_pip", "middle_dip", "middle_tip",
    "ring_mcp", "ring_pip", "ring_dip", "ring_tip",
    "little_mcp", "little_pip", "little_dip", "little_tip",
)
"""Names of the 21 unified keypoints, in index order."""
NUM_KEYPOINTS = 21
WRIST = 0
FINGER_KEYPOINTS: dict[str, tuple[int, int, int, int]] = {
    "thumb": (1, 2, 3, 4),
    "index": (5, 6, 7, 8),
    "middle": (9, 10, 11, 12),
    "ring": (13, 14, 15, 16),
    "little": (17, 18, 19, 20),
}
"""Per finger (thumb -> little), its four keypoints from proximal to tip."""
FINGERTIPS: tuple[int, int, int, int, int] = (4, 8, 12, 16, 20)
"""Fingertip keypoints, thumb -> little (the order of ``HandSpec.fingers``)."""
KEYPOINT_PARENTS: tuple[int, ...] = (-1, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 10, 11, 0, 13, 14, 15, 0, 17, 18, 19)
"""Parent of each keypoint in the hand tree (-1 for the wrist)."""
BONES: tuple[tuple[int, int], ...] = tuple((p, c) for c, p in enumerate(KEYPOINT_PARENTS) if p >= 0)
"""The 20 ``(parent, child)`` bones."""
HAND_SIDES: tuple[str, str] = SIDE_ORDER
"""The hand sides a source may carry: the FAAS order (:data:`unidex_core.faas.SIDE_ORDER`, right first)."""

CAMERA_FRAME = "source camera (OpenCV)"
"""What ``Frame.T_world_camera`` is for most sources: the pose of the camera the images come from."""

Loader = Callable[[], "np.ndarray | None"]
"""A lazy reader of one image-like array; returns ``None`` when the file turns out to be absent."""


# --------------------------------------------------------------------------------------------
# Data types
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class HandObs:
    """One hand in one frame.

    Attributes:
        keypoints: ``(21, 3)`` float64, world frame, metres, unified order (NaN when not valid).
        T_world_hand: ``(4, 4)`` float64 wrist pose in the world (NaN when not valid).
        valid: whether the source annotated this hand in this frame.
        confidence: the source's own confidence in [0, 1] when it has one, else ``None``.
    """

    keypoints: np.ndarray
    T_world_hand: np.ndarray
    valid: bool = True
    confidence: float | None = None

    def __post_init__(self) -> None:
        kp = np.asarray(self.keypoints, dtype=np.float64)
        T = np.asarray(self.T_world_hand, dtype=np.float64)
        if kp.shape != (NUM_KEYPOINTS, 3):
            raise InputError(f"HandObs.keypoints must have shape (21, 3), got {kp.shape}")
        if T.shape != (4, 4):
            raise InputError(f"HandObs.T_world_hand must have shape (4, 4), got {T.shape}")
        object.__setattr__(self, "keypoints", kp)
        object.__setattr__(self, "T_world_hand", T)

    @classmethod
    def missing(cls) -> HandObs:
        """A hand the source did not annotate: NaN keypoints and pose, ``valid=False``."""
        return cls(np.full((NUM_KEYPOINTS, 3), np.nan), np.full((4, 4), np.nan), valid=False)

    @property
    def fingertips(self) -> np.ndarray:
        """``(5, 3)`` fingertip positions thumb -> little."""
        return self.keypoints[list(FINGERTIPS)]


@dataclass(frozen=True, eq=False)
class Frame:
    """One time step of a sequence.

    Attributes:
        index: 0-based position of the frame in its sequence (not in the clip).
        timestamp_s: seconds (the source's clock; only differences are meaningful).
        T_world_camera: ``(4, 4)`` pose of the OpenCV camera in the world.
        K: ``(3, 3)`` intrinsics for ``image_size``.
        image_size: ``(width, height)`` in pixels of the images ``rgb()``/``depth()``/``mask()`` return.
        hands: ``{"left": HandObs, "right": HandObs}`` (a side the source never has may be absent).
        rgb: lazy loader -> ``(H, W, 3) uint8``, or ``None`` when the source has no colour image here.
        depth: lazy loader -> ``(H, W) float32`` metres (0 = unknown), or ``None``.
        mask: lazy loader -> ``(H, W) bool`` (True = human hand), or ``None``.
        key: the source's own name for the frame (file stem, nanosecond timestamp ...), for messages.
    """

    index: int
    timestamp_s: float
    T_world_camera: np.ndarray
    K: np.ndarray
    image_size: tuple[int, int]
    hands: Mapping[str, HandObs]
    rgb: Loader | None = None
    depth: Loader | None = None
    mask: Loader | None = None
    key: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_world_camera", np.asarray(self.T_world_camera, dtype=np.float64))
        object.__setattr__(self, "K", np.asarray(self.K, dtype=np.float64))
        if self.T_world_camera.shape != (4, 4):
            raise InputError(f"Frame.T_world_camera must have shape (4, 4), got {self.T_world_camera.shape}")
        if self.K.shape != (3, 3):
            raise InputError(f"Frame.K must have shape (3, 3), got {self.K.shape}")
        bad = [s for s in self.hands if s not in HAND_SIDES]
        if bad:
            raise InputError(f"Frame.hands has unknown side(s) {bad}; valid: {', '.join(sorted(HAND_SIDES))}")

    @property
    def modalities(self) -> tuple[str, ...]:
        """Which of rgb, depth, mask, hands this frame carries (without loading anything)."""
        out = [m for m in ("rgb", "depth", "mask") if getattr(self, m) is not None]
        if any(h.valid for h in self.hands.values()):
            out.append("hands")
        return tuple(out)

    def hand(self, side: str) -> HandObs:
        """The hand on ``side`` (a missing one when the source has none)."""
        if side not in HAND_SIDES:
            from unidex_core.errors import UnknownNameError

            raise UnknownNameError("hand side", side, HAND_SIDES)
        return self.hands.get(side) or HandObs.missing()


@dataclass(frozen=True)
class Sequence:
    """One recording under a source root.

    Attributes:
        id: path of the sequence folder relative to the root, POSIX separators (``"."`` when the root
            itself is the sequence). Unique within a root; used as the key in exports.
        path: absolute folder of the sequence.
        source: name of the source that found it.
        num_frames: frame count when known without reading every frame, else ``None``.
        fps: nominal frame rate when the data says it, else ``None``.
        meta: source-specific facts (subject, camera, task ids ...), JSON-serialisable. The key
            ``"reference_frame"`` (on a clip's sequence) names what ``Frame.T_world_camera`` is when
            it is not the images' camera (e.g. a headset pose without camera calibration); see
            :func:`reference_frame`.
    """

    id: str
    path: Path
    source: str = ""
    num_frames: int | None = None
    fps: float | None = None
    meta: Mapping[str, Any] = field(default_factory=dict, compare=False, hash=False)


@dataclass(frozen=True)
class Clip:
    """A contiguous range of frames of one sequence with one language instruction.

    Attributes:
        sequence: the sequence it comes from.
        clip_id: unique within the sequence (e.g. ``"000"`` or the action-segment id).
        start: index of the first frame (in the sequence).
        end: one past the last frame index (exclusive), so ``len = end - start``.
        language: instruction for this clip (``None`` when the source has none).
        fps: frame rate of the frames yielded.
        frames: ``() -> Iterator[Frame]``; each call re-reads from the files (cheap until images load).
    """

    sequence: Sequence
    clip_id: str
    start: int
    end: int
    language: str | None
    fps: float
    frames: Callable[[], Iterator[Frame]] = field(compare=False, repr=False)

    @property
    def num_frames(self) -> int:
        return self.end - self.start


@dataclass(frozen=True)
class Problem:
    """Something wrong with the input, found without crashing.

    Attributes:
        sequence: id of the sequence at fault (``None`` for the root as a whole).
        severity: ``"error"`` (the sequence or part of it cannot be used) or ``"warning"``.
        message: what is wrong, naming the file and what was expected.
    """

    sequence: str | None
    severity: Literal["error", "warning"]
    message: str

    def __str__(self) -> str:
        where = self.sequence if self.sequence is not None else "(root)"
        return f"{self.severity}: {where}: {self.message}"


def reference_frame(reader: Any, clip: Clip | None = None) -> str:
    """The name of the frame ``Frame.T_world_camera`` places for ``clip`` (the FAAS reference frame).

    ``clip.sequence.meta["reference_frame"]`` when the reader set it, else the reader's
    ``reference_frame`` attribute, else :data:`CAMERA_FRAME`.
    """
    if clip is not None:
        name = (clip.sequence.meta or {}).get("reference_frame")
        if name:
            return str(name)
    return str(getattr(reader, "reference_frame", None) or CAMERA_FRAME)


# --------------------------------------------------------------------------------------------
# The reader protocol
# --------------------------------------------------------------------------------------------
@runtime_checkable
class SourceReader(Protocol):
    """What a source's reader factory returns.

    ``name`` is the registered source name. ``can_read(root)`` is a cheap check (a few ``stat``
    calls) used by the ``detect_source`` hook. ``sequences(root)`` lists the sequences (sorted by id)
    without reading frames. ``clips(target)`` yields clips of one :class:`Sequence` or of every
    sequence under a root. ``problems(target)`` checks a sequence or a root and returns what is wrong
    (never raises for bad data).
    """

    name: str

    def can_read(self, root: str | Path) -> bool: ...

    def sequences(self, root: str | Path) -> list[Sequence]: ...

    def clips(self, target: str | Path | Sequence) -> Iterator[Clip]: ...

    def problems(self, target: str | Path | Sequence) -> list[Problem]: ...


class BaseSourceReader:
    """Convenience base: subclasses implement ``can_read``, ``find_sequences``, ``sequence_clips``
    and (optionally) ``check_sequence``; this class does the root/sequence dispatch and error isolation.

    Class attributes:
        name: the registered source name.
        options: keyword options the factory accepts (``None`` values are ignored, so a CLI can pass
            every option it has); anything else raises :class:`InputError`.
        parse_cache_size: how many parsed sequences :meth:`per_sequence` keeps (the most recently
            used ones; 0 keeps none). Set it on a subclass or on one reader
            (``reader.parse_cache_size = 8``), so memory stays flat however many sequences a
            conversion reads.
        reference_frame: the name of the frame ``Frame.T_world_camera`` places for every sequence
            (default :data:`CAMERA_FRAME`); a clip's ``sequence.meta["reference_frame"]`` overrides it.
    """

    name: ClassVar[str] = ""
    options: ClassVar[tuple[str, ...]] = ()
    reference_frame: ClassVar[str] = CAMERA_FRAME
    parse_cache_size: int = 4

    def __init__(self, **options: Any) -> None:
        given = {k: v for k, v in options.items() if v is not None}
        unknown = sorted(set(given) - set(self.options))
        if unknown:
            valid = ", ".join(self.options) or "none"
            raise InputError(f"source '{self.name}' has no option(s) {unknown}; valid options: {valid}")
        self.config: dict[str, Any] = given
        self._parsed: OrderedDict[Path, Any] = OrderedDict()

    def per_sequence(self, seq: Sequence, parse: Callable[[Sequence], Any]) -> Any:
        """``parse(seq)``, kept for the :attr:`parse_cache_size` sequence folders used last (LRU).

        A sequence pushed out is parsed again when it is asked for again (same result, more time);
        clips and frames already handed out keep what they refer to. A failing ``parse`` is not kept.
        """
        key = Path(seq.path)
        try:
            value = self._parsed[key]
            self._parsed.move_to_end(key)
            return value
        except KeyError:  # not kept (or pushed out meanwhile by another thread)
            pass
        value = parse(seq)
        self.keep_parsed(seq, value)
        return value

    def keep_parsed(self, seq: Sequence, value: Any) -> None:
        """Put ``value`` in the :meth:`per_sequence` cache for ``seq`` (as the most recent entry).

        For what a reader learns of a sequence before it is asked for it (e.g. while listing
        sequences), so that too stays within :attr:`parse_cache_size`.
        """
        key = Path(seq.path)
        size = max(int(self.parse_cache_size), 0)
        if size:
            self._parsed[key] = value
            self._parsed.move_to_end(key)
        while len(self._parsed) > size:
            self._parsed.popitem(last=False)

    # -- to implement ---------------------------------------------------------------------------
    def can_read(self, root: str | Path) -> bool:  # pragma: no cover - abstract
        raise NotImplementedError

    def find_sequences(self, root: Path) -> list[Sequence]:  # pragma: no cover - abstract
        """Sequences under an existing folder ``root`` (sorted by id)."""
        raise NotImplementedError

    def sequence_clips(self, seq: Sequence) -> Iterator[Clip]:  # pragma: no cover - abstract
        """The clips of one sequence; raise :class:`InputError` when it cannot be read at all."""
        raise NotImplementedError

    def check_sequence(self, seq: Sequence) -> list[Problem]:
        """Problems of one sequence (files missing, counts that disagree, bad units ...)."""
        return []

    # -- provided -------------------------------------------------------------------------------
    def sequences(self, root: str | Path) -> list[Sequence]:
        root = self._root(root)
        return sorted(self.find_sequences(root), key=lambda s: s.id)

    def clips(self, target: str | Path | Sequence) -> Iterator[Clip]:
        seqs = [target] if isinstance(target, Sequence) else self.sequences(target)
        for seq in seqs:
            yield from self.sequence_clips(seq)

    def problems(self, target: str | Path | Sequence) -> list[Problem]:
        if isinstance(target, Sequence):
            return self._check(target)
        try:
            seqs = self.sequences(target)
        except UnidexError as err:
            return [Problem(None, "error", str(err))]
        if not seqs:
            return [Problem(None, "error", f"no {self.name} sequence found under {target}")]
        out: list[Problem] = []
        for seq in seqs:
            out.extend(self._check(seq))
        return out

    def _check(self, seq: Sequence) -> list[Problem]:
        try:
            return list(self.check_sequence(seq))
        except (UnidexError, OSError, ValueError, KeyError, IndexError) as err:
            return [Problem(seq.id, "error", f"{type(err).__name__}: {err}")]

    def _root(self, root: str | Path) -> Path:
        p = Path(root).expanduser()
        if not p.is_dir():
            raise InputError(f"source '{self.name}': input folder {p} does not exist or is not a folder")
        return p.resolve()

    @staticmethod
    def relative_id(root: Path, path: Path) -> str:
        """Sequence id of ``path`` under ``root`` (POSIX, ``"."`` for the root itself)."""
        rel = Path(path).resolve().relative_to(Path(root).resolve()).as_posix()
        return rel or "."


def read_text_file(path: str | Path, missing: str = "") -> str:
    """The UTF-8 text of a source file.

    Raises:
        InputError: ``{path} is missing`` (with ``missing``, what the file should hold, in parentheses) or
            ``{path}: cannot read (...)``.
    """
    try:
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path} is missing" + (f" ({missing})" if missing else "")) from None
    except OSError as err:
        raise InputError(f"{path}: cannot read ({err.strerror})") from err


def walk_dirs(root: str | Path, max_depth: int) -> Iterator[Path]:
    """Folders under ``root`` (itself first) down to ``max_depth`` levels, depth-first in name order.

    Hidden folders (``.name``) and unreadable ones are skipped; symlinked folders are followed.
    """
    stack = [(Path(root), 0)]
    while stack:
        d, depth = stack.pop()
        yield d
        if depth >= max_depth:
            continue
        try:
            subs = sorted((e for e in os.scandir(d) if not e.name.startswith(".") and e.is_dir()),
                          key=lambda e: e.name, reverse=True)
        except OSError:
            continue
        stack.extend((Path(e.path), depth + 1) for e in subs)


# --------------------------------------------------------------------------------------------
# Camera conventions
# --------------------------------------------------------------------------------------------
CV_FROM_GL = np.diag([1.0, -1.0, -1.0, 1.0])
"""``T_cv_gl``: OpenGL camera axes (x right, y up, z back) -> OpenCV (x right, y down, z forward).
It is its own inverse."""


def camera_gl_to_cv(T_world_camera_gl) -> np.ndarray:
    """``(..., 4, 4)`` pose of an OpenGL-convention camera -> pose of the OpenCV camera at the same place."""
    return np.asarray(T_world_camera_gl, dtype=np.float64) @ CV_FROM_GL


def camera_cv_to_gl(T_world_camera_cv) -> np.ndarray:
    """``(..., 4, 4)`` pose of an OpenCV camera -> pose of the OpenGL-convention camera."""
    return np.asarray(T_world_camera_cv, dtype=np.float64) @ CV_FROM_GL


def points_gl_to_cv(p_gl) -> np.ndarray:
    """``(..., 3)`` points in an OpenGL camera frame -> the OpenCV frame (y and z negated); also the inverse."""
    return np.asarray(p_gl, dtype=np.float64) * np.array([1.0, -1.0, -1.0])


def intrinsics_matrix(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """``(3, 3)`` pinhole intrinsics."""
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def scale_intrinsics(K, from_size: tuple[int, int], to_size: tuple[int, int]) -> np.ndarray:
    """Intrinsics for an image resized from ``from_size`` to ``to_size`` (both ``(width, height)``).

    Pixel centres sit at integer coordinates (OpenCV), so a resize by ``s`` maps ``u -> (u + 0.5) s - 0.5``:
    ``fx' = s_x fx``, ``cx' = s_x (cx + 0.5) - 0.5`` (same for y). ``K`` may be batched ``(..., 3, 3)``.
    """
    K = np.array(K, dtype=np.float64)
    (w0, h0), (w1, h1) = from_size, to_size
    if min(w0, h0, w1, h1) <= 0:
        raise InputError(f"image sizes must be positive, got {from_size} -> {to_size}")
    sx, sy = w1 / w0, h1 / h0
    K[..., 0, 0] *= sx
    K[..., 0, 1] *= sx
    K[..., 1, 1] *= sy
    K[..., 0, 2] = sx * (K[..., 0, 2] + 0.5) - 0.5
    K[..., 1, 2] = sy * (K[..., 1, 2] + 0.5) - 0.5
    return K


# --------------------------------------------------------------------------------------------
# Hand helpers
# --------------------------------------------------------------------------------------------
def _normalize(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n


def wrist_frame_from_keypoints(keypoints, side: str) -> np.ndarray:
    """A wrist pose from the 21 unified keypoints, for sources that give no wrist rotation.

    Origin at the wrist keypoint; **z** along the fingers (wrist -> middle MCP, made orthogonal to x);
    **x** the palm normal pointing out of the palm (the grasping side), from the plane of wrist, index
    MCP and little MCP (mirrored for the left hand, so x means the same on both sides); ``y = z x x``
    (towards the thumb on the right hand, towards the little finger on the left).

    Args:
        keypoints: ``(..., 21, 3)``.
        side: ``"left"`` or ``"right"``.

    Returns:
        ``(..., 4, 4)`` ``T_world_hand`` (NaN where the keypoints are NaN or degenerate).
    """
    if side not in HAND_SIDES:
        from unidex_core.errors import UnknownNameError

        raise UnknownNameError("hand side", side, HAND_SIDES)
    kp = np.asarray(keypoints, dtype=np.float64)
    if kp.shape[-2:] != (NUM_KEYPOINTS, 3):
        raise InputError(f"keypoints must have shape (..., 21, 3), got {kp.shape}")
    w = kp[..., WRIST, :]
    a = kp[..., 5, :] - w
    b = kp[..., 17, :] - w
    x = _normalize(np.cross(a, b)) * (1.0 if side == "right" else -1.0)
    m = kp[..., 9, :] - w
    z = _normalize(m - np.sum(m * x, axis=-1, keepdims=True) * x)
    y = np.cross(z, x)
    from unidex_core.geometry import make_transform

    R = np.stack([x, y, z], axis=-1)
    return make_transform(R, w)


def bone_lengths(keypoints) -> np.ndarray:
    """``(..., 21, 3)`` -> ``(..., 20)`` lengths of :data:`BONES` (metres)."""
    kp = np.asarray(keypoints, dtype=np.float64)
    p = np.array([b[0] for b in BONES])
    c = np.array([b[1] for b in BONES])
    return np.linalg.norm(kp[..., c, :] - kp[..., p, :], axis=-1)


def reorder_keypoints(points, unified_from_source: Iterable[int]) -> np.ndarray:
    """Put a source's keypoints into the unified order.

    Args:
        points: ``(..., N, 3)`` in the source's order.
        unified_from_source: 21 indices; entry ``i`` is the source index of unified keypoint ``i``.

    Returns:
        ``(..., 21, 3)``.
    """
    idx = np.asarray(list(unified_from_source), dtype=int)
    pts = np.asarray(points, dtype=np.float64)
    if idx.shape != (NUM_KEYPOINTS,) or len(set(idx.tolist())) != NUM_KEYPOINTS:
        raise InputError(f"a keypoint map needs 21 distinct indices, got {idx.tolist()}")
    if idx.max() >= pts.shape[-2] or idx.min() < 0:
        raise InputError(f"keypoint map index out of range for {pts.shape[-2]} source points")
    return pts[..., idx, :]



def numbered_files(folder: str | Path | None, exts: str | tuple[str, ...]) -> dict[int, Path]:
    """``{frame number: file}`` for the files ``<digits>.<ext>`` in ``folder`` (zero padded or not).

    ``exts`` is one extension or several (lower case, without the dot); a missing or unreadable
    folder gives ``{}``. The first file found wins when two share a number (``1.png``, ``001.png``).
    """
    import os

    if folder is None:
        return {}
    wanted = (exts,) if isinstance(exts, str) else tuple(exts)
    out: dict[int, Path] = {}
    try:
        with os.scandir(folder) as it:
            for e in it:
                stem, dot, suffix = e.name.rpartition(".")
                if dot and suffix.lower() in wanted and stem.isdigit() and e.is_file():
                    out.setdefault(int(stem), Path(e.path))
    except OSError:
        return {}
    return out
