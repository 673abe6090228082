"""Work arrays of the kernels, laid out in one block on cache-line boundaries.

The integrator's and the right-hand side's work arrays are small (a few hundred
bytes to a few kB each) and touched at every step.  Allocated one by one, NumPy
places them at addresses that are only 16-byte aligned and that differ from one
process to the next; measured on the benchmark landing, the same compiled
integration then took from 1.3 to 2.3 ms depending on where its scratch arrays
happened to lie (vector loads split across cache lines, and stores and loads whose
addresses alias modulo 4 kB).  :func:`carve` gives every array its own 64-byte
aligned place in one contiguous block, so the layout, and the speed, is the same
in every run.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np

#: bytes: a cache line, and the width of the widest vector load (AVX-512)
ALIGN = 64


def carve(specs: Sequence[tuple[tuple[int, ...] | int, type | np.dtype]]) -> list[np.ndarray]:
    """Zeroed C-contiguous arrays, one per ``(shape, dtype)`` (8-byte items: float64,
    int64), one after another in one block, each starting on an :data:`ALIGN`-byte
    boundary."""
    layout, total = _layout(tuple(specs))
    block = np.zeros(total + _PER_LINE)
    start = ((-block.ctypes.data) % ALIGN) // 8
    out = []
    for shp, dt, off, n in layout:
        a = block[start + off : start + off + n]
        if dt is not None:
            a = a.view(dt)
        out.append(a if len(shp) == 1 else a.reshape(shp))
    return out


_PER_LINE = ALIGN // 8  # 8-byte items per boundary


@functools.lru_cache(maxsize=64)
def _layout(specs: tuple) -> tuple[list[tuple[tuple[int, ...], np.dtype | None, int, int]], int]:
    """Each array's shape, dtype (None: float64, the block's own), offset and size, in
    items, and the block's size."""
    layout = []
    total = 0
    for shape, dtype in specs:
        shp = (shape,) if isinstance(shape, int) else tuple(shape)
        dt = np.dtype(dtype)
        if dt.itemsize != 8:
            raise ValueError(f"carve: {dt} has {dt.itemsize}-byte items: expected 8-byte items")
        n = math.prod(shp)
        layout.append((shp, None if dt == np.float64 else dt, total, n))
        total += max(_PER_LINE, -(-n // _PER_LINE) * _PER_LINE)
    return layout, total
