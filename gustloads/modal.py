"""Modal (block-diagonal) form of the exact first-order-hold recursion.

The state-space simulation steps x_{k+1} = Phi x_k + G0 u_k + G1 u_{k+1}
(:func:`gustloads.statespace.discretize_foh`). With the states split into
the free integrators x_f (rigid-body displacements, and the rates of modes
with no aerodynamic force on them: the defective pair at s = 0) and the rest
x_r, A is block lower triangular,

    x_r' = A_rr x_r + B_r u,    x_f' = A_fr x_r + A_ff x_f + B_f u,

with A_ff nilpotent (a chain of integrators: exp(A_ff dt) is the exact
Jordan-block step, e.g. [[1, dt], [0, 1]]). Phi is block lower triangular
the same way (Phi_rf = 0 exactly), and its block Phi_rr = exp(A_rr dt) is
diagonalised block by decoupled block of A_rr (:func:`decoupled_blocks`: a half
of the aircraft the gust does not reach stays exactly zero),
Phi_rr = V diag(phi) V^-1, so x_r = V z with

    z_{k+1} = phi z_k + V^-1 (G0_r u_k + G1_r u_{k+1}),

one complex multiply-add per mode and step (one of each conjugate pair: the
other is its conjugate), instead of a dense nx x nx product; each mode's
recurrence is a first-order scan over the steps of a chunk of time (one vectorised
step for all modes and gusts at a time; a power of phi once the inputs are over), and
each free state is a cumulative sum in the chain's order. The drive terms use the very G0,
G1 of the dense recursion; the result differs from it by the rounding of the
change of basis (cond(V) times machine precision), which is checked:
:func:`modal_recursion` returns None when V is too ill-conditioned, and the
dense recursion is then the one to use.

A closed loop's Phi_rr has clusters of close eigenvalues (a lag root repeated over the modes,
split by the loop by 1e-4 to 1e-2 1/s) and eigenvectors too ill-conditioned for this. It is
then brought to a block-diagonal form instead (:func:`block_diagonal`: balanced real Schur
form, reordered by cluster, the clusters decoupled by Sylvester equations whose solutions
are bounded, Bavely and Stewart's test; then one Newton step on the similarity against the
coupling the rounding leaves between the blocks, :func:`refined_similarity`, which a slow
mode would carry over many steps), over the states the inputs reach: the single real
eigenvalues and the pairs are modes as above, each cluster a small block stepped by its own
powers (all blocks at once, :class:`_BlockOutputs`, :func:`_block_sequence`), and the defective
pair at 0 stays a free chain (the exact Jordan-block step).

The state-space simulation itself reads the same modal data without stepping the
states: from rest the recursion is a discrete convolution with the impulse response
h_j = C Phi^(j-1) (G0 + Phi G1) (:func:`impulse_response`), used over the steps the
inputs drive (an FFT convolution, :func:`gustloads.statespace._modal_outputs`); after
the inputs the outputs are the free response of the state then reached
(:func:`state_at`: the powers of phi against the inputs), one matrix product of the
modal weights with the powers of phi (:func:`free_response`), over the modes that
have not yet decayed below ``DECAY_TOL`` of each output's scale. The free part is the
same cumulative sums. :func:`simulate_modal` steps the states themselves (with the
free decay left out where a bound allows); the runner does not call it, its tests
keep it exact.

This module imports numpy, and scipy's LAPACK wrappers (balancing, Schur form, reordering,
Sylvester solves) only in :func:`block_diagonal`: its compiled module alone
(:func:`_lapack`), not the scipy.linalg package.
"""

from __future__ import annotations

import functools
import importlib.machinery
import importlib.util
import os
import sys
from dataclasses import dataclass, field

import numpy as np

from gustloads.buffers import scratch, unpaged
from gustloads.errors import SolveError


def _kept_buffer(name: str, n: int) -> np.ndarray:
    """Return n float64 elements (undefined) of this thread's buffer ``name``.

    :func:`gustloads.buffers.scratch` in 4 kB pages, so that a product of some 4 MB per
    block of the free response neither takes a fresh array per block nor a huge page's
    first touch per process.
    """
    return scratch(name, (n,), float, alloc=unpaged)


FREE_WORK = "modal_free_work"
"""The kept buffer (:func:`_kept_buffer`) of :func:`free_response`'s busy columns' product
and of the cluster blocks' values (:meth:`_BlockOutputs.values`): one, never both in use at
once, so that a process faults in the pages of one."""
MODAL_COND_LIMIT = 1e7
"""Largest condition number (1-norm: ||V||_1 ||V^-1||_1, within a factor nx of the 2-norm's)
of the eigenvector matrix V of A_rr accepted: the modal results then agree with the dense
recursion to about cond(V) * 1e-16 (relative)."""
FREE_STATE_TOL = 1e-13
"""A state whose column of A (rows of the non-free states) is below this, relative to max|A|,
is a free integrator."""
NEGATIVE_ROUNDING = 64 * np.finfo(float).eps
"""A real eigenvalue of Phi_rr at or below zero is a mode decayed within one step (exp(lambda
dt) rounded) only while its size is at most this times ||Phi_rr||_inf; a larger one sends the
batch to the dense recursion."""
UNDERFLOW = 1e-250
"""Powers of phi below this are set to zero: a decayed state's exact value is negligible at
any output scale, and subnormal floating-point arithmetic is about 100 times slower."""
SKIP_MARGIN = 1e-9
"""Relative margin on the bound that lets :func:`simulate_modal` leave out a chunk of free
decay (far above the rounding of the bound and of the samples it is compared with)."""
CHUNK_ELEMENTS = 1 << 20
"""Modal states x batch columns x steps held at a time (complex: 16 MB)."""
CLUSTER_GAP = 1e-5
"""Eigenvalues of Phi_rr closer than this (absolute, |phi| <= 1) start in one cluster of the
block-diagonal form (:func:`block_diagonal`); a closed-loop GTA has clusters of eigenvalues of
A 3e-4 to 3e-2 1/s apart (1e-7 to 1e-5 in phi at its 0.6 ms step)."""
SPLIT_NORM_LIMIT = 1e2
"""Largest entry of a Sylvester solution Y (balanced coordinates) accepted to split a cluster off
the rest (Bavely and Stewart's test): a larger one means the clusters are too close for a
well-conditioned split, and the cluster is merged with the next one instead."""
BLOCK_COND_LIMIT = 1e7
"""Largest condition number (1-norm, balanced coordinates) of the block-diagonalising
transformation accepted (the 2x2 pairs' eigenvectors included)."""
MAX_BLOCK = 40
"""Largest cluster block of the block-diagonal form: a larger one (clusters merged over much of
the spectrum) makes the dense recursion the better one."""
REUSE_COUPLING = 1e-10
"""Largest coupling between the blocks, relative to the largest entry, that another step's
block form of the same system may leave on this step's Phi to be reused (refined by one Newton
step, :func:`refined_similarity`); the GTA's closed loop leaves 1e-12 to 5e-12 with exact
exponentials (its own form 1e-12), and 1e-8 to 1e-2 where the exponentials had 1e-10 to 4e-6
of rounding (unbalanced, 19 squarings)."""
SYLVESTER_GROUP = 24
"""States per group of blocks in :func:`refined_similarity`'s Sylvester solves (one per pair
of groups: fewer groups, fewer calls; smaller ones, less of the work on zeros)."""


@dataclass(frozen=True)
class BlockForm:
    """One system's block-diagonal similarities of Phi_rr, for the same system at another step.

    Attributes
    ----------
    A : ndarray, shape (nx, nx)
        The continuous system's matrix (a copy).
    live : ndarray, shape (nr,), bool
        The states of Phi_rr the inputs reach.
    parts : tuple of ndarray of int
        The decoupled parts of those states, each with its own similarity.
    similarities : tuple
        Per part, (T, Ti, inside, pattern, blocks, pairs, cond): :func:`block_diagonal`'s
        similarity before the refinement, the blocks' entries and those its S may hold (each
        block upper quasi-triangular), its blocks, the pairs' first states among them, its
        condition.
    """

    A: np.ndarray
    live: np.ndarray
    parts: tuple
    similarities: tuple


@dataclass(frozen=True)
class ModalRecursion:
    """The modal data of one discretised system.

    Attributes
    ----------
    rest, free : ndarray of int
        Indices of the diagonalised and of the free-integrator states.
    phi : ndarray, shape (nm,), complex
        The kept eigenvalues of Phi_rr, exp(lambda dt) (real ones, and the one of each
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
        Condition number of the full eigenvector matrix (of the block-diagonalising
        transformation, balanced, with ``blocks``).
    blocks : tuple of (int, int)
        The cluster blocks (first, stop) among the nk block states (none: Phi_rr is
        diagonalised). A modal state then has nm + nk rows: the modes', then the blocks'
        (real).
    B : ndarray, shape (nk, nk)
        Phi_rr in the block states' basis: block diagonal, the blocks ``blocks``.
    T : ndarray, shape (nr, nk)
        The block states' basis (x_r = Re(V w z) + T zb).
    Tinv : ndarray, shape (nk, nr)
        Its rows of the inverse transformation.
    H0, H1 : ndarray, shape (nk, nu)
        Tinv G0_r and Tinv G1_r.
    form : BlockForm or None
        The block form's similarities, for the same system at another step (None: the
        diagonal form).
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
    blocks: tuple = ()
    B: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    T: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    Tinv: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    H0: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    H1: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    form: BlockForm | None = None

    @property
    def nk(self) -> int:
        """Number of block states."""
        return int(self.B.shape[0])

    @functools.cached_property
    def derived(self) -> dict:
        """Derived arrays of this recursion, kept for its later evaluations, by key.

        The cluster blocks' powers that the impulse responses and the free response of one
        batch each need (:meth:`_BlockOutputs.jump`, :meth:`_BlockOutputs.folded`): the
        same arrays, made once. Filled by their users; never handed out to be modified.
        """
        return {}

    @functools.cached_property
    def first_powers(self) -> tuple[np.ndarray, np.ndarray]:
        """phi^j for j < ``POWER_BLOCK`` (:func:`_powers`), built once for every evaluation.

        (real modes' (nreal, POWER_BLOCK) float, the pairs' (npair, POWER_BLOCK) complex),
        the modes in ``phi``'s order. Each entry is exp(j log phi) on its own, so a row or
        a prefix of it is the same as :func:`_powers` of that mode over those steps, but
        for the entries below ``POWER_FLOOR``: zero (every evaluation floors them so).
        """
        re = self.phi.imag == 0
        tabs = _powers(self.phi[re].real, 0, POWER_BLOCK), _powers(self.phi[~re], 0, POWER_BLOCK)
        for P in tabs:  # (exp rounded below the floor where j log|phi| is just above it)
            P[np.abs(P) < POWER_FLOOR] = 0.0
        return tabs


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


def reached(P, G) -> np.ndarray:
    """Return the states a recursion x_{k+1} = P x_k + drive reaches from rest, (n,) bool.

    Those the drive G (..., n, nu) enters, and every state P couples one of them into
    (P_ij != 0 for a reached j): the others stay exactly zero.
    """
    P = np.asarray(P)
    got = np.any(np.asarray(G) != 0, axis=(0, 2)) if np.ndim(G) == 3 else np.any(
        np.asarray(G) != 0, axis=1)
    link = P != 0
    front = got.copy()
    while front.any():
        front = link[:, front].any(axis=1) & ~got
        got |= front
    return got


def decoupled_blocks(A) -> list[np.ndarray]:
    """Return the index sets of the diagonal blocks of A after a symmetric permutation.

    The connected components of the graph with an edge i-j where A_ij or A_ji is
    non-zero: states in different sets never influence each other.

    Returns
    -------
    list of ndarray of int, each increasing; together a partition of range(n)
    """
    A = np.asarray(A)
    n = A.shape[0]
    first = _components((A != 0) | (A.T != 0))
    order = np.argsort(first, kind="stable")  # (each component's members in increasing order)
    cut = np.flatnonzero(np.diff(first[order])) + 1
    return np.split(order, cut) if n else []


def _components(link) -> np.ndarray:
    """Return each node's component, as its smallest member, of a symmetric graph, (n,) int.

    Each node takes the smallest index among itself and its neighbours until none changes:
    as many vectorised steps as the components' largest diameter.
    """
    n = link.shape[0]
    link = link | np.eye(n, dtype=bool)
    first = np.arange(n)
    while True:
        new = np.min(np.where(link, first[None, :], n), axis=1, initial=n)
        if np.array_equal(new, first):
            return first
        first = new


def _schur_units(S) -> list[tuple[int, int]]:
    """Return the diagonal blocks (first, stop) of a real quasi-triangular S (1x1, 2x2 pairs)."""
    n = S.shape[0]
    units = []
    i = 0
    while i < n:
        w = 2 if i + 1 < n and S[i + 1, i] != 0 else 1
        units.append((i, i + w))
        i += w
    return units


def _clusters(lam, gap: float) -> np.ndarray:
    """Label each eigenvalue by its cluster: the connected components of |lam_i - lam_j| < gap.

    The components numbered in the order of their first members (:func:`_components`).
    """
    first = _components(np.abs(lam[:, None] - lam[None, :]) < gap)
    root = first == np.arange(lam.size)  # each component's first member
    return (np.cumsum(root) - 1)[first]


@functools.lru_cache(maxsize=1)
def _lapack():
    """Return scipy's LAPACK wrappers (dgebal, dgees, dtrsen, dtrsyl, dtrtrs) for the block form.

    The wrappers are scipy.linalg.lapack's own functions, those of its compiled module
    ``scipy.linalg._flapack``; that module is loaded from its file by itself when
    scipy.linalg is not imported yet: importing scipy.linalg runs its whole package (array
    API layers, every decomposition's module), 0.15-0.3 s of CPU per process, for these five
    routines (numpy has no Schur form). Where that fails (another layout of scipy), the
    documented import.
    """
    if "scipy.linalg" not in sys.modules:
        try:
            spec = importlib.util.find_spec("scipy")  # (finds the package, runs none of it)
            folder = os.path.join(spec.submodule_search_locations[0], "linalg")
            for suffix in importlib.machinery.EXTENSION_SUFFIXES:
                path = os.path.join(folder, "_flapack" + suffix)
                if os.path.isfile(path):
                    break
            else:
                raise ImportError("no scipy.linalg._flapack")
            name = "scipy.linalg._flapack"  # (its name: the module's init function is named by it)
            loader = importlib.machinery.ExtensionFileLoader(name, path)
            module = importlib.util.module_from_spec(
                importlib.util.spec_from_file_location(name, path, loader=loader))
            loader.exec_module(module)
            return (module.dgebal, module.dgees, module.dtrsen, module.dtrsyl,
                    module.dtrtrs)
        except (ImportError, OSError, AttributeError, TypeError):
            pass
    from scipy.linalg import lapack

    return lapack.dgebal, lapack.dgees, lapack.dtrsen, lapack.dtrsyl, lapack.dtrtrs


def load_lapack() -> None:
    """Load the block form's LAPACK wrappers now (:func:`_lapack`), e.g. in a run's set-up.

    The first closed-loop batch of a process otherwise loads them (some 5 ms of CPU).
    """
    _lapack()


def _balanced_schur(P):
    """Return (Pb, sc, S, Q): P balanced, and the real Schur form of the balanced matrix.

    Pb = diag(sc)^-1 P diag(sc) (LAPACK dgebal, scaling only) and Pb = Q S Q^T (dgees,
    unsorted), as scipy.linalg's matrix_balance(permute=False, separate=True) and
    schur(output="real") compute them; None when either fails.
    """
    dgebal, dgees, *_ = _lapack()
    Pb, _, _, sc, info = dgebal(P, scale=1, permute=0)
    if info:
        return None
    lwork = int(dgees(lambda x, y: None, Pb, lwork=-1)[-2][0].real)
    S, _, _, _, Q, _, info = dgees(lambda x, y: None, Pb, lwork=lwork, sort_t=0)
    if info:
        return None
    return Pb, sc, S, Q


def block_diagonal(P):
    """Return a block-diagonal form of a real matrix, P = T blockdiag(B_i) Tinv, or None.

    Balanced (a diagonal similarity D), the real Schur form Q^T D^-1 P D Q = S, reordered
    so that each cluster of close eigenvalues (``CLUSTER_GAP``) is one run of its diagonal,
    the clusters in decreasing real part; then, cluster after cluster, the Sylvester
    equation S_11 Y - Y S_22 = -S_12 decouples the leading cluster from the rest (Bavely and
    Stewart): a solution with an entry above ``SPLIT_NORM_LIMIT`` (the clusters too close
    for a well-conditioned split) merges the cluster with the next one instead.

    Parameters
    ----------
    P : ndarray, shape (n, n)

    Returns
    -------
    (S, T, Tinv, blocks, cond), or None when the reordering fails, a block would exceed
    ``MAX_BLOCK`` or the transformation's balanced 1-norm condition ``BLOCK_COND_LIMIT``:
    S (n, n) block diagonal (zero outside ``blocks``, a list of (first, stop)), T and Tinv
    (n, n) with Tinv = T^-1 (to rounding), cond that condition.
    """
    # (scipy's LAPACK, loaded here: only for a system whose eigenvectors are too
    # ill-conditioned for the diagonal form, a closed loop; numpy has no Schur form)
    _, _, dtrsen, dtrsyl, dtrtrs = _lapack()
    P = np.asarray(P, float)
    n = P.shape[0]
    got = _balanced_schur(P)
    if got is None:
        return None
    _, sc, S, Q = got
    units = _schur_units(S)
    first = np.array([a for a, _ in units])
    width = np.array([b - a for a, b in units])
    # each unit's eigenvalue (of a pair, the one with positive imaginary part)
    pair = first[width == 2]
    lam = S[first, first].astype(complex)
    lam.imag[width == 2] = np.sqrt(np.abs(S[pair, pair + 1] * S[pair + 1, pair]))
    lab = _clusters(lam, CLUSTER_GAP)
    # each cluster's mean, its members summed in order (as numpy's mean of so few)
    count = np.bincount(lab)
    mean = (np.bincount(lab, lam.real) + 1j * np.bincount(lab, lam.imag)) / count
    # (dtrsen on Fortran-ordered arrays it overwrites: no copies of S and Q per call)
    S, Q = np.asfortranarray(S), np.asfortranarray(Q)
    order = np.lexsort((mean.imag, -mean.real))  # the clusters' places, first to last
    rank = np.empty(order.size, np.int64)
    rank[order] = np.arange(order.size)
    unit_rank = rank[lab]
    sizes = [int(x) for x in np.bincount(lab, width)[order]]
    # the clusters moved to the top in their order: dtrsen moves the selected units up one by
    # one, top first, and keeps the others' order, so the units not yet placed always lie in
    # their first order (by index). One call selects the clusters placed so far and the next
    # ones, as many as lie along the diagonal in their order already (each's first unit after
    # the last one's): the very swaps of one call per cluster, in fewer calls
    ids = np.arange(len(units))
    lo = np.full(order.size, len(units))
    hi = np.full(order.size, -1)
    np.minimum.at(lo, unit_rank, ids)
    np.maximum.at(hi, unit_rank, ids)
    after = np.minimum.accumulate(lo[::-1])[::-1]  # the first unit of this cluster or a later
    joins = np.append(lo[1:] > hi[:-1], False)  # cluster j + 1 joins j's call
    final = np.lexsort((ids, unit_rank))  # the units in their places at the end
    # the calls' groups of clusters g .. h (each joined by the next), and those whose units
    # lie in place already (all before every later cluster's units): no call
    starts = np.flatnonzero(np.concatenate([[True], ~joins[:-1]]))
    ends = np.flatnonzero(~joins)
    top = np.maximum.reduceat(hi, starts)  # each group's last unit
    nxt = np.minimum(ends + 1, order.size - 1)
    need = (ends + 1 < order.size) & (top > after[nxt])
    before = np.concatenate([[0], np.cumsum(np.bincount(unit_rank, minlength=order.size))])
    for g, h in zip(starts[need].tolist(), ends[need].tolist()):
        placed = int(before[g])  # the units placed so far, at the top in their places
        rest = ids[unit_rank >= g]  # the units not yet placed, in their order along S
        mine = unit_rank[rest] <= h
        cur = np.concatenate([final[:placed], rest])
        sel = np.repeat(np.concatenate([np.ones(placed, bool), mine]),
                        width[cur]).astype(np.int32)
        S, Q, _, _, _, _, _, info = dtrsen(sel, S, Q, job="N", overwrite_t=1, overwrite_q=1)
        if info:
            return None  # (a swap too ill-conditioned)
    # (S kept in Fortran order for the Sylvester solves: their trailing blocks then reach
    # LAPACK as copies of columns, not transposed element by element)
    bounds = np.concatenate([[0], np.cumsum(sizes)])
    if np.any(S[bounds[1:-1], bounds[1:-1] - 1] != 0):
        return None  # (a pair split by the reordering)
    # T = D Q and Tinv = Q^T D^-1 (the balancing's D: powers of 2, so that the balanced
    # transformation, for its condition, is exactly T / sc and Tinv * sc at the end)
    T, Ti = Q * sc[:, None], Q.T / sc[None, :]
    split, small = _cluster_splits(S, bounds)
    Z = np.zeros((n, n))
    blocks = []
    a, ci = 0, 0
    while a < n:
        ci += 1
        b = int(bounds[ci])
        while b < n:
            if small.get(a) and split[a].shape[0] == b - a:  # (its own split, accepted)
                Y = split[a]
                break
            Y = split.get(a)
            if Y is None or Y.shape[0] != b - a:  # (a merged cluster: its own solve)
                Y, scale, info = dtrsyl(S[a:b, a:b], S[b:, b:], -S[a:b, b:], isgn=-1)
                if info or scale != 1.0:
                    Y = None
            if Y is not None and np.max(np.abs(Y)) <= SPLIT_NORM_LIMIT:
                break
            ci += 1
            b = int(bounds[ci])
        if b - a > MAX_BLOCK:
            return None
        if b < n:
            Z[a:b, b:] = Y
        blocks.append((a, b))
        a = b
    # [[I, Y], [0, I]]^-1 S [[I, Y], [0, I]]: each block's coupling to the later ones is zero
    # (set once all are split: each solve reads S from its own block's rows on alone)
    end = np.repeat([b for _, b in blocks], [b - a for a, b in blocks])  # each row's block's
    S[np.arange(n)[None, :] >= end[:, None]] = 0.0
    # the splits one after the other, T X_1 ... X_k and X_k^-1 ... X_1^-1 Ti with
    # X_i = I + (Y_i in its rows): their product is (I - Z)^-1, Z the Y_i in their rows (each
    # X_i's Y_i times a later one's rows is that row's term), and its inverse I - Z exactly
    # (an earlier one's rows times a later one's are zero): Ti (I - Z) at once, T by one
    # triangular solve
    Ti = Ti - Z @ Ti
    Z = np.subtract(np.eye(n), Z, order="F")
    Tt, info = dtrtrs(Z, T.T, lower=0, trans=1, unitdiag=1)
    if info:
        return None
    T = Tt.T
    cond = float(np.linalg.norm(T / sc[:, None], 1) * np.linalg.norm(Ti * sc[None, :], 1))
    if not np.isfinite(cond) or cond > BLOCK_COND_LIMIT:
        return None
    return np.ascontiguousarray(S), T, Ti, blocks, cond


def _split(A, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Split A = A1 + A2 so that A1's products with another such split's are exact.

    Ozaki, Ogita, Oishi and Rump's error-free splitting: each row (``axis`` 1) or column
    (``axis`` 0) of A1 is A's rounded to the multiples of 2^(e - beta + 1), 2^e above its
    largest entry and beta = ceil((53 + log2 k) / 2) for k-term dot products, so that a
    dot product of a row of one A1 with a column of the other has terms of at most
    53 - beta + 1 bits on a common grid: no rounding in any partial sum, in any order (of
    BLAS's summation too). A2 = A - A1 exactly, some 2^-22 of A.

    Parameters
    ----------
    A : ndarray, shape (m, k) (``axis`` 1) or (k, m) (``axis`` 0)
    axis : int
        The dot products' axis.

    Returns
    -------
    A1, A2 : ndarray, A's shape
    """
    beta = int(np.ceil((53 + np.log2(max(A.shape[axis], 1))) / 2))
    _, e = np.frexp(np.max(np.abs(A), axis=axis, keepdims=True))  # (largest < 2^e)
    sigma = np.ldexp(1.0, e + beta)
    A1 = (A + sigma) - sigma
    return A1, A - A1


def _residual(P, T, S) -> np.ndarray:
    """Return P T - T S, shape (n, n), to some 2^-75 of the products' size.

    As one product [P, -T] [T; S] of error-free splits (:func:`_split`): the leading
    part's product is exact, so the cancellation between P T and T S costs nothing, and
    the corrections are some 2^-22 of the products (their rounding 2^-53 of that). A
    residual in plain double carries eps ||P|| ||T|| of rounding, some 5e-13 on the
    closed-loop GTA against 2e-11 of residual (here 1e-19), which a Newton step would put
    into the blocks.
    """
    # (P T's inner index scaled by powers of 2, T's rows to about 1 and P's columns by as
    # much: the same products exactly, and rows and columns of even size to split)
    _, e = np.frexp(np.max(np.abs(T), axis=1))
    A1, A2 = _split(np.hstack([np.ldexp(P, e[None, :]), -T]), 1)
    B = np.vstack([np.ldexp(T, -e[:, None]), S])
    B1, B2 = _split(B, 0)
    return (A2 @ B + A1 @ B2) + A1 @ B1


def refined_similarity(P, S, T, Ti, blocks):
    """Return (S, T, Ti) of a block-diagonal form improved by one Newton step.

    The coupling the rounding leaves between the blocks, E = Ti (P T - T S) off S's
    diagonal blocks (some 1e-12 of ||P|| on a closed-loop GTA: the Schur form's backward
    error and the Sylvester solutions' residuals, carried by T and Ti), is removed to first
    order by T (I + W) and (I - W) Ti, S_i W_ij - W_ij S_j = -E_ij, and the diagonal blocks
    take E's own, S_i + E_ii; the residual P T - T S computed exactly (:func:`_residual`):
    it falls from 2e-11 to 3e-14 (T's own rounding) on the GTA. A stepped slow mode
    carries a coupling error over some 1 / (1 - |phi|) steps, and a response's sum (its
    gain at zero frequency) over their square: on the eq48 GTA sweep the actuator
    acceleration's impulse response, convolved with a long gust whose exact response
    nearly cancels, was 1e-9 of its peak off the dense recursion unrefined. The form is
    returned as it is where a Sylvester solve fails or scales.

    Parameters
    ----------
    P : ndarray, shape (n, n)
    S : ndarray, shape (n, n)
        Block diagonal with ``blocks``, each block upper quasi-triangular (a real Schur
        form's).
    T, Ti : ndarray, shape (n, n)
        P = T S Ti, Ti = T^-1, to rounding.
    blocks : sequence of (int, int)
        S's diagonal blocks (first, stop), together all of its n states.

    Returns
    -------
    S, T, Ti : ndarray, shape (n, n)
        S block diagonal with ``blocks`` (its blocks full).
    """
    dtrsyl = _lapack()[3]
    n = S.shape[0]
    E = Ti @ _residual(P, T, S)
    inside = np.zeros((n, n), bool)
    for a, b in blocks:
        inside[a:b, a:b] = True
    C = np.where(inside, 0.0, -E)
    W = np.empty((n, n))
    # the blocks in groups of about SYLVESTER_GROUP states, one triangular Sylvester solve
    # (LAPACK dtrsyl) per pair of groups: S is block diagonal, so the entries of one pair of
    # blocks depend on that pair's alone, and the solve's work (n^3 on all of S) falls with
    # the groups; a group against itself has the singular equations of its own blocks
    # (perturbed by LAPACK: info 1), whose right-hand side and solution are zero
    cuts = [0]
    for a, b in blocks:
        if b - cuts[-1] > SYLVESTER_GROUP and a > cuts[-1]:
            cuts.append(a)
    cuts.append(n)
    for g0, g1 in zip(cuts[:-1], cuts[1:]):
        for h0, h1 in zip(cuts[:-1], cuts[1:]):
            Y, scale, info = dtrsyl(S[g0:g1, g0:g1], S[h0:h1, h0:h1], C[g0:g1, h0:h1],
                                    isgn=-1)
            if info not in (0, 1) or scale != 1.0:
                return S, T, Ti
            W[g0:g1, h0:h1] = Y
    W[inside] = 0.0
    if not np.all(np.isfinite(W)):
        return S, T, Ti
    S = S.copy()
    S[inside] += E[inside]
    return S, T + T @ W, Ti - W @ Ti


def _cluster_splits(S, bounds) -> dict:
    """Return each cluster's Sylvester solution against all that follow it, {first: Y}.

    Cluster i (states a:b of the reordered Schur form S) is split off the rest by Y of
    S[a:b, a:b] Y - Y S[b:, b:] = -S[a:b, b:]: it depends on S from row a on alone, not on
    how the rest is split, so the clusters' solutions are found before the splitting, for
    groups of about ``SYLVESTER_GROUP`` states at once: one triangular Sylvester solve of
    the group's clusters (their blocks of S alone) against S from the group's start, whose
    rows of cluster i are 0 up to its end and Y_i after it (the equations of the clusters'
    own blocks singular, perturbed by LAPACK, with a zero right-hand side and solution).
    A group whose solve fails or scales is left out (its clusters solved one by one).

    Parameters
    ----------
    S : ndarray, shape (n, n)
        Upper quasi-triangular, its clusters runs of its diagonal.
    bounds : ndarray of int
        The clusters' boundaries, 0 .. n.

    Returns
    -------
    dict
        The first state of each cluster (but the last) to its Y, shape (b - a, n - b).
    dict
        The same keys to whether max|Y| <= ``SPLIT_NORM_LIMIT`` (the split accepted).
    """
    dtrsyl = _lapack()[3]
    n = S.shape[0]
    out = {}
    small = {}
    bounds = [int(x) for x in bounds]
    g = 0
    while bounds[g] < bounds[-1] and bounds[g + 1] < n:
        h = g + 1
        while h + 1 < len(bounds) - 1 and bounds[h + 1] - bounds[g] <= SYLVESTER_GROUP:
            h += 1
        g0, g1 = bounds[g], bounds[h]
        A = np.zeros((g1 - g0, g1 - g0), order="F")
        C = np.zeros((g1 - g0, n - g0))
        for a, b in zip(bounds[g:h], bounds[g + 1:h + 1]):
            A[a - g0:b - g0, a - g0:b - g0] = S[a:b, a:b]
            C[a - g0:b - g0, b - g0:] = -S[a:b, b:]
        Z, scale, info = dtrsyl(A, S[g0:, g0:], C, isgn=-1)
        if info in (0, 1) and scale == 1.0:
            # each cluster's max|Y| at once: its rows' entries from its end on (a NaN
            # propagates as in a max of Y alone)
            ends = np.repeat(bounds[g + 1:h + 1], np.diff(bounds[g:h + 1]))
            top = np.max(np.where(np.arange(g0, n)[None, :] >= ends[:, None], np.abs(Z), 0.0),
                         axis=1)
            big = np.maximum.reduceat(top, np.array(bounds[g:h]) - g0)
            for a, b, m in zip(bounds[g:h], bounds[g + 1:h + 1], big.tolist()):
                if b < n:
                    out[a] = Z[a - g0:b - g0, b - g0:]
                    small[a] = m <= SPLIT_NORM_LIMIT
        g = h
    return out, small


def _eigen_modes(Prr, parts):
    """Diagonalise Prr part by decoupled part: (lam, V, Vinv, cond) or None (ill-conditioned)."""
    nr = Prr.shape[0]
    lam = np.empty(nr, complex)
    V = np.zeros((nr, nr), complex)
    Vinv = np.zeros((nr, nr), complex)
    o = 0
    for idx in parts:
        lb, vb = np.linalg.eig(Prr[np.ix_(idx, idx)])
        if not np.all(np.isfinite(vb)):
            return None
        try:
            vib = np.linalg.inv(vb)  # the change of basis (a solve per drive: the same)
        except np.linalg.LinAlgError:
            return None
        cols = np.arange(o, o + idx.size)
        lam[cols] = lb
        V[np.ix_(idx, cols)] = vb
        Vinv[np.ix_(cols, idx)] = vib
        o += idx.size
    # the 1-norm condition from the inverse at hand: numpy's SVD of V took 0.2-0.7 s
    # for the GTA's 97 states, longer than the whole simulation of a gust
    cond = float(np.linalg.norm(V, 1) * np.linalg.norm(Vinv, 1))
    if not np.isfinite(cond) or cond > MODAL_COND_LIMIT:
        return None
    return lam, V, Vinv, cond


def _block_modes(Prr, parts, forms=None):
    """Return the block-diagonal form of Prr, part by decoupled part, or None.

    Returns (lam, V, Vinv, Tm, Tinv, Bm, blocks, cond, made): the 1x1 blocks and the 2x2
    blocks of a pair (diagonalised in their own basis) as modes (lam, V (nr, nm), Vinv
    (nm, nr), both members of a pair), the other blocks (clusters) as block states: Tm
    (nr, nk), Tinv (nk, nr), Bm (nk, nk) block diagonal with ``blocks``; ``made`` each
    part's similarity before the refinement (T, Ti, inside, pattern, blocks, pairs, cond), for
    :class:`BlockForm`. With ``forms`` (those of the same system's Phi_rr at another step,
    part for part) the similarities are those (:func:`_restepped`) instead of new ones.
    """
    nr = Prr.shape[0]
    lam, vc, vr = [], [], []
    tc, tr, bl = [], [], []
    made = []
    cond = 1.0
    for j, idx in enumerate(parts):
        Pi = Prr[np.ix_(idx, idx)]
        if forms is None:
            got = block_diagonal(Pi)
            if got is None:
                return None
            S, T, Ti, blocks, c = got
            # (the pairs told from the Schur form's 2x2 blocks before the refinement fills
            # them)
            pairs = [a for a, b in blocks if b - a == 2 and S[a + 1, a] != 0]
            inside = np.zeros(S.shape, bool)
            for a, b in blocks:
                inside[a:b, a:b] = True
            made.append((T, Ti, inside, inside & (np.triu(inside) | (S != 0)), blocks, pairs,
                         c))
        else:
            T, Ti, inside, pattern, blocks, pairs, c = forms[j]
            S = _restepped(Pi, T, Ti, inside, pattern)
            if S is None:
                return None
            made.append(forms[j])
        cond = max(cond, c)
        S, T, Ti = refined_similarity(Pi, S, T, Ti, blocks)
        # each pair's 2x2 block diagonalised in its own basis: one stacked eig for all of them
        if pairs:
            pa = np.array(pairs)
            Sp = S[pa[:, None, None] + np.arange(2)[:, None], pa[:, None, None] + np.arange(2)]
            lbs, vbs = np.linalg.eig(Sp)
            vibs = np.linalg.inv(vbs)
            c1 = (np.max(np.sum(np.abs(vbs), axis=1), axis=1)
                  * np.max(np.sum(np.abs(vibs), axis=1), axis=1))  # (the 1-norms)
            cond = max(cond, c * float(np.max(c1)))
        # the part's transformation among all nr states (its blocks' columns and rows views)
        Tfull = np.zeros((nr, T.shape[1]))
        Tfull[idx] = T
        Tifull = np.zeros((T.shape[1], nr))
        Tifull[:, idx] = Ti
        # the modes in the blocks' order: each single real eigenvalue's column and row of the
        # transformation, then each pair's two, placed by their blocks' first states
        single = [a for a, b in blocks if b - a == 1]
        key = np.array(single + [2 * a + j for a in pairs for j in (0, 1)], float)
        key[:len(single)] *= 2
        ns, m = len(single), len(single) + 2 * len(pairs)
        ml = np.empty(m, complex)
        mv = np.empty((nr, m), complex)
        mr = np.empty((m, nr), complex)
        ml[:ns] = S[single, single]
        mv[:, :ns] = Tfull[:, single]
        mr[:ns] = Tifull[single]
        for p, a in enumerate(pairs):
            for j in range(2):
                ml[ns + 2 * p + j] = lbs[p, j]
                mv[:, ns + 2 * p + j] = Tfull[:, a:a + 2] @ vbs[p, :, j]
                mr[ns + 2 * p + j] = vibs[p, j] @ Tifull[a:a + 2]
        place = np.argsort(key, kind="stable")
        lam.append(ml[place])
        vc.append(mv[:, place])
        vr.append(mr[place])
        paired = set(pairs)
        for a, b in blocks:
            if b - a > 1 and a not in paired:
                tc.append(Tfull[:, a:b])
                tr.append(Tifull[a:b])
                bl.append(S[a:b, a:b])
    if cond > BLOCK_COND_LIMIT:
        return None
    # the cluster blocks by size: those of one size are then one run of states, stepped as
    # one stacked product (:func:`_runs`)
    order = sorted(range(len(bl)), key=lambda i: bl[i].shape[0])
    tc, tr, bl = [tc[i] for i in order], [tr[i] for i in order], [bl[i] for i in order]
    nk = sum(x.shape[0] for x in bl)
    Bm = np.zeros((nk, nk))
    blocks = []
    o = 0
    for x in bl:
        Bm[o:o + x.shape[0], o:o + x.shape[0]] = x
        blocks.append((o, o + x.shape[0]))
        o += x.shape[0]
    V = np.hstack(vc) if vc else np.zeros((nr, 0), complex)
    Vinv = np.vstack(vr) if vr else np.zeros((0, nr), complex)
    Tm = np.hstack(tc) if tc else np.zeros((nr, 0))
    Tinv = np.vstack(tr) if tr else np.zeros((0, nr))
    return (np.concatenate(lam) if lam else np.zeros(0, complex)), V, Vinv, Tm, Tinv, Bm, \
        tuple(blocks), cond, tuple(made)


def _restepped(P, T, Ti, inside, pattern):
    """Return the block form's S of P from another step's similarity of the same system, or None.

    Phi = exp(A dt) at two steps has the same invariant subspaces: a similarity (T, Ti)
    that brings one step's Phi to the block-diagonal form of :func:`block_diagonal` (each
    block upper quasi-triangular: ``pattern``, the entries that form may hold) brings the
    other's there too, but for the rounding of both, which :func:`refined_similarity`
    removes from the coupling between the blocks and adds to the blocks. S is Ti P T on
    ``pattern`` and zero elsewhere; None where that coupling exceeds ``REUSE_COUPLING``
    (the two steps' Phi not the exponentials of one A to that accuracy).

    Parameters
    ----------
    P : ndarray, shape (n, n)
    T, Ti : ndarray, shape (n, n)
    inside, pattern : ndarray, shape (n, n), bool
        The blocks' entries; those the form's S may hold.

    Returns
    -------
    ndarray, shape (n, n), or None
    """
    M = Ti @ (P @ T)
    top = float(np.max(np.abs(M)))
    if not np.isfinite(top) or np.max(np.abs(M[~inside]), initial=0.0) > REUSE_COUPLING * top:
        return None
    return np.where(pattern, M, 0.0)


def modal_recursion(A, Phi, G0, G1, dt: float, blocks_first: bool = False,
                    like: ModalRecursion | None = None) -> ModalRecursion | None:
    """Return the modal form of x_{k+1} = Phi x_k + G0 u_k + G1 u_{k+1}, Phi = exp(A dt).

    Phi_rr is diagonalised when its eigenvectors are well-conditioned
    (``MODAL_COND_LIMIT``); otherwise (a closed loop's clusters of close eigenvalues) it is
    brought to a block-diagonal form (:func:`block_diagonal`): its pairs and single real
    eigenvalues are modes as before, each cluster a block stepped by the powers of its
    own small block of Phi.

    Parameters
    ----------
    A : ndarray, shape (nx, nx)
    Phi, G0, G1 : ndarray, shapes (nx, nx), (nx, nu), (nx, nu)
        The exact first-order-hold discretisation of (A, B) at step dt.
    dt : float
        s.
    blocks_first : bool
        Try the block-diagonal form first, the diagonal one only where it is refused (a
        closed loop: its clusters make the eigenvectors too ill-conditioned, by 1e2 over
        ``MODAL_COND_LIMIT`` on the GTA under eq48, so that the diagonal form's
        eigendecomposition, a third of the modal data's time, would be wasted).

    Returns
    -------
    ModalRecursion, or None when neither form is well-conditioned, the free block is not
    nilpotent or Phi does not keep A's block-triangular form (Phi_rf != 0).
    """
    A = np.asarray(A, float)
    nx = A.shape[0]
    nu = np.shape(G0)[1]
    free = free_states(A)
    rest = np.flatnonzero(~np.isin(np.arange(nx), free))  # (setdiff1d would import numpy.ma)
    Aff = A[np.ix_(free, free)]
    if free.size and np.max(np.abs(np.linalg.matrix_power(Aff, free.size)), initial=0.0) > 0:
        return None  # not a chain of integrators
    Arr = A[np.ix_(rest, rest)]
    if np.any(Phi[np.ix_(rest, free)] != 0):
        return None  # (the rest would not be a recursion of its own)
    nr = rest.size
    blocks: tuple = ()
    form = None
    Bm, Tm, Tinv = np.zeros((0, 0)), np.zeros((nr, 0)), np.zeros((0, nr))
    if nr:
        # each decoupled block (e.g. the symmetric and antisymmetric halves) on its own:
        # V is then exactly block-diagonal, so a block the input does not reach stays
        # exactly zero, as in the dense recursion, and each block's conditioning is its own.
        # The eigenvalues of Phi itself, not exp(lambda dt) of A's: the modal recursion then
        # takes the powers of the very Phi the dense recursion steps with (the matrix
        # exponential's own rounding, some 1e-12 relative, grows over 10^4 steps: with A's
        # eigenvalues the two differed by up to 1e-8 of the peak on a GTA sweep)
        Prr = Phi[np.ix_(rest, rest)]
        parts = decoupled_blocks(Arr)
        got = None if blocks_first else _eigen_modes(Prr, parts)
        if got is None:
            # the block form from rest: over the states the inputs reach (a state no input
            # reaches stays exactly zero in the dense recursion, e.g. a half of the aircraft
            # a closed loop's sensor reads but its actuators do not drive; in a basis mixing
            # it with the others it would carry their rounding)
            live = reached(Prr, np.vstack([G0[rest], G1[rest]]).reshape(2, nr, -1))
            # (every state reached: the parts of A_rr itself)
            bparts = parts if live.all() else [
                idx[live[idx]] for idx in decoupled_blocks(np.where(
                    np.outer(live, live), Arr, 0.0)) if live[idx].any()]
            forms = _reusable(like, A, live, bparts)
            got = _block_modes(Prr, bparts, forms)
            if got is None and forms is not None:
                got = _block_modes(Prr, bparts)
            if got is not None:
                form = BlockForm(A=A.copy(), live=live, parts=tuple(bparts),
                                 similarities=got[8])
            if got is None and blocks_first:
                got = _eigen_modes(Prr, parts)
            if got is None:
                return None
        if len(got) == 4:
            lam, V, Vinv, cond = got
        else:
            lam, V, Vinv, Tm, Tinv, Bm, blocks, cond, _ = got
        keep = lam.imag >= 0  # LAPACK returns exact conjugate pairs and exactly real eigenvalues
        weight = np.where(lam.imag[keep] > 0, 2.0, 1.0)
        phi = lam[keep]
        # exp(lambda dt) > 0 for a real eigenvalue: one rounded to <= 0 (a mode decayed to
        # below the rounding of Phi within one step) is the smallest positive number instead
        # (its powers are zero from the first step on, as they would be); a negative one
        # above that rounding is no such mode (e.g. a pair of A at the step's Nyquist,
        # Im(lambda) dt = pi, come out as two real ones): the dense recursion steps it
        real = phi.imag == 0
        neg = real & (phi.real <= 0)
        if neg.any() and np.any(np.abs(phi[neg]) > NEGATIVE_ROUNDING
                                * np.linalg.norm(Prr, np.inf)):
            return None
        phi[neg] = np.finfo(float).tiny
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
                          G0_f=G0[free], G1_f=G1[free], cond=cond, blocks=blocks, B=Bm,
                          T=Tm, Tinv=Tinv, H0=Tinv @ G0[rest] if nr else np.zeros((0, nu)),
                          H1=Tinv @ G1[rest] if nr else np.zeros((0, nu)), form=form)


def _reusable(like, A, live, parts):
    """Return the similarities of ``like``'s block form when they fit this system, else None.

    They fit when ``like`` was made of the same A (bit for bit: Phi at another step) with
    the same states reached and the same decoupled parts.
    """
    form = None if like is None else like.form
    if (form is None or form.A.shape != A.shape or not np.array_equal(form.A, A)
            or not np.array_equal(form.live, live) or len(form.parts) != len(parts)
            or not all(np.array_equal(x, y) for x, y in zip(form.parts, parts))):
        return None
    return form.similarities


def _scan(phi, d, z0, out):
    """out[:, 0] = z0, out[:, k+1] = phi out[:, k] + d[:, k]; out shape (m, n + 1, nb).

    A blocked scan in place: the n steps as blocks of L ~ sqrt(n), each block
    scanned from zero (L vectorised steps over all blocks, modes and gusts), the
    blocks' starting states (n / L steps), then out += phi^(i+1) start: O(sqrt(n))
    Python steps, and the states never leave the layout the output product reads.
    ``d`` None: no drive (the inputs are zero), out[:, k] = phi^k z0.

    Parameters
    ----------
    phi : ndarray, shape (m,), real or complex
    d : ndarray, shape (m, n, nb), of phi's type, or None (it may be ``out[:, 1:]``
        itself: the drive written in place)
    z0 : ndarray, shape (m, nb)
    out : ndarray, shape (m, n + 1, nb), of phi's type
    """
    m, n1, nb = out.shape
    n = n1 - 1
    out[:, 0] = z0
    if n == 0:
        return out
    if d is None:
        # free decay: powers of phi; those below UNDERFLOW are zero (no subnormal arithmetic)
        P = np.cumprod(np.broadcast_to(phi[:, None], (m, n)), axis=1)  # (complex ** is slow)
        P[np.abs(P) < UNDERFLOW] = 0.0
        np.multiply(P[:, :, None], out[:, :1], out=out[:, 1:])
        return out
    if not np.may_share_memory(d, out):
        out[:, 1:] = d
    L = max(1, int(np.sqrt(n)))
    nblk = n // L
    W = out[:, 1:1 + nblk * L].reshape(m, nblk, L, nb)  # a view: one axis split
    ph = phi[:, None, None]
    for i in range(1, L):  # within each block, from zero
        W[:, :, i] += ph * W[:, :, i - 1]
    P = np.cumprod(np.broadcast_to(phi[:, None], (m, L)), axis=1)  # (m, L): phi^(i+1)
    start = np.empty((m, nblk, nb), out.dtype)  # the state before each block
    start[:, 0] = z0
    PL = P[:, -1:]
    for c in range(1, nblk):
        start[:, c] = PL * start[:, c - 1] + W[:, c - 1, L - 1]
    W += P[:, None, :, None] * start[:, :, None, :]
    for k in range(nblk * L, n):  # the remainder, step by step (< L steps)
        out[:, k + 1] += phi[:, None] * out[:, k]
    return out


def _chain_order(Phi_ff) -> list[int]:
    """Order the free states so that each depends only on those before it.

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


def _zcols(Z, idx):
    """States of a chunk at steps ``idx``: Z (m, n, nb), or (P, z0) for z0 * P[:, k]."""
    if isinstance(Z, tuple):
        P, z0 = Z
        return P[:, idx][:, :, None] * z0[:, None, :]
    return Z[:, idx]


def _below(bound, hi, lo) -> bool:
    """Tell whether samples within +-bound can be no new extreme of any (output, gust).

    Strictly inside (hi, lo) with a margin; or exactly 0 where 0 is already a sample
    value within [lo, hi] (an output the gust does not reach: the first 0 stays its
    extreme, as numpy's argmax keeps the first of equal values).
    """
    b = bound * (1 + SKIP_MARGIN)
    return bool(np.all(((b < hi) & (b < -lo)) | ((bound == 0) & (hi >= 0) & (lo <= 0))))


def simulate_modal(rec: ModalRecursion, C, D, U, x_init=None, keep_states: bool = False,
                   extremes_of=None, exact_from: int | None = None):
    """Simulate outputs (and optionally states) for inputs U (nt, nu, nb), as the dense recursion.

    The modal recurrences run as scans (:func:`_scan`) over chunks of
    steps, the real eigenvalues' in real arithmetic and the pairs' in complex;
    a chunk whose inputs are all zero (the free decay after the gust) is a power
    of phi, with no drive term; the outputs of a chunk are one real and one
    complex product; each free state, in chain order, is a cumulative sum (its
    diagonal entry of exp(A_ff dt) is 1: the exact Jordan-block step).

    With ``extremes_of``, a chunk of free decay is left out (its samples of Y are
    0) when a bound proves that none of its samples can reach the largest or the
    smallest sample so far of any of those outputs: the diagonalised part of
    output j is at most sum_m |CF_jm| |z_m| max(1, |phi_m|^n) over the chunk's n
    steps, from its first state (no cancellation assumed), and the free states'
    part is computed exactly. The largest and smallest samples of those outputs
    (so their peaks, and their largest |value|), and every sample from
    ``exact_from`` on, are then exactly the full recursion's; the states are
    still stepped through every chunk, and the products left out are the costly
    part (ny x nm per step and gust).

    Parameters
    ----------
    rec : ModalRecursion
    C, D : ndarray, shapes (ny, nx), (ny, nu)
    U : ndarray, shape (nt, nu, nb)
        Inputs at the steps, linear in between.
    x_init : ndarray, shape (nx, nb) or (nx, 1), optional
        State at the first step (default zero).
    keep_states : bool
        Keep every state (no chunk is then left out).
    extremes_of : ndarray, shape (ny,), bool, optional
        Outputs whose extremes are all that is needed outside ``[exact_from, nt)``.
    exact_from : int, optional
        First step of the samples always computed (default nt).

    Returns
    -------
    X : ndarray, shape (nt, nx, nb), or None without ``keep_states``
    Y : ndarray, shape (nt, ny, nb)
    x_last : ndarray, shape (nx, nb)
    """
    if rec.blocks:
        raise ValueError("simulate_modal: a block-diagonal recursion (cluster blocks) is "
                         "evaluated by free_response, impulse_response and state_at only")
    C = np.asarray(C, float)
    D = np.asarray(D, float)
    # outputs that read nothing (e.g. a lateral load in a symmetric family) are exactly 0:
    # the products run over the others alone
    live = np.any(C != 0, axis=1) | np.any(D != 0, axis=1)
    if live.all():
        return _simulate(rec, C, D, U, x_init, keep_states, extremes_of, exact_from)
    ext = None if extremes_of is None else np.asarray(extremes_of, bool)[live]
    X, Yl, x_last = _simulate(rec, C[live], D[live], U, x_init, keep_states, ext, exact_from)
    Y = np.zeros((Yl.shape[0], C.shape[0], Yl.shape[2]))
    Y[:, live] = Yl
    return X, Y, x_last


def _simulate(rec, C, D, U, x_init, keep_states, extremes_of, exact_from):
    """:func:`simulate_modal` on outputs that all read something."""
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
    exact_from = nt if exact_from is None else int(exact_from)
    check = None
    if extremes_of is not None and not keep_states and np.any(extremes_of):
        check = np.flatnonzero(extremes_of)
        hi = np.full((check.size, nb), -np.inf)  # the largest and smallest samples so far
        lo = np.full((check.size, nb), np.inf)
        absCF = [np.abs(part[2][check]) for part in parts]
    xr_last = np.zeros((nr, nb))
    a = 0
    while a < nt:
        b = min(a + step, nt)
        if a < exact_from < b:
            b = exact_from  # chunks left out end where the exact samples begin
        n = b - a  # the chunk's states at steps a .. b-1
        # inputs feature-first, (nu, n, nb): every product below is one matrix product
        Ut = np.ascontiguousarray(U[a:b].transpose(1, 0, 2))
        UU = np.concatenate([Ut[:, :-1], Ut[:, 1:]]).reshape(2 * nu, (n - 1) * nb)
        driven = n > 1 and bool(np.any(UU))
        skip = check is not None and b <= exact_from and not np.any(Ut) and a > 0
        if skip:  # the bound of the diagonalised part over the chunk, from its first state
            bound = np.zeros((check.size, nb))
            for (ph, *_), aCF, part in zip(parts, absCF, parts):
                grow = np.maximum(1.0, np.abs(ph)) ** n
                bound += aCF @ (np.abs(part[4]) * grow[:, None])
            skip = _below(bound, hi, lo)
        R = np.zeros(((0 if skip else ny) + nf, n * nb))
        Zs = []
        for ph, Gm, CFm, _, zm in parts:
            if skip:
                # free decay, no output wanted: the powers of phi alone, (m, n), and the
                # free states' drive from them (states: _zcols, on demand)
                P = np.ones((ph.size, n), ph.dtype)
                if n > 1:
                    P[:, 1:] = np.cumprod(np.broadcast_to(ph[:, None], (ph.size, n - 1)),
                                          axis=1)
                    P[np.abs(P) < UNDERFLOW] = 0.0
                Zs.append((P, zm))
                if nf:
                    Rm = np.einsum("fm,mb,mk->fkb", CFm[ny:], zm, P).reshape(nf, n * nb)
                    R += Rm.real if ph.dtype.kind == "c" else Rm
                continue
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
            M = CFm[ny:] if skip else CFm
            if M.shape[0]:
                R += (M @ Zf).real if ph.dtype.kind == "c" else M @ Zf
            Zs.append(Z)
        R = R.reshape(R.shape[0], n, nb)
        Rf = R[R.shape[0] - nf:]
        Yc = None if skip else R[:ny] + (D @ Ut.reshape(nu, n * nb)).reshape(ny, n, nb)
        if nf:
            Xf = np.empty((nf, n, nb))
            Xf[:, 0] = xf
            if n > 1:
                e = Rf[:, :-1] + ((Gf @ UU).reshape(nf, n - 1, nb) if driven else 0.0)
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
            if skip:
                # the free states' part, exactly: the chunk is left out only if it stays below
                yf = np.abs(Cf[check] @ Xf.reshape(nf, n * nb)).reshape(check.size, n, nb)
                bound = bound + np.max(yf, axis=1)
                skip = _below(bound, hi, lo)
                if not skip:  # compute the outputs after all
                    R = np.zeros((ny, n * nb))
                    Zs = [_zcols(Z, slice(None)) for Z in Zs]
                    for (ph, _, CFm, _, _), Z in zip(parts, Zs):
                        Zf = Z.reshape(ph.size, n * nb)
                        R += (CFm[:ny] @ Zf).real if ph.dtype.kind == "c" else CFm[:ny] @ Zf
                    Yc = R.reshape(ny, n, nb) + (D @ Ut.reshape(nu, n * nb)).reshape(ny, n, nb)
            if not skip:
                Yc += (Cf @ Xf.reshape(nf, n * nb)).reshape(ny, n, nb)
        if skip:
            # its first and last samples exactly: the neighbours of a computed extreme
            # (the parabola through three samples) and of a correlated instant
            Y[a:b] = 0.0
            ends = [0, n - 1]
            Ye = np.zeros((ny, 2 * nb))
            for (ph, _, CFm, _, _), Z in zip(parts, Zs):
                P = CFm[:ny] @ _zcols(Z, ends).reshape(ph.size, 2 * nb)
                Ye += P.real if ph.dtype.kind == "c" else P
            if nf:
                Ye += Cf @ Xf[:, ends].reshape(nf, 2 * nb)
            Y[[a, b - 1]] = Ye.reshape(ny, 2, nb).transpose(1, 0, 2)
        else:
            Y[a:b] = Yc.transpose(1, 0, 2)
            if check is not None:
                np.maximum(hi, np.max(Yc[check], axis=1), out=hi)
                np.minimum(lo, np.min(Yc[check], axis=1), out=lo)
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
            part[4] = np.array(_zcols(Z, [-1])[:, 0])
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


POWER_BLOCK = 1024
"""Steps of the powers of phi held at a time by :func:`free_response` (modes x steps); each
block's product runs over the modes still above ``DECAY_TOL``."""
DECAY_TOL = 1e-17
"""A mode's term of :func:`free_response` is left out from the step on where it stays below
this fraction of the output's scale in every column (its weight times |phi|^j, |phi| < 1):
the terms left out add at most (number of modes) x 1e-17 of that scale to a sample, below
the recursion's own rounding."""
POWER_FLOOR = 1e-100
"""Powers of phi below this are zero in :func:`impulse_response`: a term of a mode decayed
to 1e-100 of its first value is far below the rounding of any sample it adds to, and its
products with small modal weights would be subnormal (ten times slower products, measured
on the GTA)."""


def _powers(phi, j0: int, n: int) -> np.ndarray:
    """phi^j for j = j0 .. j0 + n - 1, shape (nm, n), as exp(j log phi).

    One rounding of j log(phi) per entry, not j of a running product; powers below
    ``POWER_FLOOR`` are zero.
    """
    E = np.log(phi)[:, None] * np.arange(j0, j0 + n, dtype=float)[None, :]
    dead = E.real < np.log(POWER_FLOOR)  # (exp is slow where its result is subnormal)
    E[dead] = 0.0
    P = np.exp(E)
    P[dead] = 0.0
    return P


def _floor(M) -> np.ndarray:
    """Set the entries of M below ``POWER_FLOOR`` to zero, in place; return M."""
    M[np.abs(M) < POWER_FLOOR] = 0.0
    return M


def _floored_power(B, n: int) -> np.ndarray:
    """Return B^n (n >= 0) by repeated squaring, entries below ``POWER_FLOOR`` zero at each product.

    A block-diagonal B keeps its zeros exactly (a product of block-diagonal matrices adds
    exact zeros only).
    """
    P = np.eye(B.shape[0])
    S = B.copy()
    while n:
        if n & 1:
            P = _floor(P @ S)
        n >>= 1
        if n:
            S = _floor(S @ S)
    return P


def _runs(blocks) -> list[tuple[int, int, int]]:
    """Return the runs of consecutive cluster blocks of one size, [(first state, size, count)]."""
    runs: list[list[int]] = []
    for a, b in blocks:
        if runs and runs[-1][1] == b - a and runs[-1][0] + runs[-1][1] * runs[-1][2] == a:
            runs[-1][2] += 1
        else:
            runs.append([a, b - a, 1])
    return [(a, k, g) for a, k, g in runs]


def _stacked(B, a: int, k: int, g: int) -> np.ndarray:
    """Return the run's g blocks of size k of B from state a, stacked, (g, k, k)."""
    idx = a + k * np.arange(g)[:, None] + np.arange(k)
    return B[idx[:, :, None], idx[:, None, :]]


FOLD_TERMS = 16
"""Largest number of terms (sum of k^2 over the live cluster blocks of sizes k) with which
:func:`free_response` adds the blocks' part into the modes' product (each entry of a block's
own powers B_k^i one more term, :meth:`_BlockOutputs.folded`) instead of a product of its
own: once all but a block or two have decayed, their part is one pass over the samples
less."""
SMALL_BLOCK = 3
"""Cluster blocks up to this size are applied to their states elementwise (k multiply-adds
over whole arrays), larger ones by matrix products: a stacked product of 2 x 2 or 3 x 3
blocks is mostly call overhead."""


def _apply_blocks(Bs, X) -> np.ndarray:
    """Return the stacked blocks' products, Bs[j] X[..., j, :, :], shape (..., g, k, c).

    Parameters
    ----------
    Bs : ndarray, shape (g, k, k)
    X : ndarray, shape (..., g, k, c)
    """
    k = Bs.shape[1]
    if k > SMALL_BLOCK:
        return np.matmul(Bs, X)
    out = Bs[:, :, :1] * X[..., :1, :]
    for j in range(1, k):
        out += Bs[:, :, j:j + 1] * X[..., j:j + 1, :]
    return out


def _doubled(Bs, X, steps_last: bool = False) -> np.ndarray:
    """Fill the steps of X with Bs^i times its step 0 (i < m0) by doubling, in place; return X.

    Steps L .. 2L - 1 are Bs^L times steps 0 .. L - 1: one stacked product per doubling,
    each block's own k x k one (:func:`_apply_blocks`). Entries below ``POWER_FLOOR`` are
    zero, in the powers and in each new run of steps (no subnormal products).

    Parameters
    ----------
    Bs : ndarray, shape (g, k, k)
    X : ndarray, shape (g, k, m0, q), or (q, g, k, m0) with ``steps_last``
        A view is filled where it lies.
    steps_last : bool
        The steps are X's last axis.
    """
    m0 = X.shape[-1] if steps_last else X.shape[2]
    L, BL = 1, Bs
    while L < m0:
        c = min(L, m0 - L)
        if steps_last:
            X[..., L:L + c] = _floor(_apply_blocks(BL, X[..., :c]))
        else:
            # (steps 0 .. c - 1 as one (k, c q) operand per block: a view, no copy)
            g, k, _, q = X.shape
            X[:, :, L:L + c] = _floor(_apply_blocks(BL, X[:, :, :c].reshape(g, k, c * q))
                                      ).reshape(g, k, c, q)
        L += c
        if L < m0:
            BL = _floor(np.matmul(BL, BL))
    return X


def _block_sequence(B, blocks, G, n: int):
    """Yield (a, M) for a = 0, POWER_BLOCK, ... < n: M (nk, m, ncol), M[:, i] = B^(a+i) G.

    B block diagonal with ``blocks``: the first chunk by doubling, the blocks of one size
    stacked (:func:`_doubled`), each later one B^a times the first; entries below
    ``POWER_FLOOR`` are zero (no subnormal products), and the chunks stop (none is yielded)
    once B^a is zero.

    Parameters
    ----------
    B : ndarray, shape (nk, nk)
    blocks : sequence of (int, int)
        B's diagonal blocks (first, stop), together all of its nk states.
    G : ndarray, shape (nk, ncol)
    n : int
        Steps, >= 1.
    """
    nk, ncol = G.shape
    m0 = min(POWER_BLOCK, n)
    runs = _runs(blocks)
    first = np.empty((nk, m0, ncol))
    first[:, 0] = G
    for a, k, g in runs:
        _doubled(_stacked(B, a, k, g), first[a:a + k * g].reshape(g, k, m0, ncol))
    yield 0, first
    if n <= m0:
        return
    jump = _floored_power(B, m0)
    Ba = np.eye(nk)
    for a in range(m0, n, m0):
        Ba = _floor(Ba @ jump)
        if not Ba.any():
            return
        m = min(m0, n - a)
        M = np.empty((nk, m, ncol))
        for a0, k, g in runs:
            sl = slice(a0, a0 + k * g)
            M[sl] = np.matmul(_stacked(Ba, a0, k, g), first[sl, :m].reshape(g, k, m * ncol)
                              ).reshape(k * g, m, ncol)
        yield a, _floor(M)


def block_powers(rec: ModalRecursion, F, m0: int, out=None) -> np.ndarray:
    """Return the cluster blocks' output rows' powers O[r, s, i] = (F B^i)[r, s], i < m0.

    Row r's steps are (B^T)^i F[r]^T, by doubling, the blocks of one size stacked
    (:func:`_doubled`); entries below ``POWER_FLOOR`` are zero.

    Parameters
    ----------
    rec : ModalRecursion
        With cluster blocks (``rec.blocks``).
    F : ndarray, shape (rows, nk)
        The block states' output rows (e.g. C_r T).
    m0 : int
        Steps, >= 1.
    out : ndarray, shape (rows, nk, m0), float, C-contiguous, optional
        Where to write O (e.g. a buffer the caller keeps from batch to batch: the table is
        some 5 MB on the closed-loop GTA, whose pages a fresh array faults in every time);
        default a new array.

    Returns
    -------
    ndarray, shape (rows, nk, m0)
        ``out`` when given.
    """
    rows = F.shape[0]
    O = np.empty((rows, rec.nk, m0)) if out is None else out
    if O.shape != (rows, rec.nk, m0) or O.dtype != float or not O.flags.c_contiguous:
        raise ValueError("block_powers: out must be a C-contiguous float array of shape "
                         f"{(rows, rec.nk, m0)}")
    O[:, :, 0] = F
    for a, k, g in _runs(rec.blocks):
        _doubled(_stacked(rec.B, a, k, g).transpose(0, 2, 1),
                 O[:, a:a + k * g].reshape(rows, g, k, m0), steps_last=True)
    return O


class _BlockOutputs:
    """The cluster blocks' part of :func:`free_response`, F B^j zb, chunk by chunk of steps.

    Its output rows' powers O_i = F B^i over the first chunk (i < m0 = ``POWER_BLOCK``) are
    built once, for all blocks at once (rows x nk x m0, by doubling: the rows, not the
    columns, so that their number does not grow with the gusts); the states X_a = B^a zb at
    the start of each chunk are B^m0 times the last ones, and the chunk's outputs are
    O_i X_a: one product. Over a chunk |F B^(a+i) zb| <= max_i |O_i| |X_a| (each entry's
    largest size over the chunk: :meth:`bound`), so a chunk whose samples are provably no
    extreme need not be computed. With ``scale``, a block whose terms stay below
    ``DECAY_TOL`` of it in every row and column from the next chunk on is left out (its
    states zero): when ||B_k^m0||_inf <= 1 its later terms are at most
    sum_s max_i |O_i,rs| max|X_k| (the states' largest size never grows over m0 steps).

    Parameters
    ----------
    rec : ModalRecursion
    F : ndarray, shape (rows, nk)
        The block states' output rows (e.g. C_r T).
    zb : ndarray, shape (nk, ncols), real
    n : int
        Steps, >= 1.
    scale : ndarray, shape (rows, ncols), optional
        Each output's size (as :func:`free_response`'s); where 0, no block is left out.
    powers : ndarray, shape (rows, nk, min(POWER_BLOCK, n)), optional
        :func:`block_powers` of these rows over these steps, when at hand (else built here).
    """

    def __init__(self, rec: ModalRecursion, F, zb, n: int, scale=None, powers=None):
        B = rec.B
        nk = B.shape[0]
        m0 = min(POWER_BLOCK, n)
        # (a table of another length is not reused: its doubling's products have other
        # widths, and BLAS rounds the blocks above SMALL_BLOCK differently)
        O = powers if powers is not None and powers.shape[2] == m0 else block_powers(rec, F, m0)
        self.O = O
        self._Omax = None
        self.B, self.m0, self.n, self.a, self._jump = B, m0, n, 0, None
        self._derived = rec.derived
        self.X = np.array(zb, float)
        # (the blocks are consecutive runs of the nk states)
        self.starts = np.array([a for a, _ in rec.blocks])
        self.sizes = np.diff(np.append(self.starts, nk))
        self._later = None
        self._values = None
        self.tol = None if scale is None else DECAY_TOL * np.asarray(scale, float)
        self.live = bool(self.X.any() and F.any())
        self.span = _live_span(self.X)
        self.F = F

    @property
    def Omax(self) -> np.ndarray:
        """Each entry's largest |O_i| over the chunk's steps, (rows, nk)."""
        if self._Omax is None:
            self._Omax = np.maximum(np.max(self.O, axis=2), -np.min(self.O, axis=2))
        return self._Omax

    @property
    def later(self) -> tuple[np.ndarray, np.ndarray]:
        """Each block's terms from the next chunk on per row and unit state size, and growth.

        (later (rows, K), grows (K,)): sum_s max_i |O_i,rs| over the block's states, its
        outputs at any later step at most this times its largest |state| at the next chunk's
        start when its states' largest size does not grow over m0 steps
        (||B_k^m0||_inf <= 1); ``grows`` marks the blocks for which it may grow.
        """
        if self._later is None:
            grows = np.maximum.reduceat(np.sum(np.abs(self.jump()), axis=1), self.starts) > 1.0
            self._later = (np.add.reduceat(self.Omax, self.starts, axis=1), grows)
        return self._later

    def ahead(self) -> np.ndarray:
        """Return a bound on the blocks' |outputs| at every step from the current chunk on.

        Infinite where a block whose states may grow has a state.

        Returns
        -------
        ndarray, shape (rows, ncols)
        """
        later, grows = self.later
        size = np.maximum.reduceat(np.abs(self.X), self.starts, axis=0)  # (K, ncols)
        bound = later @ size
        bound[:, np.any(size[grows] > 0, axis=0)] = np.inf
        return bound

    def jump(self) -> np.ndarray:
        """Return B^m0, the step from one chunk's states to the next's."""
        if self._jump is None:
            # (the recursion's, made once for its impulse responses and free response)
            key = ("power", self.m0)
            if key not in self._derived:
                self._derived[key] = _floored_power(self.B, self.m0)
            self._jump = self._derived[key]
        return self._jump

    def bound(self) -> np.ndarray:
        """Return a bound on the blocks' |outputs| over the current chunk, (rows, ncols)."""
        return self.Omax @ np.abs(self.X)

    def values(self, m: int, cols=None, start: int = 0) -> np.ndarray:
        """Return the blocks' outputs over the current chunk's steps start .. m - 1.

        Shape (rows, ncols, m - start).

        Every column's are written into this thread's buffer kept for the chunks and the
        calls (overwritten by the next call, here or in another free response): a chunk's
        4 MB are not faulted in anew each time.
        """
        s = self.span
        if cols is not None:
            return np.matmul(self.X[s, cols].T, self.O[:, s, start:m])
        if self._values is None:
            # (this thread's kept buffer, 4 kB pages: a fresh array of some 4 MB would be
            # numpy's huge-page lottery on its first touch)
            rows, ncols = self.O.shape[0], self.X.shape[1]
            self._values = _kept_buffer(FREE_WORK, rows * ncols * self.m0).reshape(
                rows, ncols, self.m0)
        return np.matmul(self.X[s].T, self.O[:, s, start:m],
                         out=self._values[:, :, :m - start])

    def folded(self, steps):
        """Return the live blocks' part as terms of a product (W, P), or None when too many.

        (F B^i X)[r, c] = sum_(t, s) F[r, t] X[s, c] (B_k^i)[t, s] over each live block k
        (one with a state not zero): W[(r, c), (t, s)] = F[r, t] X[s, c] (rows ncols, q)
        and P[(t, s), i] = (B_k^i)[t, s] over the chunk's ``steps`` (q, len), the block's own
        powers over the first chunk (by doubling, entries below ``POWER_FLOOR`` zero, built
        once). None where the live blocks have more than ``FOLD_TERMS`` terms.
        """
        size = np.maximum.reduceat(np.abs(self.X), self.starts, axis=0)  # (K, ncols)
        live = np.flatnonzero(np.any(size > 0, axis=1))
        if not live.size or int(np.sum(self.sizes[live] ** 2)) > FOLD_TERMS:
            return None
        rows, ncols = self.F.shape[0], self.X.shape[1]
        Ws, Ps = [], []
        for kb in live:
            a0, k = int(self.starts[kb]), int(self.sizes[kb])
            key = ("own", a0, k, self.m0)  # (the recursion's: made once per batch)
            own = self._derived.get(key)
            if own is None:
                Xk = np.empty((1, k, self.m0, k))
                Xk[0, :, 0, :] = np.eye(k)
                _doubled(self.B[a0:a0 + k, a0:a0 + k][None], Xk)  # Xk[0, t, i, s] = B^i[t, s]
                own = np.ascontiguousarray(Xk[0].transpose(0, 2, 1)).reshape(k * k, self.m0)
                self._derived[key] = own
            Ws.append((self.F[:, None, a0:a0 + k, None] * self.X[a0:a0 + k].T[None, :, None, :]
                       ).reshape(rows * ncols, k * k))
            Ps.append(own[:, steps])
        return np.hstack(Ws), np.vstack(Ps)

    def at(self, steps, cols) -> np.ndarray:
        """Return the blocks' outputs at some steps of the current chunk.

        Returns
        -------
        ndarray, shape (rows, len(cols), len(steps))
        """
        return np.matmul(self.X[self.span, cols].T, self.O[:, self.span, steps])

    def advance(self, chunks: int = 1) -> None:
        """Step the states ``chunks`` chunks on; leave out the blocks that have decayed."""
        stepped = False
        for _ in range(chunks):
            self.a += self.m0
            if not self.live or self.a >= self.n:
                continue
            X = _floor(self.jump() @ self.X)
            if self.tol is not None:
                size = np.maximum.reduceat(np.abs(X), self.starts, axis=0)  # (K, ncols)
                later, grows = self.later
                gone = ~grows & np.all(later[:, :, None] * size[None] < self.tol[:, None, :],
                                       axis=(0, 2))  # (K,)
                if gone.any():
                    X[np.repeat(gone, self.sizes)] = 0.0
            self.X = X
            self.live = bool(X.any())
            stepped = True
        if stepped:  # (the live states' span read after the last step alone)
            self.span = _live_span(self.X)


def _live_span(X) -> slice:
    """Return the rows from X's first nonzero one to its last (a slice; empty if none).

    The blocks' products run over these states alone: after the first chunks of a free
    response most cluster blocks are left out (their states zero).
    """
    nz = np.flatnonzero(np.any(X != 0, axis=1))
    return slice(int(nz[0]), int(nz[-1]) + 1) if nz.size else slice(0, 0)


def _inside(bound, hi, lo) -> np.ndarray:
    """Tell where samples within +-bound can be no new extreme, (ny, ncols) bool.

    Strictly inside (hi, lo) with ``SKIP_MARGIN``; or exactly 0 where 0 is already a sample
    value within [lo, hi] (an output the gust does not reach).
    """
    b = bound * (1 + SKIP_MARGIN)
    return ((b < hi) & (b < -lo)) | ((bound == 0) & (hi >= 0) & (lo <= 0))


def decay_steps(phi, W, scale, n: int) -> np.ndarray:
    """Return the steps for which each mode's term of a free response matters.

    Mode m's term in output row r is W_rm phi_m^j; it is left out from step j on where
    |W_rm| |phi_m|^j < ``DECAY_TOL`` scale_r for every row (|phi_m| < 1 only).

    Parameters
    ----------
    phi : ndarray, shape (nm,), complex
    W : ndarray, shape (ny, ncols, nm), complex
        The modal weights of each output and column.
    scale : ndarray, shape (ny, ncols)
        Each output's size; where 0, the sum of its |weights| stands for it (a row
        whose weights are all 0 needs no mode).
    n : int

    Returns
    -------
    ndarray of int, shape (nm,), each in [0, n]
    """
    aw = np.abs(W)
    sc = np.asarray(scale, float)
    sc = np.where(sc > 0, sc, np.sum(aw, axis=2))
    rel = np.max(aw / np.where(sc > 0, sc, np.inf)[:, :, None], axis=(0, 1),
                 initial=0.0)  # (nm,)
    mag = np.abs(phi)
    decays = (mag < 1) & (rel > 0)
    steps = np.full(phi.size, n, float)
    steps[rel == 0] = 0
    # rel |phi|^j >= DECAY_TOL  <=>  j <= log(DECAY_TOL / rel) / log|phi|
    steps[decays] = np.floor(np.log(DECAY_TOL / rel[decays]) / np.log(mag[decays])) + 1
    return np.clip(steps, 0, n).astype(int)


def _product_into(W, P, R) -> None:
    """R[...] = (W @ P) reshaped to R's (rows, ncols, m), the product written where R lies.

    One BLAS product into R viewed as (rows ncols, m) (no temporary of the block's samples
    and no copy of it), where R's first two axes merge into one; else through a temporary.
    """
    rows, ncols, m = R.shape
    v = R.view()
    try:
        v.shape = (rows * ncols, m)  # (raises where the view would need a copy)
    except AttributeError:
        R[...] = (W @ P).reshape(rows, ncols, m)
        return
    np.matmul(W, P, out=v)


def _blocks_product(Wb, Ps, yb, steps, R) -> None:
    """R[...] = the modes' part Wb @ P (P: the rows ``Ps`` stacked) plus the cluster blocks'.

    The blocks' part (``yb``, a :class:`_BlockOutputs`, or None) over the chunk's ``steps``
    (a slice): folded into the one product where few blocks are live
    (:meth:`_BlockOutputs.folded`), else its own product added.
    """
    fold = None if yb is None else yb.folded(steps)
    if fold is not None:
        _product_into(np.hstack([Wb, fold[0]]), np.vstack(Ps + [fold[1]]), R)
        return
    _product_into(Wb, Ps[0] if len(Ps) == 1 else np.concatenate(Ps), R)
    if yb is not None:
        R += yb.values(steps.stop, start=steps.start)


def _widen(blk, hi, lo, cols, no_extreme, steps) -> None:
    """Widen the extremes so far, hi and lo (rows, ncols), in columns ``cols`` by a block.

    ``blk`` (rows, ncols in cols, m): the block's computed samples. With ``no_extreme`` (a
    list), the block's ``steps`` (first, stop) are appended to it when every sample stays
    within the extremes so far (ties included: an earlier sample is the first extreme).
    """
    bmax, bmin = blk.max(axis=2), blk.min(axis=2)
    if (no_extreme is not None and np.all(bmax <= hi[:, cols])
            and np.all(bmin >= lo[:, cols])):
        no_extreme.append(steps)
    hi[:, cols] = np.maximum(hi[:, cols], bmax)
    lo[:, cols] = np.minimum(lo[:, cols], bmin)


def free_response(rec: ModalRecursion, C, z, xf, n: int, scale=None, out=None,
                  extremes=None, exact_from: int | None = None,
                  left_out: list | None = None, powers=None,
                  zero_left_out: bool = True, no_extreme: list | None = None) -> np.ndarray:
    """Return the outputs of the recursion with no input from a given state, n steps.

    x_{j+1} = Phi x_j from x_0 = (Re(V w z) on the diagonalised states, xf on the
    free ones), y_j = C x_j for j = 0 .. n - 1, for several states at once (columns).
    The diagonalised part is C_r V diag(phi^j) z, one real matrix product of the
    modal weights with the powers of phi (a pair as its real and imaginary parts;
    powers below ``POWER_FLOOR`` are zero); the free integrators' part is stepped in
    chain order by cumulative sums (the exact Jordan-block step of the pair at
    s = 0), and left out where C reads no free state.

    Parameters
    ----------
    rec : ModalRecursion
    C : ndarray, shape (ny, nx)
    z : ndarray, shape (nm + nk, ncols), complex
        Modal states (rows of ``rec.phi``, then the block states, real).
    xf : ndarray, shape (nf, ncols)
        Free states.
    n : int
        Steps, >= 1.
    scale : ndarray, shape (ny, ncols), optional
        The size of each output and column (e.g. its largest |value| so far): a mode is
        left out of the product from the step on where its term stays below
        ``DECAY_TOL`` of it (0: the sum of the output's modal weights stands for it).
        Not with free states read by C.
    out : ndarray, shape (ny, ncols, n), optional
        Where to write the result (e.g. a view of a longer history).
    extremes : tuple of ndarray, shapes (ny, ncols), optional
        The largest and smallest samples so far of each output and column: a column
        whose every output stays provably inside them over a block (the bound
        sum_m |W_m| |phi_m|^j from the block's first step, with ``SKIP_MARGIN``; or 0
        where 0 is already a sample) is left out there: its samples are 0 but for the
        block's first two and last two (the neighbours a peak's refinement or a
        correlated instant next to the block reads), so that each column's extremes,
        their neighbours and every instant within half a sample of them are the full
        response's. Once a block is left out in every column and the bound from the next
        block's first step holds up to the last block before ``exact_from``, those blocks
        are left out with it as one run (its first two and last two samples computed).
        Not with free states read by C.
    exact_from : int, optional
        First step of the samples always computed (default n).
    left_out : list, optional
        With ``extremes``: the blocks left out in every column are appended to it as
        (first, stop) steps of their zeros, the block's first two and last two steps
        excluded (those are computed): no sample there is an extreme of any output and
        column, nor a neighbour of one.
    powers : ndarray, optional
        :func:`block_powers` of ``C[:, rec.rest] @ rec.T``, to reuse where it covers
        min(``POWER_BLOCK``, n) steps exactly (with cluster blocks and no free state read
        by C; else ignored).
    zero_left_out : bool
        With ``left_out``: write the zeros of the steps it records (default); False leaves
        them unwritten (``out``'s contents, but for the computed end samples of a block
        merged into a longer run), for a caller that reads none of them.
    no_extreme : list, optional
        With ``extremes``: the blocks computed (in all their columns or in their busy
        ones) whose samples all stay within the extremes so far (ties included: an earlier
        sample is the first extreme) are appended to it as (first, stop) steps: no first
        extreme of any output and column lies there, though every sample is written (a
        peak search need not read them).

    Returns
    -------
    ndarray, shape (ny, ncols, n): ``out`` if given
    """
    C = np.asarray(C, float)
    ny = C.shape[0]
    ncols = z.shape[1]
    nf = rec.free.size
    Vw = rec.V * rec.weight
    Cr, Cf = C[:, rec.rest], C[:, rec.free]
    free_read = nf > 0 and bool(np.any(Cf))
    # rows: the outputs, then (if read) the free states' drive by the rest, Phi_fr x_r
    F = np.vstack([Cr @ Vw, rec.Phi_fr @ Vw]) if free_read else Cr @ Vw  # (ny [+ nf], nm)
    nm = rec.phi.size
    W = F[:, None, :] * z[:nm].T[None, :, :]  # (rows, ncols, nm): the weight of each mode
    rows = W.shape[0]
    # the cluster blocks' part, chunk by chunk of the same steps (:class:`_BlockOutputs`):
    # added to each block of steps below; bounded, not computed, over a block left out
    blocks = None
    if rec.blocks:
        Tm = np.vstack([Cr @ rec.T, rec.Phi_fr @ rec.T]) if free_read else Cr @ rec.T
        blocks = _BlockOutputs(rec, Tm, z[nm:].real, n, scale if not free_read else None,
                               None if free_read else powers)
    re = rec.phi.imag == 0  # real modes: real eigenvectors, so Re(V z) = V Re(z)
    # each mode: the steps it is needed for, all n unless a scale lets it go where it has
    # decayed below DECAY_TOL; the modes sorted by it, so that a block's are a prefix
    need = np.full(rec.phi.size, n)
    if scale is not None and not free_read:
        need = decay_steps(rec.phi, W, scale, n)
    parts = []  # (phi, need, weights, first block's powers) of the real modes, then of the pairs
    for sel, tab in zip((re, ~re), rec.first_powers):
        o = np.argsort(-need[sel], kind="stable")
        # (in the order they are: no copy of the powers, e.g. every mode needed throughout)
        in_order = bool(np.all(o == np.arange(o.size)))
        parts.append((rec.phi[sel][o], need[sel][o],
                      W[:, :, sel][:, :, o].reshape(rows * ncols, -1),
                      tab[:, :min(POWER_BLOCK, n)] if in_order else tab[o, :min(POWER_BLOCK, n)]))
    (ph_r, need_r, W_r, first_r), (ph_c, need_c, W_c, first_c) = parts
    ph_r = ph_r.real
    R = out if out is not None and not free_read else np.empty((rows, ncols, n))
    skip = extremes is not None and not free_read
    quiet_blocks = left_out if skip else None
    exact = n if exact_from is None else int(exact_from)
    if skip:
        hi, lo = (np.array(e, float) for e in extremes)
        aw = np.abs(W)  # (ny, ncols, nm), the modes in rec's order
        mag = np.abs(rec.phi)
    # phi^(a + i) = phi^a phi^i: the first block's powers (rec's, above), scaled (an exp per
    # mode and block); Re(W P) = W_re P_re - W_im P_im for the pairs, the real modes' W and P
    # are real
    merged = None  # (first step, first unwritten step) of a run left out by the bound ahead
    a = 0
    while a < n:
        m = min(POWER_BLOCK, n - a)
        lr, lc = int(np.count_nonzero(need_r > a)), int(np.count_nonzero(need_c > a))
        Wb = np.concatenate([W_r[:, :lr].real, W_c[:, :lc].real, -W_c[:, :lc].imag], axis=1)
        yb = blocks if blocks is not None and blocks.live else None
        quiet = None
        if merged is not None and a + m > exact:
            # a run left out that ends in the block exact_from falls in: that block's
            # samples from two before exact_from on are computed in every column (the
            # neighbours of the run's end, and the exact ones), the others are zeros of the run
            e0 = exact - a - 2
            Pr = first_r[:lr, e0:m] * _powers(ph_r[:lr], a, 1)
            Pc = first_c[:lc, e0:m] * _powers(ph_c[:lc], a, 1)
            for Pm in (Pr, Pc):
                Pm[np.abs(Pm) < POWER_FLOOR] = 0.0
            first, zero_from = merged
            merged = None
            if zero_left_out or quiet_blocks is None:
                R[:, :, zero_from:a + e0] = 0.0
            if quiet_blocks is not None:
                quiet_blocks.append((first, a + e0))
            _blocks_product(Wb, [Pr, Pc.real, Pc.imag], yb, slice(e0, m), R[:, :, a + e0:a + m])
            if blocks is not None:
                blocks.advance()
            a += POWER_BLOCK
            continue
        if merged is not None:
            quiet = np.ones(ncols, bool)  # (proved by the bound ahead, below)
        elif skip and a + m <= exact and m > 4:
            # the bound over the block: each mode's |phi|^j is largest at its first step
            # (|phi| <= 1) or its last. The first block too: most gusts' extremes are in the
            # driven steps, and its bound holds for 30-35 of the GTA sweep's 40 columns
            g = np.where(mag <= 1, mag ** a, mag ** (a + m - 1))
            bound = aw @ g  # (ny, ncols)
            if yb is not None:  # the blocks' part: each state's largest term there
                bound = bound + yb.bound()
            quiet = np.all(_inside(bound, hi, lo), axis=0)
            if not quiet.any():
                quiet = None
        # the samples computed in a block left out: its first two and last two (the last two
        # alone at the end of a run of blocks left out)
        ends = np.array([0, 1, m - 2, m - 1] if merged is None else [m - 2, m - 1])
        # the powers of the block's steps; in a block left out in every column, of its ends
        steps = ends if quiet is not None and quiet.all() else slice(0, m)
        if a:
            Pr = first_r[:lr, steps] * _powers(ph_r[:lr], a, 1)
            Pc = first_c[:lc, steps] * _powers(ph_c[:lc], a, 1)
            for Pm in (Pr, Pc):  # (both factors >= POWER_FLOOR: no subnormal product)
                Pm[np.abs(Pm) < POWER_FLOOR] = 0.0
        else:  # (phi^0 = 1: the first block's powers themselves, floored already)
            Pr, Pc = first_r[:lr, steps], first_c[:lc, steps]
        P = np.concatenate([Pr, Pc.real, Pc.imag])
        if quiet is None:
            _blocks_product(Wb, [P], yb, slice(0, m), R[:, :, a:a + m])
            if blocks is not None:
                blocks.advance()
            if skip:
                _widen(R[:, :, a:a + m], hi, lo, slice(None), no_extreme, (a, a + m))
            a += POWER_BLOCK
            continue
        W3 = Wb.reshape(rows, ncols, -1)
        busy = ~quiet
        # (few blocks live: their part folded into the products, as in a block computed in
        # every column, _blocks_product: the samples computed here are that block's)
        fold = None if yb is None else yb.folded(steps)
        if fold is not None:
            W3 = np.concatenate([W3, fold[0].reshape(rows, ncols, -1)], axis=2)
            P = np.vstack([P, fold[1]])
        if busy.any():
            # (sizes spelled out: once every mode has decayed, Wb has no column)
            nbusy = int(np.count_nonzero(busy))
            # (into this thread's kept buffer: the block's product is read here alone)
            blk = np.matmul(W3[:, busy].reshape(rows * nbusy, W3.shape[2]), P,
                            out=_kept_buffer(FREE_WORK, rows * nbusy * m).reshape(
                                rows * nbusy, m)).reshape(rows, nbusy, m)
            if yb is not None and fold is None:
                blk += yb.values(m, busy)
            R[:, busy, a:a + m] = blk
            _widen(blk, hi, lo, busy, no_extreme, (a, a + m))
        qi = np.flatnonzero(quiet)
        first = a + 2
        # (the steps recorded in left_out: all columns', between computed end samples)
        recorded = quiet_blocks is not None and qi.size == ncols
        if merged is not None:
            # one run of zeros from the first block left out to this one's end samples
            first, zero_from = merged
            if zero_left_out or quiet_blocks is None:
                R[:, :, zero_from:a] = 0.0
            merged = None
        if recorded:
            quiet_blocks.append((first, a + m - 2))
        if zero_left_out or not recorded:
            R[:, qi, a:a + m] = 0.0
        vals = (W3[:, qi].reshape(rows * qi.size, W3.shape[2])
                @ (P if steps is ends else P[:, ends])).reshape(rows, qi.size, ends.size)
        if yb is not None:
            if fold is None:
                vals += yb.at(ends, qi)
            blocks.advance()
        at = a + ends
        a += POWER_BLOCK
        if qi.size == ncols:
            # every column stays inside its extremes from here to exact_from (each mode's
            # term largest now, or at the run's last step where |phi| > 1; the blocks' by
            # :meth:`_BlockOutputs.ahead`): the blocks before it, and the block it falls in
            # up to two steps before it, are left out with this one, as one run of zeros;
            # only the last full block's two end samples are computed (or, in the block
            # exact_from falls in, the samples from two before it on)
            last = a
            while True:
                b = last + POWER_BLOCK
                mb = min(POWER_BLOCK, n - b)
                if not (b < n and mb > 4 and (b + POWER_BLOCK <= exact
                                              or (b + mb > exact and exact - b > 4))):
                    break
                last = b
            if last > a:
                bound = aw @ np.where(mag <= 1, mag ** a, mag ** (
                    last + min(POWER_BLOCK, n - last, exact - last) - 1))
                if blocks is not None and blocks.live:
                    bound = bound + blocks.ahead()
                if np.all(_inside(bound, hi, lo)):
                    if blocks is not None:
                        blocks.advance((last - a) // POWER_BLOCK)
                    if quiet_blocks is not None:
                        quiet_blocks.pop()
                    # (this block's two end samples are zeros of the run too: not
                    # written here, a page per history nobody reads)
                    merged = (first, a - 2)
                    a = last
                    at, vals = at[:-2], vals[:, :, :-2]
        R[:, qi[:, None], at[None, :]] = vals
    y = R[:ny]
    if free_read:
        # x_f,0 = xf, x_f,j+1 = Phi_ff x_f,j + Phi_fr x_r,j: in chain order
        e = R[ny:]  # (nf, ncols, n): Phi_fr x_r,j for j = 0 .. n - 1
        S = np.empty((nf, ncols, n))
        S[:, :, 0] = xf
        order = _chain_order(rec.Phi_ff)
        for i in order:
            f = e[i, :, :-1]
            for j in order[:order.index(i)]:
                if rec.Phi_ff[i, j] != 0:
                    f = f + rec.Phi_ff[i, j] * S[j, :, :-1]
            if rec.Phi_ff[i, i] == 1.0:
                np.cumsum(f, axis=1, out=S[i, :, 1:])
                S[i, :, 1:] += np.asarray(xf[i])[:, None]
            else:  # (rounding in exp(A_ff dt)): step by step
                for k in range(n - 1):
                    S[i, :, k + 1] = rec.Phi_ff[i, i] * S[i, :, k] + f[:, k]
        y = y + np.einsum("yf,fuk->yuk", Cf, S)
        if out is not None:
            out[...] = y
            return out
    return y


IMPULSE_MEMORY_BYTES = 2 * 2**30
"""Largest impulse response (bytes) :func:`impulse_response` builds. The convolution that
reads it needs several times as much, so a longer one (a runaway window) fails its cases
with the figure instead of the process being killed for memory."""


def impulse_response(rec: ModalRecursion, C, D, n: int, first_step: bool = False,
                     inputs=None, powers=None) -> np.ndarray:
    """Return the discrete impulse response h of the first-order-hold recursion, n steps.

    For the recursion from rest (x_0 = 0), x_{k+1} = Phi x_k + G0 u_k + G1 u_{k+1},
    y_k = C x_k + D u_k, with inputs that start at zero (u_0 = 0), the outputs are the
    discrete convolution

        y_k = sum_j h_j u_{k-j},  h_0 = D + C G1,  h_j = C Phi^(j-1) (G0 + Phi G1) (j >= 1).

    A first input u_0 (the recursion does not integrate before step 0) adds
    h0_k u_0 with the ``first_step`` response h0_0 = D, h0_j = C Phi^(j-1) G0.
    h_j for j >= 1 is the :func:`free_response` from the state G0 + Phi G1 (one
    column per input).

    Parameters
    ----------
    rec : ModalRecursion
    C, D : ndarray, shapes (ny, nx), (ny, nu)
    n : int
        Steps, >= 1.
    first_step : bool
        Return h0, the response to the first input, instead.
    inputs : ndarray of int, optional
        The input columns to build (default all); nu is then their number.
    powers : ndarray, optional
        As :func:`free_response`'s.

    Returns
    -------
    h : ndarray, shape (ny, nu, n)
    """
    C = np.asarray(C, float)
    cols = slice(None) if inputs is None else np.asarray(inputs, dtype=np.int64)
    D = np.asarray(D, float)[:, cols]
    G0, G1, G0_f, G1_f = rec.G0[:, cols], rec.G1[:, cols], rec.G0_f[:, cols], rec.G1_f[:, cols]
    ny, nu = D.shape
    need = 8.0 * ny * nu * n
    if need > IMPULSE_MEMORY_BYTES:
        raise SolveError(f"state space: the impulse response over {n} steps ({ny} outputs x "
                         f"{nu} inputs) would need {need / 2**30:.1f} GiB, more than "
                         f"{IMPULSE_MEMORY_BYTES / 2**30:.1f} GiB: the window is too long for "
                         f"this method (use the frequency domain, or set time_window_s)")
    H0, H1 = rec.H0[:, cols], rec.H1[:, cols]
    Vw = rec.V * rec.weight
    Cr, Cf = C[:, rec.rest], C[:, rec.free]
    # V^-1 (G0 + Phi G1)_r (Phi_rf = 0), and the free states' first step (G0 + Phi G1)_f;
    # the block states' Tinv (G0 + Phi G1)_r = H0 + B H1
    if first_step:
        Gt, Ht, s1 = G0, H0, G0_f
    else:
        Gt = G0 + rec.phi[:, None] * G1
        Ht = H0 + rec.B @ H1
        s1 = G0_f + (rec.Phi_fr @ Vw @ G1).real + rec.Phi_fr @ (rec.T @ H1) + rec.Phi_ff @ G1_f
    h = np.empty((ny, nu, n))
    h[:, :, 0] = D if first_step else D + (Cr @ Vw @ G1).real + Cr @ (rec.T @ H1) + Cf @ G1_f
    if rec.blocks:
        Gt = np.vstack([Gt, Ht.astype(complex)])
    if n > 1:
        # (written where it lies in h: no temporary of its size, nor a copy; a free state
        # read makes free_response's own rows and sums, copied into h at its end)
        free_response(rec, C, Gt, s1, n - 1, out=h[:, :, 1:], powers=powers)
    return h


def state_at(rec: ModalRecursion, U) -> np.ndarray:
    """Return the modal states at the last step of the recursion from rest, z (nm, nb).

    x_{k+1} = Phi x_k + G0 u_k + G1 u_{k+1} from x_0 = 0 over the steps of U
    (nt, nu, nb): in modal form, with G0, G1 the modal drives,

        z_{nt-1} = sum_{i<nt-1} phi^(nt-2-i) (G0 + phi G1) u_i - phi^(nt-1) G1 u_0 + G1 u_{nt-1},

    one matrix product of the powers of phi with the inputs (the real modes' in real
    arithmetic; powers below ``POWER_FLOOR`` are zero).

    Parameters
    ----------
    rec : ModalRecursion
    U : ndarray, shape (nt, nu, nb)

    Returns
    -------
    ndarray, shape (nm, nb), complex
    """
    U = np.asarray(U, float)
    nt, nu, nb = U.shape
    nm = rec.phi.size
    z = np.zeros((nm + rec.nk, nb), complex)
    if nt < 2:
        return z
    # the products over the inputs that drive a state alone: a feed-through input (the
    # hybrid's output forcing, a zone's pair but for the sensors') has G0 and G1 exactly
    # zero, so its terms of the sums below are exact zeros (a third of the products on the
    # GTA: 2 of its 6 inputs)
    drives = np.flatnonzero(np.any(rec.G0 != 0, axis=0) | np.any(rec.G1 != 0, axis=0)
                            | np.any(rec.H0 != 0, axis=0) | np.any(rec.H1 != 0, axis=0))
    if not drives.size:
        return z  # (every input a feed-through: the state stays at rest)
    if drives.size == nu:
        cols = slice(None)
    elif drives[-1] - drives[0] + 1 == drives.size:
        cols = slice(int(drives[0]), int(drives[-1]) + 1)  # (a range: U's view, no copy)
    else:
        cols = drives
    if rec.blocks:
        z[nm:] = _block_state_at(rec, U, cols)
    if not nm:
        return z
    nd = drives.size
    X = U[:-1, cols].reshape(nt - 1, nd * nb)
    G = (rec.G0 + rec.phi[:, None] * rec.G1)[:, cols]  # the drive of u_i through both steps
    re = rec.phi.imag == 0
    for sel, real, tab in ((re, True, rec.first_powers[0]), (~re, False, rec.first_powers[1])):
        if not sel.any():
            continue
        # phi^j, j < nt - 1: rec's first block of powers, then the later steps' own
        P = np.empty(tab.shape[:1] + (nt - 1,), tab.dtype)
        P[:, :POWER_BLOCK] = tab[:, :nt - 1]
        if nt - 1 > POWER_BLOCK:
            P[:, POWER_BLOCK:] = _powers(rec.phi[sel].real if real else rec.phi[sel], POWER_BLOCK,
                                         nt - 1 - POWER_BLOCK)
        P = P[:, ::-1]
        P[np.abs(P) < POWER_FLOOR] = 0.0
        A = (P @ X if real else (P.real @ X) + 1j * (P.imag @ X)).reshape(-1, nd, nb)
        z[:nm][sel] = np.einsum("mu,mub->mb", G[sel], A)
    # u_0 drives only through G0 (nothing before it), u_{nt-1} only through G1
    G1 = rec.G1[:, cols]
    z[:nm] += G1 @ U[-1, cols] - (rec.phi ** (nt - 1))[:, None] * (G1 @ U[0, cols])
    return z


STATE_CHUNK = 256
"""Steps of the blocks' powers B^i G that :func:`_block_state_at` builds (by doubling, nk x
steps x inputs); the chunks of a longer drive are added Horner's way. Shorter than
``POWER_BLOCK``: the doubling costs in proportion to it, the products with the inputs do
not."""


def _block_state_at(rec: ModalRecursion, U, cols=slice(None)) -> np.ndarray:
    """:func:`state_at`'s block states, (nk, nb): the same sum with the powers of the blocks.

    sum_j B^j G u_(nt-2-j) by chunks of m0 = ``STATE_CHUNK`` steps, Horner's way: chunk c's
    sum is B^(c m0) y_c with y_c = sum_i B^i G u_(nt-2-c m0-i), one product of the first
    chunk's B^i G (:func:`_block_sequence`, nk x m0 x nu) with the chunk's inputs (latest
    first), and the chunks add as y_0 + J (y_1 + J (y_2 + ...)), J = B^m0. The sums run
    over the inputs ``cols`` (those that drive a state: the others' G is exactly zero).
    """
    nt, _, nb = U.shape
    # (nk, nu): the drive of u_i, i < nt - 1, through both steps
    G = (rec.H0 + rec.B @ rec.H1)[:, cols]
    Ur = U[-2::-1, cols]  # (nt - 1, nu, nb): term j is B^j G Ur[j]
    nu = Ur.shape[1]
    _, M = next(_block_sequence(rec.B, rec.blocks, G, min(nt - 1, STATE_CHUNK)))
    m0 = M.shape[1]
    starts = range(0, nt - 1, m0)
    jump = _floored_power(rec.B, m0) if len(starts) > 1 else None
    acc = None
    for a in reversed(starts):
        m = min(m0, nt - 1 - a)
        y = M[:, :m].reshape(rec.nk, m * nu) @ Ur[a:a + m].reshape(m * nu, nb)
        acc = y if acc is None else y + jump @ acc
    H1 = rec.H1[:, cols]
    zb = H1 @ U[-1, cols] + acc
    # u_0 drives only through G0 (nothing before it): less B^(nt-1) H1 u_0
    return zb - _floored_power(rec.B, nt - 1) @ (H1 @ U[0, cols])
