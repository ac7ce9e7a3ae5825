"""The state-space peak search reading the tail as a segment of its own (statespace._search).

Its extremes must be numpy's argmax and argmin of the full histories (the first of equal
values, the first NaN) and its tail's largest and least samples np.max and np.min of the
tail, bit for bit (signed zeros included), wherever the extremes lie: at the first or last
sample, at either side of the tail's first step, tied across it, NaN in one part or both.
"""

import numpy as np
import pytest

import gustloads.statespace as statespace
from gustloads.stats import peaks


def _histories(rows, nb, n, zeros_to, tail_from, rng):
    """Random histories with the awkward cases on the first rows (see the module docstring)."""
    Y = rng.normal(size=(rows, nb, n))
    Y[:, :, :zeros_to] = 0.0
    z, q = zeros_to, tail_from
    Y[0, 0, q] = 40.0  # the largest at the tail's first step
    Y[0, 1, q - 1] = 40.0  # ... at the step before it
    Y[0, 2, q - 5] = Y[0, 2, q + 5] = 40.0  # equal maxima on either side: the earlier
    Y[0, 3, q - 5] = Y[0, 3, q + 5] = -40.0  # equal minima on either side
    Y[0, 4, n - 1], Y[0, 4, z] = 40.0, -40.0  # at the last sample, at the first one read
    Y[1, 0, q + 3] = np.nan  # NaN in the tail alone: its first
    Y[1, 1, q - 3] = Y[1, 1, q + 3] = np.nan  # NaN before the tail and in it
    Y[1, 2, z:] = -1.0 - np.abs(Y[1, 2, z:])  # below zero throughout
    Y[1, 3] = 0.0  # identically zero
    Y[1, 4, q:] = np.where(rng.random(n - q) < 0.5, 0.0, -0.0)  # a tail of +0 and -0
    Y[2, 0, q:] = -np.abs(Y[2, 0, q:]) - 1.0
    Y[2, 0, q + 7] = -0.0  # the tail's largest -0, its least below
    Y[2, 1, z:] = np.abs(Y[2, 1, z:]) + 1.0  # above zero throughout
    # tails of +0 and -0 alone (np.max returns either, not always the first)
    Y[3, :, q:] = np.where(rng.random((nb, n - q)) < 0.5, 0.0, -0.0)
    return Y


def _inside_left_out(Y, left_out, rng):
    """Fill the steps left out with values inside each history's extremes elsewhere."""
    n = Y.shape[2]
    read = np.ones(n, bool)
    for a, b in left_out:
        read[a:b] = False
    with np.errstate(invalid="ignore"):
        mid = 0.5 * (np.nanmax(Y[:, :, read], axis=2) + np.nanmin(Y[:, :, read], axis=2))
    mid = np.nan_to_num(mid)
    for a, b in left_out:
        jitter = rng.uniform(-1, 1, size=Y.shape[:2] + (b - a,))
        Y[:, :, a:b] = mid[:, :, None] * (1 + 1e-3 * jitter)


def _bits(a):
    return np.ascontiguousarray(a).view(np.int64)


@pytest.mark.parametrize("zeros_to, left_out", [(0, []), (30, []), (30, [(120, 200), (200, 260)]),
                                                (0, [(50, 90)])])
@pytest.mark.parametrize("block", [statespace.EXTREMES_BLOCK, 700])
def test_search_with_its_tail_is_argmax_argmin_and_the_tails_max_min(zeros_to, left_out, block,
                                                                     monkeypatch):
    rng = np.random.default_rng(7)
    rows, nb, n = 4, 12, 420
    tail_from = int(0.9 * n)
    Y = _histories(rows, nb, n, zeros_to, tail_from, rng)
    _inside_left_out(Y, left_out, rng)
    monkeypatch.setattr(statespace, "EXTREMES_BLOCK", block)
    (imax, imin), (hi, lo) = statespace._search(Y, zeros_to, left_out, tail_from)
    np.testing.assert_array_equal(imax, np.argmax(Y, axis=2))
    np.testing.assert_array_equal(imin, np.argmin(Y, axis=2))
    end = Y[:, :, tail_from:]
    np.testing.assert_array_equal(_bits(hi), _bits(np.max(end, axis=2)))
    np.testing.assert_array_equal(_bits(lo), _bits(np.min(end, axis=2)))
    # without the tail: the same extremes
    ext = statespace._extremes(Y, zeros_to, left_out)
    np.testing.assert_array_equal(ext[0], imax)
    np.testing.assert_array_equal(ext[1], imin)


def test_search_reduces_a_tail_it_does_not_read_where_it_lies():
    """A tail overlapping steps left out (not the modal evaluation's, whose tail is always
    computed) is reduced from the histories as they are, not from the steps read."""
    rng = np.random.default_rng(3)
    rows, nb, n = 4, 5, 300
    tail_from = 270
    Y = _histories(rows, nb, n, 0, tail_from, rng)
    left_out = [(280, 290)]
    _inside_left_out(Y, left_out, rng)
    (imax, imin), (hi, lo) = statespace._search(Y, 0, left_out, tail_from)
    np.testing.assert_array_equal(imax, np.argmax(Y, axis=2))
    np.testing.assert_array_equal(imin, np.argmin(Y, axis=2))
    np.testing.assert_array_equal(_bits(hi), _bits(np.max(Y[:, :, tail_from:], axis=2)))
    np.testing.assert_array_equal(_bits(lo), _bits(np.min(Y[:, :, tail_from:], axis=2)))


@pytest.mark.parametrize("first", [250, 285])
def test_a_left_out_run_to_the_end_is_not_read_for_the_extremes(first):
    """A run left out up to the last step, starting before the tail or inside it (REVIEW14
    F7): its steps (here garbage, as unwritten steps hold) are not read for the extremes,
    and the tail is reduced where it lies."""
    rng = np.random.default_rng(13)
    rows, nb, n = 4, 5, 300
    tail_from = 270
    Y = _histories(rows, nb, n, 0, tail_from, rng)
    Y[:, :, first:] = 1e300 * np.where(rng.random((rows, nb, n - first)) < 0.5, 1.0, -1.0)
    hi, lo = Y.copy(), Y.copy()
    hi[:, :, first:], lo[:, :, first:] = -np.inf, np.inf
    (imax, imin), (thi, tlo) = statespace._search(Y, 0, [(first, n)], tail_from)
    np.testing.assert_array_equal(imax, np.argmax(hi, axis=2))
    np.testing.assert_array_equal(imin, np.argmin(lo, axis=2))
    np.testing.assert_array_equal(_bits(thi), _bits(np.max(Y[:, :, tail_from:], axis=2)))
    np.testing.assert_array_equal(_bits(tlo), _bits(np.min(Y[:, :, tail_from:], axis=2)))


def test_tail_ratios_from_the_search_are_those_read_from_the_histories():
    rng = np.random.default_rng(5)
    rows, nb, n = 4, 12, 420
    tail_from = int(0.9 * n)
    Y = _histories(rows, nb, n, 30, tail_from, rng)
    valid = np.array([True, False, True, True])
    Y[[0, 2]] *= 0.0  # the valid rows' tails all zeros
    Y[2] *= -1.0
    ext, tail = statespace._search(Y, 30, [], tail_from)
    end = Y[:, :, tail_from:]  # (the tail read from the histories themselves)
    np.testing.assert_array_equal(_bits(statespace._tails(Y, valid, ext, tail)),
                                  _bits(statespace._tails(Y, valid, ext, (np.max(end, axis=2),
                                                                          np.min(end, axis=2)))))


def test_refined_peaks_are_stats_peaks_also_at_the_ends_and_for_nan():
    """The refinement from one gather of the three samples: stats.peaks' values and times
    bit for bit, with the extremes at the first and the last sample; NaN where a history
    holds one (a NaN minimum's sign bit is the multiplication's, as before: not compared)."""
    rng = np.random.default_rng(9)
    rows, nb, n = 3, 4, 200
    Y = rng.normal(size=(rows, nb, n))
    Y[0, 0, 0], Y[0, 0, -1] = 9.0, -9.0
    Y[0, 1, -1], Y[0, 1, 0] = 9.0, -9.0
    Y[1, 0, 50] = np.nan
    Y[2, 3] = 0.0
    t = 0.3 + 0.01 * np.arange(n)
    ref = peaks(t, Y.reshape(rows * nb, n).T)
    imax, imin = statespace._extremes(Y)
    (vmax, tmax), (vmin, tmin) = (statespace._refined(Y, imax, t, 1.0),
                                  statespace._refined(Y, imin, t, -1.0))
    for f, got in (("peak_max", vmax), ("peak_min", vmin), ("t_peak_max", tmax),
                   ("t_peak_min", tmin)):
        want = getattr(ref, f)
        nan = np.isnan(want)
        np.testing.assert_array_equal(np.isnan(got.ravel()), nan)
        np.testing.assert_array_equal(_bits(want[~nan]), _bits(got.ravel()[~nan]))


def test_a_zero_historys_peaks_from_three_samples_are_those_of_the_whole():
    """_run_batch's peaks of the outputs that read nothing: stats.peaks of three zeros."""
    t = -0.2 + 0.005 * np.arange(1000)
    a, b = peaks(t, np.zeros((1000, 1))), peaks(t[:3], np.zeros((3, 1)))
    for f in ("peak_max", "peak_min", "t_peak_max", "t_peak_min"):
        np.testing.assert_array_equal(_bits(getattr(a, f)), _bits(getattr(b, f)))


def _modal_batch(seed):
    """The modal outputs of a random stable system's batch (as test_statespace_conv builds
    it), quiet blocks left out, and their state."""
    from foh_reference import foh

    from gustloads.modal import POWER_BLOCK, modal_recursion
    from gustloads.statespace import _modal_outputs

    rng = np.random.default_rng(seed)
    nx, nu, ny, nb, dt = 12, 3, 4, 6, 0.01
    A = rng.normal(size=(nx, nx)) * 0.4
    A -= np.eye(nx) * (np.max(np.linalg.eigvals(A).real) + 0.3)
    B = rng.normal(size=(nx, nu))
    C, D = rng.normal(size=(ny, nx)), rng.normal(size=(ny, nu)) * 0.1
    Phi, G0, G1 = foh(A, B, dt)
    rec = modal_recursion(A, Phi, G0, G1, dt)
    assert rec is not None
    U = np.zeros((300, nu, nb))
    U[5:297] = np.random.default_rng(4).normal(size=(292, nu, nb))
    n = 6 * POWER_BLOCK
    state: dict = {}
    Y = _modal_outputs(rec, C, D, U, n, state, every_sample=False)
    return Y, state


@pytest.mark.parametrize("seed", [0, 1, 3])
def test_blocks_with_no_new_extreme_are_not_read_and_the_extremes_stay_the_full_ones(seed):
    """The free response's computed blocks that stay within the extremes so far
    (state["no_extreme"]) hold no first extreme: the peak search not reading them (nor the
    steps left out) finds argmax and argmin of the written samples, bit for bit, and the
    tail's max and min."""
    Y, state = _modal_batch(seed)
    n = Y.shape[2]
    tail_from = int(0.9 * n)
    zeros_to, skipped = statespace._known(state, tail_from)
    calm = [r for r in state["no_extreme"] if r[0] < tail_from]
    assert calm and all(r in skipped for r in calm)
    assert state["no_extreme"][0][0] > state["driven"][1]  # (x_kd's sample is read)
    written = Y.copy()
    hi, lo = written.copy(), written.copy()
    for a, b in state["left_out"]:  # (not written: no extreme there)
        hi[:, :, a:b], lo[:, :, a:b] = -np.inf, np.inf
    (imax, imin), (thi, tlo) = statespace._search(Y, zeros_to, skipped, tail_from)
    np.testing.assert_array_equal(imax, np.argmax(hi, axis=2))
    np.testing.assert_array_equal(imin, np.argmin(lo, axis=2))
    np.testing.assert_array_equal(_bits(thi), _bits(np.max(Y[:, :, tail_from:], axis=2)))
    np.testing.assert_array_equal(_bits(tlo), _bits(np.min(Y[:, :, tail_from:], axis=2)))
    for a, b in calm:  # each calm block within what came before it
        assert np.all(Y[:, :, a:b].max(axis=2) <= hi[:, :, :a].max(axis=2))
        assert np.all(Y[:, :, a:b].min(axis=2) >= lo[:, :, :a].min(axis=2))
