"""Gusts: discrete 1-cos and continuous turbulence, CS-25.341 amplitudes, PSD files."""

from __future__ import annotations

import csv
import hashlib
import io
import math
from dataclasses import dataclass

from gustloads import atmosphere, cs25
from gustloads.deck.context import _Ctx, _describe, _increasing, _join, _Product
from gustloads.deck.schema import (
    _TO_SI,
    AXES,
    AXIS_KEYS,
    CONTINUOUS_KEYS,
    CS25_KEYS,
    DIRECTIONS,
    DISCRETE_KEYS,
    GUST_KINDS,
    MAX_GRADIENT_M,
    PROFILES,
    PSD_KEYS,
    PSD_UNITS,
    SPECTRA,
    SPECTRUM_TAG,
)
from gustloads.deck.yamlio import _read_limited
from gustloads.directions import axis_label
from gustloads.errors import DeckError
from gustloads.jobs import ContinuousGust, DiscreteGust, FlightCondition


def _gust(ctx: _Ctx, item, path: str) -> _Product:
    item = ctx.mapping(item, path, "a gust with a 'kind'")
    ctx.require(item, path, "kind", "discrete or continuous")
    kind = ctx.choice(item, path, "kind", GUST_KINDS, None)
    if kind == "discrete":
        return _discrete(ctx, item, path)
    return _continuous(ctx, item, path)


def _scaled(ctx, item, path, key, default=None, **checks):
    """[(SI value, element path), ...] for a scalar-or-list quantity key."""
    if key is None:
        return [(default, path)]
    return [(ctx.number(raw, p, **checks) * _TO_SI[key], p)
            for raw, p in ctx.values(item, path, key)]


def _axes(ctx: _Ctx, item: dict, path: str) -> list[tuple[float, str]]:
    """[(angle in degrees, element path), ...] of a gust's ``axis`` key (default vertical).

    ``axis: vertical | lateral | {angle_deg: theta}`` or a list of these;
    ``angle_deg`` may itself be a list. 0 is vertical (+z), 90 lateral (+y).
    """
    if "axis" not in item:
        return [(0.0, path)]
    apath = _join(path, "axis")
    raw = item["axis"]
    entries = [(v, f"{apath}[{i}]") for i, v in enumerate(raw)] if isinstance(raw, list) \
        else [(raw, apath)]
    if not entries:
        raise ctx.error("expected at least one gust axis", apath)
    out = []
    for v, p in entries:
        if isinstance(v, str):
            if v not in AXES:
                raise ctx.error(f"expected vertical, lateral or {{angle_deg: ...}}, got "
                                f"{_describe(v)}", p)
            out.append((0.0 if v == "vertical" else 90.0, p))
        elif isinstance(v, dict):
            ctx.check_keys(v, p, AXIS_KEYS, "in a gust axis")
            ctx.require(v, p, "angle_deg", "degrees from vertical (+z) towards lateral (+y)")
            angles = v["angle_deg"] if isinstance(v["angle_deg"], list) else [v["angle_deg"]]
            ap = _join(p, "angle_deg")
            for j, a in enumerate(angles):
                ep = f"{ap}[{j}]" if isinstance(v["angle_deg"], list) else ap
                a = ctx.number(a, ep)
                if not -360.0 <= a <= 360.0:
                    raise ctx.error(f"expected an angle within -360 ... 360 degrees, got {a:g}",
                                    ep)
                out.append((a, ep))
        else:
            raise ctx.error(f"expected vertical, lateral or {{angle_deg: ...}}, got "
                            f"{_describe(v)}", p)
    seen = set()
    for a, p in out:
        if a in seen:
            raise ctx.error(f"gust axis {a:g} deg given twice", p)
        seen.add(a)
    return out


def _axis_id(angle: float) -> str:
    """Case-id suffix of a gust axis: none for vertical (the ids of older decks)."""
    return "" if angle == 0.0 else f"-{'lat' if angle == 90.0 else axis_label(angle)}"


@dataclass(frozen=True)
class _Cs25Discrete:
    """A CS-25.341(a) gust whose amplitude depends on the flight condition."""

    gradient_m: float
    sign: float
    speed: str | None
    profile: str
    x0_m: float | None
    path: str
    angle_deg: float = 0.0


@dataclass(frozen=True)
class _Cs25Continuous:
    """CS-25.341(b) turbulence whose U_sigma depends on the flight condition."""

    spectrum: str
    scale_m: float
    speed: str | None
    x0_m: float | None
    path: str
    angle_deg: float = 0.0
    lateral_scale_m: float | None = None


def _discrete(ctx: _Ctx, item: dict, path: str) -> _Product:
    ctx.check_keys(item, path, DISCRETE_KEYS, "for a discrete gust")
    profile = ctx.choice(item, path, "profile", PROFILES, "one-minus-cosine")
    gkey = ctx.one_of(item, path, ("gradient_m", "gradient_ft"), required=True)
    akey = ctx.one_of(item, path, ("amplitude_mps", "amplitude_fps", "amplitude"), required=True)
    direction = ctx.choice(item, path, "direction", DIRECTIONS, "up")
    speed = ctx.choice(item, path, "speed", cs25.SPEEDS, None)
    if item.get(gkey) == "cs25":
        n = ctx.integer(item.get("n_gradients", 10), _join(path, "n_gradients"), minimum=2)
        gradients = [(float(h), _join(path, gkey)) for h in cs25.gradients_m(n)]
    else:
        if "n_gradients" in item:
            raise ctx.error("n_gradients goes with gradient_m: cs25 (or gradient_ft: cs25)",
                            _join(path, "n_gradients"))
        gradients = _scaled(ctx, item, path, gkey, positive=True)
        for h, hp in gradients:
            if h > MAX_GRADIENT_M:
                raise ctx.error(f"gradient {h:g} m is beyond the limit of {MAX_GRADIENT_M:g} m "
                                f"(CS-25 asks 9 to 107 m)", hp)
    if akey == "amplitude":
        if item["amplitude"] != "cs25":
            raise ctx.error(f"expected 'cs25' (or use amplitude_mps / amplitude_fps), got "
                            f"{_describe(item['amplitude'])}", _join(path, "amplitude"))
        amplitudes = [(None, _join(path, "amplitude"))]
    else:
        if speed is not None:
            raise ctx.error("speed (vc/vd) goes with amplitude: cs25", _join(path, "speed"))
        amplitudes = _scaled(ctx, item, path, akey, nonzero=True)
    signs = {"up": [(1.0, path)], "down": [(-1.0, path)],
             "both": [(1.0, path), (-1.0, _join(path, "direction"))]}[direction]
    x0 = ctx.optional_number(item, path, "x0_m", None)
    axes = _axes(ctx, item, path)

    def build(h, u, sign, angle):
        if u is None:
            d = "up" if sign > 0 else "down"
            return (_Cs25Discrete(h, sign, speed, profile, x0, path, angle),
                    f"dH{h:.1f}-cs25-{d}{_axis_id(angle)}")
        u = sign * u
        gust = DiscreteGust(gradient_m=h, amplitude_mps=u, profile=profile, x0_m=x0,
                            angle_deg=angle)
        return gust, f"dH{h:.1f}-U{u:+.2f}{_axis_id(angle)}"

    return _Product(path, [gradients, amplitudes, signs, axes], build)


def _continuous(ctx: _Ctx, item: dict, path: str) -> _Product:
    ctx.check_keys(item, path, CONTINUOUS_KEYS, "for a continuous gust")
    spectrum = ctx.choice(item, path, "spectrum", SPECTRA, "von-karman")
    lkey = ctx.one_of(item, path, ("scale_m", "scale_ft"), required=False)
    skey = ctx.one_of(item, path, ("sigma_mps", "sigma_fps", "sigma"), required=False)
    speed = ctx.choice(item, path, "speed", cs25.SPEEDS, None)
    scales = _scaled(ctx, item, path, lkey, 762.0, positive=True)
    if skey == "sigma":
        if item["sigma"] != "cs25":
            raise ctx.error(f"expected 'cs25' (or use sigma_mps / sigma_fps), got "
                            f"{_describe(item['sigma'])}", _join(path, "sigma"))
        if spectrum == "tabulated":
            raise ctx.error("sigma: cs25 needs a von-karman or dryden spectrum",
                            _join(path, "sigma"))
        sigmas = [(None, _join(path, "sigma"))]
    else:
        if speed is not None:
            raise ctx.error("speed (vc/vd) goes with sigma: cs25", _join(path, "speed"))
        sigmas = _scaled(ctx, item, path, skey, 1.0, positive=True)
    x0 = ctx.optional_number(item, path, "x0_m", None)
    axes = _axes(ctx, item, path)
    lvkey = ctx.one_of(item, path, ("lateral_scale_m", "lateral_scale_ft"), required=False)
    lateral_scale = None
    if lvkey is not None:
        lateral_scale = ctx.number(item[lvkey], _join(path, lvkey), positive=True) * _TO_SI[lvkey]

    omega: tuple[float, ...] = ()
    psd: tuple[float, ...] = ()
    tag = SPECTRUM_TAG[spectrum]
    if spectrum == "tabulated":
        key = ctx.one_of(item, path, ("psd", "psd_file"), required=True)
        if key == "psd":
            freq_hz, per_hz = _psd_inline(ctx, item["psd"], _join(path, "psd"))
        else:
            freq_hz, per_hz = _psd_file(ctx, item["psd_file"], _join(path, "psd_file"))
        omega = tuple(2.0 * math.pi * f for f in freq_hz)
        psd = tuple(v / (2.0 * math.pi) for v in per_hz)
        # Tables are not readable in an id: a digest keeps two tables apart.
        digest = hashlib.sha256(repr((omega, psd)).encode()).hexdigest()[:8]
        # the table's own rms (linear between points, zero outside: the trapezoid is exact)
        var = sum(0.5 * (psd[i] + psd[i + 1]) * (omega[i + 1] - omega[i])
                  for i in range(len(omega) - 1))
        if not var > 0:
            raise ctx.error("the tabulated PSD integrates to zero: no turbulence",
                            _join(path, key))
        table_sigma = math.sqrt(var)
        if skey is None:  # the table as given; its rms is what is solved and stated
            sigmas = [(table_sigma, path)]
    else:
        for key in ("psd", "psd_file"):
            if key in item:
                raise ctx.error(f"'{key}' is only for spectrum: tabulated (this gust is "
                                f"{spectrum})", _join(path, key))

    lv_id = "" if lateral_scale is None else f"-Lv{lateral_scale:.1f}"

    def build(scale, sigma, angle):
        ax = _axis_id(angle) + (lv_id if angle != 0.0 else "")
        if sigma is None:
            return (_Cs25Continuous(spectrum, scale, speed, x0, path, angle, lateral_scale),
                    f"{tag}{scale:.1f}-cs25{ax}")
        values = psd
        if spectrum == "tabulated" and skey is not None:  # scaled to the stated rms
            values = tuple(v * (sigma / table_sigma) ** 2 for v in psd)
        gust = ContinuousGust(spectrum=spectrum, scale_m=scale, sigma_mps=sigma,
                              psd_omega=omega, psd_values=values, x0_m=x0, angle_deg=angle,
                              lateral_scale_m=lateral_scale)
        ident = f"{tag}{scale:.1f}-s{sigma:.2f}"
        return gust, (f"{ident}-{digest}{ax}" if spectrum == "tabulated" else ident + ax)

    return _Product(path, [scales, sigmas, axes], build)


def _psd_inline(ctx: _Ctx, psd, path: str):
    """Inline table -> (frequencies Hz, one-sided PSD per Hz)."""
    psd = ctx.mapping(psd, path, "frequency_hz, value, unit")
    ctx.check_keys(psd, path, PSD_KEYS, "in 'psd'")
    fpath, vpath = _join(path, "frequency_hz"), _join(path, "value")
    freq = ctx.number_list(ctx.require(psd, path, "frequency_hz", "list, Hz"), fpath,
                           min_len=2, nonneg=True)
    values = ctx.number_list(ctx.require(psd, path, "value", "list"), vpath, min_len=2,
                             nonneg=True)
    if len(values) != len(freq):
        raise ctx.error(f"{len(values)} values for {len(freq)} frequencies", vpath)
    _increasing(freq, lambda i, msg: ctx.error(msg, f"{fpath}[{i}]"))
    if ctx.choice(psd, path, "unit", PSD_UNITS, "per_hz") == "per_rad_s":
        values = [v * 2.0 * math.pi for v in values]
    return freq, values


def _psd_file(ctx: _Ctx, name, path: str):
    """CSV file (header + frequency_hz,value rows, per Hz) -> (frequencies Hz, PSD per Hz)."""
    name = ctx.string(name, path)
    target = ctx.resolve(name)
    data = _read_limited(str(target), file=ctx.file, path=path, line=ctx.line(path),
                         what="the PSD file")
    csv_file = str(target)

    def error(message, line):
        return DeckError(f"{message} (PSD file for '{path}')", file=csv_file, path=path,
                         line=line)

    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error("not valid UTF-8 text", data[: exc.start].count(b"\n") + 1) from None
    reader = csv.reader(io.StringIO(text, newline=""))
    freq, values, lines = [], [], []
    header = None
    try:
        for row in reader:
            cells = [c.strip() for c in row]
            if not any(cells) or cells[0].startswith("#"):
                continue
            line = reader.line_num
            if header is None:
                header = [c.lower() for c in cells]
                if header != ["frequency_hz", "value"]:
                    # the place, never the text: the file named may be anything (a secret)
                    raise error("expected the header line 'frequency_hz,value' first", line)
                continue
            if len(cells) != 2:
                raise error(f"expected 2 columns, got {len(cells)}", line)
            try:
                f, v = float(cells[0]), float(cells[1])
            except ValueError:
                raise error("expected two numbers", line) from None
            if not (math.isfinite(f) and f >= 0):
                raise error(f"frequency must be finite and >= 0, got {f:g}", line)
            if not (math.isfinite(v) and v >= 0):
                raise error(f"value must be finite and >= 0, got {v:g}", line)
            freq.append(f)
            values.append(v)
            lines.append(line)
    except csv.Error as exc:
        raise error(f"CSV error: {exc}", reader.line_num) from None
    if header is None:
        raise error("empty PSD file (expected a header line 'frequency_hz,value')", None)
    if len(freq) < 2:
        raise error(f"expected at least 2 rows, got {len(freq)}", lines[-1] if lines else None)
    _increasing(freq, lambda i, msg: error(msg, lines[i]))
    return freq, values


def _cs25_params(ctx: _Ctx, value, path: str, base: dict | None = None) -> dict:
    """Read {'fg0', 'zmo_m', 'fixed', 'speed', 'vd_eas_mps'} from a ``cs25`` mapping.

    Weights or fg; V_D, EAS, only for the plausibility warning of
    :mod:`gustloads.deck.plausibility`.
    """
    out = dict(base or {"fg0": None, "zmo_m": 0.0, "fixed": True, "speed": "vc",
                        "vd_eas_mps": None})
    if value is None:
        return out
    m = ctx.mapping(value, path, "fg, or mlw_kg/mtow_kg/mzfw_kg with zmo_m/zmo_ft; speed")
    ctx.check_keys(m, path, CS25_KEYS, "in 'cs25'")
    out["speed"] = ctx.choice(m, path, "speed", cs25.SPEEDS, out["speed"])
    vd = ctx.one_of(m, path, ("vd_eas_mps", "vd_eas_kt"), required=False)
    if vd:
        out["vd_eas_mps"] = ctx.number(m[vd], _join(path, vd), positive=True) * (
            atmosphere.KT if vd == "vd_eas_kt" else 1.0)
    weights = [k for k in ("mlw_kg", "mtow_kg", "mzfw_kg") if k in m]
    if "fg" in m:
        if weights:
            raise ctx.error("give either fg or the weights (mlw_kg, mtow_kg, mzfw_kg), not both",
                            _join(path, "fg"))
        fg = ctx.number(m["fg"], _join(path, "fg"), positive=True)
        if fg > 1:
            raise ctx.error(f"F_g is at most 1, got {fg:g}", _join(path, "fg"))
        out.update(fg0=fg, fixed=True, zmo_m=0.0)
    elif weights:
        for k in ("mlw_kg", "mtow_kg", "mzfw_kg"):
            ctx.require(m, path, k, "a mass in kg (F_g from the weights)")
        zkey = ctx.one_of(m, path, ("zmo_m", "zmo_ft"), required=True)
        zmo = ctx.number(m[zkey], _join(path, zkey), positive=True) * (
            atmosphere.FT if zkey == "zmo_ft" else 1.0)
        masses = [ctx.number(m[k], _join(path, k), positive=True)
                  for k in ("mlw_kg", "mtow_kg", "mzfw_kg")]
        try:
            fg0 = cs25.fg_sea_level(masses[0], masses[1], masses[2], zmo)
        except ValueError as exc:
            raise ctx.error(str(exc), path) from None
        out.update(fg0=fg0, fixed=False, zmo_m=zmo)
    return out


def _resolve_gust(ctx: _Ctx, g, flight: FlightCondition, params: dict):
    """Return a concrete gust for a flight condition (CS-25 amplitudes need the altitude)."""
    if not isinstance(g, _Cs25Discrete | _Cs25Continuous):
        return g
    h = flight.altitude_m
    if not math.isfinite(h):
        raise ctx.error("CS-25 gust velocities need the altitude: use the ISA flight mode "
                        "(altitude_m/altitude_ft)", g.path)
    if params["fixed"]:
        fg = 1.0 if params["fg0"] is None else params["fg0"]
    else:
        fg = cs25.fg_at(h, params["fg0"], params["zmo_m"])
    speed = g.speed or params["speed"]
    try:
        if isinstance(g, _Cs25Discrete):
            u_eas = cs25.u_ds_eas(g.gradient_m, h, fg, speed)
            u = g.sign * atmosphere.tas_from_eas(u_eas, flight.density_kgm3)
            return DiscreteGust(gradient_m=g.gradient_m, amplitude_mps=u, profile=g.profile,
                                x0_m=g.x0_m, angle_deg=g.angle_deg)
        sigma = cs25.u_sigma_tas(h, speed) * fg
    except ValueError as exc:
        raise ctx.error(str(exc), g.path) from None
    return ContinuousGust(spectrum=g.spectrum, scale_m=g.scale_m, sigma_mps=sigma, x0_m=g.x0_m,
                          angle_deg=g.angle_deg, lateral_scale_m=g.lateral_scale_m)
