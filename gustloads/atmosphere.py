"""The ICAO / ISO 2533 standard atmosphere (ISA), troposphere and lower stratosphere.

Pure functions of the (geopotential) pressure altitude, valid from
``ALT_MIN_M`` = -5000 m to ``ALT_MAX_M`` = 20000 m: a linear temperature lapse
of 0.0065 K/m up to the tropopause at 11000 m, isothermal at 216.65 K above.
Also the unit constants and EAS/TAS conversions used by the decks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Sea-level ISA and gas constants.
T0 = 288.15  # K
P0 = 101325.0  # Pa
RHO0 = 1.225  # kg/m^3
R = 287.05287  # J/(kg K), specific gas constant of dry air
G0 = 9.80665  # m/s^2
GAMMA = 1.4  # ratio of specific heats

LAPSE_RATE = 0.0065  # K/m, troposphere
H_TROPOPAUSE_M = 11000.0
T_TROPOPAUSE = 216.65  # K, = T0 - LAPSE_RATE * H_TROPOPAUSE_M
ALT_MIN_M = -5000.0
ALT_MAX_M = 20000.0

# Unit conversions to SI.
FT = 0.3048  # m per ft
KT = 1852.0 / 3600.0  # m/s per knot
FPS = 0.3048  # m/s per ft/s

_EXPONENT = G0 / (R * LAPSE_RATE)  # barometric exponent, ~5.25588
P_TROPOPAUSE = P0 * (T_TROPOPAUSE / T0) ** _EXPONENT  # ~22632.06 Pa


@dataclass(frozen=True)
class Atmosphere:
    """ISA state at one altitude.

    Attributes
    ----------
    altitude_m : float
        Geopotential pressure altitude, m.
    temperature_K : float
        Static temperature, K.
    pressure_Pa : float
        Static pressure, Pa.
    density_kgm3 : float
        Density, kg/m^3.
    speed_of_sound_mps : float
        Speed of sound, m/s.
    """

    altitude_m: float
    temperature_K: float
    pressure_Pa: float
    density_kgm3: float
    speed_of_sound_mps: float


def isa(altitude_m: float) -> Atmosphere:
    """Return the standard atmosphere at a pressure altitude.

    Parameters
    ----------
    altitude_m : float
        Geopotential pressure altitude, m, in [-5000, 20000].

    Returns
    -------
    Atmosphere

    Raises
    ------
    ValueError
        If the altitude is not a finite number inside the valid range.
    """
    if isinstance(altitude_m, bool):
        raise ValueError(f"altitude must be a number, got {altitude_m!r}")
    try:
        h = float(altitude_m)
    except (TypeError, ValueError):
        raise ValueError(f"altitude must be a number, got {altitude_m!r}") from None
    if not math.isfinite(h) or not ALT_MIN_M <= h <= ALT_MAX_M:
        raise ValueError(
            f"altitude {altitude_m!r} m is outside the standard atmosphere model range "
            f"[{ALT_MIN_M:g}, {ALT_MAX_M:g}] m (troposphere and isothermal lower stratosphere)"
        )
    if h < H_TROPOPAUSE_M:
        t = T0 - LAPSE_RATE * h
        p = P0 * (t / T0) ** _EXPONENT
    else:
        t = T_TROPOPAUSE
        p = P_TROPOPAUSE * math.exp(-G0 * (h - H_TROPOPAUSE_M) / (R * T_TROPOPAUSE))
    rho = p / (R * t)
    a = math.sqrt(GAMMA * R * t)
    return Atmosphere(altitude_m=h, temperature_K=t, pressure_Pa=p, density_kgm3=rho,
                      speed_of_sound_mps=a)


def _density_ratio_sqrt(rho):
    """sqrt(rho / RHO0) for a float (checked) or an array (NaN where rho <= 0)."""
    if np.ndim(rho) == 0:
        r = float(rho)
        if not (math.isfinite(r) and r > 0):
            raise ValueError(f"density must be finite and > 0, got {rho!r}")
        return math.sqrt(r / RHO0)
    r = np.asarray(rho, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.sqrt(np.where(r > 0, r, np.nan) / RHO0)


def tas_from_eas(eas, rho):
    """Return the true airspeed from equivalent airspeed.

    Parameters
    ----------
    eas : float or array_like
        Equivalent airspeed (any unit).
    rho : float or array_like
        Air density, kg/m^3.

    Returns
    -------
    float or ndarray
        ``eas * sqrt(RHO0 / rho)``, in the unit of `eas`.
    """
    return eas / _density_ratio_sqrt(rho)


def eas_from_tas(tas, rho):
    """Equivalent airspeed from true airspeed.

    Parameters
    ----------
    tas : float or array_like
        True airspeed (any unit).
    rho : float or array_like
        Air density, kg/m^3.

    Returns
    -------
    float or ndarray
        ``tas * sqrt(rho / RHO0)``, in the unit of `tas`.
    """
    return tas * _density_ratio_sqrt(rho)
