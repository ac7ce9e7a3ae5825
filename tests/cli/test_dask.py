"""The same job list on a 2-worker dask LocalCluster on loopback gives identical results."""

import os
import subprocess
import sys

import numpy as np
import pytest

from gustloads.results import read_results

pytest.importorskip("dask.distributed")

DECK = """format: gustloads-deck/1
name: dask
model: builtin:typical-section
flight:
  mach: 0.0
  tas_mps: [70.0, 80.0, 90.0]
  density_kgm3: [1.225, 0.9]
gusts:
  - kind: discrete
    gradient_m: [9.0, 30.0]
    amplitude_mps: 1.0
    direction: both
  - kind: continuous
    spectrum: von-karman
solver:
  psd_grid: {kind: log, fmin_hz: 0.001, n: 300}
"""


@pytest.mark.slow  # two worker processes started by dask (~4 s); the fast tier's dask check is
# test_dask_external_scheduler (same executor code, an in-process cluster)
def test_dask_local_cluster_equals_process_pool(tmp_path):
    deck = tmp_path / "d.yaml"
    deck.write_text(DECK)
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    run = [sys.executable, "-m", "gustloads.cli", "run", str(deck), "-q", "-j", "2"]
    ra = subprocess.run(run + ["-o", str(a)], capture_output=True, text=True, timeout=300)
    assert ra.returncode == 0, ra.stderr
    rb = subprocess.run(run + ["-o", str(b), "--executor", "dask-local"], capture_output=True,
                        text=True, timeout=300)
    assert rb.returncode == 0, rb.stderr
    x, y = read_results(a), read_results(b)
    for n in ("peak_max", "peak_min", "t_peak_max", "rms", "a_bar", "n0"):
        np.testing.assert_array_equal(x.results[n], y.results[n])
    assert list(x.cases["status"]) == list(y.cases["status"])


def _reference(tmp_path, deck):
    ref = tmp_path / "ref.h5"
    r = subprocess.run([sys.executable, "-m", "gustloads.cli", "run", str(deck), "-q", "-o",
                        str(ref)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return read_results(ref)


@pytest.mark.slow  # dask restarts the killed workers three times (~6 s)
def test_dask_local_job_that_kills_its_workers_fails_its_cases_only(tmp_path):
    """A job that kills every worker it runs on fails with KilledWorker; the rest is exact.

    dask retries a task whose worker died on fresh workers (allowed-failures, 3), counting
    every task queued on a dying worker; the victim is the last job, so nothing queues
    behind it and only its own cases fail.
    """
    deck = tmp_path / "d.yaml"
    deck.write_text(DECK)
    ref = _reference(tmp_path, deck)
    out = tmp_path / "out.h5"
    victim = "M0.000-V90.0-rho0.9000/dH30.0-U+1.00"
    r = subprocess.run([sys.executable, "-m", "gustloads.cli", "run", str(deck), "-q", "-j", "2",
                        "-o", str(out), "--executor", "dask-local"], capture_output=True,
                       text=True, timeout=300,
                       env={**os.environ, "GUSTLOADS_FAULT_KILL_CASE": victim})
    assert r.returncode == 3, r.stderr
    res = read_results(out)
    ids = [str(i) for i in res.cases["id"]]
    assert victim in ids
    group = [i for i, c in enumerate(ids) if c.startswith("M0.000-V90.0-rho0.9000/")]
    others = [i for i in range(len(ids)) if i not in group]
    status = np.asarray(res.cases["status"]).astype(str)
    assert all(status[i] == "failed" for i in group)
    assert all("KilledWorker" in str(res.cases["error"][i]) for i in group)
    assert all(status[i] == "ok" for i in others)
    for n in ("peak_max", "peak_min", "rms", "limit_max"):
        np.testing.assert_array_equal(res.results[n][others], ref.results[n][others])


def test_dask_external_scheduler(tmp_path):
    """--executor dask --scheduler ADDRESS runs on a cluster gustloads did not start."""
    from dask.distributed import LocalCluster

    deck = tmp_path / "d.yaml"
    deck.write_text(DECK)
    ref = _reference(tmp_path, deck)
    out = tmp_path / "out.h5"
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                      host="127.0.0.1", dashboard_address=None) as cluster:
        r = subprocess.run([sys.executable, "-m", "gustloads.cli", "run", str(deck), "-q",
                            "-o", str(out), "--executor", "dask", "--scheduler",
                            cluster.scheduler_address], capture_output=True, text=True,
                           timeout=300)
    assert r.returncode == 0, r.stderr
    res = read_results(out)
    for n in ("peak_max", "peak_min", "t_peak_max", "rms", "a_bar", "n0"):
        np.testing.assert_array_equal(res.results[n], ref.results[n])
