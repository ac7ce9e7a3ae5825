"""BLAS thread settings: one thread per process, set before numpy loads.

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
