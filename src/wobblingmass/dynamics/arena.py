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

from collections.abc import Sequence

import numpy as np

#: bytes: a cache line, and the width of the widest vector load (AVX-512)
ALIGN = 64


def carve(specs: Sequence[tuple[tuple[int, ...] | int, type | np.dtype]]) -> list[np.ndarray]:
    """Zeroed C-contiguous arrays, one per ``(shape, dtype)``, one after another in one
    block, each starting on an :data:`ALIGN`-byte boundary."""
    layout = []
    total = 0
    for shape, dtype in specs:
        shp = (shape,) if isinstance(shape, int) else tuple(shape)
        dt = np.dtype(dtype)
        nbytes = int(np.prod(shp, dtype=np.int64)) * dt.itemsize
        layout.append((shp, dt, total, nbytes))
        total += max(ALIGN, -(-nbytes // ALIGN) * ALIGN)
    block = np.zeros(total + ALIGN, dtype=np.uint8)
    start = (-block.ctypes.data) % ALIGN
    return [
        block[start + off : start + off + nbytes].view(dt).reshape(shp)
        for shp, dt, off, nbytes in layout
    ]
