"""The fast paths against the direct ones they replace (accuracy, not speed).

Gust columns by Chebyshev phase interpolation against the direct per-box
sum, the reduced n x n solve against the full first-order system (open and
closed loop, responses and determinants), the batched condition estimate
against exact condition numbers, and the batched discrete transforms
against the one-gust path.
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gustloads.aero import (
    _phase_products,
    _piece_rows,
    _piece_span,
    _pieces,
    box_gust_column,
    box_gust_columns,
    interpolate_aero,
    interpolation_weights,
    scaled_box_tables,
)
from gustloads.builtin.synthetic import synthetic_model
from gustloads.builtin.typical_section import TypicalSectionParams, make_model
from gustloads.control import Actuator, ControlLaw, StateSpace, assemble
from gustloads.deck import parse_deck
from gustloads.errors import SolveError
from gustloads.jobs import DiscreteGust, FlightCondition, SolverSettings
from gustloads.model import AeroSet, Model, Outputs, Structure
from gustloads.solver import (
    COND_LIMIT,
    _log_det,
    _outputs,
    condition_numbers,
    default_time_grid,
    discrete_batch,
    discrete_response,
    frequency_response,
    open_loop_plant,
    solve_batched,
    stability,
)

GUST_TOL = 1e-12  # relative to the column's largest entry
REDUCED_TOL = 1e-9
K_TAB = np.concatenate([[0.05, 0.1, 0.2], np.linspace(0.35, 3.0, 18)])


def _direct_gust_column(w, Q_xj, x_j, n_z, x0, L):
    """sum_j Q_xj(k) phi_jG(k) at every query, as the weights define Q_xj(k)."""
    Q = w.apply(Q_xj)  # (nq, m, nj)
    phi = -np.asarray(n_z) * np.exp(-1j * np.outer(w.k, (np.asarray(x_j) - x0) / L))
    return np.einsum("qmj,qj->qm", Q, phi)


@pytest.fixture(scope="module")
def boxes():
    rng = np.random.default_rng(11)
    nk, m, nj = K_TAB.size, 4, 60
    Q = rng.standard_normal((nk, m, nj)) + 1j * rng.standard_normal((nk, m, nj))
    return Q, np.sort(rng.uniform(-2.0, 9.0, nj)), rng.uniform(0.5, 1.0, nj)


@pytest.mark.parametrize("method", ["spline", "linear"])
@pytest.mark.parametrize("extrapolation", ["hold", "linear"])
@pytest.mark.parametrize("grid", ["uniform", "log", "sparse", "beyond"])
def test_gust_column_equals_direct_sum(boxes, method, extrapolation, grid):
    Q, x_j, n_z = boxes
    kq = {"uniform": np.linspace(0.0, 3.0, 1200),
          "log": np.concatenate([[0.0], np.geomspace(1e-4, 3.0, 900)]),
          "sparse": np.array([0.0, 0.07, 1.3]),
          # above the table (extrapolated) and within round-off of its top
          "beyond": np.concatenate([np.linspace(0.0, 3.0, 700), [3.0 * (1 + 1e-13)],
                                    np.linspace(3.01, 6.0, 300)])}[grid]
    w = interpolation_weights(K_TAB, kq, method, extrapolation)
    for x0 in (0.0, -40.0):
        got = box_gust_column(w, Q, x_j, n_z, x0, 1.7)
        ref = _direct_gust_column(w, Q, x_j, n_z, x0, 1.7)
        assert np.max(np.abs(got - ref)) <= GUST_TOL * np.max(np.abs(ref))


def test_gust_columns_share_phases_and_match_one_by_one(boxes):
    Q, x_j, n_z = boxes
    w = interpolation_weights(K_TAB, np.linspace(0.0, 3.0, 500))
    a, b = box_gust_columns(w, (Q, 2 * Q[:, :2]), x_j, n_z, 1.0, 1.0)
    np.testing.assert_allclose(a, box_gust_column(w, Q, x_j, n_z, 1.0, 1.0), rtol=0,
                               atol=1e-14 * np.abs(a).max())
    np.testing.assert_allclose(b, 2 * a[:, :2], rtol=0, atol=1e-14 * np.abs(a).max())


@pytest.mark.parametrize("method", ["spline", "linear"])
def test_weights_are_polynomials_of_the_stated_degree_on_each_piece(method):
    """The piece tables rely on it: W(k) on a piece is a polynomial of degree deg_re/deg_im."""
    kt = np.array([0.1, 0.2, 0.4, 0.7, 1.0, 1.5, 2.0])  # k[0] > 0: the parity piece too
    rng = np.random.default_rng(5)
    kq = np.sort(rng.uniform(0.0, 2.6, 400))
    w = interpolation_weights(kt, kq, method, "linear")
    pieces = _pieces(kt, kq, method, "linear")
    assert [p for p, *_ in pieces] == [-1, 0, 1, 2, 3, 4, 5, kt.size]
    for p, idx, dre, dim in pieces:
        lo, hi = _piece_span(kt, p, kq[idx])
        assert lo <= kq[idx].min() and kq[idx].max() <= hi
        # the polynomial through deg + 1 points of the piece reproduces every query
        for deg, part in ((dre, "re"), (dim, "im")):
            t = np.cos((2 * np.arange(deg + 1) + 1) * np.pi / (2 * deg + 2))
            fit = interpolation_weights(kt, 0.5 * (lo + hi) + 0.5 * (hi - lo) * t, method,
                                        "linear")
            coef = np.linalg.solve(np.vander(t, deg + 1, increasing=True), getattr(fit, part))
            tq = (kq[idx] - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
            np.testing.assert_allclose(np.vander(tq, deg + 1, increasing=True) @ coef,
                                       getattr(w, part)[idx], rtol=0, atol=1e-12)


@pytest.mark.parametrize("method", ["spline", "linear"])
def test_piece_rows_from_the_weights_at_the_nodes_equal_the_full_products(boxes, method):
    """Tables contracted with W at deg + 1 nodes of a piece, then phased, equal W @ Ub."""
    Q, x_j, n_z = boxes
    tab, rows = scaled_box_tables((Q,), n_z)
    nk, m = K_TAB.size, rows[0]
    eta = (x_j - 0.5 * (x_j.max() + x_j.min())) / 1.7
    kq = np.concatenate([[0.0, 0.01], np.linspace(0.06, 2.99, 300)])
    w = interpolation_weights(K_TAB, kq, method, "hold")
    pieces = [pc for pc in _pieces(K_TAB, kq, method, "hold") if pc[0] < K_TAB.size - 1]
    assert [p for p, *_ in pieces] == list(range(-1, K_TAB.size - 1))
    for p, idx, dre, dim in pieces:
        lo, hi = _piece_span(K_TAB, p, kq[idx])
        got = _piece_rows(w, p, lo, hi, max(dre, dim), kq[idx], tab, eta, nk, m)
        ref = (w.both[idx][:, None, :] @ _phase_products(kq[idx], eta, tab, nk, m))[:, 0]
        assert np.max(np.abs(got - ref)) <= GUST_TOL * np.max(np.abs(ref))


def test_piece_tables_do_not_depend_on_the_grid_that_made_them(boxes):
    """Columns from piece tables kept from another grid are bitwise those made afresh.

    A resumed run meets the tables in another order than an uninterrupted one: its
    numbers must not depend on it.
    """
    import gustloads.aero as aero

    Q, x_j, n_z = boxes
    scaled = scaled_box_tables((Q,), n_z)
    scaled[0].setflags(write=False)
    a = interpolation_weights(K_TAB, np.linspace(0.0, 3.0, 900), "spline", "hold")
    b = interpolation_weights(K_TAB, np.concatenate([[0.0], np.geomspace(1e-3, 4.1, 1100)]),
                              "spline", "hold")
    aero._PIECE_CACHE.clear()
    box_gust_columns(a, (Q,), x_j, n_z, 1.0, 1.7, scaled=scaled)
    kept = len(aero._PIECE_CACHE)
    after_a = box_gust_columns(b, (Q,), x_j, n_z, -3.0, 1.7, scaled=scaled)[0]
    assert kept > 0 and len(aero._PIECE_CACHE) > kept  # b has a piece above the table
    aero._PIECE_CACHE.clear()
    alone = box_gust_columns(b, (Q,), x_j, n_z, -3.0, 1.7, scaled=scaled)[0]
    assert np.array_equal(after_a, alone)
    # without kept tables, pieces of few queries take the phases at the queries instead
    fresh = box_gust_columns(b, (Q,), x_j, n_z, -3.0, 1.7)[0]
    ref = _direct_gust_column(b, Q, x_j, n_z, -3.0, 1.7)
    for got in (alone, fresh):
        assert np.max(np.abs(got - ref)) <= GUST_TOL * np.max(np.abs(ref))


def test_batched_condition_estimate_is_a_lower_bound_within_n():
    rng = np.random.default_rng(2)
    nf, n = 40, 12
    Z = rng.standard_normal((nf, n, n)) + 1j * rng.standard_normal((nf, n, n))
    # a few nearly singular members, then badly scaled rows and columns (mixed units)
    for i, eps in ((5, 1e-9), (17, 1e-15)):
        u, s, vh = np.linalg.svd(Z[i])
        s[-1] = s[0] * eps
        Z[i] = (u * s) @ vh
    Z *= np.geomspace(1e-4, 1e4, n)[None, :, None] * np.geomspace(1e3, 1e-3, n)[None, None, :]
    rhs = rng.standard_normal((nf, n)) + 0j
    X, cond = solve_batched(Z.copy(), rhs)
    ok = np.arange(nf) != 17  # the solution of the 1e-15 member is noise either way
    np.testing.assert_allclose(X[ok], np.linalg.solve(Z[ok], rhs[ok, :, None])[..., 0],
                               rtol=1e-6)
    # exact 1-norm condition numbers of the same equilibrated matrices
    A = np.abs(Z)
    r = 1 / A.sum(axis=2)
    c = 1 / (A * r[:, :, None]).sum(axis=1)
    Zs = Z * r[:, :, None] * c[:, None, :]
    exact = np.array([np.linalg.cond(z, 1) for z in Zs])
    assert np.all(cond <= exact * (1 + 1e-6))
    assert np.all(cond >= exact / (4 * n))
    assert cond[17] > COND_LIMIT > cond[5]
    # the 2-norm condition of the equilibrated matrices, as condition_numbers gives it
    assert np.all(cond >= condition_numbers(Z) / (4 * n**2))


def test_exactly_singular_member_does_not_break_the_batch():
    rng = np.random.default_rng(4)
    Z = rng.standard_normal((6, 5, 5)) + 0j
    Z[3, :, 2] = 0.0
    rhs = np.ones((6, 5), complex)
    X, cond = solve_batched(Z.copy(), rhs)
    assert np.isinf(cond[3]) and np.all(np.isfinite(cond[[0, 1, 2, 4, 5]]))
    np.testing.assert_allclose(X[0], np.linalg.solve(Z[0], rhs[0]), rtol=1e-10)


def _sdof(m=1.0, k=4.0):
    kt = np.linspace(0.0, 10.0, 6)
    st = Structure(np.array([[m]]), np.array([[0.0]]), np.array([[k]]))
    a = AeroSet("M0", 0.0, kt, np.zeros((6, 1, 1)), Q_hG=np.full((6, 1), -1.0 + 0j), x0_G=0.0)
    out = Outputs(("x",), ("m",), np.ones((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)))
    return Model("sdof", 1.0, st, (a,), out, gust_reference_x=0.0)


def test_singular_frequency_is_named():
    # undamped, no aerodynamics: -w^2 m + k = 0 exactly at w = 2 rad/s
    fl = FlightCondition(0.0, 10.0, 1.225)
    with pytest.raises(SolveError, match=r"singular system at f = 0\.31831 Hz"):
        frequency_response(_sdof(), fl, np.array([0.5, 1.0, 2.0, 3.0]))


@pytest.fixture(scope="module")
def synth():
    return synthetic_model(n_modes=8, n_boxes=120, n_k=8, n_outputs=4)


def test_reduced_open_loop_equals_full_first_order(synth):
    m = synth
    fl = FlightCondition(0.1, 50.0, 0.3)
    omega = np.linspace(0.0, 100.0, 301)
    full = replace(open_loop_plant(m), second_order=None)  # no reduction: the 2n system
    a = frequency_response(m, fl, omega, extrapolation="hold")
    b = frequency_response(m, fl, omega, system=full, extrapolation="hold")
    np.testing.assert_allclose(a.H, b.H, rtol=0, atol=REDUCED_TOL * np.abs(b.H).max())
    assert stability(m, fl).n_unstable == stability(m, fl, full).n_unstable


class _Full:
    """A system offering only the full first-order matrices (no reduction)."""

    def __init__(self, system):
        self.system = system
        self.ns = system.ns

    def assemble_matrices(self, *args):
        return self.system.assemble_matrices(*args)

    def xi_delta(self, X):
        return self.system.xi_delta(X)


WA = 2 * np.pi * 25.0
ACT = Actuator("flap_act", ("flap",), (WA**3,), (1.0, 3 * WA, 3 * WA**2, WA**3))


@pytest.mark.parametrize("controller,sensor", [
    (StateSpace.from_tf([0.002], [0.05, 1.0]), "plunge_acc"),
    (StateSpace.from_tf([0.01, 0.0], [1.0, 0.0, 100.0**2]), "plunge_acc"),  # pole at 100i
    (StateSpace.from_tf([0.5], [0.02, 1.0]), "flap.rate"),
    # two sensors: the loop as a 2 x 2 solve and two rank-one terms (one sensor: a scalar)
    (StateSpace(A=[[-20.0]], B=[[1.0, 0.5]], C=[[0.002]], D=[[0.0, 0.001]]),
     ("plunge_acc", "flap.rate")),
])
def test_reduced_closed_loop_equals_full_first_order(controller, sensor):
    m = make_model(TypicalSectionParams(), flap=True)
    V = 100.0
    fl = FlightCondition(0.0, V, 1.225)
    sensors = (sensor,) if isinstance(sensor, str) else sensor
    sysm = assemble(m, ControlLaw("c", (ACT,), sensors, controller))
    omega = np.concatenate([np.linspace(0.0, 300.0, 301), [100.0 + 1e-9]])
    omega.sort()
    a = frequency_response(m, fl, omega, system=sysm, extrapolation="hold")
    b = frequency_response(m, fl, omega, system=_Full(sysm), extrapolation="hold")
    np.testing.assert_allclose(a.H, b.H, rtol=0, atol=REDUCED_TOL * np.abs(b.H).max())
    # the reduced determinant is the full one: phase and magnitude
    w = np.geomspace(0.1, 3000.0, 60)
    ia = interpolate_aero(m.aero[0], w * m.reference_length / V, L=m.reference_length, x0=0.0,
                          extrapolation="hold", gust=False)
    th_r, la_r = _log_det(m, sysm, ia, w, fl.q_pa, V)
    th_f, la_f = _log_det(m, _Full(sysm), ia, w, fl.q_pa, V)
    np.testing.assert_allclose(np.angle(np.exp(1j * (th_r - th_f))), 0.0, atol=1e-8)
    np.testing.assert_allclose(la_r, la_f, rtol=0, atol=1e-8)


LOW_RANK_TOL = 1e-12
"""Closed-loop responses from the open-loop solve (Woodbury) against the closed loop's own
LU, relative to the largest response (measured: 3e-15 on these laws)."""


@pytest.mark.parametrize("controller,sensor", [
    (StateSpace.from_tf([0.002], [0.05, 1.0]), "plunge_acc"),
    (StateSpace.from_tf([0.01, 0.0], [1.0, 0.0, 100.0**2]), "plunge_acc"),  # pole at 100i
    (StateSpace(A=[[-20.0]], B=[[1.0, 0.5]], C=[[0.002]], D=[[0.0, 0.001]]),
     ("plunge_acc", "flap.rate")),
])
def test_closed_loop_from_the_open_loop_solve_equals_its_own_lu(monkeypatch, controller,
                                                                 sensor):
    import gustloads.solver as solver

    m = make_model(TypicalSectionParams(), flap=True)
    fl = FlightCondition(0.0, 100.0, 1.225)
    sensors = (sensor,) if isinstance(sensor, str) else sensor
    sysm = assemble(m, ControlLaw("c", (ACT,), sensors, controller))
    omega = np.sort(np.concatenate([np.linspace(0.0, 300.0, 301), [100.0 + 1e-9]]))
    used = []
    low_rank = solver._low_rank_solve

    def counted(*a):
        used.append(1)
        return low_rank(*a)

    monkeypatch.setattr(solver, "_low_rank_solve", counted)
    a = frequency_response(m, fl, omega, system=sysm, extrapolation="hold")
    assert used  # the grid is large enough to share the open-loop solve
    monkeypatch.setattr(solver, "_LOW_RANK_MIN", 10**9)  # the closed loop's own LU
    b = frequency_response(m, fl, omega, system=sysm, extrapolation="hold")
    np.testing.assert_allclose(a.H, b.H, rtol=0, atol=LOW_RANK_TOL * np.abs(b.H).max())
    # every frequency refused by the backward-error check: LU of its own, bitwise
    monkeypatch.setattr(solver, "_LOW_RANK_MIN", 64)
    monkeypatch.setattr(solver, "LOW_RANK_BACKWARD_TOL", -1.0)
    solver._OPEN_SOLVES.entries.clear()
    c = frequency_response(m, fl, omega, system=sysm, extrapolation="hold")
    np.testing.assert_array_equal(c.H, b.H)


def test_sensor_with_its_own_gust_term_keeps_the_open_loop_solve(monkeypatch):
    """A load sensor (lift: its own gust column) is accepted from the open-loop solve.

    The loop's right-hand side then holds G_s R g_w; the backward-error check must take
    the residual of that very system (a residual short of the U g term refused every
    frequency and re-solved them all by LU).
    """
    import gustloads.solver as solver

    m = make_model(TypicalSectionParams(), flap=True)
    fl = FlightCondition(0.0, 100.0, 1.225)
    sysm = assemble(m, ControlLaw("c", (ACT,), ("lift",),
                                  StateSpace.from_tf([2e-6], [0.05, 1.0])))
    omega = np.linspace(0.0, 300.0, 301)
    redone = []
    batched = solver.solve_batched

    def counted(Z, rhs, overwrite=False, extra=None):
        if extra is None:  # on the low-rank path: only the refused frequencies
            redone.append(Z.shape[0])
        return batched(Z, rhs, overwrite, extra)

    monkeypatch.setattr(solver, "solve_batched", counted)
    a = frequency_response(m, fl, omega, system=sysm, extrapolation="hold")
    assert sum(redone) == 0
    monkeypatch.setattr(solver, "_LOW_RANK_MIN", 10**9)  # the closed loop's own LU
    b = frequency_response(m, fl, omega, system=sysm, extrapolation="hold")
    np.testing.assert_allclose(a.H, b.H, rtol=0, atol=LOW_RANK_TOL * np.abs(b.H).max())


def test_zero_gain_closed_loop_is_the_open_loop_exactly_away_from_zero():
    m = make_model(TypicalSectionParams(), flap=True)
    fl = FlightCondition(0.0, 100.0, 1.225)
    omega = np.linspace(1.0, 300.0, 50)
    sysm = assemble(m, ControlLaw("z", (ACT,), ("plunge_acc",), StateSpace.gain([[0.0]])))
    a = frequency_response(m, fl, omega, system=sysm)
    b = frequency_response(m, fl, omega)
    np.testing.assert_array_equal(a.xi, b.xi)


def test_batched_transforms_equal_one_gust_transforms(synth):
    m = synth
    fl = FlightCondition(0.1, 50.0, 0.3)
    gusts = [DiscreteGust(h, u, x0_m=x0) for h, u, x0 in
             ((9.0, 1.0, None), (30.0, -2.0, None), (107.0, 1.5, 3.0), (50.0, 1.0, 3.0))]
    grid = default_time_grid(m, fl, gusts, SolverSettings(extrapolation="hold"))
    frf = frequency_response(m, fl, grid.omega, extrapolation="hold")
    for keep in (True, False):
        batch = discrete_batch(frf, gusts, grid, keep_time=keep)
        for g, b in zip(gusts, batch):
            a = discrete_response(frf, g, grid, keep_time=keep)
            np.testing.assert_array_equal(a.y, b.y)
            np.testing.assert_array_equal(a.t, b.t)
            assert a.tail_ratio == b.tail_ratio
            for f in ("peak_max", "peak_min", "t_peak_max", "t_peak_min"):
                np.testing.assert_array_equal(getattr(a.peaks, f), getattr(b.peaks, f))


def test_outputs_take_states_as_parts(synth):
    m = synth
    fl = FlightCondition(0.1, 50.0, 0.3)
    omega = np.array([1.0, 2.0])
    ia = interpolate_aero(m.aero[0], omega / 50.0, L=1.0, x0=0.0)
    xi = np.ones((2, m.n_modes), complex)
    z = np.zeros((2, 0), complex)
    y, xi_out = _outputs(m, (xi, z, z, z), ia, omega, fl.q_pa, 50.0)
    assert y.shape == (2, m.n_outputs + 3 * m.n_controls) and xi_out is xi


def test_gust_column_queries_in_any_order_and_repeated(boxes):
    Q, x_j, n_z = boxes
    rng = np.random.default_rng(9)
    kq = rng.permutation(np.concatenate([np.linspace(0.0, 3.0, 400), [1.0, 1.0, 3.0]]))
    w = interpolation_weights(K_TAB, kq)
    ref = _direct_gust_column(w, Q, x_j, n_z, 2.0, 1.0)
    got = box_gust_column(w, Q, x_j, n_z, 2.0, 1.0)
    assert np.max(np.abs(got - ref)) <= GUST_TOL * np.max(np.abs(ref))
    same = interpolation_weights(K_TAB, np.full(7, 0.4))  # zero span
    np.testing.assert_allclose(box_gust_column(same, Q, x_j, n_z, 2.0, 1.0),
                               _direct_gust_column(same, Q, x_j, n_z, 2.0, 1.0), rtol=1e-13)


def test_fast_length_is_scipys_next_fast_len():
    from scipy.fft import next_fast_len

    from gustloads.solver import fast_length

    for n in list(range(1, 3000)) + [65537, 100001, 999999]:
        assert fast_length(n) == next_fast_len(n, real=True), n


def test_outputs_identically_zero_are_not_transformed_and_stay_exact(synth):
    """A zero output column (a held surface) is skipped; every other number is unchanged."""
    m = synth
    fl = FlightCondition(0.1, 50.0, 0.3)
    gusts = [DiscreteGust(h, u) for h, u in ((9.0, 1.0), (30.0, -2.0), (80.0, 1.5))]
    grid = default_time_grid(m, fl, gusts, SolverSettings(extrapolation="hold"))
    frf = frequency_response(m, fl, grid.omega, extrapolation="hold")
    k = 1  # a zero column inserted before output k
    H = np.insert(frf.H, k, 0.0, axis=1)
    padded = replace(frf, H=H, drift=np.insert(frf.drift, k, False))
    rest = np.delete(np.arange(H.shape[1]), k)
    kept = discrete_batch(frf, gusts, grid, keep_time=True)
    for keep in (True, False):
        a = discrete_batch(frf, gusts, grid, keep_time=keep)
        b = discrete_batch(padded, gusts, grid, keep_time=keep)
        for ra, rb, rk in zip(a, b, kept):
            for f in ("peak_max", "peak_min", "t_peak_max", "t_peak_min"):
                np.testing.assert_allclose(getattr(rb.peaks, f)[rest], getattr(ra.peaks, f),
                                           rtol=1e-13, atol=0)
            # the zero output: peaks 0 at the window start, as a constant row's samples give
            assert rb.peaks.peak_max[k] == 0.0 and rb.peaks.peak_min[k] == 0.0
            assert rb.peaks.t_peak_max[k] == grid.t0 == rb.peaks.t_peak_min[k]
            assert ra.tail_ratio == pytest.approx(rb.tail_ratio, rel=1e-12)
            for ca, cb in ((ra.at_max, rb.at_max), (ra.at_min, rb.at_min)):
                np.testing.assert_allclose(cb[np.ix_(rest, rest)], ca, rtol=0,
                                           atol=1e-13 * np.abs(ca).max())
                assert np.all(cb[:, k][rest] == 0.0)  # its value at every peak instant
                # the others at its peak instant, the window start: the history's first sample
                np.testing.assert_allclose(cb[k, rest], rk.y[0], rtol=0,
                                           atol=1e-10 * np.abs(rk.y).max())
            if keep:
                assert np.all(rb.y[:, k] == 0.0)
                np.testing.assert_allclose(rb.y[:, rest], ra.y, rtol=0,
                                           atol=1e-13 * np.abs(ra.y).max())


RESOLVENT_TOL = 1e-12
"""Hessenberg resolvent against the dense LU solve, relative to the largest entry."""


@pytest.mark.parametrize("kind", ["random", "jordan"])
def test_hessenberg_resolvent_equals_the_dense_solve_and_its_determinant(kind):
    from gustloads.control import StateSpace, _balance, _hessenberg, _hessenberg_resolvent

    rng = np.random.default_rng(4)
    if kind == "random":
        A = rng.standard_normal((7, 7)) * np.geomspace(1.0, 300.0, 7)
        B = rng.standard_normal((7, 2))
    else:  # the GTA's actuator, (s + a)^3: a Jordan block, balanced as the loop is
        a = 2 * np.pi * 20.0
        ss = StateSpace.from_tf([a**3], [1.0, 3 * a, 3 * a**2, a**3])
        d = _balance(ss.A)
        A, B = ss.A / d[:, None] * d[None, :], ss.B / d[:, None]
    Q, H = _hessenberg(A)
    np.testing.assert_allclose(Q @ Q.T, np.eye(A.shape[0]), rtol=0, atol=1e-14)
    np.testing.assert_allclose(Q @ H @ Q.T, A, rtol=0, atol=1e-14 * np.abs(A).max())
    assert np.all(np.tril(H, -2) == 0)
    s = 1j * np.concatenate([[0.0], np.geomspace(1e-3, 1e5, 400)])
    Y, logdet = _hessenberg_resolvent(s, H, Q.T @ B)
    Zs = s[:, None, None] * np.eye(A.shape[0]) - A
    ref = np.linalg.solve(Zs, np.broadcast_to(B + 0j, (s.size,) + B.shape))
    np.testing.assert_allclose(Q @ Y, ref, rtol=0, atol=RESOLVENT_TOL * np.abs(ref).max())
    sign, la = np.linalg.slogdet(Zs)
    np.testing.assert_allclose(logdet.real, la, rtol=0, atol=1e-12 * np.abs(la).max())
    np.testing.assert_allclose(np.angle(np.exp(1j * logdet.imag) / sign), 0.0, atol=1e-12)


def test_hessenberg_resolvent_at_an_eigenvalue_is_not_finite():
    from gustloads.control import _hessenberg_resolvent

    H = np.array([[-2.0, 1.0], [0.0, -3.0]])
    with np.errstate(divide="ignore", invalid="ignore"):  # as ClosedLoopSystem.reduced
        Y, logdet = _hessenberg_resolvent(np.array([-2.0 + 0j, 1j]), H, np.ones((2, 1)))
    # the solver re-solves such rows on the full system
    assert not np.all(np.isfinite(Y[0])) and not np.isfinite(logdet[0])
    assert np.all(np.isfinite(Y[1]))


OUTPUTS_TOL = 1e-14
"""The outputs' one product against the model file equation term by term, relative to the
largest |y| of each output (rounding of a differently ordered sum)."""


@pytest.mark.parametrize("driven", [(), (1,), (0, 2)])
def test_outputs_equal_the_model_file_equation_term_by_term(driven):
    from gustloads.runner.models import load_model

    m = load_model("builtin:gta")
    rng = np.random.default_rng(5)
    ny, n, nc = m.outputs.D0.shape[0], m.n_modes, m.n_controls
    # every term present, so that each power of s and each surface path is exercised
    outs = replace(m.outputs, D0=rng.standard_normal((ny, n)), D1=rng.standard_normal((ny, n)),
                   D2=rng.standard_normal((ny, n)), D2c=rng.standard_normal((ny, nc)))
    m = replace(m, outputs=outs)
    V, L = 120.0, m.reference_length
    omega = np.linspace(0.0, 150.0, 97)
    ia = interpolate_aero(m.aero[0], omega * L / V, L=L, x0=0.0, extrapolation="hold")
    nf = omega.size
    xi = rng.standard_normal((nf, n)) + 1j * rng.standard_normal((nf, n))
    parts = [xi] + [np.zeros((nf, nc), complex) for _ in range(3)]
    for j in driven:
        for a in parts[1:]:
            a[:, j] = rng.standard_normal(nf) + 1j * rng.standard_normal(nf)
    q = 0.5 * 1.225 * V**2
    y, _ = _outputs(m, tuple(parts), ia, omega, q, V)
    s = 1j * omega[:, None]
    delta, rate, acc = parts[1:]
    want = (xi @ outs.D0.T + s * (xi @ outs.D1.T) + s**2 * (xi @ outs.D2.T)
            + q * np.einsum("fij,fj->fi", ia.Q_yh, xi) + acc @ outs.D2c.T
            + q * np.einsum("fij,fj->fi", ia.Q_yc, delta) + (q / V) * ia.Q_yG)
    scale = np.abs(want).max(axis=0)
    np.testing.assert_array_less(np.abs(y[:, :ny] - want).max(axis=0), OUTPUTS_TOL * scale)
    surf = np.stack([delta, rate, acc], axis=2).reshape(nf, 3 * nc)
    np.testing.assert_array_equal(y[:, ny:], surf)


def test_loop_transfer_kept_per_process_is_the_resolvent_bitwise(monkeypatch):
    import gustloads.control as control

    monkeypatch.setattr(control, "_TRANSFERS", {})
    m = make_model(TypicalSectionParams(), flap=True)
    sysm = assemble(m, ControlLaw("c", (ACT,), ("plunge_acc",),
                                  StateSpace.from_tf([0.002], [0.05, 1.0])))
    H, Bq, Cq = sysm._hessenberg_blocks
    s = 1j * np.linspace(0.0, 300.0, 200)
    Y, ld = control._hessenberg_resolvent(s, H, Bq)
    first = control._loop_transfer(s, H, Bq, Cq)
    again = control._loop_transfer(s, H, Bq, Cq)
    assert again[0] is first[0] and len(control._TRANSFERS) == 1
    np.testing.assert_array_equal(first[0], Cq @ Y)
    np.testing.assert_array_equal(first[1], ld)
    # another grid or another law is another entry, never a stale one
    other = control._loop_transfer(s[:-1], H, Bq, Cq)
    np.testing.assert_array_equal(other[0], first[0][:-1])
    assert len(control._TRANSFERS) == 2
    control._loop_transfer(s, H, 2 * Bq, Cq)
    assert len(control._TRANSFERS) == 3


def test_free_aircraft_limit_points_solved_with_the_grid_equal_their_own_lu(monkeypatch):
    """w -> 0 of a free-flying closed loop: its limit's points (eps and, above the near-zero
    band, 2 rho and 4 rho) go with the grid through the Woodbury update; each solved by LU
    of its own gives the same responses, the limit H(0) included."""
    import gustloads.solver as solver
    from gustloads.runner.models import load_model

    m = load_model("builtin:gta")
    assert solver._rigid_modes(m).n_rigid
    fl = FlightCondition(0.3, 102.9, 1.225)
    # the GTA's Eq. (48) law as the decks have it (decks/include/gta_controls.yaml)
    d = parse_deck("format: gustloads-deck/1\nmodel: builtin:gta\n"
                   "include: include/gta_controls.yaml\n"
                   "flight: {mach: 0.3, tas_mps: 102.9, density_kgm3: 1.225}\n"
                   "gusts: [{kind: discrete, gradient_m: 10.0, amplitude_mps: 1.0}]\n",
                   base_dir=Path(__file__).resolve().parents[2] / "decks")
    law = d.control_laws["eq48"]
    sysm = assemble(m, law)
    omega = np.linspace(0.0, 150.0, 120)
    used = []
    low_rank = solver._low_rank_solve

    def counted(red, up, base, o):
        used.append(red.rhs.shape[0])
        return low_rank(red, up, base, o)

    monkeypatch.setattr(solver, "_low_rank_solve", counted)
    a = frequency_response(m, fl, omega, system=sysm, extrapolation="hold")
    assert used and used[0] > omega.size  # the limit's points are in the shared solve
    monkeypatch.setattr(solver, "_LOW_RANK_MIN", 10**9)
    b = frequency_response(m, fl, omega, system=sysm, extrapolation="hold")
    np.testing.assert_allclose(a.H, b.H, rtol=0, atol=LOW_RANK_TOL * np.abs(b.H).max())
    np.testing.assert_array_equal(a.drift, b.drift)
    assert a.warnings == b.warnings and a.n_extrapolated == b.n_extrapolated


@pytest.mark.parametrize("closed", [False, True])
def test_w0_full_solve_kept_for_the_next_grid_is_the_same_numbers(monkeypatch, closed):
    """w = 0 of every grid is solved on the full system: the second grid of a flight
    condition reuses the first's solve, and its responses are those of a fresh solve."""
    import gustloads.solver as solver

    m = make_model(TypicalSectionParams(), flap=True)
    fl = FlightCondition(0.0, 100.0, 1.225)
    sysm = (assemble(m, ControlLaw("c", (ACT,), ("plunge_acc",),
                                   StateSpace.from_tf([0.002], [0.05, 1.0]))) if closed
            else None)
    solves = []
    full = solver.solve_with_condition

    def counted(Z, rhs):
        solves.append(Z.shape[0])
        return full(Z, rhs)

    monkeypatch.setattr(solver, "solve_with_condition", counted)
    monkeypatch.setattr(solver, "_FULL_SOLVES", solver._IdentityCache(8))
    first = np.linspace(0.0, 300.0, 301)
    second = np.concatenate([[0.0], np.geomspace(0.05, 250.0, 200)])
    frequency_response(m, fl, first, system=sysm, extrapolation="hold")
    kept = frequency_response(m, fl, second, system=sysm, extrapolation="hold")
    assert solves == [1]  # w = 0 once for both grids
    monkeypatch.setattr(solver, "_FULL_SOLVES", solver._IdentityCache(8))
    fresh = frequency_response(m, fl, second, system=sysm, extrapolation="hold")
    assert solves == [1, 1]
    np.testing.assert_array_equal(kept.H, fresh.H)
    np.testing.assert_array_equal(kept.xi, fresh.xi)
    # another flight condition (other aerodynamics at w = 0) is solved anew
    frequency_response(m, FlightCondition(0.0, 120.0, 1.225), second, system=sysm,
                       extrapolation="hold")
    assert solves == [1, 1, 1]


def test_psd_grid_kept_per_range_is_the_deck_formula_and_never_stale():
    from gustloads.jobs import PsdGrid
    from gustloads.solver import default_fmax_hz, psd_grid_omega

    m = make_model(TypicalSectionParams(), flap=True)
    s = SolverSettings(psd_grid=PsdGrid(kind="log", fmin_hz=0.01, fmax_hz=None, n=200))
    slow, fast = FlightCondition(0.0, 60.0, 1.225), FlightCondition(0.0, 140.0, 1.225)
    a, b = psd_grid_omega(m, slow, s), psd_grid_omega(m, fast, s)
    for w, fl in ((a, slow), (b, fast)):  # the top follows the table's top at each speed
        fmax = default_fmax_hz(None, m, m.aero[0], fl.tas_mps)
        want = 2 * np.pi * np.concatenate([[0.0], np.geomspace(0.01, fmax, 199)])
        np.testing.assert_array_equal(w, want)
        assert not w.flags.writeable
    assert psd_grid_omega(m, slow, s) is a and not np.array_equal(a, b)
    u = SolverSettings(psd_grid=PsdGrid(kind="uniform", fmin_hz=0.01, fmax_hz=20.0, n=50))
    np.testing.assert_array_equal(psd_grid_omega(m, slow, u), 2 * np.pi * np.linspace(0, 20, 50))
    lst = SolverSettings(psd_grid=PsdGrid(kind="list", frequencies_hz=(0.0, 1.0, 3.0)))
    np.testing.assert_array_equal(psd_grid_omega(m, slow, lst), 2 * np.pi * np.array([0, 1, 3.0]))


def test_a_structure_freed_and_its_ids_reused_is_never_served_its_matrices():
    """REVIEW9 #6: the count's F and modal_matrix's Z are keyed by id(M), id(B), id(K).

    A mass sweep in a script: structure 1's M is dropped, structure 2's M (three times
    the mass) is allocated, often at the same address. The caches hold the arrays they
    were keyed on, so that id cannot be reused while the entry lives, and a hit needs
    the very same arrays.
    """
    import gc

    from gustloads import solver
    from gustloads.builtin import load_builtin

    m = load_builtin("typical-section")
    st, aero = m.structure, m.aero[0]
    V = 100.0
    omega = np.linspace(0.1, 300.0, 200)
    q = 0.5 * 1.225 * V * V
    ia = solver._count_aero(aero, omega * m.reference_length / V, "spline")
    B, K = st.B_hh, st.K_hh
    M1 = st.M_hh * 1.0
    solver._modal_factor(m, aero, ia, (M1, B, K), omega, q, False)
    del M1
    gc.collect()
    for _ in range(50):
        M2 = st.M_hh * 3.0
        cached = solver._modal_factor(m, aero, ia, (M2, B, K), omega, q, False)
        served = solver.modal_matrix(ia, M2, B, K, omega, q)
        for c in (solver._COUNT, solver._MODAL_CACHE):
            c.entries.clear()
        own = solver.modal_matrix(ia, M2, B, K, omega, q)
        assert np.array_equal(cached[0], own) and np.array_equal(served, own)
        np.testing.assert_array_equal(cached[2], np.linalg.slogdet(own)[1])
        del M2, cached, served, own
        solver._modal_factor(m, aero, ia, (st.M_hh * 1.0, B, K), omega, q, False)
        gc.collect()


def test_identity_cache_hits_only_the_very_objects_it_holds():
    from gustloads.solver import _IdentityCache

    class Owner:
        pass

    owner, a, b = Owner(), np.zeros(2), np.zeros(2)
    cache = _IdentityCache(2)
    cache.put(("k",), owner, "value", (a,))
    assert cache.get(("k",), owner, (a,)) == "value"
    assert cache.get(("k",), owner, (b,)) is None
    assert cache.get(("k",), owner) is None
    assert cache.get(("k",), Owner(), (a,)) is None
