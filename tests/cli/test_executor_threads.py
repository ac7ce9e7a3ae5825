"""-j N uses N cores: pool workers get one BLAS thread even when the caller set none."""

import os
import subprocess
import sys
import textwrap

import pytest

from gustloads.threads import THREAD_VARS

SCRIPT = textwrap.dedent('''
    import ctypes, glob, os, sys

    def blas_threads():
        import numpy as np
        libs = glob.glob(os.path.join(os.path.dirname(np.__file__), "..", "numpy.libs",
                                      "libscipy_openblas*"))
        if not libs:
            return -1
        lib = ctypes.CDLL(libs[0])
        for name in ("scipy_openblas_get_num_threads64_", "openblas_get_num_threads64_",
                     "openblas_get_num_threads"):
            if hasattr(lib, name):
                return getattr(lib, name)()
        return -1

    if __name__ == "__main__":
        from gustloads.runner import ProcessExecutor
        pool = ProcessExecutor(2)._pool(2)
        print(sorted({pool.submit(blas_threads).result() for _ in range(4)}))
        pool.shutdown()
''')


def test_pool_workers_run_one_blas_thread_without_the_callers_help(tmp_path):
    script = tmp_path / "probe.py"
    script.write_text(SCRIPT)
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}
    out = subprocess.run([sys.executable, str(script)], env=env, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    got = out.stdout.strip()
    if got == "[-1]":
        pytest.skip("numpy's BLAS is not the bundled OpenBLAS: no thread count to read")
    assert got == "[1]"  # was [2] on 2 cores: workers spawned after the variables were reset


def _case_results():
    import numpy as np

    from gustloads.jobs import CaseResult

    rng = np.random.default_rng(0)
    ny = 3
    return ny, [
        CaseResult(4, "ok", peak_max=rng.normal(size=ny), peak_min=rng.normal(size=ny),
                   correlated_max=rng.normal(size=(ny, ny)),
                   correlated_min=rng.normal(size=(ny, ny)), warnings=("a", "b"), n_frf=2),
        CaseResult(1, "failed", error="singular"),
        CaseResult(7, "ok", rms=rng.normal(size=ny), a_bar=np.full(ny, np.nan),
                   covariance=rng.normal(size=(ny, ny)), n_extrapolated=5, n_unstable=1),
    ]


def _assert_equal_results(a_list, b_list):
    import numpy as np

    assert len(a_list) == len(b_list)
    for a, b in zip(a_list, b_list):
        for name in a.__dataclass_fields__:
            x, y = getattr(a, name), getattr(b, name)
            if isinstance(x, np.ndarray):
                assert isinstance(y, np.ndarray), name
                np.testing.assert_array_equal(x, y)
            else:
                assert x == y, (name, x, y)


def test_packed_results_unpack_equal_to_the_originals():
    """What a worker sends (:func:`_pack`: a few arrays) unpacks to columns equal to the
    CaseResults: arrays, None fields, matrices of some cases only, scalars and strings."""
    import numpy as np

    from gustloads.jobs import ResultColumns, result_columns
    from gustloads.runner.executors import _pack, _unpack

    ny, results = _case_results()
    packed = _pack(results)
    assert "results" not in packed  # the packed form, not the fallback
    back = _unpack(packed)
    assert isinstance(back, ResultColumns) and len(back) == len(results)
    _assert_equal_results(results, back.results())
    mine = result_columns(results, ny)
    for name in ("index", "counts", "loads", "given", "cov_rows", "cov", "corr_rows", "cmx",
                 "cmn"):
        np.testing.assert_array_equal(getattr(back, name), getattr(mine, name))
    assert not back.cmx.flags.writeable  # received rows are not to be changed
    assert len(_unpack(_pack([]))) == 0
    assert _unpack(_pack(mine)).status == mine.status  # columns pack as they are


def test_columns_take_and_join_as_the_lists_do():
    """ResultColumns.take and concat_columns give the columns of the reordered or joined
    lists; a batch of another output count or shape is refused on construction."""
    import dataclasses

    import numpy as np
    import pytest

    from gustloads.jobs import concat_columns, result_columns

    ny, res = _case_results()
    cols = result_columns(res, ny)
    _assert_equal_results([res[2], res[0]], cols.take([2, 0]).results())
    _assert_equal_results(res, concat_columns([cols.take([0]), cols.take([1, 2])]).results())
    with pytest.raises(ValueError):
        dataclasses.replace(cols, cov=np.zeros((2, ny, ny)))
    # a job that failed before its model was known has 0 outputs: it joins any batch
    from gustloads.jobs import CaseResult

    lost = result_columns([CaseResult(9, "failed", error="no model")])
    assert lost.ny == 0
    joined = concat_columns([cols, lost])
    _assert_equal_results(res + [CaseResult(9, "failed", error="no model")], joined.results())
    assert joined.ny == ny and np.isnan(joined.loads[:, -1]).all()
    with pytest.raises(ValueError, match="with 3 outputs, expected 4"):
        cols.with_outputs(ny + 1)
    with pytest.raises(ValueError):
        result_columns([dataclasses.replace(res[0], peak_min=np.zeros(ny + 1))], ny)
    from gustloads.runner.executors import _split

    assert [len(x) for x in _split(res, [2, 1], whole=False)] == [2, 1]
    assert _split(res, [2, 1], whole=True) == [res]
    assert [len(x) for x in _split(cols, [1, 2], whole=False)] == [1, 2]


def test_the_writer_writes_columns_and_lists_alike(tmp_path):
    """A batch given as columns (what the workers send) makes the same file as the same
    batch given as CaseResults, in any row order."""
    import h5py
    import numpy as np

    from gustloads.jobs import (
        Case,
        CaseResult,
        ContinuousGust,
        DiscreteGust,
        FlightCondition,
        result_columns,
    )
    from gustloads.results import ResultsWriter, read_results

    ny, res = _case_results()
    fc = FlightCondition(mach=0.5, tas_mps=170.0, density_kgm3=0.9)
    kinds = {1: "discrete", 4: "discrete", 7: "continuous"}
    cases = [Case(i, f"c{i}", "builtin:x", fc,
                  DiscreteGust(30.0 + i, 10.0) if kinds.get(i, "discrete") == "discrete"
                  else ContinuousGust("von-karman", 762.0, 1.0)) for i in range(8)]
    rest = [CaseResult(i, "failed", error="x") for i in range(8) if i not in kinds]
    out = []
    for how in ("list", "columns"):
        path = tmp_path / f"{how}.h5"
        with ResultsWriter(path, cases=cases, output_names=[f"y{j}" for j in range(ny)],
                           output_units=["m"] * ny, deck_sha256="d", deck_text="t",
                           deck_file="f", model_name="m", model_sha256="s",
                           generated_by="g") as w:
            batch = res[::-1] if how == "list" else result_columns(res[::-1], ny)
            w.write(batch)
            w.write(rest)
        out.append(read_results(path))
        with h5py.File(path, "r") as f:
            assert f.attrs["content_sha256"]
    a, b = out
    for k in a.results:
        np.testing.assert_array_equal(a.results[k], b.results[k])
    np.testing.assert_array_equal(a.correlated_max, b.correlated_max)
    np.testing.assert_array_equal(a.covariance, b.covariance)
    assert list(a.cases["status"]) == list(b.cases["status"])


def test_serial_batches_are_the_control_laws_of_one_flight_condition():
    """-j 1 writes the jobs of a flight condition (its control laws) as one batch: the
    same results as job by job, in the same order."""
    from pathlib import Path

    from gustloads.deck import load_deck
    from gustloads.jobs import CaseResult
    from gustloads.runner import SerialExecutor, plan

    d = load_deck(Path(__file__).resolve().parents[2] / "decks" / "gta_cs25.yaml")
    jobs = plan(d.cases, d.control_laws)

    def func(job):  # stands for run_job: one result per case
        return [CaseResult(c.index, "ok") for c in job.returned()]

    batches = list(SerialExecutor().map_batches(func, jobs))
    assert len(jobs) == 117 and len(batches) == 39
    assert all({d.cases[r.index].flight for r in b} == {d.cases[b[0].index].flight}
               and len({d.cases[r.index].control for r in b}) == 3 for b in batches)
    assert [r for b in batches for r in b] == [r for res in SerialExecutor().map(func, jobs)
                                               for r in res]
    assert len(list(SerialExecutor(job_timeout=60).map_batches(func, jobs))) == 117


SMALL_DISCRETE_DECK = """format: gustloads-deck/1
model: builtin:typical-section
flight: {mach: 0.0, tas_mps: [80.0, 100.0], density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: [10.0, 25.0], amplitude_mps: 1.0}
"""
"""Four discrete cases of two flight conditions: two worker tasks."""


def test_workers_hand_results_over_through_a_spool_folder_that_is_removed(tmp_path,
                                                                          monkeypatch):
    """Pool workers leave each task's pack in the run's spool folder (only its name goes
    through the pipe); the results equal the serial ones, the folder is gone after the
    run, and folders of runs whose process is dead are removed by the next run."""
    import os
    import subprocess
    import sys

    import numpy as np

    from gustloads.deck import parse_deck
    from gustloads.runner import ProcessExecutor, SerialExecutor, executors, plan, run_job

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    base = "/dev/shm" if os.path.isdir("/dev/shm") else None
    if base is not None:
        stale = os.path.join(base, f"{executors.SPOOL_PREFIX}{dead}-test")
        os.makedirs(stale, exist_ok=True)
    made, seen = [], []
    real_make, real_unspool = executors._make_spool, executors._unspool

    def make():
        made.append(real_make())
        return made[-1]

    def unspool(packed):
        seen.append("spooled" in packed)
        return real_unspool(packed)

    monkeypatch.setattr(executors, "_make_spool", make)
    monkeypatch.setattr(executors, "_unspool", unspool)
    d = parse_deck(SMALL_DISCRETE_DECK)
    jobs = plan(d.cases)
    with ProcessExecutor(2) as ex:
        pooled = {r.index: r for res in ex.map(run_job, jobs) for r in res}
    serial = {r.index: r for res in SerialExecutor().map(run_job, jobs) for r in res}
    assert sorted(pooled) == sorted(serial) == list(range(4))
    for i, r in serial.items():
        np.testing.assert_array_equal(pooled[i].peak_max, r.peak_max)
    assert made and made[0] is not None and seen and all(seen)
    assert not os.path.exists(made[0])
    if base is not None:
        assert not os.path.exists(stale)


def test_a_pools_batches_come_with_the_workers_digest_of_their_stacks():
    """A worker sends the CRC-32 of the correlated stacks it packs; the parent's writer uses
    it for the journal instead of reading the megabytes again (test_results_io checks the
    records)."""
    import functools

    from gustloads.deck import parse_deck
    from gustloads.inplace import block_crc
    from gustloads.runner import ProcessExecutor, executors, plan, run_job

    d = parse_deck(SMALL_DISCRETE_DECK)
    jobs = plan(d.cases)
    with ProcessExecutor(2) as ex:
        got = list(ex.map_batches(functools.partial(run_job, columnar=True), jobs))
    assert got and all(isinstance(b, executors.CrcBatch) for b in got)
    for cols, crc in got:
        assert cols.corr_rows.size and crc == (block_crc(cols.cmx), block_crc(cols.cmn))
    assert sorted(i for cols, _ in got for i in cols.index.tolist()) == list(range(4))


def test_the_pools_last_tasks_are_single_jobs():
    """The last bundles of a -j N run go as single jobs, so the workers finish together."""
    from pathlib import Path

    from gustloads.deck import load_deck
    from gustloads.runner import ProcessExecutor, executors, plan

    d = load_deck(Path(__file__).resolve().parents[2] / "decks" / "gta_cs25.yaml")
    jobs = plan(d.cases, d.control_laws)
    units = ProcessExecutor(2)._units(jobs)
    bundles = executors._bundles(jobs)
    assert [len(u) for u in units] == [3] * 37 + [1] * 6 and len(bundles) == 39
    assert [j for u in units for j in u] == list(jobs)
    assert len(ProcessExecutor(2)._units(jobs[:9])) == 3  # too few bundles to cut


def test_a_spool_folder_is_removed_only_when_its_lock_is_free(tmp_path, monkeypatch):
    """A live run's spool folder survives another run's clean-up even when the pid in
    its name is dead here (another pid namespace sharing /dev/shm); once its run has
    ended (the lock released), the next run removes it. In a base of the test's own (the
    other runs on the machine sweep /dev/shm too); the holder locks the folder before it
    has its swept name, as a run does (gustloads.owned.make)."""
    import os
    import subprocess
    import sys

    from gustloads.runner import executors

    base = tmp_path / "shm"
    base.mkdir()
    monkeypatch.setattr(executors, "_spool_base", lambda: str(base))
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    folder = os.path.join(base, f"{executors.SPOOL_PREFIX}{dead}-locktest")
    hidden = os.path.join(base, f".{executors.SPOOL_PREFIX}{dead}-locktest")
    os.makedirs(hidden)
    lock = os.path.join(hidden, executors.SPOOL_LOCK)
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, os, sys; fd = os.open(sys.argv[1], os.O_RDWR | "
         "os.O_CREAT); fcntl.flock(fd, fcntl.LOCK_EX); os.rename(sys.argv[2], sys.argv[3]); "
         "print('held', flush=True); sys.stdin.read()", lock, hidden, folder],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        mine = executors._make_spool()
        assert mine is not None and os.path.isdir(folder)  # alive: kept
        executors._remove_spool({"spool": mine})
    finally:
        holder.communicate("")
    mine = executors._make_spool()
    try:
        assert not os.path.exists(folder)  # its run is gone: removed
    finally:
        executors._remove_spool({"spool": mine})
    assert not os.path.exists(mine)


def test_a_spool_folder_is_locked_before_it_has_its_swept_name(tmp_path, monkeypatch):
    """REVIEW11 F1: a run made its spool folder under its final name, then created and
    locked the lock file: a sweep by any other run on the host in between took the free
    lock and removed the live run's folder. The lock is now taken under a hidden name,
    and the folder renamed into place."""
    import fcntl
    import os

    from gustloads.runner import executors

    monkeypatch.setattr(executors, "_spool_base", lambda: str(tmp_path), raising=False)
    seen = []
    real = fcntl.flock

    def flock(fd, op):
        seen.append(set(os.listdir(tmp_path)) | set(os.listdir("/dev/shm")
                                                     if os.path.isdir("/dev/shm") else ()))
        return real(fd, op)

    monkeypatch.setattr(fcntl, "flock", flock)
    mine = executors._make_spool()
    monkeypatch.setattr(fcntl, "flock", real)
    try:
        assert mine is not None and seen
        assert all(os.path.basename(mine) not in names for names in seen)
        assert os.path.basename(mine).startswith(executors.SPOOL_PREFIX)
    finally:
        executors._remove_spool({"spool": mine})


def test_spooled_arrays_are_mapped_exactly_and_a_damaged_file_is_refused(tmp_path):
    """A worker's spool file (.npy arrays one after the other) reads back exactly through
    the parent's private map (shapes, dtypes, a 0-d string, empty stacks); writing to the
    arrays leaves the file alone; a file cut short, one that is no .npy and one holding
    pickled objects are refused as np.load refuses them."""
    import numpy as np
    import pytest

    from gustloads.runner.executors import _mapped_arrays

    rng = np.random.default_rng(3)
    arrays = {"meta": np.asarray('{"a": [1, 2]}'), "arrays": rng.normal(size=(10, 4, 3)),
              "m_covariance": np.zeros((0, 3, 3)), "m_correlated_max": rng.normal(size=(2, 3, 3)),
              "idx": np.arange(5, dtype=np.int64)}
    path = tmp_path / "pack.npy"
    with open(path, "wb") as fh:
        for a in arrays.values():
            np.save(fh, a, allow_pickle=False)
    data = path.read_bytes()
    got = _mapped_arrays(str(path), list(arrays))
    for k, a in arrays.items():
        assert got[k].dtype == a.dtype and got[k].shape == a.shape, k
        np.testing.assert_array_equal(got[k], a)
    assert str(got["meta"]) == '{"a": [1, 2]}'
    got["arrays"][0, 0, 0] = 99.0  # private: the file is not changed
    del got
    assert path.read_bytes() == data
    path.write_bytes(data[:len(data) - 8])
    with pytest.raises(EOFError):
        _mapped_arrays(str(path), list(arrays))
    path.write_bytes(data[:100])
    with pytest.raises((EOFError, ValueError)):
        _mapped_arrays(str(path), list(arrays))
    path.write_bytes(b"not an array at all" * 10)
    with pytest.raises(ValueError):
        _mapped_arrays(str(path), ["meta"])
    with open(path, "wb") as fh:
        np.save(fh, np.array([{"x": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(ValueError):
        _mapped_arrays(str(path), ["meta"])
    path.write_bytes(b"")
    with pytest.raises(EOFError):
        _mapped_arrays(str(path), ["meta"])


@pytest.mark.parametrize("processes", [1, 2])
def test_a_run_hands_the_writer_columns_from_the_jobs(tmp_path, monkeypatch, processes):
    """run_deck asks run_job for columns (no CaseResult per case), at -j 1 and in the
    workers, and the writer gets them as they are: the file equals the one written from
    CaseResult lists."""
    import numpy as np

    from gustloads import results
    from gustloads.deck import parse_deck
    from gustloads.jobs import ResultColumns
    from gustloads.runner import run_deck

    text = """format: gustloads-deck/1
model: builtin:typical-section
flight: {mach: 0.0, tas_mps: [80.0, 100.0], density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: [10.0, 25.0], amplitude_mps: [1.0, -1.0]}
  - {kind: continuous, spectrum: von-karman, scale_m: 762.0, sigma_mps: 1.0}
"""
    seen = []
    real = results.ResultsWriter.write

    def write(self, batch, **kw):  # placed=: the rows a worker wrote into the file
        seen.append(type(batch))
        return real(self, batch, **kw)

    monkeypatch.setattr(results.ResultsWriter, "write", write)
    out = tmp_path / "cols.h5"
    run_deck(parse_deck(text), out, deck_file="<deck>", processes=processes)
    assert seen and all(t is ResultColumns for t in seen)
    monkeypatch.setattr(results.ResultsWriter, "write",
                        lambda self, batch, **kw: real(self, list(batch.results())
                                                       if isinstance(batch, ResultColumns)
                                                       else batch, **kw))
    ref = tmp_path / "lists.h5"
    run_deck(parse_deck(text), ref, deck_file="<deck>", processes=processes)
    a, b = results.read_results(out), results.read_results(ref)
    for k in a.results:
        np.testing.assert_array_equal(a.results[k], b.results[k])
    np.testing.assert_array_equal(a.correlated_max, b.correlated_max)


@pytest.mark.slow  # two fork servers started (each imports the solver): seconds on 2 cores
def test_a_released_fork_server_exits_and_a_later_pool_starts_a_new_one():
    """release_fork_server (the end of `run -j N`): the server exits without the caller
    waiting for it, and the next process pool starts a fresh server that works."""
    import os
    import time
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import forkserver

    from gustloads.forkserver import mp_context, release_fork_server, start_fork_server

    start_fork_server()
    pid = forkserver._forkserver._forkserver_pid
    if pid is None:  # no fork server on this platform
        return
    release_fork_server()
    assert forkserver._forkserver._forkserver_pid is None
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        raise AssertionError("the released fork server did not exit")
    release_fork_server()  # nothing running: a no-op
    with ProcessPoolExecutor(1, mp_context=mp_context()) as pool:
        assert pool.submit(abs, -3).result() == 3
    assert forkserver._forkserver._forkserver_pid not in (None, pid)
