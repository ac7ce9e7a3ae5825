"""Kept time histories travel in small jobs (issue 19: they stream to disk, never pile up).

A frequency-response group with more than KEPT_CASES_PER_JOB kept cases becomes
several jobs that each solve the whole group and return a part of it: bitwise the
same results and histories as the whole group in one job.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from gustloads.deck import keep_time, parse_deck
from gustloads.runner import executors
from gustloads.runner.plan import KEPT_CASES_PER_JOB, Job, plan
from gustloads.runner.solve_job import run_job

# the package exports the function `plan` under the submodule's name
plan_module = importlib.import_module("gustloads.runner.plan")

GRADIENTS = [5.0 + 2.5 * i for i in range(2 * KEPT_CASES_PER_JOB + 3)]
DECK = f"""
format: gustloads-deck/1
name: kept
model: builtin:typical-section
flight:
  mach: 0.0
  tas_mps: 100.0
  density_kgm3: 1.225
gusts:
  - kind: discrete
    gradient_m: {GRADIENTS}
    amplitude_mps: 1.0
    x0_m: -1.0
  - kind: continuous
    spectrum: von-karman
    scale_m: 762.0
"""


def _deck(patterns):
    d = parse_deck(DECK)
    return keep_time(d, patterns) if patterns else d


def _run(jobs):
    return {r.index: r for job in jobs for r in run_job(job)}


def test_a_group_with_many_kept_cases_is_split():
    d = _deck(["*dH*"])
    jobs = plan(d.cases, d.control_laws)
    kept = [sum(c.keep_time is not None for c in j.returned()) for j in jobs]
    assert max(kept) <= KEPT_CASES_PER_JOB and sum(kept) == len(GRADIENTS)
    assert len(jobs) == 1 + -(-len(GRADIENTS) // KEPT_CASES_PER_JOB)
    # each job solves the whole group; together they return every case once
    assert all(j.cases == d.cases for j in jobs)
    idx = sorted(c.index for j in jobs for c in j.returned())
    assert idx == list(range(len(d.cases)))
    assert [c.keep_time for c in jobs[0].returned()] == [None]  # the von Karman case
    results = [r.index for j in jobs for r in run_job(j)]
    assert sorted(results) == idx
    # a job of kept cases is never bundled with its neighbours
    assert all(len(b) == 1 for b in executors._bundles(jobs))


def test_returns_must_be_the_jobs_own_cases():
    d = _deck(None)
    with pytest.raises(ValueError, match="Job.returns"):
        Job(d.cases, None, (len(d.cases) + 5,))
    with pytest.raises(ValueError, match="Job.returns"):
        Job(d.cases, None, ())


def test_few_kept_cases_stay_in_one_job():
    d = _deck(["*dH5.0*", "*vk*"])
    assert len(plan(d.cases, d.control_laws)) == 1
    assert len(plan(_deck(None).cases)) == 1


def test_split_jobs_give_the_whole_groups_results_bitwise(monkeypatch):
    d = _deck(["*"])
    split = _run(plan(d.cases, d.control_laws))
    monkeypatch.setattr(plan_module, "KEPT_CASES_PER_JOB", 10 ** 6)
    whole_jobs = plan(d.cases, d.control_laws)
    assert len(whole_jobs) == 1
    whole = _run(whole_jobs)
    assert sorted(split) == sorted(whole) == list(range(len(d.cases)))
    for i, a in split.items():
        b = whole[i]
        assert a.status == b.status == "ok", (a.error, b.error)
        for name in ("peak_max", "peak_min", "rms"):
            x, y = getattr(a, name), getattr(b, name)
            if x is None:
                assert y is None
                continue
            np.testing.assert_array_equal(x, y, err_msg=f"case {i} {name}")
        assert a.timeseries["kind"] == b.timeseries["kind"]
        np.testing.assert_array_equal(a.timeseries["x"], b.timeseries["x"])
        np.testing.assert_array_equal(a.timeseries["y"], b.timeseries["y"])
        assert a.warnings == b.warnings
    # the evaluations are counted once per job that solves
    assert sum(r.n_frf for r in split.values()) > sum(r.n_frf for r in whole.values()) > 0


@pytest.mark.parametrize("n", [KEPT_CASES_PER_JOB, KEPT_CASES_PER_JOB + 1])
def test_the_limit_is_inclusive(n):
    d = _deck([f"*dH{g}*" for g in GRADIENTS[:n]])
    jobs = plan(d.cases, d.control_laws)
    assert len(jobs) == (1 if n <= KEPT_CASES_PER_JOB else 3)


def test_a_resumed_group_is_solved_whole_and_returns_what_is_left():
    d = _deck(["*"])
    whole = _run(plan(d.cases, d.control_laws))
    left = frozenset(range(3, len(d.cases), 2))  # an interruption left every other case
    jobs = plan(d.cases, d.control_laws, only=left)
    assert all(j.cases == d.cases for j in jobs)
    got = _run(jobs)
    assert sorted(got) == sorted(left)
    for i, r in got.items():
        np.testing.assert_array_equal(r.timeseries["y"], whole[i].timeseries["y"])
        for name in ("peak_max", "rms"):
            np.testing.assert_array_equal(getattr(r, name), getattr(whole[i], name))
    assert plan(d.cases, d.control_laws, only=frozenset()) == []


def test_a_part_of_a_group_whose_solve_fails_reports_its_own_cases():
    # REVIEW13 F2: the discrete group's solve raises (a window shorter than t_before); the
    # job returns a part of the group: its cases are failed with the reason, the others
    # are the other part's (a KeyError in the columns before, killing the run)
    d = parse_deck(DECK.replace("gusts:", "solver:\n  time_window_s: 0.05\ngusts:"))
    disc = [c.index for c in d.cases if c.gust.kind == "discrete"]
    cont = [c.index for c in d.cases if c.gust.kind == "continuous"]
    mine = (disc[1], cont[0])
    job = Job(tuple(d.cases), returns=mine)
    rows = run_job(job)
    assert [r.index for r in rows] == list(mine)
    assert rows[0].status == "failed" and "time window 0.05 s" in rows[0].error
    assert rows[1].status == "ok" and np.all(np.isfinite(rows[1].rms))
    cols = run_job(job, columnar=True)
    assert tuple(cols.status) == ("failed", "ok")
    assert cols.error[0] == rows[0].error and cols.error[1] == ""
    np.testing.assert_array_equal(cols.loads[4, 1], rows[1].rms)
