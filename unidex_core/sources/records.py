"""What a source reader yields: :class:`Sequence`, :class:`Clip`, :class:`Frame` and :class:`HandObs`,
and the :class:`Problem` records of a check (conventions: :mod:`unidex_core.sources.base`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from unidex_core.errors import InputError
from unidex_core.sources.keypoints import FINGERTIPS, HAND_SIDES, NUM_KEYPOINTS

__all__ = [
    "CAMERA_FRAME",
    "Loader",
    "HandObs",
    "Frame",
    "Sequence",
    "Clip",
    "Problem",
    "reference_frame",
]

CAMERA_FRAME = "source camera (OpenCV)"
"""What ``Frame.T_world_camera`` is for most sources: the pose of the camera the images come from."""

Loader = Callable[[], "np.ndarray | None"]
"""A lazy reader of one image-like array; returns ``None`` when the file turns out to be absent."""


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
