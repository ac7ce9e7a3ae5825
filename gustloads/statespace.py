"""State-space gust response: seed Eqs. (14)-(22), (33)-(40) and (44)-(46).

Entry points (one call per flight condition and control law, like
:func:`gustloads.solver.discrete_responses` / ``continuous_responses``)::

    state_space_discrete(model, flight, gusts, settings=None, law=None, *, rfa=None,
                         rfa_settings=None, delay_order=None, dt=None,
                         keep_time=False, mach_tolerance=1e-6) -> DiscreteRun
    hybrid_discrete(model, flight, gusts, settings=None, law=None, *, rfa=None,
                    rfa_settings=None, dt=None, keep_time=False,
                    mach_tolerance=1e-6) -> DiscreteRun
    lyapunov_continuous(model, flight, gusts, settings=None, law=None, *, rfa=None,
                        rfa_settings=None, delay_order=3, vk_order=None,
                        mach_tolerance=1e-6) -> ContinuousRun

``model``: :class:`gustloads.model.Model`; ``flight``:
:class:`gustloads.jobs.FlightCondition`; ``gusts``: DiscreteGust /
ContinuousGust sequences; ``settings``: :class:`gustloads.jobs.SolverSettings`;
``law``: :class:`gustloads.control.ControlLaw` or None (open loop);
``rfa``: a :class:`gustloads.rfa.RationalApproximation` to reuse (it depends
on the Mach number only), else one is fitted with ``rfa_settings``
(:class:`gustloads.rfa.RfaSettings`).

``DiscreteRun.responses`` is a list of :class:`gustloads.solver.DiscreteResponse`
(``.peaks`` is a :class:`gustloads.stats.Peaks`), ``ContinuousRun.stats`` a
list of :class:`gustloads.stats.Turbulence`, in gust order, on the outputs
of :func:`gustloads.solver.output_names` (model outputs, ``<surface>.delta
/.rate/.acc``, ``gust_velocity``), so results files look the same whatever
the method. Both carry ``warnings``, the fitted ``rfa`` and the assembled
``system``; ``DiscreteRun`` also ``n_frf`` and ``n_extrapolated`` (the
runner's ``frf.n_extrapolated``). Errors are :class:`gustloads.errors.SolveError`
(unstable rational model, tabulated spectrum ...) or ``ModelError``, as for
the frequency-domain solver, so ``runner.run_job`` can record them per case.

Building blocks: :func:`build_system` (open or closed loop, RFA or hybrid
gust inputs), :func:`with_delay_filters` (Eqs. 36-39),
:func:`with_gust_filter` (Eq. 44), :func:`lyapunov` (Eqs. 45-46),
:func:`simulate` (exact first-order-hold discretisation),
:func:`gustloads.gusts.von_karman_filter`. File IO (.mat, .npz): :mod:`gustloads.controlio`.

Model (``docs/state-space.md``), with tau = L/V, p = s tau and the
approximation Q~ = A0 + A1 p + A2 p^2 + D (pI - R)^-1 E p of
:mod:`gustloads.rfa`, states x = {xi, xi', x_a, x_act, x_c}:

    Mbar xi'' = -(K + q A0hh) xi - (B + q tau A1hh) xi' - q D x_a
                - (M_hc + q tau^2 A2hc) delta'' - q tau A1hc delta' - q A0hc delta
                - (q/V) sum_i (A0G_i w_i + tau A1G_i w_i')
    x_a'      = (V/L) R x_a + E_hh xi' + E_hc delta' + (1/V) sum_i E_G_i w_i'
    Mbar      = M_hh + q tau^2 A2hh

(seed Eqs. 16-18), the actuator and controller states of
:mod:`gustloads.control` (delta = C_d x_act, delta' = C_r x_act, delta'' =
C_acc x_act, exact for relative degree >= 3) and the loop closed with the
same gains as the frequency-domain solver (seed Eq. 22). Modal
accelerations, and through them every acceleration output, come from the
second row block (xi'' = A[n:2n] x + B[n:2n] u).

The numerical core imports numpy and scipy only (scipy here for the Lyapunov method alone).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field

import numpy as np

from gustloads import buffers
from gustloads.aero import interpolate_aero
from gustloads.buffers import scratch, unpaged
from gustloads.control import ControlLaw, StateSpace, assemble, transfer_matrix
from gustloads.errors import ModelError, SolveError
from gustloads.gusts import (
    dryden_filter,
    one_minus_cosine,
    one_minus_cosine_transform,
    von_karman_filter,
)
from gustloads.jobs import DiscreteGust, FlightCondition, SolverSettings
from gustloads.modal import (
    POWER_BLOCK,
    block_powers,
    free_response,
    free_states,
    impulse_response,
    modal_recursion,
    state_at,
)
from gustloads.model import Model
from gustloads.rfa import RationalApproximation, RfaSettings, fit_model
from gustloads.rigid import drifting_outputs, neutral_eigenvalues
from gustloads.solver import (
    MAX_WINDOW_DOUBLINGS,
    TAIL_TOLERANCE,
    DiscreteResponse,
    TimeGrid,
    default_fmax_hz,
    default_time_grid,
    fast_length,
    inverse_transform,
    output_names,
    table_top_hz,
)
from gustloads.stats import Peaks, Turbulence, peaks

STEPS_PER_GUST = 400
"""Default time step: at most the shortest gust duration 2H/V over this number."""
STEPS_PER_FMAX_PERIOD = 16
"""... and at most 1/(this x fmax), fmax the top of the aerodynamic table (Hz)."""
HYBRID_WINDOW_FACTOR = 4
"""The hybrid forcing's transform window is this times the solver's default window: the
gust forces decay slowly (wake memory, ~t^-2) and the periodic transform wraps them."""
HYBRID_FORCING_TAIL = 1e-3
"""... doubled while the forcing over the last tenth exceeds this fraction of its peak (both
ends moving out: that tenth also holds the forcing's precursor before the window, wrapped)."""
HYBRID_OVERSAMPLE = 16
"""Samples per Nyquist sample of the hybrid forcing (first-order hold between them)."""
FREE_STATE_TOL = 1e-10
"""A state whose column of A is below this (relative to max |A|) is a free integrator."""
DRIFT_OUTPUT_TOL = 1e-8
"""An output whose weight on a free integrator exceeds this (relative to its row) drifts."""
NEUTRAL_TOL = 1e-9
"""Eigenvalues below this (relative to the largest, 1/s) are neutral modes for Lyapunov."""
STABILITY_TOL = 1e-7
"""A rational model with an eigenvalue real part above this x V/L (1/s) is unstable."""
FEEDTHROUGH_TOL = 1e-12
"""Relative size of a white-noise feed-through treated as zero."""

# --------------------------------------------------------------------------- the system


@dataclass(frozen=True)
class StateSpaceModel:
    """A continuous-time LTI model x' = A x + B u, y = C x + D u with names.

    Attributes
    ----------
    A : ndarray, shape (nx, nx)
    B : ndarray, shape (nx, nu)
    C : ndarray, shape (ny, nx)
    D : ndarray, shape (ny, nu)
    state_names : tuple of str, length nx
    input_names : tuple of str, length nu
    output_names, output_units : tuple of str, length ny
    n_modes : int
        xi = x[:n], xi' = x[n:2n].
    gust_x0 : tuple of float
        Reference point (m) of each {w_G, w_G'} input pair (one per zone);
        for a hybrid model the point of its w_G input.
    V : float
        True airspeed, m/s.
    kind : str
        ``"rfa"``, ``"hybrid"``, ``"rfa+delay"``, ``"...+gust-filter"``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    n_modes: int
    gust_x0: tuple[float, ...]
    V: float
    kind: str = "rfa"

    def __post_init__(self):
        """Copy the matrices as float arrays and check their shapes and names."""
        A, B, C, D = (np.array(np.asarray(m, float), copy=True) for m in
                      (self.A, self.B, self.C, self.D))
        nx = A.shape[0]
        if A.shape != (nx, nx) or B.shape[0] != nx or C.shape[1] != nx or \
                D.shape != (C.shape[0], B.shape[1]):
            raise ModelError(f"state-space model: inconsistent shapes A{A.shape} B{B.shape} "
                             f"C{C.shape} D{D.shape}")
        for name, n in (("state_names", nx), ("input_names", B.shape[1]),
                        ("output_names", C.shape[0]), ("output_units", C.shape[0])):
            v = tuple(str(s) for s in getattr(self, name))
            if len(v) != n:
                raise ModelError(f"state-space model: {len(v)} {name} for {n} entries")
            object.__setattr__(self, name, v)
        for name, m in zip("ABCD", (A, B, C, D)):
            if not np.all(np.isfinite(m)):
                raise ModelError(f"state-space model: non-finite entries in {name}")
            m.setflags(write=False)
            object.__setattr__(self, name, m)
        object.__setattr__(self, "gust_x0", tuple(float(x) for x in self.gust_x0))

    @property
    def nx(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def nu(self) -> int:
        """Number of inputs."""
        return self.B.shape[1]

    @property
    def ny(self) -> int:
        """Number of outputs."""
        return self.C.shape[0]

    def freqresp(self, omega) -> np.ndarray:
        """Transfer matrix at s = i omega, shape (nf, ny, nu), complex."""
        return transfer_matrix(self.A, self.B, self.C, self.D,
                               1j * np.atleast_1d(np.asarray(omega, float)))

    def modal_accelerations(self, x, u) -> np.ndarray:
        """Xi'' from the second row block of the state equation (seed Eq. 22).

        Parameters
        ----------
        x : ndarray, shape (nt, nx)
        u : ndarray, shape (nt, nu)

        Returns
        -------
        ndarray, shape (nt, n)
        """
        n = self.n_modes
        return x @ self.A[n:2 * n].T + u @ self.B[n:2 * n].T

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of A, 1/s."""
        return np.linalg.eigvals(self.A)


def _check_rfa_for_model(model: Model, rfa: RationalApproximation):
    if rfa.n_modes != model.n_modes or rfa.n_controls != model.n_controls:
        raise ModelError(f"state space: the approximation has {rfa.n_modes} modes and "
                         f"{rfa.n_controls} controls, the model {model.n_modes} and "
                         f"{model.n_controls}")
    if abs(rfa.reference_length - model.reference_length) > 1e-12 * model.reference_length:
        raise ModelError("state space: the approximation's reference length is not the model's")
    if not rfa.has_outputs:
        a = model.aero_for_mach(rfa.mach, 1e-6)
        if any(t is not None and np.any(t) for t in (a.Q_yh, a.Q_yc, a.Q_yj, a.Q_yG)):
            raise ModelError("state space: the model's outputs have aerodynamic parts; fit the "
                             "approximation with outputs=True")


def _actuator_blocks(model: Model, law: ControlLaw | None, cls=None):
    """Closed-loop assembly of gustloads.control, with the state-space checks.

    ``cls``: ``assemble(model, law)`` when the caller has it already.
    """
    if law is None:
        return None
    if cls is None:
        cls = assemble(model, law)  # unknown sensors, dimensions, algebraic loop ...
    # the RFA needs delta' and delta'' as state combinations (no command feed-through)
    for C_, what in ((cls.C_d, "deflection"), (cls.C_r, "rate")):
        ref = np.max(np.abs(C_), initial=0.0) * np.max(np.abs(cls.B_a), initial=0.0)
        if np.max(np.abs(C_ @ cls.B_a), initial=0.0) > 1e-12 * ref:
            raise ModelError(f"control law '{law.name}': the state-space method needs actuators "
                             f"of relative degree >= 3 (the surface {what} derivative must not "
                             f"depend on the command)")
    return cls


def build_system(model: Model, flight: FlightCondition, rfa: RationalApproximation,
                 law: ControlLaw | None = None, *, hybrid: bool = False,
                 closed_loop=None) -> StateSpaceModel:
    """Open- or closed-loop state-space model (seed Eqs. 16-22).

    Parameters
    ----------
    model : Model
    flight : FlightCondition
    rfa : RationalApproximation
        From :func:`gustloads.rfa.fit_model`, with output rows when the
        model's outputs have aerodynamic parts.
    law : ControlLaw, optional
        Closed loop (seed Eq. 22) with the gains of :mod:`gustloads.control`;
        None: open loop with the surfaces held (delta = 0).
    hybrid : bool
        Replace the rational gust columns by the hybrid forcing inputs of
        seed Eq. (40): u = {w_G, g_h (n), g_y (ny)}, where the generalized
        gust force is -(q/V) g_h(t) and the outputs' gust part (q/V) g_y(t),
        g = F^-1(Q_xG(i w L/V) F(w_G)). The lag states then carry no gust term.
    closed_loop : gustloads.control.ClosedLoopSystem, optional
        ``gustloads.control.assemble(model, law)``, when the caller has it (the runner
        keeps one per model and law); otherwise assembled here.

    Returns
    -------
    StateSpaceModel
        Inputs {w_G_i, w_G_i'} per zone (``rfa``) or the hybrid inputs;
        outputs as :func:`gustloads.solver.output_names`.

    Raises
    ------
    ModelError
        Inconsistent approximation, an actuator of relative degree < 3, or
        a control-law error from :func:`gustloads.control.assemble`.
    """
    _check_rfa_for_model(model, rfa)
    if not hybrid and rfa.n_zones == 0:
        raise ModelError("state space: the approximation has no gust columns (fitted for the "
                         "hybrid method); fit it with gust columns")
    cls = _actuator_blocks(model, law, closed_loop)
    st = model.structure
    n, nc, nz, nl = model.n_modes, model.n_controls, rfa.n_zones, rfa.n_lags
    ny = model.n_outputs
    V, q, L = flight.tas_mps, flight.q_pa, model.reference_length
    tau = L / V
    hh, hc, G = rfa.hh, rfa.hc, rfa.gust
    nxa = 0 if cls is None else cls.n_xa
    zeros = np.zeros
    if cls is None:
        C_d, C_r, C_acc = zeros((nc, 0)), zeros((nc, 0)), zeros((nc, 0))
    else:
        C_d, C_r, C_acc = cls.C_d, cls.C_r, cls.C_acc
    M_hc = model.controls.M_hc if model.controls is not None else zeros((n, 0))
    A0, A1, A2 = rfa.A0, rfa.A1, rfa.A2
    # inputs
    if hybrid:
        nu = 1 + n + ny
        in_names = (("w_G",) + tuple(f"g_h[{m}]" for m in st.mode_names)
                    + tuple(f"g_y[{o}]" for o in model.outputs.names))
        # the forcing is computed per gust at its own x0; record the model's default
        gust_x0 = (model.gust_reference_x if model.gust_reference_x is not None else 0.0,)
    else:
        nu = 2 * nz
        if nz == 1:
            in_names = ("w_G", "dw_G/dt")
        else:
            in_names = tuple(s for i in range(nz) for s in (f"w_G[zone{i}]", f"dw_G/dt[zone{i}]"))
        gust_x0 = rfa.zone_x0
    nsp = 2 * n + nl + nxa
    ix = slice(0, n)
    iv = slice(n, 2 * n)
    ia = slice(2 * n, 2 * n + nl)
    iact = slice(2 * n + nl, nsp)
    # momentum equation: Mbar xi'' = F_x x + F_u u
    Mbar = st.M_hh + q * tau**2 * A2[:, hh]
    F_x = zeros((n, nsp))
    F_x[:, ix] = -(st.K_hh + q * A0[:, hh])
    F_x[:, iv] = -(st.B_hh + q * tau * A1[:, hh])
    F_x[:, ia] = -q * rfa.D
    if nxa:
        F_x[:, iact] = (-(M_hc + q * tau**2 * A2[:, hc]) @ C_acc - q * tau * A1[:, hc] @ C_r
                        - q * A0[:, hc] @ C_d)
    F_u = zeros((n, nu))
    if hybrid:
        F_u[:, 1:1 + n] = -(q / V) * np.eye(n)
    else:
        F_u[:, 0::2] = -(q / V) * A0[:, G]
        F_u[:, 1::2] = -(q / V) * tau * A1[:, G]
    try:
        acc = np.linalg.solve(Mbar, np.hstack([F_x, F_u]))
    except np.linalg.LinAlgError as exc:
        raise SolveError(f"state space: M_hh + q (L/V)^2 A2hh is singular ({exc})") from exc
    acc_x, acc_u = acc[:, :nsp], acc[:, nsp:]
    A = zeros((nsp, nsp))
    A[ix, iv] = np.eye(n)
    A[iv] = acc_x
    A[ia, iv] = rfa.E[:, hh]
    A[ia, ia] = np.diag(rfa.R / tau)
    if nxa:
        A[ia, iact] = rfa.E[:, hc] @ C_r
        A[iact, iact] = cls.A_a
    B = zeros((nsp, nu))
    B[iv] = acc_u
    if not hybrid:
        B[ia, 1::2] = rfa.E[:, G] / V
    # outputs: model outputs, surfaces, gust velocity
    out = model.outputs
    names, units = output_names(model)
    ny_all = len(names)
    Cy = zeros((ny_all, nsp))
    Dy = zeros((ny_all, nu))
    if rfa.has_outputs:
        Ay0, Ay1, Ay2, Dya = rfa.Ay0, rfa.Ay1, rfa.Ay2, rfa.Dy
    else:
        Ay0 = Ay1 = Ay2 = zeros((ny, rfa.n_columns))
        Dya = zeros((ny, nl))
    D2 = out.D2 + q * tau**2 * Ay2[:, hh]
    Cy[:ny, ix] = out.D0 + q * Ay0[:, hh]
    Cy[:ny, iv] = out.D1 + q * tau * Ay1[:, hh]
    Cy[:ny, ia] = q * Dya
    if nxa:
        D2c = out.D2c if out.D2c is not None else zeros((ny, nc))
        Cy[:ny, iact] = ((D2c + q * tau**2 * Ay2[:, hc]) @ C_acc + q * tau * Ay1[:, hc] @ C_r
                         + q * Ay0[:, hc] @ C_d)
    Cy[:ny] += D2 @ acc_x
    Dy[:ny] = D2 @ acc_u
    if hybrid:
        Dy[:ny, 1 + n:] += (q / V) * np.eye(ny)
        Dy[-1, 0] = 1.0
    else:
        Dy[:ny, 0::2] += (q / V) * Ay0[:, G]
        Dy[:ny, 1::2] += (q / V) * tau * Ay1[:, G]
        Dy[-1, 2 * int(np.argmin(rfa.zone_x0))] = 1.0  # w_G of the most forward zone
    for j in range(nc):
        if nxa:
            Cy[ny + 3 * j, iact] = C_d[j]
            Cy[ny + 3 * j + 1, iact] = C_r[j]
            Cy[ny + 3 * j + 2, iact] = C_acc[j]
    st_names = (tuple(st.mode_names) + tuple("d/dt " + m for m in st.mode_names)
                + tuple(f"lag{i}" for i in range(nl)) + tuple(f"actuator{i}" for i in range(nxa)))
    kind = "hybrid" if hybrid else "rfa"
    if cls is None:
        return StateSpaceModel(A, B, Cy, Dy, st_names, in_names, names, units, n, gust_x0, V,
                               kind)
    # close the loop (seed Eq. 22): sensors are rows of the output vector
    rows = []
    for kind_, ref in cls.sensor_rows:
        rows.append(ref if kind_ == "output" else
                    ny + 3 * ref + {"delta": 0, "rate": 1, "acc": 2}[kind_])
    S = np.eye(ny_all)[rows]
    Cp, Dp = S @ Cy, S @ Dy
    c = law.controller
    Bp = zeros((nsp, cls.B_a.shape[1]))
    Bp[iact] = cls.B_a
    nxc = c.nx
    Av = zeros((nsp + nxc, nsp + nxc))
    Av[:nsp, :nsp] = A + Bp @ cls.K_py @ Cp
    Av[:nsp, nsp:] = Bp @ cls.K_pc
    Av[nsp:, :nsp] = c.B @ cls.K_cy @ Cp
    Av[nsp:, nsp:] = c.A + c.B @ cls.K_cc
    Bv = np.vstack([B + Bp @ cls.K_py @ Dp, c.B @ cls.K_cy @ Dp])
    Cv = np.hstack([Cy, zeros((ny_all, nxc))])
    st_names = st_names + tuple(f"controller{i}" for i in range(nxc))
    return StateSpaceModel(Av, Bv, Cv, Dy, st_names, in_names, names, units, n, gust_x0, V,
                           kind)


# --------------------------------------------------------------------------- delay filters


DELAY_FORMS = ("lag", "pade")

PADE_DELAY_TOL = 1e-3
"""Automatic Pade order: |H(i omega) - exp(-i omega T)| <= this up to omega_max."""

PADE_MAX_ORDER = 60


def delay_filter(T: float, order: int, form: str = "lag") -> StateSpace:
    """{w(t - T), w'(t - T)} from {w, w'}: a rational approximation of e^{-Ts}.

    ``form="lag"`` (seed Eqs. 36-38): 1/(1 + Ts/n)^n, n first-order lags
    a/(s + a) in series, a = n/T; the delayed rate is the derivative of the
    last lag, a (x_{n-1} - x_n), so only w drives the filter (w' is not
    used). Its magnitude falls as (1 + (omega T/n)^2)^(-n/2): good for
    omega T << n only.

    ``form="pade"``: the diagonal [n/n] Pade approximant, an all-pass
    (|H| = 1 at every frequency) whose poles are 2/T times the roots of the
    reverse Bessel polynomial of degree n (``scipy.signal.besselap``, delay
    normalised), realised as first- and second-order all-pass sections in
    series. Its phase is accurate to omega T ~ 1.5 n (see
    :func:`pade_delay_order`). The delayed rate C A x + C B w + D w' uses w'.

    Parameters
    ----------
    T : float
        Delay, s, >= 0 (0: identity, no states).
    order : int
        n >= 1.
    form : {"lag", "pade"}

    Returns
    -------
    StateSpace
        Inputs (w, w'), outputs (w_delayed, w'_delayed); nx = n (0 when T = 0).
    """
    if T < 0:
        raise ValueError(f"a delay filter needs T >= 0, got {T}")
    if order < 1:
        raise ValueError(f"delay filter order must be >= 1, got {order}")
    if form not in DELAY_FORMS:
        raise ValueError(f"delay filter form must be one of {DELAY_FORMS}, got {form!r}")
    if T == 0:
        return StateSpace(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), np.eye(2))
    if form == "pade":
        return _pade_delay(T, int(order))
    a = order / T
    A = -a * np.eye(order) + a * np.eye(order, k=-1)
    B = np.zeros((order, 2))
    B[0, 0] = a
    C = np.zeros((2, order))
    Dm = np.zeros((2, 2))
    C[0, -1] = 1.0
    C[1, -1] = -a
    if order > 1:
        C[1, -2] = a
    else:
        Dm[1, 0] = a  # seed Eq. 37: w2' = (w1 - x_f)/T
    return StateSpace(A, B, C, Dm)


@functools.cache
def _bessel_roots(order: int) -> np.ndarray:
    """Roots of the reverse Bessel polynomial of degree ``order`` (unit delay), read-only.

    They depend on the order only; ``besselap`` is slow (the automatic order search
    costs 0.35 s uncached at order 23).
    """
    from scipy.signal import besselap

    r = np.asarray(besselap(order, norm="delay")[1])
    r.setflags(write=False)
    return r


def _pade_poles(T: float, order: int) -> np.ndarray:
    return 2.0 * _bessel_roots(order) / T


def _pade_delay(T: float, order: int) -> StateSpace:
    A = np.zeros((0, 0))
    B = np.zeros((0, 1))
    C = np.zeros((1, 0))
    D = np.ones((1, 1))
    for p in _pade_poles(T, order):
        if p.imag < 0:
            continue
        if p.imag == 0:  # (a - s)/(s + a) = -1 + 2a/(s + a)
            a = -p.real
            As, Bs, Cs, Ds = (np.array([[-a]]), np.array([[1.0]]), np.array([[2 * a]]),
                              np.array([[-1.0]]))
        else:  # (s^2 - a1 s + w^2)/(s^2 + a1 s + w^2) = 1 - 2 a1 s/(s^2 + a1 s + w^2)
            a1, w = -2 * p.real, abs(p)
            As = np.array([[0.0, w], [-w, -a1]])
            Bs = np.array([[0.0], [1.0]])
            Cs = np.array([[0.0, -2 * a1]])
            Ds = np.array([[1.0]])
        # series: the new section after the previous ones
        A = np.block([[A, np.zeros((A.shape[0], As.shape[0]))], [Bs @ C, As]])
        B = np.vstack([B, Bs @ D])
        C = np.hstack([Ds @ C, Cs])
        D = Ds @ D
    # outputs {y, y'}: y' = C A x + C B w + D w'
    Bf = np.hstack([B, np.zeros_like(B)])
    Cf = np.vstack([C, C @ A])
    Df = np.array([[D[0, 0], 0.0], [(C @ B)[0, 0], D[0, 0]]])
    return StateSpace(A, Bf, Cf, Df)


def pade_delay_order(T: float, omega_max: float, tol: float = PADE_DELAY_TOL) -> int:
    """Smallest Pade order n with |H_n(i omega) - e^{-i omega T}| <= tol on [0, omega_max].

    Raises
    ------
    ModelError
        When even PADE_MAX_ORDER does not reach the tolerance.
    """
    if T <= 0 or omega_max <= 0:
        return 1
    om = np.linspace(0.0, omega_max, 400)
    s = 1j * om[:, None]
    for n in range(1, PADE_MAX_ORDER + 1):
        p = _pade_poles(T, n)
        H = np.prod((-s - p[None]) / (s - p[None]), axis=1)
        if np.max(np.abs(H - np.exp(-1j * om * T))) <= tol:
            return n
    raise ModelError(f"a delay of {T:.4g} s up to {omega_max / (2 * np.pi):.4g} Hz needs a "
                     f"Pade order above {PADE_MAX_ORDER}")


def with_delay_filters(ss: StateSpaceModel, order: int | None = 3, form: str = "lag",
                       omega_max: float | None = None) -> StateSpaceModel:
    """One {w_G, w_G'} input pair from the zone inputs (seed Eq. 39).

    The reference pair is that of the most forward zone (smallest x0), so
    every other zone is a causal delay T_i = (x0_i - x0_lead)/V, filtered in
    parallel (the seed's "several filters ... in parallel"). A zone whose
    gust inputs act nowhere (all its B and D columns zero, e.g. a fin with
    n_z = 0 in a symmetric model) gets no filter.

    Parameters
    ----------
    ss : StateSpaceModel
        With 2 nz gust inputs (``kind`` ``"rfa"``).
    order : int or None
        Delay-filter order n (3 is "typically accurate enough" for the
        seed's lag form). None (Pade only): per zone, the smallest order
        accurate to PADE_DELAY_TOL up to ``omega_max``.
    form : {"lag", "pade"}
        See :func:`delay_filter`.
    omega_max : float, optional
        rad/s; needed when ``order`` is None.

    Returns
    -------
    StateSpaceModel
        nx + n (nz - 1) states, inputs ("w_G", "dw_G/dt") at x0_lead.
    """
    nz = ss.nu // 2
    if ss.kind.startswith("hybrid") or ss.nu != 2 * nz:
        raise ModelError("delay filters apply to the zone inputs of a rational state-space model")
    if nz == 1:
        return ss
    if order is None and (form != "pade" or omega_max is None):
        raise ValueError("an automatic delay-filter order needs form='pade' and omega_max")
    x0 = np.asarray(ss.gust_x0)
    lead = int(np.argmin(x0))
    blocks = []
    for i in range(nz):
        T = (x0[i] - x0[lead]) / ss.V
        cols = [2 * i, 2 * i + 1]
        if i != lead and not (np.any(ss.B[:, cols]) or np.any(ss.D[:, cols])):
            T = 0.0  # no force: nothing to delay
        n = pade_delay_order(T, omega_max) if order is None else order
        blocks.append(delay_filter(T, n, form))
    nf = sum(b.nx for b in blocks)
    Af = np.zeros((nf, nf))
    Bf = np.zeros((nf, 2))
    Cf = np.zeros((2 * nz, nf))
    Df = np.zeros((2 * nz, 2))
    names = []
    o = 0
    for i, b in enumerate(blocks):
        Af[o:o + b.nx, o:o + b.nx] = b.A
        Bf[o:o + b.nx] = b.B
        Cf[2 * i:2 * i + 2, o:o + b.nx] = b.C
        Df[2 * i:2 * i + 2] = b.D
        names += [f"delay{i}.{j}" for j in range(b.nx)]
        o += b.nx
    A = np.block([[ss.A, ss.B @ Cf], [np.zeros((nf, ss.nx)), Af]])
    B = np.vstack([ss.B @ Df, Bf])
    C = np.hstack([ss.C, ss.D @ Cf])
    D = ss.D @ Df
    return StateSpaceModel(A, B, C, D, ss.state_names + tuple(names), ("w_G", "dw_G/dt"),
                           ss.output_names, ss.output_units, ss.n_modes, (float(x0[lead]),),
                           ss.V, ss.kind + "+delay")


# --------------------------------------------------------------------------- gust filters


def with_gust_filter(ss: StateSpaceModel, A_g, B_g, C_g) -> StateSpaceModel:
    """Drive the {w_G, w_G'} input pair by a shaping filter (seed Eq. 44).

    w = C_g x_g, w' = C_g A_g x_g + C_g B_g n: the single input becomes the
    unit-intensity white noise n.

    Parameters
    ----------
    ss : StateSpaceModel
        Two inputs (w_G, w_G').
    A_g, B_g, C_g : ndarray, shapes (m, m), (m, 1), (1, m)

    Returns
    -------
    StateSpaceModel
    """
    if ss.nu != 2:
        raise ModelError("a gust filter needs a single {w_G, w_G'} input pair: apply "
                         "with_delay_filters first")
    A_g, B_g, C_g = (np.atleast_2d(np.asarray(a, float)) for a in (A_g, B_g, C_g))
    m = A_g.shape[0]
    Cw = np.vstack([C_g, C_g @ A_g])
    Dw = np.vstack([np.zeros((1, 1)), C_g @ B_g])
    A = np.block([[ss.A, ss.B @ Cw], [np.zeros((m, ss.nx)), A_g]])
    B = np.vstack([ss.B @ Dw, B_g])
    C = np.hstack([ss.C, ss.D @ Cw])
    D = ss.D @ Dw
    return StateSpaceModel(A, B, C, D, ss.state_names + tuple(f"gust_filter{i}" for i in
                                                              range(m)),
                           ("white_noise",), ss.output_names, ss.output_units, ss.n_modes,
                           ss.gust_x0, ss.V, ss.kind + "+gust-filter")


# --------------------------------------------------------------------------- analysis


def free_integrators(ss: StateSpaceModel) -> tuple[np.ndarray, np.ndarray]:
    """States that feed nothing back (rigid-body displacements) and the outputs they reach.

    Such a state has a zero column in A, so a zero eigenvalue; an output
    that reads it grows like 1/s at s -> 0 (the frequency-domain solver's
    "rigid-body drift") and has no finite peak or rms.

    Returns
    -------
    states : ndarray of int
    drift : ndarray, shape (ny,), bool
    """
    A = ss.A
    scale = max(float(np.max(np.abs(A), initial=0.0)), np.finfo(float).tiny)
    free = np.zeros(ss.nx, bool)
    # iterate: removing a free state can free another one
    while True:
        keep = ~free
        col = np.max(np.abs(A[keep]), axis=0, initial=0.0)
        new = (col <= FREE_STATE_TOL * scale) & ~free
        if not new.any():
            break
        free |= new
    idx = np.flatnonzero(free)
    rows = np.max(np.abs(ss.C), axis=1, initial=0.0)
    w = np.max(np.abs(ss.C[:, idx]), axis=1, initial=0.0) if idx.size else np.zeros(ss.ny)
    drift = w > DRIFT_OUTPUT_TOL * np.maximum(rows, np.finfo(float).tiny)
    return idx, drift


@dataclass(frozen=True)
class Covariance:
    """Stationary response of a white-noise driven model (seed Eqs. 45-46).

    Attributes
    ----------
    X : ndarray, shape (nx', nx')
        State covariance of the retained coordinates (free integrators and
        neutral modes removed, see ``basis``).
    Y : ndarray, shape (ny, ny)
        Output covariance C X C^T; NaN rows/columns for drifting outputs,
        inf on the diagonal for outputs with white-noise feed-through.
    rate_var : ndarray, shape (ny,)
        Variance of each output's rate (C A X A^T C^T); inf when the rate
        has a white-noise part (C B != 0).
    states : ndarray of int
        Retained state indices (free integrators removed).
    basis : ndarray, shape (len(states), nx')
        X is the covariance of x~ with x[states] = basis x~ + (neutral modes).
    drift : ndarray, shape (ny,), bool
    """

    X: np.ndarray
    Y: np.ndarray
    rate_var: np.ndarray
    states: np.ndarray
    basis: np.ndarray
    drift: np.ndarray


def lyapunov(ss: StateSpaceModel, neutral=None) -> Covariance:
    """Solve A X + X A^T = -B B^T for a unit-intensity white-noise input.

    Free integrators (see :func:`free_integrators`) are removed first, then
    neutral modes that no output reads (the flight-path mode of a free
    aircraft); the remaining A must be asymptotically stable. The equation is solved on a
    diagonally balanced A (states mix m, rad, lag and filter units).

    ``neutral`` (lam, vecs) -> bool mask, with vecs of the full state, also
    removes the near-zero rigid-body roots of that rule
    (:func:`gustloads.rigid.neutral_eigenvalues`): the frequency domain does
    not count their share of the response either. The outputs that read them
    are not marked as drifting for that (rigid-body displacements drift by the
    structure's rule).

    Raises
    ------
    SolveError
        When the retained system is not asymptotically stable.
    """
    free, drift = free_integrators(ss)
    keep = np.flatnonzero(~np.isin(np.arange(ss.nx), free))  # (setdiff1d imports numpy.ma)
    A = ss.A[np.ix_(keep, keep)]
    B = ss.B[keep]
    C = ss.C[:, keep]

    def near(lam, V):
        if neutral is None:
            return np.zeros(lam.size, bool)
        full = np.zeros((ss.nx, V.shape[1]), complex)
        full[keep] = V
        return neutral(lam, full)

    A, B, C, W, drift2 = _remove_neutral_modes(A, B, C, near)
    drift = drift | drift2
    ev = np.linalg.eigvals(A)
    if ev.size and np.max(ev.real) >= 0:
        lam = ev[np.argmax(ev.real)]
        raise SolveError(f"state-space model is not asymptotically stable (eigenvalue "
                         f"{lam:.6g} 1/s): no stationary response")
    import scipy.linalg  # (the Lyapunov method alone: a discrete run needs no scipy)

    _, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    Ab = A / scale[:, None] * scale[None, :]
    Bb = B / scale[:, None]
    Xb = scipy.linalg.solve_continuous_lyapunov(Ab, -Bb @ Bb.T)
    Xb = 0.5 * (Xb + Xb.T)
    X = Xb * scale[:, None] * scale[None, :]
    Y = C @ X @ C.T
    Dn = ss.D
    bscale = max(float(np.max(np.abs(C @ B), initial=0.0)), np.finfo(float).tiny)
    white = np.max(np.abs(Dn), axis=1, initial=0.0) > 0
    diag = np.diag(Y).copy()
    diag[white] = np.inf
    Y[np.diag_indices_from(Y)] = diag
    CA = C @ A
    rate = np.einsum("ij,jk,ik->i", CA, X, CA)
    CB = np.abs(C @ B)[:, 0] if B.shape[1] == 1 else np.max(np.abs(C @ B), axis=1)
    rate = np.where((CB > FEEDTHROUGH_TOL * bscale) | white, np.inf, rate)
    Y[drift] = np.nan
    Y[:, drift] = np.nan
    rate[drift] = np.nan
    return Covariance(X=X, Y=Y, rate_var=rate, states=keep, basis=W, drift=drift)


def _remove_neutral_modes(A, B, C, near=None):
    """Project out the zero-eigenvalue modes (e.g. the flight-path mode of a free aircraft).

    With the free integrators gone, a free aircraft keeps a simple zero
    eigenvalue: constant pitch with the matching heave rate (no aerodynamic
    force). Its amplitude random-walks under turbulence while no load sees
    it. x = W x~ + v z splits it off along the invariant complement
    range(W) = null(u^T) (u, v: left and right null vectors); outputs that
    read v drift.

    Returns
    -------
    A~, B~, C~ : the reduced system; W : ndarray (nx, nx') ; drift : (ny,) bool
    """
    nx = A.shape[0]
    eye = np.eye(nx)
    if nx == 0:
        return A, B, C, eye, np.zeros(C.shape[0], bool)
    import scipy.linalg

    lam, UL, VR = scipy.linalg.eig(A, left=True, right=True)
    scale = max(float(np.max(np.abs(lam))), 1.0)
    zero = np.abs(lam) <= NEUTRAL_TOL * scale
    rule = (near(lam, VR) if near is not None else np.zeros(lam.size, bool)) & ~zero
    if not (zero.any() or rule.any()):
        return A, B, C, eye, np.zeros(C.shape[0], bool)
    rows = np.maximum(np.max(np.abs(C), axis=1), np.finfo(float).tiny)
    seen = np.zeros(C.shape[0], bool)
    if zero.any():
        V0 = np.real(VR[:, zero])
        seen = np.max(np.abs(C @ V0), axis=1) / np.max(np.abs(V0)) > DRIFT_OUTPUT_TOL * rows
    # a real basis of the removed invariant subspace (a complex pair: its Re and Im parts)
    pick = zero | (rule & (lam.imag >= 0))
    cplx = pick & (lam.imag > 0)
    V0 = np.hstack([np.real(VR[:, pick]), np.imag(VR[:, cplx])])
    U0 = np.hstack([np.real(UL[:, pick]), np.imag(UL[:, cplx])])
    G = U0.T @ V0
    if np.linalg.cond(G) > 1e12:  # a Jordan chain (e.g. an undamped rigid mode of round-off
        # stiffness): its eigenvectors do not span it, an ordered real Schur form does
        return (*_split_by_schur(A, B, C, float(np.max(np.abs(lam[zero | rule])))), seen)
    P = eye - V0 @ np.linalg.solve(G, U0.T)
    # orthonormal basis of null(U0^T), which A maps into itself
    _, sv, vt = np.linalg.svd(U0.T)
    W = vt[np.sum(sv > sv[0] * 1e-12):].T
    return W.T @ A @ W, W.T @ P @ B, C @ W, W, seen


def _split_by_schur(A, B, C, radius: float):
    """Return the dynamics off the invariant subspace of the eigenvalues with |lambda| <= radius.

    A = Q T Q^T (real Schur, the other eigenvalues first): span(Q_1) is their
    invariant subspace and w = z_1 + X z_2, with T_11 X - X T_22 = T_12
    (Sylvester; disjoint spectra), evolves as w' = T_11 w + (Q_1^T + X Q_2^T) B u,
    decoupled from the neutral coordinates z_2; x = Q_1 w + (Q_2 - Q_1 X) z_2.

    Returns
    -------
    A~, B~, C~, W
    """
    import scipy.linalg

    cut = 2.0 * radius + np.finfo(float).tiny
    T, Q, sdim = scipy.linalg.schur(A, output="real", sort=lambda re, im: np.hypot(re, im) > cut)
    if sdim == A.shape[0] or sdim == 0 or np.min(np.abs(np.linalg.eigvals(T[:sdim, :sdim]))) \
            <= cut:
        raise SolveError("state-space model: the neutral (near-zero) roots cannot be separated "
                         "from the others for the Lyapunov solution")
    T11, T12, T22 = T[:sdim, :sdim], T[:sdim, sdim:], T[sdim:, sdim:]
    X = scipy.linalg.solve_sylvester(T11, -T22, T12)
    Q1, Q2 = Q[:, :sdim], Q[:, sdim:]
    return T11, (Q1.T + X @ Q2.T) @ B, C @ Q1, Q1


# --------------------------------------------------------------------------- simulation


PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
          1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
          33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0)
"""Coefficients of the [13/13] Pade approximant of exp (Higham 2005)."""
PADE13_THETA = 5.371920351148152
"""Largest 1-norm at which it is accurate to double precision without scaling (Higham 2005)."""


BALANCE_SWEEPS = 8
"""Sweeps of :func:`_balancing` at most (each rescales every state at once)."""
BALANCE_FROM = 10
"""Squarings from which :func:`expm` tries a balanced matrix. The squaring phase amplifies
the rounding of the result by about 2^s: below 2^10 (2e-13 of it) balancing would change
its bits (the open loop's 5-6 squarings) for no accuracy that matters, and the balancing
itself costs about five squarings."""


def _balancing(A) -> np.ndarray:
    """Return powers of 2, d, with D^-1 A D (D = diag(d)) of balanced row and column 1-norms.

    The diagonal similarity of LAPACK's ``dgebal`` without its permutations, every
    index rescaled at once in each sweep (row and column sums off the diagonal made
    about equal), at most ``BALANCE_SWEEPS`` of them; powers of 2, so that the scaling and
    its inverse are exact. An index whose row or column is zero keeps the scale 1.

    Parameters
    ----------
    A : ndarray, shape (n, n)

    Returns
    -------
    ndarray, shape (n,)
    """
    B = np.abs(A)
    B[np.diag_indices_from(B)] = 0.0
    e = np.zeros(B.shape[0])
    for _ in range(BALANCE_SWEEPS):
        c, r = B.sum(axis=0), B.sum(axis=1)
        ok = (c > 0) & (r > 0)
        step = np.zeros_like(e)
        step[ok] = np.round(0.5 * np.log2(r[ok] / c[ok]))
        if not step.any():
            break
        e += step
        f = np.exp2(step)
        B *= f[None, :] / f[:, None]
    return np.exp2(e)


def _squarings(norm: float) -> int:
    """Return the s with ``norm`` / 2^s <= ``PADE13_THETA`` (0 at most that norm)."""
    return max(0, int(np.ceil(np.log2(norm / PADE13_THETA)))) if norm > 0 else 0


def expm(A) -> np.ndarray:
    """Return the matrix exponential of A by scaling and squaring with the [13/13] Pade approximant.

    Higham's method (SIAM J. Matrix Anal. Appl. 26, 2005) at its highest degree alone:
    A / 2^s with ||A / 2^s||_1 <= ``PADE13_THETA``, the approximant (one solve), then s
    squarings; in numpy, so that a state-space discrete run imports no scipy (its
    import, about 0.4 s here, was a quarter of such a run). From ``BALANCE_FROM``
    squarings on, where a diagonal balancing (:func:`_balancing`, exact powers of 2)
    lowers s, exp(A) = D exp(D^-1 A D) D^-1 is computed from the balanced matrix: each
    squaring roughly doubles the rounding error of the result, and the GTA's closed loop
    (fast actuator and controller states beside the structure's: s = 18-19 unbalanced, 0
    balanced) lost up to 4.4e-6 of Phi and G to them (against a 30-digit exponential;
    balanced 4.3e-16).

    Parameters
    ----------
    A : ndarray, shape (n, n)

    Returns
    -------
    ndarray, shape (n, n)
    """
    A = np.asarray(A, float)
    s = _squarings(float(np.max(np.sum(np.abs(A), axis=0), initial=0.0)))
    if s >= BALANCE_FROM:
        d = _balancing(A)
        Ab = A / d[:, None] * d[None, :]
        sb = _squarings(float(np.max(np.sum(np.abs(Ab), axis=0))))
        if sb < s:
            return _expm_scaled(Ab, sb) * d[:, None] / d[None, :]
    return _expm_scaled(A, s)


def _expm_scaled(A, s: int) -> np.ndarray:
    """exp(A) from the [13/13] Pade approximant of A / 2^s and s squarings."""
    n = A.shape[0]
    X = A / 2.0**s
    b = PADE13
    eye = np.eye(n)
    X2 = X @ X
    X4 = X2 @ X2
    X6 = X4 @ X2
    U = X @ (X6 @ (b[13] * X6 + b[11] * X4 + b[9] * X2)
             + b[7] * X6 + b[5] * X4 + b[3] * X2 + b[1] * eye)
    V = X6 @ (b[12] * X6 + b[10] * X4 + b[8] * X2) + b[6] * X6 + b[4] * X4 + b[2] * X2 \
        + b[0] * eye
    F = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        F = F @ F
    return F


def discretize_foh(A, B, dt: float):
    """Exact discretisation of x' = A x + B u for u linear between samples.

    x_{k+1} = Phi x_k + G0 u_k + G1 u_{k+1}, from one matrix exponential of
    [[A, B, 0], [0, 0, I/dt], [0, 0, 0]] dt (first-order hold).

    Returns
    -------
    Phi : ndarray, shape (nx, nx)
    G0, G1 : ndarray, shape (nx, nu)
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    nx, nu = B.shape
    M = np.zeros((nx + 2 * nu, nx + 2 * nu))
    M[:nx, :nx] = A * dt
    M[:nx, nx:nx + nu] = B * dt
    M[nx:nx + nu, nx + nu:] = np.eye(nu)
    F = expm(M)
    Phi = F[:nx, :nx].copy()
    Ga = F[:nx, nx:nx + nu]        # int_0^h e^{As} ds B
    Gb = F[:nx, nx + nu:]          # int_0^h e^{As} (h - s)/h ds B
    # the free integrators' block of Phi (A is block triangular about them) is the
    # exponential of a nilpotent matrix, a finite sum: exactly the Jordan step, e.g.
    # [[1, h], [0, 1]] (the approximant leaves its unit diagonal 1 - eps)
    f = free_states(A)
    if f.size:
        Aff = A[np.ix_(f, f)] * dt
        if not np.any(np.linalg.matrix_power(Aff, f.size)):
            term = np.eye(f.size)
            E = term.copy()
            for k in range(1, f.size):
                term = term @ Aff / k
                E += term
            Phi[np.ix_(f, f)] = E
    return Phi, Ga - Gb, Gb


SIM_BLOCK = 512
"""Time steps per block of the simulation: states and drive terms live one block at a time."""


def _simulate_batch(ss: StateSpaceModel, dt: float, U, x_init=None, disc=None,
                    keep_states: bool = False):
    """Return the outputs (and optionally states) for inputs U (nt, nu, nb), stepped densely.

    The dense recursion: the reference of the modal evaluation (:func:`_batch_outputs`)
    and the path of an ill-conditioned modal basis.

    Returns
    -------
    X : ndarray, shape (nt, nx, nb), or None without ``keep_states``
    Y : ndarray, shape (nt, ny, nb)
    x_last : ndarray, shape (nx, nb)
        The state at the last step (to continue the simulation from).
    """
    Phi, G0, G1 = disc if disc is not None else discretize_foh(ss.A, ss.B, dt)
    nt, _, nb = U.shape
    nx = ss.nx
    X = np.empty((nt, nx, nb)) if keep_states else None
    Y = np.empty((nt, ss.ny, nb))
    # blocks keep memory at O(block) and every product but the recursion in BLAS
    Xb = np.empty((min(SIM_BLOCK, nt), nx, nb))
    x = np.zeros((nx, nb)) if x_init is None else np.broadcast_to(x_init, (nx, nb))
    for a in range(0, nt, SIM_BLOCK):
        b = min(a + SIM_BLOCK, nt)
        Xb[0] = x
        if b - a > 1:
            drive = _apply(G0, U[a:b - 1]) + _apply(G1, U[a + 1:b])
            for i in range(b - a - 1):
                np.matmul(Phi, Xb[i], out=Xb[i + 1])
                Xb[i + 1] += drive[i]
        Y[a:b] = _apply(ss.C, Xb[:b - a]) + _apply(ss.D, U[a:b])
        if keep_states:
            X[a:b] = Xb[:b - a]
        x = Xb[b - a - 1].copy()
        if b < nt:  # the step into the next block
            x = Phi @ x + G0 @ U[b - 1] + G1 @ U[b]
    return X, Y, x


def _apply(M, Z):
    """M (p, q) applied to every Z[t] (q, nb): (nt, p, nb)."""
    return np.ascontiguousarray(np.tensordot(M, Z, axes=([1], [1])).transpose(1, 0, 2))


def simulate(ss: StateSpaceModel, t, u, x_init=None):
    """Time response to inputs given at uniformly spaced times (first-order hold, exact).

    Parameters
    ----------
    ss : StateSpaceModel
    t : array_like, shape (nt,)
        Uniform times, s.
    u : array_like, shape (nt, nu)
        Inputs at t, linear in between.
    x_init : array_like, shape (nx,), optional
        State at t[0] (default 0).

    Returns
    -------
    x : ndarray, shape (nt, nx)
    y : ndarray, shape (nt, ny)
    """
    t = np.asarray(t, float)
    u = np.asarray(u, float)
    dt = float(t[1] - t[0])
    if np.max(np.abs(np.diff(t) - dt)) > 1e-9 * abs(dt):
        raise ValueError("simulate needs uniformly spaced times")
    x0 = None if x_init is None else np.asarray(x_init, float)[:, None]
    X, Y, _ = _simulate_batch(ss, dt, u[:, :, None], x0, keep_states=True)
    return X[:, :, 0], Y[:, :, 0]


def _one_minus_cosine_and_rate(t, gradient_m, amplitude_mps, V):
    """Return the 1-cos gust velocity and its rate at t: two arrays of t's shape, m/s and m/s^2.

    The velocity is :func:`gustloads.gusts.one_minus_cosine`'s, bit for bit; the rate
    (U/2) (2 pi / tau) sin(2 pi t / tau) on the same support, from the same phase.
    """
    tau = 2 * gradient_m / V
    half = 0.5 * amplitude_mps
    return _profile_and_rate(np.asarray(t, float), tau, half, half * (2 * np.pi / tau))


# --------------------------------------------------------------------------- high level


@dataclass(frozen=True)
class DiscreteRun:
    """Result of :func:`state_space_discrete` or :func:`hybrid_discrete`.

    Attributes
    ----------
    responses : list of DiscreteResponse
        One per gust, in input order; ``.peaks`` on the solver's outputs.
    system : StateSpaceModel
        The simulated model (after delay filters, if any).
    rfa : RationalApproximation
    dt : float
        Time step, s.
    warnings : tuple of str
    n_frf : int
        Frequency-domain evaluations (0 for the rational model, 1 per gust
        group for the hybrid forcing).
    n_extrapolated : int
    """

    responses: list
    system: StateSpaceModel
    rfa: RationalApproximation
    dt: float
    warnings: tuple[str, ...] = ()
    n_frf: int = 0
    n_extrapolated: int = 0


@dataclass(frozen=True)
class ContinuousRun:
    """Result of :func:`lyapunov_continuous`.

    Attributes
    ----------
    stats : list of Turbulence
        One per gust; n0 is inf for outputs whose rate has a white-noise part.
    covariance : list of ndarray, shape (ny, ny)
        Output covariance per gust (correlated loads); drifting outputs NaN.
    system : StateSpaceModel
        Model with the delay filters, before the gust filter.
    rfa : RationalApproximation
    filters : list of dict
        Per gust: ``spectrum``, ``order`` and, for von Karman, the fit's accuracy.
    warnings : tuple of str
    """

    stats: list
    covariance: list
    system: StateSpaceModel
    rfa: RationalApproximation
    filters: list = field(default_factory=list)
    warnings: tuple[str, ...] = ()


def _rfa(model, flight, rfa, rfa_settings, mach_tolerance, gust_columns=True):
    if rfa is not None:
        return rfa
    aero = model.aero_for_mach(flight.aero_set_mach, mach_tolerance)
    return fit_model(model, aero.mach, rfa_settings or RfaSettings(), gust_columns=gust_columns,
                     mach_tolerance=mach_tolerance)


def _fmax_hz(model, flight, settings, mach_tolerance):
    aero = model.aero_for_mach(flight.aero_set_mach, mach_tolerance)
    return default_fmax_hz(settings.fmax_hz, model, aero, flight.tas_mps)


def _default_dt(model, flight, gusts, settings, mach_tolerance, fmax_hz=None):
    """Return the default time step of a batch of gusts, s.

    ``fmax_hz``: :func:`_fmax_hz` of the model, flight and settings when known (one value
    for every gust of a run).
    """
    V = flight.tas_mps
    tau = min(2 * g.gradient_m / V for g in gusts)
    if fmax_hz is None:
        fmax_hz = _fmax_hz(model, flight, settings, mach_tolerance)
    return min(tau / STEPS_PER_GUST, 1.0 / (STEPS_PER_FMAX_PERIOD * fmax_hz))


EXTREMES_BLOCK = 1 << 17
"""Samples (rows x read steps) of one block of histories in :func:`_extremes`: their read
steps gathered into a contiguous 1 MB block (in cache), then its argmax and argmin."""


def _extremes(Y, zeros_to: int = 0, left_out=()) -> tuple[np.ndarray, np.ndarray]:
    """Return the step of each history's largest and of its smallest sample, Y (rows, nb, n).

    (imax, imin), each (rows, nb): numpy's argmax and argmin along time, the first of equal
    values (and the first NaN), bit for bit those of the full histories. The steps the
    modal evaluation left out (``state["left_out"]``: not written, in every gust) are
    provably no extreme of any history, nor a neighbour of one
    (:func:`gustloads.modal.free_response`), so the extremes and their neighbours are
    those of the full response.

    Parameters
    ----------
    Y : ndarray, shape (rows, nb, n)
    zeros_to : int
        Every sample before this step is 0 (the steps before the inputs): read as one, at
        step 0.
    left_out : sequence of (int, int)
        Ranges [first, stop) of steps, in order, that hold no first extreme of any history
        (the modal evaluation's): not read. Otherwise (and with ``zeros_to`` 0) the
        histories are read where they lie, no copy.
    """
    return _search(Y, zeros_to, left_out)[0]


def _search(Y, zeros_to: int = 0, left_out=(), tail_from: int | None = None):
    """Return :func:`_extremes` and, from the same reading, the tail's largest and least sample.

    ``tail_from`` (None: no tail): the first step of the tail, whose largest and least
    sample of each history (np.max and np.min of ``Y[:, :, tail_from:]``, bit for bit) are
    returned as (hi, lo), each (rows, nb), else None. The tail is read as a segment of its
    own (gathered apart from the earlier steps), its argmax and argmin those of the whole
    history where they come first: the tail ratio (:func:`_tails`) then takes no pass of
    its own over the histories. Tail steps must all be read (none before ``zeros_to`` or
    left out), else the tail is reduced where it lies.

    Returns
    -------
    (imax, imin), and (hi, lo) or None
    """
    rows, nb, n = Y.shape
    flat = Y.reshape(rows * nb, n)
    R = rows * nb
    spans, a = [], zeros_to
    for first, stop in left_out:
        if first > a:
            spans.append((a, first))
        a = max(a, stop)
    if a < n:
        spans.append((a, n))
    tail = tail_from is not None and tail_from < n
    if tail and not (zeros_to <= tail_from and spans and spans[-1][0] <= tail_from
                     and spans[-1][1] == n):
        # (a tail step not read: reduced where it lies, as the histories hold it; the
        # extremes from the steps read alone)
        end = Y[:, :, tail_from:]
        return _search(Y, zeros_to, left_out)[0], (np.max(end, axis=2), np.min(end, axis=2))
    if spans == [(0, n)] and not tail:
        return (np.argmax(flat, axis=1).reshape(rows, nb),
                np.argmin(flat, axis=1).reshape(rows, nb)), None
    if tail:  # the read steps before the tail, and the tail [tail_from, n)
        spans[-1] = (spans[-1][0], tail_from)
        spans = [(a, b) for a, b in spans if b > a]
    ext = np.zeros((2, R), np.intp)
    if spans:
        starts, ends = np.array(spans).T
        ends_in = np.cumsum(ends - starts)  # each span's end in the gathered steps
        shift = starts - (ends_in - (ends - starts))  # gathered position -> step
        read = int(ends_in[-1])
    else:
        read = 0
    q = n - tail_from if tail else 0
    k = max(1, EXTREMES_BLOCK // max(read + q, 1))
    ends_t = np.zeros((2, R), np.intp) if tail else None  # the tail's argmax, argmin
    for r0 in range(0, R, k):
        r1 = min(R, r0 + k)
        if read:
            blk = np.concatenate([flat[r0:r1, a:b] for a, b in spans], axis=1)
            for out, pick in ((ext[0], np.argmax), (ext[1], np.argmin)):
                i = pick(blk, axis=1)
                out[r0:r1] = i + shift[np.searchsorted(ends_in, i, side="right")]
        if tail:
            blk = flat[r0:r1, tail_from:].copy()
            ends_t[0, r0:r1] = np.argmax(blk, axis=1)
            ends_t[1, r0:r1] = np.argmin(blk, axis=1)
    every = np.arange(R)
    hl = None
    if tail:
        ends_t += tail_from
        hl = flat[every, ends_t[0]], flat[every, ends_t[1]]
        if read:
            # the tail's extreme where it is beyond the earlier steps' (a NaN first there)
            for j, later in ((0, np.greater), (1, np.less)):
                v = flat[every, ext[j]]
                take = later(hl[j], v) | (np.isnan(hl[j]) & ~np.isnan(v))
                ext[j] = np.where(take, ends_t[j], ext[j])
        else:
            ext[...] = ends_t
    if zeros_to:
        # the zeros come first: theirs where nothing after is beyond 0 (NaN is)
        for j, sign in ((0, 1.0), (1, -1.0)):
            v = sign * flat[every, ext[j]]
            ext[j] = np.where(v <= 0.0, 0, ext[j])
    if hl is not None:
        # np.max's own sample where the largest is 0 (or NaN): which of +0 and -0 it
        # returns is its own, not the first's
        hi, lo = hl
        for v, reduce in ((hi, np.max), (lo, np.min)):
            odd = np.flatnonzero(~(v != 0.0))
            if odd.size:
                v[odd] = reduce(flat[odd, tail_from:], axis=1)
        hl = hi.reshape(rows, nb), lo.reshape(rows, nb)
    return (ext[0].reshape(rows, nb), ext[1].reshape(rows, nb)), hl


def _tails(Y, valid, ext, tail):
    """Return each gust's largest |y| over the last tenth over its largest |y| (valid outputs).

    Y (ny, nb, nt) -> (nb,): the whole batch at once, each history contiguous in time, its
    largest |y| read at its extremes ``ext`` (:func:`_extremes`), those over the last tenth
    from ``tail``, their largest and least samples ((hi, lo) from :func:`_search`), taken
    over every row and the valid ones kept (no copy of Y).
    """
    nb = Y.shape[1]
    if not valid.any():
        return np.zeros(nb)
    imax, imin = ext
    top = np.maximum(np.take_along_axis(Y, imax[:, :, None], 2)[:, :, 0],
                     -np.take_along_axis(Y, imin[:, :, None], 2)[:, :, 0])[valid]
    tail = np.maximum(tail[0], -tail[1])[valid]
    return np.max(tail / np.maximum(top, np.finfo(float).tiny), axis=0)


def _refined(Y, i, t, sign: float):
    """:func:`gustloads.stats.peaks`' parabolic refinement of the extremes at steps i, in place.

    Y (rows, nb, n), i (rows, nb); ``sign`` -1 for the minima (stats.peaks refines those of
    -y: the same arithmetic on the three samples negated, exactly, so the values and times
    are bitwise its own without negating Y). Returns (values, times), each (rows, nb).
    The three samples of every history in one gather (:func:`_around`).
    """
    n = Y.shape[2]
    dt = t[1] - t[0]
    ok = (i > 0) & (i < n - 1)
    y = _around(Y, i)
    if sign < 0:
        y = -y
    y0, y1, y2 = y[0], y[1], y[2]
    den = y0 - 2 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(ok & (den != 0), 0.5 * (y0 - y2) / den, 0.0)
    d = np.clip(d, -0.5, 0.5)
    val = y1 - 0.25 * (y0 - y2) * d
    return sign * val, t[i] + d * dt


_NEIGHBOURS = np.array([-1, 0, 1]).reshape(3, 1, 1)


def _around(Y, i) -> np.ndarray:
    """Return the samples of Y (rows, nb, n) at steps i - 1, i and i + 1 (clipped to the history).

    i (rows, ...) indexes each history's steps (the trailing axes over the gusts, nb of
    them, or m instants by nb gusts); the result is (3, rows, ...), one gather of Y where it
    lies (no copy of Y).
    """
    rows, nb, n = Y.shape
    j = i[None] + _NEIGHBOURS.reshape((3,) + (1,) * i.ndim)
    np.clip(j, 0, n - 1, out=j)
    r = np.arange(rows).reshape((1, rows) + (1,) * (i.ndim - 1))
    g = np.arange(nb).reshape((1,) * i.ndim + (nb,))
    return Y[r, g, j]


WINDOW_MEMORY_BYTES = 2 * 2**30
"""Working memory (bytes, as :func:`_window_bytes` estimates it) a batch's window may take in
the state-space and hybrid methods: their window doublings stop short of it, and the
cases then carry the "has not decayed" warning with the window reached (a runaway hybrid
window once had the kernel kill the process at 24 GB)."""


def _window_bytes(ss, nb: int, n: int, driven: int) -> float:
    """Return the working memory of a batch's window of n steps, ``driven`` of them with inputs.

    Per driven step, the FFT convolution's impulse responses (``h`` and the first step's
    ``h0``), their zero-padded copy and spectrum (about twice as long): 6 x 8 bytes per
    output and input that drives a state (the others are a feed-through); the powers of
    phi of :func:`gustloads.modal.state_at` (16 bytes per state) and the inputs. Per step,
    the outputs, their searched copy and the peak search's work (3 x 8 bytes per output
    and gust). An upper bound for the dense recursion too.

    Parameters
    ----------
    ss : StateSpaceModel
    nb : int
        Gusts of the batch.
    n, driven : int
        Steps of the window, and of them the steps the inputs drive.
    """
    nd = int(np.count_nonzero(np.any(ss.B != 0, axis=0)))
    return 8.0 * (driven * (6 * ss.ny * nd + 2 * ss.nx + ss.nu * nb) + 3 * n * ss.ny * nb)


def _scratch(name: str, shape: tuple, dtype) -> np.ndarray:
    """Return this thread's reused buffer ``name`` (:func:`gustloads.buffers.scratch`), 4 kB pages.

    The state-space batches' buffers (histories, inputs, the convolution's, 1-47 MB) are
    made once per thread and process, and their first touch is the process's: numpy asks
    the kernel for transparent huge pages for arrays of 4 MB or more, and on this VM a
    fresh huge page's first touch costs 0.17-0.32 s in some runs (the backing, not
    compaction), 4 kB pages a steady 0.45 ms per MB. A new buffer here is an anonymous
    mapping of its own (:func:`gustloads.buffers.unpaged`), never madvised for huge pages.
    """
    return scratch(name, shape, dtype, alloc=unpaged)


CONV_BLOCK_ELEMENTS = 1 << 22
"""Transform samples (series x transform length) of one block of gusts in
:func:`_convolved_outputs`: 64 MB of complex spectra at a time."""

CONV_GUSTS = 8
"""Gusts of one block of :func:`_convolved_outputs` at most: its padded inputs, their spectra
and the per-frequency products (4-6 MB for the GTA's 40-gust batches at N = 5400, against
26-30 MB for the whole batch at once) are this thread's reused buffers, whose first touch
costs a fresh process about 1 ms per MB on this VM. Bit for bit the products of the batch's
blocks of ``CONV_BLOCK_ELEMENTS`` (the whole batch at the GTA's sizes), as measured with this
OpenBLAS build (0.3.31, Haswell kernels): its zgemm rounds each gust column as in its group
of 4 from the block's first column (so blocks of a multiple of 4 split a product bitwise, and
a block's remainder of 2-7 columns is rounded as that product's remainder), and numpy's
matmul of a single column is zgemv, which rounds otherwise: no block is left one gust
(:func:`_gust_blocks`). The transforms are per series, the same at any block size. Larger
blocks (16, 20, 40: bitwise too) make fewer zgemm calls (21 M instructions fewer a GTA sweep
at 16) but fault in 1.5-5.9 k more fresh pages, which a process's first run pays."""


def _gust_blocks(nb: int, step: int) -> list[slice]:
    """Return the blocks of gusts of :func:`_convolved_outputs`, slices of range(nb).

    ``step`` gusts at a time (the memory bound), each split into ``CONV_GUSTS`` from its
    start, a last part of one gust joined to the one before.
    """
    out = []
    for b0 in range(0, nb, step):
        b1 = min(nb, b0 + step)
        starts = list(range(b0, b1, CONV_GUSTS))
        if len(starts) > 1 and b1 - starts[-1] == 1:
            starts.pop()  # (one gust alone: zgemv, not the block's zgemm rounding)
        out += [slice(a, b) for a, b in zip(starts, starts[1:] + [b1])]
    return out



def _convolved_outputs(h, U, n_out: int, h0=None, out=None, nonzero=None) -> np.ndarray:
    """Return the outputs of the recursion from rest, by FFT convolution with its impulse response.

    Linear (not circular) convolution: the transform length covers n_out plus the
    inputs' non-zero span, so no sample before n_out wraps. The result differs from
    the recursion by the transform's rounding (about eps log2(N) relative).

    Parameters
    ----------
    h : ndarray, shape (ny, nu, >= n_out)
        :func:`gustloads.modal.impulse_response`.
    U : ndarray, shape (nt, nu, nb), nt <= n_out
        Inputs at the steps (zero after the last).
    n_out : int
    h0 : ndarray, shape (ny, nu, >= n_out), optional
        The response to the first input (``first_step=True``), needed when U[0] != 0.
    out : ndarray, shape (ny, nb, L), L >= n_out, optional
        Where to write the outputs (e.g. a view of longer histories, each contiguous in
        time): the inverse transform is written there if L covers its length (its samples
        from n_out on are then the transform's, to be overwritten), else copied.
    nonzero : ndarray, shape (nt,), bool, optional
        The steps at which some input is not zero, if known (else found from U).

    Returns
    -------
    ndarray, shape (ny, nb, n_out)
        Each history contiguous in time (a view of ``out`` if given, else of a longer
        buffer where transformed).
    """
    ny, nu = h.shape[:2]
    nb = U.shape[2]
    if nonzero is None:
        nonzero = np.any(U != 0, axis=(1, 2))
    first = bool(nonzero[0])
    if first and h0 is None:
        raise ValueError("_convolved_outputs: inputs at the first step need h0")
    active = np.flatnonzero(nonzero[1:]) + 1
    if not active.size or not ny:
        Y = np.zeros((ny, nb, n_out)) if out is None else out[:, :, :n_out]
        Y[...] = 0.0
    else:
        k1 = min(int(active[-1]) + 1, n_out)  # the inputs' span: zero from k1 on
        N = fast_length(n_out + k1)
        nf = N // 2 + 1
        # (frequency, output, input) and (frequency, input, gust): one matrix product per
        # frequency (BLAS). The transforms read arrays zero-padded here (numpy's rfft pads
        # a shorter input 3-10 times slower than it transforms; the same transform, bit
        # for bit), the inputs' along their time axis, so that their spectra come out
        # frequency first. The work arrays are this thread's reused buffers (their pages
        # faulted in once per process, 4 kB ones: _scratch), as few fresh MB as their
        # lifetimes allow: the padded impulse responses lie where the products go later
        # (some 7.9 MB for the GTA's 40-gust batches at N = 4500, 11.7 MB before)
        step = max(1, CONV_BLOCK_ELEMENTS // (max(ny, nu) * N))
        blocks = _gust_blocks(nb, step)
        gmax = max(sl.stop - sl.start for sl in blocks)
        work = _scratch("conv_yf", (max(2 * nf * ny * gmax, ny * nu * N),), float)
        hp = work[:ny * nu * N].reshape(ny, nu, N)
        hp[:, :, :n_out] = h[:, :, :n_out]
        hp[:, :, n_out:] = 0.0
        # (the spectra written frequency first: the same transform as of a contiguous
        # output then transposed, without that copy or its buffer)
        Hf = _scratch("conv_hf", (nf, ny, nu), complex)
        np.fft.rfft(hp, axis=-1, out=Hf.transpose(1, 2, 0))
        # the inverse written where the result lies (its first n_out samples the outputs),
        # along the products' frequency axis into each history's contiguous samples
        # (the same transform as of the histories' transposed spectra, without that copy)
        direct = out is not None and out.shape[2] >= N
        Yt = out[:, :, :N] if direct else np.empty((ny, nb, N))
        # the padded inputs: their zeros (the first step, h0 below, and from k1 on) written
        # once for all blocks, a shorter block the first columns
        Upad = _scratch("conv_u", (N, nu, gmax), float)
        Upad[0] = 0.0
        Upad[k1:] = 0.0
        for sl in blocks:
            g = sl.stop - sl.start
            Up = Upad[:, :, :g]
            Up[1:k1] = U[1:k1, :, sl]
            Uf = np.fft.rfft(Up, axis=0, out=_scratch("conv_uf", (nf, nu, g), complex))
            # the products into a contiguous (F, ny, g) array (BLAS: into a transposed
            # layout numpy's matmul takes its own loop, 3x slower)
            Yf = np.matmul(Hf, Uf, out=work[:2 * nf * ny * g].view(complex).reshape(nf, ny, g))
            np.fft.irfft(Yf, n=N, axis=0, out=Yt[:, sl].transpose(2, 0, 1))
        Y = Yt[:, :, :n_out]
        if out is not None and not direct:
            out[:, :, :n_out] = Y
            Y = out[:, :, :n_out]
    if first:
        Y += np.einsum("yuk,ub->ybk", h0[:, :, :n_out], U[0])
    return Y


def _modal_outputs(rec, C, D, U, n_out: int, state: dict, every_sample: bool = True,
                   out=None) -> np.ndarray:
    """Return the outputs (ny, nb, n_out) of the modal recursion from rest for inputs U.

    The inputs are zero after U's nt steps, and the step after the window carries no
    drive (the recursion continued from its last state with zero input, as the dense
    branch of :func:`_batch_outputs` continues it). Before the inputs start every state
    is 0; over the driven steps [s0, kd] (the last state an input reaches) the outputs
    are the impulse response's FFT convolution with the inputs (linear, over those
    steps alone); from kd on they are the free response of the state at kd
    (:func:`gustloads.modal.free_response`: one product of modal weights and powers of
    phi), that state from the powers and the inputs (:func:`gustloads.modal.state_at`)
    and, where an output reads a free integrator, the free states from the convolution
    (as extra outputs). ``state`` keeps the driven part for a longer window, and under
    ``"left_out"`` the steps (first, stop) left out in every gust (:func:`_extremes`).

    Without ``every_sample``, a gust whose outputs all stay provably inside their extremes
    so far over a block of the free response is left out there (zeros, but for the
    neighbours of the block's ends: :func:`gustloads.modal.free_response`), before the
    last tenth of the window (the tail ratio's): the extremes, the samples a peak's
    refinement and a correlated instant read, and the tail are the full response's. The
    steps left out in every gust (``state["left_out"]``) are not written at all: no one
    reads them (their pages of a reused ``out`` are not even touched).
    """
    nt, _, nb = U.shape
    ny = C.shape[0]
    if "driven" not in state:
        steps = np.any(U != 0, axis=2)  # (nt, nu): the inputs not zero at each step
        act = np.flatnonzero(np.any(steps, axis=1))
        if not act.size or not ny:
            state["driven"] = None
        else:
            s0 = max(int(act[0]) - 1, 0)  # x_s0 = 0: no drive before it
            kd = min(int(act[-1]) + 1, nt - 1)  # x_kd: the last state with a drive
            m = kd - s0 + 1
            nf = rec.free.size
            free_read = nf > 0 and bool(np.any(C[:, rec.free]))
            # the free states as extra outputs where an output reads them
            Cx = np.vstack([C, np.eye(C.shape[1])[rec.free]]) if free_read else C
            Dx = np.vstack([D, np.zeros((nf, D.shape[1]))]) if free_read else D
            Us = U[s0:kd + 1]
            # the cluster blocks' output powers, built once for the impulse responses and
            # the free response (the same rows where no free state is read)
            # (into this thread's kept buffer: the table lives as long as this batch's state)
            m0 = min(POWER_BLOCK, max(m - 1, n_out - kd, 1))
            powers = (block_powers(rec, C[:, rec.rest] @ rec.T, m0,
                                   out=_scratch("statespace_block_powers", (ny, rec.nk, m0),
                                                float))
                      if rec.blocks and not free_read else None)
            # inputs that drive no state (the hybrid's output forcing g_y but for the
            # sensors') are a feed-through alone: D u, no convolution
            drives = (np.any(rec.G0 != 0, axis=0) | np.any(rec.G1 != 0, axis=0)
                      | np.any(rec.G0_f != 0, axis=0) | np.any(rec.G1_f != 0, axis=0)
                      | np.any(rec.H0 != 0, axis=0) | np.any(rec.H1 != 0, axis=0))
            dyn, fed = np.flatnonzero(drives), np.flatnonzero(~drives & np.any(Dx != 0, axis=0))
            if dyn.size:
                # (a range of inputs, as a zone's pairs are: a view, no copy)
                Ud = (Us[:, dyn[0]:dyn[-1] + 1] if dyn[-1] - dyn[0] + 1 == dyn.size
                      else Us[:, dyn])
                live = np.any(steps[s0:kd + 1, dyn], axis=1)
                h = impulse_response(rec, Cx, Dx, m, inputs=dyn, powers=powers)
                h0 = (impulse_response(rec, Cx, Dx, m, first_step=True, inputs=dyn,
                                       powers=powers) if live[0] else None)
                # written where the histories lie (the driven steps' own samples), unless
                # the free states are extra rows
                home = None if free_read else out
                Yd = _convolved_outputs(h, Ud, m, h0,
                                        out=None if home is None else home[:, :, s0:],
                                        nonzero=live)
                state["driven_in"] = home
            else:
                Yd = np.zeros((Cx.shape[0], nb, m))
            if fed.size:
                Yd += np.tensordot(Dx[:, fed], Us[:, fed], axes=([1], [1])).transpose(0, 2, 1)
            xf = Yd[ny:, :, -1] if free_read else np.zeros((nf, nb))
            state["driven"] = (s0, kd, Yd[:ny], state_at(rec, Us), xf, powers)
    if state["driven"] is None:
        return np.zeros((ny, nb, n_out))
    s0, kd, Yd, z, xf, powers = state["driven"]
    Y = np.empty((ny, nb, n_out)) if out is None else out
    # the driven samples are in place where this call's convolution wrote them into
    # ``out``; a longer window's call (into the same reused buffer, reshaped) keeps them
    # apart first
    inplace = state.get("driven_in") is not None and state["driven_in"] is out
    if state.get("driven_in") is not None and not inplace:
        Yd = Yd.copy()
        state["driven"], state["driven_in"] = (s0, kd, Yd, z, xf, powers), None
    Y[:, :, :s0] = 0.0
    if kd + 1 < n_out:
        # each output's largest |value| over the driven steps: its scale for leaving out
        # the modes that have decayed below DECAY_TOL of it; the free response from x_kd
        # written in place (its first sample, x_kd itself, then the convolution's)
        # (max |y| = max(max y, -min y) exactly: two reductions, no |Yd| temporary)
        hi, lo = np.max(Yd, axis=2), np.min(Yd, axis=2)
        scale = np.maximum(hi, -lo)
        extremes = None
        if not every_sample:
            # the samples so far: the zeros before the inputs, the driven ones
            if s0 > 0:
                hi, lo = np.maximum(hi, 0.0), np.minimum(lo, 0.0)
            extremes = (hi, lo)
        left: list = []
        calm: list = []
        last = Yd[:, :, -1].copy() if inplace else None  # (x_kd's sample: the convolution's)
        # (the steps left out in every gust stay unwritten: nothing reads them, _extremes)
        free_response(rec, C, z, xf, n_out - kd, scale, out=Y[:, :, kd:], extremes=extremes,
                      exact_from=int(0.9 * n_out) - kd, left_out=left, powers=powers,
                      zero_left_out=False, no_extreme=calm)
        state["left_out"] = [(kd + a, kd + b) for a, b in left]
        # (x_kd's sample is the convolution's, not the free response's: read)
        state["no_extreme"] = [(kd + max(a, 1), kd + b) for a, b in calm]
        if inplace:
            Y[:, :, kd] = last
    else:
        state["left_out"], state["no_extreme"] = [], []
    if not inplace:
        Y[:, :, s0:kd + 1] = Yd
    return Y


def _batch_outputs(ss, dt, rows, U, n_out, disc, modal, state, every_sample=True, out=None):
    """Return outputs ``rows`` of ``ss``, (len(rows), nb, n_out), for inputs U, from rest.

    U (nt, nu, nb), nt <= n_out: the inputs at the first nt steps, zero after them.

    Modal: the driven steps by the impulse response's FFT convolution, then the free
    response (:func:`_modal_outputs`; without ``every_sample``, its provably quiet blocks
    left out). Dense (``modal`` None, the reference): the recursion, every sample,
    continued from ``state`` (a dict holding the outputs so far and the last state) when
    n_out grows. ``out``: where the modal branch writes them (shape (len(rows), nb, n_out)).
    """
    C, D = ss.C[rows], ss.D[rows]
    if modal is not None:
        return _modal_outputs(modal, C, D, U, n_out, state, every_sample, out)
    sim = dataclasses.replace(ss, C=C, D=D, output_names=tuple(ss.output_names[i] for i in rows),
                              output_units=tuple(ss.output_units[i] for i in rows))
    if not state:
        if U.shape[0] < n_out:  # (U may end after its last input: zeros to n_out)
            U = np.concatenate([U, np.zeros((n_out - U.shape[0],) + U.shape[1:])])
        _, Y, x_last = _simulate_batch(sim, dt, U, disc=disc)
        Y = np.ascontiguousarray(Y.transpose(1, 2, 0))
    else:  # the inputs are over: continue from the last state with zero input
        n_more = n_out - state["Y"].shape[2]
        Ue = np.zeros((n_more + 1, ss.nu, U.shape[2]))
        _, Ye, x_last = _simulate_batch(sim, dt, Ue, x_init=state["x"], disc=disc)
        Y = np.concatenate([state["Y"], Ye[1:].transpose(1, 2, 0)], axis=2)
    state.update(Y=Y, x=x_last)
    return Y


def _values_at(t, Y, w, instants):
    """Return the outputs and the gust velocity at given instants, every gust at once.

    :func:`gustloads.correlated.sample_at` (the peak refinement's parabola through the
    three samples about the nearest one; the sample itself at the first and last; NaN
    for a NaN instant), the same arithmetic on the batch's histories where they lie.

    Parameters
    ----------
    t : ndarray, shape (n,)
    Y : ndarray, shape (rows, nb, n)
    w : ndarray, shape (n, nb)
    instants : ndarray, shape (m, nb)

    Returns
    -------
    ndarray, shape (rows, m, nb), and ndarray, shape (m, nb)
    """
    n = t.size
    dt = t[1] - t[0]
    good = np.isfinite(instants)
    x = np.where(good, (instants - t[0]) / dt, 0.0)
    i = np.clip(np.rint(x).astype(np.int64), 0, n - 1)
    interior = (i > 0) & (i < n - 1)
    d = np.where(interior, (instants - t[i]) / dt, 0.0)
    im, ip = np.clip(i - 1, 0, n - 1), np.clip(i + 1, 0, n - 1)
    g = np.arange(instants.shape[1])[None, :]
    res = []
    for y0, y1, y2 in ((Y[:, g, im], Y[:, g, i], Y[:, g, ip]), (w[im, g], w[i, g], w[ip, g])):
        v = y1 + 0.5 * d * (y2 - y0) + 0.5 * d * d * (y0 - 2.0 * y1 + y2)
        v[..., ~good] = np.nan
        res.append(v)
    return res[0], res[1]


def _histories(n_rows: int, nb: int, n: int, modal):
    """Return where :func:`_run_batch` has the modal branch write a batch's histories.

    Shape (n_rows, nb, n), contents undefined: this thread's reused buffer
    (:func:`gustloads.buffers.scratch`), so that the pages of some 36 MB per batch (above
    glibc's 32 MiB threshold: a fresh mapping each time) are not faulted in and zeroed
    again for every batch; None (a fresh array) for the dense recursion, whose histories
    the next window's call extends. The histories never leave :func:`_run_batch` (its
    responses copy what they keep), and a longer window's call computes every sample anew.
    """
    return None if modal is None else _scratch("statespace_histories", (n_rows, nb, n), float)


def _known(state: dict, tail_from: int) -> tuple[int, list]:
    """Return what :func:`_search` need not read of :func:`_batch_outputs`' histories.

    The step before which every sample is 0 (the modal branch's first driven step), and,
    in order, the steps it left out in every gust and those of its computed blocks that
    hold no first extreme (``state["no_extreme"]``, :func:`gustloads.modal.free_response`)
    before ``tail_from`` (the tail is read for its ratio); (0, []) for the dense recursion.
    """
    driven = state.get("driven")
    calm = [(a, min(b, tail_from)) for a, b in state.get("no_extreme", []) if a < tail_from]
    return (driven[0] if driven else 0), sorted(state.get("left_out", []) + calm)


def _run_batch(ss, dt, t, U, drift, keep_time, w_case, shared=None, deck_window=None):
    """Simulate, extend while not decayed, and turn into DiscreteResponse objects.

    Only the outputs that read something are simulated; the last output, the gust
    velocity at x0, is its exact profile, and the others are exactly zero. The window
    doubles (zero input) while a response exceeds ``TAIL_TOLERANCE`` of its peak over the
    last tenth, up to ``MAX_WINDOW_DOUBLINGS`` times and within ``WINDOW_MEMORY_BYTES``.
    U (nt', nu, nb): the inputs at the first nt' <= t.size steps, zero after them.
    ``shared`` (a dict of one system's batches, or None): its "modal" the first batch's modal
    form with a block form, set here when not yet there, reused where it fits.
    ``deck_window``: the window the deck fixed (``solver.time_window_s``, s), or None: going
    past it is recorded in the warnings (the frequency domain keeps such a window, and warns).
    """
    disc = discretize_foh(ss.A, ss.B, dt)
    # (a closed loop, with actuator or controller states: the block form first, its
    # eigenvectors being too ill-conditioned for the diagonal one)
    closed = any(name.startswith(("actuator", "controller")) for name in ss.state_names)
    # (None: the dense recursion; ``shared``: the first block form of this system's batches,
    # reused at this step where it fits)
    modal = modal_recursion(ss.A, *disc, dt, blocks_first=closed,
                            like=None if shared is None else shared.get("modal"))
    if shared is not None and modal is not None and modal.form is not None:
        shared.setdefault("modal", modal)
    valid = ~drift.copy()
    valid[-1] = False
    ny, nb = ss.ny, U.shape[2]
    live = np.any(ss.C != 0, axis=1) | np.any(ss.D != 0, axis=1)
    live[-1] = False
    rows = np.flatnonzero(live)
    state: dict = {}
    n = t.size
    Y = _batch_outputs(ss, dt, rows, U, n, disc, modal, state, keep_time,
                       _histories(rows.size, nb, n, modal))
    warnings = []
    # the peak search and the tail ratio read Y where it lies: the steps the modal
    # evaluation left out in some gusts are zeros that are provably no extreme, those
    # left out in every gust are not written, nor read, and neither are its computed
    # blocks that stay within the extremes so far (before the tail)
    ext, tail = _search(Y, *_known(state, int(0.9 * n)), int(0.9 * n))
    tails = _tails(Y, valid[rows], ext, tail)
    why = f"{MAX_WINDOW_DOUBLINGS} doublings"
    driven = None
    n0 = n  # the window asked for
    for _ in range(MAX_WINDOW_DOUBLINGS):
        if float(np.max(tails)) <= TAIL_TOLERANCE:
            break
        if driven is None:  # the convolution's span, for the memory of a longer window
            act = np.flatnonzero(np.any(U != 0, axis=(1, 2)))
            driven = int(act[-1] - act[0]) + 3 if act.size else 0
        n_more = t.size
        if _window_bytes(ss, nb, n + n_more, driven) > WINDOW_MEMORY_BYTES:
            why = f"the memory budget of {WINDOW_MEMORY_BYTES / 2**30:.3g} GiB"
            break
        Y = _batch_outputs(ss, dt, rows, U, n + n_more, disc, modal, state, keep_time,
                           _histories(rows.size, nb, n + n_more, modal))
        t = np.concatenate([t, t[-1] + dt * np.arange(1, n_more + 1)])
        w_case = np.concatenate([w_case, np.zeros((n_more, nb))])
        n += n_more
        ext, tail = _search(Y, *_known(state, int(0.9 * n)), int(0.9 * n))
        tails = _tails(Y, valid[rows], ext, tail)
    worst = float(np.max(tails))
    if worst > TAIL_TOLERANCE:
        warnings.append(f"response has not decayed after {t[-1] - t[0]:.4g} s "
                        f"({worst:.2e} of peak; {why}): a later peak may be missed")
    if deck_window is not None and n > n0:  # never silently past what the deck fixed
        warnings.append(_outgrown(deck_window, (n // n0).bit_length() - 1))
    # the histories whose peaks are found: the simulated outputs (at their extremes, where
    # Y lies: stats.peaks' values and times, bit for bit), the gust velocity and, for the
    # outputs that read nothing, one zero history (the same peaks for all of them)
    # (the gust velocity's by the same two functions: each gust's samples contiguous, a
    # view of _gust_inputs' buffer, no negated copy as stats.peaks makes)
    zero = np.flatnonzero(~live)[:-1]
    W = w_case.T.reshape(1, nb, n)
    pks = []
    for H, (imax, imin) in ((Y, ext), (W, _extremes(W))):
        (vmax, tmax), (vmin, tmin) = _refined(H, imax, t, 1.0), _refined(H, imin, t, -1.0)
        pks.append(Peaks(vmax.ravel(), vmin.ravel(), tmax.ravel(), tmin.ravel()))
    if zero.size:
        pks.append(peaks(t[:3], np.zeros((min(n, 3), 1))))  # (a zero history's: any length)
    ns = rows.size + 1 + (1 if zero.size else 0)
    series = np.full(ny, ns - 1)  # each output's history: its row of (ns, nb)
    series[rows] = np.arange(rows.size)
    series[-1] = rows.size
    full = []
    for f in ("peak_max", "peak_min", "t_peak_max", "t_peak_min"):
        v = [np.asarray(getattr(pk, f)) for pk in pks]
        if zero.size:
            v[-1] = np.repeat(v[-1], nb)
        full.append(np.concatenate(v).reshape(ns, nb)[series])
    out = []
    nan = np.where(drift, np.nan, 1.0)
    # the correlated values of every gust at once: each output's value at every output's
    # peak-max and peak-min instant (drifting outputs: NaN instants, NaN rows)
    instants = np.concatenate([full[2] * nan[:, None], full[3] * nan[:, None]])  # (2 ny, nb)
    vy, vw = _values_at(t, Y, w_case, instants)  # (rows, 2 ny, nb), (2 ny, nb)
    # every gust's peaks and correlated values at once, (nb, ...) so that each gust's are
    # contiguous: rows (peak-max instants, then peak-min) by columns (outputs)
    pk = [np.ascontiguousarray((v * nan[:, None]).T) for v in full]  # 4 x (nb, ny)
    at = np.zeros((nb, 2 * ny, ny))  # an output that reads nothing is 0 at any instant
    at[:, :, rows] = vy.transpose(2, 1, 0)
    at[:, :, ny - 1] = vw.T
    at[~np.isfinite(np.concatenate([pk[2], pk[3]], axis=1))] = np.nan  # (sample_at's NaN
    at *= nan  # row for a NaN instant; drifting outputs' columns NaN)
    for b in range(nb):
        if keep_time:
            y = np.zeros((n, ny))
            y[:, rows] = Y[:, b].T
            y[:, ny - 1] = w_case[:, b]
        out.append(DiscreteResponse(t=t if keep_time else t[:0],
                                    y=y if keep_time else np.empty((0, ny)),
                                    peaks=Peaks(pk[0][b], pk[1][b], pk[2][b], pk[3][b]),
                                    tail_ratio=float(tails[b]), at_max=at[b, :ny],
                                    at_min=at[b, ny:]))
    return out, warnings


def _outgrown(deck_window: float, k: int) -> str:
    """Return the note of a deck's window (``solver.time_window_s``, s) doubled ``k`` times.

    In doublings of the deck's window, not a batch's own span: the window the frequency
    domain would need, and one note per job (its batches' largest, :func:`_discrete_rfa_run`).
    """
    return (f"response has not decayed at the end of the deck's {deck_window:g} s window "
            f"(solver.time_window_s): the state space simulated on, up to "
            f"{deck_window * 2**k:.4g} s ({k} doublings), and took the peaks there, where the "
            f"frequency domain keeps {deck_window:g} s; set solver.time_window_s to "
            f"{deck_window * 2**k:.4g} s or more, or leave it out")


def _drift(model: Model, ss: StateSpaceModel) -> np.ndarray:
    """Return the drifting outputs of a state-space model.

    Free integrators, and rigid-body displacements read from the structure
    (:func:`gustloads.rigid.drifting_outputs`, as the frequency domain).
    """
    _, drift = free_integrators(ss)
    drift = drift.copy()
    ny = model.outputs.D0.shape[0]
    drift[:ny] |= drifting_outputs(model)
    return drift


def check_stable(ss: StateSpaceModel, L: float, model: Model | None = None) -> None:
    """Refuse a rational model with a root in the right half-plane.

    A spurious unstable root is the classic failure of a poor rational
    approximation; a simulation would only grow it. With ``model``, the
    near-zero rigid-body roots that the frequency domain treats as at s = 0
    (:func:`gustloads.rigid.neutral_eigenvalues`, the same rule) are not
    refused: over any response window they grow by a negligible factor.

    Raises
    ------
    SolveError
    """
    # the eigenvalues alone (no vectors: 40 % less), the vectors only for a root to excuse
    ev = np.linalg.eigvals(ss.A)
    bad = ev.real > STABILITY_TOL * ss.V / L
    if model is not None and bad.any():
        ev, vec = np.linalg.eig(ss.A)
        bad = ev.real > STABILITY_TOL * ss.V / L
        bad &= ~neutral_eigenvalues(model, ss.V, ev, vec)
    if bad.any():
        lam = ev[bad][np.argmax(ev[bad].real)]
        raise SolveError(f"the state-space model is unstable (eigenvalue {lam:.5g} 1/s): a "
                         f"spurious root of the rational approximation (check its error and "
                         f"zones) or a truly unstable system (see the frequency-domain "
                         f"stability count)")


def _check_args(settings, law):
    if settings is not None and not isinstance(settings, SolverSettings):
        raise TypeError(f"settings must be a SolverSettings, got {type(settings).__name__} "
                        f"(the control law is the argument after it)")
    if law is not None and not isinstance(law, ControlLaw):
        raise TypeError(f"law must be a ControlLaw or None, got {type(law).__name__}")
    return settings or SolverSettings()


def _check_gusts(gusts):
    for g in gusts:
        if not isinstance(g, DiscreteGust) and getattr(g, "kind", "") != "discrete":
            raise SolveError("state-space discrete response: every gust must be discrete")
        if g.profile != "one-minus-cosine":
            raise SolveError(f"unknown discrete gust profile {g.profile!r}")


def state_space_discrete(model: Model, flight: FlightCondition, gusts,
                         settings: SolverSettings | None = None,
                         law: ControlLaw | None = None, *,
                         rfa: RationalApproximation | None = None,
                         rfa_settings: RfaSettings | None = None, delay_order: int | None = None,
                         dt: float | None = None, keep_time: bool = False,
                         mach_tolerance: float = 1e-6, closed_loop=None) -> DiscreteRun:
    """Discrete 1-cos gusts by time simulation of the rational state-space model.

    Zone i is driven by w_G(t - (x0_i - x0)/V) and its rate, exactly (seed
    Eq. 33), or, with ``delay_order``, through delay filters from the most
    forward zone (seed Eq. 39). The simulation starts at rest before the
    gust reaches any zone, uses the exact first-order-hold discretisation
    of :func:`discretize_foh` (the 1-cos profile and its rate are sampled
    and linearly interpolated: error O(dt^2)), lasts the frequency-domain
    solver's window and is extended while any response exceeds
    ``TAIL_TOLERANCE`` of its peak over the last tenth.

    Parameters
    ----------
    model : Model
    flight : FlightCondition
    gusts : sequence of DiscreteGust
    settings : SolverSettings, optional
        ``time_window_s``, ``t_before_s`` and ``fmax_hz`` as for the solver.
    law : ControlLaw, optional
    rfa : RationalApproximation, optional
        Reuse a fit (same Mach); default: :func:`gustloads.rfa.fit_model`
        with ``rfa_settings`` (for the hybrid method without gust columns).
    rfa_settings : RfaSettings, optional
    delay_order : int, optional
        Use delay filters of this order instead of exact zone shifts.
    dt : float, optional
        Time step, s (default: min(2H/V / 400, 1/(16 fmax))).
    keep_time : bool
        Keep the time histories in the responses.
    mach_tolerance : float
    closed_loop : gustloads.control.ClosedLoopSystem, optional
        ``gustloads.control.assemble(model, law)`` when the caller has it
        (:func:`build_system`).

    Returns
    -------
    DiscreteRun
    """
    settings = _check_args(settings, law)
    gusts = list(gusts)
    _check_gusts(gusts)
    rfa = _rfa(model, flight, rfa, rfa_settings, mach_tolerance)
    ss = build_system(model, flight, rfa, law, closed_loop=closed_loop)
    if delay_order is not None:
        ss = with_delay_filters(ss, delay_order)
    check_stable(ss, model.reference_length, model)
    return _discrete_rfa_run(model, flight, gusts, settings, ss, rfa, dt, keep_time,
                             mach_tolerance)


def _discrete_rfa_run(model, flight, gusts, settings, ss, rfa, dt, keep_time, mach_tolerance):
    if dt is None and len(gusts) > 1:
        # each gust at (about) its own step: a 107 m gust needs no 0.2 ms steps because a
        # 4.7 m one in the same batch does; steps within a factor 2 share one batch
        grid = default_time_grid(model, flight, gusts, settings, mach_tolerance)
        fmax = _fmax_hz(model, flight, settings, mach_tolerance)
        steps = [_default_dt(model, flight, [g], settings, mach_tolerance, fmax) for g in gusts]
        base = min(steps)
        bucket = [int(np.floor(np.log2(h / base) + 1e-9)) for h in steps]
        resp: list = [None] * len(gusts)
        drift = _drift(model, ss)  # (the same system in every batch)
        batches = {}
        for key in sorted(set(bucket)):
            idx = [i for i, b in enumerate(bucket) if b == key]
            batches[key] = (idx, min(steps[i] for i in idx))
        # the batch with the most samples (gusts x steps) first: the smaller ones then fit in
        # the buffers it faulted in (buffers.scratch); each batch's results are its own, and
        # the warnings are joined in step order whatever the order run
        runs = {}
        # the first batch's modal form, for the others' block form (one system, other
        # steps: modal.modal_recursion's ``like``); kept for this run's batches alone
        shared: dict = {}
        for key in sorted(batches, key=lambda k: (-len(batches[k][0]) / batches[k][1], k)):
            idx, h = batches[key]
            runs[key] = _discrete_batch_run(model, flight, [gusts[i] for i in idx], settings,
                                            ss, rfa, h, keep_time, mach_tolerance, grid=grid,
                                            drift=drift, shared=shared)
        warns: list = []
        for key, (idx, _) in batches.items():
            for i, r in zip(idx, runs[key].responses):
                resp[i] = r
            warns += [w for w in runs[key].warnings if w not in warns]
        if settings.time_window_s is not None:  # a deck's window outgrown: the most doublings
            notes = [k for k in range(1, MAX_WINDOW_DOUBLINGS + 1)
                     if _outgrown(settings.time_window_s, k) in warns]
            drop = {_outgrown(settings.time_window_s, k) for k in notes[:-1]}
            warns = [w for w in warns if w not in drop]
        return DiscreteRun(responses=resp, system=ss, rfa=rfa,
                           dt=min(h for _, h in batches.values()), warnings=tuple(warns))
    return _discrete_batch_run(model, flight, gusts, settings, ss, rfa, dt, keep_time,
                               mach_tolerance)


def _gust_inputs(t, shifts, gusts, V: float, nu: int,
                 zones=None) -> tuple[np.ndarray, np.ndarray]:
    """Return the zone inputs U and the gust velocity at x0 of a batch of 1-cos gusts.

    The profile is zero outside [s_i, s_i + tau]: each zone's profile and rate are
    evaluated on its support alone (the steps from 2 before s_i to 2 after s_i + tau; a
    zone's row runs past its support to the gust's longest one's length, zeros there),
    all zones of a gust at once, by the arithmetic of :func:`_one_minus_cosine_and_rate`
    and :func:`gustloads.gusts.one_minus_cosine` (the same operations on the same values,
    bit for bit theirs), and written where they are nonzero into buffers that the previous
    batch's writes alone are zeroed in.

    Parameters
    ----------
    t : ndarray, shape (nt,)
        Uniform times, s.
    shifts : ndarray, shape (nb, nz)
        Time (s) each gust needs from its x0 to each zone's reference point.
    gusts : sequence of DiscreteGust, length nb
    V : float
        True airspeed, m/s.
    nu : int
        Inputs, 2 nz: {w_G, w_G'} per zone.
    zones : ndarray, shape (nz,), bool, optional
        The zones whose inputs act somewhere (default: all); the others' inputs are left
        zero (a zone without force, e.g. a fin's in a symmetric model: 0 times its
        profile either way).

    Returns
    -------
    U : ndarray, shape (nt', nu, nb)
        The inputs at the steps up to the last one an input reaches and one zero step
        after it (zero from there on, as :func:`_run_batch` reads it): a tenth to a fifth
        of the window, not tens of MB of zeros to allocate, fill and scan. m/s, m/s^2.
    w_case : ndarray, shape (nt, nb)
        The gust velocity at each gust's x0, m/s (a transposed view: each gust's
        samples contiguous).

    Both are this thread's reused buffers (:func:`gustloads.buffers.scratch`), valid until
    the next call.
    """
    nt = t.size
    nb, nz = shifts.shape
    tau = 2 * np.array([g.gradient_m for g in gusts], float) / V
    # (U/2) and (U/2)(2 pi / tau) per gust, as the scalar code forms them
    half = np.array([0.5 * g.amplitude_mps for g in gusts], float)
    coef = np.array([h * (2 * np.pi / float(ta)) for h, ta in zip(half, tau)])
    # the supports of every zone, and of x0 (the gust velocity), in one search each
    zones = np.flatnonzero(np.ones(nz, bool) if zones is None else zones)
    lo = np.maximum(np.searchsorted(t, shifts[:, zones]) - 2, 0)
    lengths = np.max(np.searchsorted(t, shifts[:, zones] + tau[:, None]) + 2 - lo, axis=1,
                     initial=0)
    w0 = max(int(np.searchsorted(t, 0.0)) - 2, 0)
    w1 = np.minimum(np.searchsorted(t, tau) + 2, nt)
    last = min(int(np.max(np.max(lo, axis=1, initial=0) + lengths - 1)), nt - 1)
    # this thread's reused buffers (buffers.scratch): U and w_case are read in _run_batch
    # alone, and their pages (some 5 and 4 MB) are then not faulted in for every batch.
    # w_case is written gust by gust (its transpose): each gust's history contiguous
    U = _zeroed_scratch("statespace_inputs", (min(last + 2, nt), nu, nb))
    w_case = _zeroed_scratch("statespace_gust", (nb, nt))
    # per gust, all its zones at once; the profile and rate written where they are
    # nonzero (np.copyto's where: U and w_case are zero, and where() gave 0.0 elsewhere)
    sh = shifts[:, zones]
    zl, n_l, lo_l, w1_l = zones.tolist(), lengths.tolist(), lo.tolist(), w1.tolist()
    T = np.empty((zones.size, max(n_l, default=0)))
    for b in range(nb):
        n = n_l[b]
        Tb = T[:, :n]
        for j, a in enumerate(lo_l[b]):
            # t[a:a + n] - shift; past the window's end, its last step again (not written)
            np.subtract(t[a:a + n] if a + n <= nt else t[np.minimum(a + np.arange(n), nt - 1)],
                        sh[b, j], out=Tb[j])
        inside, w, r = _profile_and_rate_into(Tb, tau[b], half[b], coef[b])
        for j, (z, a) in enumerate(zip(zl, lo_l[b])):
            e = min(a + n, nt) - a
            np.copyto(U[a:a + e, 2 * z, b], w[j, :e], where=inside[j, :e])
            np.copyto(U[a:a + e, 2 * z + 1, b], r[j, :e], where=inside[j, :e])
        if w1_l[b] > w0:
            inside, w, _ = _profile_and_rate_into(t[w0:w1_l[b]], tau[b], half[b])
            np.copyto(w_case[b, w0:w1_l[b]], w, where=inside)
    # what the next batch zeroes: U's steps from the first support on, and w_case's supports
    # (some 0.4 of its 4 MB)
    first = int(np.min(lo, initial=last + 1))
    _written("statespace_inputs", U, [(first * nu * nb, (last + 1) * nu * nb)])
    _written("statespace_gust", w_case, [(b * nt + w0, b * nt + w1_l[b]) for b in range(nb)
                                         if w1_l[b] > w0])
    return U, w_case.T


def _profile_and_rate(T, tau, half, rate_coef=None):
    """Return the 1-cos profile (and its rate) at T, elementwise: arrays of T's shape.

    ``tau`` the gust durations, ``half`` (U/2) and ``rate_coef`` (U/2)(2 pi / tau), each
    per element: the operations of :func:`_one_minus_cosine_and_rate` in its order.
    Without ``rate_coef`` the rate is None.
    """
    inside = (T >= 0) & (T <= tau)
    phase = 2 * np.pi * T / tau
    w = np.where(inside, half * (1 - np.cos(phase)), 0.0)
    if rate_coef is None:
        return w, None
    return w, np.where(inside, rate_coef * np.sin(phase), 0.0)


def _zeroed_scratch(name: str, shape: tuple) -> np.ndarray:
    """Return :func:`_scratch`'s float buffer ``name`` of ``shape``, all zero.

    A new buffer is a fresh anonymous mapping (:func:`gustloads.buffers.unpaged`), zero
    pages until touched: it is not zeroed, so that the pages no batch writes are never
    faulted in (a 40-gust batch's gust velocities write some 0.4 of their 3.6 MB). A kept
    one is zeroed where earlier users wrote within this array (:func:`_zero_since_written`).
    """
    made = []

    def alloc(n, dtype):
        made.append(unpaged(n, dtype))
        return made[-1]

    a = scratch(name, shape, float, alloc=alloc)
    if made and not buffers.is_kept(name, a):
        return a  # (a fresh array the buffer does not keep)
    if made:
        setattr(buffers.KEPT, name + "_zero", (made[0].size, ()))
    _zero_since_written(name, a)
    return a


ZERO_RANGES = 4096
"""Ranges a reused input buffer's record keeps beyond its last user's array at most
(:func:`_zero_since_written`): more are zeroed at once."""


def _zero_since_written(name: str, a: np.ndarray) -> None:
    """Zero ``a``, the reused buffer :func:`_scratch` keeps under ``name`` or a fresh array.

    The buffer's record (``name + "_zero"`` of :data:`gustloads.buffers.KEPT`, set by
    :func:`_written`): (known, ranges), its flat elements before ``known`` zero outside
    ``ranges``, those from ``known`` on undefined. Only the ranges' parts within ``a`` (and
    any part of ``a`` from ``known`` on) are zeroed: the parts beyond ``a`` stay recorded
    for a later, longer user (the GTA's 40- and 5-gust batches alternate: each zeroed the
    other's whole writes, 13.8 MB a sweep, not the 5.1 MB any of them needs). The buffer's
    readers never write to it. Without a record (a batch stopped while writing), all of
    ``a``, and the buffer beyond it undefined.
    """
    kept = buffers.is_kept(name, a)
    known = getattr(buffers.KEPT, name + "_zero", None) if kept else None
    n = a.size
    flat = a.reshape(-1)
    if known is None:
        flat[...] = 0.0
        left: tuple = (n, ())
    else:
        size, ranges = known
        buf = getattr(buffers.KEPT, name)
        beyond = []
        for lo, hi in ranges:
            if lo < n:
                buf[lo:min(hi, n)] = 0.0
            if hi > n:
                beyond.append((max(lo, n), hi))
        if len(beyond) > ZERO_RANGES:
            for lo, hi in beyond:
                buf[lo:hi] = 0.0
            beyond = []
        flat[size:] = 0.0
        left = (max(size, n), tuple(beyond))
    if kept:
        # unknown until written again; what is known but for this user's writes, for _written
        setattr(buffers.KEPT, name + "_zero", None)
        setattr(buffers.KEPT, name + "_left", left)


def _written(name: str, a: np.ndarray, ranges) -> None:
    """Record that ``a`` (zeroed by :func:`_zero_since_written`) is zero outside ``ranges``.

    ``ranges``: (start, stop) of its flat elements; kept, with what that zeroing left
    recorded beyond ``a``, for the next user of the buffer :func:`_scratch` keeps under
    ``name``; nothing for a fresh array.
    """
    if buffers.is_kept(name, a):
        size, beyond = getattr(buffers.KEPT, name + "_left", (a.size, ()))
        setattr(buffers.KEPT, name + "_zero", (size, beyond + tuple(ranges)))


def _profile_and_rate_into(T, tau, half, rate_coef=None):
    """Return (inside, w, r): the support of the 1-cos profile at T, and its profile and rate.

    The values of :func:`_profile_and_rate` where ``inside`` (the same operations in the
    same order, in fewer temporaries), not zeroed outside it; r None without ``rate_coef``.
    """
    inside = T >= 0
    inside &= T <= tau
    phase = 2 * np.pi * T
    phase /= tau
    w = np.cos(phase)
    np.subtract(1, w, out=w)
    w *= half
    if rate_coef is None:
        return inside, w, None
    r = np.sin(phase, out=phase)
    r *= rate_coef
    return inside, w, r


def _discrete_batch_run(model, flight, gusts, settings, ss, rfa, dt, keep_time, mach_tolerance,
                        grid=None, drift=None, shared=None):
    V = flight.tas_mps
    dt = dt or _default_dt(model, flight, gusts, settings, mach_tolerance)
    grid = grid or default_time_grid(model, flight, gusts, settings, mach_tolerance)
    x0d = model.gust_reference_x if model.gust_reference_x is not None else 0.0
    x0s = [g.x0_m if g.x0_m is not None else x0d for g in gusts]
    zx = np.asarray(ss.gust_x0)
    shifts = [(zx - x0) / V for x0 in x0s]  # time the gust needs to reach each zone
    t_start = min(grid.t0, min(float(s.min()) for s in shifts)) - dt
    t_end = grid.t0 + grid.T
    nt = int(np.ceil((t_end - t_start) / dt)) + 1
    t = t_start + dt * np.arange(nt)
    acts = np.any(ss.B != 0, axis=0) | np.any(ss.D != 0, axis=0)
    U, w_case = _gust_inputs(t, np.array(shifts), gusts, V, ss.nu, acts[0::2] | acts[1::2])
    drift = _drift(model, ss) if drift is None else drift
    resp, warns = _run_batch(ss, dt, t, U, drift, keep_time, w_case, shared,
                             deck_window=settings.time_window_s)
    if np.any(drift):
        names = [n for n, d in zip(ss.output_names, drift) if d]
        warns.append("rigid-body drift: outputs " + ", ".join(names) + " grow without bound "
                     "as f -> 0; their transient peaks are not computed")
    if rfa.error > 0.05:
        warns.append(f"rational approximation error {rfa.error:.3g} (> 5%): check the gust "
                     f"reference points / zones (spiral gust columns) and the lags")
    return DiscreteRun(responses=resp, system=ss, rfa=rfa, dt=dt, warnings=tuple(warns))


def _hybrid_forcing(model, flight, gusts, settings, grid, aero, x0d, nu):
    """Return the inputs {w_G, g_h, g_y} of every gust on the transform grid, and their tail."""
    V, L = flight.tas_mps, model.reference_length
    n, ny = model.n_modes, model.n_outputs
    omega = grid.omega
    U = w_case = t = None
    n_ext = 0
    tail = 0.0
    for b, g in enumerate(gusts):
        x0 = g.x0_m if g.x0_m is not None else x0d
        ia = interpolate_aero(aero, omega * L / V, L=L, x0=x0, x_smooth=model.gust_reference_x,
                              method=settings.interpolation, extrapolation=settings.extrapolation)
        n_ext = max(n_ext, ia.n_extrapolated)
        W = one_minus_cosine_transform(omega, g.gradient_m, g.amplitude_mps, V)
        F = ia.Q_hG * W[:, None]
        if ia.Q_yG is not None:
            F = np.hstack([F, ia.Q_yG * W[:, None]])
        t, f = inverse_transform(omega, F, grid.t0, grid.T, oversample=HYBRID_OVERSAMPLE)
        if U is None:
            U = np.zeros((t.size, nu, len(gusts)))
            w_case = np.zeros((t.size, len(gusts)))
        U[:, 0, b] = one_minus_cosine(t, g.gradient_m, g.amplitude_mps, V)
        U[:, 1:1 + n, b] = f[:, :n]
        if ia.Q_yG is not None:
            U[:, 1 + n:1 + n + ny, b] = f[:, n:]
        w_case[:, b] = U[:, 0, b]
        top = np.max(np.abs(f), axis=0)
        ok = top > 1e-12 * max(float(top.max()), np.finfo(float).tiny)
        if ok.any():
            end = np.max(np.abs(f[int(0.9 * t.size):, ok]), axis=0)
            tail = max(tail, float(np.max(end / top[ok])))
    return t, U, w_case, n_ext, tail


def hybrid_discrete(model: Model, flight: FlightCondition, gusts,
                    settings: SolverSettings | None = None,
                    law: ControlLaw | None = None, *,
                    rfa: RationalApproximation | None = None,
                    rfa_settings: RfaSettings | None = None, dt: float | None = None,
                    keep_time: bool = False, mach_tolerance: float = 1e-6) -> DiscreteRun:
    """Discrete gusts by the hybrid method (seed Eq. 40).

    The motion and control columns are rational (the state-space model of
    :func:`build_system` with ``hybrid=True``); the gust forcing is exact:
    g_h(t) = F^-1(Q_hG(i w L/V) F(w_G)) and likewise the outputs' gust part,
    with Q_hG interpolated spiral-free by :mod:`gustloads.aero` at the
    case's x0, on the frequency-domain solver's grid and ``HYBRID_WINDOW_FACTOR``
    times its window (the inverse transform, ``HYBRID_OVERSAMPLE`` times
    oversampled, also sets the time step), doubled while the forcing has not
    decayed to ``HYBRID_FORCING_TAIL`` over the last tenth, each end moving out
    by half the window (the interpolated forces are not exactly causal: their
    precursor before the window wraps into that tenth). The simulation continues
    with zero forcing while the response has not decayed; both doublings stop
    short of ``WINDOW_MEMORY_BYTES``, with the warning.

    Parameters
    ----------
    As :func:`state_space_discrete` (``dt`` is ignored: the transform's
    sample spacing is used; no delay filters are needed).

    Returns
    -------
    DiscreteRun
        ``n_frf`` = 1, ``n_extrapolated`` from the interpolation.
    """
    settings = _check_args(settings, law)
    gusts = list(gusts)
    _check_gusts(gusts)
    # the gust columns stay exact: fit the motion and control columns only
    rfa = _rfa(model, flight, rfa, rfa_settings, mach_tolerance, gust_columns=False)
    ss = build_system(model, flight, rfa, law, hybrid=True)
    check_stable(ss, model.reference_length, model)
    grid: TimeGrid = default_time_grid(model, flight, gusts, settings, mach_tolerance)
    if settings.time_window_s is None:
        grid = TimeGrid(t0=grid.t0, T=HYBRID_WINDOW_FACTOR * grid.T, fmax_hz=grid.fmax_hz)
    aero = model.aero_for_mach(flight.aero_set_mach, mach_tolerance)
    x0d = model.gust_reference_x if model.gust_reference_x is not None else 0.0
    warns = []
    for attempt in range(MAX_WINDOW_DOUBLINGS + 1):
        t, U, w_case, n_ext, tail = _hybrid_forcing(model, flight, gusts, settings, grid, aero,
                                                    x0d, ss.nu)
        if tail <= HYBRID_FORCING_TAIL:
            break
        # The window's last tenth holds the forcing's own tail and, wrapped around, what it
        # was just before t0: the precursor of the interpolated (not exactly causal) gust
        # forces, 1.1e-3 of the peak a quarter gust ahead on the GTA. A longer window alone
        # never lowers the latter, and the tail ratio cannot tell the two apart: each end
        # moves out by half the window (all of it at the end if the deck fixes t_before_s)
        t0 = grid.t0 if settings.t_before_s is not None else grid.t0 - 0.5 * grid.T
        nxt = TimeGrid(t0=t0, T=2 * grid.T, fmax_hz=grid.fmax_hz)
        steps = fast_length(2 * nxt.omega.size * HYBRID_OVERSAMPLE)  # (inverse_transform's)
        over = _window_bytes(ss, len(gusts), steps, steps) > WINDOW_MEMORY_BYTES
        if settings.time_window_s is not None or attempt == MAX_WINDOW_DOUBLINGS or over:
            why = ("the deck's time_window_s" if settings.time_window_s is not None else
                   f"the memory budget of {WINDOW_MEMORY_BYTES / 2**30:.3g} GiB" if over
                   else f"{MAX_WINDOW_DOUBLINGS} doublings")
            warns.append(f"hybrid gust forcing has not decayed at the end of the {grid.T:.4g} s "
                         f"window from {grid.t0:.4g} s ({tail:.2e} of peak over its last tenth, "
                         f"which also holds the forcing just before the window; {why}): its "
                         f"periodic wrap-around affects peaks")
            break
        grid = nxt
    dt_ = float(t[1] - t[0])
    drift = _drift(model, ss)
    resp, w2 = _run_batch(ss, dt_, t, U, drift, keep_time, w_case,
                          deck_window=settings.time_window_s)
    warns += w2
    if np.any(drift):
        names = [n_ for n_, d in zip(ss.output_names, drift) if d]
        warns.append("rigid-body drift: outputs " + ", ".join(names) + " grow without bound "
                     "as f -> 0; their transient peaks are not computed")
    if n_ext:
        warns.append(f"{n_ext} frequencies of the hybrid forcing beyond the tabulated k range; "
                     f"extrapolation '{settings.extrapolation}'")
    return DiscreteRun(responses=resp, system=ss, rfa=rfa, dt=dt_, warnings=tuple(warns),
                       n_frf=1, n_extrapolated=n_ext)


def lyapunov_continuous(model: Model, flight: FlightCondition, gusts,
                        settings: SolverSettings | None = None,
                        law: ControlLaw | None = None, *,
                        rfa: RationalApproximation | None = None,
                        rfa_settings: RfaSettings | None = None,
                        delay_order: int | None = None, delay_form: str = "pade",
                        vk_order: int | None = None,
                        mach_tolerance: float = 1e-6) -> ContinuousRun:
    """Continuous turbulence by the Lyapunov equation (seed Eqs. 44-46).

    The zone inputs are brought back to one pair by delay filters (seed
    Eq. 39; by default all-pass Pade filters of the order that keeps the
    delay exact to PADE_DELAY_TOL up to the top frequency below), the pair
    is driven by the gust shaping filter (Dryden exact, von Karman by
    :func:`von_karman_filter` covering the frequencies up to the top of the
    aerodynamic table, or
    ``settings.psd_grid.fmax_hz``), and A X + X A^T = -B B^T gives the
    state covariance, Y = C X C^T the output covariance. rms = sqrt(diag Y),
    A-bar = rms / sigma, N0 = sqrt(var(y') / var(y)) / (2 pi).

    The default approximation is fitted with ``gust_rate_term=False`` (no
    w_G' feed-through): a relative-degree-1 filter (Dryden) gives w_G' a
    white-noise part, which would make the variance of any output fed
    through by w_G' infinite.

    Parameters
    ----------
    model, flight, law, rfa, rfa_settings, mach_tolerance
        As :func:`state_space_discrete`.
    gusts : sequence of ContinuousGust
        ``dryden`` or ``von-karman`` (a tabulated spectrum has no state-space filter).
    settings : SolverSettings, optional
        For the von Karman fit range (``psd_grid.fmax_hz``).
    delay_order : int, optional
        None: automatic (Pade only), exact to PADE_DELAY_TOL up to the lower
        of the top of the aerodynamic table and ``psd_grid.fmax_hz``.
    delay_form : {"pade", "lag"}
        ``"lag"`` is the seed's 1/(1 + Ts/n)^n (:func:`delay_filter`), which
        needs omega T << n: for a tail 13 m behind the wing at 100 m/s and
        5 Hz, omega T = 4.
    vk_order : int, optional
        Force the von Karman fit order.

    Returns
    -------
    ContinuousRun

    Raises
    ------
    SolveError
        A tabulated spectrum, or an unstable model.
    """
    settings = _check_args(settings, law)
    gusts = list(gusts)
    for g in gusts:
        if g.spectrum not in ("dryden", "von-karman"):
            raise SolveError(f"the Lyapunov method needs a rational gust spectrum (dryden, "
                             f"von-karman), got {g.spectrum!r}; use the frequency domain")
    rfa = _rfa(model, flight, rfa, rfa_settings or RfaSettings(gust_rate_term=False),
               mach_tolerance)
    V = flight.tas_mps
    aero = model.aero_for_mach(flight.aero_set_mach, mach_tolerance)
    f_table = table_top_hz(model, aero, V)
    fmax = default_fmax_hz(settings.psd_grid.fmax_hz, model, aero, V)
    # the delays need be exact only where the gust columns are known (the table)
    ss = with_delay_filters(build_system(model, flight, rfa, law), delay_order, delay_form,
                            omega_max=2 * np.pi * min(fmax, f_table))
    stats, covs, filters, warns = [], [], [], []
    drift = np.zeros(ss.ny, bool)
    for g in gusts:
        if g.spectrum == "dryden":
            Ag, Bg, Cg = dryden_filter(g.sigma_mps, g.scale_m, V)
            info = {"spectrum": "dryden", "order": 2, "exact": True}
        else:
            Ag, Bg, Cg, info = von_karman_filter(g.sigma_mps, g.scale_m, V, 2 * np.pi * fmax,
                                                 vk_order)
            info = {"spectrum": "von-karman", **info}
            if not info["covered"]:
                warns.append(f"von Karman fit (order {info['order']}) covers up to "
                             f"{info['omega_max_fit'] / (2 * np.pi):.4g} Hz only; above, its "
                             f"spectrum falls as f^-2 instead of f^-5/3")
        full = with_gust_filter(ss, Ag, Bg, Cg)
        cov = lyapunov(full, neutral=lambda lam, vec: neutral_eigenvalues(model, V, lam, vec))
        drift = cov.drift | _drift(model, full)
        var = np.diag(cov.Y)
        rms = np.where(drift, np.nan, np.sqrt(var))
        with np.errstate(invalid="ignore", divide="ignore"):
            n0 = np.sqrt(cov.rate_var / var) / (2 * np.pi)
        n0 = np.where(drift, np.nan, n0)
        sig = float(g.sigma_mps)
        keep = np.where(drift, np.nan, 1.0)
        stats.append(Turbulence(rms=rms, a_bar=rms / sig if sig > 0 else rms * np.nan, n0=n0,
                                sigma_w=sig, covariance=cov.Y * keep[:, None] * keep[None, :]))
        covs.append(cov.Y)
        filters.append(info)
        inf_rms = [nm for nm, v in zip(full.output_names, var) if np.isinf(v)]
        if inf_rms:
            warns.append("white-noise feed-through (w_G' terms of the approximation): outputs "
                         + ", ".join(inf_rms) + " have infinite rms; fit with "
                         "gust_rate_term=False")
        inf_n0 = [nm for nm, v, d in zip(full.output_names, n0, drift)
                  if np.isinf(v) and not d]
        if inf_n0:
            warns.append(f"{g.spectrum}: the rates of outputs " + ", ".join(inf_n0) + " have a "
                         "white-noise part (spectrum ~ f^-2 x direct gust terms): N0 is "
                         "infinite (a frequency-domain N0 depends on its fmax)")
    if np.any(drift):
        names = [nm for nm, d in zip(ss.output_names, drift) if d]
        warns.append("rigid-body drift: outputs " + ", ".join(names) + " have no stationary rms")
    if rfa.error > 0.05:
        warns.append(f"rational approximation error {rfa.error:.3g} (> 5%): the Lyapunov rms "
                     f"may differ from the frequency domain's (solver.continuous: psd); check "
                     f"the lags (solver.rfa) and the zones")
    return ContinuousRun(stats=stats, covariance=covs, system=ss, rfa=rfa, filters=filters,
                         warnings=tuple(dict.fromkeys(warns)))
