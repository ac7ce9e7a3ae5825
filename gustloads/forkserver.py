"""The fork server of the process pools: started early, with nothing heavy imported first.

``gustloads run -j N`` starts it before its own imports of numpy, the deck reader and the
runner (:func:`start_fork_server`), so that the server's imports of the solver run beside
them on the other core; :class:`gustloads.runner.executors.ProcessExecutor` forks its
workers from it. The server is a fork of the ``run`` command itself where that is safe
(no new interpreter to start), else multiprocessing's own. Only the standard library is
imported here.
"""

from __future__ import annotations

import contextlib
import functools
import os
import signal
import sys

from gustloads.exits import end_process
from gustloads.threads import THREAD_VARS

WORKER_PRELOAD = ("__main__", "gustloads.runner.solve_job", "gustloads.runner.executors",
                  "gustloads.model.hdf5", "gustloads.runner.preload")
"""What the fork server imports once, before it forks every worker of every pool of the
process (numpy and the solver come with these; the main script, so that no worker runs it
again; the model file reader and h5py, which every model file and the built-in GTA need,
about 0.05 s a worker otherwise; last, :mod:`gustloads.runner.preload`, which loads the
models :data:`PRELOAD_MODELS_ENV` names). A worker then imports only what a job needs
lazily (scipy for a control law). The server keeps no file open: HDF5 forks cleanly."""
PRELOAD_MODELS_ENV = "GUSTLOADS_PRELOAD_MODELS"
"""Model references (one a line) the fork server loads before it forks any worker, set
only while :func:`start_fork_server` starts it: the workers then share the loaded model's
pages instead of each reading and checking the file (about 0.1 s of CPU a worker for the
built-in GTA). A hint only: a worker loads whatever its jobs name that is not there."""
FORK_SERVER_ENV = "GUSTLOADS_FORK_SERVER"
"""Set (to 1) only while :func:`start_fork_server` starts the server: in that process,
:mod:`gustloads.runner.preload` makes the server's exit skip the interpreter teardown."""


def mp_context():
    """Return the process pools' start method: a fork server where there is one, else spawn.

    Workers forked from a server that imported the solver once start in milliseconds,
    where spawned ones import numpy and gustloads each (about 0.3 s of CPU apiece); the
    server, unlike the parent, holds no open results file and no deck.
    """
    import multiprocessing as mp

    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(list(WORKER_PRELOAD))
    return ctx


@contextlib.contextmanager
def one_thread_environment():
    """THREAD_VARS set to 1, and this process's module path, for the processes started inside.

    Restored after. The fork server is ``python -c ...``, whose first path entry is the
    current folder, and it ignores the ``sys.path`` multiprocessing hands it (CPython
    3.11): run from a folder holding another gustloads (a checkout), its workers would
    import that one. ``PYTHONPATH`` set to this process's ``sys.path`` and
    ``PYTHONSAFEPATH`` (no current folder first) make them import what this process did.
    """
    names = (*THREAD_VARS, "PYTHONPATH", "PYTHONSAFEPATH")
    saved = {v: os.environ.get(v) for v in names}
    for v in THREAD_VARS:
        os.environ[v] = "1"
    os.environ["PYTHONPATH"] = os.pathsep.join(p or os.getcwd() for p in sys.path)
    os.environ["PYTHONSAFEPATH"] = "1"
    try:
        yield
    finally:
        for v, val in saved.items():
            if val is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = val


def start_fork_server(models: tuple[str, ...] = ()) -> None:
    """Start the fork server now, so that its imports overlap the caller's work (deck, model).

    ``gustloads run -j N`` calls it before reading the deck; the first pool then forks its
    workers from a server that is ready. ``models``: references the server loads before
    it forks any worker (:data:`PRELOAD_MODELS_ENV`), when this call starts it. A no-op
    where there is no fork server.
    """
    if mp_context().get_start_method() != "forkserver":
        return
    from multiprocessing import forkserver, resource_tracker

    names = (PRELOAD_MODELS_ENV, FORK_SERVER_ENV)
    saved = {name: os.environ.pop(name, None) for name in names}
    if models:
        os.environ[PRELOAD_MODELS_ENV] = "\n".join(models)
    os.environ[FORK_SERVER_ENV] = "1"
    # Ctrl-C is the parent's to handle: the server starts with SIGINT blocked (the mask
    # survives fork and exec), so a Ctrl-C during its imports is no traceback of its own;
    # here it stays pending until the mask is restored, and is not lost. The resource
    # tracker first: starting it unblocks SIGINT and SIGTERM in this thread afterwards
    mask = None
    try:
        with one_thread_environment():  # numpy in the server, so in every worker: one thread
            if not _fork_tracker(resource_tracker._resource_tracker):
                resource_tracker.ensure_running()
            mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            if not _fork_here(forkserver._forkserver):
                forkserver.ensure_running()
    finally:
        if mask is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        for name, value in saved.items():
            os.environ.pop(name, None)
            if value is not None:
                os.environ[name] = value


def _fork_here(fs) -> bool:
    """Start the fork server ``fs`` as a fork of this process; False where it cannot be.

    :meth:`multiprocessing.forkserver.ForkServer.ensure_running` starts a new interpreter
    (about 0.04 s of CPU and as long before the server's first import: the interpreter's
    start-up and its site packages); a fork of this process, which has imported neither
    numpy nor anything else heavy yet, starts the same server loop
    (:func:`multiprocessing.forkserver.main`) at once, with this process's module path
    and environment. Only where :func:`_can_fork` (the ``gustloads`` command at its
    start) and the server's private state is as CPython 3.11 keeps it; else False and
    nothing done. The caller holds SIGINT blocked (inherited).
    """
    import socket
    from multiprocessing import connection, util

    if (not _can_fork() or hasattr(fs, "_forkserver_authkey")  # a later protocol: not forked
            or not all(hasattr(fs, a) for a in ("_lock", "_forkserver_pid",
                                                "_forkserver_alive_fd",
                                                "_forkserver_address"))):
        return False
    with fs._lock:
        if fs._forkserver_pid is not None:
            return False  # one is running: ensure_running's to check
        address = connection.arbitrary_address("AF_UNIX")
        with socket.socket(socket.AF_UNIX) as listener:
            listener.bind(address)
            if not util.is_abstract_socket_namespace(address):
                os.chmod(address, 0o600)
            listener.listen()
            # a bare descriptor: no socket object in the child's frames to close it (or
            # the number a worker reuses for something else) if it were ever finalised
            listening = listener.detach()
        alive_r, alive_w = os.pipe()
        try:
            pid = _fork()
            if pid == 0:
                try:
                    _in_child((listening, alive_r), "gustloads-pool",
                              functools.partial(_serve, listening, alive_r))
                finally:
                    os._exit(1)  # never back into the run command's frames
        except BaseException:
            os.close(alive_w)
            raise
        finally:
            os.close(alive_r)
            os.close(listening)
        fs._forkserver_address = address
        fs._forkserver_alive_fd = alive_w
        fs._forkserver_pid = pid
    return True


def _can_fork() -> bool:
    """Tell whether this process may start a helper as a fork of itself.

    Linux only (elsewhere a fork without exec that then loads the system's libraries,
    macOS's Accelerate BLAS for one, is not safe), one thread (a fork of another thread's
    held locks is not safe), the main one, and numpy not imported (a BLAS started may have
    threads of its own, and the helper's numpy must load with one BLAS thread).
    """
    import threading

    return (sys.platform.startswith("linux") and "numpy" not in sys.modules
            and threading.active_count() == 1
            and threading.current_thread() is threading.main_thread())


def _fork() -> int:
    """``os.fork``, with nothing buffered in stdout and stderr to be written twice."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    return os.fork()


def _in_child(keep, name: str, body) -> None:
    """Be a helper just forked: ``body()`` (its exit status), then ``os._exit``.

    Every inherited descriptor but stdin, stdout, stderr and ``keep`` is closed first (as
    in a new interpreter), and the process named ``name`` (``ps``, ``/proc/PID/comm``):
    the helpers share the run's command line. Never returns.
    """
    status = 1
    try:
        _keep_only(keep)
        with contextlib.suppress(OSError):
            with open("/proc/self/comm", "w") as fh:
                fh.write(name[:15])
        status = body()
    except SystemExit as exc:  # the fork server's own end, when the run closes its pipe
        status = exc.code if isinstance(exc.code, int) else 0
    except BaseException:  # noqa: BLE001 - told on stderr as the started helper would
        import traceback

        traceback.print_exc()
    finally:
        end_process(status)


def _keep_only(fds) -> None:
    """Close every descriptor of this process but 0, 1, 2 and ``fds``.

    The ones ``/proc/self/fd`` lists (a few); without it, every number up to the limit
    (one call where the kernel has close_range, else one per number).
    """
    keep = {0, 1, 2, *fds}
    try:
        listed = [int(n) for n in os.listdir("/proc/self/fd")]
    except (OSError, ValueError):
        last = 3
        for fd in sorted(f for f in keep if f >= 3):
            os.closerange(last, fd)
            last = fd + 1
        os.closerange(last, os.sysconf("SC_OPEN_MAX") if hasattr(os, "sysconf") else 1 << 16)
        return
    for fd in listed:
        if fd not in keep:
            with contextlib.suppress(OSError):  # the listing's own, closed already
                os.close(fd)


def _fork_tracker(rt) -> bool:
    """Start multiprocessing's resource tracker ``rt`` as a fork of this process.

    As :func:`_fork_here` the fork server; False where it cannot be (nothing done). The
    pools' queues register their semaphores with it; started by
    :func:`multiprocessing.resource_tracker.ensure_running` it is a third interpreter
    starting beside the run and its fork server on two cores (about 0.04 s of CPU).
    """
    from multiprocessing import resource_tracker

    if not _can_fork() or not all(hasattr(rt, a) for a in ("_lock", "_fd", "_pid")):
        return False
    with rt._lock:
        if rt._fd is not None:
            return False  # one is running: ensure_running's to check
        r, w = os.pipe()
        # as ensure_running: blocked until the tracker has set them ignored (it unblocks)
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        try:
            pid = _fork()
            if pid == 0:
                try:
                    _in_child((r,), "gustloads-track", lambda: resource_tracker.main(r) or 0)
                finally:
                    os._exit(1)
        except BaseException:
            os.close(w)
            raise
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
            os.close(r)
        rt._fd, rt._pid = w, pid
    return True


def _serve(listening: int, alive_r: int) -> int:
    """Be the forked fork server: preload, serve until the run closes the "alive" pipe.

    Run by :func:`_in_child`, the run's other descriptors closed.
    """
    import gc
    from multiprocessing import forkserver

    _forget_the_runs_helpers()
    for name in WORKER_PRELOAD:  # as forkserver.main would
        with contextlib.suppress(ImportError):
            __import__(name)
    # the run may have started it with the cyclic collector off (its imports'): on again
    # for the workers, whose collections never walk the preload (frozen)
    gc.freeze()
    gc.enable()
    forkserver.main(listening, alive_r, [])
    return 0


def _forget_the_runs_helpers() -> None:
    """Clear, in a fork of the run, its copies of the run's helper state.

    The fork server's lock was held by the forking thread; the tracker's pipe was closed
    (:func:`_keep_only`), so its number may be reused here, and nothing must write to it
    or close it as the tracker's (each worker is handed the run's own pipe).
    """
    import threading
    from multiprocessing import forkserver, resource_tracker

    forkserver._forkserver._lock = threading.Lock()
    rt = resource_tracker._resource_tracker
    rt._fd = rt._pid = None


def release_fork_server() -> None:
    """Tell a running fork server to exit now, without waiting for it; else do nothing.

    For the end of a ``run`` command: the server's interpreter teardown (numpy, the
    solver, h5py: about 0.1 s) then runs beside this process's own last steps, not after
    them, where whoever reads the run's output through a pipe would wait for it (the
    server and its workers hold the run's stdout and stderr). Its workers are done by
    then (and die with it). A pool started afterwards starts a new server.
    """
    import threading
    from multiprocessing import forkserver, util

    fs = getattr(forkserver, "_forkserver", None)
    lock = getattr(fs, "_lock", None)
    if lock is None:
        return
    with lock:
        pid = getattr(fs, "_forkserver_pid", None)
        fd = getattr(fs, "_forkserver_alive_fd", None)
        if pid is None or fd is None:
            return
        with contextlib.suppress(OSError):
            os.close(fd)  # the server's "alive" pipe: at its end, the server exits
        address = getattr(fs, "_forkserver_address", None)
        fs._forkserver_alive_fd = fs._forkserver_pid = fs._forkserver_address = None
        if address and not util.is_abstract_socket_namespace(address):
            with contextlib.suppress(OSError):
                os.unlink(address)
    # reaped beside the caller, which does not wait for it
    threading.Thread(target=_reap, args=(pid,), name="gustloads-forkserver-reap",
                     daemon=True).start()


def _reap(pid: int) -> None:
    with contextlib.suppress(OSError):
        os.waitpid(pid, 0)
