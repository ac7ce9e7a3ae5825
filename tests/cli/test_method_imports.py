"""A -j 1 run imports each solving method's modules with the models, before the run's time.

The frequency domain's solver comes with the runner; the state-space module (with the fit
and the modal evaluation) and numpy.polynomial (the frequency domain's peak refinement) are
imported beside the model check, so that no method's import falls inside the time the run
reports ("wrote ... in X s"), which starts once the results file is open.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from gustloads.deck import parse_deck
from gustloads.runner.methods import prepare_solving, solving_modules

ROOT = Path(__file__).resolve().parents[2]
DECK = """format: gustloads-deck/1
name: imports
model: builtin:typical-section
flight: {{mach: 0.0, tas_mps: [60.0], density_kgm3: 1.225}}
gusts:
  - {{kind: discrete, gradient_m: [9.0, 30.0], amplitude_mps: 1.0}}
solver: {{method: {method}}}
"""

# in a fresh interpreter: which modules are loaded when the results file is opened, and
# the statuses of the cases
PROBE = """
import sys
import gustloads.results as results
seen = {}
init = results.ResultsWriter.__init__
def opened(self, *a, **k):
    seen.update({m: m in sys.modules for m in ("gustloads.statespace", "numpy.polynomial")})
    init(self, *a, **k)
results.ResultsWriter.__init__ = opened
from gustloads.deck import load_deck
from gustloads.runner import run_deck
s = run_deck(load_deck(sys.argv[1]), sys.argv[2], deck_file=sys.argv[1], processes=1)
print(repr(seen), s.n_failed)
"""


def _opened_with(tmp_path, method: str) -> dict:
    deck = tmp_path / f"{method}.yaml"
    deck.write_text(DECK.format(method=method))
    r = subprocess.run([sys.executable, "-c", PROBE, str(deck), str(tmp_path / "o.h5")],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    seen, failed = r.stdout.strip().splitlines()[-1].rsplit(" ", 1)
    assert failed == "0"
    return ast.literal_eval(seen)


@pytest.mark.parametrize("method", ["state-space", "hybrid"])
def test_a_state_space_run_imports_its_module_before_the_results_file_opens(tmp_path, method):
    assert _opened_with(tmp_path, method)["gustloads.statespace"]


def test_a_frequency_domain_run_imports_no_state_space_module(tmp_path):
    assert _opened_with(tmp_path, "frequency-domain") == {"gustloads.statespace": False,
                                                          "numpy.polynomial": True}


def test_solving_modules_follow_each_cases_method():
    deck = parse_deck(DECK.format(method="frequency-domain"))
    fd = deck.cases[0]
    ss = replace(fd, solver=replace(fd.solver, method="state-space"))
    assert solving_modules([fd]) == ("numpy.polynomial",)
    assert solving_modules([ss]) == ("gustloads.statespace",)
    assert solving_modules([fd, ss]) == ("numpy.polynomial", "gustloads.statespace")
    assert solving_modules([]) == ()


def test_a_closed_loop_state_space_deck_loads_the_block_forms_lapack_in_its_set_up(monkeypatch):
    """The closed loop's LAPACK wrappers (the block-diagonal form's) are loaded before the
    run, for a closed-loop state-space or hybrid case alone: the first batch does not pay
    their loading inside the run's time, and no other deck pays it at all."""
    import gustloads.modal as modal

    calls = []
    monkeypatch.setattr(modal, "load_lapack", lambda: calls.append(1))
    fd = parse_deck(DECK.format(method="frequency-domain")).cases[0]

    def case(method, control):
        return replace(fd, control=control, solver=replace(fd.solver, method=method))

    for cases, loads in (([case("frequency-domain", "eq48")], 0),
                         ([case("state-space", "open-loop"), case("hybrid", "open-loop")], 0),
                         ([case("frequency-domain", "open-loop"), case("state-space", "eq48")],
                          1),
                         ([case("hybrid", "eq48")], 1)):
        calls.clear()
        prepare_solving(cases)
        assert len(calls) == loads
