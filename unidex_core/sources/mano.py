"""A small numpy MANO hand layer that reads the official ``MANO_{RIGHT,LEFT}.pkl`` without chumpy.

MANO (Romero et al. 2017) is licence-restricted: the library never ships it. Users download
``mano_v1_2.zip`` from https://mano.is.tue.mpg.de (free registration, MANO licence), unpack it and
point UniDex at the folder that holds ``MANO_RIGHT.pkl`` / ``MANO_LEFT.pkl`` with ``--mano-dir DIR``
or the environment variable ``UNIDEX_MANO_DIR``.

The official pickles were written by Python 2 with chumpy arrays (``chumpy.ch.Ch``) and a scipy
sparse ``J_regressor``. :func:`load_mano_model` unpickles them with a restricted unpickler that maps
chumpy and scipy-sparse classes to tiny stand-ins and pulls the plain arrays out, so neither chumpy
nor scipy is needed at run time. It, and :func:`read_param_pickle` for the datasets' MANO parameter
pickles, resolve only an exact allow-list of globals (numpy array reconstruction, plain containers,
torch tensor rebuilding for TACO); any other global (``torch.save``, ``os.system``, ``builtins.eval``
...) is refused with :class:`RefusedGlobalError` before anything in the file runs.

Output conventions (differ from manopth, which returns millimetres):

* metres;
* 21 keypoints in the library order: wrist 0, thumb 1-4, index 5-8, middle 9-12, ring 13-16,
  little 17-20 (tips 4, 8, 12, 16, 20). The 16 MANO joints are re-ordered and the five fingertips
  are the standard tip vertices (thumb 745, index 317, middle 444 (445 on the left), ring 556,
  little 673);
* ``T_params_wrist``: the pose of the MANO wrist frame (rotation = global orient, origin = wrist
  joint) in the frame the parameters live in (camera frame for HOI4D, mocap world for TACO).

Layer settings differ per dataset (see ``docs/sources.md``): ``flat_hand_mean`` (manopth default
True), ``use_pca`` / ``ncomps``, ``center_idx`` (TACO uses 0: the wrist sits at ``trans``).
"""

from __future__ import annotations

import io
import os
import pickle
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core.errors import InputError
from unidex_core.geometry import rotation_from_axis_angle
from unidex_core.sources.base import Problem, reorder_keypoints

__all__ = [
    "ENV_MANO_DIR",
    "MANO_URL",
    "MANO_TO_UNIFIED",
    "TIP_VERTICES",
    "ManoNotFoundError",
    "ManoModel",
    "ManoOutput",
    "ManoLayer",
    "resolve_mano_dir",
    "load_mano_model",
    "mano_side_problems",
    "mano_layer",
    "axis_angle_to_matrix",
    "read_param_pickle",
    "as_float_array",
    "RefusedGlobalError",
    "TORCH_GLOBALS",
]

ENV_MANO_DIR = "UNIDEX_MANO_DIR"
MANO_URL = "https://mano.is.tue.mpg.de"

#: MANO native joints (0 wrist, 1-3 index, 4-6 middle, 7-9 little, 10-12 ring, 13-15 thumb) followed by
#: the tips (16 thumb, 17 index, 18 middle, 19 ring, 20 little) -> the library's 21-keypoint order.
MANO_TO_UNIFIED = (0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20)

#: Fingertip vertex ids (thumb, index, middle, ring, little) per side.
TIP_VERTICES = {"right": (745, 317, 444, 556, 673), "left": (745, 317, 445, 556, 673)}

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


# --------------------------------------------------------------------------------------------------
# restricted unpickling (MANO models, datasets' MANO parameter pickles)
#
# A pickle is a program: every global it names is looked up by ``find_class`` and may then be
# called. The unpicklers below resolve a global only when its exact ``module.name`` is on an
# allow-list of constructors that real MANO / HOI4D / TACO pickles use (numpy array and scalar
# reconstruction, plain containers, torch tensor rebuilding); anything else is refused before it is
# looked up, so nothing from the file runs. chumpy and scipy.sparse classes (MANO models only) are
# not imported at all: they become inert stand-ins that only receive their pickled state.


class RefusedGlobalError(pickle.UnpicklingError):
    """A pickle named a global outside the allow-list; nothing was called.

    Attributes:
        global_name: the refused ``module.name``.
    """

    def __init__(self, global_name: str, what: str, allowed: str):
        self.global_name = global_name
        super().__init__(
            f"refused to load global '{global_name}': a {what} may only build {allowed}; "
            f"nothing from the file was run (a pickle that names other globals can execute code)"
        )


class _Stand_in:
    """Receives the pickled state of a chumpy or scipy-sparse object (never runs their code)."""

    _kind = "object"

    def __init__(self, *args: Any, **kwargs: Any) -> None:  # pragma: no cover - only via __new__
        self.__dict__["_args"] = args

    def __setstate__(self, state: Any) -> None:
        if isinstance(state, tuple) and len(state) == 2 and isinstance(state[1], dict):
            state = {**(state[0] or {}), **state[1]}  # (dict, slots)
        if not isinstance(state, dict):
            state = {"_state": state}
        self.__dict__.update(state)


class _ChStandIn(_Stand_in):
    _kind = "chumpy"


class _SparseStandIn(_Stand_in):
    _kind = "sparse"


def _latin1_encode(text: Any, encoding: str = "utf-8", errors: str = "strict") -> bytes:
    """``_codecs.encode`` as protocol-2 pickles use it for ``bytes`` (text codecs only)."""
    if not isinstance(text, str) or encoding.lower().replace("-", "").replace("_", "") not in (
            "latin1", "iso88591", "utf8", "ascii"):
        raise pickle.UnpicklingError(f"refused _codecs.encode with encoding {encoding!r} (only latin1/utf-8/ascii)")
    return text.encode(encoding, errors)


@lru_cache(maxsize=1)
def _numpy_globals() -> dict[str, Any]:
    """numpy's pickle constructors, found through numpy's own ``__reduce__`` (numpy 1 and 2 alike).

    Keys are canonical names under ``numpy._core`` (numpy 1 pickles say ``numpy.core``).
    """
    a = np.zeros(2)
    return {
        "numpy.ndarray": np.ndarray,
        "numpy.dtype": np.dtype,
        "numpy._core.multiarray._reconstruct": a.__reduce__()[0],
        "numpy._core.multiarray.scalar": np.float64(0.0).__reduce__()[0],
        "numpy._core.numeric._frombuffer": a.__reduce_ex__(5)[0],  # protocol-5 pickles of arrays
    }


def _canonical(module: str, name: str) -> str:
    module = {"__builtin__": "builtins", "copy_reg": "copyreg"}.get(module, module)
    if module == "numpy.core" or module.startswith("numpy.core."):
        module = "numpy._core" + module[len("numpy.core"):]  # numpy 2 renamed the package
    return f"{module}.{name}"


_BASE_ALLOWED: dict[str, Any] = {
    **{f"builtins.{n}": getattr(__import__("builtins"), n)
       for n in ("set", "frozenset", "object", "list", "dict", "tuple", "slice", "complex", "bytes",
                 "bytearray", "str", "int", "float", "bool")},
    "copyreg._reconstructor": __import__("copyreg")._reconstructor,
    "copyreg.__newobj__": __import__("copyreg").__newobj__,
    "copyreg.__newobj_ex__": __import__("copyreg").__newobj_ex__,
    "collections.OrderedDict": __import__("collections").OrderedDict,
    "collections.defaultdict": __import__("collections").defaultdict,
    "_codecs.encode": _latin1_encode,
}
_NUMPY_NAMES = ("numpy.ndarray", "numpy.dtype", "numpy._core.multiarray._reconstruct",
                "numpy._core.multiarray.scalar", "numpy._core.numeric._frombuffer")
_SPARSE_NAMES = ("csc_matrix", "csr_matrix", "coo_matrix", "csc_array", "csr_array", "coo_array")

#: Torch globals a plainly pickled tensor (``pickle.dump`` of a ``torch.Tensor``, as TACO ships its
#: hand poses) or ``nn.Parameter`` names. ``torch.storage._load_from_bytes`` is *not* torch's own
#: (that one calls ``torch.load(weights_only=False)``, which would run any pickle hidden in the
#: storage bytes): :func:`_load_storage_bytes` reads the bytes with ``weights_only=True`` on the CPU.
TORCH_GLOBALS: tuple[str, ...] = (
    "torch._utils._rebuild_tensor_v2",
    "torch._utils._rebuild_parameter",
    "torch.storage._load_from_bytes",
    *(f"torch.{t}Storage" for t in ("Double", "Float", "Half", "BFloat16", "Long", "Int", "Short", "Char",
                                    "Byte", "Bool")),
)


def _load_storage_bytes(b: Any) -> Any:
    """A safe ``torch.storage._load_from_bytes``: the storage's legacy ``torch.save`` bytes, on the CPU."""
    import torch

    if not isinstance(b, (bytes, bytearray)):
        raise pickle.UnpicklingError(f"torch storage payload is {type(b).__name__}, not bytes")
    try:
        return torch.load(io.BytesIO(bytes(b)), map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        import re

        m = re.search(r"GLOBAL\s+([\w.]+)", str(err))
        name = m.group(1) if m else "?"
        raise RefusedGlobalError(name if "." in name else f"builtins.{name}",
                                 "tensor storage (read with torch.load(weights_only=True))",
                                 "what torch's weights-only loader allows (storages, tensors, containers)") from err


def _torch_global(key: str) -> Any:
    import torch

    if key == "torch.storage._load_from_bytes":
        return _load_storage_bytes
    mod, _, name = key.rpartition(".")
    obj = torch
    for part in mod.split(".")[1:]:
        obj = getattr(obj, part)
    return getattr(obj, name)


def _describe(names) -> str:
    """``['a.x', 'a.y', 'b.z']`` -> ``'a.{x,y}, b.z'`` (for error messages)."""
    by_mod: dict[str, list[str]] = {}
    for n in names:
        mod, _, name = n.rpartition(".")
        by_mod.setdefault(mod, []).append(name)
    return ", ".join(f"{m}.{v[0]}" if len(v) == 1 else f"{m}.{{{','.join(v)}}}" for m, v in by_mod.items())


class _ManoUnpickler(pickle.Unpickler):
    """Resolves only what a MANO pickle needs; chumpy and scipy.sparse matrices become stand-ins."""

    _what = "MANO model pickle"

    def _allowed_text(self) -> str:
        return (f"numpy arrays ({_describe(_NUMPY_NAMES)}), plain containers ({_describe(_BASE_ALLOWED)}), "
                f"chumpy.* and scipy.sparse.{{{','.join(_SPARSE_NAMES)}}} (read as inert stand-ins)")

    def _refuse(self, module: str, name: str):
        raise RefusedGlobalError(f"{module}.{name}", self._what, self._allowed_text())

    def _resolve(self, module: str, name: str) -> Any:
        if module == "chumpy" or module.startswith("chumpy."):
            return _ChStandIn
        if (module == "scipy.sparse" or module.startswith("scipy.sparse.")) and name in _SPARSE_NAMES:
            return _SparseStandIn
        return None

    def find_class(self, module: str, name: str) -> Any:
        special = self._resolve(module, name)
        if special is not None:
            return special
        key = _canonical(module, name)
        if key in _BASE_ALLOWED:
            return _BASE_ALLOWED[key]
        if key in _NUMPY_NAMES:
            return _numpy_globals()[key]
        self._refuse(module, name)


class _ParamUnpickler(_ManoUnpickler):
    """For datasets' MANO *parameter* pickles: numpy (and torch tensors when ``allow_torch``) only."""

    _what = "MANO parameter pickle"

    def __init__(self, file, *, allow_torch: bool, path: Path):
        super().__init__(file, encoding="latin1")
        self._allow_torch, self._path = allow_torch, path

    def _allowed_text(self) -> str:
        text = f"numpy arrays ({_describe(_NUMPY_NAMES)}), plain containers ({_describe(_BASE_ALLOWED)})"
        if self._allow_torch:
            text += f" and torch tensors ({_describe(TORCH_GLOBALS)})"
        return text

    def _resolve(self, module: str, name: str) -> Any:
        key = _canonical(module, name)
        if self._allow_torch and key in TORCH_GLOBALS:
            from unidex_core._optional import require

            require("torch", f"reading {self._path.name} (it stores torch tensors)")
            return _torch_global(key)
        return None  # chumpy / scipy are refused here: parameter files hold plain arrays


def _pickle_error(path: Path, err: BaseException, what: str) -> InputError:
    if isinstance(err, RefusedGlobalError):
        return InputError(f"{path}: {err}")
    return InputError(f"{path}: {what} ({type(err).__name__}: {err})")


def read_param_pickle(path: str | os.PathLike, *, allow_torch: bool = False, what: str | None = None) -> Any:
    """Read a dataset's pickle of MANO parameters with a restricted unpickler.

    Only numpy arrays, plain containers and (with ``allow_torch``, e.g. TACO) plainly pickled torch
    tensors are accepted (the exact globals are listed in the error); any other global, such as
    ``torch.save``, ``os.system`` or ``builtins.eval``, is refused before it is looked up, so the
    file runs nothing.

    Raises:
        InputError: missing, truncated or corrupt file, or a global outside the allowed set (the
            message names the file and the global).
        MissingDependencyError: the file stores torch tensors and torch is not installed.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as err:
        raise InputError(f"{p}: cannot read ({err.strerror})") from err
    try:
        unpickler = _ParamUnpickler(io.BytesIO(raw), allow_torch=allow_torch, path=p)
        if what:
            unpickler._what = what  # named in the refusal message
        return unpickler.load()
    except (pickle.UnpicklingError, EOFError, AttributeError, ImportError, ValueError, TypeError,
            IndexError, KeyError, RuntimeError) as err:
        from unidex_core.errors import MissingDependencyError

        if isinstance(err, MissingDependencyError):
            raise
        raise _pickle_error(p, err, "truncated or corrupt pickle") from err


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
        rows, cols = (int(s) for s in shape)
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
            if len(got) != len(shape) or any(s is not None and s != g for s, g in zip(shape, got)):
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


# --------------------------------------------------------------------------------------------------
# forward kinematics


axis_angle_to_matrix = rotation_from_axis_angle
"""Rodrigues ``(..., 3)`` axis-angle (radians) -> ``(..., 3, 3)``: :func:`unidex_core.geometry.rotation_from_axis_angle`
(the name MANO code knows it by)."""


@dataclass(frozen=True)
class ManoOutput:
    """What :class:`ManoLayer` returns (metres, float64; ``B`` = the input's batch shape).

    Attributes:
        keypoints: ``(*B, 21, 3)`` in the library order (wrist, thumb 1-4, index ... little 17-20).
        joints: ``(*B, 16, 3)`` MANO native joints.
        T_params_wrist: ``(*B, 4, 4)`` wrist frame (rotation = global orient, origin = wrist joint).
        vertices: ``(*B, 778, 3)`` or None unless ``return_vertices``.
    """

    keypoints: np.ndarray
    joints: np.ndarray
    T_params_wrist: np.ndarray
    vertices: np.ndarray | None = None


class ManoLayer:
    """MANO forward kinematics with manopth-compatible settings, in metres.

    Args:
        model: the loaded pickle (:func:`load_mano_model`).
        use_pca: finger pose given as ``ncomps`` PCA coefficients instead of 45 axis-angle values.
        ncomps: number of PCA components (``use_pca`` only).
        flat_hand_mean: True (manopth default; HOI4D, TACO, H2O): a zero pose is the flat hand.
            False (smplx default; HOT3D): ``hands_mean`` is added to the finger pose.
        center_idx: if set, the keypoints/vertices are shifted so that native joint ``center_idx``
            sits at the origin before ``trans`` is added (TACO: 0, so the wrist is at ``trans``).
        fix_left_shapedirs: flip the sign of ``shapedirs[:, 0]`` on the left model (the known MANO
            v1.2 left-hand bug that smplx-based pipelines such as HOT3D's correct).
    """

    def __init__(self, model: ManoModel, *, use_pca: bool = False, ncomps: int = 45, flat_hand_mean: bool = True,
                 center_idx: int | None = None, fix_left_shapedirs: bool = False):
        if use_pca and not 1 <= ncomps <= model.hands_components.shape[0]:
            raise InputError(f"ncomps={ncomps} is not valid; valid: 1..{model.hands_components.shape[0]}")
        if center_idx is not None and not 0 <= center_idx < 16:
            raise InputError(f"center_idx={center_idx} is not valid; valid: None or 0..15 (MANO native joints)")
        self.model, self.side = model, model.side
        self.use_pca, self.ncomps = use_pca, (ncomps if use_pca else 45)
        self.flat_hand_mean, self.center_idx = flat_hand_mean, center_idx
        shapedirs = model.shapedirs
        if fix_left_shapedirs and model.side == "left":
            shapedirs = shapedirs.copy()
            shapedirs[:, 0, :] *= -1.0
        self._shapedirs = shapedirs
        self._tips = np.asarray(TIP_VERTICES[model.side])
        # joints depend on the shape only: J = J_regressor @ (v_template + shapedirs @ betas)
        self._J_template = model.J_regressor @ model.v_template  # (16, 3)
        self._J_shapedirs = np.einsum("jv,vcb->jcb", model.J_regressor, shapedirs)  # (16, 3, n_betas)

    @property
    def n_pose(self) -> int:
        """Finger-pose length expected after the 3 global-orient values (45, or ``ncomps``)."""
        return self.ncomps

    def finger_pose(self, coeffs) -> np.ndarray:
        """``(*B, n_pose)`` -> ``(*B, 45)`` axis-angle finger pose (PCA expansion and mean added)."""
        c = np.asarray(coeffs, dtype=np.float64)
        full = c @ self.model.hands_components[: self.ncomps] if self.use_pca else c
        return full if self.flat_hand_mean else full + self.model.hands_mean

    def __call__(self, pose, betas=None, trans=None, *, global_orient=None,
                 return_vertices: bool = False) -> ManoOutput:
        """Evaluate the hand.

        Args:
            pose: ``(*B, 3 + n_pose)`` global orient followed by the finger pose (manopth layout), or
                ``(*B, n_pose)`` when ``global_orient`` is given separately.
            betas: ``(*B, n_betas)`` or ``(n_betas,)`` shape; zeros if None.
            trans: ``(*B, 3)`` translation in metres; zeros if None.
            global_orient: ``(*B, 3)`` axis-angle of the wrist.
            return_vertices: also skin all 778 vertices (otherwise only the five tip vertices).
        """
        pose = np.asarray(pose, dtype=np.float64)
        if global_orient is not None:
            go = np.asarray(global_orient, dtype=np.float64)
            pose = np.concatenate([np.broadcast_to(go, pose.shape[:-1] + (3,)), pose], axis=-1)
        if pose.shape[-1:] != (3 + self.n_pose,):
            mode = f"PCA with ncomps={self.ncomps}" if self.use_pca else "full axis-angle"
            raise InputError(f"MANO pose has {pose.shape[-1]} values per hand; {mode} expects 3 + {self.n_pose}")
        batch = pose.shape[:-1]
        P = pose.reshape(-1, pose.shape[-1])
        n = P.shape[0]
        m = self.model
        nb = self._shapedirs.shape[-1]
        b = np.zeros((n, nb)) if betas is None else np.broadcast_to(
            np.asarray(betas, dtype=np.float64)[..., :nb], batch + (nb,)).reshape(n, nb)
        t = np.zeros((n, 3)) if trans is None else np.broadcast_to(
            np.asarray(trans, dtype=np.float64), batch + (3,)).reshape(n, 3)

        full = np.concatenate([P[:, :3], self.finger_pose(P[:, 3:])], axis=1)  # (n, 48)
        R = rotation_from_axis_angle(full.reshape(n, 16, 3))  # (n, 16, 3, 3)

        J = self._J_template + np.einsum("jcb,nb->njc", self._J_shapedirs, b)  # (n, 16, 3)
        G = np.zeros((n, 16, 4, 4))
        G[..., 3, 3] = 1.0
        G[:, 0, :3, :3], G[:, 0, :3, 3] = R[:, 0], J[:, 0]
        for i in range(1, 16):
            par = m.parents[i]
            G[:, i, :3, :3] = G[:, par, :3, :3] @ R[:, i]
            G[:, i, :3, 3] = np.einsum("nij,nj->ni", G[:, par, :3, :3], J[:, i] - J[:, par]) + G[:, par, :3, 3]
        joints = G[:, :, :3, 3].copy()

        vids = np.arange(778) if return_vertices else self._tips
        verts = self._skin(vids, R, J, G, b)  # (n, len(vids), 3)
        tips = verts[:, self._tips] if return_vertices else verts
        kp = reorder_keypoints(np.concatenate([joints, tips], axis=1), MANO_TO_UNIFIED)

        shift = t[:, None, :]
        if self.center_idx is not None:
            shift = shift - joints[:, self.center_idx][:, None, :]
        kp, joints = kp + shift, joints + shift
        if return_vertices:
            verts = verts + shift
        T = np.zeros((n, 4, 4))
        T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = R[:, 0], joints[:, 0], 1.0
        return ManoOutput(
            keypoints=kp.reshape(batch + (21, 3)),
            joints=joints.reshape(batch + (16, 3)),
            T_params_wrist=T.reshape(batch + (4, 4)),
            vertices=verts.reshape(batch + (778, 3)) if return_vertices else None,
        )

    def _skin(self, vids: np.ndarray, R: np.ndarray, J: np.ndarray, G: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Linear blend skinning of vertices ``vids``: ``(n, len(vids), 3)`` before any shift."""
        m = self.model
        n = R.shape[0]
        v_shaped = m.v_template[vids] + np.einsum("vcb,nb->nvc", self._shapedirs[vids], b)
        pose_feat = (R[:, 1:] - np.eye(3)).reshape(n, 135)
        v_posed = v_shaped + np.einsum("vcp,np->nvc", m.posedirs[vids], pose_feat)
        # A_i = G_i @ [I, -J_i]: moves rest-pose points with joint i's transform
        A = G.copy()
        A[:, :, :3, 3] -= np.einsum("nkij,nkj->nki", G[:, :, :3, :3], J)
        Tv = np.einsum("vk,nkij->nvij", m.weights[vids], A)
        return np.einsum("nvij,nvj->nvi", Tv[..., :3, :3], v_posed) + Tv[..., :3, 3]


def mano_layer(side: str, mano_dir: str | os.PathLike | None = None, **settings: Any) -> ManoLayer:
    """:class:`ManoLayer` for ``side`` from the MANO folder (``--mano-dir`` / ``$UNIDEX_MANO_DIR``)."""
    return ManoLayer(load_mano_model(side, mano_dir), **settings)
