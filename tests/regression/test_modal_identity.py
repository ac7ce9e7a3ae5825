"""State-space peaks of the modal recursion (with free decay left out) against the dense one.

Issue 19: the modal or block-diagonal recursion must give the dense first-order-hold
recursion's results to 1e-9 relative. :func:`gustloads.statespace.state_space_discrete`
is run twice on the same rational model, once as it runs and once with
``modal_recursion`` disabled (the dense recursion, every sample computed).
"""

import numpy as np
import pytest

import gustloads.statespace as statespace
from gustloads.builtin.typical_section import TypicalSectionParams, make_model
from gustloads.jobs import DiscreteGust, FlightCondition, SolverSettings
from gustloads.rfa import RfaSettings, fit_model
from gustloads.runner.methods import RUNNER_RFA
from gustloads.runner.models import load_model

IDENTITY_TOL = 1e-9
"""|modal - dense| over the larger |peak| of that gust and output, for peaks, correlated
values and tail ratios (issue 19: 1e-9 relative)."""
PEAK_TIME_TOL = 1e-9
"""|t_peak modal - dense|, s."""


def _both(model, flight, gusts, rfa, monkeypatch):
    modal = statespace.state_space_discrete(model, flight, gusts, SolverSettings(), rfa=rfa)
    with monkeypatch.context() as m:
        m.setattr(statespace, "modal_recursion", lambda *a, **k: None)
        dense = statespace.state_space_discrete(model, flight, gusts, SolverSettings(), rfa=rfa)
    return modal, dense


def _check(modal, dense):
    for a, b in zip(modal.responses, dense.responses):
        pa, pb = a.peaks, b.peaks
        ok = np.isfinite(pb.peak_max)
        scale = np.maximum(np.abs(pb.peak_max), np.abs(pb.peak_min))[ok]
        scale = np.where(scale > 0, scale, 1.0)
        assert np.array_equal(np.isfinite(pa.peak_max), ok)
        for x, y in ((pa.peak_max, pb.peak_max), (pa.peak_min, pb.peak_min)):
            assert np.max(np.abs(x - y)[ok] / scale) < IDENTITY_TOL
        # times of the non-zero peaks (an output the gust does not reach has none)
        big = ok & (np.maximum(np.abs(pb.peak_max), np.abs(pb.peak_min)) > 0)
        for x, y in ((pa.t_peak_max, pb.t_peak_max), (pa.t_peak_min, pb.t_peak_min)):
            assert np.max(np.abs(x - y)[big], initial=0.0) < PEAK_TIME_TOL
        for x, y in ((a.at_max, b.at_max), (a.at_min, b.at_min)):
            fin = np.isfinite(y)
            assert np.array_equal(np.isfinite(x), fin)
            assert np.max(np.abs(x - y)[fin], initial=0.0) < IDENTITY_TOL * np.max(
                np.abs(y)[fin], initial=1.0)
        assert abs(a.tail_ratio - b.tail_ratio) < IDENTITY_TOL


def test_typical_section_modal_is_dense(monkeypatch):
    model = make_model(TypicalSectionParams(), k=np.linspace(0.0, 4.0, 201))
    rfa = fit_model(model, settings=RfaSettings(n_lags=4))
    flight = FlightCondition(mach=0.0, tas_mps=100.0, density_kgm3=1.225)
    gusts = [DiscreteGust(H, 1.0) for H in (5.0, 12.5, 30.0, 60.0)]
    _check(*_both(model, flight, gusts, rfa, monkeypatch))


@pytest.mark.slow
def test_gta_modal_is_dense(monkeypatch):
    """The free-flying GTA (the defective rigid pair at 0, lightly damped modes, a
    14 s window): short and long gradients, as in a CS-25 sweep."""
    model = load_model("builtin:gta")
    aero = model.aero_for_mach(0.3, 0.01)
    rfa = fit_model(model, aero.mach, RfaSettings(**RUNNER_RFA, zones="model"),
                    mach_tolerance=0.01)
    flight = FlightCondition(mach=0.3, tas_mps=100.0, density_kgm3=1.225)
    gusts = [DiscreteGust(H, 10.0, x0_m=6.9) for H in (9.1, 30.0, 107.0)]
    _check(*_both(model, flight, gusts, rfa, monkeypatch))


def test_extended_window_modal_is_dense(monkeypatch):
    """A window too short for the response to decay: the simulation is extended (the
    convolution over the longer window against the dense recursion continued from its last
    state) and the two still agree; the extension did happen (the kept histories are longer
    than the window)."""
    model = make_model(TypicalSectionParams(), k=np.linspace(0.0, 4.0, 201))
    rfa = fit_model(model, settings=RfaSettings(n_lags=4))
    flight = FlightCondition(mach=0.0, tas_mps=100.0, density_kgm3=1.225)
    gusts = [DiscreteGust(H, 1.0) for H in (12.5, 30.0)]
    settings = SolverSettings(time_window_s=0.3, t_before_s=0.0)
    runs = []
    for disable in (False, True):
        with monkeypatch.context() as m:
            if disable:
                m.setattr(statespace, "modal_recursion", lambda *a, **k: None)
            runs.append(statespace.state_space_discrete(model, flight, gusts, settings,
                                                        rfa=rfa, keep_time=True))
    modal, dense = runs
    for a, b in zip(modal.responses, dense.responses):
        assert a.t.size == b.t.size and a.t[-1] - a.t[0] > 0.5  # extended beyond 0.3 s
    _check(modal, dense)


def test_hybrid_modal_is_dense(monkeypatch):
    """The hybrid method's exact gust forcing, an inverse transform, is not zero at the
    first step nor at the window's end: the convolution's first-step and window-end terms
    against the dense recursion."""
    model = make_model(TypicalSectionParams(), k=np.linspace(0.0, 4.0, 201))
    rfa = fit_model(model, settings=RfaSettings(n_lags=4), gust_columns=False)
    flight = FlightCondition(mach=0.0, tas_mps=100.0, density_kgm3=1.225)
    gusts = [DiscreteGust(H, 1.0) for H in (5.0, 12.5)]
    settings = SolverSettings(time_window_s=1.5)  # (the default 4x window: 90 s dense)
    runs = []
    for disable in (False, True):
        with monkeypatch.context() as m:
            if disable:
                m.setattr(statespace, "modal_recursion", lambda *a, **k: None)
            runs.append(statespace.hybrid_discrete(model, flight, gusts, settings, rfa=rfa))
    _check(*runs)
