"""Rigid-body modes, the near-zero rule and root location (gustloads/rigid.py), and the
parity of the aerodynamics below the first tabulated k."""

from __future__ import annotations

import numpy as np
import pytest

from gustloads import rigid
from gustloads.aero import interpolation_weights
from gustloads.builtin.free_flying import ELASTIC, RIGID_NAMES, free_flying_model
from gustloads.jobs import FlightCondition
from gustloads.model import AeroSet, Model, Outputs, Structure
from gustloads.solver import open_loop_plant, stability

FLIGHT = FlightCondition(mach=0.2, tas_mps=70.0, density_kgm3=1.225)
PARITY_TOL = 1e-12
"""Exact reproduction of an even Re Q and odd Im Q below the table (rounding only)."""
ROOT_TOL = 1e-8
"""Located roots of a model whose Q is linear in p (the continuation is then exact)."""
CONTINUATION_TOL = 1e-12


@pytest.fixture(scope="module")
def free():
    return free_flying_model()


def test_rigid_modes_of_round_off_stiffness_of_both_signs(free):
    rm = rigid.rigid_modes(free.structure)
    assert rm.n_rigid == 6
    assert (rm.omega2[:6] < 0).any() and (rm.omega2[:6] > 0).any()  # both signs
    assert rm.w_elastic == pytest.approx(2 * np.pi * min(f for _, f in ELASTIC))
    # the basis is M-orthonormal and spans the first six (rigid) coordinates
    M = free.structure.M_hh
    np.testing.assert_allclose(rm.phi.T @ M @ rm.phi, np.eye(6), atol=1e-12)
    assert np.abs(rm.phi[6:]).max() < 1e-10
    assert rigid.near_zero_radius(free, FLIGHT.tas_mps) == pytest.approx(
        rigid.NEAR_ZERO_FRACTION * min(70.0 / free.reference_length, rm.w_elastic))


def test_drift_is_read_from_the_structure(free):
    drift = rigid.drifting_outputs(free)
    names = free.outputs.names
    assert {n for n, d in zip(names, drift) if d} == {"cg_heave", "yaw_angle"}


def test_an_elastic_model_has_no_rigid_modes():
    st = Structure(np.eye(2), np.zeros((2, 2)), np.diag([100.0, 400.0]))
    rm = rigid.rigid_modes(st)
    assert rm.n_rigid == 0 and rm.w_elastic == pytest.approx(10.0)


@pytest.mark.parametrize("method", ["spline", "linear"])
def test_below_the_table_keeps_parity_and_is_counted(method):
    k = np.linspace(0.1, 2.0, 12)
    a, b, c, d = 0.7, -0.3, 1.9, 0.4
    Q = (a + b * k**2) + 1j * k * (c + d * k**2)  # Re even, Im odd; Im/k linear in k^2
    kq = np.array([0.0, 0.02, 0.05, 0.1])  # below the table, and its first point
    w = interpolation_weights(k, kq, method)
    got = w.re @ Q.real + 1j * (w.im @ Q.imag)
    want = (a + b * kq**2) + 1j * kq * (c + d * kq**2)
    np.testing.assert_allclose(got, want, rtol=0, atol=PARITY_TOL)
    assert w.n_below == 3
    assert interpolation_weights(np.concatenate([[0.0], k]), kq, method).n_below == 0


def test_quasi_steady_continuation_matches_the_table_on_the_axis(free):
    aero = free.aero[0]
    h = 2e-4
    coeffs, ia0 = rigid.quasi_steady_coefficients(free, aero, h)
    c0, c1, c2 = coeffs["Q_hh"]
    ia = rigid._at(free, aero, [0.0, h], "spline")
    np.testing.assert_allclose(c0, ia.Q_hh[0], atol=CONTINUATION_TOL * np.abs(c0).max())
    q_h = c0 + 1j * h * c1 + (1j * h) ** 2 * c2
    np.testing.assert_allclose(q_h.imag, ia.Q_hh[1].imag,
                               atol=CONTINUATION_TOL * np.abs(ia.Q_hh[1]).max())


def _sdof(cq: float, a0: float = 0.0) -> Model:
    """10 s^2 + 2 s + 1000 + q (a0 + p cq L) with Q(ik) = a0 + i k cq: linear in p = ik."""
    k = np.linspace(0.0, 2.0, 11)
    st = Structure(np.array([[10.0]]), np.array([[2.0]]), np.array([[1000.0]]))
    a = AeroSet("M0", 0.0, k, (a0 + 1j * k * cq)[:, None, None],
                Q_hG=np.full((11, 1), -1.0 + 0j), x0_G=0.0)
    out = Outputs(("x",), ("m",), np.ones((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)))
    return Model("sdof", 1.0, st, (a,), out)


def test_located_unstable_roots_are_exact_for_linear_aerodynamics():
    fl = FlightCondition(0.0, 10.0, 1.225)
    m = _sdof(-0.5)
    exact = np.roots([10.0, 2.0 + fl.q_pa * -0.5 / 10.0, 1000.0])
    st = stability(m, fl)
    assert st.n_unstable == 2
    (r,) = st.unstable  # the pair, named once with its conjugate
    top = exact[np.argmax(exact.imag)]
    assert abs(r.s - top) <= ROOT_TOL * abs(top)
    why = st.reason()
    assert f"growth rate {r.s.real:.4g} 1/s" in why and "and its conjugate" in why
    assert f"{r.s.imag / (2 * np.pi):.4g} Hz" in why


def test_free_flying_round_off_roots_are_neutral_by_the_rule(free):
    st = stability(free, FLIGHT)
    assert st.n_unstable == 0
    assert st.neutral and all(abs(r.s) <= st.radius and r.s.real > 0 for r in st.neutral)
    assert all(r.rigid_share >= rigid.RIGID_SHARE for r in st.neutral)
    assert any("near-zero rigid-body root" in w and "treated as at s = 0" in w
               for w in st.notes())
    # the excused roots are those of the quasi-steady problem inside rho
    roots, _, _ = rigid.near_zero_roots(free, open_loop_plant(free), free.aero[0], FLIGHT.q_pa,
                                        FLIGHT.tas_mps, st.radius)
    assert {r.s for r in roots if r.s.real > 0} == {r.s for r in st.neutral}
    assert {m for r in st.neutral for m, _ in r.modes} <= set(RIGID_NAMES)
