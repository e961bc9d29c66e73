"""Chunks as Arrow tables and back, without pandas.

pyarrow's converters (``pa.array``, ``pq.read_table``, ``to_numpy``) import
pandas when it is installed: 55 MB a sweep's driver does not need. These build
the arrays from NumPy buffers and read them back the same way, so the
command line's driver stays small (docs/sweeps.md, "How chunks run").
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

#: Arrow types of the NumPy column kinds a chunk has.
_TYPES = {"f": "float64", "i": "int64"}


def _strings(values: list[str]) -> Any:
    import pyarrow as pa

    encoded = [value.encode("utf-8", "replace") for value in values]
    offsets = np.zeros(len(encoded) + 1, dtype=np.int64)
    np.cumsum([len(item) for item in encoded], out=offsets[1:])
    return pa.Array.from_buffers(pa.large_string(), len(encoded),
                                 [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded))])


def arrow_column(values: np.ndarray, categories: tuple[str, ...] | None = None) -> Any:
    """One column as an Arrow array: numbers from their buffer, strings as UTF-8, and
    strings drawn from ``categories`` dictionary-encoded (int8 codes)."""
    import pyarrow as pa

    if categories is not None:
        codes = np.zeros(len(values), dtype=np.int8)
        for code, name in enumerate(categories):
            codes[values == name] = code
        indices = pa.Array.from_buffers(pa.int8(), len(codes), [None, pa.py_buffer(codes)])
        return pa.DictionaryArray.from_arrays(indices, _strings(list(categories)))
    if values.dtype.kind in _TYPES:
        array = np.ascontiguousarray(values, dtype=_TYPES[values.dtype.kind])
        return pa.Array.from_buffers(getattr(pa, _TYPES[values.dtype.kind])(), len(array),
                                     [None, pa.py_buffer(array)])
    return _strings([str(value) for value in values])


def numpy_column(column: Any) -> np.ndarray:
    """An Arrow column (chunked or not) as a NumPy array: numbers as float64 or int64,
    strings and dictionary-encoded strings as an object array of str."""
    import pyarrow as pa

    array = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    if isinstance(array, pa.DictionaryArray):
        names = np.array(array.dictionary.to_pylist(), dtype=object)
        codes = numpy_column(array.indices).astype(np.int64)
        return names[codes]
    if pa.types.is_integer(array.type) or pa.types.is_floating(array.type):
        name = str(array.type)
        dtype = np.dtype({"double": "float64", "float": "float32", "halffloat": "float16"}
                         .get(name, name))
        data = np.frombuffer(array.buffers()[1], dtype=dtype, count=len(array) + array.offset)
        return data[array.offset:].copy()
    return np.array(array.to_pylist(), dtype=object)


def read_columns(path: str | Path, names: list[str]) -> dict[str, np.ndarray]:
    """The columns ``names`` of one Parquet file (``ParquetFile.read``: no pandas)."""
    import pyarrow.parquet as pq

    table = pq.ParquetFile(path).read(columns=names)
    return {name: numpy_column(table.column(name)) for name in names}
