"""Gust axes: vertical, lateral and any angle between them, from two FRFs.

A gust at angle theta in the y-z plane has its velocity along
(0, sin theta, cos theta): theta = 0 is the vertical gust (+z), theta = 90 deg
the lateral gust (+y). The normalwash of box j is n_j . v = w (cos theta n_z,j
+ sin theta n_y,j), and the system is linear, so

    H(theta) = cos theta H_vertical + sin theta H_lateral

for every output. The solver computes the FRF of each axis once per flight
condition (:func:`directional_responses`) and :func:`along` forms any angle
without another solve.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from gustloads.model import AXES


def axis_weights(angle_deg: float) -> tuple[float, float]:
    """(cos, sin) of a gust angle, exact (0 or +-1) at multiples of 90 degrees.

    Parameters
    ----------
    angle_deg : float
        Gust angle, degrees (0 vertical, 90 lateral).

    Returns
    -------
    (float, float)
        Weights of the vertical and lateral responses.
    """
    a = float(angle_deg)
    if not math.isfinite(a):
        raise ValueError(f"gust angle must be finite, got {angle_deg}")
    r = a % 360.0
    exact = {0.0: (1.0, 0.0), 90.0: (0.0, 1.0), 180.0: (-1.0, 0.0), 270.0: (0.0, -1.0)}
    if r in exact:
        return exact[r]
    t = math.radians(a)
    return math.cos(t), math.sin(t)


def axes_needed(angles_deg) -> tuple[str, ...]:
    """The axes whose FRF an angle list needs (vertical first)."""
    w = [axis_weights(a) for a in angles_deg]
    out = []
    if any(c != 0.0 for c, _ in w):
        out.append("vertical")
    if any(s != 0.0 for _, s in w):
        out.append("lateral")
    return tuple(out)


def along(frfs: dict, angle_deg: float):
    """The frequency response of a gust at ``angle_deg`` from the per-axis responses.

    Parameters
    ----------
    frfs : dict
        ``{"vertical": FrequencyResponse, "lateral": FrequencyResponse}`` on the
        same grid and reference point (an axis whose weight is zero may be absent).
    angle_deg : float

    Returns
    -------
    FrequencyResponse
        H and xi combined (cos, sin), the gust-velocity column 1 (the velocity
        along the gust axis), drift of any contributing axis, the warnings of
        both. At 0 and 90 degrees the axis's own response, unchanged.
    """
    c, s = axis_weights(angle_deg)
    parts = [(w, frfs[ax]) for w, ax in zip((c, s), AXES) if w != 0.0]
    if len(parts) == 1 and parts[0][0] == 1.0:
        return parts[0][1]
    (w0, f0) = parts[0]
    H = w0 * f0.H
    xi = w0 * f0.xi
    drift = f0.drift.copy()
    warnings = list(f0.warnings)
    for w, f in parts[1:]:
        if f.omega.shape != f0.omega.shape or np.any(f.omega != f0.omega) or f.x0 != f0.x0:
            raise ValueError("the axes' responses must share the frequency grid and x0")
        H = H + w * f.H
        xi = xi + w * f.xi
        drift |= f.drift
        warnings += [m for m in f.warnings if m not in warnings]
    H[:, -1] = 1.0  # the gust velocity along its own axis
    return replace(f0, H=H, xi=xi, drift=drift, warnings=tuple(warnings),
                   n_extrapolated=max(f.n_extrapolated for _, f in parts),
                   max_condition=max(f.max_condition for _, f in parts))


def axis_label(angle_deg: float) -> str:
    """``vertical``, ``lateral`` or ``angle<deg>`` (for case ids and tables)."""
    a = float(angle_deg)
    if a == 0.0:
        return "vertical"
    if a == 90.0:
        return "lateral"
    return f"angle{a:g}"
