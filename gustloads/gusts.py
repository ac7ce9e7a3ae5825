"""Gust profiles (time histories and exact Fourier transforms) and turbulence spectra.

Conventions
-----------
* Fourier transform F(w) = int f(t) exp(-i w t) dt (seed Eq. 27).
* Spectra are one-sided, per rad/s, so that sigma^2 = int_0^inf Phi(w) dw.
  (The seed's Eq. 43 writes the two-sided form with 1/pi; the numbers are
  the same.)
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np

from gustloads.directions import axis_weights

SPECTRA = ("von-karman", "dryden", "tabulated")
VON_KARMAN_A = math.gamma(1 / 3) / (math.sqrt(math.pi) * math.gamma(5 / 6))
"""The von Karman constant a = 1.33921 in
Phi = sigma^2 L/(pi V) (1 + 8/3 (a L w/V)^2)/(1 + (a L w/V)^2)^(11/6); the exact value (the
rounded 1.339 of CS-25 AMC 25.341 gives sigma^2 to 1e-5 only)."""


def one_minus_cosine(t, gradient_m: float, amplitude_mps: float, V: float) -> np.ndarray:
    """1-cos gust velocity at the reference point.

    w(t) = (U/2)(1 - cos(pi V t / H)) for 0 <= t <= 2H/V, zero elsewhere.

    Parameters
    ----------
    t : array_like
        Time, s (t = 0 when the gust front reaches x0).
    gradient_m : float
        H, m.
    amplitude_mps : float
        U, m/s.
    V : float
        True airspeed, m/s.

    Returns
    -------
    ndarray, same shape as t, m/s
    """
    t = np.asarray(t, float)
    tau = 2 * gradient_m / V
    inside = (t >= 0) & (t <= tau)
    return np.where(inside, 0.5 * amplitude_mps * (1 - np.cos(2 * np.pi * t / tau)), 0.0)


def one_minus_cosine_transform(omega, gradient_m, amplitude_mps, V: float) -> np.ndarray:
    """Exact Fourier transform of :func:`one_minus_cosine`.

    W(w) = (U tau / 2) exp(-i w tau / 2) sinc(u) / (1 - u^2), u = w tau / (2 pi),
    tau = 2H/V: the box transform of the constant less those of the two
    cosine halves, in one term (removable singularities at u = 0 and +-1,
    where the form sinc(1 - |u|) / (|u| (1 + |u|)) is used).

    Parameters
    ----------
    omega : array_like
        rad/s.
    gradient_m, amplitude_mps : float or array_like
        H, m, and U, m/s; broadcast with ``omega`` (e.g. omega (nf, 1)
        against gusts (ng,) gives (nf, ng)).
    V : float
        True airspeed, m/s.

    Returns
    -------
    ndarray, complex, (m/s) s, of the broadcast shape
    """
    w = np.asarray(omega, float)
    tau = 2 * np.asarray(gradient_m, float) / V
    u = np.abs(w * tau) / (2 * np.pi)
    near = u < 0.5
    # sinc(u) below u = 1/2, sinc(1 - u) above, with one sine: np.sinc's own arithmetic
    x = np.pi * np.where(near, u, 1 - u)
    x = np.where(x, x, np.finfo(float).eps)
    s = np.sin(x) / x
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(near, s / (1 - u * u), s / (u * (1 + u)))
    th = (-0.5 * w) * tau
    e = np.empty(th.shape, complex)  # exp(i th) as its cosine and sine: no complex exp
    e.real, e.imag = np.cos(th), np.sin(th)
    return (0.5 * np.asarray(amplitude_mps, float) * tau) * e * g


def von_karman_psd(omega, sigma: float, scale_m: float, V: float) -> np.ndarray:
    """One-sided von Karman vertical gust PSD, (m/s)^2 per rad/s.

    Parameters
    ----------
    omega : array_like, rad/s
    sigma : float
        Gust rms velocity, m/s.
    scale_m : float
        Turbulence scale L_g, m (CS-25: 762 m).
    V : float
        True airspeed, m/s.
    """
    x = VON_KARMAN_A * scale_m * np.asarray(omega, float) / V
    return sigma**2 * scale_m / (np.pi * V) * (1 + 8.0 / 3.0 * x**2) / (1 + x**2) ** (11.0 / 6.0)


def dryden_psd(omega, sigma: float, scale_m: float, V: float) -> np.ndarray:
    """One-sided Dryden vertical gust PSD, (m/s)^2 per rad/s.

    Phi(w) = sigma^2 L/(pi V) (1 + 3 (L w/V)^2) / (1 + (L w/V)^2)^2.
    """
    x = scale_m * np.asarray(omega, float) / V
    return sigma**2 * scale_m / (np.pi * V) * (1 + 3 * x**2) / (1 + x**2) ** 2


def dryden_filter(sigma: float, scale_m: float, V: float):
    """Exact state-space shaping filter of the Dryden spectrum.

    Unit-intensity white noise (E[n(t) n(t+tau)] = delta(tau)) through
    G(s) = C (sI - A)^-1 B gives the one-sided PSD Phi = |G|^2 / pi of
    :func:`dryden_psd`, and the Lyapunov covariance C X C^T = sigma^2.

    Returns
    -------
    A, B, C : ndarray, shapes (2, 2), (2, 1), (1, 2)
    """
    tc = scale_m / V
    # G(s) = sigma sqrt(tc) (1 + sqrt(3) tc s) / (1 + tc s)^2, so |G|^2/pi = Phi
    g = sigma * np.sqrt(tc)
    A = np.array([[0.0, 1.0], [-1.0 / tc**2, -2.0 / tc]])
    B = np.array([[0.0], [1.0]])
    C = g / tc**2 * np.array([[1.0, np.sqrt(3.0) * tc]])
    return A, B, C


VON_KARMAN_FITS = MappingProxyType({
    3: (10.0, (2.50900617, 0.19646606), (1.96194832, 0.862117748, 0.142323832), 0.0243),
    5: (100.0, (2.32860334, 0.283759829, 0.0684934419, 0.015258556),
        (1.73018109, 0.940264961, 0.224033538, 0.0539236612, 0.0113703101), 0.0085),
    6: (1000.0, (2.44076403, 0.228320563, 0.0465552787, 0.00947902783, 0.00181671976),
        (1.87890358, 0.88599929, 0.175114382, 0.03572037, 0.00726003192, 0.00132858975),
        0.0181),
    8: (10000.0, (2.35683386, 0.266046907, 0.0613644543, 0.0141650474, 0.00326975302,
                  0.000752059976, 0.000160530103),
        (1.7698878, 0.923654595, 0.208304657, 0.0480614223, 0.0110943931, 0.00256076064,
         0.000587457368, 0.000118994118), 0.0107),
})
"""Rational fits of the von Karman vertical spectrum, by order (number of poles).

order: (Omega_max, zeros z_i, poles p_i, max error dB). With Omega = L_g w / V,
|prod(1 + i Omega z_i) / prod(1 + i Omega p_i)|^2 approximates
(1 + 8/3 (a Omega)^2) / (1 + (a Omega)^2)^(11/6) within the stated dB over
0 <= Omega <= Omega_max (minimax fits; beyond, the fit rolls off as
Omega^-2 instead of Omega^-5/3)."""


def _cascade(gain: float, zeros_, poles):
    """Gain / (1 + p_1 s) * prod_i (1 + z_i s)/(1 + p_{i+1} s), as first-order sections.

    Returns A (n, n), B (n, 1), C (1, n); no feed-through.
    """
    p = np.asarray(poles, float)
    z = np.asarray(zeros_, float)
    n = p.size
    # section 0: gain/(1 + p0 s); section i: (1 + z s)/(1 + p s) = z/p + (1 - z/p)/(1 + p s)
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    C = np.zeros((1, n))
    A[0, 0] = -1.0 / p[0]
    B[0, 0] = gain / p[0]
    # the output of section i-1 is y_{i-1} = c_{i-1} x + d_{i-1}(...) built up row by row
    out_c = np.zeros(n)
    out_c[0] = 1.0
    for i in range(1, n):
        zi, pi = z[i - 1], p[i]
        # x_i' = (-x_i + y_{i-1})/p_i ; y_i = (z_i/p_i) y_{i-1} + (1 - z_i/p_i) x_i
        A[i] += out_c / pi
        A[i, i] -= 1.0 / pi
        out_c = (zi / pi) * out_c
        out_c[i] += 1.0 - zi / pi
    C[0] = out_c
    return A, B, C


def von_karman_filter(sigma: float, scale_m: float, V: float, omega_max: float | None = None,
                      order: int | None = None):
    """Rational shaping filter of the von Karman vertical spectrum.

    G(s) = sigma sqrt(L_g/V) prod(1 + z_i tau s) / prod(1 + p_i tau s),
    tau = L_g/V, with the minimax coefficients of :data:`VON_KARMAN_FITS`;
    unit-intensity white noise through G gives the one-sided PSD |G|^2/pi,
    as :func:`dryden_filter`.

    Parameters
    ----------
    sigma : float
        Gust rms velocity, m/s.
    scale_m : float
        L_g, m.
    V : float
        True airspeed, m/s.
    omega_max : float, optional
        Highest frequency of interest, rad/s: picks the lowest order whose
        range covers Omega = L_g omega_max / V (default: order 8).
    order : int, optional
        Force one of the tabulated orders (3, 5, 6, 8).

    Returns
    -------
    A, B, C : ndarray, shapes (m, m), (m, 1), (1, m)
    info : dict
        ``order``, ``omega_max_fit`` (rad/s), ``max_error_db`` and
        ``covered`` (False when omega_max exceeds the fit's range).
    """
    tau = scale_m / V
    if order is None:
        need = np.inf if omega_max is None else scale_m * float(omega_max) / V
        fits = [o for o, f in sorted(VON_KARMAN_FITS.items()) if f[0] >= need]
        order = fits[0] if fits else max(VON_KARMAN_FITS)
        if omega_max is None:
            order = max(VON_KARMAN_FITS)
    if order not in VON_KARMAN_FITS:
        raise ValueError(f"von Karman fit order must be one of {sorted(VON_KARMAN_FITS)}")
    W, z, p, db = VON_KARMAN_FITS[order]
    A, B, C = _cascade(sigma * np.sqrt(tau), np.asarray(z) * tau, np.asarray(p) * tau)
    covered = omega_max is None or scale_m * float(omega_max) / V <= W * (1 + 1e-12)
    return A, B, C, {"order": order, "omega_max_fit": W * V / scale_m,
                              "max_error_db": db, "covered": bool(covered)}


def tabulated_psd(omega, table_omega, table_values) -> np.ndarray:
    """Linear interpolation of a tabulated one-sided PSD (zero outside the table).

    Parameters
    ----------
    omega : array_like, rad/s
    table_omega : array_like, rad/s, increasing
    table_values : array_like, per rad/s
    """
    w = np.asarray(omega, float)
    tw = np.asarray(table_omega, float)
    out = np.interp(w, tw, np.asarray(table_values, float), left=0.0, right=0.0)
    return out


def von_karman_lateral_psd(omega, sigma: float, scale_m: float, V: float) -> np.ndarray:
    """One-sided von Karman PSD of the lateral gust component v, (m/s)^2 per rad/s.

    In homogeneous isotropic turbulence both velocity components normal to the
    flight path (v along +y, w along +z) have the transverse spectrum; the
    lateral one has its own scale L_v:

        Phi_v(w) = sigma_v^2 L_v/(pi V) (1 + 8/3 (a L_v w/V)^2)/(1 + (a L_v w/V)^2)^(11/6),

    a = :data:`VON_KARMAN_A`, integrating to sigma_v^2 over w in (0, inf).
    L_v is the scale of MIL-F-8785C / CS-25 (CS-25: 2500 ft for both
    components); MIL-HDBK-1797 writes the same curve with 2 L_v, i.e. its L_v
    is half of this one.

    Parameters
    ----------
    omega : array_like, rad/s
    sigma : float
        rms lateral gust velocity sigma_v, m/s.
    scale_m : float
        L_v, m.
    V : float
        True airspeed, m/s.
    """
    return von_karman_psd(omega, sigma, scale_m, V)  # the transverse form, with L_v


def dryden_lateral_psd(omega, sigma: float, scale_m: float, V: float) -> np.ndarray:
    """One-sided Dryden PSD of the lateral gust component v, (m/s)^2 per rad/s.

        Phi_v(w) = sigma_v^2 L_v/(pi V) (1 + 3 (L_v w/V)^2) / (1 + (L_v w/V)^2)^2

    (MIL-F-8785C's lateral Dryden form, the transverse form with the lateral
    scale L_v); integrates to sigma_v^2.
    """
    return dryden_psd(omega, sigma, scale_m, V)


def gust_psd(gust, omega, V: float, angle_deg: float | None = None) -> np.ndarray:
    """PSD of a :class:`gustloads.jobs.ContinuousGust` on ``omega`` (rad/s).

    The gust's axis (``angle_deg``, default the gust's own) picks the form:
    vertical (0 deg) the vertical spectrum with ``scale_m``, lateral (90 deg)
    the lateral one with ``lateral_scale_m`` (default ``scale_m``); between
    them cos^2 Phi_w + sin^2 Phi_v, the spectrum of the velocity component
    along the axis when w and v are uncorrelated (isotropic turbulence).
    A tabulated spectrum is used as given for every axis.
    """
    if gust.spectrum == "tabulated":
        return tabulated_psd(omega, gust.psd_omega, gust.psd_values)
    if gust.spectrum not in ("von-karman", "dryden"):
        raise ValueError(f"unknown spectrum {gust.spectrum!r}; expected one of {SPECTRA}")
    angle = getattr(gust, "angle_deg", 0.0) if angle_deg is None else angle_deg
    c, s = axis_weights(angle)
    vertical, lateral = ((von_karman_psd, von_karman_lateral_psd) if gust.spectrum == "von-karman"
                         else (dryden_psd, dryden_lateral_psd))
    out = 0.0
    if c != 0.0:
        out = c * c * vertical(omega, gust.sigma_mps, gust.scale_m, V)
    if s != 0.0:
        lv = getattr(gust, "lateral_scale_m", None) or gust.scale_m
        out = out + s * s * lateral(omega, gust.sigma_mps, lv, V)
    return out
