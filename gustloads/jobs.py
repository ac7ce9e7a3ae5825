"""The job list: plain frozen data classes that a deck expands into.

Nothing here parses files; :mod:`gustloads.deck` builds these objects and
:mod:`gustloads.runner` consumes them. All quantities are SI (m, s, kg, Pa);
speeds are true airspeed unless the name says ``eas``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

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


RESULT_FIELDS = ("peak_max", "peak_min", "t_peak_max", "t_peak_min", "rms", "a_bar", "n0",
                 "p_1g", "limit_max", "limit_min")
"""CaseResult's per-output arrays, in the order of :attr:`ResultColumns.loads` (and of the
results file's /results datasets)."""
MATRIX_FIELDS = ("covariance", "correlated_max", "correlated_min")
"""CaseResult's (ny, ny) arrays."""


@dataclass(frozen=True)
class ResultColumns:
    """A batch of case results as columns: what workers send and the results writer takes.

    Row i of every attribute is the batch's i-th case; nothing is per-case Python objects
    but the strings. Equal to a list of :class:`CaseResult` (:func:`result_columns`,
    :meth:`results`), exactly.

    Attributes
    ----------
    index : ndarray of int64, shape (k,)
        Case indices.
    status, error : tuple of str, length k
    warnings : tuple of tuple of str, length k
    counts : ndarray of int64, shape (k, 3)
        ``n_extrapolated``, ``n_frf``, ``n_unstable``.
    loads : ndarray of float64, shape (len(RESULT_FIELDS), k, ny)
        The per-output arrays, field by field (:data:`RESULT_FIELDS`); NaN where a field
        is None.
    given : ndarray of bool, shape (len(RESULT_FIELDS), k)
        False where the field is None (None and an array of NaN differ).
    cov_rows : ndarray of int64, shape (m,)
        Rows with a covariance, increasing; ``cov`` (m, ny, ny) their covariances.
    corr_rows : ndarray of int64, shape (d,)
        Rows with correlated values, increasing; ``cmx``, ``cmn`` (d, ny, ny) their
        ``correlated_max``, ``correlated_min``.
    timeseries : mapping of int to dict
        Row -> kept time history or PSD (:attr:`CaseResult.timeseries`); empty mostly.

    Raises
    ------
    ValueError
        When the shapes disagree.
    """

    index: np.ndarray
    status: tuple
    error: tuple
    warnings: tuple
    counts: np.ndarray
    loads: np.ndarray
    given: np.ndarray
    cov_rows: np.ndarray
    cov: np.ndarray
    corr_rows: np.ndarray
    cmx: np.ndarray
    cmn: np.ndarray
    timeseries: Mapping = field(default_factory=dict)

    def __post_init__(self):
        """Check that the columns agree in shape (ValueError)."""
        k = self.index.shape[0] if self.index.ndim == 1 else -1
        nf = len(RESULT_FIELDS)
        ny = self.loads.shape[2] if self.loads.ndim == 3 else -1
        ok = (k >= 0 and self.index.dtype == np.int64 and len(self.status) == k
              and len(self.error) == k and len(self.warnings) == k
              and self.counts.shape == (k, 3) and self.loads.shape == (nf, k, ny)
              and self.loads.dtype == np.float64 and self.given.shape == (nf, k)
              and self.cov.shape == (self.cov_rows.size, ny, ny)
              and self.cmx.shape == (self.corr_rows.size, ny, ny) == self.cmn.shape
              and self.cov.dtype == self.cmx.dtype == self.cmn.dtype == np.float64
              and all(0 <= i < k for i in self.timeseries))
        if not ok:
            raise ValueError(f"ResultColumns: inconsistent shapes (index {self.index.shape}, "
                             f"loads {self.loads.shape}, given {self.given.shape}, counts "
                             f"{self.counts.shape}, cov {self.cov.shape} for "
                             f"{self.cov_rows.size} rows, correlated {self.cmx.shape} and "
                             f"{self.cmn.shape} for {self.corr_rows.size} rows)")

    def __len__(self) -> int:
        """Return the number of cases."""
        return int(self.index.size)

    @property
    def ny(self) -> int:
        """Return the number of outputs."""
        return int(self.loads.shape[2])

    @property
    def n_failed(self) -> int:
        """Return the number of cases whose status is not ``ok``."""
        return sum(s != "ok" for s in self.status)

    @property
    def n_frf(self) -> int:
        """Return the frequency-response evaluations of the batch."""
        return int(self.counts[:, 1].sum())

    def results(self) -> list[CaseResult]:
        """Return the batch as CaseResults (arrays are views of the columns, no copy)."""
        k = len(self)
        cols = [[row if g else None for row, g in zip(self.loads[j], self.given[j].tolist())]
                for j in range(len(RESULT_FIELDS))]
        mats = []
        for rows, stack in ((self.cov_rows, self.cov), (self.corr_rows, self.cmx),
                            (self.corr_rows, self.cmn)):
            col = [None] * k
            for pos, i in enumerate(rows.tolist()):
                col[i] = stack[pos]
            mats.append(col)
        ts = [self.timeseries.get(i) for i in range(k)]
        counts = self.counts.tolist()
        return [CaseResult(index=int(i), status=st, error=er, warnings=tuple(w),
                           n_extrapolated=c[0], n_frf=c[1], n_unstable=c[2], timeseries=t,
                           **dict(zip(RESULT_FIELDS, vals)),
                           **dict(zip(MATRIX_FIELDS, m)))
                for i, st, er, w, c, t, *rest in zip(self.index.tolist(), self.status,
                                                       self.error, self.warnings, counts, ts,
                                                       *cols, *mats)
                for vals, m in ((rest[:len(RESULT_FIELDS)], rest[len(RESULT_FIELDS):]),)]

    def with_outputs(self, ny: int) -> ResultColumns:
        """Return the batch with ``ny`` outputs: itself, or NaN columns of ``ny``.

        The latter for a batch without any array: cases that failed before their model
        was known (0 outputs).

        Raises
        ------
        ValueError
            A batch with arrays of another output count.
        """
        if self.ny == ny:
            return self
        if self.given.any() or self.cov_rows.size or self.corr_rows.size:
            raise ValueError(f"a batch of results with {self.ny} outputs, expected {ny}")
        k = len(self)
        empty = np.zeros((0, ny, ny))
        return dataclasses.replace(self, loads=np.full((len(RESULT_FIELDS), k, ny), np.nan),
                                   cov=empty, cmx=empty, cmn=empty)

    def take(self, rows) -> ResultColumns:
        """Return the batch's rows ``rows`` (a sequence of row numbers), in that order."""
        rows = np.asarray(rows, np.int64).reshape(-1)
        where = np.full(len(self), -1, np.int64)
        where[rows] = np.arange(rows.size)

        def sub(at, stacks):
            new = where[at]
            keep = np.flatnonzero(new >= 0)
            order = keep[np.argsort(new[keep], kind="stable")]
            return (new[order], *(s[order] for s in stacks))

        cov_rows, cov = sub(self.cov_rows, (self.cov,))
        corr_rows, cmx, cmn = sub(self.corr_rows, (self.cmx, self.cmn))
        r = rows.tolist()
        return ResultColumns(
            index=self.index[rows], status=tuple(self.status[i] for i in r),
            error=tuple(self.error[i] for i in r), warnings=tuple(self.warnings[i] for i in r),
            counts=self.counts[rows], loads=self.loads[:, rows], given=self.given[:, rows],
            cov_rows=cov_rows, cov=cov, corr_rows=corr_rows, cmx=cmx, cmn=cmn,
            timeseries={int(where[i]): t for i, t in self.timeseries.items()
                        if where[i] >= 0})


def _stack_rows(values: list, shape: tuple) -> np.ndarray:
    """Return ``values`` (arrays) as one float64 array of ``shape`` (ValueError: misfit)."""
    if not values:
        return np.zeros(shape)
    try:
        shapes = {v.shape for v in values}
    except AttributeError:  # not all arrays
        shapes = {np.shape(v) for v in values}
    if shapes != {shape[1:]}:
        raise ValueError(f"arrays of shapes other than {shape[1:]}")
    try:  # a concatenation is about 3x faster than np.array of a list of arrays
        a = np.concatenate(values, axis=0)
    except (TypeError, ValueError):
        raise ValueError("arrays that cannot be stacked") from None
    return a.astype(np.float64, copy=False).reshape(shape)


def result_columns(results: Sequence[CaseResult], ny: int | None = None) -> ResultColumns:
    """Stack CaseResults into :class:`ResultColumns`, in the given order.

    Parameters
    ----------
    results : sequence of CaseResult
    ny : int, optional
        The number of outputs (default: the first array's length; 0 without any).

    Raises
    ------
    ValueError
        An array of another shape, or an index that is not an integer.
    """
    k = len(results)
    if ny is None:
        ny = next((np.shape(getattr(r, f))[0] for r in results for f in RESULT_FIELDS
                   if getattr(r, f) is not None and np.ndim(getattr(r, f)) == 1), 0)
    if not all(isinstance(r.index, int | np.integer) for r in results):
        raise ValueError("a case index that is not an integer")
    loads = np.full((len(RESULT_FIELDS), k, ny), np.nan)
    given = np.zeros((len(RESULT_FIELDS), k), bool)
    for j, name in enumerate(RESULT_FIELDS):
        vals = [getattr(r, name) for r in results]
        rows = [i for i, v in enumerate(vals) if v is not None]
        if len(rows) == k:
            loads[j] = _stack_rows(vals, (k, ny))
        elif rows:
            loads[j, rows] = _stack_rows([vals[i] for i in rows], (len(rows), ny))
        given[j, rows] = True

    def matrices(name):
        rows = [i for i, r in enumerate(results) if getattr(r, name, None) is not None]
        return np.array(rows, np.int64), _stack_rows([getattr(results[i], name) for i in rows],
                                                     (len(rows), ny, ny))

    cov_rows, cov = matrices("covariance")
    corr_rows, cmx = matrices("correlated_max")
    mn_rows, cmn = matrices("correlated_min")
    if not np.array_equal(corr_rows, mn_rows):
        raise ValueError("correlated_max and correlated_min given for different cases")
    return ResultColumns(
        index=np.array([int(r.index) for r in results], np.int64),
        status=tuple(r.status for r in results), error=tuple(r.error for r in results),
        warnings=tuple(tuple(r.warnings) for r in results),
        counts=np.array([(r.n_extrapolated, r.n_frf, r.n_unstable) for r in results],
                        np.int64).reshape(k, 3),
        loads=loads, given=given, cov_rows=cov_rows, cov=cov, corr_rows=corr_rows, cmx=cmx,
        cmn=cmn, timeseries={i: r.timeseries for i, r in enumerate(results)
                             if r.timeseries is not None})


def concat_columns(parts: Sequence[ResultColumns]) -> ResultColumns:
    """Join batches of columns into one, rows in order (all of one output count)."""
    if len(parts) == 1:
        return parts[0]
    if not parts:
        raise ValueError("concat_columns: nothing to join")
    ny = max(p.ny for p in parts)  # a job failed before its model was known has 0
    parts = [p.with_outputs(ny) for p in parts]
    starts = np.cumsum([0] + [len(p) for p in parts])

    def joined(name):
        return np.concatenate([getattr(p, name) for p in parts])

    def rows(name):
        return np.concatenate([getattr(p, name) + a for p, a in zip(parts, starts)])

    return ResultColumns(
        index=joined("index"), status=sum((p.status for p in parts), ()),
        error=sum((p.error for p in parts), ()), warnings=sum((p.warnings for p in parts), ()),
        counts=joined("counts"), loads=np.concatenate([p.loads for p in parts], axis=1),
        given=np.concatenate([p.given for p in parts], axis=1), cov_rows=rows("cov_rows"),
        cov=joined("cov"), corr_rows=rows("corr_rows"), cmx=joined("cmx"), cmn=joined("cmn"),
        timeseries={int(i + a): t for p, a in zip(parts, starts)
                    for i, t in p.timeseries.items()})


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
