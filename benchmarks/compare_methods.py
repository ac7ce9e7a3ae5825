"""A Table-1-style comparison of the solution methods on the built-in GTA (seed Table 1).

Peak wing-tip acceleration in the seed's discrete gust (frequency domain, state space,
hybrid) and its rms in Dryden turbulence (frequency-domain PSD, state space with
Lyapunov), open loop and with the Eq. (48) controller. The state-space methods use the
runner's rational approximation (``gustloads.runner.RUNNER_RFA``).
Prints the table; asserts nothing.
Usage: python benchmarks/compare_methods.py
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import proctree  # noqa: E402  (benchmarks/, this script's folder)

from gustloads.results import read_results  # noqa: E402

SEED = {"open-loop": (479.9, 484.8, 484.6, 58.24, 59.93),
        "eq48": (360.4, 367.0, 369.0, 49.36, 50.18)}


# The Lyapunov equation integrates the response spectrum over all frequencies; the deck's
# PSD grid stops at 50 Hz. The frequency-domain reference of the Lyapunov column is also
# integrated to WIDE_FMAX_HZ (the aerodynamics held above the table, k = 3), so both
# methods cover the same band; the 50 Hz figure is printed beside it.
WIDE_FMAX_HZ = 2000.0
WIDE_GRID = f"{{kind: log, fmin_hz: 0.001, fmax_hz: {WIDE_FMAX_HZ}, n: 12000}}"


def run(deck: Path, method: str, continuous: str, tmp: Path, wide: bool = False) -> Path:
    text = deck.read_text().replace("solver:\n", f"solver:\n  method: {method}\n"
                                    f"  continuous: {continuous}\n", 1)
    if wide:
        head, _, tail = text.partition("  psd_grid:")
        text = head + f"  psd_grid: {WIDE_GRID}\n" + tail.partition("\n")[2]
    d = tmp / f"{deck.stem}_{method}_{continuous}{'_wide' if wide else ''}.yaml"
    d.write_text(text)
    for f in ("include/gta_controls.yaml",):
        (tmp / f).parent.mkdir(exist_ok=True)
        (tmp / f).write_text((ROOT / "decks" / f).read_text())
    out = tmp / (d.stem + ".h5")
    r = subprocess.run([sys.executable, "-m", "gustloads.cli", "run", str(d), "-o", str(out),
                        "-q"], capture_output=True, text=True, env=proctree.tree_env(ROOT),
                       cwd=ROOT)
    if r.returncode not in (0, 3):
        raise SystemExit(f"{d.name}: {r.stderr.strip()}")
    return out


def main():
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        peaks, rms = {}, {}
        for m in ("frequency-domain", "state-space", "hybrid"):
            r = read_results(run(ROOT / "decks" / "gta_discrete.yaml", m, "psd", tmp))
            i = r.output_names.index("wingtip_acc")
            vals = np.maximum(r.results["peak_max"][:, i], -r.results["peak_min"][:, i])
            peaks[m] = dict(zip(np.asarray(r.cases["control"]).astype(str), vals))
        for c, wide in (("psd", False), ("psd", True), ("lyapunov", False)):
            r = read_results(run(ROOT / "decks" / "gta_continuous.yaml", "frequency-domain", c,
                                 tmp, wide))
            i = r.output_names.index("wingtip_acc")
            rms[c + ("-wide" if wide else "")] = dict(
                zip(np.asarray(r.cases["control"]).astype(str), r.results["rms"][:, i]))
    print("Wing-tip acceleration, built-in GTA (seed Table 1 values in brackets)")
    print(f"{'case':<10} {'FD peak':>14} {'SS peak':>14} {'err %':>6} {'hybrid':>14} "
          f"{'err %':>6} {'FD rms 50 Hz':>13} {'FD rms 2 kHz':>12} {'SS/Lyap rms':>13} "
          f"{'err %':>6}")
    for law in ("open-loop", "eq48"):
        fd, ss, hy = peaks["frequency-domain"][law], peaks["state-space"][law], \
            peaks["hybrid"][law]
        r0, r1, r2 = rms["psd"][law], rms["psd-wide"][law], rms["lyapunov"][law]
        s = SEED[law]
        print(f"{law:<10} {fd:7.1f} ({s[0]:5.1f}) {ss:7.1f} ({s[1]:5.1f}) "
              f"{100 * (ss / fd - 1):6.2f} {hy:7.1f} ({s[2]:5.1f}) {100 * (hy / fd - 1):6.2f} "
              f"{r0:6.2f} ({s[3]:5.2f}) {r1:12.2f} {r2:6.2f} ({s[4]:5.2f}) "
              f"{100 * (r2 / r1 - 1):6.2f}")


if __name__ == "__main__":
    main()
