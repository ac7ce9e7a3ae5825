"""The frequency domain's automatic window and the aerodynamics' non-causal precursor (issue 19).

The response of tabulated, interpolated aerodynamics is not exactly causal: on the typical
section tabulated at the GTA's 17 reduced frequencies it is already about 1e-2 of its peak
before the gust meets the section. The periodic transform wraps the precursor before the
window's start into its last tenth, so doubling only the window's end never passed the tail
test (six doublings to 201.6 s and the "has not decayed" warning on d67b313). Each doubling
now also starts the window earlier; the precursor is warned about with its cure, and a truly
ringing response keeps the "has not decayed" warning.
"""

import numpy as np
import pytest

from gustloads import solver, warnsummary
from gustloads.builtin.typical_section import TypicalSectionParams, make_model
from gustloads.jobs import DiscreteGust, FlightCondition, SolverSettings
from gustloads.solver import default_time_grid, discrete_responses

GTA_K = np.array([0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.2, 1.5, 1.8, 2.2,
                  2.6, 3.0])
"""The built-in GTA's tabulated reduced frequencies (as tests/regression/test_hybrid_window.py)."""
FINE_K = np.linspace(0.0, 3.0, 241)
"""The same range, tabulated finely: its precursor, 4.2e-4 of the peak, is below the tail
tolerance (1.14e-2 on the GTA's 17 k, 3.0e-3 on 121, 1.3e-3 on 181)."""
LONG_START_S, LONG_WINDOW_S = 2.0, 60.0
"""The reference: a fixed window starting 2 s ahead of the gust and 60 s long (tail 2e-5)."""
PEAK_TOL = 1e-5
"""Peaks of the automatic window vs the long fixed one, relative to each output's largest
peak (measured 4.1e-7: the window's tail is 7.7e-5 of the peak
after the doubling, 2e-5 on the long one)."""

FLIGHT = FlightCondition(mach=0.0, tas_mps=100.0, density_kgm3=1.225)
GUSTS = [DiscreteGust(12.5, 1.0), DiscreteGust(30.0, 1.0)]
SETTINGS = SolverSettings(extrapolation="hold")


def _decay(warns):
    return [w for w in warns if "has not decayed" in w]


def _precursor(warns):
    return [w for w in warns if w.startswith("non-causal precursor")]


@pytest.fixture(scope="module")
def coarse():
    return make_model(TypicalSectionParams(), k=GTA_K)


def test_coarse_table_doubles_once_from_an_earlier_start_and_warns_of_the_precursor(coarse):
    """One doubling (two FRFs) instead of six, told to be a wrapped precursor: both ends
    move out by START_SHIFT of the first window (twice its length); the precursor's own warning
    names its level and cure; the peaks are those of a long window that starts 2 s ahead."""
    base = default_time_grid(coarse, FLIGHT, GUSTS, SETTINGS)
    resp, frf, grid, n_frf, warns = discrete_responses(coarse, FLIGHT, GUSTS, SETTINGS)
    assert n_frf == 2
    assert grid.t0 == pytest.approx(base.t0 - solver.START_SHIFT * base.T, rel=1e-12)
    assert grid.T == pytest.approx(2 * base.T, rel=1e-12)
    assert max(r.tail_ratio for r in resp) <= solver.TAIL_TOLERANCE
    assert not _decay(warns), warns
    (w,) = _precursor(warns)
    level = float(w.split("already ")[1].split(" of peak")[0])
    assert level > solver.TAIL_TOLERANCE
    assert "reduced frequencies" in w and f"{base.T:.4g} s window" in w
    assert warnsummary.kinds_of(w) == ["precursor"]  # its own kind in run's summary
    ref, _, _, _, rw = discrete_responses(
        coarse, FLIGHT, GUSTS, SolverSettings(extrapolation="hold", t_before_s=LONG_START_S,
                                              time_window_s=LONG_WINDOW_S))
    assert not _decay(rw)
    ok = ~frf.drift
    for a, b in zip(resp, ref):
        scale = np.maximum(np.abs(b.peaks.peak_max), np.abs(b.peaks.peak_min))[ok]
        for f in ("peak_max", "peak_min"):
            dev = np.abs(getattr(a.peaks, f) - getattr(b.peaks, f))[ok]
            np.testing.assert_array_less(dev, PEAK_TOL * scale + 1e-300)


def test_a_fine_table_has_no_precursor_to_report(coarse):
    """The cure: tabulated finely, the same section's response before contact is below the
    tolerance (the coarse one's is above), and no window warning is left."""
    levels = []
    for model in (coarse, make_model(TypicalSectionParams(), k=FINE_K)):
        resp, frf, grid, n_frf, warns = discrete_responses(model, FLIGHT, GUSTS, SETTINGS)
        xmin = solver._box_extent(model, 0.0, 1e-6)[0]
        levels.append(solver.diagnose_window({0.0: frf}, GUSTS, [0.0, 0.0], resp, grid,
                                              xmin).before_contact)
    assert levels[0] > solver.TAIL_TOLERANCE > levels[1]
    assert not _decay(warns) and not _precursor(warns), warns


def test_a_deck_start_is_kept_and_the_precursor_warned_at_once(coarse):
    """t_before_s fixes the start, and a later end cannot lower a wrapped precursor: no
    doubling (d67b313 made six, to 201.6 s); the precursor's warning names its level, the
    tail and both cures, and is no "has not decayed"."""
    base = default_time_grid(coarse, FLIGHT, GUSTS, SETTINGS)
    fixed = SolverSettings(extrapolation="hold", t_before_s=-base.t0)
    _, _, grid, n_frf, warns = discrete_responses(coarse, FLIGHT, GUSTS, fixed)
    assert grid == base and n_frf == 1
    assert not _decay(warns), warns
    (w,) = _precursor(warns)
    level = float(w.split("already ")[1].split(" of peak")[0])
    assert level > solver.TAIL_TOLERANCE
    assert "t_before_s fixes the start" in w and "reduced frequencies" in w


def test_a_truly_ringing_response_still_warns_has_not_decayed():
    """No structural damping, very thin air at 20 m/s: the pitch-plunge modes (about 4 Hz,
    below the table's top, 12.7 Hz) ring on; six doublings and the "has not decayed" warning,
    not the precursor's. (At 2 m/s the modes lie above the table's top: the transform's cut
    leaves a precursor, 3.1e-2 of the peak, and nothing rings.)"""
    model = make_model(TypicalSectionParams(zeta_h=0.0, zeta_alpha=0.0),
                       k=np.linspace(0.0, 4.0, 41))
    flight = FlightCondition(mach=0.0, tas_mps=20.0, density_kgm3=1e-3)
    _, _, _, n_frf, warns = discrete_responses(model, flight, [DiscreteGust(10.0, 1.0)],
                                               SolverSettings())
    assert n_frf == solver.MAX_WINDOW_DOUBLINGS + 1
    (w,) = _decay(warns)
    assert "6 doublings" in w
    assert not _precursor(warns)


def test_the_typical_section_deck_tail_is_a_decay_and_keeps_its_end_only_doubling():
    """decks/typical_section.yaml's discrete gusts (x0 = -1 m) leave 1.0e-3 and 2.1e-3 of the
    peak at the first window's end, falling through its second half: a decay, not a
    precursor, so its one doubling moves the end only (its numbers are those of d67b313)."""
    model = make_model(TypicalSectionParams())
    gusts = [DiscreteGust(10.0, 1.0, x0_m=-1.0), DiscreteGust(25.0, 1.0, x0_m=-1.0)]
    base = default_time_grid(model, FLIGHT, gusts, SolverSettings())
    first = solver.discrete_responses(model, FLIGHT, gusts,
                                      SolverSettings(time_window_s=base.T))
    assert max(r.tail_ratio for r in first[0]) > solver.TAIL_TOLERANCE
    xmin = solver._box_extent(model, 0.0, 1e-6)[0]
    d = solver.diagnose_window({0.0: first[1]}, gusts, [0.0, 0.0], first[0], base, xmin)
    assert d.slow and not d.precursor
    _, _, grid, n_frf, warns = discrete_responses(model, FLIGHT, gusts, SolverSettings())
    assert n_frf == 2 and grid.t0 == base.t0 and grid.T == 2 * base.T
    assert not warns, warns
