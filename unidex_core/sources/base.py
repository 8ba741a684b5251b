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

This module holds the reader protocol; the rest of the source kit lives beside it:
:mod:`~unidex_core.sources.records` (sequences, clips, frames, hands, problems),
:mod:`~unidex_core.sources.keypoints` (the keypoint order and the helpers on it),
:mod:`~unidex_core.sources.camera` (camera conventions, intrinsics) and
:mod:`~unidex_core.sources.files` (reading a source's files). :mod:`unidex_core.sources` exports them all.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any, ClassVar, Protocol, runtime_checkable

from unidex_core.errors import InputError, UnidexError
from unidex_core.sources.records import CAMERA_FRAME, Clip, Problem, Sequence

__all__ = ["SourceReader", "BaseSourceReader"]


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

    def sequence_meta(self, seq: Sequence, keys: Iterable[str]) -> Mapping[str, Any]:
        """``seq.meta``, which must hold ``keys`` (what :meth:`sequences` put there to find the sequence again
        after it left the :meth:`per_sequence` cache or went to another process)."""
        meta = seq.meta or {}
        if not set(keys) <= set(meta):
            raise InputError(f"{self.name}: unknown sequence '{seq.id}'; list it with sequences(root) first")
        return meta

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
