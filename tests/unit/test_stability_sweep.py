"""The stability count's contour: the axis grid shared by control laws, the arc's polynomial.

The argument principle counts exactly only if no phase step between samples hides a
root: the grid's ratio is never coarser than STABILITY_POINTS samples over the system's
own range, and a 4x denser sweep gives the same counts and roots (GTA laws past flutter).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gustloads import rigid, solver
from gustloads.aero import interpolate_aero
from gustloads.builtin.free_flying import free_flying_model
from gustloads.builtin.typical_section import TypicalSectionParams, make_model
from gustloads.control import Actuator, ControlLaw, StateSpace, assemble
from gustloads.deck import load_deck
from gustloads.jobs import FlightCondition
from gustloads.runner.models import load_model, solved_on

ARC_TOL = 1e-12
"""The quasi-steady system matrix from its three coefficients against its direct assembly on
the arc |s| = rho, relative to the largest entry (rounding of the coefficients' differences)."""
DENSE = 4
"""The reference sweep has DENSE times the points (and a DENSE times finer refinement)."""
LOCATED_TOL = 1e-9
"""Located roots (g-method iteration, independent of the sweep) of the two sweeps, relative."""

DECK = Path(__file__).resolve().parents[2] / "decks" / "gta_cs25.yaml"


@pytest.fixture(scope="module")
def gta():
    deck = load_deck(DECK)
    model = solved_on(load_model("builtin:gta"), None, [0.0])
    laws = {name: solved_on(load_model("builtin:gta"), deck.control_laws[name], [0.0])
            for name in ("eq48", "eq48-half")}
    systems = {None: None} | {n: assemble(m, deck.control_laws[n]) for n, m in laws.items()}
    return model, laws, systems


def _arc_check(model, system, V, rho_air):
    flight = FlightCondition(mach=0.3, tas_mps=V, density_kgm3=rho_air)
    sysm = solver.open_loop_plant(model) if system is None else system
    rm = rigid.rigid_modes(model.structure)
    rho = rigid.near_zero_radius(model, V, rm)
    aero = model.aero[0]
    coeffs, ia0 = rigid.quasi_steady_coefficients(model, aero, rho * model.reference_length / V)
    P0, P1, P2 = rigid.matrix_polynomial(model, sysm, coeffs, ia0, flight.q_pa, V, rho)
    s = rho * np.exp(1j * np.linspace(0.0, np.pi / 2, solver.ARC_POINTS))
    direct = rigid.system_matrix(model, sysm, coeffs, ia0, s, flight.q_pa, V)
    poly = P0 + s[:, None, None] * (P1 + s[:, None, None] * P2)
    return np.max(np.abs(poly - direct)) / np.max(np.abs(direct))


def test_arc_polynomial_equals_the_assembled_matrix(gta):
    model, laws, systems = gta
    assert _arc_check(model, None, 120.0, 0.9) <= ARC_TOL
    for name, m in laws.items():
        assert _arc_check(m, systems[name], 120.0, 0.9) <= ARC_TOL
    assert _arc_check(free_flying_model(), None, 70.0, 1.225) <= ARC_TOL


def test_axis_grid_is_shared_by_the_laws_and_never_coarser():
    rho, w_ref = 0.02, 1e4
    seen = []

    def f(x):
        seen.append(x)
        return np.zeros(x.size), np.zeros(x.size)

    grids = [solver._axis_grid(rho, w_ref, w_top, f)[0] for w_top in (w_ref, 3e4, 1e6)]
    n = solver.STABILITY_POINTS
    for g, w_top in zip(grids, (w_ref, 3e4, 1e6)):
        np.testing.assert_array_equal(g[:n], grids[0][:n])  # bitwise: the caches' keys
        assert g[-1] >= w_top * (1 - 1e-12) and np.all(np.diff(g) > 0)
        ratio = np.max(g[1:] / g[:-1])
        assert ratio <= (w_top / rho) ** (1 / (n - 1)) * (1 + 1e-12)
    # the shared part is evaluated alone (its arrays are those of every law)
    np.testing.assert_array_equal(seen[0], grids[0][:n])


def _counts(model, system, flight, locate):
    st = solver.stability(model, flight, system, mach_tolerance=1.0, locate=locate)
    return (st.n_unstable, st.n_origin, np.array([r.s for r in st.unstable]), st.notes())


@pytest.mark.parametrize("V,laws,locate", [
    (350.0, ("eq48",), False),
    pytest.param(350.0, (None, "eq48", "eq48-half"), True, marks=pytest.mark.slow),
    pytest.param(500.0, (None, "eq48", "eq48-half"), True, marks=pytest.mark.slow)])
def test_counts_equal_a_denser_sweep(gta, monkeypatch, V, laws, locate):
    """Past flutter (2 to 9 roots in the right half-plane): the same counts and located roots."""
    model, family, systems = gta
    flight = FlightCondition(mach=0.3, tas_mps=V, density_kgm3=1.225)
    cases = [(model if n is None else family[n], systems[n]) for n in laws]
    got = [_counts(m, s, flight, locate) for m, s in cases]
    assert sum(g[0] for g in got) > 0
    refine = solver._refined

    def finer(f, x, values=None, tol=np.pi / 4, geometric=True):
        return refine(f, x, values, tol / DENSE, geometric)

    monkeypatch.setattr(solver, "STABILITY_POINTS", DENSE * solver.STABILITY_POINTS)
    monkeypatch.setattr(solver, "_refined", finer)
    for (m, s), g in zip(cases, got):
        n, n_origin, roots, notes = _counts(m, s, flight, locate)
        assert (n, n_origin, notes) == (g[0], g[1], g[3])
        assert roots.shape == g[2].shape
        np.testing.assert_allclose(roots, g[2], rtol=LOCATED_TOL, atol=0.0)


ARC_PHASE_TOL = 1e-9
"""The arc's change of phase from the roots against a sampled sweep (radians): the sampled
sum is exact once no step exceeds pi/4, up to rounding of the roots and the determinants."""
ARC_PHASE_PRODUCT_TOL = 1e-8
"""The same for a product of 40 random root factors (radians): its rounding grows with them."""


def _sampled_arc(det, rho, n=4096):
    """Change of arg det(s) along s = rho e^(i theta), theta 0 -> pi/2, from n samples."""
    th = np.unwrap(np.angle(det(rho * np.exp(1j * np.linspace(0.0, np.pi / 2, n)))))
    assert np.max(np.abs(np.diff(th))) < np.pi / 4  # the samples resolve the phase
    return th[-1] - th[0]


def test_arc_phase_change_of_placed_roots_equals_a_dense_sweep():
    """Roots inside the disk (near the arc, in the chord's segment, at 0), on the circle off
    the quarter, outside near the arc and far: each term against the sampled product."""
    rho = 0.3
    placed = [0.0, 0.1 - 0.05j, 0.95 * rho * np.exp(0.7j), 0.9 * rho * np.exp(0.1j),
              rho * np.exp(2.5j), rho * np.exp(-0.4j), 1.05 * rho * np.exp(0.8j),
              1.02 * rho, -5.0, 3.0 + 40.0j, -0.5 * rho]
    for lam in placed:
        want = _sampled_arc(lambda s, lam=lam: s - lam, rho, 1 << 16)
        assert abs(rigid.arc_phase_change(np.array([lam]), rho) - want) <= ARC_PHASE_TOL, lam
    rng = np.random.default_rng(7)
    lam = rho * rng.uniform(0.0, 3.0, 40) * np.exp(2j * np.pi * rng.uniform(size=40))
    want = _sampled_arc(lambda s: np.prod(s[:, None] - lam[None, :], axis=1), rho, 1 << 16)
    assert abs(rigid.arc_phase_change(lam, rho) - want) <= ARC_PHASE_PRODUCT_TOL
    # a root at an end of the arc: no value (the count then samples)
    assert np.isnan(rigid.arc_phase_change(np.array([1j * rho]), rho))


@pytest.mark.parametrize("seed", range(4))
def test_arc_phase_change_of_a_pencil_equals_its_sampled_determinant(seed):
    """Random real quadratic pencils with roots in and around the disk: the roots (by
    pencil_roots, and by QZ) give the sampled change of arg det P(s) on the arc."""
    rng = np.random.default_rng(seed)
    n, rho = 6, 0.05
    Z0 = rng.standard_normal((n, n)) * rho * rho
    Z1 = rng.standard_normal((n, n)) * rho
    Z2 = rng.standard_normal((n, n))
    def det(s):
        return np.linalg.det(Z0[None] + s[:, None, None] * Z1[None]
                             + (s * s)[:, None, None] * Z2[None])
    want = _sampled_arc(det, rho)
    for roots in (rigid.pencil_roots, rigid._qz_roots):
        lam, _ = roots(Z0 + 0j, Z1 + 0j, Z2 + 0j, rho)
        assert lam.size == 2 * n
        assert np.count_nonzero(np.abs(lam) < rho) > 0  # some inside the disk
        assert abs(rigid.arc_phase_change(lam, rho) - want) <= ARC_PHASE_TOL


@pytest.mark.parametrize("V", [120.0, 350.0])
def test_arc_from_roots_equals_the_sampled_arc_of_the_gta_laws(gta, V):
    """The stability count's arc (open loop and both laws; past flutter at 350 m/s): the
    roots' change against DENSE times the former ARC_POINTS samples, refined to pi/(4 DENSE)."""
    model, laws, systems = gta
    flight = FlightCondition(mach=0.3, tas_mps=V, density_kgm3=1.225)
    for name in (None, "eq48", "eq48-half"):
        m = model if name is None else laws[name]
        sysm = solver.open_loop_plant(m) if systems[name] is None else systems[name]
        rm = rigid.rigid_modes(m.structure)
        rho = rigid.near_zero_radius(m, V, rm)
        a = V / m.reference_length
        coeffs, ia0 = rigid.quasi_steady_coefficients(m, m.aero[0], rho * m.reference_length / V)
        P = rigid.matrix_polynomial(m, sysm, coeffs, ia0, flight.q_pa, V, rho)

        def arc(theta, rho=rho, P=P, ns=sysm.ns, a=a):
            s = rho * np.exp(1j * theta)
            sign, _ = np.linalg.slogdet(P[0] + s[:, None, None] * (P[1] + s[:, None, None]
                                                                    * P[2]))
            return np.angle(sign) - ns * np.angle(s + a), np.zeros(s.size)

        _, tha, _ = solver._refined(arc, np.linspace(0.0, np.pi / 2, DENSE * solver.ARC_POINTS),
                                    tol=np.pi / (4 * DENSE), geometric=False)
        sampled = np.sum(solver._wrapped(np.diff(tha)))
        lam, _ = rigid.polynomial_roots(m, sysm, coeffs, ia0, flight.q_pa, V, rho)
        exact = rigid.arc_phase_change(lam, rho) - sysm.ns * np.arctan2(rho, a)
        assert abs(exact - sampled) <= ARC_PHASE_TOL, name


def test_sampled_arc_where_the_roots_give_no_value(gta, monkeypatch):
    """Past flutter: the count with the arc sampled (a root at an end of the arc would make the
    roots' formula NaN) equals the count from the roots."""
    model, laws, systems = gta
    flight = FlightCondition(mach=0.3, tas_mps=350.0, density_kgm3=1.225)
    got = solver.stability(laws["eq48"], flight, systems["eq48"], mach_tolerance=1.0,
                           locate=False)
    monkeypatch.setattr(rigid, "arc_phase_change", lambda lam, rho: float("nan"))
    sampled = solver.stability(laws["eq48"], flight, systems["eq48"], mach_tolerance=1.0,
                               locate=False)
    assert got.n_unstable > 0
    assert (sampled.n_unstable, sampled.notes()) == (got.n_unstable, got.notes())
    assert sampled.n_points > got.n_points  # the arc's samples
    assert abs(sampled.residual - got.residual) <= ARC_PHASE_TOL


TAIL_TOL = 1e-8
"""The frozen system's tail (radians) against its sampled phase out to 1e6 times its
largest eigenvalue (the phase left there, below 1e-6 rad per root, read off the last
sample's principal value)."""


@pytest.mark.parametrize("seed", range(3))
def test_frozen_tail_equals_the_sampled_phase_of_the_frozen_system(seed):
    """det(i w I - A) / (i w + a)^ns from w0 to infinity: stable and unstable roots below
    and above w0, lightly damped ones near the axis; None for a root on the axis above w0
    or a sampled phase at w0 that is not the eigenvalues'."""
    rng = np.random.default_rng(seed)
    ns, w0, a = 12, 40.0, 25.0
    lam = np.concatenate([rng.uniform(-30, 10, ns // 2) + 1j * rng.uniform(0, 120, ns // 2),
                          [-0.3 + 45.0j, 0.2 + 35.0j]])
    lam = np.concatenate([lam, lam.conj()])[:ns]
    ns = lam.size
    w = np.geomspace(w0, 1e6 * np.max(np.abs(lam)), 200000)
    ph = (np.sum(np.angle(1j * w[:, None] - lam[None, :]), axis=1)
          - ns * np.angle(1j * w + a))
    assert np.max(np.abs(solver._wrapped(np.diff(ph)))) < np.pi / 4
    sampled = np.sum(solver._wrapped(np.diff(ph))) + float(solver._wrapped(-ph[-1]))
    tail = solver._frozen_tail(lam, w0, float(ph[0]), ns, a)
    assert tail is not None and abs(tail - sampled) <= TAIL_TOL
    assert solver._frozen_tail(lam, w0, float(ph[0]) + 1e-3, ns, a) is None
    on_axis = lam.copy()
    on_axis[0] = 60.0j
    assert solver._frozen_tail(on_axis, w0, float(ph[0]), ns, a) is None


@pytest.mark.parametrize("V", [120.0, 350.0, 500.0])
def test_frozen_tail_gives_the_sampled_counts_of_the_gta_laws(gta, monkeypatch, V):
    """Open loop and both laws, below and past flutter: the count with the tail from the
    frozen system's eigenvalues equals the count sampled to TOP_MARGIN times them (the
    former sweep), and its winding is an integer to rounding (the sampled one leaves the
    phase beyond its top: up to 0.04 on the CS-25 deck)."""
    model, laws, systems = gta
    flight = FlightCondition(mach=0.3, tas_mps=V, density_kgm3=1.225)
    cases = [(model, None)] + [(laws[n], systems[n]) for n in ("eq48", "eq48-half")]
    got = [solver.stability(m, flight, s, mach_tolerance=1.0, locate=False) for m, s in cases]
    monkeypatch.setattr(solver, "_frozen_tail", lambda *a: None)
    for (m, s), g in zip(cases, got):
        sampled = solver.stability(m, flight, s, mach_tolerance=1.0, locate=False)
        assert (g.n_unstable, g.n_origin) == (sampled.n_unstable, sampled.n_origin)
        assert g.residual <= 1e-9 and g.n_points < sampled.n_points
    if V > 120.0:
        assert sum(g.n_unstable for g in got) > 0


# ------------------------------------------------------------- the closed loop's det-only path

LOOP_DET_TOL = 1e-10
"""Phase (radians) and log|det| of the closed loop's det-only path (det F det Zc) against the
dense determinant of the full first-order system where the path is used (measured: 8.3e-13
rad and 9.2e-13 over the 111 flight points of a GTA sweep, eq48 and fin-damper)."""
WA = 2 * np.pi * 25.0
ACT = Actuator("flap_act", ("flap",), (WA**3,), (1.0, 3 * WA, 3 * WA**2, WA**3))
FLAP_LAWS = [
    (StateSpace.from_tf([0.002], [0.05, 1.0]), ("plunge_acc",)),
    (StateSpace.from_tf([0.01, 0.0], [1.0, 0.0, 100.0**2]), ("plunge_acc",)),  # pole at 100i
    (StateSpace.from_tf([0.5], [0.02, 1.0]), ("flap.rate",)),
    (StateSpace.from_tf([0.3], [0.02, 1.0]), ("flap.delta",)),
    (StateSpace.from_tf([1e-4], [0.02, 1.0]), ("flap.acc",)),
    (StateSpace(A=[[-20.0]], B=[[1.0, 0.5]], C=[[0.002]], D=[[0.0, 0.001]]),
     ("plunge_acc", "flap.rate")),
]


class _Dense:
    """A closed loop offering only its full first-order matrices (the dense determinant)."""

    def __init__(self, system):
        self.system = system
        self.ns = system.ns

    def assemble_matrices(self, *args):
        return self.system.assemble_matrices(*args)


def _loop_against_dense(model, system, flight, w):
    """Largest phase and log|det| differences of the path against the dense, and ok."""
    aero = model.aero_for_mach(flight.aero_set_mach, 1.0)
    L, V, q = model.reference_length, flight.tas_mps, flight.q_pa
    k = w * L / V
    ia = solver._count_aero(aero, k, "spline")
    th, la, ok = solver._loop_log_det(model, system, aero, ia, w, q)
    full = interpolate_aero(aero, k, L=L, x0=0.0, extrapolation="hold", gust=False)
    thd, lad = solver._log_det(model, _Dense(system), full, w, q, V)
    dth = np.abs(solver._wrapped(th - thd))[ok]
    return float(dth.max(initial=0.0)), float(np.abs(la - lad)[ok].max(initial=0.0)), ok


@pytest.mark.parametrize("controller,sensors", FLAP_LAWS)
def test_loop_det_path_equals_the_dense_determinant_of_the_flap_laws(controller, sensors):
    """Output and surface sensors, one and two of them, a controller pole on the axis (at
    w = 100 exactly, where the loop's own transfer is infinite): phase and magnitude where
    the path is used, which is nearly everywhere (past flutter at 160 m/s the high-gain
    acceleration feedback leaves about 6 % of the points to the dense determinant)."""
    m = make_model(TypicalSectionParams(), flap=True)
    system = assemble(m, ControlLaw("c", (ACT,), sensors, controller))
    assert solver._count_path(m, system) == "loop"
    w = np.sort(np.concatenate([np.geomspace(0.05, 3000.0, 400), [100.0]]))
    for V in (60.0, 100.0, 160.0):
        dth, dla, ok = _loop_against_dense(m, system, FlightCondition(0.0, V, 1.225), w)
        assert ok.mean() >= 0.9 and ok[w == 100.0].all()
        assert dth <= LOOP_DET_TOL and dla <= LOOP_DET_TOL


def test_loop_det_path_equals_the_dense_determinant_of_the_gta_laws(gta):
    """eq48 and eq48-half below and past flutter, fin-damper on the lateral family: on the
    count's grid, to 100 times the table's top."""
    _, laws, systems = gta
    lateral = load_deck(DECK.parent / "gta_lateral.yaml").control_laws["fin-damper"]
    fam = solved_on(load_model("builtin:gta"), lateral, [90.0])
    cases = [(laws[n], systems[n]) for n in ("eq48", "eq48-half")] + [
        (fam, assemble(fam, lateral))]
    for V in (120.0, 350.0):
        flight = FlightCondition(mach=0.3, tas_mps=V, density_kgm3=1.225)
        for m, system in cases:
            top = m.aero[0].k[-1] * V / m.reference_length
            w = np.geomspace(rigid.near_zero_radius(m, V), 100.0 * top, 800)
            dth, dla, ok = _loop_against_dense(m, system, flight, w)
            assert ok.mean() >= 0.99 and dth <= LOOP_DET_TOL and dla <= LOOP_DET_TOL


def test_loop_det_path_leaves_a_singular_open_loop_to_the_dense_determinant():
    """Without air and damping F = K - w^2 M is singular at the natural frequencies, where
    the closed loop (a flap deflection fed back) is not: the path refuses those points
    (F's Hadamard ratio), and the count's determinant there is the dense one."""
    m = make_model(TypicalSectionParams(zeta_h=0.0, zeta_alpha=0.0), flap=True)
    controller, sensors = FLAP_LAWS[0]
    system = assemble(m, ControlLaw("c", (ACT,), sensors, controller))
    flight = FlightCondition(0.0, 100.0, 1e-30)
    st = m.structure
    wn = np.sqrt(np.linalg.eigvals(np.linalg.solve(st.M_hh, st.K_hh)).real)
    w = np.sort(np.concatenate([np.geomspace(1.0, 300.0, 100), wn]))
    _, _, ok = _loop_against_dense(m, system, flight, w)
    assert not ok[np.isin(w, wn)].any() and ok.sum() >= 100
    aero = m.aero[0]
    k = w * m.reference_length / 100.0
    th, la = solver._count_log_det(m, system, "loop", aero, k, w, flight.q_pa, 100.0, "spline")
    full = interpolate_aero(aero, k, L=m.reference_length, x0=0.0, extrapolation="hold",
                            gust=False, lazy_hh=True)
    thd, lad = solver._log_det(m, system, full, w, flight.q_pa, 100.0)
    at = np.isin(w, wn)
    np.testing.assert_array_equal(th[at], thd[at])
    np.testing.assert_array_equal(la[at], lad[at])


def _count(model, system, flight):
    st = solver.stability(model, flight, system, mach_tolerance=1.0, locate=False)
    return st.n_unstable, st.n_origin, st.notes(), st.residual


@pytest.mark.parametrize("V", [120.0, 350.0, 500.0])
def test_counts_of_the_det_paths_equal_the_dense_counts(gta, monkeypatch, V):
    """Open loop, eq48 and eq48-half, below and past flutter, and the flap laws: the same
    counts, notes and (to rounding) residuals as with every determinant dense."""
    model, laws, systems = gta
    flight = FlightCondition(mach=0.3, tas_mps=V, density_kgm3=1.225)
    flap = make_model(TypicalSectionParams(), flap=True)
    cases = ([(model, None)] + [(laws[n], systems[n]) for n in ("eq48", "eq48-half")]
             + [(flap, assemble(flap, ControlLaw("c", (ACT,), s, c))) for c, s in FLAP_LAWS])
    flights = [flight] * 3 + [FlightCondition(0.0, V / 3, 1.225)] * len(FLAP_LAWS)
    got = [_count(m, s, f) for (m, s), f in zip(cases, flights)]
    monkeypatch.setattr(solver, "_count_path", lambda model, system: None)
    for (m, s), f, g in zip(cases, flights, got):
        d = _count(m, s, f)
        assert g[:3] == d[:3] and abs(g[3] - d[3]) <= 1e-9
    if V > 120.0:
        assert sum(g[0] for g in got) > 0


def test_a_speed_whose_near_zero_radius_underflows_fails_its_cases_with_the_reason():
    """V = 1e-300 m/s (a deck validate accepts): rho^2 underflows, so the count refuses with
    a SolveError naming the speed, and the job's cases fail with it; no 0/0 on the way."""
    import warnings

    from gustloads.deck import parse_deck
    from gustloads.errors import SolveError
    from gustloads.runner.plan import plan
    from gustloads.runner.solve_job import run_job

    model = make_model(TypicalSectionParams())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(SolveError, match="flight speed 1e-300 m/s is too low"):
            solver.stability(model, FlightCondition(0.0, 1e-300, 1.0))
        deck = parse_deck("format: gustloads-deck/1\nname: slow\nmodel: builtin:typical-section"
                          "\nflight: {mach: 0.0, tas_mps: 1.0e-300, density_kgm3: 1.0}\n"
                          "gusts:\n  - {kind: discrete, gradient_m: 10.0, amplitude_mps: 1.0}\n",
                          file="slow.yaml")
        (res,) = run_job(plan(deck.cases, deck.control_laws)[0])
    assert res.status == "failed" and "near-zero radius" in res.error
    assert "internal error" not in res.error
