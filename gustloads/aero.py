"""Interpolation of tabulated aerodynamics over reduced frequency, and gust columns.

Two interpolation methods are offered, both linear in the tabulated data, so
each is a pair of real weight matrices ``(W_re, W_im)`` of shape (nq, nk)
applied to the real and imaginary parts of any table (computed once per
aero set and frequency grid, then reused for every matrix of the set):

``linear``
    Piecewise linear in k between tabulated points. Below the first
    tabulated k (when it is > 0), Re Q and Im Q / k are taken linear in k^2
    through the first two points, which respects the parity of Q(ik)
    (Re even, Im odd) instead of clamping.
``spline``
    Cubic spline (not-a-knot) of Re Q and of Im Q / k, each extended to
    negative k as an even function, as Nastran does. The even extension
    makes the spline exact in parity through k = 0.

Below the first tabulated k (when it is above 0) both methods continue the
table with the parity of Q(ik) (Re Q even, Im Q odd in k), never by clamping;
the count of such queries is returned (``Weights.n_below``) so that the
solver warns, as it does above the table.

Above the largest tabulated k the policy is ``error`` (raise
:class:`SolveError`), ``hold`` (hold the last value) or ``linear`` (extend
the last segment). The number of extrapolated frequencies is always
returned so the caller can warn and record it.

Gust columns (seed Eqs. 23-26) are never interpolated as they are: the
phase exp(-ik(x_j - x0)/L) spirals in the complex plane. With per-box data
the smooth Q_hj is interpolated and the exact phase applied at the
interpolated k; with a ready Q_hG the reference-point phase is removed
before interpolating and restored after.

The box phases are smooth in k (exponentials of bounded frequency: the
boxes' spread in x), so :func:`box_gust_column` takes the products of the
tables with them at a few Chebyshev points of the query range only, as
many as resolve the phases to 1e-16, and interpolates those products to the
queries with the queries' own interpolation weights: the cost no longer
grows as (queries x boxes).
"""

from __future__ import annotations

import functools
import weakref
from dataclasses import dataclass

import numpy as np

from gustloads.errors import SolveError
from gustloads.model import AeroSet
from gustloads.special import bessel_j

INTERPOLATION_METHODS = ("spline", "linear")
EXTRAPOLATION_POLICIES = ("error", "hold", "linear")

_GUST_CHUNK_ELEMENTS = 1_000_000
"""Bound on (frequencies x boxes) phases, or (frequencies x rows x boxes) tables, held at once."""
_MAX_PHASE_POINTS = 512
"""Above this many Chebyshev points the phases are taken at the queries instead."""
CHEBYSHEV_TOL = 1e-16
"""Truncation error of the Chebyshev series of each box's phase over the query range."""


@dataclass(frozen=True)
class Weights:
    """Interpolation weights for one k table and one set of query points.

    Attributes
    ----------
    k : ndarray, shape (nq,)
        Query reduced frequencies.
    re, im : ndarray, shape (nq, nk)
        Q(k) = re @ Re(Q_table) + 1j * im @ Im(Q_table).
    n_extrapolated : int
        Query points above the largest tabulated k.
    n_below : int
        Query points below the first tabulated k (when it is above 0), where
        the interpolant is continued with the parity of Q(ik).
    k_table : ndarray, shape (nk,), optional
        The table's k. With ``method`` and ``extrapolation``, it tells
        :func:`box_gust_column` where the weights are polynomials in k.
    method, extrapolation : str
    """

    k: np.ndarray
    re: np.ndarray
    im: np.ndarray
    n_extrapolated: int
    k_table: np.ndarray | None = None
    method: str = "spline"
    extrapolation: str = "error"
    n_below: int = 0

    def apply(self, table: np.ndarray) -> np.ndarray:
        """Interpolate a table of shape (nk, ...) to shape (nq, ...).

        Entries that are zero at every tabulated k interpolate to zero exactly (the
        weights are finite): only the others enter the product (the mode families'
        cross terms, outputs without aerodynamic terms, surfaces that force no mode).
        """
        t = np.asarray(table)
        nk = t.shape[0]
        flat = t.reshape(nk, -1)
        shape = (self.k.size,) + t.shape[1:]
        live = _live_columns(t) if self.k.size >= LIVE_MIN_QUERIES else None
        if live is None:
            # one real product writes Re and Im interleaved, i.e. the complex result itself
            # (strided .real/.imag arithmetic on large arrays is several times slower)
            return (self.both @ complex_block(flat)).view(complex).reshape(shape)
        nq, x = self.k.size, flat.shape[1]
        if live.size and live[-1] - live[0] + 1 == live.size:
            # one run of entries: the product written into its slice of the result, the
            # rest zeroed (each entry written once: no zero-filled array written over)
            a, b = int(live[0]), int(live[-1]) + 1
            out = np.empty((nq, x), complex)
            out[:, :a] = 0.0
            out[:, b:] = 0.0
            np.matmul(self.both, complex_block(flat[:, a:b]), out=out.view(float)[:, 2 * a:2 * b])
        else:
            out = np.zeros((nq, x), complex)
            if live.size:
                got = (self.both @ complex_block(flat[:, live])).view(complex)
                step = int(live[1] - live[0]) if live.size > 1 else 1
                if np.all(np.diff(live) == step):  # evenly spaced (one surface's column)
                    out[:, int(live[0]):int(live[-1]) + 1:step] = got
                else:
                    out[:, live] = got
        return out.reshape(shape)

    @functools.cached_property
    def both(self) -> np.ndarray:
        """[re, im], shape (nq, 2 nk)."""
        return np.concatenate([self.re, self.im], axis=1)


LIVE_FRACTION = 0.875
"""Share of a table's entries above which :meth:`Weights.apply` interpolates them all."""
LIVE_MIN_QUERIES = 64
"""Queries below which :meth:`Weights.apply` interpolates every entry (one product costs
less than the gather and scatter)."""


def _live_columns(table: np.ndarray) -> np.ndarray | None:
    """Live entries of a table (nk, ...), as columns of its (nk, X) flattening, or None.

    An entry is live when it is not zero at every k.

    Returns
    -------
    ndarray of int, shape (m,), increasing, or None
        None when more than :data:`LIVE_FRACTION` of the columns are live (one product
        of them all costs less than the gather and scatter).
    """
    live = _table_pattern(table, "columns")
    return None if live.size > LIVE_FRACTION * (table.size // max(table.shape[0], 1)) else live


_PATTERNS: dict[tuple, tuple] = {}
_PATTERNS_SIZE = 64


def _table_pattern(table: np.ndarray, kind: str) -> np.ndarray:
    """Where a table (nk, ...) is not zero at every k, kept per read-only table.

    ``kind`` "columns": the columns of its (nk, X) flattening; "rows" and "surfaces":
    axis 1 and axis 2 of a (nk, m, p) table. A model's tables are read-only (checked on
    construction), so each table's pattern is found once per process; a writeable
    array is looked at every time.
    """
    axes = {"columns": (0,), "rows": (0, 2), "surfaces": (0, 1)}[kind]
    a = table.reshape(table.shape[0], -1) if kind == "columns" else table
    if table.flags.writeable:
        return np.flatnonzero(np.any(a != 0, axis=axes))
    key = (id(table), table.shape, kind)
    hit = _PATTERNS.get(key)
    if hit is not None and hit[0]() is table:
        return hit[1]
    val = np.flatnonzero(np.any(a != 0, axis=axes))
    val.setflags(write=False)
    if len(_PATTERNS) >= _PATTERNS_SIZE:
        _PATTERNS.pop(next(iter(_PATTERNS)))
    _PATTERNS[key] = (weakref.ref(table), val)
    return val


def complex_block(table: np.ndarray) -> np.ndarray:
    """Real block form of a complex table for products written as complex.

    Parameters
    ----------
    table : ndarray, shape (nk, X), complex

    Returns
    -------
    ndarray, shape (2 nk, 2 X)
        [W_re, W_im] @ result, viewed as complex, is W_re @ Re(table) + 1j W_im @ Im(table).
    """
    nk = table.shape[0]
    blk = np.zeros((2 * nk, table.shape[1], 2))
    blk[:nk, :, 0] = table.real
    blk[nk:, :, 1] = table.imag
    return blk.reshape(2 * nk, -1)


def _even_spline_weights(kt: np.ndarray, kq: np.ndarray) -> np.ndarray:
    """Weights of a not-a-knot cubic spline of even-extended data.

    Parameters
    ----------
    kt : ndarray, shape (m,)
        Tabulated abscissae, >= 0, increasing.
    kq : ndarray, shape (nq,)
        Query abscissae (evaluated at |kq|).

    Returns
    -------
    ndarray, shape (nq, m)
    """
    if kt.size == 1:
        return np.ones((kq.size, 1))
    return _even_spline(kt.tobytes())(np.abs(kq))


@functools.lru_cache(maxsize=32)
def _even_spline(kt_bytes: bytes) -> _CardinalSpline:
    """Return the cardinal splines of :func:`_even_spline_weights`, built once per table."""
    kt = np.frombuffer(kt_bytes, dtype=float)
    m = kt.size
    has_zero = kt[0] == 0.0
    neg = kt[1:][::-1] if has_zero else kt[::-1]
    x = np.concatenate([-neg, kt])
    eye = np.eye(m)
    mirror = eye[1:][::-1] if has_zero else eye[::-1]
    return _CardinalSpline(x, np.vstack([mirror, eye]))


class _CardinalSpline:
    """Not-a-knot cubic spline through (x_i, data_i), evaluated as weights times data.

    The slopes at the knots solve the classic tridiagonal system with the
    not-a-knot end rows (three knots: the parabola), as scipy's CubicSpline
    does, here as a dense n x n solve of the data-to-slope map (n is the
    table's size); a query is the cubic Hermite interpolant of its interval.
    numpy only: no scipy.interpolate at start-up.

    Parameters
    ----------
    x : ndarray, shape (n,), increasing, n >= 3
    data : ndarray, shape (n, m)
    """

    def __init__(self, x, data):
        n = x.size
        h = np.diff(x)
        A = np.zeros((n, n))
        B = np.zeros((n, n))  # rhs = B @ y; slope_i = (y_{i+1} - y_i) / h_i = D_i @ y
        D = (np.eye(n, k=1) - np.eye(n))[:-1] / h[:, None]
        if n == 3:
            A[0, :2] = 1.0
            B[0] = 2 * D[0]
            A[1] = (h[1], 2 * (h[0] + h[1]), h[0])
            B[1] = 3 * (h[0] * D[1] + h[1] * D[0])
            A[2, 1:] = 1.0
            B[2] = 2 * D[1]
        else:
            i = np.arange(1, n - 1)
            A[i, i - 1] = h[1:]
            A[i, i] = 2 * (h[:-1] + h[1:])
            A[i, i + 1] = h[:-1]
            B[i] = 3 * (h[1:, None] * D[:-1] + h[:-1, None] * D[1:])
            d = x[2] - x[0]
            A[0, 0], A[0, 1] = h[1], d
            B[0] = ((h[0] + 2 * d) * h[1] * D[0] + h[0] ** 2 * D[1]) / d
            d = x[-1] - x[-3]
            A[-1, -1], A[-1, -2] = h[-2], d
            B[-1] = (h[-1] ** 2 * D[-2] + (2 * d + h[-1]) * h[-2] * D[-1]) / d
        self.x, self.h = x, h
        self.slopes = np.linalg.solve(A, B) @ data  # (n, m)
        self.data = data

    def __call__(self, q) -> np.ndarray:
        """Spline values at q (inside [x_0, x_-1]), shape (nq, m)."""
        q = np.asarray(q, float)
        i = np.clip(np.searchsorted(self.x, q, side="right") - 1, 0, self.x.size - 2)
        h = self.h[i][:, None]
        u = (q - self.x[i])[:, None] / h
        u2, u3 = u * u, u * u * u
        y0, y1 = self.data[i], self.data[i + 1]
        s0, s1 = self.slopes[i], self.slopes[i + 1]
        return ((1 - 3 * u2 + 2 * u3) * y0 + (3 * u2 - 2 * u3) * y1
                + h * ((u - 2 * u2 + u3) * s0 + (u3 - u2) * s1))


def _linear_weights(kt: np.ndarray, kq: np.ndarray) -> np.ndarray:
    """Piecewise-linear weights inside [kt[0], kt[-1]] (queries already clipped)."""
    nk = kt.size
    w = np.zeros((kq.size, nk))
    idx = np.clip(np.searchsorted(kt, kq, side="right") - 1, 0, nk - 2)
    t = (kq - kt[idx]) / (kt[idx + 1] - kt[idx])
    rows = np.arange(kq.size)
    w[rows, idx] = 1.0 - t
    w[rows, idx + 1] = t
    return w


def interpolation_weights(k_table, k_query, method: str = "spline",
                          extrapolation: str = "error") -> Weights:
    """Weights that interpolate a complex table over reduced frequency.

    Parameters
    ----------
    k_table : array_like, shape (nk,)
        Tabulated k, strictly increasing, >= 0.
    k_query : array_like, shape (nq,)
        Query k, >= 0.
    method : {"spline", "linear"}
    extrapolation : {"error", "hold", "linear"}
        Policy above ``k_table[-1]``.

    Returns
    -------
    Weights

    Raises
    ------
    SolveError
        When ``extrapolation="error"`` and a query exceeds the table.
    """
    kt = np.asarray(k_table, dtype=float)
    kq = np.asarray(k_query, dtype=float)
    if method not in INTERPOLATION_METHODS:
        raise ValueError(f"interpolation must be one of {INTERPOLATION_METHODS}, got {method!r}")
    if extrapolation not in EXTRAPOLATION_POLICIES:
        raise ValueError(f"extrapolation must be one of {EXTRAPOLATION_POLICIES}, "
                         f"got {extrapolation!r}")
    if np.any(kq < 0):
        raise ValueError("query reduced frequencies must be >= 0")
    kmax = kt[-1]
    # tolerance so a grid that ends exactly at the table top is not flagged by round-off
    above = kq > kmax * (1 + 1e-12)
    n_ext = int(np.count_nonzero(above))
    if n_ext and extrapolation == "error":
        raise SolveError(f"reduced frequency k={kq[above].max():.6g} exceeds the largest "
                         f"tabulated k={kmax:.6g} ({n_ext} frequencies; the deck's "
                         f"solver.extrapolation is 'error')")
    kin = np.minimum(kq, kmax)
    nk = kt.size
    if method == "spline":
        w_re = _even_spline_weights(kt, kin)
        pos = kt > 0
        g = _even_spline_weights(kt[pos], kin)  # weights of Im Q / k
        w_im = np.empty((kq.size, nk))
        w_im[:, ~pos] = 0.0
        w_im[:, pos] = g * (kin[:, None] / kt[pos][None, :])
    else:
        w_re = np.zeros((kq.size, nk))
        w_im = np.zeros((kq.size, nk))
        inside = kin >= kt[0]
        w_re[inside] = _linear_weights(kt, kin[inside])
        w_im[inside] = w_re[inside]
        below = ~inside
        if np.any(below):
            # parity: Re and Im/k linear in k^2 through the first two points
            k1, k2 = kt[0], kt[1]
            s = (kin[below] ** 2 - k1**2) / (k2**2 - k1**2)
            w_re[below, 0] = 1 - s
            w_re[below, 1] = s
            w_im[below, 0] = (1 - s) * kin[below] / k1
            w_im[below, 1] = s * kin[below] / k2
    if n_ext and extrapolation == "linear":
        # extend the last segment: Q(k) = Q_n + (k - k_n)(Q_n - Q_{n-1})/(k_n - k_{n-1})
        dk = kt[-1] - kt[-2]
        t = (kq[above] - kmax) / dk
        for w in (w_re, w_im):
            w[above] = 0.0
            w[above, -1] = 1 + t
            w[above, -2] = -t
    elif n_ext:  # hold: the clipped query already holds the last value
        for w in (w_re, w_im):
            w[above] = 0.0
            w[above, -1] = 1.0
    n_below = int(np.count_nonzero(kq < kt[0] * (1 - 1e-12))) if kt[0] > 0 else 0
    return Weights(k=kq, re=w_re, im=w_im, n_extrapolated=n_ext, k_table=kt, method=method,
                   extrapolation=extrapolation, n_below=n_below)


def gust_phase(k, x, x0: float, L: float) -> np.ndarray:
    """Gust mode exp(-ik(x - x0)/L) without the -n_z factor.

    Parameters
    ----------
    k : ndarray, shape (nq,)
    x : ndarray, shape (nj,)
        Box positions, m.

    Returns
    -------
    ndarray, shape (nq, nj), complex
    """
    return np.exp(-1j * np.outer(k, (np.asarray(x, float) - x0) / L))


@functools.lru_cache(maxsize=1024)
def _chebyshev_terms(omega: float) -> int:
    """Terms of the Chebyshev series of exp(i omega t), |t| <= 1, to within CHEBYSHEV_TOL.

    The coefficients are 2 i^m J_m(omega); the series is cut where the sum of
    the remaining |coefficients| (a bound on the error) drops below the tolerance.
    """
    if omega <= 0:
        return 1
    m = np.arange(int(1.5 * omega) + 40)
    tail = 2 * np.cumsum(np.abs(bessel_j(m.size, omega))[::-1])[::-1]
    ok = np.flatnonzero(tail <= CHEBYSHEV_TOL)
    return int(ok[0]) + 1 if ok.size else int(m.size)


def _chebyshev_points(n: int) -> np.ndarray:
    """Chebyshev points of the first kind on [-1, 1], shape (n,)."""
    return np.cos((2 * np.arange(n) + 1) * np.pi / (2 * n))


def _barycentric_matrix(n: int, t: np.ndarray) -> np.ndarray:
    """Interpolation from the n first-kind Chebyshev points to t, shape (t.size, n).

    The second (true) barycentric formula, forward stable on Chebyshev points.
    """
    x, w = _barycentric_nodes(n)
    d = t[:, None] - x[None, :]
    hit = d == 0
    if not hit.any():
        L = w / d
        L /= L.sum(axis=1, keepdims=True)
        return L
    d[hit] = 1.0
    L = w / d
    L /= L.sum(axis=1, keepdims=True)
    rows = np.flatnonzero(hit.any(axis=1))
    L[rows] = hit[rows]
    return L


@functools.lru_cache(maxsize=128)
def _barycentric_nodes(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Return the n first-kind Chebyshev points and their barycentric weights, read-only."""
    j = np.arange(n)
    th = (2 * j + 1) * np.pi / (2 * n)
    x, w = np.cos(th), (-1.0) ** j * np.sin(th)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


def scaled_box_tables(tables, n_z) -> tuple[np.ndarray, tuple[int, ...]]:
    """Re and Im of per-box tables stacked along their rows, times -n_z.

    Parameters
    ----------
    tables : sequence of ndarray, shapes (nk, m_i, nj)
    n_z : ndarray, shape (nj,)

    Returns
    -------
    tab : ndarray, shape (2 nk sum m_i, nj)
        Rows ordered (re/im, table k, row).
    rows : tuple of int
        m_i.
    """
    nk, _, nj = tables[0].shape
    rows = tuple(t.shape[1] for t in tables)
    nz = -np.asarray(n_z, float)
    tab = np.empty((2, nk, sum(rows), nj))
    o = 0
    for t, m in zip(tables, rows):
        np.multiply(t.real, nz, out=tab[0, :, o:o + m])
        np.multiply(t.imag, nz, out=tab[1, :, o:o + m])
        o += m
    return tab.reshape(-1, nj), rows


def box_gust_column(weights: Weights, Q_xj: np.ndarray, x_j, n_z, x0: float,
                    L: float) -> np.ndarray:
    """Gust column from per-box data: interpolate Q_xj smoothly, apply exact phase.

    Parameters
    ----------
    weights : Weights
        From :func:`interpolation_weights` on the aero set's k table.
    Q_xj : ndarray, shape (nk, m, nj)
        Per-box table (Q_hj or Q_yj).
    x_j, n_z : ndarray, shape (nj,)
    x0 : float
        Gust reference point, m.
    L : float
        Reference length, m.

    Returns
    -------
    ndarray, shape (nq, m)
        Q_xG(k) = Q_xj(k) phi_jG(k), phi_jG = -n_z exp(-ik(x_j - x0)/L).

    Notes
    -----
    With xi_j = (x_j - x0)/L, xi_c the centre of their range and eta_j =
    xi_j - xi_c, phi_jG(k) = -n_z e^{-ik xi_c} e^{-ik eta_j}. Over the span of
    the queries, the second factor is an exponential of bounded frequency
    |eta_j| <= eta_max, interpolated to 1e-16 (times the Lebesgue constant,
    ~3) in N Chebyshev points, N the number of Chebyshev terms of
    e^{i r eta_max t} above that size (r: half the span of k); N does not
    grow with the number of queries. So

        Q_xG(k_q) = e^{-ik_q xi_c} sum_i sum_n l_n(k_q) W_i(k_q) [Q_i phi(k_n)],

    with l_n the barycentric Lagrange basis and W_i the interpolation
    weights at the query itself (Re and Im parts apart): real products of
    the tables with the phases at the N points, then, on each polynomial
    piece of the interpolant (between table points, below the first, above
    the last), the weights' monomial coefficients (degree <= 4) are folded
    into those products, so each query costs a (9 N) x 2m product row
    instead of nj x m. The error is ~1e-16 of sum_j |Q_xj(k)|, like the
    rounding of the direct sum. With N >= nq the phases are taken at the
    queries themselves.
    """
    return box_gust_columns(weights, (Q_xj,), x_j, n_z, x0, L)[0]


def box_gust_columns(weights: Weights, tables, x_j, n_z, x0: float, L: float, *,
                     scaled=None) -> list[np.ndarray]:
    """:func:`box_gust_column` for several tables over the same boxes, sharing the phases.

    Parameters
    ----------
    weights : Weights
    tables : sequence of ndarray, shapes (nk, m_i, nj)
    x_j, n_z : ndarray, shape (nj,)
    x0, L : float
    scaled : tuple, optional
        :func:`scaled_box_tables` of ``tables`` and ``n_z``, when cached by the caller
        (read-only): the per-piece tables (:func:`_piece_table`) are then kept for
        every later grid of the same boxes, in this process.

    Returns
    -------
    list of ndarray, shapes (nq, m_i)
    """
    tab, rows = scaled_box_tables(tables, n_z) if scaled is None else scaled
    kq = weights.k
    nq = kq.size
    nj = tab.shape[1]
    m = sum(rows)
    nk = tab.shape[0] // (2 * max(m, 1))
    out = np.empty((nq, m), complex) if nq and m and nj else np.zeros((nq, m), complex)
    if nq and m and nj:  # (every query lies in one piece below: each row is written)
        x = np.asarray(x_j, float)
        # the boxes' own centre, not x0's: the phases below depend on the boxes alone
        x_mid = 0.5 * (x.max() + x.min())
        eta = (x - x_mid) / L
        eta_max = float(np.max(np.abs(eta)))
        kt = weights.k_table
        if kt is None or kt.size < 2:
            _query_range_rows(out, weights, tab, eta, eta_max, nk, m)
        else:
            keep = scaled is not None and not tab.flags.writeable
            both = weights.both
            ov = out.view(float).reshape(nq, m, 2)
            ow = ov.reshape(nq, 2 * m)
            tabled: dict[int, list] = {}  # pieces from per-piece tables, by their points
            for p, idx, dre, dim in _pieces(kt, kq, weights.method, weights.extrapolation):
                lo, hi = _piece_span(kt, p, kq[idx])
                r = 0.5 * (hi - lo)
                # no more queries than npts can be (its series has a term at least), no
                # table kept: the phases at the queries, whatever npts is (the series'
                # Bessel functions, 0.1 ms a piece in a process's first fit, left out)
                few = not keep and idx.size <= 2 + max(dre, dim)
                npts = 0 if few else _chebyshev_terms(r * eta_max) + 1 + max(dre, dim)
                if few or r <= 0 or npts > _MAX_PHASE_POINTS or (idx.size <= npts and not keep) \
                        or p == kt.size - 1:
                    # few queries and no table kept, or the queries within round-off above
                    # the top (a span of round-off width): phases at the queries
                    if p < kt.size - 1 and _reduces(idx.size, nk, max(dre, dim) + 1):
                        G = _piece_rows(weights, p, lo, hi, max(dre, dim), kq[idx],
                                        tab, eta, nk, m)
                        ov[idx, :, 0], ov[idx, :, 1] = G[:, :m], G[:, m:]
                    else:
                        _direct_rows(out, idx, kq, both, tab, eta, nk, m)
                    continue
                F = _piece_table(weights, p, lo, hi, npts, tab, eta, nk, m, keep,
                                 max(dre, dim))
                tabled.setdefault(npts, []).append((idx, (kq[idx] - 0.5 * (lo + hi)) / r, F))
            # the Lagrange bases of the pieces with as many points, one call each
            for npts, group in tabled.items():
                lag = _barycentric_matrix(npts, np.concatenate([t for _, t, _ in group]))
                at = 0
                for idx, _, F in group:
                    la = lag[at:at + idx.size]
                    at += idx.size
                    # F's columns interleaved (Re, Im per row): the product is the complex
                    # rows themselves, written in place where the queries are contiguous
                    Fi = F.reshape(npts, 2, m).transpose(0, 2, 1).reshape(npts, 2 * m)
                    if idx[-1] - idx[0] + 1 == idx.size:
                        np.matmul(la, Fi, out=ow[idx[0]:idx[-1] + 1])
                    else:
                        ow[idx] = la @ Fi
        out *= np.exp(-1j * kq * ((x_mid - x0) / L))[:, None]
    return np.split(out, np.cumsum(rows)[:-1], axis=1)


PIECE_TOP_RATIO = 2.0 ** 0.25
"""Above the table, a piece's upper end is the queries' largest k rounded up to a power of
this ratio past the table's top (so that grids of nearby airspeeds share its table)."""
_PIECE_CACHE: dict[tuple, tuple] = {}
_PIECE_CACHE_SIZE = 512
"""Per-piece tables :func:`_piece_table` keeps (about 10 kB each)."""


def _piece_span(kt: np.ndarray, p: int, k: np.ndarray) -> tuple[float, float]:
    """Return the k interval of piece ``p`` of :func:`_pieces`, independent of the queries in it.

    Between table points, the table interval; below the first, [0, k_0]; above the
    top (extrapolated), [k_top, k_top + d] with d the queries' reach past the top rounded
    up to a power of :data:`PIECE_TOP_RATIO`; the queries clipped to the top within
    round-off, their own (round-off) span.
    """
    nk = kt.size
    if p == -1:
        return 0.0, float(kt[0])
    if p < nk - 1:
        return float(kt[p]), float(kt[p + 1])
    top = float(kt[-1])
    if p == nk - 1:
        return top, float(k.max())
    reach = float(k.max()) - top
    d = PIECE_TOP_RATIO ** np.ceil(np.log(reach) / np.log(PIECE_TOP_RATIO))
    while d < reach:  # rounding of the logarithm
        d *= PIECE_TOP_RATIO
    return top, top + float(d)


def _direct_rows(out, idx, kq, both, tab, eta, nk: int, m: int):
    """Gust columns at query rows ``idx`` from the phases at the queries themselves."""
    nj = eta.size
    step = max(1, _GUST_CHUNK_ELEMENTS // max(nj, 2 * nk * m))
    for a in range(0, idx.size, step):
        rows = idx[a:a + step]
        Ub = _phase_products(kq[rows], eta, tab, nk, m)  # (nc, 2 nk, 2m)
        G = (both[rows][:, None, :] @ Ub)[:, 0]
        out[rows] = G[:, :m] + 1j * G[:, m:]


def _piece_table(weights: Weights, p: int, lo: float, hi: float, npts: int, tab, eta,
                 nk: int, m: int, keep: bool, deg: int) -> np.ndarray:
    """Values of W(k) Ub(k) at the ``npts`` Chebyshev points of a piece, shape (npts, 2 m).

    On one polynomial piece of the interpolant the weights W(k) (re and im rows) are
    polynomials of degree <= 4 and the phase products Ub(k) (:func:`_phase_products`) an
    entire function, interpolated to 1e-16 by a polynomial of degree n - 1 (n Chebyshev
    terms of the largest phase, :func:`_chebyshev_terms`); their product is then a
    polynomial of degree n - 1 + 4, which its values at ``npts`` = n + 4 Chebyshev points
    reproduce. The table depends on the boxes, the k table and the piece alone, not on the
    queries: with ``keep`` it is computed once per process. Where it costs less
    (:func:`_reduces`, on sizes alone), the values come from :func:`_piece_rows`.
    """
    kt = weights.k_table
    key = None
    if keep:
        key = (id(tab), eta.tobytes(), kt.tobytes(), weights.method, weights.extrapolation,
               p, lo, hi, npts)
        hit = _PIECE_CACHE.get(key)
        if hit is not None and hit[0]() is tab:
            return hit[1]
    c, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
    k = c + r * _chebyshev_points(npts)
    if p < kt.size - 1 and _reduces(npts, nk, deg + 1):
        F = _piece_rows(weights, p, lo, hi, deg, k, tab, eta, nk, m)
    else:
        w = interpolation_weights(kt, k, weights.method, weights.extrapolation)
        Ub = _phase_products(k, eta, tab, nk, m)  # (npts, 2 nk, 2m)
        F = (w.both[:, None, :] @ Ub)[:, 0]
    if keep:
        F.setflags(write=False)
        if len(_PIECE_CACHE) >= _PIECE_CACHE_SIZE:
            _PIECE_CACHE.pop(next(iter(_PIECE_CACHE)))
        _PIECE_CACHE[key] = (weakref.ref(tab), F)
    return F


def _reduces(n: int, nk: int, na: int) -> bool:
    """Whether :func:`_piece_rows` costs less than :func:`_phase_products` at ``n`` points.

    Both are dominated by products with the nj box phases: (2 nk) x 2m per point for the
    full products, against (2 na) x 2m per point plus the contraction of the weights at
    the ``na`` nodes with the tables (2 na nk m nj, once per call) for the reduced ones.
    Depends on the sizes alone, never on what the process has cached.
    """
    return 2 * n * (nk - na) > na * nk


def _piece_rows(weights: Weights, p: int, lo: float, hi: float, deg: int, k: np.ndarray,
                tab, eta, nk: int, m: int) -> np.ndarray:
    """W(k) Ub(k) at points k of one polynomial piece, from the weights at deg + 1 nodes.

    Parameters
    ----------
    weights : Weights
        For its k table, method and extrapolation.
    p : int
        The piece (:func:`_pieces`): -1 below the first tabulated k or i between k_i
        and k_i+1, where the weights are polynomials of degree <= ``deg`` in k.
    lo, hi : float
        The piece's span (:func:`_piece_span`), holding every k.
    k : ndarray, shape (n,)
    tab : ndarray, shape (2 nk m, nj)
        From :func:`scaled_box_tables`.

    Returns
    -------
    ndarray, shape (n, 2 m)
        Re then Im of sum_j Q_xj(k) (-n_z) e^{-ik eta_j}, as
        ``(W @ _phase_products(k, ...))`` gives them, to round-off.

    Notes
    -----
    On the piece, W(k) = sum_a l_a(k) W(k_a) exactly, with k_a the deg + 1 Chebyshev
    points of the span and l_a their Lagrange basis, so the tables are first contracted
    with the weights at the nodes (na = deg + 1 rows instead of nk) and only then with
    the phases: na / nk of the work of :func:`_phase_products` per point.
    """
    nj = eta.size
    na = deg + 1
    c, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
    nodes = c + r * _chebyshev_points(na)
    w = interpolation_weights(weights.k_table, nodes, weights.method, weights.extrapolation)
    T = tab.reshape(2, nk, m * nj)
    R = np.empty((2, na * m, nj))
    np.matmul(w.re, T[0], out=R[0].reshape(na, m * nj))  # Re weights on the Re table
    np.matmul(w.im, T[1], out=R[1].reshape(na, m * nj))
    R = R.reshape(2 * na * m, nj)
    lag = _barycentric_matrix(na, (np.asarray(k, float) - c) / r)  # (n, na)
    n = k.size
    out = np.empty((n, 2 * m))
    step = max(1, _GUST_CHUNK_ELEMENTS // max(nj, 2 * na * m))
    for a in range(0, n, step):
        b = min(n, a + step)
        th = np.multiply.outer(k[a:b], eta)
        cs = np.empty((2 * (b - a), nj))
        np.cos(th, out=cs[:b - a])
        np.sin(th, out=cs[b - a:])
        U = (cs @ R.T).reshape(2, b - a, 2, na, m)  # [cos/sin, point, Re/Im table, node, row]
        la = lag[a:b, :, None]
        # (A + iB)(cos - i sin) = A cos + B sin + i (B cos - A sin), summed over the nodes
        out[a:b, :m] = np.sum(la * (U[0, :, 0] + U[1, :, 1]), axis=1)
        out[a:b, m:] = np.sum(la * (U[0, :, 1] - U[1, :, 0]), axis=1)
    return out


def _query_range_rows(out, weights: Weights, tab, eta, eta_max: float, nk: int, m: int):
    """Gust columns for weights without a k table: Chebyshev phases over the query range."""
    kq = weights.k
    nq = kq.size
    c, r = 0.5 * (kq.max() + kq.min()), 0.5 * (kq.max() - kq.min())
    n = _chebyshev_terms(r * eta_max) + 1
    if r == 0 or n >= min(nq, _MAX_PHASE_POINTS):
        _direct_rows(out, np.arange(nq), kq, weights.both, tab, eta, nk, m)
        return
    Ub = _phase_products(c + r * _chebyshev_points(n), eta, tab, nk, m)
    Ub = np.ascontiguousarray(Ub.transpose(1, 0, 2))  # (2 nk, n, 2m)
    _lagrange_rows(out, np.arange(nq), weights, Ub, n, c, r, m)


def _lagrange_rows(out, idx, weights: Weights, Ub, n: int, c: float, r: float, m: int):
    """Gust columns at query rows ``idx`` from the node products and the rows' own weights.

    out[q] = sum_{n, i} l_n(k_q) W_i(k_q) Ub[i, n]: one product of size
    nq x (2 nk n) x 2m.
    """
    nk2 = Ub.shape[0]
    U = Ub.reshape(nk2 * n, 2 * m)
    step = max(1, _GUST_CHUNK_ELEMENTS // (nk2 * n))
    for a in range(0, idx.size, step):
        rows = idx[a:a + step]
        lag = _barycentric_matrix(n, (weights.k[rows] - c) / r)  # (nc, n)
        K = np.concatenate([weights.re[rows], weights.im[rows]], axis=1)[:, :, None] * lag[:, None]
        G = K.reshape(rows.size, -1) @ U  # (nc, 2m): Re then Im
        out[rows] = G[:, :m] + 1j * G[:, m:]


def _pieces(kt: np.ndarray, kq: np.ndarray, method: str, extrapolation: str):
    """Split queries by the polynomial piece of the interpolant they fall in.

    Returns
    -------
    list of (p, idx, deg_re, deg_im)
        The piece (-1 below the first tabulated k, i from k_i to k_i+1, nk - 1 clipped
        to the top within round-off, nk above the top), its query indices (in query
        order) and the degrees in k of the real and imaginary weights on it.
    """
    nk = kt.size
    kmax = kt[-1]
    pid = np.clip(np.searchsorted(kt, kq, side="right") - 1, 0, nk - 2)
    pid[kq < kt[0]] = -1
    above = kq > kmax * (1 + 1e-12)
    pid[(kq > kmax) & ~above] = nk - 1  # clipped to the table top: constant
    pid[above] = nk
    spline = method == "spline"
    out = []
    # the queries of each piece in query order, from one stable sort (not np.unique:
    # numpy 2's unique imports numpy.ma, 20 ms of a CLI start)
    order = np.argsort(pid, kind="stable")
    ps = pid[order]
    starts = np.flatnonzero(np.concatenate([[True], ps[1:] != ps[:-1]])) if ps.size else ps
    ends = np.append(starts[1:], ps.size)
    for p, a, b in zip(ps[starts].tolist(), starts.tolist(), ends.tolist()):
        if p == -1:
            deg = (3, 4) if spline else (2, 3)  # linear: parity terms in k^2
        elif p == nk - 1:
            deg = (0, 0)
        elif p == nk:
            deg = (1, 1) if extrapolation == "linear" else (0, 0)
        else:
            deg = (3, 4) if spline else (1, 1)  # spline Im = k x cubic
        out.append((p, order[a:b], *deg))
    return out


def _phase_products(k: np.ndarray, eta: np.ndarray, tab: np.ndarray, nk: int,
                    m: int) -> np.ndarray:
    """Products of the scaled tables with the box phases at points k.

    Parameters
    ----------
    k : ndarray, shape (np,)
    eta : ndarray, shape (nj,)
    tab : ndarray, shape (2 nk m, nj)
        From :func:`scaled_box_tables`.

    Returns
    -------
    ndarray, shape (np, 2 nk, 2 m)
        Rows (weight block: Re then Im, table point), columns (Re then Im of
        the sum, row): with W = [W_re, W_im], W @ result = sum_j Q_xj(k)
        (-n_z) e^{-ik eta_j}, Re and Im side by side.
    """
    npt, nj = k.size, eta.size
    th = np.multiply.outer(k, eta)  # (np, nj)
    cs = np.empty((2 * npt, nj))
    np.cos(th, out=cs[:npt])
    np.sin(th, out=cs[npt:])
    U = (cs @ tab.T).reshape(2, npt, 2, nk, m)  # [cos/sin, point, Re/Im table, k, row]
    # (A + iB)(cos - i sin) = A cos + B sin + i (B cos - A sin)
    Ub = np.empty((npt, 2, nk, 2, m))
    Ub[:, 0, :, 0] = U[0, :, 0]
    Ub[:, 0, :, 1] = -U[1, :, 0]
    Ub[:, 1, :, 0] = U[1, :, 1]
    Ub[:, 1, :, 1] = U[0, :, 1]
    return Ub.reshape(npt, 2 * nk, 2 * m)


def shift_reference(Q_xG: np.ndarray, k, x_from: float, x_to: float, L: float) -> np.ndarray:
    """Re-reference a gust column from point ``x_from`` to ``x_to``.

    Q_xG(k; x0) carries exp(+ik x0 / L), so moving the reference multiplies
    by exp(ik(x_to - x_from)/L).

    Parameters
    ----------
    Q_xG : ndarray, shape (nq, m)
    k : ndarray, shape (nq,)
    """
    ph = np.exp(1j * np.asarray(k) * (x_to - x_from) / L)
    return Q_xG * ph[:, None]


def ready_gust_column(weights: Weights, k_table, Q_xG: np.ndarray, x0_table: float,
                      x_smooth: float, x0: float, L: float) -> np.ndarray:
    """Interpolate a ready gust column without spiral error.

    The table, referenced at ``x0_table``, is first re-referenced to
    ``x_smooth`` (a point near the aerodynamic centre, where the column is
    smooth in k), interpolated there, then moved to the requested ``x0``.

    Parameters
    ----------
    weights : Weights
    k_table : ndarray, shape (nk,)
    Q_xG : ndarray, shape (nk, m)
    x0_table, x_smooth, x0 : float
        m.
    L : float

    Returns
    -------
    ndarray, shape (nq, m)
    """
    smooth = shift_reference(Q_xG, k_table, x0_table, x_smooth, L)
    return shift_reference(weights.apply(smooth), weights.k, x_smooth, x0, L)


@dataclass(frozen=True)
class InterpolatedAero:
    """Aerodynamic matrices on a frequency grid, gust columns at reference x0.

    Attributes
    ----------
    k : ndarray, shape (nf,)
    Q_hh : ndarray, shape (nf, n, n)
    Q_hc : ndarray, shape (nf, n, nc) or None
    Q_hG : ndarray, shape (nf, n)
    Q_yh : ndarray, shape (nf, ny, n) or None
    Q_yc : ndarray, shape (nf, ny, nc) or None
    Q_yG : ndarray, shape (nf, ny) or None
    x0 : float
        Reference point of the gust columns, m.
    n_extrapolated : int
    weights : Weights, optional
    Q_hh_table : ndarray, shape (nk, n, n), optional
        With ``interpolate_aero(..., lazy_hh=True)``, Q_hh is None and these
        let the solver fold the interpolation of Q_hh into its own product
        (:meth:`hh` interpolates it when needed as such).
    hc_cols : ndarray of int, optional
        The columns (surfaces) of Q_hc whose table is not zero at every k; the other
        columns are zero exactly (None: take every column).
    yc_rows : ndarray of int, optional
        The same for the rows (outputs) of Q_yc.
    yh_rows : ndarray of int, optional
        The same for the rows (outputs) of Q_yh.
    """

    k: np.ndarray
    Q_hh: np.ndarray | None
    Q_hc: np.ndarray | None
    Q_hG: np.ndarray
    Q_yh: np.ndarray | None
    Q_yc: np.ndarray | None
    Q_yG: np.ndarray | None
    x0: float
    n_extrapolated: int
    weights: Weights | None = None
    Q_hh_table: np.ndarray | None = None
    hc_cols: np.ndarray | None = None
    yc_rows: np.ndarray | None = None
    yh_rows: np.ndarray | None = None

    def hh(self) -> np.ndarray:
        """Q_hh, shape (nf, n, n), interpolated now if it was left lazy."""
        return self.weights.apply(self.Q_hh_table) if self.Q_hh is None else self.Q_hh

    def rows(self, idx) -> InterpolatedAero:
        """Return the same aerodynamics at a subset of the frequencies."""
        from dataclasses import replace

        pick = {f: getattr(self, f)[idx] for f in ("k", "Q_hc", "Q_hG", "Q_yh", "Q_yc", "Q_yG")
                if getattr(self, f) is not None}
        w = self.weights
        if w is not None:
            w = Weights(k=w.k[idx], re=w.re[idx], im=w.im[idx], n_extrapolated=w.n_extrapolated,
                        k_table=w.k_table, method=w.method, extrapolation=w.extrapolation)
        return replace(self, Q_hh=None if self.Q_hh is None else self.Q_hh[idx], weights=w,
                       **pick)


_SCALED_CACHE: dict[tuple, tuple] = {}
_SCALED_CACHE_SIZE = 8


def live_rows(table: np.ndarray) -> np.ndarray:
    """Return the indices of the rows (axis 1) of a table that are not identically zero.

    Parameters
    ----------
    table : ndarray, shape (nk, m, ...)

    Returns
    -------
    ndarray of int, shape (m_live,)
        A row of zeros interpolates to zeros exactly, so only these need products.
    """
    t = np.asarray(table)
    return np.flatnonzero(np.any(t != 0, axis=tuple(i for i in range(t.ndim) if i != 1)))


def _scaled_tables(aero: AeroSet, normals=None):
    """:func:`scaled_box_tables` of the live rows of an aero set's Q_hj (and Q_yj), cached.

    ``normals`` (nj,) default to the set's n_z (the vertical gust axis). Rows of a
    table that are identically zero (:func:`live_rows`) are left out: their gust
    columns are exactly zero.

    Returns
    -------
    tab, rows
        As :func:`scaled_box_tables` returns them, for the live rows.
    live : tuple of ndarray of int
        Each table's live rows.
    """
    normals = aero.n_z if normals is None else normals
    # the arrays' identities too: validation replaces an aero set's arrays in place
    key = (id(aero), id(aero.Q_hj), id(aero.Q_yj), id(normals))
    hit = _SCALED_CACHE.get(key)
    if hit is not None and hit[0]() is aero and hit[2] is normals:  # (normals held: its id)
        return hit[1]
    tabs = (aero.Q_hj,) if aero.Q_yj is None else (aero.Q_hj, aero.Q_yj)
    live = tuple(live_rows(t) for t in tabs)
    val = scaled_box_tables(tuple(t[:, i] for t, i in zip(tabs, live)), normals) + (live,)
    val[0].setflags(write=False)
    if len(_SCALED_CACHE) >= _SCALED_CACHE_SIZE:
        _SCALED_CACHE.pop(next(iter(_SCALED_CACHE)))
    _SCALED_CACHE[key] = (weakref.ref(aero), val, normals)
    return val


def interpolate_aero(aero: AeroSet, k, *, L: float, x0: float, x_smooth: float | None = None,
                     method: str = "spline", extrapolation: str = "error",
                     gust: bool = True, lazy_hh: bool = False,
                     axis: str = "vertical") -> InterpolatedAero:
    """Interpolate every table of an aero set at the reduced frequencies ``k``.

    Parameters
    ----------
    aero : AeroSet
    k : array_like, shape (nf,)
        Reduced frequencies, >= 0.
    L : float
        Reference length, m.
    x0 : float
        Gust reference point for the gust columns, m.
    x_smooth : float, optional
        Where a ready Q_hG is interpolated (default: its own x0).
    method, extrapolation : str
        See :func:`interpolation_weights`.
    gust : bool
        False skips the gust columns (zeros), e.g. for stability checks.
    lazy_hh : bool
        Leave Q_hh to the caller (see :class:`InterpolatedAero`).
    axis : {"vertical", "lateral"}
        Gust axis of the gust columns: box normals n_z or n_y (form A), Q_hG
        or Q_hG_y (form B); zero columns when the set is not forced along it
        (:meth:`gustloads.model.AeroSet.normals`).

    Returns
    -------
    InterpolatedAero
        Its arrays are read-only: the result is shared by later calls with the
        same arguments in this process (the control laws of one flight
        condition interpolate the same set at the same k), within
        ``_INTERP_CACHE_BYTES``.
    """
    k = np.asarray(k, float)
    key = (id(aero), id(aero.Q_hh), id(aero.Q_hj), k.tobytes(), float(L), float(x0),
           None if x_smooth is None else float(x_smooth), method, extrapolation, bool(gust),
           bool(lazy_hh), axis)
    hit = _INTERP_CACHE.get(key)
    if hit is not None and hit[0]() is aero:
        _INTERP_CACHE[key] = _INTERP_CACHE.pop(key)  # most recently used last
        return hit[1]
    ia = _interpolate_aero(aero, k, L=L, x0=x0, x_smooth=x_smooth, method=method,
                           extrapolation=extrapolation, gust=gust, lazy_hh=lazy_hh, axis=axis)
    size = 0
    for a in (ia.k, ia.Q_hh, ia.Q_hc, ia.Q_hG, ia.Q_yh, ia.Q_yc, ia.Q_yG, ia.weights.k,
              ia.weights.re, ia.weights.im):
        if a is not None:
            a.setflags(write=False)
            size += a.nbytes
    if size <= _INTERP_CACHE_BYTES:
        _INTERP_CACHE[key] = (weakref.ref(aero), ia, size)
        total = sum(v[2] for v in _INTERP_CACHE.values())
        while total > _INTERP_CACHE_BYTES:
            total -= _INTERP_CACHE.pop(next(iter(_INTERP_CACHE)))[2]
    return ia


_INTERP_CACHE: dict[tuple, tuple] = {}
_INTERP_CACHE_BYTES = 48 << 20
"""Bytes of interpolated aerodynamics :func:`interpolate_aero` keeps for reuse, per process."""


def _interpolate_aero(aero: AeroSet, k, *, L: float, x0: float, x_smooth: float | None,
                      method: str, extrapolation: str, gust: bool, lazy_hh: bool,
                      axis: str) -> InterpolatedAero:
    """:func:`interpolate_aero` without its cache."""
    w = interpolation_weights(aero.k, k, method, extrapolation)
    opt = lambda t: None if t is None else w.apply(t)  # noqa: E731
    n = aero.Q_hh.shape[1]
    lateral = axis == "lateral"
    if not gust or not aero.forced(axis):
        Q_hG = np.zeros((w.k.size, n), complex)
        Q_yG = None
    elif aero.has_boxes:
        tabs = (aero.Q_hj,) if aero.Q_yj is None else (aero.Q_hj, aero.Q_yj)
        nd = aero.normals(axis)
        tab, rows, live = _scaled_tables(aero, nd)
        cols = box_gust_columns(w, tabs, aero.x_j, nd, x0, L, scaled=(tab, rows))
        full = []
        for c, t, i in zip(cols, tabs, live):
            if i.size < t.shape[1]:  # the zero rows' columns are exactly zero
                c_full = np.zeros((w.k.size, t.shape[1]), complex)
                c_full[:, i] = c
                c = c_full
            full.append(c)
        Q_hG = full[0]
        Q_yG = full[1] if len(full) > 1 else None
    else:
        xs = aero.x0_G if x_smooth is None else x_smooth
        hG, yG = (aero.Q_hG_y, aero.Q_yG_y) if lateral else (aero.Q_hG, aero.Q_yG)
        Q_hG = ready_gust_column(w, aero.k, hG, aero.x0_G, xs, x0, L)
        Q_yG = (None if yG is None
                else ready_gust_column(w, aero.k, yG, aero.x0_G, xs, x0, L))
    return InterpolatedAero(k=w.k, Q_hh=None if lazy_hh else w.apply(aero.Q_hh),
                            Q_hc=opt(aero.Q_hc), Q_hG=Q_hG, Q_yh=opt(aero.Q_yh),
                            Q_yc=opt(aero.Q_yc), Q_yG=Q_yG, x0=x0,
                            n_extrapolated=w.n_extrapolated, weights=w, Q_hh_table=aero.Q_hh,
                            hc_cols=None if aero.Q_hc is None else _table_pattern(aero.Q_hc,
                                                                                  "surfaces"),
                            yc_rows=None if aero.Q_yc is None else _table_pattern(aero.Q_yc,
                                                                                  "rows"),
                            yh_rows=None if aero.Q_yh is None else _table_pattern(aero.Q_yh,
                                                                                  "rows"))
