"""First-order frequency-domain gust solver with transcendental aerodynamics.

The plant is kept in the first-order form of seed Eqs. (6)-(9), written in
descriptor form so that no inverse of M_hh is formed:

    s E X = A_na X - q A_1 (Q_hh(ik) S_h + Q_hc(ik) S_c) X - (q/V) A_1 Q_hG(ik) w_G

with E = diag(I, M_hh, ...), A_1 injecting generalized forces into the
momentum rows, S_h and S_c selecting xi and delta from the state vector X.
Eq. (30) is then solved batched over all frequencies,

    (i w E - A_na + q A_1 Q(ik) S) X(i w) = -(q/V) A_1 Q_hG(ik) w_G(i w),

and outputs are recovered from xi and delta (model file equations). The
closed loop (control laws) only adds rows and columns to E, A_na, A_1 and S;
see :mod:`gustloads.control`.

Only the n aerodynamic columns depend on frequency, so the solve itself is
done on the n x n system left after exact elimination of the other states
(:class:`ReducedSystem`): the kinematic rows v = i w xi in open loop,

    (-w^2 M_hh + i w B_hh + K_hh + q Q_hh(ik)) xi = -(q/V) Q_hG(ik) w_G,

and, in closed loop, also the actuator and controller states by a Schur
complement (:meth:`gustloads.control.ClosedLoopSystem.reduced`). Frequencies
where the reduced system is singular or ill-conditioned are re-solved on the
full first-order system, so the result and the singularity verdict are the
full system's.
"""

from __future__ import annotations

import functools
import math
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from gustloads import buffers, rigid
from gustloads.aero import (
    InterpolatedAero,
    complex_block,
    interpolate_aero,
    interpolation_weights,
)
from gustloads.buffers import is_kept as _is_kept
from gustloads.buffers import scratch as _scratch
from gustloads.directions import along, axes_needed
from gustloads.errors import SolveError
from gustloads.gusts import gust_psd, one_minus_cosine_transform
from gustloads.jobs import DiscreteGust, FlightCondition, SolverSettings
from gustloads.model import Model
from gustloads.stats import (
    Peaks,
    Turbulence,
    bandlimited_peaks,
    output_covariance,
    segment_extremes,
    turbulence_stats,
    values_at_times,
)

COND_LIMIT = 1e13
"""Above this 2-norm condition number the system at a frequency is treated as singular."""
ZERO_FREQUENCY_EPS = 1e-4
"""The w = 0 limit is extrapolated from w = eps*w1 and 2*eps*w1 (w1: first grid step)."""
DRIFT_RATIO = 1.5
"""|H(eps)| / |H(2 eps)| above which an output diverges as w -> 0 (rigid-body drift: a 1/w
pole gives 2, a finite limit 1 or less); such an output has no finite transient response."""
TAIL_TOLERANCE = 1e-3
"""Largest |y| over the last tenth of the time window, relative to the peak, before the
window is doubled (wrap-around guard)."""
MAX_WINDOW_DOUBLINGS = 6
START_SHIFT = 0.5
"""A doubling of a tail told to be a wrapped precursor (:func:`diagnose_window`) starts the
window this fraction of the window earlier (unless the deck sets ``t_before_s``) and ends it
as much later: the response before the gust meets the first box is the interpolated
aerodynamics' non-causal precursor, and the periodic transform wraps the part before the
window's start into its last tenth, where no later end can lower it."""
MAX_TRANSFORM_POINTS = 1 << 20
"""Frequencies of one discrete-gust transform at most (fmax_hz x window + 1; one
frequency response solve each): a deck's time window or bandwidth beyond it is refused
before anything is allocated, and the automatic doublings stop there."""
OVERSAMPLE = 8
"""Samples per Nyquist sample of the transform of kept time histories (plots, files)."""
PEAK_OVERSAMPLE = 2
"""Samples per Nyquist sample of the transform the peaks are found on (refined between
samples on the band-limited interpolant, :func:`gustloads.stats.bandlimited_peaks`)."""
TRANSFORM_BLOCK_BYTES = 1 << 25
"""Spectra and time histories of one batched inverse transform, about 32 MB."""
TRANSFORM_CHUNK_BYTES = 3 << 19
"""Spectra and samples transformed at a time within a block, about 1.5 MB (this host's cache
is 2 MB per core): each part's samples are read by the peak search's first pass while in
cache, and the spectra's buffer stays there (a seventh less time than one transform of the
block and two passes over its samples, measured on the GTA's 45 gusts x 14 outputs)."""
GUST_VELOCITY_OUTPUT = ("gust_velocity", "m/s")
"""A pseudo-output appended to every model's outputs: the gust velocity at x0."""


@dataclass(frozen=True)
class FirstOrderSystem:
    """A descriptor system with aerodynamic feedback through the modes.

    Implements :class:`gustloads.system.AeroelasticSystem`.

    Attributes
    ----------
    E, A_na : ndarray, shape (ns, ns)
        Mass-like and constant (non-aerodynamic) system matrices.
    A_1 : ndarray, shape (ns, n)
        Where generalized forces enter.
    S_h : ndarray, shape (n, ns)
        Selects xi from X.
    S_c : ndarray, shape (nc, ns) or None
        Selects delta from X (None: surfaces held at zero; driven surfaces
        are the closed loop's, :class:`gustloads.control.ClosedLoopSystem`).
    state_names : tuple of str
    second_order : tuple of ndarray, optional
        (M_hh, B_hh, K_hh) when the system is the open-loop plant
        ``{xi, s xi}`` of these matrices (:func:`open_loop_plant`): the solver
        then eliminates the kinematic rows exactly.
    """

    E: np.ndarray
    A_na: np.ndarray
    A_1: np.ndarray
    S_h: np.ndarray
    S_c: np.ndarray | None
    state_names: tuple[str, ...] = field(default=())
    second_order: tuple | None = None

    @property
    def ns(self) -> int:
        """Number of states."""
        return self.E.shape[0]

    def assemble_matrices(self, model: Model, ia: InterpolatedAero, omega, q, V):
        """Batched (i w E - A(i w)), shape (nf, ns, ns), and gust right-hand side (nf, ns)."""
        Qs = ia.Q_hh @ self.S_h  # (nf, n, ns)
        if self.S_c is not None and ia.Q_hc is not None:
            Qs = Qs + ia.Q_hc @ self.S_c
        Z = (1j * omega)[:, None, None] * self.E - self.A_na + q * (self.A_1 @ Qs)
        rhs = -(q / V) * (ia.Q_hG @ self.A_1.T)
        return Z, rhs

    def xi_delta(self, X):
        """Xi (nf, n) and deflection, rate, acceleration (nf, nc) from the states."""
        z = np.zeros((X.shape[0], 0), X.dtype)
        return X @ self.S_h.T, z, z, z

    def reduced(self, model: Model, ia: InterpolatedAero, omega, q, V, rhs: bool = True,
                det: bool = True):
        """Return the n x n system after elimination of v = i w xi, or None (no ``second_order``).

        With E = diag(I, M), det(i w E - A(i w)) = det(-w^2 M + i w B + K + q Q_hh)
        exactly (Schur complement of the s I block, s^n det(X) = det(s X)).
        """
        if self.second_order is None or self.S_c is not None:
            return None
        M, B, K = self.second_order
        Z = modal_matrix(ia, M, B, K, omega, q)
        b = -(q / V) * ia.Q_hG if rhs else None
        nf = omega.size

        def recover(xi):
            z = np.zeros((nf, 0), complex)
            return xi, z, z, z

        return ReducedSystem(Z=Z, rhs=b, recover=recover, log_det_rest=None)


@dataclass(frozen=True)
class ReducedSystem:
    """The per-frequency system in the modal coordinates alone.

    Attributes
    ----------
    Z : ndarray, shape (nf, n, n), complex, or None
        None when ``update`` holds it (a closed loop's responses alone,
        ``reduced(..., det=False)``): :meth:`matrix` forms the rows asked for.
    rhs : ndarray, shape (nf, n), complex, or None
        Per unit gust velocity at x0.
    recover : callable
        xi (nf, n) -> (xi, delta, rate, acc), as ``xi_delta`` of the full system.
    log_det_rest : ndarray, shape (nf,), complex, or None
        log det(full) - log det Z (mod 2 pi i): the eliminated blocks'
        share of the first-order determinant (None: zero, or not computed when
        ``reduced(..., det=False)`` was asked for the responses alone).
    update : LowRankUpdate, optional
        Z and rhs as a low-rank update of the open-loop plant's (a closed loop):
        the solver then reuses the open-loop factorisation (:func:`_low_rank_solve`).
    """

    Z: np.ndarray | None
    rhs: np.ndarray | None
    recover: Callable
    log_det_rest: np.ndarray | None
    update: LowRankUpdate | None = None

    def matrix(self, idx=slice(None)) -> np.ndarray:
        """Z at the frequencies ``idx``, shape (k, n, n).

        A new array when formed from ``update``.
        """
        if self.Z is not None:
            return self.Z[idx]
        up = self.update
        return up.Z0[idx] + up.U[idx] @ up.W[idx]


@dataclass(frozen=True)
class LowRankUpdate:
    """A reduced closed loop as an update of the open-loop modal system.

    Z = Z0 + B_s R W and rhs = b0 + B_s R g, with B_s the columns of
    :func:`surface_columns` (where the surfaces' deflections and accelerations force
    the modes), R the loop's map from the sensors to them and W the sensors' rows in xi;
    U = B_s R.

    Attributes
    ----------
    Z0 : ndarray, shape (nf, n, n), complex
        The open-loop modal matrix, :func:`modal_matrix`'s own (shared) array.
    b0 : ndarray, shape (nf, n), complex
        The open-loop gust right-hand side, -(q/V) Q_hG.
    R : ndarray, shape (nf, p, r), complex
        Rows in the order of :func:`surface_columns`.
    W : ndarray, shape (nf, r, n), complex
    g : ndarray, shape (nf, r), complex
    U : ndarray, shape (nf, n, r), complex
        B_s R (the closed loop's G_s R).
    """

    Z0: np.ndarray
    b0: np.ndarray
    R: np.ndarray
    W: np.ndarray
    g: np.ndarray
    U: np.ndarray


def surface_selection(model: Model, ia: InterpolatedAero) -> tuple[np.ndarray, np.ndarray]:
    """Surfaces whose Q_hc and M_hc columns are not identically zero, (indices, indices).

    The others force no mode: a law driving them adds exactly nothing to Z. Kept per
    array (the interpolated Q_hc of a grid serves every law and count of it).
    """
    out = []
    for a, axes in ((ia.Q_hc, (0, 1)),
                    (None if model.controls is None else model.controls.M_hc, (0,))):
        if a is None:
            out.append(np.zeros(0, int))
            continue
        key = ("live", id(a))
        hit = _LIVE.get(key, a)
        if hit is None:
            hit = _LIVE.put(key, a, _live_surfaces(a, ia.hc_cols) if a.ndim == 3
                            else np.flatnonzero(np.any(a != 0, axis=axes)))
        out.append(hit)
    return out[0], out[1]


def _live_surfaces(Q_hc, cols) -> np.ndarray:
    """Columns of an interpolated Q_hc (nf, n, nc) not identically zero, as indices.

    Only the table's live columns ``cols`` (None: all) can be (the others interpolate to
    zeros exactly), and a column whose first frequencies are not all zero is live without
    a look at the rest.
    """
    live = []
    for j in range(Q_hc.shape[2]) if cols is None else cols.tolist():
        col = Q_hc[:, :, j]
        if np.any(col[:4]) or np.any(col):
            live.append(j)
    return np.array(live, int)


def surface_columns(model: Model, ia: InterpolatedAero, q: float) -> np.ndarray:
    """[q Q_hc, M_hc] on the surfaces of :func:`surface_selection`, shape (nf, n, p).

    G_s sigma = q Q_hc delta + M_hc s^2 delta: where the surfaces force the modes.
    """
    hc, mc = surface_selection(model, ia)
    nf, n = ia.Q_hG.shape
    cols = []
    if hc.size:
        cols.append(q * ia.Q_hc[:, :, hc])
    if mc.size:
        cols.append(np.broadcast_to(model.controls.M_hc[:, mc].astype(complex),
                                    (nf, n, mc.size)))
    return np.concatenate(cols, axis=2) if cols else np.zeros((nf, n, 0), complex)


def modal_matrix(ia: InterpolatedAero, M, B, K, omega, q) -> np.ndarray:
    """-w^2 M + i w B + K + q Q_hh(ik), shape (nf, n, n), from interpolated aerodynamics.

    With Q_hh left lazy (``interpolate_aero(..., lazy_hh=True)``), the
    interpolation of Q_hh and the structural terms are one real product
    [q W_re, q W_im, 1, -w^2, w] @ [blocks of Q_hh, K, M, B], written as
    complex.

    Parameters
    ----------
    ia : InterpolatedAero
    M, B, K : ndarray, shape (n, n), real
    omega : ndarray, shape (nf,)
    q : float

    Returns
    -------
    ndarray, shape (nf, n, n), complex, read-only
        Shared with later calls of the same arguments in this process (the control
        laws of a flight condition and its stability count ask for the same matrices).
    """
    w = np.asarray(omega, float)
    key = (id(ia), id(M), id(B), id(K), float(q), w.tobytes())
    hit = _MODAL_CACHE.get(key, ia, (M, B, K))
    if hit is not None:
        return hit
    if ia.Q_hh is not None:
        Z = dynamic_stiffness(M, B, K, ia.Q_hh, w, q)
    else:
        n = K.shape[0]
        tab = np.vstack([complex_block(ia.Q_hh_table.reshape(-1, n * n)),
                         _structure_block(M, B, K)])
        wts = np.hstack([q * ia.weights.both, np.ones((w.size, 1)), -(w**2)[:, None],
                         w[:, None]])
        Z = (wts @ tab).view(complex).reshape(w.size, n, n)
    Z.setflags(write=False)
    if w.size < _MODAL_CACHE_MIN:  # the w -> 0 points, refinements: not worth a slot
        return Z
    return _MODAL_CACHE.put(key, ia, Z, (M, B, K))


_MODAL_CACHE_MIN = 64
"""Frequencies below which :func:`modal_matrix` does not keep its result."""


def _structure_block(M, B, K) -> np.ndarray:
    """[K; M; B] as rows of interleaved (Re, Im) columns, shape (3, 2 n^2).

    [1, -w^2, w] @ block, viewed as complex, is K - w^2 M + i w B: one real
    product writes the complex matrices (no strided .real/.imag arithmetic).
    """
    n = K.shape[0]
    blk = np.zeros((3, n * n, 2))
    blk[0, :, 0] = K.ravel()
    blk[1, :, 0] = M.ravel()
    blk[2, :, 1] = B.ravel()
    return blk.reshape(3, -1)


def _with_hh(ia: InterpolatedAero) -> InterpolatedAero:
    """``ia`` with Q_hh interpolated, for the full first-order matrices."""
    return ia if ia.Q_hh is not None else replace(ia, Q_hh=ia.hh())


def dynamic_stiffness(M, B, K, Q_hh, omega, q) -> np.ndarray:
    """-w^2 M + i w B + K + q Q_hh(ik), shape (nf, n, n).

    Parameters
    ----------
    M, B, K : ndarray, shape (n, n), real
    Q_hh : ndarray, shape (nf, n, n), complex
    omega : ndarray, shape (nf,)
    q : float
    """
    w = np.asarray(omega, float)
    n = K.shape[0]
    S = (np.stack([np.ones_like(w), -w**2, w], axis=1) @ _structure_block(M, B, K))
    S = S.view(complex).reshape(w.size, n, n)
    S += q * Q_hh
    return S


def open_loop_plant(model: Model) -> FirstOrderSystem:
    """First-order open-loop plant of seed Eq. (6), states {xi, s xi}.

    Parameters
    ----------
    model : Model

    Returns
    -------
    FirstOrderSystem
        ns = 2n; control surfaces are held (delta = 0). One object per structure in
        this process (its arrays read-only): every open-loop response and stability
        count asks for it.
    """
    st = model.structure
    key = ("plant", id(st), id(st.M_hh), id(st.B_hh), id(st.K_hh), tuple(st.mode_names))
    hit = _RIGID.get(key, st)
    if hit is not None:
        return hit
    n = st.n
    I = np.eye(n)
    Z = np.zeros((n, n))
    E = np.block([[I, Z], [Z, st.M_hh]])
    A_na = np.block([[Z, I], [-st.K_hh, -st.B_hh]])
    A_1 = np.vstack([Z, I])
    S_h = np.hstack([I, Z])
    names = tuple(st.mode_names) + tuple("d/dt " + m for m in st.mode_names)
    for a in (E, A_na, A_1, S_h):
        a.setflags(write=False)
    return _RIGID.put(key, st, FirstOrderSystem(E=E, A_na=A_na, A_1=A_1, S_h=S_h, S_c=None,
                                                state_names=names,
                                                second_order=(st.M_hh, st.B_hh, st.K_hh)))


@dataclass(frozen=True)
class FrequencyResponse:
    """Output and modal frequency responses per unit gust velocity at x0.

    Attributes
    ----------
    omega : ndarray, shape (nf,), rad/s
    H : ndarray, shape (nf, ny + 1), complex
        Outputs (model outputs then the gust velocity), output units per m/s.
    xi : ndarray, shape (nf, n), complex
        Modal coordinates per m/s.
    x0 : float
        Gust reference point of the response, m.
    V : float
        True airspeed, m/s.
    drift : ndarray, shape (ny + 1,), bool
        Outputs that diverge as w -> 0 (no finite transient response).
    n_extrapolated : int
    max_condition : float
    warnings : tuple of str
    axes : dict, optional
        The per-axis responses this one was combined from (``{"vertical": ...,
        "lateral": ...}``, :func:`gustloads.directions.along`), when a group of
        gusts on several axes returns one of them.
    """

    omega: np.ndarray
    H: np.ndarray
    xi: np.ndarray
    x0: float
    V: float
    drift: np.ndarray
    n_extrapolated: int
    max_condition: float
    warnings: tuple[str, ...]
    axes: dict | None = field(default=None, compare=False, repr=False)

    def shifted(self, x0: float) -> np.ndarray:
        """H referenced to another gust reference point (a pure time shift), (nf, ny+1)."""
        ph = np.exp(1j * self.omega * (x0 - self.x0) / self.V)
        H = self.H * ph[:, None]
        H[:, -1] = 1.0  # the gust velocity is always taken at the reference point
        return H


def _outputs(model: Model, parts, ia: InterpolatedAero, omega, q, V, gust: bool = False):
    """Return the outputs per unit gust velocity, (nf, ny + 3 nc), and xi (nf, n).

    ``parts`` is (xi, delta, rate, acc) as ``xi_delta`` returns them. Model
    outputs (model file equation, accelerations as -w^2 xi), then each
    surface's deflection, rate and acceleration (zero when no control law
    drives it); with ``gust``, one more column of ones (the gust velocity,
    :data:`GUST_VELOCITY_OUTPUT`).
    """
    out = model.outputs
    xi, delta, rate, acc = parts
    nf, n = xi.shape
    nc = model.n_controls
    ny = out.D0.shape[0]
    powers, D = _output_map(out)
    # (D0 + s D1 + s^2 D2) xi as one product of the powers whose matrices are not zero
    if powers == (0,):
        X = xi
    else:
        X = np.empty((nf, len(powers), n), complex)
        for i, p in enumerate(powers):
            if p == 0:
                X[:, i] = xi
            elif p == 1:
                np.multiply(xi, (1j * omega)[:, None], out=X[:, i])
            else:
                np.multiply(xi, -(omega * omega)[:, None], out=X[:, i])
        X = X.reshape(nf, -1)
    # the outputs written into their columns of the result (no copy of y)
    res = np.empty((nf, ny + 3 * nc + int(gust)), complex)
    y = res[:, :ny]
    if powers:
        np.matmul(X, D, out=y)
    else:
        y[...] = 0.0
    # batched products as matmul (about twice as fast as einsum at these sizes), on the
    # rows of the aerodynamic tables that are not zero (the others add zero exactly)
    if ia.Q_yh is not None:
        a, b = _row_run(ia.yh_rows, ny)  # the other rows of Q_yh are zero exactly
        if b > a:
            y[:, a:b] += q * (ia.Q_yh[:, a:b] @ xi[..., None])[..., 0]
    if delta.shape[1]:
        if out.D2c is not None:
            y += acc @ out.D2c.T
        if ia.Q_yc is not None:
            # the surfaces no law drives have delta = 0 exactly: their columns add nothing
            live = np.flatnonzero(np.any(delta != 0, axis=0))
            a, b = _row_run(ia.yc_rows, ny)
            if live.size == 1 and b > a:
                j = int(live[0])
                y[:, a:b] += q * (ia.Q_yc[:, a:b, j] * delta[:, j, None])
            elif live.size and b > a:
                y[:, a:b] += q * (ia.Q_yc[:, a:b] @ delta[..., None])[..., 0]
        for i, a in enumerate((delta, rate, acc)):  # per surface: deflection, rate, acceleration
            res[:, ny + i:ny + 3 * nc:3] = a
    else:
        res[:, ny:ny + 3 * nc] = 0.0
    if ia.Q_yG is not None:
        y += (q / V) * ia.Q_yG
    if gust:
        res[:, -1] = 1.0
    return res, xi


def _row_run(rows, m: int) -> tuple[int, int]:
    """Return the range [a, b) that holds the row indices ``rows`` (None: every row of m)."""
    if rows is None:
        return 0, m
    if rows.size == 0:
        return 0, 0
    return int(rows[0]), int(rows[-1]) + 1


def _output_map(out) -> tuple[tuple[int, ...], np.ndarray]:
    """Return the powers p of s with D_p not zero, and [D_p^T ...] stacked, (len n, ny).

    Once per outputs object (read-only): most models' outputs are displacements or
    accelerations alone, and a zero matrix's product is skipped.
    """
    key = ("outputs", id(out), id(out.D0), id(out.D1), id(out.D2))
    hit = _OUTPUT_MAPS.get(key, out)
    if hit is None:
        mats = [(p, d) for p, d in enumerate((out.D0, out.D1, out.D2)) if np.any(d != 0)]
        D = (np.vstack([d.T for _, d in mats]).astype(complex) if mats
             else np.zeros((0, out.D0.shape[0]), complex))
        D.setflags(write=False)
        hit = _OUTPUT_MAPS.put(key, out, (tuple(p for p, _ in mats), D))
    return hit


def condition_numbers(Z) -> np.ndarray:
    """2-norm condition numbers of a stack of matrices after row and column equilibration.

    States mix units (m, rad, rad/s, controller signals), so the raw
    condition number mostly measures scaling; equilibrated, it measures
    nearness to singularity.

    Parameters
    ----------
    Z : ndarray, shape (nf, ns, ns)

    Returns
    -------
    ndarray, shape (nf,)
    """
    rmax = np.abs(Z).max(axis=2)
    r = np.where(rmax > 0, 1.0 / np.where(rmax > 0, rmax, 1.0), 1.0)
    Zs = Z * r[:, :, None]
    cmax = np.abs(Zs).max(axis=1)
    c = np.where(cmax > 0, 1.0 / np.where(cmax > 0, cmax, 1.0), 1.0)
    Zs = Zs * c[:, None, :]
    sv = np.linalg.svd(Zs, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(sv[:, -1] > 0, sv[:, 0] / sv[:, -1], np.inf)


def solve_with_condition(Z, rhs):
    """Solve a stack of systems by LU and estimate each one's condition number.

    Rows and columns are equilibrated first (states mix units), then each
    system is solved by LU (numpy) and its 1-norm condition number is
    ||Z_s||_1 ||Z_s^-1||_1, exact (LAPACK's gecon estimates it from below; numpy
    alone keeps scipy off the run's path: this runs at w = 0 of every response).

    Parameters
    ----------
    Z : ndarray, shape (nf, ns, ns), complex
    rhs : ndarray, shape (nf, ns), complex

    Returns
    -------
    X : ndarray, shape (nf, ns), complex
        NaN where the matrix is exactly singular.
    cond : ndarray, shape (nf,)
        inf where exactly singular.
    """
    nf, ns, _ = Z.shape
    rmax = np.abs(Z).max(axis=2)
    r = np.where(rmax > 0, 1.0 / np.where(rmax > 0, rmax, 1.0), 1.0)  # zero rows stay
    Zs = Z * r[:, :, None]
    cmax = np.abs(Zs).max(axis=1)
    c = np.where(cmax > 0, 1.0 / np.where(cmax > 0, cmax, 1.0), 1.0)
    Zs = Zs * c[:, None, :]
    bs = rhs * r
    X = np.empty((nf, ns), complex)
    cond = np.empty(nf)
    for i in range(nf):
        a = Zs[i]
        try:
            inv = np.linalg.inv(a)
            x = np.linalg.solve(a, bs[i])
        except np.linalg.LinAlgError:  # an exactly zero pivot
            X[i] = np.nan
            cond[i] = np.inf
            continue
        X[i] = x * c[i]
        cond[i] = np.abs(a).sum(axis=0).max() * np.abs(inv).sum(axis=0).max()
        if not np.isfinite(cond[i]):
            cond[i] = np.inf
    return X, cond


_GOLDEN = 0.6180339887498949


def _probe(n: int) -> np.ndarray:
    """Return the fixed probe vector of the condition estimate, shape (n,).

    Unimodular with quasi-random phases (golden-ratio sequence), so that no
    structured null vector is orthogonal to it by accident.
    """
    return np.exp(2j * np.pi * ((np.arange(n) * _GOLDEN) % 1.0))


def _equilibration(Z, keep: bool = False):
    """Row and column scales r, c (nf, n) and ||diag(r) Z diag(c)||_1, shape (nf,).

    Rows, then columns, scaled to unit 1-norm (two batched matrix-vector
    products on |Z|: cheaper than max-abs reductions and as good a
    scaling), so the scaled matrix's 1-norm is 1 unless a column is all
    zero. All-zero rows and columns keep a unit scale. With ``keep``, |Z|
    (nf, n, m) and its row sums (nf, n) follow (:func:`_low_rank_solve` bounds
    a closed loop's from them).
    """
    nf, n, m = Z.shape
    A = np.abs(Z)
    rs = (A.reshape(nf * n, m) @ np.ones(m)).reshape(nf, n)  # one product: rows of all
    r = 1.0 / np.where(rs > 0, rs, 1.0)
    cs = (r[:, None, :] @ A)[:, 0]  # column sums of |R Z|
    c = 1.0 / np.where(cs > 0, cs, 1.0)
    return (r, c, _row_max(cs * c)) + ((A, rs) if keep else ())


def _row_max(a) -> np.ndarray:
    """Maxima over axis 1 of a real (nf, n) array, shape (nf,) (columnwise for short rows)."""
    if a.shape[1] == 0 or a.shape[1] > 32:
        return a.max(axis=1)
    out = a[:, 0].copy()
    for j in range(1, a.shape[1]):
        np.maximum(out, a[:, j], out=out)
    return out


def _row_sums(a) -> np.ndarray:
    """Sum a real (nf, n) or (nf, n, m) array over axis 1: shape (nf,) or (nf, m).

    As a product with ones: numpy's reductions over short rows cost several times more.
    """
    return np.ones(a.shape[1]) @ a if a.ndim == 3 else a @ np.ones(a.shape[1])


_SOLVE_CHUNK_ELEMENTS = 65536
"""Matrix entries per block of frequencies in :func:`solve_batched` (about 1 MB)."""


def solve_batched(Z, rhs, overwrite: bool = False, extra=None):
    """Solve a stack of small systems by batched LU, with a condition estimate.

    One batched LAPACK gesv on the row-equilibrated matrices solves the
    right-hand side together with a fixed probe vector p. With Z_s = R Z C
    the row and column equilibrated matrix, the estimate is

        cond_1(Z_s) ~= ||Z_s||_1 max(||Z_s^-1 p||_1 / ||p||_1, ||Z_s^-1 R b||_1 / ||R b||_1):

    like LAPACK's gecon, a lower bound on the 1-norm condition number
    (||Z_s^-1||_1 >= ||Z_s^-1 v||_1 / ||v||_1 for any v), here within a
    factor of about n of it (|p_j| = 1), at the cost of one more pair of
    triangular solves per matrix instead of gecon's iterations. Near a
    singular matrix, Z_s^-1 p is dominated by the near-null direction, so
    the estimate grows with the true condition number. An exactly singular
    matrix makes its block fall back to :func:`solve_with_condition`. Blocks
    of about 1 MB of matrices keep the passes in cache.

    Parameters
    ----------
    Z : ndarray, shape (nf, n, n), complex
    rhs : ndarray, shape (nf, n), complex
    overwrite : bool
        Scale Z's rows in place (saves a copy of the stack).
    extra : ndarray, shape (nf, n, p), complex, optional
        More right-hand sides, solved in the same call (:func:`_low_rank_solve`).

    Returns
    -------
    X : ndarray, shape (nf, n), complex
    cond : ndarray, shape (nf,)
    aux : tuple, only with ``extra``
        (Z^-1 extra (nf, n, p), Z^-1 u (nf, n), u (nf, n), |Z| (nf, n, n), its row
        sums (nf, n)) with u = R^-1 p, the probe in Z's own rows (R the row
        equilibration, :func:`_equilibration`); None where a block was exactly
        singular.
    """
    nf, n, _ = Z.shape
    step = max(128, _SOLVE_CHUNK_ELEMENTS // max(1, n * n))
    if nf > step:  # in cache-sized blocks of frequencies
        X = np.empty((nf, n), complex)
        cond = np.empty(nf)
        aux = None  # the blocks' aux written into place (no concatenation of copies)
        for a in range(0, nf, step):
            got = solve_batched(Z[a:a + step], rhs[a:a + step], overwrite,
                                None if extra is None else extra[a:a + step])
            X[a:a + step], cond[a:a + step] = got[:2]
            if extra is None or (a and aux is None):
                continue
            if got[2] is None:
                aux = None
                continue
            if not a:
                aux = tuple(np.empty((nf,) + c.shape[1:], c.dtype) for c in got[2])
            for dst, c in zip(aux, got[2]):
                dst[a:a + step] = c
        return (X, cond) if extra is None else (X, cond, aux)
    if nf == 0:
        out = np.zeros((0, n), complex), np.zeros(0)
        return out if extra is None else out + ((np.zeros((0, n, extra.shape[2]), complex),
                                                 np.zeros((0, n), complex),
                                                 np.zeros((0, n), complex),
                                                 np.zeros((0, n, n)), np.zeros((0, n))),)
    r, c, anorm, *kept = _equilibration(Z, keep=extra is not None)
    ne = 0 if extra is None else extra.shape[2]
    # the right-hand sides as rows (contiguous writes), passed as columns: LAPACK's
    # column-major copy of each system reads them as they lie
    bt = np.empty((nf, 2 + ne, n), complex)
    np.multiply(rhs, r, out=bt[:, 0])
    bt[:, 1] = _probe(n)
    if ne:
        np.multiply(extra.transpose(0, 2, 1), r[:, None, :], out=bt[:, 2:])
    b = bt.transpose(0, 2, 1)
    if overwrite and Z.flags.c_contiguous and Z.flags.writeable:
        Zr = Z
        Zr.view(float).reshape(nf, n, 2 * n)[...] *= r[:, :, None]  # contiguous real multiply
    else:
        Zr = Z * r[:, :, None]
    try:
        Y = np.linalg.solve(Zr, b)
    except np.linalg.LinAlgError:  # an exactly singular matrix: per frequency, flagged
        out = solve_with_condition(Zr, b[:, :, 0])
        return out if extra is None else out + (None,)
    # Z_s^-1 v = C^-1 (R Z)^-1 v
    vn = _row_sums(np.abs(b[:, :, :2]))
    with np.errstate(divide="ignore", invalid="ignore"):
        yn = ((1.0 / c)[:, None, :] @ np.abs(Y[:, :, :2]))[:, 0]  # ||C^-1 y||_1 per column
        ratio = yn / np.where(vn > 0, vn, np.inf)
        cond = anorm * ratio.max(axis=1)
    cond[~np.isfinite(cond)] = np.inf
    if extra is None:
        return Y[:, :, 0], cond
    return Y[:, :, 0], cond, (Y[:, :, 2:], Y[:, :, 1], _probe(n)[None, :] / r, *kept)


LOW_RANK_BACKWARD_TOL = 1e-14
"""Largest normwise backward error ||R (Z x - b)||_1 / (||Z_s||_1 ||C^-1 x||_1 + ||R b||_1)
(equilibrated) of a closed-loop solution from the open-loop factorisation before its
frequency is solved by LU of its own (LU itself gives about 1e-16)."""
_LOW_RANK_MIN = 64
"""Frequencies below which a closed loop is solved by LU of its own (as :func:`modal_matrix`
keeps no smaller grids, there is no shared open-loop solve to reuse)."""


def _open_solve(model: Model, ia: InterpolatedAero, Z0, b0, q: float, V: float, o: int):
    """Return the open-loop solve a closed loop reuses: (x, cond) + :func:`solve_batched`'s aux.

    The aux is (Z0^-1 B_s, Z0^-1 u, u, |Z0|, the row sums of |Z0|): the surfaces'
    columns solved, the probe, and what bounds a closed loop's equilibration.

    Solved once per grid in this process, with the surfaces' columns B_s
    (:func:`surface_columns`) as more right-hand sides: the open-loop job of a flight
    condition makes it, and each of its closed loops reuses it. None where the grid is
    too small to be kept, or a matrix is exactly singular.
    """
    if Z0.shape[0] - o < _LOW_RANK_MIN or Z0.flags.writeable or model.controls is None:
        return None
    key = ("open", id(Z0), id(ia), id(model.controls), float(q), float(V), o)
    hit = _OPEN_SOLVES.get(key, Z0, (model.controls,))
    if hit is not None and hit[0]() is ia:
        return hit[1]
    x, cond, aux = solve_batched(Z0[o:], b0[o:], extra=surface_columns(model, ia, q)[o:])
    val = None if aux is None else (x, cond) + aux
    _OPEN_SOLVES.put(key, Z0, (weakref.ref(ia), val), (model.controls,))
    return val


def _low_rank_solve(red: ReducedSystem, up: LowRankUpdate, base, o: int):
    """Solve a closed loop from the open-loop solve (Woodbury), with its condition estimate.

    With Z = Z0 + U W (U = B_s R, r = the sensors' count) and the open-loop
    solutions P = Z0^-1 U, x0 = Z0^-1 rhs,

        x = x0 - P (I + W P)^-1 W x0,

    per frequency O(n p r) work instead of an LU. Each solution is checked by its
    backward error on the closed loop (:data:`LOW_RANK_BACKWARD_TOL`); a frequency
    that fails it (a closed loop much better conditioned than the open loop, or
    I + W P nearly singular) is solved by LU of its own. Z itself is not formed: the
    residual is Z0 x + U (W x) - rhs, and the backward error and the condition
    estimate (:func:`solve_batched`'s, with the open loop's probe direction u in place
    of p) are taken in the equilibration of the entrywise bound |Z| <= |Z0| + |U||W|
    (its row sums, then its column sums after the row scaling: upper bounds of Z's
    own, equal where |Z0 + U W| = |Z0| + |U||W| entrywise; the scaled norm is then
    at most one, an upper bound of ||R Z C||_1, so the backward error is understated
    by at most the bound's slack).
    """
    xb, _, YB, yu, u, A0, rs0 = base
    R, W, g, U = up.R[o:], up.W[o:], up.g[o:], up.U[o:]
    Z0, rhs = up.Z0[o:], red.rhs[o:]
    nf, n = xb.shape
    nr = W.shape[1]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if nr == 1:  # one sensor: P a vector per frequency, I + W P a scalar
            p = YB[:, :, 0] * R[:, 0, 0, None]
            for j in range(1, R.shape[1]):
                p += YB[:, :, j] * R[:, j, 0, None]
            x0 = xb + p * g[:, 0, None]
            w = W[:, 0]
            s11 = 1.0 + np.einsum("fj,fj->f", w, p)
            x = x0 - p * (np.einsum("fj,fj->f", w, x0) / s11)[:, None]
            z = yu - p * (np.einsum("fj,fj->f", w, yu) / s11)[:, None]
            Wx = np.einsum("fj,fj->f", w, x)[:, None]
        else:
            P = YB @ R  # (nf, n, r)
            x0 = xb + (P @ g[..., None])[..., 0]
            S = np.eye(nr) + W @ P  # (nf, r, r)
            try:
                t = np.linalg.solve(S, np.stack([(W @ x0[..., None])[..., 0],
                                                 (W @ yu[..., None])[..., 0]], axis=2))
            except np.linalg.LinAlgError:
                t = np.full((nf, nr, 2), np.nan, complex)
            x = x0 - (P @ t[:, :, :1])[..., 0]
            z = yu - (P @ t[:, :, 1:])[..., 0]
            Wx = (W @ x[..., None])[..., 0]
        aU, aW = np.abs(U), np.abs(W)
        rs = rs0 + (aU[:, :, 0] * _row_sums(aW[:, 0])[:, None] if nr == 1
                    else (aU @ _row_sums(aW.transpose(0, 2, 1))[..., None])[..., 0])
        r = 1.0 / np.where(rs > 0, rs, 1.0)
        cs = (r[:, None, :] @ A0)[:, 0]
        for k in range(nr):
            cs += _row_sums(r * aU[:, :, k])[:, None] * aW[:, k]
        c = 1.0 / np.where(cs > 0, cs, 1.0)
        anorm = _row_max(cs * c)
        ci = 1.0 / c
        # the residual Z0 x + U (W x) - rhs (rhs = b0 + U g holds the loop's own gust term)
        resid = (Z0 @ x[..., None])[..., 0] - rhs
        for k in range(nr):
            resid += U[:, :, k] * Wx[:, k, None]
        res = _row_sums(np.abs(resid * r))
        xn = _row_sums(np.abs(x) * ci)
        bn = _row_sums(np.abs(rhs * r))
        eta = res / (anorm * xn + bn)
        un = _row_sums(np.abs(u * r))
        cond = anorm * np.maximum(xn / np.where(bn > 0, bn, np.inf),
                                  _row_sums(np.abs(z) * ci) / np.where(un > 0, un, np.inf))
    cond[~np.isfinite(cond)] = np.inf
    # (xn is finite exactly where every entry of x is: the column weights are positive)
    redo = np.flatnonzero(~(eta <= LOW_RANK_BACKWARD_TOL) | ~np.isfinite(xn))
    if redo.size:
        x[redo], cond[redo] = solve_batched(red.matrix(redo + o), rhs[redo], overwrite=True)
    return x, cond


def _aero_rows(ia: InterpolatedAero, idx) -> InterpolatedAero:
    """Return the interpolated aerodynamics at a subset of the frequencies, Q_hh included."""
    return _with_hh(ia.rows(idx))


def _full_solve(model: Model, system, ia: InterpolatedAero, omega, idx, q, V, owner=None):
    """States (as ``xi_delta``) and condition numbers at frequencies ``idx``, full system.

    A single frequency (w = 0 of every grid, :func:`_solve`) is kept per ``owner`` (the
    object ``system`` is made from: the control law's system, or the model whose
    open-loop plant it is): a flight condition's grids all start at w = 0, where the
    aerodynamics are the same numbers, so the second grid reuses the first's solve.
    The key holds the bytes of that frequency's aerodynamics, so a hit is the same
    computation.
    """
    key = None
    if owner is not None and idx.size == 1 and ia.weights is not None:
        i = int(idx[0])
        rows = [ia.k[i:i + 1], ia.weights.re[i], ia.weights.im[i]]
        names = ""
        for f in ("Q_hh", "Q_hc", "Q_hG", "Q_yh", "Q_yc", "Q_yG"):
            a = getattr(ia, f)
            if a is not None:
                rows.append(a[i])
                names += f
        st = model.structure  # the open-loop plant's matrices (a model's owner)
        key = ("full", id(owner), id(model), id(st.M_hh), id(st.B_hh), id(st.K_hh),
               id(ia.Q_hh_table), names, float(omega[i]), float(q), float(V),
               b"".join(np.ascontiguousarray(a).tobytes() for a in rows))
        hit = _FULL_SOLVES.get(key, owner)
        if hit is not None:
            return hit
    Z, rhs = system.assemble_matrices(model, _aero_rows(ia, idx), omega[idx], q, V)
    X, cf = solve_with_condition(Z, rhs)
    val = (tuple(system.xi_delta(X)), cf)
    if key is not None:
        for a in val[0] + (cf,):
            a.setflags(write=False)
        _FULL_SOLVES.put(key, owner, val)
    return val


def _solve(model: Model, system, ia: InterpolatedAero, omega, q, V, first_alone: bool,
           owner=None):
    """States per unit gust velocity as (xi, delta, rate, acc), and condition numbers (nf,).

    On the reduced n x n system where the system offers one; frequencies
    where it is singular or ill-conditioned (and ``first_alone``'s w = 0, the
    rigid-body limit) are solved on the full first-order system
    (:func:`_full_solve`, which keeps w = 0 per ``owner``).
    """
    red = (system.reduced(model, ia, omega, q, V, det=False) if hasattr(system, "reduced")
           else None)
    if red is None:
        Z, rhs = system.assemble_matrices(model, _with_hh(ia), omega, q, V)
        X, cond = solve_with_condition(Z, rhs)
        return system.xi_delta(X), cond
    o = 1 if first_alone else 0
    xr = np.empty(red.rhs.shape, complex)  # rows o: are written below
    xr[:o] = 0.0
    cond = np.full(omega.size, np.inf)  # w = 0 on the full system: its verdict decides the limit
    up = red.update
    # the open-loop solve of this grid, with the surfaces' columns, is kept for the closed
    # loops of the same flight condition (the open loop's own numbers are unchanged by it)
    base = _open_solve(model, ia, red.Z if up is None else up.Z0,
                       red.rhs if up is None else up.b0, q, V, o) \
        if up is not None or isinstance(system, FirstOrderSystem) else None
    if base is not None and up is None:
        xr[o:], cond[o:] = base[0], base[1]
    elif base is not None:
        xr[o:], cond[o:] = _low_rank_solve(red, up, base, o)
    else:
        xr[o:], cond[o:] = solve_batched(red.matrix(slice(o, None)), red.rhs[o:],
                                         overwrite=True)
    bad = ~(cond < COND_LIMIT)
    xr[bad] = 0.0  # (xr is this call's own array) bad rows are replaced below
    with np.errstate(invalid="ignore", over="ignore"):
        parts = red.recover(xr)
    if np.any(bad):
        idx = np.flatnonzero(bad)
        full, cf = _full_solve(model, system, ia, omega, idx, q, V, owner)
        # recover's arrays are new (xr, or products of it); surfaces held at zero share
        # an empty one, which is left alone
        for a, b in zip(parts, full):
            if a.shape[1]:
                a[idx] = b
        cond[idx] = cf
    return parts, cond


class _IdentityCache:
    """A small first-in first-out cache of values keyed by object identities.

    An entry holds a weak reference to its owner and is valid only while that very
    object lives (an id can be reused once it is gone). Other objects whose ids are in
    the key (``held``) are kept alive by the entry and must be the very same objects on
    a hit: an id of an object freed and reused by another would otherwise be served the
    first one's value.

    Parameters
    ----------
    size : int
        Entries kept.
    """

    def __init__(self, size: int):
        self.size = size
        self.entries: dict[tuple, tuple] = {}

    def get(self, key: tuple, owner, held: tuple = ()):
        """Return the value stored under ``key`` for ``owner`` and ``held``, or None."""
        hit = self.entries.get(key)
        if hit is None or hit[0]() is not owner or len(hit[1]) != len(held) \
                or any(a is not b for a, b in zip(hit[1], held)):
            return None
        return hit[2]

    def put(self, key: tuple, owner, value, held: tuple = ()):
        """Store ``value`` under ``key`` for ``owner`` and ``held`` (oldest dropped when full)."""
        if len(self.entries) >= self.size:
            self.entries.pop(next(iter(self.entries)))
        self.entries[key] = (weakref.ref(owner), tuple(held), value)
        return value


_RIGID = _IdentityCache(12)
_LIVE = _IdentityCache(16)
"""Live surface columns (:func:`surface_selection`) per interpolated Q_hc and M_hc."""
_OPEN_SOLVES = _IdentityCache(6)
_FULL_SOLVES = _IdentityCache(8)
"""Full-system solves at w = 0 per system (:func:`_full_solve`)."""
_OUTPUT_MAPS = _IdentityCache(8)
"""Output matrices per model outputs (:func:`_output_map`)."""


def _rigid_modes(model: Model) -> rigid.RigidModes:
    """Return :func:`gustloads.rigid.rigid_modes` of the model's structure, once per structure.

    Every frequency response and stability count of a job asks for them (a generalized
    symmetric eigenproblem each time otherwise).
    """
    st = model.structure
    key = ("modes", id(st), id(st.K_hh), id(st.M_hh))
    hit = _RIGID.get(key, st)
    return hit if hit is not None else _RIGID.put(key, st, rigid.rigid_modes(st))


def _drifting_outputs(model: Model, rm: rigid.RigidModes) -> np.ndarray:
    """Return :func:`gustloads.rigid.drifting_outputs` (read-only), once per model."""
    key = ("drift", id(model), id(model.structure), id(model.outputs))
    hit = _RIGID.get(key, model)
    if hit is None:
        hit = np.asarray(rigid.drifting_outputs(model, rm), bool).copy()
        hit.setflags(write=False)
        _RIGID.put(key, model, hit)
    return hit


_MODAL_CACHE = _IdentityCache(6)
"""Modal matrices :func:`modal_matrix` keeps (a flight condition's grids: about 2 MB each)."""


_NEAR_ZERO: dict[tuple, tuple] = {}
_NEAR_ZERO_SIZE = 8


def _near_zero_roots(model: Model, given, system, aero, q: float, V: float, rho: float,
                     interpolation: str, rm):
    """Return :func:`gustloads.rigid.near_zero_roots`, once per model, system and flight.

    A job's stability count and its two frequency responses ask for the same roots.
    ``given`` is the caller's system argument: None for the open-loop plant, which
    :func:`open_loop_plant` builds anew on every call.
    """
    key = (id(model), None if given is None else id(given), id(aero), float(q), float(V),
           float(rho), interpolation)
    hit = _NEAR_ZERO.get(key)
    if hit is not None and hit[0]() is model and (given is None or hit[1]() is given):
        return hit[2]
    val = rigid.near_zero_roots(model, system, aero, q, V, rho, interpolation, rm)
    if len(_NEAR_ZERO) >= _NEAR_ZERO_SIZE:
        _NEAR_ZERO.pop(next(iter(_NEAR_ZERO)))
    _NEAR_ZERO[key] = (weakref.ref(model), (lambda: None) if given is None
                       else weakref.ref(given), val)
    return val


def frequency_response(model: Model, flight: FlightCondition, omega, *, x0: float | None = None,
                       system: FirstOrderSystem | None = None, interpolation: str = "spline",
                       extrapolation: str = "error",
                       mach_tolerance: float = 1e-6, axis: str = "vertical") -> FrequencyResponse:
    """Solve seed Eq. (30) on a frequency grid for a unit gust at ``x0``.

    Parameters
    ----------
    model : Model
    flight : FlightCondition
    omega : array_like, shape (nf,)
        Circular frequencies, rad/s, >= 0, increasing.
    x0 : float, optional
        Gust reference point, m (default: the model's, else 0).
    system : FirstOrderSystem, optional
        Default: :func:`open_loop_plant`.
    interpolation, extrapolation : str
        See :func:`gustloads.aero.interpolation_weights`.
    mach_tolerance : float
    axis : {"vertical", "lateral"}
        Gust axis: a unit gust velocity along +z or +y
        (:mod:`gustloads.directions` combines the two for any angle).

    Returns
    -------
    FrequencyResponse

    Raises
    ------
    SolveError
        Singular system at a non-zero frequency, non-finite response, or
        extrapolation refused.
    """
    omega = np.asarray(omega, float)
    if omega.ndim != 1 or omega.size == 0 or np.any(omega < 0) or np.any(np.diff(omega) <= 0):
        raise ValueError("omega must be a non-empty increasing array of frequencies >= 0")
    V = flight.tas_mps
    q = flight.q_pa
    L = model.reference_length
    if x0 is None:
        x0 = model.gust_reference_x if model.gust_reference_x is not None else 0.0
    aero = model.aero_for_mach(flight.aero_set_mach, mach_tolerance)
    given = system
    system = open_loop_plant(model) if system is None else system
    warnings: list[str] = []

    has_zero = omega[0] == 0.0
    rm = _rigid_modes(model)
    aux = np.zeros(0)
    use = slice(0, 0)  # the points of ``aux`` the w = 0 limit is taken from
    if has_zero:
        w1 = omega[1] if omega.size > 1 else 1.0
        eps = ZERO_FREQUENCY_EPS * w1
        aux = [eps, 2 * eps]
        use = slice(0, 2)
        if rm.n_rigid:
            # w = 0 of a free aircraft: from above the near-zero band when round-off roots
            # lie in it above eps (exact zero roots leave the eps limit exact; see below)
            rho = rigid.near_zero_radius(model, V, rm)
            inside, _, _ = _near_zero_roots(model, given, system, aero, q, V, rho,
                                            interpolation, rm)
            above = any(abs(r.s) > 10 * eps for r in inside)
            # the points above the band depend on the flight alone: solved whether this
            # system needs them or not (inside the table), so that every system of the
            # flight condition has the same extended grid (below)
            if above or 4 * rho * L / V <= aero.k[-1]:
                aux += [2 * rho, 4 * rho]
            if above:
                use = slice(2, 4)
        aux = np.asarray(aux)
    n_aux = aux.size
    nf = omega.size

    def interp(w):
        return interpolate_aero(aero, w * L / V, L=L, x0=x0, x_smooth=model.gust_reference_x,
                                method=interpolation, extrapolation=extrapolation,
                                lazy_hh=True, axis=axis)

    # the w -> 0 limit's points go after the grid, in one solve with it: the extended grid
    # depends on the flight condition alone, so its aerodynamics, modal matrices and
    # open-loop solve are made once and shared by the control laws of a flight condition
    w_ext = np.concatenate([omega, aux]) if n_aux else omega
    ia = interp(w_ext)
    parts, cond_ext = _solve(model, system, ia, w_ext, q, V, first_alone=has_zero,
                             owner=model if given is None else given)
    cond, cond_aux = cond_ext[:nf], cond_ext[nf:]
    singular = ~(cond < COND_LIMIT)
    if has_zero:
        singular[0] = False  # handled by the limit below
    n_used = use.stop  # the points above the band are checked where they are used
    if np.any(singular) or np.any(~(cond_aux[:n_used] < COND_LIMIT)):
        w_all = np.concatenate([omega, aux[:n_used]])
        c_all = np.concatenate([cond, cond_aux[:n_used]])
        c_all[0] = 0.0 if has_zero else c_all[0]
        i = int(np.argmax(~(c_all < COND_LIMIT)))
        raise SolveError(f"singular system at f = {w_all[i] / (2 * np.pi):.6g} Hz "
                         f"(condition number {c_all[i]:.3g})")
    zero_singular = bool(has_zero and not cond[0] < COND_LIMIT)
    if zero_singular:
        for a in parts:
            a[0] = 0.0  # replaced by the limit below
    H_ext, xi_ext = _outputs(model, parts, ia, w_ext, q, V, gust=True)
    H, xi = H_ext[:nf], xi_ext[:nf]
    # rigid-body displacement outputs drift: decided from the structure (docs/solver.md)
    drift = np.zeros(H.shape[1], bool)
    drift[:model.outputs.D0.shape[0]] = _drifting_outputs(model, rm)
    # (the points above the band that are not used lie inside the table)
    n_extrapolated = ia.n_extrapolated
    if has_zero:
        Ha, xia = H_ext[nf:], xi_ext[nf:]
        # Richardson limit w -> 0 from eps and 2 eps; exact for finite limits to O(eps^2)
        H0 = 2 * Ha[0] - Ha[1]
        xi0 = 2 * xia[0] - xia[1]
        if not zero_singular:
            H0, xi0 = H[0], xi[0]
        # a finite limit gives H(eps) ~ H(2 eps); a 1/w pole gives a ratio of 2
        a1, a2 = np.abs(Ha[0]), np.abs(Ha[1])
        drift |= zero_singular & (a1 > DRIFT_RATIO * a2) & (a1 > 0)
        if use.start == 2:
            # below ~rho the near-zero roots (round-off stiffness, spurious k = 0 entries) put
            # a finite offset into H(0) that the exact model (roots at s = 0) does not have:
            # the limit is taken from 2 rho and 4 rho, above that band
            H0 = 2 * Ha[2] - Ha[3]
            xi0 = 2 * xia[2] - xia[3]
        H[0] = np.where(drift, 0.0, H0)
        xi[0] = xi0
    if np.any(drift):
        names = [n for n, d in zip(output_names(model)[0], drift) if d]
        warnings.append("rigid-body drift: outputs " + ", ".join(names) + " grow without "
                        "bound as f -> 0 (rigid-body displacement); their peaks and rms are "
                        "not computed (NaN)")
    # a sum is finite when every entry is (one pass); only a non-finite sum looks closer
    if not np.isfinite(H.sum()) and not np.all(np.isfinite(H)):
        i = int(np.argmax(~np.all(np.isfinite(H), axis=1)))
        raise SolveError(f"non-finite response at f = {omega[i] / (2 * np.pi):.6g} Hz")
    n_below = int(np.count_nonzero(omega * L / V < aero.k[0] * (1 - 1e-12))) \
        if aero.k[0] > 0 else 0  # grid frequencies only (not the w = 0 limit's points)
    if n_below > 0:
        warnings.append(f"{n_below} frequencies below the first tabulated k (k_min="
                        f"{aero.k[0]:g}, f < {aero.k[0] * V / L / (2 * np.pi):.4g} Hz): the "
                        f"table is continued with Re Q even and Im Q odd in k "
                        f"(interpolation '{interpolation}'); tabulate k = 0 to avoid it")
    if n_extrapolated:
        warnings.append(f"{n_extrapolated} frequencies beyond the tabulated k range "
                        f"(k_max={aero.k[-1]:g}, f > {aero.k[-1] * V / L / (2 * np.pi):.4g} Hz); "
                        f"extrapolation '{extrapolation}'")
    finite_cond = cond[np.isfinite(cond)]
    return FrequencyResponse(omega=omega, H=H, xi=xi, x0=float(x0), V=V, drift=drift,
                             n_extrapolated=n_extrapolated,
                             max_condition=float(finite_cond.max()) if finite_cond.size else np.inf,
                             warnings=tuple(warnings))


def output_names(model: Model) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Names and units of the solver's outputs.

    The model's outputs, then ``<surface>.delta`` (rad), ``.rate`` (rad/s) and
    ``.acc`` (rad/s^2) for each control surface, then the gust velocity at x0.
    """
    names = list(model.outputs.names)
    units = list(model.outputs.units)
    for s in (model.controls.names if model.controls is not None else ()):
        names += [f"{s}.delta", f"{s}.rate", f"{s}.acc"]
        units += ["rad", "rad/s", "rad/s^2"]
    return (tuple(names) + (GUST_VELOCITY_OUTPUT[0],),
            tuple(units) + (GUST_VELOCITY_OUTPUT[1],))


# --------------------------------------------------------------------------- discrete gusts


@dataclass(frozen=True)
class TimeGrid:
    """Frequency grid of a discrete-gust transform and its time window.

    Attributes
    ----------
    t0 : float
        Window start, s (negative: time before the gust front reaches x0).
    T : float
        Window length (period of the transform), s.
    fmax_hz : float
    """

    t0: float
    T: float
    fmax_hz: float

    @property
    def omega(self) -> np.ndarray:
        """Frequencies of the transform, rad/s: 0 to fmax in steps of 2 pi / T."""
        nf = int(np.floor(self.fmax_hz * self.T)) + 1
        return 2 * np.pi * np.arange(nf) / self.T


def _box_extent(model: Model, mach: float, tol: float) -> tuple[float, float]:
    a = model.aero_for_mach(mach, tol)
    if a.has_boxes:
        return float(a.x_j.min()), float(a.x_j.max())
    x = a.x0_G if model.gust_reference_x is None else model.gust_reference_x
    return x, x


def table_top_hz(model: Model, aero, V: float) -> float:
    """Return the frequency of the largest tabulated k at airspeed V, Hz: k_max V / (2 pi L).

    ``aero`` is the model's aero set at the case's Mach number.
    """
    return aero.k[-1] * V / (2 * np.pi * model.reference_length)


def default_fmax_hz(fmax_hz: float | None, model: Model, aero, V: float) -> float:
    """Apply the one fmax rule: ``fmax_hz`` when the deck gives it, else :func:`table_top_hz`.

    It bounds the discrete-gust transform (``solver.fmax_hz``), the PSD grid
    (``solver.psd_grid.fmax_hz``) and the state-space methods' time step, Hz.
    """
    return fmax_hz or table_top_hz(model, aero, V)


def default_time_grid(model: Model, flight: FlightCondition, gusts, settings: SolverSettings,
                      mach_tolerance: float = 1e-6) -> TimeGrid:
    """Window and bandwidth covering every gust of a group.

    The window holds the gust's passage over the whole model plus a settling
    time, max(1 s, 4 gust lengths); :func:`discrete_responses`
    doubles it while the response has not decayed at the window's end (each
    doubling also moving the automatic start out, for a wrapped precursor).
    """
    V = flight.tas_mps
    aero = model.aero_for_mach(flight.aero_set_mach, mach_tolerance)
    fmax = default_fmax_hz(settings.fmax_hz, model, aero, V)
    xmin, xmax = _box_extent(model, flight.aero_set_mach, mach_tolerance)
    x0d = model.gust_reference_x if model.gust_reference_x is not None else 0.0
    x0s = [g.x0_m if g.x0_m is not None else x0d for g in gusts]
    tau = max(2 * g.gradient_m / V for g in gusts)
    lead = max(0.0, max(x0 - xmin for x0 in x0s) / V)
    trail = max(0.0, max(xmax - x0 for x0 in x0s) / V)
    t_pre = settings.t_before_s if settings.t_before_s is not None else lead + 0.25 * tau
    passage = t_pre + tau + trail  # the gust over the whole model
    auto = passage + max(1.0, 4 * tau)  # and the settling time
    T = settings.time_window_s or auto
    if T <= t_pre:
        raise SolveError(_short_window(T, t_pre, settings, lead, tau, passage, auto, V))
    n = fmax * T + 1
    if not n <= MAX_TRANSFORM_POINTS:  # also NaN
        raise SolveError(f"the discrete-gust transform would take {n:.3g} frequencies (window "
                         f"{T:.4g} s x fmax {fmax:.4g} Hz), more than {MAX_TRANSFORM_POINTS}: "
                         f"shorten solver.time_window_s or t_before_s, or lower "
                         f"solver.fmax_hz")
    return TimeGrid(t0=-t_pre, T=T, fmax_hz=fmax)


def _short_window(T: float, t_pre: float, settings: SolverSettings, lead: float, tau: float,
                  passage: float, auto: float, V: float) -> str:
    """Return the refusal of a window no longer than the time before the gust: what to set.

    ``T``, ``t_pre``: the window and the time before the gust reaches x0, s (given or
    automatic, as :func:`default_time_grid` has them); ``lead``, ``tau``: the gust's travel
    from the foremost box to x0 and its longest duration 2H/V, s; ``passage``, ``auto``: the
    gust's passage over the whole model and :func:`default_time_grid`'s automatic window
    (with the settling time), s; ``V``: m/s.
    """
    if settings.t_before_s is None:
        travel = (f"the gust's travel from the foremost box to x0 at {V:.4g} m/s, {lead:.4g} s, "
                  f"plus " if lead > 0 else "")
        before = (f"the automatic t_before_s {t_pre:.4g} s ({travel}a quarter of the longest "
                  f"gust's 2H/V, {tau:.4g} s)")
        other = f"set solver.t_before_s below {T:g} s"
    else:
        before = f"solver.t_before_s {t_pre:g} s"
        other = f"lower solver.t_before_s below {T:g} s"
    if settings.time_window_s is None:  # (the automatic window always holds the lead-in)
        return f"time window {T:g} s is not longer than {before}: {other}"
    return (f"time window {T:g} s (solver.time_window_s) is not longer than {before}: lengthen "
            f"the window beyond {passage:.4g} s, the gust's passage (or leave it out: "
            f"{auto:.4g} s), or {other}")


def fast_length(n: int) -> int:
    """Return the smallest 5-smooth integer >= n (2^a 3^b 5^c: a fast FFT length).

    As ``scipy.fft.next_fast_len(n, real=True)``; numpy's FFT then needs no scipy.
    """
    n = max(int(n), 1)
    best = 1 << (n - 1).bit_length()  # the next power of 2 bounds it
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best


def inverse_transform(omega, Y, t0: float, T: float, oversample: int = OVERSAMPLE):
    """Time history from one-sided spectra on the grid w_k = 2 pi k / T.

    y(t) = (1/T) sum_k Y(w_k) exp(i w_k t), all k != 0 counted twice
    (Hermitian); the Riemann sum of the inverse Fourier integral (seed Eq. 28).

    Parameters
    ----------
    omega : ndarray, shape (nf,)
    Y : ndarray, shape (nf, m), complex
    t0, T : float
        Window start and length, s.
    oversample : int
        Output samples per Nyquist sample (band-limited interpolation).

    Returns
    -------
    t : ndarray, shape (nt,)
    y : ndarray, shape (nt, m)
    """
    nf = omega.size
    nt = fast_length(max(2 * nf, 2) * oversample)
    c = np.zeros((nt // 2 + 1,) + Y.shape[1:], complex)  # zero-padded: see discrete_batch
    np.multiply(Y, np.exp(1j * omega * t0)[:, None], out=c[:nf])
    y = np.fft.irfft(c, n=nt, axis=0) * (nt / T)
    t = t0 + np.arange(nt) * (T / nt)
    return t, y


@dataclass(frozen=True)
class DiscreteResponse:
    """Transient response of one discrete gust.

    Attributes
    ----------
    t : ndarray, shape (nt,), s
    y : ndarray, shape (nt, ny + 1)
    peaks : Peaks
    tail_ratio : float
        max |y| in the last tenth of the window over the peak (wrap-around measure).
    at_max, at_min : ndarray, shape (ny + 1, ny + 1), or None
        Correlated values: row j holds every output's value at output j's
        peak-max (peak-min) instant, from the same samples
        (:func:`gustloads.correlated.correlated_at_peaks`); NaN rows where the
        peak is NaN.
    """

    t: np.ndarray
    y: np.ndarray
    peaks: Peaks
    tail_ratio: float
    at_max: np.ndarray | None = None
    at_min: np.ndarray | None = None


def discrete_response(frf: FrequencyResponse, gust: DiscreteGust, grid: TimeGrid,
                      keep_time: bool = True) -> DiscreteResponse:
    """Seed Eqs. (27)-(31) for one 1-cos gust, on the FRF's grid.

    y(t) is the inverse transform of H(i w) W_G(i w) (:func:`inverse_transform`);
    the peaks are refined on its band-limited interpolant.

    Parameters
    ----------
    frf : FrequencyResponse
        Computed on ``grid.omega``.
    gust : DiscreteGust
    grid : TimeGrid
    keep_time : bool
        Keep the time history (``OVERSAMPLE`` times oversampled).
    """
    return discrete_batch(frf, [gust], grid, keep_time=keep_time)[0]


_SPECTRA: dict = {}
_SPECTRA_SIZE = 4
"""Gust spectra kept per process (:func:`_gust_spectra`): the jobs of one flight condition's
control laws share grid, airspeed and gusts."""


def _gust_spectra(omega, grid: TimeGrid, gradients: tuple, amplitudes: tuple, V: float):
    """Return the window shift, the gusts' 1-cos spectra and their curvature weights, read-only.

    ``e`` (nf,) = exp(i w t0); ``W`` (nf, ng) (:func:`one_minus_cosine_transform`);
    ``W2`` (nf, ng) = (2/T) |W| w^2, so that (2/T) sum_k |H_k W_k| w_k^2 = |H| @ W2
    bounds |y''| (the candidates of the peak search); and a dict in which
    :func:`discrete_batch` keeps the samples and peaks of the gust velocity, a
    function of these alone (the other control laws' jobs transform their
    responses only). Kept for the last few (grid, airspeed, gusts): the same
    values, computed once.
    """
    key = (omega.tobytes(), grid.t0, grid.T, gradients, amplitudes, V)
    hit = _SPECTRA.get(key)
    if hit is not None:
        return hit
    e = np.exp(1j * omega * grid.t0)
    W = one_minus_cosine_transform(omega[:, None], np.array(gradients), np.array(amplitudes), V)
    W2 = np.abs(W) * (omega**2)[:, None] * (2.0 / grid.T)
    for a in (e, W, W2):
        a.setflags(write=False)
    if len(_SPECTRA) >= _SPECTRA_SIZE:
        _SPECTRA.pop(next(iter(_SPECTRA)))
    _SPECTRA[key] = (e, W, W2, {})  # the dict: the gust velocity's (discrete_batch)
    return _SPECTRA[key]


def discrete_batch(frf: FrequencyResponse, gusts, grid: TimeGrid,
                   keep_time: bool = True) -> list[DiscreteResponse]:
    """:func:`discrete_response` for several gusts on one FRF, transforms batched.

    The gusts' spectra come from one broadcast call, the FRF is shifted once
    per reference point, and the gusts of a reference point are transformed
    together (in blocks of about ``TRANSFORM_BLOCK_BYTES``, each transformed
    output by output in parts of about ``TRANSFORM_CHUNK_BYTES``), with time
    along the contiguous axis. Without ``keep_time`` the transform is only
    ``PEAK_OVERSAMPLE`` times oversampled: the peaks come from the band-limited
    interpolant (:func:`gustloads.stats.bandlimited_peaks`), not from more
    samples. Kept time histories are ``OVERSAMPLE`` times oversampled, as
    :func:`inverse_transform` gives them.

    Parameters
    ----------
    frf : FrequencyResponse
        Computed on ``grid.omega``.
    gusts : sequence of DiscreteGust
    grid : TimeGrid
    keep_time : bool

    Returns
    -------
    list of DiscreteResponse, one per gust
    """
    for g in gusts:
        if g.profile != "one-minus-cosine":
            raise SolveError(f"unknown discrete gust profile {g.profile!r}")
    if not gusts:
        return []
    omega = frf.omega
    nf = omega.size
    over = OVERSAMPLE if keep_time else PEAK_OVERSAMPLE
    if keep_time:  # the samples of inverse_transform
        nt = fast_length(max(2 * nf, 2) * over)
    else:  # a multiple of 8 (the lengths, and so the numbers, of the former block search)
        nt = 8 * fast_length(-(-max(2 * nf, 2) * over // 8))
    dt = grid.T / nt
    t = grid.t0 + np.arange(nt) * dt
    e, W, W2, gv_peaks = _gust_spectra(omega, grid, tuple(g.gradient_m for g in gusts),
                                       tuple(g.amplitude_mps for g in gusts), frf.V)
    valid = ~frf.drift
    valid[-1] = False  # the gust velocity itself is exact; only responses can wrap around
    nan = np.where(frf.drift, np.nan, 1.0)
    i_tail = int(0.9 * t.size)
    tiny = np.finfo(float).tiny
    m = frf.H.shape[1]
    # outputs whose response is identically zero (a held surface, the other half's outputs
    # on a model of two halves) are not transformed: their samples, peaks and values at any
    # instant are exactly 0 (peak times t0, as argmax of a constant row gives)
    live = np.flatnonzero(np.any(frf.H != 0, axis=0) | (np.arange(m) == m - 1))
    ml = live.size
    valid_l = valid[live]
    block = max(1, TRANSFORM_BLOCK_BYTES // (ml * (8 * nt + 16 * nf)))
    by_x0: dict = {}
    for j, g in enumerate(gusts):
        by_x0.setdefault(frf.x0 if g.x0_m is None else g.x0_m, []).append(j)
    out: list = [None] * len(gusts)
    for x0, members in by_x0.items():
        Hs = np.ascontiguousarray(frf.shifted(x0).T[live])  # (ml, nf)
        curv = np.abs(Hs) @ W2  # (ml, ng)
        # the gust velocity's row alone, so that its bits (the key of its kept peaks below) do
        # not depend on how many outputs share the product (a matrix product's blocking)
        curv[-1] = np.abs(Hs[-1]) @ W2
        for a in range(0, len(members), block):
            js = members[a:a + block]
            nb = len(js)
            # the gust velocity's samples and peaks depend on the spectra alone: the jobs of
            # the other control laws of the flight condition read them (same samples, same
            # bound), and transform the responses only
            key = (nt, over, tuple(js), curv[-1, js].tobytes())
            gv = gv_peaks.get(key) if ml > 1 else None
            rows = ml - 1 if gv is not None else ml
            # the 1/T of the Riemann sum and the transform's 1/nt undone on the (nb, nf)
            # spectra, not on the (ml, nb, nt) samples; output by output, so that the gust
            # velocity's samples (H = 1, the last live output) are the last nb rows
            # Y: read by this block only (kept histories and the gust velocity's samples are
            # copies), so a reused buffer; the spectra written straight into the transform's
            # zero-padded length (nt/2 + 1 bins; numpy pads a short input at about a third
            # of the transform's cost): the numbers are the same, bitwise
            Y = _scratch("samples", (ml, nb, nt), float)
            # the spectra of up to ng gusts of one output at a time, each part transformed
            # and its peak search's first pass made while it is in cache (TRANSFORM_CHUNK_BYTES)
            ng = max(1, min(nb, TRANSFORM_CHUNK_BYTES // (16 * (nt // 2 + 1) + 8 * nt)))
            C = _scratch("spectra", (ng, nt // 2 + 1), complex)
            # the bins beyond nf: zero in the kept buffer since the last call with this row
            # length, nf and at least as many rows (only [:nf] is written); a fresh array
            # (over buffers.MAX_BYTES) is always zeroed and says nothing of the kept one
            kept = _is_kept("spectra", C)
            z = getattr(buffers.KEPT, "spectra_zero", None) if kept else None
            if z is None or z[:2] != (nt // 2 + 1, nf) or z[2] < ng:
                C[:, nf:] = 0.0
                if kept:
                    buffers.KEPT.spectra_zero = (nt // 2 + 1, nf, ng)
            G = W[:, js].T * (e * (nt / grid.T))  # (nb, nf)
            parts = []
            for r in range(rows):
                for a in range(0, nb, ng):
                    c, y = C[:min(ng, nb - a)], Y[r, a:a + ng]
                    np.multiply(Hs[r], G[a:a + ng], out=c[:, :nf])
                    np.fft.irfft(c, n=nt, axis=-1, out=y)
                    # with each row's extremes over the tail test's last tenth
                    parts.append(segment_extremes(y, i_tail))
            p = bandlimited_peaks(Y[:rows].reshape(-1, nt), grid.t0, dt,
                                  curv[:rows, js].ravel(), over, tail_from=i_tail,
                                  extremes=tuple(np.concatenate(x) for x in zip(*parts)))
            got = [v.reshape(rows, nb) for v in (p.peak_max, p.peak_min, p.t_peak_max,
                                                 p.t_peak_min)]
            if gv is None:
                gv = tuple(v[-1].copy() for v in got) + (Y[-1].copy(),)
                if ml > 1:
                    for a in gv:
                        a.setflags(write=False)
                    gv_peaks[key] = gv
            else:
                Y[-1] = gv[4]
                got = [np.concatenate([v, g[None]]) for v, g in zip(got, gv)]
            pm, pn = np.zeros((nb, m)), np.zeros((nb, m))
            tm, tn = np.full((nb, m), grid.t0), np.full((nb, m), grid.t0)
            for full, v in zip((pm, pn, tm, tn), got):
                full[:, live] = v.T
            if valid_l.any():  # all gusts of the block at once
                top = np.maximum(pm[:, live], -pn[:, live])[:, valid_l]
                vi = np.flatnonzero(valid_l)  # not the gust velocity's row: all in p
                tail = np.maximum(p.tail_max.reshape(rows, nb)[vi],
                                  -p.tail_min.reshape(rows, nb)[vi]).T
                ratios = np.max(tail / np.maximum(top, tiny), axis=1)
            else:
                ratios = np.zeros(nb)
            pm, pn, tm, tn = pm * nan, pn * nan, tm * nan, tn * nan
            # every output at each output's peak instants, on the same interpolant
            both = np.concatenate([tm, tn], axis=1)  # (nb, 2 m)
            at = np.zeros((nb, 2 * m, m))
            # the live outputs' instants read on the interpolant; the identically zero
            # outputs' peaks are at t0 (see above), where every output is its first sample
            lr = np.concatenate([live, m + live])
            at[:, lr[:, None], live] = values_at_times(Y.transpose(1, 0, 2), grid.t0, dt,
                                                       both[:, lr], over)
            if ml < m:
                dead = np.ones(m, bool)
                dead[live] = False
                dead = np.flatnonzero(dead)
                at[:, np.concatenate([dead, m + dead])[:, None], live] = Y[:, None, :, 0].T
            at[np.isnan(both)] = np.nan
            at *= nan  # the drifting outputs' columns
            d = np.arange(m)
            at[:, d, d] = pm  # row j, column j: the peak itself
            at[:, m + d, d] = pn
            if keep_time:
                Yk = np.zeros((nb, nt, m))
                Yk[:, :, live] = Y.transpose(1, 2, 0)
            else:
                tk, yk = t[:0], np.empty((0, m))
            for b, j in enumerate(js):  # views of the block's arrays, one gust each
                out[j] = DiscreteResponse(t=t if keep_time else tk,
                                          y=Yk[b] if keep_time else yk,
                                          peaks=Peaks(pm[b], pn[b], tm[b], tn[b]),
                                          tail_ratio=float(ratios[b]), at_max=at[b, :m],
                                          at_min=at[b, m:])
    return out


@dataclass(frozen=True)
class WindowDiagnosis:
    """What is left at the end of a periodic discrete-gust window (:func:`diagnose_window`).

    Attributes
    ----------
    before_contact : float
        Largest |y| before the gust meets the first box, over its peak (all gusts and
        outputs of the tail test). A causal response is zero there.
    precursor : bool
        Some output's tail is a wrapped precursor: over its last tenth the response rises
        again, to more than ``RISE_FACTOR`` times its least tenth in the window's second half.
    slow : bool
        Some output's tail above ``TAIL_TOLERANCE`` is no such rise: a decay not yet over.
    """

    before_contact: float
    precursor: bool
    slow: bool


RISE_FACTOR = 2.0
"""A last tenth above this many times the least tenth of the window's second half (each
tenth's largest |y|) is a wrapped precursor, not a decay (a decay does not rise again; a
ringing root's tenths differ by less while a tenth holds a third of its period, and two-fold
only below a sixth: a root of period above 0.6 of the window; seen: 12 to 38 on the typical
section tabulated at the GTA's 17 k, 0.8 for the typical section deck's slow decay)."""


def diagnose_window(frf_by_angle: dict, gusts, angles, resp, grid: TimeGrid,
                    xmin: float) -> WindowDiagnosis:
    """Tell a wrapped non-causal precursor from a slow decay at the end of the window.

    Interpolated aerodynamics (and the transform's cut at fmax) are not causal: the response
    starts before the gust meets the first box, and the periodic transform wraps what of it
    lies before the window's start into the window's last tenth, where a later end never
    lowers it; a slow root instead leaves a tail that a later end does lower. A decay falls
    through the window's second half; a wrapped precursor rises again toward its end. One
    extra transform per gust (``PEAK_OVERSAMPLE``): called only when the tail test fails or
    the window was lengthened.

    Parameters
    ----------
    frf_by_angle : dict
        The FrequencyResponse on ``grid.omega`` of each gust angle, deg.
    gusts : sequence of DiscreteGust
    angles : sequence of float
        Each gust's angle, deg.
    resp : sequence of DiscreteResponse
        The gusts' responses (their peaks are the reference).
    grid : TimeGrid
    xmin : float
        The most upstream box, m (the gust front meets it at (xmin - x0) / V, s).

    Returns
    -------
    WindowDiagnosis
    """
    before, precursor, slow = 0.0, False, False
    tiny = np.finfo(float).tiny
    for g, a, r in zip(gusts, angles, resp):
        frf = frf_by_angle[a]
        valid = ~frf.drift
        valid[-1] = False  # as the tail test: no drift, not the gust velocity
        if not valid.any():
            continue
        x0 = frf.x0 if g.x0_m is None else g.x0_m
        W = one_minus_cosine_transform(frf.omega[:, None], np.array([g.gradient_m]),
                                       np.array([g.amplitude_mps]), frf.V)  # (nf, 1)
        t, y = inverse_transform(frf.omega, frf.shifted(x0)[:, valid] * W, grid.t0, grid.T,
                                 PEAK_OVERSAMPLE)
        top = np.maximum(np.maximum(r.peaks.peak_max, -r.peaks.peak_min)[valid], tiny)
        pre = t < (xmin - x0) / frf.V
        if pre.any():
            before = max(before, float(np.max(np.abs(y[pre]).max(axis=0) / top)))
        tenth = np.minimum(((t - grid.t0) / grid.T * 10).astype(int), 9)  # (nt,)
        env = np.stack([np.abs(y[tenth == i]).max(axis=0) for i in range(5, 10)]) / top
        bad = env[-1] > TAIL_TOLERANCE
        rise = env[-1] > RISE_FACTOR * env[:-1].min(axis=0)
        precursor |= bool(np.any(bad & rise))
        slow |= bool(np.any(bad & ~rise))
    return WindowDiagnosis(before, precursor, slow)


def discrete_responses(model: Model, flight: FlightCondition, gusts, settings: SolverSettings,
                       system: FirstOrderSystem | None = None, mach_tolerance: float = 1e-6,
                       keep_time: bool = False):
    """Solve all discrete gusts of one flight condition on one shared FRF.

    The window is doubled (up to ``MAX_WINDOW_DOUBLINGS`` times, and never
    beyond the physical cap, unless the deck fixes it) while any response
    has not decayed to ``TAIL_TOLERANCE`` of its peak at the end of the
    window. Interpolated aerodynamics give a non-causal precursor before the
    gust meets the first box, which the periodic transform wraps into the last
    tenth, where a later end never lowers it: :func:`diagnose_window` tells
    such a tail (it rises again toward the end) from a decay. A precursor
    moves both ends out by ``START_SHIFT`` of the window (a deck's
    ``t_before_s`` keeps its start), a decay the end alone. When the
    lengthened window passes, a response before contact above
    ``TAIL_TOLERANCE`` is that precursor and is warned about with its cure (a
    finer k table). A window that never passes keeps the "has not decayed"
    warning for a decay, and gets the precursor's for a wrapped precursor (at
    once when the deck fixes the start: a later end cannot lower it).
    On a model with rigid-body modes, the w = 0 value is taken from
    above the near-zero band and drifting outputs are left out of the tail
    test (:func:`frequency_response`), so neutral roots and drift never
    lengthen the window; when the first window is too short,
    the second holds the decay of the slowest quasi-steady rigid-body root
    (:func:`gustloads.rigid.slowest_decay`) to ``TAIL_TOLERANCE`` (at least a
    doubling), and the cap is that decay for a root on the near-zero radius
    rho: t_pre + gust + travel + ln(1/TAIL_TOLERANCE)/rho.

    Each gust's axis (``angle_deg``, 0 vertical, 90 lateral) takes its
    response from the FRFs of the vertical and lateral axes, computed once
    each (only those the gusts need) and combined per angle
    (:func:`gustloads.directions.along`).

    Returns
    -------
    responses : list of DiscreteResponse
    frf : FrequencyResponse
        Along the first gust's axis.
    grid : TimeGrid
    n_frf : int
    warnings : list of str
    """
    grid = default_time_grid(model, flight, gusts, settings, mach_tolerance)
    base_T = grid.T
    rm = _rigid_modes(model)  # once per structure
    cap = (base_T + np.log(1 / TAIL_TOLERANCE) / rigid.near_zero_radius(model, flight.tas_mps, rm)
           if settings.time_window_s is None and rm.n_rigid else np.inf)

    def settle():
        """ln(1/tol) over the slowest quasi-steady rigid-body decay rate, or None."""
        aero = model.aero_for_mach(flight.aero_set_mach, mach_tolerance)
        sysm = open_loop_plant(model) if system is None else system
        decay = rigid.slowest_decay(model, sysm, aero, flight.q_pa, flight.tas_mps,
                                    settings.interpolation, rm)
        return None if decay is None else np.log(1 / TAIL_TOLERANCE) / decay

    n_frf = 0
    warnings: list[str] = []
    gusts = list(gusts)
    angles = [getattr(g, "angle_deg", 0.0) for g in gusts]
    axes = axes_needed(angles)
    auto_start = settings.t_before_s is None
    t0_base = grid.t0
    span = grid.T  # the window's end, from the first window's start (the cap bounds it)
    xmin = _box_extent(model, flight.aero_set_mach, mach_tolerance)[0]
    for attempt in range(MAX_WINDOW_DOUBLINGS + 1):
        frfs = {ax: frequency_response(model, flight, grid.omega, system=system,
                                       interpolation=settings.interpolation,
                                       extrapolation=settings.extrapolation,
                                       mach_tolerance=mach_tolerance, axis=ax) for ax in axes}
        n_frf += len(axes)
        resp: list = [None] * len(gusts)
        frf_by_angle = {a: along(frfs, a) for a in dict.fromkeys(angles)}
        for a, frf_a in frf_by_angle.items():  # one batch per gust axis, on the combined FRF
            idx = [i for i, b in enumerate(angles) if b == a]
            for i, r in zip(idx, discrete_batch(frf_a, [gusts[i] for i in idx], grid,
                                                keep_time=keep_time)):
                resp[i] = r
        frf = frf_by_angle[angles[0]]
        if len(set(angles)) > 1:
            frf = replace(frf, axes=frfs)
        worst = max(r.tail_ratio for r in resp)
        if worst <= TAIL_TOLERANCE:
            break
        if settings.time_window_s is not None:
            warnings.append(f"response has not decayed at the end of the {grid.T:.4g} s window "
                            f"({worst:.2e} of peak): wrap-around may affect peaks; "
                            f"lengthen solver.time_window_s")
            break
        biggest = (MAX_TRANSFORM_POINTS - 1) / grid.fmax_hz  # the window of the size limit
        d = diagnose_window(frf_by_angle, gusts, angles, resp, grid, xmin)
        wrapped = d.precursor and not d.slow  # a deck's fixed start: no later end lowers it
        if (attempt == MAX_WINDOW_DOUBLINGS or span >= cap or grid.T >= biggest
                or (wrapped and not auto_start)):
            why = ("the deck's t_before_s fixes the start" if wrapped and not auto_start else
                   f"the physical cap {cap:.4g} s" if span >= cap else
                   f"{MAX_WINDOW_DOUBLINGS} doublings" if grid.T < biggest else
                   f"the transform size limit, {MAX_TRANSFORM_POINTS} frequencies")
            if wrapped:
                warnings.append(
                    f"non-causal precursor: the response is already {d.before_contact:.2e} "
                    f"of peak before the gust meets the first box (interpolation between "
                    f"tabulated k, and the transform's cut at fmax, are not causal), and what "
                    f"of it lies before the {grid.T:.4g} s window's start wraps into its end "
                    f"({worst:.2e} of peak; {why}): peaks may carry it; tabulate more "
                    f"reduced frequencies (up to the gusts' bandwidth)" +
                    ("" if auto_start else ", or start the window earlier (a larger "
                     "solver.t_before_s, or leave it to the solver)"))
            else:
                warnings.append(f"response has not decayed at the end of the automatic "
                                f"{grid.T:.4g} s window ({worst:.2e} of peak; {why}): a "
                                f"lightly damped or slow root keeps ringing; check the damping "
                                f"of the model, or set solver.time_window_s (e.g. "
                                f"{2 * grid.T:.4g} s) if these peaks matter")
            break
        # grow the window where its tail comes from: the end as a slow decay needs (twice
        # the span, or straight to the slow rigid-body roots' decay), the automatic start
        # START_SHIFT of the window out for a wrapped precursor (and the end as much)
        if not auto_start:
            d = WindowDiagnosis(d.before_contact, False, True)
        if d.slow or not d.precursor:
            span_next = 2 * span
            t_s = settle() if attempt == 0 and np.isfinite(cap) else None
            if t_s is not None:
                span_next = max(span_next, base_T + t_s)
        else:
            span_next = span + START_SHIFT * grid.T
        span_next = min(span_next, cap, biggest)
        t0 = grid.t0 - (START_SHIFT * grid.T if d.precursor else 0.0)
        T_next = min(t0_base + span_next - t0, biggest)
        span = t0 + T_next - t0_base
        grid = TimeGrid(t0=t0, T=T_next, fmax_hz=grid.fmax_hz)
    if grid.t0 < t0_base and not warnings:
        pre = diagnose_window(frf_by_angle, gusts, angles, resp, grid, xmin).before_contact
        if pre > TAIL_TOLERANCE:  # the tail passed: the response before contact is no wrap
            warnings.append(f"non-causal precursor: the response is already {pre:.2e} of peak "
                            f"before the gust meets the first box (interpolation between "
                            f"tabulated k, and the transform's cut at fmax, are not causal); "
                            f"it wrapped into the end of the {base_T:.4g} s window, so the "
                            f"window starts {t0_base - grid.t0:.4g} s earlier ({grid.T:.4g} s "
                            f"from {grid.t0:.4g} s); tabulate more reduced frequencies (up to "
                            f"the gusts' bandwidth) to reduce it")
    # gust content above fmax is not represented: say so when it matters
    W = np.abs(one_minus_cosine_transform(np.array([[0.0], [2 * np.pi * grid.fmax_hz]]),
                                          np.array([g.gradient_m for g in gusts]),
                                          np.array([g.amplitude_mps for g in gusts]),
                                          flight.tas_mps))  # (2, ng)
    for g, w0, w1 in zip(gusts, W[0], W[1]):
        if w1 > 1e-3 * w0:
            warnings.append(f"gust H={g.gradient_m:g} m: spectrum at fmax={grid.fmax_hz:.4g} Hz "
                            f"is {w1 / w0:.1e} of its peak; the transform is truncated")
    fw = [m for ax in axes for m in frfs[ax].warnings]
    return resp, frf, grid, n_frf, warnings + list(dict.fromkeys(fw))


# --------------------------------------------------------------------------- continuous gusts


def psd_grid_omega(model: Model, flight: FlightCondition, settings: SolverSettings,
                   mach_tolerance: float = 1e-6) -> np.ndarray:
    """Integration grid, rad/s, from the deck's ``solver.psd_grid`` (read-only).

    The same array for every call with the same grid and top (most decks' PSD grid is
    the same at every flight condition).
    """
    g = settings.psd_grid
    if g.kind == "list":
        return _psd_grid(g.kind, g.fmin_hz, None, g.n, tuple(g.frequencies_hz))
    aero = model.aero_for_mach(flight.aero_set_mach, mach_tolerance)
    fmax = default_fmax_hz(g.fmax_hz, model, aero, flight.tas_mps)
    return _psd_grid(g.kind, g.fmin_hz, float(fmax), g.n, ())


@functools.lru_cache(maxsize=64)
def _psd_grid(kind: str, fmin_hz: float, fmax_hz: float | None, n: int,
              frequencies_hz: tuple) -> np.ndarray:
    """:func:`psd_grid_omega`'s grid, rad/s, once per (kind, range, count), read-only."""
    if kind == "list":
        f = np.asarray(frequencies_hz, float)
    elif kind == "log":
        f = np.concatenate([[0.0], np.geomspace(fmin_hz, fmax_hz, n - 1)])
    elif kind == "uniform":
        f = np.linspace(0.0, fmax_hz, n)
    else:
        raise ValueError(f"unknown psd_grid kind {kind!r}")
    w = 2 * np.pi * f
    w.setflags(write=False)
    return w


def continuous_responses(model: Model, flight: FlightCondition, gusts, settings: SolverSettings,
                         system: FirstOrderSystem | None = None, mach_tolerance: float = 1e-6):
    """rms, A-bar and N0 for the continuous gusts of one flight condition (one FRF per axis).

    Each gust's axis (``angle_deg``) combines the vertical and lateral FRFs
    (each solved once) and picks the spectrum of that axis
    (:func:`gustloads.gusts.gust_psd`).

    Returns
    -------
    stats : list of Turbulence
    frf : FrequencyResponse
    n_frf : int
    warnings : list of str
    """
    omega = psd_grid_omega(model, flight, settings, mach_tolerance)
    gusts = list(gusts)
    angles = [getattr(g, "angle_deg", 0.0) for g in gusts]
    axes = axes_needed(angles) or ("vertical",)
    frfs = {ax: frequency_response(model, flight, omega, system=system,
                                   interpolation=settings.interpolation,
                                   extrapolation=settings.extrapolation,
                                   mach_tolerance=mach_tolerance, axis=ax) for ax in axes}
    out = []
    warnings = list(dict.fromkeys(m for ax in axes for m in frfs[ax].warnings))
    for g, a in zip(gusts, angles):
        frf = along(frfs, a)
        psd = gust_psd(g, omega, flight.tas_mps)
        sigma = g.sigma_mps if g.spectrum != "tabulated" else None
        s = turbulence_stats(omega, frf.H, psd, sigma_w=sigma, rule=settings.psd_rule)
        nan = np.where(frf.drift, np.nan, 1.0)
        cov = output_covariance(omega, frf.H, psd) * nan[:, None] * nan[None, :]
        out.append(Turbulence(rms=s.rms * nan, a_bar=s.a_bar * nan, n0=s.n0 * nan,
                              sigma_w=s.sigma_w, covariance=cov))
    first = along(frfs, angles[0]) if gusts else frfs[axes[0]]
    if len(set(angles)) > 1:
        first = replace(first, axes=frfs)
    return out, first, len(axes), warnings


# --------------------------------------------------------------------------- stability


@dataclass(frozen=True)
class Stability:
    """Result of the frequency-domain stability check.

    Attributes
    ----------
    n_unstable : int
        Roots of det(s E - A(s)) in the open right half-plane, the excused
        near-zero roots (:mod:`gustloads.rigid`) not included.
    n_origin : int
        Near-zero roots (|s| <= ``radius``), in either half-plane.
    residual : float
        Distance of the winding count from an integer (0 for a clean count).
    n_points : int
        Frequencies (and arc points) evaluated.
    radius : float
        rho, the near-zero radius, 1/s.
    unstable : tuple of gustloads.rigid.Root
        The counted roots that could be located (growth rate, frequency, modes).
    neutral : tuple of gustloads.rigid.Root
        Near-zero roots in the right half-plane that the rule excuses.
    static_min : float
        Smallest eigenvalue (real part) of M^-1 (K + q Re Q_hh(0)), (rad/s)^2.
    """

    n_unstable: int
    n_origin: int
    residual: float
    n_points: int
    radius: float = 0.0
    unstable: tuple = ()
    neutral: tuple = ()
    static_min: float = 0.0

    def reason(self, loop: str = "open loop") -> str:
        """Why a case is refused: the count and each located root."""
        why = (f"{loop} is unstable at this flight condition: {self.n_unstable} root"
               f"{'s' if self.n_unstable != 1 else ''} in the right half-plane (near-zero "
               f"radius {self.radius:.3g} 1/s; static stiffness min {self.static_min:.3g} "
               f"1/s^2)")
        named = 0
        if self.unstable:
            why += ": " + "; ".join(r.describe() + (" and its conjugate" if r.s.imag else "")
                                    for r in self.unstable[:6])
            if len(self.unstable) > 6:
                why += f"; and {len(self.unstable) - 6} more"
            named = sum(1 if r.s.imag == 0 else 2 for r in self.unstable)
        if named < self.n_unstable:
            why += f" ({self.n_unstable - named} not located)"
        return why + "; no valid load"

    def notes(self) -> tuple[str, ...]:
        """Warnings of a stable (or accepted) case: excused near-zero roots, residual."""
        out = []
        if self.neutral:
            top = max(self.neutral, key=lambda r: r.s.real)
            out.append(f"{len(self.neutral)} near-zero rigid-body root"
                       f"{'s' if len(self.neutral) > 1 else ''} in the right half-plane treated "
                       f"as at s = 0 (|s| <= {self.radius:.3g} 1/s, docs/solver.md); the fastest: "
                       + top.describe())
        if self.residual >= RESIDUAL_LIMIT:
            out.append(f"stability count inconclusive (winding residual {self.residual:.2f})")
        return tuple(out)


def _log_det(model: Model, system, ia: InterpolatedAero, omega, q, V):
    """Arg and log|.| of det(i w E - A(i w)), shape (nf,) each.

    From the reduced n x n system and the determinants of the eliminated
    blocks where the system offers it; points where that is not finite (an
    eliminated block singular exactly there) use the full system.
    """
    red = system.reduced(model, ia, omega, q, V, rhs=False) if hasattr(system, "reduced") else None
    if red is not None:
        sign, la = np.linalg.slogdet(red.Z)
        th = np.angle(sign)
        if red.log_det_rest is not None:
            th = th + red.log_det_rest.imag
            la = la + red.log_det_rest.real
        bad = ~np.isfinite(la) | ~np.isfinite(th)
        if not bad.any():
            return th, la
        idx = np.flatnonzero(bad)
        Z, _ = system.assemble_matrices(model, _aero_rows(ia, idx), omega[idx], q, V)
        sign, lf = np.linalg.slogdet(Z)
        th[idx], la[idx] = np.angle(sign), lf
        return th, la
    Z, _ = system.assemble_matrices(model, _with_hh(ia), omega, q, V)
    sign, la = np.linalg.slogdet(Z)
    return np.angle(sign), la


LOOP_DET_LIMIT = 1e8
"""Largest Hadamard ratio (product of the column 2-norms over |det|) of the open-loop modal
matrix F, and of the loop matrix Zc with its terms' magnitudes, at which
:func:`_loop_log_det` is used; beyond it (F or Zc nearly singular there) the point takes the
dense closed-loop determinant (:func:`_log_det`). The ratio bounds the condition number of
the column-equilibrated matrix (Guggenheimer, Edelman and Johnson: cond_2 <= 2 times it), so
the phase of the product is good to about n eps times it (1e-7 rad here, against the pi/4 of
the refinement and the 1e-6 rad of :data:`FROZEN_PHASE_TOL`)."""
_COUNT_GRID_MIN = 64
"""Points below which the count's per-grid values are not kept (refinements, single points)."""
_COUNT = _IdentityCache(16)
"""The count's values kept per process: per aero set and grid its interpolation
(:func:`_count_aero`), per grid, structure and q the modal matrix F, det F and F^-1 B_s
(:func:`_modal_factor`), per structure log det M: what a flight condition's laws share."""


def _count_aero(aero, k, interpolation: str) -> InterpolatedAero:
    """Return the count's aerodynamics at reduced frequencies k: Q_hh's weights alone.

    The open loop's determinant reads nothing else (:func:`modal_matrix` folds the
    weights into its own product) and the closed loop's det path only a few columns and
    rows (:func:`_loop_log_det`), so Q_hc, Q_yh and Q_yc are not interpolated on the
    count's grid (they were most of its cost). Q_hG is zero (``gust=False``). Kept per aero
    set and grid, so that the laws of a flight condition share it and
    :func:`modal_matrix`'s product on it.
    """
    k = np.asarray(k, float)
    key = ("aero", id(aero), id(aero.Q_hh), k.tobytes(), interpolation)
    hit = _COUNT.get(key, aero)
    if hit is not None:
        return hit
    w = interpolation_weights(aero.k, k, interpolation, "hold")
    zero = np.zeros((k.size, aero.Q_hh.shape[1]), complex)
    for a in (w.k, w.re, w.im, zero):
        a.setflags(write=False)
    ia = InterpolatedAero(k=w.k, Q_hh=None, Q_hc=None, Q_hG=zero, Q_yh=None, Q_yc=None,
                          Q_yG=None, x0=0.0, n_extrapolated=w.n_extrapolated, weights=w,
                          Q_hh_table=aero.Q_hh)
    return ia if k.size < _COUNT_GRID_MIN else _COUNT.put(key, aero, ia)


def _modal_factor(model: Model, aero, ia: InterpolatedAero, mbk, omega, q: float,
                  surfaces: bool):
    """Return the count's modal matrix F, slogdet(F) and, with ``surfaces``, F^-1 B_s.

    Kept per interpolation ``ia`` (:func:`_count_aero`'s, one per grid), structure and q,
    F included: a flight condition's laws share them although each law's frequency
    responses, run between the counts, fill :func:`modal_matrix`'s own small cache.
    B_s = [q Q_hc(ik)[:, :, hc], M_hc[:, mc]], shape (nf, n, p): the columns of the
    surfaces that force the modes (hc, mc: the tables' columns that are not zero
    everywhere), whatever the law; a law reads the columns of the surfaces it drives.

    Parameters
    ----------
    mbk : tuple of ndarray
        (M, B, K), shape (n, n) each.

    Returns
    -------
    F : ndarray, shape (nf, n, n), complex
    sign, logabs : ndarray, shape (nf,)
    X : ndarray, shape (nf, n, p), complex, or None (without ``surfaces``)
    log_h : ndarray, shape (nf,), or None
        log of F's Hadamard ratio (column 2-norms over |det F|).
    cols : tuple of int
        The sigma entries of B_s's columns: j for q Q_hc's (deflection), 2 nc + j for
        M_hc's (acceleration).
    """
    held = (*mbk, model.controls.M_hc if model.controls is not None else None)
    # w as well: a grid of the same k (ia) and q at another airspeed has other matrices
    key = ("factor", id(ia), *(id(a) for a in held), float(q),
           np.asarray(omega, float).tobytes())
    hit = _COUNT.get(key, ia, held)
    if hit is not None and (hit[3] is not None or not surfaces):
        return hit
    if hit is None:
        F = modal_matrix(ia, *mbk, omega, q)
        sign, logabs = np.linalg.slogdet(F)
    else:
        F, sign, logabs = hit[:3]
    X, log_h, cols = None, None, ()
    if surfaces:
        mhc = model.controls.M_hc
        nc = mhc.shape[1]
        hc = (np.flatnonzero(np.any(aero.Q_hc != 0, axis=(0, 1)))
              if aero.Q_hc is not None else np.zeros(0, int))
        mc = np.flatnonzero(np.any(mhc != 0, axis=0))
        parts = []
        if hc.size:
            parts.append(q * ia.weights.apply(aero.Q_hc[:, :, hc]))
        if mc.size:
            parts.append(np.broadcast_to(mhc[:, mc].astype(complex),
                                         (F.shape[0],) + mhc[:, mc].shape))
        cols = tuple(hc.tolist()) + tuple((2 * nc + mc).tolist())
        Bs = np.concatenate(parts, axis=2) if parts else np.zeros(F.shape[:2] + (0,), complex)
        X = np.linalg.solve(F, Bs) if Bs.shape[2] else Bs
        Fv = F.view(float)  # interleaved (Re, Im): F's column 2-norms
        sq = np.square(Fv).sum(axis=1)
        log_h = 0.5 * np.log(sq[:, 0::2] + sq[:, 1::2]).sum(axis=1) - logabs
    hit = (F, sign, logabs, X, log_h, cols)
    if F.shape[0] >= _COUNT_GRID_MIN:
        _COUNT.put(key, ia, hit, held)
    return hit


def _loop_log_det(model: Model, system, aero, ia: InterpolatedAero, omega, q: float):
    """Arg and log|.| of a closed loop's det(s I - A_v) at s = i w from the open loop's F.

    Derivation. With xi the modes, z the actuator and controller states and
    sigma = {delta, s delta, s^2 delta} = C_sig z the surfaces' motion, the closed loop
    of :meth:`gustloads.control.ClosedLoopSystem.reduced` is, after the exact
    elimination of v = s xi (which contributes det M^-1),

        F xi + G_s C_sig z = 0,                  F = -w^2 M + i w B + K + q Q_hh,
        (s I - A_zz) z - B_z (C_xi xi + C_as C_sig z) = 0,

    G_s = [q Q_hc, 0, M_hc], the sensors y_p = C_xi xi + C_as sigma
    (C_xi = D0 + s D1 + s^2 D2 + q Q_yh, C_as = [q Q_yc, 0, D2c], a surface sensor a unit
    entry of C_as). Eliminating xi = -F^-1 G_s C_sig z (a Schur complement; F nonsingular
    at the point),

        det(s I - A_v) = det(M)^-1 det(F) det(s I - A_zz - B_z P C_sig),
        P = C_as - C_xi F^-1 G_s,

    P (n_yp x 3 nc) the open-loop plant from the surfaces' motion to the sensors. With
    the balanced loop blocks (:meth:`~gustloads.control.ClosedLoopSystem.loop_blocks`:
    Ab = D^-1 A_zz D, Bb = D^-1 B_z, Cb = C_sig D, a similarity) the last factor is
    det(Zc), Zc = s I - Ab - Bb P Cb, nz x nz. det F is the open loop's own (shared by
    the laws of a flight condition, :func:`_modal_factor`); F^-1 G_s needs only the
    columns of the surfaces that force the modes (shared too), and a law's Cb rows of
    the surfaces it does not drive are zero. So a law costs one nz x nz determinant per
    point instead of its n x n matrix, the n x n determinant and the loop's transfer.
    Equal, by the matrix determinant lemma, to the product that ``reduced`` gives
    (det(s I - A_zz) det(I - C_as T_s) det(F + G_s R C_xi)).

    Returns
    -------
    th, la : ndarray, shape (nf,)
        Radians and log|.|, finite where ``ok``.
    ok : ndarray, shape (nf,), bool
        False where the path is not accurate enough (:data:`LOOP_DET_LIMIT`) or not
        finite: the caller takes the dense determinant there.
    """
    st = model.structure
    out = model.outputs
    s = 1j * np.asarray(omega, float)
    nf = s.size
    _, sign_f, la_f, X, log_h_f, cols = _modal_factor(
        model, aero, ia, (st.M_hh, st.B_hh, st.K_hh), omega, q, True)
    Ab, Bb, Cb = system.loop_blocks()
    nz = Ab.shape[0]
    nc = system.C_d.shape[0]
    sens = system.sensor_rows
    # the law's sigma entries among B_s's columns (Cb's other rows are zero: not driven)
    live, CX, aCX, qyc = _loop_sensors(model, system, aero, ia, omega, q, X, cols)
    Cd = Cb[np.asarray(cols, int)[live]]  # (p_d, nz)
    CasCb = np.zeros((nf, len(sens), nz), complex)
    block = {"delta": 0, "rate": 1, "acc": 2}
    i = 0
    for r, (kind, ref) in enumerate(sens):
        if kind != "output":
            CasCb[:, r] = Cb[block[kind] * nc + ref]
            continue
        if qyc is not None:
            CasCb[:, r] += qyc[:, i] @ Cb[:nc]
        if out.D2c is not None:
            CasCb[:, r] += out.D2c[ref] @ Cb[2 * nc:]
        i += 1
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        P = CasCb - CX @ Cd  # (nf, n_yp, nz): P Cb
        Zc = np.matmul(Bb, P)  # B_z P C_sig, balanced; Zc = s I - Ab - that, in place
        np.negative(Zc, out=Zc)
        Zc -= Ab
        diag = np.arange(nz)
        Zc[:, diag, diag] += s[:, None]
        sign_c, la_c = np.linalg.slogdet(Zc)
        # Zc's Hadamard ratio with its terms' magnitudes (cancellation in forming it), the
        # column norms from above: |(s I - Ab)_j| = sqrt(w^2 + |Ab_j|^2) (Ab real, s = i w)
        # and sum_r |Bb_r| (|C_as Cb| + |C_xi X| |Cd|)_rj for the loop's rank-n_yp part
        col = np.sqrt(np.asarray(omega, float)[:, None] ** 2 + (Ab**2).sum(axis=0))
        col += np.linalg.norm(Bb, axis=0) @ (np.abs(CasCb) + aCX @ np.abs(Cd))
        log_h_c = np.log(col).sum(axis=1) - la_c
        th = np.angle(sign_f) + np.angle(sign_c)
        la = la_f + la_c - _log_det_m(st)
    limit = math.log(LOOP_DET_LIMIT)
    ok = (np.isfinite(th) & np.isfinite(la) & (log_h_f <= limit) & (log_h_c <= limit))
    return th, la, ok


def _loop_sensors(model: Model, system, aero, ia: InterpolatedAero, omega, q: float, X, cols):
    """Return the sensors' modal part C_xi F^-1 G_s of a closed loop's det path, per grid.

    What :func:`_loop_log_det` needs of the sensors that does not depend on the law's loop
    blocks: per output sensor C_xi = D0 + s D1 + s^2 D2 + q Q_yh (s = i w) times
    X = F^-1 B_s on the columns the law drives, and q Q_yc. Kept per grid, F^-1 B_s,
    sensors and driven columns: the laws of a flight condition with the same sensors and
    surfaces (eq48 and eq48-half of the CS-25 deck) share it.

    Returns
    -------
    live : ndarray of int
        The driven columns among B_s's (``cols``).
    CX : ndarray, shape (nf, n_yp, p_d), complex
        C_xi X[:, :, live]; zero rows for the surface sensors.
    aCX : ndarray, shape (nf, n_yp, p_d)
        abs(CX).
    qyc : ndarray, shape (nf, n_out, nc), complex, or None
        q Q_yc of the output sensors.
    """
    Cb = system.loop_blocks()[2]
    sens = system.sensor_rows
    live = np.flatnonzero(Cb[list(cols)].any(axis=1)) if cols else np.zeros(0, int)
    refs = tuple(ref for kind, ref in sens if kind == "output")
    key = ("sensors", id(ia), id(X), id(model.outputs), tuple(sens), tuple(live.tolist()),
           float(q))
    held = (X, model.outputs)
    hit = _COUNT.get(key, ia, held)
    if hit is not None:
        return hit
    out = model.outputs
    nf = omega.size
    s = 1j * np.asarray(omega, float)
    w = ia.weights
    refl = list(refs)
    qyh = q * w.apply(aero.Q_yh[:, refl]) if refs and aero.Q_yh is not None else None
    qyc = q * w.apply(aero.Q_yc[:, refl]) if refs and aero.Q_yc is not None else None
    Cxi = np.zeros((nf, len(sens), model.structure.n), complex)
    i = 0
    for r, (kind, ref) in enumerate(sens):
        if kind != "output":
            continue
        Cxi[:, r] = out.D0[ref] + s[:, None] * out.D1[ref] + (s**2)[:, None] * out.D2[ref]
        if qyh is not None:
            Cxi[:, r] += qyh[:, i]
        i += 1
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        CX = Cxi @ X[:, :, live]  # (nf, n_yp, p_d)
        hit = (live, CX, np.abs(CX), qyc)
    return hit if nf < _COUNT_GRID_MIN else _COUNT.put(key, ia, hit, held)


def _log_det_m(st) -> float:
    """Return log det M_hh (M positive definite), once per structure."""
    key = ("logdet_m", id(st), id(st.M_hh))
    hit = _COUNT.get(key, st)
    return hit if hit is not None else _COUNT.put(key, st, float(np.linalg.slogdet(st.M_hh)[1]))


def _count_path(model: Model, system) -> str | None:
    """How the count takes its determinants: "open", "loop" or None (:func:`_log_det`).

    "open": the open-loop plant of second-order matrices (its n x n modal matrix);
    "loop": a closed loop offering its loop blocks and sensor rows (:func:`_loop_log_det`).
    """
    if getattr(system, "second_order", None) is not None and getattr(system, "S_c", 1) is None:
        return "open"
    if (hasattr(system, "loop_blocks") and hasattr(system, "sensor_rows")
            and model.controls is not None and getattr(system, "n", None) == model.structure.n):
        return "loop"
    return None


def _count_log_det(model: Model, system, path: str, aero, k, omega, q, V, interpolation):
    """Arg and log|.| of det(i w E - A(i w)) on the count's points, shape (nf,) each.

    The open loop: slogdet of its modal matrix (as :func:`_log_det`, on
    :func:`_count_aero`'s interpolation); a closed loop: :func:`_loop_log_det`. Points
    where that is not finite or not accurate take :func:`_log_det` on fully interpolated
    aerodynamics.
    """
    ia = _count_aero(aero, k, interpolation)
    if path == "open":
        sign, la = _modal_factor(model, aero, ia, system.second_order, omega, q, False)[1:3]
        th = np.angle(sign)
        ok = np.isfinite(la)
    else:
        th, la, ok = _loop_log_det(model, system, aero, ia, omega, q)
    if not ok.all():
        th, la = th.copy(), la.copy()
        idx = np.flatnonzero(~ok)
        full = interpolate_aero(aero, np.asarray(k)[idx], L=model.reference_length, x0=0.0,
                                method=interpolation, extrapolation="hold", gust=False,
                                lazy_hh=True)
        th[idx], la[idx] = _log_det(model, system, full, np.asarray(omega)[idx], q, V)
    return th, la


STABILITY_POINTS = 600
RESIDUAL_LIMIT = 0.1
"""A winding number this far (or farther) from an integer is an inconclusive count: the
case gets no load unless ``solver.stability: warn`` (the contour passed too close to a
root for the phase to be followed)."""
STABILITY_MAX_POINTS = 20000
ARC_POINTS = 33
TOP_MARGIN = 50
"""The axis grid's ratio is that of STABILITY_POINTS samples from rho to TOP_MARGIN times the
largest of the table's top (rad/s) and V/L. The samples end at the first point at or above the
table's top (the frozen system's eigenvalues give the rest, :func:`_frozen_tail`); where they
cannot, at TOP_MARGIN times the largest frozen eigenvalue, that top and V/L: F(s) -> det E
beyond."""


def _axis_grid(rho: float, w_ref: float, w_top: float, f):
    """Return the axis sweep's first samples rho r^j (j = 0, 1, ..., to w_top) and f there.

    r = (w_ref/rho)^(1/(STABILITY_POINTS - 1)) with w_ref of the model and flight
    alone (not of the system: TOP_MARGIN max(top of the table, V/L) <= w_top), so that the
    first STABILITY_POINTS samples, up to w_ref, are the same for every control law of
    a flight condition (their interpolated aerodynamics and modal matrices are then
    shared: :func:`interpolate_aero`, :func:`modal_matrix`); a law's poles above w_ref
    extend the grid with the same ratio. No step is coarser than that of
    STABILITY_POINTS samples over (rho, w_top).

    Returns
    -------
    x : ndarray, shape (m,), rad/s, ascending
    values : tuple of ndarray, shape (m,) each
        f(x), evaluated on the shared part and the extension separately.
    """
    x = np.geomspace(rho, w_ref, STABILITY_POINTS)
    vals = f(x)
    if w_top > w_ref:
        step = np.log(w_ref / rho) / (STABILITY_POINTS - 1)
        more = np.exp(np.log(w_ref) + step * np.arange(1, int(np.ceil(np.log(w_top / w_ref)
                                                                         / step)) + 1))
        ext = f(more)
        x = np.concatenate([x, more])
        vals = tuple(np.concatenate([a, b]) for a, b in zip(vals, ext))
    return x, vals


def _table_grid(rho: float, w_ref: float, w_tab: float) -> np.ndarray:
    """:func:`_axis_grid`'s samples up to the first at or above ``w_tab``, read-only.

    Kept per (rho, w_ref, w_tab): the laws of a flight condition sweep the same points.
    """
    key = (float(rho), float(w_ref), float(w_tab))
    x = _TABLE_GRIDS.get(key)
    if x is None:
        x = np.geomspace(rho, w_ref, STABILITY_POINTS)
        x = x[:int(np.searchsorted(x, w_tab)) + 1].copy()
        x.setflags(write=False)
        if len(_TABLE_GRIDS) >= 8:
            _TABLE_GRIDS.pop(next(iter(_TABLE_GRIDS)))
        _TABLE_GRIDS[key] = x
    return x


_TABLE_GRIDS: dict[tuple, np.ndarray] = {}


def _wrapped(d):
    """Phase differences d (radians) brought to [-pi, pi) (their principal values)."""
    return np.mod(np.asarray(d) + np.pi, 2 * np.pi) - np.pi


FROZEN_PHASE_TOL = 1e-6
"""Largest difference (radians, modulo 2 pi) between the sweep's phase at its first point
above the table's top and the frozen system's there (from its eigenvalues): beyond it the
sweep is sampled to TOP_MARGIN times the eigenvalues instead (:func:`_frozen_tail`)."""


def _frozen_tail(lam, w0: float, th0: float, ns: int, a: float):
    """Change of arg F(i w) for w from w0 to infinity, F = det(i w E - A_top) / (i w + a)^ns.

    Above the table's top the sweep holds the aerodynamics, so the system is frozen:
    det(i w E - A_top) = det(E) prod_i (i w - lambda_i) exactly, lambda_i its ns finite
    eigenvalues. Proof of the sum: as w runs from w0 to infinity, i w - lambda_i runs
    along a vertical half-line that misses 0 (no root on the axis above w0), seen from 0
    under an angle below pi, and ends pointing along +i; so its argument changes by the
    principal value of pi/2 - arg(i w0 - lambda_i). So does i w + a (a > 0) for the
    pole's factor. As w -> infinity F -> det E, a constant: no phase is left beyond.

    Parameters
    ----------
    lam : ndarray, shape (ns,), complex
        The frozen system's eigenvalues, 1/s.
    w0 : float
        Where the sweep's samples end, rad/s (at or above the table's top).
    th0 : float
        The sweep's phase at w0 less arg det E, radians.
    ns : int
    a : float
        The pole's V/L, 1/s.

    Returns
    -------
    float or None
        Radians; None where a root lies on the axis above w0 or the eigenvalues' phase
        at w0 differs from ``th0`` by more than :data:`FROZEN_PHASE_TOL` (then the
        caller samples).
    """
    z = 1j * w0 - np.asarray(lam, complex)
    if np.any(z == 0) or np.any((z.real == 0) & (z.imag <= 0)):
        return None
    at = np.angle(z)
    pole = math.atan2(w0, a)
    if abs(float(_wrapped(np.sum(at) - ns * pole - th0))) > FROZEN_PHASE_TOL:
        return None
    return float(np.sum(_wrapped(np.pi / 2 - at)) - ns * (np.pi / 2 - pole))


def _refined(f, x, values=None, tol=np.pi / 4, geometric=True):
    """Sample f (phase, log|.|) on x, refined until no phase step exceeds ``tol``.

    ``values``: f(x) when the caller has it.
    """
    th, la = f(x) if values is None else values
    for _ in range(30):
        bad = np.abs(_wrapped(np.diff(th))) > tol
        if not bad.any() or x.size > STABILITY_MAX_POINTS:
            break
        mid = np.sqrt(x[:-1][bad] * x[1:][bad]) if geometric else 0.5 * (x[:-1][bad]
                                                                          + x[1:][bad])
        thm, lam_ = f(mid)
        x = np.concatenate([x, mid])
        order = np.argsort(x)
        x, th, la = x[order], np.concatenate([th, thm])[order], np.concatenate([la, lam_])[order]
    return x, th, la


def stability(model: Model, flight: FlightCondition, system=None, *,
              interpolation: str = "spline", mach_tolerance: float = 1e-6,
              locate: bool = True) -> Stability:
    """Count unstable roots by the argument principle (Nyquist on the determinant).

    F(s) = det(s E - A(s)) / (s + a)^ns has no poles in the right half-plane
    (aerodynamics are causal), so its winding along the contour s = i w,
    w from -inf to +inf, indented to the right of the origin by the half
    circle |s| = rho, counts the right-half-plane zeros outside that half
    disk: Z = -(total change of arg F)/(2 pi), by conjugate symmetry twice the
    change over the arc (from s = rho to i rho) and the axis (rho to inf).
    rho is the near-zero radius of :mod:`gustloads.rigid`; on the arc the
    aerodynamics are their quasi-steady continuation (exact at s = +-i rho).
    The roots inside (near-zero roots) come from the quasi-steady eigenvalue
    problem; those in the right half-plane are counted unless the rule
    excuses them (rigid-dominated, and no negative static stiffness). Above
    the largest tabulated k the aerodynamics are held: the system is frozen
    there, and the axis's phase from the table's top to infinity comes from
    its eigenvalues, exactly (:func:`_frozen_tail`; checked against the
    sampled phase where the samples end). The arc's change of phase comes
    from the continuation's roots, exactly
    (:func:`gustloads.rigid.arc_phase_change`); the axis below the table's
    top is sampled (:func:`_axis_grid`'s points) and refined until no phase
    step exceeds pi/4. With ``locate``, counted roots are located (g-method
    continuation) for the reason of a refusal.

    Returns
    -------
    Stability

    Raises
    ------
    SolveError
        A flight speed so low that rho^2 underflows (the quasi-steady continuation
        cannot be formed): the job's cases fail with this reason.
    """
    given = system
    system = open_loop_plant(model) if system is None else system
    aero = model.aero_for_mach(flight.aero_set_mach, mach_tolerance)
    V, q, L = flight.tas_mps, flight.q_pa, model.reference_length
    ns = system.ns
    a_ref = V / L
    w_tab = aero.k[-1] * V / L
    rm = _rigid_modes(model)
    rho = rigid.near_zero_radius(model, V, rm)
    if not rho * rho >= np.finfo(float).tiny:
        # the quasi-steady continuation's s^2 coefficient is a difference over rho^2
        raise SolveError(
            f"stability count: flight speed {V:.3g} m/s is too low: the near-zero radius "
            f"rho = {rho:.3g} 1/s ({rigid.NEAR_ZERO_FRACTION:g} min(V/L, w_e1)) squared "
            f"underflows; expected V/L of at least "
            f"{math.sqrt(np.finfo(float).tiny) / rigid.NEAR_ZERO_FRACTION:.3g} 1/s")

    path = _count_path(model, system)

    def phase(w):
        if path is None:
            ia = interpolate_aero(aero, w * L / V, L=L, x0=0.0,
                                  x_smooth=model.gust_reference_x, method=interpolation,
                                  extrapolation="hold", gust=False, lazy_hh=True)
            th, la = _log_det(model, system, ia, w, q, V)
        else:
            th, la = _count_log_det(model, system, path, aero, w * L / V, w, q, V,
                                    interpolation)
        return th - ns * np.angle(1j * w + a_ref), la - ns * np.log(np.abs(1j * w + a_ref))

    # the quasi-steady continuation's polynomial (the near-zero roots and the arc) and the
    # system frozen at the top of the table (the sweep holds the aerodynamics above it),
    # assembled together
    coeffs, ia0 = rigid.quasi_steady_coefficients(model, aero, rho * L / V, interpolation)
    ia = interpolate_aero(aero, np.array([aero.k[-1]]), L=L, x0=0.0, method=interpolation,
                          extrapolation="hold", gust=False)
    poly, Z_top = rigid.polynomial_and_frozen(model, system, coeffs, ia0, q, V, rho, ia)
    inside, coeffs, ia0 = _near_zero_roots(model, given, system, aero, q, V, rho,
                                           interpolation, rm)

    # the continuation's system matrix is a quadratic in s (the roots inside come from it):
    # [1, s, s^2] @ [Z0; Z1; Z2], one product (broadcast complex arithmetic costs 20 times more)
    P = np.stack(poly).reshape(3, -1)

    def arc(theta):
        s = rho * np.exp(1j * theta)
        Zs = (np.stack([np.ones_like(s), s, s * s], axis=1) @ P).reshape(s.size, ns, ns)
        sign, la = np.linalg.slogdet(Zs)
        return (np.angle(sign) - ns * np.angle(s + a_ref),
                la - ns * np.log(np.abs(s + a_ref)))

    # the frozen system: det(i w E - A_top) = det(E) prod(i w - lambda_i) there, exactly
    lim = max(w_tab, a_ref)
    arg_det_e = 0.0  # E = diag(I, M) (M positive definite) or I
    if getattr(system, "second_order", None) is not None or not hasattr(system, "E"):
        A = -Z_top
        if getattr(system, "second_order", None) is not None:
            # E = diag(I, M): the same eigenvalues from the standard problem E^-1 A
            n = model.structure.n
            A[n:] = np.linalg.solve(system.second_order[0], A[n:])
        lam = np.linalg.eigvals(A)
    else:
        from scipy.linalg import eigvals  # the generalized problem (numpy has none)

        lam = eigvals(-Z_top, system.E)
        arg_det_e = float(np.angle(np.linalg.slogdet(system.E)[0]))
    frozen = lam if lam.size == ns and np.all(np.isfinite(lam)) else None
    lam = lam[np.isfinite(lam)]
    # the arc's change from the continuation's roots (rigid.arc_phase_change: exact, no
    # samples), the pole (s + a)^ns outside it; sampled where a root sits at an end
    lam_all, _ = rigid.polynomial_roots(model, system, coeffs, ia0, q, V, rho)
    # (the pole's term: arg(i rho + a) - arg(rho + a), a > rho)
    arc_change = rigid.arc_phase_change(lam_all, rho) - ns * math.atan2(rho, a_ref)
    if np.isfinite(arc_change):
        tha = arc(np.array([np.pi / 2]))[0]
    else:
        _, tha, _ = _refined(arc, np.linspace(0.0, np.pi / 2, ARC_POINTS), geometric=False)
        arc_change = float(np.sum(_wrapped(np.diff(tha))))
    w_ref = TOP_MARGIN * lim
    tail = None
    if frozen is not None:
        # sampled up to the first grid point at or above the table's top, the rest from
        # the frozen system's eigenvalues (_frozen_tail); the grid is _axis_grid's
        w, th, _ = _refined(phase, _table_grid(rho, w_ref, w_tab))
        tail = _frozen_tail(frozen, float(w[-1]), th[-1] - arg_det_e, ns, a_ref)
    if tail is None:
        # sampled to TOP_MARGIN times the frozen eigenvalues, where F -> det E: the
        # remaining phase returns to a multiple of 2 pi
        w_top = TOP_MARGIN * max(float(np.max(np.abs(lam), initial=0.0)), lim)
        w, th, _ = _refined(phase, *_axis_grid(rho, w_ref, w_top, phase))
        tail = 0.0
    # the arc ends at s = i rho with the tabulated aerodynamics' value (continuation exact
    # there up to rounding); the axis starts at the same point
    total = (arc_change + float(_wrapped(th[0] - tha[-1])) + np.sum(_wrapped(np.diff(th)))
             + tail)
    z = -total / np.pi
    n_out = int(round(z))
    static_min = rigid.static_stiffness_min(model, coeffs, q)
    statically_stable = static_min >= -rigid.STATIC_FRACTION * min(rm.w_elastic, a_ref) ** 2
    rhp = [r for r in inside if r.s.real > 0]
    # inside rho: elastic roots count; rigid ones are neutral, unless the static stiffness is
    # negative and no root outside accounts for it (a heavily damped static instability)
    neutral = tuple(r for r in rhp if rigid.is_neutral(r, rho)
                    and (statically_stable or n_out > 0 or r.s.imag != 0))
    counted_in = [r for r in rhp if r not in neutral]
    n = max(n_out, 0) + len(counted_in)
    located: list = []
    if n and locate:
        located = rigid.locate_unstable_roots(model, system, aero, q, V, rho, interpolation, rm)
    return Stability(n_unstable=n, n_origin=len(inside), residual=float(abs(z - n_out)),
                     n_points=int(w.size + tha.size), radius=float(rho),
                     unstable=tuple(counted_in) + tuple(located), neutral=neutral,
                     static_min=static_min)
