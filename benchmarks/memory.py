"""Resident memory of a large run (issue 7: 100,000 cases; issue 19: 1,000,000; under 2 GiB).

The GTA CS-25 deck with 47 equivalent airspeeds instead of 5 (3 control laws x
8 altitudes x 47 EAS, less the excluded points, x 91 gusts: 101,556 cases; with
``--eas 463`` 1,002,183, with the deck's ``limits.max_cases`` raised to
pass the default limit of 1,000,000 cases), run end to end by
the CLI at -j 2. The process tree's resident set (parent and workers, from
/proc) and the bytes of the run's task spool (the workers' finished results waiting
in a folder the parent made, in /dev/shm: memory, though in no process's resident
set until the parent maps them) are sampled every 50 ms; the largest sum of both, the
largest of each and the largest single process are printed with the wall time.
Prints figures; asserts nothing.
With ``--keep-time PATTERN`` the cases matching it keep their time histories
(issue 19: they stream to disk and never accumulate in memory; compare the peak
with a run without it). Usage: python benchmarks/memory.py [--jobs N] [--eas N]
[--keep-time PATTERN]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import proctree  # noqa: E402  (benchmarks/, this script's folder)

from gustloads.deck import load_deck  # noqa: E402


def spool_bytes(pid: int) -> int:
    """Return the bytes held by the files of run ``pid``'s task spool folders (0: none).

    The folders ``gustloads-spool-PID-*`` of :func:`gustloads.runner.executors._make_spool`
    in /dev/shm (or the temporary folder); allocated blocks, as tmpfs holds them in memory.
    A file the parent has mapped and unlinked is in its resident set instead.
    """
    import os

    from gustloads.runner.executors import SPOOL_PREFIX

    total = 0
    for base in ("/dev/shm", tempfile.gettempdir()):
        try:
            folders = [e.path for e in os.scandir(base)
                       if e.name.startswith(f"{SPOOL_PREFIX}{pid}-") and e.is_dir()]
        except OSError:
            continue
        for folder in folders:
            try:
                for e in os.scandir(folder):
                    try:
                        total += e.stat(follow_symlinks=False).st_blocks * 512
                    except OSError:  # taken by the parent meanwhile
                        pass
            except OSError:
                pass
    return total


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--eas", type=int, default=47, help="number of EAS values (5 in the deck)")
    ap.add_argument("--trace", type=float, default=0.0, metavar="SECONDS",
                    help="also print the resident total every SECONDS (0: never)")
    ap.add_argument("--keep-time", default=None, metavar="PATTERN",
                    help="keep the time histories of the cases matching this glob")
    a = ap.parse_args()
    eas = ", ".join(f"{v:.2f}" for v in np.linspace(150.0, 250.0, a.eas))
    text = (ROOT / "decks" / "gta_cs25.yaml").read_text().replace(
        "eas_kt: [150, 175, 200, 225, 250]", f"eas_kt: [{eas}]").replace(
        "name: gta-cs25\n", "name: gta-cs25\nlimits:\n  max_cases: 2000000\n")
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        (tmp / "include").mkdir()
        (tmp / "include" / "gta_controls.yaml").write_text(
            (ROOT / "decks" / "include" / "gta_controls.yaml").read_text())
        deck = tmp / "gta_cs25_large.yaml"
        deck.write_text(text)
        n = len(load_deck(deck).cases)
        out = tmp / "out.h5"
        t0 = time.perf_counter()
        p = subprocess.Popen([sys.executable, "-m", "gustloads.cli", "run", str(deck), "-o",
                              str(out), "-j", str(a.jobs), "-q"]
                             + (["--keep-time", a.keep_time] if a.keep_time else []),
                             stderr=subprocess.PIPE, text=True, env=proctree.tree_env(ROOT),
                             cwd=ROOT)
        total = single = resident = spooled = 0
        next_trace = a.trace
        while p.poll() is None:
            sizes = [proctree.rss(q) for q in proctree.tree(p.pid)]
            spool = spool_bytes(p.pid)
            resident, spooled = max(resident, sum(sizes)), max(spooled, spool)
            total, single = max(total, sum(sizes) + spool), max(single, max(sizes, default=0))
            if a.trace and time.perf_counter() - t0 >= next_trace:
                next_trace += a.trace
                print(f"  {time.perf_counter() - t0:7.1f} s: {sum(sizes) / 2**20:6.0f} MiB in "
                      f"{len(sizes)} processes (largest {max(sizes, default=0) / 2**20:.0f} MiB)"
                      f", spool {spool / 2**20:.0f} MiB", flush=True)
            time.sleep(0.05)
        wall = time.perf_counter() - t0
        err = p.stderr.read()
        if p.returncode not in (0, 3):
            raise SystemExit(f"run failed ({p.returncode}): {err.strip()}")
        import h5py

        # only /cases/status: read_results would load /correlated whole (11 GB here)
        with h5py.File(out, "r") as f:
            ok = int(np.sum(f["cases/status"].asstr()[()] == "ok"))
            kept = len(f["timeseries"]) if "timeseries" in f else 0
            held = sum(f[f"timeseries/{k}/y"].size * 8 for k in f["timeseries"]) if kept else 0
        size = out.stat().st_size
    print(f"code: {proctree.tree_code(ROOT)}")
    print(f"{n} cases ({ok} ok) at -j{a.jobs}: wall {wall:.1f} s ({n / wall:.0f} cases/s); "
          f"peak {total / 2**20:.0f} MiB in all: resident set of all processes together "
          f"and the task spool (peaks apart: resident {resident / 2**20:.0f} MiB, spool "
          f"{spooled / 2**20:.0f} MiB; largest single process {single / 2**20:.0f} MiB); "
          f"results file "
          f"{size / 2**20:.0f} MiB"
          + (f"; {kept} kept histories, {held / 2**20:.0f} MiB uncompressed" if kept else ""))


if __name__ == "__main__":
    main()
