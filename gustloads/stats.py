"""Response statistics: transient peaks and continuous-turbulence integrals.

Integration rules for sigma^2 = int_0^inf |H(w)|^2 Phi(w) dw (one-sided,
per rad/s) on the case's frequency grid:

``trapezoid``
    Trapezoid in w of |H|^2 Phi for sigma^2 and of w^2 |H|^2 Phi for the
    N0 numerator.
``nastran``
    As MSC Nastran's RANDOM output: sigma^2 is the trapezoid of the
    response PSD over the output frequencies, and the N0 numerator is the
    exact integral of f^2 times the piecewise-linear response PSD.

Both give N0 = (1/2 pi) sqrt(int w^2 |H|^2 Phi dw / int |H|^2 Phi dw), Hz.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

PSD_RULES = ("trapezoid", "nastran")


@dataclass(frozen=True)
class Peaks:
    """Extremes of sampled time histories.

    Attributes
    ----------
    peak_max, peak_min : ndarray, shape (ny,)
    t_peak_max, t_peak_min : ndarray, shape (ny,), s
    tail_max, tail_min : ndarray, shape (ny,), or None
        Largest and least sample from a given one on (:func:`bandlimited_peaks`'s
        ``tail_from``), else None.
    """

    peak_max: np.ndarray
    peak_min: np.ndarray
    t_peak_max: np.ndarray
    t_peak_min: np.ndarray
    tail_max: np.ndarray | None = None
    tail_min: np.ndarray | None = None


def _refine(y, i, t, dt):
    """Parabolic refinement of an extreme at sample i (interior only)."""
    n = y.shape[0]
    cols = np.arange(y.shape[1])
    ok = (i > 0) & (i < n - 1)
    im = np.clip(i - 1, 0, n - 1)
    ip = np.clip(i + 1, 0, n - 1)
    y0, y1, y2 = y[im, cols], y[i, cols], y[ip, cols]
    den = y0 - 2 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(ok & (den != 0), 0.5 * (y0 - y2) / den, 0.0)
    d = np.clip(d, -0.5, 0.5)
    val = y1 - 0.25 * (y0 - y2) * d
    return val, t[i] + d * dt


def peaks(t, y) -> Peaks:
    """Maximum and minimum of each column, refined by a parabola through 3 samples.

    Parameters
    ----------
    t : ndarray, shape (nt,), uniformly spaced, s
    y : ndarray, shape (nt, ny)

    Returns
    -------
    Peaks
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    dt = t[1] - t[0]
    imax = np.argmax(y, axis=0)
    imin = np.argmin(y, axis=0)
    vmax, tmax = _refine(y, imax, t, dt)
    vmin, tmin = _refine(-y, imin, t, dt)
    return Peaks(peak_max=vmax, peak_min=-vmin, t_peak_max=tmax, t_peak_min=tmin)


# --------------------------------------------------------------------------- band-limited peaks

KERNEL_HALF_WIDTH = 16
"""Half-width of the interpolation kernel, samples. With the sinc windowed by the
"exponential of semicircle" exp(beta (sqrt(1 - (d/K)^2) - 1)), beta = pi K (1 - 1/s), the
interpolant of a signal sampled s = 2 times faster than its Nyquist rate is within about 2e-12
of the largest sample of the band-limited signal (measured on random spectra up to the band
edge: K = 12 gives 1.5e-9, 14 gives 5e-11), so that correlated loads read on it are exact to
well below their 1e-9 check (issue 16)."""
COARSE_STEPS = 8
"""Positions per sample of the first refinement pass (the former 8x transform's grid)."""
COARSE_SLACK = 0.5 * (0.5 / COARSE_STEPS) ** 2
"""How far the interpolant can rise above the best of the first pass's positions, in units
of max|y''| (per sample^2): any point is within half a step, 1/16 sample, of one of them."""
PRUNE_MARGIN = 1e-9
"""Of the largest first-pass |value| of a row's candidates: a candidate is refined further
unless its first pass plus COARSE_SLACK falls short of the row's best first pass by more
(the refinement's own error is about 1e-11 of it: no candidate that could win is dropped)."""
MIDDLE_STEPS = 64
"""Positions per sample of the second pass: a parabola through three of them."""
TABLE_STEPS = 2048
"""Positions per sample of the kernel table, and of the last parabola's three points: its
vertex is within about max|d3y/dx3| h^3 / 16 (h = 1/2048 sample) of the interpolant's extreme,
below 1e-11 of the largest sample for a signal at the band edge of a 2x oversampled transform."""
SEGMENTS = 8
"""Equal segments of a row in the first pass of the candidate search (:func:`_side`): each
one's extreme from one ``reduceat``; only the best one's samples, and those of the segments
that reach a row's threshold, are read again."""
MAX_CANDIDATES = 16
"""Local extremes refined per signal at most (the best by sample value): only a signal with
many near-equal extremes reaches it (e.g. the ripple of the band-limited gust velocity about
zero), where the extreme itself is defined only to that ripple."""


@functools.lru_cache(maxsize=8)
def _kernel_table(oversample: int) -> np.ndarray:
    """Windowed-sinc weights, shape (2 TABLE_STEPS + 1, 2 K + 3), read-only.

    Row q: the weights of taps -K-1..K+1 (sample offsets from the candidate)
    for the position q / TABLE_STEPS - 1 samples, i.e. positions in [-1, 1].
    Built once per process (about 1 MB); the refinement only reads rows of it.
    """
    K = KERNEL_HALF_WIDTH
    S = TABLE_STEPS
    beta = np.pi * K * (1.0 - 1.0 / oversample)
    # the kernel is even in the offset d = position - tap, and every d of the table is a
    # multiple of 1/S: evaluate it once on d = 0, 1/S, ..., K (zero beyond), then gather
    d = np.arange(K * S + 1) / S
    kern = np.zeros((K + 2) * S + 1)
    kern[:d.size] = np.sinc(d) * np.exp(beta * (np.sqrt(1.0 - np.minimum((d / K) ** 2, 1.0))
                                                - 1.0))
    kern[K * S] = 0.0  # |d| = K: the window's edge
    q = np.arange(2 * S + 1)
    tab = kern[np.abs(q[:, None] + S * (K - np.arange(2 * K + 3))[None, :])]
    tab.setflags(write=False)
    return tab


@functools.lru_cache(maxsize=8)
def _coarse_table(oversample: int) -> np.ndarray:
    """Return the rows of :func:`_kernel_table` on the first pass's grid, transposed (35, 17)."""
    tab = np.ascontiguousarray(_kernel_table(oversample)[::TABLE_STEPS // COARSE_STEPS].T)
    tab.setflags(write=False)
    return tab


def bandlimited_values(y, rows, x, oversample: int = 2) -> np.ndarray:
    """Values of periodic band-limited signals between their samples.

    Parameters
    ----------
    y : ndarray, shape (m, nt)
        Samples along the last axis, one period, of signals whose spectra end
        at nt / (2 oversample) harmonics (e.g. an ``irfft`` of nf <= nt / (2
        oversample) frequencies).
    rows : array_like of int, shape (nq,)
        Row of each query.
    x : array_like, shape (nq,)
        Position of each query in samples (time = t0 + x dt), any real value
        (periodic).
    oversample : int
        The sampling rate over the signals' Nyquist rate (at least 2).

    Returns
    -------
    ndarray, shape (nq,)
        Within about 2e-12 of the largest |sample| of the row (2x oversampled,
        see :data:`KERNEL_HALF_WIDTH`); the kernel's weights from their
        Chebyshev series (:func:`_kernel_weights`).
    """
    y = np.asarray(y, float)
    rows = np.asarray(rows, int)
    j, w = _kernel_weights(np.atleast_1d(np.asarray(x, float)), oversample)
    o = np.arange(-KERNEL_HALF_WIDTH, KERNEL_HALF_WIDTH + 1)
    taps = y[rows[:, None], (j[:, None] + o[None, :]) % y.shape[1]]
    return np.einsum("qk,qk->q", taps, w)


WEIGHT_DEGREE = 16
"""Degree of the Chebyshev series in the offset u = x - rint(x) that gives the kernel's 2 K + 1
weights at any position (:func:`_kernel_weights`): within 3e-15 of the kernel for the inner
taps and 2e-14 for the outermost two (where the window's edge enters), against 3e-14 for the
cubic through the rows of :func:`_kernel_table` it replaces; degree 12 gives 6e-12."""


def _kernel(d, sin_pi_u, sign_k, oversample: int) -> np.ndarray:
    """Return the windowed sinc at offsets d = u - k (samples), given sin(pi u) and (-1)^k.

    sin(pi d) = (-1)^k sin(pi u) keeps the precision of u where d is near an integer.
    """
    K = KERNEL_HALF_WIDTH
    beta = np.pi * K * (1.0 - 1.0 / oversample)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(d == 0, 1.0, sin_pi_u * sign_k / (np.pi * d))
    win = np.exp(beta * (np.sqrt(1.0 - np.minimum((d / K) ** 2, 1.0)) - 1.0))
    return np.where(np.abs(d) < K, s * win, 0.0)


@functools.lru_cache(maxsize=8)
def _weight_series(oversample: int) -> np.ndarray:
    """Return the Chebyshev coefficients (in s = 2 u) of the weights of taps -K..K.

    Shape (WEIGHT_DEGREE + 1, 2 K + 1): least squares through the kernel at 96 Chebyshev
    points of u in [-1/2, 1/2]; built once per process, read-only.
    """
    K = KERNEL_HALF_WIDTH
    n = 96
    u = 0.5 * np.cos(np.pi * (np.arange(n) + 0.5) / n)
    k = np.arange(-K, K + 1)
    d = u[:, None] - k[None, :]
    w = _kernel(d, np.sin(np.pi * u)[:, None], np.where(k % 2, -1.0, 1.0)[None, :], oversample)
    c = np.polynomial.chebyshev.chebfit(2.0 * u, w, WEIGHT_DEGREE)
    c.setflags(write=False)
    return c


def _kernel_weights(x, oversample: int) -> tuple[np.ndarray, np.ndarray]:
    """Kernel weights of positions x (samples): taps, weights.

    Returns ``j`` (nq,), the nearest sample, and ``w`` (nq, 2 K + 1), the
    weights of the samples j - K .. j + K: a Chebyshev series in x - j
    (:func:`_weight_series`, :data:`WEIGHT_DEGREE`), one matrix product for all
    positions, no transcendental function per tap, and no loss of precision
    near a sample (where sin(pi x) of the kernel's formula loses its relative
    precision).
    """
    x = np.asarray(x, float)
    j = np.rint(x)
    s = 2.0 * (x - j)  # in [-1, 1]
    D = WEIGHT_DEGREE
    T = np.empty((D + 1, s.size))
    T[0] = 1.0
    T[1] = s
    s2 = 2.0 * s
    for k in range(2, D + 1):  # T_k = 2 s T_{k-1} - T_{k-2}
        np.multiply(s2, T[k - 1], out=T[k])
        T[k] -= T[k - 2]
    return j.astype(int), T.T @ _weight_series(oversample)


GATHER_BYTES = 1 << 20
"""Taps gathered at a time by :func:`values_at_times` (a run of instants' windows), bytes: about
half this host's 2 MB cache per core, so that the product reads them from cache (a third less
time than one gather of all instants' taps on the GTA)."""


def values_at_times(Y, t0: float, dt: float, times, oversample: int = 2) -> np.ndarray:
    """Every signal of a set at each of given instants (correlated loads at peak times).

    Parameters
    ----------
    Y : ndarray, shape (nb, m, nt)
        nb sets of m periodic band-limited signals, samples at t0 + i dt along the
        last axis (see :func:`bandlimited_values`).
    t0, dt : float
        s.
    times : ndarray, shape (nb, q)
        Instants per set, s; NaN gives a NaN row.
    oversample : int

    Returns
    -------
    ndarray, shape (nb, q, m)
        [b, j, k]: signal k of set b at instant j of set b, to the accuracy of
        :func:`bandlimited_values` (the weights of an instant, from the Chebyshev
        series of :func:`_weight_series`, serve all m signals: :func:`_kernel_weights`).
    """
    Y = np.asarray(Y, float)  # any strides: the taps are gathered as windows of a view
    nb, m, nt = Y.shape
    times = np.asarray(times, float)
    q = times.shape[1]
    good = np.isfinite(times)
    x = np.where(good, (times - t0) / dt, 0.0)  # (nb, q)
    v = np.empty((nb, q, m))
    # an instant on a sample is that sample (the kernel's weights there are 1 and 0), e.g.
    # the peak of a row that is identically zero, taken at t0
    on = x == np.floor(x)
    bo, qo = np.nonzero(on)
    v[bo, qo] = Y[bo, :, np.floor(x[bo, qo]).astype(int) % nt]
    bb, qq = np.nonzero(~on)
    if bb.size:
        K = KERNEL_HALF_WIDTH
        j, w = _kernel_weights(x[bb, qq], oversample)  # (n,), (n, 2 K + 1)
        j %= nt
        # the 2 K + 1 taps of every signal of a set at an instant are one contiguous run
        # each: gathered as windows of a strided view, all signals at once; the instants
        # whose window wraps (periodic) by index
        inner = (j >= K) & (j < nt - K)
        i = np.flatnonzero(inner)
        if i.size:  # then nt > 2 K: win[b, s] is the (m, 2 K + 1) block of set b from sample s
            s0, s1, s2 = Y.strides
            win = np.lib.stride_tricks.as_strided(Y, (nb, nt - 2 * K, m, 2 * K + 1),
                                                  (s0, s2, s1, s2), writeable=False)
            # a batched matrix-vector product (faster than the same einsum), in runs of
            # GATHER_BYTES of gathered taps, so that they are still in cache for the product
            bi, si, wi = bb[i], j[i] - K, w[i, :, None]
            vi = np.empty((i.size, m, 1))
            step = max(1, GATHER_BYTES // (m * (2 * K + 1) * 8))
            for a in range(0, i.size, step):
                np.matmul(win[bi[a:a + step], si[a:a + step]], wi[a:a + step],
                          out=vi[a:a + step])
            v[bb[i], qq[i]] = vi[:, :, 0]
        i = np.flatnonzero(~inner)
        if i.size:
            cols = (j[i, None] + np.arange(-K, K + 1)[None, :]) % nt  # (n, 2 K + 1)
            taps = Y[bb[i, None, None], np.arange(m)[None, :, None], cols[:, None, :]]
            v[bb[i], qq[i]] = np.einsum("nmk,nk->nm", taps, w[i])
    v[~good] = np.nan
    return v


def _vertex(f0, f1, f2):
    """Return the vertex of the parabola through three equally spaced values: offset, value.

    The offset is in steps, within [-1, 1]; a parabola that is not concave
    gives the middle point itself.
    """
    den = f0 - 2 * f1 + f2
    with np.errstate(divide="ignore", invalid="ignore"):
        dd = np.where(den < 0, 0.5 * (f0 - f2) / den, 0.0)
    dd = np.clip(dd, -1.0, 1.0)
    return dd, f1 - 0.25 * (f0 - f2) * dd


def _refine_bandlimited(y, rows, j, oversample, sign, group=None, slack=None):
    """Extremes near samples j of rows (interior candidates): value and position (samples).

    Every value is an exact evaluation of the interpolant, read through rows of
    one kernel table (:func:`_kernel_table`): a pass over positions 1/8 of a
    sample apart within one sample of j, then parabolas through three positions
    1/64 and 1/2048 of a sample apart around the previous vertex; the last
    vertex is the extreme (value and position). ``sign``, a scalar or one per
    candidate: -1 refines minima.

    With ``group`` (one id per candidate: its row and side) and ``slack`` (one
    per candidate: curvature dt^2 / 512, how far the interpolant can rise above
    the best of the first pass's positions, 1/16 of a sample from any point),
    a candidate whose first pass cannot reach the best first pass of its group
    (less ``PRUNE_MARGIN``) is not refined further: it could not win
    (:func:`_choose`), and is returned as -inf (in ``sign * y``).
    """
    K = KERNEL_HALF_WIDTH
    tab = _kernel_table(oversample)
    nt = y.shape[1]
    if not j.size or j.min() < K + 1 or j.max() >= nt - K - 1:  # a window wraps (periodic)
        cols = (j[:, None] + np.arange(-K - 1, K + 2)[None, :]) % nt
        win = y.ravel().take(cols + (rows * nt)[:, None])
    else:  # each window one run of samples: gathered from a strided view
        win = np.lib.stride_tricks.sliding_window_view(y, 2 * K + 3, axis=1)[rows, j - K - 1]
    win *= np.asarray(sign, float).reshape(-1, 1)  # maxima of sign * y
    coarse = win @ _coarse_table(oversample)  # (nc, 2 COARSE_STEPS + 1)
    nc = j.size
    sel = None
    if group is not None and nc:
        # the rows' many candidates (a ripple): those that cannot win stop here (most
        # rows have one candidate: only the others are compared)
        many = np.flatnonzero(np.bincount(group)[group] > 1)
        if many.size:
            g, c = group[many], coarse[many]
            top = c.max(axis=1)
            best = np.full(int(g.max()) + 1, -np.inf)
            np.maximum.at(best, g, top)
            size = np.zeros(best.size)
            np.maximum.at(size, g, np.abs(c).max(axis=1))
            out = top + slack[many] < best[g] - PRUNE_MARGIN * size[g]  # NaN: refined
            if out.any():
                keep = np.ones(nc, bool)
                keep[many[out]] = False
                sel = np.flatnonzero(keep)
                win, coarse = win[sel], coarse[sel]
    i = np.arange(coarse.shape[0])
    b = np.clip(np.argmax(coarse, axis=1), 1, 2 * COARSE_STEPS - 1)
    dd, val = _vertex(coarse[i, b - 1], coarse[i, b], coarse[i, b + 1])
    q = (b + dd) * (TABLE_STEPS // COARSE_STEPS)  # in rows of the table (row TABLE_STEPS: j)
    for r in (TABLE_STEPS // MIDDLE_STEPS, 1):
        g = np.clip(np.rint(q / r).astype(int) * r, r, 2 * TABLE_STEPS - r)
        # rows g - r, g, g + r of the table, by one take (a fancy index of a strided view of
        # the rows costs twice as much)
        f = np.einsum("ck,cqk->cq", win, tab.take(g[:, None] + (-r, 0, r), axis=0))
        dd, val = _vertex(f[:, 0], f[:, 1], f[:, 2])
        q = g + dd * r
    if sel is not None:
        val_all, q_all = np.full(nc, -np.inf), np.full(nc, float(TABLE_STEPS))
        val_all[sel], q_all[sel] = val, q
        val, q = val_all, q_all
    return sign * val, j + q / TABLE_STEPS - 1.0


def _segments(nt: int) -> int:
    """Return the number of equal segments of a row in :func:`_side`'s pass.

    At most ``SEGMENTS``, a divisor of nt, of at least 8 samples each (1 for a short row).
    """
    return next(p for p in range(SEGMENTS, 0, -1) if nt % p == 0 and (nt // p >= 8 or p == 1))


@functools.lru_cache(maxsize=16)
def _pieces(m: int, nt: int, tail_from=None):
    """Return where the pieces of m rows start (flat, read-only), the cut, pieces per row.

    The pieces of the first pass are the equal segments of :func:`_segments`, the one that
    holds ``tail_from`` (if not on a segment's edge) in two: ``cut`` is then that segment's
    index, else None. Kept for the last few sizes (the parts of a block share theirs).
    """
    L = nt // _segments(nt)
    starts = np.arange(0, nt, L)
    cut = None
    if tail_from is not None and tail_from % L:
        starts, cut = np.insert(starts, tail_from // L + 1, tail_from), tail_from // L
    at = (np.arange(0, m * nt, nt)[:, None] + starts).ravel()
    at.setflags(write=False)
    return at, cut, starts.size


def segment_extremes(y, tail_from: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Largest and least sample of each piece of each row: the first pass of the peak search.

    Parameters
    ----------
    y : ndarray, shape (m, nt)
        Rows of samples, as for :func:`bandlimited_peaks`.
    tail_from : int, optional
        As for :func:`bandlimited_peaks`.

    Returns
    -------
    tuple of ndarray, each shape (m, npiece)
        Per row: the pieces' maxima, then minima (NaN where a piece holds one). Rows are
        independent: the pieces of rows computed in parts and concatenated are the same,
        and :func:`bandlimited_peaks` takes them as ``extremes`` (one pass fewer over the
        samples where they are read while still in cache, e.g. after each part's transform).
    """
    y = np.asarray(y, float)
    m, nt = y.shape
    at, _, npiece = _pieces(m, nt, tail_from)
    flat = y.reshape(-1)
    return (np.maximum.reduceat(flat, at).reshape(m, npiece),
            np.minimum.reduceat(flat, at).reshape(m, npiece))


def _side(y, curvature, dt, sign, tail_from=None, piece=None):
    """Return the best sample of each row and the candidates of one side: best, idx, rows, cols.

    The sample nearest the true extreme lies within delta = curvature dt^2 / 8
    of it (|y''| <= curvature): every interior local extreme of the samples
    within delta of the best is a candidate (:func:`_segment_candidates`). One pass
    takes the extreme of each of a row's equal segments (:func:`_segments`);
    the best's (first) segment is copied and searched: ``idx`` is the first
    best sample (np.argmax's), and a row whose other segments, and its best
    segment outside idx - 1 .. idx + 1, stay short of the threshold, with both
    neighbours strictly short of the best, has the best alone (most rows).
    The others are searched in their segments that reach the threshold
    (:func:`_segment_candidates`, at most ``MAX_CANDIDATES`` per row, in no
    particular order). With ``tail_from`` (a sample), a fifth result: each
    row's extreme from that sample on, from the same pass (the segment that
    holds it read in two pieces). ``piece``: that side's half of
    :func:`segment_extremes` for the same ``tail_from``, if computed already.
    """
    m, nt = y.shape
    P = _segments(nt)
    L = nt // P
    rows_all = np.arange(m)
    red = np.maximum if sign > 0 else np.minimum
    arg = np.argmax if sign > 0 else np.argmin
    at, cut, npiece = _pieces(m, nt, tail_from)
    if piece is None:
        piece = red.reduceat(y.reshape(-1), at).reshape(m, npiece)
    if cut is None:
        seg = piece
        tail = None if tail_from is None else red.reduce(seg[:, tail_from // L:], axis=1)
    else:  # the segment of tail_from in two pieces: its extreme the extreme of both
        seg = np.delete(piece, cut + 1, axis=1)
        seg[:, cut] = red(piece[:, cut], piece[:, cut + 1])
        tail = red.reduce(piece[:, cut + 1:], axis=1)
    sb = arg(seg, axis=1) if P > 1 else np.zeros(m, int)
    ys = y.reshape(m, P, L)[rows_all, sb]  # (m, L): the first best segment of each row
    k = arg(ys, axis=1)  # the first best sample in it (NaN: the first NaN, as np.argmax)
    idx = sb * L + k
    best = ys[rows_all, k]
    thr = best - sign * (0.125 * curvature * dt * dt)
    # a constant row (zero curvature) needs no refinement: no sample reaches its threshold
    thr = np.where(curvature > 0, thr, sign * np.inf)
    s_thr, s_best = sign * thr, sign * best
    reach = s_best >= s_thr  # else no sample reaches it (a constant row, NaN)
    # the segments that hold a sample at or beyond thr (NaN: none)
    hit = sign * seg >= s_thr[:, None] if P > 1 else reach[:, None]
    # beyond idx - 1 .. idx + 1: the other segments (a neighbour of idx in the next segment
    # counts: such a row is searched), then the best segment outside them (idx within 2
    # samples of the segment's ends: searched)
    inner = (k >= 2) & (k <= L - 3)
    if P > 1:
        inner &= np.count_nonzero(hit, axis=1) == 1
    if L >= 5:
        lo = np.where(inner, k - 1, 1)
        base = rows_all * L
        part = red.reduceat(ys.reshape(-1), np.stack([base, base + lo, base + lo + 3],
                                                      axis=1).ravel()).reshape(m, 3)
        near = ys[rows_all[:, None], lo[:, None] + np.array([0, 2])]
        alone = (inner & reach & (sign * red(part[:, 0], part[:, 2]) < s_thr)
                 & (sign * near[:, 0] < s_best) & (sign * near[:, 1] < s_best))
    else:
        alone = np.zeros(m, bool)
    rows = np.flatnonzero(alone)
    cols = idx[rows]
    rest = np.flatnonzero(~alone & reach)
    if rest.size:
        r, c = _segment_candidates(y, rest, hit[rest], L, thr[rest], sign)
        rows, cols = np.concatenate([rows, r]), np.concatenate([cols, c])
    if tail_from is not None:
        return best, idx, rows, cols, tail
    return best, idx, rows, cols


def _segment_candidates(y, rows, hit, L, thr, sign):
    """Interior local extremes of ``rows`` (ascending) at or beyond ``thr``: rows, columns.

    Rows ascending, columns ascending within a row. Only the segments of L samples that
    reach a row's threshold (``hit``, one row of segments per row) can hold one: each is
    read with one neighbour either side. A row of more than ``MAX_CANDIDATES`` keeps those
    of the best samples (ties: any of them), by one ``argpartition`` of the whole row's
    samples at candidates (-inf elsewhere).
    """
    nt = y.shape[1]
    pr, ps = np.nonzero(hit)  # the rows' segments: rows ascending, then segments
    c0 = ps * L
    cols = np.clip(c0[:, None] + np.arange(-1, L + 1), 0, nt - 1)  # (npair, L + 2)
    w = y.reshape(-1).take(cols + (rows[pr] * nt)[:, None])
    t = thr[pr, None]
    v = w[:, 1:-1]
    if sign > 0:
        ok = v >= np.maximum(np.maximum(w[:, :-2], w[:, 2:]), t)
    else:
        ok = v <= np.minimum(np.minimum(w[:, :-2], w[:, 2:]), t)
    ok[:, 0] &= c0 > 0  # a row's first and last samples are not interior
    ok[:, -1] &= c0 + L < nt
    n = np.bincount(pr, np.count_nonzero(ok, axis=1), minlength=rows.size)
    few = n[pr] <= MAX_CANDIDATES
    p, c = np.divmod(np.flatnonzero(ok[few]), L)
    r, c = rows[pr[few][p]], c0[few][p] + c
    many = np.flatnonzero(n > MAX_CANDIDATES)
    if many.size:  # the best ones; a segment short of thr holds no candidate: -inf there
        s = np.full((many.size, nt), -np.inf)
        pm = np.flatnonzero(~few)
        s[np.searchsorted(many, pr[pm])[:, None], c0[pm, None] + np.arange(L)] = np.where(
            ok[pm], sign * v[pm], -np.inf)
        s = np.ascontiguousarray(s[:, 1:-1])
        top = np.argpartition(-s, MAX_CANDIDATES - 1, axis=1)[:, :MAX_CANDIDATES]
        r = np.concatenate([r, np.repeat(rows[many], MAX_CANDIDATES)])
        c = np.concatenate([c, top.ravel() + 1])
    return r, c


def _choose(best, idx, rows, val, x, sign):
    """Each row's best refined candidate where it beats the best sample: values, positions."""
    best, pos = best.copy(), idx.astype(float)
    if rows.size:
        # a row's one candidate is its best; the rows of several are sorted (most rows have one)
        one = np.bincount(rows, minlength=best.size)[rows] == 1
        r1 = rows[one]
        better = sign * val[one] > sign * best[r1]
        best[r1[better]], pos[r1[better]] = val[one][better], x[one][better]
        several = np.flatnonzero(~one)
        if several.size:
            rows, val, x = rows[several], val[several], x[several]
            order = np.lexsort((sign * val, rows))  # rows ascending, best last within a row
            rows, val, x = rows[order], val[order], x[order]
            last = np.flatnonzero(np.r_[rows[1:] != rows[:-1], True])
            better = sign * val[last] > sign * best[rows[last]]
            rr = rows[last][better]
            best[rr], pos[rr] = val[last][better], x[last][better]
    return best, pos


def bandlimited_peaks(y, t0: float, dt: float, curvature=None, oversample: int = 2,
                      tail_from: int | None = None, extremes=None) -> Peaks:
    """Maxima and minima of periodic band-limited signals, refined between samples.

    Every interior local extreme of the samples that may hold the signal's
    extreme is refined on the band-limited interpolant (the kernel of
    :func:`bandlimited_values`, tabulated: a pass at 1/8 of a sample, then
    parabolas through points 1/64 and 1/2048 apart): the refined values
    are those of the continuous signal to about 1e-11 of its largest sample,
    the times to a small fraction of a sample. Extremes at the first or last
    sample are taken as sampled.

    Parameters
    ----------
    y : ndarray, shape (m, nt)
        One period of samples along the last axis, at t0 + i dt.
    t0, dt : float
        Time of the first sample and the sample step, s.
    curvature : ndarray, shape (m,), optional
        Upper bounds of |d^2y/dt^2| (for a Fourier series with coefficients
        c_k at w_k: sum |c_k| w_k^2 over the series' normalisation); samples
        within curvature dt^2 / 8 of a row's best are candidates. Default:
        from the samples' own spectrum.
    oversample : int
        Sampling rate over the signals' Nyquist rate (>= 2).
    tail_from : int, optional
        A sample index: the largest and least samples from it on are returned too
        (``tail_max``, ``tail_min``), from the same pass over the samples.
    extremes : tuple of ndarray, optional
        :func:`segment_extremes` of ``y`` with the same ``tail_from``, if computed
        already (then the first pass is not made again).

    Returns
    -------
    Peaks
        Arrays of shape (m,); times in s.
    """
    y = np.asarray(y, float)
    m, nt = y.shape
    if curvature is None:
        c = np.fft.rfft(y, axis=1)
        k = np.arange(c.shape[1])
        curvature = (2.0 / nt) * (np.abs(c) @ (2 * np.pi * k / (nt * dt)) ** 2)
    curvature = np.asarray(curvature, float)
    ext = (None, None) if extremes is None else extremes
    bmax, imax, rmax, cmax, *tmax = _side(y, curvature, dt, 1, tail_from, ext[0])
    bmin, imin, rmin, cmin, *tmin = _side(y, curvature, dt, -1, tail_from, ext[1])
    # the candidates of both sides refined together
    n = rmax.size
    rows = np.concatenate([rmax, rmin])
    val, x = _refine_bandlimited(y, rows, np.concatenate([cmax, cmin]), oversample,
                                 np.repeat([1.0, -1.0], [n, rmin.size]),
                                 group=rows + m * (np.arange(rows.size) >= n),
                                 slack=curvature[rows] * (dt * dt * COARSE_SLACK))
    vmax, xmax = _choose(bmax, imax, rmax, val[:n], x[:n], 1)
    vmin, xmin = _choose(bmin, imin, rmin, val[n:], x[n:], -1)
    return Peaks(peak_max=vmax, peak_min=vmin, t_peak_max=t0 + xmax * dt,
                 t_peak_min=t0 + xmin * dt, tail_max=tmax[0] if tmax else None,
                 tail_min=tmin[0] if tmin else None)


@dataclass(frozen=True)
class Turbulence:
    """Continuous-gust statistics per output.

    Attributes
    ----------
    rms : ndarray, shape (ny,)
        Output units.
    a_bar : ndarray, shape (ny,)
        rms per unit gust rms velocity, output units per m/s.
    n0 : ndarray, shape (ny,)
        Characteristic frequency (positive zero crossings per second), Hz.
    sigma_w : float
        rms of the input gust velocity on the grid, m/s.
    covariance : ndarray, shape (ny, ny), or None
        Output covariance, products of output units (diag = rms^2).
    """

    rms: np.ndarray
    a_bar: np.ndarray
    n0: np.ndarray
    sigma_w: float
    covariance: np.ndarray | None = None


def _trapz(y, x):
    return np.trapezoid(y, x, axis=0)


def _trapezoid_weights(w) -> np.ndarray:
    """Weights of the trapezoidal rule on the grid w (nf,): sum_k tw_k f_k = trapezoid of f."""
    tw = np.zeros(w.size)
    if w.size > 1:
        dw = np.diff(w)
        tw[:-1] += 0.5 * dw
        tw[1:] += 0.5 * dw
    return tw


def _abs2(H) -> np.ndarray:
    """|H|^2 of a real or complex array: re^2 + im^2, no square root."""
    if np.iscomplexobj(H):
        return H.real * H.real + H.imag * H.imag
    return H * H


def _exact_f2_linear(f, s):
    """Int f^2 s(f) df with s piecewise linear between samples; s shape (nf, ny)."""
    f1, f2 = f[:-1, None], f[1:, None]
    s1, s2 = s[:-1], s[1:]
    h = f2 - f1
    # integral over [f1,f2] of f^2 (s1 + (s2-s1)(f-f1)/h)
    i_f2 = (f2**3 - f1**3) / 3.0
    i_f3 = (f2**4 - f1**4) / 4.0 - f1 * i_f2
    return np.sum(s1 * i_f2 + (s2 - s1) / h * i_f3, axis=0)


def turbulence_stats(omega, H, psd, sigma_w: float | None = None,
                     rule: str = "trapezoid") -> Turbulence:
    """rms, A-bar and N0 of outputs with frequency response H under gust PSD.

    Parameters
    ----------
    omega : ndarray, shape (nf,)
        Integration grid, rad/s, increasing, >= 0.
    H : ndarray, shape (nf, ny), complex
        Output per unit gust velocity (output units per m/s).
    psd : ndarray, shape (nf,)
        One-sided gust PSD on the grid, (m/s)^2 per rad/s.
    sigma_w : float, optional
        Gust rms for A-bar; default: computed from the PSD on the same grid
        and rule, so that A-bar is consistent with rms.
    rule : {"trapezoid", "nastran"}

    Returns
    -------
    Turbulence
    """
    w = np.asarray(omega, float)
    H = np.asarray(H)
    if H.ndim == 1:
        H = H[:, None]
    phi = np.asarray(psd, float)
    if rule == "trapezoid":
        # the trapezoid as weights: both moments from one product of |H|^2 with two
        # weight columns, no (nf, ny) temporaries per moment
        d = _trapezoid_weights(w) * phi
        m0, m2 = (_abs2(H).T @ np.stack([d, d * w**2], axis=1)).T
        s_in = float(np.sum(d))
    elif rule == "nastran":
        resp = _abs2(H) * phi[:, None]
        f = w / (2 * np.pi)
        # per-Hz PSDs: Phi_f = 2 pi Phi_w
        m0 = _trapz(resp * 2 * np.pi, f)
        m2 = _exact_f2_linear(f, resp * 2 * np.pi) * (2 * np.pi) ** 2
        s_in = _trapz(phi * 2 * np.pi, f)
    else:
        raise ValueError(f"psd_rule must be one of {PSD_RULES}, got {rule!r}")
    rms = np.sqrt(m0)
    sig = np.sqrt(s_in) if sigma_w is None else float(sigma_w)
    with np.errstate(divide="ignore", invalid="ignore"):
        n0 = np.where(m0 > 0, np.sqrt(m2 / m0) / (2 * np.pi), np.nan)
    return Turbulence(rms=rms, a_bar=rms / sig if sig > 0 else np.full_like(rms, np.nan),
                      n0=n0, sigma_w=sig)


def output_covariance(omega, H, psd) -> np.ndarray:
    """Covariance of outputs under a gust PSD, trapezoidal rule in omega.

    cov_ij = int_0^inf Re(H_i(w) conj(H_j(w))) Phi(w) dw, so that cov_ii is
    the square of the output rms.

    Parameters
    ----------
    omega : ndarray, shape (nf,)
        rad/s, increasing.
    H : ndarray, shape (nf, m), complex
        Outputs per unit gust velocity (output units per m/s).
    psd : ndarray, shape (nf,)
        One-sided gust PSD, (m/s)^2 per rad/s.

    Returns
    -------
    ndarray, shape (m, m)
        Symmetric, in products of output units.
    """
    H = np.asarray(H)
    w = np.asarray(omega, float)
    # the trapezoid as weights, so that the sum over frequencies is one real product
    # Re(H^T D conj(H)) = Hr^T D Hr + Hi^T D Hi instead of an (nf, m, m) stack
    d = _trapezoid_weights(w) * np.asarray(psd, float)
    Hr = np.ascontiguousarray(H.real) if np.iscomplexobj(H) else np.asarray(H, float)
    cov = (Hr.T * d) @ Hr
    if np.iscomplexobj(H):
        Hi = np.ascontiguousarray(H.imag)
        cov += (Hi.T * d) @ Hi
    return 0.5 * (cov + cov.T)  # exactly symmetric
