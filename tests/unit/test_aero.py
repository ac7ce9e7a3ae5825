"""Interpolation over reduced frequency: methods, parity near k = 0, extrapolation."""

import numpy as np
import pytest

from gustloads.aero import (
    box_gust_column,
    interpolation_weights,
    ready_gust_column,
)
from gustloads.errors import SolveError

EXACT_AT_NODES = 1e-12
SPLINE_TOL = 2e-4  # smooth rational test function, 21 points on [0.05, 3]
LINEAR_TOL = 2e-2


def q_smooth(k):
    """A conjugate-symmetric (Re even, Im odd) smooth test function, like an AFC term."""
    p = 1j * np.asarray(k)
    return (1 + 0.3 * p) / (1 + 0.8 * p + 0.2 * p**2) + 0.1 * p**2


K_TAB = np.concatenate([[0.05, 0.1, 0.2], np.linspace(0.35, 3.0, 18)])


@pytest.mark.parametrize("method", ["spline", "linear"])
def test_exact_at_tabulated_points(method):
    w = interpolation_weights(K_TAB, K_TAB, method)
    assert np.max(np.abs(w.apply(q_smooth(K_TAB)) - q_smooth(K_TAB))) < EXACT_AT_NODES


def test_spline_accuracy_and_better_than_linear():
    kq = np.linspace(0.05, 3.0, 997)
    exact = q_smooth(kq)
    err = {}
    for m in ("spline", "linear"):
        w = interpolation_weights(K_TAB, kq, m)
        err[m] = np.max(np.abs(w.apply(q_smooth(K_TAB)) - exact)) / np.max(np.abs(exact))
    assert err["spline"] < SPLINE_TOL
    assert err["linear"] < LINEAR_TOL
    assert err["spline"] < 0.1 * err["linear"]


@pytest.mark.parametrize("method", ["spline", "linear"])
def test_parity_below_first_tabulated_k_beats_clamping(method):
    kt = np.array([0.1, 0.2, 0.4, 0.7, 1.0, 1.5, 2.0])
    kq = np.linspace(0.0, 0.1, 21)
    exact = q_smooth(kq)
    w = interpolation_weights(kt, kq, method)
    got = w.apply(q_smooth(kt))
    clamped = np.full_like(exact, q_smooth(kt[:1])[0])
    err = np.max(np.abs(got - exact))
    err_clamp = np.max(np.abs(clamped - exact))
    assert got[0].imag == 0.0  # Im Q(0) = 0 by parity
    assert err < 0.2 * err_clamp


def test_weights_are_linear_in_data():
    rng = np.random.default_rng(7)
    tab = rng.standard_normal((K_TAB.size, 3, 2)) + 1j * rng.standard_normal((K_TAB.size, 3, 2))
    kq = np.linspace(0, 3, 50)
    w = interpolation_weights(K_TAB, kq, "spline")
    a = w.apply(tab)
    b = w.apply(2 * tab) - w.apply(tab)
    assert a.shape == (50, 3, 2)
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_extrapolation_policies():
    kq = np.array([1.0, 3.0, 3.5, 4.0])
    tab = q_smooth(K_TAB)
    with pytest.raises(SolveError, match="exceeds the largest tabulated k=3"):
        interpolation_weights(K_TAB, kq, "spline", "error")
    hold = interpolation_weights(K_TAB, kq, "spline", "hold")
    assert hold.n_extrapolated == 2
    np.testing.assert_allclose(hold.apply(tab)[2:], tab[-1], atol=1e-14)
    lin = interpolation_weights(K_TAB, kq, "linear", "linear")
    slope = (tab[-1] - tab[-2]) / (K_TAB[-1] - K_TAB[-2])
    np.testing.assert_allclose(lin.apply(tab)[3], tab[-1] + 1.0 * slope, atol=1e-12)


def test_box_column_equals_direct_sum_and_ready_column_removes_spiral():
    L = 1.0
    x_j = np.array([0.0, 0.3, 0.9])
    n_z = np.array([1.0, 1.0, 0.5])
    rng = np.random.default_rng(3)
    coef = rng.standard_normal((2, 3))
    # smooth per-box data: Q_hj[k, m, j] = coef[m, j] * q_smooth(k)
    tab = q_smooth(K_TAB)[:, None, None] * coef[None]
    x0 = -50.0  # far ahead: the gust column spirals
    kq = np.linspace(0.05, 3.0, 400)
    exact_hj = q_smooth(kq)[:, None, None] * coef[None]
    phi = -n_z * np.exp(-1j * np.outer(kq, (x_j - x0) / L))
    exact = np.einsum("qmj,qj->qm", exact_hj, phi)
    w = interpolation_weights(K_TAB, kq, "spline")
    got = box_gust_column(w, tab, x_j, n_z, x0, L)
    assert np.max(np.abs(got - exact)) / np.max(np.abs(exact)) < 10 * SPLINE_TOL
    # a ready column at x0 far ahead: naive interpolation fails, phase removal does not
    phi_t = -n_z * np.exp(-1j * np.outer(K_TAB, (x_j - x0) / L))
    ready = np.einsum("qmj,qj->qm", tab, phi_t)
    naive = w.apply(ready)
    fixed = ready_gust_column(w, K_TAB, ready, x0, 0.0, x0, L)
    err_naive = np.max(np.abs(naive - exact)) / np.max(np.abs(exact))
    err_fixed = np.max(np.abs(fixed - exact)) / np.max(np.abs(exact))
    assert err_fixed < 10 * SPLINE_TOL
    assert err_naive > 0.3


def test_box_column_at_the_table_needs_no_chebyshev_series(monkeypatch):
    """At the table's own k (the rational fit's tables) each piece of the interpolant
    holds one or two queries: their phases are taken at the queries, without the
    Chebyshev series' term count (Bessel functions, 0.1 ms a piece in a process's first
    fit), and the column is the direct sum."""
    import gustloads.aero as aero

    def refused(omega):
        raise AssertionError("no Chebyshev series wanted here")

    monkeypatch.setattr(aero, "_chebyshev_terms", refused)
    L, x0 = 2.0, -3.0
    rng = np.random.default_rng(5)
    x_j = rng.uniform(-1.0, 4.0, 40)
    n_z = rng.uniform(0.5, 1.0, 40)
    tab = q_smooth(K_TAB)[:, None, None] * rng.standard_normal((3, 40))[None]
    for k in (K_TAB, np.concatenate([[0.0], K_TAB])):  # 0 below the table, as fits add it
        w = interpolation_weights(K_TAB, k, "spline")
        got = box_gust_column(w, tab, x_j, n_z, x0, L)
        if k[0] == 0.0:
            got = got[1:]
        terms = tab * (-n_z * np.exp(-1j * np.outer(K_TAB, (x_j - x0) / L)))[:, None, :]
        scale = np.sum(np.abs(terms), axis=2)
        assert np.all(np.abs(got - terms.sum(axis=2)) <= 1e-14 * scale)


CARDINAL_SPLINE_TOL = 1e-13
"""The numpy not-a-knot spline against scipy's CubicSpline (same system, other arithmetic)."""


@pytest.mark.parametrize("n", [3, 4, 5, 9, 17])
def test_cardinal_spline_is_scipys_not_a_knot_spline(n):
    from scipy.interpolate import CubicSpline

    from gustloads.aero import _CardinalSpline

    rng = np.random.default_rng(n)
    x = np.sort(rng.uniform(-2.0, 2.0, n))
    d = rng.normal(size=(n, 4))
    q = np.concatenate([x, rng.uniform(x[0], x[-1], 50)])
    ref = CubicSpline(x, d, axis=0, bc_type="not-a-knot")(q)
    got = _CardinalSpline(x, d)(q)
    assert np.abs(got - ref).max() <= CARDINAL_SPLINE_TOL * np.abs(ref).max()
