"""What a reader makes of a folder: a JSON-able report and a keypoint export (``unidex inspect``).

Both work through the :class:`~unidex_core.sources.base.SourceReader` protocol only, and isolate
failures per sequence: a broken sequence becomes a :class:`Problem` in the report, the others are
still listed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from unidex_core.errors import InputError, UnidexError
from unidex_core.sources.base import SourceReader
from unidex_core.sources.keypoints import HAND_SIDES
from unidex_core.sources.records import Frame, Problem, Sequence

__all__ = ["inspect_source", "sequence_frames", "export_keypoints", "EXPORT_KEYS"]

EXPORT_KEYS = ("timestamps", "left_keypoints", "right_keypoints", "left_T_world_hand", "right_T_world_hand",
               "T_world_camera")
"""Arrays written per sequence by :func:`export_keypoints` (as ``<sequence id>/<key>``)."""

# errors a reader may raise on bad data; anything else is a bug and propagates
_DATA_ERRORS = (UnidexError, OSError, ValueError, KeyError, IndexError, EOFError)


def _problem(seq: Sequence | None, err: BaseException) -> Problem:
    msg = str(err) if isinstance(err, UnidexError) else f"{type(err).__name__}: {err}"
    return Problem(seq.id if seq is not None else None, "error", msg)


def sequence_frames(reader: SourceReader, seq: Sequence) -> list[Frame]:
    """Every frame the reader yields for ``seq`` through its clips, by index, each once (no image is loaded)."""
    seen: dict[int, Frame] = {}
    for clip in reader.clips(seq):
        for f in clip.frames():
            seen.setdefault(f.index, f)
    return [seen[i] for i in sorted(seen)]


def _matrix(K: np.ndarray) -> list | None:
    return K.tolist() if np.isfinite(K).all() else None


def _inspect_sequence(reader: SourceReader, seq: Sequence) -> dict[str, Any]:
    problems = [p for p in reader.problems(seq)]
    row: dict[str, Any] = {"id": seq.id, "path": str(seq.path), "meta": dict(seq.meta), "clips": [],
                           "num_frames": 0, "fps": None, "modalities": [], "hands": {s: 0 for s in HAND_SIDES},
                           "intrinsics": None, "image_size": None}
    frames_seen: set[int] = set()
    modalities: set[str] = set()
    try:
        for clip in reader.clips(seq):
            n = 0
            for f in clip.frames():
                n += 1
                modalities.update(f.modalities)
                if f.index in frames_seen:
                    continue
                frames_seen.add(f.index)
                for side in HAND_SIDES:
                    row["hands"][side] += int(f.hand(side).valid)
                if row["intrinsics"] is None and np.isfinite(f.K).all():
                    row["intrinsics"] = _matrix(f.K)
                    row["image_size"] = list(f.image_size)
            row["clips"].append({"clip_id": clip.clip_id, "start": clip.start, "end": clip.end,
                                 "num_frames": n, "language": clip.language, "fps": clip.fps})
            if n != clip.num_frames:
                problems.append(Problem(seq.id, "error", f"clip {clip.clip_id} declares {clip.num_frames} frames "
                                                         f"but yields {n}"))
            row["fps"] = clip.fps
            if clip.sequence.num_frames is not None:
                row["sequence_frames"] = clip.sequence.num_frames
    except _DATA_ERRORS as err:
        problems.append(_problem(seq, err))
    row["num_frames"] = len(frames_seen)  # frames inside clips
    row.setdefault("sequence_frames", seq.num_frames)
    row["modalities"] = sorted(modalities)
    row["problems"] = [{"severity": p.severity, "message": p.message} for p in problems]
    return row


def inspect_source(reader: SourceReader, root: str | Path) -> dict[str, Any]:
    """Report sequences, clips (start, end, language), frames per clip, modalities, hands, intrinsics,
    fps and problems of ``root`` as read by ``reader``. Never raises for bad data."""
    report: dict[str, Any] = {"source": reader.name, "input": str(root), "sequences": [], "problems": []}
    try:
        seqs = reader.sequences(root)
    except _DATA_ERRORS as err:
        report["problems"].append({"severity": "error", "message": str(err)})
        return report
    if not seqs:
        report["problems"].append({"severity": "error",
                                   "message": f"no {reader.name} sequence found under {root}"})
    for seq in seqs:
        try:
            report["sequences"].append(_inspect_sequence(reader, seq))
        except _DATA_ERRORS as err:  # reader.problems itself failed
            report["sequences"].append({"id": seq.id, "path": str(seq.path), "clips": [], "num_frames": 0,
                                        "problems": [{"severity": "error", "message": _problem(seq, err).message}]})
    return report


def export_keypoints(reader: SourceReader, root: str | Path, out: str | Path) -> dict[str, int]:
    """Write an ``.npz`` with, per sequence ``<id>`` (path relative to ``root``):

    ``<id>/timestamps`` (T,) seconds, ``<id>/left_keypoints`` and ``<id>/right_keypoints`` (T, 21, 3)
    world metres (NaN where the hand is absent), ``<id>/left_T_world_hand`` and
    ``<id>/right_T_world_hand`` (T, 4, 4), ``<id>/T_world_camera`` (T, 4, 4). Frames are those the
    reader's clips yield, by index. Sequences that cannot be read are left out.

    Returns:
        ``{sequence id: number of frames written}``.
    """
    out = Path(out)
    if out.suffix != ".npz":
        raise InputError(f"--keypoints-out {out}: the file name must end in .npz")
    arrays: dict[str, np.ndarray] = {}
    written: dict[str, int] = {}
    for seq in reader.sequences(root):
        try:
            frames = sequence_frames(reader, seq)
        except _DATA_ERRORS:
            continue
        if not frames:
            continue
        arrays[f"{seq.id}/timestamps"] = np.array([f.timestamp_s for f in frames], dtype=np.float64)
        for side in HAND_SIDES:
            hands = [f.hand(side) for f in frames]
            arrays[f"{seq.id}/{side}_keypoints"] = np.stack([h.keypoints for h in hands])
            arrays[f"{seq.id}/{side}_T_world_hand"] = np.stack([h.T_world_hand for h in hands])
        arrays[f"{seq.id}/T_world_camera"] = np.stack([f.T_world_camera for f in frames])
        written[seq.id] = len(frames)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, allow_pickle=True, **arrays)  # allow_pickle: numpy's default, named for mypy
    return written
