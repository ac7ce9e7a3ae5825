"""Independent time-domain reference: the typical section free in plunge in a 1-cos gust.

Pitch is held (alpha = 0); h is the elastic-axis displacement, positive up.
Unsteady aerodynamics by indicial functions (s = V t / b semichords):

* Wagner (motion), R.T. Jones' approximation
  phi(s) = 1 - 0.165 exp(-0.0455 s) - 0.335 exp(-0.3 s);
* Kuessner (gust penetration, front at the leading edge at s = 0)
  psi(s) = 1 - 0.5 exp(-0.13 s) - 0.5 exp(-s);

Wagner's fit is R.T. Jones', NACA Report 681 (1940); both fits are the
ones given in Bisplinghoff, Ashley & Halfman, "Aeroelasticity" (1955), ch. 5.
The lift (N/m, up) is

    L = -pi rho b^2 h'' + 2 pi rho V b [ int w' phi ds ] + 2 pi rho V b [ int w_G' psi ds ]

with w = -h' (upwash seen by the plate) and w_G the gust velocity at the
leading edge. Each Duhamel integral becomes lag states
x_i' = (V/b)(w - b_i x_i), so int w' phi = w (1 - sum A_i) + sum A_i b_i x_i
(w(0) = 0). The ODE is integrated with scipy.integrate.solve_ivp (DOP853,
rtol 1e-10), split at the end of the gust where w_G has a kink.

This module is a helper for tests, not a test file; it uses the library
only for the parameters (mass, frequency, damping ratio, semichord).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

WAGNER = ((0.165, 0.0455), (0.335, 0.3))
"""(A_i, b_i) of Jones' Wagner approximation."""
KUSSNER = ((0.5, 0.13), (0.5, 1.0))
"""(A_i, b_i) of the exponential Kuessner approximation."""


def one_minus_cosine(t, V: float, H: float, U: float) -> np.ndarray:
    """Gust velocity at the leading edge, m/s: (U/2)(1 - cos(pi V t / H)) on [0, 2H/V]."""
    t = np.asarray(t, dtype=float)
    w = 0.5 * U * (1 - np.cos(2 * np.pi * V * t / (2 * H)))
    return np.where((t >= 0) & (t <= 2 * H / V), w, 0.0)


def plunge_gust_td(params, V: float, rho: float, H: float, U: float, t, *,
                   wagner=WAGNER, kussner=KUSSNER) -> dict:
    """Plunge response and lift of the pitch-held typical section to a 1-cos gust.

    Parameters
    ----------
    params : TypicalSectionParams
        Uses ``b``, ``m`` (kg/m), ``f_h_hz`` (0 allowed: free plunge), ``zeta_h``
        (damping 2 zeta_h m w_h, as in the built-in model).
    V : float
        Airspeed, m/s.
    rho : float
        Density, kg/m^3.
    H : float
        Gust gradient (half length), m.
    U : float
        Peak gust velocity, m/s (up).
    t : array_like, shape (nt,)
        Increasing output times, s, t[0] >= 0; the gust front reaches the
        leading edge at t = 0 with the airfoil at rest.
    wagner, kussner : sequence of (A_i, b_i)
        Exponential approximations 1 - sum A_i exp(-b_i s); Jones' by default.

    Returns
    -------
    dict
        ``t`` (nt,) s; ``h`` (nt,) m up; ``h_acc`` (nt,) m/s^2 up;
        ``lift`` (nt,) N/m up (aerodynamic, incl. apparent mass).

    Notes
    -----
    Jones' exponentials differ from the exact Wagner/Kuessner functions by a
    few per cent (psi(20) = 0.963 against 0.931 exact: their tails are
    exponential, the exact ones algebraic), so against the exact
    frequency-domain solution expect peak lift within ~1-3 % and histories
    within ~5 % of the peak for gusts of H >= 10 b; shorter gusts are worse.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t[0] < 0 or np.any(np.diff(t) <= 0):
        raise ValueError("t must be increasing and start at t >= 0")
    b, m = params.b, params.m
    wh = 2 * math.pi * params.f_h_hz
    K, c = m * wh**2, 2 * params.zeta_h * m * wh
    ma = math.pi * rho * b * b
    cl = 2 * math.pi * rho * V * b
    rate = V / b
    Aw, bw = (np.array([x[i] for x in wagner], dtype=float) for i in (0, 1))
    Ak, bk = (np.array([x[i] for x in kussner], dtype=float) for i in (0, 1))
    nw = Aw.size

    def accel_and_lift(tt, y):
        hd, xw, xk = y[1], y[2:2 + nw], y[2 + nw:]
        w = -hd  # upwash seen by the plunging plate
        Lc = cl * ((1 - Aw.sum()) * w + np.dot(Aw * bw, xw))
        Lg = cl * ((1 - Ak.sum()) * one_minus_cosine(tt, V, H, U) + np.dot(Ak * bk, xk))
        hdd = (-c * hd - K * y[0] + Lc + Lg) / (m + ma)
        return hdd, -ma * hdd + Lc + Lg

    def rhs(tt, y):
        hd, xw, xk = y[1], y[2:2 + nw], y[2 + nw:]
        hdd, _ = accel_and_lift(tt, y)
        wg = one_minus_cosine(tt, V, H, U)
        return np.r_[hd, hdd, rate * (-hd - bw * xw), rate * (wg - bk * xk)]

    t_gust = 2 * H / V
    # The bound only keeps the integrator from stepping over a feature (the fastest lag
    # b/V, the gust, an oscillation period); DOP853 at rtol 1e-10 controls the error. A
    # 10x tighter bound moves the peaks by < 1e-10 of their size and costs 10x the time.
    steps = [b / V / 2, t_gust / 40]
    if wh > 0:
        steps.append(2 * math.pi / wh / 20)
    max_step = min(steps)
    atol = 1e-14 * max(abs(U), 1e-300) * (b / V)
    y0 = np.zeros(2 + nw + Ak.size)
    Y = np.zeros((y0.size, t.size))
    t_end = max(t[-1], t_gust)
    for t0, t1 in ((0.0, t_gust), (t_gust, t_end)):
        if t1 <= t0:
            continue
        sel = (t > t0) & (t <= t1)  # the state at t = 0 is zero
        te = t[sel] if sel.any() and t[sel][-1] == t1 else np.r_[t[sel], t1]
        sol = solve_ivp(rhs, (t0, t1), y0, method="DOP853", t_eval=te, rtol=1e-10,
                        atol=atol, max_step=max_step)
        if not sol.success:  # pragma: no cover - integrator failure
            raise RuntimeError(sol.message)
        Y[:, sel] = sol.y[:, :sel.sum()]
        y0 = sol.y[:, -1]
    acc = np.empty(t.size)
    lift = np.empty(t.size)
    for i, tt in enumerate(t):
        acc[i], lift[i] = accel_and_lift(tt, Y[:, i])
    return {"t": t, "h": Y[0].copy(), "h_acc": acc, "lift": lift}
