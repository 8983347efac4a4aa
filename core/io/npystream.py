"""Append rows to a ``.npy`` file whose final length is not known in advance.

Extraction streams sprites to disk one frame at a time so that peak memory does
not depend on clip length. The header is written with room for any row count
and patched in place when the file is closed.
"""

import os

import numpy as np

__all__ = ["NpyStreamWriter"]

_HEADER_LEN = 128  # multiple of 64, room for a long shape tuple


def _header(dtype, shape):
    d = {"descr": np.lib.format.dtype_to_descr(np.dtype(dtype)), "fortran_order": False, "shape": tuple(shape)}
    text = repr(d).encode("latin1")
    magic = np.lib.format.magic(1, 0)
    pad = _HEADER_LEN - len(magic) - 2 - len(text) - 1
    if pad < 0:
        raise ValueError(f"npy header too long for shape {shape}")
    body = text + b" " * pad + b"\n"
    return magic + len(body).to_bytes(2, "little") + body


class NpyStreamWriter:
    """Write a C-ordered ``.npy`` array row by row.

    Parameters
    ----------
    path : str
        File to create.
    row_shape : tuple of int
        Shape of one row (the array's shape without its first axis).
    dtype : numpy dtype
        Element type.
    """

    def __init__(self, path, row_shape, dtype):
        self.path = os.fspath(path)
        self.row_shape = tuple(int(s) for s in row_shape)
        self.dtype = np.dtype(dtype)
        self.count = 0
        self._fh = open(self.path, "wb")
        self._fh.write(_header(self.dtype, (0,) + self.row_shape))

    def append(self, row):
        """Append one row (or a block of rows with a leading axis)."""
        a = np.ascontiguousarray(row, dtype=self.dtype)
        if a.shape == self.row_shape:
            n = 1
        elif a.shape[1:] == self.row_shape:
            n = a.shape[0]
        else:
            raise ValueError(f"row of shape {a.shape} does not fit {self.row_shape} in {self.path}")
        self._fh.write(a.tobytes())
        self.count += n

    def close(self):
        """Patch the header with the final row count and close the file."""
        if self._fh is None:
            return
        self._fh.seek(0)
        self._fh.write(_header(self.dtype, (self.count,) + self.row_shape))
        self._fh.close()
        self._fh = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
