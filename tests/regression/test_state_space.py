"""State-space gust response against the frequency-domain solver (seed Eqs. 14-22, 33-46)."""

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from synthetic_models import two_surface

from gustloads.builtin.typical_section import TypicalSectionParams, make_model
from gustloads.control import Actuator, ControlLaw, StateSpace, assemble
from gustloads.controlio import export_state_space_model, load_state_space_model
from gustloads.errors import SolveError
from gustloads.gusts import VON_KARMAN_FITS, gust_psd, von_karman_filter, von_karman_psd
from gustloads.jobs import ContinuousGust, DiscreteGust, FlightCondition, PsdGrid, SolverSettings
from gustloads.model import AeroSet, Model
from gustloads.rfa import RfaSettings, fit_model
from gustloads.solver import continuous_responses, discrete_responses, output_names
from gustloads.statespace import (
    PADE_DELAY_TOL,
    build_system,
    delay_filter,
    discretize_foh,
    hybrid_discrete,
    lyapunov_continuous,
    pade_delay_order,
    simulate,
    state_space_discrete,
    with_delay_filters,
)

DISCRETE_TOL = 5e-3
"""State-space 1-cos peaks vs frequency domain (acceptance 0.5 %)."""
HYBRID_TOL = 5e-3
"""Hybrid 1-cos peaks vs frequency domain (acceptance 0.5-1 %)."""
SIGMA_TOL = 1e-6
"""rms of the gust velocity output under the exact Dryden filter, relative."""
LYAPUNOV_TOL = 1e-2
"""Lyapunov rms vs the frequency-domain PSD integral (acceptance 1 %)."""
CLOSED_LOOP_TOL = 1e-2
"""Closed-loop state-space peaks vs frequency-domain closed loop (acceptance 1 %)."""
ZONE_DELAY_TOL = 2e-2
"""Two zones joined by order-3 delay filters vs frequency domain (acceptance 2 %)."""
ZONE_EXACT_TOL = 5e-3
"""Two zones driven by exactly shifted gusts vs frequency domain."""
GTA_ZONE_EXACT_TOL = 1e-2
"""GTA wing and tail zones driven by exactly shifted gusts vs frequency domain (1 %)."""
FOH_TOL = 1e-12
VK_DB_MARGIN = 1.02
"""The von Karman fits are checked against their stated max error (+2 %, grid)."""

V = 100.0
FLIGHT = FlightCondition(mach=0.0, tas_mps=V, density_kgm3=1.225)
FINE_K = np.linspace(0.0, 4.0, 401)
OUTPUTS = ("lift", "moment_ea", "plunge_acc")
GUSTS = tuple(DiscreteGust(H, 10.0) for H in (10.0, 20.0, 30.0))
PSD_FINE = SolverSettings(psd_grid=PsdGrid(kind="log", fmin_hz=1e-4, n=4000))
WA = 2 * np.pi * 25.0
ACT = Actuator("flap_act", ("flap",), (WA**3,), (1.0, 3 * WA, 3 * WA**2, WA**3))
LAW = ControlLaw("simple", (ACT,), ("plunge_acc",), StateSpace.from_tf([0.002], [0.05, 1.0]))
GTA = Path(__file__).resolve().parents[2] / "gustloads" / "builtin" / "data" / "gta.h5"


@pytest.fixture(scope="module")
def section():
    return make_model(TypicalSectionParams(), k=FINE_K)


@pytest.fixture(scope="module")
def section_rfa(section):
    return fit_model(section, settings=RfaSettings(n_lags=6))


@pytest.fixture(scope="module")
def frequency_domain(section):
    resp, *_ = discrete_responses(section, FLIGHT, GUSTS, SolverSettings())
    return resp


def _peaks(responses):
    """Largest |value| of each output, (n_gusts, ny)."""
    return np.array([np.maximum(np.abs(r.peaks.peak_max), np.abs(r.peaks.peak_min))
                     for r in responses])


def _rel(a, b, cols):
    return np.max(np.abs(a[:, cols] / b[:, cols] - 1))


def _cols(model, names=OUTPUTS):
    out = output_names(model)[0]
    return [out.index(n) for n in names]


# --------------------------------------------------------------------------- discrete


def test_time_simulation_matches_frequency_domain_peaks(section, section_rfa, frequency_domain):
    run = state_space_discrete(section, FLIGHT, GUSTS, SolverSettings(), rfa=section_rfa)
    cols = _cols(section)
    err = _rel(_peaks(run.responses), _peaks(frequency_domain), cols)
    assert err < DISCRETE_TOL, err
    assert run.warnings == ()
    # the same outputs, in the same order, as the frequency-domain solver
    assert run.system.output_names == output_names(section)[0]
    # the gust velocity output is the profile itself
    assert _peaks(run.responses)[:, -1] == pytest.approx(10.0, rel=1e-12)


def test_gust_velocity_peaks_are_stats_peaks_of_its_history(section, section_rfa):
    """The gust velocity's peaks (found where the batch keeps its histories) are bit for bit
    stats.peaks of the kept history, in every gust of a batch."""
    from gustloads.stats import peaks

    run = state_space_discrete(section, FLIGHT, GUSTS, SolverSettings(), rfa=section_rfa,
                               keep_time=True)
    for r in run.responses:
        ref = peaks(r.t, r.y[:, -1:])
        for f in ("peak_max", "peak_min", "t_peak_max", "t_peak_min"):
            np.testing.assert_array_equal(getattr(r.peaks, f)[-1:], getattr(ref, f))


def test_hybrid_matches_frequency_domain_peaks(section, frequency_domain):
    run = hybrid_discrete(section, FLIGHT, GUSTS, SolverSettings(),
                          rfa_settings=RfaSettings(n_lags=6))
    err = _rel(_peaks(run.responses), _peaks(frequency_domain), _cols(section))
    assert err < HYBRID_TOL, err
    assert run.n_frf == 1 and run.n_extrapolated == 0
    assert run.rfa.n_zones == 0  # the gust columns are not approximated
    # one input per mode and per output plus w_G: no rational gust columns
    assert run.system.nu == 1 + section.n_modes + section.n_outputs


def test_modal_accelerations_come_from_the_second_row_block(section, section_rfa):
    ss = build_system(section, FLIGHT, section_rfa)
    t = np.linspace(0, 0.5, 501)
    u = np.stack([np.sin(20 * t) ** 2, 40 * np.sin(20 * t) * np.cos(20 * t)], axis=1)
    x, y = simulate(ss, t, u)
    acc = ss.modal_accelerations(x, u)
    i = ss.output_names.index("plunge_acc")
    np.testing.assert_allclose(y[:, i], acc[:, 0], atol=1e-12 * np.abs(acc).max())


def test_first_order_hold_is_exact_for_piecewise_linear_input():
    a = 3.0
    A, B = np.array([[-a]]), np.array([[1.0]])
    Phi, G0, G1 = discretize_foh(A, B, 0.1)
    # u = t on [0, 0.1]: x(h) = (h/a - 1/a^2) + e^{-a h}/a^2 from x(0) = 0
    h = 0.1
    exact = h / a - 1 / a**2 + math.exp(-a * h) / a**2
    assert (G0 * 0.0 + G1 * h)[0, 0] == pytest.approx(exact, rel=FOH_TOL)
    assert Phi[0, 0] == pytest.approx(math.exp(-a * h), rel=FOH_TOL)


def test_unstable_rational_model_is_refused():
    # a negatively damped oscillator: no time simulation of a growing response
    k = np.linspace(0, 2, 21)
    st = make_model().structure
    a = make_model().aero[0]
    bad = AeroSet("M0", 0.0, k, -np.einsum("k,ij->kij", 1j * k * 200.0, np.eye(2)),
                  Q_hj=a.Q_hj[:21] * 0, x_j=np.zeros(1), n_z=np.ones(1))
    m = Model("neg", 1.0, st, (bad,), make_model().outputs.__class__(
        ("lift",), ("N",), np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2))))
    with pytest.raises(SolveError, match="unstable"):
        state_space_discrete(m, FLIGHT, [GUSTS[0]], rfa_settings=RfaSettings(n_lags=2))


# --------------------------------------------------------------------------- closed loop


def test_closed_loop_state_space_matches_frequency_domain_closed_loop():
    m = make_model(TypicalSectionParams(), k=FINE_K, flap=True)
    fd, *_ = discrete_responses(m, FLIGHT, GUSTS, SolverSettings(), system=assemble(m, LAW))
    rfa = fit_model(m, settings=RfaSettings(n_lags=6))
    ss = state_space_discrete(m, FLIGHT, GUSTS, SolverSettings(), LAW, rfa=rfa)
    cols = _cols(m, OUTPUTS + ("hinge_moment", "flap.delta", "flap.rate", "flap.acc"))
    err = _rel(_peaks(ss.responses), _peaks(fd), cols)
    assert err < CLOSED_LOOP_TOL, err
    hy = hybrid_discrete(m, FLIGHT, GUSTS, SolverSettings(), LAW, rfa=rfa)
    assert _rel(_peaks(hy.responses), _peaks(fd), cols) < CLOSED_LOOP_TOL
    # the loop does something: flap moves and plunge_acc differs from open loop
    ol = state_space_discrete(m, FLIGHT, GUSTS, SolverSettings(), rfa=rfa)
    i = output_names(m)[0].index("plunge_acc")
    assert abs(_peaks(ol.responses)[0, i] / _peaks(ss.responses)[0, i] - 1) > 0.05
    names = ss.system.state_names
    assert sum(n.startswith("actuator") for n in names) == 3
    assert sum(n.startswith("controller") for n in names) == 1


def test_low_order_actuator_is_refused_by_the_state_space_method():
    m = make_model(TypicalSectionParams(), flap=True)
    act1 = Actuator("a", ("flap",), (10.0,), (1.0, 10.0))
    law = ControlLaw("x", (act1,), ("flap.delta",), StateSpace.gain([[0.0]]))
    rfa = fit_model(m, settings=RfaSettings(n_lags=2))
    with pytest.raises(Exception, match="relative degree"):
        build_system(m, FLIGHT, rfa, law)


# --------------------------------------------------------------------------- continuous


def test_dryden_through_lyapunov_gives_the_gust_sigma(section):
    gusts = [ContinuousGust("dryden", 762.0, 1.0), ContinuousGust("dryden", 100.0, 2.5)]
    run = lyapunov_continuous(section, FLIGHT, gusts, PSD_FINE)
    for g, s in zip(gusts, run.stats):
        assert s.rms[-1] == pytest.approx(g.sigma_mps, rel=SIGMA_TOL)
        assert s.sigma_w == g.sigma_mps


@pytest.mark.parametrize("spectrum,scale", [("dryden", 762.0), ("dryden", 100.0),
                                            ("von-karman", 762.0)])
def test_lyapunov_rms_matches_frequency_domain(section, spectrum, scale):
    gusts = [ContinuousGust(spectrum, scale, 1.0)]
    fd, frf, *_ = continuous_responses(section, FLIGHT, gusts, PSD_FINE)
    run = lyapunov_continuous(section, FLIGHT, gusts, PSD_FINE)
    cols = _cols(section)
    err = np.max(np.abs(run.stats[0].rms[cols] / fd[0].rms[cols] - 1))
    assert err < LYAPUNOV_TOL, err
    Y = run.covariance[0]
    assert Y.shape == (len(output_names(section)[0]),) * 2
    np.testing.assert_allclose(np.sqrt(np.diag(Y)), run.stats[0].rms)
    # correlated loads: the lift-moment correlation of the cross-spectrum integral
    i, j = cols[:2]
    phi = gust_psd(gusts[0], frf.omega, V)
    cross = np.trapezoid((frf.H[:, i] * np.conj(frf.H[:, j])).real * phi, frf.omega)
    rho_fd = cross / (fd[0].rms[i] * fd[0].rms[j])
    rho = Y[i, j] / math.sqrt(Y[i, i] * Y[j, j])
    assert rho == pytest.approx(rho_fd, abs=LYAPUNOV_TOL)


def test_closed_loop_lyapunov_matches_frequency_domain():
    m = make_model(TypicalSectionParams(), k=FINE_K, flap=True)
    gusts = [ContinuousGust("dryden", 762.0, 1.0)]
    fd, *_ = continuous_responses(m, FLIGHT, gusts, PSD_FINE, system=assemble(m, LAW))
    run = lyapunov_continuous(m, FLIGHT, gusts, PSD_FINE, LAW)
    cols = _cols(m, OUTPUTS + ("flap.delta",))
    assert np.max(np.abs(run.stats[0].rms[cols] / fd[0].rms[cols] - 1)) < LYAPUNOV_TOL


def test_tabulated_spectrum_has_no_lyapunov_filter(section):
    g = ContinuousGust("tabulated", psd_omega=(0.0, 10.0), psd_values=(1.0, 1.0))
    with pytest.raises(SolveError, match="rational gust spectrum"):
        lyapunov_continuous(section, FLIGHT, [g])


@pytest.mark.parametrize("order", sorted(VON_KARMAN_FITS))
def test_von_karman_fits_meet_their_stated_accuracy(order):
    sigma, Lg, V_ = 2.0, 762.0, 150.0
    A, B, C, info = von_karman_filter(sigma, Lg, V_, order=order)
    w = np.geomspace(1e-4, 1.0, 3000) * info["omega_max_fit"]
    G = (C @ np.linalg.solve(1j * w[:, None, None] * np.eye(A.shape[0]) - A,
                             np.broadcast_to(B, (w.size,) + B.shape)))[:, 0, 0]
    db = 10 * np.log10((np.abs(G) ** 2 / np.pi) / von_karman_psd(w, sigma, Lg, V_))
    assert np.max(np.abs(db)) <= VK_DB_MARGIN * info["max_error_db"]
    assert A.shape == (order, order)


# --------------------------------------------------------------------------- zones


def test_two_zones_with_delay_filters_match_frequency_domain():
    """Synthetic wing + tail (3 semichords apart): one zone spirals, two zones do not."""
    m = two_surface()
    gusts = [DiscreteGust(H, 10.0) for H in (40.0, 60.0)]
    fd, *_ = discrete_responses(m, FLIGHT, gusts, SolverSettings())
    one = fit_model(m, settings=RfaSettings(form="roger", n_lags=4))
    run1 = state_space_discrete(m, FLIGHT, gusts, rfa=one)
    assert one.error > 0.1 and any("approximation error" in w for w in run1.warnings)
    two = fit_model(m, settings=RfaSettings(form="roger", n_lags=4, zones="model"))
    assert two.error < 0.01
    cols = _cols(m)
    exact = state_space_discrete(m, FLIGHT, gusts, rfa=two)
    assert exact.system.nu == 4  # {w, w'} per zone
    assert _rel(_peaks(exact.responses), _peaks(fd), cols) < ZONE_EXACT_TOL
    delayed = state_space_discrete(m, FLIGHT, gusts, rfa=two, delay_order=3)
    assert delayed.system.nu == 2 and delayed.system.nx == exact.system.nx + 3
    err = _rel(_peaks(delayed.responses), _peaks(fd), cols)
    assert err < ZONE_DELAY_TOL, err
    # continuous turbulence needs the single input pair: the same filters
    gc = [ContinuousGust("dryden", 762.0, 1.0)]
    cf, *_ = continuous_responses(m, FLIGHT, gc, PSD_FINE)
    lc = lyapunov_continuous(m, FLIGHT, gc, PSD_FINE,
                             rfa_settings=RfaSettings(form="roger", n_lags=4, zones="model",
                                                      gust_rate_term=False))
    assert np.max(np.abs(lc.stats[0].rms[cols] / cf[0].rms[cols] - 1)) < ZONE_DELAY_TOL


def test_delay_filter_is_the_seed_approximation():
    T, n = 0.05, 3
    f = delay_filter(T, n)
    s = 1j * np.array([1.0, 10.0, 60.0])
    H = f.freqresp(s)  # (ns, 2 outputs, 2 inputs)
    approx = 1.0 / (1.0 + T * s / n) ** n
    np.testing.assert_allclose(H[:, 0, 0], approx, rtol=1e-12)
    np.testing.assert_allclose(H[:, 1, 0], s * approx, rtol=1e-12)
    np.testing.assert_array_equal(H[:, :, 1], 0.0)  # w' is not needed
    f1 = delay_filter(T, 1)  # seed Eq. 37
    np.testing.assert_allclose(f1.freqresp(s)[:, 1, 0], s / (1 + T * s), rtol=1e-12)
    assert delay_filter(0.0, 3).nx == 0


@pytest.mark.slow  # ~18 s; the fast tier keeps test_two_zones_with_delay_filters_match_...
@pytest.mark.skipif(not GTA.exists(), reason="GTA model not built")
def test_gta_far_reference_point_fails_and_zones_recover():
    """Seed Fig. 2: x0 = -51.4 m spirals; wing and tail zones do not (the runner's fit)."""
    from gustloads.directions import family_model
    from gustloads.model.hdf5 import read_model
    from gustloads.runner import RUNNER_RFA

    m = family_model(read_model(GTA), ["vertical"])  # the symmetric modes (vertical gusts)
    assert m.n_modes == 9
    fl = FlightCondition(mach=0.3, tas_mps=102.89, density_kgm3=1.225)  # 200 kn, sea level
    gusts = [DiscreteGust(H, 10.0) for H in (10.0, 30.0, 60.0)]
    fd, *_ = discrete_responses(m, fl, gusts, SolverSettings())
    i = [output_names(m)[0].index("wingtip_acc")]
    far = fit_model(m, 0.3, RfaSettings(**RUNNER_RFA, x0=-51.4))
    assert far.error > 0.15 and far.term_max_error[:, far.gust].max() > 1.0
    run = state_space_discrete(m, fl, gusts, rfa=far)
    assert any("approximation error" in w for w in run.warnings)  # reported
    assert _rel(_peaks(run.responses), _peaks(fd), i) > 0.2  # measured 18-66 %
    zones = fit_model(m, 0.3, RfaSettings(**RUNNER_RFA, zones=((0, 2), (1,))))
    assert zones.zone_x0 == pytest.approx((7.115625, 20.1))
    assert zones.term_max_error[:, zones.gust].max() < 0.2 * far.term_max_error[:, far.gust].max()
    assert zones.error < 0.1 * far.error
    ss = with_delay_filters(build_system(m, fl, zones), 3)
    assert ss.nu == 2 and max(ss.eigenvalues().real) < 1e-6  # rigid-body constraint: no
    # spurious unstable root (the flight-path mode stays at s = 0)
    exact = state_space_discrete(m, fl, gusts, rfa=zones)
    assert _rel(_peaks(exact.responses), _peaks(fd), i) < GTA_ZONE_EXACT_TOL  # measured 0.33 %
    lag3 = state_space_discrete(m, fl, gusts, rfa=zones, delay_order=3)
    err = _rel(_peaks(lag3.responses), _peaks(fd), i)
    assert err < ZONE_DELAY_TOL, err  # the seed's filters, order 3: measured 1.95 %


def test_pade_delay_filter_is_an_exact_all_pass_up_to_its_range():
    T, om_max = 0.126, 2 * np.pi * 42.7  # the GTA tail zone, up to the top of its table
    n = pade_delay_order(T, om_max)
    f = delay_filter(T, n, "pade")
    om = np.linspace(0.0, om_max, 300)
    H = f.freqresp(1j * om)
    w_out = H[:, 0, 0]
    rate = H[:, 1, 0] + 1j * om * H[:, 1, 1]  # {w, w'} = {1, i omega}
    np.testing.assert_allclose(np.abs(f.freqresp(1j * np.geomspace(1e-2, 1e5, 50))[:, 0, 0]),
                               1.0, rtol=1e-9)  # all-pass
    assert np.max(np.abs(w_out - np.exp(-1j * om * T))) <= PADE_DELAY_TOL
    assert np.max(np.abs(rate - 1j * om * np.exp(-1j * om * T))) <= PADE_DELAY_TOL * om_max
    assert n == pade_delay_order(T / 2, 2 * om_max)  # depends on omega T only
    assert pade_delay_order(T, om_max / 4) < n


# --------------------------------------------------------------------------- export


@pytest.mark.parametrize("suffix", [".mat", ".npz"])
def test_export_round_trip(tmp_path, suffix):
    m = make_model(TypicalSectionParams(), flap=True)
    rfa = fit_model(m, settings=RfaSettings(n_lags=3))
    ss = build_system(m, FLIGHT, rfa, LAW)
    path = export_state_space_model(tmp_path / f"plant{suffix}", ss)
    back = load_state_space_model(path)
    for k in "ABCD":
        np.testing.assert_array_equal(getattr(back, k), getattr(ss, k))
    for k in ("state_names", "input_names", "output_names", "output_units", "gust_x0", "V",
              "n_modes", "kind"):
        assert getattr(back, k) == getattr(ss, k), k
    if suffix == ".mat":  # plain MATLAB variables
        raw = scipy.io.loadmat(path)
        assert raw["A"].shape == ss.A.shape and raw["state_names"].shape == (ss.nx, 1)
    else:
        with np.load(path) as z:
            assert z["output_names"].tolist() == list(ss.output_names)
