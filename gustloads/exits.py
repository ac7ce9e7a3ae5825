"""Ending a process at once, without the interpreter's teardown: the one exit path.

The ``gustloads`` command (:func:`gustloads.cli.main`), the fork server of the process
pools (:mod:`gustloads.runner.preload`) and a run whose results file could not be closed
(:func:`gustloads.results._abandon`) each end with :func:`end_process`: stdout and stderr
flushed, then ``os._exit``. Only the standard library is imported here.
"""

from __future__ import annotations

import os
import sys
from typing import NoReturn


def end_process(status: int, flush_failed: int | None = None) -> NoReturn:
    """Flush stdout and stderr, then end this process with ``status`` (``os._exit``).

    Parameters
    ----------
    status : int
        The exit status, 0-255.
    flush_failed : int, optional
        The status instead of a 0 ``status`` when a flush fails (a closed pipe; Python's
        own exit gives 120). None: a failed flush is ignored (nothing left to tell).
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - e.g. a closed pipe
            if flush_failed is not None:
                status = status or flush_failed
    os._exit(status)
