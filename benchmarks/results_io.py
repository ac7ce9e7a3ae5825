"""Results-file cost: the HDF5 writer's share of a real run, and its readers' bounded probe.

Prints, from one run (nothing is asserted):
  1. ``gustloads run decks/gta_cs25.yaml -j 2`` in-process, with the time spent in
     ``ResultsWriter.write`` and ``finish`` (journal, staging, HDF5 slabs, checksum) as a
     share of the run's wall time (issue 19 asks < 5 %);
  2. the writer on the same 10,647 rows in the run's batch pattern, staged (journal on,
     chunk-aligned slabs) against every batch written at once (journal off, as before),
     as a ratio;
  3. ``read_results`` and ``verify`` of that file: the bounded probe (a forked child
     reading the whole file) beside the in-process read it guards.

Usage: python benchmarks/results_io.py
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gustloads.threads import one_blas_thread  # noqa: E402

one_blas_thread()

import numpy as np  # noqa: E402

from gustloads import results as res  # noqa: E402
from gustloads.cli import main  # noqa: E402
from gustloads.jobs import CaseResult  # noqa: E402

DECK = ROOT / "decks" / "gta_cs25.yaml"


def timed_run(out: Path) -> tuple[float, float, list]:
    """Wall time of the CLI run, time inside the writer, and the batches it wrote."""
    spent = [0.0]
    batches = []
    write, finish = res.ResultsWriter.write, res.ResultsWriter.finish

    def w(self, results):
        batches.append([r.index for r in results])
        t = time.perf_counter()
        try:
            return write(self, results)
        finally:
            spent[0] += time.perf_counter() - t

    def f(self):
        t = time.perf_counter()
        try:
            return finish(self)
        finally:
            spent[0] += time.perf_counter() - t

    res.ResultsWriter.write, res.ResultsWriter.finish = w, f
    t0 = time.perf_counter()
    try:
        main(["run", str(DECK), "-o", str(out), "-j", "2", "-q", "--overwrite"])
    except SystemExit as exc:
        if exc.code not in (0, None, 3):
            raise
    finally:
        res.ResultsWriter.write, res.ResultsWriter.finish = write, finish
    return time.perf_counter() - t0, spent[0], batches


def replay(out: Path, template: Path, batches: list, journal: bool) -> float:
    """Write ``template``'s rows again in the run's batch pattern; wall time of the writer."""
    r = res.read_results(template)
    from gustloads.deck import load_deck

    cases = load_deck(DECK).cases
    rows = {n: np.asarray(a) for n, a in r.results.items()}
    t0 = time.perf_counter()
    w = res.ResultsWriter(out, cases=cases, output_names=r.output_names,
                          output_units=r.output_units, deck_sha256="d", deck_text="",
                          deck_file="", model_name="m", model_sha256="m",
                          generated_by="bench", overwrite_partial=True, journal=journal)
    for idx in batches:
        w.write([CaseResult(i, str(r.cases["status"][i]),
                            **{n: rows[n][i] for n in res.RESULT_UNITS}) for i in idx])
    w.finish()
    return time.perf_counter() - t0


def main_bench() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "gta.h5"
        wall, spent, batches = timed_run(out)
        n = sum(len(b) for b in batches)
        print(f"run {DECK.name} -j2: {n} cases in {wall:.2f} s wall; writer (journal, "
              f"staging, HDF5, checksum) {spent:.3f} s = {100 * spent / wall:.1f} % of the "
              f"run ({len(batches)} batches)")
        staged = replay(Path(tmp) / "a.h5", out, batches, journal=True)
        direct = replay(Path(tmp) / "b.h5", out, batches, journal=False)
        print(f"writer alone on {n} rows: staged slabs + journal {staged:.3f} s, every batch "
              f"written at once (no journal) {direct:.3f} s, ratio {direct / staged:.2f}x")
        size = os.path.getsize(out)
        t0 = time.perf_counter()
        res._probe_cached.cache_clear()
        t0 = time.perf_counter()
        res.read_results(out)
        t_read = time.perf_counter() - t0
        t0 = time.perf_counter()
        res._read_results(out)
        t_plain = time.perf_counter() - t0
        res._probe_cached.cache_clear()
        t0 = time.perf_counter()
        res.verify(out)
        t_verify = time.perf_counter() - t0
        print(f"read of the {size / 2**20:.1f} MiB file: read_results {t_read:.3f} s (bounded "
              f"probe + read), the unguarded read alone {t_plain:.3f} s, verify {t_verify:.3f} s")


if __name__ == "__main__":
    main_bench()
