"""CS-25.341 gust definitions (EASA CS-25, Amendment 27; the same as FAR 25.341).

All inputs and outputs are SI unless the name says otherwise; the
regulation's own numbers (ft, ft/s) are converted with the exact
0.3048 m/ft.

(a) Discrete gusts: U_ds = U_ref F_g (H/350 ft)^(1/6), for gust gradients
H from 30 to 350 ft; U_ref (EAS) is 56 ft/s at sea level, falling linearly
to 44 ft/s at 15 000 ft and to 20.86 ft/s at 60 000 ft (at V_C), and is
halved at V_D. The flight profile alleviation factor F_g rises linearly
from its sea-level value F_g0 = (F_gz + F_gm)/2 to 1 at the maximum
operating altitude Z_mo, with F_gz = 1 - Z_mo/250 000 ft and
F_gm = sqrt(R2 tan(pi R1 / 4)), R1 = MLW/MTOW, R2 = MZFW/MTOW.

(b) Continuous turbulence: U_sigma (TAS) = 90 ft/s at sea level, falling
linearly to 79 ft/s at 24 000 ft and constant above (at V_C), times F_g,
halved at V_D; the limit load is P_1g +- U_sigma A-bar.
"""

from __future__ import annotations

import functools
import math

import numpy as np

FT = 0.3048
H_MIN_FT = 30.0
H_MAX_FT = 350.0

# (altitude ft, U_ref ft/s EAS) breakpoints of CS-25.341(a)(5)(i)
U_REF_TABLE_FT = ((0.0, 56.0), (15000.0, 44.0), (60000.0, 20.86))
# (altitude ft, U_sigma ft/s TAS) breakpoints of CS-25.341(b)(3)
U_SIGMA_TABLE_FT = ((0.0, 90.0), (24000.0, 79.0), (60000.0, 79.0))
SPEEDS = ("vc", "vd")


def _interp_ft(table, altitude_m: float) -> float:
    h_ft = altitude_m / FT
    hs, us = zip(*table)
    if h_ft < hs[0] - 1e-9 or h_ft > hs[-1] + 1e-9:
        raise ValueError(f"altitude {altitude_m:.0f} m is outside the CS-25 gust tables "
                         f"(0 to {hs[-1] * FT:.0f} m)")
    return float(np.interp(h_ft, hs, us)) * FT


@functools.lru_cache(maxsize=1024)  # a sweep asks it once per gust of each flight point
def u_ref_eas(altitude_m: float, speed: str = "vc") -> float:
    """Return the reference gust velocity U_ref, m/s EAS, at an altitude (halved at V_D)."""
    if speed not in SPEEDS:
        raise ValueError(f"speed must be one of {SPEEDS}, got {speed!r}")
    u = _interp_ft(U_REF_TABLE_FT, altitude_m)
    return 0.5 * u if speed == "vd" else u


@functools.lru_cache(maxsize=1024)
def u_sigma_tas(altitude_m: float, speed: str = "vc") -> float:
    """Continuous-turbulence reference rms U_sigma, m/s TAS, before F_g (halved at V_D)."""
    if speed not in SPEEDS:
        raise ValueError(f"speed must be one of {SPEEDS}, got {speed!r}")
    u = _interp_ft(U_SIGMA_TABLE_FT, altitude_m)
    return 0.5 * u if speed == "vd" else u


def fg_sea_level(mlw: float, mtow: float, mzfw: float, zmo_m: float) -> float:
    """Sea-level flight profile alleviation factor F_g0 = (F_gz + F_gm)/2.

    Parameters
    ----------
    mlw, mtow, mzfw : float
        Maximum landing, take-off and zero-fuel masses (any one unit).
    zmo_m : float
        Maximum operating altitude Z_mo, m.
    """
    if not (mtow > 0 and 0 < mlw <= mtow and 0 < mzfw <= mtow):
        raise ValueError("masses must satisfy 0 < MLW <= MTOW and 0 < MZFW <= MTOW")
    r1, r2 = mlw / mtow, mzfw / mtow
    fgz = 1.0 - (zmo_m / FT) / 250000.0
    fgm = math.sqrt(r2 * math.tan(math.pi * r1 / 4.0))
    return 0.5 * (fgz + fgm)


def fg_at(altitude_m: float, fg0: float, zmo_m: float) -> float:
    """F_g at an altitude: linear from fg0 at sea level to 1 at Z_mo, 1 above."""
    if zmo_m <= 0:
        return 1.0
    t = min(max(altitude_m / zmo_m, 0.0), 1.0)
    return fg0 + (1.0 - fg0) * t


def gradients_m(n: int) -> np.ndarray:
    """N gust gradients H, m, evenly spaced from 30 to 350 ft (both included)."""
    if n < 2:
        raise ValueError("at least 2 gradients are needed to span 30 to 350 ft")
    return np.linspace(H_MIN_FT, H_MAX_FT, n) * FT


def u_ds_eas(gradient_m: float, altitude_m: float, fg: float, speed: str = "vc") -> float:
    """Design gust velocity U_ds = U_ref F_g (H/350 ft)^(1/6), m/s EAS."""
    return u_ref_eas(altitude_m, speed) * fg * (gradient_m / (H_MAX_FT * FT)) ** (1.0 / 6.0)
