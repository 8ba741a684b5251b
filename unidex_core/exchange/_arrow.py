"""Numpy and Python values -> Arrow arrays, built from buffers.

``pyarrow.array`` (and ``Table.from_pylist``, ``pa.scalar`` ...) check their input for pandas
types and so import pandas on first use: 0.5 s of CPU once per process, for nothing a dataset
needs. The writer and the spools build their arrays here instead; the arrays are the ones
``pyarrow.array`` gives (no nulls; NaN stays a value).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["arrow_flat", "arrow_values", "arrow_row"]


def arrow_flat(arr: np.ndarray):
    """A numeric or bool numpy array -> the flat Arrow array of its values (``pyarrow.array(arr.reshape(-1))``)."""
    import pyarrow as pa

    a = np.ascontiguousarray(arr).reshape(-1)
    if a.dtype == np.bool_:  # Arrow packs booleans into bits
        return pa.Array.from_buffers(pa.bool_(), len(a), [None, pa.py_buffer(np.packbits(a, bitorder="little"))])
    return pa.Array.from_buffers(pa.from_numpy_dtype(a.dtype), len(a), [None, pa.py_buffer(a)])


def arrow_values(typ, values: list[Any] | np.ndarray):
    """Values (no ``None``) of the Arrow type ``typ`` -> an Arrow array of that type (a value of another type, or
    a non-integral float for an integer type, raises TypeError: stricter than pyarrow, which truncates).

    Types: bool, integers, floats, string, and lists of these (nested to any depth). A list value may be
    a numpy array (its first axis the list's items), and ``values`` an array of equally long lists
    ``(n, items, ...)``: numbers go to Arrow without passing through Python objects.
    """
    import pyarrow as pa

    if pa.types.is_list(typ):
        if isinstance(values, np.ndarray) and values.ndim >= 2:  # n lists of values.shape[1] items each
            n, k = values.shape[:2]
            offsets = np.arange(0, n * k + 1, k, dtype=np.int32)
            flat: Any = values.reshape(n * k, *values.shape[2:])
        else:
            offsets = np.zeros(len(values) + 1, dtype=np.int32)
            np.cumsum([len(v) for v in values], out=offsets[1:])
            if len(values) and all(isinstance(v, np.ndarray) and v.ndim for v in values):
                flat = np.concatenate(values)
            else:
                flat = [x for v in values for x in v]
        return pa.ListArray.from_arrays(arrow_flat(offsets), arrow_values(typ.value_type, flat), type=typ)
    if pa.types.is_string(typ):
        bad = [v for v in values if not isinstance(v, str)]
        if bad:
            raise TypeError(f"a string column got {bad[0]!r} ({type(bad[0]).__name__}), not str")
        data = [v.encode("utf-8") for v in values]
        offsets = np.zeros(len(data) + 1, dtype=np.int32)
        np.cumsum([len(d) for d in data], out=offsets[1:])
        buffers = [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(data))]
        return pa.Array.from_buffers(pa.string(), len(data), buffers)
    if pa.types.is_boolean(typ):
        return arrow_flat(np.array(values, dtype=bool))
    if pa.types.is_integer(typ):
        raw = np.asarray(values)
        if raw.dtype.kind not in "biu" and len(raw) and not np.array_equal(raw, np.trunc(raw)):
            raise TypeError(f"an integer column ({typ}) got non-integral values")  # pyarrow refuses to truncate
    return arrow_flat(np.array(values, dtype=typ.to_pandas_dtype()))


def arrow_row(row: dict[str, Any], schema):
    """One row ``{column: Python value}`` -> a one-row Table of ``schema`` (``Table.from_pylist([row], schema)``)."""
    import pyarrow as pa

    missing = [f.name for f in schema if f.name not in row]
    if missing:
        raise KeyError(f"row lacks column(s) {missing}")
    return pa.Table.from_arrays([arrow_values(f.type, [row[f.name]]) for f in schema], schema=schema)
