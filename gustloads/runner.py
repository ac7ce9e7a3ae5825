"""Batch runner: groups cases, pushes them through the solver, collects results.

Cases sharing a model, flight condition, control law and solver settings
form one job and share their frequency responses (one for all discrete
gusts of the group, one for all continuous gusts). A job never raises: a
failure is returned as ``failed`` results with the reason, so one bad case
cannot kill a batch.

Parallelism is injected, cooler-style: :func:`run` takes any ``map``-like
callable (``map``, ``Pool.imap``, a distributed executor's map) and yields
results in deck order. Workers return arrays only; the caller writes files.
"""

from __future__ import annotations

import functools
import os
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from gustloads.control import ControlLaw, assemble
from gustloads.correlated import flip_direction
from gustloads.errors import GustloadsError
from gustloads.jobs import Case, CaseResult
from gustloads.model import Model
from gustloads.solver import (
    continuous_responses,
    discrete_responses,
    output_names,
    stability,
)
from gustloads.threads import THREAD_VARS, one_blas_thread

OPEN_LOOP = "open-loop"


@dataclass(frozen=True)
class Job:
    """Cases that share one set of frequency responses.

    Attributes
    ----------
    cases : tuple of Case
    law : ControlLaw or None
        The cases' control law (None: open loop).
    """

    cases: tuple[Case, ...]
    law: ControlLaw | None = None


def plan(cases: Sequence[Case], control_laws: Mapping[str, ControlLaw] | None = None
         ) -> list[Job]:
    """Group cases by :attr:`Case.frf_key`, in order of first appearance.

    Raises
    ------
    KeyError
        A case names a control law that ``control_laws`` lacks.
    """
    laws = control_laws or {}
    groups: dict[tuple, list[Case]] = {}
    for c in cases:
        groups.setdefault(c.frf_key, []).append(c)
    return [Job(tuple(v), None if v[0].control == OPEN_LOOP else laws[v[0].control])
            for v in groups.values()]


@functools.lru_cache(maxsize=16)
def load_model(ref: str) -> Model:
    """Load a model by reference (``builtin:<name>`` or an HDF5 path); cached per process."""
    if ref.startswith("builtin:"):
        from gustloads.builtin import load_builtin

        return load_builtin(ref[len("builtin:"):])
    from gustloads.model.hdf5 import read_model

    return read_model(ref)


def _failed(case: Case, reason: str) -> CaseResult:
    return CaseResult(index=case.index, status="failed", error=reason)


def _nan(n):
    return np.full(n, np.nan)


RUNNER_RFA = dict(form="roger", n_lags=6, gust_lags=10, k_corner=0.3)
"""Rational approximation of the state-space methods: Roger's form with 6 optimised lags
on the motion and control columns and 10 of their own on the gust columns, the fit points
weighted by 1/(1 + (k/0.3)^2). Long gusts need the gust columns right at small k, short
ones up to the top of the table, hence their extra lags. On the built-in GTA this keeps
every method within about 1 % of the frequency domain for gradients of 4.7-107 m at
70-150 m/s (docs/state-space.md, ``benchmarks/compare_methods.py``)."""


@functools.lru_cache(maxsize=8)
def _rfa_cached(model_ref: str, mach: float, tol: float, method: str, overrides: tuple = ()):
    """One rational approximation per model, Mach and method, reused by every flight condition.

    ``method``: "state-space" (zone gust columns with a w_G' term), "hybrid" (no gust
    columns: the gust forcing is exact) or "lyapunov" (no w_G' term, so that a Dryden
    input, whose rate has a white-noise part, gives finite variances).
    """
    from gustloads.rfa import RfaSettings, fit_model

    model = load_model(model_ref)
    aero = model.aero_for_mach(mach, tol)
    base = {**RUNNER_RFA, **dict(overrides)}
    if method == "hybrid":
        return fit_model(model, mach, RfaSettings(**base), gust_columns=False,
                         mach_tolerance=tol)
    # aerodynamic zones (seed Eqs. 33-35) keep the gust columns free of spirals
    zones = "model" if aero.has_boxes and np.unique(aero.zone).size > 1 else None
    settings = RfaSettings(**base, gust_rate_term=method != "lyapunov", zones=zones)
    return fit_model(model, mach, settings, mach_tolerance=tol)


def rational_fit(case: Case, method: str | None = None):
    """The rational approximation the runner uses for ``case`` (cached per model and Mach).

    Parameters
    ----------
    case : Case
    method : {"state-space", "hybrid", "lyapunov"}, optional
        Default: the case's ``solver.method`` for a discrete gust, ``"lyapunov"`` for a
        continuous one, ``"state-space"`` when the case is solved in the frequency domain.

    Returns
    -------
    gustloads.rfa.RationalApproximation
    """
    if method is None:
        if case.gust.kind == "continuous" and case.solver.continuous == "lyapunov":
            method = "lyapunov"
        elif case.gust.kind == "discrete" and case.solver.method == "hybrid":
            method = "hybrid"
        else:
            method = "state-space"
    return _rfa_cached(case.model, case.flight.mach, case.solver.mach_tolerance, method,
                       case.solver.rfa)


def _state_space_discrete(model: Model, case: Case, gusts, law, keep_time: bool):
    """Peaks by the state-space (seed Eqs. 14-22) or hybrid (Eq. 40) method.

    Returns the DiscreteRun and the warnings to record.
    """
    from gustloads import statespace

    tol = case.solver.mach_tolerance
    rfa = _rfa_cached(case.model, case.flight.mach, tol, case.solver.method, case.solver.rfa)
    fn = statespace.hybrid_discrete if case.solver.method == "hybrid" else \
        statespace.state_space_discrete
    run = fn(model, case.flight, gusts, case.solver, law, rfa=rfa, keep_time=keep_time,
             mach_tolerance=tol)
    label = f"method {case.solver.method}: rational fit error {run.rfa.error:.2e}"
    return run, (label,) + tuple(run.warnings)


def _lyapunov(model: Model, case: Case, gusts, law):
    """rms, A-bar and N0 by the Lyapunov equation (seed Eqs. 44-46)."""
    from gustloads import statespace

    tol = case.solver.mach_tolerance
    rfa = _rfa_cached(case.model, case.flight.mach, tol, "lyapunov", case.solver.rfa)
    run = statespace.lyapunov_continuous(model, case.flight, gusts, case.solver, law, rfa=rfa,
                                         mach_tolerance=tol)
    return run.stats, (f"continuous lyapunov: rational fit error {run.rfa.error:.2e}",
                       ) + tuple(run.warnings)


def _lyapunov_band(model: Model, case: Case) -> int:
    """The PSD grid's count beyond the table, without solving (the Lyapunov equation
    covers all frequencies; ``extrapolation: error`` refuses such a grid as for the PSD)."""
    from gustloads.aero import interpolation_weights
    from gustloads.solver import psd_grid_omega

    s = case.solver
    aero = model.aero_for_mach(case.flight.mach, s.mach_tolerance)
    omega = psd_grid_omega(model, case.flight, s, s.mach_tolerance)
    k = omega * model.reference_length / case.flight.tas_mps
    return interpolation_weights(aero.k, k, s.interpolation, s.extrapolation).n_extrapolated


def _kept(case: Case, frf, grid, model: Model, V: float, response=None):
    """The time history (discrete) or response PSD (continuous) a case asks to keep.

    ``response``: the case's DiscreteResponse with its time history (state-space
    methods), instead of a transform of ``frf`` on ``grid``.
    """
    if case.keep_time is None:
        return None
    from gustloads.gusts import gust_psd
    from gustloads.solver import discrete_response

    names, units = output_names(model)
    sel = [i for i, n in enumerate(names) if not case.keep_time or n in case.keep_time]
    if case.gust.kind == "discrete":
        r = response if response is not None else \
            discrete_response(frf, case.gust, grid, keep_time=True)
        return {"kind": "time", "x": r.t, "y": r.y[:, sel], "outputs": [names[i] for i in sel],
                "units": [units[i] for i in sel]}
    psd = np.abs(frf.H[:, sel]) ** 2 * gust_psd(case.gust, frf.omega, V)[:, None]
    # per Hz, one-sided: Phi_f = 2 pi Phi_w
    return {"kind": "psd", "x": frf.omega / (2 * np.pi), "y": 2 * np.pi * psd,
            "outputs": [names[i] for i in sel], "units": [f"({units[i]})^2/Hz" for i in sel]}


def _one_g_vector(case: Case, names) -> np.ndarray:
    """The case's steady 1-g loads on the solver's outputs (zero where not given)."""
    p = np.zeros(len(names))
    for name, value in case.one_g:
        if name not in names:
            raise GustloadsError(f"one_g: unknown output '{name}'; the model has "
                                 f"{', '.join(names)}")
        p[names.index(name)] = value
    return p


def run_job(job: Job, model_loader: Callable[[str], Model] = load_model) -> list[CaseResult]:
    """Solve every case of a job; never raises.

    Parameters
    ----------
    job : Job
    model_loader : callable
        Maps a model reference to a Model.

    Returns
    -------
    list of CaseResult, one per case, in job order.
    """
    cases = job.cases
    first = cases[0]
    try:
        model = model_loader(first.model)
        ny = len(output_names(model)[0])
        system = None if job.law is None else assemble(model, job.law)
        p1gs = {c.index: _one_g_vector(c, output_names(model)[0]) for c in cases}
        stab = stability(model, first.flight, system, interpolation=first.solver.interpolation,
                         mach_tolerance=first.solver.mach_tolerance)
    except GustloadsError as exc:
        return [_failed(c, str(exc)) for c in cases]
    except Exception as exc:  # a bug must not kill the batch either
        return [_failed(c, f"internal error: {type(exc).__name__}: {exc}") for c in cases]
    if stab.n_unstable:
        loop = "open loop" if job.law is None else f"closed loop '{job.law.name}'"
        why = (f"{loop} is unstable at this flight condition: {stab.n_unstable} roots in the "
               f"right half-plane (Nyquist count on det); no valid load")
        return [CaseResult(index=c.index, status="unstable", error=why,
                           n_unstable=stab.n_unstable) for c in cases]
    n_unstable = stab.n_unstable
    stab_warn = (() if stab.residual < 0.1 else
                 (f"stability count inconclusive (winding residual {stab.residual:.2f})",))

    results: dict[int, CaseResult] = {}
    disc = [c for c in cases if c.gust.kind == "discrete"]
    cont = [c for c in cases if c.gust.kind == "continuous"]
    for kind, group in (("discrete", disc), ("continuous", cont)):
        if not group:
            continue
        try:
            if kind == "discrete":
                # a down gust is the negated up gust: solve each |U| once
                uniq: dict = {}
                for c in group:
                    g = c.gust
                    uniq.setdefault((g.profile, g.gradient_m, abs(g.amplitude_mps), g.x0_m),
                                    replace(g, amplitude_mps=abs(g.amplitude_mps)))
                keys = list(uniq)
                if first.solver.method == "frequency-domain":
                    resp, frf, grid, n_frf, warns = discrete_responses(
                        model, first.flight, [uniq[k] for k in keys], first.solver,
                        system=system, mach_tolerance=first.solver.mach_tolerance)
                    n_extrap = frf.n_extrapolated
                else:
                    keep = any(c.keep_time is not None for c in group)
                    ssr, warns = _state_space_discrete(model, first, [uniq[k] for k in keys],
                                                       job.law, keep)
                    resp, n_frf, n_extrap, frf, grid = (ssr.responses, ssr.n_frf,
                                                        ssr.n_extrapolated, None, None)
                by_key = dict(zip(keys, resp))
            else:
                lyap = first.solver.continuous == "lyapunov"
                if lyap and all(c.keep_time is None for c in group):
                    frf, n_frf, n_extrap = None, 0, _lyapunov_band(model, first)
                    warns = [] if not n_extrap else [
                        f"{n_extrap} frequencies of the PSD grid beyond the tabulated "
                        f"k range; the Lyapunov equation covers all frequencies, with the "
                        f"rational approximation beyond the table"]
                else:  # the PSD itself is wanted (or is the method)
                    resp, frf, n_frf, warns = continuous_responses(
                        model, first.flight, [c.gust for c in group], first.solver,
                        system=system, mach_tolerance=first.solver.mach_tolerance)
                    n_extrap = frf.n_extrapolated
                if lyap:
                    resp, extra = _lyapunov(model, first, [c.gust for c in group], job.law)
                    warns = list(warns) + list(extra)
        except GustloadsError as exc:
            for c in group:
                results[c.index] = _failed(c, str(exc))
            continue
        except Exception as exc:
            detail = traceback.format_exception_only(type(exc), exc)[-1].strip()
            for c in group:
                results[c.index] = _failed(c, f"internal error: {detail}")
            continue
        for j, c in enumerate(group):
            p1g = p1gs[c.index]
            own = None  # a state-space time history, already computed
            if kind == "discrete" and frf is None and c.keep_time is not None:
                g = c.gust
                own = by_key[(g.profile, g.gradient_m, abs(g.amplitude_mps), g.x0_m)]
                own = own if g.amplitude_mps > 0 else replace(own, y=-own.y)
            common = dict(index=c.index, status="ok", warnings=stab_warn + tuple(warns),
                          n_extrapolated=n_extrap,
                          n_frf=n_frf if j == 0 else 0, p_1g=p1g, n_unstable=n_unstable,
                          timeseries=_kept(c, frf, grid if kind == "discrete" else None, model,
                                           first.flight.tas_mps, own))
            if kind == "discrete":
                g = c.gust
                dr = by_key[(g.profile, g.gradient_m, abs(g.amplitude_mps), g.x0_m)]
                p, cm = dr.peaks, (dr.at_max, dr.at_min)
                if g.amplitude_mps > 0:
                    pk = (p.peak_max, p.peak_min, p.t_peak_max, p.t_peak_min)
                elif cm[0] is not None:  # the down gust's response is the negated up gust's
                    pk = (-p.peak_min, -p.peak_max, p.t_peak_min, p.t_peak_max)
                    cm = flip_direction(*cm)
                else:
                    pk = (-p.peak_min, -p.peak_max, p.t_peak_min, p.t_peak_max)
                results[c.index] = CaseResult(
                    **common, peak_max=pk[0], peak_min=pk[1], t_peak_max=pk[2],
                    t_peak_min=pk[3], rms=_nan(ny), a_bar=_nan(ny), n0=_nan(ny),
                    limit_max=p1g + pk[0], limit_min=p1g + pk[1], correlated_max=cm[0],
                    correlated_min=cm[1])
            else:
                r = resp[j]
                results[c.index] = CaseResult(
                    **common, peak_max=_nan(ny), peak_min=_nan(ny), t_peak_max=_nan(ny),
                    t_peak_min=_nan(ny), rms=r.rms, a_bar=r.a_bar, n0=r.n0,
                    limit_max=p1g + r.rms, limit_min=p1g - r.rms, covariance=r.covariance)
    return [results[c.index] for c in cases]


def run(cases: Sequence[Case], *, map: Callable = map,
        model_loader: Callable[[str], Model] | None = None,
        control_laws: Mapping[str, ControlLaw] | None = None) -> Iterator[list[CaseResult]]:
    """Run cases through ``map``, yielding each job's results in deck order.

    Parameters
    ----------
    cases : sequence of Case
    map : callable
        ``map(func, jobs)`` returning an iterable in input order (``map``,
        ``multiprocessing.Pool.imap``, ...).
    model_loader : callable, optional
        Must be picklable for process pools; default :func:`load_model`.
    control_laws : mapping, optional
        Control laws by name, for cases whose ``control`` is not open loop.
    """
    jobs = plan(cases, control_laws)
    func = run_job if model_loader is None else functools.partial(run_job,
                                                                   model_loader=model_loader)
    yield from map(func, jobs)


FAULT_KILL_ENV = "GUSTLOADS_FAULT_KILL_CASE"
"""Fault injection for tests: a worker that starts the job holding this case id SIGKILLs
itself (only in worker processes, never in the parent)."""


def _worker_init():
    # belt and braces: spawned workers get the variables from the environment too
    one_blas_thread()
    os.environ["GUSTLOADS_WORKER"] = "1"


def _worker_job(job: Job, model_loader=None) -> list[CaseResult]:
    victim = os.environ.get(FAULT_KILL_ENV)
    if victim and os.environ.get("GUSTLOADS_WORKER") and any(c.id == victim for c in job.cases):
        import signal

        os.kill(os.getpid(), signal.SIGKILL)
    return run_job(job) if model_loader is None else run_job(job, model_loader)


def _died(job: Job, why: str) -> list[CaseResult]:
    return [CaseResult(index=c.index, status="failed", error=why) for c in job.cases]


class ProcessExecutor:
    """A spawn-context process pool with one BLAS thread per worker and worker-death retries.

    ``-j N`` uses N cores without oversubscription. At most ``2 N`` jobs are in
    flight, so memory stays bounded at any deck size. When a worker dies
    (SIGKILL, out of memory), every job that was in flight is retried once,
    each alone in a fresh single-worker pool, so the job that kills its
    worker again is identified exactly and recorded as failed; the run goes on.
    """

    def __init__(self, processes: int):
        self.processes = processes

    def _pool(self, n):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        saved = {v: os.environ.get(v) for v in THREAD_VARS}
        for v in THREAD_VARS:
            os.environ[v] = "1"
        try:
            pool = ProcessPoolExecutor(n, mp_context=mp.get_context("spawn"),
                                       initializer=_worker_init)
            # workers are spawned by submit() and import numpy before the initializer
            # runs: start them all now, while the variables are set (a no-op each)
            for _ in range(n):
                pool.submit(os.getpid)
            return pool
        finally:
            for v, val in saved.items():
                if val is None:
                    os.environ.pop(v, None)
                else:
                    os.environ[v] = val

    def run(self, jobs: Sequence[Job], model_loader=None) -> Iterator[list[CaseResult]]:
        """Yield each job's results as it completes (the file rows are by case index)."""
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        func = functools.partial(_worker_job, model_loader=model_loader)
        todo = list(jobs)[::-1]
        suspects: list[Job] = []
        pool = self._pool(self.processes)
        inflight: dict = {}
        try:
            while todo or inflight:
                broken = False
                while todo and len(inflight) < 2 * self.processes:
                    job = todo.pop()
                    try:
                        inflight[pool.submit(func, job)] = job
                    except BrokenProcessPool:  # a worker died before this submission
                        todo.append(job)
                        broken = True
                        break
                if not broken:
                    done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                    for fut in done:
                        job = inflight.pop(fut)
                        try:
                            yield fut.result()
                        except BrokenProcessPool:
                            broken = True
                            suspects.append(job)
                if broken:
                    suspects.extend(inflight.values())
                    inflight.clear()
                    pool.shutdown(wait=False, cancel_futures=True)
                    for job in suspects:
                        yield self._retry_alone(func, job)
                    suspects = []
                    pool = self._pool(self.processes)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def _retry_alone(self, func, job: Job) -> list[CaseResult]:
        from concurrent.futures.process import BrokenProcessPool

        pool = self._pool(1)
        try:
            return pool.submit(func, job).result()
        except BrokenProcessPool:
            return _died(job, "worker process died twice on this job (killed, or out of "
                              "memory); retried once")
        finally:
            pool.shutdown(wait=True)


_ARRAY_FIELDS = ("peak_max", "peak_min", "t_peak_max", "t_peak_min", "rms", "a_bar", "n0",
                 "p_1g", "limit_max", "limit_min")
"""CaseResult's per-output arrays, in the order :func:`_pack` stacks them."""
_PACKED_FIELDS = {"index", "status", "error", "warnings", "n_extrapolated", "n_frf",
                  "n_unstable", "timeseries", "covariance", "correlated_max", "correlated_min",
                  *_ARRAY_FIELDS}
_MATRIX_FIELDS = ("covariance", "correlated_max", "correlated_min")
"""CaseResult's (ny, ny) arrays, packed one stack each."""


def _pack(results: list[CaseResult]) -> dict:
    """A job's results in few pieces: JSON text of the scalars and strings, one float64
    array (field, case, output) of the per-output arrays (None recorded as such), and
    one stack per (ny, ny) field: the continuous cases' covariances, the discrete cases'
    correlated values.

    dask serialises a returned list element by element, and each CaseResult's
    ten arrays as separate frames (about 100 000 for the CS-25 deck); this is
    two frames per job, and exact. Results that do not fit (a kept time
    history, an array of another shape or dtype) go as they are.
    """
    import dataclasses
    import json

    if {f.name for f in dataclasses.fields(CaseResult)} != _PACKED_FIELDS:
        return {"results": results}  # a field this packing does not know yet
    ny = None
    for r in results:
        if r.timeseries is not None:
            return {"results": results}
        for f in _ARRAY_FIELDS:
            v = getattr(r, f)
            if v is None:
                continue
            if not (isinstance(v, np.ndarray) and v.dtype == np.float64 and v.ndim == 1
                    and v.size == (v.size if ny is None else ny)):
                return {"results": results}
            ny = v.size
    matrices, present = {}, {}
    for name in _MATRIX_FIELDS:
        rows = [i for i, r in enumerate(results) if getattr(r, name) is not None]
        for i in rows:
            c = getattr(results[i], name)
            if not (isinstance(c, np.ndarray) and c.dtype == np.float64
                    and c.shape == (ny, ny)):
                return {"results": results}
        present[name] = rows
        matrices[name] = np.array([getattr(results[i], name) for i in rows]).reshape(
            -1, ny or 0, ny or 0)
    arrays = np.zeros((len(_ARRAY_FIELDS), len(results), ny or 0))
    missing = []
    for i, r in enumerate(results):
        missing.append([])
        for j, f in enumerate(_ARRAY_FIELDS):
            v = getattr(r, f)
            if v is None:
                missing[-1].append(j)
            else:
                arrays[j, i] = v
    try:
        meta = json.dumps({
            "index": [int(r.index) for r in results], "status": [r.status for r in results],
            "error": [r.error for r in results], "warnings": [list(r.warnings) for r in results],
            "n_extrapolated": [int(r.n_extrapolated) for r in results],
            "n_frf": [int(r.n_frf) for r in results],
            "n_unstable": [int(r.n_unstable) for r in results], "none": missing,
            "matrices": present})
    except (TypeError, ValueError):
        return {"results": results}
    return {"meta": meta, "arrays": arrays, **{f"m_{k}": v for k, v in matrices.items()}}


def _unpack(packed: dict) -> list[CaseResult]:
    """The CaseResults of :func:`_pack`, equal to the originals."""
    import json

    if "results" in packed:
        return list(packed["results"])
    meta = json.loads(packed["meta"])
    arrays = np.array(packed["arrays"], dtype=np.float64)  # writable, whatever dask gave
    mats = {}
    for name, rows in meta["matrices"].items():
        stack = np.array(packed[f"m_{name}"], dtype=np.float64)
        mats[name] = {i: stack[k] for k, i in enumerate(rows)}
    out = []
    for i, index in enumerate(meta["index"]):
        none = set(meta["none"][i])
        fields = {f: None if j in none else arrays[j, i] for j, f in enumerate(_ARRAY_FIELDS)}
        out.append(CaseResult(index=index, status=meta["status"][i], error=meta["error"][i],
                              warnings=tuple(meta["warnings"][i]),
                              n_extrapolated=meta["n_extrapolated"][i], n_frf=meta["n_frf"][i],
                              n_unstable=meta["n_unstable"][i],
                              **{name: m.get(i) for name, m in mats.items()}, **fields))
    return out


def _dask_job(job: Job, model_loader=None) -> dict:
    """One job on a dask worker, its results packed (:func:`_pack`)."""
    return _pack(_worker_job(job, model_loader))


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

    def run(self, jobs: Sequence[Job], model_loader=None) -> Iterator[list[CaseResult]]:
        """Yield each job's results as it completes (the file rows are by case index)."""
        from dask.distributed import as_completed

        func = functools.partial(_dask_job, model_loader=model_loader)
        jobs = list(jobs)
        futures = self._client.map(func, jobs, pure=False, retries=1)
        pending = dict(zip(futures, jobs))
        del futures  # a result is released on the worker once it has been taken
        for fut in as_completed(list(pending)):
            job = pending.pop(fut)
            try:
                res = _unpack(fut.result())
            except Exception as exc:  # a lost worker after the retry
                res = _died(job, f"dask task failed: {type(exc).__name__}: {exc}")
            fut.release()
            yield res

    def close(self):
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
