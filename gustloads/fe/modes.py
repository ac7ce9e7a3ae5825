"""Normal modes of a reduced finite-element structure.

The generalized problem K phi = omega^2 M phi on the f-set is solved densely
in its shifted, inverted form M phi = mu (K + sigma M) phi (scipy ``eigh``),
which needs neither a positive-definite M (massless rotations) nor a regular
K (free-free): omega^2 = 1/mu - sigma, massless directions give mu = 0 and
drop out.

Free-free structures: the near-zero roots (the rigid-body subspace of
round-off frequencies) are replaced by the exact rigid-body motions about the
centre of gravity from the grid geometry, the ones the spec asks for are kept
(heave, pitch ...), and the elastic modes are made M-orthogonal to all six.
All modes are mass-normalised: phi^T M phi = I.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from gustloads.errors import ModelError
from gustloads.fe.structure import FeStructure, mass_properties, rigid_body_g

RIGID_NAMES = ("surge", "sway", "heave", "roll", "pitch", "yaw")
"""Rigid-body motions about the CG: translations x, y, z, rotations about x, y, z."""

SHIFT_HZ = 1.0
"""Spectral shift sigma = (2 pi SHIFT_HZ)^2 of the inverted eigenproblem."""

RIGID_TOL_HZ = 1e-2
"""Roots below this frequency are rigid-body roots (the DC3's are below 4e-5 Hz)."""

RIGID_SUBSPACE_TOL = 1e-6
"""The computed near-zero modes must lie in the geometric rigid-body span to this
(largest M-norm residual of a unit near-zero mode)."""


@dataclass(frozen=True)
class Modes:
    """Mass-normalised modes on the f-set.

    Attributes
    ----------
    phi : ndarray, shape (nf, n)
    freq_hz : ndarray, shape (n,)
        0 for the rigid modes.
    names : tuple of str
    n_rigid : int
        Number of rigid modes kept (they come first).
    all_elastic_hz : ndarray
        Every elastic frequency computed (for the report and checks).
    rigid_roots_hz : ndarray
        The near-zero roots found (signed: negative for omega^2 < 0).
    mass, cg, inertia
        Mass properties of the structure (kg, m, kg m^2 about the CG).
    """

    phi: np.ndarray
    freq_hz: np.ndarray
    names: tuple
    n_rigid: int
    all_elastic_hz: np.ndarray
    rigid_roots_hz: np.ndarray
    mass: float
    cg: np.ndarray
    inertia: np.ndarray


def _mass_orthonormal(v: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Columns M-orthonormalised in order (modified Gram-Schmidt, twice)."""
    v = np.array(v, float, copy=True)
    for _ in range(2):
        for i in range(v.shape[1]):
            for j in range(i):
                v[:, i] -= (v[:, j] @ M @ v[:, i]) * v[:, j]
            nrm = np.sqrt(v[:, i] @ M @ v[:, i])
            if not nrm > 0:
                raise ModelError(f"rigid mode {i + 1} has no mass")
            v[:, i] /= nrm
    return v


def compute_modes(st: FeStructure, *, n_elastic: int | None = None,
                  fmax_hz: float | None = None, rigid=("heave", "pitch"),
                  free_free: bool = True) -> Modes:
    """Normal modes: the chosen rigid motions, then elastic modes by frequency.

    Parameters
    ----------
    st : FeStructure
    n_elastic : int, optional
        Number of elastic modes kept.
    fmax_hz : float, optional
        Keep the elastic modes up to this frequency (with ``n_elastic``: both limits).
    rigid : sequence of str
        Rigid motions about the CG kept, from :data:`RIGID_NAMES` (free-free only).
    free_free : bool
        True: as many near-zero roots as the constraints allow rigid motions
        (six without constraints, three for a half model with symmetry
        constraints) are expected and replaced by the geometric rigid motions.
        False (constrained): none are allowed.

    Raises
    ------
    ModelError
        Neither limit given, an unknown rigid name, the wrong number of
        near-zero roots, or near-zero modes outside the rigid-body span.
    """
    if n_elastic is None and fmax_hz is None:
        raise ModelError("modes: give a count (n_elastic) or a cutoff (fmax_hz)")
    bad = [r for r in rigid if r not in RIGID_NAMES]
    if bad:
        raise ModelError(f"modes: unknown rigid mode(s) {bad}; known: {list(RIGID_NAMES)}")
    if not free_free and rigid:
        raise ModelError("modes: a constrained structure has no rigid modes to keep")
    sigma = (2 * np.pi * SHIFT_HZ) ** 2
    K, M = st.K, st.M
    mu, V = scipy.linalg.eigh(M, K + sigma * M)
    massive = mu > 1e-12 * mu.max()
    mu, V = mu[massive][::-1], V[:, massive][:, ::-1]  # increasing omega^2
    w2 = 1.0 / mu - sigma
    f_signed = np.sign(w2) * np.sqrt(np.abs(w2)) / (2 * np.pi)
    near = np.abs(f_signed) < RIGID_TOL_HZ
    n_near = int(near.sum())
    mass, cg, inertia = mass_properties(st)
    if free_free:
        Rg = rigid_body_g(st.grids, cg)
        # rigid motions on the f-set: least squares through T (exact for RBE2 maps), on
        # the g-set DOFs the f-set reaches (all of them from KGG/GM, the a-set from KAA).
        # Symmetry constraints of a half model (SPC1 246 on the plane y = 0) leave the
        # motions they allow: surge, heave and pitch.
        rows = np.any(st.T != 0, axis=1)
        rows[st.fixed] = True  # constrained DOFs must stay at zero
        Rf, *_ = np.linalg.lstsq(st.T[rows], Rg[rows], rcond=None)
        miss = np.abs(st.T[rows] @ Rf - Rg[rows]).max(axis=0)
        allowed = miss <= 1e-9 * max(1.0, np.abs(Rg).max())
        names_ok = [n for n, a in zip(RIGID_NAMES, allowed) if a]
        if n_near != allowed.sum():
            raise ModelError(f"modes: the structure allows {int(allowed.sum())} rigid-body "
                             f"motions ({', '.join(names_ok) or 'none'}) but has {n_near} "
                             f"roots below {RIGID_TOL_HZ} Hz "
                             f"({np.round(f_signed[:8], 6).tolist()} Hz)")
        bad = [r for r in rigid if r not in names_ok]
        if bad:
            raise ModelError(f"modes: rigid mode(s) {bad} are not free in this structure "
                             f"(free: {', '.join(names_ok) or 'none'})")
        Rf = Rf[:, allowed]
        R = _mass_orthonormal(Rf, M)
        # each computed near-zero mode must lie in span(R)
        Vn = V[:, near] / np.sqrt(np.einsum("ij,ik,kj->j", V[:, near], M, V[:, near]))
        resid = Vn - R @ (R.T @ M @ Vn)
        err = np.sqrt(np.einsum("ij,ik,kj->j", resid, M, resid)).max()
        if err > RIGID_SUBSPACE_TOL:
            raise ModelError(f"modes: the near-zero roots are not rigid-body motions "
                             f"(residual {err:.2e}); a mechanism in the model?")
        E = V[:, ~near]
        E = E - R @ (R.T @ M @ E)
        fe = f_signed[~near]
        keep_r = [names_ok.index(r) for r in rigid]
        rigid_phi = R[:, keep_r]
    else:
        if n_near:
            raise ModelError(f"modes: the constrained structure has {n_near} roots below "
                             f"{RIGID_TOL_HZ} Hz (a mechanism or missing constraints)")
        E, fe = V, f_signed
        rigid_phi = np.zeros((K.shape[0], 0))
    sel = np.ones(fe.size, bool)
    if fmax_hz is not None:
        sel &= fe <= fmax_hz
    idx = np.flatnonzero(sel)
    if n_elastic is not None:
        if idx.size < n_elastic:
            raise ModelError(f"modes: {n_elastic} elastic modes asked, {idx.size} available")
        idx = idx[:n_elastic]
    Ek = E[:, idx]
    Ek = Ek / np.sqrt(np.einsum("ij,ik,kj->j", Ek, M, Ek))
    # sign: largest translation positive, so a rebuild gives the same model
    for i in range(Ek.shape[1]):
        g = st.T @ Ek[:, i]
        tr = g.reshape(-1, 6)[:, :3].ravel()
        if tr[np.argmax(np.abs(tr))] < 0:
            Ek[:, i] *= -1
    phi = np.column_stack([rigid_phi, Ek])
    names = tuple(rigid) + tuple(f"elastic{j + 1:02d}" for j in range(len(idx)))
    freq = np.concatenate([np.zeros(len(rigid)), fe[idx]])
    return Modes(phi=phi, freq_hz=freq, names=names, n_rigid=len(rigid),
                 all_elastic_hz=fe, rigid_roots_hz=f_signed[near], mass=mass, cg=cg,
                 inertia=inertia)
