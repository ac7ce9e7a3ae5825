"""The job list: plain frozen data classes that a deck expands into.

Nothing here parses files; :mod:`gustloads.deck` builds these objects and
:mod:`gustloads.runner` consumes them. All quantities are SI (m, s, kg, Pa);
speeds are true airspeed unless the name says ``eas``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from gustloads.atmosphere import RHO0
from gustloads.directions import axis_label

OPEN_LOOP = "open-loop"
"""The control name of the uncontrolled aircraft (reserved: no control law may take it)."""


@dataclass(frozen=True)
class FlightCondition:
    """One flight condition.

    Attributes
    ----------
    mach : float
        Flight Mach number (TAS over the speed of sound; as given in explicit mode).
    tas_mps : float
        True airspeed V, m/s.
    density_kgm3 : float
        Air density rho, kg/m^3.
    altitude_m : float
        Pressure altitude, m (NaN when the deck gave density directly).
    aero_mach : float or None
        Mach number of the aerodynamic tables to use instead of ``mach`` (the
        deck's ``flight.aero_mach``); None: ``mach``.
    """

    mach: float
    tas_mps: float
    density_kgm3: float
    altitude_m: float = math.nan
    aero_mach: float | None = None

    def __post_init__(self):
        """Check that speed and density are finite and positive, and Mach finite and >= 0."""
        for name in ("tas_mps", "density_kgm3"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v}")
        if not (math.isfinite(self.mach) and self.mach >= 0):
            raise ValueError(f"mach must be finite and >= 0, got {self.mach}")
        if self.aero_mach is not None and not (math.isfinite(self.aero_mach)
                                               and self.aero_mach >= 0):
            raise ValueError(f"aero_mach must be finite and >= 0, got {self.aero_mach}")

    @property
    def aero_set_mach(self) -> float:
        """The Mach number that picks the aerodynamic data set (``aero_mach`` or ``mach``)."""
        return self.mach if self.aero_mach is None else self.aero_mach

    @property
    def q_pa(self) -> float:
        """Dynamic pressure q = rho V^2 / 2, Pa."""
        return 0.5 * self.density_kgm3 * self.tas_mps**2

    @property
    def eas_mps(self) -> float:
        """Equivalent airspeed, m/s (sea-level ISA density :data:`gustloads.atmosphere.RHO0`)."""
        return self.tas_mps * math.sqrt(self.density_kgm3 / RHO0)


@dataclass(frozen=True)
class DiscreteGust:
    """A discrete gust profile.

    Attributes
    ----------
    gradient_m : float
        Gust gradient H, m; a 1-cos gust lasts 2H/V.
    amplitude_mps : float
        Peak gust velocity (TAS), m/s; negative for a down gust.
    profile : str
        ``"one-minus-cosine"``.
    x0_m : float or None
        Gust reference point, m; None means the model default.
    angle_deg : float
        Gust axis in the y-z plane: 0 vertical (velocity along +z), 90 lateral
        (along +y); the velocity is along (0, sin, cos) of the angle.
    """

    gradient_m: float
    amplitude_mps: float
    profile: str = "one-minus-cosine"
    x0_m: float | None = None
    angle_deg: float = 0.0

    kind = "discrete"


@dataclass(frozen=True)
class ContinuousGust:
    """Continuous turbulence.

    Attributes
    ----------
    spectrum : str
        ``"von-karman"``, ``"dryden"`` or ``"tabulated"``.
    scale_m : float
        Turbulence scale length L_g, m.
    sigma_mps : float
        Gust rms velocity (TAS) used for the reported rms; A-bar is per unit rms.
    psd_omega : tuple of float
        For ``tabulated``: circular frequencies, rad/s, increasing.
    psd_values : tuple of float
        For ``tabulated``: one-sided PSD per rad/s, (m/s)^2/(rad/s), whose
        integral (linear between points) is ``sigma_mps``^2: the deck scales the
        table to a stated ``sigma_mps``, and without one states the table's own rms.
    x0_m : float or None
    angle_deg : float
        Gust axis, as :class:`DiscreteGust` (0 vertical, 90 lateral).
    lateral_scale_m : float or None
        Scale L_v of the lateral component, m (None: ``scale_m``, as CS-25).
    """

    spectrum: str = "von-karman"
    scale_m: float = 762.0
    sigma_mps: float = 1.0
    psd_omega: tuple[float, ...] = ()
    psd_values: tuple[float, ...] = ()
    x0_m: float | None = None
    angle_deg: float = 0.0
    lateral_scale_m: float | None = None

    kind = "continuous"


@dataclass(frozen=True)
class PsdGrid:
    """Frequency grid for continuous-gust integration.

    Attributes
    ----------
    kind : str
        ``"log"`` (0 followed by log-spaced points), ``"uniform"`` or ``"list"``.
    fmin_hz, fmax_hz : float
        Range, Hz (fmax None: the top of the aero table).
    n : int
        Number of points (log and uniform).
    frequencies_hz : tuple of float
        For ``"list"``.
    """

    kind: str = "log"
    fmin_hz: float = 1e-3
    fmax_hz: float | None = None
    n: int = 2000
    frequencies_hz: tuple[float, ...] = ()


@dataclass(frozen=True)
class SolverSettings:
    """Numerical settings of a case (deck key ``solver``).

    Attributes
    ----------
    interpolation : str
        ``"spline"`` (parity-respecting cubic) or ``"linear"``.
    extrapolation : str
        Beyond the largest tabulated k: ``"error"``, ``"hold"`` or ``"linear"``.
    fmax_hz : float or None
        Highest frequency of the discrete-gust transform; None: top of the aero table.
    time_window_s : float or None
        Length of the discrete-gust time window; None: automatic.
    t_before_s : float or None
        Time kept before t = 0 (gust front at x0); None: automatic.
    psd_grid : PsdGrid
    psd_rule : str
        ``"trapezoid"`` or ``"nastran"``.
    mach_tolerance : float
        Largest distance from the case Mach to a tabulated aero set's Mach.
    aero_mach_tolerance : float or None
        Largest difference between the flight Mach and ``aero_mach`` that the deck
        accepts on purpose (``flight.aero_mach_tolerance``): within it a case run on
        another Mach number's aerodynamics does not warn. None: ``mach_tolerance``.
    method : str
        Discrete gusts: ``"frequency-domain"`` (seed Eq. 30), ``"state-space"``
        (rational approximation, Eqs. 14-22) or ``"hybrid"`` (Eq. 40).
    continuous : str
        Continuous turbulence: ``"psd"`` (Eqs. 41-43) or ``"lyapunov"`` (Eqs. 44-46).
    rfa : tuple of (str, object)
        Overrides of the state-space methods' rational approximation
        (``form``, ``n_lags``, ``gust_lags``, ``k_corner``), sorted by key;
        empty: :data:`gustloads.runner.RUNNER_RFA`.
    stability : str
        A flight condition with roots in the right half-plane (after the near-zero
        rule, :mod:`gustloads.rigid`): ``"refuse"`` (status ``unstable``, no load) or
        ``"warn"`` (solved; the case warns with the named roots and records the count).
    """

    interpolation: str = "spline"
    extrapolation: str = "error"
    fmax_hz: float | None = None
    time_window_s: float | None = None
    t_before_s: float | None = None
    psd_grid: PsdGrid = field(default_factory=PsdGrid)
    psd_rule: str = "trapezoid"
    mach_tolerance: float = 0.01
    aero_mach_tolerance: float | None = None
    method: str = "frequency-domain"
    continuous: str = "psd"
    rfa: tuple = ()
    stability: str = "refuse"


@dataclass(frozen=True)
class Case:
    """One flight-condition x gust x control-law case.

    Attributes
    ----------
    index : int
        Position in the expanded deck (0-based).
    id : str
        Stable, readable identifier, unique within the deck.
    model : str
        Model reference: ``builtin:<name>`` or an absolute file path.
    flight : FlightCondition
    gust : DiscreteGust or ContinuousGust
    solver : SolverSettings
    control : str
        Control-law name; :data:`OPEN_LOOP` by default.
    one_g : tuple of (str, float)
        Steady 1-g load per output name, added to the limit loads (empty: none).
    model_name : str
        The model's name in the deck (mass case), for filters and tables.
    keep_time : tuple of str or None
        Keep this case's time history (discrete) or response PSD (continuous)
        in ``/timeseries``: None no, () all outputs, else these outputs.
    """

    index: int
    id: str
    model: str
    flight: FlightCondition
    gust: DiscreteGust | ContinuousGust
    solver: SolverSettings = field(default_factory=SolverSettings)
    control: str = OPEN_LOOP
    one_g: tuple[tuple[str, float], ...] = ()
    model_name: str = ""
    keep_time: tuple[str, ...] | None = None

    @property
    def frf_key(self) -> tuple:
        """Cases with equal keys share one frequency response (FRF reuse).

        Vertical, lateral and angled gusts go to separate jobs: a model of two
        decoupled halves is solved on the one family a vertical or lateral job
        excites, an angled job combines both axes (each FRF solved once).
        """
        f = self.flight
        a = getattr(self.gust, "angle_deg", 0.0) % 180.0
        axis = "vertical" if a == 0.0 else "lateral" if a == 90.0 else "angled"
        return (self.model, f.mach, f.aero_set_mach, f.tas_mps, f.density_kgm3, self.control,
                self.solver, axis)


@dataclass(frozen=True)
class CaseResult:
    """What a worker returns for one case (arrays only; the parent writes them).

    Attributes
    ----------
    index : int
        The case's index in the deck.
    status : str
        ``"ok"``, ``"failed"`` or ``"unstable"`` (a response on an unstable
        closed loop is never a valid load).
    error : str
        Reason of a failure ("" when ok).
    warnings : tuple of str
        Per-case warnings (extrapolation, window too short ...).
    peak_max, peak_min, t_peak_max, t_peak_min : ndarray, shape (ny,)
        Discrete gusts: extreme values of each output and their times, s.
        NaN for continuous cases.
    rms, a_bar, n0 : ndarray, shape (ny,)
        Continuous gusts: rms (output units), A-bar (output units per m/s)
        and N0 (Hz). NaN for discrete cases.
    p_1g : ndarray, shape (ny,)
        Steady 1-g load added (zeros when the deck adds none).
    limit_max, limit_min : ndarray, shape (ny,)
        Total loads: P_1g + peak_max / peak_min (discrete), P_1g +- rms
        (continuous, CS-25.341(b) with sigma = U_sigma).
    n_extrapolated : int
        Frequencies evaluated beyond the largest tabulated k.
    n_frf : int
        Frequency-response evaluations charged to this case (0 when reused).
    n_unstable : int
        Right-half-plane roots found by the stability check of the case's group.
    covariance : ndarray, shape (ny, ny), or None
        Continuous gusts: the output covariance (products of output units),
        diag = rms^2; its off-diagonal terms give correlated loads.
    correlated_max, correlated_min : ndarray, shape (ny, ny), or None
        Discrete gusts: row j holds every output's incremental value at the
        instant of output j's peak-max (peak-min), from the same transform.
    timeseries : dict or None
        Kept time history or PSD: ``kind`` ("time" or "psd"), ``x`` (nt,) s or Hz,
        ``y`` (nt, nsel), ``outputs``, ``units``.
    """

    index: int
    status: str
    error: str = ""
    warnings: tuple[str, ...] = ()
    peak_max: object = None
    peak_min: object = None
    t_peak_max: object = None
    t_peak_min: object = None
    rms: object = None
    a_bar: object = None
    n0: object = None
    p_1g: object = None
    limit_max: object = None
    limit_min: object = None
    n_extrapolated: int = 0
    n_frf: int = 0
    n_unstable: int = 0
    timeseries: object = None
    covariance: object = None
    correlated_max: object = None
    correlated_min: object = None


CASE_ROW_COLUMNS = (
    "id", "mach", "aero_mach", "tas_mps", "eas_mps", "density_kgm3", "q_pa", "altitude_m",
    "gust_kind", "gust_gradient_m", "gust_amplitude_mps", "gust_spectrum", "gust_scale_m",
    "gust_x0_m", "control", "model", "model_name", "gust_axis", "gust_angle_deg",
)
"""The keys of :func:`case_row`, in order."""


def case_row(case: Case) -> dict:
    """Return a case's parameters as one flat row: the /cases columns of the results file.

    The one flattener of a case: the results file, ``gustloads expand`` and the
    deck's ``exclude`` rules all read these names (:data:`CASE_ROW_COLUMNS`, SI
    units). Values that do not apply to the gust kind are NaN (numbers) or ""
    (``gust_spectrum`` of a discrete gust); ``gust_amplitude_mps`` is the peak
    velocity U of a discrete gust (negative: down) and sigma of a continuous one.

    Returns
    -------
    dict of str to float or str
    """
    f, g = case.flight, case.gust
    discrete = g.kind == "discrete"
    return {
        "id": case.id,
        "mach": f.mach, "aero_mach": f.aero_set_mach, "tas_mps": f.tas_mps,
        "eas_mps": f.eas_mps, "density_kgm3": f.density_kgm3, "q_pa": f.q_pa,
        "altitude_m": f.altitude_m,
        "gust_kind": g.kind,
        "gust_gradient_m": g.gradient_m if discrete else math.nan,
        "gust_amplitude_mps": g.amplitude_mps if discrete else g.sigma_mps,
        "gust_spectrum": "" if discrete else g.spectrum,
        "gust_scale_m": math.nan if discrete else g.scale_m,
        "gust_x0_m": math.nan if g.x0_m is None else g.x0_m,
        "control": case.control, "model": case.model, "model_name": case.model_name,
        "gust_axis": axis_label(getattr(g, "angle_deg", 0.0)),
        "gust_angle_deg": float(getattr(g, "angle_deg", 0.0)),
    }


_CASE_OWN = ("id", "control", "model", "model_name")
"""The :func:`case_row` columns of the case itself; the others come from its flight
condition and gust alone."""


def case_columns(cases) -> dict:
    """Return :func:`case_row` of every case, as columns: {name: list, in case order}.

    Equal to stacking ``case_row(c)`` for each case; the flight-and-gust part of a row is
    flattened once per distinct (flight condition, gust) pair of objects (a sweep's cases
    share them), the case's own columns per case.

    Returns
    -------
    dict of str to list
    """
    cols: dict = {k: [] for k in CASE_ROW_COLUMNS}
    shared = [k for k in CASE_ROW_COLUMNS if k not in _CASE_OWN]
    seen: dict = {}
    for c in cases:
        key = (id(c.flight), id(c.gust))
        row = seen.get(key)
        if row is None:
            row = seen[key] = case_row(c)
        for k in shared:
            cols[k].append(row[k])
        cols["id"].append(c.id)
        cols["control"].append(c.control)
        cols["model"].append(c.model)
        cols["model_name"].append(c.model_name)
    return cols
