"""What the stability count shares between the control laws of a flight condition.

Each shared value must be the one the count would compute alone: the sensors' modal part of
the closed loop's det path, the quasi-steady polynomial assembled with the frozen system,
the kinematic rows' elimination plan, the axis grid, and the count's modal matrix F (which
depends on the airspeed as well as on k and q).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gustloads import rigid, solver
from gustloads.aero import interpolate_aero
from gustloads.builtin import load_builtin
from gustloads.control import assemble
from gustloads.deck import load_deck
from gustloads.jobs import FlightCondition
from gustloads.runner.models import load_model, solved_on

ROOT = Path(__file__).resolve().parents[2]


def _clear():
    solver._COUNT.entries.clear()
    solver._MODAL_CACHE.entries.clear()
    solver._TABLE_GRIDS.clear()
    solver._NEAR_ZERO.clear()
    for c in (rigid._POLY_CACHE, rigid._POLY_ROOTS_CACHE, rigid._ROOTS_CACHE, rigid._QS_CACHE,
              rigid._STATIC_CACHE, rigid._KINEMATIC_PLANS):
        c.clear()


@pytest.fixture(scope="module")
def gta():
    """The GTA open loop and three laws: two on the aileron from the tip accelerometer (the
    CS-25 deck's), one on the rudder from the fin-tip sensor."""
    deck = load_deck(ROOT / "decks" / "gta_cs25.yaml")
    laws = dict(deck.control_laws)
    laws.update(load_deck(ROOT / "decks" / "gta_cs25_lateral.yaml").control_laws)
    out = [(solved_on(load_model("builtin:gta"), None, [0.0]), None)]
    for name in ("eq48", "eq48-half", "fin-damper"):
        if name not in laws:
            continue
        m = solved_on(load_model("builtin:gta"), laws[name], [0.0])
        out.append((m, assemble(m, laws[name])))
    return out


def _count(model, system, flight):
    st = solver.stability(model, flight, system, mach_tolerance=1.0, locate=False)
    return st.n_unstable, st.n_origin, st.residual, st.n_points, st.notes()


@pytest.mark.parametrize("V", [150.0, 350.0])
def test_counts_with_shared_values_equal_the_counts_alone(gta, V):
    """Every law after the first reuses the flight condition's values; each count alone (all
    caches empty) gives the same count, notes and winding residual, bitwise."""
    flight = FlightCondition(mach=0.3, tas_mps=V, density_kgm3=1.0)
    _clear()
    together = [_count(m, s, flight) for m, s in gta]
    for (m, s), got in zip(gta, together):
        _clear()
        assert _count(m, s, flight) == got
    if V > 300.0:
        assert sum(g[0] for g in together) > 0  # past flutter: roots counted


def test_polynomial_and_frozen_equal_their_own_assemblies(gta):
    """One assembly of the four points gives the polynomial and -A_top of two, bitwise."""
    V = 200.0
    flight = FlightCondition(mach=0.3, tas_mps=V, density_kgm3=0.8)
    for m, s in gta:
        sysm = solver.open_loop_plant(m) if s is None else s
        aero = m.aero[0]
        rm = rigid.rigid_modes(m.structure)
        rho = rigid.near_zero_radius(m, V, rm)
        coeffs, ia0 = rigid.quasi_steady_coefficients(m, aero, rho * m.reference_length / V)
        top = interpolate_aero(aero, np.array([aero.k[-1]]), L=m.reference_length, x0=0.0,
                               extrapolation="hold", gust=False)
        rigid._POLY_CACHE.clear()
        poly, z_top = rigid.polynomial_and_frozen(m, sysm, coeffs, ia0, flight.q_pa, V, rho,
                                                  top)
        rigid._POLY_CACHE.clear()
        ref = rigid.matrix_polynomial(m, sysm, coeffs, ia0, flight.q_pa, V, rho)
        z_ref, _ = sysm.assemble_matrices(m, top, np.array([0.0]), flight.q_pa, V)
        for a, b in zip(poly, ref):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(z_top, z_ref[0])
        # and from the cache: the polynomial kept, the frozen matrix assembled alone
        again, z_again = rigid.polynomial_and_frozen(m, sysm, coeffs, ia0, flight.q_pa, V, rho,
                                                     top)
        assert all(a is b for a, b in zip(again, ref))
        np.testing.assert_array_equal(z_again, z_ref[0])


def test_kinematic_plan_is_the_pattern_s_and_no_other(gta):
    """The plan kept per sparsity pattern: the reduction with it equals the reduction found
    anew, and another pattern (one kinematic entry moved) gets its own."""
    m, s = gta[1]
    V = 200.0
    flight = FlightCondition(mach=0.3, tas_mps=V, density_kgm3=0.8)
    rm = rigid.rigid_modes(m.structure)
    rho = rigid.near_zero_radius(m, V, rm)
    coeffs, ia0 = rigid.quasi_steady_coefficients(m, m.aero[0], rho * m.reference_length / V)
    Z = [Zd.real.copy() for Zd in rigid.matrix_polynomial(m, s, coeffs, ia0, flight.q_pa, V,
                                                          rho)]
    rigid._KINEMATIC_PLANS.clear()
    first = rigid._kinematic_reduction(*Z)
    second = rigid._kinematic_reduction(*Z)  # from the plan
    assert len(rigid._KINEMATIC_PLANS) == 1
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a, b)
    # a kinematic row's entry given a Z2 term: that row cannot go, a new plan says so
    row = int(np.flatnonzero((np.count_nonzero(Z[0], axis=1) == 1)
                             & (np.count_nonzero(Z[1], axis=1) == 1) & ~Z[2].any(axis=1))[0])
    Z2 = Z[2].copy()
    Z2[row, 0] = 1.0
    third = rigid._kinematic_reduction(Z[0], Z[1], Z2)
    assert len(rigid._KINEMATIC_PLANS) == 2
    assert third[4].shape != first[4].shape
    rigid._KINEMATIC_PLANS.clear()
    for a, b in zip(third, rigid._kinematic_reduction(Z[0], Z[1], Z2)):
        np.testing.assert_array_equal(a, b)


def test_count_modal_factor_depends_on_the_airspeed_not_only_on_k_and_q():
    """A grid of the same reduced frequencies and the same q at another airspeed (another
    density) has other modal matrices: the count's F is keyed by w as well."""
    m = load_builtin("typical-section")
    st, aero = m.structure, m.aero[0]
    L = m.reference_length
    k = np.geomspace(1e-3, 2.0, 100)
    q = 5000.0
    ia = solver._count_aero(aero, k, "spline")
    mbk = (st.M_hh, st.B_hh, st.K_hh)
    _clear()
    got = []
    for V in (80.0, 160.0):
        omega = k * V / L
        F, sign, logabs = solver._modal_factor(m, aero, ia, mbk, omega, q, False)[:3]
        own = solver.modal_matrix(ia, *mbk, omega, q)
        np.testing.assert_array_equal(F, own)
        np.testing.assert_array_equal(logabs, np.linalg.slogdet(own)[1])
        got.append(F)
    assert not np.array_equal(got[0], got[1])


def test_axis_grid_kept_is_the_sampled_one():
    """The count's samples up to the table's top are _axis_grid's first ones, bitwise."""
    rho, w_ref, w_tab = 0.0223, 5.0e4, 900.0
    seen = []

    def f(x):
        seen.append(x)
        return np.zeros(x.size), np.zeros(x.size)

    solver._TABLE_GRIDS.clear()
    x = solver._table_grid(rho, w_ref, w_tab)
    full = solver._axis_grid(rho, w_ref, w_ref, f)[0]
    np.testing.assert_array_equal(x, full[:x.size])
    assert x[-1] >= w_tab > x[-2]
    assert solver._table_grid(rho, w_ref, w_tab) is x and not x.flags.writeable
