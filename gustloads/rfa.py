"""Rational function approximation of the generalized aerodynamic forces (seed Eq. 14).

The tabulated columns [Q_hh Q_hc Q_hG] (n rows, m = n + nc + nz columns;
nz gust columns, one per aerodynamic zone) are approximated in the
nondimensional Laplace variable p = sL/V (p = ik on the tabulated k) by

    Q~(p) = A0 + A1 p + A2 p^2 + D (pI - R)^-1 E p ,

with real A0, A1, A2 (n, m), D (n, nl), E (nl, m) and a diagonal R of nl
negative lag roots. Two forms are offered:

``roger``
    Roger's term-by-term form: every term has its own lags,
    Q~_rc = A0 + A1 p + A2 p^2 + sum_l a_lrc p / (p + beta_l); written in the
    form above with one lag state per lag and column (nl = n_lags * m,
    E = [I I ...]^T). Linear least squares per column.
``minimum-state``
    Karpel's minimum-state form: nl = n_lags shared states, D and E full.
    Iterative least squares alternating D (given E) and E (given D), started
    from the rank-1 reduction of the Roger fit with the same lags.

Constraints (all forms): A0 = Q(0) exactly (the lag terms vanish at p = 0);
optional extra exact points Q~(ik_f) = Q(ik_f); A2 = 0 on the gust columns
(no second derivative of the gust velocity, seed Eq. 17); optionally A1 = 0
on the gust columns too (``gust_rate_term=False``), which keeps the gust
velocity rate out of the outputs' feed-through so that state-space
covariances under a relative-degree-1 gust filter (Dryden) stay finite.

Automatic lags start geometrically spread over the k range and are then
optimised (Nelder-Mead on the Roger form, which is linear for given lags).

Output rows [Q_yh Q_yc Q_yG] (ny rows) are fitted on the same lag states:
per term for Roger; for minimum-state by a final D step with the E of the
force rows, or jointly with them (they take part in the E step,
``joint_outputs=True``).

Error definitions (``docs/state-space.md``), over the fitted k in
[0, k_max], trapezoid weights t_k in k so that the numbers do not depend on
how finely the table is sampled:

* per-term normalisation w_rc = 1 / max(max_k |Q_rc|, 1e-6 max_{r'} max_k |Q_r'c|)
  (a whole zero column gets w = 0 and is fitted as zero); with several
  zones, a gust term's floor is also 5 % of the row's largest zone term
  (the zones share one gust input, so a negligible coupling, e.g. of the
  tail boxes into wing loads, is measured on the row's gust force);
* ``term_error[r, c]`` = w_rc sqrt(sum_k t_k |Q~_rc - Q_rc|^2 / sum_k t_k):
  rms error over k relative to the term's peak;
* ``term_max_error[r, c]`` = w_rc max_k |Q~_rc - Q_rc|;
* ``error`` = sqrt(sum_rc sum_k t_k w_rc^2 |Q~_rc - Q_rc|^2
  / sum_rc sum_k t_k w_rc^2 |Q_rc|^2): the weighted relative Frobenius
  error, which is exactly the quantity the least squares minimise.

Gust columns (seed Eqs. 26, 33-35) are formed from per-box data with the
exact phase, phi_jG = -K_ji n_zj exp(-ik (x_j - x0_i)/L), zone i holding the
boxes with the given zone ids and its own reference point x0_i (default:
the most forward box of the zone with a non-zero n_z).

This module imports numpy only (plus gustloads.aero / model).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, replace

import numpy as np

from gustloads.aero import box_gust_column, interpolation_weights, ready_gust_column
from gustloads.errors import ModelError
from gustloads.model import AeroSet, Model

FORMS = ("minimum-state", "roger")
ZERO_TERM_FLOOR = 1e-6
"""Normalisation floor of a term, relative to the largest term of its column."""
ZERO_COLUMN_TOL = 1e-9
"""A column with max |Q(0)| below this (relative) is zero at k = 0."""
GUST_ZONE_FLOOR = 0.05
"""Normalisation floor of a zone's gust term, relative to the row's largest zone term."""
CONVERGENCE_TOL = 1e-8
"""Minimum-state iterations stop when the objective decreases by less than this (relative)."""
LAG_SPREAD = (0.01, 0.7)
"""Automatic lags: beta_l geometrically spaced from LAG_SPREAD[0] k_max to LAG_SPREAD[1] k_max."""
LAG_MIN_RATIO = 1.25
"""Optimised lags keep at least this ratio between neighbours."""
OPTIMIZE_MAX_EVAL = 150
"""Objective evaluations per lag allowed to the lag optimisation."""
LAG_BOUNDS = (0.002, 3.0)
"""Optimised lags stay within these multiples of k_max."""
CONSTRAINT_TOL = 1e-8
"""Relative residual above which an exact-fit constraint is reported as not met."""


@dataclass(frozen=True)
class RfaSettings:
    """Options of a rational function approximation.

    Attributes
    ----------
    form : {"minimum-state", "roger"}
    n_lags : int
        Number of lag roots (minimum-state: number of aerodynamic states).
    lags : tuple of float
        Lag magnitudes beta_l > 0 (roots R = -beta, nondimensional); empty:
        automatic (geometric over the k range, :data:`LAG_SPREAD`).
    k_max : float or None
        Fit range [0, k_max]; None: the whole table.
    exact_k : tuple of float
        Reduced frequencies fitted exactly besides k = 0 (tabulated values).
    gust_rate_term : bool
        Allow A1 on the gust columns (a w_G' feed-through; the seed's form).
        A2 is always 0 there.
    optimize_lags : bool or None
        Minimise the fit error over the lags (Nelder-Mead in log beta on the
        Roger form, lags within LAG_BOUNDS x k_max); None: when ``lags`` is
        empty (automatic lags), starting from the geometric spread.
    max_iter : int
        Minimum-state iterations.
    joint_outputs : bool
        Minimum-state with output rows: True lets the outputs take part in
        the E step (and the lag optimisation), so the shared lag states also
        serve the loads (slower); False: E from the force rows only, outputs
        by a final D step.
    rigid_body_constraint : bool
        Keep the flight-path mode of free rigid-body modes exact (see
        :func:`fit_tables`, ``rigid_modes``).
    x0 : float or None
        Single-zone gust reference point, m (None: the model's, else 0).
    zones : None, "model" or tuple of tuple of int
        None: one zone (all boxes, reference ``x0``); ``"model"``: one zone
        per distinct box zone id; or explicit groups of box zone ids.
    zone_x0 : tuple of float
        Reference point per zone, m; empty: the most forward box of each
        zone with non-zero n_z.
    k_corner : float or None
        Weight the fit points by 1 / (1 + (k / k_corner)^2) on top of the
        trapezoid weights in k (and measure the errors the same way). Above
        the structural frequencies the response to a force error falls like
        1/k^2, so the fit spends its freedom where the loads are made; None:
        uniform in k.
    gust_lags : int or None
        Roger form with automatic lags: number of lags of the gust columns,
        which have lag states (and optimised lags) of their own; None: ``n_lags``.
    """

    form: str = "minimum-state"
    n_lags: int = 6
    lags: tuple[float, ...] = ()
    k_max: float | None = None
    exact_k: tuple[float, ...] = ()
    gust_rate_term: bool = True
    optimize_lags: bool | None = None
    max_iter: int = 300
    joint_outputs: bool = False
    rigid_body_constraint: bool = True
    x0: float | None = None
    zones: object = None
    zone_x0: tuple[float, ...] = ()
    k_corner: float | None = None
    gust_lags: int | None = None

    def __post_init__(self):
        """Check the form and the lags (finite, positive) and store them as floats."""
        if self.form not in FORMS:
            raise ValueError(f"rfa form must be one of {FORMS}, got {self.form!r}")
        lags = tuple(float(b) for b in self.lags)
        object.__setattr__(self, "lags", lags)
        object.__setattr__(self, "exact_k", tuple(float(k) for k in self.exact_k))
        object.__setattr__(self, "zone_x0", tuple(float(x) for x in self.zone_x0))
        if lags and any(not np.isfinite(b) or b <= 0 for b in lags):
            raise ValueError(f"lags must be finite and > 0 (roots at -beta), got {lags}")
        if not lags and int(self.n_lags) < 1:
            raise ValueError("n_lags must be >= 1")
        if self.k_max is not None and not self.k_max > 0:
            raise ValueError(f"k_max must be > 0, got {self.k_max}")
        if self.k_corner is not None and not (np.isfinite(self.k_corner) and self.k_corner > 0):
            raise ValueError(f"k_corner must be finite and > 0, got {self.k_corner}")
        if self.gust_lags is not None and int(self.gust_lags) < 1:
            raise ValueError("gust_lags must be >= 1")
        z = self.zones
        if z is not None and z != "model":
            object.__setattr__(self, "zones", tuple(tuple(int(i) for i in g) for g in z))


@dataclass(frozen=True)
class RationalApproximation:
    """A fitted Q~(p) = A0 + A1 p + A2 p^2 + D (pI - R)^-1 E p, p = sL/V.

    Columns are [hh (n) | hc (nc) | G (nz)], m = n + nc + nz; rows are the
    n generalized forces, and optionally the ny outputs (``Ay*``, ``Dy``).

    Attributes
    ----------
    form : str
    R : ndarray, shape (nl,)
        Lag roots, nondimensional, < 0.
    A0, A1, A2 : ndarray, shape (n, m)
    D : ndarray, shape (n, nl)
    E : ndarray, shape (nl, m)
    n_modes, n_controls, n_zones : int
    zone_x0 : tuple of float, length nz
        Gust reference point of each gust column, m.
    zone_ids : tuple of tuple of int, length nz
        Box zone ids of each zone (empty tuples for a ready Q_hG column).
    reference_length : float
        L, m.
    mach : float
    k : ndarray, shape (nk,)
        Reduced frequencies of the fit.
    exact_k : tuple of float
        Points fitted exactly (0 first).
    term_error, term_max_error : ndarray, shape (n, m)
        See the module docstring.
    error, max_error : float
        Overall weighted relative error, largest term max error.
    Ay0, Ay1, Ay2 : ndarray, shape (ny, m) or None
    Dy : ndarray, shape (ny, nl) or None
    output_term_error, output_term_max_error : ndarray, shape (ny, m) or None
    output_error : float
        NaN without output rows.
    gust_rate_term : bool
    n_iterations : int
    converged : bool
    constraint_residual : float
        Largest relative residual of the exact-fit constraints.
    """

    form: str
    R: np.ndarray
    A0: np.ndarray
    A1: np.ndarray
    A2: np.ndarray
    D: np.ndarray
    E: np.ndarray
    n_modes: int
    n_controls: int
    n_zones: int
    zone_x0: tuple[float, ...]
    zone_ids: tuple[tuple[int, ...], ...]
    reference_length: float
    mach: float
    k: np.ndarray
    exact_k: tuple[float, ...]
    term_error: np.ndarray
    term_max_error: np.ndarray
    error: float
    max_error: float
    Ay0: np.ndarray | None = None
    Ay1: np.ndarray | None = None
    Ay2: np.ndarray | None = None
    Dy: np.ndarray | None = None
    output_term_error: np.ndarray | None = None
    output_term_max_error: np.ndarray | None = None
    output_error: float = float("nan")
    gust_rate_term: bool = False
    n_iterations: int = 0
    converged: bool = True
    constraint_residual: float = 0.0

    @property
    def n_lags(self) -> int:
        """Number of aerodynamic lag states nl."""
        return self.R.size

    @property
    def n_columns(self) -> int:
        """Number of approximated columns."""
        return self.A0.shape[1]

    @property
    def hh(self) -> slice:
        """Column slice of the modal columns."""
        return slice(0, self.n_modes)

    @property
    def hc(self) -> slice:
        """Column slice of the control columns."""
        return slice(self.n_modes, self.n_modes + self.n_controls)

    @property
    def gust(self) -> slice:
        """Column slice of the gust columns (one per zone)."""
        return slice(self.n_modes + self.n_controls, self.n_columns)

    @property
    def has_outputs(self) -> bool:
        """Whether output rows (Q_y*) are approximated too."""
        return self.Ay0 is not None

    def _eval(self, k, A0, A1, A2, D):
        p = 1j * np.atleast_1d(np.asarray(k, float))
        lag = p[:, None] / (p[:, None] - self.R[None, :])
        return (A0[None] + p[:, None, None] * A1[None] + (p**2)[:, None, None] * A2[None]
                + (D[None] * lag[:, None, :]) @ self.E)

    def evaluate(self, k) -> np.ndarray:
        """Fitted [Q_hh Q_hc Q_hG] at reduced frequencies k.

        Parameters
        ----------
        k : array_like, shape (nq,)

        Returns
        -------
        ndarray, shape (nq, n, m), complex
        """
        return self._eval(k, self.A0, self.A1, self.A2, self.D)

    def evaluate_outputs(self, k) -> np.ndarray:
        """Fitted [Q_yh Q_yc Q_yG] at k, shape (nq, ny, m).

        Raises
        ------
        ValueError
            When the approximation has no output rows.
        """
        if not self.has_outputs:
            raise ValueError("this approximation was fitted without output rows")
        return self._eval(k, self.Ay0, self.Ay1, self.Ay2, self.Dy)

    def summary(self) -> str:
        """One line: form, states, errors."""
        s = (f"{self.form} RFA: {self.n_lags} lag states, k <= {self.k[-1]:.4g}, "
             f"error {self.error:.3e} (max term {self.max_error:.3e})")
        if self.has_outputs:
            s += f", outputs {self.output_error:.3e}"
        return s


# --------------------------------------------------------------------------- least squares


_EPS = float(np.finfo(float).eps)


def _lstsq(A, b):
    """Minimum-norm least-squares solution of A x = b, as numpy.linalg.lstsq(rcond=None).

    From one thin SVD: LAPACK's gelsd took 40 times longer with the few hundred
    right-hand sides of a grouped Roger fit than with a few.
    """
    U, S, Vt = np.linalg.svd(A, full_matrices=False)
    if not S.size or S[0] == 0:
        return np.zeros((A.shape[1], b.shape[1]))
    r = int(np.sum(S > np.finfo(float).eps * max(A.shape) * S[0]))
    return Vt[:r].T @ ((U[:, :r].T @ b) / S[:r, None])


def _lsq(M, b, C=None, d=None, n_sets: int = 1, residual: bool = True):
    """Min ||M x - b|| subject to C x = d (null-space method), several right-hand sides.

    Parameters
    ----------
    M : ndarray, shape (ne, nu)
    b : ndarray, shape (ne, nr)
    C : ndarray, shape (nc, nu), optional
    d : ndarray, shape (nc, nr), optional
    n_sets : int
        The right-hand sides are ``n_sets`` interleaved sets (column j in set
        j % n_sets), each with its own residual scale.
    residual : bool
        Compute the constraint residual (else 0.0 is returned for it: the lag
        optimisation needs the solution alone).

    Returns
    -------
    x : ndarray, shape (nu, nr)
    residual : float
        Largest constraint residual relative to max(|d|, |C||x|) of its set.
    """
    # column equilibration: basis functions of very different sizes (A2 k^2 vs lags)
    norm = np.sqrt(np.sum(M**2, axis=0) + (0.0 if C is None else np.sum(C**2, axis=0)))
    s = np.where(norm > 0, 1.0 / np.where(norm > 0, norm, 1.0), 0.0)
    Ms = M * s
    if C is None or C.shape[0] == 0:
        return s[:, None] * _lstsq(Ms, b), 0.0
    Cs = C * s
    U, S, Vt = np.linalg.svd(Cs)
    r = int(np.sum(S > S[0] * 1e-12)) if S.size and S[0] > 0 else 0
    xp = Vt[:r].T @ ((U[:, :r].T @ d) / S[:r, None])
    N = Vt[r:].T
    if N.shape[1]:
        z = _lstsq(Ms @ N, b - Ms @ xp)
        y = xp + N @ z
    else:
        y = xp
    if not residual:
        return s[:, None] * y, 0.0
    res = Cs @ y - d
    worst = 0.0
    for j in range(n_sets):
        scale = max(float(np.max(np.abs(d[:, j::n_sets]), initial=0.0)),
                    float(np.max(np.abs(Cs) @ np.abs(y[:, j::n_sets]), initial=0.0)),
                    np.finfo(float).tiny)
        worst = max(worst, float(np.max(np.abs(res[:, j::n_sets]), initial=0.0)) / scale)
    return s[:, None] * y, worst


def _ri(z):
    """Stack real and imaginary parts along the first axis."""
    return np.concatenate([z.real, z.imag], axis=0)


# --------------------------------------------------------------------------- fitting core


@dataclass(frozen=True)
class _Problem:
    k: np.ndarray        # (nk,) fit points (k[0] == 0)
    t: np.ndarray        # (nk,) trapezoid weights
    Q: np.ndarray        # (nk, n, m)
    Qy: np.ndarray | None  # (nk, ny, m)
    W: np.ndarray        # (n, m) term weights
    Wy: np.ndarray | None
    a2_free: np.ndarray  # (m,) bool
    a1_free: np.ndarray  # (m,) bool
    kf: np.ndarray       # (nf,) extra exact points
    Qf: np.ndarray       # (nf, n, m)
    Qyf: np.ndarray | None
    n_force: int = 0     # rows subject to the slope constraints
    slope: tuple = ()    # ((column, target (n_force,)), ...): dQ~/dp(0) imposed
    slope_y: tuple = ()  # the same for the output rows


def _stack(C, d, C2, d2):
    """Append constraint rows (C2, d2) to (C, d); either may be None."""
    if C2 is None:
        return C, d
    if C is None:
        return C2, d2
    return np.vstack([C, C2]), np.vstack([d, d2])


def _weights(Q, n_gust):
    peak = np.max(np.abs(Q), axis=0)  # (rows, m)
    col = np.max(peak, axis=0)
    floor = np.broadcast_to(ZERO_TERM_FLOOR * col, peak.shape).copy()
    if n_gust > 1:
        # zone columns share one input: a zone's share of a row is measured on the row's
        # largest zone force, so a negligible coupling is not fitted at the others' expense
        g = slice(peak.shape[1] - n_gust, peak.shape[1])
        floor[:, g] = np.maximum(floor[:, g], GUST_ZONE_FLOOR * peak[:, g].max(axis=1)[:, None])
    den = np.maximum(peak, floor)
    return np.where(den > 0, 1.0 / np.where(den > 0, den, 1.0), 0.0)


def _trapezoid(k, k_corner=None):
    """Return the quadrature weights of the fit points, shape (nk,).

    Trapezoid in k, times 1 / (1 + (k / k_corner)^2) when a corner is given.
    """
    if k.size == 1:
        return np.ones(1)
    dk = np.diff(k)
    t = np.zeros(k.size)
    t[:-1] += dk / 2
    t[1:] += dk / 2
    return t if k_corner is None else t / (1.0 + (k / k_corner) ** 2)


def _lagf(k, R):
    p = 1j * k
    return p[:, None] / (p[:, None] - R[None, :])  # (nk, nl)


def _fit_rows(prob: _Problem, Q, W, Qf, R, E):
    """D step: A1, A2 and D of every row given E. Returns A1, A2 (rows, m), D (rows, nl), res."""
    k, nk = prob.k, prob.k.size
    m = Q.shape[2]
    nl = R.size
    rows = Q.shape[1]
    lag = _lagf(k, R)
    lagf = _lagf(prob.kf, R)
    ia1 = np.flatnonzero(prob.a1_free)
    ia2 = np.flatnonzero(prob.a2_free)
    nu = ia1.size + ia2.size + nl
    A0 = Q[0].real

    def basis(kk, lg):
        # (nq, m, nu) complex: value of each unknown's basis function in each column
        B = np.zeros((kk.size, m, nu), complex)
        B[:, ia1, np.arange(ia1.size)] = 1j * kk[:, None]
        B[:, ia2, ia1.size + np.arange(ia2.size)] = -(kk**2)[:, None]
        B[:, :, ia1.size + ia2.size:] = np.einsum("ql,lc->qcl", lg, E)
        return B

    Bk = basis(k, lag)
    Bf = basis(prob.kf, lagf) if prob.kf.size else None
    sq = np.sqrt(prob.t)
    A1 = np.zeros((rows, m))
    A2 = np.zeros((rows, m))
    D = np.zeros((rows, nl))
    worst = 0.0
    for r in range(rows):
        w = W[r]
        M = _ri((Bk * (sq[:, None] * w[None, :])[:, :, None]).reshape(nk * m, nu))
        b = _ri(((Q[:, r, :] - A0[r][None, :]) * sq[:, None] * w[None, :]).reshape(-1))
        C = d = None
        if Bf is not None:
            C = _ri(Bf.reshape(-1, nu))
            d = _ri((Qf[:, r, :] - A0[r][None, :]).reshape(-1))[:, None]
        if r < prob.n_force and prob.slope:
            # dQ~/dp at p = 0 = A1 + D diag(-1/R) E
            Cs = np.zeros((len(prob.slope), nu))
            ds = np.zeros((len(prob.slope), 1))
            for i, (h, tgt) in enumerate(prob.slope):
                j = np.flatnonzero(ia1 == h)
                Cs[i, j] = 1.0
                Cs[i, ia1.size + ia2.size:] = E[:, h] / (-R)
                ds[i, 0] = tgt[r]
            C, d = _stack(C, d, Cs, ds)
        x, res = _lsq(M, b[:, None], C, d)
        x = x[:, 0]
        worst = max(worst, res)
        A1[r, ia1] = x[:ia1.size]
        A2[r, ia2] = x[ia1.size:ia1.size + ia2.size]
        D[r] = x[ia1.size + ia2.size:]
    return A1, A2, D, worst


def _fit_columns(prob: _Problem, R, D):
    """E step: A1, A2 and E of every column given D. Returns A1, A2 (n, m), E (nl, m), res."""
    k, nk = prob.k, prob.k.size
    Q, W = prob.Q, prob.W
    n, m = Q.shape[1], Q.shape[2]
    nl = R.size
    lag = _lagf(k, R)
    lagf = _lagf(prob.kf, R)
    A0 = Q[0].real
    sq = np.sqrt(prob.t)
    A1 = np.zeros((n, m))
    A2 = np.zeros((n, m))
    E = np.zeros((nl, m))
    worst = 0.0
    eye = np.eye(n)
    for c in range(m):
        blocks = []
        if prob.a1_free[c]:
            blocks.append(lambda kk, lg: 1j * kk[:, None, None] * eye[None])
        if prob.a2_free[c]:
            blocks.append(lambda kk, lg: -(kk**2)[:, None, None] * eye[None])
        blocks.append(lambda kk, lg: np.einsum("ql,rl->qrl", lg, D))

        def basis(kk, lg, blocks=blocks):
            return np.concatenate([f(kk, lg) for f in blocks], axis=2)  # (nq, n, nu)

        Bk = basis(k, lag)
        nu = Bk.shape[2]
        w = W[:, c]
        M = _ri((Bk * (sq[:, None] * w[None, :])[:, :, None]).reshape(nk * n, nu))
        b = _ri(((Q[:, :, c] - A0[:, c][None, :]) * sq[:, None] * w[None, :]).reshape(-1))
        C = d = None
        if prob.kf.size:
            C = _ri(basis(prob.kf, lagf).reshape(-1, nu))
            d = _ri((prob.Qf[:, :, c] - A0[:, c][None, :]).reshape(-1))[:, None]
        for h, tgt in prob.slope:
            if h == c:
                nf_ = prob.n_force
                Cs = np.zeros((nf_, nu))
                if prob.a1_free[c]:
                    Cs[:, :nf_] = np.eye(nf_)  # A1[:, c] comes first
                Cs[:, nu - nl:] = D[:nf_] / (-R)[None, :]
                C, d = _stack(C, d, Cs, np.asarray(tgt, float)[:, None])
        x, res = _lsq(M, b[:, None], C, d)
        x = x[:, 0]
        worst = max(worst, res)
        o = 0
        if prob.a1_free[c]:
            A1[:, c] = x[o:o + n]
            o += n
        if prob.a2_free[c]:
            A2[:, c] = x[o:o + n]
            o += n
        E[:, c] = x[o:]
    return A1, A2, E, worst


def _roger_terms(prob: _Problem, Q, Qf, beta, slope=(), residual: bool = True):
    """Roger fit of every term: A1, A2 (rows, m) and lag coefficients a (nl, rows, m).

    ``slope``: ((column, target (rows,)), ...) imposing dQ~/dp(0) on those columns.
    ``residual`` False: the constraint residual (the fourth value) is not computed (0).
    """
    k = prob.k
    m = Q.shape[2]
    rows = Q.shape[1]
    R = -np.asarray(beta, float)
    nl = R.size
    lag = _lagf(k, R)
    lagf = _lagf(prob.kf, R)
    sq = np.sqrt(prob.t)
    A0 = Q[0].real
    A1 = np.zeros((rows, m))
    A2 = np.zeros((rows, m))
    a = np.zeros((nl, rows, m))
    worst = 0.0
    # columns with the same free terms and slope constraints share the basis: one
    # least-squares solve with all their right-hand sides (the lag optimisation calls
    # this some 1000 times; column by column it was most of the state-space start-up)
    targets: dict = {}
    for h, tgt in slope:
        targets.setdefault(h, []).append(np.asarray(tgt, float))
    groups: dict = {}
    for c in range(m):  # columns with the same slope constraints' count share C too
        key = (bool(prob.a1_free[c]), bool(prob.a2_free[c]), len(targets.get(c, ())))
        groups.setdefault(key, []).append(c)
    for (a1f, a2f, n_slope), cs in groups.items():
        cols = []
        if a1f:
            cols.append(lambda kk, lg: 1j * kk[:, None])
        if a2f:
            cols.append(lambda kk, lg: -(kk**2)[:, None] + 0j)
        cols.append(lambda kk, lg: lg)

        def basis(kk, lg, cols=cols):
            return np.concatenate([f(kk, lg) for f in cols], axis=1)

        # a term's weight scales all its equations: it does not change its own fit
        M = _ri(basis(k, lag) * sq[:, None])
        b = _ri(((Q[:, :, cs] - A0[:, cs][None]) * sq[:, None, None]).reshape(k.size, -1))
        C = d = None
        if prob.kf.size:
            C = _ri(basis(prob.kf, lagf))
            d = _ri((Qf[:, :, cs] - A0[:, cs][None]).reshape(prob.kf.size, -1))
        if n_slope:
            Cs = np.concatenate([[1.0] if a1f else [], [0.0] if a2f else [], -1.0 / R])[None, :]
            for i in range(n_slope):  # the i-th target of each column, laid out as b
                ti = np.stack([targets[c][i] for c in cs], axis=1).reshape(1, -1)
                C, d = _stack(C, d, Cs, ti)
        # each column's residual on its own scale
        x, res = _lsq(M, b, C, d, n_sets=len(cs), residual=residual)
        x = x.reshape(-1, rows, len(cs))
        worst = max(worst, res)
        o = 0
        if a1f:
            A1[:, cs] = x[o]
            o += 1
        if a2f:
            A2[:, cs] = x[o]
            o += 1
        a[:, :, cs] = x[o:]
    return A1, A2, a, worst


def _evaluate(k, A0, A1, A2, D, R, E):
    p = 1j * k
    lag = p[:, None] / (p[:, None] - R[None, :])
    return (A0[None] + p[:, None, None] * A1[None] + (p**2)[:, None, None] * A2[None]
            + (D[None] * lag[:, None, :]) @ E)


def _errors(prob: _Problem, Q, W, Qt):
    """Term rms error, term max error, overall weighted error, max error."""
    e = np.abs(Qt - Q)
    tsum = float(np.sum(prob.t))
    term = W * np.sqrt(np.einsum("k,krc->rc", prob.t, e**2) / tsum)
    term_max = W * np.max(e, axis=0)
    num = np.einsum("k,krc->", prob.t, (e * W[None]) ** 2)
    den = np.einsum("k,krc->", prob.t, (np.abs(Q) * W[None]) ** 2)
    overall = float(np.sqrt(num / den)) if den > 0 else 0.0
    return term, term_max, overall, float(np.max(term_max, initial=0.0))


def _objective(prob, Qt):
    return float(np.einsum("k,krc->", prob.t, (np.abs(Qt - prob.Q) * prob.W[None]) ** 2))


def _minimum_state(prob: _Problem, beta, max_iter):
    """Alternating least squares; returns (A1, A2, D, E, R, n_iter, converged, res)."""
    R = -np.asarray(beta, float)
    nl = R.size
    A0 = prob.Q[0].real
    # start: each lag's Roger coefficients reduced to rank 1 (weighted SVD)
    _, _, a, _ = _roger_terms(prob, prob.Q, prob.Qf, beta)
    E = np.zeros((nl, prob.Q.shape[2]))
    for l in range(nl):
        wa = a[l] * prob.W
        if np.any(wa):
            _, _, vt = np.linalg.svd(wa)
            E[l] = vt[0]
        else:
            E[l] = 1.0
    best = None
    J_prev = np.inf
    converged = False
    it = 0
    res = 0.0
    for it in range(1, max_iter + 1):
        A1, A2, D, r1 = _fit_rows(prob, prob.Q, prob.W, prob.Qf, R, E)
        A1, A2, E, r2 = _fit_columns(prob, R, D)
        # fix the D-E scaling freedom: unit max per row of E
        s = np.max(np.abs(E), axis=1)
        s = np.where(s > 0, s, 1.0)
        E = E / s[:, None]
        D = D * s[None, :]
        res = max(r1, r2)
        J = _objective(prob, _evaluate(prob.k, A0, A1, A2, D, R, E))
        if best is None or J < best[0]:
            best = (J, A1, A2, D, E)
        if J_prev - J <= CONVERGENCE_TOL * max(J_prev, np.finfo(float).tiny) and it > 1:
            converged = True
            break
        J_prev = J
    _, A1, A2, D, E = best
    return A1, A2, D, E, R, it, converged, res


def _joint(prob: _Problem) -> _Problem:
    """Return the force and output rows as one problem (outputs shape the shared lag states)."""
    return _Problem(k=prob.k, t=prob.t, Q=np.concatenate([prob.Q, prob.Qy], axis=1), Qy=None,
                    W=np.concatenate([prob.W, prob.Wy]), Wy=None, a2_free=prob.a2_free,
                    a1_free=prob.a1_free, kf=prob.kf,
                    Qf=np.concatenate([prob.Qf, prob.Qyf], axis=1), Qyf=None,
                    n_force=prob.Q.shape[1] + prob.Qy.shape[1],
                    slope=tuple((h, np.concatenate([t, ty])) for (h, t), (_, ty)
                                in zip(prob.slope, prob.slope_y)))


def _fit_outputs_min_state(prob: _Problem, R, E):
    sub = replace(prob, slope=prob.slope_y, n_force=prob.Qy.shape[1])
    A1, A2, D, res = _fit_rows(sub, prob.Qy, prob.Wy, prob.Qyf, R, E)
    return A1, A2, D, res


def fit_tables(k, Q, *, n_gust: int, Q_out=None, settings: RfaSettings = RfaSettings(),
               n_controls: int = 0, zone_x0=(), zone_ids=(), reference_length: float = 1.0,
               mach: float = 0.0, rigid_modes=()) -> RationalApproximation:
    """Fit a rational approximation to tabulated matrices.

    Parameters
    ----------
    k : array_like, shape (nk,)
        Tabulated reduced frequencies, increasing, k[0] == 0 (the exact k = 0 point).
    Q : array_like, shape (nk, n, m), complex
        [Q_hh Q_hc Q_hG] at k; the last ``n_gust`` columns are gust columns.
    n_gust : int
        Number of gust columns (A2 = 0 there).
    Q_out : array_like, shape (nk, ny, m), optional
        Output rows [Q_yh Q_yc Q_yG], fitted on the same lag states.
    settings : RfaSettings
        ``k_max``, ``form``, lags, constraints (zones are not used here).
    n_controls : int
        Control columns between the modal and gust columns.
    zone_x0, zone_ids, reference_length, mach
        Recorded in the result.
    rigid_modes : sequence of int
        Modes without stiffness (free rigid-body modes). A rigid column with
        Q(0) = 0 (a displacement that only acts through its rate, e.g.
        heave) gets its slope at p = 0 constrained into the span of the other
        rigid columns' Q(0) (pitch), with the coefficients estimated from the
        smallest tabulated k: this keeps the exact double root at s = 0 of the
        flight-path mode, which an unconstrained fit splits into +-sqrt(error),
        i.e. a spurious unstable root (see ``docs/state-space.md``).

    Returns
    -------
    RationalApproximation

    Raises
    ------
    ModelError
        Bad shapes, no k = 0 point, or an exact point that is not tabulated.
    """
    k = np.asarray(k, float)
    Q = np.asarray(Q, complex)
    if k.ndim != 1 or Q.ndim != 3 or Q.shape[0] != k.size:
        raise ModelError(f"rfa: expected Q of shape (nk, n, m) with nk = {k.size}, got {Q.shape}")
    if k[0] != 0.0:
        raise ModelError("rfa: the table must start at k = 0 (exact fit at k = 0)")
    n, m = Q.shape[1], Q.shape[2]
    if n_gust > m or n + n_controls + n_gust != m:
        raise ModelError(f"rfa: {m} columns but n + nc + nz = {n} + {n_controls} + {n_gust}")
    s = settings
    kmax = k[-1] if s.k_max is None else min(float(s.k_max), k[-1])
    sel = k <= kmax * (1 + 1e-12)
    if np.count_nonzero(sel) < 3:
        raise ModelError(f"rfa: fewer than 3 tabulated k in [0, {kmax:g}]")
    kf = np.array(sorted(set(s.exact_k) - {0.0}))
    idx_f = []
    for x in kf:
        j = int(np.argmin(np.abs(k - x)))
        if abs(k[j] - x) > 1e-9 * max(1.0, x):
            raise ModelError(f"rfa: exact point k={x:g} is not a tabulated reduced frequency")
        idx_f.append(j)
    Qs = Q[sel].copy()
    Qs[0] = Qs[0].real  # Q(0) is real by parity; the imaginary round-off is dropped
    Qy = None if Q_out is None else np.asarray(Q_out, complex)[sel].copy()
    if Qy is not None:
        Qy[0] = Qy[0].real
    a2_free = np.ones(m, bool)
    a2_free[m - n_gust:] = False
    a1_free = np.ones(m, bool)
    if not s.gust_rate_term:
        a1_free[m - n_gust:] = False
    prob = _Problem(k=k[sel], t=_trapezoid(k[sel], s.k_corner), Q=Qs, Qy=Qy, W=_weights(Qs, n_gust),
                    Wy=None if Qy is None else _weights(Qy, n_gust), a2_free=a2_free,
                    a1_free=a1_free, kf=k[idx_f] if idx_f else np.zeros(0),
                    Qf=Q[idx_f] if idx_f else np.zeros((0, n, m), complex),
                    Qyf=(None if Qy is None else
                         (np.asarray(Q_out, complex)[idx_f] if idx_f
                          else np.zeros((0, Qy.shape[1], m), complex))))
    slope, slope_y = ((), ())
    if s.rigid_body_constraint:
        slope, slope_y = _rigid_slopes(Qs, Qy, k[sel], n, rigid_modes)
    if slope:
        prob = replace(prob, n_force=n, slope=slope, slope_y=slope_y)
    nl_req = len(s.lags) or int(s.n_lags)
    beta = (np.array(s.lags) if s.lags else
            kmax * np.geomspace(LAG_SPREAD[0], LAG_SPREAD[1], nl_req) if nl_req > 1
            else np.array([kmax * np.sqrt(LAG_SPREAD[0] * LAG_SPREAD[1])]))
    joint = _joint(prob) if (Qy is not None and s.joint_outputs) else prob
    optimize = s.optimize_lags or (s.optimize_lags is None and not s.lags)
    A0 = prob.Q[0].real
    it, converged = 0, True
    if s.form == "roger":
        # the gust columns have lag states of their own in this form, so they get their
        # own optimal lags: shared ones would be pulled between two kinds of functions
        groups = [np.arange(m - n_gust), np.arange(m - n_gust, m)] if n_gust else [np.arange(m)]
        groups = [g for g in groups if g.size]
        parts = []
        for g in groups:
            sub = _columns(prob, g)
            b = beta
            if n_gust and g[0] >= m - n_gust and s.gust_lags and not s.lags:
                b = kmax * np.geomspace(LAG_SPREAD[0], LAG_SPREAD[1], int(s.gust_lags))
            if optimize:
                b = _optimize_lags(_columns(joint, g), b, kmax)
            parts.append((g, b, _roger_terms(sub, sub.Q, sub.Qf, b, sub.slope),
                          None if Qy is None else
                          _roger_terms(sub, sub.Qy, sub.Qyf, b, sub.slope_y)))
        A1, A2, D, R, E, res = _roger_assemble([(g, b, t) for g, b, t, _ in parts], m)
        Ay = None
        if Qy is not None:
            Ay1, Ay2, Dy, _, _, ry = _roger_assemble([(g, b, t) for g, b, _, t in parts], m)
            Ay = (Ay1, Ay2, Dy)
            res = max(res, ry)
        # a column that is zero throughout (a zone whose boxes have n_z = 0) fits to exactly
        # zero coefficients: its lag states would be unobservable dead weight
        used = np.any(D != 0, axis=0) | (np.any(Ay[2] != 0, axis=0) if Ay else False)
        D, R, E = D[:, used], R[used], E[used]
        if Ay is not None:
            Ay = (Ay[0], Ay[1], Ay[2][:, used])
    else:
        if optimize:
            beta = _optimize_lags(joint, beta, kmax)
        A1, A2, D, E, R, it, converged, res = _minimum_state(joint, beta, int(s.max_iter))
        Ay = None
        if joint is not prob:
            # the output rows shaped E with the force rows; split them off
            Ay = (A1[n:], A2[n:], D[n:])
            A1, A2, D = A1[:n], A2[:n], D[:n]
        elif Qy is not None:
            Ay1, Ay2, Dy, ry = _fit_outputs_min_state(prob, R, E)
            Ay = (Ay1, Ay2, Dy)
            res = max(res, ry)
    Qt = _evaluate(prob.k, A0, A1, A2, D, R, E)
    term, term_max, overall, mx = _errors(prob, prob.Q, prob.W, Qt)
    extra = {}
    if Ay is not None:
        Ay0 = prob.Qy[0].real
        Qyt = _evaluate(prob.k, Ay0, Ay[0], Ay[1], Ay[2], R, E)
        ot, otm, oe, _ = _errors(prob, prob.Qy, prob.Wy, Qyt)
        extra = dict(Ay0=_ro(Ay0), Ay1=_ro(Ay[0]), Ay2=_ro(Ay[1]), Dy=_ro(Ay[2]),
                     output_term_error=_ro(ot), output_term_max_error=_ro(otm), output_error=oe)
    nz = n_gust
    return RationalApproximation(
        form=s.form, R=_ro(R), A0=_ro(A0), A1=_ro(A1), A2=_ro(A2), D=_ro(D), E=_ro(E),
        n_modes=n, n_controls=n_controls, n_zones=nz,
        zone_x0=tuple(float(x) for x in zone_x0) or (0.0,) * nz,
        zone_ids=tuple(tuple(z) for z in zone_ids) or ((),) * nz,
        reference_length=float(reference_length), mach=float(mach), k=_ro(prob.k),
        exact_k=(0.0,) + tuple(float(x) for x in prob.kf), term_error=_ro(term),
        term_max_error=_ro(term_max), error=overall, max_error=mx,
        gust_rate_term=bool(s.gust_rate_term), n_iterations=it, converged=converged,
        constraint_residual=res, **extra)


def _rigid_slopes(Q, Qy, k, n, rigid_modes):
    """Slope targets of zero-at-zero rigid columns, in the span of the other rigid columns.

    Returns ((column, target (n,)), ...) for the force rows and the same
    columns with targets (ny,) for the output rows (same coefficients, so
    the loads vanish in the flight-path mode as the forces do).
    """
    rigid = [int(j) for j in rigid_modes]
    if len(rigid) < 2 or k.size < 2:
        return (), ()
    Q0 = Q[0].real[:, :n]
    tiny = ZERO_COLUMN_TOL * max(float(np.max(np.abs(Q0))), np.finfo(float).tiny)
    zero = [j for j in rigid if np.max(np.abs(Q0[:, j])) <= tiny]
    span = [j for j in rigid if j not in zero]
    if not zero or not span:
        return (), ()
    k1 = k[1]
    out, out_y = [], []
    for h in zero:
        slope = Q[1, :, h].imag / k1  # Q ~ p S near p = 0
        c = np.linalg.lstsq(Q0[:, span], slope, rcond=None)[0]
        out.append((h, Q0[:, span] @ c))
        if Qy is not None:
            out_y.append((h, Qy[0].real[:, span] @ c))
    return tuple(out), tuple(out_y)


def _ro(a):
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


def _columns(prob: _Problem, cols) -> _Problem:
    """Return the fitting problem restricted to some columns (rigid slopes kept if among them)."""
    cols = np.asarray(cols, int)
    pos = {int(c): i for i, c in enumerate(cols)}
    sub = lambda a: None if a is None else a[..., cols]  # noqa: E731
    return replace(prob, Q=sub(prob.Q), Qy=sub(prob.Qy), W=sub(prob.W), Wy=sub(prob.Wy),
                   a2_free=prob.a2_free[cols], a1_free=prob.a1_free[cols], Qf=sub(prob.Qf),
                   Qyf=sub(prob.Qyf),
                   slope=tuple((pos[h], t) for h, t in prob.slope if h in pos),
                   slope_y=tuple((pos[h], t) for h, t in prob.slope_y if h in pos))


def _roger_assemble(parts, m):
    """Roger fits of column groups [(cols, beta, (A1, A2, a, res)), ...] as one D, R, E."""
    rows = parts[0][2][0].shape[0]
    A1 = np.zeros((rows, m))
    A2 = np.zeros((rows, m))
    Ds, Rs, Es = [], [], []
    res = 0.0
    for cols, beta, (a1, a2, a, r) in parts:
        A1[:, cols] = a1
        A2[:, cols] = a2
        D, R, Eg = _roger_to_dre(a, beta)
        E = np.zeros((Eg.shape[0], m))
        E[:, cols] = Eg
        Ds.append(D)
        Rs.append(R)
        Es.append(E)
        res = max(res, r)
    return A1, A2, np.hstack(Ds), np.concatenate(Rs), np.vstack(Es), res


def _roger_to_dre(a, beta):
    """Roger coefficients a (nl, rows, m) as D (rows, nl*m), R (nl*m,), E (nl*m, m)."""
    nl, rows, m = a.shape
    D = a.transpose(1, 0, 2).reshape(rows, nl * m)  # state index l*m + c
    R = np.repeat(-np.asarray(beta, float), m)
    E = np.tile(np.eye(m), (nl, 1))
    return D, R, E


def _roger_objective(prob: _Problem, b):
    """Weighted squared error of the Roger fit with lags b (force rows constrained)."""
    parts = [((prob.Q, prob.Qf, prob.W), prob.slope)]
    J = 0.0
    for (Q, Qf, W), slope in parts:
        A1, A2, a, _ = _roger_terms(prob, Q, Qf, b, slope, residual=False)
        # Q~ of the Roger form: each lag's coefficients times its p/(p + b) (the same sum as
        # _evaluate's D (pI - R)^-1 E p, without the product with the tiled identity E)
        p = 1j * prob.k
        lag = p[:, None] / (p[:, None] + np.asarray(b, float)[None, :])
        Qt = (Q[0].real[None] + p[:, None, None] * A1[None] + (p**2)[:, None, None] * A2[None]
              + np.tensordot(lag, a, axes=(1, 0)))
        J += float(np.einsum("k,krc->", prob.t, (np.abs(Qt - Q) * W[None]) ** 2))
    return J


class _RogerObjective:
    """:func:`_roger_objective` as a function of the lags alone, its fixed parts set up once.

    Variable projection: for given lags the Roger coefficients are the constrained
    least-squares solution (the same solve as :func:`_roger_terms`, column groups and
    all), and the error is the weighted sum of that solve's squared residuals,
    sum_rc W_rc^2 sum_k t_k |Q~ - Q|^2: the same number as :func:`_roger_objective`
    to rounding, without assembling Q~ and without the coefficients themselves.

    The residual of right-hand side b_j is (I - Ur Ur^T) (K d_j - b_j): Ur an orthonormal
    basis of the range of the basis on the constraints' null space (one thin SVD, with
    :func:`_lsq`'s column scaling and rank rules), K d_j the fit of the particular
    solution of C x = d_j. The weighted sum over the few hundred right-hand sides is
    then ||(I - Ur Ur^T) [I, -K] X||_F^2 with X = [b; d] diag(W) fixed, i.e.
    ||Z (I - Ur Ur^T)||_F^2 with Z = R [I, -K]^T and R the triangular factor of X^T,
    computed once: a trial costs a few products of the basis' size whatever the number
    of columns, and the error stays a sum of squared residuals (as accurate as they are).
    The lag columns p / (p + beta) are built in real arithmetic, k^2 / (k^2 + beta^2)
    and k beta / (k^2 + beta^2), their norms in closed form. Groups with the same fixed
    columns share one SVD (:func:`_shared_error`): the rigid-body slope group's and the
    unconstrained one's of a free-flying model, half a trial's cost there.
    """

    def __init__(self, prob: _Problem):
        Q = prob.Q
        m = Q.shape[2]
        k, kf = prob.k, prob.kf
        nk = k.size
        sq = np.sqrt(prob.t)
        self.k2 = k**2
        self.k2sq, self.ksq, self.tk2 = self.k2 * sq, k * sq, prob.t * self.k2
        self.kf, self.kf2 = kf, kf**2
        A0 = Q[0].real
        targets: dict = {}
        for h, tgt in prob.slope:
            targets.setdefault(h, []).append(np.asarray(tgt, float))
        groups: dict = {}
        for c in range(m):  # as _roger_terms groups them
            key = (bool(prob.a1_free[c]), bool(prob.a2_free[c]), len(targets.get(c, ())))
            groups.setdefault(key, []).append(c)
        self.groups = []
        for (a1f, a2f, n_slope), cs in groups.items():
            free = [(1j * k, 1j * kf, 1.0)] * a1f + [(-(k**2) + 0j, -(kf**2) + 0j, 0.0)] * a2f
            nfix = len(free)
            Mf = _ri(np.stack([f * sq for f, _, _ in free], axis=1)) if free else \
                np.zeros((2 * nk, 0))
            # the constraint rows: exact points (real, imaginary), then the slope rows
            Cf = np.vstack([_ri(np.stack([g for _, g, _ in free], axis=1)) if free else
                            np.zeros((2 * kf.size, 0)),
                            np.tile([[v for _, _, v in free]], (n_slope, 1))]) \
                if (kf.size or n_slope) else None
            nc = 0 if Cf is None else Cf.shape[0]
            norm = np.sqrt(np.sum(Mf**2, axis=0) + (0.0 if Cf is None else np.sum(Cf**2, axis=0)))
            scale = np.where(norm > 0, 1.0 / np.where(norm > 0, norm, 1.0), 0.0)
            b = _ri(((Q[:, :, cs] - A0[:, cs][None]) * sq[:, None, None]).reshape(nk, -1))
            d = None
            if kf.size:
                d = _ri((prob.Qf[:, :, cs] - A0[:, cs][None]).reshape(kf.size, -1))
            for i in range(n_slope):  # the i-th target of each column, laid out as b
                ti = np.stack([targets[c][i] for c in cs], axis=1).reshape(1, -1)
                d = ti if d is None else np.vstack([d, ti])
            w = np.sqrt((prob.W[:, cs] ** 2).reshape(-1))
            X = b * w if d is None else np.vstack([b, d]) * w
            R = np.linalg.qr(X.T, mode="r")
            self.groups.append(dict(nfix=nfix, Ms=Mf * scale, Cs=None if Cf is None else Cf * scale,
                                    nc=nc, n_slope=n_slope, R=R, Rb=R[:, :2 * nk],
                                    Rd=R[:, 2 * nk:], key=(a1f, a2f), Mf=Mf, Cf=Cf))
        # (2 nk, 1): k^2 twice over; the lag columns' row factors k^2 sqrt(t) over k sqrt(t)
        self._k2cc = np.concatenate([self.k2, self.k2])[:, None]
        self._kk = np.concatenate([self.k2sq, self.ksq])[:, None]
        self._nl = None
        self._shared, self._alone = _shared_bases(self.groups, kf.size)

    def __call__(self, beta, *, shared: bool = True) -> float:
        """Return the weighted squared error of the Roger fit with lags ``beta``.

        ``shared`` False: every column group by its own basis' SVD (the reference the
        shared bases of :func:`_shared_error` are tested against).
        """
        beta = np.asarray(beta, float)
        nl = beta.size
        if self._nl != nl:  # the bases' buffers: fixed columns once, lag columns per call
            self._buffers(nl)
        # D = 1 / (beta^2 + k^2), (nk, nl), twice over; its lower copy times beta, then the
        # rows' factors: k^2 sqrt(t) D over k sqrt(t) beta D (the same products as one by one)
        DD, B, K2, ones, KK, lag, tk2, D, D_lower, B_lower = self._fast
        B[...] = beta
        np.multiply(B, B, out=DD)
        np.add(DD, K2, out=DD)
        np.divide(ones, DD, out=DD)  # (1 / DD, without a scalar operand's conversion)
        np.multiply(D_lower, B_lower, out=D_lower)
        np.multiply(KK, DD, out=lag)
        # the lag columns' squared norms (sqrt(t) k / |i k + beta|); (ndarray.dot: the same
        # BLAS call as @ for a vector, without the matmul gufunc's set-up)
        n2 = tk2.dot(D)
        if not shared:
            return self._groups_error(self.groups, lag, n2, beta, beta * beta)
        J = 0.0
        own = self._alone
        for sb in self._shared:
            Jb = _shared_error(sb, lag, n2, beta)
            if Jb is None:  # (rank in doubt: its groups each by their own basis)
                own = own + [self.groups[i] for i in sb["members"]]
            else:
                J += Jb
        return J + (self._groups_error(own, lag, n2, beta, beta * beta) if own else 0.0)

    def _buffers(self, nl: int):
        """Make the buffers and views of ``nl`` lags (fixed columns written once)."""
        nk = self.k2.size
        self._nl = nl
        # (2 nk, nl) blocks: every product below between arrays of one shape (numpy's
        # broadcasting ufunc calls cost about three of those)
        self._lag, self._DD, self._B = np.empty((3, 2 * nk, nl))
        self._K2 = np.repeat(self._k2cc, nl, axis=1)
        self._KK = np.repeat(self._kk, nl, axis=1)
        # (D, the lower copy of D and beta's lower rows: views made once)
        self._views = (self._DD[:nk], self._DD[nk:], self._B[nk:])
        self._fast = (self._DD, self._B, self._K2, np.ones((2 * nk, nl)), self._KK, self._lag,
                      self.tk2) + self._views
        for g in self.groups + self._shared:
            g["M"] = np.empty((2 * nk, g["nfix"] + nl))
            g["M"][:, :g["nfix"]] = g["Ms"]
            g["Mlag"] = g["M"][:, g["nfix"]:]
            g["RN"], g["T"] = np.empty((2, 2 * nk, nl))
            g["upper"] = np.triu(np.ones((g["nfix"] + nl,) * 2))
            g["limit"] = 1.0 / (SHARED_RANK_MARGIN * _EPS * max(g["M"].shape))
            if "slopes" in g:
                g["c"] = [np.concatenate([cfix, np.empty(nl)]) for _, _, cfix in g["slopes"]]
                # (what a trial of _shared_error reads, in one tuple)
                g["fast"] = (g["M"], g["RN"], g["T"], g["Mlag"], g["upper"], g["limit"], g["Z"],
                             [(rd, c, c[g["nfix"]:], rows) for (rows, rd, _), c
                              in zip(g["slopes"], g["c"])])

    def _groups_error(self, groups, lag, n2, beta, b2) -> float:
        """Return the weighted squared error of some column groups, each by its own basis' SVD."""
        if self.kf.size:
            Df = 1.0 / (b2 + self.kf2[:, None])
            lagf = np.concatenate([self.kf2[:, None] * Df, self.kf[:, None] * (beta * Df)])
            n2f = self.kf2 @ Df
        J = 0.0
        for g in groups:
            M = g["M"]
            if g["Cs"] is None:
                np.divide(lag, np.sqrt(n2), out=M[:, g["nfix"]:])
                Z, Ur = g["R"], _range_basis(M)
            else:
                n2c = n2 + g["n_slope"] / b2
                rows = [lagf] if self.kf.size else []
                if self.kf.size:
                    n2c = n2c + n2f
                rows += [1.0 / beta[None, :]] * g["n_slope"]
                s = 1.0 / np.sqrt(n2c)
                np.multiply(lag, s, out=M[:, g["nfix"]:])
                Cs = np.concatenate([g["Cs"], np.vstack(rows) * s], axis=1)
                K, Ur = _constrained_basis(M, Cs)
                Z = g["Rb"] - g["Rd"] @ K.T
            # ||Z (I - Ur Ur^T)||_F^2: the residuals' weighted sum of squares
            Y = Z - (Z @ Ur) @ Ur.T
            J += float(np.vdot(Y, Y))
        return J


SHARED_RANK_MARGIN = 16.0
"""A shared basis serves a one-slope-row group only when its condition bound clears
:func:`_range_basis`'s rank rule by this factor (else that group takes its own SVD)."""


def _shared_bases(groups, n_exact: int):
    """Return the lag objective's shared bases and the groups that keep their own.

    Groups with the same fixed columns (A1, A2 free or not) have the same basis up to
    column scaling: an unconstrained group's and a group with one rigid-body slope row
    (and no exact points) are both served by one SVD of the unconstrained basis
    (:func:`_shared_error`). Exact-point constraints keep the general path.
    """
    if n_exact:
        return [], list(groups)
    shared: dict = {}
    alone = []
    for i, g in enumerate(groups):
        if g["Cs"] is None or (g["n_slope"] == 1 and g["nc"] == 1):
            shared.setdefault(g["key"], []).append(i)
        else:
            alone.append(g)
    out = []
    for members in shared.values():
        g0 = groups[members[0]]
        Mf = g0["Mf"]
        norm = np.sqrt(np.sum(Mf**2, axis=0) + 0.0)  # (as an unconstrained group scales them)
        scale = np.where(norm > 0, 1.0 / np.where(norm > 0, norm, 1.0), 0.0)
        Zs, slopes, row = [], [], 0
        for i in members:
            g = groups[i]
            Z = g["R"] if g["Cs"] is None else g["Rb"]
            if g["Cs"] is not None:  # (the slope row's fixed entries in this basis' scaling)
                slopes.append((slice(row, row + Z.shape[0]), g["Rd"][:, 0], g["Cf"][0] * scale))
            Zs.append(Z)
            row += Z.shape[0]
        out.append(dict(members=members, nfix=g0["nfix"], Ms=Mf * scale, scale=scale,
                        Z=np.vstack(Zs), slopes=slopes))
    return out, alone


def _shared_error(sb, lag, n2, beta):
    """Weighted squared error of the groups of one shared basis, or None to fall back.

    One Householder QR, M = Q R, of the unconstrained basis (column-scaled as :func:`_lsq`
    scales it). An unconstrained group's error is ||Z (I - Q Q^T)||^2, as in
    :func:`_RogerObjective` with the SVD's U (the same projector). A group with one slope
    row c y = d (c in this basis' scaling) fits on the null space of c: its range is
    range(Q) less the direction q = Q u / |u|, u = R^-T c (for w = R y, u . w = c y), and
    the fit of its particular solution K = M c / (c . c) lies in range(Q) with
    K . q = 1 / |u|. With Z = Rb - Rd K^T its error is then
    ||Rb (I - Q Q^T)||^2 + |Rb Q u - Rd|^2 / |u|^2: the same number as the Householder
    path of :func:`_constrained_basis`, each part a sum of squared residuals.

    None (each group then takes its own SVD, :func:`_range_basis`'s rank rule) unless
    full rank is certain by a margin: cond(M) <= ||R||_F ||R^-1||_F kept below
    1 / (:data:`SHARED_RANK_MARGIN` eps max(M.shape)), and for a slope group, whose
    columns are scaled by rho = 1 / sqrt(1 + c^2) relative to these, that bound times
    max(rho) / min(rho).
    """
    M, RN, T, Mlag, upper, limit, Z, slopes = sb["fast"]
    rn = np.sqrt(n2)
    # lag / rn into M's lag columns: rn tiled, a same-shape division, then the copy into
    # M's (strided) columns (cheaper than one broadcasting call with a strided output)
    RN[...] = rn
    np.divide(lag, RN, out=T)
    Mlag[...] = T
    Q, R = _householder(M, upper)
    # (R's diagonal is the factorisation's own, as Python floats: abs and min/max as before)
    d = R.diagonal().tolist()
    # |r_ii| are R's eigenvalues, so sigma_min <= min |r_ii| and max |r_ii| <= sigma_max: their
    # ratio bounds the condition number from below, and refusing on it refuses only what the
    # bound below would
    if not min(map(abs, d)) * limit > max(map(abs, d)):
        return None
    Ri = _inverse(R)
    # (a flat vector's dot is vdot's BLAS call, ddot, without vdot's set-up; numpy's
    # condition number is the same sqrt)
    Rf, Rif = R.ravel(), Ri.ravel()
    cond = math.sqrt(float(Rf.dot(Rf)) * float(Rif.dot(Rif)))
    if not cond < limit:
        return None
    # (ndarray.dot: the matmul's gemm calls without the gufunc's set-up)
    W = Z.dot(Q)
    Yf = (Z - W.dot(Q.T)).ravel()
    J = float(Yf.dot(Yf))
    if slopes:
        inv_beta = 1.0 / beta
    for rd, c, c_lag, rows in slopes:
        # c = [its fixed entries, (1 / beta) / rn], the fixed ones written once
        np.divide(inv_beta, rn, out=c_lag)
        # max and min of rho = 1 / sqrt(1 + c^2) from the extreme c^2: each operation is
        # correctly rounded, hence monotonic, so these are rho's own extremes bit for bit
        cc = (c * c).tolist()
        total = sum(cc)
        if total != total:  # (a NaN, which numpy's max and min would carry: decline)
            return None
        rho_max, rho_min = 1.0 / math.sqrt(1.0 + min(cc)), 1.0 / math.sqrt(1.0 + max(cc))
        if not cond * rho_max < limit * rho_min:
            return None
        u = Ri.T.dot(c)
        r = W[rows].dot(u) - rd
        J += float(r.dot(r)) / float(u.dot(u))
    return J


try:  # numpy's LAPACK gufuncs themselves (see _householder)
    from numpy.linalg import _umath_linalg as _gufuncs

    _QR_RAW, _QR_Q, _INV = _gufuncs.qr_r_raw, _gufuncs.qr_reduced, _gufuncs.inv
except (ImportError, AttributeError):  # (another numpy's layout: the public functions)
    _QR_RAW = _QR_Q = _INV = None


def _householder(M, upper):
    """Return Q (m, n) and R (n, n), M = Q R, M of shape (m, n), m >= n, by LAPACK dgeqrf/dorgqr.

    ``upper``: numpy.triu(ones((n, n))), R's mask (numpy.triu builds its own at each call).

    The lag optimisation factors a 34 x 11 basis some 1600 times: numpy.linalg.qr's
    Python layer (error-state context, copies, triu) costs several times the
    factorisation, so its gufuncs are called directly (for finite input they cannot
    fail); numpy.linalg.qr where they are not available.
    """
    if _QR_RAW is None:
        return np.linalg.qr(M)
    a = M.copy()  # (overwritten by the factorisation)
    # (float64 operands select the "d" loops themselves: no signature to parse per call)
    tau = _QR_RAW(a)
    Q = _QR_Q(a, tau)
    return Q, a[:M.shape[1]] * upper


def _inverse(R):
    """Return R^-1 of a non-singular square R (numpy.linalg.inv's gufunc where available)."""
    return np.linalg.inv(R) if _INV is None else _INV(R)


def _range_basis(Ms):
    """Return Ur, orthonormal, spanning range(Ms) by :func:`_lstsq`'s rank rule.

    Ms is column-scaled; the residual of min ||Ms x - b|| is (I - Ur Ur^T) b.
    """
    U, S, _ = np.linalg.svd(Ms, full_matrices=False)
    if not S.size or S[0] == 0:
        return U[:, :0]
    rule = _EPS * max(Ms.shape) * S[0]
    r = S.size if S[-1] > rule else int(np.count_nonzero(S > rule))
    return U[:, :r]


def _constrained_basis(Ms, Cs):
    """Return K and Ur for min ||Ms x - b|| subject to Cs x = d (:func:`_lsq`).

    Ms, Cs column-scaled as :func:`_lsq` scales them. The residual is
    (I - Ur Ur^T) (K d - b): K d = Ms x_p the fit of the particular solution, Ur the
    range of Ms on the constraints' null space (the same rank rules as :func:`_lsq`).
    One constraint row c (a rigid-body slope) needs no SVD: x_p = c d / (c . c), and the
    null space is spanned by the Householder reflector of c less its first column.
    """
    if Cs.shape[0] == 1 and Cs.shape[1] > 1:
        c = Cs[0]
        cc = float(c @ c)
        if cc > 0 and np.all(np.isfinite(c)):
            K = (Ms @ c)[:, None] / cc
            v = c.copy()
            v[0] += np.copysign(np.sqrt(cc), c[0])  # (no cancellation)
            w = (Ms @ v) * (2.0 / float(v @ v))
            MN = Ms[:, 1:] - w[:, None] * v[None, 1:]  # Ms H, H = I - 2 v v^T / v.v
            return K, _range_basis(MN)
    Uc, Sc, Vt = np.linalg.svd(Cs)
    r = int(np.sum(Sc > Sc[0] * 1e-12)) if Sc.size and Sc[0] > 0 else 0
    K = Ms @ (Vt[:r].T @ (Uc[:, :r].T / Sc[:r, None]))  # (rows, nc): Ms x_p = K d
    N = Vt[r:].T
    Ur = _range_basis(Ms @ N) if N.shape[1] else Ms[:, :0]
    return K, Ur


def _optimize_lags(prob: _Problem, beta0, kmax: float):
    """Lags minimising the weighted error of the Roger form (Nelder-Mead in log beta).

    The Roger fit is linear for given lags, so each trial is cheap; its
    optimal lags also serve the minimum-state form (identical when every
    lag's coefficient matrix has rank one, as for a typical section).
    Lags stay within LAG_BOUNDS x k_max (a lag near 0 is an almost pure
    integrator that the time simulation would have to wait for).
    """
    lo, hi = float(np.log(LAG_BOUNDS[0] * kmax)), float(np.log(LAG_BOUNDS[1] * kmax))
    objective = _RogerObjective(prob)
    # neighbours this far apart in log beta are more than LAG_MIN_RATIO apart in beta whatever
    # the rounding of exp and of the test (a few 1e-16 relative, against this margin of 1e-9)
    wide = math.log(LAG_MIN_RATIO) + 1e-9

    def f(logb):
        # (the bounds and spacing on a handful of floats: Python's, not numpy's, overhead;
        # the extremes of the sorted coordinates, which are finite, are min and max)
        lb = sorted(logb.tolist())
        if lb[0] < lo or lb[-1] > hi:
            return np.inf
        b = np.exp(logb)
        x = lb[0]
        for y in lb[1:]:
            if y - x < wide:
                break  # (too close to tell in log beta: the test on beta itself)
            x = y
        else:
            return objective(b)
        bs = sorted(b.tolist())
        x = bs[0]
        for y in bs[1:]:  # (a plain loop: no generator frame per pair)
            if y < LAG_MIN_RATIO * x:
                return np.inf  # nearly coincident lags: cancelling, ill-conditioned coefficients
            x = y
        return objective(b)

    x0 = np.clip(np.log(np.asarray(beta0, float)), lo, hi)
    f0 = f(x0)
    x, fx = _nelder_mead(f, x0, max_eval=OPTIMIZE_MAX_EVAL * x0.size, xatol=1e-3,
                         fatol=1e-6 * f0, f0=f0)
    x = x if fx <= f0 else x0
    return np.sort(np.exp(x))


NM_REFLECT, NM_EXPAND, NM_CONTRACT, NM_SHRINK = 1.0, 2.0, 0.5, 0.5
"""The Nelder-Mead coefficients (the standard ones)."""
NM_START_STEP, NM_START_ZERO = 0.05, 0.00025
"""Initial simplex: each vertex moves one coordinate by this fraction of it (a coordinate
at 0 to the second value)."""


def _nelder_mead(f, x0, *, max_eval: int, xatol: float, fatol: float, f0=None):
    """Minimise f by the Nelder-Mead simplex method; return (x, f(x)) of the best vertex.

    The standard method (reflection, expansion, outside and inside contraction,
    shrink) with the coefficients above, from the simplex of x0 and its
    coordinate-wise moves; it stops when every vertex is within ``xatol`` of the
    best and every value within ``fatol`` of the best one, or after ``max_eval``
    evaluations. f may return inf (a point outside the feasible set); it must not
    modify its argument. ``f0``: f(x0)
    when the caller has it (then not evaluated again, but counted as an evaluation,
    so that the path is the same).
    """
    x0 = np.asarray(x0, float)
    n = x0.size
    sim = np.empty((n + 1, n))
    sim[0] = x0
    for i in range(n):
        y = x0.copy()
        y[i] = (1 + NM_START_STEP) * y[i] if y[i] != 0 else NM_START_ZERO
        sim[i + 1] = y
    # every call of f counted where it is made (a vertex, a view of the simplex, goes to f as
    # a copy; a new point as it is)
    calls = 0
    # the values as Python floats (the same numbers and comparisons as numpy's, less the
    # per-call cost on a handful of them); the vertices stay a numpy array
    fs = [np.inf] * (n + 1)
    for i in range(n + 1):
        if calls >= max_eval:
            break
        if i == 0 and f0 is not None:
            calls += 1
            fs[0] = f0
        else:
            calls += 1
            fs[i] = f(sim[i].copy())
    sim, fs, distinct = _by_value(sim, fs)
    a_r, b_r = 1 + NM_REFLECT, NM_REFLECT
    a_e, b_e = 1 + NM_REFLECT * NM_EXPAND, NM_REFLECT * NM_EXPAND
    a_c, b_c = 1 + NM_CONTRACT * NM_REFLECT, NM_CONTRACT * NM_REFLECT
    a_i, b_i = 1 - NM_CONTRACT, NM_CONTRACT
    iterations = 1
    while calls < max_eval and iterations < max_eval:
        f0 = fs[0]
        # every value within fatol of the best: the values are sorted (numpy's order, NaN
        # last), so the last one's difference is the largest (rounding is monotonic), and
        # False where numpy's max would be NaN, as numpy's test is
        if abs(f0 - fs[-1]) <= fatol and np.abs(sim[1:] - sim[0]).max() <= xatol:
            break
        centre = np.add.reduce(sim[:-1], 0)
        centre /= n  # (in place: the same division)
        worst = sim[-1]
        # (2 c is c + c exactly, and b * worst is worst itself for b = 1: the same numbers
        # with fewer and cheaper numpy calls)
        xr = centre + centre if a_r == 2.0 else a_r * centre
        xr -= worst if b_r == 1.0 else b_r * worst
        calls += 1
        fr = f(xr)
        shrink = False
        new = None  # the vertex that replaces the worst, and its value
        if fr < f0:
            xe = a_e * centre - b_e * worst
            fe = np.inf
            if calls < max_eval:
                calls += 1
                fe = f(xe)
            new = (xe, fe) if fe < fr else (xr, fr)
        elif fr < fs[-2]:
            new = (xr, fr)
        elif calls >= max_eval:
            pass
        elif fr < fs[-1]:  # outside contraction
            xc = a_c * centre - b_c * worst
            calls += 1
            fcv = f(xc)
            if fcv <= fr:
                new = (xc, fcv)
            else:
                shrink = True
        else:  # inside contraction
            xcc = a_i * centre + b_i * worst
            calls += 1
            fcc = f(xcc)
            if fcc < fs[-1]:
                new = (xcc, fcc)
            else:
                shrink = True
        if shrink:
            for j in range(1, n + 1):
                if calls >= max_eval:
                    break
                sim[j] = sim[0] + NM_SHRINK * (sim[j] - sim[0])
                calls += 1
                fs[j] = f(sim[j].copy())
            sim, fs, distinct = _by_value(sim, fs)
        else:
            # only the last vertex changed: the others distinct and sorted, the new one goes
            # where it belongs (the rows after it shift down one); else, or on a tie,
            # numpy's own order (_by_value)
            v = fs[-1] if new is None else new[1]
            p = bisect.bisect_left(fs, v, 0, n)
            if not distinct or v != v or (p < n and fs[p] == v):
                if new is not None:
                    sim[-1], fs[-1] = new
                sim, fs, distinct = _by_value(sim, fs)
            elif new is not None:
                if p < n:
                    sim[p + 1:] = sim[p:-1]  # (overlapping rows: numpy copies them apart)
                    fs.pop()
                    fs.insert(p, v)
                else:
                    fs[-1] = v
                sim[p] = new[0]
        iterations += 1
    return sim[0], float(np.min(fs))


def _by_value(sim, fs):
    """Return the vertices and values in numpy.argsort's order, and whether they are distinct.

    (Distinct: no two values equal and none NaN.) Distinct values have one order, which
    Python's sort gives; ties (several infeasible vertices at inf) take numpy's own, which
    is not a stable one.
    """
    if len(set(fs)) == len(fs) and all(v == v for v in fs):
        order = sorted(range(len(fs)), key=fs.__getitem__)
        distinct = True
    else:
        order = np.argsort(np.array(fs)).tolist()
        distinct = False
    return sim[order], [fs[i] for i in order], distinct


# --------------------------------------------------------------------------- model tables


@dataclass(frozen=True)
class Zone:
    """One aerodynamic zone of the gust columns (seed Eqs. 33-35).

    Attributes
    ----------
    ids : tuple of int
        Box zone ids in this zone (empty: all boxes, or a ready Q_hG).
    x0 : float
        Reference point, m.
    """

    ids: tuple[int, ...]
    x0: float


def resolve_zones(model: Model, aero: AeroSet, settings: RfaSettings) -> tuple[Zone, ...]:
    """Return the zones and reference points an approximation uses.

    Raises
    ------
    ModelError
        Zones requested on a model without per-box data, an empty zone, or a
        ``zone_x0`` of the wrong length.
    """
    s = settings
    if s.zones is None:
        x0 = s.x0
        if x0 is None:
            x0 = model.gust_reference_x if model.gust_reference_x is not None else 0.0
        return (Zone(ids=(), x0=float(x0)),)
    if not aero.has_boxes:
        raise ModelError(f"rfa: aerodynamic zones need per-box data (Q_hj); aero set "
                         f"'{aero.label}' has a ready Q_hG only")
    # (a sorted set: numpy 2's np.unique imports numpy.ma, 20 ms of a state-space run)
    groups = (tuple((int(z),) for z in sorted(set(aero.zone.tolist()))) if s.zones == "model"
              else s.zones)
    if s.zone_x0 and len(s.zone_x0) != len(groups):
        raise ModelError(f"rfa: {len(s.zone_x0)} zone reference points for {len(groups)} zones")
    zones = []
    for i, g in enumerate(groups):
        mask = np.isin(aero.zone, g)
        if not mask.any():
            raise ModelError(f"rfa: zone {i} (box zone ids {list(g)}) has no boxes; the model "
                             f"has zone ids {sorted(set(aero.zone.tolist()))}")
        if s.zone_x0:
            x0 = s.zone_x0[i]
        else:
            act = mask & (aero.n_z != 0)
            x0 = float(aero.x_j[act if act.any() else mask].min())
        zones.append(Zone(ids=tuple(g), x0=float(x0)))
    return tuple(zones)


def model_tables(model: Model, aero: AeroSet, zones, k=None, outputs: bool = True):
    """[Q_hh Q_hc Q_hG] and [Q_yh Q_yc Q_yG] of a model at k (tabulated by default).

    A table without k = 0 gets its k = 0 value from the parity-respecting
    spline of :mod:`gustloads.aero`.

    Parameters
    ----------
    model : Model
    aero : AeroSet
    zones : sequence of Zone
    k : array_like, optional
        Reduced frequencies (default: the table, with 0 prepended if absent).
    outputs : bool
        Also build the output rows.

    Returns
    -------
    k : ndarray, shape (nk,)
    Q : ndarray, shape (nk, n, n + nc + nz)
    Q_y : ndarray, shape (nk, ny, n + nc + nz) or None
    """
    if k is None:
        k = aero.k if aero.k[0] == 0.0 else np.concatenate([[0.0], aero.k])
    k = np.asarray(k, float)
    L = model.reference_length
    w = interpolation_weights(aero.k, k, "spline", "error")
    n, nc, ny = model.n_modes, model.n_controls, model.n_outputs
    nk = k.size
    cols = [w.apply(aero.Q_hh)]
    if nc:
        cols.append(w.apply(aero.Q_hc))
    ycols = None
    if outputs:
        ycols = [w.apply(aero.Q_yh) if aero.Q_yh is not None else np.zeros((nk, ny, n), complex)]
        if nc:
            ycols.append(w.apply(aero.Q_yc) if aero.Q_yc is not None
                         else np.zeros((nk, ny, nc), complex))
    for z in zones:
        if aero.has_boxes:
            mask = _boxes(aero.zone, z.ids)
            cols.append(box_gust_column(w, aero.Q_hj[:, :, mask], aero.x_j[mask],
                                        aero.n_z[mask], z.x0, L)[:, :, None])
            if outputs:
                yg = (np.zeros((nk, ny), complex) if aero.Q_yj is None else
                      box_gust_column(w, aero.Q_yj[:, :, mask], aero.x_j[mask],
                                      aero.n_z[mask], z.x0, L))
                ycols.append(yg[:, :, None])
        else:
            xs = model.gust_reference_x if model.gust_reference_x is not None else aero.x0_G
            cols.append(ready_gust_column(w, aero.k, aero.Q_hG, aero.x0_G, xs, z.x0,
                                          L)[:, :, None])
            if outputs:
                yg = (np.zeros((nk, ny), complex) if aero.Q_yG is None else
                      ready_gust_column(w, aero.k, aero.Q_yG, aero.x0_G, xs, z.x0, L))
                ycols.append(yg[:, :, None])
    Q = np.concatenate(cols, axis=2)
    Qy = None if ycols is None else np.concatenate(ycols, axis=2)
    return k, Q, Qy


def _boxes(zone: np.ndarray, ids) -> np.ndarray | slice:
    """Return the boxes of zone ids ``ids``: a slice when consecutive, else a mask.

    All boxes when ``ids`` is empty. Through a slice the per-box tables are read as views,
    not copied.
    """
    if not ids:
        return slice(None)
    mask = np.isin(zone, ids)
    at = np.flatnonzero(mask)
    if at.size and at[-1] - at[0] + 1 == at.size:
        return slice(int(at[0]), int(at[-1]) + 1)
    return mask


def fit_model(model: Model, mach: float | None = None, settings: RfaSettings = RfaSettings(),
              *, outputs: bool = True, gust_columns: bool = True,
              mach_tolerance: float = 1e-6) -> RationalApproximation:
    """Rational approximation of a model's aerodynamics at one Mach number.

    Parameters
    ----------
    model : Model
    mach : float, optional
        Default: the model's first aero set.
    settings : RfaSettings
    outputs : bool
        Also fit the output rows (needed by :mod:`gustloads.statespace`).
    gust_columns : bool
        False: fit [Q_hh Q_hc] only (nz = 0), as the hybrid method needs.
    mach_tolerance : float

    Returns
    -------
    RationalApproximation
        Independent of V and q: reuse it for every flight condition at this Mach.
    """
    aero = model.aero[0] if mach is None else model.aero_for_mach(mach, mach_tolerance)
    zones = resolve_zones(model, aero, settings) if gust_columns else ()
    k, Q, Qy = model_tables(model, aero, zones, outputs=outputs)
    K = model.structure.K_hh
    scale = max(float(np.max(np.abs(K))), np.finfo(float).tiny)
    rigid = [j for j in range(model.n_modes)
             if max(np.max(np.abs(K[:, j])), np.max(np.abs(K[j]))) <= ZERO_COLUMN_TOL * scale]
    return fit_tables(k, Q, n_gust=len(zones), Q_out=Qy, settings=settings,
                      n_controls=model.n_controls, zone_x0=[z.x0 for z in zones],
                      zone_ids=[z.ids for z in zones], reference_length=model.reference_length,
                      mach=aero.mach, rigid_modes=rigid)
