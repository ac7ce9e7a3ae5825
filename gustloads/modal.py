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
other is its conjugate), instead of a dense nx x nx product; each mode's
recurrence is a first-order scan over the steps of a chunk of time (one vectorised
step for all modes and gusts at a time; a power of phi once the inputs are over), and
each free state is a cumulative sum in the chain's order. The drive terms use the very G0,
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
"""Largest condition number (1-norm: ||V||_1 ||V^-1||_1, within a factor nx of the 2-norm's)
of the eigenvector matrix V of A_rr accepted: the modal results then agree with the dense
recursion to about cond(V) * 1e-16 (relative)."""
FREE_STATE_TOL = 1e-13
"""A state whose column of A (rows of the non-free states) is below this, relative to max|A|,
is a free integrator."""
UNDERFLOW = 1e-250
"""Powers of phi below this are set to zero: a decayed state's exact value is negligible at
any output scale, and subnormal floating-point arithmetic is about 100 times slower."""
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
        if not np.all(np.isfinite(V)):
            return None
        try:
            Vinv = np.linalg.inv(V)  # the change of basis (a solve per drive would be the same)
        except np.linalg.LinAlgError:
            return None
        # the 1-norm condition from the inverse at hand: numpy's SVD of V took 0.2-0.7 s
        # for the GTA's 97 states, longer than the whole simulation of a gust
        cond = float(np.linalg.norm(V, 1) * np.linalg.norm(Vinv, 1))
        if not np.isfinite(cond) or cond > MODAL_COND_LIMIT:
            return None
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


def _scan(phi, d, z0, out):
    """out[:, 0] = z0, out[:, k+1] = phi out[:, k] + d[:, k]; out shape (m, n + 1, nb).

    Step by step, each step one pass over the (m, nb) states of all modes and
    gusts: the states stay where the output product reads them, where the former
    blocked scan's 4-d transposes cost more than the recursion. ``d`` None: no
    drive (the inputs are zero), out[:, k] = phi^k z0.

    Parameters
    ----------
    phi : ndarray, shape (m,), real or complex
    d : ndarray, shape (m, n, nb), of phi's type, or None
    z0 : ndarray, shape (m, nb)
    out : ndarray, shape (m, n + 1, nb), of phi's type
    """
    m, n1, nb = out.shape
    out[:, 0] = z0
    if n1 == 1:
        return out
    if d is None:
        # free decay: powers of phi; those below UNDERFLOW are zero (no subnormal arithmetic)
        P = phi[:, None] ** np.arange(1, n1)[None, :]
        P[np.abs(P) < UNDERFLOW] = 0.0
        np.multiply(P[:, :, None], out[:, :1], out=out[:, 1:])
        return out
    if not np.may_share_memory(d, out):  # else the caller wrote the drive into out[:, 1:]
        out[:, 1:] = d
    ph = phi[:, None]
    tmp = np.empty((m, nb), out.dtype)
    for k in range(n1 - 1):
        np.multiply(out[:, k], ph, out=tmp)
        out[:, k + 1] += tmp
    return out


def _chain_order(Phi_ff) -> list[int]:
    """An order of the free states in which each depends only on those before it.

    Phi_ff = exp(A_ff dt) of a nilpotent A_ff: triangular after a permutation.
    """
    nf = Phi_ff.shape[0]
    off = np.abs(Phi_ff - np.diag(np.diag(Phi_ff))) > 0
    order: list[int] = []
    left = set(range(nf))
    while left:
        ready = [i for i in sorted(left) if not any(off[i, j] for j in left if j != i)]
        if not ready:
            raise ValueError("free states: not a chain of integrators")
        order += ready
        left -= set(ready)
    return order


def simulate_modal(rec: ModalRecursion, C, D, U, x_init=None, keep_states: bool = False):
    """Outputs (and optionally states) for inputs U (nt, nu, nb), as the dense recursion.

    The modal recurrences run as scans (:func:`_scan`) over chunks of
    steps, the real eigenvalues' in real arithmetic and the pairs' in complex;
    a chunk whose inputs are all zero (the free decay after the gust) is a power
    of phi, with no drive term; the outputs of a chunk are one real and one
    complex product; each free state, in chain order, is a cumulative sum (its
    diagonal entry of exp(A_ff dt) is 1: the exact Jordan-block step).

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
    nr, nf, nm = rec.rest.size, rec.free.size, rec.phi.size
    nx, ny = nr + nf, C.shape[0]
    x = np.zeros((nx, nb)) if x_init is None else np.broadcast_to(np.asarray(x_init, float),
                                                                   (nx, nb))
    Vw = rec.V * rec.weight  # x_r = Re(Vw z)
    # one product for the outputs and the free states' drive by the rest
    CF = np.vstack([C[:, rec.rest] @ Vw, rec.Phi_fr @ Vw])  # (ny + nf, nm)
    Cf = C[:, rec.free]
    G = np.hstack([rec.G0, rec.G1])  # (nm, 2 nu): [u_k; u_k+1] -> drive
    Gf = np.hstack([rec.G0_f, rec.G1_f])
    # a real eigenvalue has a real eigenvector (LAPACK's): its z is real; the imaginary
    # rounding of its rows of V^-1 never reaches Re(Vw z)
    re = rec.phi.imag == 0
    parts = []  # (phi, drive matrix, output columns, kept weighted eigenvectors, state)
    z = rec.Vinv @ x[rec.rest] if nm else np.zeros((0, nb), complex)
    for sel, real in ((re, True), (~re, False)):
        if not sel.any():
            continue
        conv = np.real if real else np.asarray
        parts.append([conv(rec.phi[sel]), conv(G[sel]), conv(CF[:, sel]), conv(Vw[:, sel]),
                      np.array(conv(z[sel]))])
    order = _chain_order(rec.Phi_ff) if nf else []
    xf = np.array(x[rec.free], float)
    X = np.empty((nt, nx, nb)) if keep_states else None
    Y = np.empty((nt, ny, nb))
    step = max(16, CHUNK_ELEMENTS // max(1, (nm + nf) * nb))
    xr_last = np.zeros((nr, nb))
    a = 0
    while a < nt:
        b = min(a + step, nt)
        n = b - a  # the chunk's states at steps a .. b-1
        # inputs feature-first, (nu, n, nb): every product below is one matrix product
        Ut = np.ascontiguousarray(U[a:b].transpose(1, 0, 2))
        UU = np.concatenate([Ut[:, :-1], Ut[:, 1:]]).reshape(2 * nu, (n - 1) * nb)
        driven = n > 1 and bool(np.any(UU))
        R = np.zeros((ny + nf, n * nb))
        Zs = []
        for ph, Gm, CFm, _, zm in parts:
            Z = np.empty((ph.size, n, nb), ph.dtype)
            if n == 1:
                Z[:, 0] = zm
            elif driven:
                d = Z[:, 1:]  # the drive, then the states in its place
                if ph.dtype.kind == "c":
                    d.real = (Gm.real @ UU).reshape(ph.size, n - 1, nb)
                    d.imag = (Gm.imag @ UU).reshape(ph.size, n - 1, nb)
                else:
                    d[...] = (Gm @ UU).reshape(ph.size, n - 1, nb)
                _scan(ph, d, zm, Z)
            else:
                _scan(ph, None, zm, Z)
            Zf = Z.reshape(ph.size, n * nb)
            R += (CFm @ Zf).real if ph.dtype.kind == "c" else CFm @ Zf
            Zs.append(Z)
        R = R.reshape(ny + nf, n, nb)
        Yc = R[:ny] + (D @ Ut.reshape(nu, n * nb)).reshape(ny, n, nb)
        if nf:
            Xf = np.empty((nf, n, nb))
            Xf[:, 0] = xf
            if n > 1:
                e = R[ny:, :-1] + ((Gf @ UU).reshape(nf, n - 1, nb) if driven else 0.0)
                for i in order:  # x_i(k+1) = Phi_ii x_i(k) + sum_j<i Phi_ij x_j(k) + e_i(k)
                    f = e[i]
                    for j in order[:order.index(i)]:
                        if rec.Phi_ff[i, j] != 0:
                            f = f + rec.Phi_ff[i, j] * Xf[j, :-1]
                    if rec.Phi_ff[i, i] == 1.0:
                        np.cumsum(f, axis=0, out=Xf[i, 1:])
                        Xf[i, 1:] += xf[i]
                    else:  # (rounding in exp(A_ff dt)): step by step
                        for k in range(n - 1):
                            Xf[i, k + 1] = rec.Phi_ff[i, i] * Xf[i, k] + f[k]
            Yc += (Cf @ Xf.reshape(nf, n * nb)).reshape(ny, n, nb)
        Y[a:b] = Yc.transpose(1, 0, 2)
        if keep_states:
            Xr = np.zeros((nr, n * nb))
            for (ph, _, _, Vm, _), Z in zip(parts, Zs):
                P = Vm @ Z.reshape(ph.size, n * nb)
                Xr += P.real if ph.dtype.kind == "c" else P
            X[a:b, rec.rest] = Xr.reshape(nr, n, nb).transpose(1, 0, 2)
            if nf:
                X[a:b, rec.free] = Xf.transpose(1, 0, 2)
        xr_last = np.zeros((nr, nb))
        for part, Z in zip(parts, Zs):
            part[4] = Z[:, -1].copy()
            P = part[3] @ part[4]
            xr_last += P.real if P.dtype.kind == "c" else P
        if nf:
            xf = Xf[:, -1].copy()
        if b < nt:  # the step from the chunk's last step b - 1 into the next chunk's first
            u0, u1 = U[b - 1], U[b]
            xf = rec.Phi_ff @ xf + rec.Phi_fr @ xr_last + rec.G0_f @ u0 + rec.G1_f @ u1
            uu = np.concatenate([u0, u1])
            for part in parts:
                part[4] = part[0][:, None] * part[4] + part[1] @ uu
        a = b
    x_last = np.empty((nx, nb))
    x_last[rec.rest] = xr_last
    x_last[rec.free] = xf
    return X, Y, x_last
