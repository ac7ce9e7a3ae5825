"""A case's results do not depend on how the jobs are grouped, ordered or spread over processes.

Each worker keeps per-process caches across its tasks (interpolated aerodynamics, modal
matrices, the open-loop solve a closed loop of the same grid reuses, w = 0 solves, gust
spectra and the gust velocity's samples, closed-loop systems, transform buffers). Which of
them a job finds filled depends on what its worker ran before, so a cached path that
computed other numbers than the uncached one would make results depend on the task
grouping of ``-j N``. These tests run one deck's jobs each in a process of its own that
has solved nothing before (forked from a fresh interpreter that only imported gustloads and
unpickled the jobs: every cache empty, so every lookup misses), then in order and in
reverse order in this process (where earlier jobs, and earlier tests, filled the caches),
through the real results writer, and require every dataset of the results files to be
bitwise equal.
"""

import os
import pickle
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from gustloads.deck import parse_deck
from gustloads.runner import run_deck

ROOT = Path(__file__).resolve().parents[2]
"""The tree whose gustloads the fresh interpreter imports (this test's own)."""
WA = 2 * np.pi * 15.0  # the flap actuator's bandwidth, rad/s (third order)

DECK = f"""format: gustloads-deck/1
name: grouping
model: builtin:typical-section-flap
flight:
  mach: 0.0
  tas_mps: 100.0
  density_kgm3: [1.225, 0.6]
control_laws:
  damper:
    actuators:
      - surfaces: [flap]
        num: [{WA**3!r}]
        den: [1.0, {3 * WA!r}, {3 * WA**2!r}, {WA**3!r}]
    sensors: [plunge_acc]
    controller:
      transfer_function: {{num: [0.002], den: [0.05, 1.0]}}
control: [open-loop, damper]
gusts:
  - {{kind: discrete, gradient_m: [10.0, 25.0], amplitude_mps: [1.0, -1.0]}}
"""
"""2 densities x (open loop, a flap damper) x 4 discrete gusts: 16 cases in 4 jobs; a flight
condition's two laws share its grids, so the closed loop reuses the open-loop solve (and the
gust velocity's samples) when the two meet in one process; the two densities share the
airspeed, and so the gust spectra. (Continuous gusts: the slow GTA test.)"""

VARYING_ATTRS = ("created", "content_sha256")
"""File attributes that differ between two runs of the same deck (the creation time and
the checksum over it); every dataset and every other attribute must be equal."""


class _Reversed:
    """Every job in this process, last job first (an executor for run_deck)."""

    def map(self, func, jobs):
        """Yield ``func(job)`` for the jobs in reverse order."""
        for job in reversed(list(jobs)):
            yield func(job)

    def __enter__(self):
        """Return the executor itself."""
        return self

    def __exit__(self, *exc):
        """Propagate any exception."""
        return False


CLEAN_FORKS = """
import os, pickle, sys
func, jobs = pickle.load(sys.stdin.buffer)  # imports the job function's modules, solves nothing
from gustloads.runner.models import fingerprints_used
fingerprints_used({c.model for j in jobs for c in j.cases})  # as -j N's fork server preloads
out = []
for job in jobs:
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # one job in a child of this process, its results pickled, then out
        os.close(r)
        try:
            data = pickle.dumps(("ok", func(job)))
        except BaseException as exc:
            data = pickle.dumps(("error", repr(exc)))
        with os.fdopen(w, "wb") as fh:
            fh.write(data)
        os._exit(0)
    os.close(w)
    with os.fdopen(r, "rb") as fh:
        out.append(pickle.loads(fh.read()))
    os.waitpid(pid, 0)
pickle.dump(out, sys.stdout.buffer)
"""
"""A fresh interpreter that imports gustloads, unpickles the job function and the jobs, loads
their models (as the fork server of ``-j N`` does, :mod:`gustloads.runner.preload`), solves
nothing, and runs each job in a child forked from it: every child starts with every result
cache empty (a fork of the test process would inherit what earlier jobs and tests left in
them)."""


class _CleanAlone:
    """Each job in a process of its own that has solved nothing before (all caches empty)."""

    def map(self, func, jobs):
        """Yield ``func(job)`` for each job, each in a child of one fresh interpreter."""
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
        r = subprocess.run([sys.executable, "-c", CLEAN_FORKS],
                           input=pickle.dumps((func, list(jobs))), capture_output=True,
                           env=env, cwd=ROOT, timeout=600)
        assert r.returncode == 0, r.stderr.decode(errors="replace")
        for status, value in pickle.loads(r.stdout):
            assert status == "ok", value
            yield value

    def __enter__(self):
        """Return the executor itself."""
        return self

    def __exit__(self, *exc):
        """Propagate any exception."""
        return False


def _contents(path: Path) -> dict:
    """Every dataset (as an array) and attribute of a results file, by name."""
    out = {}
    with h5py.File(path, "r") as f:
        def take(name, obj):
            for k, v in obj.attrs.items():
                if not (name == "" and k in VARYING_ATTRS):
                    out[f"{name}@{k}"] = np.asarray(v)
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[()]

        take("", f)
        f.visititems(take)
    return out


def _assert_bitwise_equal(a: dict, b: dict, what: str):
    assert sorted(a) == sorted(b), what
    for name in a:
        x, y = a[name], b[name]
        assert x.dtype == y.dtype and x.shape == y.shape, (what, name)
        if x.dtype.kind in "fc":  # bitwise: NaN where NaN, -0.0 where -0.0
            differ = x.view(np.uint8).reshape(x.size, -1) != y.view(np.uint8).reshape(y.size, -1)
            n = int(np.any(differ, axis=1).sum()) if x.size else 0
            assert n == 0, (f"{what}: {name}: {n} of {x.size} values differ, by up to "
                            f"{np.nanmax(np.abs(x - y)):.3g}")
        else:
            assert np.array_equal(x, y), (what, name)


def _run(tmp_path: Path, name: str, text: str, executor) -> dict:
    out = tmp_path / f"{name}.h5"
    run_deck(parse_deck(text), str(out), deck_file="<deck>", executor=executor)
    return _contents(out)


def test_results_do_not_depend_on_job_order_or_grouping(tmp_path):
    ref = _run(tmp_path, "alone", DECK, _CleanAlone())  # every cache empty, each job
    assert any(n.startswith("results/") for n in ref)
    # processes=1: in order, in this process
    _assert_bitwise_equal(ref, _run(tmp_path, "in_order", DECK, "process"), "in order")
    _assert_bitwise_equal(ref, _run(tmp_path, "reversed", DECK, _Reversed()), "reversed")


GTA_DECK = """format: gustloads-deck/1
name: gta-grouping
include: {include}
model: builtin:gta
flight:
  mach: 0.3
  tas_mps: [370.0, 380.0]
  density_kgm3: 0.3
control: [open-loop, eq48, fin-damper]
gusts:
  - {{kind: discrete, gradient_m: [30.0], amplitude_mps: 10.0}}
  - {{kind: continuous, spectrum: von-karman, scale_m: 762.0, sigma_mps: 1.0}}
solver:
  extrapolation: hold
"""
"""The flight conditions of the 333-case sweep whose window decisions once seemed to
depend on the -j 2 grouping (REVIEW finding 2 of issue 19's eighth session: two files
from two code versions, in fact), with von Karman turbulence too; the three laws of a
flight condition share its grids."""


@pytest.mark.slow  # the GTA: about 0.5 s of CPU a job, 12 jobs three times and a pool
def test_gta_results_do_not_depend_on_grouping_or_processes(tmp_path):
    text = GTA_DECK.format(include=ROOT / "decks" / "include" / "gta_controls.yaml")
    ref = _run(tmp_path, "alone", text, _CleanAlone())
    _assert_bitwise_equal(ref, _run(tmp_path, "in_order", text, "process"), "in order")
    _assert_bitwise_equal(ref, _run(tmp_path, "reversed", text, _Reversed()), "reversed")
    out = tmp_path / "j2.h5"
    run_deck(parse_deck(text), str(out), deck_file="<deck>", processes=2)
    _assert_bitwise_equal(ref, _contents(out), "-j 2")
