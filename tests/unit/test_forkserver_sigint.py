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
print(comm, same, p.exitcode, open(f"/proc/{tracker}/cmdline", "rb").read() == mine,
      q.exitcode)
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
    assert got["plain"] == ["gustloads-pool", "True", "0", "True", "7"]
    assert got["numpy"][1:4] == ["False", "0", "False"] and got["numpy"][0] != "gustloads-pool"
