"""Restricted unpickling of MANO models and of datasets' MANO parameter pickles.

A pickle is a program: every global it names is looked up by ``find_class`` and may then be
called. The unpicklers below resolve a global only when its exact ``module.name`` is on an
allow-list of constructors that real MANO / HOI4D / TACO pickles use (numpy array and scalar
reconstruction, plain containers, torch tensor rebuilding); anything else is refused before it is
looked up, so nothing from the file runs. chumpy and scipy.sparse classes (MANO models only) are
not imported at all: they become inert stand-ins that only receive their pickled state.
"""

from __future__ import annotations

import io
import os
import pickle
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from unidex_core.errors import InputError

__all__ = ["RefusedGlobalError", "TORCH_GLOBALS", "read_param_pickle"]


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
