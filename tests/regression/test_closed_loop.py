"""Closed loop: first-order assembly (seed Eqs. 7-13) against the second-order path (Eqs. 4-5)."""

import subprocess
import sys

import numpy as np
import pytest
from second_order_oracle import second_order_frf

from gustloads.aero import interpolate_aero
from gustloads.builtin.typical_section import TypicalSectionParams, make_model
from gustloads.control import Actuator, ControlLaw, StateSpace, assemble
from gustloads.controlio import load_state_space, save_state_space
from gustloads.deck import parse_deck
from gustloads.errors import DeckError, ModelError
from gustloads.jobs import FlightCondition
from gustloads.model import AeroSet, Model, Outputs, Structure
from gustloads.results import read_results
from gustloads.solver import frequency_response, output_names, stability

CROSS_CHECK_TOL = 1e-8
IDENTICAL_TOL = 1e-12

V = 100.0
FLIGHT = FlightCondition(mach=0.0, tas_mps=V, density_kgm3=1.225)
WA = 2 * np.pi * 25.0  # actuator bandwidth, rad/s
ACT = Actuator("flap_act", ("flap",), (WA**3,), (1.0, 3 * WA, 3 * WA**2, WA**3))

# seed Eq. (48): low-pass 8e5/(s+100) times notch (s^2+10s+4e4)/(s^2+200s+4e4)
EQ48_NUM = tuple(8e5 * np.array([1.0, 10.0, 4e4]))
EQ48_DEN = tuple(np.convolve([1.0, 100.0], [1.0, 200.0, 4e4]))


@pytest.fixture(scope="module")
def flap_model():
    return make_model(TypicalSectionParams(), flap=True)


def _law(controller, name="simple", sensors=("plunge_acc",)):
    return ControlLaw(name, (ACT,), sensors, controller)


def test_first_order_equals_second_order_at_tabulated_k(flap_model):
    m = flap_model
    law = _law(StateSpace.from_tf([0.002], [0.05, 1.0]))  # flap from plunge acc, 1st-order filter
    k = m.aero[0].k[1:]
    omega = k * V / m.reference_length
    frf = frequency_response(m, FLIGHT, omega, system=assemble(m, law))
    ia = interpolate_aero(m.aero[0], k, L=m.reference_length, x0=0.0, x_smooth=0.0)
    xi2, delta2 = second_order_frf(m, law, ia, omega, FLIGHT.q_pa, V)
    assert np.max(np.abs(frf.xi - xi2)) / np.max(np.abs(xi2)) < CROSS_CHECK_TOL
    i = output_names(m)[0].index("flap.delta")
    assert np.max(np.abs(frf.H[:, i] - delta2[:, 0])) / np.max(np.abs(delta2)) < CROSS_CHECK_TOL
    # the control does something: the loop changes the plunge response by more than 1%
    open_ = frequency_response(m, FLIGHT, omega)
    assert np.max(np.abs(open_.xi - frf.xi)) / np.max(np.abs(open_.xi)) > 1e-2


def test_zero_gain_controller_equals_open_loop(flap_model):
    m = flap_model
    omega = np.linspace(0, 300, 301)
    cl = frequency_response(m, FLIGHT, omega, system=assemble(m, _law(StateSpace.gain([[0.0]]))))
    ol = frequency_response(m, FLIGHT, omega)
    np.testing.assert_allclose(cl.H, ol.H, rtol=IDENTICAL_TOL, atol=IDENTICAL_TOL * np.abs(
        ol.H).max())


def test_pure_gain_as_state_space_and_as_transfer_function_are_identical(flap_model):
    m = flap_model
    omega = np.linspace(0, 300, 101)
    a = frequency_response(m, FLIGHT, omega,
                           system=assemble(m, _law(StateSpace.gain([[0.003]]))))
    b = frequency_response(m, FLIGHT, omega,
                           system=assemble(m, _law(StateSpace.from_tf([0.006], [2.0]))))
    np.testing.assert_array_equal(a.H, b.H)


def test_eq48_controller_realisation_matches_its_transfer_function():
    ss = StateSpace.from_tf(EQ48_NUM, EQ48_DEN)
    s = 1j * np.geomspace(0.1, 1e4, 200)
    tf = np.polyval(EQ48_NUM, s) / np.polyval(EQ48_DEN, s)
    np.testing.assert_allclose(ss.freqresp(s)[:, 0, 0], tf, rtol=1e-10)
    # notch at 200 rad/s (about 32 Hz): |T| is reduced there relative to the low-pass alone
    lp = 8e5 / (200j + 100)
    assert abs(ss.freqresp([200j])[0, 0, 0]) < 0.1 * abs(lp)


@pytest.mark.parametrize("suffix", [".mat", ".npz", ".h5"])
def test_controller_file_round_trip(tmp_path, suffix):
    ss = StateSpace.from_tf(EQ48_NUM, EQ48_DEN)
    path = tmp_path / f"ctrl{suffix}"
    save_state_space(path, ss)
    back = load_state_space(path)
    for k in "ABCD":
        np.testing.assert_array_equal(getattr(back, k), getattr(ss, k))


def _sdof(cq):
    """SDOF with aerodynamic damping -cq*ik (negative cq: negative damping)."""
    k = np.linspace(0, 5, 11)
    st = Structure(np.array([[10.0]]), np.array([[2.0]]), np.array([[1000.0]]))
    a = AeroSet("M0", 0.0, k, (1j * k * cq)[:, None, None], Q_hG=np.full((11, 1), -1.0 + 0j),
                x0_G=0.0)
    out = Outputs(("x",), ("m",), np.ones((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)))
    return Model("sdof", 1.0, st, (a,), out)


@pytest.mark.parametrize("cq,n", [(0.5, 0), (-0.5, 2)])
def test_stability_count_matches_known_roots(cq, n):
    fl = FlightCondition(0.0, 10.0, 1.225)
    # roots of 10 s^2 + (2 + q cq / V) s + 1000: stable for cq = 0.5, unstable for -0.5
    roots = np.roots([10.0, 2.0 + fl.q_pa * cq / 10.0, 1000.0])
    assert (roots.real > 0).sum() == n
    assert stability(_sdof(cq), fl).n_unstable == n


def test_high_gain_closed_loop_is_unstable(flap_model):
    law = _law(StateSpace.from_tf([0.5], [0.05, 1.0]))
    assert stability(flap_model, FLIGHT, assemble(flap_model, law)).n_unstable > 0


DECK = """format: gustloads-deck/1
name: closed-loop
model: builtin:typical-section-flap
flight:
  mach: 0.0
  tas_mps: 100.0
  density_kgm3: 1.225
control_laws:
  simple:
    actuators:
      - name: flap_act
        surfaces: [flap]
        num: [{a3}]
        den: [1.0, {a1}, {a2}, {a3}]
    sensors: [{sensor}]
    controller:
      transfer_function: {{num: [0.002], den: [0.05, 1.0]}}
  from-file:
    actuators:
      - surfaces: [flap]
        num: [{a3}]
        den: [1.0, {a1}, {a2}, {a3}]
    sensors: [plunge_acc]
    controller: {{file: ctrl.mat}}
  wild:
    actuators:
      - surfaces: [flap]
        num: [{a3}]
        den: [1.0, {a1}, {a2}, {a3}]
    sensors: [plunge_acc]
    controller: {{gain: 0.5}}
control: [open-loop, simple, from-file, wild]
gusts:
  - kind: discrete
    gradient_m: 20.0
    amplitude_mps: 1.0
  - kind: continuous
    spectrum: dryden
solver:
  psd_grid: {{kind: log, fmin_hz: 0.001, n: 400}}
"""


def _deck(tmp_path, sensor="plunge_acc"):
    save_state_space(tmp_path / "ctrl.mat", StateSpace.from_tf([0.002], [0.05, 1.0]))
    text = DECK.format(a1=3 * WA, a2=3 * WA**2, a3=WA**3, sensor=sensor)
    path = tmp_path / "cl.yaml"
    path.write_text(text)
    return path


def test_deck_sweep_open_and_closed_loop(tmp_path):
    deck = _deck(tmp_path)
    out = tmp_path / "out.h5"
    r = subprocess.run([sys.executable, "-m", "gustloads.cli", "run", str(deck), "-o", str(out),
                        "-q"], capture_output=True, text=True)
    assert r.returncode == 3, r.stderr  # the 'wild' law is unstable: documented exit code 3
    res = read_results(out)
    control = list(res.cases["control"])
    status = list(res.cases["status"])
    assert control == ["open-loop"] * 2 + ["simple"] * 2 + ["from-file"] * 2 + ["wild"] * 2
    assert status == ["ok"] * 6 + ["unstable"] * 2
    assert "unstable" in res.cases["error"][6] and np.isnan(res.results["peak_max"][6]).all()
    # the same controller inline and from a .mat file gives the same loads
    np.testing.assert_array_equal(res.results["peak_max"][2:4], res.results["peak_max"][4:6])
    i = res.output_names.index("plunge_acc")
    assert res.results["peak_max"][2, i] != res.results["peak_max"][0, i]
    j = res.output_names.index("flap.delta")
    assert res.results["peak_max"][0, j] == 0.0 and res.results["peak_max"][2, j] != 0.0


def test_unknown_sensor_names_the_control_law(tmp_path):
    deck = _deck(tmp_path, sensor="tip_acc")
    r = subprocess.run([sys.executable, "-m", "gustloads.cli", "validate", str(deck)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "control law 'simple'" in r.stderr and "unknown sensor 'tip_acc'" in r.stderr
    assert "cl.yaml:15" in r.stderr and "control_laws.simple.sensors[0]" in r.stderr


def test_dimension_mismatch_and_unstable_controller_are_deck_errors(tmp_path):
    save_state_space(tmp_path / "ctrl.mat", StateSpace.from_tf([0.002], [0.05, 1.0]))
    base = DECK.format(a1=3 * WA, a2=3 * WA**2, a3=WA**3, sensor="plunge_acc")
    two_in = base.replace("controller: {gain: 0.5}", "controller: {gain: [[0.5, 0.1]]}")
    with pytest.raises(DeckError, match="control law 'wild'.*G_cp must be given"):
        parse_deck(two_in, base_dir=tmp_path)
    unstable = base.replace(
        "controller: {gain: 0.5}",
        "controller: {transfer_function: {num: [1.0], den: [1.0, -2.0]}}\n"
        "    require_stable_controller: true")
    with pytest.raises(DeckError, match="control law 'wild'.*controller is unstable"):
        parse_deck(unstable, base_dir=tmp_path)


def test_actuator_of_too_low_order_is_refused(flap_model):
    act = Actuator("a", ("flap",), (10.0,), (1.0, 10.0))
    with pytest.raises(ModelError, match="relative degree 1"):
        assemble(flap_model, ControlLaw("x", (act,), ("plunge_acc",), StateSpace.gain([[1.0]])))
