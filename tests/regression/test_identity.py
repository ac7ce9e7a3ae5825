"""Identity of today's results with those of commit cd2ab36 (issue 19).

The transform and peak search changed (2x oversampled transform with
band-limited refinement instead of 8x with a parabola); the results must not
move beyond the tolerances below. Reference data: identity_decks.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from identity_decks import REFERENCE, run_deck, write_decks

PEAK_TOL = 1e-6
"""|peak - reference| over the larger of the case's |peak_max| and |peak_min| of that output."""
RMS_TOL = 1e-9
"""Relative difference of rms, A-bar and N0 (the continuous path is unchanged)."""


@pytest.fixture(scope="module")
def current(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("identity")
    return {name: run_deck(deck, tmp / f"{name}.h5") for name, deck in write_decks(tmp).items()}


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as f:
        return {k: f[k] for k in f.files}


@pytest.mark.parametrize("deck", ["gta", "typical_section"])
def test_peaks_and_rms_equal_those_of_cd2ab36(deck, current, reference):
    got = current[deck]
    ref = {k.split("/", 1)[1]: v for k, v in reference.items() if k.startswith(deck + "/")}
    assert list(got["id"]) == list(ref["id"]) and list(got["outputs"]) == list(ref["outputs"])
    scale = np.maximum(np.abs(ref["peak_max"]), np.abs(ref["peak_min"]))
    scale = np.where(scale > 0, scale, 1.0)  # outputs identically zero (held surfaces)
    for k in ("peak_max", "peak_min"):
        assert np.array_equal(np.isnan(got[k]), np.isnan(ref[k])), k
        ok = np.isfinite(ref[k])
        err = np.abs(got[k][ok] - ref[k][ok]) / scale[ok]
        assert err.max() <= PEAK_TOL, (k, err.max())
    for k in ("rms", "a_bar", "n0"):
        assert np.array_equal(np.isnan(got[k]), np.isnan(ref[k])), k
        ok = np.isfinite(ref[k])
        np.testing.assert_allclose(got[k][ok], ref[k][ok], rtol=RMS_TOL, atol=0, err_msg=k)
