"""The command line: the main job, info, validate, errors, determinism, resume."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from gustloads import __version__
from gustloads.results import read_results

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "decks" / "typical_section.yaml"
RESULT_ARRAYS = ("peak_max", "peak_min", "t_peak_max", "t_peak_min", "rms", "a_bar", "n0",
                 "p_1g", "limit_max", "limit_min")


def gl(*args, cwd=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "gustloads.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=timeout)


def test_version():
    r = gl("--version")
    assert r.returncode == 0 and __version__ in r.stdout


def test_main_job_runs_and_info_summarises(tmp_path):
    out = tmp_path / "out.h5"
    r = gl("run", EXAMPLE, "-o", out)
    assert r.returncode == 0, r.stderr
    assert out.exists() and not Path(str(out) + ".partial").exists()
    res = read_results(out)
    assert res.n_cases == 3 and res.complete
    assert list(res.cases["status"]) == ["ok"] * 3
    i = res.output_names.index("gust_velocity")
    # the discrete gusts' own peak is the amplitude; the continuous case has no peak
    np.testing.assert_allclose(res.results["peak_max"][:2, i], 1.0, rtol=1e-3)
    assert np.isnan(res.results["peak_max"][2]).all()
    assert np.isnan(res.results["rms"][:2]).all() and np.isfinite(res.results["rms"][2]).all()
    info = gl("info", out)
    assert info.returncode == 0
    assert "cases: 3 (ok 3" in info.stdout and "plunge_acc" in info.stdout


def test_results_layout_is_exactly_the_documented_one(tmp_path):
    out = tmp_path / "out.h5"
    assert gl("run", EXAMPLE, "-o", out, "-q").returncode == 0
    with h5py.File(out, "r") as f:
        assert set(f.keys()) == {"cases", "outputs", "results", "covariance", "correlated"}
        assert set(f["outputs"].keys()) == {"name", "unit"}
        assert set(f["covariance"].keys()) == {"case_index", "value"}
        assert set(f["correlated"].keys()) == {"case_index", "max", "min"}
        assert list(f["correlated"]["case_index"][()]) == [0, 1]  # the discrete cases
        assert list(f["covariance"]["case_index"][()]) == [2]  # the continuous case
        assert set(f["results"].keys()) == set(RESULT_ARRAYS)
        for name in ("id", "status", "error", "mach", "tas_mps", "eas_mps", "density_kgm3",
                     "q_pa", "altitude_m", "gust_kind", "gust_gradient_m",
                     "gust_amplitude_mps", "model", "control"):
            assert name in f["cases"], name
        for a in ("format", "format_version", "generated_by", "created", "deck_sha256",
                  "deck_text", "model_name", "model_sha256"):
            assert a in f.attrs, a
        assert f.attrs["format"] == "gustloads-results"
        ny = f["outputs"]["name"].shape[0]
        assert all(f["results"][n].shape == (3, ny) for n in RESULT_ARRAYS)
        cov = f["covariance"]["value"][0]
        assert cov.shape == (ny, ny)
        np.testing.assert_allclose(np.sqrt(np.diag(cov)), f["results"]["rms"][2], rtol=1e-12)


def test_j1_and_j2_give_identical_arrays(tmp_path):
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    assert gl("run", EXAMPLE, "-o", a, "-j", "1", "-q").returncode == 0
    assert gl("run", EXAMPLE, "-o", b, "-j", "2", "-q").returncode == 0
    ra, rb = read_results(a), read_results(b)
    for n in RESULT_ARRAYS:
        np.testing.assert_array_equal(ra.results[n], rb.results[n])
    assert list(ra.cases["id"]) == list(rb.cases["id"])


def test_validate(tmp_path):
    r = gl("validate", EXAMPLE)
    assert r.returncode == 0 and "3 cases" in r.stdout


BAD_DECK = """format: gustloads-deck/1
model: builtin:typical-section
flight:
  mach: 0.0
  tas_mps: 100.0
  densty_kgm3: 1.225
gusts:
  - kind: discrete
    gradient_m: 10.0
    amplitude_mps: 1.0
"""


def test_bad_deck_one_line_exit_2_and_output_untouched(tmp_path):
    deck = tmp_path / "bad.yaml"
    deck.write_text(BAD_DECK)
    out = tmp_path / "out.h5"
    out.write_bytes(b"precious")
    r = gl("run", deck, "-o", out, "--overwrite")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert "bad.yaml:6" in lines[0] and "densty_kgm3" in lines[0] and "density_kgm3" in lines[0]
    assert out.read_bytes() == b"precious"
    assert not Path(str(out) + ".partial").exists()


def test_existing_output_is_not_overwritten_without_flag(tmp_path):
    out = tmp_path / "out.h5"
    out.write_bytes(b"precious")
    r = gl("run", EXAMPLE, "-o", out)
    assert r.returncode == 2 and "--overwrite" in r.stderr
    assert out.read_bytes() == b"precious"


def test_debug_shows_traceback(tmp_path):
    deck = tmp_path / "bad.yaml"
    deck.write_text(BAD_DECK)
    r = gl("--debug", "run", deck, "-o", tmp_path / "o.h5")
    assert r.returncode != 0 and "Traceback" in r.stderr


def test_unknown_builtin_model_is_a_clear_error(tmp_path):
    deck = tmp_path / "d.yaml"
    deck.write_text(BAD_DECK.replace("densty", "density").replace("typical-section",
                                                                  "no-such-model"))
    r = gl("run", deck, "-o", tmp_path / "o.h5")
    assert r.returncode == 2 and "unknown builtin model 'no-such-model'" in r.stderr


SWEEP = """format: gustloads-deck/1
name: sweep
model: builtin:typical-section
flight:
  mach: 0.0
  tas_mps: [60.0, 65.0, 70.0, 75.0, 80.0, 85.0, 90.0, 95.0]
  density_kgm3: [1.225, 1.0, 0.8, 0.6]
gusts:
  - kind: discrete
    gradient_m: [9.0, 30.0, 60.0, 107.0]
    amplitude_mps: [1.0, -1.0]
  - kind: continuous
    spectrum: dryden
solver:
  psd_grid: {kind: log, fmin_hz: 0.001, n: 400}
"""


@pytest.mark.slow  # ~4 s; the fast tier resumes after SIGINT and after SIGKILL with a torn
# partial file (tests/cli/test_faults.py)
def test_sigkill_then_resume_is_bit_identical(tmp_path):
    deck = tmp_path / "sweep.yaml"
    deck.write_text(SWEEP)
    ref = tmp_path / "ref.h5"
    assert gl("run", deck, "-o", ref, "-q").returncode == 0
    out = tmp_path / "out.h5"
    partial = Path(str(out) + ".partial")
    # the worker that takes the last case stops (fault injection), so the run cannot finish
    # before the kill however fast it is; the resume runs without it
    from gustloads.deck import parse_deck
    from gustloads.runner.executors import FAULT_HANG_ENV

    last = parse_deck(SWEEP).cases[-1].id
    env = dict(os.environ, PYTHONUNBUFFERED="1", **{FAULT_HANG_ENV: last})
    p = subprocess.Popen([sys.executable, "-m", "gustloads.cli", "run", str(deck), "-o",
                          str(out), "-q", "-j", "2"], env=env)
    try:
        deadline = time.monotonic() + 120
        journal = Path(str(partial) + ".journal")
        done = 0
        while time.monotonic() < deadline and p.poll() is None and done < 3:
            time.sleep(0.05)
            # the journal's records are the batches that survive a kill
            done = len(list(journal.glob("*.rec"))) if journal.is_dir() else 0
        assert p.poll() is None, "the run ended before it was killed"
        assert done >= 3
        p.send_signal(signal.SIGKILL)
        p.wait()
    finally:
        if p.poll() is None:
            p.kill()
    assert partial.exists() and not out.exists()
    r = gl("run", deck, "-o", out, "--resume")
    assert r.returncode == 0, r.stderr
    assert "resuming" in r.stderr
    a, b = read_results(ref), read_results(out)
    for n in RESULT_ARRAYS:
        np.testing.assert_array_equal(a.results[n], b.results[n])
    assert list(a.cases["status"]) == list(b.cases["status"])


def test_resume_refuses_a_different_deck(tmp_path):
    deck = tmp_path / "sweep.yaml"
    deck.write_text(SWEEP)
    from gustloads.deck import load_deck
    from gustloads.results import ResultsWriter

    d = load_deck(deck)
    out = tmp_path / "out.h5"
    w = ResultsWriter(out, cases=d.cases, output_names=["a"], output_units=["-"],
                      deck_sha256="0" * 64, deck_text="", deck_file="", model_name="m",
                      model_sha256="x", generated_by="test")
    w.abort()
    r = gl("run", deck, "-o", out, "--resume")
    assert r.returncode == 2 and "different deck" in r.stderr


def test_info_verify_detects_tampering(tmp_path):
    out = tmp_path / "out.h5"
    assert gl("run", EXAMPLE, "-o", out, "-q").returncode == 0
    ok = gl("info", "--verify", out)
    assert ok.returncode == 0 and "checksum ok" in ok.stdout
    with h5py.File(out, "r+") as f:
        f["results"]["peak_max"][0, 0] = 123.0
    bad = gl("info", "--verify", out)
    assert bad.returncode == 1 and "MISMATCH" in bad.stdout


def test_keep_time_stores_histories_and_psds(tmp_path):
    out = tmp_path / "out.h5"
    r = gl("run", EXAMPLE, "-o", out, "-q", "--keep-time", "*dH10*", "--keep-time", "*vk*",
           "--keep-output", "lift")
    assert r.returncode == 0, r.stderr
    res = read_results(out)
    with h5py.File(out, "r") as f:
        g = f["timeseries"]
        assert sorted(g) == ["0000000", "0000002"]
        d = g["0000000"]
        assert d.attrs["kind"] == "time" and d["y"].shape[1] == 1
        i = res.output_names.index("lift")
        assert np.max(d["y"][:, 0]) == pytest.approx(res.results["peak_max"][0, i], rel=1e-3)
        c = g["0000002"]
        assert c.attrs["kind"] == "psd"
        rms2 = np.trapezoid(c["y"][:, 0], c["frequency_hz"][()])
        assert np.sqrt(rms2) == pytest.approx(res.results["rms"][2, i], rel=1e-9)


OVERFLOW_DECK = """format: gustloads-deck/1
name: overflow
model: builtin:typical-section
flight: {mach: 0.0, tas_mps: 100.0, density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: [10.0, 25.0], amplitude_mps: [1.0, 1.0e308], x0_m: -1.0}
"""


@pytest.mark.parametrize("method,jobs", [("frequency-domain", "1"), ("state-space", "1"),
                                         ("frequency-domain", "2")])
def test_cases_the_writer_fails_are_counted_exit_3(tmp_path, method, jobs):
    """A finite amplitude whose loads overflow: the writer stores those cases failed
    (non-finite loads); the summary and the exit code count them (REVIEW14 F5: before,
    "2 ok, 0 not ok" and exit 0 while /cases/status said failed)."""
    deck = tmp_path / "overflow.yaml"
    deck.write_text(OVERFLOW_DECK + f"solver: {{method: {method}}}\n")
    out = tmp_path / "out.h5"
    r = gl("run", deck, "-o", out, "-j", jobs)
    assert r.returncode == 3, r.stderr
    status = list(read_results(out).cases["status"])
    assert status.count("failed") == 2 and status.count("ok") == 2, status
    assert "(2 ok, 2 not ok)" in r.stderr + r.stdout
