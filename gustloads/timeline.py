"""Time stamps of a run's phases in every process, for the benchmarks (``GUSTLOADS_TIMELINE``).

With ``GUSTLOADS_TIMELINE=FILE`` in the environment, the parent and every worker append
one JSON line per event to FILE: the event's name, the process id, the system-wide
monotonic clock (``time.monotonic``, one clock for all processes on Linux), the process's
CPU time so far (all its threads, ``cpu``; the calling thread's alone, ``tcpu``) and the
event's details. Without the variable
:func:`mark` returns at once, and a run writes nothing. ``benchmarks/issue19.py``
(section 6) reads the lines back: when the parent is busy, when a worker waits.
"""

from __future__ import annotations

import json
import os
import time

TIMELINE_ENV = "GUSTLOADS_TIMELINE"
"""The environment variable naming the file the time stamps are appended to."""


def mark(event: str, **detail) -> None:
    """Append one time stamp to the timeline file, when ``GUSTLOADS_TIMELINE`` names one.

    Parameters
    ----------
    event : str
        What happened (``"deck read"``, ``"job start"`` ...).
    **detail
        JSON-serialisable details (a job's first case index, a batch's size ...).
    """
    path = os.environ.get(TIMELINE_ENV)
    if not path:
        return
    line = json.dumps({"event": event, "pid": os.getpid(), "t": time.monotonic(),
                       "cpu": time.process_time(), "tcpu": time.thread_time(),
                       **detail}) + "\n"
    # one write of a short line on an O_APPEND descriptor: lines of several processes
    # never interleave
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line.encode())
    finally:
        os.close(fd)


def read(path) -> list[dict]:
    """Return the time stamps of a timeline file, in file order."""
    with open(path) as fh:
        return [json.loads(line) for line in fh if line.strip()]
