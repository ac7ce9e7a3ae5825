"""The path from a deck to a results file: check the models, plan, solve, write.

:func:`run_cases` is the one run API (any executor, or any ``map``-like
callable, is injected); :func:`run_deck` adds the models' checks, the results
writer and resume around it, and :func:`validate_deck` stops before solving.
The CLI only parses options, calls these and prints.
"""

from __future__ import annotations

import contextlib
import functools
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field

from gustloads import __version__
from gustloads.codeid import code_sha256
from gustloads.control import ControlLaw
from gustloads.errors import GustloadsError, ResultsError
from gustloads.jobs import Case, CaseResult, ResultColumns
from gustloads.model import Model
from gustloads.runner.executors import (
    CrcBatch,
    Executor,
    SerialExecutor,
    check_executor,
    make_executor,
    remove_dead_spools,
)
from gustloads.runner.methods import prepare_solving
from gustloads.runner.models import load_checked_model, load_model, model_info
from gustloads.runner.plan import plan
from gustloads.runner.solve_job import run_job
from gustloads.timeline import mark


def run_cases(cases: Sequence[Case], *, map: Callable = map, executor: Executor | None = None,
              model_loader: Callable[[str], Model] | None = None,
              control_laws: Mapping[str, ControlLaw] | None = None, jobs=None,
              batches: bool = False) -> Iterator[list[CaseResult]]:
    """Run cases job by job, yielding each job's results.

    Parameters
    ----------
    cases : sequence of Case
    map : callable
        ``map(func, jobs)`` returning an iterable (``map``,
        ``multiprocessing.Pool.imap``, ...); results come in its order.
    executor : Executor, optional
        Instead of ``map``: its ``map`` method (results as jobs complete).
    model_loader : callable, optional
        Must be picklable for process pools; default :func:`load_model`.
    control_laws : mapping, optional
        Control laws by name, for cases whose ``control`` is not open loop.
    jobs : list of Job, optional
        ``plan(cases, control_laws)`` when the caller has it already.
    batches : bool
        Yield the results of several jobs at once where the executor runs them together
        (``executor.map_batches``: the control laws of a flight condition in one worker
        task), for the results writer: :class:`~gustloads.jobs.ResultColumns` where the
        executor has them (process pools), else lists of CaseResult.
    """
    jobs = plan(cases, control_laws) if jobs is None else jobs
    func = _job_function(model_loader, columnar=batches)
    if executor is not None and batches and hasattr(executor, "map_batches"):
        yield from executor.map_batches(func, jobs)
        return
    yield from (map if executor is None else executor.map)(func, jobs)


def _job_function(model_loader: Callable[[str], Model] | None,
                  columnar: bool = False) -> Callable:
    """:func:`run_job`, with ``model_loader`` when one is given (what executors map).

    ``columnar``: the results as :class:`~gustloads.jobs.ResultColumns` (for the results
    writer: no CaseResult per case, in the workers or at -j 1).
    """
    kw = {} if model_loader is None else {"model_loader": model_loader}
    if columnar:
        kw["columnar"] = True
    return functools.partial(run_job, **kw) if kw else run_job


@dataclass(frozen=True)
class RunSummary:
    """What :func:`run_deck` did.

    Attributes
    ----------
    path : str
        The results file written.
    n_cases : int
        Cases of the deck.
    n_done_before : int
        Cases already in the file when resuming (0 otherwise).
    n_run, n_failed : int
        Cases solved by this call, and those of them not ``ok``.
    n_frf : int
        Frequency-response evaluations.
    elapsed_s : float
        Wall time of the solving and writing, s.
    case_warnings : tuple or None
        (ids, warning texts) of every case as the file's ``/cases/id`` and
        ``/cases/warnings`` hold them, where the writer kept them (a fresh run of up to
        :data:`gustloads.results._KEPT_STRING_CASES` cases); else None (read the file).
    already_complete : bool
        ``--resume`` found the file complete (its run killed while it removed its journal
        and lock, which this call removed): nothing was run.
    """

    path: str
    n_cases: int
    n_done_before: int
    n_run: int
    n_failed: int
    n_frf: int
    elapsed_s: float
    case_warnings: tuple | None = field(default=None, repr=False, compare=False)
    already_complete: bool = False


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C; the cases written so far are kept in ``OUT.partial``.

    Attributes
    ----------
    written, total : int
        Cases in the .partial file, and cases of the deck.
    """

    def __init__(self, written: int, total: int):
        super().__init__(written, total)
        self.written = written
        self.total = total


def _check_models(deck, warn: Callable[[str], None]):
    """Load and fingerprint every model of the deck before anything is written.

    A broken model fails only its cases (with a warning) unless it is the only one.
    Returns (output names, output units, model name, model sha256, {ref: fingerprint}).
    """
    from gustloads.solver import output_names

    models = sorted({c.model for c in deck.cases})
    infos, names = {}, None
    for ref in models:
        try:
            infos[ref] = model_info(ref)
            names = names or output_names(load_model(ref))
        except GustloadsError as exc:
            if len(models) == 1:
                raise
            warn(str(exc))
    if names is None:
        raise GustloadsError("no model of the deck could be loaded")
    deck.model_check(lambda ref: load_model(ref))
    model_name = ";".join(infos[r][0] for r in models if r in infos)
    model_sha = ";".join(infos[r][1] for r in models if r in infos)
    return names[0], names[1], model_name, model_sha, {r: infos[r][1] for r in infos}


@contextlib.contextmanager
def _interrupt_between_batches():
    """Make Ctrl-C during a run take effect between batches.

    The first SIGINT is noted and the run stops after the batch being written (never
    inside an HDF5 call, where h5py could swallow the KeyboardInterrupt and the run end
    with 0); a second one interrupts at once. Yields a callable telling whether one came.
    """
    if threading.current_thread() is not threading.main_thread():
        yield lambda: False
        return
    hits: list = []

    def note(signum, frame):
        hits.append(signum)
        if len(hits) > 1:
            raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, note)
    try:
        yield lambda: bool(hits)
    finally:
        signal.signal(signal.SIGINT, previous)


def run_inputs(deck) -> tuple:
    """Return every input file of a run, (role, absolute path, sha256).

    What the deck read (``Deck.inputs``: the deck, includes, PSD tables, controllers) and
    each model file.
    """
    from gustloads.model.hdf5 import model_sha256

    out = list(getattr(deck, "inputs", ()))
    for ref in sorted({c.model for c in deck.cases}):
        if not ref.startswith("builtin:") and os.path.isfile(ref):
            out.append(("model", os.path.abspath(ref), model_sha256(ref)))
    return tuple(out)


def refuse_output_over_input(out, inputs, what: str = "results file") -> None:
    """Refuse an output path that is (or whose .partial, journal or lock is) an input.

    Results must never replace what they were computed from
    (:func:`gustloads.atomic.check_output`, the one output guard; the existence
    of ``out`` is the caller's check, since ``--resume`` words it).

    Raises
    ------
    GustloadsError
        Naming the output and the input.
    """
    from gustloads.atomic import check_output

    check_output(out, inputs, overwrite=True, what=what,
                 companions=(".partial", ".partial.journal", ".lock"))


def run_deck(deck, out, *, deck_file, executor: str | Executor = "process", processes: int = 1,
             scheduler: str | None = None, overwrite: bool = False, resume: bool = False,
             correlated: str = "all", warn: Callable[[str], None] = lambda msg: None,
             on_start: Callable[[int, int], None] = lambda done, todo: None,
             on_batch: Callable[[int, int], None] = lambda n, failed: None,
             resume_any_version: bool = False, job_timeout: float | None = None,
             before_solving: Callable[[], None] = lambda: None) -> RunSummary:
    """Run every case of a deck and write the results file ``out``.

    Parameters
    ----------
    deck : gustloads.deck.Deck
    out : str
        Results file to create (through ``out + '.partial'``).
    deck_file : str
        The deck's file name, recorded in the results file.
    executor : {"process", "dask", "dask-local"} or Executor
        Where jobs run (:func:`~gustloads.runner.executors.make_executor`).
    processes : int
        Worker processes; 1 with "process" runs in this process.
    scheduler : str, optional
        dask scheduler address (``executor="dask"``).
    overwrite : bool
        Replace an existing ``out``, and a stale ``out + '.partial'`` that no live
        process holds (:func:`partial_in_use`); a held one is refused.
    resume : bool
        Finish an interrupted run from ``out + '.partial'`` (same deck and model only).
        With nothing to resume, a fresh run starts, with a notice through ``warn``.
    correlated : {"all", "critical"}
        Discrete cases whose correlated loads are kept in ``/correlated``
        (:data:`gustloads.results.CORRELATED_MODES`; a resumed run keeps its own).
    warn : callable
        Gets one message per model that cannot be loaded (its cases fail), and the
        notices of a stale partial replaced or a resume with nothing to resume.
    on_start : callable
        ``on_start(n_done_before, n_to_run)``, once before solving.
    on_batch : callable
        ``on_batch(n, n_failed_so_far)`` after each batch of results is written.
    before_solving : callable
        Called once the models are checked and the refusals passed, before the results
        file is created: a fresh -j N run's workers solve meanwhile. The CLI prints the
        deck's plausibility warnings there.

    Returns
    -------
    RunSummary

    Raises
    ------
    GustloadsError
        ``out`` exists without ``overwrite``, no model loads, or writing fails
        (the cases written so far are kept in the .partial file).
    RunInterrupted
        On Ctrl-C, after the cases written so far are kept.
    """
    if isinstance(executor, str):
        check_executor(executor, job_timeout)  # before anything is written
    inputs = run_inputs(deck)
    refuse_output_over_input(out, inputs)  # before anything is opened, --overwrite or not
    if os.path.lexists(out) and not overwrite:
        from gustloads.results import stale_leftovers

        left = stale_leftovers(out)  # a finished run killed while it removed its journal
        if resume and left:
            return _complete_already(deck, out, left, warn)
        raise GustloadsError(f"{out}: exists; pass --overwrite to replace it"
                             + (" (the run it holds is complete)" if resume else "")
                             + (f"; its finished run left {', '.join(left)} (--resume "
                                f"removes them)" if left else ""))
    # a fresh run's process pool starts now: its workers import and load the models while
    # this process checks them and creates the results file
    early = jobs = starter = None
    if not resume and executor == "process" and processes > 1:
        jobs = plan(deck.cases, deck.control_laws)
        mark("planned", jobs=len(jobs))
        early = make_executor(executor, max(1, min(processes, len(jobs))), scheduler,
                              job_timeout)
        # the pool starts in a thread of its own: starting it mostly waits (for the fork
        # server to finish its imports, then for each fork), and this thread checks the
        # models meanwhile (_run_deck joins the starter before it uses the executor)
        starter = _Starter(early, jobs, tuple(sorted({c.model for c in deck.cases})))
    try:
        return _run_deck(deck, out, early, deck_file=deck_file, executor=executor,
                         processes=processes, scheduler=scheduler, overwrite=overwrite,
                         resume=resume, correlated=correlated, warn=warn, on_start=on_start,
                         on_batch=on_batch, resume_any_version=resume_any_version,
                         job_timeout=job_timeout, inputs=inputs, jobs=jobs,
                         before_solving=before_solving, starter=starter)
    finally:
        if starter is not None:
            starter.join(raise_error=False)  # before the pool it may be starting is closed
        if early is not None and hasattr(early, "close"):
            early.close()


def _complete_already(deck, out, left, warn) -> RunSummary:
    """``--resume`` of a complete ``out`` beside its run's leftovers: remove them.

    ``out`` must be this deck's and model's and verify
    (:func:`gustloads.results.remove_stale_leftovers`); else the refusal names why.
    """
    from gustloads.results import remove_stale_leftovers

    _, _, _, model_sha, _ = _check_models(deck, warn)
    try:
        remove_stale_leftovers(out, deck_sha256=deck.sha256, model_sha256=model_sha)
    except ResultsError as exc:
        raise GustloadsError(f"{out}: exists (the run it holds is complete), and its "
                             f"finished run's {', '.join(left)} stay: {exc}") from exc
    return RunSummary(path=str(out), n_cases=len(deck.cases), n_done_before=len(deck.cases),
                      n_run=0, n_failed=0, n_frf=0, elapsed_s=0.0, already_complete=True)


class _Starter:
    """Start a fresh run's process pool and hand it the first tasks, in a thread.

    :meth:`ProcessExecutor.start` (its workers load the run's models) and
    :meth:`~ProcessExecutor.submit_ahead` (the first tasks; the executor checks the
    fingerprints of the models the results come with, ``expect()`` in :func:`_run_deck`),
    while the caller's thread checks the models and creates the results file. :meth:`join`
    waits for it and raises what it raised.
    """

    def __init__(self, executor, jobs, models: tuple[str, ...]):
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, args=(executor, jobs, models),
                                        name="gustloads-pool-start", daemon=True)
        self._thread.start()

    def _run(self, ex, jobs, models) -> None:
        try:
            if hasattr(ex, "start"):
                ex.start(jobs, warm=functools.partial(_load_models, models))
            mark("pool started")
            if hasattr(ex, "submit_ahead") and hasattr(ex, "expect"):
                ex.submit_ahead(_job_function(_UNCHECKED, columnar=True), jobs)
                mark("jobs submitted")
        except BaseException as exc:  # noqa: BLE001 - raised by join, in the caller
            self._error = exc

    def join(self, raise_error: bool = True) -> None:
        """Wait until the pool is started and the first tasks are handed out."""
        self._thread.join()
        if raise_error and self._error is not None:
            error, self._error = self._error, None
            raise error


_UNCHECKED = functools.partial(load_checked_model, expected={})
"""The workers' model loader of a run whose executor checks the fingerprints it is sent
(:meth:`~gustloads.runner.executors.ProcessExecutor.expect`)."""


def _load_models(refs) -> None:
    """Load each model of a run (a worker's warm-up: :func:`load_model` caches them)."""
    for ref in refs:
        load_model(ref)


def _run_deck(deck, out, early, *, deck_file, executor, processes, scheduler, overwrite,
              resume, correlated, warn, on_start, on_batch, resume_any_version, job_timeout,
              inputs, jobs=None, before_solving=lambda: None, starter=None) -> RunSummary:
    """:func:`run_deck` after its refusals.

    ``early``: the executor started already, or None; ``jobs``: the plan of every case
    (a fresh run), or None; ``starter``: the :class:`_Starter` starting ``early``, joined
    once the models are checked.
    """
    from gustloads.results import ResultsWriter

    names, units, model_name, model_sha, fingerprints = _check_models(deck, warn)
    if executor == "process" and processes == 1:
        # this process solves: each method's modules imported (and the libraries it first
        # uses loaded) now, beside the models, as the frequency domain's solver is with the
        # runner; no method's import is then inside the run's time (the state-space
        # module's 0.01 s was, the solver's not; the closed loop's LAPACK 5 ms)
        prepare_solving(deck.cases)
    mark("models checked")
    if starter is not None:
        starter.join()
    meta = dict(deck_sha256=deck.sha256, model_sha256=model_sha)
    rest = dict(output_names=names, output_units=units, deck_text=deck.text,
                deck_file=deck_file if str(deck_file).startswith("<")
                else os.path.abspath(deck_file), model_name=model_name,
                generated_by=f"gustloads {__version__}", code_sha256=code_sha256())
    partial = f"{out}.partial"
    if resume and not os.path.lexists(partial) and os.path.isdir(partial + ".journal"):
        from gustloads.results import remove_headless_journal

        remove_headless_journal(out)  # a run killed while it made its journal wrote nothing
    if resume and not os.path.lexists(partial) and not os.path.isdir(partial + ".journal"):
        # documented: --resume is idempotent for scripts; nothing interrupted, a fresh run
        warn(f"{partial}: nothing to resume (no interrupted run); starting a fresh run")
        resume = False
    if not resume and overwrite and os.path.lexists(partial):
        from gustloads.results import output_locked

        if partial_in_use(partial) or output_locked(out):
            raise GustloadsError(f"{partial}: held open by a live run; not replaced "
                                 f"(wait for it, or stop it)")
        warn(f"{partial}: replacing a stale partial file (no live run holds it)")
        _remove_partial(partial)
    if early is not None and jobs is not None and hasattr(early, "expect"):
        # its tasks went out before the models were checked: the executor refuses the
        # results of a model other than the one the results record
        early.expect(fingerprints)
        loader = _UNCHECKED
    else:  # the workers (or this process) check that the model they load is the run's
        loader = functools.partial(load_checked_model, expected=fingerprints)
    before_solving()
    if resume:
        writer, done = ResultsWriter.resume(out, cases=deck.cases,
                                            rebuild=dict(rest, correlated=correlated),
                                            inputs=inputs,
                                            any_version=resume_any_version, **meta)
        if writer.output_names != tuple(names):
            writer.abort()
            raise GustloadsError(f"{out}.partial: its outputs differ from the model's")
    else:
        writer = ResultsWriter(out, cases=deck.cases, inputs=inputs, **rest, **meta,
                               correlated=correlated)
        done = frozenset()
    mark("writer open")
    remove_dead_spools()  # a killed -j N run's; a -j 1 run or resume makes none to sweep them
    todo = [c for c in deck.cases if c.index not in done]
    on_start(len(done), len(todo))
    failed = n_frf = 0
    t0 = time.monotonic()
    written = len(done)
    try:
        with writer, _interrupt_between_batches() as interrupted:
            # never more workers than jobs (the pool caps itself; a local dask cluster
            # would start them all)
            if jobs is None or len(todo) != len(deck.cases):
                # whole groups, returning the cases to do: a group cut by the interruption
                # (split for kept histories, or rerun for unverified /correlated rows)
                # keeps the grid and window of an uninterrupted run
                jobs = plan(deck.cases, deck.control_laws,
                            only=frozenset(c.index for c in todo))
            workers = max(1, min(processes, len(jobs)))
            ex = early if early is not None else (
                make_executor(executor, workers, scheduler, job_timeout)
                if isinstance(executor, str) else executor)
            if isinstance(ex, SerialExecutor):
                # jobs solve in this thread: the results are written beside them, in the
                # writer's thread (on another core), not between them
                writer.write_in_background()
            with ex:
                for res in run_cases(todo, executor=ex, control_laws=deck.control_laws,
                                     model_loader=loader, jobs=jobs, batches=True):
                    crc = None
                    if isinstance(res, CrcBatch):  # the workers' digest of their stacks
                        res, crc = res
                    mark("batch received", cases=len(res))
                    try:
                        # the writer's count: it stores ok cases with non-finite loads failed
                        if crc is None:
                            n_bad = writer.write(res)
                        else:
                            n_bad = writer.write(res, stack_crc=crc)
                    except OSError as exc:
                        raise ResultsError(
                            f"{out}.partial: writing results failed ({exc}); the {written} "
                            f"cases written so far are kept: free space, then rerun with "
                            f"--resume") from exc
                    written += len(res)
                    failed += n_bad
                    if isinstance(res, ResultColumns):
                        n_frf += res.n_frf
                    else:
                        n_frf += sum(r.n_frf for r in res)
                    on_batch(len(res), failed)
                    mark("batch written")
                    if interrupted():
                        raise KeyboardInterrupt
            if interrupted():  # also after the last batch: Ctrl-C always ends with 130
                raise KeyboardInterrupt
            mark("finishing")
    except KeyboardInterrupt as exc:
        raise RunInterrupted(written, len(deck.cases)) from exc
    mark("finished")
    return RunSummary(path=str(out), n_cases=len(deck.cases), n_done_before=len(done),
                      n_run=len(todo), n_failed=failed, n_frf=n_frf,
                      elapsed_s=time.monotonic() - t0,
                      case_warnings=getattr(writer, "case_warnings", None))


def partial_in_use(partial: str) -> bool:
    """Tell whether a live process holds ``partial`` open for writing.

    A running writer keeps the HDF5 file open, and HDF5 holds an exclusive
    ``flock`` on it while it is open; a killed run leaves no lock. (With
    ``HDF5_USE_FILE_LOCKING=FALSE`` a live run cannot be told from a stale
    one: see docs/reliability.md.)
    """
    from gustloads.results import flock_held

    return flock_held(partial)


def _remove_partial(partial: str) -> None:
    """Delete a stale ``.partial`` file and its journal folder."""
    import shutil

    try:
        os.unlink(partial)
    except FileNotFoundError:
        pass
    except OSError as exc:
        raise GustloadsError(f"{partial}: cannot remove the stale file ({exc})") from exc
    shutil.rmtree(partial + ".journal", ignore_errors=True)


@dataclass(frozen=True)
class Validation:
    """What :func:`validate_deck` found.

    Attributes
    ----------
    n_cases, n_groups : int
        Cases of the deck, and frequency-response groups (jobs) they form.
    """

    n_cases: int
    n_groups: int


def validate_deck(deck) -> Validation:
    """Check a loaded deck against its models without solving.

    Raises
    ------
    GustloadsError
        A model cannot be loaded or does not fit the deck.
    """
    deck.model_check(load_model)
    for ref in sorted({c.model for c in deck.cases}):
        load_model(ref)
    jobs = plan(deck.cases, deck.control_laws)
    _check_transform_sizes(deck, jobs)
    return Validation(len(deck.cases), len(jobs))


def _check_transform_sizes(deck, jobs) -> None:
    """Refuse a discrete-gust time grid too large to solve, before anything is allocated.

    The window and bandwidth of each frequency-response group, as the run would
    take them (:data:`gustloads.solver.MAX_TRANSFORM_POINTS`).
    """
    from gustloads.errors import DeckError, SolveError
    from gustloads.solver import default_time_grid

    for job in jobs:
        disc = [c for c in job.cases if c.gust.kind == "discrete"]
        if not disc:
            continue
        first = disc[0]
        try:
            default_time_grid(load_model(first.model), first.flight, [c.gust for c in disc],
                              first.solver, first.solver.mach_tolerance)
        except SolveError as exc:
            raise DeckError(f"case {first.id}: {exc}", file=deck.file, path="solver") from None


def export_state_space(deck_file, out, *, pattern: str | None = None, zone_inputs: bool = False,
                       overwrite: bool = False):
    """Write the state-space model (seed Eqs. 16-22) of a deck case, for control design.

    Parameters
    ----------
    deck_file : str
        The deck.
    out : str
        ``.mat`` (MATLAB ``ss(A, B, C, D)``) or ``.npz`` file to write.
    pattern : str, optional
        Glob on case ids: the first match sets the flight condition and the
        control law (default: the first case).
    zone_inputs : bool
        Keep one {w_G, w_G'} input pair per aerodynamic zone
        (:func:`~gustloads.runner.methods.case_state_space`).
    overwrite : bool
        Replace an existing ``out``.

    Returns
    -------
    case : Case
    ss : gustloads.statespace.StateSpaceModel
    rfa : gustloads.rfa.RationalApproximation

    Raises
    ------
    GustloadsError
        A wrong suffix, an existing ``out`` without ``overwrite``, no matching case,
        or a bad deck or model.
    """
    import fnmatch

    from gustloads.controlio import export_state_space_model
    from gustloads.deck import load_deck
    from gustloads.runner.methods import case_state_space

    suffix = os.path.splitext(out)[1].lower()
    if suffix not in (".mat", ".npz"):
        raise GustloadsError(f"{out}: expected a .mat or .npz file name")
    d = load_deck(deck_file)
    refuse_output_over_input(out, run_inputs(d), what="state-space model")
    if os.path.lexists(out) and not overwrite:
        raise GustloadsError(f"{out}: exists; pass --overwrite to replace it")
    cases = [c for c in d.cases if pattern is None or fnmatch.fnmatchcase(c.id, pattern)]
    if not cases:
        raise GustloadsError(f"{deck_file}: no case id matches '{pattern}'")
    case = cases[0]
    ss, rfa = case_state_space(case, d.control_laws, zone_inputs=zone_inputs)
    export_state_space_model(out, ss)
    return case, ss, rfa
