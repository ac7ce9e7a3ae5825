"""Free-flying aircraft: round-off rigid-body modes, near-zero roots and drift (issue 13).

Two models with rigid-body stiffness of round-off size and of both signs:

* the synthetic free-flying aircraft (``gustloads.builtin.free_flying``): six rigid
  modes (lateral ones included), full-span strip aerodynamics on 32 k from 0 to 8
  with spurious entries in the rigid translation columns;
* builtin:gta with its exact zero rigid stiffness replaced by round-off of either
  sign and spurious k = 0 entries in the heave column.

Both solve ``ok`` by default. The references are the same solver with a fixed long
window (peaks converged to ~1e-6 there); the frequency-domain refusals of real
instabilities (flutter, divergence, an unstable aircraft, an unstable control law)
stay, each with its named root.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gustloads.builtin import load_builtin
from gustloads.builtin.free_flying import free_flying_model
from gustloads.builtin.typical_section import TypicalSectionParams, make_model
from gustloads.deck import load_deck, parse_deck
from gustloads.directions import family_model
from gustloads.errors import DeckError
from gustloads.jobs import Case, ContinuousGust, DiscreteGust, FlightCondition, SolverSettings
from gustloads.model import Outputs, Structure
from gustloads.rigid import rigid_modes
from gustloads.runner import Job, run_cases, run_job
from gustloads.solver import continuous_responses, discrete_responses, output_names, stability

WINDOW_TOL = 2e-3
"""Default window against a fixed long window (issue 13: 0.2 %)."""
LONG_WINDOW_S = 200.0
MAX_FRF_PER_CONDITION = 2
GRADIENTS = (9.0, 20.0, 40.0, 60.0, 80.0, 107.0)
FF_FLIGHT = FlightCondition(mach=0.2, tas_mps=70.0, density_kgm3=1.225)
GTA_FLIGHT = FlightCondition(mach=0.3, tas_mps=120.0, density_kgm3=1.225)


def _gta_round_off(sign: float) -> object:
    # the symmetric half of builtin:gta (its vertical-gust model, issue 15): heave and pitch
    g = family_model(load_builtin("gta"), ["vertical"])
    st = g.structure
    K = st.K_hh.copy()
    K[0, 0] = sign * 1e-9 * st.M_hh[0, 0]  # heave: w ~ 5e-6 Hz
    K[1, 1] = -sign * 3e-10 * st.M_hh[1, 1]  # pitch
    a = g.aero[0]
    Q = a.Q_hh.copy()
    Q[:, :, 0] += 1e-7 * np.abs(Q[0]).max() * np.random.default_rng(1).standard_normal((1, 9))
    return replace(g, structure=Structure(st.M_hh, st.B_hh, K, st.mode_names),
                   aero=(replace(a, Q_hh=Q),))


MODELS = {
    "free-flying": lambda: free_flying_model(),
    "free-flying-positive-K": lambda: free_flying_model(
        rigid_frequency_hz=[3e-6, 1e-5, 2e-7, 4e-6, 1e-7, 7e-6], seed=3),
    "free-flying-negative-K": lambda: free_flying_model(
        rigid_frequency_hz=[-3e-6, -1e-5, -2e-7, -4e-6, -1e-7, -7e-6], seed=4),
    "gta-round-off+": lambda: _gta_round_off(1.0),
    "gta-round-off-": lambda: _gta_round_off(-1.0),
}


def _flight(name):
    return GTA_FLIGHT if name.startswith("gta") else FF_FLIGHT


@pytest.fixture(scope="module", params=sorted(MODELS))
def case(request):
    return request.param, MODELS[request.param]()


def test_round_off_rigid_stiffness_has_both_signs(case):
    name, model = case
    rm = rigid_modes(model.structure)
    w2 = rm.omega2[rm.rigid]
    assert w2.size == (2 if name.startswith("gta") else 6)
    assert np.all(w2 != 0) and np.all(np.sqrt(np.abs(w2)) / (2 * np.pi) < 1e-4)
    if name in ("free-flying", "gta-round-off+", "gta-round-off-"):
        assert (w2 < 0).any() and (w2 > 0).any()


def test_stable_by_default(case):
    name, model = case
    st = stability(model, _flight(name))
    assert st.n_unstable == 0, st.reason()
    assert st.residual < 0.1


def test_default_window_matches_a_fixed_long_window(case):
    name, model = case
    fl = _flight(name)
    gusts = [DiscreteGust(h, 1.0) for h in GRADIENTS]
    resp, frf, grid, n_frf, warns = discrete_responses(model, fl, gusts, SolverSettings())
    assert n_frf <= MAX_FRF_PER_CONDITION
    assert grid.T < LONG_WINDOW_S
    assert not any("not decayed" in w for w in warns), warns
    ref, _, _, _, _ = discrete_responses(model, fl, gusts,
                                         SolverSettings(time_window_s=LONG_WINDOW_S))
    ok = ~frf.drift
    for a, b in zip(resp, ref):
        for field in ("peak_max", "peak_min"):
            x, y = getattr(a.peaks, field)[ok], getattr(b.peaks, field)[ok]
            scale = np.maximum(np.abs(b.peaks.peak_max[ok]), np.abs(b.peaks.peak_min[ok]))
            np.testing.assert_array_less(np.abs(x - y), WINDOW_TOL * scale + 1e-300)


def test_free_flying_default_window_takes_one_frf():
    model = MODELS["free-flying"]()
    gusts = [DiscreteGust(h, 1.0) for h in GRADIENTS]
    _, _, grid, n_frf, _ = discrete_responses(model, FF_FLIGHT, gusts, SolverSettings())
    assert n_frf == 1 and grid.T < 60.0


def test_drifting_outputs_are_nan_and_named_discrete_and_continuous():
    model = MODELS["free-flying"]()
    names = model.outputs.names
    drift = {"cg_heave", "yaw_angle"}
    idx = [names.index(n) for n in drift]
    resp, frf, _, _, warns = discrete_responses(model, FF_FLIGHT, [DiscreteGust(30.0, 1.0)],
                                                SolverSettings())
    assert np.isnan(resp[0].peaks.peak_max[idx]).all()
    assert np.isfinite(np.delete(resp[0].peaks.peak_max, idx)).all()
    assert any("rigid-body drift" in w and all(n in w for n in drift) for w in warns)
    # a tabulated PSD that is non-zero at 0 Hz, and von Karman
    tab = ContinuousGust(spectrum="tabulated", psd_omega=(0.0, 10.0, 100.0),
                         psd_values=(1.0, 0.5, 0.0))
    stats, _, _, warns = continuous_responses(model, FF_FLIGHT, [ContinuousGust(), tab],
                                              SolverSettings())
    for s in stats:
        assert np.isnan(s.rms[idx]).all() and np.isfinite(np.delete(s.rms, idx)).all()
    assert any("rigid-body drift" in w and all(n in w for n in drift) for w in warns)


def test_free_plunge_displacement_drifts_on_every_grid():
    """The fault of issue 13: a table starting above k = 0 gave the free plunge a false
    steady stiffness, and its displacement a finite rms."""
    p = TypicalSectionParams(a=-0.7, x_alpha=0.0, f_h_hz=0.0, f_alpha_hz=3.0)
    base = make_model(p, k=np.linspace(0.05, 3.0, 60))
    o = base.outputs
    n = base.structure.n
    plunge = np.zeros((1, n))
    plunge[0, 0] = 1.0
    outs = Outputs(o.names + ("plunge",), o.units + ("m",), np.vstack([o.D0, plunge]),
                   np.vstack([o.D1, np.zeros((1, n))]), np.vstack([o.D2, np.zeros((1, n))]))
    a = base.aero[0]
    pad = lambda t: None if t is None else np.concatenate(  # noqa: E731
        [t, np.zeros((t.shape[0], 1) + t.shape[2:], t.dtype)], axis=1)
    model = replace(base, outputs=outs, aero=(replace(a, Q_yh=pad(a.Q_yh), Q_yj=pad(a.Q_yj),
                                                      Q_yG=pad(a.Q_yG)),))
    fl = FlightCondition(0.0, 60.0, 1.225)
    tab = ContinuousGust(spectrum="tabulated", psd_omega=(0.0, 50.0), psd_values=(0.1, 0.0))
    settings = SolverSettings(extrapolation="hold")
    stats, _, _, warns = continuous_responses(model, fl, [tab], settings)
    i = model.outputs.names.index("plunge")
    assert np.isnan(stats[0].rms[i]) and np.isfinite(stats[0].rms[:i]).all()
    assert any("plunge" in w and "drift" in w for w in warns)
    assert any("below the first tabulated k" in w for w in warns)
    resp, _, _, _, _ = discrete_responses(model, fl, [DiscreteGust(20.0, 1.0)], settings)
    assert np.isnan(resp[0].peaks.peak_max[i])


# --------------------------------------------------------------------------- still refused


def test_flutter_and_divergence_stay_refused_with_named_roots():
    ts = make_model()
    st = stability(ts, FlightCondition(0.0, 150.0, 1.225))  # above V_F = 138.7 m/s
    assert st.n_unstable == 2
    (r,) = st.unstable
    assert 5.0 < abs(r.s.imag) / (2 * np.pi) < 8.0  # the flutter frequency, ~6.4 Hz
    assert "growth rate" in st.reason() and "Hz" in st.reason()
    st = stability(ts, FlightCondition(0.0, 200.0, 1.225))  # and above V_D = 177.7 m/s
    assert st.n_unstable == 3
    # the divergence root is real; off the axis the g-method continuation of Theodorsen-type
    # tables places it only roughly (the count is exact): a growth-dominated root
    assert any(0 <= abs(r.s.imag) < r.s.real for r in st.unstable)


def test_an_aircraft_unstable_in_pitch_stays_refused():
    model = free_flying_model(tail_lift=0.0)
    st = stability(model, FF_FLIGHT)
    assert st.n_unstable >= 1
    assert st.static_min < 0
    assert any(r.s.real > st.radius for r in st.unstable)
    assert "static stiffness" in st.reason()


# --------------------------------------------------------------------------- runner and deck


DECK = Path(__file__).resolve().parents[2] / "decks" / "free_flying.yaml"


def test_free_flying_deck_runs_ok_by_default():
    deck = load_deck(DECK)
    results = [r for rs in run_cases(deck.cases) for r in rs]
    assert [r.status for r in results] == ["ok"] * len(deck.cases)
    assert sum(r.n_frf for r in results) == 2  # one discrete FRF, one PSD FRF
    names = output_names(load_builtin("free-flying"))[0]
    for r in results:
        assert any("treated as at s = 0" in w for w in r.warnings)
        assert any("rigid-body drift" in w and "cg_heave" in w for w in r.warnings)
        vals = r.peak_max if r.rms is None or np.isnan(r.rms).all() else r.rms
        assert np.isnan(vals[names.index("cg_heave")])
        assert np.isfinite(vals[names.index("right_root_bending")])


def test_solver_stability_refuse_or_warn():
    fast = FlightCondition(0.0, 150.0, 1.225)  # above the flutter speed
    base = Case(0, "d", "builtin:typical-section", fast, DiscreteGust(10.0, 1.0))
    (r,) = run_job(Job((base,), None))
    assert r.status == "unstable" and r.n_unstable == 2
    assert "growth rate" in r.error and "Hz" in r.error and "no valid load" in r.error
    warn = replace(base, solver=SolverSettings(stability="warn"))
    (r,) = run_job(Job((warn,), None))
    assert r.status == "ok" and r.n_unstable == 2 and np.isfinite(r.peak_max).all()
    assert any("solver.stability: warn" in w and "growth rate" in w for w in r.warnings)


def test_deck_key_solver_stability(tmp_path):
    text = DECK.read_text()
    deck = parse_deck(text + "solver:\n  stability: warn\n", base_dir=DECK.parent)
    assert {c.solver.stability for c in deck.cases} == {"warn"}
    assert {c.solver.stability for c in load_deck(DECK).cases} == {"refuse"}
    with pytest.raises(DeckError, match=r"stability.*refuse.*warn"):
        parse_deck(text + "solver:\n  stability: ignore\n", base_dir=DECK.parent)
