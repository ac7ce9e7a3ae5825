"""The run's numpy-only numerics against scipy's: roots near zero, K-M eigenpairs, Bessel J.

The frequency-domain run of an open-loop deck keeps scipy off its path (its import costs
about a third of a second of start-up: issue 19); these are the references that the numpy
paths reproduce, and the fresh-interpreter check that the path stays free of scipy.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.special import jv

from gustloads import rigid
from gustloads.aero import CHEBYSHEV_TOL, _chebyshev_terms
from gustloads.builtin.free_flying import free_flying_model
from gustloads.special import bessel_j

ROOT_TOL = 1e-10
"""Roots of a well-conditioned pencil, shift-and-invert against QZ, relative to max(|s|, scale)."""
MODEL_ROOT_TOL = 1e-8
"""The free-flying model's roots against QZ: its rigid roots come in close pairs +-s (a few
1e-3 1/s, split by round-off stiffness) whose condition is about 1/|s|; both methods' backward
errors are at rounding (checked), the roots agree to 5e-9."""
MODEL_BACKWARD_TOL = 1e-13
"""Backward error of each of the free-flying model's roots (QZ's: <= 8e-15)."""
EIG_TOL = 1e-12
"""K-M eigenvalues, numpy Cholesky reduction against LAPACK sygv, relative to the largest."""
BESSEL_REL_TOL = 1e-12
"""J_m(x) against scipy where m > x (the tail a truncation rule reads: tiny values, relative)."""
BESSEL_ABS_TOL = 1e-13
"""J_m(x) against scipy for every order (absolute: near a zero of J_m a relative error is void)."""


def _pencil(rng, ns=12, rank2=4, zeros=2):
    """A quadratic pencil with a singular Z2 and ``zeros`` roots exactly at s = 0."""
    Z0 = rng.standard_normal((ns, ns)) + 1j * rng.standard_normal((ns, ns))
    Z0[:, :zeros] = 0.0  # columns without stiffness: exact roots at 0
    Z1 = np.eye(ns) + 0.1 * rng.standard_normal((ns, ns))
    Z2 = np.zeros((ns, ns), complex)
    Z2[:rank2, :rank2] = rng.standard_normal((rank2, rank2))
    return Z0, Z1, Z2


def _match(a, b, scale):
    """Largest distance from each root of b to the nearest of a, relative to max(|s|, scale)."""
    return max(np.min(np.abs(a - s)) / max(abs(s), scale) for s in b)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_shifted_roots_equal_qz_roots(seed):
    Z0, Z1, Z2 = _pencil(np.random.default_rng(seed))
    scale = 0.05
    lam, x = rigid.pencil_roots(Z0, Z1, Z2, scale)
    ref, _ = rigid._qz_roots(Z0, Z1, Z2, scale)
    ref = ref[np.abs(ref) < 1e8]  # QZ's finite roots; its near-infinite ones are round-off
    assert lam.size == ref.size
    assert _match(lam, ref, scale) <= ROOT_TOL and _match(ref, lam, scale) <= ROOT_TOL
    assert np.count_nonzero(lam == 0) == 2  # exactly zero, as QZ keeps them
    # eigenvectors: P(s) x = 0 to rounding
    assert rigid._backward_errors(Z0, Z1, Z2, lam, x).max() <= rigid.BACKWARD_ERROR_TOL


def test_linear_pencil_roots_equal_qz_roots():
    Z0, Z1, _ = _pencil(np.random.default_rng(7))
    Z2 = np.zeros_like(Z0)
    lam, _ = rigid.pencil_roots(Z0, Z1, Z2, 0.05)
    ref, _ = rigid._qz_roots(Z0, Z1, Z2, 0.05)
    assert lam.size == ref.size == Z0.shape[0]
    assert _match(lam, ref, 0.05) <= ROOT_TOL


def test_roots_do_not_depend_on_the_units_of_the_states():
    """Rows and columns scaled by 1e-8 ... 1e8 (states in other units): the same roots.

    Unscaled, the GTA's antisymmetric family with its rudder law put a sway root at
    -5.9e-4 1/s by QZ where the scaled pencil has it at +5.1e-7 (issue 19).
    """
    rng = np.random.default_rng(11)
    Z0, Z1, Z2 = _pencil(rng)
    scale = 0.05
    ref, _ = rigid.pencil_roots(Z0, Z1, Z2, scale)
    dr = 10.0 ** rng.uniform(-8, 8, Z0.shape[0])
    dc = 10.0 ** rng.uniform(-8, 8, Z0.shape[0])
    S0, S1, S2 = (dr[:, None] * Z * dc[None, :] for Z in (Z0, Z1, Z2))
    for got in (rigid.pencil_roots(S0, S1, S2, scale)[0], rigid._qz_roots(S0, S1, S2, scale)[0]):
        got = got[np.abs(got) < 1e8]
        assert got.size == ref.size
        assert _match(got, ref, scale) <= ROOT_TOL and _match(ref, got, scale) <= ROOT_TOL


def test_singular_pencil_goes_to_qz():
    """det P(s) = 0 for every s: no shift is usable, QZ decides (as before)."""
    Z0, Z1, Z2 = _pencil(np.random.default_rng(3))
    for Z in (Z0, Z1, Z2):
        Z[-1] = 0.0  # one equation missing
    assert rigid._shifted_roots(Z0, Z1, Z2, 0.05) is None
    lam, _ = rigid.pencil_roots(Z0, Z1, Z2, 0.05)
    ref, _ = rigid._qz_roots(Z0, Z1, Z2, 0.05)
    np.testing.assert_array_equal(lam, ref)


def _model_roots_equal_qz(Z0, Z1, Z2, rho, roots=rigid._shifted_roots) -> int:
    """Assert a pencil's roots by ``roots`` equal QZ's; return how many lie within rho of 0."""
    lam, x = roots(Z0, Z1, Z2, rho)
    ref, _ = rigid._qz_roots(Z0, Z1, Z2, rho)
    ref = ref[np.abs(ref) < 1e8]
    assert lam.size == ref.size
    assert _match(lam, ref, rho) <= MODEL_ROOT_TOL and _match(ref, lam, rho) <= MODEL_ROOT_TOL
    assert rigid._backward_errors(Z0, Z1, Z2, lam, x).max() <= MODEL_BACKWARD_TOL
    n_near = np.count_nonzero(np.abs(lam) <= rho)
    assert n_near == np.count_nonzero(np.abs(ref) <= rho)
    return n_near


def test_near_zero_roots_of_a_free_flying_model_equal_qz():
    from gustloads.solver import open_loop_plant

    model = free_flying_model()
    rm = rigid.rigid_modes(model.structure)
    V, rho_air = 70.0, 1.225
    q = 0.5 * rho_air * V**2
    rho = rigid.near_zero_radius(model, V, rm)
    coeffs, ia0 = rigid.quasi_steady_coefficients(model, model.aero[0], rho *
                                                  model.reference_length / V)
    system = open_loop_plant(model)
    Zs = rigid.system_matrix(model, system, coeffs, ia0, np.array([0.0, rho, -rho]), q, V)
    Z0, Z1, Z2 = Zs[0], (Zs[1] - Zs[2]) / (2 * rho), ((Zs[1] + Zs[2]) / 2 - Zs[0]) / rho**2
    # the near-zero ones (|s| <= rho) are the same set
    assert _model_roots_equal_qz(Z0, Z1, Z2, rho) > 0


def test_eigh_pair_equals_lapack_sygv():
    model = free_flying_model()
    K, M = model.structure.K_hh, model.structure.M_hh
    lam, vec = rigid.eigh_pair(0.5 * (K + K.T), M)
    ref = sla.eigh(0.5 * (K + K.T), M, eigvals_only=True)
    assert np.max(np.abs(lam - ref)) <= EIG_TOL * np.max(np.abs(ref))
    np.testing.assert_allclose(vec.T @ M @ vec, np.eye(K.shape[0]), atol=1e-12)
    res = K @ vec - M @ vec * lam
    assert np.max(np.abs(res)) <= EIG_TOL * np.max(np.abs(ref)) * np.max(np.abs(M))


@pytest.mark.parametrize("x", [0.0, 1e-12, 1e-7, 0.01, 0.3, 1.0, 7.5, 20.0, 50.3, 120.0, 300.0])
def test_bessel_j_equals_scipy(x):
    n = int(1.5 * x) + 40
    got, ref = bessel_j(n, x), jv(np.arange(n), x)
    assert np.max(np.abs(got - ref)) <= BESSEL_ABS_TOL
    tail = (np.arange(n) > x) & (np.abs(ref) > 1e-290)
    assert np.max(np.abs(got[tail] / ref[tail] - 1), initial=0.0) <= BESSEL_REL_TOL


def test_bessel_j_refuses_a_negative_argument():
    with pytest.raises(ValueError, match="x must be >= 0"):
        bessel_j(5, -1.0)


def test_chebyshev_term_counts_are_those_of_scipys_bessel_functions():
    for omega in np.concatenate([np.linspace(0.01, 5, 60), np.geomspace(5, 400, 60)]):
        m = np.arange(int(1.5 * omega) + 40)
        tail = 2 * np.cumsum(np.abs(jv(m, omega))[::-1])[::-1]
        ok = np.flatnonzero(tail <= CHEBYSHEV_TOL)
        want = int(ok[0]) + 1 if ok.size else int(m.size)
        assert _chebyshev_terms(float(omega)) == want, omega


def test_open_loop_run_of_a_model_file_imports_no_scipy(tmp_path):
    """The frequency-domain run of a free-flying model file, in a fresh interpreter."""
    from gustloads.builtin.synthetic import synthetic_model
    from gustloads.model.hdf5 import write_model

    write_model(synthetic_model(n_modes=8, n_boxes=40, n_k=12, n_outputs=3, n_mach=1,
                                n_rigid=2), tmp_path / "m.h5")
    (tmp_path / "d.yaml").write_text(textwrap.dedent("""\
        format: gustloads-deck/1
        name: no-scipy
        model: m.h5
        flight: {mach: 0.1, tas_mps: 50.0, density_kgm3: 0.3}
        gusts:
          - {kind: discrete, gradient_m: [9.0, 30.0], amplitude_mps: 1.0}
          - {kind: continuous, spectrum: von-karman, scale_m: 762.0, sigma_mps: 1.0}
        solver: {extrapolation: hold}
        """))
    code = textwrap.dedent(f"""\
        import sys
        from pathlib import Path
        from gustloads.cli import main
        try:
            main(["run", {str(tmp_path / "d.yaml")!r}, "-o", {str(tmp_path / "o.h5")!r}, "-q"])
        except SystemExit as e:
            assert e.code in (0, None), e.code
        print("scipy modules:" + ",".join(m for m in sys.modules if m.split(".")[0] == "scipy"))
        """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    assert (tmp_path / "o.h5").exists()
    assert out.stdout.strip().splitlines()[-1] == "scipy modules:", out.stdout


def test_gta_control_laws_carry_no_spurious_near_zero_root(tmp_path):
    """The CS-25 deck at 150 kt EAS, sea level: unscaled QZ put an excused right-half-plane
    heave root at +0.0119-0.0103j 1/s into every eq48 case here; the scaled pencil has
    none (its subsidence root is at -5.0e-4 1/s)."""
    from pathlib import Path

    from gustloads.deck import parse_deck
    from gustloads.results import read_results
    from gustloads.runner import run_deck

    decks = Path(__file__).resolve().parents[2] / "decks"
    text = (decks / "gta_cs25.yaml").read_text()
    text = text.replace("altitude_ft: [0, 5000, 10000, 15000, 20000, 25000, 30000, 35000]",
                        "altitude_ft: [0]").replace("eas_kt: [150, 175, 200, 225, 250]",
                                                    "eas_kt: [150]")
    text = text.replace("n_gradients: 45", "n_gradients: 2")
    d = parse_deck(text, file=str(decks / "gta_cs25.yaml"), base_dir=str(decks))
    assert {c.control for c in d.cases} == {"open-loop", "eq48", "eq48-half"}
    run_deck(d, tmp_path / "o.h5", deck_file=str(decks / "gta_cs25.yaml"), processes=1)
    res = read_results(tmp_path / "o.h5")
    warnings = np.asarray(res.cases["warnings"]).astype(str)
    assert not any("near-zero rigid-body root" in w for w in warnings), warnings
    assert set(np.asarray(res.cases["status"]).astype(str)) == {"ok"}


@pytest.mark.parametrize("law", [None, "eq48", "eq48-half"])
def test_quasi_steady_roots_of_the_gta_laws_equal_qz(law):
    """The linearization on Z2's columns (size ns + |J|, not 2 ns) against QZ's companion.

    The GTA's open loop and its two laws (both halves of the model): all finite roots,
    their backward errors and the near-zero set (the stability count's n_origin) agree.
    """
    from pathlib import Path

    from gustloads.control import assemble
    from gustloads.deck import load_deck
    from gustloads.runner.models import load_model
    from gustloads.solver import open_loop_plant

    deck = load_deck(Path(__file__).resolve().parents[2] / "decks" / "gta_cs25.yaml")
    case = next(c for c in deck.cases if c.control == (law or "open-loop"))
    model = load_model(case.model)
    system = open_loop_plant(model) if law is None else assemble(model, deck.control_laws[law])
    flight = case.flight
    V, q = flight.tas_mps, flight.q_pa
    aero = model.aero_for_mach(flight.aero_set_mach, case.solver.mach_tolerance)
    rm = rigid.rigid_modes(model.structure)
    rho = rigid.near_zero_radius(model, V, rm)
    coeffs, ia0 = rigid.quasi_steady_coefficients(model, aero, rho * model.reference_length / V)
    Z0, Z1, Z2 = rigid.matrix_polynomial(model, system, coeffs, ia0, q, V, rho)
    cols = np.count_nonzero(np.any(Z2 != 0, axis=0))
    assert cols < system.ns  # the linearization is smaller than the companion form
    n_near = _model_roots_equal_qz(Z0, Z1, Z2, rho)
    assert n_near >= 2
    # the kinematic rows v = s xi eliminated first (pencil_roots): the same roots and vectors
    red = rigid._kinematic_reduction(Z0, Z1, Z2)
    # v = s xi and the actuators' and controllers' companion chains: at least n rows go
    assert red is not None and red[4].shape[0] <= system.ns - model.structure.n
    assert _model_roots_equal_qz(Z0, Z1, Z2, rho, roots=rigid.pencil_roots) == n_near


def test_real_roots_of_a_real_pencil_are_real():
    """The complex eigensolver leaves a real root rounding in its imaginary part; it is dropped.

    Otherwise a note names a round-off frequency (1e-13 Hz) for a real rigid-body root.
    """
    rng = np.random.default_rng(5)
    Z0, Z1, Z2 = (Z.real.astype(complex) for Z in _pencil(rng))
    scale = 0.05
    lam, _ = rigid.pencil_roots(Z0, Z1, Z2, scale)
    ref, _ = rigid._qz_roots(Z0.real, Z1.real, Z2.real, scale)
    n_real = np.count_nonzero(np.isfinite(ref) & (ref.imag == 0) & (np.abs(ref) < 1e8))
    assert n_real >= 3  # the two at 0 and more
    assert np.count_nonzero(lam.imag == 0) == n_real
    assert np.all((lam.imag == 0) | (np.abs(lam.imag) > rigid.ZERO_ROOT * scale))
