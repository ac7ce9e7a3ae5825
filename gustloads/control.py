"""Control-system assembly: actuators, sensors, controller, closed loop (seed Eqs. 7-13).

The plant states are X_p = {xi, s xi, x_a}, where x_a holds the actuator
states; for the common all-pole actuator a0/(s^n + ... + a0) the
realisation is the controllable canonical one, x_a = {delta, s delta,
s^2 delta, ...}, exactly the seed's {delta, s delta, s^2 delta} for n = 3.
M_hh^-1 appears in the explicit plant (seed Eq. 6); it is applied with a
linear solve, once per control law, never as an explicit inverse.

With the controller s X_c = A_c X_c + B_c u_c, y_c = C_c X_c + D_c u_c and
the gains (the seed's lost Eq. 10)

    u_p = G_pp y_p + G_pc y_c,     u_c = G_cp y_p + G_cc y_c,

the algebraic loop gives y_c = (I - D_c G_cc)^-1 (C_c X_c + D_c G_cp y_p)
and the closed-loop vehicle equation (seed Eqs. 11-13)

    s X_v = A_v(s) X_v + B_vw(s) w_G,   X_v = {X_p, X_c},

whose only frequency dependence is the aerodynamics Q_hh, Q_hc, Q_hG and
the aero parts of the sensors, interpolated at k = w L / V.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from gustloads.errors import ModelError
from gustloads.model import Model
from gustloads.solver import LowRankUpdate, ReducedSystem, modal_matrix, surface_selection

ALGEBRAIC_LOOP_COND = 1e12
"""Condition number of (I - D_c G_cc) above which the algebraic loop is singular."""


def _mat(name, a, shape=None) -> np.ndarray:
    a = np.atleast_2d(np.asarray(a, dtype=float)) if np.ndim(a) else np.array([[float(a)]])
    if shape is not None and a.shape != shape:
        raise ModelError(f"{name}: expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ModelError(f"{name}: non-finite entries")
    a = a.copy()
    a.setflags(write=False)
    return a


def transfer_matrix(A, B, C, D, s) -> np.ndarray:
    """C (sI - A)^-1 B + D at complex frequencies ``s``, by a batched solve.

    Parameters
    ----------
    A, B, C, D : ndarray, shapes (nx, nx), (nx, nu), (ny, nx), (ny, nu)
    s : array_like, shape (ns,), complex

    Returns
    -------
    ndarray, shape (ns, ny, nu), complex
    """
    s = np.atleast_1d(np.asarray(s, complex))
    nx = A.shape[0]
    if nx == 0:
        return np.broadcast_to(D, (s.size,) + D.shape).astype(complex)
    Z = s[:, None, None] * np.eye(nx) - A
    return C @ np.linalg.solve(Z, np.broadcast_to(B, (s.size,) + B.shape).astype(complex)) + D


@dataclass(frozen=True)
class StateSpace:
    """A continuous-time LTI system s x = A x + B u, y = C x + D u.

    Attributes
    ----------
    A : ndarray, shape (nx, nx)
    B : ndarray, shape (nx, nu)
    C : ndarray, shape (ny, nx)
    D : ndarray, shape (ny, nu)
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def __post_init__(self):
        """Check the matrix shapes and that every entry is finite."""
        D = _mat("D", self.D)
        ny, nu = D.shape
        A = np.asarray(self.A, float)
        nx = 0 if A.size == 0 else (A.shape[0] if A.ndim == 2 else -1)
        if nx < 0:
            raise ModelError(f"A: expected a square matrix, got shape {A.shape}")
        object.__setattr__(self, "A", _mat("A", A, (nx, nx)) if nx else np.zeros((0, 0)))
        object.__setattr__(self, "B", _mat("B", self.B, (nx, nu)) if nx else np.zeros((0, nu)))
        object.__setattr__(self, "C", _mat("C", self.C, (ny, nx)) if nx else np.zeros((ny, 0)))
        object.__setattr__(self, "D", D)

    @property
    def nx(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def nu(self) -> int:
        """Number of inputs."""
        return self.D.shape[1]

    @property
    def ny(self) -> int:
        """Number of outputs."""
        return self.D.shape[0]

    def freqresp(self, s) -> np.ndarray:
        """Transfer matrix at complex frequencies ``s``, shape (ns, ny, nu)."""
        return transfer_matrix(self.A, self.B, self.C, self.D, s)

    @classmethod
    def gain(cls, K) -> StateSpace:
        """Return a static gain y = K u."""
        K = np.atleast_2d(np.asarray(K, float))
        return cls(np.zeros((0, 0)), np.zeros((0, K.shape[1])), np.zeros((K.shape[0], 0)), K)

    @classmethod
    def from_tf(cls, num, den) -> StateSpace:
        """SISO realisation (controllable canonical form) of num(s)/den(s).

        Parameters
        ----------
        num, den : sequence of float
            Polynomial coefficients, highest power first; proper (deg num <= deg den).
        """
        num = np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f")
        den = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
        if den.size == 0:
            raise ModelError("transfer function: the denominator is zero")
        if num.size == 0:
            num = np.zeros(1)
        if num.size > den.size:
            raise ModelError(f"transfer function is improper: numerator degree {num.size - 1} "
                             f"> denominator degree {den.size - 1}")
        num, den = num / den[0], den / den[0]
        n = den.size - 1
        num = np.concatenate([np.zeros(den.size - num.size), num])
        d = num[0]
        if n == 0:
            return cls.gain([[d]])
        # strictly proper remainder b(s) = num - d den, coefficients of s^(n-1)..s^0
        b = (num - d * den)[1:]
        A = np.zeros((n, n))
        A[:-1, 1:] = np.eye(n - 1)
        A[-1, :] = -den[1:][::-1]
        B = np.zeros((n, 1))
        B[-1, 0] = 1.0
        C = b[::-1][None, :]
        return cls(A, B, C, [[d]])

    @classmethod
    def from_tf_matrix(cls, tfs) -> StateSpace:
        """MIMO realisation of a matrix of SISO transfer functions.

        Parameters
        ----------
        tfs : nested list, shape (ny, nu), of (num, den) pairs or None (zero)
        """
        ny = len(tfs)
        nu = len(tfs[0]) if ny else 0
        blocks = []
        for i in range(ny):
            if len(tfs[i]) != nu:
                raise ModelError("transfer-function matrix: rows of unequal length")
            for j in range(nu):
                if tfs[i][j] is not None:
                    blocks.append((i, j, cls.from_tf(*tfs[i][j])))
        nx = sum(b.nx for _, _, b in blocks)
        A = np.zeros((nx, nx))
        B = np.zeros((nx, nu))
        C = np.zeros((ny, nx))
        D = np.zeros((ny, nu))
        o = 0
        for i, j, b in blocks:
            A[o:o + b.nx, o:o + b.nx] = b.A
            B[o:o + b.nx, j] = b.B[:, 0]
            C[i, o:o + b.nx] = b.C[0]
            D[i, j] += b.D[0, 0]
            o += b.nx
        return cls(A, B, C, D)

    def is_stable(self) -> bool:
        """Whether every eigenvalue of A has a negative real part (True without states)."""
        return self.nx == 0 or bool(np.all(np.linalg.eigvals(self.A).real < 0))


@dataclass(frozen=True)
class Actuator:
    """One actuator channel: a command driving one or more surfaces through delta/delta_c.

    Attributes
    ----------
    name : str
    surfaces : tuple of str
        Model control surfaces driven by this command (each gets its own actuator states).
    num, den : tuple of float
        Transfer function delta/delta_c, highest power first; relative degree >= 3
        when surface accelerations are needed (M_hc, hinge loads, sensors), else >= 1.
    scale : tuple of float
        Gain from the command to each surface (e.g. +1, +1 for symmetric ailerons).
    """

    name: str
    surfaces: tuple[str, ...]
    num: tuple[float, ...]
    den: tuple[float, ...]
    scale: tuple[float, ...] = ()


@dataclass(frozen=True)
class ControlLaw:
    """A complete control law in the seed's general form.

    Attributes
    ----------
    name : str
    actuators : tuple of Actuator
        Plant inputs u_p, one per actuator channel (n_up).
    sensors : tuple of str
        Plant outputs y_p (n_yp): model output names, or ``<surface>.delta``,
        ``<surface>.rate``, ``<surface>.acc``.
    controller : StateSpace
        Inputs u_c (n_uc), outputs y_c (n_yc).
    G_pp, G_pc, G_cp, G_cc : ndarray, optional
        Gain matrices, shapes (n_up, n_yp), (n_up, n_yc), (n_uc, n_yp), (n_uc, n_yc).
        Defaults: G_pp = 0, G_pc = I, G_cp = I, G_cc = 0 (sensors into the
        controller, controller into the actuators).
    require_stable_controller : bool
    """

    name: str
    actuators: tuple[Actuator, ...]
    sensors: tuple[str, ...]
    controller: StateSpace
    G_pp: np.ndarray | None = None
    G_pc: np.ndarray | None = None
    G_cp: np.ndarray | None = None
    G_cc: np.ndarray | None = None
    require_stable_controller: bool = False

    def __post_init__(self):
        """Check the gains' shapes against the actuators and sensors."""
        n_up, n_yp = len(self.actuators), len(self.sensors)
        n_uc, n_yc = self.controller.nu, self.controller.ny
        defaults = {"G_pp": np.zeros((n_up, n_yp)), "G_pc": np.eye(n_up, n_yc),
                    "G_cp": np.eye(n_uc, n_yp), "G_cc": np.zeros((n_uc, n_yc))}
        shapes = {"G_pp": (n_up, n_yp), "G_pc": (n_up, n_yc), "G_cp": (n_uc, n_yp),
                  "G_cc": (n_uc, n_yc)}
        for g, d in defaults.items():
            v = getattr(self, g)
            if v is None:
                if g in ("G_pc", "G_cp") and shapes[g][0] != shapes[g][1]:
                    raise ModelError(f"control law '{self.name}': {g} must be given: "
                                     f"{_dims_msg(g, shapes[g])}")
                v = d
            object.__setattr__(self, g, _mat(f"control law '{self.name}': {g}", v, shapes[g]))
        if self.require_stable_controller and not self.controller.is_stable():
            ev = np.linalg.eigvals(self.controller.A)
            raise ModelError(f"control law '{self.name}': the controller is unstable "
                             f"(eigenvalue {ev[np.argmax(ev.real)]:.4g}) and "
                             f"require_stable_controller is set")


def _dims_msg(g, shape):
    rows = {"G_pc": "actuator commands", "G_cp": "controller inputs"}[g]
    cols = {"G_pc": "controller outputs", "G_cp": "sensors"}[g]
    return f"{shape[0]} {rows} but {shape[1]} {cols}"


def _located(message: str, key: str) -> ModelError:
    """Return a ModelError that knows which key of the control law it concerns."""
    exc = ModelError(message)
    exc.key = key
    return exc


def _relative_degree(num, den) -> int:
    return len(np.trim_zeros(np.asarray(den, float), "f")) - len(
        np.trim_zeros(np.asarray(num, float), "f"))


@dataclass(frozen=True)
class ClosedLoopSystem:
    """The closed-loop vehicle of seed Eqs. (11)-(13), evaluated batched over frequency.

    Build with :func:`assemble`. Implements :class:`gustloads.system.AeroelasticSystem`:
    ``assemble_matrices``/``xi_delta`` (the full first-order system) and
    ``reduced`` (the same loop in the modal coordinates alone, which the
    solver uses).

    Attributes
    ----------
    law : ControlLaw
    n : int
        Modes.
    n_xa : int
        Actuator states.
    names : tuple of str
        State names.
    """

    law: ControlLaw
    n: int
    n_xa: int
    Minv_K: np.ndarray
    Minv_B: np.ndarray
    Minv_Mhc: np.ndarray   # (n, nc)
    Minv_I: np.ndarray     # M^-1, (n, n), from a solve
    A_a: np.ndarray        # (n_xa, n_xa)
    B_a: np.ndarray        # (n_xa, n_up)
    C_d: np.ndarray        # (nc, n_xa): delta
    C_r: np.ndarray        # (nc, n_xa): s delta
    C_acc: np.ndarray      # (nc, n_xa): s^2 delta
    sensor_rows: tuple     # per sensor: ("output", index) or ("delta"|"rate"|"acc", surface)
    K_py: np.ndarray
    K_pc: np.ndarray
    K_cy: np.ndarray
    K_cc: np.ndarray
    Y_cX: np.ndarray
    Y_cy: np.ndarray
    names: tuple[str, ...] = field(default=())

    @property
    def ns(self) -> int:
        """Number of states: modes and their rates, actuators, controller."""
        return 2 * self.n + self.n_xa + self.law.controller.nx

    # -- per-frequency plant pieces -------------------------------------------------------
    def _plant(self, model: Model, ia, omega, q, V):
        """A_p (nf,nsp,nsp), B_pw (nf,nsp), C_p (nf,nyp,nsp), C_Gp (nf,nyp)."""
        n, nxa = self.n, self.n_xa
        nsp = 2 * n + nxa
        nf = omega.size
        Ap = np.zeros((nf, nsp, nsp), complex)
        Ap[:, :n, n:2 * n] = np.eye(n)
        Qhh = ia.Q_hh
        Qhc = ia.Q_hc if ia.Q_hc is not None else np.zeros((nf, n, self.C_d.shape[0]))
        Minv = self.Minv_I
        Ap[:, n:2 * n, :n] = -self.Minv_K - q * (Minv @ Qhh)
        Ap[:, n:2 * n, n:2 * n] = -self.Minv_B
        Ap[:, n:2 * n, 2 * n:] = -(self.Minv_Mhc @ self.C_acc) - q * (Minv @ Qhc @ self.C_d)
        Ap[:, 2 * n:, 2 * n:] = self.A_a
        Bpw = -(q / V) * (ia.Q_hG @ Minv.T)
        Bpw = np.concatenate([np.zeros((nf, n)), Bpw, np.zeros((nf, nxa))], axis=1)
        rows = []
        grows = []
        out = model.outputs
        for kind, ref in self.sensor_rows:
            if kind == "output":
                i = ref
                D2 = out.D2[i]
                # acceleration outputs through the momentum equation (seed Eq. 9)
                c_xi = out.D0[i] + D2 @ Ap[:, n:2 * n, :n]
                c_v = out.D1[i] + D2 @ Ap[:, n:2 * n, n:2 * n]
                c_a = D2 @ Ap[:, n:2 * n, 2 * n:]
                if out.D2c is not None:
                    c_a = c_a + out.D2c[i] @ self.C_acc
                g = D2 @ Bpw[:, n:2 * n].T
                if ia.Q_yh is not None:
                    c_xi = c_xi + q * ia.Q_yh[:, i, :]
                if ia.Q_yc is not None:
                    c_a = c_a + q * (ia.Q_yc[:, i, :] @ self.C_d)
                if ia.Q_yG is not None:
                    g = g + (q / V) * ia.Q_yG[:, i]
                rows.append(np.concatenate([np.broadcast_to(c_xi, (nf, n)),
                                            np.broadcast_to(c_v, (nf, n)),
                                            np.broadcast_to(c_a, (nf, nxa))], axis=1))
                grows.append(np.broadcast_to(g, (nf,)))
            else:
                sel = {"delta": self.C_d, "rate": self.C_r, "acc": self.C_acc}[kind][ref]
                r = np.zeros((nf, nsp), complex)
                r[:, 2 * n:] = sel
                rows.append(r)
                grows.append(np.zeros(nf, complex))
        Cp = np.stack(rows, axis=1) if rows else np.zeros((nf, 0, nsp), complex)
        CGp = np.stack(grows, axis=1) if grows else np.zeros((nf, 0), complex)
        return Ap, Bpw, Cp, CGp

    def closed_loop(self, model: Model, ia, omega, q, V):
        """A_v(i w) (nf, ns, ns) and B_vw(i w) (nf, ns) of seed Eqs. (11)-(12)."""
        Ap, Bpw, Cp, CGp = self._plant(model, ia, omega, q, V)
        c = self.law.controller
        Bp = np.vstack([np.zeros((2 * self.n, self.B_a.shape[1])), self.B_a])
        nsp, nxc = Ap.shape[1], c.nx
        nf = omega.size
        Av = np.zeros((nf, nsp + nxc, nsp + nxc), complex)
        Av[:, :nsp, :nsp] = Ap + Bp @ self.K_py @ Cp
        Av[:, :nsp, nsp:] = Bp @ self.K_pc
        Av[:, nsp:, :nsp] = c.B @ self.K_cy @ Cp
        Av[:, nsp:, nsp:] = c.A + c.B @ self.K_cc
        Bvw = np.concatenate([Bpw + (Bp @ self.K_py @ CGp[..., None])[..., 0],
                              (c.B @ self.K_cy @ CGp[..., None])[..., 0]], axis=1)
        return Av, Bvw

    def assemble_matrices(self, model: Model, ia, omega, q, V):
        """(i w I - A_v) and the gust right-hand side B_vw, for seed Eq. (30)."""
        Av, Bvw = self.closed_loop(model, ia, omega, q, V)
        Z = (1j * omega)[:, None, None] * np.eye(self.ns) - Av
        return Z, Bvw

    # -- the same loop in the modal coordinates alone ------------------------------------
    def loop_blocks(self):
        """Constant-coefficient pieces of the loop, for :meth:`reduced` (computed once).

        With z = {x_a, X_c} the actuator and controller states and
        sigma = {delta, s delta, s^2 delta} = C_sig z (3 nc), the closed loop's
        z rows are s z = A_zz z + B_z y_p (constant A_zz, B_z): the
        frequency dependence reaches z only through the sensors y_p.

        Returns
        -------
        Ab : ndarray, shape (nz, nz)
            D^-1 A_zz D, balanced (:func:`_balance`: D diagonal, powers of 2, so
            exact): the companion realisations mix scales (1 against a^3).
        Bb : ndarray, shape (nz, n_yp)
            D^-1 B_z.
        Cb : ndarray, shape (3 nc, nz)
            C_sig D; C_sig (sI - A_zz)^-1 B_z = Cb (sI - Ab)^-1 Bb.
        """
        return self._loop_blocks

    @functools.cached_property
    def _loop_blocks(self):
        """:meth:`loop_blocks`, once per system, as read-only arrays.

        Every frequency grid and the stability count of the system reuse them.
        """
        c = self.law.controller
        nxa, nxc = self.n_xa, c.nx
        nz = nxa + nxc
        A = np.zeros((nz, nz))
        A[:nxa, :nxa] = self.A_a
        A[:nxa, nxa:] = self.B_a @ self.K_pc
        A[nxa:, nxa:] = c.A + c.B @ self.K_cc
        Bz = np.vstack([self.B_a @ self.K_py, c.B @ self.K_cy])
        Cs = np.zeros((3 * self.C_d.shape[0], nz))
        Cs[:, :nxa] = np.vstack([self.C_d, self.C_r, self.C_acc])
        d = _balance(A)
        out = (A / d[:, None] * d[None, :], Bz / d[:, None], Cs * d[None, :])
        for x in out:
            x.setflags(write=False)
        return out

    @functools.cached_property
    def _driven(self) -> frozenset:
        """Indices of the surfaces the law drives (their rows of C_d are not zero).

        The loop's map R to the other surfaces' sigma is zero exactly (their rows of
        :meth:`loop_blocks`' Cb are), so their terms of G_s R are left out.
        """
        return frozenset(np.flatnonzero(np.any(self.C_d != 0, axis=1)).tolist())

    @functools.cached_property
    def _hessenberg_blocks(self):
        """(H, Q^T Bb, Cb Q) with Ab = Q H Q^T, H upper Hessenberg (:func:`_hessenberg`), read-only.

        T_s(s) = Cb Q (sI - H)^-1 Q^T Bb: the resolvent of a Hessenberg matrix is one
        elimination with a single subdiagonal per frequency (:func:`_hessenberg_resolvent`).
        """
        Ab, Bb, Cb = self.loop_blocks()
        Q, H = _hessenberg(Ab)
        out = (H, Q.T @ Bb, Cb @ Q)
        for x in out:
            x.setflags(write=False)
        return out

    def reduced(self, model: Model, ia, omega, q, V, rhs: bool = True, det: bool = True):
        """Return the closed loop as an n x n system in xi: :class:`gustloads.solver.ReducedSystem`.

        Eliminating v = s xi exactly (s = i w) and writing the sensors as
        y_p = C_xi xi + C_as sigma + g_w,

            C_xi = D0 + s D1 + s^2 D2 + q Q_yh,  C_as = [q Q_yc, 0, D2c],
            g_w = (q/V) Q_yG

        (for a surface sensor, C_as selects its sigma entry), the actuator and
        controller states follow from sigma = T_s(s) y_p,
        T_s = C_sig (sI - A_zz)^-1 B_z, by one batched solve of the balanced
        nz x nz pencil over the frequencies (:meth:`loop_blocks`). Closing the
        sensor loop, sigma = R (C_xi xi + g_w) with
        R = T_s (I - C_as T_s)^-1 (n_yp x n_yp solves), and the momentum rows

            (-w^2 M + i w B + K + q Q_hh) xi + G_s sigma = -(q/V) Q_hG,
            G_s = [q Q_hc, 0, M_hc],

        become (F + G_s R C_xi) xi = -(q/V) Q_hG - G_s R g_w: per frequency
        O(n^2 n_yp) work besides the n x n solve. The determinant is exactly
        det(s I - A_v) = det(M)^-1 prod(s - lambda(A_zz)) det(I - C_as T_s)
        det(F + G_s R C_xi) (block eliminations; the first-order sensor rows
        differ from C_xi by D2 times the momentum rows, a row operation).
        """
        st = model.structure
        out = model.outputs
        n = self.n
        nf = omega.size
        nc = self.C_d.shape[0]
        s = 1j * np.asarray(omega, float)
        H, Bq, Cq = self._hessenberg_blocks
        # s on an eigenvalue of A_zz gives inf/NaN rows: the solver re-solves those on the
        # full system
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            nz, nyp = Bq.shape
            # T_s(s) = Cb (sI - Ab)^-1 Bb on the Hessenberg form of the balanced loop: one
            # elimination with partial pivoting per frequency, batched (a Jordan block of
            # repeated actuator poles is no special case); NaN where s is an eigenvalue
            Ts, log_det_z = _loop_transfer(s, H, Bq, Cq)  # (nf, 3 nc, n_yp)
            # sensors
            Cxi = np.zeros((nf, nyp, n), complex)
            Cas = np.zeros((nf, nyp, 3 * nc), complex)
            gw = np.zeros((nf, nyp), complex)
            for r, (kind, ref) in enumerate(self.sensor_rows):
                if kind == "output":
                    # D0 + s D1 + s^2 D2, the zero rows' terms left out (acceleration
                    # sensors have D2 alone)
                    c = Cxi[:, r]
                    if np.any(out.D0[ref]):
                        c += out.D0[ref]
                    if np.any(out.D1[ref]):
                        c += s[:, None] * out.D1[ref]
                    if np.any(out.D2[ref]):
                        c += (s**2)[:, None] * out.D2[ref]
                    # (rows of Q_yh, Q_yc outside the tables' live rows are zero exactly)
                    if ia.Q_yh is not None and _live_row(ia.yh_rows, ref):
                        Cxi[:, r] += q * ia.Q_yh[:, ref, :]
                    if ia.Q_yc is not None and _live_row(ia.yc_rows, ref):
                        Cas[:, r, :nc] = q * ia.Q_yc[:, ref, :]
                    if out.D2c is not None:
                        Cas[:, r, 2 * nc:] = out.D2c[ref]
                    if ia.Q_yG is not None:
                        gw[:, r] = (q / V) * ia.Q_yG[:, ref]
                else:
                    Cas[:, r, {"delta": 0, "rate": 1, "acc": 2}[kind] * nc + ref] = 1.0
            loop = np.eye(nyp) - Cas @ Ts  # (nf, n_yp, n_yp)
            if nyp == 1:  # one sensor: the loop is a scalar (NaN where it vanishes)
                l11 = loop[:, 0, 0]
                R = Ts / np.where(l11 != 0, l11, np.nan)[:, None, None]
            else:
                R = np.swapaxes(_solve_or_nan(np.swapaxes(loop, 1, 2), np.swapaxes(Ts, 1, 2)),
                                1, 2)
            # G_s R = q Q_hc R_delta + M_hc R_acc (G_s's rate block is zero), over the surfaces
            # that force the modes and that the law drives (the others' terms are zero)
            hc, mc = surface_selection(model, ia)
            GR = np.zeros((nf, n, nyp), complex)
            drv = self._driven
            for j in (j for j in hc.tolist() if j in drv):
                GR += (q * ia.Q_hc[:, :, j])[:, :, None] * R[:, j, None, :]
            for j in (j for j in mc.tolist() if j in drv):
                GR += model.controls.M_hc[None, :, j, None] * R[:, 2 * nc + j, None, :]
            Zm = modal_matrix(ia, st.M_hh, st.B_hh, st.K_hh, omega, q)
            b = update = None
            if rhs:
                b0 = -(q / V) * ia.Q_hG
                # one sensor: a product per entry (a batched (n x 1)(1 x 1) matmul costs more)
                b = (b0 - GR[:, :, 0] * gw) if nyp == 1 else b0 - (GR @ gw[..., None])[..., 0]
                # the same Z and rhs as an update of the open loop's: G_s R = B_s R_s with
                # B_s the live columns of [q Q_hc, M_hc] (solver.surface_columns)
                if nyp and hc.size + mc.size:
                    update = LowRankUpdate(Z0=Zm, b0=b0, R=np.concatenate(
                        [R[:, hc], R[:, 2 * nc + mc]], axis=1), W=Cxi, g=-gw, U=GR)
            if update is not None and not det:
                Z = None  # the responses alone: the solver works from the update
            elif nyp == 0:
                Z = Zm.copy()
            else:
                # + G_s R C_xi as rank-one terms (cheaper than a batched (n x 1)(1 x n)
                # matmul), into a new array: modal_matrix's may be shared, and the caller
                # scales Z in place
                Z = np.multiply(GR[:, :, 0, None], Cxi[:, 0, None, :])
                Z += Zm
                for r in range(1, nyp):
                    Z += GR[:, :, r, None] * Cxi[:, r, None, :]
            rest = None
            if det:
                if nyp == 1:
                    logdet_loop = np.log(l11)
                else:
                    sign, logabs = (np.linalg.slogdet(loop) if nyp
                                    else (np.ones(nf), np.zeros(nf)))
                    logdet_loop = logabs + 1j * np.angle(sign)
                # log det(sI - A_zz) from the same elimination (the balancing and the
                # Hessenberg reduction are similarities: the same determinant)
                lam = log_det_z
                _, logdet_m = np.linalg.slogdet(st.M_hh)
                rest = lam + logdet_loop - logdet_m

        def recover(xi):
            if nyp == 1:
                sig = R[:, :, 0] * (np.einsum("fj,fj->f", Cxi[:, 0], xi) + gw[:, 0])[:, None]
            else:
                sig = (R @ ((Cxi @ xi[..., None])[..., 0] + gw)[..., None])[..., 0]
            return xi, sig[:, :nc], sig[:, nc:2 * nc], sig[:, 2 * nc:]

        return ReducedSystem(Z=Z, rhs=b, recover=recover, log_det_rest=rest, update=update)

    def xi_delta(self, X):
        """Modal coordinates (nf, n), deflections (nf, nc) and s^2 delta (nf, nc) from X."""
        n = self.n
        xa = X[:, 2 * n:2 * n + self.n_xa]
        return X[:, :n], xa @ self.C_d.T, xa @ self.C_r.T, xa @ self.C_acc.T


def _live_row(rows, i: int) -> bool:
    """Whether row ``i`` is among a table's live rows (None: every row is)."""
    return rows is None or i in rows.tolist()


BALANCE_RADIX = 2.0
"""Scale factors of :func:`_balance` are powers of this (exact in floating point)."""


def _balance(A: np.ndarray) -> np.ndarray:
    """Diagonal scaling d that balances A: D^-1 A D has rows and columns of like norms.

    The iteration of Parlett and Reinsch (as LAPACK's gebal without permutations):
    each state's off-diagonal row and column 1-norms are brought within a factor of
    the radix of each other by powers of the radix, until no scale changes by 5 %.

    Parameters
    ----------
    A : ndarray, shape (n, n), real

    Returns
    -------
    d : ndarray, shape (n,)
        D = diag(d).
    """
    n = A.shape[0]
    B = np.array(A, float)
    d = np.ones(n)
    r2 = BALANCE_RADIX**2
    for _ in range(100 * max(n, 1)):
        done = True
        for i in range(n):
            c = np.abs(B[:, i]).sum() - abs(B[i, i])
            r = np.abs(B[i, :]).sum() - abs(B[i, i])
            if c == 0.0 or r == 0.0:
                continue
            s, f = c + r, 1.0
            while c < r / BALANCE_RADIX:
                f, c = f * BALANCE_RADIX, c * r2
            while c > r * BALANCE_RADIX:
                f, c = f / BALANCE_RADIX, c / r2
            if (c + r) / f < 0.95 * s:
                done = False
                d[i] *= f
                B[i, :] /= f
                B[:, i] *= f
        if done:
            break
    return d


def _hessenberg(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthogonal reduction of a real square matrix to upper Hessenberg form (Householder).

    Parameters
    ----------
    A : ndarray, shape (n, n), real

    Returns
    -------
    Q : ndarray, shape (n, n)
        Orthogonal, A = Q H Q^T.
    H : ndarray, shape (n, n)
        Zero below the first subdiagonal (set exactly).
    """
    H = np.array(A, float)
    n = H.shape[0]
    Q = np.eye(n)
    for k in range(n - 2):
        v = H[k + 1:, k].copy()
        a = np.linalg.norm(v)
        if a == 0.0:
            continue
        v[0] += np.copysign(a, v[0])
        v /= np.linalg.norm(v)
        H[k + 1:, :] -= 2.0 * np.outer(v, v @ H[k + 1:, :])
        H[:, k + 1:] -= 2.0 * np.outer(H[:, k + 1:] @ v, v)
        Q[:, k + 1:] -= 2.0 * np.outer(Q[:, k + 1:] @ v, v)
    return Q, np.triu(H, -1)


_TRANSFERS: dict[bytes, tuple] = {}
_TRANSFERS_SIZE = 16
"""Loop transfers :func:`_loop_transfer` keeps, least recently used out first (a law's on
a grid: a few tens of kB each)."""
_TRANSFERS_MIN = 64
"""Frequencies below which :func:`_loop_transfer` keeps nothing."""


def _loop_transfer(s: np.ndarray, H: np.ndarray, Bq: np.ndarray, Cq: np.ndarray):
    """T_s(s) = Cq (sI - H)^-1 Bq (nf, 3 nc, n_yp) and log det(sI - H) (nf,), read-only.

    They depend on the law and the frequencies alone, not on the flight condition: a
    deck's PSD grid is often the same at every flight condition, so each law's transfer
    on it is computed once per process (keyed by the bytes of all four arrays, so a
    hit is the same computation).
    """
    if s.size < _TRANSFERS_MIN:  # refinements of the stability count: not worth a slot
        Y, log_det = _hessenberg_resolvent(s, H, Bq)
        return Cq @ Y, log_det
    key = b"".join((np.int64(a.size).tobytes() + np.ascontiguousarray(a).tobytes())
                   for a in (s, H, Bq, Cq))
    hit = _TRANSFERS.pop(key, None)
    if hit is not None:
        _TRANSFERS[key] = hit  # most recently used last
        return hit
    Y, log_det = _hessenberg_resolvent(s, H, Bq)
    Ts = Cq @ Y
    for a in (Ts, log_det):
        a.setflags(write=False)
    if len(_TRANSFERS) >= _TRANSFERS_SIZE:
        _TRANSFERS.pop(next(iter(_TRANSFERS)))
    _TRANSFERS[key] = (Ts, log_det)
    return Ts, log_det


def _hessenberg_resolvent(s: np.ndarray, H: np.ndarray, B: np.ndarray):
    """Solve (s I - H) Y = B at every s, and log det(s I - H); H upper Hessenberg.

    Gaussian elimination with partial pivoting, batched over the frequencies: with
    one subdiagonal, each step compares and eliminates two rows (backward stable, as
    LU of the dense matrix; growth at most n). Where a pivot is exactly zero (s an
    eigenvalue) the rows are inf/NaN and the logarithm -inf.

    Parameters
    ----------
    s : ndarray, shape (nf,), complex
    H : ndarray, shape (n, n), real
    B : ndarray, shape (n, m), real

    Returns
    -------
    Y : ndarray, shape (nf, n, m), complex
    log_det : ndarray, shape (nf,), complex
        log|det| + i arg(det).
    """
    nf, n = s.size, H.shape[0]
    m = B.shape[1]
    if n == 0:
        return np.zeros((nf, 0, m), complex), np.zeros(nf, complex)
    # frequencies last: each row operation is on contiguous vectors of all frequencies
    A = np.empty((n, n + m, nf), complex)
    A[:, :n] = -H[:, :, None]
    d = np.arange(n)
    A[d, d] += s
    A[:, n:] = B[:, :, None]
    flips = np.zeros(nf)
    for k in range(n - 1):
        top, bot = A[k, k:], A[k + 1, k:]
        swap = np.abs(bot[0]) > np.abs(top[0])
        if swap.any():
            top, bot = np.where(swap, bot, top), np.where(swap, top, bot)
            flips += swap
            A[k, k:] = top
        A[k + 1, k:] = bot - (bot[0] / top[0]) * top
    piv = A[d, d]  # (n, nf)
    Y = A[:, n:]  # (n, m, nf), a view: back-substitution in place
    for k in range(n - 1, -1, -1):
        Y[k] /= piv[k]
        if k:
            Y[:k] -= A[:k, k, None] * Y[k]
    log_det = np.log(np.abs(piv)).sum(axis=0) + 1j * (np.angle(piv).sum(axis=0) + np.pi * flips)
    return Y.transpose(2, 0, 1), log_det


def _solve_or_nan(A, B):
    """Batched solve A X = B, shape (nf, m, m) and (nf, m, p); NaN where A is singular."""
    if A.shape[1] == 0:
        return np.zeros(B.shape, complex)
    try:
        return np.linalg.solve(A, B)
    except np.linalg.LinAlgError:
        X = np.full(B.shape, np.nan, complex)
        for i in range(A.shape[0]):
            try:
                X[i] = np.linalg.solve(A[i], B[i])
            except np.linalg.LinAlgError:
                pass
        return X


def assemble(model: Model, law: ControlLaw) -> ClosedLoopSystem:
    """Check a control law against a model and build its closed-loop system.

    Raises
    ------
    ModelError
        Unknown sensor or surface, dimension mismatch, actuator of too low
        a relative degree, or a singular algebraic loop; the message names
        the control law.
    """
    who = f"control law '{law.name}'"
    st = model.structure
    n = st.n
    surfaces = tuple(model.controls.names) if model.controls is not None else ()
    nc = len(surfaces)
    needs_acc = model.controls is not None and np.any(model.controls.M_hc != 0)
    # actuators: one realisation per driven surface
    blocks = []
    owner = {}
    for ia, act in enumerate(law.actuators):
        where = f"actuators[{ia}]"
        if not act.surfaces:
            raise _located(f"{who}: actuator '{act.name}' drives no surface", where)
        scale = act.scale or (1.0,) * len(act.surfaces)
        if len(scale) != len(act.surfaces):
            raise _located(f"{who}: actuator '{act.name}': {len(scale)} scale factors for "
                           f"{len(act.surfaces)} surfaces", where)
        rd = _relative_degree(act.num, act.den)
        if rd < 1:
            raise _located(f"{who}: actuator '{act.name}' must be strictly proper", where)
        if rd < 3 and needs_acc:
            raise _located(f"{who}: actuator '{act.name}' has relative degree {rd}; "
                           f"surface accelerations (M_hc) need >= 3", where)
        for j, (s, g) in enumerate(zip(act.surfaces, scale)):
            if s not in surfaces:
                raise _located(f"{who}: actuator '{act.name}' drives unknown surface '{s}'; the "
                               f"model has: {', '.join(surfaces) or 'no control surfaces'}",
                               f"{where}.surfaces[{j}]")
            if s in owner:
                raise _located(f"{who}: surface '{s}' is driven by two actuators",
                               f"{where}.surfaces[{j}]")
            owner[s] = ia
            blocks.append((surfaces.index(s), ia, g, StateSpace.from_tf(act.num, act.den)))
    n_up = len(law.actuators)
    n_xa = sum(b.nx for *_, b in blocks)
    A_a = np.zeros((n_xa, n_xa))
    B_a = np.zeros((n_xa, n_up))
    C_d = np.zeros((nc, n_xa))
    o = 0
    for si, ia, g, b in blocks:
        A_a[o:o + b.nx, o:o + b.nx] = b.A
        B_a[o:o + b.nx, ia] = g * b.B[:, 0]
        C_d[si, o:o + b.nx] = b.C[0]
        o += b.nx
    # relative degree >= 3 makes these exact (no feed-through of the command)
    C_r = C_d @ A_a
    C_acc = C_r @ A_a
    out_names = tuple(model.outputs.names)
    rows = []
    for js, s in enumerate(law.sensors):
        if s in out_names:
            rows.append(("output", out_names.index(s)))
            continue
        surf, _, what = s.rpartition(".")
        if surf in surfaces and what in ("delta", "rate", "acc"):
            if surf not in owner:
                raise _located(f"{who}: sensor '{s}': surface '{surf}' has no actuator",
                               f"sensors[{js}]")
            rows.append((what, surfaces.index(surf)))
            continue
        raise _located(f"{who}: unknown sensor '{s}'; expected a model output "
                       f"({', '.join(out_names)}) or <surface>.delta/.rate/.acc",
                       f"sensors[{js}]")
    c = law.controller
    if c.nu != law.G_cp.shape[0] or c.ny != law.G_pc.shape[1]:
        raise ModelError(f"{who}: controller has {c.nu} inputs and {c.ny} outputs but the "
                         f"gains expect {law.G_cp.shape[0]} and {law.G_pc.shape[1]}")
    loop = np.eye(c.ny) - c.D @ law.G_cc
    if np.linalg.cond(loop) > ALGEBRAIC_LOOP_COND:
        raise ModelError(f"{who}: the algebraic loop (I - D_c G_cc) is singular")
    Y_cX = np.linalg.solve(loop, c.C)
    Y_cy = np.linalg.solve(loop, c.D @ law.G_cp)
    M = st.M_hh
    Mhc = model.controls.M_hc if model.controls is not None else np.zeros((n, 0))
    names = (tuple(st.mode_names) + tuple("d/dt " + m for m in st.mode_names)
             + tuple(f"actuator{i}" for i in range(n_xa))
             + tuple(f"controller{i}" for i in range(c.nx)))
    return ClosedLoopSystem(
        law=law, n=n, n_xa=n_xa, Minv_K=np.linalg.solve(M, st.K_hh),
        Minv_B=np.linalg.solve(M, st.B_hh), Minv_Mhc=np.linalg.solve(M, Mhc),
        Minv_I=np.linalg.solve(M, np.eye(n)), A_a=A_a, B_a=B_a, C_d=C_d, C_r=C_r, C_acc=C_acc,
        sensor_rows=tuple(rows), K_py=law.G_pp + law.G_pc @ Y_cy, K_pc=law.G_pc @ Y_cX,
        K_cy=law.G_cp + law.G_cc @ Y_cy, K_cc=law.G_cc @ Y_cX, Y_cX=Y_cX, Y_cy=Y_cy,
        names=names)
