"""A window no longer than the time before the gust: each case refused, saying what to set.

``solver.time_window_s`` short of the automatic ``t_before_s`` at one speed of a deck: the
frequency-domain and state-space methods refuse that speed's cases with one reason, which
names the deck keys to change and the windows that would do; the other speed's cases are
solved, and the run ends with exit 3 with every case recorded.
"""

from __future__ import annotations

import pytest
from cli_in_process import cli_in_process

from gustloads.builtin import load_builtin
from gustloads.cli.common import EXIT_CASES_FAILED
from gustloads.errors import SolveError
from gustloads.jobs import DiscreteGust, FlightCondition, SolverSettings
from gustloads.results import read_results
from gustloads.solver import default_time_grid

SLOW, FAST = 50.0, 100.0
"""m/s. With the 30 m gust the automatic t_before_s is a quarter of 2H/V: 0.3 s at SLOW,
0.15 s at FAST (the typical section has no box ahead of x0)."""
WINDOW = 0.25
"""s: between the two."""

DECK = f"""format: gustloads-deck/1
name: short-window
model: builtin:typical-section
flight: {{mach: 0.0, tas_mps: [{SLOW}, {FAST}], density_kgm3: 1.225}}
gusts:
  - {{kind: discrete, gradient_m: [10.0, 30.0], amplitude_mps: 1.0, direction: both}}
solver: {{method: METHOD, time_window_s: {WINDOW}}}
"""


def _refusal(**solver) -> str:
    model = load_builtin("typical-section")
    flight = FlightCondition(mach=0.0, tas_mps=SLOW, density_kgm3=1.225)
    gusts = [DiscreteGust(gradient_m=h, amplitude_mps=1.0) for h in (10.0, 30.0)]
    with pytest.raises(SolveError) as info:
        default_time_grid(model, flight, gusts, SolverSettings(**solver))
    return str(info.value)


def test_refusal_names_the_keys_and_the_windows_that_would_do():
    msg = _refusal(time_window_s=WINDOW)
    assert msg.startswith(f"solver.time_window_s {WINDOW:g} s is not longer than the automatic "
                          f"t_before_s 0.3 s")
    # what to set, by key path: a longer window (the automatic one: leave the key out), or
    # a shorter lead-in
    assert "lengthen solver.time_window_s beyond 1.5 s" in msg  # 0.3 + 2 x 30 / 50 s
    assert "leave it out for the automatic 6.3 s" in msg  # + 4 x 1.2 s of settling
    assert msg.endswith(f"set solver.t_before_s below {WINDOW:g} s")
    given = _refusal(time_window_s=WINDOW, t_before_s=0.4)
    assert given.startswith(f"solver.time_window_s {WINDOW:g} s is not longer than "
                            f"solver.t_before_s 0.4 s")
    assert given.endswith(f"lower solver.t_before_s below {WINDOW:g} s")


def test_both_methods_refuse_the_same_cases_with_one_reason_and_go_on(tmp_path, capsys):
    errors = {}
    for method in ("frequency-domain", "state-space"):
        deck = tmp_path / f"{method}.yaml"
        deck.write_text(DECK.replace("METHOD", method))
        out = tmp_path / f"{method}.h5"
        code, _, err = cli_in_process(capsys, "run", deck, "-o", out, "-j", "1", "-q")
        assert code == EXIT_CASES_FAILED, err
        cases = read_results(out).cases
        slow = cases["tas_mps"] == SLOW
        assert len(slow) == 8  # every case recorded
        assert set(cases["status"][slow]) == {"failed"}
        assert set(cases["status"][~slow]) == {"ok"}
        reasons = set(cases["error"][slow])
        assert len(reasons) == 1
        errors[method] = reasons.pop()
    assert errors["frequency-domain"] == errors["state-space"]
    assert errors["state-space"] == _refusal(time_window_s=WINDOW)
