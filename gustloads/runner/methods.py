"""The runner's state-space methods: its rational-fit settings, the fit, a case's state space.

The frequency-domain method needs none of this; the state-space, hybrid and
Lyapunov methods (seed Eqs. 14-22, 40, 44-46) share one rational
approximation per model, Mach and method (:func:`rational_fit`).
"""

from __future__ import annotations

import functools
import importlib

from gustloads.jobs import OPEN_LOOP, Case
from gustloads.model import Model
from gustloads.runner.models import family_of, load_model, solved_on

RUNNER_RFA = dict(form="roger", n_lags=6, gust_lags=10, k_corner=0.3)
"""Rational approximation of the state-space methods: Roger's form with 6 optimised lags
on the motion and control columns and 10 of their own on the gust columns, the fit points
weighted by 1/(1 + (k/0.3)^2). Long gusts need the gust columns right at small k, short
ones up to the top of the table, hence their extra lags. On the built-in GTA this keeps
every method within about 1 % of the frequency domain for gradients of 4.7-107 m at
70-150 m/s (docs/state-space.md, ``benchmarks/compare_methods.py``)."""


def solved_model(model_ref: str, family: str | None = None) -> Model:
    """Return the model a case is solved on: the loaded one, or its mode family.

    The family is :func:`gustloads.runner.models.family_of` (``family`` from its ``meta``):
    the object the job solved on it has.
    """
    model = load_model(model_ref)
    return model if family is None else family_of(model, family)


@functools.lru_cache(maxsize=8)
def _rfa_cached(model_ref: str, mach: float, tol: float, method: str, overrides: tuple = (),
                family: str | None = None):
    """One rational approximation per model, Mach and method, reused by every flight condition.

    ``method``: "state-space" (zone gust columns with a w_G' term), "hybrid" (no gust
    columns: the gust forcing is exact) or "lyapunov" (no w_G' term, so that a Dryden
    input, whose rate has a white-noise part, gives finite variances). ``family``: the
    mode family the case is solved on (a model of two halves), None for the whole model.
    """
    from gustloads.rfa import RfaSettings, fit_model

    model = solved_model(model_ref, family)
    aero = model.aero_for_mach(mach, tol)
    base = {**RUNNER_RFA, **dict(overrides)}
    if method == "hybrid":
        return fit_model(model, mach, RfaSettings(**base), gust_columns=False,
                         mach_tolerance=tol)
    # aerodynamic zones (seed Eqs. 33-35) keep the gust columns free of spirals
    zones = "model" if aero.has_boxes and len(set(aero.zone.tolist())) > 1 else None
    settings = RfaSettings(**base, gust_rate_term=method != "lyapunov", zones=zones)
    return fit_model(model, mach, settings, mach_tolerance=tol)


def solving_modules(cases) -> tuple[str, ...]:
    """Return the modules solving ``cases`` imports that the runner's own import has not.

    The state-space, hybrid and Lyapunov methods need :mod:`gustloads.statespace` (with
    the rational fit and the modal evaluation, about 0.01 s of CPU to import); the
    frequency domain's discrete peaks need ``numpy.polynomial`` (its band-limited
    refinement's weights, :mod:`gustloads.stats`). The frequency domain's solver itself
    comes with the runner (:mod:`gustloads.runner.solve_job`).

    Parameters
    ----------
    cases : iterable of Case

    Returns
    -------
    tuple of str
        Module names, in import order; () when the runner's import has them all.
    """
    state_space = polynomial = False
    for c in cases:
        if c.gust.kind == "continuous":
            state_space = state_space or c.solver.continuous == "lyapunov"
        elif c.solver.method == "frequency-domain":
            polynomial = True
        else:
            state_space = True
        if state_space and polynomial:
            break
    return (("numpy.polynomial",) if polynomial else ()) + \
        (("gustloads.statespace",) if state_space else ())


def prepare_solving(cases) -> None:
    """Import the modules solving ``cases`` needs, and load the libraries they first use.

    The modules of :func:`solving_modules`; for a closed loop solved by the state-space
    or hybrid method, also the LAPACK wrappers of its block-diagonal form
    (:func:`gustloads.modal.load_lapack`, some 5 ms of CPU that the first closed-loop
    batch of a process paid): what the frequency domain's solver has from the runner's
    import, each method then has before its first case.

    Parameters
    ----------
    cases : iterable of Case
    """
    cases = list(cases)
    for name in solving_modules(cases):
        importlib.import_module(name)
    if any(c.gust.kind == "discrete" and c.solver.method != "frequency-domain"
           and c.control != OPEN_LOOP for c in cases):
        from gustloads.modal import load_lapack

        load_lapack()


def rational_fit(case: Case, method: str | None = None, family: str | None = None):
    """Return the rational approximation the runner uses for ``case`` (cached per model and Mach).

    Parameters
    ----------
    case : Case
    method : {"state-space", "hybrid", "lyapunov"}, optional
        Default: the case's ``solver.method`` for a discrete gust, ``"lyapunov"`` for a
        continuous one, ``"state-space"`` when the case is solved in the frequency domain.
    family : str, optional
        The mode family the case is solved on (``meta['family']`` of its model).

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
    return _rfa_cached(case.model, case.flight.aero_set_mach, case.solver.mach_tolerance, method,
                       case.solver.rfa, family)


def fit_warnings(rfa) -> tuple[str, ...]:
    """Return the warnings a rational fit carries into its cases (none for a sound fit).

    A minimum-state fit that stopped at its iteration limit, or whose exact-fit
    constraints (k = 0 and the rigid-body rows) hold only beyond
    :data:`gustloads.rfa.CONSTRAINT_TOL`, is used, but never silently.
    """
    from gustloads.rfa import CONSTRAINT_TOL

    out = []
    if not rfa.converged:
        out.append(f"rational fit ({rfa.form}) not converged after {rfa.n_iterations} "
                   f"iterations; used with its error {rfa.error:.2e}")
    if rfa.constraint_residual > CONSTRAINT_TOL:
        out.append(f"rational fit ({rfa.form}): exact-fit constraints met only to "
                   f"{rfa.constraint_residual:.1e} (relative; expected <= {CONSTRAINT_TOL:g})")
    return tuple(out)


def state_space_discrete(model: Model, case: Case, gusts, law, keep_time: bool,
                         closed_loop=None):
    """Peaks by the state-space (seed Eqs. 14-22) or hybrid (Eq. 40) method.

    ``closed_loop``: ``gustloads.control.assemble(model, law)`` when the caller has it (the
    job's closed loop, which the state-space method then does not assemble again).
    Returns the DiscreteRun and the warnings to record.
    """
    from gustloads import statespace

    tol = case.solver.mach_tolerance
    rfa = _rfa_cached(case.model, case.flight.aero_set_mach, tol, case.solver.method,
                      case.solver.rfa, model.meta.get("family"))
    if case.solver.method == "hybrid":
        run = statespace.hybrid_discrete(model, case.flight, gusts, case.solver, law, rfa=rfa,
                                         keep_time=keep_time, mach_tolerance=tol)
    else:
        run = statespace.state_space_discrete(model, case.flight, gusts, case.solver, law,
                                              rfa=rfa, keep_time=keep_time,
                                              mach_tolerance=tol, closed_loop=closed_loop)
    label = f"method {case.solver.method}: rational fit error {run.rfa.error:.2e}"
    return run, (label,) + fit_warnings(run.rfa) + tuple(run.warnings)


def lyapunov_stats(model: Model, case: Case, gusts, law):
    """rms, A-bar and N0 by the Lyapunov equation (seed Eqs. 44-46)."""
    from gustloads import statespace

    tol = case.solver.mach_tolerance
    rfa = _rfa_cached(case.model, case.flight.aero_set_mach, tol, "lyapunov", case.solver.rfa,
                      model.meta.get("family"))
    run = statespace.lyapunov_continuous(model, case.flight, gusts, case.solver, law, rfa=rfa,
                                         mach_tolerance=tol)
    return run.stats, (f"continuous lyapunov: rational fit error {run.rfa.error:.2e}",
                       ) + fit_warnings(run.rfa) + tuple(run.warnings)


def lyapunov_band(model: Model, case: Case) -> int:
    """Return the PSD grid's count of frequencies beyond the table, without solving.

    The Lyapunov equation covers all frequencies; ``extrapolation: error``
    refuses such a grid as for the PSD.
    """
    from gustloads.aero import interpolation_weights
    from gustloads.solver import psd_grid_omega

    s = case.solver
    aero = model.aero_for_mach(case.flight.aero_set_mach, s.mach_tolerance)
    omega = psd_grid_omega(model, case.flight, s, s.mach_tolerance)
    k = omega * model.reference_length / case.flight.tas_mps
    return interpolation_weights(aero.k, k, s.interpolation, s.extrapolation).n_extrapolated


def case_state_space(case: Case, control_laws=None, *, zone_inputs: bool = False):
    """Return the state-space model (seed Eqs. 16-22) of one case, as ``model export-ss`` writes it.

    Parameters
    ----------
    case : Case
    control_laws : mapping, optional
        Control laws by name (needed unless the case is open loop).
    zone_inputs : bool
        Keep one {w_G, w_G'} input pair per aerodynamic zone; otherwise several
        zones are joined by Pade delay filters up to the top of the aero table.

    Returns
    -------
    ss : gustloads.statespace.StateSpaceModel
    rfa : gustloads.rfa.RationalApproximation
        The rational fit it is built on (:func:`rational_fit`, method "state-space").
    """
    from gustloads import statespace

    if case.gust.angle_deg != 0.0:
        from gustloads.errors import SolveError

        raise SolveError(f"case {case.id}: lateral and angled gusts have no state-space model "
                         f"(the rational fit holds the vertical gust column alone; "
                         f"docs/state-space.md)")
    law = None if case.control == OPEN_LOOP else (control_laws or {})[case.control]
    model = solved_on(load_model(case.model), law, [case.gust.angle_deg])  # as run_job
    rfa = rational_fit(case, "state-space", model.meta.get("family"))
    ss = statespace.build_system(model, case.flight, rfa, law)
    if not zone_inputs and len(ss.gust_x0) > 1:
        aero = model.aero_for_mach(case.flight.aero_set_mach, case.solver.mach_tolerance)
        w_top = aero.k[-1] * case.flight.tas_mps / model.reference_length
        ss = statespace.with_delay_filters(ss, None, "pade", omega_max=w_top)
    return ss, rfa
