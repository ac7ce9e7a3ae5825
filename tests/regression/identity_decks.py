"""Decks of the identity check of issue 19 and the generator of its reference data.

The reference (``data/identity_reference.npz``) holds peaks, peak times, rms,
A-bar and N0 of these decks as the code of commit 2fe75e6 computed them, twice:
as it runs (``<deck>/...``: 8x oversampled transforms, a parabola through 3
samples) and with its transform 128x oversampled (``<deck>/converged/...``:
the same method with its sampling error below 1e-9 of the peak). Regenerate
only deliberately, with the reference commit's package on the path:

    # the last code without issue 19 with the GTA lateral outputs of issue 15
    # (i15 before it merged issue 19)
    git worktree add --detach /tmp/base 2fe75e6
    PYTHONPATH=/tmp/base python tests/regression/identity_decks.py
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = Path(__file__).resolve().parent / "data" / "identity_reference.npz"
ARRAYS = ("peak_max", "peak_min", "t_peak_max", "t_peak_min", "rms", "a_bar", "n0")


def write_decks(tmp: Path) -> dict[str, Path]:
    """The identity decks in ``tmp``: a GTA CS-25 subset and the typical section.

    GTA: decks/gta_cs25.yaml at 2 altitudes and 2 speeds with 12 gradients
    (3 control laws x 2 x 2 x (12 x 2 directions + 1 continuous) = 300 cases).
    Typical section: decks/typical_section.yaml with 6 gradients (7 cases).
    """
    gta = (ROOT / "decks" / "gta_cs25.yaml").read_text()
    for old, new in (("altitude_ft: [0, 5000, 10000, 15000, 20000, 25000, 30000, 35000]",
                      "altitude_ft: [0, 20000]"),
                     ("eas_kt: [150, 175, 200, 225, 250]", "eas_kt: [150, 250]"),
                     ("n_gradients: 45", "n_gradients: 12")):
        assert old in gta, old
        gta = gta.replace(old, new)
    ts = (ROOT / "decks" / "typical_section.yaml").read_text()
    old = "gradient_m: [10.0, 25.0]"
    assert old in ts
    ts = ts.replace(old, "gradient_m: [2.0, 5.0, 10.0, 25.0, 50.0, 100.0]")
    (tmp / "include").mkdir(exist_ok=True)
    (tmp / "include" / "gta_controls.yaml").write_text(
        (ROOT / "decks" / "include" / "gta_controls.yaml").read_text())
    (tmp / "gta_identity.yaml").write_text(gta)
    (tmp / "typical_section_identity.yaml").write_text(ts)
    return {"gta": tmp / "gta_identity.yaml",
            "typical_section": tmp / "typical_section_identity.yaml"}


CONVERGED_OVERSAMPLE = 128
_CONVERGED_CLI = ("import sys; import gustloads.solver as s; "
                  f"s.OVERSAMPLE = {CONVERGED_OVERSAMPLE}; "
                  "from gustloads.cli import main; sys.argv[0] = 'gustloads'; main()")


_DENSE_PEAKS_CLI = ("import sys; import gustloads.solver as s; s.PEAK_OVERSAMPLE = 32; "
                    "from gustloads.cli import main; sys.argv[0] = 'gustloads'; main()")


def run_deck(deck: Path, out: Path, converged: bool = False,
             dense_peaks: bool = False) -> dict[str, np.ndarray]:
    """Run ``deck`` with the CLI at -j1; its result arrays and case ids.

    ``converged``: with the transform ``CONVERGED_OVERSAMPLE`` times
    oversampled (the reference commit's module constant ``OVERSAMPLE``).
    ``dense_peaks``: today's code with its peak transform 32x instead of 2x
    oversampled (``PEAK_OVERSAMPLE``; the same band-limited refinement).
    """
    from gustloads.results import read_results

    cli = (["-c", _CONVERGED_CLI] if converged else ["-c", _DENSE_PEAKS_CLI] if dense_peaks
           else ["-m", "gustloads.cli"])
    r = subprocess.run([sys.executable, *cli, "run", str(deck), "-o", str(out),
                        "-j", "1", "-q", "--overwrite"], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{deck.name}: exit {r.returncode}: {r.stderr.strip()}")
    res = read_results(out)
    got = {k: np.asarray(res.results[k], float) for k in ARRAYS}
    got["id"] = np.asarray(res.cases["id"]).astype(str)
    got["outputs"] = np.asarray(res.output_names).astype(str)
    return got


def main():
    import tempfile

    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        data = {}
        for name, deck in write_decks(tmp).items():
            for k, v in run_deck(deck, tmp / f"{name}.h5").items():
                data[f"{name}/{k}"] = v
            for k, v in run_deck(deck, tmp / f"{name}_c.h5", converged=True).items():
                data[f"{name}/converged/{k}"] = v
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **data)
    print(f"wrote {REFERENCE} ({REFERENCE.stat().st_size / 1024:.0f} KiB)")


if __name__ == "__main__":
    main()
