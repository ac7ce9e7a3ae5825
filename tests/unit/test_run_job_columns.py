"""run_job(columnar=True): the columns equal those stacked from its CaseResults, exactly.

The discrete rows are filled from the stacked responses (a down gust's swapped and
negated), the others from their CaseResults: every kind of row is checked bitwise
against ``result_columns(run_job(job))`` -- up and down gusts, continuous gusts,
kept histories in jobs that return part of their group, the state-space method's
own histories, cases refused per case, and a job that fails whole.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from gustloads.deck import keep_time, parse_deck
from gustloads.jobs import ResultColumns, result_columns
from gustloads.runner import plan, run_job

DECKS = Path(__file__).resolve().parents[2] / "decks"
GTA = """format: gustloads-deck/1
model: builtin:gta
include: include/gta_controls.yaml
control: [open-loop, eq48]
one_g: {root_shear: 18000.0, root_bending: 68000.0}
flight: {mach: 0.3, tas_mps: 102.9, density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: [20.0, 60.0, 110.0], amplitude_mps: 10.0, direction: both}
  - {kind: continuous, spectrum: von-karman, scale_m: 762.0, sigma_mps: 10.0}
solver:
  extrapolation: hold
  psd_grid: {kind: log, fmin_hz: 0.001, fmax_hz: 50.0, n: 400}
"""

TS = """format: gustloads-deck/1
model: builtin:typical-section
flight: {mach: 0.0, tas_mps: 100.0, density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: GRADIENTS, amplitude_mps: 1.0, direction: both}
  - {kind: continuous, spectrum: dryden}
  - {kind: discrete, gradient_m: [12.0], amplitude_mps: 1.0, axis: lateral}
solver: {method: METHOD, continuous: CONT, psd_grid: {kind: log, fmin_hz: 0.0001, n: 800}}
"""


def _same(a: ResultColumns, b: ResultColumns):
    for f in dataclasses.fields(ResultColumns):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "timeseries":
            assert x.keys() == y.keys()
            for k in x:
                assert x[k].keys() == y[k].keys()
                for key in x[k]:
                    np.testing.assert_array_equal(x[k][key], y[k][key])
        elif isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, f.name
            assert np.array_equal(x, y, equal_nan=True), f.name
        else:
            assert x == y, f.name


def _check(deck):
    jobs = plan(deck.cases, deck.control_laws)
    for job in jobs:
        cols = run_job(job, columnar=True)
        ref = run_job(job)
        _same(cols, result_columns(ref, cols.ny))
        # and back: the CaseResults of the columns
        for r, s in zip(cols.results(), ref):
            assert r.index == s.index and r.status == s.status
    return jobs


def test_columns_of_closed_and_open_loop_jobs_with_up_and_down_gusts():
    jobs = _check(parse_deck(GTA, base_dir=DECKS))
    cols = run_job(jobs[1], columnar=True)
    assert len(cols) == 7 and set(cols.status) == {"ok"}
    assert cols.corr_rows.size == 6 and cols.cov_rows.size == 1  # discrete, continuous


@pytest.mark.parametrize("method,cont", [("frequency-domain", "psd"),
                                         ("state-space", "lyapunov")])
def test_columns_with_kept_histories_refused_cases_and_other_methods(method, cont):
    text = (TS.replace("GRADIENTS", str([5.0 + 2.5 * i for i in range(5)]))
            .replace("METHOD", method).replace("CONT", cont))
    d = keep_time(parse_deck(text), ["*"])
    jobs = _check(d)
    every = [run_job(j, columnar=True) for j in jobs]
    assert any(c.timeseries for c in every)
    if method == "state-space":  # the lateral gust is refused per case
        assert any(s == "failed" for c in every for s in c.status)


def test_columns_of_a_job_that_fails_whole():
    d = parse_deck(GTA, base_dir=DECKS)
    bad = dataclasses.replace(d.control_laws["eq48"], sensors=("no_such_sensor",))
    job = plan(d.cases, {**d.control_laws, "eq48": bad})[1]  # no closed loop to assemble
    cols = run_job(job, columnar=True)
    assert set(cols.status) == {"failed"} and "no_such_sensor" in cols.error[0]
    _same(cols, result_columns(run_job(job), cols.ny))


def test_a_state_space_window_too_long_for_memory_fails_its_cases_with_the_figure(monkeypatch):
    # a runaway hybrid/state-space window once had the kernel kill the process for memory
    # (a (16, 26, 1.8 M) impulse response); now the cases fail with the reason
    from gustloads import modal

    monkeypatch.setattr(modal, "IMPULSE_MEMORY_BYTES", 1024)
    text = (TS.replace("GRADIENTS", "[5.0]").replace("METHOD", "state-space")
            .replace("CONT", "lyapunov"))
    jobs = _check(parse_deck(text))
    every = [run_job(j, columnar=True) for j in jobs]
    errors = [e for c in every for s, e in zip(c.status, c.error) if s == "failed"]
    assert any("impulse response" in e and "GiB" in e for e in errors)
    monkeypatch.setattr(modal, "IMPULSE_MEMORY_BYTES", 2 * 2**30)
    again = [run_job(j, columnar=True) for j in jobs]
    assert not any("impulse response" in e for c in again for e in c.error)
