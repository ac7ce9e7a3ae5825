"""Fault injection: killed workers, interrupted and concurrent runs, write failures."""

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from gustloads.results import read_results

ARRAYS = ("peak_max", "peak_min", "rms", "limit_max")


def _same_results(res, reference) -> None:
    """The arrays of ARRAYS and /correlated equal the uninterrupted run's, NaN for NaN.

    /correlated is not journaled: a resume takes its rows from the interrupted file where
    their CRC verifies and runs the other cases again.
    """
    for n in ARRAYS:
        np.testing.assert_array_equal(res.results[n], reference.results[n])
    np.testing.assert_array_equal(res.correlated_index, reference.correlated_index)
    assert reference.correlated_max is not None and reference.correlated_max.size
    np.testing.assert_array_equal(res.correlated_max, reference.correlated_max)
    np.testing.assert_array_equal(res.correlated_min, reference.correlated_min)


def _says_complete_but_is_not(path) -> bool:
    """A file whose root says complete must verify and hold no pending case."""
    from gustloads.errors import ResultsError
    from gustloads.results import verify

    if not Path(path).exists():
        return False
    with h5py.File(path, "r", locking=False) as f:
        if not bool(f.attrs.get("complete", False)):
            return False
    try:
        ok = verify(path)[0]
        res = read_results(path)
    except ResultsError:
        return True
    return not ok or bool(np.any(np.asarray(res.cases["status"]).astype(str) == "pending"))


@pytest.fixture()
def fault(request, run_tallies):
    """Count this test's fault; it counts as survived when the test passes (the tally
    ends the run: tests/conftest.py)."""
    tally = run_tallies
    name = request.node.name
    tally.faults_injected.add(name)

    def survived(lost: int = 0, outputs=()):
        tally.faults_lost += lost
        false = sum(_says_complete_but_is_not(p) for p in outputs)
        tally.faults_false_complete += false
        if not lost and not false:
            tally.faults_survived.add(name)

    def not_injected(reason: str):
        tally.faults_injected.discard(name)
        pytest.skip(reason)

    survived.skip = not_injected
    return survived


DECK = """format: gustloads-deck/1
name: faults
model: builtin:typical-section
flight:
  mach: 0.0
  tas_mps: [60.0, 64.0, 68.0, 70.0, 74.0, 78.0, 84.0, 90.0]
  density_kgm3: [1.225, 1.1, 1.0, 0.9, 0.8]
gusts:
  - kind: discrete
    gradient_m: [9.0, 30.0, 60.0]
    amplitude_mps: 1.0
    direction: both
  - kind: continuous
    spectrum: dryden
solver:
  psd_grid: {kind: log, fmin_hz: 0.001, n: 300}
"""
VICTIM = "M0.000-V70.0-rho1.2250/dH30.0-U+1.00"


JOURNAL_ROWS_BEFORE_STOP = 3
"""Journal batches a run has written before a test interrupts or kills it."""
STARTUP_WATCHDOG_S = 300
"""Watchdog of the wait for those batches (a loaded machine starts slowly); a hang fails."""


def _wait_for_journal(p, out) -> bool:
    """Wait until the run ``p`` writing ``out`` has journaled JOURNAL_ROWS_BEFORE_STOP
    batches (rows reach the journal at once, the .partial HDF5 file a chunk at a time):
    then its SIGINT handler is in place and work is on disk. False if the run ended first.
    """
    journal = Path(str(out) + ".partial.journal")
    deadline = time.monotonic() + STARTUP_WATCHDOG_S
    while p.poll() is None:
        if journal.is_dir() and len(list(journal.glob("*.rec"))) >= JOURNAL_ROWS_BEFORE_STOP:
            return True
        assert time.monotonic() < deadline, (
            f"no {JOURNAL_ROWS_BEFORE_STOP} journal batches after {STARTUP_WATCHDOG_S} s")
        time.sleep(0.05)  # polling interval only: the condition is the journal
    return False


def gl(*args, env=None, **kw):
    return subprocess.run([sys.executable, "-m", "gustloads.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, **(env or {})}, **kw)


@pytest.fixture()
def deck(tmp_path):
    p = tmp_path / "faults.yaml"
    p.write_text(DECK)
    return p


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run, once per module (the tests compare with it, never change it)."""
    work = tmp_path_factory.mktemp("reference")
    deck, ref = work / "faults.yaml", work / "ref.h5"
    deck.write_text(DECK)
    assert gl("run", deck, "-o", ref, "-q").returncode == 0
    return read_results(ref)


@pytest.mark.slow  # a 2-worker pool restarted twice (~5 s)
def test_worker_killed_twice_fails_its_cases_only(deck, tmp_path, reference, fault):
    out = tmp_path / "out.h5"
    r = gl("run", deck, "-o", out, "-j", "2", "-q", env={"GUSTLOADS_FAULT_KILL_CASE": VICTIM})
    assert r.returncode == 3, r.stderr
    res = read_results(out)
    ids = list(res.cases["id"])
    group = [i for i, c in enumerate(ids) if c.startswith("M0.000-V70.0-rho1.2250/")]
    status = np.asarray(res.cases["status"]).astype(str)
    assert all(status[i] == "failed" for i in group)
    assert all("died twice" in str(res.cases["error"][i]) for i in group)
    others = [i for i in range(len(ids)) if i not in group]
    assert all(status[i] == "ok" for i in others)
    for n in ARRAYS:
        np.testing.assert_array_equal(res.results[n][others], reference.results[n][others])
    fault(outputs=[out])


def _children(pid):
    out = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                stat = (p / "stat").read_text().split()
            except OSError:
                continue
            if int(stat[3]) == pid:
                out.append(int(p.name))
    return out



def _cmdline(pid) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
    except OSError:
        return ""


def _fork_servers(pid):
    """The multiprocessing fork servers among the children of a run (a fork of the run
    itself is named gustloads-pool, gustloads.forkserver)."""
    return [k for k in _children(pid)
            if "forkserver" in _cmdline(k) or _comm(k) == "gustloads-pool"]


def _comm(pid) -> str:
    try:
        return Path(f"/proc/{pid}/comm").read_text().strip()
    except OSError:
        return ""


def _pool_workers(pid):
    """The worker processes of a run: spawned children, or the children of its fork server."""
    return ([k for k in _children(pid) if "spawn_main" in _cmdline(k)]
            + [w for s in _fork_servers(pid) for w in _children(s)])


@pytest.mark.slow  # a 2-worker pool, one killed and restarted (~5 s)
def test_external_sigkill_of_a_worker_is_retried_and_results_are_identical(deck, tmp_path,
                                                                             reference, fault):
    out = tmp_path / "out.h5"
    p = subprocess.Popen([sys.executable, "-m", "gustloads.cli", "run", str(deck), "-o",
                          str(out), "-j", "2", "-q"], stderr=subprocess.PIPE, text=True)
    killed = False
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and p.poll() is None and not killed:
        time.sleep(0.2)
        kids = _pool_workers(p.pid)
        if len(kids) >= 2:
            os.kill(kids[0], signal.SIGKILL)
            killed = True
    _, err = p.communicate(timeout=300)
    if not killed:
        fault.skip("the run ended before a worker could be killed")
    assert p.returncode == 0, err
    res = read_results(out)
    assert set(np.asarray(res.cases["status"]).astype(str)) == {"ok"}
    _same_results(res, reference)
    fault(outputs=[out])



def test_sigint_keeps_partial_and_resume_completes_identically(deck, tmp_path, reference, fault):
    out = tmp_path / "out.h5"
    partial = Path(str(out) + ".partial")
    p = subprocess.Popen([sys.executable, "-m", "gustloads.cli", "run", str(deck), "-o",
                          str(out), "-q"], stderr=subprocess.PIPE, text=True)
    if not _wait_for_journal(p, out):
        fault.skip("the run finished before it could be interrupted")
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130 and "--resume" in err
    assert partial.exists() and not out.exists()
    r = gl("run", deck, "-o", out, "--resume", "-q")
    assert r.returncode == 0, r.stderr
    res = read_results(out)
    _same_results(res, reference)
    fault(outputs=[out])



def test_second_run_on_the_same_output_refuses(deck, tmp_path, fault):
    out = tmp_path / "out.h5"
    Path(str(out) + ".partial").write_bytes(b"")  # a run in progress holds it
    r = gl("run", deck, "-o", out)
    assert r.returncode == 2 and ".partial: exists" in r.stderr
    assert not out.exists()
    fault()



def test_write_failure_is_a_clear_error_and_written_results_stay_readable(
        deck, tmp_path, monkeypatch, capsys, fault):
    from gustloads import cli
    from gustloads.results import ResultsWriter

    calls = {"n": 0}
    real = ResultsWriter.write

    def failing(self, results):
        calls["n"] += 1
        if calls["n"] > 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(self, results)

    monkeypatch.setattr(ResultsWriter, "write", failing)
    out = tmp_path / "out.h5"
    with pytest.raises(SystemExit) as e:
        cli.main(["run", str(deck), "-o", str(out), "-q"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "No space left on device" in err and "--resume" in err
    assert len(err.strip().splitlines()) == 1
    res = read_results(str(out) + ".partial")
    status = np.asarray(res.cases["status"]).astype(str)
    assert (status != "pending").sum() == 2 * 7 and not res.complete
    monkeypatch.setattr(ResultsWriter, "write", real)
    cli.main(["run", str(deck), "-o", str(out), "-q", "--resume"])  # returns on success
    assert read_results(out).complete
    fault(outputs=[out])



def test_resume_rebuilds_a_damaged_partial_file_from_the_journal(deck, tmp_path, reference, fault):
    out = tmp_path / "out.h5"
    p = subprocess.Popen([sys.executable, "-m", "gustloads.cli", "run", str(deck), "-o",
                          str(out), "-q"])
    journal = Path(str(out) + ".partial.journal")
    if not _wait_for_journal(p, out):
        fault.skip("the run finished before it could be killed")
    p.kill()
    p.wait()
    partial = Path(str(out) + ".partial")
    partial.write_bytes(partial.read_bytes()[:4096])  # a torn HDF5 file
    r = gl("run", deck, "-o", out, "--resume", "-q")
    assert r.returncode == 0, r.stderr
    res = read_results(out)
    _same_results(res, reference)
    assert not journal.exists()
    fault(outputs=[out])


def _file_size_limit(nbytes):
    """preexec_fn: every file of the child may grow to ``nbytes`` (EFBIG beyond, like a
    full disk; SIGXFSZ ignored so that the write fails instead of killing the process)."""
    import resource

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))

    return limit


def test_full_disk_is_one_line_exit_2_and_nothing_is_left(deck, tmp_path, reference, fault):
    """A full disk gave a segfault (exit 139) with hundreds of traceback lines (issue 20).
    HDF5 2.0 can crash inside a flush that fails, so the writer first checks with a plain
    write that the disk takes the file's start (RLIMIT_FSIZE plays the full disk: every
    write past 300 KiB fails); a failure later leaves the HDF5 file unclosed and the
    journal intact (results.py ``_abandon``)."""
    out = tmp_path / "out.h5"
    r = subprocess.run([sys.executable, "-m", "gustloads.cli", "run", str(deck), "-o",
                        str(out), "-q"], capture_output=True, text=True, timeout=300,
                       preexec_fn=_file_size_limit(300 << 10))
    assert r.returncode == 2, r.stderr[-2000:]
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "no room for the results file (File too large" in lines[0]
    assert "Traceback" not in r.stderr
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith("out.h5")] == []
    r = gl("run", deck, "-o", out, "-q")  # with room again
    assert r.returncode == 0, r.stderr
    res = read_results(out)
    _same_results(res, reference)
    fault(outputs=[out])


# A disk that fills up in mid-run, played in the child process by HDF5's flush failing the
# way h5py reports it (a RuntimeError whose report carries the system's reason), by the
# journal's write or the in-place write of /correlated rows failing with ENOSPC, after the
# first AFTER calls succeeded.
MID_RUN_FULL_DISK = """
import errno, sys
import h5py
import numpy as np
mode, after = sys.argv[1], int(sys.argv[2])
calls = [0]
def full():
    calls[0] += 1
    return calls[0] > after
if mode == "hdf5-flush":
    real_flush = h5py.File.flush
    def flush(self):
        if full():
            raise RuntimeError("Can't flush cache (file write failed: time = now, filename = "
                               "'x', file descriptor = 3, errno = 28, error message = 'No "
                               "space left on device', buf = 0x0, total write size = 4096)")
        return real_flush(self)
    h5py.File.flush = flush
elif mode == "rows":
    import gustloads.inplace as inplace
    real_rows = inplace.Rows.write
    def rows(self, ks, mx, mn):
        if full():
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_rows(self, ks, mx, mn)
    inplace.Rows.write = rows
else:
    import gustloads.results as results
    real_write = results._write_record
    def write_record(fh, strings, arrays):
        if full():
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(fh, strings, arrays)
    results._write_record = write_record
from gustloads.cli import main
main(sys.argv[3:])
"""


@pytest.mark.slow  # two runs and a resume of the fault deck (~8 s each)
@pytest.mark.parametrize("where, after", [("hdf5-flush", 2), ("rows", 2), ("journal", 3)])
def test_a_disk_full_in_mid_run_is_one_line_exit_2_and_resumes_identically(
        deck, tmp_path, reference, fault, where, after):
    """Full disk in the middle of a run (issue 20): one line, exit 2, no traceback and no
    segfault; the journal keeps every batch written before, and --resume finishes the run
    with results identical to an uninterrupted one."""
    out = tmp_path / "out.h5"
    r = subprocess.run([sys.executable, "-c", MID_RUN_FULL_DISK, where, str(after), "run",
                        str(deck), "-o", str(out), "-q"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 2, r.stderr[-2000:]
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0], r.stderr[-2000:]
    assert "--resume" in lines[0] and "Traceback" not in r.stderr
    assert not out.exists()
    journal = Path(f"{out}.partial.journal")
    records = sorted(journal.glob("*.rec"))
    if where == "journal":  # the batches journalled before the failure, and no torn one
        assert len(records) == after and not list(journal.glob(".*"))
        assert "journalling a batch failed" in lines[0]
    elif where == "rows":  # a later batch's /correlated rows, written in place, fail
        assert len(records) == after and "writing results failed" in lines[0]
    else:  # the flush after the header's and a slab's: the last slab's, at the finish (the
        # /correlated rows are written in place, with no flush of HDF5's)
        assert len(records) >= 1 and "finishing the results file failed" in lines[0]
    r = gl("run", deck, "-o", out, "-q", "--resume")
    assert r.returncode == 0, r.stderr
    assert not journal.exists()
    res = read_results(out)
    assert res.complete
    _same_results(res, reference)
    fault(outputs=[out])


@pytest.mark.slow  # 23 s: in .ci/run's bounded slow part
def test_a_stuck_worker_times_out_is_retried_once_and_fails_its_cases_only(deck, tmp_path,
                                                                          reference, fault):
    """A stopped worker hung the run forever (issue 20): --job-timeout fails its job."""
    out = tmp_path / "out.h5"
    # gl's subprocess timeout is the watchdog of a run that would hang; no speed is asserted
    r = gl("run", deck, "-o", out, "-j", "2", "-q", "--job-timeout", "10",
           env={"GUSTLOADS_FAULT_HANG_CASE": VICTIM})
    assert r.returncode == 3, r.stderr
    res = read_results(out)
    ids = list(res.cases["id"])
    group = [i for i, c in enumerate(ids) if c.startswith("M0.000-V70.0-rho1.2250/")]
    status = np.asarray(res.cases["status"]).astype(str)
    assert all(status[i] == "failed" and "timed out twice" in str(res.cases["error"][i])
               for i in group)
    others = [i for i in range(len(ids)) if i not in group]
    assert all(status[i] == "ok" for i in others)
    for n in ARRAYS:
        np.testing.assert_array_equal(res.results[n][others], reference.results[n][others])
    fault(outputs=[out])


def test_workers_die_with_their_parent(deck, tmp_path, fault):
    """Pool workers stayed alive after the main process was killed (issue 20)."""
    out = tmp_path / "out.h5"
    p = subprocess.Popen([sys.executable, "-m", "gustloads.cli", "run", str(deck), "-o",
                          str(out), "-j", "2", "-q"], stderr=subprocess.PIPE,
                         env={**os.environ, "GUSTLOADS_FAULT_HANG_CASE": VICTIM})
    try:  # never leave the hanging run behind (REVIEW11 F2)
        deadline = time.monotonic() + 60
        kids = []
        while time.monotonic() < deadline and len(kids) < 2:
            time.sleep(0.2)
            kids = _pool_workers(p.pid)
        assert len(kids) >= 2
        kids += _fork_servers(p.pid)  # the fork server goes too
    finally:
        p.kill()
        p.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(Path(f"/proc/{k}").exists() for k in kids):
        time.sleep(0.1)
    alive = [k for k in kids if Path(f"/proc/{k}").exists()
             and "Z" not in (Path(f"/proc/{k}/stat").read_text().split()[2:3] or [""])[0]]
    for k in alive:  # leave nothing behind even if the test fails
        os.kill(k, signal.SIGKILL)
    assert alive == []
    fault()


@pytest.mark.slow  # a -j 2 run killed, then resumed (~4 s); the fast tier has the in-process twin
def test_a_killed_pool_runs_spool_folder_goes_with_a_j1_resume(deck, tmp_path, reference,
                                                                fault):
    """A -j 2 run killed with its workers leaves its spool folder in /dev/shm; a -j 1
    --resume (which makes no spool folder of its own) left it there for good (p11d,
    defect 1). Now every run removes dead runs' folders: after the resume only the
    results file is left, beside the deck."""
    import tempfile

    from gustloads.runner import executors

    out = tmp_path / "out.h5"
    p = subprocess.Popen([sys.executable, "-m", "gustloads.cli", "run", str(deck), "-o",
                          str(out), "-j", "2", "-q"], stderr=subprocess.PIPE,
                         env={**os.environ, "GUSTLOADS_FAULT_HANG_CASE": VICTIM})
    try:  # never leave the hanging run behind (REVIEW11 F2)
        base = "/dev/shm" if os.access("/dev/shm", os.W_OK) else tempfile.gettempdir()
        assert _wait_for_journal(p, out)  # one case hangs: the run cannot end by itself
        spools = [n for n in os.listdir(base)
                  if n.startswith(f"{executors.SPOOL_PREFIX}{p.pid}-")]
        assert spools
        kids = _pool_workers(p.pid) + _fork_servers(p.pid)
    finally:
        p.kill()
        p.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(Path(f"/proc/{k}/cmdline").exists()
                                              and _cmdline(k) for k in kids):
        time.sleep(0.1)
    # (any other run on the host may remove the dead folder from here on, as this one must)
    r = gl("run", deck, "-o", out, "--resume", "-q")  # -j 1
    assert r.returncode == 0, r.stderr
    assert [n for n in spools if os.path.exists(os.path.join(base, n))] == []
    assert sorted(f.name for f in tmp_path.iterdir()) == ["faults.yaml", "out.h5"]
    _same_results(read_results(out), reference)
    fault(outputs=[out])


def test_a_j1_run_removes_dead_runs_spool_folders(tmp_path, capsys, fault):
    """A dead run's spool folder (its lock free, a worker's results still in it, as a
    killed -j N run leaves it) is removed by a -j 1 run, --resume or not: before, only a
    -j N run's own pool removed them."""
    import shutil
    import tempfile

    from cli_in_process import cli_in_process

    from gustloads.runner import executors

    deck = tmp_path / "kept.yaml"
    deck.write_text(KEPT_DECK)  # six cases, none kept
    base = "/dev/shm" if os.access("/dev/shm", os.W_OK) else tempfile.gettempdir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    for n, args in enumerate([(), ("--resume",)]):
        folder = Path(tempfile.mkdtemp(prefix=f"{executors.SPOOL_PREFIX}{dead}-", dir=base))
        (folder / executors.SPOOL_LOCK).write_bytes(b"")  # nobody holds it
        (folder / f"{dead}-0.npy").write_bytes(b"\x93NUMPY")
        out = tmp_path / f"out{n}.h5"
        try:
            code, _, err = cli_in_process(capsys, "run", deck, "-o", out, "-q", *args)
            assert code == 0, err
            assert not folder.exists()
        finally:
            shutil.rmtree(folder, ignore_errors=True)
    fault(outputs=[out])


KEPT_DECK = """format: gustloads-deck/1
name: kept
model: builtin:typical-section
flight: {mach: 0.0, tas_mps: [70.0, 90.0], density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: [9.0, 30.0], amplitude_mps: 1.0}
  - {kind: continuous, spectrum: dryden}
solver:
  psd_grid: {kind: log, fmin_hz: 0.001, n: 300}
"""


def _datasets(path) -> dict:
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                     if isinstance(obj, h5py.Dataset) else None)
    return out


def _same_datasets(ref, out) -> dict:
    """Assert OUT has REF's datasets, each bitwise equal; return OUT's."""
    a, b = _datasets(ref), _datasets(out)
    assert sorted(a) == sorted(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    return b


def test_kept_histories_of_an_interrupted_run_are_complete_after_resume(tmp_path, capsys,
                                                                         monkeypatch, fault):
    """A journal record holds no kept history: a --resume rebuilt from the journal finished
    the journalled cases without their /timeseries group (p11d defect 3: after Ctrl-C or
    SIGKILL, 21-42 of 280 histories missing, the file verifying). The rebuild now runs
    those cases again: every dataset equals the uninterrupted run's, histories included."""
    from cli_in_process import cli_in_process, interrupt_after_batches

    deck = tmp_path / "kept.yaml"
    deck.write_text(KEPT_DECK)
    ref, out = tmp_path / "ref.h5", tmp_path / "out.h5"
    keep = ("--keep-time", "*", "-q")
    assert cli_in_process(capsys, "run", deck, "-o", ref, *keep)[0] == 0
    undo = interrupt_after_batches(monkeypatch)
    assert cli_in_process(capsys, "run", deck, "-o", out, *keep)[0] == 130
    undo()
    assert len(list(Path(f"{out}.partial.journal").glob("*.rec"))) == 1
    code, _, err = cli_in_process(capsys, "run", deck, "-o", out, "--resume", *keep)
    assert code == 0, err
    b = _same_datasets(ref, out)
    assert sum(k.endswith("/y") for k in b if k.startswith("timeseries/")) == 6
    fault(outputs=[out])


def test_pool_never_starts_more_workers_than_jobs(monkeypatch):
    from gustloads.runner import executors, plan
    from gustloads.runner.solve_job import run_job

    sizes = []
    real = executors.ProcessExecutor._pool

    def spy(self, n):
        sizes.append(n)
        return real(self, n)

    monkeypatch.setattr(executors.ProcessExecutor, "_pool", spy)
    from gustloads.deck import parse_deck

    d = parse_deck(DECK.replace("[60.0, 64.0, 68.0, 70.0, 74.0, 78.0, 84.0, 90.0]", "60.0")
                   .replace("[1.225, 1.1, 1.0, 0.9, 0.8]", "1.225"))
    jobs = plan(d.cases, d.control_laws)
    assert len(jobs) == 1
    with executors.ProcessExecutor(32) as ex:
        out = list(ex.map(run_job, jobs))
    assert sizes == [1] and len(out) == 1


def test_a_fresh_runs_pool_starts_before_the_models_are_checked_and_never_leaks(
        tmp_path, monkeypatch):
    """-j 2: the pool starts (in a thread of its own) and its workers solve the first jobs
    while the parent checks the models (it checks the workers' model fingerprints as their
    results come in) and creates the results file; a refusal in between shuts the started
    pool down."""
    import threading

    from gustloads.deck import parse_deck
    from gustloads.errors import GustloadsError
    from gustloads.runner import executors, pipeline

    seen, pools = [], []
    real_check, real_start = pipeline._check_models, executors.ProcessExecutor.start

    def check(deck, warn):  # the pool is starting, or started, while the models are checked
        seen.append(bool(pools) or any(t.name == "gustloads-pool-start"
                                       for t in threading.enumerate()))
        return real_check(deck, warn)

    def start(self, jobs, warm=None):
        pools.append(self)
        return real_start(self, jobs, warm)

    from gustloads import results

    real_writer = results.ResultsWriter.__init__
    in_flight = []

    def writer(self, *a, **k):  # the jobs are with the workers before the file is created
        in_flight.append([len((getattr(ex, "_ahead", None) or {"inflight": ()})["inflight"])
                          for ex in pools])
        return real_writer(self, *a, **k)

    monkeypatch.setattr(pipeline, "_check_models", check)
    monkeypatch.setattr(executors.ProcessExecutor, "start", start)
    monkeypatch.setattr(results.ResultsWriter, "__init__", writer)
    d = parse_deck(_fault_deck("[60.0, 62.0]"))
    s = pipeline.run_deck(d, tmp_path / "out.h5", deck_file="d.yaml", processes=2)
    assert seen == [True] and s.n_failed == 0 and pools[0]._started is None
    assert in_flight == [[2]] and pools[0]._ahead is None  # both jobs, taken by the map

    def refuse(deck, warn):
        raise GustloadsError("no model")

    monkeypatch.setattr(pipeline, "_check_models", refuse)
    with pytest.raises(GustloadsError, match="no model"):
        pipeline.run_deck(d, tmp_path / "out2.h5", deck_file="d.yaml", processes=2)
    assert len(pools) == 2 and pools[1]._started is None  # shut down, not left running
    assert not (tmp_path / "out2.h5.partial").exists()


@pytest.mark.parametrize("executor", ["dask-local", "dask"])
def test_job_timeout_with_dask_is_refused_before_anything_is_written(deck, tmp_path, capsys,
                                                                     executor):
    """A running dask task cannot be stopped, so --job-timeout is refused there (issue 20)."""
    from cli_in_process import cli_in_process

    from gustloads.errors import GustloadsError
    from gustloads.runner.executors import make_executor

    out = tmp_path / "out.h5"
    code, _, err = cli_in_process(capsys, "run", deck, "-o", out, "--executor", executor,
                                  "--scheduler", "tcp://127.0.0.1:1", "--job-timeout", "5")
    assert code == 2 and err.count("\n") == 1
    assert f"--job-timeout is for the process executors only, not --executor {executor}" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == [deck.name]
    with pytest.raises(GustloadsError, match="process executors only"):
        make_executor(executor, 2, "tcp://127.0.0.1:1", job_timeout=5.0)


def test_a_fresh_runs_first_tasks_go_out_deeper_than_the_maps_depth():
    """submit_ahead hands each worker AHEAD_TASKS_PER_WORKER tasks (nobody takes results
    until the map call), the map call then keeps two a worker; every job comes back once."""
    from gustloads.deck import parse_deck
    from gustloads.runner import executors, plan, run_job

    d = parse_deck(_fault_deck("[" + ", ".join(f"{60.0 + 2 * i:.1f}" for i in range(14)) + "]"))
    jobs = plan(d.cases, d.control_laws)
    assert len(jobs) == 14
    with executors.ProcessExecutor(2) as ex:
        ex.start(jobs)
        ex.submit_ahead(run_job, jobs)
        ahead = ex._ahead
        assert len(ahead["inflight"]) == executors.AHEAD_TASKS_PER_WORKER * 2 == 12
        assert ahead["depth"] == 4  # the map call's own depth from its first fill on
        out = [r for res in ex.map(run_job, jobs) for r in res]
    assert sorted(r.index for r in out) == sorted(c.index for c in d.cases)
    assert all(r.status == "ok" for r in out)


def _fault_deck(tas: str) -> str:
    """The fault deck at these speeds and sea-level density only (one job per speed)."""
    import re

    return re.sub(r"density_kgm3: \[[^\]]*\]", "density_kgm3: 1.225",
                  re.sub(r"tas_mps: \[[^\]]*\]", f"tas_mps: {tas}", DECK))


def _interrupted_after(monkeypatch, capsys, n_batches, *args):
    """Run ``gustloads ARGS`` in this process, Ctrl-C after ``n_batches`` batches written."""
    from cli_in_process import cli_in_process, interrupt_after_batches

    undo = interrupt_after_batches(monkeypatch, n_batches)
    try:
        return cli_in_process(capsys, *args)
    finally:
        undo()


@pytest.mark.slow  # three in-process runs of a 6-job deck (~10 s at load 10)
def test_a_torn_journal_record_is_skipped_and_its_cases_run_again(deck, tmp_path, capsys,
                                                                 monkeypatch, fault):
    """A journal record that a power loss tore (its zip CRC fails) is skipped on resume:
    its cases run again, the records after it are kept, new records never replace one,
    and the finished file equals an uninterrupted run."""
    from cli_in_process import cli_in_process

    deck.write_text(_fault_deck("[60.0, 64.0, 68.0, 70.0, 74.0, 78.0]"))  # 6 jobs of 7 cases
    clean = tmp_path / "clean.h5"
    assert cli_in_process(capsys, "run", deck, "-o", clean, "-q")[0] == 0
    reference = read_results(clean)
    out = tmp_path / "out.h5"
    journal = Path(f"{out}.partial.journal")
    code, _, _ = _interrupted_after(monkeypatch, capsys, 4, "run", deck, "-o", out, "-q")
    assert code == 130
    records = sorted(journal.glob("*.rec"))
    assert len(records) == 4
    torn = bytearray(records[1].read_bytes())
    torn[len(torn) // 2] ^= 0xFF  # inside a member's data: its CRC no longer matches
    records[1].write_bytes(bytes(torn))
    code, _, err = _interrupted_after(monkeypatch, capsys, 2, "run", deck, "-o", out,
                                      "--resume")
    assert code == 130
    per_job = 7  # cases of one flight condition in the fault deck
    assert f"resuming: {3 * per_job} cases already done" in err
    assert len(sorted(journal.glob("*.rec"))) == 6  # the torn one stays, none replaced
    code, _, err = cli_in_process(capsys, "run", deck, "-o", out, "--resume")
    assert code == 0, err
    assert f"resuming: {5 * per_job} cases already done" in err
    res = read_results(out)
    _same_results(res, reference)
    fault(outputs=[out])


@pytest.mark.parametrize("executor", ["process", "dask-local"])
def test_no_executor_is_asked_for_more_workers_than_jobs(tmp_path, monkeypatch, executor):
    """-j 32 on a one-job deck started 32 workers (issue 20); a local dask cluster too."""
    from gustloads.deck import parse_deck
    from gustloads.runner import executors, pipeline

    asked = []

    def spy(kind, processes, scheduler=None, job_timeout=None):
        asked.append((kind, processes))
        return executors.SerialExecutor()

    monkeypatch.setattr(pipeline, "make_executor", spy)
    d = parse_deck(_fault_deck("[60.0, 62.0]"))
    s = pipeline.run_deck(d, tmp_path / "out.h5", deck_file="d.yaml", executor=executor,
                          processes=32)
    assert asked == [(executor, 2)] and s.n_failed == 0  # two flight conditions, two jobs


def test_the_temporaries_of_killed_dash_commands_are_removed_by_the_next_run(
        tmp_path, capsys, monkeypatch, fault):
    """A SIGKILLed `run -o -` left its temporary results folder (/tmp/gustloads-*, with
    the .partial and journal) for good, as a killed `info -` or `report -o -` left the
    copy of stdin or stdout. They are owned folders now (gustloads.owned): the next run
    removes those whose process is gone, and leaves a live one's and other names alone."""
    import tempfile

    from cli_in_process import cli_in_process

    deck = tmp_path / "kept.yaml"
    deck.write_text(KEPT_DECK)  # six cases, none kept
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    gone = []
    run_prefix, lock = "gustloads-run-", ".lock"  # gustloads.owned's
    for prefix, name in ((run_prefix, "results.h5.partial"), ("gustloads-stdin-", "stdin.h5"),
                         ("gustloads-stdout-", "stdout.png")):
        folder = tmp / f"{prefix}{dead}-x1y2"
        folder.mkdir()
        (folder / lock).write_bytes(b"")  # its process is gone: nobody holds it
        (folder / name).write_bytes(b"\0" * 1024)
        gone.append(folder)
    foreign = tmp / "gustloads-stdin-abcdefgh"  # an older gustloads' name: no pid in it
    foreign.mkdir()
    live = tmp / f"{run_prefix}{dead}-live"
    live.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, os, sys; fd = os.open(sys.argv[1], os.O_RDWR | "
         "os.O_CREAT); fcntl.flock(fd, fcntl.LOCK_EX); print('held', flush=True); "
         "sys.stdin.read()", str(live / lock)], stdin=subprocess.PIPE,
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        code, _, err = cli_in_process(capsys, "run", deck, "-o", tmp_path / "out.h5", "-q")
        assert code == 0, err
        assert [f for f in gone if f.exists()] == []
        assert foreign.is_dir() and live.is_dir()
    finally:
        holder.communicate("")
    fault()


def _run_killed(patch: str, deck, out, tmp_path) -> None:
    """Run ``gustloads run DECK -o OUT -q`` in a child whose code ``patch`` (Python source,
    run first) makes it SIGKILL itself, and check that it died so."""
    code = patch + "from gustloads.cli import main\nmain(sys.argv[1:])\n"
    p = subprocess.run([sys.executable, "-c", code, "run", str(deck), "-o", str(out), "-q"],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert p.returncode == -signal.SIGKILL, p.stderr


def test_a_run_killed_while_it_makes_its_file_resumes(tmp_path, capsys, fault):
    """A SIGKILL while the writer laid out the .partial (before its journal existed: a
    large deck's columns take seconds) left a file --resume refused ('not a gustloads
    results file', or 'damaged ... remove it'), or, once whole, resumed without
    journalling a batch. The journal is made first now: the resume rebuilds the file and
    finishes as an uninterrupted run."""
    from cli_in_process import cli_in_process

    deck = tmp_path / "kept.yaml"
    deck.write_text(KEPT_DECK)
    ref, out = tmp_path / "ref.h5", tmp_path / "out.h5"
    assert cli_in_process(capsys, "run", deck, "-o", ref, "-q")[0] == 0
    _run_killed(("import os, signal, sys\nfrom gustloads import results\n"
                 "def dying(self, *a, **kw):\n    os.kill(os.getpid(), signal.SIGKILL)\n"
                 "results.ResultsWriter._init_file = dying\n"), deck, out, tmp_path)
    assert Path(f"{out}.partial").exists()
    code, _, err = cli_in_process(capsys, "run", deck, "-o", out, "--resume", "-q")
    assert code == 0, err
    _same_datasets(ref, out)
    assert sorted(f.name for f in tmp_path.iterdir()) == ["kept.yaml", "out.h5", "ref.h5"]
    fault(outputs=[out])


def _killed_in_finish(deck, out, tmp_path):
    """Run DECK to OUT in a child SIGKILLed in the finish, after OUT is in place and before
    the journal and lock are gone (REVIEW11 F4's window)."""
    _run_killed(("import os, shutil, signal, sys\nreal = shutil.rmtree\n"
                 "def dying(p, *a, **kw):\n"
                 "    if str(p).endswith('.partial.journal'):\n"
                 "        os.kill(os.getpid(), signal.SIGKILL)\n"
                 "    return real(p, *a, **kw)\n"
                 "shutil.rmtree = dying\n"), deck, out, tmp_path)
    assert out.exists() and Path(f"{out}.partial.journal").is_dir()
    assert Path(f"{out}.lock").exists() and not Path(f"{out}.partial").exists()


def test_resume_of_a_run_killed_in_its_finish_says_complete_and_cleans_up(tmp_path, capsys,
                                                                           fault):
    """REVIEW11 F4: killed after its file was renamed into place, a run left its journal and
    lock beside the complete file; `--resume` refused (exists, exit 2) and nothing removed
    them. Now --resume verifies the file (checksum, this deck and model), says it is
    complete, removes them, exit 0; a plain run names them in its refusal; a file that does
    not verify, or another deck's, is refused and nothing is removed."""
    from cli_in_process import cli_in_process

    deck = tmp_path / "kept.yaml"
    deck.write_text(KEPT_DECK)
    out = tmp_path / "out.h5"
    _killed_in_finish(deck, out, tmp_path)
    before = out.read_bytes()
    code, _, err = cli_in_process(capsys, "run", deck, "-o", out, "-q")
    assert code == 2 and "--resume removes them" in err and ".partial.journal" in err, err
    other = tmp_path / "other.yaml"
    other.write_text(KEPT_DECK.replace("70.0, 90.0", "70.0, 91.0"))
    code, _, err = cli_in_process(capsys, "run", other, "-o", out, "-q", "--resume")
    assert code == 2 and "different deck" in err and err.count("\n") == 1, err
    assert Path(f"{out}.partial.journal").is_dir() and Path(f"{out}.lock").exists()
    code, _, err = cli_in_process(capsys, "run", deck, "-o", out, "-q", "--resume")
    assert code == 0, err
    assert err.strip() == f"{out}: complete, nothing to resume (removed the journal and lock " \
                          f"its finished run left)"
    assert out.read_bytes() == before
    assert sorted(f.name for f in tmp_path.iterdir()) == ["kept.yaml", "other.yaml", "out.h5"]
    # a damaged file beside such leftovers is refused, and they stay
    out.unlink()
    _killed_in_finish(deck, out, tmp_path)
    with h5py.File(out, "r+") as f:
        f.attrs["deck_file"] = "tampered"
    code, _, err = cli_in_process(capsys, "run", deck, "-o", out, "-q", "--resume")
    assert code == 2 and "MISMATCH" in err, err
    assert Path(f"{out}.partial.journal").is_dir() and Path(f"{out}.lock").exists()
    fault()  # (the tampered file is this test's own doing, not a false complete)


def test_resume_of_a_run_killed_while_it_made_its_journal_starts_afresh(tmp_path, capsys,
                                                                         fault):
    """REVIEW11 F5: killed between the journal folder's creation and its header's rename (the
    run's first step), a run left OUT.partial.journal/ with only the header's temporary,
    and OUT.lock; `--resume` refused it ('unreadable journal header', exit 2). Nothing was
    written then: the resume now removes it and starts afresh, with the usual notice."""
    from cli_in_process import cli_in_process

    deck = tmp_path / "kept.yaml"
    deck.write_text(KEPT_DECK)
    ref, out = tmp_path / "ref.h5", tmp_path / "out.h5"
    assert cli_in_process(capsys, "run", deck, "-o", ref, "-q")[0] == 0
    journal = Path(f"{out}.partial.journal")
    journal.mkdir()
    (journal / ".header.json.x1y2.tmp.json").write_text('{"format": "gust')
    Path(f"{out}.lock").write_bytes(b"")
    code, _, err = cli_in_process(capsys, "run", deck, "-o", out, "-q", "--resume")
    assert code == 0, err
    assert "nothing to resume" in err
    _same_datasets(ref, out)
    assert sorted(f.name for f in tmp_path.iterdir()) == ["kept.yaml", "out.h5", "ref.h5"]
    fault(outputs=[out])
