"""Rigid-body modes and the roots near s = 0 of free-flying aircraft.

Models exported from finite-element codes carry their rigid-body modes with
round-off stiffness of either sign (eigenfrequencies of 1e-7 to 1e-5 Hz) and
aerodynamic tables whose rigid columns hold small spurious entries at k = 0.
The roots of det(s E - A(s)) that these produce lie very close to s = 0, on
either side of the imaginary axis; they are neither instabilities nor
dynamics that a gust response can resolve. This module decides, by one rule
shared by every solution method, which roots are such *near-zero* roots:

    a root s is near-zero when |s| <= rho = NEAR_ZERO_FRACTION * min(V/L, w_e1)
    and its mode is rigid-dominated (rigid share of its M-norm >= RIGID_SHARE);
    a near-zero root in the right half-plane is excused (not counted as
    unstable) unless the static stiffness M^-1 (K + q Re Q_hh(0)) has an
    eigenvalue below -STATIC_FRACTION w_e1^2,

with w_e1 the lowest elastic (non-rigid) structural frequency, and the rigid
modes those of K_hh, M_hh with |w^2| <= RIGID_EIG_RATIO * max |w^2|. With
NEAR_ZERO_FRACTION = 1e-3 the e-folding time of an excused root is at least
1000 L/V and 1000/w_e1 (160 periods of the first elastic mode); such roots are
those of round-off stiffness and spurious k = 0 entries, whose static
stiffness is tiny. A statically unstable aircraft or a wing above its
divergence speed has a clearly negative static stiffness and stays refused;
a near-zero root whose mode is elastic is not near-zero: it counts.

Near s = 0 the tabulated aerodynamics are continued off the imaginary axis by
their quasi-steady expansion Q(p) = Q_0 + p Q_1 + p^2 Q_2 (p = s L / V, from
the parity Re Q even and Im Q odd in k), exact at s = 0 and s = +-i rho.
Roots away from the origin are located by the g-method's first-order
continuation Q(p) = Q(i k0) + (p - i k0) dQ/d(ik) about k0 = Im(s) L / V,
iterated to convergence (the p-k method with aerodynamic damping).
"""

from __future__ import annotations

import hashlib
import weakref
from dataclasses import dataclass, replace
from types import MappingProxyType

import numpy as np

from gustloads.aero import InterpolatedAero, interpolate_aero
from gustloads.model import Model, Structure

RIGID_EIG_RATIO = 1e-8
"""A structural mode is rigid when |w^2| <= RIGID_EIG_RATIO * max |w^2| (frequency ratio
1e-4: 4 mHz below a 40 Hz top mode; round-off rigid modes are at 1e-7 to 1e-5 Hz)."""
NEAR_ZERO_FRACTION = 1e-3
"""rho = NEAR_ZERO_FRACTION * min(V/L, w_e1): the radius of the near-zero roots, 1/s."""
STATIC_FRACTION = 1e-3
"""A static stiffness eigenvalue mu of M^-1 (K + q Re Q_hh(0)) below -STATIC_FRACTION w_e1^2
(static frequency above 3 % of the first elastic one) is a real static instability
(divergence, an aircraft unstable in pitch): no right-half-plane root is then excused."""
RIGID_SHARE = 0.5
"""Smallest rigid share of a root's mode (M-norm of its rigid part over its M-norm) for the
root to be a rigid-body (near-zero) root."""
ROOT_ITERATIONS = 30
ROOT_TOLERANCE = 1e-6
"""Relative change of a located root between iterations at which it is converged."""
DOMINANT_MODES = 3
"""Modes named for each root."""


@dataclass(frozen=True)
class RigidModes:
    """Rigid-body modes of a structure (round-off stiffness allowed).

    Attributes
    ----------
    phi : ndarray, shape (n, nr)
        M-orthonormal basis of the rigid-body modes, in generalized coordinates.
    omega2 : ndarray, shape (n,)
        Structural eigenvalues w^2 of K_hh, M_hh (rad/s)^2, ascending by |w^2|.
    rigid : ndarray, shape (n,), bool
        Which of ``omega2`` are rigid.
    w_elastic : float
        Lowest elastic frequency, rad/s (inf when every mode is rigid).
    """

    phi: np.ndarray
    omega2: np.ndarray
    rigid: np.ndarray
    w_elastic: float

    @property
    def n_rigid(self) -> int:
        """Number of rigid-body modes."""
        return int(self.phi.shape[1])


def rigid_modes(structure: Structure) -> RigidModes:
    """Return the rigid-body modes of K_hh, M_hh by :data:`RIGID_EIG_RATIO`.

    Parameters
    ----------
    structure : Structure

    Returns
    -------
    RigidModes
    """
    K = 0.5 * (structure.K_hh + structure.K_hh.T)
    lam, vec = eigh_pair(K, structure.M_hh)
    order = np.argsort(np.abs(lam))
    lam, vec = lam[order], vec[:, order]
    top = float(np.max(np.abs(lam))) if lam.size else 0.0
    rigid = np.abs(lam) <= RIGID_EIG_RATIO * top if top > 0 else np.ones(lam.size, bool)
    el = lam[~rigid]
    w_el = float(np.sqrt(np.min(np.abs(el)))) if el.size else np.inf
    return RigidModes(phi=vec[:, rigid], omega2=lam, rigid=rigid, w_elastic=w_el)


def near_zero_radius(model: Model, V: float, rm: RigidModes | None = None) -> float:
    """Rho = NEAR_ZERO_FRACTION * min(V/L, w_e1), 1/s (see the module docstring)."""
    rm = rigid_modes(model.structure) if rm is None else rm
    return NEAR_ZERO_FRACTION * min(V / model.reference_length, rm.w_elastic)


def rigid_share(structure: Structure, rm: RigidModes, xi) -> np.ndarray:
    """M-norm share of the rigid-body modes in mode shapes xi.

    Parameters
    ----------
    xi : ndarray, shape (n, m), complex
        Columns: mode shapes in generalized coordinates.

    Returns
    -------
    ndarray, shape (m,), in [0, 1]
    """
    xi = np.asarray(xi).reshape(structure.n, -1)
    Mx = structure.M_hh @ xi
    tot = np.real(np.sum(np.conj(xi) * Mx, axis=0))
    if rm.n_rigid == 0:
        return np.zeros(xi.shape[1])
    c = rm.phi.T @ Mx  # M-orthonormal basis: the rigid part's coefficients
    rig = np.sum(np.abs(c) ** 2, axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.clip(np.where(tot > 0, rig / tot, 0.0), 0.0, 1.0)


# ------------------------------------------------------------------ aerodynamics off the axis


_TABLES = ("Q_hh", "Q_hc", "Q_yh", "Q_yc")


def _at(model: Model, aero, k, interpolation):
    """Interpolated motion tables (no gust columns) at reduced frequencies k >= 0."""
    return interpolate_aero(aero, np.asarray(k, float), L=model.reference_length, x0=0.0,
                            method=interpolation, extrapolation="hold", gust=False)


def _continued(ia0: InterpolatedAero, coeffs, p) -> InterpolatedAero:
    """Aerodynamics at complex p from polynomial coefficients: sum_d p^d C_d per table."""
    p = np.asarray(p, complex)
    fields = {}
    for name in _TABLES:
        cs = coeffs.get(name)
        if cs is None:
            continue
        val = sum((p ** d)[:, None, None] * c[None] for d, c in enumerate(cs))
        fields[name] = val
    nf = p.size
    n = ia0.Q_hG.shape[1]
    return replace(ia0, k=p, Q_hG=np.zeros((nf, n), complex), Q_yG=None, weights=None,
                   Q_hh_table=None, n_extrapolated=0, **fields)


def quasi_steady_coefficients(model: Model, aero, h: float, interpolation: str = "spline"):
    """Q(p) = C_0 + p C_1 + p^2 C_2 near p = 0 from the tables at k = 0, h and h2.

    From the parity of Q(ik) (Re even, Im odd in k): C_0 = Re Q(0), C_1 = Im Q(h)/h,
    C_2 = (Re Q(0) - Re Q(h2))/h2^2 with h2 = max(h, first tabulated k > 0) (a
    curvature over a span of the table, not of its round-off), so that Q(p) equals
    the interpolated tables at p = 0, and its imaginary part at p = +-i h.

    Returns
    -------
    coeffs : read-only mapping of table name -> tuple of 3 ndarrays (read-only)
    ia0 : InterpolatedAero at k = 0
        Both shared by later calls with the same aero set, L, h and interpolation.
    """
    L = model.reference_length
    key = (id(aero), *(id(getattr(aero, t)) for t in _TABLES), float(L), float(h),
           interpolation)
    hit = _cache_get(_QS_CACHE, key, aero, ())
    if hit is not None:
        return hit
    kt = aero.k[aero.k > 0]
    h2 = max(h, float(kt[0]) if kt.size else h)
    ia = _at(model, aero, [0.0, h, h2], interpolation)
    coeffs = {}
    for name in _TABLES:
        t = ia.Q_hh if name == "Q_hh" else getattr(ia, name)
        if t is None:
            continue
        c0 = t[0].real
        cs = (c0.astype(complex), t[1].imag / h + 0j, (c0 - t[2].real) / h2**2 + 0j)
        for c in cs:
            c.setflags(write=False)
        coeffs[name] = cs
    return _cache_put(_QS_CACHE, key, aero, (), (MappingProxyType(coeffs), ia.rows([0])))


_QS_CACHE: dict[tuple, tuple] = {}
"""The control laws of a flight condition share its quasi-steady continuation (one rho)."""


def linear_coefficients(model: Model, aero, k0: float, interpolation: str = "spline",
                        dk: float | None = None):
    """Q(p) ~= Q(i k0) + (p - i k0) dQ/d(ik) as coefficients [C_0, C_1] in p (g-method)."""
    kt = aero.k
    dk = 1e-4 * max(kt[-1], 1e-3) if dk is None else dk
    lo = max(k0 - dk, 0.0)
    hi = k0 + dk
    ia = _at(model, aero, [k0, lo, hi], interpolation)
    coeffs = {}
    for name in _TABLES:
        t = ia.Q_hh if name == "Q_hh" else getattr(ia, name)
        if t is None:
            continue
        dq = (t[2] - t[1]) / (hi - lo)  # dQ/dk
        d = -1j * dq  # dQ/d(ik)
        coeffs[name] = [t[0] - 1j * k0 * d, d]
    return coeffs, ia.rows([0])


def system_matrix(model: Model, system, coeffs, ia0, s, q: float, V: float) -> np.ndarray:
    """Return the first-order system matrix s E - A(s), shape (m, ns, ns), at complex s.

    The aerodynamics are continued by the polynomial ``coeffs`` in p = s L / V
    (:func:`quasi_steady_coefficients`, :func:`linear_coefficients`); the
    system's own ``assemble_matrices`` does the rest with w = -i s.
    """
    s = np.atleast_1d(np.asarray(s, complex))
    ia = _continued(ia0, coeffs, s * model.reference_length / V)
    Z, _ = system.assemble_matrices(model, ia, -1j * s, q, V)
    return Z


def matrix_polynomial(model: Model, system, coeffs, ia0, q: float, V: float, scale: float):
    """Coefficients Z_0, Z_1, Z_2 of the system matrix sum_d s^d Z_d, shape (ns, ns) each.

    From evaluations at s = 0, +-scale (:func:`system_matrix`): exact for a
    matrix of degree <= 2 in s, which the polynomial continuation ``coeffs``
    gives (degree <= 2 in p) and the systems are affine in the aerodynamics.
    Kept per system and continuation (the roots and the stability count's arc
    ask for the same).

    Returns
    -------
    Z0, Z1, Z2 : ndarray, shape (ns, ns), complex, read-only
    """
    key = (id(system), id(coeffs), id(ia0), float(q), float(V), float(scale))
    hit = _cache_get(_POLY_CACHE, key, system, (coeffs, ia0))
    if hit is not None:
        return hit
    Zs = system_matrix(model, system, coeffs, ia0, np.array([0.0, scale, -scale]), q, V)
    return _cache_put(_POLY_CACHE, key, system, (coeffs, ia0), _polynomial(Zs, coeffs, scale))


def polynomial_and_frozen(model: Model, system, coeffs, ia0, q: float, V: float, scale: float,
                          top: InterpolatedAero):
    """Return :func:`matrix_polynomial` and the system matrix at w = 0 on ``top``, together.

    The stability count asks for both: the quasi-steady polynomial (its near-zero roots
    and arc) and -A at the table's top (the frozen system's eigenvalues). One assembly of
    the four points (s = 0, +-scale on the continuation, w = 0 on ``top``) instead of two:
    the systems assemble each point on its own (batched over points), so the matrices are
    those of the two calls.

    Parameters
    ----------
    top : InterpolatedAero
        One point (k real, no gust columns needed).

    Returns
    -------
    poly : tuple of ndarray
        Z_0, Z_1, Z_2 as :func:`matrix_polynomial` returns them (kept as it keeps them).
    Z_top : ndarray, shape (ns, ns), complex
    """
    key = (id(system), id(coeffs), id(ia0), float(q), float(V), float(scale))
    hit = _cache_get(_POLY_CACHE, key, system, (coeffs, ia0))
    same = top.k.size == 1 and all((coeffs.get(t) is None) == (getattr(top, t) is None)
                                   for t in _TABLES)
    if hit is not None or not same:
        Z, _ = system.assemble_matrices(model, top, np.array([0.0]), q, V)
        return matrix_polynomial(model, system, coeffs, ia0, q, V, scale), Z[0]
    s = np.array([0.0, scale, -scale], complex)
    cont = _continued(ia0, coeffs, s * model.reference_length / V)
    fields = {t: np.concatenate([getattr(cont, t), getattr(top, t)])
              for t in _TABLES if coeffs.get(t) is not None}
    both = replace(cont, k=np.concatenate([cont.k, np.asarray(top.k, complex)]),
                   Q_hG=np.zeros((4, cont.Q_hG.shape[1]), complex), **fields)
    Zs, _ = system.assemble_matrices(model, both, np.concatenate([-1j * s, [0.0]]), q, V)
    return _cache_put(_POLY_CACHE, key, system, (coeffs, ia0), _polynomial(Zs[:3], coeffs,
                                                                          scale)), Zs[3]


def _polynomial(Zs, coeffs, scale: float) -> tuple:
    """Z_0, Z_1, Z_2 (read-only) from the system matrices at s = 0, scale, -scale."""
    deg = max(len(c) for c in coeffs.values()) - 1
    Z0 = Zs[0]
    Z1 = (Zs[1] - Zs[2]) / (2 * scale)
    Z2 = ((Zs[1] + Zs[2]) / 2 - Z0) / scale**2
    if deg < 2:
        Z2 = np.zeros_like(Z0)
    out = (Z0, Z1, Z2)
    for Z in out:
        Z.setflags(write=False)
    return out


_POLY_CACHE: dict[tuple, tuple] = {}
CACHE_SIZE = 8
"""Entries of each of this module's per-process caches (a worker's few flight conditions)."""


def _cache_get(cache: dict, key: tuple, owner, held: tuple):
    """Return the value under ``key`` if its owner (held weakly) and ``held`` are these, or None."""
    hit = cache.get(key)
    if hit is None or hit[0]() is not owner:
        return None
    for a, b in zip(hit[1], held):
        if a is not b:
            return None
    return hit[2]


def _cache_put(cache: dict, key: tuple, owner, held: tuple, value):
    """Store ``value`` (first in, first out); ``held`` are kept alive, so their ids stay theirs."""
    if len(cache) >= CACHE_SIZE:
        cache.pop(next(iter(cache)))
    cache[key] = (weakref.ref(owner), held, value)
    return value


def polynomial_roots(model: Model, system, coeffs, ia0, q: float, V: float, scale: float):
    """Roots and right eigenvectors of the polynomial system matrix sum_d s^d Z_d.

    The coefficients Z_d come from :func:`matrix_polynomial`; :func:`pencil_roots`
    gives the roots.

    Returns
    -------
    roots : ndarray, shape (r,), complex (finite roots only)
    vecs : ndarray, shape (ns, r), complex
    """
    key = (id(system), id(coeffs), id(ia0), float(q), float(V), float(scale))
    hit = _cache_get(_POLY_ROOTS_CACHE, key, system, (coeffs, ia0))
    if hit is None:
        hit = _cache_put(_POLY_ROOTS_CACHE, key, system, (coeffs, ia0), pencil_roots(
            *matrix_polynomial(model, system, coeffs, ia0, q, V, scale), scale))
    return hit[0].copy(), hit[1].copy()


_POLY_ROOTS_CACHE: dict[tuple, tuple] = {}
"""The near-zero roots and the stability count's arc ask for the same roots (by identity)."""


def arc_phase_change(roots, rho: float) -> float:
    """Continuous change of sum_i arg(s - lambda_i) along s = rho e^(i theta), theta 0 -> pi/2.

    The argument principle's arc without samples: a polynomial (matrix) with these finite
    roots (with multiplicity) has det P(s) = c prod_i (s - lambda_i), so the change of
    arg det P along the quarter circle is this sum, up to rounding of the roots.

    Proof of each term. The principal value v = arg((i rho - lambda) / (rho - lambda)) is
    the change modulo 2 pi. For |lambda| > rho the quarter circle lies in the disk
    |s| <= rho, on which arg(s - lambda) has a continuous branch of range below pi (the
    disk is convex and seen from lambda under an angle below pi), so the change is
    v itself, in (-pi, pi). For |lambda| < rho, arg(s - lambda) increases strictly along
    the circle (a convex curve around lambda) by 2 pi in all, so the quarter's change is
    in (0, 2 pi): v mod 2 pi. On the circle both give the inscribed angle pi/4 where
    lambda is off the quarter; a root on the quarter itself is taken as inside, as
    :func:`near_zero_roots` takes |s| <= rho (the contour passes outside it: the count's
    two halves, the winding and the roots inside, then agree), and a root at an end of
    the arc gives NaN.

    Parameters
    ----------
    roots : ndarray, shape (m,), complex
        1/s.
    rho : float
        The arc's radius, 1/s (> 0).

    Returns
    -------
    float
        Radians; NaN when a root is at an end of the arc.
    """
    lam = np.asarray(roots, complex).ravel()
    if np.any((lam == rho) | (lam == 1j * rho)) or not np.all(np.isfinite(lam)):
        return float("nan")
    v = np.angle((1j * rho - lam) / (rho - lam))
    v = np.where(np.abs(lam) <= rho, np.mod(v, 2 * np.pi), v)
    return float(np.sum(v))


SHIFT_ANGLES = (0.3819660112501051, 0.1458980337503155, 0.6180339887498949)
"""Shifts sigma = scale exp(2 pi i a) tried in turn (golden-ratio fractions of a turn: no
structured root lies on them by accident)."""
SHIFT_COND_LIMIT = 1e12
"""Largest condition number (1-norm) of the equilibrated Z(sigma) at which a shift is used."""
INFINITE_ROOT = 1e-12
"""An eigenvalue mu = 1/(lambda - sigma) with |mu| <= INFINITE_ROOT max |mu| is an infinite root
(a singular leading coefficient), not a finite one."""
ZERO_ROOT = 1e-9
"""A root with |s| <= ZERO_ROOT * scale from the shifted problem is s = 0: the shift and its
inversion round a root at exactly 0 (a rigid mode with no stiffness) to 1e-16 ... 1e-12 of
scale, with a real part of either sign (measured on the GTA's laws: up to 1.2e-12); QZ keeps
such a root at 0. Round-off rigid roots of finite-element models lie at 1e-5 scale and above."""
BACKWARD_ERROR_TOL = 1e-11
"""Largest backward error ||P(lambda) x|| / (sum_d |lambda|^d ||Z_d|| ||x||) of a root from
the shifted standard problem (||Z_d|| from below: :func:`_backward_errors`); beyond it (or
with no usable shift) the QZ algorithm decides."""

REAL_SHIFTS = (2.618033988749895, -2.618033988749895, 1.618033988749895)
"""Shifts sigma = scale a tried in turn for a real pencil (the quasi-steady continuation's):
real, so that the shifted problem is real (LAPACK's real eigensolver, conjugate roots in exact
pairs); golden-ratio multiples, beyond the near-zero disk. On the GTA's 117 CS-25 pencils the
first one's largest backward error is 2.2e-12 (the roots far from the shift are the least
accurate), against 1.9e-11 for the complex SHIFT_ANGLES' first (5 of 117 over
BACKWARD_ERROR_TOL) and 2.5e-11 for a real shift at 0.618 scale."""

_ROOTS_CACHE: dict[bytes, tuple] = {}
_ROOTS_CACHE_SIZE = 8
"""The stability count and the response window ask for the same roots (one flight condition)."""


def pencil_roots(Z0, Z1, Z2, scale: float):
    """Finite roots and right eigenvectors of det(Z0 + s Z1 + s^2 Z2) = 0.

    Shift and invert, with numpy only: for mu = 1/(s - sigma), the standard
    eigenproblem of the linearization on Z2's columns (:func:`_shifted_roots`;
    of Z(sigma)^-1 Z1 when Z2 = 0), on rows and columns equilibrated first; a
    quadratic's kinematic rows (v = s xi) are eliminated before
    (:func:`_kinematic_reduction`).
    Roots near sigma, of the size of ``scale``, are the most accurate; an
    eigenvalue mu near 0 is a root at infinity (a singular Z2 or Z1). Each
    root's backward error is checked (:data:`BACKWARD_ERROR_TOL`); where a
    root fails it, or no shift is well conditioned, the generalized problem of
    the equilibrated companion pencil is solved by QZ (scipy.linalg.eig) instead.

    Parameters
    ----------
    Z0, Z1, Z2 : ndarray, shape (ns, ns), complex
    scale : float
        The size of the roots of interest, 1/s (> 0).

    Returns
    -------
    roots : ndarray, shape (r,), complex (finite roots only)
    vecs : ndarray, shape (ns, r), complex
    """
    key = b"".join(np.ascontiguousarray(Z, complex).tobytes() for Z in (Z0, Z1, Z2)) + \
        np.float64(scale).tobytes()
    key = hashlib.blake2b(key, digest_size=20).digest()
    hit = _ROOTS_CACHE.get(key)
    if hit is not None:
        return hit[0].copy(), hit[1].copy()
    # a real pencil (the quasi-steady continuation's) in real arithmetic
    Zr = tuple(Z.real if np.iscomplexobj(Z) and not np.any(Z.imag) else Z
               for Z in (Z0, Z1, Z2))
    red = _kinematic_reduction(*Zr) if np.any(Z2) else None
    if red is None:
        out = _shifted_roots(*Zr, scale)
    else:
        keep, vs, cs, gamma, R0, R1, R2 = red
        out = _shifted_roots(R0, R1, R2, scale)
        if out is not None:  # the eliminated states back: v = gamma s x_c
            lam, xr = out
            x = np.zeros((Z0.shape[0], lam.size), complex)
            x[keep] = xr
            x[vs] = gamma[:, None] * lam * x[cs]
            out = (lam, x)
    if out is None:
        out = _qz_roots(Z0, Z1, Z2, scale)
    if len(_ROOTS_CACHE) >= _ROOTS_CACHE_SIZE:
        _ROOTS_CACHE.pop(next(iter(_ROOTS_CACHE)))
    _ROOTS_CACHE[key] = out
    return out[0].copy(), out[1].copy()


def _kinematic_reduction(Z0, Z1, Z2):
    """Eliminate the kinematic rows alpha v + s beta x_c = 0 of a quadratic pencil, or None.

    A first-order system's rows v = s xi (one entry in Z0, one in Z1, none in Z2)
    give v = gamma s x_c, gamma = -beta/alpha; with Z2's column v zero, v's
    columns move to x_c's one degree up (Z1[:, c] += gamma Z0[:, v],
    Z2[:, c] += gamma Z1[:, v]) and the row and v go: the same finite roots
    (det P = det P' times the product of the alphas), on ns - n_k states. The
    rows of xi' = v and of the actuators' and controllers' companion chains go: a
    GTA law's 24 states become 13, and its linearization on Z2's columns 24 (the
    degree of det P) instead of 34 (48 in companion form). The entries are the
    system's exact 1 and -1: the elimination adds no rounding. On the GTA at 500 m/s
    a heave root the full pencil's QZ put at 6.66865e-4 comes out at 6.668477e-4,
    where a 40-digit evaluation of det P changes sign.

    Returns
    -------
    keep : ndarray of int
        The states kept, in order (rows and columns of R_d).
    vs, cs : ndarray of int
        The eliminated states and the states they are s times.
    gamma : ndarray, shape (n_k,), real or complex (as the Z_d)
    R0, R1, R2 : ndarray, shape (ns - n_k, ns - n_k), real or complex (as the Z_d)
    """
    ns = Z0.shape[0]
    nz0, nz1, nz2 = Z0 != 0, Z1 != 0, Z2 != 0
    key = nz0.tobytes() + nz1.tobytes() + nz2.tobytes()
    plan = _KINEMATIC_PLANS.get(key, False)
    if plan is False:
        plan = _kinematic_plan(ns, nz0, nz1, nz2)
        if len(_KINEMATIC_PLANS) >= CACHE_SIZE:
            _KINEMATIC_PLANS.pop(next(iter(_KINEMATIC_PLANS)))
        _KINEMATIC_PLANS[key] = plan
    if plan is None:
        return None
    rows, vs, cs, distinct, keep, ix = plan
    gamma = -Z1[rows, cs] / Z0[rows, vs]
    dt = np.result_type(Z0, Z1, Z2, 1.0)  # real stays real
    R1, R2 = np.array(Z1, dt), np.array(Z2, dt)
    if distinct:
        R1[:, cs] += Z0[:, vs] * gamma
        R2[:, cs] += Z1[:, vs] * gamma
    else:  # one target of several eliminated states
        for g, v, c in zip(gamma, vs, cs):
            R1[:, c] += g * Z0[:, v]
            R2[:, c] += g * Z1[:, v]
    return keep, vs, cs, gamma, np.asarray(Z0, dt)[ix], R1[ix], R2[ix]


_KINEMATIC_PLANS: dict[bytes, tuple | None] = {}
""":func:`_kinematic_plan` per sparsity pattern (a system's pencils share it at every flight)."""


def _kinematic_plan(ns: int, nz0, nz1, nz2):
    """Which rows and states :func:`_kinematic_reduction` eliminates, from the pattern alone.

    Returns
    -------
    tuple or None
        (rows, vs, cs, distinct, keep, ix): the kinematic rows, the states eliminated and
        the states they are s times, whether the targets are distinct, the states kept and
        the index of the kept rows and columns; None when no row can go.
    """
    rows = np.flatnonzero((np.count_nonzero(nz0, axis=1) == 1)
                          & (np.count_nonzero(nz1, axis=1) == 1) & ~nz2.any(axis=1))
    if not rows.size:
        return None
    vs, cs = nz0[rows].argmax(axis=1), nz1[rows].argmax(axis=1)
    ok = (vs != cs) & ~nz2[:, vs].any(axis=0)
    # one row per eliminated state, and no state both eliminated and a target
    gone = np.zeros(ns, bool)
    pick = []
    for i in np.flatnonzero(ok):
        if not gone[vs[i]]:
            gone[vs[i]] = True
            pick.append(i)
    pick = [i for i in pick if not gone[cs[i]]]
    if not pick:
        return None
    rows, vs, cs = rows[pick], vs[pick], cs[pick]
    gone[:] = False
    gone[vs] = True
    keep = np.flatnonzero(~gone)
    krow = np.ones(ns, bool)
    krow[rows] = False
    ix = np.ix_(np.flatnonzero(krow), keep)
    out = (rows, vs, cs, len(set(cs.tolist())) == cs.size, keep, ix)
    for a in (rows, vs, cs, keep, *ix):
        a.setflags(write=False)
    return out


def _shifted_roots(Z0, Z1, Z2, scale):
    """:func:`pencil_roots` by shift and invert, or None where that is not accurate.

    The quadratic is linearized on the columns J that s^2 reaches (Z2's nonzero
    columns, y = s x_J): the pencil [[Z0, 0], [0, I]] + s [[Z1, Z2_J], [-P_J, 0]]
    of size ns + |J| has the roots of the quadratic and its x (an aircraft's Z2
    is its aerodynamic mass on the modes: |J| about ns / 2 where the companion
    form has 2 ns). With Z(sigma) x' = rhs solved for the top rows, the bottom
    rows are y = sigma x_J + (rhs's bottom).
    """
    ns = Z0.shape[0]
    real = all(np.isrealobj(Z) for Z in (Z0, Z1, Z2))
    E0, E1, E2, c = _equilibrated(Z0, Z1, Z2, scale)
    J = np.flatnonzero((E2 != 0).any(axis=0))
    r = J.size
    for a in (REAL_SHIFTS if real else SHIFT_ANGLES):
        sigma = scale * a if real else scale * np.exp(2j * np.pi * a)
        Zsig = E0 + sigma * E1 + sigma**2 * E2
        # one LU: Z(sigma)^-1 for the condition number (1-norm) and the right-hand sides
        rhs = np.hstack([np.eye(ns), E1 + sigma * E2, E2[:, J]] if r else [np.eye(ns), E1])
        try:
            X = np.linalg.solve(Zsig, rhs)
        except np.linalg.LinAlgError:  # exactly singular
            continue
        cond = np.abs(Zsig).sum(axis=0).max() * np.abs(X[:, :ns]).sum(axis=0).max()
        if not cond <= SHIFT_COND_LIMIT:
            continue
        X = X[:, ns:]
        if r:
            # mu = 1/(s - sigma): eigenvalues of -L(sigma)^-1 B, L(s) = A + s B the pencil
            C = np.empty((ns + r, ns + r), X.dtype)
            C[:ns] = -X
            C[ns:] = -sigma * X[J]
            C[ns + np.arange(r), J] += 1.0
            mu, v = np.linalg.eig(C)
            v = v[:ns]
        else:
            mu, v = np.linalg.eig(-X)
        amu = np.abs(mu)
        finite = amu > INFINITE_ROOT * (amu.max() if mu.size else 0.0)
        lam = (sigma + 1.0 / mu[finite]).astype(complex)
        x = (c[:, None] * v[:, finite]).astype(complex)
        if _backward_errors(Z0, Z1, Z2, lam, x).max(initial=0.0) <= BACKWARD_ERROR_TOL:
            lam[np.abs(lam) <= ZERO_ROOT * scale] = 0.0
            # an imaginary part as small is rounding too (a real root: the quasi-steady
            # pencil is real); left, it shows in the notes as a round-off frequency
            lam.imag[np.abs(lam.imag) <= ZERO_ROOT * scale] = 0.0
            return lam, x
    return None


def _equilibrated(Z0, Z1, Z2, scale):
    """R Z_d C with rows, then columns, of |Z0| + scale |Z1| + scale^2 |Z2| scaled to max 1.

    The states mix units (a rigid mode's column is many orders below a stiff
    elastic one's); the roots are those of the scaled pencil, the vectors C x.

    Returns
    -------
    E0, E1, E2 : ndarray, shape (ns, ns), complex
    c : ndarray, shape (ns,)
        The column scales.
    """
    S = np.abs(Z0) + scale * np.abs(Z1) + scale**2 * np.abs(Z2)
    rmax = S.max(axis=1)
    r = 1.0 / np.where(rmax > 0, rmax, 1.0)
    cmax = (S * r[:, None]).max(axis=0)
    c = 1.0 / np.where(cmax > 0, cmax, 1.0)
    E0, E1, E2 = (r[:, None] * Z * c[None, :] for Z in (Z0, Z1, Z2))
    return E0, E1, E2, c


def _backward_errors(Z0, Z1, Z2, lam, x) -> np.ndarray:
    """Backward error of each root and vector of Z0 + s Z1 + s^2 Z2 (Tisseur's), shape (r,).

    ||Z_d|| is the largest 2-norm of Z_d's rows and columns, a lower bound of the
    spectral norm within a factor sqrt(ns) (an SVD of each Z_d costs more than the
    eigenproblem's vectors): the error is Tisseur's or at most sqrt(ns) times larger,
    so the check is as strict or stricter.
    """
    n0, n1, n2 = (_norm_below(Z) for Z in (Z0, Z1, Z2))
    Y = (np.vstack([Z0, Z1, Z2]) @ x).reshape(3, Z0.shape[0], -1)  # one product
    res = Y[0] + Y[1] * lam + Y[2] * lam**2
    a = np.abs(lam)
    den = (n0 + a * n1 + a**2 * n2) * _column_norms(x)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, _column_norms(res) / den, np.inf)


def _column_norms(x) -> np.ndarray:
    """np.linalg.norm(x, axis=0) of a 2-d x, as it computes it (without its dispatch)."""
    return np.sqrt(((x.conj() * x).real if np.iscomplexobj(x) else x * x).sum(axis=0))


def _norm_below(Z) -> float:
    """max(largest column 2-norm, largest row 2-norm) of Z, <= ||Z||_2 <= sqrt(n) times it."""
    a2 = Z * Z if np.isrealobj(Z) else Z.real**2 + Z.imag**2
    return float(np.sqrt(max(a2.sum(axis=0).max(initial=0.0), a2.sum(axis=1).max(initial=0.0))))


def _qz_roots(Z0, Z1, Z2, scale: float = 1.0):
    """:func:`pencil_roots` by the QZ algorithm on the equilibrated companion pencil (scipy).

    Equilibrated as :func:`_shifted_roots` is (:func:`_equilibrated`): unscaled, the
    rigid modes' columns sit many orders below the elastic ones', and QZ then places
    near-zero roots at 1e-4 to 1e-3 1/s that are none (backward error 5e-14 of the
    scaled pencil where the scaled problem's roots have 1e-22).
    """
    from scipy.linalg import eig  # only here: numpy has no generalized eigensolver

    ns = Z0.shape[0]
    E0, E1, E2, c = _equilibrated(Z0, Z1, Z2, scale)
    if not np.any(E2):
        lam, v = eig(-E0, E1)
    else:
        I, O = np.eye(ns), np.zeros((ns, ns))
        lam, v = eig(np.block([[O, I], [-E0, -E1]]), np.block([[I, O], [O, E2]]))
        v = v[:ns]
    ok = np.isfinite(lam)
    return lam[ok], c[:, None] * v[:, ok]


def eigh_pair(K, M):
    """Eigenvalues and M-orthonormal eigenvectors of K x = lambda M x (numpy only).

    K symmetric, M symmetric positive definite: with M = L L^T (Cholesky), the
    standard problem of L^-1 K L^-T, as LAPACK's sygv does.

    Parameters
    ----------
    K, M : ndarray, shape (n, n)

    Returns
    -------
    lam : ndarray, shape (n,), ascending
    vec : ndarray, shape (n, n)
        Columns x with x^T M x = 1.
    """
    L = np.linalg.cholesky(0.5 * (M + M.T))
    A = np.linalg.solve(L, np.linalg.solve(L, K).T).T
    lam, y = np.linalg.eigh(0.5 * (A + A.T))
    return lam, np.linalg.solve(L.T, y)


@dataclass(frozen=True)
class Root:
    """A root of det(s E - A(s)) with its mode.

    Attributes
    ----------
    s : complex
        1/s.
    rigid_share : float
        M-norm share of the rigid-body modes in its mode.
    modes : tuple of (str, float)
        The dominant generalized coordinates and their shares of the mode's M-norm.
    converged : bool
    """

    s: complex
    rigid_share: float
    modes: tuple
    converged: bool = True

    def describe(self) -> str:
        """'s = +1.2e-01+3.4e+00j 1/s (growth 0.12 1/s, 0.54 Hz; wing bending 1 62 %, ...)'."""
        f = abs(self.s.imag) / (2 * np.pi)
        doms = ", ".join(f"{m} {100 * w:.0f} %" for m, w in self.modes)
        tag = "" if self.converged else ", not converged"
        return (f"s = {self.s.real:+.4g}{self.s.imag:+.4g}j 1/s (growth rate {self.s.real:.4g} "
                f"1/s, {f:.4g} Hz; {doms}{tag})")


def make_root(structure: Structure, rm: RigidModes, s, xi, converged: bool = True) -> Root:
    """Return a :class:`Root` from a root and its generalized coordinates xi (n,)."""
    return make_roots(structure, rm, np.array([s]), np.asarray(xi)[:, None], converged)[0]


def make_roots(structure: Structure, rm: RigidModes, lam, X, converged: bool = True) -> list:
    """Return :class:`Root` objects of roots lam (m,) and their coordinates X (>= n, m), at once.

    The rigid shares and the dominant modes of all columns in one pass (a stability
    count's near-zero roots).
    """
    lam = np.asarray(lam, complex).ravel()
    if not lam.size:
        return []
    X = np.asarray(X)[: structure.n].reshape(structure.n, lam.size)
    w = np.abs(X) ** 2 * np.diag(structure.M_hh)[:, None]
    tot = w.sum(axis=0)
    share = w / np.where(tot > 0, tot, 1.0)
    top = np.argsort(share, axis=0)[::-1][:DOMINANT_MODES]
    rshare = rigid_share(structure, rm, X)
    names = structure.mode_names
    out = []
    for j, sj in enumerate(lam.tolist()):
        modes = tuple((names[i], float(share[i, j])) for i in top[:, j].tolist()
                      if share[i, j] >= 0.05)
        if abs(sj.imag) <= 1e-6 * abs(sj):  # a real root (rounding of the eigensolver)
            sj = complex(sj.real, 0.0)
        out.append(Root(s=sj, rigid_share=float(rshare[j]), modes=modes, converged=converged))
    return out


def near_zero_roots(model: Model, system, aero, q: float, V: float, rho: float,
                    interpolation: str = "spline", rm: RigidModes | None = None):
    """Every root with |s| <= rho, from the quasi-steady continuation.

    Returns
    -------
    list of Root, sorted by |s|
    coeffs, ia0
        The quasi-steady continuation (for the contour's arc).
    """
    rm = rigid_modes(model.structure) if rm is None else rm
    h = rho * model.reference_length / V
    coeffs, ia0 = quasi_steady_coefficients(model, aero, h, interpolation)
    lam, vec = polynomial_roots(model, system, coeffs, ia0, q, V, rho)
    sel = np.flatnonzero(np.abs(lam) <= rho)
    roots = make_roots(model.structure, rm, lam[sel], vec[:, sel])
    roots.sort(key=lambda r: abs(r.s))
    return roots, coeffs, ia0


QS_RANGE = 0.05
"""Roots with |s| L / V <= QS_RANGE are taken from the quasi-steady continuation (slow
rigid-body dynamics, where it is accurate) when the response window is chosen."""


def slowest_decay(model: Model, system, aero, q: float, V: float,
                  interpolation: str = "spline", rm: RigidModes | None = None) -> float | None:
    """Decay rate of the slowest stable non-neutral root with |s| L/V <= QS_RANGE, 1/s.

    The slow rigid-body dynamics of a free aircraft (heave and pitch subsidence)
    set how long a gust response takes to decay; they lie where the
    quasi-steady continuation is accurate. None when there is no such root.
    """
    rm = rigid_modes(model.structure) if rm is None else rm
    rho = near_zero_radius(model, V, rm)
    h = rho * model.reference_length / V
    coeffs, ia0 = quasi_steady_coefficients(model, aero, h, interpolation)
    lam, _ = polynomial_roots(model, system, coeffs, ia0, q, V, rho)
    sel = (np.abs(lam) > rho) & (np.abs(lam) * model.reference_length / V <= QS_RANGE) \
        & (lam.real < 0)
    return float(np.min(-lam.real[sel])) if sel.any() else None


def is_neutral(root: Root, rho: float) -> bool:
    """Near-zero (|s| <= rho) and rigid-dominated."""
    return abs(root.s) <= rho and root.rigid_share >= RIGID_SHARE


def static_stiffness_min(model: Model, coeffs, q: float) -> float:
    """Smallest real part of the eigenvalues of M^-1 (K + q Re Q_hh(0)), (rad/s)^2."""
    st = model.structure
    key = (id(st), id(st.K_hh), id(st.M_hh), id(coeffs), float(q))
    hit = _cache_get(_STATIC_CACHE, key, st, (coeffs,))
    if hit is not None:
        return hit
    S0 = st.K_hh + q * coeffs["Q_hh"][0].real
    mu = np.linalg.eigvals(np.linalg.solve(st.M_hh, S0))
    return _cache_put(_STATIC_CACHE, key, st, (coeffs,), float(np.min(mu.real)))


_STATIC_CACHE: dict[tuple, tuple] = {}
"""A flight condition's control laws share its static stiffness (structure, Q_hh(0), q)."""


def locate_unstable_roots(model: Model, system, aero, q: float, V: float, rho: float,
                          interpolation: str = "spline", rm: RigidModes | None = None,
                          k_starts=None) -> list[Root]:
    """Right-half-plane roots with |s| > rho, by the iterated g-method continuation.

    Each tabulated k (and k = 0) seeds one linearization; each right-half-plane root
    of it is iterated with k0 = |Im s| L / V until it moves by less than
    :data:`ROOT_TOLERANCE`. Duplicates are merged.

    Returns
    -------
    list of Root, by decreasing growth rate
    """
    rm = rigid_modes(model.structure) if rm is None else rm
    L = model.reference_length
    ks = aero.k if k_starts is None else k_starts
    found: list[Root] = []
    for k0 in ks:
        coeffs, ia0 = linear_coefficients(model, aero, float(k0), interpolation)
        lam, _ = polynomial_roots(model, system, coeffs, ia0, q, V, max(rho, 1e-3 * V / L))
        for s in lam[(lam.real > 0) & (np.abs(lam) > rho) & (lam.imag >= 0)]:
            r = _iterate(model, system, aero, q, V, complex(s), interpolation, rm, rho)
            if r is None or r.s.real <= 0 or abs(r.s) <= rho:
                continue
            if any(abs(r.s - o.s) <= 1e-4 * max(abs(o.s), rho) for o in found):
                continue
            found.append(r)
    found.sort(key=lambda r: -r.s.real)
    return found


def _iterate(model, system, aero, q, V, s, interpolation, rm, rho):
    L = model.reference_length
    conv = False
    vec = None
    for _ in range(ROOT_ITERATIONS):
        k0 = abs(s.imag) * L / V
        coeffs, ia0 = linear_coefficients(model, aero, k0, interpolation)
        lam, v = polynomial_roots(model, system, coeffs, ia0, q, V, max(rho, 1e-3 * V / L))
        if lam.size == 0:
            return None
        i = int(np.argmin(np.abs(lam - s)))
        new, vec = complex(lam[i]), v[:, i]
        if new.imag < 0:
            new = new.conjugate()
            vec = vec.conj()
        if abs(new.imag) <= 1e-2 * abs(new):  # a real root (divergence): k0 = 0 exactly
            new = complex(new.real, 0.0)
        if abs(new - s) <= ROOT_TOLERANCE * max(abs(new), rho):
            s, conv = new, True
            break
        s = new
    return make_root(model.structure, rm, s, vec, conv)


# --------------------------------------------------------------------------- responses

DRIFT_CONTENT = 1e-3
"""An output drifts as w -> 0 when the rigid-body part of its displacement row D0 (on the
M-orthonormal modes) exceeds DRIFT_CONTENT of the whole row."""


def drifting_outputs(model: Model, rm: RigidModes | None = None) -> np.ndarray:
    """Return the outputs with rigid-body displacement content, decided from the structure alone.

    A rigid-body displacement has no finite transient response in a model
    without flight-mechanics restoring forces: it drifts as w -> 0. Whether an
    output holds one is read from its displacement row D0 on the rigid-body
    modes of K_hh and M_hh, never from the aerodynamics at k = 0.

    Returns
    -------
    ndarray, shape (ny,), bool
    """
    rm = rigid_modes(model.structure) if rm is None else rm
    D0 = model.outputs.D0
    if rm.n_rigid == 0 or not D0.size:
        return np.zeros(D0.shape[0], bool)
    # |D0 phi| over all M-orthonormal modes phi (phi phi^T = M^-1) without them
    M = model.structure.M_hh
    whole = np.sqrt(np.abs(np.sum(D0 * np.linalg.solve(0.5 * (M + M.T), D0.T).T, axis=1)))
    rig = np.linalg.norm(D0 @ rm.phi, axis=1)
    return rig > DRIFT_CONTENT * np.where(whole > 0, whole, np.inf)


def neutral_eigenvalues(model: Model, V: float, lam, vecs, rm: RigidModes | None = None):
    """Which eigenvalues of a state-space model are neutral near-zero roots by the rule.

    Parameters
    ----------
    lam : ndarray, shape (m,), complex
        Eigenvalues, 1/s.
    vecs : ndarray, shape (nx, m), complex
        Their right eigenvectors; the first n states are the modal coordinates xi.

    Returns
    -------
    ndarray, shape (m,), bool
        |lambda| <= rho and a rigid share of the mode's xi part >= RIGID_SHARE.
    """
    rm = rigid_modes(model.structure) if rm is None else rm
    lam = np.asarray(lam)
    if rm.n_rigid == 0 or not lam.size:
        return np.zeros(lam.size, bool)
    rho = near_zero_radius(model, V, rm)
    near = np.abs(lam) <= rho
    share = np.zeros(lam.size)
    if near.any():
        share[near] = rigid_share(model.structure, rm, np.asarray(vecs)[:model.structure.n, near])
    return near & (share >= RIGID_SHARE)
