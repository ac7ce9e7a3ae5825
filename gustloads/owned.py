"""Temporary folders a process owns, that outlive it only if it is killed, and their clean-up.

A folder is made as ``PREFIX<pid>-<random>`` and holds a lock file (:data:`LOCK`) that its
process keeps an exclusive ``flock`` on while it lives, taken before the folder gets that
name (:func:`make`): a folder whose lock can be taken belongs to a process that has ended,
whatever pid namespace it ran in (one without a lock file, an older gustloads', is judged
by the pid in its name).
:func:`remove_dead` removes the folders of processes that are gone: a run's task spool in
/dev/shm, the temporary results file of ``run -o -``, the copies of ``-`` on stdin and
stdout, which a SIGKILL leaves behind.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile

LOCK = ".lock"
"""The lock file in each owned folder."""

RUN_PREFIX = "gustloads-run-"
"""``run -o -``'s folder of its temporary results file."""
STDIN_PREFIX = "gustloads-stdin-"
"""The folder of the copy of an HDF5 input given as ``-``."""
STDOUT_PREFIX = "gustloads-stdout-"
"""The folder of an output written to ``-`` (a report, a picture, a model)."""
TEMPORARY_PREFIXES = (RUN_PREFIX, STDIN_PREFIX, STDOUT_PREFIX)
"""The owned folders made in the temporary folder."""

_HELD: dict[str, int] = {}
"""Folder -> the descriptor holding its lock (this process's folders)."""


def alive(pid: int) -> bool:
    """Tell whether process ``pid`` exists in this pid namespace (another user's counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def owner_gone(folder: str, prefix: str) -> bool:
    """Tell whether the process that made ``folder`` (named ``prefix<pid>-...``) has ended.

    Its lock free; without a lock file, by the pid in its name, in this pid namespace. A name
    without ``<pid>-`` after the prefix (another program's, or an older gustloads') is never
    judged gone.
    """
    import fcntl

    if folder in _HELD:
        return False
    pid, sep, _ = os.path.basename(folder)[len(prefix):].partition("-")
    if not sep or not pid.isdigit():
        return False
    try:
        fd = os.open(os.path.join(folder, LOCK), os.O_RDWR)
    except FileNotFoundError:
        return int(pid) != os.getpid() and not alive(int(pid))
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:  # held: the process is alive
        return False
    finally:
        os.close(fd)  # the lock, if taken, goes with it: rmtree follows at once
    return True


def remove_dead(base: str, prefix: str | tuple[str, ...]) -> None:
    """Remove the folders ``prefix*`` in ``base`` whose process is gone (:func:`owner_gone`).

    ``prefix``: one, or a tuple of them (one listing of ``base`` for all).
    """
    prefixes = (prefix,) if isinstance(prefix, str) else prefix
    with contextlib.suppress(OSError):
        for name in os.listdir(base):
            for p in prefixes:
                if name.startswith(p):
                    folder = os.path.join(base, name)
                    if owner_gone(folder, p):
                        shutil.rmtree(folder, ignore_errors=True)
                    break


def remove_dead_temporaries() -> None:
    """Remove the owned folders of :data:`TEMPORARY_PREFIXES` whose process is gone."""
    remove_dead(tempfile.gettempdir(), TEMPORARY_PREFIXES)


def make(prefix: str, base: str | None = None) -> str:
    """Create an owned folder ``prefix<pid>-*`` in ``base`` (default: the temporary folder).

    The dead processes' folders of the same prefix there are removed first.

    Raises
    ------
    OSError
        The folder or its lock cannot be made (nothing is left).
    """
    import fcntl

    base = tempfile.gettempdir() if base is None else base
    remove_dead(base, prefix)
    # made and locked under a name no sweeper looks at ('.' first), then renamed into the
    # swept name: a sweeper never sees a live process's folder with its lock free
    hidden = tempfile.mkdtemp(prefix=f".{prefix}{os.getpid()}-", dir=base)
    fd = None
    try:
        fd = os.open(os.path.join(hidden, LOCK), os.O_RDWR | os.O_CREAT, 0o600)
        fcntl.flock(fd, fcntl.LOCK_EX)
        folder = os.path.join(base, os.path.basename(hidden)[1:])
        os.rename(hidden, folder)  # atomic; mkdtemp's random part makes the name unique
    except OSError:
        if fd is not None:
            os.close(fd)
        shutil.rmtree(hidden, ignore_errors=True)
        raise
    _HELD[folder] = fd
    return folder


def release(folder: str | None) -> None:
    """Remove an owned folder of this process and what is in it, and drop its lock."""
    if folder is None:
        return
    shutil.rmtree(folder, ignore_errors=True)
    fd = _HELD.pop(folder, None)
    if fd is not None:
        os.close(fd)


@contextlib.contextmanager
def folder(prefix: str):
    """Yield an owned folder in the temporary folder (:func:`make`), removed on exit."""
    path = make(prefix)
    try:
        yield path
    finally:
        release(path)
