"""Process-wide settings: one BLAS thread per process (set before numpy loads), malloc.

Kept free of numpy so that the CLI can apply it before anything imports numpy.
"""

from __future__ import annotations

import os

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
               "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
"""Environment variables that size the BLAS/OpenMP thread pools of numpy's libraries."""


def one_blas_thread() -> None:
    """Ask for one BLAS thread unless the user set a count; effective before numpy loads.

    -j N then uses N cores, and results do not depend on -j (threaded BLAS
    reductions round differently).
    """
    for v in THREAD_VARS:
        os.environ.setdefault(v, "1")


MALLOC_ENV = "GUSTLOADS_MALLOC"
"""Set to ``default`` to leave glibc's malloc settings alone (:func:`tune_malloc`)."""
MMAP_THRESHOLD_BYTES = 64 << 20
"""Allocations below this come from the heap (glibc's own threshold rises only to 32 MiB)."""
TRIM_THRESHOLD_BYTES = 128 << 20
"""Free memory the heap keeps at its top instead of returning it to the system."""
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # (glibc's malloc.h)


def tune_malloc() -> bool:
    """Keep the solvers' large temporaries in the heap, reused, instead of fresh mappings.

    glibc maps every allocation above its threshold afresh (at most 32 MiB; an array of
    a state-space batch's histories or a transform's spectra is often larger or in
    between) and the kernel faults in and zeroes its pages at each first touch: some
    5-10 % of a run's CPU. mallopt(M_MMAP_THRESHOLD, 64 MiB) and
    mallopt(M_TRIM_THRESHOLD, 128 MiB) let the heap serve and keep them. Process-wide;
    applied once per solving process (the -j 1 run, each worker). Skipped with
    ``GUSTLOADS_MALLOC=default``, off glibc, or where mallopt is missing.

    Returns
    -------
    bool
        Whether both settings were applied.
    """
    if os.environ.get(MALLOC_ENV, "") == "default":
        return False
    try:
        import ctypes

        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return (mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1
            and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES) == 1)
