"""Built-in typical section: a 2-D pitch-plunge airfoil in incompressible flow.

Theodorsen's exact unsteady thin-airfoil theory (motion and trailing-edge
flap) and the Sears gust function, tabulated into a :class:`~gustloads.model.Model`.
``docs/typical-section.md`` gives the derivation; the short version:

* per unit span (1 m): forces are N/m, moments N*m/m, masses kg/m;
* x streamwise aft with its origin at the leading edge, midchord at x = b;
* xi = [h, alpha]: h (m) is the displacement of the elastic axis, positive UP;
  alpha (rad) the pitch, positive NOSE UP; the flap angle beta (rad, relative
  to the chord, trailing edge DOWN) is the control input delta;
* the generalized aerodynamic forces are (lift up, moment about the EA nose
  up, [hinge moment TE down]) = -q Q (h, alpha, [beta]), with
  q = rho V^2 / 2 and k = omega b / V (reference length L = b);
* time dependence exp(+i omega t).

The gust acts through one "box" at the leading edge (x_j = 0, n_z = 1):
Q_hj = 4 pi b S_LE(k) [1, b (a + 1/2)] reproduces the Sears lift, acting at
the quarter chord, of a gust referenced to the leading edge.

This module imports numpy, scipy, :mod:`gustloads.model` and
:mod:`gustloads.errors` only.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import scipy.special as sp

from gustloads.atmosphere import RHO0
from gustloads.errors import ModelError
from gustloads.model import AeroSet, Controls, Model, Outputs, Structure

RHO_REF = RHO0
"""Density in the mass ratio mu = m / (pi rho_ref b^2), kg/m^3."""

DEFAULT_K = np.array([
    0.0, 0.002, 0.005, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.08,
    0.10, 0.12, 0.14, 0.16, 0.18, 0.20, 0.25, 0.30, 0.35, 0.40,
    0.45, 0.50, 0.60, 0.70, 0.80, 0.90, 1.00, 1.20, 1.40, 1.60,
    1.80, 2.00, 2.25, 2.50, 2.75, 3.00, 3.25, 3.50, 3.75, 4.00,
])
"""Default reduced-frequency table (40 values, 0 to 4, denser at low k)."""

DOF_NAMES = ("h", "alpha")
"""Names of the structural coordinates, in their full-model order."""

AERO_LABEL = "M0.00"

_SMALL_K = 1e-250  # below this C(k) = 1 to double precision (C - 1 ~ k ln k)


@dataclass(frozen=True)
class TypicalSectionParams:
    """Parameters of the typical section (defaults: the classic Hodges & Pierce case, 1 % damping).

    Lengths are in semichords b unless stated; every value is validated.

    Attributes
    ----------
    b : float
        Semichord, m (the reference length L).
    a : float
        Elastic axis position aft of midchord, in b; -1 < a < 1.
    x_alpha : float
        Centre of gravity aft of the elastic axis, in b.
    r_alpha2 : float
        Squared radius of gyration about the elastic axis, in b^2; > x_alpha^2.
    mu : float
        Mass ratio m / (pi rho_ref b^2) with rho_ref = 1.225 kg/m^3.
    f_h_hz, f_alpha_hz : float
        Uncoupled plunge and pitch frequencies, Hz; 0 means free (no spring).
    zeta_h, zeta_alpha : float
        Damping ratios; B_hh = diag(2 zeta_h m w_h, 2 zeta_alpha I_alpha w_alpha).
    c_hinge : float
        Flap hinge aft of midchord, in b; -1 < c < 1 (0.6: hinge at 80 % chord).
    x_beta : float
        Flap static moment about the hinge S_beta = m b x_beta (CG aft of hinge > 0).
    r_beta2 : float
        Flap inertia about the hinge I_beta = m b^2 r_beta2.
    """

    b: float = 1.0
    a: float = -0.2
    x_alpha: float = 0.1
    r_alpha2: float = 0.24
    mu: float = 20.0
    f_h_hz: float = 4.0
    f_alpha_hz: float = 10.0
    zeta_h: float = 0.01
    zeta_alpha: float = 0.01
    c_hinge: float = 0.6
    x_beta: float = 0.0025
    r_beta2: float = 0.000625

    def __post_init__(self):
        """Check that every parameter is a finite number."""
        for name, value in asdict(self).items():
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise ModelError(f"typical section: {name} must be a number, "
                                 f"got {value!r}") from None
            if not math.isfinite(v):
                raise ModelError(f"typical section: {name} must be finite, got {value!r}")
            object.__setattr__(self, name, v)
        checks = [
            (self.b > 0, "b must be > 0"),
            (-1 < self.a < 1, "a must lie in (-1, 1) (elastic axis on the chord)"),
            (self.r_alpha2 > self.x_alpha**2, "r_alpha2 must exceed x_alpha^2 "
             "(positive definite mass matrix)"),
            (self.mu > 0, "mu must be > 0"),
            (self.f_h_hz >= 0, "f_h_hz must be >= 0"),
            (self.f_alpha_hz >= 0, "f_alpha_hz must be >= 0"),
            (self.zeta_h >= 0, "zeta_h must be >= 0"),
            (self.zeta_alpha >= 0, "zeta_alpha must be >= 0"),
            (-1 < self.c_hinge < 1, "c_hinge must lie in (-1, 1)"),
            (self.r_beta2 >= 0, "r_beta2 must be >= 0"),
            (self.r_beta2 > 0 or self.x_beta == 0, "x_beta must be 0 when r_beta2 = 0"),
        ]
        for ok, msg in checks:
            if not ok:
                raise ModelError(f"typical section: {msg}")
        if self.r_beta2 > 0 and np.min(np.linalg.eigvalsh(self.mass_matrix_3dof())) <= 0:
            raise ModelError("typical section: the (h, alpha, beta) mass matrix is not positive "
                             "definite; reduce x_beta or increase r_beta2")

    @property
    def m(self) -> float:
        """Mass per unit span, kg/m."""
        return self.mu * math.pi * RHO_REF * self.b**2

    @property
    def S_alpha(self) -> float:
        """Static moment about the EA, kg m/m."""
        return self.m * self.x_alpha * self.b

    @property
    def I_alpha(self) -> float:
        """Pitch inertia about the EA, kg m^2/m."""
        return self.m * self.r_alpha2 * self.b**2

    @property
    def S_beta(self) -> float:
        """Flap static moment about the hinge, kg m/m."""
        return self.m * self.x_beta * self.b

    @property
    def I_beta(self) -> float:
        """Flap inertia about the hinge, kg m^2/m."""
        return self.m * self.r_beta2 * self.b**2

    @property
    def omega_h(self) -> float:
        """Uncoupled plunge frequency, rad/s."""
        return 2 * math.pi * self.f_h_hz

    @property
    def omega_alpha(self) -> float:
        """Uncoupled pitch frequency, rad/s."""
        return 2 * math.pi * self.f_alpha_hz

    def mass_matrix_3dof(self) -> np.ndarray:
        """Mass matrix of (h, alpha, beta), shape (3, 3), SI per metre of span.

        With h up at the EA, alpha nose up and beta TE down, a point at x aft
        of the EA on the flap (x_H = (c - a) b to the hinge) moves up by
        h - x alpha - (x - x_H) beta.
        """
        m, S_a, I_a, S_b, I_b = self.m, self.S_alpha, self.I_alpha, self.S_beta, self.I_beta
        I_ab = I_b + (self.c_hinge - self.a) * self.b * S_b
        return np.array([[m, -S_a, -S_b],
                         [-S_a, I_a, I_ab],
                         [-S_b, I_ab, I_b]])


# --------------------------------------------------------------------------- functions


def _as_k(k) -> tuple[np.ndarray, np.ndarray]:
    k = np.asarray(k, dtype=float)
    if not np.all(np.isfinite(k)):
        raise ValueError("reduced frequencies must be finite")
    return k, np.abs(k)


def theodorsen(k) -> np.ndarray:
    """Theodorsen's function C(k) = H1(k) / (H1(k) + i H0(k)), Hankel of the 2nd kind.

    Evaluated as K1(ik) / (K0(ik) + K1(ik)) (modified Bessel functions), which
    stays finite for tiny k; C(0) = 1 exactly and C(-k) = conj(C(k)).

    Parameters
    ----------
    k : array_like of float, any shape
        Reduced frequency omega b / V.

    Returns
    -------
    ndarray of complex128, same shape as k
    """
    k, ak = _as_k(k)
    out = np.ones(k.shape, dtype=complex)
    big = ak > _SMALL_K
    z = 1j * ak[big]
    K1 = sp.kv(1, z)
    out[big] = K1 / (sp.kv(0, z) + K1)
    return np.where(k < 0, np.conj(out), out)


def sears_midchord(k) -> np.ndarray:
    """Sears function referenced to midchord: S(k) = (J0 - i J1) C + i J1.

    The lift of a sinusoidal gust w(x, t) = w_mid exp(i omega (t - x'/V)), x'
    from midchord, is 2 pi rho V b S(k) w_mid (at the quarter chord).

    Parameters
    ----------
    k : array_like of float, any shape

    Returns
    -------
    ndarray of complex128, same shape as k
    """
    k, ak = _as_k(k)
    j0, j1 = sp.j0(ak), sp.j1(ak)
    s = (j0 - 1j * j1) * theodorsen(ak) + 1j * j1
    return np.where(k < 0, np.conj(s), s)


def sears_le(k) -> np.ndarray:
    """Sears function referenced to the leading edge: S_LE(k) = S_mid(k) exp(-ik).

    Smooth in k; its phase tends to -pi/4 and |S_LE| to 1/sqrt(2 pi k).

    Parameters
    ----------
    k : array_like of float, any shape

    Returns
    -------
    ndarray of complex128, same shape as k
    """
    k = np.asarray(k, dtype=float)
    return sears_midchord(k) * np.exp(-1j * k)


def flap_T_functions(c: float, a: float) -> dict[str, float]:
    """Theodorsen's flap geometry functions T1 ... T14 (NACA Report 496).

    Parameters
    ----------
    c : float
        Hinge aft of midchord, in semichords.
    a : float
        Elastic axis aft of midchord, in semichords (T9, T13, T14 depend on it).

    Returns
    -------
    dict
        ``{"T1": ..., ..., "T14": ...}``, floats.
    """
    s = math.sqrt(1 - c * c)
    ac = math.acos(c)
    T = {
        "T1": -s * (2 + c * c) / 3 + c * ac,
        "T2": c * (1 - c * c) - s * (1 + c * c) * ac + c * ac**2,
        "T3": -(1 / 8 + c * c) * ac**2 + c * s * ac * (7 + 2 * c * c) / 4
        - (1 - c * c) * (5 * c * c + 4) / 8,
        "T4": -ac + c * s,
        "T5": -(1 - c * c) - ac**2 + 2 * c * s * ac,
        "T7": -(1 / 8 + c * c) * ac + c * s * (7 + 2 * c * c) / 8,
        "T8": -s * (2 * c * c + 1) / 3 + c * ac,
        "T10": s + ac,
        "T11": ac * (1 - 2 * c) + s * (2 - c),
        "T12": s * (2 + c) - ac * (2 * c + 1),
        "T14": 1 / 16 + a * c / 2,
    }
    T["T6"] = T["T2"]
    T["T9"] = ((1 - c * c) ** 1.5 / 3 + a * T["T4"]) / 2
    T["T13"] = (-T["T7"] - (c - a) * T["T1"]) / 2
    return {f"T{i}": T[f"T{i}"] for i in range(1, 15)}


def _motion_aero(k: np.ndarray, b: float, a: float, c: float) -> np.ndarray:
    """Q of (h, alpha, beta): forces (L up, M_EA nose up, hinge TE down) = -q Q xi.

    Theodorsen's equations (written for h down) with h -> -h, evaluated at
    rho = 2, V = 1 so that q = 1 and the forces per unit amplitude are -Q.

    Returns
    -------
    ndarray, shape (nk, 3, 3), complex
    """
    T = flap_T_functions(c, a)
    T1, T3, T4, T5, T7, T8, T9, T10, T11, T12, T13 = (
        T[n] for n in ("T1", "T3", "T4", "T5", "T7", "T8", "T9", "T10", "T11", "T12", "T13"))
    pi, rho, V = math.pi, 2.0, 1.0
    s = 1j * k[:, None] * V / b  # d/dt
    Ck = theodorsen(k)[:, None]
    eye = np.eye(3)
    h, al, be = eye[0][None, :], eye[1][None, :], eye[2][None, :]
    hd, hdd, ad, add, bd, bdd = s * h, s * s * h, s * al, s * s * al, s * be, s * s * be
    # Theodorsen's circulatory 3/4-chord-type downwash, h up
    W = V * al - hd + b * (0.5 - a) * ad + T10 / pi * V * be + b * T11 / (2 * pi) * bd
    L = (rho * b * b * (V * pi * ad - pi * hdd - pi * b * a * add - V * T4 * bd - T1 * b * bdd)
         + 2 * pi * rho * V * b * Ck * W)
    M = (-rho * b * b * (pi * b * (0.5 - a) * V * ad + pi * b * b * (1 / 8 + a * a) * add
                         + (T4 + T10) * V * V * be
                         + (T1 - T8 - (c - a) * T4 + T11 / 2) * V * b * bd
                         - (T7 + (c - a) * T1) * b * b * bdd + pi * a * b * hdd)
         + 2 * pi * rho * V * b * b * (a + 0.5) * Ck * W)
    H = (-rho * b * b * ((-2 * T9 - T1 + T4 * (a - 0.5)) * V * b * ad + 2 * T13 * b * b * add
                         + V * V * (T5 - T4 * T10) / pi * be - V * b * T4 * T11 / (2 * pi) * bd
                         - T3 / pi * b * b * bdd + T1 * b * hdd)
         - rho * V * b * b * T12 * Ck * W)
    return -np.stack([L, M, H], axis=1)


def _chebyshev_hinge_modes(k: float, c: float, n_terms: int) -> np.ndarray:
    """Hinge moments H_n (TE down) of the Kutta-satisfying, wake-free loadings.

    Nondimensional (rho = V = b = 1), x = -cos(theta). Mode n = 0 is the
    loading of upwash w = 1 (bound vorticity -2 cot(theta/2)), mode n >= 1
    that of w = cos(n theta) (vorticity 2 sin(n theta)); the pressure jump is
    gamma + i k int_{-1}^{x} gamma. The integrands are smooth in theta, so
    Gauss-Legendre quadrature is exact to rounding.

    Returns
    -------
    ndarray, shape (n_terms,), complex
    """
    th_h = math.acos(-c)
    xg, wg = sp.roots_legendre(n_terms + 40)
    th = 0.5 * (math.pi - th_h) * xg + 0.5 * (math.pi + th_h)
    wq = 0.5 * (math.pi - th_h) * wg * (np.cos(th) + c)
    st = np.sin(th)
    out = np.empty(n_terms, dtype=complex)
    for lo in range(0, n_terms, 128):  # chunks bound the memory at large k
        n = np.arange(lo, min(lo + 128, n_terms))[:, None]
        gam = 2 * np.sin(n * th) * st
        with np.errstate(divide="ignore", invalid="ignore"):
            circ = np.sin((n - 1) * th) / (n - 1) - np.sin((n + 1) * th) / (n + 1)
        if lo == 0:
            gam[0] = -2 * (1 + np.cos(th))
            circ[0] = -2 * (th + st)
            if n_terms > 1:
                circ[1] = th - np.sin(2 * th) / 2
        out[lo:lo + n.shape[0]] = (gam + 1j * k * circ * st) @ wq
    return out


def gust_hinge_moment(k, c: float) -> np.ndarray:
    """Hinge moment of a sinusoidal gust, nondimensional, per unit midchord gust.

    The dimensional hinge moment (TE down, N*m/m) is rho V b^2 H(k) w_mid.
    Exact thin-airfoil theory: the gust upwash exp(-ik x') is expanded by the
    Jacobi-Anger series (coefficients -eps_n i^n J_n(k)); each term's
    wake-free loading is integrated over the flap, and the wake adds
    W_G (i k T1 - T12 C(k) + H_0) with W_G = J0 - i J1 (Theodorsen's
    circulatory downwash of the gust). See ``docs/typical-section.md``.

    Parameters
    ----------
    k : array_like of float, shape (nk,)
    c : float
        Hinge aft of midchord, in semichords.

    Returns
    -------
    ndarray of complex128, shape (nk,)
    """
    k, ak = _as_k(k)
    k = np.atleast_1d(k)
    ak = np.atleast_1d(ak)
    T = flap_T_functions(c, 0.0)
    out = np.empty(k.shape, dtype=complex)
    Ck = theodorsen(ak)
    for i, kk in enumerate(ak):
        n_terms = int(kk + 10 * kk ** (1 / 3) + 25)
        n = np.arange(n_terms)
        w = -2 * (1j**n) * sp.jv(n, kk)
        w[0] = -sp.j0(kk)
        Hn = _chebyshev_hinge_modes(kk, c, n_terms)
        W_G = sp.j0(kk) - 1j * sp.j1(kk)
        out[i] = w @ Hn + W_G * (1j * kk * T["T1"] - T["T12"] * Ck[i] + Hn[0])
    return np.where(k < 0, np.conj(out), out)


# --------------------------------------------------------------------------- model


def _check_dofs(dofs) -> tuple[int, ...]:
    dofs = tuple(dofs)
    if not dofs or len(set(dofs)) != len(dofs) or any(d not in DOF_NAMES for d in dofs):
        raise ModelError(f"typical section: dofs must be a non-empty selection of {DOF_NAMES} "
                         f"without repeats, got {dofs}")
    return tuple(DOF_NAMES.index(d) for d in dofs)


def output_names(flap: bool = False) -> tuple[str, ...]:
    """Output names: lift, moment_ea, plunge_acc (and hinge_moment with the flap)."""
    return ("lift", "moment_ea", "plunge_acc") + (("hinge_moment",) if flap else ())


def exact_aero(params: TypicalSectionParams, k, dofs=DOF_NAMES,
               flap: bool = False) -> dict[str, np.ndarray]:
    """Exact aerodynamic matrices at any reduced frequencies.

    Parameters
    ----------
    params : TypicalSectionParams
    k : array_like of float, shape (nk,)
        Reduced frequencies omega b / V; negative values give the conjugates.
    dofs : sequence of {"h", "alpha"}
        Retained coordinates (n = len(dofs)); a dropped one is held at zero.
    flap : bool
        Include the flap (nc = 1) and the hinge-moment output.

    Returns
    -------
    dict of ndarray, complex128
        ``Q_hh`` (nk, n, n); ``Q_hj`` (nk, n, 1) for the leading-edge gust
        point; ``Q_yh`` (nk, ny, n); ``Q_yj`` (nk, ny, 1); with ``flap`` also
        ``Q_hc`` (nk, n, 1) and ``Q_yc`` (nk, ny, 1). ny = 3 (4 with flap).
        Units: h columns per m, alpha/beta columns per rad; rows are forces
        (N/m) or moments (N*m/m) divided by q (Q_h*, Q_y* of motion) or by q/V
        per unit downwash angle (Q_hj, Q_yj).
    """
    idx = _check_dofs(dofs)
    k = np.atleast_1d(np.asarray(k, dtype=float))
    if k.ndim != 1:
        raise ValueError(f"k must be one-dimensional, got shape {k.shape}")
    p = params
    b = p.b
    Qf = _motion_aero(k, b, p.a, p.c_hinge)  # (nk, 3, 3) over (h, alpha, beta)
    # Gust: generalized force (q/V) Q_j w_G(LE) since phi_jG = -1 at x_j = x0.
    S = sears_le(k)
    Qj = np.zeros((k.size, 3), dtype=complex)
    Qj[:, 0] = 4 * math.pi * b * S
    Qj[:, 1] = 4 * math.pi * b * b * (p.a + 0.5) * S
    if flap:
        # rho V b^2 H(k) w_mid with rho = 2, V = 1 and w_mid = w_LE exp(-ik)
        Qj[:, 2] = 2 * b * b * gust_hinge_moment(k, p.c_hinge) * np.exp(-1j * k)
    rows = [0, 1] + ([2] if flap else [])
    ny = 4 if flap else 3
    out_rows = [0, 1] + ([3] if flap else [])  # plunge_acc (row 2) has no aero part
    ix = list(idx)
    out = {"Q_hh": Qf[:, ix][:, :, ix], "Q_hj": Qj[:, ix, None]}
    Q_yh = np.zeros((k.size, ny, len(ix)), dtype=complex)
    Q_yj = np.zeros((k.size, ny, 1), dtype=complex)
    Q_yh[:, out_rows] = -Qf[:, rows][:, :, ix]
    Q_yj[:, out_rows, 0] = -Qj[:, rows]
    out["Q_yh"], out["Q_yj"] = Q_yh, Q_yj
    if flap:
        out["Q_hc"] = Qf[:, ix][:, :, [2]]
        Q_yc = np.zeros((k.size, ny, 1), dtype=complex)
        Q_yc[:, out_rows] = -Qf[:, rows][:, :, [2]]
        out["Q_yc"] = Q_yc
    return out


def make_model(params: TypicalSectionParams | None = None, k=None, dofs=DOF_NAMES,
               flap: bool = False) -> Model:
    """Build the typical-section model.

    Parameters
    ----------
    params : TypicalSectionParams, optional
        Default: ``TypicalSectionParams()``.
    k : array_like of float, shape (nk,), optional
        Strictly increasing reduced frequencies >= 0; default :data:`DEFAULT_K`.
    dofs : sequence of {"h", "alpha"}
        Retained coordinates, e.g. ``("h",)`` for the airfoil free in plunge
        with the pitch held.
    flap : bool
        Add the trailing-edge flap (control ``"flap"``, beta in rad, TE down)
        and the ``hinge_moment`` output.

    Returns
    -------
    Model
        Name ``typical-section`` or ``typical-section-flap``.
    """
    p = TypicalSectionParams() if params is None else params
    idx = list(_check_dofs(dofs))
    k = DEFAULT_K if k is None else np.asarray(k, dtype=float)
    M3 = p.mass_matrix_3dof()
    K2 = np.diag([p.m * p.omega_h**2, p.I_alpha * p.omega_alpha**2])
    B2 = np.diag([2 * p.zeta_h * p.m * p.omega_h, 2 * p.zeta_alpha * p.I_alpha * p.omega_alpha])
    structure = Structure(M_hh=M3[np.ix_(idx, idx)], B_hh=B2[np.ix_(idx, idx)],
                          K_hh=K2[np.ix_(idx, idx)], mode_names=tuple(DOF_NAMES[i] for i in idx))
    names = output_names(flap)
    ny, n = len(names), len(idx)
    D2 = np.zeros((ny, n))
    if 0 in idx:
        D2[2, idx.index(0)] = 1.0
    units = ("N/m", "N*m/m", "m/s^2") + (("N*m/m",) if flap else ())
    controls = None
    D2c = None
    if flap:
        # hinge moment = aero + d'Alembert inertia -(M_bh h'' + M_ba alpha'' + I_b beta'')
        D2[3] = -M3[2, idx]
        D2c = np.zeros((ny, 1))
        D2c[3, 0] = -M3[2, 2]
        controls = Controls(names=("flap",), M_hc=M3[np.ix_(idx, [2])])
    outputs = Outputs(names=names, units=units, D0=np.zeros((ny, n)), D1=np.zeros((ny, n)),
                      D2=D2, D2c=D2c)
    Q = exact_aero(p, k, dofs=tuple(DOF_NAMES[i] for i in idx), flap=flap)
    aero = AeroSet(label=AERO_LABEL, mach=0.0, k=k, Q_hh=Q["Q_hh"], Q_hj=Q["Q_hj"],
                   x_j=np.array([0.0]), n_z=np.array([1.0]), zone=np.zeros(1, dtype=np.int64),
                   Q_hc=Q.get("Q_hc"), Q_yh=Q["Q_yh"], Q_yc=Q.get("Q_yc"), Q_yj=Q["Q_yj"])
    name = "typical-section-flap" if flap else "typical-section"
    desc = (f"2-D typical section per metre of span (Theodorsen/Sears, incompressible): "
            f"b={p.b:g} m, a={p.a:g}, x_alpha={p.x_alpha:g}, r_alpha2={p.r_alpha2:g}, "
            f"mu={p.mu:g} (rho_ref={RHO_REF:g}), f_h={p.f_h_hz:g} Hz, "
            f"f_alpha={p.f_alpha_hz:g} Hz, zeta_h={p.zeta_h:g}, zeta_alpha={p.zeta_alpha:g}; "
            f"dofs={','.join(DOF_NAMES[i] for i in idx)}")
    if flap:
        desc += f"; flap hinge c={p.c_hinge:g}, x_beta={p.x_beta:g}, r_beta2={p.r_beta2:g}"
    return Model(name=name, reference_length=p.b, structure=structure, aero=(aero,),
                 outputs=outputs, controls=controls, gust_reference_x=0.0, description=desc,
                 meta={"generator": "gustloads.builtin.typical_section", "params": asdict(p),
                       "dofs": [DOF_NAMES[i] for i in idx], "flap": flap})
