"""Correlated loads: the values of all outputs that go with each output's peak.

Discrete gusts
    For each output j, the values of every output at the instant of output
    j's peak-max and of its peak-min (:func:`correlated_at_peaks`), read from
    the same sampled transform the peaks come from and by the same local
    interpolation as their refinement (:func:`sample_at`), so that row j,
    column j is the peak itself and a kept time history gives the same values.
Continuous turbulence
    The loads that go with +-sigma_j of output j are +-cov_kj / sigma_j
    (CS-25.341(b) correlated loads), :func:`continuous_correlated`.
Potatoes
    The convex hull of all discrete correlated pairs of two outputs
    (:func:`convex_hull`, :func:`hull_contains`) and the equal-probability
    ellipses x^T C^-1 x = n^2 of the continuous cases (:func:`ellipse`).

Numerical core: numpy only.
"""

from __future__ import annotations

import numpy as np

HULL_RTOL = 1e-12
"""Relative tolerance (of the points' extent) of :func:`hull_contains` on an edge."""


def sample_at(t, y, t_star) -> np.ndarray:
    """Values of sampled histories at given instants, by the peak refinement's parabola.

    The parabola through the three samples around the sample nearest to each
    instant (as :func:`gustloads.stats.peaks` refines an extreme at sample i:
    offset d in [-0.5, 0.5] samples, y(d) = y_i + d (y_{i+1} - y_{i-1}) / 2 +
    d^2 (y_{i-1} - 2 y_i + y_{i+1}) / 2); at the first and last sample the
    sample itself. At a refined peak time it returns the refined peak value of
    that output and, for every other output, its value at the same instant.

    Parameters
    ----------
    t : ndarray, shape (nt,)
        Uniformly spaced sample times, s; nt >= 2.
    y : ndarray, shape (nt, ny)
        Sampled histories.
    t_star : ndarray, shape (m,)
        Instants, s; NaN gives a NaN row.

    Returns
    -------
    ndarray, shape (m, ny)
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    ts = np.atleast_1d(np.asarray(t_star, float))
    n = t.size
    if n < 2 or y.shape[0] != n:
        raise ValueError(f"sample_at: t has {n} samples and y {y.shape[0]}; need >= 2 of each")
    dt = t[1] - t[0]
    good = np.isfinite(ts)
    x = np.where(good, (ts - t[0]) / dt, 0.0)
    i = np.clip(np.rint(x).astype(np.int64), 0, n - 1)
    interior = (i > 0) & (i < n - 1)
    d = np.where(interior, (ts - t[i]) / dt, 0.0)[:, None] if ts.size else np.zeros((0, 1))
    y0 = y[np.clip(i - 1, 0, n - 1)]
    y1 = y[i]
    y2 = y[np.clip(i + 1, 0, n - 1)]
    out = y1 + 0.5 * d * (y2 - y0) + 0.5 * d * d * (y0 - 2.0 * y1 + y2)
    out[~good] = np.nan
    return out


def correlated_at_peaks(t, y, t_peak_max, t_peak_min, values_at=None
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Values of every output at each output's peak-max and peak-min instants.

    The values between samples must come from the interpolation that refined
    the peaks, so that row j, column j is the peak itself and a kept time
    history read the same way gives the same numbers: :func:`sample_at` (the
    parabola of :func:`gustloads.stats.peaks`) unless ``values_at`` is given.

    Parameters
    ----------
    t : ndarray, shape (nt,)
        Uniform sample times of the transform, s.
    y : ndarray, shape (nt, ny)
        The sampled responses the peaks were found on.
    t_peak_max, t_peak_min : ndarray, shape (ny,)
        Refined peak times of each output, s (NaN: no peak, e.g. a drifting
        output; its row is NaN).
    values_at : callable, optional
        ``values_at(t, y, t_star) -> (m, ny)``, the peak search's own
        interpolation between samples (default :func:`sample_at`).

    Returns
    -------
    at_max, at_min : ndarray, shape (ny, ny)
        Row j: the value of every output k at output j's peak-max (peak-min)
        instant; at_max[j, j] is the peak-max of output j.
    """
    tmax = np.asarray(t_peak_max, float)
    tmin = np.asarray(t_peak_min, float)
    both = (sample_at if values_at is None else values_at)(t, y, np.concatenate([tmax, tmin]))
    return both[:tmax.size], both[tmax.size:]


def flip_direction(at_max, at_min) -> tuple[np.ndarray, np.ndarray]:
    """Correlated values of the negated gust (a down gust from the up gust's).

    The response is negated, so output j's peak-max instant is the up gust's
    peak-min instant: at_max' = -at_min, at_min' = -at_max.
    """
    return -np.asarray(at_min), -np.asarray(at_max)


def continuous_correlated(cov) -> tuple[np.ndarray, np.ndarray]:
    """Correlated values +-cov_kj / sigma_j of a continuous case.

    Parameters
    ----------
    cov : ndarray, shape (ny, ny)
        Output covariance, products of output units (diag = rms^2).

    Returns
    -------
    at_max, at_min : ndarray, shape (ny, ny)
        Row j: the value of every output k that goes with +sigma_j (at_max)
        and -sigma_j (at_min) of output j, cov_kj / sigma_j; at_max[j, j] =
        sigma_j. NaN rows where sigma_j is not a positive finite number.
    """
    c = np.asarray(cov, float)
    s = np.sqrt(np.diagonal(c).copy())
    ok = np.isfinite(s) & (s > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        at_max = np.where(ok[:, None], c.T / np.where(ok, s, 1.0)[:, None], np.nan)
    return at_max, -at_max


def pairs(at_max, at_min, a: int, b: int, rows=None) -> np.ndarray:
    """Correlated (output a, output b) pairs of discrete cases.

    Parameters
    ----------
    at_max, at_min : ndarray, shape (ncase, ny, ny)
        Per case, as :func:`correlated_at_peaks` returns them.
    a, b : int
        Output columns.
    rows : sequence of int, optional
        Outputs whose peak instants give points (default: every output).

    Returns
    -------
    ndarray, shape (ncase, 2 * nrows, 2)
        Per case: the points at the chosen outputs' peak-max instants, then
        at their peak-min instants.
    """
    mx = np.asarray(at_max, float)
    mn = np.asarray(at_min, float)
    r = slice(None) if rows is None else np.asarray(rows, int)
    ab = [a, b]  # the two columns first: no copy of the (ncase, ny, ny) arrays
    return np.concatenate([mx[:, :, ab][:, r], mn[:, :, ab][:, r]], axis=1)


def convex_hull(points) -> np.ndarray:
    """Convex hull of points in the plane (Andrew's monotone chain).

    Parameters
    ----------
    points : ndarray, shape (n, 2)
        Rows with a NaN are ignored.

    Returns
    -------
    ndarray, shape (h, 2)
        Hull vertices counter-clockwise, without repeating the first;
        collinear points on edges are dropped. One point gives (1, 2), points
        on one line give its two ends, none gives (0, 2).
    """
    p = np.asarray(points, float).reshape(-1, 2)
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) > 64:
        p = p[~_strictly_inside_octagon(p)]
    p = np.unique(p, axis=0)  # sorted by x, then y
    if len(p) < 3:
        return p

    def half(seq):
        chain: list = []
        for q in seq:
            while len(chain) >= 2 and _cross(chain[-2], chain[-1], q) <= 0:
                chain.pop()
            chain.append(q)
        return chain

    pts = [tuple(q) for q in p.tolist()]
    lower = half(pts)
    upper = half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _strictly_inside_octagon(p: np.ndarray, ref: np.ndarray | None = None) -> np.ndarray:
    """Return the points of p strictly inside the octagon of the extremes of ``ref``.

    The polygon of the extremes of ``ref`` (default: p) along 8 directions
    (Akl-Toussaint): points inside it cannot be hull vertices of p, and they
    lie inside the hull of ref.
    """
    ref = p if ref is None else ref
    scale = np.maximum(np.ptp(ref, axis=0), np.finfo(float).tiny)
    lo = ref.min(axis=0)
    dirs = np.array([[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1]],
                    float)
    # the directions are taken in scaled coordinates; (8, n) keeps each argmax contiguous
    proj = (dirs / scale) @ (ref - lo).T
    ext = ref[np.unique(np.argmax(proj, axis=1))]
    # the extremes in angular order form a convex polygon (counter-clockwise)
    c = ext.mean(axis=0)
    ext = ext[np.argsort(np.arctan2(ext[:, 1] - c[1], ext[:, 0] - c[0]))]
    if len(ext) < 3:
        return np.zeros(len(p), bool)
    px, py = np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1])
    inside = np.ones(len(p), bool)
    for (ax, ay), (bx, by) in zip(ext, np.roll(ext, -1, axis=0)):  # edge by edge: no (n, 8)
        inside &= (bx - ax) * (py - ay) - (by - ay) * (px - ax) > 0
    return inside


def hull_contains(hull, points, rtol: float = HULL_RTOL) -> np.ndarray:
    """Whether each point lies inside or on a counter-clockwise convex polygon.

    Parameters
    ----------
    hull : ndarray, shape (h, 2)
        As :func:`convex_hull` returns it.
    points : ndarray, shape (n, 2)
    rtol : float
        Distance allowed outside an edge, relative to the extent of the hull
        and points together (rounding of the hull arithmetic).

    Returns
    -------
    ndarray of bool, shape (n,)
        NaN points are False.
    """
    h = np.asarray(hull, float).reshape(-1, 2)
    q = np.asarray(points, float).reshape(-1, 2)
    finite = np.all(np.isfinite(q), axis=1)
    allp = np.vstack([h, q[finite]]) if h.size else q[finite]
    if not allp.size:
        return finite
    scale = float(np.max(np.ptp(allp, axis=0))) or float(np.max(np.abs(allp))) or 1.0
    tol = rtol * scale
    if len(h) == 0:
        return np.zeros(len(q), bool)
    if len(h) == 1:
        return finite & np.all(np.abs(q - h[0]) <= tol, axis=1)
    a = h
    b = np.roll(h, -1, axis=0)
    if len(h) == 2:
        b = b[:1]
        a = a[:1]
    e = b - a  # (h, 2)
    length = np.hypot(e[:, 0], e[:, 1])

    def dist(x):
        """Signed distance of points x (m, 2) to the left of each edge, (m, h)."""
        return (e[None, :, 0] * (x[:, None, 1] - a[None, :, 1])
                - e[None, :, 1] * (x[:, None, 0] - a[None, :, 0])) / length

    if len(h) == 2:
        # a segment: on its line and between its ends
        u = ((q - a[0]) @ e[0]) / length[0] ** 2
        return finite & (np.abs(dist(q)[:, 0]) <= tol) & (u >= -tol / length[0]) \
            & (u <= 1 + tol / length[0])
    out = finite.copy()
    todo = np.flatnonzero(finite)
    if len(h) > 8 and todo.size > 64:
        # points strictly inside the polygon of 8 extreme hull vertices are inside the hull
        todo = todo[~_strictly_inside_octagon(q[todo], ref=h)]
    for k in range(0, todo.size, 8192):  # bounded (m, h) temporaries
        rows = todo[k:k + 8192]
        out[rows] = np.all(dist(q[rows]) >= -tol, axis=1)
    return out


def ellipse(cov2, n_sigma: float = 1.0, n: int = 241) -> np.ndarray:
    """Points of the equal-probability ellipse x^T C^-1 x = n_sigma^2 of two outputs.

    The ellipse is tangent to x_i = +-n_sigma sqrt(C_ii), at the correlated
    values n_sigma C_ki / sqrt(C_ii) (:func:`continuous_correlated`).

    Parameters
    ----------
    cov2 : ndarray, shape (2, 2)
        Covariance of the two outputs.
    n_sigma : float
    n : int
        Points; the last repeats the first.

    Returns
    -------
    ndarray, shape (n, 2)
    """
    lam, vec = np.linalg.eigh(np.asarray(cov2, float))
    th = np.linspace(0.0, 2 * np.pi, n)
    circle = np.vstack([np.cos(th), np.sin(th)])
    return (n_sigma * vec @ (np.sqrt(np.maximum(lam, 0.0))[:, None] * circle)).T
