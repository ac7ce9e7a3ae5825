"""Gust transforms and spectra against exact integrals; response statistics."""

import numpy as np
import pytest
from scipy import integrate, linalg

from gustloads.gusts import (
    dryden_filter,
    dryden_psd,
    one_minus_cosine,
    one_minus_cosine_transform,
    von_karman_psd,
)
from gustloads.stats import bandlimited_peaks, bandlimited_values, peaks, turbulence_stats

TRANSFORM_TOL = 1e-9
SPECTRUM_INTEGRAL_TOL = 1e-6
RMS_TOL = 1e-3
BANDLIMITED_TOL = 1e-10
"""Interpolated and refined values against the exact Fourier series, over its largest |value|
(measured here: 8e-13 interpolated at 2x oversampling, 6e-12 for the refined peaks)."""
PEAK_TIME_TOL = 1e-6
"""Refined peak time against the exact one, in samples."""


def test_one_minus_cosine_transform_matches_quadrature():
    H, U, V = 25.0, 3.0, 120.0
    tau = 2 * H / V
    for w in (0.0, 3.0, 2 * np.pi / tau, 40.0):
        re = integrate.quad(lambda t, w=w: one_minus_cosine(t, H, U, V) * np.cos(w * t), 0, tau,
                            epsabs=1e-13, limit=200)[0]
        im = integrate.quad(lambda t, w=w: -one_minus_cosine(t, H, U, V) * np.sin(w * t), 0, tau,
                            epsabs=1e-13, limit=200)[0]
        got = one_minus_cosine_transform(np.array([w]), H, U, V)[0]
        assert abs(got - (re + 1j * im)) < TRANSFORM_TOL
    # area of the gust = U tau / 2
    assert one_minus_cosine_transform(np.array([0.0]), H, U, V)[0] == pytest.approx(U * tau / 2)


def test_one_minus_cosine_transform_at_its_removable_singularities():
    # the single-term form against the three box transforms it replaces, at u = w tau/2 pi
    # near 0 and +-1 (where the box form is the well-conditioned one) and far from them
    H, U, V = 25.0, 3.0, 120.0
    tau = 2 * H / V

    def box(nu):
        return tau * np.exp(-0.5j * nu * tau) * np.sinc(nu * tau / (2 * np.pi))

    Om = 2 * np.pi / tau
    for u in (0.0, 1e-9, 0.3, 0.5, 1 - 1e-9, 1.0, 1 + 1e-7, 2.0, 7.25, -1.0):
        w = u * Om
        ref = 0.5 * U * (box(w) - 0.5 * box(w - Om) - 0.5 * box(w + Om))
        got = one_minus_cosine_transform(np.array([w]), H, U, V)[0]
        assert abs(got - ref) < TRANSFORM_TOL * U * tau, u
    # broadcast over gusts: (nf, 1) frequencies against (ng,) gradients and amplitudes
    w = np.linspace(0.0, 50.0, 7)[:, None]
    Hs, Us = np.array([5.0, 25.0, 80.0]), np.array([1.0, -2.0, 3.0])
    got = one_minus_cosine_transform(w, Hs, Us, V)
    for j in range(3):
        np.testing.assert_array_equal(got[:, j], one_minus_cosine_transform(w[:, 0], Hs[j], Us[j],
                                                                            V))


def _series(rng, m, nf):
    """Random Fourier series, coefficients (m, nf) decaying with k, and an exact evaluator."""
    c = (rng.normal(size=(m, nf)) + 1j * rng.normal(size=(m, nf))) / (1 + np.arange(nf) / 20)

    def exact(rows, x, nt):  # x in samples of nt per period; y = (2 Re sum c_k z^k - Re c_0)/nt
        z = np.exp(2j * np.pi * np.outer(x, np.arange(nf)) / nt)
        return (2 * np.sum(z * c[rows], axis=1).real - c[rows, 0].real) / nt

    return c, exact


def test_bandlimited_values_interpolate_the_exact_series():
    from scipy import fft

    rng = np.random.default_rng(3)
    nf = 300
    for over in (2, 8):
        nt = 2 * nf * over
        c, exact = _series(rng, 5, nf)
        y = fft.irfft(c, n=nt, axis=1)
        rows = rng.integers(0, 5, 200)
        x = rng.uniform(-3.0, nt + 3.0, 200)  # any position: periodic
        err = np.abs(bandlimited_values(y, rows, x, oversample=over) - exact(rows, x, nt))
        assert err.max() < BANDLIMITED_TOL * np.abs(y).max(), over
        # at the samples themselves the interpolant is the sample
        xs = np.arange(10, 20).astype(float)
        np.testing.assert_allclose(bandlimited_values(y, np.zeros(10, int), xs, over), y[0, 10:20],
                                   rtol=0, atol=1e-13 * np.abs(y).max())


NEAR_SAMPLE_TOL = 1e-13
"""Interpolated values a few 1e-6 of a sample from a sample, against the exact series, over
its largest |value| (the kernel's own formula lost 3e-8 there to sin(pi x) near pi;
measured: 2e-14)."""


def test_bandlimited_values_keep_their_precision_next_to_a_sample():
    from scipy import fft

    from gustloads.stats import values_at_times

    rng = np.random.default_rng(4)
    nf, over = 300, 2
    nt = 2 * nf * over
    c, exact = _series(rng, 3, nf)
    y = fft.irfft(c, n=nt, axis=1)
    n = rng.integers(20, nt - 20, 40)
    x = np.concatenate([n - 3.9e-6, n + 3.9e-6, n - 1e-9]).astype(float)
    rows = np.repeat(np.arange(3), x.size)
    want = exact(rows, np.tile(x, 3), nt)
    got = bandlimited_values(y, rows, np.tile(x, 3), over)
    assert np.max(np.abs(got - want)) < NEAR_SAMPLE_TOL * np.abs(y).max()
    # values_at_times reads the same interpolant: every signal at each instant
    t0, dt = -0.5, 1e-2
    v = values_at_times(y[None], t0, dt, (t0 + x * dt)[None], over)[0]  # (q, 3)
    np.testing.assert_allclose(v.T.ravel(), got, rtol=0, atol=NEAR_SAMPLE_TOL * np.abs(y).max())


WINDOWS_TOL = 1e-14
"""values_at_times (taps gathered as windows of a view, or by index where a window wraps)
against bandlimited_values of each signal (the same weights and taps, summed in another
order), over the largest |sample|."""


def test_values_at_times_read_the_interpolant_of_every_signal_also_where_windows_wrap():
    from scipy import fft

    from gustloads.stats import KERNEL_HALF_WIDTH, values_at_times

    rng = np.random.default_rng(12)
    nf, over, nb, m = 120, 2, 3, 4
    nt = 2 * nf * over
    y = fft.irfft(rng.normal(size=(nb * m, nf)) + 1j * rng.normal(size=(nb * m, nf)), n=nt,
                  axis=1)
    Y = y.reshape(nb, m, nt)
    K = KERNEL_HALF_WIDTH
    # instants within a kernel half-width of either end (the window wraps), inside, on a
    # sample, beyond the period, and NaN
    x = np.array([0.3, K - 0.5, K + 0.25, 100.7, nt - K - 0.2, nt - 0.4, 57.0, nt + 3.3,
                  -2.6, np.nan])
    t0, dt = -0.2, 5e-3
    times = np.tile(t0 + x * dt, (nb, 1))
    times[1] = times[1][::-1]  # another order per set
    got = values_at_times(Y, t0, dt, times, over)  # (nb, q, m)
    for b in range(nb):
        xb = (times[b] - t0) / dt
        ok = np.isfinite(xb)
        assert np.all(np.isnan(got[b, ~ok]))
        for k in range(m):
            want = bandlimited_values(y, np.full(ok.sum(), b * m + k), xb[ok], over)
            np.testing.assert_allclose(got[b, ok, k], want, rtol=0,
                                       atol=WINDOWS_TOL * np.abs(y).max())


def test_bandlimited_peaks_are_the_extremes_of_the_exact_series():
    from scipy import fft, optimize

    rng = np.random.default_rng(5)
    nf, m = 200, 6
    nt = 4 * nf
    c, exact = _series(rng, m, nf)
    y = fft.irfft(c, n=nt, axis=1)
    t0, dt = -0.3, 1e-3
    p = bandlimited_peaks(y, t0, dt)
    for r in range(m):
        for sign, val, tp in ((1, p.peak_max[r], p.t_peak_max[r]),
                              (-1, p.peak_min[r], p.t_peak_min[r])):
            # the exact extreme: dense exact values, then a bounded search around the best
            xs = np.linspace(0.0, nt, 16 * nt, endpoint=False)
            ys = sign * exact(np.full(xs.size, r), xs, nt)
            i = int(np.argmax(ys))
            res = optimize.minimize_scalar(lambda x, sign=sign, r=r: -sign * exact(
                                               np.array([r]), np.array([x]), nt)[0],
                                           bounds=(xs[i] - 0.1, xs[i] + 0.1), method="bounded",
                                           options={"xatol": 1e-10})
            scale = np.abs(y[r]).max()
            assert abs(val - sign * -res.fun) < BANDLIMITED_TOL * scale, (r, sign)
            assert abs((tp - t0) / dt - res.x) < PEAK_TIME_TOL * nt, (r, sign)
    # a row of zeros and a constant row: no refinement, the sampled value
    z = np.zeros((2, 64))
    z[1] = 2.5
    q = bandlimited_peaks(z, 0.0, 1.0)
    np.testing.assert_array_equal(q.peak_max, [0.0, 2.5])
    np.testing.assert_array_equal(q.peak_min, [0.0, 2.5])


PEAK_ON_INTERPOLANT_TOL = 1e-11
"""A refined peak against the interpolant read at its own time, over the row's largest
|sample| (the last parabola's vertex error; measured 1.9e-12 on these band-edge series)."""


def test_refined_peaks_are_values_of_the_interpolant_at_their_times():
    # correlated loads are read on the interpolant at the peak times (issue 16): the peak
    # itself must be that reading, also for content up to the band edge
    from scipy import fft

    rng = np.random.default_rng(11)
    nf, m, over = 240, 8, 2
    nt = 2 * nf * over
    c = rng.normal(size=(m, nf)) + 1j * rng.normal(size=(m, nf))  # flat up to the band edge
    y = fft.irfft(c, n=nt, axis=1)
    t0, dt = 0.25, 2e-3
    p = bandlimited_peaks(y, t0, dt, oversample=over)
    rows = np.arange(m)
    scale = np.abs(y).max(axis=1)
    for sign, val, tp in ((1, p.peak_max, p.t_peak_max), (-1, p.peak_min, p.t_peak_min)):
        read = bandlimited_values(y, rows, (tp - t0) / dt, over)
        assert np.max(np.abs(read - val) / scale) < PEAK_ON_INTERPOLANT_TOL
        # and no other instant of the interpolant goes beyond it
        xs = np.linspace(0.0, nt, 8 * nt, endpoint=False)
        dense = bandlimited_values(y, np.repeat(rows, xs.size), np.tile(xs, m), over)
        dense = dense.reshape(m, xs.size)
        ext = sign * (sign * dense).max(axis=1)
        assert np.all(sign * (val - ext) >= -PEAK_ON_INTERPOLANT_TOL * scale)


def test_bandlimited_peaks_curvature_bound_from_the_samples_or_given():
    from scipy import fft

    rng = np.random.default_rng(8)
    c, _ = _series(rng, 4, 150)
    nt = 600
    y = fft.irfft(c, n=nt, axis=1)
    w = 2 * np.pi * np.arange(150) / nt
    bound = (2.0 / nt) * (np.abs(c) @ w**2)
    a = bandlimited_peaks(y, 0.0, 1.0)
    b = bandlimited_peaks(y, 0.0, 1.0, curvature=bound)
    np.testing.assert_allclose(a.peak_max, b.peak_max, rtol=1e-12)
    np.testing.assert_allclose(a.t_peak_min, b.t_peak_min, rtol=1e-12)


@pytest.mark.parametrize("psd", [von_karman_psd, dryden_psd])
def test_spectra_integrate_to_sigma_squared(psd):
    sigma, Lg, V = 2.5, 762.0, 150.0
    val = integrate.quad(lambda w: psd(w, sigma, Lg, V), 0, np.inf, limit=500,
                         epsrel=1e-10)[0]
    assert val == pytest.approx(sigma**2, rel=SPECTRUM_INTEGRAL_TOL)


def test_dryden_filter_is_exact():
    sigma, Lg, V = 1.7, 300.0, 90.0
    A, B, C = dryden_filter(sigma, Lg, V)
    w = np.geomspace(1e-3, 1e2, 50)
    G = np.array([(C @ np.linalg.solve(1j * wi * np.eye(2) - A, B))[0, 0] for wi in w])
    np.testing.assert_allclose(np.abs(G) ** 2 / np.pi, dryden_psd(w, sigma, Lg, V), rtol=1e-12)
    X = linalg.solve_continuous_lyapunov(A, -B @ B.T)
    assert (C @ X @ C.T)[0, 0] == pytest.approx(sigma**2, rel=1e-12)


def test_sdof_rms_under_flat_psd_equals_closed_form():
    # m x'' + c x' + k x = f: sigma_x^2 = S0 pi / (2 c k) for a one-sided PSD S0 per rad/s
    m, c, k, S0 = 2.0, 0.8, 50.0, 0.3
    w = np.concatenate([[0.0], np.geomspace(1e-3, 1e4, 20000)])
    H = 1.0 / (-m * w**2 + 1j * c * w + k)
    s = turbulence_stats(w, H[:, None], np.full_like(w, S0))
    exact = np.sqrt(S0 * np.pi / (2 * c * k))
    assert s.rms[0] == pytest.approx(exact, rel=RMS_TOL)
    # N0 of the SDOF under white noise is its natural frequency
    assert s.n0[0] == pytest.approx(np.sqrt(k / m) / (2 * np.pi), rel=5e-3)


def test_sdof_rms_under_dryden_equals_lyapunov():
    m, c, k = 1.0, 0.3, 40.0
    sigma, Lg, V = 1.0, 500.0, 100.0
    Ag, Bg, Cg = dryden_filter(sigma, Lg, V)
    # augmented system: gust filter then SDOF forced by w_G
    A = np.zeros((4, 4))
    A[:2, :2] = Ag
    A[2, 3] = 1.0
    A[3, 2], A[3, 3] = -k / m, -c / m
    A[3, :2] = Cg[0] / m
    B = np.vstack([Bg, np.zeros((2, 1))])
    X = linalg.solve_continuous_lyapunov(A, -B @ B.T)
    exact = np.sqrt(X[2, 2])
    w = np.concatenate([[0.0], np.geomspace(1e-4, 1e3, 20000)])
    H = 1.0 / (m * (-(w**2)) + 1j * c * w + k)
    for rule in ("trapezoid", "nastran"):
        s = turbulence_stats(w, H[:, None], dryden_psd(w, sigma, Lg, V), rule=rule)
        assert s.rms[0] == pytest.approx(exact, rel=RMS_TOL)


def test_peaks_refine_a_sampled_cosine():
    t = np.linspace(0, 1, 101)
    y = np.cos(2 * np.pi * 1.3 * (t - 0.4123))[:, None]
    p = peaks(t, y)
    assert p.peak_max[0] == pytest.approx(1.0, abs=2e-3)
    assert p.t_peak_max[0] == pytest.approx(0.4123, abs=1e-3)


def test_pruned_candidates_never_hold_the_peak():
    # the band-limited 1-cos gust's minimum is a ripple of many near-equal extremes: the
    # candidates that cannot win stop after the first pass, and the peaks are bitwise
    # those of refining every candidate
    from gustloads.gusts import one_minus_cosine_transform
    from gustloads.stats import COARSE_SLACK, _choose, _refine_bandlimited, _side

    nf, over = 300, 2
    nt = 2 * nf * over
    T, V = 4.0, 100.0
    w = 2 * np.pi * np.arange(nf) / T
    W = one_minus_cosine_transform(w[:, None], np.array([5.0, 20.0, 60.0]), 10.0, V)
    y = np.fft.irfft(W.T * (nt / T), n=nt, axis=1)  # (3, nt), one period
    dt = T / nt
    curv = (2.0 / T) * (np.abs(W).T @ w**2)
    for sign in (1.0, -1.0):
        best, idx, rows, cols = _side(y, curv, dt, sign)
        plain = _refine_bandlimited(y, rows, cols, over, sign)
        pruned = _refine_bandlimited(y, rows, cols, over, sign, group=rows,
                                     slack=curv[rows] * dt * dt * COARSE_SLACK)
        if sign < 0:
            assert np.isinf(pruned[0]).sum() > rows.size // 2  # most of the ripple
        for a, b in zip(_choose(best, idx, rows, *plain, sign),
                        _choose(best, idx, rows, *pruned, sign)):
            np.testing.assert_array_equal(a, b)


def _every_sample_candidates(y, curvature, dt, sign):
    """The candidate search's definition read off every sample: best, idx, {row: columns}."""
    from gustloads.stats import MAX_CANDIDATES

    s = sign * y
    idx = np.argmax(s, axis=1)
    best = y[np.arange(y.shape[0]), idx]
    found = {}
    for r in range(y.shape[0]):
        thr = s[r, idx[r]] - 0.125 * curvature[r] * dt * dt
        if not curvature[r] > 0 or not s[r, idx[r]] >= thr:
            continue
        c = [i for i in range(1, y.shape[1] - 1)
             if s[r, i] >= max(s[r, i - 1], s[r, i + 1], thr)]
        if len(c) > MAX_CANDIDATES:  # the best ones (the rows here have no ties)
            c = sorted(sorted(c, key=lambda i: -s[r, i])[:MAX_CANDIDATES])
        if c:
            found[r] = c
    return best, idx, found


@pytest.mark.parametrize("nt", [1920, 600, 64, 30])
def test_candidate_search_by_segments_equals_a_search_of_every_sample(nt):
    # the search reads each segment's extreme first and the best segment again: the rows
    # built here put the best at a segment's ends, a rival in another segment, a broad
    # peak across two segments, a ripple of many extremes, a constant row and a NaN
    from gustloads.stats import SEGMENTS, _segments, _side

    rng = np.random.default_rng(21)
    L = nt // _segments(nt)
    x = np.arange(nt)
    rows = [np.cos(2 * np.pi * 3 * x / nt + p) for p in rng.uniform(0, 2 * np.pi, 6)]
    for at in (L - 1, L, L + 1, 2 * L - 2, 2, nt - 3, 0, nt - 1):  # peaks at segment ends
        rows.append(np.exp(-0.5 * ((x - at) / (0.07 * nt)) ** 2)
                    + 1e-3 * rng.normal(size=nt))
    two = np.exp(-0.5 * ((x - 0.2 * nt) / 3.0) ** 2) + np.exp(-0.5 * ((x - 0.7 * nt) / 3.0) ** 2)
    rows.append(two + 1e-9 * rng.normal(size=nt))  # near-equal rivals far apart
    rows.append(1.0 - 1e-6 * ((x - nt / 2) / nt) ** 2)  # broad: many samples near the best
    rows.append(1e-4 * np.sin(2 * np.pi * 0.45 * x) + 1e-7 * rng.normal(size=nt))  # ripple
    rows.append(np.full(nt, 2.5))
    nan = rng.normal(size=nt)
    nan[nt // 3] = np.nan
    rows.append(nan)
    y = np.array(rows)
    curv = np.full(y.shape[0], 4 * np.pi**2 * 9.0 / nt**2)
    curv[-4:-1] = [1e-5, 4.0, 0.0]  # broad, ripple (every extreme a candidate), constant
    assert SEGMENTS > 1 and y.shape[1] == nt
    for sign in (1.0, -1.0):
        best, idx, r, c = _side(y, curv, 1.0, sign)
        want_best, want_idx, want = _every_sample_candidates(y, curv, 1.0, sign)
        np.testing.assert_array_equal(idx, want_idx)
        np.testing.assert_array_equal(best, want_best)  # NaN where np.argmax finds one
        got = {}
        for rr, cc in zip(r.tolist(), c.tolist()):
            got.setdefault(rr, []).append(cc)
        assert {k: sorted(v) for k, v in got.items()} == want, sign


KERNEL_WEIGHTS_TOL = 3e-14
"""The kernel's weights from their Chebyshev series against the kernel's formula in extended
precision, absolute (the weights are at most 1): the former cubic through the kernel table's
rows was within 3e-14; measured 1.6e-14 at 2x, 1.6e-15 at 8x."""


@pytest.mark.parametrize("over", [2, 8])
def test_kernel_weights_equal_the_windowed_sinc(over):
    from gustloads.stats import KERNEL_HALF_WIDTH, _kernel_weights

    K = KERNEL_HALF_WIDTH
    x = np.concatenate([np.linspace(-3.5, 7.5, 20001), [2.0, 2.0 + 1e-12, 4.5, -0.5]])
    j, w = _kernel_weights(x, over)
    np.testing.assert_array_equal(j, np.rint(x))
    d = (x.astype(np.longdouble) - j)[:, None] - np.arange(-K, K + 1).astype(np.longdouble)
    beta = np.pi * K * (1 - 1 / over)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(d == 0, 1, np.sin(np.pi * d) / (np.pi * d))
    win = np.exp(beta * (np.sqrt(1 - np.minimum((d / K) ** 2, 1)) - 1))
    want = np.where(np.abs(d) < K, s * win, 0).astype(float)
    assert np.abs(w - want).max() < KERNEL_WEIGHTS_TOL


@pytest.mark.parametrize("nt", [1920, 600, 64])
def test_bandlimited_peaks_tail_extremes_are_those_of_the_samples(nt):
    from gustloads.stats import segment_extremes

    # the tail's extremes come from the peak search's own pass (the segment holding the
    # tail's first sample read in two pieces): the same numbers as a reduction of the tail,
    # and the peaks the same as without it, for a first sample on and off a segment's edge
    rng = np.random.default_rng(5)
    c = np.zeros((9, nt // 2 + 1), complex)
    c[:, : nt // 4] = rng.normal(size=(9, nt // 4)) + 1j * rng.normal(size=(9, nt // 4))
    y = np.fft.irfft(c, n=nt, axis=1)
    y[3, nt - 2] = np.nan
    y[4] = 0.0
    plain = bandlimited_peaks(y, 0.0, 1.0)
    assert plain.tail_max is None and plain.tail_min is None
    for start in (int(0.9 * nt), nt // 2, nt - 1, 0, 1):
        p = bandlimited_peaks(y, 0.0, 1.0, tail_from=start)
        np.testing.assert_array_equal(p.tail_max, y[:, start:].max(axis=1))
        np.testing.assert_array_equal(p.tail_min, y[:, start:].min(axis=1))
        for f in ("peak_max", "peak_min", "t_peak_max", "t_peak_min"):
            np.testing.assert_array_equal(getattr(p, f), getattr(plain, f))
        # the first pass made beforehand, rows in parts (as after each part's transform)
        parts = [segment_extremes(y[a:b], start) for a, b in ((0, 2), (2, 7), (7, 9))]
        q = bandlimited_peaks(y, 0.0, 1.0, tail_from=start,
                              extremes=tuple(np.concatenate(x) for x in zip(*parts)))
        for f in ("peak_max", "peak_min", "t_peak_max", "t_peak_min", "tail_max", "tail_min"):
            np.testing.assert_array_equal(getattr(q, f), getattr(p, f))


def test_bandlimited_peaks_of_rows_shorter_than_the_kernel_without_candidates():
    # constant rows have no candidate: the refinement gets none, whatever the row length
    # (a row shorter than the kernel's 2 K + 3 taps failed in the strided gather)
    for nt in (16, 64):
        p = bandlimited_peaks(np.full((2, nt), 3.0), 0.5, 1.0, np.zeros(2))
        np.testing.assert_array_equal(p.peak_max, [3.0, 3.0])
        np.testing.assert_array_equal(p.t_peak_min, [0.5, 0.5])
