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
