"""The deck language's key tables and limits: allowed keys, choices, defaults."""

from __future__ import annotations

import re

from gustloads import atmosphere

FORMAT = "gustloads-deck/1"
MAX_BYTES = 5 * 1024 * 1024
MAX_DEPTH = 64
MAX_NODES = 100_000
MAX_ALIASES = 1000
DEFAULT_MAX_CASES = 1_000_000
MAX_PSD_POINTS = 200_000
"""Largest psd_grid.n: the integration grid of every continuous case (16,001 is the
largest the benchmarks use; each point costs a frequency response)."""
MAX_GRADIENT_M = 5_000.0
"""Largest discrete-gust gradient H, m (CS-25 asks 9-107 m): the time window, and the
transform length, grow with H."""
MAX_DYNAMIC_PRESSURE_PA = 1.0e9
"""Largest dynamic pressure rho V^2 / 2, Pa (about 10,000 atmospheres; sea-level Mach 40
is 1.1e8): beyond it the aerodynamic terms overflow."""

TOP_KEYS = ("format", "name", "description", "model", "models", "flight", "gusts", "solver",
            "limits", "control_laws", "control", "include", "exclude", "cs25", "one_g", "add_1g",
            "timeseries", "report")
TIMESERIES_KEYS = ("cases", "outputs")
REPORT_KEYS = ("outputs", "pairs", "n_sigma")
MODEL_ENTRY_KEYS = ("model", "cs25", "one_g")
CS25_KEYS = ("fg", "mlw_kg", "mtow_kg", "mzfw_kg", "zmo_m", "zmo_ft", "speed", "vd_eas_mps",
             "vd_eas_kt")
EXCLUDE_KEYS = ("model", "control", "gust_kind", "direction", "mach", "tas_mps", "eas_mps",
                "altitude_m", "altitude_ft", "density_kgm3", "gradient_m", "gradient_ft", "axis",
                "angle_deg")
MAX_INCLUDE_DEPTH = 16
CONTROL_LAW_KEYS = ("actuators", "sensors", "controller", "gains", "require_stable_controller",
                    "description")
ACTUATOR_KEYS = ("name", "surfaces", "num", "den", "scale")
CONTROLLER_KEYS = ("transfer_function", "transfer_functions", "state_space", "gain", "file")
TF_KEYS = ("num", "den")
SS_KEYS = ("A", "B", "C", "D")
GAIN_KEYS = ("G_pp", "G_pc", "G_cp", "G_cc")
FLIGHT_KEYS = ("mach", "tas_mps", "tas_kt", "eas_mps", "eas_kt", "density_kgm3",
               "altitude_m", "altitude_ft", "aero_mach", "mach_tolerance", "aero_mach_tolerance",
               "zip")
DISCRETE_KEYS = ("kind", "profile", "gradient_m", "gradient_ft", "amplitude_mps",
                 "amplitude_fps", "amplitude", "n_gradients", "direction", "speed", "x0_m",
                 "axis")
CONTINUOUS_KEYS = ("kind", "spectrum", "scale_m", "scale_ft", "sigma_mps", "sigma_fps",
                   "sigma", "speed", "x0_m", "psd", "psd_file", "axis", "lateral_scale_m",
                   "lateral_scale_ft")
AXES = ("vertical", "lateral")
AXIS_KEYS = ("angle_deg",)
DIRECTIONS = ("up", "down", "both")
PSD_KEYS = ("frequency_hz", "value", "unit")
SOLVER_KEYS = ("interpolation", "extrapolation", "fmax_hz", "time_window_s", "t_before_s",
               "psd_rule", "psd_grid", "method", "continuous", "rfa", "stability")
RFA_KEYS = ("form", "n_lags", "gust_lags", "k_corner")
RFA_FORMS = ("roger", "minimum-state")
RFA_MAX_LAGS = 30
METHODS = ("frequency-domain", "state-space", "hybrid")
CONTINUOUS_METHODS = ("psd", "lyapunov")
STABILITY_POLICIES = ("refuse", "warn")
PSD_GRID_KEYS = ("kind", "fmin_hz", "fmax_hz", "n", "frequencies_hz")
LIMITS_KEYS = ("max_cases",)

GUST_KINDS = ("discrete", "continuous")
PROFILES = ("one-minus-cosine",)
SPECTRA = ("von-karman", "dryden", "tabulated")
SPECTRUM_TAG = {"von-karman": "vk", "dryden": "dr", "tabulated": "tab"}
PSD_UNITS = ("per_hz", "per_rad_s")
INTERPOLATIONS = ("spline", "linear")
EXTRAPOLATIONS = ("error", "hold", "linear")
PSD_RULES = ("trapezoid", "nastran")
PSD_GRID_KINDS = ("log", "uniform", "list")

_EXPLICIT_SPEEDS = ("tas_mps", "tas_kt")
_ISA_SPEEDS = ("eas_mps", "eas_kt", "tas_mps", "tas_kt", "mach")
_ALTITUDES = ("altitude_m", "altitude_ft")
_TO_SI = {"tas_mps": 1.0, "tas_kt": atmosphere.KT, "eas_mps": 1.0, "eas_kt": atmosphere.KT,
          "density_kgm3": 1.0, "altitude_m": 1.0, "altitude_ft": atmosphere.FT, "gradient_m": 1.0,
          "gradient_ft": atmosphere.FT, "amplitude_mps": 1.0, "amplitude_fps": atmosphere.FPS,
          "scale_m": 1.0, "scale_ft": atmosphere.FT, "sigma_mps": 1.0,
          "sigma_fps": atmosphere.FPS, "lateral_scale_m": 1.0, "lateral_scale_ft": atmosphere.FT}
_FLIGHT_COMBINATIONS = (
    "allowed combinations are (a) explicit: density_kgm3 + mach + exactly one of "
    "tas_mps/tas_kt, or (b) ISA: exactly one of altitude_m/altitude_ft + exactly one of "
    "eas_mps/eas_kt/tas_mps/tas_kt/mach; aero_mach and mach_tolerance are optional in both"
)

# PyYAML (YAML 1.1) reads "1e3" as a string; YAML 1.2 and users mean a float.
_EXP_FLOAT = re.compile(r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)[eE][-+]?[0-9]+")
_TAG = "tag:yaml.org,2002:"
