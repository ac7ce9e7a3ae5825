"""threads.tune_malloc: a solving process keeps large temporaries in glibc's heap.

The observable effect is where glibc places a 40 MB allocation: by default (threshold at
most 32 MiB) in a fresh mapping, with the setting in the heap. A chunk's size word (the
8 bytes before the pointer) has glibc's IS_MMAPPED bit (0x2) set for a mapped chunk.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc",
                                reason="glibc's mallopt and chunk layout")

PROBE = """
import ctypes, sys
{setup}
libc = ctypes.CDLL(None)
libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, (ctypes.c_size_t,)
libc.free.argtypes = (ctypes.c_void_p,)
p = libc.malloc(40 << 20)
size = ctypes.c_size_t.from_address(p - ctypes.sizeof(ctypes.c_size_t)).value
libc.free(p)
print("mapped" if size & 2 else "heap")
"""


def _where(setup: str, **env) -> str:
    full = {k: v for k, v in os.environ.items() if k != "GUSTLOADS_MALLOC"}
    full.update(PYTHONPATH=str(ROOT), **env)
    r = subprocess.run([sys.executable, "-c", PROBE.format(setup=setup)], capture_output=True,
                       text=True, env=full, cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_untouched_process_maps_a_large_allocation():
    assert _where("") == "mapped"  # (glibc's default: the probe itself is sound)


def test_a_worker_keeps_it_in_the_heap():
    setup = "from gustloads.runner.executors import _worker_init; _worker_init()"
    assert _where(setup) == "heap"


def test_override_leaves_malloc_alone():
    setup = ("from gustloads.threads import tune_malloc\n"
             "assert tune_malloc() is False")
    assert _where(setup, GUSTLOADS_MALLOC="default") == "mapped"
    setup = "from gustloads.runner.executors import _worker_init; _worker_init()"
    assert _where(setup, GUSTLOADS_MALLOC="default") == "mapped"


def test_tune_malloc_reports_it_applied():
    setup = "from gustloads.threads import tune_malloc\nassert tune_malloc() is True"
    assert _where(setup) == "heap"
