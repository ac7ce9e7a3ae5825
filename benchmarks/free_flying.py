"""Free-flying aircraft (issue 13): time per case with the automatic window against fixed ones.

On builtin:free-flying (six round-off rigid-body modes, 32 k from 0 to 8, 304 boxes)
at 70 m/s, sea level, the 8 discrete gusts of decks/free_flying.yaml are solved as one
job (stability check, one shared FRF, 8 transforms) with the automatic window, with a
fixed 20 s window (what a user would set by hand) and with a fixed 200 s reference.
Runs are interleaved and the best of each is kept, so the ratios come from one run on
a shared machine; the peaks are compared with the 200 s reference. Prints only.

Usage: python benchmarks/free_flying.py [--repeat N]
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gustloads.threads import one_blas_thread  # noqa: E402

one_blas_thread()  # before numpy loads

import numpy as np  # noqa: E402

from gustloads.deck import load_deck  # noqa: E402
from gustloads.runner import Job, load_model, run_job  # noqa: E402
from gustloads.solver import output_names  # noqa: E402

GOAL_RATIO = 1.3
"""Issue 13: default window at most 1.3 x the time per case of a fixed window."""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    deck = load_deck(ROOT / "decks" / "free_flying.yaml")
    disc = tuple(c for c in deck.cases if c.gust.kind == "discrete")
    load_model(disc[0].model)
    variants = {"default": None, "fixed 20 s": 20.0, "fixed 200 s": 200.0}
    jobs = {k: Job(tuple(replace(c, solver=replace(c.solver, time_window_s=T)) for c in disc))
            for k, T in variants.items()}
    best = {k: np.inf for k in jobs}
    res = {}
    for _ in range(a.repeat):  # interleaved: the machine's load hits every variant alike
        for k, job in jobs.items():
            t = time.perf_counter()
            res[k] = run_job(job)
            best[k] = min(best[k], time.perf_counter() - t)
    n = len(disc)
    names = output_names(load_model(disc[0].model))[0]
    ok = [i for i, nm in enumerate(names) if nm not in ("cg_heave", "yaw_angle")]
    print(f"== free-flying aircraft: {n} discrete cases at one flight condition, best of "
          f"{a.repeat} ==")
    print(f"{'window':<14} {'s per case':>11} {'FRFs':>5} {'status':>9} {'max |dpeak|/peak':>17}")
    ref = res["fixed 200 s"]
    for k in jobs:
        rs = res[k]
        dev = max(float(np.max(np.abs(r.peak_max[ok] - q.peak_max[ok])
                               / np.maximum(np.abs(q.peak_max[ok]), 1e-300)))
                  for r, q in zip(rs, ref))
        status = "all ok" if all(r.status == "ok" for r in rs) else "NOT ok"
        print(f"{k:<14} {best[k] / n:>11.4f} {sum(r.n_frf for r in rs):>5} {status:>9} "
              f"{dev:>17.2e}")
    ratio = best["default"] / best["fixed 20 s"]
    print(f"default / fixed 20 s = {ratio:.2f} (goal <= {GOAL_RATIO}); "
          f"default / fixed 200 s = {best['default'] / best['fixed 200 s']:.2f}")


if __name__ == "__main__":
    main()
