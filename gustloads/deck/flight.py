"""Flight conditions: explicit TAS and density, or altitude and a speed through the ISA."""

from __future__ import annotations

import math

from gustloads import atmosphere
from gustloads.deck.context import _Ctx, _join, _Product
from gustloads.deck.schema import (
    _ALTITUDES,
    _EXPLICIT_SPEEDS,
    _FLIGHT_COMBINATIONS,
    _ISA_SPEEDS,
    _TO_SI,
    FLIGHT_KEYS,
    MAX_DYNAMIC_PRESSURE_PA,
)
from gustloads.jobs import FlightCondition


def _flight_value(ctx: _Ctx, key: str, raw, p: str, explicit: bool):
    if key.startswith("altitude"):
        h = ctx.number(raw, p) * _TO_SI[key]
        try:
            return atmosphere.isa(h)
        except ValueError as exc:
            raise ctx.error(str(exc), p) from None
    if key in ("mach", "aero_mach"):
        # mach that sets the speed must be > 0; a stored or explicit Mach may be 0.
        return ctx.number(raw, p, positive=not explicit and key == "mach", nonneg=True)
    return ctx.number(raw, p, positive=True) * _TO_SI[key]


_SINGLE_KEYS = ("mach_tolerance", "aero_mach_tolerance")
"""Flight keys of one number for the whole sweep (not a product dimension, not zipped)."""


def _states_aero_mach(flight: dict) -> bool:
    """Whether ``flight`` or one of its zip groups sets ``aero_mach``."""
    zips = flight.get("zip")
    groups = zips if isinstance(zips, list) else [zips] if isinstance(zips, dict) else []
    return "aero_mach" in flight or any(isinstance(g, dict) and "aero_mach" in g
                                        for g in groups)


def _flight(ctx: _Ctx, flight: dict) -> _Product:
    """Flight conditions: each key's list is a product dimension; ``zip`` groups are zipped."""
    path = "flight"
    ctx.check_keys(flight, path, FLIGHT_KEYS, "in 'flight'")
    for key in _SINGLE_KEYS:
        if key in flight:
            value = flight[key]
            if isinstance(value, list):
                raise ctx.error("expected a single number, got a list", _join(path, key))
            ctx.number(value, _join(path, key), nonneg=True)
    if "aero_mach_tolerance" in flight and not _states_aero_mach(flight):
        raise ctx.error("aero_mach_tolerance accepts a flight Mach away from aero_mach, but the "
                        "flight section sets no aero_mach", _join(path, "aero_mach_tolerance"))
    groups = []
    if "zip" in flight:
        zpath = _join(path, "zip")
        zips = flight["zip"]
        if isinstance(zips, dict):
            zips = [zips]
            gpaths = [zpath]
        elif isinstance(zips, list) and zips:
            gpaths = [f"{zpath}[{i}]" for i in range(len(zips))]
        else:
            raise ctx.error("expected a mapping (or a list of mappings) of flight keys whose "
                            "lists are zipped", zpath)
        for g, gp in zip(zips, gpaths):
            g = ctx.mapping(g, gp, "flight keys whose lists are zipped")
            allowed = [k for k in FLIGHT_KEYS if k != "zip" and k not in _SINGLE_KEYS]
            ctx.check_keys(g, gp, allowed, "in a zip group")
            for k in g:
                if k in flight:
                    raise ctx.error(f"'{k}' is given both in the zip group and in 'flight'",
                                    _join(gp, k))
            groups.append((g, gp))
    merged = {k: v for k, v in flight.items() if k != "zip" and k not in _SINGLE_KEYS}
    for g, _ in groups:
        for k in g:
            if k in merged:
                raise ctx.error(f"'{k}' appears in two zip groups", _join(path, "zip"))
            merged[k] = g[k]

    given = {k for k in merged if k != "aero_mach"}
    explicit = "density_kgm3" in given
    if explicit:
        speeds = [k for k in _EXPLICIT_SPEEDS if k in given]
        ok = len(speeds) == 1 and given == {"density_kgm3", "mach", *speeds}
    else:
        alts = [k for k in _ALTITUDES if k in given]
        speeds = [k for k in _ISA_SPEEDS if k in given]
        ok = len(alts) == 1 and len(speeds) == 1 and given == {*alts, *speeds}
    if not ok:
        got = ", ".join(k for k in merged) or "none"
        raise ctx.error(f"invalid combination of flight keys ({got}): {_FLIGHT_COMBINATIONS}",
                        path)

    dims = []  # each dimension: [({key: value}, element path), ...]
    for key in flight:
        if key == "zip" or key in _SINGLE_KEYS:
            continue
        dims.append([({key: _flight_value(ctx, key, raw, p, explicit)}, p)
                     for raw, p in ctx.values(flight, path, key)])
    for g, gp in groups:
        cols = {k: ctx.values(g, gp, k) for k in g}
        lengths = {k: len(v) for k, v in cols.items()}
        if len(set(lengths.values())) > 1:
            detail = ", ".join(f"{k}: {n}" for k, n in lengths.items())
            raise ctx.error(f"zipped lists must have equal lengths ({detail})", gp)
        n = next(iter(lengths.values()))
        dims.append([({k: _flight_value(ctx, k, cols[k][i][0], cols[k][i][1], explicit)
                       for k in g}, f"{gp}[{i}]") for i in range(n)])

    def build(*parts):
        v = {}
        for part in parts:
            v.update(part)
        if explicit:
            rho = v["density_kgm3"]
            tas = v[speeds[0]]
            mach = v["mach"]
            altitude = math.nan
        else:
            atm = v[alts[0]]
            rho = atm.density_kgm3
            a = atm.speed_of_sound_mps
            speed = speeds[0]
            if speed == "mach":
                tas = v["mach"] * a
            elif speed.startswith("eas"):
                tas = atmosphere.tas_from_eas(v[speed], rho)
            else:
                tas = v[speed]
            mach = tas / a
            altitude = atm.altitude_m
        q = 0.5 * rho * tas * tas  # float products overflow to inf, never raise
        if not (math.isfinite(q) and math.isfinite(tas) and q <= MAX_DYNAMIC_PRESSURE_PA):
            raise ctx.error(f"dynamic pressure rho V^2/2 = {q:.3g} Pa (V = {tas:.3g} m/s) is "
                            f"beyond the limit of {MAX_DYNAMIC_PRESSURE_PA:.0e} Pa", path)
        # the flight Mach names the case; aero_mach only picks the aerodynamic tables
        fc = FlightCondition(mach=mach, tas_mps=tas, density_kgm3=rho, altitude_m=altitude,
                             aero_mach=v.get("aero_mach"))
        where = f"rho{rho:.4f}" if explicit else f"h{altitude + 0.0:.0f}"
        aero = "" if fc.aero_mach is None else f"-A{fc.aero_mach:.3f}"
        return fc, f"M{mach:.3f}{aero}-V{tas:.1f}-{where}"

    return _Product(path, dims, build)
