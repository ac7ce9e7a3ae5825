"""Work buffers kept per thread and reused across calls.

The transforms, the state-space batches and the modal free response write some 1-50 MB
of work arrays per call. Made fresh each time, their pages are faulted in and zeroed by
the kernel on every call (on this project's VM about 1 ms per MB of 4 kB pages, and numpy
asks for transparent huge pages for arrays of 4 MB or more, whose first touch there is a
lottery of 8-325 ms). Kept here, one buffer per name and thread, they are faulted in once
per process; per thread, so that threads of one process (a dask worker) never share one.

A buffer's contents are undefined when handed out. Beside each buffer ``name`` the
attributes ``name + "_zero"`` and ``name + "_left"`` of :data:`KEPT` are free for its
user's records of what is known to be zero in it; ``name + "_zero"`` is reset to None
whenever the buffer is made anew.
"""

from __future__ import annotations

import mmap
import threading

import numpy as np

KEPT = threading.local()
"""This thread's buffers by name (attributes), with their ``_zero`` records."""

MAX_BYTES = 1 << 26
"""Largest buffer kept (bytes): a larger request gets a fresh array each time."""


def unpaged(n: int, dtype) -> np.ndarray:
    """Return n undefined elements of ``dtype`` in an anonymous mapping of 4 kB pages.

    ``mmap`` (zero pages until touched) marked ``MADV_NOHUGEPAGE`` where the system
    has it (with THP "always" the kernel would otherwise back it by huge pages; with
    "madvise", this VM's, an un-madvised mapping gets none anyway). The array keeps the
    mapping alive; it is unmapped when the last view goes.
    """
    dtype = np.dtype(dtype)
    m = mmap.mmap(-1, max(n * dtype.itemsize, 1))
    if hasattr(mmap, "MADV_NOHUGEPAGE"):
        m.madvise(mmap.MADV_NOHUGEPAGE)
    return np.frombuffer(m, dtype, n)


def scratch(name: str, shape: tuple, dtype, alloc=None) -> np.ndarray:
    """Return an array of ``shape`` whose contents are undefined, this thread's buffer ``name``.

    The buffer is made by ``alloc(n, dtype)`` (default ``numpy.empty``; :func:`unpaged` for
    4 kB pages) when there is none of this dtype and at least this size, and kept; a
    request above :data:`MAX_BYTES` gets a fresh array, not kept.
    """
    dt = np.dtype(dtype)
    n = int(np.prod(shape))
    make = np.empty if alloc is None else alloc
    if n * dt.itemsize > MAX_BYTES:
        return make(n, dt).reshape(shape)
    buf = getattr(KEPT, name, None)
    if buf is None or buf.dtype != dt or buf.size < n:
        buf = make(n, dt)
        setattr(KEPT, name, buf)
        setattr(KEPT, name + "_zero", None)  # a new buffer: nothing known to be zero
    return buf[:n].reshape(shape)


def is_kept(name: str, a: np.ndarray) -> bool:
    """Whether ``a`` lives in the buffer :func:`scratch` keeps under ``name`` (not a fresh one)."""
    buf = getattr(KEPT, name, None)
    return buf is not None and np.may_share_memory(a, buf)
