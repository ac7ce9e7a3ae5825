"""A watchdog for a test step that could block forever (a FIFO, a damaged HDF5 file).

It asserts no speed: the limit is far above any normal duration, and its only job is
that a hang fails the one test with a clear message instead of stopping the whole run
(or, under pytest-xdist, killing the worker through SIGALRM's default action).
"""

from __future__ import annotations

import contextlib
import signal


class Hung(AssertionError):
    """The guarded step did not return within the watchdog's limit."""


@contextlib.contextmanager
def hang_guard(seconds: int, what: str):
    """Fail with :class:`Hung` if the body has not returned after ``seconds`` (SIGALRM;
    main thread only, as pytest runs tests)."""
    def expire(signum, frame):
        raise Hung(f"{what}: still running after {seconds} s (hung)")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
