"""The MANO model files: where they are (``--mano-dir`` / ``$UNIDEX_MANO_DIR``), reading and checking them.

MANO is licence-restricted and never shipped; :func:`resolve_mano_dir` finds the folder the user
unpacked ``mano_v1_2.zip`` into and :func:`load_mano_model` reads ``MANO_{RIGHT,LEFT}.pkl`` (through
the restricted unpickler of :mod:`.unpickle`) into a :class:`ManoModel` of dense float64 arrays.
"""

from __future__ import annotations

import io
import os
import pickle
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core.errors import InputError
from unidex_core.sources.mano.unpickle import _ChStandIn, _ManoUnpickler, _pickle_error, _SparseStandIn
from unidex_core.sources.records import Problem

__all__ = [
    "ENV_MANO_DIR",
    "MANO_URL",
    "ManoNotFoundError",
    "ManoModel",
    "resolve_mano_dir",
    "load_mano_model",
    "mano_side_problems",
    "as_float_array",
]

ENV_MANO_DIR = "UNIDEX_MANO_DIR"
MANO_URL = "https://mano.is.tue.mpg.de"

_SHAPES = {
    "v_template": (778, 3),
    "shapedirs": (778, 3, None),
    "posedirs": (778, 3, 135),
    "J_regressor": (16, 778),
    "weights": (778, 16),
    "kintree_table": (2, 16),
}


class ManoNotFoundError(InputError):
    """The MANO model folder was not given or does not hold the pickles."""


def _how_to_get(what: str) -> str:
    return (
        f"{what}. MANO is licence-restricted and not shipped with UniDex: register at {MANO_URL}, "
        f"download mano_v1_2.zip (MANO licence), unpack it and pass the folder holding MANO_RIGHT.pkl / "
        f"MANO_LEFT.pkl with --mano-dir DIR or the environment variable {ENV_MANO_DIR}=DIR"
    )


def resolve_mano_dir(mano_dir: str | os.PathLike | None = None) -> Path:
    """The folder holding ``MANO_RIGHT.pkl``/``MANO_LEFT.pkl``: ``mano_dir``, else ``$UNIDEX_MANO_DIR``.

    ``mano_v1_2/`` (with the pickles in ``models/``) is accepted too.

    Raises:
        ManoNotFoundError: neither is set, or the folder has no MANO pickle; the message says where
            to get MANO and how to pass it.
    """
    given = mano_dir if mano_dir not in (None, "") else os.environ.get(ENV_MANO_DIR) or None
    if given is None:
        raise ManoNotFoundError(_how_to_get("This source needs the MANO hand model and no MANO folder was given"))
    root = Path(given).expanduser()
    for cand in (root, root / "models", root / "mano" / "models"):
        if (cand / "MANO_RIGHT.pkl").is_file() or (cand / "MANO_LEFT.pkl").is_file():
            return cand
    origin = "--mano-dir" if mano_dir not in (None, "") else f"${ENV_MANO_DIR}"
    raise ManoNotFoundError(_how_to_get(f"{origin}={root}: no MANO_RIGHT.pkl or MANO_LEFT.pkl in that folder"))


def _to_array(value: Any, field: str, path: Path) -> np.ndarray:
    if isinstance(value, _ChStandIn):
        if "x" in value.__dict__:
            return _to_array(value.__dict__["x"], field, path)
        raise InputError(
            f"{path}: field '{field}' is a derived chumpy expression (terms {sorted(value.__dict__)}), "
            f"not a plain array; re-export the model with plain numpy arrays"
        )
    if isinstance(value, _SparseStandIn):
        return _densify(value.__dict__, field, path)
    if hasattr(value, "toarray"):  # a real scipy matrix (e.g. a fake model written with plain pickle)
        return np.asarray(value.toarray())
    return np.asarray(value)


def _densify(d: dict, field: str, path: Path) -> np.ndarray:
    shape = d.get("_shape", d.get("shape"))
    fmt = d.get("format") or ("coo" if "row" in d else None)
    try:
        rows, cols = (int(s) for s in shape or ())  # no shape: a ValueError, reported below
        out = np.zeros((rows, cols), dtype=np.float64)
        data = np.asarray(d["data"], dtype=np.float64)
        if "row" in d and "col" in d:  # coo
            np.add.at(out, (np.asarray(d["row"]), np.asarray(d["col"])), data)
            return out
        indices, indptr = np.asarray(d["indices"]), np.asarray(d["indptr"])
        major = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
        if fmt == "csr":
            np.add.at(out, (major, indices), data)
        else:  # csc (the MANO release)
            np.add.at(out, (indices, major), data)
        return out
    except (KeyError, TypeError, ValueError) as err:
        raise InputError(f"{path}: field '{field}' is a sparse matrix this loader cannot read ({err})") from err


def as_float_array(value: Any, size: int, what: str) -> np.ndarray:
    """A numpy or torch value -> flat ``(size,)`` float64, or :class:`InputError` naming ``what``."""
    if hasattr(value, "detach"):
        value = value.detach().cpu().numpy()
    try:
        a = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as err:
        raise InputError(f"{what}: not numeric ({err})") from err
    if a.shape != (size,):
        raise InputError(f"{what}: expected {size} values, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{what}: contains NaN or infinite values")
    return a


@dataclass(frozen=True)
class ManoModel:
    """The arrays of one MANO pickle (float64, dense).

    Attributes:
        side: ``"right"`` or ``"left"``.
        v_template: ``(778, 3)`` rest vertices, metres.
        shapedirs: ``(778, 3, n_betas)`` shape blend shapes.
        posedirs: ``(778, 3, 135)`` pose blend shapes.
        J_regressor: ``(16, 778)`` joint regressor.
        weights: ``(778, 16)`` skinning weights.
        parents: ``(16,)`` parent joint per joint (-1 for the root).
        faces: ``(F, 3)`` triangles.
        hands_components: ``(45, 45)`` PCA basis (rows are components).
        hands_mean: ``(45,)`` mean finger pose (axis-angle).
        path: where it was read from.
    """

    side: str
    v_template: np.ndarray
    shapedirs: np.ndarray
    posedirs: np.ndarray
    J_regressor: np.ndarray
    weights: np.ndarray
    parents: np.ndarray
    faces: np.ndarray
    hands_components: np.ndarray
    hands_mean: np.ndarray
    path: str = "<memory>"

    @classmethod
    def from_dict(cls, d: dict, side: str, path: str | Path = "<memory>") -> ManoModel:
        """Validate the raw fields of a MANO pickle and build the model."""
        p = Path(path)
        missing = [k for k in (*_SHAPES, "f", "hands_components", "hands_mean") if k not in d]
        if missing:
            raise InputError(f"{p}: not a MANO model, missing field(s) {missing} (has {sorted(d)})")
        arr = {k: _to_array(d[k], k, p) for k in (*_SHAPES, "f", "hands_components", "hands_mean")}
        for k, shape in _SHAPES.items():
            got = arr[k].shape
            if len(got) != len(shape) or any(s is not None and s != g for s, g in zip(shape, got, strict=True)):
                want = "x".join("n" if s is None else str(s) for s in shape)
                raise InputError(f"{p}: field '{k}' has shape {got}, expected ({want})")
        comps, mean = arr["hands_components"], arr["hands_mean"].reshape(-1)
        if comps.ndim != 2 or comps.shape[1] != 45 or mean.shape != (45,):
            raise InputError(f"{p}: hands_components {comps.shape} / hands_mean {mean.shape}, expected (n,45)/(45,)")
        parents = arr["kintree_table"][0].astype(np.int64)
        parents[0] = -1
        if np.any(parents[1:] < 0) or np.any(parents[1:] >= np.arange(1, 16)):
            raise InputError(f"{p}: kintree_table parents {parents.tolist()} are not a tree in topological order")
        return cls(
            side=side,
            v_template=arr["v_template"].astype(np.float64),
            shapedirs=arr["shapedirs"].astype(np.float64),
            posedirs=arr["posedirs"].astype(np.float64),
            J_regressor=arr["J_regressor"].astype(np.float64),
            weights=arr["weights"].astype(np.float64),
            parents=parents,
            faces=arr["f"].astype(np.int64),
            hands_components=comps.astype(np.float64),
            hands_mean=mean.astype(np.float64),
            path=str(path),
        )


def _read_pickle(path: Path) -> dict:
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise ManoNotFoundError(_how_to_get(f"cannot read {path} ({err.strerror})")) from err
    try:
        d = _ManoUnpickler(io.BytesIO(raw), encoding="latin1").load()
    except (pickle.UnpicklingError, EOFError, AttributeError, ImportError, ValueError, TypeError,
            IndexError, KeyError) as err:
        raise _pickle_error(path, err, "not a readable MANO pickle") from err
    if not isinstance(d, dict):
        raise InputError(f"{path}: expected a dict of arrays, got {type(d).__name__}")
    return d


@lru_cache(maxsize=8)
def _load_cached(path: str, mtime_ns: int, side: str) -> ManoModel:
    p = Path(path)
    return ManoModel.from_dict(_read_pickle(p), side, p)


def load_mano_model(side: str, mano_dir: str | os.PathLike | None = None) -> ManoModel:
    """Load ``MANO_RIGHT.pkl`` or ``MANO_LEFT.pkl`` from :func:`resolve_mano_dir` (cached).

    Raises:
        ManoNotFoundError: no folder, or the side's pickle is missing.
        InputError: the pickle is not a MANO model.
    """
    if side not in ("right", "left"):
        raise InputError(f"MANO side '{side}' is not valid; valid: right, left")
    folder = resolve_mano_dir(mano_dir)
    path = folder / f"MANO_{side.upper()}.pkl"
    if not path.is_file():
        raise ManoNotFoundError(_how_to_get(f"{folder} has no {path.name} (needed for the {side} hand)"))
    return _load_cached(str(path.resolve()), path.stat().st_mtime_ns, side)


def mano_hand_problems(sequence_id: str | None, side_params: Callable[[str], tuple[Iterable[Any], Any]],
                       mano_dir: str | os.PathLike | None = None) -> list[Problem]:
    """:func:`mano_side_problems` of both hand sides in the FAAS side order: ``side_params(side)`` gives the
    side's per-frame MANO parameters (``None`` where a frame has none) and the reader's ``(severity, message)``
    pairs for it."""
    from unidex_core.faas import SIDE_ORDER

    out: list[Problem] = []
    for side in SIDE_ORDER:
        params, messages = side_params(side)
        out += mano_side_problems(sequence_id, side, messages, any(x is not None for x in params), mano_dir)
    return out


def mano_side_problems(sequence_id: str | None, side: str, messages, has_params: bool,
                       mano_dir: str | os.PathLike | None = None) -> list[Problem]:
    """The problems of one hand side of a MANO-parameter sequence (HOI4D, TACO): the reader's own
    ``(severity, message)`` pairs, then an error when the side has parameters but its MANO model cannot be
    loaded."""
    from unidex_core.errors import UnidexError

    out = [Problem(sequence_id, sev, msg) for sev, msg in messages]
    if has_params:
        try:
            load_mano_model(side, mano_dir)
        except UnidexError as e:
            out.append(Problem(sequence_id, "error", f"the {side} hand needs MANO: {e}"))
    return out
