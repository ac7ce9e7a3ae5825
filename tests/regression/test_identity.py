"""Identity of today's results with those of commit 2fe75e6 (issue 19).

The transform and peak search changed: a 2x oversampled transform with the
peaks refined on its band-limited interpolant, instead of an 8x one with a
parabola through 3 samples. 2fe75e6's own peaks carry that parabola's error
(up to 4e-5 of the peak on these decks, on outputs with content near fmax);
its converged peaks (the same code, transform 128x oversampled) do not. So the
peaks must equal the converged ones to PEAK_TOL, and move from 2fe75e6's as it
ran by no more than its own sampling error plus PEAK_TOL. The continuous path
did not change. Reference data and decks: identity_decks.py.

The committed reference holds for the typical section. The GTA's results moved
three times today by other work (free-flying window and near-zero roots, the
lateral outputs and controls), so the GTA check is against today's own code with
the peak transform 32x oversampled: the 2x path must give the same peaks, and the
same rms; the committed GTA reference (2fe75e6) is kept for the record.
"""

from __future__ import annotations

import numpy as np
import pytest
from identity_decks import REFERENCE, run_deck, write_decks

PEAK_TOL = 1e-6
"""|peak - reference| over the larger of the case's |peak_max| and |peak_min| of that output
(measured: 2e-8 against the converged reference)."""
PEAK_TIME_TOL = 1e-5
"""|t_peak - converged reference|, s, for peaks of at least half the output's larger peak
(smaller ones, e.g. the gust velocity's ripple opposite its sign, have no sharp time;
measured: 4e-7 s)."""
RMS_TOL = 1e-9
"""Relative difference of rms, A-bar and N0."""


@pytest.fixture(scope="module")
def current(tmp_path_factory):
    """Today's typical-section results (the GTA's are run by its own, slow-tier test)."""
    tmp = tmp_path_factory.mktemp("identity")
    deck = write_decks(tmp)["typical_section"]
    return {"typical_section": run_deck(deck, tmp / "typical_section.h5")}


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as f:
        return {k: f[k] for k in f.files}


def _ref(reference, deck, converged=False):
    pre = f"{deck}/converged/" if converged else f"{deck}/"
    return {k[len(pre):]: v for k, v in reference.items()
            if k.startswith(pre) and "/" not in k[len(pre):]}


@pytest.mark.parametrize("deck", ["typical_section"])
def test_peaks_equal_the_converged_ones_of_2fe75e6(deck, current, reference):
    got, conv, ran = current[deck], _ref(reference, deck, True), _ref(reference, deck)
    assert list(got["id"]) == list(conv["id"]) and list(got["outputs"]) == list(conv["outputs"])
    scale = np.maximum(np.abs(conv["peak_max"]), np.abs(conv["peak_min"]))
    scale = np.where(scale > 0, scale, 1.0)  # outputs identically zero (held surfaces)
    for k in ("peak_max", "peak_min"):
        assert np.array_equal(np.isnan(got[k]), np.isnan(conv[k])), k
        ok = np.isfinite(conv[k])
        err = np.abs(got[k] - conv[k])[ok] / scale[ok]
        assert err.max() <= PEAK_TOL, (k, err.max())
        # against 2fe75e6 as it ran: no further than its own sampling error
        own = np.abs(ran[k] - conv[k])[ok] / scale[ok]
        moved = np.abs(got[k] - ran[k])[ok] / scale[ok]
        assert np.all(moved <= own + PEAK_TOL), (k, np.max(moved - own))
        sharp = ok & (np.abs(conv[k]) >= 0.5 * scale)
        dt = np.abs(got["t_" + k] - conv["t_" + k])[sharp]
        assert dt.max() <= PEAK_TIME_TOL, (k, dt.max())


@pytest.mark.parametrize("deck", ["typical_section"])
def test_rms_equal_those_of_2fe75e6(deck, current, reference):
    got, ran = current[deck], _ref(reference, deck)
    for k in ("rms", "a_bar", "n0"):
        assert np.array_equal(np.isnan(got[k]), np.isnan(ran[k])), k
        ok = np.isfinite(ran[k])
        assert ok.any()
        np.testing.assert_allclose(got[k][ok], ran[k][ok], rtol=RMS_TOL, atol=0, err_msg=k)


@pytest.mark.slow  # 2 x 300 GTA cases (~15 s); the fast tier keeps the typical section's
def test_gta_peaks_of_the_2x_transform_equal_the_32x_ones(tmp_path):
    deck = write_decks(tmp_path)["gta"]
    dense = run_deck(deck, tmp_path / "dense.h5", dense_peaks=True)
    got = run_deck(deck, tmp_path / "gta.h5")
    assert list(got["id"]) == list(dense["id"])
    scale = np.maximum(np.abs(dense["peak_max"]), np.abs(dense["peak_min"]))
    scale = np.where(scale > 0, scale, 1.0)
    for k in ("peak_max", "peak_min"):
        assert np.array_equal(np.isnan(got[k]), np.isnan(dense[k])), k
        ok = np.isfinite(dense[k])
        assert ok.sum() > 1000
        err = np.abs(got[k] - dense[k])[ok] / scale[ok]
        assert err.max() <= PEAK_TOL, (k, err.max())
        sharp = ok & (np.abs(dense[k]) >= 0.5 * scale)
        assert np.abs(got["t_" + k] - dense["t_" + k])[sharp].max() <= PEAK_TIME_TOL, k
    for k in ("rms", "a_bar", "n0"):
        ok = np.isfinite(dense[k])
        np.testing.assert_allclose(got[k][ok], dense[k][ok], rtol=RMS_TOL, atol=0, err_msg=k)
