"""Time `gustloads report` and `gustloads envelope` on the CS-25 results (issue 16: < 30 s).

    python benchmarks/report.py [CS25_RESULTS.h5]

Without an argument, runs decks/gta_cs25.yaml at -j 2 into a temporary file
first. Prints wall and CPU seconds of the report build (this process only:
the re-solves run here too), the HTML size and image count, and the
envelope's wall time, and the load average at the end (a shared machine: the
CPU figure is the stable one).
"""

from __future__ import annotations

import os
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(results: str | None = None) -> None:
    from gustloads.critical import csv_text, loads_envelope
    from gustloads.report import build_report
    from gustloads.results import read_results

    with tempfile.TemporaryDirectory() as tmp:
        if results is None:
            from gustloads.cli import cli

            results = str(Path(tmp) / "cs25.h5")
            t = time.perf_counter()
            cli.main(["run", str(ROOT / "decks" / "gta_cs25.yaml"), "-o", results, "-j", "2",
                      "-q"], standalone_mode=False)
            print(f"run: {time.perf_counter() - t:.1f} s wall")
        size = Path(results).stat().st_size
        print(f"results file: {size / 1e6:.1f} MB")
        out = Path(tmp) / "report.html"
        kids = resource.getrusage(resource.RUSAGE_CHILDREN)
        w, c = time.perf_counter(), time.process_time()
        info = build_report(results, out)
        w, c = time.perf_counter() - w, time.process_time() - c
        now = resource.getrusage(resource.RUSAGE_CHILDREN)
        k = (now.ru_utime + now.ru_stime) - (kids.ru_utime + kids.ru_stime)
        print(f"report: {w:.1f} s wall, {c:.1f} s CPU (+ {k:.1f} s in the bounded reader "
              f"child), {out.stat().st_size / 1e6:.2f} MB HTML, {info.n_images} images; load "
              f"average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        w = time.perf_counter()
        text = csv_text(loads_envelope(read_results(results)))
        print(f"envelope (read, critical cases, CSV of {len(text.splitlines()) - 1} rows): "
              f"{time.perf_counter() - w:.2f} s wall")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
