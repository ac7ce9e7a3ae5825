"""A deck's short window: refused where it cannot hold the lead-in, recorded where it is outgrown.

``solver.time_window_s`` short of the automatic ``t_before_s`` at one speed of a deck: the
frequency-domain and state-space methods refuse that speed's cases with one reason, which
names the deck keys to change and the windows that would do; the other speed's cases are
solved, and the run ends with exit 3 with every case recorded. There the response has not
decayed by the window's end: the frequency domain keeps the window and warns, the state-space and
hybrid methods simulate on until it has, and say so in each case's warnings (never silently
past what the deck fixed); these warnings are all of the summary's "window" kind.
"""

from __future__ import annotations

import pytest

from gustloads.builtin import load_builtin
from gustloads.cli import main
from gustloads.cli.common import EXIT_CASES_FAILED
from gustloads.errors import SolveError
from gustloads.jobs import DiscreteGust, FlightCondition, SolverSettings
from gustloads.results import read_results
from gustloads.solver import default_time_grid
from gustloads.warnsummary import kinds_of, split_warnings

SLOW, FAST = 50.0, 100.0
"""m/s. With the 30 m gust the automatic t_before_s is a quarter of 2H/V: 0.3 s at SLOW,
0.15 s at FAST (the typical section has no box ahead of x0). The 2 m gust's time step is a
fifteenth of the 30 m one's: the state space runs them as two batches."""
WINDOW = 0.25
"""s: between the two."""

DECK = f"""format: gustloads-deck/1
name: short-window
model: builtin:typical-section
flight: {{mach: 0.0, tas_mps: [{SLOW}, {FAST}], density_kgm3: 1.225}}
gusts:
  - {{kind: discrete, gradient_m: [2.0, 30.0], amplitude_mps: 1.0, direction: both}}
solver: {{method: METHOD, time_window_s: {WINDOW}}}
"""


def _refusal(**solver) -> str:
    model = load_builtin("typical-section")
    flight = FlightCondition(mach=0.0, tas_mps=SLOW, density_kgm3=1.225)
    gusts = [DiscreteGust(gradient_m=h, amplitude_mps=1.0) for h in (2.0, 30.0)]
    with pytest.raises(SolveError) as info:
        default_time_grid(model, flight, gusts, SolverSettings(**solver))
    return str(info.value)


def test_refusal_names_the_keys_and_the_windows_that_would_do():
    msg = _refusal(time_window_s=WINDOW)
    assert msg.startswith(f"time window {WINDOW:g} s (solver.time_window_s) is not longer than "
                          f"the automatic t_before_s 0.3 s")
    # what to set, by key path: a longer window (the automatic one: leave the key out), or
    # a shorter lead-in
    assert "lengthen the window beyond 1.5 s" in msg  # 0.3 + 2 x 30 / 50 s
    assert "(or leave it out: 6.3 s)" in msg  # + 4 x 1.2 s of settling
    assert msg.endswith(f"set solver.t_before_s below {WINDOW:g} s")
    given = _refusal(time_window_s=WINDOW, t_before_s=0.4)
    assert given.startswith(f"time window {WINDOW:g} s (solver.time_window_s) is not longer "
                            f"than solver.t_before_s 0.4 s")
    assert given.endswith(f"lower solver.t_before_s below {WINDOW:g} s")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Each method's ``gustloads run`` of the deck, in process: (exit code, results' cases)."""
    tmp = tmp_path_factory.mktemp("short-window")
    out = {}
    for method in ("frequency-domain", "state-space", "hybrid"):
        deck = tmp / f"{method}.yaml"
        deck.write_text(DECK.replace("METHOD", method))
        res = tmp / f"{method}.h5"
        try:
            main(["run", str(deck), "-o", str(res), "-j", "1", "-q"])
            code = 0
        except SystemExit as exc:
            code = exc.code
        out[method] = (code, read_results(res).cases)
    return out


def test_both_methods_refuse_the_same_cases_with_one_reason_and_go_on(runs):
    errors = {}
    for method, (code, cases) in runs.items():
        assert code == EXIT_CASES_FAILED, method
        slow = cases["tas_mps"] == SLOW
        assert len(slow) == 8  # every case recorded
        assert set(cases["status"][slow]) == {"failed"}
        assert set(cases["status"][~slow]) == {"ok"}
        reasons = set(cases["error"][slow])
        assert len(reasons) == 1
        errors[method] = reasons.pop()
    assert errors["frequency-domain"] == errors["state-space"] == errors["hybrid"]
    assert errors["state-space"] == _refusal(time_window_s=WINDOW)


def _window_warnings(cases) -> set:
    fast = cases["tas_mps"] == FAST
    return {w for text in cases["warnings"][fast] for w in split_warnings(text)
            if "window" in kinds_of(w)}


def test_the_state_space_past_the_decks_window_says_so_as_the_frequency_domain_warns(runs):
    fd = _window_warnings(runs["frequency-domain"][1])
    assert len(fd) == 1 and fd.pop().startswith(
        f"response has not decayed at the end of the {WINDOW:g} s window")
    for method in ("state-space", "hybrid"):
        _outgrown(runs[method][1])


def _outgrown(cases):
    (note,) = (w for w in _window_warnings(cases) if "the state space simulated on" in w)
    assert note.startswith(f"response has not decayed at the end of the deck's {WINDOW:g} s "
                           f"window (solver.time_window_s): the state space simulated on, up to ")
    k = int(note.split(" s (")[1].split(" doublings")[0])
    assert k >= 1
    longer = WINDOW * 2**k
    assert f"up to {longer:.4g} s ({k} doublings), and took the peaks there" in note
    assert note.endswith(f"set solver.time_window_s to {longer:.4g} s or more, or leave it out")
    # one note for the job's cases (its two batches alike), on each of them
    assert all(note in split_warnings(t) for t in cases["warnings"][cases["tas_mps"] == FAST])


def test_validate_refuses_the_deck_with_the_same_sentence(tmp_path, capsys):
    """``gustloads validate`` names the case and gives the run's reason, exit 2."""
    deck = tmp_path / "short.yaml"
    deck.write_text(DECK.replace("METHOD", "state-space"))
    with pytest.raises(SystemExit) as info:
        main(["validate", str(deck)])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "case " in err and _refusal(time_window_s=WINDOW) in err
