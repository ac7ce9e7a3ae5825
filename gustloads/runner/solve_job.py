"""One job, whatever its method: the only place a case is solved.

Cases sharing a model, flight condition, control law and solver settings
form one job and share their frequency responses (one for all discrete
gusts of the group, one for all continuous gusts). A down gust is the
negated up gust, so each |U| is solved once. A job never raises: a failure
is returned as ``failed`` results with the reason, so one bad case cannot
kill a batch. Workers return arrays only; the caller writes files.
"""

from __future__ import annotations

import dataclasses
import traceback
import weakref
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from gustloads.control import assemble
from gustloads.correlated import flip_direction
from gustloads.errors import GustloadsError
from gustloads.jobs import RESULT_FIELDS, Case, CaseResult, ResultColumns, result_columns
from gustloads.model import Model
from gustloads.runner.methods import lyapunov_band, lyapunov_stats, state_space_discrete
from gustloads.runner.models import load_model, solved_on
from gustloads.runner.plan import Job
from gustloads.solver import (
    continuous_responses,
    discrete_responses,
    output_names,
    stability,
)

_SYSTEMS: dict = {}
_SYSTEMS_SIZE = 8
"""Closed-loop systems kept per process (:func:`_closed_loop`): a law's jobs at every flight
condition of a deck share one."""


def _value_key(x):
    """Return a hashable key equal for equal values: dataclasses, arrays, sequences, scalars.

    Arrays by dtype, shape and bytes, floats by their hex form (so -0.0 is not 0.0).
    """
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return (type(x).__qualname__,) + tuple(_value_key(getattr(x, f.name))
                                               for f in dataclasses.fields(x))
    if isinstance(x, np.ndarray):
        return ("array", x.dtype.str, x.shape, np.ascontiguousarray(x).tobytes())
    if isinstance(x, (tuple, list)):
        return (type(x).__name__,) + tuple(_value_key(v) for v in x)
    if isinstance(x, dict):
        return ("dict",) + tuple(sorted((repr(k), _value_key(v)) for k, v in x.items()))
    if isinstance(x, float):
        return ("float", x.hex())
    if isinstance(x, np.generic):
        return ("scalar", x.dtype.str, x.tobytes())
    hash(x)  # anything else must be a hashable value (str, int, bool, None)
    return (type(x).__name__, x)


def _closed_loop(model: Model, law):
    """Return ``assemble(model, law)``, the same object for a model and an equal law.

    A closed loop depends on the model and the law alone, not on the flight
    condition; its loop blocks (balanced Hessenberg forms) are computed on its
    first use. Keyed by the model's identity (valid while it lives) and the
    law's value (:func:`_value_key`), so that a law unpickled in a worker for
    each task is still a hit, and a hit is an equal law.
    """
    key = (id(model), _value_key(law))
    hit = _SYSTEMS.get(key)
    if hit is not None and hit[0]() is model:
        return hit[1]
    system = assemble(model, law)
    if len(_SYSTEMS) >= _SYSTEMS_SIZE:
        _SYSTEMS.pop(next(iter(_SYSTEMS)))
    _SYSTEMS[key] = (weakref.ref(model), system)
    return system


def _failed(case: Case, reason: str) -> CaseResult:
    return CaseResult(index=case.index, status="failed", error=reason)


def _nan(n):
    return np.full(n, np.nan)


def _frozen(a: np.ndarray) -> np.ndarray:
    """Return ``a`` read-only: one array shared by the results of many cases."""
    a.setflags(write=False)
    return a


def _kept(case: Case, frf, grid, model: Model, V: float, response=None):
    """Return the time history (discrete) or response PSD (continuous) a case asks to keep.

    ``response``: the case's DiscreteResponse with its time history (state-space
    methods), instead of a transform of ``frf`` on ``grid``.
    """
    if case.keep_time is None:
        return None
    from gustloads.directions import along
    from gustloads.gusts import gust_psd
    from gustloads.solver import discrete_response

    if frf is not None and frf.axes:  # the case's own gust axis
        frf = along(frf.axes, case.gust.angle_deg)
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


def _key(g) -> tuple:
    """Key a discrete gust up to its sign: a down gust is the negated up gust."""
    return (g.profile, g.gradient_m, abs(g.amplitude_mps), g.x0_m, g.angle_deg)


def _one_g_vector(case: Case, names) -> np.ndarray:
    """Return the case's steady 1-g loads on the solver's outputs (zero where not given)."""
    p = np.zeros(len(names))
    for name, value in case.one_g:
        if name not in names:
            raise GustloadsError(f"one_g: unknown output '{name}'; the model has "
                                 f"{', '.join(names)}")
        p[names.index(name)] = value
    return p


def _aero_mach_warning(case: Case) -> tuple[str, ...]:
    """Warn of aerodynamics run at another Mach number than the flight's."""
    f, s = case.flight, case.solver
    accepted, key = ((s.mach_tolerance, "mach_tolerance") if s.aero_mach_tolerance is None
                     else (s.aero_mach_tolerance, "aero_mach_tolerance"))
    if f.aero_mach is None or abs(f.aero_mach - f.mach) <= accepted:
        return ()
    return (f"aero_mach {f.aero_mach:.3f} differs from the flight Mach {f.mach:.3f} by more "
            f"than {key} {accepted:g}: aerodynamics of another Mach number (a deck that "
            f"means it states flight.aero_mach_tolerance)",)


def run_job(job: Job, model_loader: Callable[[str], Model] = load_model,
            columnar: bool = False) -> list[CaseResult] | ResultColumns:
    """Solve every case of a job; never raises.

    Parameters
    ----------
    job : Job
    model_loader : callable
        Maps a model reference to a Model.
    columnar : bool
        Return the results as columns (:class:`gustloads.jobs.ResultColumns`, equal
        to ``result_columns`` of the list), the discrete gusts' rows filled straight
        from the stacked responses, without a CaseResult per case.

    Returns
    -------
    list of CaseResult, or ResultColumns
        One per case of :meth:`Job.returned`, in job order.
    """
    cases = job.cases
    mine = job.returned()
    wanted = {c.index for c in mine}
    first = cases[0]
    angles = [getattr(c.gust, "angle_deg", 0.0) for c in cases]
    try:
        # a model of two decoupled halves is solved on the family its gust axes excite
        model = solved_on(model_loader(first.model), job.law, angles)
        ny = len(output_names(model)[0])
        system = None if job.law is None else _closed_loop(model, job.law)
        # one vector per distinct 1-g set (most decks give one), shared by its cases
        by_one_g: dict = {}
        for c in cases:
            if c.one_g not in by_one_g:
                by_one_g[c.one_g] = _frozen(_one_g_vector(c, output_names(model)[0]))
        p1gs = {c.index: by_one_g[c.one_g] for c in cases}
        stab = stability(model, first.flight, system, interpolation=first.solver.interpolation,
                         mach_tolerance=first.solver.mach_tolerance)
    except GustloadsError as exc:
        return _as_asked([_failed(c, str(exc)) for c in mine], columnar)
    except Exception as exc:  # a bug must not kill the batch either
        return _as_asked([_failed(c, f"internal error: {type(exc).__name__}: {exc}")
                          for c in mine], columnar)
    loop = "open loop" if job.law is None else f"closed loop '{job.law.name}'"
    if stab.n_unstable and first.solver.stability != "warn":
        return _as_asked([CaseResult(index=c.index, status="unstable", error=stab.reason(loop),
                                     n_unstable=stab.n_unstable) for c in mine], columnar, ny)
    n_unstable = stab.n_unstable
    stab_warn = stab.notes()
    # an inconclusive count (issue 20) is no proof of stability: no load unless asked
    unsure = [n for n in stab_warn if n.startswith("stability count inconclusive")]
    if unsure and not n_unstable and first.solver.stability != "warn":
        return _as_asked([CaseResult(index=c.index, status="failed", error=f"{loop}: "
                                     f"{unsure[0]}; no load without a conclusive count "
                                     f"(solver.stability: warn solves anyway)")
                          for c in mine], columnar, ny)
    if n_unstable:  # solver.stability: warn
        stab_warn = (stab.reason(loop).replace("; no valid load", "")
                     + "; solved anyway (solver.stability: warn): the response of an unstable "
                       "system is not a valid load",) + stab_warn
    stab_warn += _aero_mach_warning(first)

    results: dict[int, CaseResult] = {}
    refused: set = set()
    stacked: list = []  # columnar: the discrete rows of each group, as _discrete_rows gives them
    disc = [c for c in cases if c.gust.kind == "discrete"]
    cont = [c for c in cases if c.gust.kind == "continuous"]
    # lateral and angled gusts: frequency domain only (the rational fits hold the vertical
    # gust column alone), refused per case with the reason
    why = ("lateral and angled gusts are solved in the frequency domain only: the "
           "state-space, hybrid and Lyapunov methods fit the vertical gust column alone "
           "(use solver.method: frequency-domain and solver.continuous: psd; "
           "docs/state-space.md)")
    for c, a in zip(cases, angles):
        if a != 0.0 and (first.solver.method != "frequency-domain" if c.gust.kind == "discrete"
                         else first.solver.continuous == "lyapunov"):
            if c.index in wanted:  # (``results`` holds the cases this job returns alone)
                results[c.index] = _failed(c, why)
            refused.add(c.index)
    disc = [c for c in disc if c.index not in refused]
    cont = [c for c in cont if c.index not in refused]
    for kind, group in (("discrete", disc), ("continuous", cont)):
        if not group:
            continue
        try:
            if kind == "discrete":
                # a down gust is the negated up gust: solve each |U| once
                uniq: dict = {}
                case_keys = [_key(c.gust) for c in group]
                for c, k in zip(group, case_keys):
                    if k not in uniq:
                        g = c.gust
                        uniq[k] = g if g.amplitude_mps > 0 else replace(
                            g, amplitude_mps=abs(g.amplitude_mps))
                keys = list(uniq)
                if first.solver.method == "frequency-domain":
                    resp, frf, grid, n_frf, warns = discrete_responses(
                        model, first.flight, [uniq[k] for k in keys], first.solver,
                        system=system, mach_tolerance=first.solver.mach_tolerance)
                    n_extrap = frf.n_extrapolated
                else:
                    keep = any(c.keep_time is not None for c in group)
                    ssr, warns = state_space_discrete(model, first, [uniq[k] for k in keys],
                                                       job.law, keep, system)
                    resp, n_frf, n_extrap, frf, grid = (ssr.responses, ssr.n_frf,
                                                        ssr.n_extrapolated, None, None)
                by_key = dict(zip(keys, resp))
            else:
                lyap = first.solver.continuous == "lyapunov"
                if lyap and all(c.keep_time is None for c in group):
                    frf, n_frf, n_extrap = None, 0, lyapunov_band(model, first)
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
                    resp, extra = lyapunov_stats(model, first, [c.gust for c in group], job.law)
                    warns = list(warns) + list(extra)
        except GustloadsError as exc:
            # (the group's cases that another job returns are that job's to report)
            for c in group:
                if c.index in wanted:
                    results[c.index] = _failed(c, str(exc))
            continue
        except Exception as exc:
            detail = traceback.format_exception_only(type(exc), exc)[-1].strip()
            for c in group:
                if c.index in wanted:
                    results[c.index] = _failed(c, f"internal error: {detail}")
            continue
        # the evaluations are counted once, on the first case of the group this job returns
        counted = next((c.index for c in group if c.index in wanted), None)
        if columnar and kind == "discrete" and all(r.at_max is not None for r in resp):
            stacked.append(_discrete_rows(
                [(j, c) for j, c in enumerate(group) if c.index in wanted], case_keys, keys,
                by_key, p1gs, dict(warnings=stab_warn + tuple(warns), n_extrapolated=n_extrap,
                                   n_frf=n_frf, counted=counted, n_unstable=n_unstable),
                lambda c, own, frf=frf, grid=grid: _kept(c, frf, grid, model,
                                                         first.flight.tas_mps, own),
                own_history=frf is None))
            continue
        nan_ny = _frozen(_nan(ny))  # the statistics a case of the other kind has not
        for j, c in enumerate(group):
            if c.index not in wanted:
                continue  # solved for the group's grid; another job returns it
            p1g = p1gs[c.index]
            own = None  # a state-space time history, already computed
            if kind == "discrete" and frf is None and c.keep_time is not None:
                g = c.gust
                own = by_key[case_keys[j]]
                own = own if g.amplitude_mps > 0 else replace(own, y=-own.y)
            common = dict(index=c.index, status="ok", warnings=stab_warn + tuple(warns),
                          n_extrapolated=n_extrap,
                          n_frf=n_frf if c.index == counted else 0, p_1g=p1g,
                          n_unstable=n_unstable,
                          timeseries=None if c.keep_time is None else
                          _kept(c, frf, grid if kind == "discrete" else None, model,
                                first.flight.tas_mps, own))
            if kind == "discrete":
                g = c.gust
                dr = by_key[case_keys[j]]
                p, cm = dr.peaks, (dr.at_max, dr.at_min)
                if g.amplitude_mps > 0:
                    pk = (p.peak_max, p.peak_min, p.t_peak_max, p.t_peak_min)
                else:  # the down gust's response is the negated up gust's
                    pk = (-p.peak_min, -p.peak_max, p.t_peak_min, p.t_peak_max)
                    cm = flip_direction(*cm) if cm[0] is not None else cm
                results[c.index] = CaseResult(
                    **common, peak_max=pk[0], peak_min=pk[1], t_peak_max=pk[2],
                    t_peak_min=pk[3], rms=nan_ny, a_bar=nan_ny, n0=nan_ny,
                    limit_max=p1g + pk[0], limit_min=p1g + pk[1], correlated_max=cm[0],
                    correlated_min=cm[1])
            else:
                r = resp[j]
                results[c.index] = CaseResult(
                    **common, peak_max=nan_ny, peak_min=nan_ny, t_peak_max=nan_ny,
                    t_peak_min=nan_ny, rms=r.rms, a_bar=r.a_bar, n0=r.n0,
                    limit_max=p1g + r.rms, limit_min=p1g - r.rms, covariance=r.covariance)
    if not columnar:
        return [results[c.index] for c in mine]
    return _columns(mine, results, stacked, ny)


def _as_asked(results: list[CaseResult], columnar: bool, ny: int | None = None):
    """Return ``results``, or their columns (:func:`gustloads.jobs.result_columns`)."""
    return result_columns(results, ny) if columnar else results


def _discrete_rows(members, case_keys, keys, by_key, p1gs, common, kept,
                   own_history: bool) -> dict:
    """Return the columns of a group's discrete cases from its responses, one stack per field.

    ``members``: (position in the group, case) of the cases the job returns; a down
    gust's numbers are the negated up gust's, swapped (as :func:`run_job` writes them
    case by case, :func:`gustloads.correlated.flip_direction`). ``kept(case, own)``
    gives a case's kept history; ``own_history``: the responses carry it (state-space
    methods).
    """
    resp = [by_key[k] for k in keys]
    where = {k: i for i, k in enumerate(keys)}
    u = np.array([where[case_keys[j]] for j, _ in members], np.intp)
    down = np.array([c.gust.amplitude_mps <= 0 for _, c in members], bool)
    m, nk = len(members), len(resp)
    # one gather per field from a small table of the unique responses, the down gusts'
    # (negated, swapped) rows stacked after the up gusts': each row is written once, in
    # its final place (the values are those of np.where(down, ...) exactly)
    sel = u + nk * down
    # np.array of equal-shape arrays: np.stack's copies, without its per-array views
    PM, PN, TM, TN = (np.array([getattr(r.peaks, f) for r in resp])
                      for f in ("peak_max", "peak_min", "t_peak_max", "t_peak_min"))
    ny = PM.shape[1]
    loads = np.empty((len(RESULT_FIELDS), m, ny))
    for row, (up_rows, down_rows) in enumerate(((PM, -PN), (PN, -PM), (TM, TN), (TN, TM))):
        np.take(np.concatenate((up_rows, down_rows)), sel, axis=0, out=loads[row],
                mode="clip")  # in range; "raise" would buffer the output
    loads[4:7] = np.nan  # rms, a_bar, n0: continuous statistics
    p1 = [p1gs[c.index] for _, c in members]
    if p1 and all(v is p1[0] for v in p1):  # one 1-g set for the group (the usual deck)
        loads[7] = p1[0]
    elif p1:
        loads[7] = np.stack(p1)
    else:
        loads[7] = 0.0  # no rows
    np.add(loads[7], loads[0], out=loads[8])
    np.add(loads[7], loads[1], out=loads[9])
    AM = np.array([r.at_max for r in resp])
    AN = np.array([r.at_min for r in resp])
    corr = np.concatenate((AM, -AN, AN, -AM))  # max up, max down, min up, min down
    timeseries = {}
    for n, (j, c) in enumerate(members):
        if c.keep_time is not None:
            own = None  # a state-space time history, already computed
            if own_history:
                own = by_key[case_keys[j]]
                own = own if c.gust.amplitude_mps > 0 else replace(own, y=-own.y)
            timeseries[n] = kept(c, own)
    return dict(cases=[c for _, c in members], loads=loads,
                cmx=np.take(corr, sel, axis=0), cmn=np.take(corr, sel + 2 * nk, axis=0),
                timeseries=timeseries, **common)


def _columns(mine, results: dict, stacked: list, ny: int) -> ResultColumns:
    """Return the job's results as columns, in job order.

    The discrete rows come from ``stacked`` (:func:`_discrete_rows`), the others
    from their CaseResults (:func:`gustloads.jobs.result_columns`).
    """
    k = len(mine)
    pos = {c.index: i for i, c in enumerate(mine)}
    nf = len(RESULT_FIELDS)
    loads = np.full((nf, k, ny), np.nan)
    given = np.zeros((nf, k), bool)
    status, error, warnings = ["ok"] * k, [""] * k, [()] * k
    counts = np.zeros((k, 3), np.int64)
    cov_rows, cov, corr_rows, cmx, cmn, timeseries = [], [], [], [], [], {}
    slow = [pos[i] for i in results]
    if slow:
        small = result_columns([results[mine[r].index] for r in slow], ny)
        at = np.array(slow, np.intp)
        loads[:, at], given[:, at], counts[at] = small.loads, small.given, small.counts
        for n, r in enumerate(slow):
            status[r], error[r], warnings[r] = small.status[n], small.error[n], small.warnings[n]
        cov_rows.append(at[small.cov_rows])
        cov.append(small.cov)
        corr_rows.append(at[small.corr_rows])
        cmx.append(small.cmx)
        cmn.append(small.cmn)
        timeseries.update({slow[n]: t for n, t in small.timeseries.items()})
    for b in stacked:
        at = np.array([pos[c.index] for c in b["cases"]], np.intp)
        loads[:, at] = b["loads"]
        given[:, at] = True
        counts[at] = (b["n_extrapolated"], 0, b["n_unstable"])
        # the counted case is the group's first the job returns: found at once
        first = next((n for n, c in enumerate(b["cases"]) if c.index == b["counted"]), None)
        if first is not None:
            counts[at[first], 1] = b["n_frf"]
        for r in at.tolist():
            warnings[r] = b["warnings"]
        corr_rows.append(at)
        cmx.append(b["cmx"])
        cmn.append(b["cmn"])
        timeseries.update({int(at[n]): t for n, t in b["timeseries"].items()})

    def joined(rows, *stacks):
        kept = [n for n, r in enumerate(rows) if len(r)]
        if not kept:
            return (np.zeros(0, np.int64),) + tuple(np.zeros((0, ny, ny)) for _ in stacks)
        if len(kept) == 1 and np.all(np.diff(rows[kept[0]]) > 0):
            # one piece in job order (a job's discrete group): its stacks as they are
            n = kept[0]
            return (np.asarray(rows[n], np.int64),) + tuple(s[n] for s in stacks)
        r = np.concatenate(rows).astype(np.int64)
        order = np.argsort(r, kind="stable")
        return (r[order],) + tuple(np.concatenate(s)[order] for s in stacks)

    cov_rows, cov = joined(cov_rows, cov)
    corr_rows, cmx, cmn = joined(corr_rows, cmx, cmn)
    return ResultColumns(index=np.array([c.index for c in mine], np.int64), status=tuple(status),
                         error=tuple(error), warnings=tuple(warnings), counts=counts,
                         loads=loads, given=given, cov_rows=cov_rows, cov=cov,
                         corr_rows=corr_rows, cmx=cmx, cmn=cmn, timeseries=timeseries)
