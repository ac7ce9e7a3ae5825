"""A closed-loop state-space job assembles its control law once, and builds the same system.

``run_job`` keeps the job's closed loop (``gustloads.control.assemble``, its stability count's);
the state-space method builds its model (seed Eqs. 16-22) on that very object instead of
assembling the law a second time, with bit-identical matrices.
"""

from __future__ import annotations

import numpy as np

import gustloads.control as control
import gustloads.statespace as statespace
from gustloads.builtin.typical_section import TypicalSectionParams, make_model
from gustloads.control import Actuator, ControlLaw, StateSpace, assemble
from gustloads.deck import parse_deck
from gustloads.jobs import FlightCondition
from gustloads.rfa import RfaSettings, fit_model
from gustloads.runner import plan, run_job

WA = 2 * np.pi * 25.0
"""Actuator bandwidth, rad/s (third order: relative degree 3, as the state space needs)."""
LAW = ControlLaw("loop", (Actuator("flap_act", ("flap",), (WA**3,),
                                   (1.0, 3 * WA, 3 * WA**2, WA**3)),),
                 ("plunge_acc",), StateSpace.from_tf([0.002], [0.05, 1.0]))
FLIGHT = FlightCondition(mach=0.0, tas_mps=100.0, density_kgm3=1.225)

DECK = """format: gustloads-deck/1
name: one-assembly
model: builtin:typical-section-flap
flight: {mach: 0.0, tas_mps: [80.0], density_kgm3: 1.225}
control_laws:
  loop:
    actuators:
      - surfaces: [flap]
        num: [3875784.585]
        den: [1.0, 471.238898, 74022.033, 3875784.585]
    sensors: [plunge_acc]
    controller:
      transfer_function: {num: [0.002], den: [0.05, 1.0]}
control: [loop]
gusts:
  - {kind: discrete, gradient_m: [10.0, 30.0], amplitude_mps: 1.0}
solver: {method: state-space}
"""


def test_build_system_on_a_given_closed_loop_is_bit_identical():
    model = make_model(TypicalSectionParams(), flap=True)
    rfa = fit_model(model, settings=RfaSettings(n_lags=3))
    own = statespace.build_system(model, FLIGHT, rfa, LAW)
    given = statespace.build_system(model, FLIGHT, rfa, LAW, closed_loop=assemble(model, LAW))
    for k in "ABCD":
        assert np.array_equal(getattr(given, k), getattr(own, k)), k
    assert given.state_names == own.state_names


def test_a_closed_loop_state_space_job_assembles_its_law_once(monkeypatch):
    calls = []
    real = control.assemble

    def counted(model, law):
        calls.append(law.name)
        return real(model, law)

    # both users: the runner's closed loop (solve_job imports it from gustloads.control)
    # and the state-space model's
    monkeypatch.setattr("gustloads.runner.solve_job.assemble", counted)
    monkeypatch.setattr(statespace, "assemble", counted)
    deck = parse_deck(DECK)
    (job,) = plan(deck.cases, deck.control_laws)
    res = run_job(job)
    assert [r.status for r in res] == ["ok", "ok"], [r.error for r in res]
    assert calls == ["loop"]
