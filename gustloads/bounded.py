"""Run a reader of a possibly damaged file in a forked child, within a time budget.

The HDF5 library can loop forever or crash on a damaged file (one flipped
bit in a global heap is enough), inside C code that no Python signal handler
interrupts. :func:`run_bounded` runs such a reader in a ``fork`` child, which
reports a small JSON answer through a pipe; a child that does not answer
within the budget is killed, and one that dies is reported, so the caller
can refuse the file in one line instead of hanging or crashing with it.
"""

from __future__ import annotations

import json
import os
import resource
import select
import signal
import time
from collections.abc import Callable


class BoundExceeded(Exception):
    """The reader did not finish within its budget, or its process died.

    ``reason`` is a short phrase for an error message (no file contents).
    """

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


CHILD_MEMORY_BYTES = 4 << 30
"""Address space a reader child may add to what it inherited: a damaged size field
cannot make it allocate the machine's memory."""


def _limit_memory() -> None:
    try:
        with open("/proc/self/statm") as fh:
            vm = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        want = vm + CHILD_MEMORY_BYTES
        if hard == resource.RLIM_INFINITY or want < hard:
            resource.setrlimit(resource.RLIMIT_AS, (want, hard))
    except (OSError, ValueError):  # no /proc or no permission: the time bound still holds
        pass


def _die_with_parent() -> None:
    """Linux: the child gets SIGKILL when its parent dies (a killed reader leaves no spinner)."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def run_bounded(fn: Callable[[], dict], timeout_s: float) -> dict:
    """``fn()`` in a forked child, killed after ``timeout_s`` seconds of wall time.

    Parameters
    ----------
    fn : callable returning a JSON-serialisable dict
        Runs in the child only; exceptions it raises are the caller's to
        turn into answers (an uncaught one is reported as a crash).
    timeout_s : float
        Wall-time budget, s.

    Returns
    -------
    dict
        ``fn``'s answer. Without ``os.fork`` (not POSIX) ``fn`` runs in-process.

    Raises
    ------
    BoundExceeded
        The child did not answer in time (it is killed), or died.
    """
    if not hasattr(os, "fork"):  # pragma: no cover - POSIX only
        return fn()
    rfd, wfd = os.pipe()
    pid = os.fork()
    if pid == 0:  # child: answer through the pipe, never return into the caller's code
        code = 0
        try:
            os.close(rfd)
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            _die_with_parent()
            _limit_memory()
            data = json.dumps(fn()).encode()
            view = memoryview(data)
            while view:
                n = os.write(wfd, view)
                view = view[n:]
        except BaseException:  # noqa: BLE001 - any failure is an unanswered child
            code = 70
        finally:
            os._exit(code)
    os.close(wfd)
    chunks = []
    deadline = time.monotonic() + timeout_s
    try:
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise BoundExceeded(f"reading it did not finish within {timeout_s:.0f} s")
            ready, _, _ = select.select([rfd], [], [], left)
            if not ready:
                continue
            part = os.read(rfd, 1 << 16)
            if not part:
                break
            chunks.append(part)
    except BaseException:
        _kill(pid)
        raise
    finally:
        os.close(rfd)
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        raise BoundExceeded(f"reading it crashed the HDF5 reader (signal "
                            f"{os.WTERMSIG(status)})")
    if not chunks or os.WEXITSTATUS(status) != 0:
        raise BoundExceeded("reading it failed without an answer (out of memory?)")
    return json.loads(b"".join(chunks))


def _kill(pid: int) -> None:
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:
        pass
