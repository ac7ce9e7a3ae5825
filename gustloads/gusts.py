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

import numpy as np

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


def _box_transform(nu, tau):
    """int_0^tau exp(-i nu t) dt, exact at nu = 0."""
    return tau * np.exp(-0.5j * nu * tau) * np.sinc(nu * tau / (2 * np.pi))


def one_minus_cosine_transform(omega, gradient_m: float, amplitude_mps: float,
                               V: float) -> np.ndarray:
    """Exact Fourier transform of :func:`one_minus_cosine`.

    Parameters
    ----------
    omega : array_like, shape (nf,)
        rad/s.

    Returns
    -------
    ndarray, shape (nf,), complex, (m/s) s
    """
    w = np.asarray(omega, float)
    tau = 2 * gradient_m / V
    Om = 2 * np.pi / tau
    return 0.5 * amplitude_mps * (_box_transform(w, tau) - 0.5 * _box_transform(w - Om, tau)
                                  - 0.5 * _box_transform(w + Om, tau))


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
    from gustloads.directions import axis_weights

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
