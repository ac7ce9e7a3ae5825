"""Ctrl-C is the parent's to handle: the fork server starts with SIGINT blocked.

A Ctrl-C reaches the whole process group; a fork server still importing the solver
printed its own KeyboardInterrupt traceback (REVIEW9, noticed: "tracebacks only with
--debug"). The server now starts with SIGINT blocked, and the parent's mask is as before.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PROBE = """
import signal
from multiprocessing import forkserver
from gustloads.forkserver import start_fork_server
start_fork_server()
pid = forkserver._forkserver._forkserver_pid
line = next(s for s in open(f"/proc/{pid}/status") if s.startswith("SigBlk:"))
blocked = int(line.split()[1], 16)
print(bool(blocked >> (signal.SIGINT - 1) & 1),
      signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, set()))
"""


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc")
def test_the_fork_server_starts_with_sigint_blocked_and_the_parent_does_not():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True,
                         text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "False"]


FORKED = """
import gc, os, sys
from multiprocessing import forkserver
if sys.argv[1] == "numpy":
    import numpy  # noqa: F401 - a BLAS started: the server must be a new interpreter
from gustloads.forkserver import mp_context, start_fork_server
gc.disable()  # as `run` starts it: the workers collect all the same
start_fork_server()
gc.enable()
pid = forkserver._forkserver._forkserver_pid
from multiprocessing import resource_tracker
mine = open("/proc/self/cmdline", "rb").read()
same = open(f"/proc/{pid}/cmdline", "rb").read() == mine
tracker = resource_tracker._resource_tracker._pid
p = mp_context().Process(target=os.getpid)
p.start()
p.join()
comm = open(f"/proc/{pid}/comm").read().strip()  # named before it serves
q = mp_context().Process(target=exec, args=("import gc, os; os._exit(7 if gc.isenabled() "
                                            "and gc.get_freeze_count() else 5)",))
q.start()
q.join()
import time
for _ in range(100):  # the tracker names itself first thing: a moment at most
    named = open(f"/proc/{tracker}/comm").read().strip()
    if named != "python" or sys.argv[1] == "numpy":
        break
    time.sleep(0.05)
print(comm, same, p.exitcode, open(f"/proc/{tracker}/cmdline", "rb").read() == mine,
      q.exitcode, named)
"""


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc")
def test_the_fork_server_is_a_fork_of_the_run_unless_numpy_is_imported_first():
    """No second interpreter to start (``gustloads run -j N`` at its start): the server is a
    fork of the caller, named ``gustloads-pool``, and so is the resource tracker; after
    numpy (a BLAS with its threads started) both are multiprocessing's own new
    interpreters. The workers run either way."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    got = {}
    for mode in ("plain", "numpy"):
        out = subprocess.run([sys.executable, "-c", FORKED, mode], env=env, capture_output=True,
                             text=True, timeout=60, cwd=ROOT)
        assert out.returncode == 0, out.stderr
        got[mode] = out.stdout.split()
    # the tracker a fork too; the workers collect (the preload frozen)
    assert got["plain"] == ["gustloads-pool", "True", "0", "True", "7", "gustloads-track"]
    assert got["numpy"][1:4] == ["False", "0", "False"] and got["numpy"][0] != "gustloads-pool"


def _probe(code: str) -> list[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


KEEP_ONLY = """
import os
from gustloads import forkserver as f
def is_open(fd):
    try:
        os.fstat(fd)
        return True
    except OSError:
        return False
a, b = os.pipe()
c, d = os.pipe()
calls = []
real = os.closerange
os.closerange = lambda *x: calls.append(x)
f._keep_only((c,))
print(is_open(a), is_open(b), is_open(c), is_open(d), is_open(1), not calls)
os.closerange = real
e, g = os.pipe()
def no_proc(path):
    raise OSError("no /proc")
os.listdir = no_proc
f._keep_only((c,))
print(is_open(c), is_open(e), is_open(g), is_open(2))
"""


@pytest.mark.skipif(not Path("/proc/self/fd").exists(), reason="needs /proc")
def test_a_forked_helper_closes_the_descriptors_proc_lists_not_every_number():
    """REVIEW10 F6: closing every number up to the limit is a million calls on a kernel
    without close_range; the helpers close what /proc/self/fd lists, the range only
    where there is no /proc."""
    assert _probe(KEEP_ONLY) == ["False", "False", "True", "False", "True", "True",
                                 "True", "False", "False", "True"]


FORGET = """
import os
from multiprocessing import forkserver, resource_tracker
from gustloads import forkserver as f
r, w = os.pipe()
rt = resource_tracker._resource_tracker
rt._fd, rt._pid = w, 12345
forkserver._forkserver._lock.acquire()  # as the forking thread held it
f._forget_the_runs_helpers()
print(rt._fd, rt._pid, forkserver._forkserver._lock.acquire(blocking=False))
"""


def test_the_forked_server_forgets_the_runs_tracker_pipe_and_lock():
    """REVIEW10 F2: the server closed its copy of the tracker's pipe; a stale number there
    would be written to (and closed) as the tracker's once reused."""
    assert _probe(FORGET) == ["None", "None", "True"]


FAILED_CHILD = """
from gustloads import forkserver as f
def boom(*args):
    raise RuntimeError("a helper's set-up failed")
f._in_child = boom
try:
    f.start_fork_server()
except Exception:
    pass
print("after")
"""


def test_a_helper_that_fails_before_it_serves_never_runs_the_callers_code():
    """REVIEW10 F3: an exception in a forked helper before its own guard unwound into the
    caller's frames (a second copy of `gustloads run`); it ends the helper instead."""
    assert _probe(FAILED_CHILD) == ["after"]


def test_helpers_are_forked_only_on_linux(monkeypatch):
    """Off Linux (macOS: a fork without exec that then loads Accelerate is not safe) the fork
    server and tracker are multiprocessing's own, not forks of the run (REVIEW10 F11)."""
    import threading

    from gustloads import forkserver as f

    # the check's other conditions made to hold, so that the platform alone decides
    monkeypatch.delitem(sys.modules, "numpy", raising=False)
    monkeypatch.setattr(threading, "active_count", lambda: 1)
    monkeypatch.setattr(threading, "current_thread", threading.main_thread)
    monkeypatch.setattr(sys, "platform", "linux")
    assert f._can_fork() is True
    monkeypatch.setattr(sys, "platform", "darwin")
    assert f._can_fork() is False
