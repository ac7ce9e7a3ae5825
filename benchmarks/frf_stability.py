"""Frequency responses and stability counts of decks/gta_cs25.yaml, beside another tree's.

Prints, from one run (nothing is asserted): the process CPU of the frequency-response and
stability stages of the deck's -j1 run (solver.frequency_response and the stability count
of runner.run_job), replayed job by job in the run's order (each job's count, then its
responses) on the same captured arguments, best of ``--rounds`` rounds, every
per-process cache emptied at the start of each round (a round pays what one process
of a run pays). With ``--other PATH`` (a worktree, e.g. ``git worktree add /tmp/base
6432066``) the same is measured on that tree, the two interleaved round by round, with
the ratios; CPU rather than wall time, as the figures of a loaded machine (several
sessions on 2 cores) are closest to each other in it. ``--every N`` replays every N-th
flight condition's jobs only (scaled to the whole deck).

Usage: python benchmarks/frf_stability.py [--other PATH] [--rounds 5] [--every 1]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CACHES = (("gustloads.aero", "_INTERP_CACHE"), ("gustloads.aero", "_SCALED_CACHE"),
          ("gustloads.aero", "_PIECE_CACHE"), ("gustloads.solver", "_MODAL_CACHE"),
          ("gustloads.solver", "_NEAR_ZERO"), ("gustloads.solver", "_OPEN_SOLVES"),
          ("gustloads.solver", "_LIVE"), ("gustloads.solver", "_RIGID"),
          ("gustloads.rigid", "_ROOTS_CACHE"), ("gustloads.control", "_TRANSFERS"),
          ("gustloads.solver", "_OUTPUT_MAPS"), ("gustloads.solver", "_FULL_SOLVES"),
          ("gustloads.rigid", "_POLY_CACHE"), ("gustloads.rigid", "_QS_CACHE"),
          ("gustloads.rigid", "_STATIC_CACHE"), ("gustloads.rigid", "_POLY_ROOTS_CACHE"),
          ("gustloads.solver", "_COUNT"), ("gustloads.rigid", "_KINEMATIC_PLANS"),
          ("gustloads.solver", "_TABLE_GRIDS"))
"""Per-process caches of the two stages, in any tree that has them."""


def _child(every: int, rounds: int) -> dict:
    """Measure this interpreter's tree (on sys.path): CPU seconds per stage, scaled to the deck."""
    import importlib

    from gustloads.threads import one_blas_thread

    one_blas_thread()
    import gustloads.runner.solve_job as sj
    import gustloads.solver as solver
    from gustloads.deck import load_deck
    from gustloads.runner.plan import plan

    jobs = plan(*(lambda d: (d.cases, d.control_laws))(load_deck(ROOT / "decks"
                                                                 / "gta_cs25.yaml")))
    by_fc: dict = {}
    for j in jobs:
        by_fc.setdefault(j.cases[0].flight, []).append(j)
    sel = [j for i, group in enumerate(by_fc.values()) if i % every == 0 for j in group]
    calls: list = []  # (kind, args, kwargs) in the run's order
    f0, s0 = solver.frequency_response, sj.stability

    def rec_f(*a, **k):
        calls.append(("frf", a, k))
        return f0(*a, **k)

    def rec_s(*a, **k):
        calls.append(("stab", a, k))
        return s0(*a, **k)

    solver.frequency_response, sj.stability = rec_f, rec_s
    try:
        for j in sel:
            sj.run_job(j)
    finally:
        solver.frequency_response, sj.stability = f0, s0

    def clear():
        for mod, name in CACHES:
            c = getattr(importlib.import_module(mod), name, None)
            if c is not None:
                (c.entries if hasattr(c, "entries") else c).clear()

    best = {"frf": float("inf"), "stab": float("inf")}
    fns = {"frf": solver.frequency_response, "stab": solver.stability}
    for _ in range(rounds):
        clear()
        spent = {"frf": 0.0, "stab": 0.0}
        for kind, a, k in calls:
            t = time.process_time()
            fns[kind](*a, **k)
            spent[kind] += time.process_time() - t
        for kind in best:
            best[kind] = min(best[kind], spent[kind])
    scale = len(jobs) / len(sel)
    return {"frequency responses": best["frf"] * scale, "stability counts": best["stab"] * scale,
            "jobs": len(sel), "calls": len(calls)}


def _measure(tree: Path, every: int, rounds: int) -> dict:
    env = {k: v for k, v in os.environ.items()}
    env["PYTHONPATH"] = str(tree)
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child",
                          "--every", str(every), "--rounds", str(rounds)],
                         env=env, capture_output=True, text=True, check=True, cwd=tree)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    """Print each stage's CPU for this tree (and ``--other``'s), best of the rounds."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--other", type=Path, help="another tree (a git worktree) to compare")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--every", type=int, default=1)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        print(json.dumps(_child(a.every, a.rounds)))
        return
    trees = {"this tree": ROOT} | ({"other": a.other.resolve()} if a.other else {})
    got: dict = {k: [] for k in trees}
    for _ in range(2):  # interleaved, so that both see the same machine
        for name, tree in trees.items():
            got[name].append(_measure(tree, a.every, a.rounds))
    load = open("/proc/loadavg").read().split()[:3] if os.path.exists("/proc/loadavg") else "?"
    print(f"decks/gta_cs25.yaml, -j1 stages replayed ({got['this tree'][0]['jobs']} jobs, "
          f"scaled to the deck), process CPU s, best of {a.rounds} x 2; load {' '.join(load)}")
    for stage in ("frequency responses", "stability counts"):
        line = f"  {stage:<22}"
        mine = min(r[stage] for r in got["this tree"])
        line += f" this tree {mine:6.3f}"
        if a.other:
            other = min(r[stage] for r in got["other"])
            line += f"   {a.other} {other:6.3f}   ratio {mine / other:5.2f}"
        print(line)


if __name__ == "__main__":
    main()
