"""A process and its descendants from /proc (Linux): the benchmarks' memory and CPU probes.

A run's processes are not all waited-for children of the benchmark (a fork server's
workers are not), so resource usage is read per process from /proc instead.

Also the environment of a benchmark's child run (:func:`tree_env`): the child imports the
same tree as the benchmark itself, whatever the caller's folder and PYTHONPATH.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

PAGE = os.sysconf("SC_PAGE_SIZE")
TICK = os.sysconf("SC_CLK_TCK")


def tree(pid: int) -> list[int]:
    """Return ``pid`` and every live descendant of it."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        try:
            for t in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{t}/children") as fh:
                    todo += [int(c) for c in fh.read().split()]
        except OSError:
            pass
    return out


def rss(pid: int) -> int:
    """Return the resident set of process ``pid``, bytes (0 once it is gone)."""
    try:
        with open(f"/proc/{pid}/statm") as fh:
            return int(fh.read().split()[1]) * PAGE
    except OSError:
        return 0


def own_cpu(pid: int) -> float | None:
    """Return the user + system CPU of process ``pid`` itself (not its children), s."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            f = fh.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(f[11]) + int(f[12])) / TICK


def tree_env(root: Path) -> dict:
    """Return this process's environment with ``root`` first on PYTHONPATH.

    A child ``python -m gustloads.cli`` puts its working folder first on sys.path and
    then PYTHONPATH, else the installed package (an editable install of another tree):
    run with this environment and ``cwd=root`` it imports ``root``'s gustloads, the code
    the benchmark itself imports, and no other tree's by accident.
    """
    rest = os.environ.get("PYTHONPATH")
    return dict(os.environ, PYTHONPATH=str(root) + (os.pathsep + rest if rest else ""))


def tree_code(root: Path) -> str:
    """Return ``root`` with its git commit (and ``+changes`` if it has uncommitted ones)."""
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return f"{root} (not a git checkout)"
    return f"{root} at {head}{' +changes' if dirty else ''}"
