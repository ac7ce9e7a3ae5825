"""Correlated loads (discrete at the peak instants, continuous from the covariance), hulls and
ellipses, against closed forms and the peak search itself."""

import numpy as np
import pytest

from gustloads.correlated import (
    continuous_correlated,
    convex_hull,
    correlated_at_peaks,
    ellipse,
    flip_direction,
    hull_contains,
    pairs,
    sample_at,
)
from gustloads.stats import peaks

SAME_ARITHMETIC_RTOL = 1e-12
"""The peak refinement and sample_at evaluate one parabola in two algebraic forms."""
PARABOLA_TOL = 1e-4
"""Parabolic interpolation of a sinusoid at 100 samples a period: error ~ (w dt)^3 / 16."""
ELLIPSE_TOL = 1e-6
"""Ellipse tangent points from 200001 samples of the parameter."""


def _sinusoids(phases, n_per_period=100, periods=3.3):
    w = 2 * np.pi
    t = np.arange(int(n_per_period * periods)) / n_per_period
    return t, np.cos(w * t[:, None] - np.asarray(phases)[None, :]), w


def test_sample_at_peak_times_gives_the_refined_peaks():
    rng = np.random.default_rng(16)
    t = np.linspace(-0.5, 2.0, 801)
    # smooth random multi-output signal with extremes in the interior
    y = sum(rng.normal(size=5)[None, :] * np.sin(f * t[:, None] + rng.uniform(0, 6, 5)[None, :])
            for f in (2.0, 5.3, 11.7))
    p = peaks(t, y)
    at_max, at_min = correlated_at_peaks(t, y, p.t_peak_max, p.t_peak_min)
    np.testing.assert_allclose(np.diag(at_max), p.peak_max, rtol=SAME_ARITHMETIC_RTOL)
    np.testing.assert_allclose(np.diag(at_min), p.peak_min, rtol=SAME_ARITHMETIC_RTOL)
    # the peak is the largest value of its own column at any instant of the others' peaks
    assert np.all(np.diag(at_max)[None, :] >= at_max - 1e-12)
    assert np.all(np.diag(at_min)[None, :] <= at_min + 1e-12)


def test_sinusoids_correlated_values_are_cos_of_phase_difference():
    phases = np.array([0.3, 1.1, 2.5, -0.7])
    t, y, w = _sinusoids(phases)
    p = peaks(t, y)
    at_max, at_min = correlated_at_peaks(t, y, p.t_peak_max, p.t_peak_min)
    exact = np.cos(phases[:, None] - phases[None, :])  # output k at output j's crest
    np.testing.assert_allclose(at_max, exact, atol=PARABOLA_TOL)
    np.testing.assert_allclose(at_min, -exact, atol=PARABOLA_TOL)


def test_sample_at_is_exact_on_samples_and_for_parabolas():
    t = np.linspace(0.0, 1.0, 11)
    y = np.column_stack([3 * t**2 - t + 2, -t**2])
    ts = np.array([0.0, 0.23, 0.5, 0.77, 1.0, np.nan])
    got = sample_at(t, y, ts)
    np.testing.assert_allclose(got[:5, 0], 3 * ts[:5] ** 2 - ts[:5] + 2, rtol=1e-13)
    np.testing.assert_allclose(got[1:4, 1], -ts[1:4] ** 2, rtol=1e-13)
    assert np.all(np.isnan(got[5]))
    with pytest.raises(ValueError, match="samples"):
        sample_at(t[:1], y[:1], ts)


def test_down_gust_is_the_flipped_up_gust():
    phases = np.array([0.2, 1.9, -2.2])
    t, y, _ = _sinusoids(phases)
    up = peaks(t, y)
    dn = peaks(t, -y)
    mx_up, mn_up = correlated_at_peaks(t, y, up.t_peak_max, up.t_peak_min)
    mx_dn, mn_dn = correlated_at_peaks(t, -y, dn.t_peak_max, dn.t_peak_min)
    fmx, fmn = flip_direction(mx_up, mn_up)
    np.testing.assert_allclose(fmx, mx_dn, rtol=SAME_ARITHMETIC_RTOL)
    np.testing.assert_allclose(fmn, mn_dn, rtol=SAME_ARITHMETIC_RTOL)


def test_continuous_correlated_is_the_gaussian_conditional_mean():
    # y = L z with z standard normal: E[y_k | y_j = sigma_j] = cov_kj / sigma_j, estimated by
    # seeded Monte Carlo regression (slope of y_k on y_j times sigma_j)
    rng = np.random.default_rng(7)
    L = np.array([[2.0, 0.0, 0.0], [1.2, 0.5, 0.0], [-0.4, 0.9, 0.3]])
    cov = L @ L.T
    at_max, at_min = continuous_correlated(cov)
    z = rng.standard_normal((3, 400_000))
    yy = L @ z
    for j in range(3):
        sj = np.sqrt(cov[j, j])
        slope = (yy @ yy[j]) / (yy[j] @ yy[j])
        np.testing.assert_allclose(at_max[j], slope * sj, atol=0.01 * sj)
    np.testing.assert_allclose(np.diag(at_max), np.sqrt(np.diag(cov)), rtol=1e-15)
    np.testing.assert_array_equal(at_min, -at_max)
    bad = cov.copy()
    bad[1, :] = bad[:, 1] = 0.0
    mx, _ = continuous_correlated(bad)
    assert np.all(np.isnan(mx[1])) and np.all(np.isfinite(mx[0]))


def test_ellipse_is_tangent_at_the_correlated_values():
    cov = np.array([[4.0, -1.5], [-1.5, 2.0]])
    inv = np.linalg.inv(cov)
    at_max, _ = continuous_correlated(cov)
    e = ellipse(cov, n_sigma=2.0, n=20001)
    np.testing.assert_allclose(np.einsum("ni,ij,nj->n", e, inv, e), 4.0, rtol=1e-12)
    for i in range(2):
        # the extreme of coordinate i is n sigma_i ...
        assert e[:, i].max() == pytest.approx(2.0 * np.sqrt(cov[i, i]), rel=ELLIPSE_TOL)
        # ... reached at the correlated point: on the ellipse, with its normal along axis i
        x = 2.0 * at_max[i]
        assert x @ inv @ x == pytest.approx(4.0, rel=1e-12)
        normal = inv @ x
        assert abs(normal[1 - i]) < 1e-12 * abs(normal[i])


def test_hull_contains_every_point_and_matches_qhull():
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(3)
    pts = rng.normal(size=(5000, 2)) * [3e5, 4e4] + [6.8e4, 1.8e4]
    pts[::97] = np.nan
    h = convex_hull(pts)
    assert hull_contains(h, pts[np.isfinite(pts[:, 0])]).all()
    ref = ConvexHull(pts[np.isfinite(pts[:, 0])])
    assert len(h) == len(ref.vertices)
    np.testing.assert_allclose(np.sort(h, axis=0),
                               np.sort(ref.points[ref.vertices], axis=0), rtol=0)
    # counter-clockwise: positive shoelace area equal to qhull's volume
    area = 0.5 * np.sum(h[:, 0] * np.roll(h[:, 1], -1) - np.roll(h[:, 0], -1) * h[:, 1])
    assert area == pytest.approx(ref.volume, rel=1e-12)
    outside = h.mean(axis=0) + 1.01 * (h - h.mean(axis=0))
    assert not hull_contains(h, outside).any()


def test_hull_degenerate_sets():
    assert convex_hull(np.empty((0, 2))).shape == (0, 2)
    one = convex_hull([[1.0, 2.0], [1.0, 2.0]])
    assert one.shape == (1, 2) and hull_contains(one, [[1.0, 2.0]]).all()
    line = np.column_stack([np.linspace(0, 1, 7), 2 * np.linspace(0, 1, 7)])
    seg = convex_hull(line)
    assert len(seg) == 2
    assert hull_contains(seg, line).all()
    assert not hull_contains(seg, [[0.5, 1.1], [1.1, 2.2], [np.nan, 0.0]]).any()


def test_pairs_of_many_cases_lie_in_their_hull():
    rng = np.random.default_rng(11)
    mx = rng.normal(size=(300, 4, 4))
    mn = rng.normal(size=(300, 4, 4))
    pts = pairs(mx, mn, 1, 3)
    assert pts.shape == (300, 8, 2)
    np.testing.assert_array_equal(pts[5, 2], [mx[5, 2, 1], mx[5, 2, 3]])
    np.testing.assert_array_equal(pts[5, 4 + 1], [mn[5, 1, 1], mn[5, 1, 3]])
    h = convex_hull(pts.reshape(-1, 2))
    assert hull_contains(h, pts.reshape(-1, 2)).all()
    assert pairs(mx, mn, 0, 1, rows=[0]).shape == (300, 2, 2)
