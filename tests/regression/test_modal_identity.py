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
from gustloads.control import Actuator, ControlLaw, StateSpace
from gustloads.jobs import DiscreteGust, FlightCondition, SolverSettings
from gustloads.rfa import RfaSettings, fit_model
from gustloads.runner.methods import RUNNER_RFA
from gustloads.runner.models import load_model

IDENTITY_TOL = 1e-9
"""|modal - dense| over the larger |peak| of that gust and output, for peaks, correlated
values and tail ratios (issue 19: 1e-9 relative)."""
PEAK_TIME_TOL = 1e-9
"""|t_peak modal - dense|, s."""


def _dense_run(monkeypatch, fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` with the modal recursion refused: the dense recursion's run."""
    with monkeypatch.context() as m:
        m.setattr(statespace, "modal_recursion", lambda *a, **k: None)
        return fn(*args, **kwargs)


def _both(model, flight, gusts, rfa, monkeypatch):
    modal = statespace.state_space_discrete(model, flight, gusts, SolverSettings(), rfa=rfa)
    dense = _dense_run(monkeypatch, statespace.state_space_discrete, model, flight, gusts,
                       SolverSettings(), rfa=rfa)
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


WA = 2 * np.pi * 25.0
SECTION_LAW = ControlLaw("simple", (Actuator("flap_act", ("flap",), (WA**3,),
                                             (1.0, 3 * WA, 3 * WA**2, WA**3)),),
                         ("plunge_acc",), StateSpace.from_tf([0.002], [0.05, 1.0]))
"""The closed loop of tests/regression/test_state_space.py: a flap on the plunge acceleration."""


def _recorded(monkeypatch):
    """Record each modal recursion the runs build."""
    made = []
    real = statespace.modal_recursion

    def rec(*a, **k):
        made.append(real(*a, **k))
        return made[-1]

    monkeypatch.setattr(statespace, "modal_recursion", rec)
    return made


def _forced_and_dense(monkeypatch, patches, *args, **kwargs):
    """state_space_discrete(*args, **kwargs) with ``patches`` set on gustloads.modal, the
    block forms it made (:func:`_recorded`), and the dense recursion's run (patches undone)."""
    import gustloads.modal as modal

    with monkeypatch.context() as m:
        for name, value in patches.items():
            m.setattr(modal, name, value)
        made = _recorded(m)
        run = statespace.state_space_discrete(*args, **kwargs)
    dense = _dense_run(monkeypatch, statespace.state_space_discrete, *args, **kwargs)
    return run, made, dense


def _section_closed_loop():
    """The flapped typical section, its rational fit and the flight of ``SECTION_LAW``'s runs."""
    model = make_model(TypicalSectionParams(), k=np.linspace(0.0, 4.0, 201), flap=True)
    rfa = fit_model(model, settings=RfaSettings(n_lags=4))
    flight = FlightCondition(mach=0.0, tas_mps=100.0, density_kgm3=1.225)
    return model, rfa, flight


def test_typical_section_closed_loop_block_form_is_dense(monkeypatch):
    """The closed loop through the block-diagonal form (forced: the diagonal form refused,
    clusters widened so that some blocks are clusters of several eigenvalues) against the
    dense recursion."""
    model, rfa, flight = _section_closed_loop()
    gusts = [DiscreteGust(H, 1.0) for H in (5.0, 12.5, 30.0, 60.0)]
    run, made, dense = _forced_and_dense(
        monkeypatch, {"MODAL_COND_LIMIT": 0.0, "CLUSTER_GAP": 0.05},
        model, flight, gusts, SolverSettings(), SECTION_LAW, rfa=rfa)
    assert made and all(r is not None and r.blocks for r in made)
    assert max(b - a for r in made for a, b in r.blocks) >= 3
    _check(run, dense)


def test_batches_of_one_system_reuse_the_first_batchs_block_form(monkeypatch):
    """A discrete run whose gusts fall into batches of different steps (one system): the
    batches after the first are given the first batch's modal form (``like``) and reuse its
    block form (no Schur form of their own), and the run is the dense recursion's to
    IDENTITY_TOL."""
    import gustloads.modal as modal

    model, rfa, flight = _section_closed_loop()
    gusts = [DiscreteGust(H, 1.0) for H in (5.0, 12.5, 30.0, 60.0)]
    likes, made, forms = [], [], [0]
    real, real_bd = statespace.modal_recursion, modal.block_diagonal

    def rec(*a, **k):
        likes.append(k.get("like"))
        made.append(real(*a, **k))
        return made[-1]

    def counted(P):
        forms[0] += 1
        return real_bd(P)

    with monkeypatch.context() as m:
        for name, value in {"MODAL_COND_LIMIT": 0.0, "CLUSTER_GAP": 0.05,
                            "block_diagonal": counted}.items():
            m.setattr(modal, name, value)
        m.setattr(statespace, "modal_recursion", rec)
        run = statespace.state_space_discrete(model, flight, gusts, SolverSettings(),
                                              SECTION_LAW, rfa=rfa)
    dense = _dense_run(monkeypatch, statespace.state_space_discrete, model, flight, gusts,
                       SolverSettings(), SECTION_LAW, rfa=rfa)
    assert len(made) >= 2 and all(r is not None and r.blocks for r in made)
    assert likes[0] is None and all(x is made[0] for x in likes[1:])
    assert forms[0] < len(made)  # (a batch reused the first's form)
    _check(run, dense)


def test_failed_block_split_falls_back_to_the_dense_recursion(monkeypatch):
    """Both forms refused (no diagonal form, no block larger than 1x1 allowed): the run is the
    dense recursion's, bit for bit."""
    model, rfa, flight = _section_closed_loop()
    gusts = [DiscreteGust(H, 1.0) for H in (12.5, 30.0)]
    run, made, dense = _forced_and_dense(
        monkeypatch, {"MODAL_COND_LIMIT": 0.0, "MAX_BLOCK": 1},
        model, flight, gusts, SolverSettings(), SECTION_LAW, rfa=rfa)
    assert made and all(r is None for r in made)
    for a, b in zip(run.responses, dense.responses):
        for f in ("peak_max", "peak_min", "t_peak_max", "t_peak_min"):
            np.testing.assert_array_equal(getattr(a.peaks, f), getattr(b.peaks, f))
        np.testing.assert_array_equal(a.at_max, b.at_max)
        assert a.tail_ratio == b.tail_ratio


BLOCK_FORM_TOL = 1e-10
"""|modal - dense| over the larger |peak| of each gust and output, the GTA's closed loop
through the block-diagonal form, at the open loop's level (the issue's bound is 1e-9).
Measured on the test below (2026-12-18): 2.6e-12 (aileron.acc; 2.1e-11 with the
refinement's residual in double, 8ac6b9e); before :func:`gustloads.modal.refined_similarity`
(dbc1362), 3.9e-10 (1.05e-9 on the section-5 sweep of benchmarks/issue19.py)."""


def _eq48():
    """decks/include/gta_controls.yaml's eq48: the third-order aileron actuator, the
    wing-tip acceleration fed back."""
    return ControlLaw("eq48", (Actuator("aileron_actuator", ("aileron",), (1984401.7075,),
                                        (1.0, 376.99111843, 47374.1011, 1984401.7075)),),
                      ("wingtip_acc",), StateSpace.from_tf([-0.3, -3.0, -12000.0],
                                                           [1.0, 300.0, 60000.0, 4000000.0]))


@pytest.mark.slow
def test_gta_closed_loop_block_form_is_dense(monkeypatch):
    """The GTA under eq48 (decks/include/gta_controls.yaml) at 150 kt EAS, sea level: its
    eigenvectors too ill-conditioned for the diagonal form (clusters of lag eigenvalues), the
    block-diagonal form against the dense recursion, short and long gradients."""
    law = _eq48()
    model = load_model("builtin:gta")
    aero = model.aero_for_mach(0.3, 0.01)
    rfa = fit_model(model, aero.mach, RfaSettings(**RUNNER_RFA, zones="model"),
                    mach_tolerance=0.01)
    flight = FlightCondition(mach=0.227, tas_mps=77.2, density_kgm3=1.225)
    gusts = [DiscreteGust(H, 10.0, x0_m=6.9) for H in (9.1, 30.0, 107.0)]
    run, made, dense = _forced_and_dense(monkeypatch, {}, model, flight, gusts,
                                         SolverSettings(), law, rfa=rfa, mach_tolerance=0.1)
    assert made and all(r is not None and r.blocks for r in made)
    _check(run, dense)


def test_gta_closed_loop_long_gusts_actuator_acceleration_is_dense(monkeypatch):
    """The section-5 sweep's worst closed-loop case: the runner's model and fit at 150 kt
    EAS, sea level, the longest CS-25 gradient (107 m) at the step of the sweep's batch of
    long gusts (1.31 ms): every output within BLOCK_FORM_TOL of the dense recursion, the
    actuator's acceleration included. Its exact response to a long gust nearly cancels,
    and the convolution sums the impulse response over the gust: the block form's
    coupling residual, carried over the slow modes' 1 / (1 - |phi|) steps, made the
    modal evaluation's error there unrefined."""
    from gustloads.runner.methods import _rfa_cached, solved_model

    # the runner's model and fit for a vertical gust: the symmetric family's
    model = solved_model("builtin:gta", "symmetric")
    rfa = _rfa_cached("builtin:gta", 0.3, 0.01, "state-space", (), "symmetric")
    flight = FlightCondition(mach=0.227, tas_mps=77.2, density_kgm3=1.225)
    gusts = [DiscreteGust(106.68, 10.0, x0_m=6.9)]
    run, made, dense = _forced_and_dense(monkeypatch, {}, model, flight, gusts,
                                         SolverSettings(), _eq48(), rfa=rfa,
                                         mach_tolerance=0.1, dt=1.31e-3)
    assert made and all(r is not None and r.blocks for r in made)
    names = run.system.output_names
    worst = np.zeros(len(names))
    for a, b in zip(run.responses, dense.responses):
        pa, pb = a.peaks, b.peaks
        scale = np.maximum(np.abs(pb.peak_max), np.abs(pb.peak_min))
        ok = np.isfinite(pb.peak_max) & (scale > 0)
        for x, y in ((pa.peak_max, pb.peak_max), (pa.peak_min, pb.peak_min)):
            worst[ok] = np.maximum(worst[ok], np.abs(x - y)[ok] / scale[ok])
    assert worst[names.index("aileron.acc")] > 0  # (the modal evaluation's, not dense bits)
    assert np.max(worst) < BLOCK_FORM_TOL, (names[int(np.argmax(worst))], float(np.max(worst)))
