"""Rational function approximation of the aerodynamic forces (seed Eq. 14)."""

import dataclasses
import math

import numpy as np
import pytest
from synthetic_models import two_surface

from gustloads.builtin.typical_section import TypicalSectionParams, make_model
from gustloads.errors import ModelError
from gustloads.model import AeroSet, Model
from gustloads.rfa import (
    RationalApproximation,
    RfaSettings,
    fit_model,
    fit_tables,
    model_tables,
    resolve_zones,
)

MIN_STATE_4_LAG_TOL = 1e-3
"""Acceptance: weighted relative error (module docstring of gustloads.rfa) over k <= 2."""
EXACT_TOL = 1e-10
"""Relative residual of an exactly fitted point."""
ERROR_RECOMPUTE_TOL = 1e-10
ZONE_SUM_TOL = 1e-12
FINE_K = np.linspace(0.0, 4.0, 401)
"""The typical section sampled every 0.01 in k (exact Theodorsen/Sears)."""


@pytest.fixture(scope="module")
def section():
    return make_model(TypicalSectionParams(), k=FINE_K)


@pytest.fixture(scope="module")
def ms4(section):
    return fit_model(section, settings=RfaSettings(form="minimum-state", n_lags=4, k_max=2.0))


def test_minimum_state_4_lags_fits_typical_section_below_1e3(ms4):
    r = ms4
    assert r.form == "minimum-state" and r.n_lags == 4
    assert r.k[-1] == pytest.approx(2.0)
    assert r.error < MIN_STATE_4_LAG_TOL, r.summary()
    assert r.converged


def test_error_definition_is_the_weighted_relative_frobenius_norm(section, ms4):
    r = ms4
    zones = resolve_zones(section, section.aero[0], RfaSettings())
    k, Q, _ = model_tables(section, section.aero[0], zones)
    sel = k <= 2.0 + 1e-12
    k, Q = k[sel], Q[sel]
    e = np.abs(r.evaluate(k) - Q)
    W = 1.0 / np.max(np.abs(Q), axis=0)  # no zero terms in the typical section
    t = np.zeros(k.size)  # trapezoid weights in k
    t[:-1] += np.diff(k) / 2
    t[1:] += np.diff(k) / 2
    num = np.einsum("k,krc->", t, (e * W) ** 2)
    den = np.einsum("k,krc->", t, (np.abs(Q) * W) ** 2)
    assert math.sqrt(num / den) == pytest.approx(r.error, rel=ERROR_RECOMPUTE_TOL)
    np.testing.assert_allclose(r.term_max_error, W * e.max(axis=0), rtol=ERROR_RECOMPUTE_TOL)
    assert r.max_error == pytest.approx(r.term_max_error.max())


def test_exact_at_zero_and_at_extra_points(section):
    r = fit_model(section, settings=RfaSettings(n_lags=4, k_max=2.0, exact_k=(0.5, 1.0)))
    zones = resolve_zones(section, section.aero[0], RfaSettings())
    k, Q, Qy = model_tables(section, section.aero[0], zones)
    for kk in (0.0, 0.5, 1.0):
        j = int(np.argmin(np.abs(k - kk)))
        ref = Q[j].real if kk == 0 else Q[j]
        scale = np.max(np.abs(Q[j]))
        assert np.max(np.abs(r.evaluate([k[j]])[0] - ref)) < EXACT_TOL * scale
        assert np.max(np.abs(r.evaluate_outputs([k[j]])[0] - (Qy[j].real if kk == 0 else Qy[j]))
                      ) < EXACT_TOL * np.max(np.abs(Qy[j]))
    assert r.exact_k == (0.0, 0.5, 1.0)
    assert r.constraint_residual < 1e-8


def test_gust_columns_have_no_second_derivative_term(section):
    r = fit_model(section, settings=RfaSettings(n_lags=4))
    assert np.all(r.A2[:, r.gust] == 0) and np.all(r.Ay2[:, r.gust] == 0)
    assert np.any(r.A1[:, r.gust] != 0)  # the seed's form keeps A1 on the gust columns
    r0 = fit_model(section, settings=RfaSettings(n_lags=4, gust_rate_term=False))
    assert np.all(r0.A1[:, r0.gust] == 0) and np.all(r0.A2[:, r0.gust] == 0)


def test_roger_form_has_one_state_per_lag_and_column(section):
    lags = (0.05, 0.2, 0.6, 1.5)
    r = fit_model(section, settings=RfaSettings(form="roger", lags=lags, k_max=2.0,
                                                optimize_lags=False))
    m = r.n_columns
    assert r.n_lags == len(lags) * m
    np.testing.assert_array_equal(np.unique(-r.R), np.array(lags))
    # term by term: each state feeds one column with E = 1
    assert set(np.unique(r.E)) == {0.0, 1.0} and np.all(r.E.sum(axis=1) == 1)
    # the minimum-state form with the same lags is at least as good per state count
    ms = fit_model(section, settings=RfaSettings(lags=lags, k_max=2.0, optimize_lags=False))
    assert ms.n_lags == len(lags)
    assert ms.error < 1.5 * r.error


def test_optimised_lags_beat_the_automatic_spread(section):
    fixed = fit_model(section, settings=RfaSettings(n_lags=4, k_max=2.0, optimize_lags=False))
    opt = fit_model(section, settings=RfaSettings(n_lags=4, k_max=2.0))
    assert opt.error < 0.5 * fixed.error


def test_evaluate_shapes_and_conjugate_symmetry(ms4):
    Q = ms4.evaluate([0.1, 0.7, 3.0])
    assert Q.shape == (3, ms4.n_modes, ms4.n_columns)
    assert ms4.evaluate_outputs([0.3]).shape == (1, 3, ms4.n_columns)
    np.testing.assert_allclose(ms4.evaluate([-0.7])[0], np.conj(ms4.evaluate([0.7])[0]))


def test_result_is_frozen_and_read_only(ms4):
    assert isinstance(ms4, RationalApproximation)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ms4.error = 0.0
    with pytest.raises(ValueError):
        ms4.A0[0, 0] = 1.0


def test_zone_columns_add_up_to_the_single_zone_column():
    m = two_surface()
    a = m.aero[0]
    zones = resolve_zones(m, a, RfaSettings(zones="model"))
    assert [z.x0 for z in zones] == [0.0, 3.0]  # most forward box of each zone
    k, Q, Qy = model_tables(m, a, zones)
    one = resolve_zones(m, a, RfaSettings(x0=-2.0))
    _, Q1, Qy1 = model_tables(m, a, one)
    # zone i is referenced to x0_i: shifting back to x0 = -2 m sums to the one-zone column
    ph = np.exp(-1j * np.outer(k, [0.0 - (-2.0), 3.0 - (-2.0)]))
    total = np.einsum("kri,ki->kr", Q[:, :, -2:], ph)
    np.testing.assert_allclose(total, Q1[:, :, -1], atol=ZONE_SUM_TOL * np.abs(Q1).max())
    total_y = np.einsum("kri,ki->kr", Qy[:, :, -2:], ph)
    np.testing.assert_allclose(total_y, Qy1[:, :, -1], atol=ZONE_SUM_TOL * np.abs(Qy1).max())


def test_consecutive_zone_boxes_are_read_as_views_with_the_same_columns(monkeypatch):
    """A zone of consecutive boxes is read through a slice (no copy of the per-box tables);
    its gust columns are those of the masked copy bit for bit, and a zone whose boxes are
    not consecutive keeps the mask."""
    import gustloads.rfa as rfa

    m = two_surface()
    a = dataclasses.replace(m.aero[0], zone=np.array([0, 1, 0]), n_z=np.ones(3),
                            x_j=np.append(m.aero[0].x_j, 1.0),
                            Q_hj=np.concatenate([m.aero[0].Q_hj, m.aero[0].Q_hj[:, :, :1]], axis=2),
                            Q_yj=np.concatenate([m.aero[0].Q_yj, m.aero[0].Q_yj[:, :, :1]], axis=2))
    m = dataclasses.replace(m, aero=(a,))
    assert rfa._boxes(a.zone, (1,)) == slice(1, 2)
    assert rfa._boxes(a.zone, ()) == slice(None)
    assert np.array_equal(rfa._boxes(a.zone, (0,)), [True, False, True])
    zones = resolve_zones(m, a, RfaSettings(zones=((1,), (0,), (0, 1))))
    k, Q, Qy = model_tables(m, a, zones)
    monkeypatch.setattr(rfa, "_boxes", lambda zone, ids: np.isin(zone, ids) if ids else
                        np.ones(zone.size, bool))
    _, Qm, Qym = model_tables(m, a, zones)
    assert Q.tobytes() == Qm.tobytes() and Qy.tobytes() == Qym.tobytes()


def test_far_reference_point_spirals_and_zones_fix_it():
    m = two_surface()
    one = fit_model(m, settings=RfaSettings(form="roger", n_lags=4))
    two = fit_model(m, settings=RfaSettings(form="roger", n_lags=4, zones="model"))
    assert one.n_zones == 1 and two.n_zones == 2
    assert one.error > 0.1  # exp(-3ik) on the tail box: a spiral no rational function follows
    assert two.error < 0.01
    assert two.term_max_error[:, two.gust].max() < 0.1 * one.term_max_error[:, one.gust].max()


def test_explicit_zone_groups_and_reference_points():
    m = two_surface()
    r = fit_model(m, settings=RfaSettings(n_lags=4, zones=((0,), (1,)), zone_x0=(0.5, 2.5)))
    assert r.zone_x0 == (0.5, 2.5) and r.zone_ids == ((0,), (1,))
    with pytest.raises(ModelError, match="has no boxes"):
        fit_model(m, settings=RfaSettings(zones=((0,), (7,))))
    with pytest.raises(ModelError, match="2 zone reference points for 1 zones|zone reference"):
        fit_model(m, settings=RfaSettings(zones=((0, 1),), zone_x0=(0.0, 1.0)))


def test_ready_gust_column_refuses_zones():
    k = np.linspace(0, 2, 21)
    st = make_model().structure
    a = AeroSet("M0", 0.0, k, np.zeros((21, 2, 2), complex), Q_hG=np.ones((21, 2), complex),
                x0_G=0.0)
    from gustloads.model import Outputs

    out = Outputs(("x",), ("m",), np.ones((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)))
    m = Model("ready", 1.0, st, (a,), out)
    with pytest.raises(ModelError, match="per-box data"):
        fit_model(m, settings=RfaSettings(zones="model"))
    r = fit_model(m, settings=RfaSettings(n_lags=2, x0=0.0))
    assert r.n_zones == 1 and r.error < 1e-8  # a constant column is fitted exactly


def test_bad_tables_are_refused():
    k = np.linspace(0.1, 1.0, 5)
    with pytest.raises(ModelError, match="start at k = 0"):
        fit_tables(k, np.zeros((5, 1, 2), complex), n_gust=1)
    k = np.linspace(0.0, 1.0, 5)
    with pytest.raises(ModelError, match="not a tabulated"):
        fit_tables(k, np.ones((5, 1, 2), complex), n_gust=1,
                   settings=RfaSettings(exact_k=(0.33,)))
    with pytest.raises(ValueError, match="lags must be"):
        RfaSettings(lags=(-1.0,))
    with pytest.raises(ValueError, match="form"):
        RfaSettings(form="pade")


def test_roger_gust_columns_have_their_own_lags():
    m = two_surface()
    r = fit_model(m, settings=RfaSettings(form="roger", n_lags=3, gust_lags=5, zones="model"))
    n_motion = r.n_modes + r.n_controls
    assert r.n_lags == 3 * n_motion + 5 * r.n_zones
    motion = np.flatnonzero(r.E[:, :n_motion].any(axis=1))
    gust = np.flatnonzero(r.E[:, r.gust].any(axis=1))
    assert motion.size == 3 * n_motion and gust.size == 5 * r.n_zones
    assert np.intersect1d(motion, gust).size == 0  # no state serves both kinds of column
    assert np.unique(r.R[motion]).size == 3 and np.unique(r.R[gust]).size == 5
    # the assembled D, R, E form reproduces the fit at the tabulated points (error definition)
    k, Q, _ = model_tables(m, m.aero[0], resolve_zones(m, m.aero[0], RfaSettings(zones="model")))
    rel = np.abs(r.evaluate(k) - Q).max() / np.abs(Q).max()
    assert rel < 5 * r.max_error
    shared = fit_model(m, settings=RfaSettings(form="roger", n_lags=3, zones="model"))
    assert shared.n_lags == 3 * (n_motion + shared.n_zones)


def test_k_corner_moves_the_fit_to_small_k(section):
    """1/(1 + (k/k_c)^2) weights: smaller errors below k_c, at the price of the top."""
    uniform = fit_model(section, settings=RfaSettings(form="roger", n_lags=1))
    low = fit_model(section, settings=RfaSettings(form="roger", n_lags=1, k_corner=0.2))
    k, Q, _ = model_tables(section, section.aero[0], resolve_zones(section, section.aero[0],
                                                                   RfaSettings()))

    def err(r, sel):  # worst term error relative to the term's peak
        return (np.abs(r.evaluate(k[sel]) - Q[sel]).max(axis=0)
                / np.maximum(np.abs(Q).max(axis=0), 1e-12)).max()

    small, top = k <= 0.3, k >= 2.0
    assert err(low, small) < 0.7 * err(uniform, small)  # measured 0.071 vs 0.124
    assert err(low, top) > 2 * err(uniform, top)  # 0.21 vs 0.056


@pytest.mark.parametrize("bad", [dict(k_corner=0.0), dict(k_corner=float("inf")),
                                 dict(gust_lags=0)])
def test_bad_weighting_settings_are_refused(bad):
    with pytest.raises(ValueError):
        RfaSettings(**bad)


NM_ROSENBROCK_TOL = 1e-3
"""|x - (1, 1)| of the Nelder-Mead minimum of the Rosenbrock function with xatol 1e-6."""


def test_nelder_mead_finds_the_rosenbrock_minimum_and_respects_inf():
    """The lag optimiser's simplex method (numpy only): the classic curved valley from the
    classic start, and a start next to an infeasible region (f = inf, as for lags outside
    their bounds) that it must not enter; and it stops at its evaluation budget."""
    from gustloads.rfa import _nelder_mead

    def rosen(x):
        return 100.0 * (x[1] - x[0] ** 2) ** 2 + (1.0 - x[0]) ** 2

    x, fx = _nelder_mead(rosen, [-1.2, 1.0], max_eval=4000, xatol=1e-6, fatol=1e-12)
    assert np.max(np.abs(x - 1.0)) < NM_ROSENBROCK_TOL and fx < 1e-8

    seen = []

    def walled(x):  # the minimum (1, 1) lies beyond the wall x0 <= 0.5
        seen.append(np.array(x))
        return np.inf if x[0] > 0.5 else rosen(x)

    x, fx = _nelder_mead(walled, [-1.2, 1.0], max_eval=4000, xatol=1e-6, fatol=1e-12)
    assert x[0] <= 0.5 and np.isfinite(fx)
    assert fx <= min(rosen(p) for p in seen if p[0] <= 0.5)
    n = [0]

    def counted(x):
        n[0] += 1
        return rosen(x)

    _nelder_mead(counted, [-1.2, 1.0], max_eval=25, xatol=0.0, fatol=0.0)
    assert n[0] <= 25


OBJECTIVE_TOL = 1e-9
"""Relative difference of the lag optimisation's objective (variable projection) from the
error of the assembled Roger fit (measured <= 5e-11 at random lags)."""


def _lag_problems(monkeypatch, fit):
    """The problems the lag optimisation is given in ``fit()`` (the lags left as they start)."""
    import gustloads.rfa as rfa

    seen = []

    def capture(prob, beta0, kmax):
        seen.append((prob, np.sort(np.asarray(beta0, float))))
        return np.sort(np.asarray(beta0, float))

    monkeypatch.setattr(rfa, "_optimize_lags", capture)
    fit()
    return seen


@pytest.mark.parametrize("case", ["typical-section, exact point",
                                  pytest.param("GTA, rigid-body slopes",
                                               marks=pytest.mark.slow)])  # (14 s: the tables)
def test_lag_objective_is_the_roger_fit_error(case, monkeypatch):
    """The objective the lags are optimised on, solved once per trial with its fixed parts
    set up once, is the weighted error of the Roger fit assembled term by term: at random
    lags, with an exact-fit point (constraint rows) and with the rigid-body slope
    constraints of a free-flying model (column groups)."""
    from gustloads.rfa import _roger_objective, _RogerObjective

    if case.startswith("typical"):
        model = make_model(TypicalSectionParams(), k=FINE_K)
        probs = _lag_problems(monkeypatch, lambda: fit_model(
            model, settings=RfaSettings(n_lags=4, exact_k=(0.0, 1.0))))
        assert probs[0][0].kf.size == 1
    else:
        from gustloads.directions import family_model
        from gustloads.runner.models import load_model

        model = family_model(load_model("builtin:gta"), ["vertical"])
        probs = _lag_problems(monkeypatch, lambda: fit_model(
            model, 0.3, RfaSettings(n_lags=4, gust_lags=4, zones="model"),
            mach_tolerance=0.01))
        assert any(p.slope for p, _ in probs)
    rng = np.random.default_rng(11)
    for prob, beta in probs:
        obj = _RogerObjective(prob)
        for _ in range(10):
            b = beta * np.exp(rng.normal(size=beta.size) * 0.3)
            ref = _roger_objective(prob, b)
            assert abs(obj(b) - ref) <= OBJECTIVE_TOL * ref


def test_nelder_mead_given_f0_takes_the_same_path_without_evaluating_x0():
    """A start value given (the lag search has it from its own test of the start) is not
    evaluated again: the other evaluations, their points and the result are those of the
    search that evaluates it itself, and max_eval still counts it."""
    from gustloads.rfa import _nelder_mead

    def rosen(x):
        return float(100.0 * (x[1] - x[0] ** 2) ** 2 + (1 - x[0]) ** 2)

    for max_eval in (1, 2, 40, 4000):
        runs = []
        for given in (False, True):
            seen = []

            def f(x, seen=seen):
                seen.append(np.array(x))
                return rosen(x)

            x0 = np.array([-1.2, 1.0])
            x, fx = _nelder_mead(f, x0, max_eval=max_eval, xatol=1e-6, fatol=1e-12,
                                 **({"f0": rosen(x0)} if given else {}))
            runs.append((x, fx, seen))
        (x, fx, seen), (xg, fxg, seen_g) = runs
        assert np.array_equal(seen[0], [-1.2, 1.0])
        assert len(seen_g) == len(seen) - 1 <= max_eval - 1
        assert all(np.array_equal(a, b) for a, b in zip(seen[1:], seen_g))
        np.testing.assert_array_equal(xg, x)
        assert fxg == fx


def test_lag_search_evaluates_its_start_once(monkeypatch):
    """The lag search's start is evaluated once (it was twice: by the search's own test
    of the start, then as the simplex's first vertex)."""
    import gustloads.rfa as rfa

    model = make_model(TypicalSectionParams(), k=FINE_K)
    trials = []
    call = rfa._RogerObjective.__call__

    def counted(self, beta, **kw):
        trials.append(np.array(beta))
        return call(self, beta, **kw)

    monkeypatch.setattr(rfa._RogerObjective, "__call__", counted)
    fit_model(model, settings=RfaSettings(n_lags=4))
    assert len(trials) > 10
    assert not np.array_equal(trials[0], trials[1])
    assert sum(np.array_equal(t, trials[0]) for t in trials) == 1


def test_nelder_mead_takes_scipys_path(monkeypatch):
    """The numpy simplex method replaced scipy.optimize's Nelder-Mead in the lag
    optimisation without changing the fitted lags: on the Roger objective of the typical
    section (with its infeasible region: lags too close or out of bounds) both return the
    same point, bit for bit."""
    import scipy.optimize

    import gustloads.rfa as rfa

    model = make_model(TypicalSectionParams(), k=FINE_K)
    seen = []
    real = rfa._optimize_lags

    def capture(prob, beta0, kmax):
        seen.append((prob, beta0, kmax))
        return real(prob, beta0, kmax)

    monkeypatch.setattr(rfa, "_optimize_lags", capture)
    fit_model(model, settings=RfaSettings(n_lags=4))
    prob, beta0, kmax = seen[0]
    lo, hi = np.log(rfa.LAG_BOUNDS[0] * kmax), np.log(rfa.LAG_BOUNDS[1] * kmax)
    objective = rfa._RogerObjective(prob)

    def f(logb):
        if np.any(logb < lo) or np.any(logb > hi):
            return np.inf
        bs = np.sort(np.exp(logb))
        if np.any(bs[1:] < rfa.LAG_MIN_RATIO * bs[:-1]):
            return np.inf
        return objective(np.exp(logb))

    x0 = np.clip(np.log(np.asarray(beta0, float)), lo, hi)
    n = rfa.OPTIMIZE_MAX_EVAL * x0.size
    ours, _ = rfa._nelder_mead(f, x0, max_eval=n, xatol=1e-3, fatol=1e-6 * f(x0))
    theirs = scipy.optimize.minimize(f, x0, method="Nelder-Mead",
                                     options=dict(maxiter=n, maxfev=n, xatol=1e-3,
                                                  fatol=1e-6 * f(x0))).x
    np.testing.assert_array_equal(ours, theirs)


ONE_ROW_TOL = 1e-12
"""Difference of the one-constraint-row null space (Householder) from the SVD's: the fit of
the particular solution and the projector, relative to their size (rounding, measured
<= 2e-15)."""


def test_one_constraint_row_takes_the_svds_null_space():
    """A single constraint row (the rigid-body slope of the lag optimisation) is eliminated
    by a Householder reflector instead of an SVD: the same particular fit K and the same
    range on the null space (its projector), whatever the sign of the row's first entry,
    as the SVD path gives for the same row with a zero row under it (rank 1 there too)."""
    from gustloads.rfa import _constrained_basis

    rng = np.random.default_rng(5)
    for sign in (1.0, -1.0):
        Ms = rng.normal(size=(34, 9))
        c = rng.normal(size=9)
        c[0] = sign * abs(c[0])
        K1, U1 = _constrained_basis(Ms, c[None, :])
        K2, U2 = _constrained_basis(Ms, np.vstack([c, np.zeros(9)]))
        assert U1.shape == U2.shape == (34, 8)
        np.testing.assert_allclose(K1[:, 0], K2[:, 0], rtol=0,
                                   atol=ONE_ROW_TOL * np.max(np.abs(K2)))
        np.testing.assert_allclose(U1 @ U1.T, U2 @ U2.T, rtol=0, atol=ONE_ROW_TOL)
        # the null space is c's: Ms x with c . x = 0 stays in the range
        x = rng.normal(size=9)
        x -= c * (c @ x) / (c @ c)
        y = Ms @ x
        assert np.linalg.norm(y - U1 @ (U1.T @ y)) <= ONE_ROW_TOL * np.linalg.norm(y)


SHARED_BASIS_TOL = 1e-11
"""Relative difference of the lag objective through one shared SVD per fixed-column set from
its groups' own bases (Householder null space of the slope row): rounding, the error being
about 1e-3 of the right-hand sides' norm (measured <= 3e-13 on the GTA state-space fit)."""


def _slope_problem(rng, nk=17, n=4, m=6):
    """A Roger fitting problem with one rigid-body slope row on column 1 (and none on the
    others: two column groups with the same fixed columns) and a gust-like column without
    A2 (a group of its own)."""
    import gustloads.rfa as rfa

    k = np.linspace(0.0, 1.6, nk)
    Q = rng.normal(size=(nk, n, m)) + 1j * rng.normal(size=(nk, n, m))
    Q[0] = Q[0].real
    a2_free = np.ones(m, bool)
    a2_free[-1] = False
    return rfa._Problem(k=k, t=rfa._trapezoid(k, 0.3), Q=Q, Qy=None,
                        W=rfa._weights(Q, 1), Wy=None, a2_free=a2_free,
                        a1_free=np.ones(m, bool), kf=np.zeros(0),
                        Qf=np.zeros((0, n, m), complex), Qyf=None, n_force=n,
                        slope=((1, rng.normal(size=n)),))


def test_lag_objective_shares_one_svd_between_groups():
    """The lag objective serves the unconstrained group and the one-slope-row group of the
    same fixed columns from one SVD (the slope group's range is the shared one less one
    direction): the same number as each group by its own basis, at random lags; a group
    without A2 keeps its own basis; and where the rank rules could differ (coincident lags,
    so a rank-deficient basis, or a slope row that dwarfs its columns) the shared path
    declines and the objective is the groups' own, bit for bit."""
    import gustloads.rfa as rfa

    rng = np.random.default_rng(19)
    obj = rfa._RogerObjective(_slope_problem(rng))
    assert [len(sb["members"]) for sb in obj._shared] == [2, 1]
    assert [len(sb["slopes"]) for sb in obj._shared] == [1, 0]
    beta0 = np.geomspace(0.02, 1.0, 5)
    for _ in range(20):
        b = beta0 * np.exp(rng.normal(size=beta0.size) * 0.3)
        ref = obj(b, shared=False)
        assert abs(obj(b) - ref) <= SHARED_BASIS_TOL * ref
    declined = []
    real = rfa._shared_error

    def spy(*args):
        declined.append(real(*args) is None)
        return real(*args)

    for b in (np.array([0.1, 0.1, 0.5, 1.0, 1.5]), np.array([1e-13, 0.1, 0.5, 1.0, 1.5])):
        declined.clear()
        try:
            rfa._shared_error = spy
            J = obj(b)
        finally:
            rfa._shared_error = real
        assert declined[0]
        assert J == obj(b, shared=False)


def test_lag_objective_without_numpys_lapack_gufuncs(monkeypatch):
    """Where numpy's LAPACK gufuncs are not at hand, the shared bases' QR and inverse come
    from numpy.linalg.qr and numpy.linalg.inv: the same objective to rounding."""
    import gustloads.rfa as rfa

    rng = np.random.default_rng(23)
    obj = rfa._RogerObjective(_slope_problem(rng))
    b = np.geomspace(0.02, 1.0, 5)
    fast = obj(b)
    monkeypatch.setattr(rfa, "_QR_RAW", None)
    monkeypatch.setattr(rfa, "_INV", None)
    assert abs(obj(b) - fast) <= SHARED_BASIS_TOL * fast
    assert abs(obj(b) - obj(b, shared=False)) <= SHARED_BASIS_TOL * fast


def _nelder_mead_numpy(f, x0, *, max_eval, xatol, fatol):
    """The lag search's simplex method as it was with its values in a numpy array (dbc1362):
    the reference of the Python-float one."""
    from gustloads.rfa import (
        NM_CONTRACT,
        NM_EXPAND,
        NM_REFLECT,
        NM_SHRINK,
        NM_START_STEP,
        NM_START_ZERO,
    )

    x0 = np.asarray(x0, float)
    n = x0.size
    sim = np.empty((n + 1, n))
    sim[0] = x0
    for i in range(n):
        y = x0.copy()
        y[i] = (1 + NM_START_STEP) * y[i] if y[i] != 0 else NM_START_ZERO
        sim[i + 1] = y
    calls = [0]

    def fc(x):
        calls[0] += 1
        return f(x.copy())

    fsim = np.full(n + 1, np.inf)
    for i in range(n + 1):
        if calls[0] >= max_eval:
            break
        fsim[i] = fc(sim[i])
    order = np.argsort(fsim)
    sim, fsim = sim[order], fsim[order]
    iterations = 1
    while calls[0] < max_eval and iterations < max_eval:
        if (np.abs(fsim[0] - fsim[1:]).max() <= fatol
                and np.abs(sim[1:] - sim[0]).max() <= xatol):
            break
        centre = np.add.reduce(sim[:-1], 0) / n
        worst = sim[-1]
        xr = (1 + NM_REFLECT) * centre - NM_REFLECT * worst
        fr = fc(xr)
        shrink = False
        if fr < fsim[0]:
            xe = (1 + NM_REFLECT * NM_EXPAND) * centre - NM_REFLECT * NM_EXPAND * worst
            fe = fc(xe) if calls[0] < max_eval else np.inf
            sim[-1], fsim[-1] = (xe, fe) if fe < fr else (xr, fr)
        elif fr < fsim[-2]:
            sim[-1], fsim[-1] = xr, fr
        elif calls[0] >= max_eval:
            pass
        elif fr < fsim[-1]:
            xc = (1 + NM_CONTRACT * NM_REFLECT) * centre - NM_CONTRACT * NM_REFLECT * worst
            fcv = fc(xc)
            if fcv <= fr:
                sim[-1], fsim[-1] = xc, fcv
            else:
                shrink = True
        else:
            xcc = (1 - NM_CONTRACT) * centre + NM_CONTRACT * worst
            fcc = fc(xcc)
            if fcc < fsim[-1]:
                sim[-1], fsim[-1] = xcc, fcc
            else:
                shrink = True
        if shrink:
            for j in range(1, n + 1):
                if calls[0] >= max_eval:
                    break
                sim[j] = sim[0] + NM_SHRINK * (sim[j] - sim[0])
                fsim[j] = fc(sim[j])
        iterations += 1
        order = np.argsort(fsim)
        sim, fsim = sim[order], fsim[order]
    return sim[0], float(np.min(fsim))


@pytest.mark.parametrize("kind", ["walled", "plateaus", "budget"])
def test_nelder_mead_keeps_the_numpy_simplex_path(kind, monkeypatch):
    """The simplex keeps its values as Python floats and re-sorts by insertion, and must
    still visit the points of the numpy-array version bit for bit: through an infeasible
    region (values inf, ties that numpy's argsort breaks its own, unstable way), on
    plateaus (exact ties among finite values) and up to its evaluation budget."""
    import gustloads.rfa as rfa
    from gustloads.rfa import _nelder_mead

    ties = []
    real = rfa._by_value

    def spy(sim, fs):
        out = real(sim, fs)
        ties.append(not out[2])
        return out

    monkeypatch.setattr(rfa, "_by_value", spy)

    def rosen(x):
        return 100.0 * (x[1] - x[0] ** 2) ** 2 + (1.0 - x[0]) ** 2 + 0.1 * float(np.sum(x[2:] ** 2))

    def f(x):
        if kind == "walled" and (x[0] > 0.5 or x[2] < -0.3):
            return np.inf
        v = rosen(x)
        return float(np.floor(v * 4.0) / 4.0) if kind == "plateaus" else v

    # (walled: two of the first simplex's vertices beyond the wall, a tie at inf)
    x0 = np.array([0.49, 1.0, -0.29, -0.4, 0.0] if kind == "walled" else
                  [-1.2, 1.0, 0.7, -0.4, 0.0])
    runs = []
    for nm in (_nelder_mead, _nelder_mead_numpy):
        seen: list = []

        def g(x, seen=seen):
            seen.append(x.tobytes())
            return f(x)

        budget = 60 if kind == "budget" else 3000
        x, fx = nm(g, x0, max_eval=budget, xatol=1e-6, fatol=1e-10)
        runs.append((x.tobytes(), fx, seen))
    assert runs[0] == runs[1]
    assert len(runs[0][2]) == 60 if kind == "budget" else len(runs[0][2]) > 100
    assert any(ties) == (kind != "budget")  # (the tie path taken where there are ties)
