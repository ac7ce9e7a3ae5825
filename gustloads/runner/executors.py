"""Where jobs run: serial, local processes or a dask cluster, behind one map protocol.

Every executor has ``map(func, jobs)``, yielding ``func(job)`` (a job's list of
:class:`~gustloads.jobs.CaseResult`) for every job, and is a context manager;
:func:`gustloads.runner.pipeline.run_cases` takes one, or any ``map``-like
callable. Workers return arrays only; the parent writes the file.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from typing import NamedTuple, Protocol

import numpy as np

from gustloads import owned
from gustloads.errors import GustloadsError
from gustloads.forkserver import WORKER_PRELOAD, start_fork_server  # noqa: F401 (re-exported)
from gustloads.forkserver import mp_context as _mp_context
from gustloads.forkserver import one_thread_environment as _one_thread_environment
from gustloads.inplace import block_crc
from gustloads.jobs import (
    MATRIX_FIELDS,
    RESULT_FIELDS,
    CaseResult,
    ResultColumns,
    concat_columns,
    result_columns,
)
from gustloads.runner.models import fingerprints_used, model_changed
from gustloads.runner.plan import Job
from gustloads.threads import THREAD_VARS, one_blas_thread
from gustloads.timeline import mark

JobFunction = Callable[[Job], list[CaseResult]]
"""What an executor maps over the jobs: :func:`gustloads.runner.run_job` or a partial of it."""


class Executor(Protocol):
    """The map protocol of the executors.

    ``map`` yields ``func(job)`` for every job, in any order (a job's results
    carry their case indices); ``func`` never raises (:func:`run_job`), and a
    job lost with its worker comes back as ``failed`` results.
    """

    def map(self, func: JobFunction, jobs: Sequence[Job]) -> Iterator[list[CaseResult]]:
        """Yield ``func(job)`` for every job."""
        ...

    def __enter__(self):
        """Start the executor's resources (if any)."""

    def __exit__(self, *exc):
        """Release the executor's resources."""


class JobTimedOut(BaseException):
    """Raised in the process running a job whose --job-timeout ran out.

    Not an Exception: the job's own error handling must not take it for a failed case.
    """


class SerialExecutor:
    """Every job in this process, in order (``-j 1``).

    With ``job_timeout`` (s), a job still running after it is stopped (an interval timer
    in the main thread), retried once, and failed if it times out again.
    """

    def __init__(self, job_timeout: float | None = None):
        self.job_timeout = job_timeout

    def map(self, func: JobFunction, jobs: Sequence[Job]) -> Iterator[list[CaseResult]]:
        """Yield ``func(job)`` for every job, in order."""
        import signal
        import threading

        timed = (self.job_timeout is not None and hasattr(signal, "setitimer")
                 and threading.current_thread() is threading.main_thread())
        for job in jobs:
            if not timed:
                yield func(job)
                continue
            yield self._timed(func, job)

    def map_batches(self, func: JobFunction, jobs: Sequence[Job]) -> Iterator[list[CaseResult]]:
        """Yield the results of the jobs of one flight condition (its control laws) as one list.

        As :meth:`map`, bundled as :func:`_bundles` does: fewer, larger batches for the
        results writer.

        With a job timeout every job comes alone, as in :meth:`map`.
        """
        if self.job_timeout is not None:
            yield from self.map(func, jobs)
            return
        for bundle in _bundles(jobs):
            yield _joined(list(self.map(func, bundle)))

    def _timed(self, func: JobFunction, job: Job) -> list[CaseResult]:
        import signal

        def expire(signum, frame):
            raise JobTimedOut

        previous = signal.signal(signal.SIGALRM, expire)
        try:
            for _ in range(2):
                signal.setitimer(signal.ITIMER_REAL, self.job_timeout)
                try:
                    return func(job)
                except JobTimedOut:
                    continue
                finally:
                    signal.setitimer(signal.ITIMER_REAL, 0)
            return _died(job, f"job timed out twice (--job-timeout {self.job_timeout:g} s); "
                              f"retried once")
        finally:
            signal.signal(signal.SIGALRM, previous)

    def __enter__(self):
        """Return the executor itself."""
        return self

    def __exit__(self, *exc):
        """Do nothing: nothing outlives a map call; exceptions propagate."""
        return False


FAULT_KILL_ENV = "GUSTLOADS_FAULT_KILL_CASE"
"""Fault injection for tests: a worker that starts the job holding this case id SIGKILLs
itself (only in worker processes, never in the parent)."""
FAULT_HANG_ENV = "GUSTLOADS_FAULT_HANG_CASE"
"""Fault injection for tests: a worker that starts the job holding this case id stops
(sleeps for an hour), as a worker stuck in a system call would."""


def _worker_environment() -> dict:
    """Return the gustloads and BLAS variables now (a fork server's are from its start)."""
    return {k: v for k, v in os.environ.items() if k.startswith("GUSTLOADS_") or k in THREAD_VARS}


def _worker_init(parent: int | None = None, env: dict | None = None):
    if env is not None:  # the parent's variables as of this pool, not the fork server's
        for k in [k for k in os.environ if k.startswith("GUSTLOADS_") and k not in env]:
            del os.environ[k]
        os.environ.update(env)
    # belt and braces: spawned workers get the variables from the environment too
    one_blas_thread()
    os.environ["GUSTLOADS_WORKER"] = "1"
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    # a worker dies with its parent, never outlives a kill -9: the Linux parent-death
    # signal (the fork server's death, for a worker forked from it) and a watch on the run's
    # process itself (the fork server lives while any worker holds its pipe)
    from gustloads.bounded import _die_with_parent

    _die_with_parent()
    if parent is not None:
        _watch_parent(parent)
    mark("worker ready")


PARENT_POLL_S = 1.0
"""Where pidfd_open is missing: how often a worker checks that the run's process lives, s."""


def _watch_parent(pid: int) -> None:
    """Exit this process (SIGKILL) as soon as process ``pid`` is gone (a daemon thread)."""
    import signal
    import threading

    try:
        fd = os.pidfd_open(pid)
    except (AttributeError, OSError) as exc:
        if isinstance(exc, ProcessLookupError):
            os._exit(1)  # the parent died before this
        fd = None

    def watch():
        import select

        if fd is not None:
            select.select([fd], [], [])  # readable when the process has exited
        else:
            while owned.alive(pid):
                select.select([], [], [], PARENT_POLL_S)
        os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=watch, name="gustloads-parent-watch", daemon=True).start()


def _in_worker(func: JobFunction, job: Job) -> list[CaseResult]:
    """``func(job)`` in a worker process, after the fault-injection check."""
    victim = os.environ.get(FAULT_KILL_ENV)
    ids = {c.id for c in job.returned()}
    if victim and os.environ.get("GUSTLOADS_WORKER") and victim in ids:
        import signal

        os.kill(os.getpid(), signal.SIGKILL)
    stuck = os.environ.get(FAULT_HANG_ENV)
    if stuck and os.environ.get("GUSTLOADS_WORKER") and stuck in ids:
        time.sleep(3600)
    return func(job)


AHEAD_TASKS_PER_WORKER = 6
"""Tasks a worker of a fresh -j N run is handed before the parent takes any result
(:meth:`ProcessExecutor.submit_ahead`): enough for the parent's model checks and the results
file's creation (about 0.5 s on the CS-25 deck, tasks of about 0.15 s), so that the
workers do not wait for it (the usual depth, two a worker, ran dry there: 0.3 s a worker).
Their results wait as spool files (a few MB a task) until the parent takes them: in
``/dev/shm`` where there is one (:func:`_make_spool`), i.e. in memory outside any process's
resident set, at most ``AHEAD_TASKS_PER_WORKER`` tasks a worker (12 at -j2)."""

BUNDLE_CASES = 512
"""Cases per task of the process pool at most (consecutive jobs of one flight condition)."""


def _bundles(jobs: Sequence[Job]) -> list[list[Job]]:
    """Group consecutive jobs that differ only in their control law.

    Each group holds at most ``BUNDLE_CASES`` cases (a job larger than that alone). A
    job with kept time histories stays alone: its results are one message apart
    (:data:`gustloads.runner.plan.KEPT_CASES_PER_JOB`).
    """
    out: list[list[Job]] = []
    key = None
    for job in jobs:
        k = job.cases[0].frf_key if job.cases else None
        if any(c.keep_time is not None for c in job.cases):
            k = None
        k = None if k is None else k[:5] + k[6:]  # the flight condition without the law
        if out and k is not None and k == key and \
                sum(len(j.returned()) for j in out[-1]) + len(job.returned()) <= BUNDLE_CASES:
            out[-1].append(job)
        else:
            out.append([job])
        key = k
    return out


def _in_worker_packed(func: JobFunction, jobs: Sequence[Job], spool: str | None = None) -> dict:
    """Run :func:`_in_worker` on each job of a bundle; their results packed as one.

    :func:`_pack` of all the bundle's results (a few arrays to send instead of a dozen
    per case), with ``sizes``: how many results each job gave, in order. With ``spool``
    (a folder of the parent's, :func:`_make_spool`) the pack goes to a file there and
    only its name is returned: the worker hands over its megabytes at memory speed and
    takes its next task, instead of waiting until the parent has read them from the pipe.
    """
    mark("task start", jobs=len(jobs), first=jobs[0].cases[0].index if jobs[0].cases else -1)
    try:
        each = [_in_worker(func, job) for job in jobs]
        joined = _joined(each)
        packed = _pack(joined)
        packed["sizes"] = [len(res) for res in each]
        packed["models"] = _models_of(jobs)
        if "meta" in packed and isinstance(joined, ResultColumns) and joined.corr_rows.size:
            # a digest of the stacks sent, computed while they are in this core's cache
            packed["stack_crc"] = [block_crc(joined.cmx), block_crc(joined.cmn)]
        if spool is not None and "results" not in packed:
            import uuid

            path = os.path.join(spool, f"{os.getpid()}-{uuid.uuid4().hex}.npy")
            try:
                with open(path, "xb") as fh:  # plain .npy arrays one after the other
                    for key in _SPOOLED:
                        np.save(fh, np.asarray(packed[key]), allow_pickle=False)
                return {"spooled": path, **{k: packed[k] for k in _BESIDE if k in packed}}
            except OSError:  # no room there: through the pipe after all
                with contextlib.suppress(OSError):
                    os.unlink(path)
        return packed
    finally:
        mark("task end")


class CrcBatch(NamedTuple):
    """A task's results with the CRC-32 of their correlated stacks, made in the worker.

    ``columns`` and ``stack_crc``: :func:`gustloads.inplace.block_crc` of ``columns.cmx``
    and ``columns.cmn`` as the worker packed them, for
    :meth:`gustloads.results.ResultsWriter.write` (the journal record's CRC of a block
    that is those stacks, which the parent then need not read again).
    """

    columns: ResultColumns
    stack_crc: tuple


def _models_of(jobs: Sequence[Job]) -> dict[str, str]:
    """{model reference: fingerprint} of the models the jobs were solved on, in this worker."""
    return fingerprints_used(job.cases[0].model for job in jobs if job.cases)


def _in_worker_reported(func: JobFunction, job: Job) -> tuple[list, dict]:
    """``(func(job), fingerprints of its model)`` in a worker: a job retried alone."""
    return _in_worker(func, job), _models_of([job])


_SPOOLED = ("meta", "arrays", "m_covariance", "m_correlated_max", "m_correlated_min")
"""The pieces of a pack (:func:`_pack`) in a spool file, in file order."""
_BESIDE = ("sizes", "models", "stack_crc")
"""The pieces of a spooled pack that go through the pipe beside the file's name."""

SPOOL_PREFIX = "gustloads-spool-"
"""Name of a process pool's spool folder: prefix, the parent's pid, a random part."""


SPOOL_LOCK = owned.LOCK
"""A file in each spool folder that its run holds an exclusive flock on while it lives: a
folder whose lock can be taken belongs to a dead run (whatever pid namespace it ran in)."""


def _spool_base() -> str:
    """Return where spool folders are made: ``/dev/shm`` where there is one, else temp."""
    import tempfile

    return "/dev/shm" if os.path.isdir("/dev/shm") and os.access("/dev/shm", os.W_OK) \
        else tempfile.gettempdir()


def remove_dead_spools() -> None:
    """Remove the spool folders of runs that are gone (killed before they removed their own).

    Every run calls it, whatever its executor: a -j 1 run (or its ``--resume``) makes no
    spool folder of its own, and a killed -j N run's folder (its workers' unread results,
    in memory where the base is /dev/shm) would stay until the next -j N run. Folders of
    live runs (their lock held) are left alone; so are the temporary folders of killed
    ``-`` commands (:mod:`gustloads.owned`).
    """
    owned.remove_dead(_spool_base(), SPOOL_PREFIX)
    owned.remove_dead_temporaries()


def _make_spool() -> str | None:
    """Create the folder workers hand their results over in (memory-backed where it can).

    In :func:`_spool_base`, an owned folder (:func:`gustloads.owned.make`: the run holds a
    lock on it, and folders of runs that are gone are removed first). None when no folder
    can be made (results then come through the pipe).
    """
    try:
        return owned.make(SPOOL_PREFIX, _spool_base())
    except OSError:
        return None


def _unspool(packed: dict) -> dict:
    """Return the pack a worker left in the spool folder (removing the file), or ``packed``.

    Raises
    ------
    OSError
        The file cannot be read (then the task's jobs are failed by the caller).
    """
    if "spooled" not in packed:
        return packed
    path = packed["spooled"]
    try:
        out = _mapped_arrays(path, _SPOOLED)
    except (ValueError, EOFError) as exc:  # not what a worker wrote (EOFError: cut short)
        raise OSError(f"{path}: {exc}") from exc
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)  # its pages stay while the arrays map them
    out["meta"] = str(out["meta"])
    out.update({k: packed[k] for k in _BESIDE if k in packed})
    return out


def _mapped_arrays(path: str, keys: Sequence[str]) -> dict:
    """Return the .npy arrays stored one after the other in ``path``, mapped, not read.

    The file is mapped copy-on-write (private, writable): the arrays are views of its
    pages, so that a worker's pack costs the parent neither a copy nor fresh pages (in
    /dev/shm the pages are the worker's own). As ``np.load(allow_pickle=False)`` each:
    ValueError for a file that is not such arrays, EOFError for one cut short.
    """
    import mmap

    from numpy.lib import format as npy

    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        if size == 0:
            raise EOFError("an empty file")
        mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_COPY)
        out = {}
        for key in keys:
            version = npy.read_magic(fh)  # ValueError: not an .npy array; EOFError: cut
            shape, fortran, dtype = (npy.read_array_header_1_0(fh) if version == (1, 0)
                                     else npy.read_array_header_2_0(fh))
            if dtype.hasobject:
                raise ValueError("an object array (pickled data) where numbers belong")
            count = math.prod(shape)
            start = fh.tell()
            if start + count * dtype.itemsize > size:
                raise EOFError(f"array '{key}' cut short")
            a = np.frombuffer(mm, dtype, count, start)
            out[key] = a.reshape(shape, order="F" if fortran else "C")
            fh.seek(start + count * dtype.itemsize)
    return out


def _quietly(fn: Callable[[], object]) -> None:
    """Run ``fn`` in a worker, its result and any failure dropped (a warm-up task)."""
    mark("warm start")
    try:
        fn()
    except Exception:  # noqa: BLE001 - the jobs that need it report the failure themselves
        pass
    mark("warm end")


def _kill_pool(pool) -> None:
    """SIGKILL the worker processes of a process pool (a job in them is stuck)."""
    for p in list(getattr(pool, "_processes", {}).values()):
        try:
            p.kill()
        except (OSError, AttributeError):
            pass


def _remove_spool(run: dict) -> None:
    """Remove a map call's spool folder and what its workers left in it."""
    spool, run["spool"] = run.get("spool"), None
    owned.release(spool)


def _same_function(a, b) -> bool:
    """Tell whether two job functions are the same (partials compared by their parts)."""
    if a is b:
        return True
    if isinstance(a, functools.partial) and isinstance(b, functools.partial):
        return (_same_function(a.func, b.func) and a.args == b.args
                and a.keywords == b.keywords)
    return False


def _died(job: Job, why: str) -> list[CaseResult]:
    return [CaseResult(index=c.index, status="failed", error=why) for c in job.returned()]


class ProcessExecutor:
    """A process pool forked from a fork server (:func:`_mp_context`), one BLAS thread per worker.

    ``-j N`` uses N cores without oversubscription. At most ``2 N`` jobs are in
    flight, so memory stays bounded at any deck size. When a worker dies
    (SIGKILL, out of memory), every job that was in flight is retried once,
    each alone in a fresh single-worker pool, so the job that kills its
    worker again is identified exactly and recorded as failed; the run goes on.
    """

    def __init__(self, processes: int, job_timeout: float | None = None):
        self.processes = processes
        self.job_timeout = job_timeout
        self._started = None  # (pool, workers) of start(), taken by the next map()
        self._expected = None  # {model reference: fingerprint} of expect()

    def expect(self, fingerprints: dict[str, str]) -> None:
        """Check every result to come against these model fingerprints ({reference: sha256}).

        The workers send the fingerprint of the model they solved each job on: a job whose
        model differs from the run's (a file replaced during the run) has its cases failed
        with the reason, as :func:`gustloads.runner.models.load_checked_model` would in the
        worker. So the tasks of :meth:`submit_ahead` can start before the caller has loaded
        and fingerprinted the models itself.
        """
        self._expected = dict(fingerprints)

    def _model_changed(self, jobs: Sequence[Job], models: dict | None) -> str | None:
        """Return why the jobs' results must not be kept (another model), or None."""
        if not self._expected or not models:
            return None
        for job in jobs:
            ref = job.cases[0].model if job.cases else None
            want, have = self._expected.get(ref), models.get(ref)
            if want is not None and have is not None and have != want:
                return model_changed(ref, have, want)
        return None

    def _units(self, jobs: Sequence[Job]) -> list[list[Job]]:
        """Return the tasks of a job list: bundles of one flight condition, or single jobs.

        The last ``processes`` bundles go as single jobs: the workers then run out of work
        within about a job of each other, not a bundle (a flight condition's three control
        laws on the CS-25 deck), at the price of those bundles' shared aerodynamics
        interpolation where their jobs land on different workers.
        """
        if self.job_timeout is not None:
            return [[job] for job in jobs]
        units = _bundles(jobs)
        if len(units) > 2 * self.processes:
            cut = len(units) - self.processes
            units = units[:cut] + [[job] for unit in units[cut:] for job in unit]
        return units

    def start(self, jobs: Sequence[Job], warm: Callable[[], object] | None = None) -> None:
        """Start the pool that :meth:`map` of ``jobs`` will use, now.

        The workers spawn, import and (with ``warm``, e.g. loading the deck's models)
        get ready while the caller does its own preparations (checking the models,
        creating the results file), instead of after them. ``warm`` runs once per worker
        as far as the pool hands it out so; its result is ignored, and so is a failure
        (the jobs report their own).
        """
        self.close()
        n = max(1, min(self.processes, len(self._units(jobs))))
        pool = self._pool(n)
        if warm is not None:
            for _ in range(n):
                pool.submit(_quietly, warm)
        self._started = (pool, n)

    def submit_ahead(self, func: JobFunction, jobs: Sequence[Job]) -> None:
        """Hand the first tasks of ``map(func, jobs)`` to the workers now.

        The workers solve while the caller still prepares (creates the results file);
        the :meth:`map` call with the same ``func`` and ``jobs`` then goes on from there
        (another call shuts these tasks down first). Uses the pool of :meth:`start`.
        """
        self._discard_ahead()
        self._ahead = self._begin(func, jobs, ahead=True)

    def _begin(self, func: JobFunction, jobs: Sequence[Job], ahead: bool = False) -> dict:
        """Return the state of one map call, its first tasks submitted (up to the depth).

        ``ahead`` (:meth:`submit_ahead`): up to :data:`AHEAD_TASKS_PER_WORKER` tasks a worker
        at first, since nobody takes results until the map call; the pool's own manager
        thread hands them to the workers as they free up. The map call then keeps the usual
        depth.
        """
        # jobs of one flight condition (its control laws) go to one worker together, which
        # interpolates the aerodynamics once for all of them (gustloads.aero's cache); with
        # a timeout each job runs alone, so that a job's clock is its own
        units = self._units(jobs)
        # never more workers than jobs (-j 32 on a one-job deck starts one)
        n = max(1, min(self.processes, len(units)))
        # with a timeout only running jobs are in flight, so that a job's clock is its own
        depth = n if self.job_timeout is not None else 2 * n
        run = {"func": func, "jobs": jobs, "todo": units[::-1], "n": n,
               "depth": AHEAD_TASKS_PER_WORKER * n if ahead and self.job_timeout is None
               else depth,
               "pool": self._take_started(n) or self._pool(n), "inflight": {}, "started": {},
               "spool": _make_spool()}
        self._fill(run)
        run["depth"] = depth  # the map call's, from its first fill on
        return run

    @staticmethod
    def _fill(run: dict) -> bool:
        """Submit tasks until ``depth`` are in flight; False when the pool is broken."""
        from concurrent.futures.process import BrokenProcessPool

        bundled = functools.partial(_in_worker_packed, run["func"], spool=run["spool"])
        todo, inflight = run["todo"], run["inflight"]
        while todo and len(inflight) < run["depth"]:
            unit = todo.pop()
            try:
                fut = run["pool"].submit(bundled, unit)
            except BrokenProcessPool:  # a worker died before this submission
                todo.append(unit)
                return False
            inflight[fut] = unit
            run["started"][fut] = time.monotonic()
            mark("task submitted", first=unit[0].cases[0].index if unit[0].cases else -1)
        return True

    def _take_ahead(self, func: JobFunction, jobs: Sequence[Job]) -> dict | None:
        """Return the state of :meth:`submit_ahead` if it was for this ``func`` and ``jobs``."""
        run, self._ahead = getattr(self, "_ahead", None), None
        if run is None:
            return None
        if run["jobs"] is jobs and _same_function(run["func"], func):
            return run
        self._ahead = run
        self._discard_ahead()
        return None

    def _discard_ahead(self) -> None:
        run, self._ahead = getattr(self, "_ahead", None), None
        if run is not None:
            _kill_pool(run["pool"])  # their results have no taker
            run["pool"].shutdown(wait=True, cancel_futures=True)
            _remove_spool(run)

    def _take_started(self, n: int):
        """Take the pool of :meth:`start` if it has ``n`` workers (else shut it down)."""
        started, self._started = self._started, None
        if started is None:
            return None
        pool, workers = started
        if workers == n:
            return pool
        pool.shutdown(wait=False, cancel_futures=True)
        return None

    def close(self) -> None:
        """Shut down a pool of :meth:`start` or :meth:`submit_ahead` no map took; idempotent."""
        self._discard_ahead()
        started, self._started = self._started, None
        if started is not None:
            started[0].shutdown(wait=True, cancel_futures=True)

    def _pool(self, n):
        from concurrent.futures import ProcessPoolExecutor

        with _one_thread_environment():
            pool = ProcessPoolExecutor(n, mp_context=_mp_context(), initializer=_worker_init,
                                       initargs=(os.getpid(), _worker_environment()))
            # workers are started by submit() (the fork server, or spawned ones, import numpy
            # before the initializer runs): start them all now, while the variables are set
            for _ in range(n):
                pool.submit(os.getpid)
            return pool

    def map(self, func: JobFunction, jobs: Sequence[Job]) -> Iterator[list[CaseResult]]:
        """Yield ``func(job)`` for every job as it completes (the file rows are by case index).

        ``func`` must be picklable (a module-level function or a partial of one).
        """
        yield from self._map(func, jobs, whole=False)

    def map_batches(self, func: JobFunction, jobs: Sequence[Job]) -> Iterator[list[CaseResult]]:
        """Yield the results of each task (one or more whole jobs) as one list.

        As :meth:`map`, but a task is the control laws of one flight condition
        (:func:`_bundles`).

        Fewer, larger batches for the results writer (one journal record and one
        /correlated write each), as the workers packed them: ResultColumns (or, for
        results that do not pack, such as kept time histories, lists of CaseResult).
        """
        yield from self._map(func, jobs, whole=True)

    def _map(self, func: JobFunction, jobs: Sequence[Job], whole: bool
             ) -> Iterator[list[CaseResult]]:
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        single = functools.partial(_in_worker_reported, func)
        run = self._take_ahead(func, jobs) or self._begin(func, jobs)
        todo, inflight, started, n = run["todo"], run["inflight"], run["started"], run["n"]
        suspects: list[Job] = []
        drained = False  # every job done: the pool was shut down without waiting
        try:
            while todo or inflight:
                broken = not self._fill(run)
                if not broken:
                    timeout = None
                    if self.job_timeout is not None:
                        first = min(started[f] for f in inflight)
                        timeout = max(0.0, first + self.job_timeout - time.monotonic())
                    done, _ = wait(inflight, timeout=timeout, return_when=FIRST_COMPLETED)
                    for fut in done:
                        unit = inflight.pop(fut)
                        started.pop(fut, None)
                        try:
                            packed = _unspool(fut.result())
                        except BrokenProcessPool:
                            broken = True
                            suspects.extend(unit)
                            continue
                        except OSError as exc:  # the worker's file is gone: its jobs fail
                            for job in unit:
                                yield _died(job, f"the worker's results could not be read "
                                                 f"back ({exc})")
                            continue
                        if not todo and not inflight:
                            # nothing left to run: the workers exit (interpreter teardown,
                            # about a second under load) while the caller writes the last
                            # results and finishes its file, not before
                            drained = True
                            run["pool"].shutdown(wait=False)
                        changed = self._model_changed(unit, packed.get("models"))
                        if changed is not None:
                            for job in unit:
                                yield _died(job, changed)
                            continue
                        if "stack_crc" in packed and whole:
                            yield CrcBatch(_unpack(packed), tuple(packed["stack_crc"]))
                            continue
                        yield from _split(_unpack(packed), packed["sizes"], whole)
                    if not done and self.job_timeout is not None:
                        # a stuck job: its pool goes (with it), every job in flight is retried
                        broken = True
                        _kill_pool(run["pool"])
                if broken:
                    suspects.extend(job for unit in inflight.values() for job in unit)
                    inflight.clear()
                    started.clear()
                    run["pool"].shutdown(wait=False, cancel_futures=True)
                    for job in suspects:
                        yield self._retry_alone(single, job)
                    suspects = []
                    run["pool"] = self._pool(n)
        finally:
            run["pool"].shutdown(wait=not drained, cancel_futures=True)
            _remove_spool(run)

    def __enter__(self):
        """Return the executor itself."""
        return self

    def __exit__(self, *exc):
        """Shut down a started pool no map call took (:meth:`start`); exceptions propagate."""
        self.close()
        return False

    def _retry_alone(self, func, job: Job) -> list[CaseResult]:
        from concurrent.futures import TimeoutError as FutureTimeout
        from concurrent.futures.process import BrokenProcessPool

        pool = self._pool(1)
        try:
            res, models = pool.submit(func, job).result(timeout=self.job_timeout)
            changed = self._model_changed([job], models)
            return res if changed is None else _died(job, changed)
        except BrokenProcessPool:
            return _died(job, "worker process died twice on this job (killed, or out of "
                              "memory); retried once")
        except FutureTimeout:
            _kill_pool(pool)
            return _died(job, f"job timed out twice (--job-timeout {self.job_timeout:g} s); "
                              f"retried once")
        finally:
            pool.shutdown(wait=True)


def _pack(results) -> dict:
    """Pack a task's results in few pieces: a list of CaseResult, or ResultColumns.

    JSON text of the scalars and strings, the batch's (field, case, output) array of the
    per-output arrays and one stack per (ny, ny) field (:class:`~gustloads.jobs.ResultColumns`).

    dask serialises a returned list element by element, and each CaseResult's
    ten arrays as separate frames (about 100 000 for the CS-25 deck); this is
    five frames per task, and exact. Results that do not fit (a kept time
    history, an array of another shape or dtype) go as they are.
    """
    import dataclasses
    import json

    if not isinstance(results, ResultColumns):
        if {f.name for f in dataclasses.fields(CaseResult)} != _PACKED_FIELDS or any(
                r.timeseries is not None for r in results):
            return {"results": results}  # a field this packing does not know, or histories
        try:
            results = result_columns(results)
        except ValueError:
            return {"results": results}
    cols = results
    if cols.timeseries:
        return {"results": cols.results()}
    missing = np.argwhere(~cols.given)  # (field, row) of the fields that are None
    try:
        meta = json.dumps({
            "index": cols.index.tolist(), "status": list(cols.status),
            "error": list(cols.error), **_warning_table(cols.warnings),
            "counts": cols.counts.tolist(), "none": missing.tolist(),
            "cov_rows": cols.cov_rows.tolist(), "corr_rows": cols.corr_rows.tolist()})
    except (TypeError, ValueError):
        return {"results": cols.results()}
    return {"meta": meta, "arrays": cols.loads, "m_covariance": cols.cov,
            "m_correlated_max": cols.cmx, "m_correlated_min": cols.cmn}


def _warning_table(warnings) -> dict:
    """Return a pack's warnings: each distinct tuple once, and each case's by number.

    ``warning_sets`` and ``warning_of``: a group's cases share theirs (a hundred copies of
    the same texts otherwise).
    """
    sets: dict = {}
    of = [sets.setdefault(w, len(sets)) for w in warnings]
    return {"warning_sets": [list(w) for w in sets], "warning_of": of}


def _warnings_of(meta: dict) -> tuple:
    """Each case's warnings from a pack's meta (:func:`_warning_table`), tuples shared."""
    sets = [tuple(w) for w in meta["warning_sets"]]
    return tuple(sets[i] for i in meta["warning_of"])


_PACKED_FIELDS = {"index", "status", "error", "warnings", "n_extrapolated", "n_frf",
                  "n_unstable", "timeseries", *RESULT_FIELDS, *MATRIX_FIELDS}
"""The CaseResult fields :func:`_pack` knows."""


def _split(results, sizes, whole: bool) -> list:
    """``[results]`` (``whole``), else the results cut into lists of ``sizes``.

    ``results``: a list of CaseResult or ResultColumns (cut into lists of CaseResult).
    """
    if whole:
        return [results]
    if isinstance(results, ResultColumns):
        results = results.results()
    if len(sizes) == 1:
        return [results]
    out, a = [], 0
    for n in sizes:
        out.append(list(results[a:a + n]))
        a += n
    return out


def _as_list(results) -> list[CaseResult]:
    """Return results (a list of CaseResult or ResultColumns) as a list of CaseResult."""
    return results.results() if isinstance(results, ResultColumns) else list(results)


def _joined(each: list):
    """Join the results of a task's jobs (lists of CaseResult or ResultColumns) into one."""
    if each and all(isinstance(res, ResultColumns) for res in each):
        return concat_columns(each)
    return [r for res in each for r in _as_list(res)]


def _writable(a) -> np.ndarray:
    """Return ``a`` as a writable float64 array: itself when it is one, else a copy."""
    if isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64)  # e.g. a read-only buffer from dask


def _unpack(packed: dict):
    """Return the results of :func:`_pack`: ResultColumns, or the list it sent as it was.

    The columns are the packed arrays themselves (no copy, no CaseResult objects). The
    correlated stacks are read-only (they may be a copy-on-write map of the spool file):
    nobody is meant to change them after they are received.
    """
    import json

    if "results" in packed:
        return list(packed["results"])
    meta = json.loads(packed["meta"])
    k = len(meta["index"])
    loads = _writable(packed["arrays"])
    ny = loads.shape[2] if loads.ndim == 3 else 0
    given = np.ones((len(RESULT_FIELDS), k), bool)
    if meta["none"]:
        j, i = np.array(meta["none"], np.int64).T
        given[j, i] = False
        loads[j, i] = np.nan  # as the writer stacks a field that is None
    stacks = {}
    for name in MATRIX_FIELDS:
        key = f"m_{name}"
        stack = _writable(packed[key]) if key in packed else np.zeros((0, ny, ny))
        if name != "covariance":
            stack.setflags(write=False)
        stacks[name] = stack
    return ResultColumns(
        index=np.array(meta["index"], np.int64), status=tuple(meta["status"]),
        error=tuple(meta["error"]), warnings=_warnings_of(meta),
        counts=np.array(meta["counts"], np.int64).reshape(k, 3), loads=loads, given=given,
        cov_rows=np.array(meta["cov_rows"], np.int64), cov=stacks["covariance"],
        corr_rows=np.array(meta["corr_rows"], np.int64), cmx=stacks["correlated_max"],
        cmn=stacks["correlated_min"])


def _dask_job(func: JobFunction, job: Job) -> dict:
    """One job on a dask worker, its results packed (:func:`_pack`)."""
    return _pack(_in_worker(func, job))


DASK_LOCAL_CONFIG = {
    # glibc: an explicit MALLOC_TRIM_THRESHOLD_ (dask's default 65536 for nanny-spawned
    # workers) also pins the mmap threshold at 128 KiB, so every larger array is mmapped and
    # page-faulted afresh; the solver ran 35-45 % slower per job. A value the user exported
    # still reaches the workers through the environment.
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    # a stack sample of the working thread every 10 ms (taking the GIL from it), for a
    # dashboard that is not started
    "distributed.worker.profile.enabled": False,
    # periodic bookkeeping, slower: on the CS-25 deck about 0.2 s less CPU in each worker's
    # event loop and 0.25 s in the parent's (scheduler, nannies, client), beside ~10 s solving
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.admin.tick.interval": "500ms",
    "distributed.worker.memory.monitor-interval": "500ms",
    # tasks are queued on the scheduler and handed out as workers free up: nothing to steal
    "distributed.scheduler.work-stealing": False,
}
"""dask settings for ``--executor dask-local`` (an external cluster keeps its own)."""


class DaskExecutor:
    """Runs the job list on a dask.distributed cluster; the parent still writes the file.

    Parameters
    ----------
    scheduler : str or None
        Address of a running scheduler (``tcp://host:8786``); None starts a
        LocalCluster of ``processes`` single-threaded workers on loopback, with
        :data:`DASK_LOCAL_CONFIG`.
    processes : int
    """

    def __init__(self, scheduler: str | None = None, processes: int = 2):
        try:
            import dask
            from dask.distributed import Client, LocalCluster
        except ImportError as exc:
            raise GustloadsError("--executor dask needs dask.distributed: pip install "
                                 "'gustloads[dask]'") from exc
        self._cluster = None
        if scheduler is None:
            with dask.config.set(DASK_LOCAL_CONFIG):
                self._cluster = LocalCluster(n_workers=processes, threads_per_worker=1,
                                             processes=True, host="127.0.0.1",
                                             dashboard_address=None,
                                             env={**{v: "1" for v in THREAD_VARS},
                                                  "GUSTLOADS_WORKER": "1"})
            self._client = Client(self._cluster)
        else:
            self._client = Client(scheduler)

    def map(self, func: JobFunction, jobs: Sequence[Job]) -> Iterator[list[CaseResult]]:
        """Yield ``func(job)`` for every job as it completes (the file rows are by case index).

        ``func`` must be picklable by the cluster (a module-level function or a partial).
        """
        from dask.distributed import as_completed

        func = functools.partial(_dask_job, func)
        jobs = list(jobs)
        futures = self._client.map(func, jobs, pure=False, retries=1)
        pending = dict(zip(futures, jobs))
        del futures  # a result is released on the worker once it has been taken
        for fut in as_completed(list(pending)):
            job = pending.pop(fut)
            try:
                res = _as_list(_unpack(fut.result()))
            except Exception as exc:  # a lost worker after the retry
                res = _died(job, f"dask task failed: {type(exc).__name__}: {exc}")
            fut.release()
            yield res

    def close(self):
        """Close the dask client and the local cluster it started, if any."""
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()

    def __enter__(self):
        """Return the executor itself."""
        return self

    def __exit__(self, *exc):
        """Close the executor; exceptions propagate."""
        self.close()
        return False


EXECUTORS = ("process", "dask", "dask-local")
"""Executor kinds of :func:`make_executor` (``gustloads run --executor``)."""


def check_executor(kind, job_timeout: float | None) -> None:
    """Refuse a job timeout on dask, before anything is written.

    A dask task runs in a worker thread that neither a signal nor the client
    can stop, so a timed-out job could be neither stopped nor retried alone;
    dask's own task retries (a lost worker) stay (docs/scale-out.md).

    Raises
    ------
    GustloadsError
        ``job_timeout`` with ``kind`` "dask" or "dask-local".
    """
    if job_timeout is not None and kind in ("dask", "dask-local"):
        raise GustloadsError(f"--job-timeout is for the process executors only, not "
                             f"--executor {kind}: a running dask task cannot be stopped "
                             f"(dask retries a job whose worker dies; docs/scale-out.md)")


def make_executor(kind: str = "process", processes: int = 1,
                  scheduler: str | None = None, job_timeout: float | None = None) -> Executor:
    """Make the executor of a kind: serial for one process, else a process pool or dask.

    Parameters
    ----------
    kind : {"process", "dask", "dask-local"}
    processes : int
        Worker processes (process pool, local dask cluster).
    scheduler : str, optional
        dask scheduler address (``kind="dask"``).
    job_timeout : float, optional
        Seconds a job may run (process executors): then it is stopped, retried once,
        and failed if it times out again. Refused with dask (:func:`check_executor`).
    """
    check_executor(kind, job_timeout)
    if kind == "process":
        return (SerialExecutor(job_timeout) if processes == 1
                else ProcessExecutor(processes, job_timeout))
    if kind in ("dask", "dask-local"):
        return DaskExecutor(scheduler if kind == "dask" else None, processes)
    raise GustloadsError(f"unknown executor '{kind}'; expected one of {', '.join(EXECUTORS)}")
