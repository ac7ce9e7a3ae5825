"""A JSON Schema (draft 2020-12) of the deck language, for editors (``gustloads deck-schema``).

Built from the key tables of :mod:`gustloads.deck.schema`, so that it names
every key the loader knows. The hand-written validator
(:func:`gustloads.deck.load_deck`) stays the authority: the schema accepts
nothing that the validator refuses, except for the rules a schema of one
file cannot state, :data:`NOT_IN_SCHEMA` (checked by
``tests/deck/test_deck_schema.py`` against every deck of ``decks/`` and the
bad-input corpus).
"""

from __future__ import annotations

from gustloads import atmosphere, cs25
from gustloads.deck.schema import (
    ACTUATOR_KEYS,
    CONTINUOUS_KEYS,
    CONTINUOUS_METHODS,
    CONTROL_LAW_KEYS,
    CS25_KEYS,
    DIRECTIONS,
    DISCRETE_KEYS,
    EXCLUDE_KEYS,
    EXTRAPOLATIONS,
    FLIGHT_KEYS,
    FORMAT,
    INTERPOLATIONS,
    LIMITS_KEYS,
    METHODS,
    MODEL_ENTRY_KEYS,
    PROFILES,
    PSD_GRID_KEYS,
    PSD_GRID_KINDS,
    PSD_KEYS,
    PSD_RULES,
    PSD_UNITS,
    RFA_FORMS,
    RFA_KEYS,
    RFA_MAX_LAGS,
    SOLVER_KEYS,
    SPECTRA,
    TIMESERIES_KEYS,
    TOP_KEYS,
)

SCHEMA_ID = "https://gustloads.invalid/schema/gustloads-deck-1.json"
"""The schema's ``$id`` (a name, not a place to fetch it from)."""

NOT_IN_SCHEMA = {
    "flight key combinations": "explicit (density + mach + one TAS) or ISA (one altitude + one "
                               "speed) mode; zip groups of equal lengths, keys not repeated; "
                               "aero_mach_tolerance only with aero_mach",
    "units of the mode": "mach > 0 when it sets the speed in ISA mode; CS-25 amplitudes need "
                         "the ISA mode",
    "gust key pairs": "n_gradients only with gradient: cs25; speed only with a cs25 "
                      "amplitude or sigma; psd/psd_file only with spectrum: tabulated",
    "grids": "psd_grid fmax_hz > fmin_hz; list frequencies strictly increasing; a tabulated "
             "PSD's frequency and value lists of one length",
    "references": "control names defined in control_laws (or included), model names "
                  "defined in models, output names of one_g known to the model",
    "files": "model, psd_file and include files exist, are regular, stay in the deck's "
             "folder and are valid; includes merged (a deck with include may omit keys)",
    "models": "aero sets at the cases' Mach numbers, control laws that fit the model, "
              "proper transfer functions",
    "report": "the keys inside report (outputs, potato pairs, n_sigma)",
    "expansion": "unique case ids, not every case excluded, at most limits.max_cases cases",
    "YAML": "one UTF-8 document within the size, node, depth and alias limits, no tags, no "
            "duplicate or merge keys (the schema sees the loaded data only)",
    "NaN": "YAML's .nan is not JSON, and JSON Schema's bounds let it through: the loader "
           "refuses it (infinities and overflows fail the schema's finite bounds)",
}
"""Rules the validator enforces and this schema does not, by kind."""

_BIG = 1e300  # bounds that make a number finite (NaN and infinities fail them)


def _num(**bounds) -> dict:
    s = {"type": "number", "minimum": -_BIG, "maximum": _BIG}
    s.update(bounds)
    return s


def _pos() -> dict:
    return _num(exclusiveMinimum=0)


def _nonneg() -> dict:
    return _num(minimum=0)


def _list_of(item: dict) -> dict:
    """Accept a value or a non-empty list of values (a product dimension)."""
    return {"anyOf": [item, {"type": "array", "items": item, "minItems": 1}]}


def _obj(keys, properties: dict, **extra) -> dict:
    unknown = set(properties) - set(keys)
    if unknown:  # pragma: no cover - a programming error in this module
        raise AssertionError(f"schema properties not in the key table: {sorted(unknown)}")
    return {"type": "object", "properties": properties,
            "propertyNames": {"enum": list(keys)}, **extra}


def _only_one(*keys) -> dict:
    """At most one of ``keys``."""
    return {"not": {"anyOf": [{"required": [a, b]} for i, a in enumerate(keys)
                              for b in keys[i + 1:]]}}


def _exactly_one(*keys) -> dict:
    return {"oneOf": [{"required": [k]} for k in keys]}


def deck_schema() -> dict:
    """Return the JSON Schema of ``gustloads-deck/1`` (a fresh dict)."""
    lo, hi = atmosphere.ALT_MIN_M, atmosphere.ALT_MAX_M
    string_list = {"anyOf": [{"type": "string"},
                             {"type": "array", "items": {"type": "string"}, "minItems": 1}]}
    flight_props = {
        "mach": _list_of(_nonneg()), "aero_mach": _list_of(_nonneg()),
        "tas_mps": _list_of(_pos()), "tas_kt": _list_of(_pos()),
        "eas_mps": _list_of(_pos()), "eas_kt": _list_of(_pos()),
        "density_kgm3": _list_of(_pos()),
        "altitude_m": _list_of(_num(minimum=lo, maximum=hi)),
        "altitude_ft": _list_of(_num(minimum=lo / atmosphere.FT, maximum=hi / atmosphere.FT)),
    }
    zip_keys = [k for k in FLIGHT_KEYS if k not in ("zip", "mach_tolerance",
                                                    "aero_mach_tolerance")]
    zip_group = _obj(zip_keys, dict(flight_props), minProperties=1)
    flight = _obj(FLIGHT_KEYS, {**flight_props, "mach_tolerance": _nonneg(),
                                "aero_mach_tolerance": _nonneg(),
                                "zip": {"anyOf": [zip_group, {"type": "array",
                                                              "items": zip_group,
                                                              "minItems": 1}]}})
    cs25_value = {"const": "cs25"}
    discrete = _obj(DISCRETE_KEYS, {
        "kind": {"const": "discrete"}, "profile": {"enum": list(PROFILES)},
        "gradient_m": {"anyOf": [cs25_value, _list_of(_pos())]},
        "gradient_ft": {"anyOf": [cs25_value, _list_of(_pos())]},
        "amplitude_mps": _list_of(_num(**{"not": {"const": 0}})),
        "amplitude_fps": _list_of(_num(**{"not": {"const": 0}})),
        "amplitude": cs25_value, "n_gradients": {"type": "integer", "minimum": 2},
        "direction": {"enum": list(DIRECTIONS)}, "speed": {"enum": list(cs25.SPEEDS)},
        "x0_m": _num(),
    }, required=["kind"], allOf=[_exactly_one("gradient_m", "gradient_ft"),
                                 _exactly_one("amplitude_mps", "amplitude_fps", "amplitude")])
    psd = _obj(PSD_KEYS, {"frequency_hz": {"type": "array", "items": _nonneg(), "minItems": 2},
                          "value": {"type": "array", "items": _nonneg(), "minItems": 2},
                          "unit": {"enum": list(PSD_UNITS)}},
               required=["frequency_hz", "value"])
    continuous = _obj(CONTINUOUS_KEYS, {
        "kind": {"const": "continuous"}, "spectrum": {"enum": list(SPECTRA)},
        "scale_m": _list_of(_pos()), "scale_ft": _list_of(_pos()),
        "sigma_mps": _list_of(_pos()), "sigma_fps": _list_of(_pos()), "sigma": cs25_value,
        "speed": {"enum": list(cs25.SPEEDS)}, "x0_m": _num(), "psd": psd,
        "psd_file": {"type": "string", "minLength": 1},
    }, required=["kind"], allOf=[_only_one("scale_m", "scale_ft"),
                                 _only_one("sigma_mps", "sigma_fps", "sigma"),
                                 _only_one("psd", "psd_file")])
    psd_grid = _obj(PSD_GRID_KEYS, {
        "kind": {"enum": list(PSD_GRID_KINDS)}, "fmin_hz": _nonneg(),
        "fmax_hz": {"anyOf": [{"type": "null"}, _pos()]}, "n": {"type": "integer", "minimum": 2},
        "frequencies_hz": {"type": "array", "items": _nonneg(), "minItems": 2}})
    lags = {"anyOf": [{"type": "null"},
                      {"type": "integer", "minimum": 1, "maximum": RFA_MAX_LAGS}]}
    solver = _obj(SOLVER_KEYS, {
        "interpolation": {"enum": list(INTERPOLATIONS)},
        "extrapolation": {"enum": list(EXTRAPOLATIONS)},
        "fmax_hz": {"anyOf": [{"type": "null"}, _pos()]},
        "time_window_s": {"anyOf": [{"type": "null"}, _pos()]},
        "t_before_s": {"anyOf": [{"type": "null"}, _nonneg()]},
        "psd_rule": {"enum": list(PSD_RULES)}, "psd_grid": psd_grid,
        "method": {"enum": list(METHODS)}, "continuous": {"enum": list(CONTINUOUS_METHODS)},
        "rfa": _obj(RFA_KEYS, {"form": {"enum": list(RFA_FORMS)}, "n_lags": lags,
                               "gust_lags": lags,
                               "k_corner": {"anyOf": [{"type": "null"}, _pos()]}}),
    })
    cs25_block = _obj(CS25_KEYS, {
        "fg": _num(exclusiveMinimum=0, maximum=1), "mlw_kg": _pos(), "mtow_kg": _pos(),
        "mzfw_kg": _pos(), "zmo_m": _pos(), "zmo_ft": _pos(),
        "speed": {"enum": list(cs25.SPEEDS)}, "vd_eas_mps": _pos(), "vd_eas_kt": _pos()},
        allOf=[_only_one("zmo_m", "zmo_ft"), _only_one("vd_eas_mps", "vd_eas_kt"),
               {"not": {"required": ["fg", "mtow_kg"]}}])
    one_g = {"type": "object", "additionalProperties": _num()}
    from gustloads.builtin import BUILTIN_NAMES

    model_ref = {"type": "string", "minLength": 1, "pattern": r"\S",
                 "anyOf": [{"not": {"pattern": "^builtin:"}},
                           {"enum": [f"builtin:{n}" for n in BUILTIN_NAMES]}]}
    models = {"type": "object", "additionalProperties": {"anyOf": [
        model_ref, _obj(MODEL_ENTRY_KEYS, {"model": model_ref, "cs25": cs25_block,
                                           "one_g": one_g}, required=["model"])]}}
    range_ = _obj(("min", "max"), {"min": {"anyOf": [{"type": "null"}, _num()]},
                                   "max": {"anyOf": [{"type": "null"}, _num()]}})
    exclude_value = {"anyOf": [_num(), {"type": "array", "items": _num()}, range_]}
    exclude_text = {"anyOf": [{"type": "string"}, {"type": "array",
                                                   "items": {"type": "string"}}]}
    exclude = {"type": "array", "items": _obj(EXCLUDE_KEYS, {
        k: exclude_text if k in ("model", "control", "gust_kind", "direction") else exclude_value
        for k in EXCLUDE_KEYS})}
    control_law = _obj(CONTROL_LAW_KEYS, {
        "actuators": {"type": "array", "items": _obj(ACTUATOR_KEYS, {
            "name": {"type": "string"}, "surfaces": string_list,
            "num": {"type": "array", "items": _num()}, "den": {"type": "array", "items": _num()},
            "scale": _num()})},
        "sensors": string_list, "require_stable_controller": {"type": "boolean"},
        "description": {"type": "string"}})
    top = _obj(TOP_KEYS, {
        "format": {"const": FORMAT}, "name": {"type": "string"},
        "description": {"type": "string"},
        "model": {"anyOf": [model_ref, {"type": "array", "items": model_ref, "minItems": 1}]},
        "models": models, "flight": flight,
        "gusts": {"type": "array", "minItems": 1, "items": {
            "type": "object", "required": ["kind"],
            "if": {"properties": {"kind": {"const": "discrete"}}},
            "then": discrete, "else": continuous}},
        "solver": solver,
        "limits": _obj(LIMITS_KEYS, {"max_cases": {"type": "integer", "minimum": 1}}),
        "control_laws": {"type": "object", "additionalProperties": control_law},
        "control": string_list, "include": string_list, "exclude": exclude,
        "cs25": cs25_block, "one_g": one_g, "add_1g": {"type": "boolean"},
        "timeseries": _obj(TIMESERIES_KEYS, {"cases": string_list, "outputs": string_list}),
        # gustloads report's settings: a mapping here; its keys are the loader's (docs/deck.md)
        "report": {"type": "object"},
    }, required=["format"],
        # an included file may give the rest
        **{"if": {"not": {"required": ["include"]}},
           "then": {"required": ["model", "flight", "gusts"]}})
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": SCHEMA_ID,
            "title": "gustloads case deck (gustloads-deck/1)",
            "description": "Keys and value domains of docs/deck.md. Not stated here (the "
                           "loader checks them): " + "; ".join(
                               f"{k}: {v}" for k, v in NOT_IN_SCHEMA.items()), **top}
