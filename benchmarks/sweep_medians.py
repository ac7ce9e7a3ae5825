"""The section-5 sweeps (issue 19) run as a user runs them: fresh CLI processes, interleaved.

Prints, for the GTA open-loop and eq48 sweeps of ``issue19.py`` section 5, the seconds each
``gustloads run`` reports (min / median / max over the rounds) by method, the ratio of the
medians and the median of the per-round ratios: the steady figure beside section 5's best of N.

    python benchmarks/sweep_medians.py --rounds 8
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import issue19  # noqa: E402  (the sweep decks and the CLI-time parser)

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=8)
    args = p.parse_args(argv)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    print(f"section-5 sweeps, {args.rounds} interleaved rounds of fresh processes, "
          f"{issue19._load()}")
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        decks = {(c, m): issue19._sweep_deck(tmp, m, ROOT, c)
                 for c in ("open-loop", "eq48") for m in ("frequency-domain", "state-space")}
        times: dict = {}
        for _ in range(args.rounds):
            for key, deck in decks.items():
                r = subprocess.run([sys.executable, "-m", "gustloads.cli", "run", str(deck), "-o",
                                    str(tmp / "out.h5"), "--overwrite", "-j", "1"],
                                   capture_output=True, text=True, env=env, cwd=deck.parent)
                if r.returncode:
                    print(f"{key}: exit {r.returncode}: {r.stderr.strip()[-300:]}")
                    return 1
                times.setdefault(key, []).append(issue19._run_seconds(r.stderr))
    for c in ("open-loop", "eq48"):
        fd, ss = times[(c, "frequency-domain")], times[(c, "state-space")]
        print(f"  {c}: frequency domain {min(fd):.3f} / {statistics.median(fd):.3f} / "
              f"{max(fd):.3f} s, state space {min(ss):.3f} / {statistics.median(ss):.3f} / "
              f"{max(ss):.3f} s (min / median / max); ratio of the medians "
              f"{statistics.median(ss) / statistics.median(fd):.2f}, median of the per-round "
              f"ratios {statistics.median([s / f for s, f in zip(ss, fd)]):.2f} (goal 3)")
    print(f"({issue19._load()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
