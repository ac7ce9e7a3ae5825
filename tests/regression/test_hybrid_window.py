"""The hybrid method's forcing window (seed Eq. 40; issue 19, the reviewer's lyap.yaml).

The exact gust forcing F^-1(Q_hG W) of tabulated, interpolated aerodynamics is not exactly
causal: it is already about 1e-3 of its peak where no surface has met the gust yet. The
periodic transform wraps that precursor into the window's last tenth, so a longer window
alone never passes the forcing's decay test (on the GTA it ran to 64x, 1.84 M steps, and a
5.7 GiB impulse response). Each doubling now also moves the window's start out; and the
window doublings stop at a memory budget with the "has not decayed" warning, so a response
that truly does not decay is still warned about, within bounded memory.
"""

from pathlib import Path

import numpy as np
import pytest

from gustloads import statespace
from gustloads.builtin.typical_section import TypicalSectionParams, make_model
from gustloads.deck import parse_deck
from gustloads.jobs import DiscreteGust, FlightCondition, SolverSettings
from gustloads.rfa import RfaSettings, fit_model
from gustloads.runner import plan, run_job
from gustloads.solver import TimeGrid, default_time_grid, discrete_responses

GTA_K = np.array([0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.2, 1.5, 1.8, 2.2,
                  2.6, 3.0])
"""The built-in GTA's tabulated reduced frequencies: the typical section tabulated as coarsely
has the GTA's forcing precursor (2e-3 to 8e-3 of the peak at the window start)."""
HYBRID_TOL = 5e-3
"""Hybrid 1-cos peaks vs frequency domain, typical section (as tests/regression/
test_state_space.py's HYBRID_TOL; measured <= 1.9e-3 here: the rational fit on 17 k)."""
GTA_METHOD_TOL = 1e-2
"""GTA: hybrid peaks vs frequency domain (as seed Table 1's TABLE1_TOL; measured <= 0.82 %
on the outputs above 5 % of the largest peak)."""
BIG_PEAK = 0.05
"""Outputs compared across methods: those whose peak exceeds this fraction of the largest
(the near-zero ones are ringing, not loads)."""
SAME_PEAK_TOL = 1e-9
"""A window capped by the memory budget keeps the peaks of the full window (relative)."""
PRECURSOR_SAME_TOL = 1e-3
"""The wrapped precursor does not change when only the window's end moves (relative)."""

FLIGHT = FlightCondition(mach=0.0, tas_mps=100.0, density_kgm3=1.225)
GUSTS = [DiscreteGust(12.5, 1.0), DiscreteGust(30.0, 1.0)]
SETTINGS = SolverSettings(extrapolation="hold")


@pytest.fixture(scope="module")
def coarse():
    """The typical section on the GTA's k table and its hybrid fit (no gust columns)."""
    model = make_model(TypicalSectionParams(), k=GTA_K)
    return model, fit_model(model, settings=RfaSettings(n_lags=4), gust_columns=False)


def _tail(model, rfa, grid):
    ss = statespace.build_system(model, FLIGHT, rfa, None, hybrid=True)
    aero = model.aero_for_mach(0.0, 1e-6)
    x0 = model.gust_reference_x or 0.0
    return statespace._hybrid_forcing(model, FLIGHT, GUSTS, SETTINGS, grid, aero, x0, ss.nu)


def test_the_forcing_tail_is_a_precursor_that_only_an_earlier_start_removes(coarse):
    """At the first window the forcing's last tenth exceeds the decay tolerance; twice the
    window from the same start leaves it as it was (it is the forcing just before the
    start, wrapped around: no decay can lower it); an earlier start as well passes."""
    model, rfa = coarse
    base = default_time_grid(model, FLIGHT, GUSTS, SETTINGS)
    grid = TimeGrid(base.t0, statespace.HYBRID_WINDOW_FACTOR * base.T, base.fmax_hz)
    t, U, _, _, tail = _tail(model, rfa, grid)
    assert tail > statespace.HYBRID_FORCING_TAIL
    # non-causal: the section meets the gust front at t = 0, yet the forces are not 0 before
    before = t < -0.5 * (t[1] - t[0])
    assert np.max(np.abs(U[before, 1:])) > 1e-4 * np.max(np.abs(U[:, 1:]))
    longer = _tail(model, rfa, TimeGrid(grid.t0, 2 * grid.T, grid.fmax_hz))[4]
    assert longer == pytest.approx(tail, rel=PRECURSOR_SAME_TOL)
    earlier = _tail(model, rfa, TimeGrid(grid.t0 - 0.5 * grid.T, 2 * grid.T, grid.fmax_hz))[4]
    assert earlier <= statespace.HYBRID_FORCING_TAIL


def test_hybrid_on_a_coarse_table_doubles_once_and_agrees_with_the_frequency_domain(coarse):
    """No window warning, one doubling of the forcing window (not six), and the peaks of
    the frequency domain (solved on a window that starts 2 s ahead: decayed, tail 2e-5)."""
    model, rfa = coarse
    run = statespace.hybrid_discrete(model, FLIGHT, GUSTS, SETTINGS, rfa=rfa, keep_time=True)
    assert not [w for w in run.warnings if "has not decayed" in w]
    base = default_time_grid(model, FLIGHT, GUSTS, SETTINGS)
    t = run.responses[0].t
    window = t[-1] - t[0] + (t[1] - t[0])  # (the transform's period: nt samples)
    assert window == pytest.approx(2 * statespace.HYBRID_WINDOW_FACTOR * base.T, rel=1e-9)
    ref, _, _, _, warns = discrete_responses(
        model, FLIGHT, GUSTS, SolverSettings(extrapolation="hold", t_before_s=2.0,
                                             time_window_s=60.0))
    assert not [w for w in warns if "has not decayed" in w]
    for a, b in zip(run.responses, ref):
        pa = np.maximum(np.abs(a.peaks.peak_max), np.abs(a.peaks.peak_min))[:3]
        pb = np.maximum(np.abs(b.peaks.peak_max), np.abs(b.peaks.peak_min))[:3]
        np.testing.assert_allclose(pa, pb, rtol=HYBRID_TOL)


def _undamped():
    """Bad case: the typical section without structural damping in very thin air at 2 m/s:
    roots -4.5e-4 +- 25 i 1/s, an e-folding time of 2200 s: the response truly rings on."""
    model = make_model(TypicalSectionParams(zeta_h=0.0, zeta_alpha=0.0),
                       k=np.linspace(0.0, 4.0, 201))
    rfa = fit_model(model, settings=RfaSettings(n_lags=4), gust_columns=False)
    return model, rfa, FlightCondition(mach=0.0, tas_mps=2.0, density_kgm3=0.01)


def _window(run):
    return [w for w in run.warnings if "has not decayed" in w]


def test_a_truly_ringing_response_is_warned_and_the_memory_budget_caps_its_window(monkeypatch):
    """The window doublings stop after six with the warning; with a memory budget just
    above the first window they stop there, with the warning naming the budget, and the
    peaks (early, in the first window) are the same."""
    model, rfa, flight = _undamped()
    gusts = [DiscreteGust(10.0, 1.0)]
    full = statespace.hybrid_discrete(model, flight, gusts, SolverSettings(), rfa=rfa,
                                      keep_time=True)
    (w,) = _window(full)
    assert "response has not decayed" in w and "6 doublings" in w
    n = full.responses[0].t.size
    ss = statespace.build_system(model, flight, rfa, None, hybrid=True)
    first = n // 2 ** 6  # the window before the response's doublings
    budget = statespace._window_bytes(ss, 1, 2 * first, first) * 1.01
    monkeypatch.setattr(statespace, "WINDOW_MEMORY_BYTES", budget)
    capped = statespace.hybrid_discrete(model, flight, gusts, SolverSettings(), rfa=rfa,
                                        keep_time=True)
    (w,) = _window(capped)
    assert "response has not decayed" in w and "memory budget" in w
    assert capped.responses[0].t.size < n // 8
    for f in ("peak_max", "peak_min"):
        np.testing.assert_allclose(getattr(capped.responses[0].peaks, f),
                                   getattr(full.responses[0].peaks, f), rtol=SAME_PEAK_TOL)


def test_the_memory_budget_stops_the_forcing_doublings_with_the_warning(coarse, monkeypatch):
    """A budget below the doubled forcing window: the forcing keeps its first window and
    the cases carry the forcing's "has not decayed" warning naming the budget."""
    model, rfa = coarse
    ss = statespace.build_system(model, FLIGHT, rfa, None, hybrid=True)
    base = default_time_grid(model, FLIGHT, GUSTS, SETTINGS)
    grid = TimeGrid(base.t0, statespace.HYBRID_WINDOW_FACTOR * base.T, base.fmax_hz)
    n = _tail(model, rfa, grid)[0].size
    monkeypatch.setattr(statespace, "WINDOW_MEMORY_BYTES",
                        1.5 * statespace._window_bytes(ss, len(GUSTS), n, n))
    run = statespace.hybrid_discrete(model, FLIGHT, GUSTS, SETTINGS, rfa=rfa)
    assert any("hybrid gust forcing has not decayed" in w and "memory budget" in w
               for w in run.warnings)


DECKS = Path(__file__).resolve().parents[2] / "decks"
LYAP = """format: gustloads-deck/1
model: builtin:gta
include: include/gta_controls.yaml
control: [open-loop, eq48]
flight: {mach: 0.3, tas_mps: 102.9, density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: [12.0, 50.0], amplitude_mps: 1.0, direction: both}
solver: {method: METHOD, extrapolation: hold}
"""


@pytest.mark.slow  # ~20 s: the runner's GTA fit and four hybrid batches
def test_gta_eq48_hybrid_deck_solves_without_a_runaway_window():
    """The reviewer's deck (open loop and Eq. 48, 12 and 50 m at 102.9 m/s): on d67b313 its
    forcing window ran to 1342 s and its open-loop cases failed for memory; now every case
    is solved, with no window warning, within GTA_METHOD_TOL of the frequency domain."""
    got, ref = ({}, {})
    for method, out in (("hybrid", got), ("frequency-domain", ref)):
        d = parse_deck(LYAP.replace("METHOD", method), base_dir=DECKS)
        for job in plan(d.cases, d.control_laws):
            for r in run_job(job):
                out[r.index] = r
    assert set(got) == set(ref) and len(got) == 8
    for i, a in got.items():
        assert a.status == "ok", a.error
        assert not [w for w in a.warnings if "has not decayed" in w], a.warnings
        b = ref[i]
        pa = np.maximum(np.abs(a.peak_max), np.abs(a.peak_min))
        pb = np.maximum(np.abs(b.peak_max), np.abs(b.peak_min))
        big = np.isfinite(pb) & (pb > BIG_PEAK * np.nanmax(pb))
        np.testing.assert_allclose(pa[big], pb[big], rtol=GTA_METHOD_TOL)
