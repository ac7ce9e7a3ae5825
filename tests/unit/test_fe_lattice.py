"""build-fe doublet lattice from CAERO1 cards: steady lift slope, explicit mirror."""

import numpy as np
import pytest

pytest.importorskip("panelaero")

from gustloads.fe.bdf import read_bdf  # noqa: E402
from gustloads.fe.lattice import aic, boxes_from_bulk, folded_aic  # noqa: E402
from gustloads.fe.structure import coords_from_bulk  # noqa: E402

ASPECT = 8.0
LIFT_SLOPE_TOL = 0.04
"""Relative tolerance against Helmbold's lift slope 2 pi A / (2 + sqrt(A^2 + 4)) (4.906 /rad
at A = 8): a lifting-line result, a few per cent above lifting-surface values for a
rectangular wing (the GTA lattice is 4.4-5.6 % below it, docs/gta.md)."""
K_SMALL_TOL = 2e-3
"""k = 0.001 (DLM) against k = 0 (VLM): relative lift difference."""
MIRROR_TOL = 1e-9
"""Folded half lattice against the full-span cards, relative to the largest pressure."""


def _bulk(tmp_path, text):
    p = tmp_path / "w.bdf"
    p.write_text(text)
    b = read_bdf(p)
    return b, coords_from_bulk(b)


FULL = ("CAERO1,1001,1,0,16,6,,,1,+A\n+A,0.0,-4.0,0.0,1.0,0.0,4.0,0.0,1.0\n")
HALF = ("CAERO1,1001,1,0,8,6,,,1,+A\n+A,0.0,0.0,0.0,1.0,0.0,4.0,0.0,1.0\n")


def _lift_slope(boxes, Q):
    w = np.ones(boxes.n)  # unit upwash angle on every box
    return boxes.A @ (Q @ w) / boxes.A.sum()


def test_flat_rectangular_wing_steady_lift_slope(tmp_path):
    b, co = _bulk(tmp_path, FULL)
    boxes = boxes_from_bulk(b, co)
    assert boxes.n == 96 and np.allclose(boxes.N, [0, 0, 1])
    assert boxes.A.sum() == pytest.approx(8.0)
    Q = aic(boxes, 0.0, [0.0, 0.001], 0.5)
    cla0 = _lift_slope(boxes, Q[0]).real
    helmbold = 2 * np.pi * ASPECT / (2 + np.sqrt(ASPECT**2 + 4))
    assert abs(cla0 / helmbold - 1) < LIFT_SLOPE_TOL, (cla0, helmbold)
    assert abs(_lift_slope(boxes, Q[1]) / cla0 - 1) < K_SMALL_TOL


@pytest.mark.parametrize("k", [0.0, 0.5])
def test_mirror_equals_full_span_panel_set(tmp_path, k):
    b, co = _bulk(tmp_path, FULL)
    full = boxes_from_bulk(b, co)
    h, hco = _bulk(tmp_path, HALF)
    half = boxes_from_bulk(h, hco)
    Qf = aic(full, 0.3, [k], 0.5)[0]
    Qh = folded_aic(half, 0.3, [k], 0.5, id_offset=100000)[0]
    # full-span boxes: span strips from y = -4 to 4; the right half is the second half
    right = full.offset_l[:, 1] > 0
    assert np.allclose(full.offset_l[right], half.offset_l)
    w = np.random.default_rng(1).normal(size=half.n)  # any symmetric upwash
    wf = np.zeros(full.n)
    wf[right] = w
    # the left box mirroring right box i: same x, y -> -y
    for i in np.flatnonzero(right):
        j = np.flatnonzero(np.all(np.isclose(full.offset_l, full.offset_l[i] * [1, -1, 1]),
                                  axis=1))
        wf[j] = wf[i]
    pf = (Qf @ wf)[right]
    ph = Qh @ w
    assert np.abs(pf - ph).max() < MIRROR_TOL * np.abs(pf).max()
