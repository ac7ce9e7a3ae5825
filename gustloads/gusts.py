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
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(u < 0.5, np.sinc(u) / (1 - u * u), np.sinc(1 - u) / (u * (1 + u)))
    return (0.5 * np.asarray(amplitude_mps, float) * tau) * np.exp(-0.5j * w * tau) * g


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


def gust_psd(gust, omega, V: float) -> np.ndarray:
    """PSD of a :class:`gustloads.jobs.ContinuousGust` on ``omega`` (rad/s)."""
    if gust.spectrum == "von-karman":
        return von_karman_psd(omega, gust.sigma_mps, gust.scale_m, V)
    if gust.spectrum == "dryden":
        return dryden_psd(omega, gust.sigma_mps, gust.scale_m, V)
    if gust.spectrum == "tabulated":
        return tabulated_psd(omega, gust.psd_omega, gust.psd_values)
    raise ValueError(f"unknown spectrum {gust.spectrum!r}; expected one of {SPECTRA}")
