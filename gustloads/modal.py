"""Modal (block-diagonal) form of the exact first-order-hold recursion.

The state-space simulation steps x_{k+1} = Phi x_k + G0 u_k + G1 u_{k+1}
(:func:`gustloads.statespace.discretize_foh`). With the states split into
the free integrators x_f (rigid-body displacements, and the rates of modes
with no aerodynamic force on them: the defective pair at s = 0) and the rest
x_r, A is block lower triangular,

    x_r' = A_rr x_r + B_r u,    x_f' = A_fr x_r + A_ff x_f + B_f u,

with A_ff nilpotent (a chain of integrators: exp(A_ff dt) is the exact
Jordan-block step, e.g. [[1, dt], [0, 1]]). A_rr is diagonalised,
A_rr = V diag(lambda) V^-1, so x_r = V z with

    z_{k+1} = exp(lambda dt) z_k + V^-1 (G0_r u_k + G1_r u_{k+1}),

one complex multiply-add per mode and step (one of each conjugate pair: the
other is its conjugate), instead of a dense nx x nx product. The
recurrences run as blocked scans (a short loop over steps within blocks, all
blocks at once, then one over the blocks' carries), so the Python loop is
O(sqrt(nt)) per chunk of time, not O(nt). The drive terms use the very G0,
G1 of the dense recursion; the result differs from it by the rounding of the
change of basis (cond(V) times machine precision), which is checked:
:func:`modal_recursion` returns None when V is too ill-conditioned, and the
dense recursion is then the one to use.

This module imports numpy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MODAL_COND_LIMIT = 1e7
"""Largest condition number of the eigenvector matrix V of A_rr accepted: the modal results
then agree with the dense recursion to about cond(V) * 1e-16 (relative)."""
FREE_STATE_TOL = 1e-13
"""A state whose column of A (rows of the non-free states) is below this, relative to max|A|,
is a free integrator."""
CHUNK_ELEMENTS = 1 << 20
"""Modal states x batch columns x steps held at a time (complex: 16 MB)."""


@dataclass(frozen=True)
class ModalRecursion:
    """The modal data of one discretised system.

    Attributes
    ----------
    rest, free : ndarray of int
        Indices of the diagonalised and of the free-integrator states.
    phi : ndarray, shape (nm,), complex
        exp(lambda dt) of the kept eigenvalues (real ones, and the one of each
        conjugate pair with positive imaginary part).
    weight : ndarray, shape (nm,)
        1 for a real eigenvalue, 2 for a pair (x_r = Re sum weight V z).
    V : ndarray, shape (nr, nm), complex
        Their eigenvectors (columns).
    G0, G1 : ndarray, shape (nm, nu), complex
        V^-1 G0_r and V^-1 G1_r (rows of the kept eigenvalues).
    Phi_ff, Phi_fr : ndarray, shapes (nf, nf), (nf, nr)
        The free states' rows of Phi.
    G0_f, G1_f : ndarray, shape (nf, nu)
    cond : float
        Condition number of the full eigenvector matrix.
    """

    rest: np.ndarray
    free: np.ndarray
    phi: np.ndarray
    weight: np.ndarray
    V: np.ndarray
    Vinv: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    Phi_ff: np.ndarray
    Phi_fr: np.ndarray
    G0_f: np.ndarray
    G1_f: np.ndarray
    cond: float


def free_states(A) -> np.ndarray:
    """Free integrators: states whose columns vanish in the rows of all other non-free states.

    Iterated, since removing a free state can free another (the rate of a mode with no
    aerodynamic force feeds only its displacement): a chain at s = 0.

    Returns
    -------
    ndarray of int, increasing
    """
    A = np.asarray(A, float)
    nx = A.shape[0]
    scale = max(float(np.max(np.abs(A), initial=0.0)), np.finfo(float).tiny)
    free = np.zeros(nx, bool)
    while True:
        col = np.max(np.abs(A[~free]), axis=0, initial=0.0)
        new = (col <= FREE_STATE_TOL * scale) & ~free
        if not new.any():
            return np.flatnonzero(free)
        free |= new


def modal_recursion(A, Phi, G0, G1, dt: float) -> ModalRecursion | None:
    """The modal form of x_{k+1} = Phi x_k + G0 u_k + G1 u_{k+1}, Phi = exp(A dt).

    Parameters
    ----------
    A : ndarray, shape (nx, nx)
    Phi, G0, G1 : ndarray, shapes (nx, nx), (nx, nu), (nx, nu)
        The exact first-order-hold discretisation of (A, B) at step dt.
    dt : float
        s.

    Returns
    -------
    ModalRecursion, or None when A_rr's eigenvectors are too ill-conditioned
    (``MODAL_COND_LIMIT``) or the free block is not nilpotent.
    """
    A = np.asarray(A, float)
    nx = A.shape[0]
    free = free_states(A)
    rest = np.setdiff1d(np.arange(nx), free)
    Aff = A[np.ix_(free, free)]
    if free.size and np.max(np.abs(np.linalg.matrix_power(Aff, free.size)), initial=0.0) > 0:
        return None  # not a chain of integrators
    Arr = A[np.ix_(rest, rest)]
    if rest.size:
        lam, V = np.linalg.eig(Arr)
        cond = float(np.linalg.cond(V))
        if not np.isfinite(cond) or cond > MODAL_COND_LIMIT:
            return None
        Vinv = np.linalg.inv(V)  # the change of basis itself (a solve per drive would be the same)
        keep = lam.imag >= 0  # LAPACK returns exact conjugate pairs and exactly real eigenvalues
        weight = np.where(lam.imag[keep] > 0, 2.0, 1.0)
        phi = np.exp(lam[keep] * dt)
        V, Vinv = V[:, keep], Vinv[keep]
    else:
        cond = 1.0
        phi = np.zeros(0, complex)
        weight = np.zeros(0)
        V = np.zeros((0, 0), complex)
        Vinv = np.zeros((0, 0), complex)
    return ModalRecursion(rest=rest, free=free, phi=phi, weight=weight, V=V, Vinv=Vinv,
                          G0=Vinv @ G0[rest], G1=Vinv @ G1[rest],
                          Phi_ff=Phi[np.ix_(free, free)], Phi_fr=Phi[np.ix_(free, rest)],
                          G0_f=G0[free], G1_f=G1[free], cond=cond)


def _scan(phi, d, z0):
    """z_0 = z0, z_{k+1} = phi z_k + d_k: all n + 1 states, shape (n + 1, m, nb).

    A blocked scan: within blocks of L ~ sqrt(n) steps, from zero, all blocks at
    once (L vectorised steps), then the blocks' starting states (n / L steps), then
    z = phi^(i+1) start + within-block part.

    Parameters
    ----------
    phi : ndarray, shape (m,), complex
    d : ndarray, shape (n, m, nb), complex
    z0 : ndarray, shape (m, nb), complex
    """
    n, m, nb = d.shape
    out = np.empty((n + 1, m, nb), complex)
    out[0] = z0
    if n == 0:
        return out
    L = max(1, int(np.sqrt(n)))
    nblk = -(-n // L)
    D = np.zeros((nblk * L, m, nb), complex)
    D[:n] = d
    D = D.reshape(nblk, L, m, nb)
    W = np.empty_like(D)
    ph = phi[:, None]
    w = D[:, 0].copy()
    W[:, 0] = w
    for i in range(1, L):
        w *= ph
        w += D[:, i]
        W[:, i] = w
    P = phi[None, :] ** np.arange(1, L + 1)[:, None]  # (L, m): phi^(i+1)
    start = np.empty((nblk, m, nb), complex)
    start[0] = z0
    PL = P[-1][:, None]
    for b in range(1, nblk):
        start[b] = PL * start[b - 1] + W[b - 1, -1]
    W += P[None, :, :, None] * start[:, None]
    out[1:] = W.reshape(nblk * L, m, nb)[:n]
    return out


def _free_scan(Phi_ff, e, x0):
    """x_0 = x0, x_{k+1} = Phi_ff x_k + e_k for the (small) free block: (n + 1, nf, nb)."""
    n, nf, nb = e.shape
    out = np.empty((n + 1, nf, nb))
    out[0] = x0
    if n == 0 or nf == 0:
        out[1:] = 0.0 if nf == 0 else out[1:]
        return out
    L = max(1, int(np.sqrt(n)))
    nblk = -(-n // L)
    E = np.zeros((nblk * L, nf, nb))
    E[:n] = e
    E = E.reshape(nblk, L, nf, nb)
    W = np.empty_like(E)
    w = E[:, 0].copy()
    W[:, 0] = w
    for i in range(1, L):
        w = Phi_ff @ w + E[:, i]
        W[:, i] = w
    P = np.empty((L, nf, nf))
    P[0] = Phi_ff
    for i in range(1, L):
        P[i] = Phi_ff @ P[i - 1]
    start = np.empty((nblk, nf, nb))
    start[0] = x0
    for b in range(1, nblk):
        start[b] = P[-1] @ start[b - 1] + W[b - 1, -1]
    W += np.einsum("ipq,bqc->bipc", P, start)
    out[1:] = W.reshape(nblk * L, nf, nb)[:n]
    return out


def simulate_modal(rec: ModalRecursion, C, D, U, x_init=None, keep_states: bool = False):
    """Outputs (and optionally states) for inputs U (nt, nu, nb), as the dense recursion.

    Parameters
    ----------
    rec : ModalRecursion
    C, D : ndarray, shapes (ny, nx), (ny, nu)
    U : ndarray, shape (nt, nu, nb)
        Inputs at the steps, linear in between.
    x_init : ndarray, shape (nx, nb) or (nx, 1), optional
        State at the first step (default zero).
    keep_states : bool

    Returns
    -------
    X : ndarray, shape (nt, nx, nb), or None without ``keep_states``
    Y : ndarray, shape (nt, ny, nb)
    x_last : ndarray, shape (nx, nb)
    """
    U = np.asarray(U, float)
    nt, nu, nb = U.shape
    nx = rec.rest.size + rec.free.size
    ny = C.shape[0]
    x = np.zeros((nx, nb)) if x_init is None else np.broadcast_to(np.asarray(x_init, float),
                                                                   (nx, nb))
    CV = (C[:, rec.rest] @ rec.V) * rec.weight  # (ny, nm): y_r = Re(CV z)
    Cf = C[:, rec.free]
    nm = rec.phi.size
    z = rec.Vinv @ x[rec.rest] if nm else np.zeros((0, nb), complex)
    xf = x[rec.free].copy()
    X = np.empty((nt, nx, nb)) if keep_states else None
    Y = np.empty((nt, ny, nb))
    step = max(16, CHUNK_ELEMENTS // max(1, (nm + rec.free.size) * nb))
    Vr = rec.V * rec.weight
    a = 0
    while a < nt:
        b = min(a + step, nt)
        Uc = U[a:b]  # steps a..b-1; the recursion into step k uses U[k-1], U[k]
        if b - a > 1:
            d = _apply(rec.G0, Uc[:-1]) + _apply(rec.G1, Uc[1:])
            Z = _scan(rec.phi, d, z)  # (b - a, nm, nb)
        else:
            Z = z[None]
        Xr = _apply_real(Vr, Z) if (keep_states or rec.free.size) else None
        if rec.free.size:
            if b - a > 1:
                e = (_apply(rec.Phi_fr, Xr[:-1]) + _apply(rec.G0_f, Uc[:-1])
                     + _apply(rec.G1_f, Uc[1:]))
                Xf = _free_scan(rec.Phi_ff, e, xf)
            else:
                Xf = xf[None]
        Y[a:b] = _apply_real(CV, Z) + _apply(D, Uc)
        if rec.free.size:
            Y[a:b] += _apply(Cf, Xf)
        if keep_states:
            X[a:b][:, rec.rest] = Xr
            if rec.free.size:
                X[a:b][:, rec.free] = Xf
        z = Z[-1]
        if rec.free.size:
            xf = Xf[-1]
        if b < nt:  # the step from the chunk's last step b - 1 into the next chunk's first
            xr_last = np.real(Vr @ z) if nm else np.zeros((0, nb))
            u0, u1 = U[b - 1], U[b]
            z = rec.phi[:, None] * z + rec.G0 @ u0 + rec.G1 @ u1
            xf = rec.Phi_ff @ xf + rec.Phi_fr @ xr_last + rec.G0_f @ u0 + rec.G1_f @ u1
        a = b
    x_last = np.empty((nx, nb))
    x_last[rec.rest] = np.real(Vr @ Z[-1]) if nm else 0.0
    x_last[rec.free] = Xf[-1] if rec.free.size else 0.0
    return X, Y, x_last


def _apply(M, Z):
    """M (p, q) applied to every Z[t] (q, nb): (nt, p, nb)."""
    return np.matmul(M, Z)


def _apply_real(M, Z):
    """Re(M Z[t]) for complex M (p, q) and Z (nt, q, nb): (nt, p, nb), real."""
    if M.shape[1] == 0:
        return np.zeros((Z.shape[0], M.shape[0], Z.shape[2]))
    return M.real @ Z.real - M.imag @ Z.imag
