"""Response statistics: transient peaks and continuous-turbulence integrals.

Integration rules for sigma^2 = int_0^inf |H(w)|^2 Phi(w) dw (one-sided,
per rad/s) on the case's frequency grid:

``trapezoid``
    Trapezoid in w of |H|^2 Phi for sigma^2 and of w^2 |H|^2 Phi for the
    N0 numerator.
``nastran``
    As MSC Nastran's RANDOM output: sigma^2 is the trapezoid of the
    response PSD over the output frequencies, and the N0 numerator is the
    exact integral of f^2 times the piecewise-linear response PSD.

Both give N0 = (1/2 pi) sqrt(int w^2 |H|^2 Phi dw / int |H|^2 Phi dw), Hz.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PSD_RULES = ("trapezoid", "nastran")


@dataclass(frozen=True)
class Peaks:
    """Extremes of sampled time histories.

    Attributes
    ----------
    peak_max, peak_min : ndarray, shape (ny,)
    t_peak_max, t_peak_min : ndarray, shape (ny,), s
    """

    peak_max: np.ndarray
    peak_min: np.ndarray
    t_peak_max: np.ndarray
    t_peak_min: np.ndarray


def _refine(y, i, t, dt):
    """Parabolic refinement of an extreme at sample i (interior only)."""
    n = y.shape[0]
    cols = np.arange(y.shape[1])
    ok = (i > 0) & (i < n - 1)
    im = np.clip(i - 1, 0, n - 1)
    ip = np.clip(i + 1, 0, n - 1)
    y0, y1, y2 = y[im, cols], y[i, cols], y[ip, cols]
    den = y0 - 2 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(ok & (den != 0), 0.5 * (y0 - y2) / den, 0.0)
    d = np.clip(d, -0.5, 0.5)
    val = y1 - 0.25 * (y0 - y2) * d
    return val, t[i] + d * dt


def peaks(t, y) -> Peaks:
    """Maximum and minimum of each column, refined by a parabola through 3 samples.

    Parameters
    ----------
    t : ndarray, shape (nt,), uniformly spaced, s
    y : ndarray, shape (nt, ny)

    Returns
    -------
    Peaks
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    dt = t[1] - t[0]
    imax = np.argmax(y, axis=0)
    imin = np.argmin(y, axis=0)
    vmax, tmax = _refine(y, imax, t, dt)
    vmin, tmin = _refine(-y, imin, t, dt)
    return Peaks(peak_max=vmax, peak_min=-vmin, t_peak_max=tmax, t_peak_min=tmin)


@dataclass(frozen=True)
class Turbulence:
    """Continuous-gust statistics per output.

    Attributes
    ----------
    rms : ndarray, shape (ny,)
        Output units.
    a_bar : ndarray, shape (ny,)
        rms per unit gust rms velocity, output units per m/s.
    n0 : ndarray, shape (ny,)
        Characteristic frequency (positive zero crossings per second), Hz.
    sigma_w : float
        rms of the input gust velocity on the grid, m/s.
    covariance : ndarray, shape (ny, ny), or None
        Output covariance, products of output units (diag = rms^2).
    """

    rms: np.ndarray
    a_bar: np.ndarray
    n0: np.ndarray
    sigma_w: float
    covariance: np.ndarray | None = None


def _trapz(y, x):
    return np.trapezoid(y, x, axis=0)


def _exact_f2_linear(f, s):
    """Int f^2 s(f) df with s piecewise linear between samples; s shape (nf, ny)."""
    f1, f2 = f[:-1, None], f[1:, None]
    s1, s2 = s[:-1], s[1:]
    h = f2 - f1
    # integral over [f1,f2] of f^2 (s1 + (s2-s1)(f-f1)/h)
    i_f2 = (f2**3 - f1**3) / 3.0
    i_f3 = (f2**4 - f1**4) / 4.0 - f1 * i_f2
    return np.sum(s1 * i_f2 + (s2 - s1) / h * i_f3, axis=0)


def turbulence_stats(omega, H, psd, sigma_w: float | None = None,
                     rule: str = "trapezoid") -> Turbulence:
    """rms, A-bar and N0 of outputs with frequency response H under gust PSD.

    Parameters
    ----------
    omega : ndarray, shape (nf,)
        Integration grid, rad/s, increasing, >= 0.
    H : ndarray, shape (nf, ny), complex
        Output per unit gust velocity (output units per m/s).
    psd : ndarray, shape (nf,)
        One-sided gust PSD on the grid, (m/s)^2 per rad/s.
    sigma_w : float, optional
        Gust rms for A-bar; default: computed from the PSD on the same grid
        and rule, so that A-bar is consistent with rms.
    rule : {"trapezoid", "nastran"}

    Returns
    -------
    Turbulence
    """
    w = np.asarray(omega, float)
    H = np.asarray(H)
    if H.ndim == 1:
        H = H[:, None]
    phi = np.asarray(psd, float)
    resp = (np.abs(H) ** 2) * phi[:, None]
    if rule == "trapezoid":
        m0 = _trapz(resp, w)
        m2 = _trapz(resp * (w**2)[:, None], w)
        s_in = _trapz(phi, w)
    elif rule == "nastran":
        f = w / (2 * np.pi)
        # per-Hz PSDs: Phi_f = 2 pi Phi_w
        m0 = _trapz(resp * 2 * np.pi, f)
        m2 = _exact_f2_linear(f, resp * 2 * np.pi) * (2 * np.pi) ** 2
        s_in = _trapz(phi * 2 * np.pi, f)
    else:
        raise ValueError(f"psd_rule must be one of {PSD_RULES}, got {rule!r}")
    rms = np.sqrt(m0)
    sig = np.sqrt(s_in) if sigma_w is None else float(sigma_w)
    with np.errstate(divide="ignore", invalid="ignore"):
        n0 = np.where(m0 > 0, np.sqrt(m2 / m0) / (2 * np.pi), np.nan)
    return Turbulence(rms=rms, a_bar=rms / sig if sig > 0 else np.full_like(rms, np.nan),
                      n0=n0, sigma_w=sig)


def output_covariance(omega, H, psd) -> np.ndarray:
    """Covariance of outputs under a gust PSD, trapezoidal rule in omega.

    cov_ij = int_0^inf Re(H_i(w) conj(H_j(w))) Phi(w) dw, so that cov_ii is
    the square of the output rms.

    Parameters
    ----------
    omega : ndarray, shape (nf,)
        rad/s, increasing.
    H : ndarray, shape (nf, m), complex
        Outputs per unit gust velocity (output units per m/s).
    psd : ndarray, shape (nf,)
        One-sided gust PSD, (m/s)^2 per rad/s.

    Returns
    -------
    ndarray, shape (m, m)
        Symmetric, in products of output units.
    """
    H = np.asarray(H)
    prod = np.real(H[:, :, None] * np.conj(H[:, None, :])) * np.asarray(psd, float)[:, None, None]
    return np.trapezoid(prod, np.asarray(omega, float), axis=0)
