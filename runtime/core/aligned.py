"""Scratch rows for the compiled loops, aligned to 64-byte cache lines.

numpy's buffers are 16-byte aligned, so a row starts either on a 32-byte boundary or half-way
into one, and with it every 32-byte SIMD load and store of a loop is whole or split across two
cache lines. Which one a run gets depends on where malloc put its arrays; the split case
measured ~25% slower per RK4 step at N = 4096 (the paper's traffic model). The steppers
therefore work on the rows of one 64-byte aligned block, each row padded to a multiple of 8
doubles, and copy the caller's state in and out once per call.
"""

from __future__ import annotations

import numpy as np

ALIGNMENT = 64  # bytes: a cache line (and an AVX-512 vector)


def aligned_rows(rows: int, n: int) -> np.ndarray:
    """An uninitialised block of float64 rows that all start on a 64-byte boundary.

    Parameters
    ----------
    rows : int
        Number of rows.
    n : int
        The length each row must hold; the row length is n rounded up to a multiple of 8.

    Returns
    -------
    numpy.ndarray
        C-contiguous, shape (rows, n'); use ``row[:n]`` (numba keeps such slices C-contiguous).
    """
    per_line = ALIGNMENT // 8
    stride = -(-n // per_line) * per_line
    buffer = np.empty(rows * stride + per_line)
    start = (-buffer.ctypes.data % ALIGNMENT) // 8
    return buffer[start:start + rows * stride].reshape(rows, stride)
