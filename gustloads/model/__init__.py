"""Aeroelastic model: immutable data classes with shape checks.

A :class:`Model` holds what the equations of motion (seed Eq. 1) need:

    (-w^2 M_hh + i w B_hh + K_hh + q Q_hh(ik)) xi
        = -(-w^2 M_hc + q Q_hc(ik)) delta - (q/V) Q_hG(ik) w_G

with k = w L / V, and the output equation

    y = (D0 + i w D1 - w^2 D2) xi - w^2 D2c delta
        + q (Q_yh xi + Q_yc delta) + (q/V) Q_yG w_G .

Every array is validated at construction (shape, dtype, finiteness, strictly
increasing k) and stored read-only; a failure raises :class:`ModelError`
naming the dataset as it appears in the HDF5 model format
(``/aero/<label>/Q_hh`` ...). This module imports numpy only; the file
format lives in :mod:`gustloads.model.hdf5`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gustloads.errors import ModelError

MACH_TOLERANCE = 1e-6
"""Default tolerance when matching a case Mach number to a tabulated aero set."""


def _frozen(a: np.ndarray) -> np.ndarray:
    # contiguous, so equal models give bit-equal products whatever their source layout
    a = np.ascontiguousarray(np.array(a, copy=True))
    a.setflags(write=False)
    return a


def _check(name: str, value, shape: tuple, kind: str) -> np.ndarray:
    """Validate one array and return a read-only copy.

    ``kind`` is ``"real"`` or ``"complex"``; ``shape`` entries may be None
    (any size).
    """
    try:
        a = np.asarray(value)
    except Exception as exc:  # pragma: no cover - exotic inputs
        raise ModelError(f"{name}: cannot be read as an array ({exc})") from exc
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise ModelError(f"{name}: expected shape {want}, got {tuple(a.shape)}")
    if kind == "real":
        if np.iscomplexobj(a):
            raise ModelError(f"{name}: expected real float64 values, got complex")
        if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
            raise ModelError(f"{name}: expected float64 values, got dtype {a.dtype}")
        a = a.astype(np.float64)
    else:
        if not (np.issubdtype(a.dtype, np.number)):
            raise ModelError(f"{name}: expected complex128 values, got dtype {a.dtype}")
        a = a.astype(np.complex128)
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        raise ModelError(f"{name}: non-finite entry at index {tuple(int(i) for i in bad)}")
    return _frozen(a)


def _names(name: str, value, n: int) -> tuple[str, ...]:
    vals = tuple(v.decode() if isinstance(v, bytes) else str(v) for v in value)
    if len(vals) != n:
        raise ModelError(f"{name}: expected {n} names, got {len(vals)}")
    return vals


SYMMETRY_TOLERANCE = 1e-8
"""Relative asymmetry of K_hh or B_hh beyond which the model is warned about."""


@dataclass(frozen=True)
class Structure:
    """Generalized structural matrices.

    Attributes
    ----------
    M_hh, B_hh, K_hh : ndarray, shape (n, n), float64
        Generalized mass (kg m^2 per unit coordinate^2), damping and stiffness.
        M_hh must be symmetric positive definite.
    mode_names : tuple of str, length n
    """

    M_hh: np.ndarray
    B_hh: np.ndarray
    K_hh: np.ndarray
    mode_names: tuple[str, ...] = ()

    def __post_init__(self):
        M = _check("/structure/M_hh", self.M_hh, (None, None), "real")
        n = M.shape[0]
        if M.shape != (n, n):
            raise ModelError(f"/structure/M_hh: expected a square matrix, got {M.shape}")
        if n == 0:
            raise ModelError("/structure/M_hh: the model has no modes")
        object.__setattr__(self, "M_hh", M)
        object.__setattr__(self, "B_hh", _check("/structure/B_hh", self.B_hh, (n, n), "real"))
        object.__setattr__(self, "K_hh", _check("/structure/K_hh", self.K_hh, (n, n), "real"))
        scale = max(float(np.max(np.abs(M))), np.finfo(float).tiny)
        if np.max(np.abs(M - M.T)) > 1e-10 * scale:
            raise ModelError("/structure/M_hh: expected a symmetric matrix")
        if np.min(np.linalg.eigvalsh(M)) <= 1e-14 * scale:
            raise ModelError("/structure/M_hh: expected a positive definite matrix")
        names = self.mode_names or tuple(f"mode{i + 1}" for i in range(n))
        object.__setattr__(self, "mode_names", _names("/structure/mode_names", names, n))

    @property
    def n(self) -> int:
        """Number of generalized coordinates."""
        return self.M_hh.shape[0]

    @property
    def warnings(self) -> tuple[str, ...]:
        """What is legal but suspicious: a non-symmetric K_hh or B_hh (a structural matrix
        of a conservative system is symmetric; an asymmetric one is often a transposed or
        mixed-up file). Empty when nothing is."""
        out = []
        for name in ("K_hh", "B_hh"):
            a = getattr(self, name)
            scale = float(np.max(np.abs(a)))
            asym = float(np.max(np.abs(a - a.T)))
            if scale > 0 and asym > SYMMETRY_TOLERANCE * scale:
                out.append(f"/structure/{name} is not symmetric (max |{name[0]} - "
                           f"{name[0]}^T| = {asym / scale:.3g} of max |{name[0]}|)")
        return tuple(out)


@dataclass(frozen=True)
class AeroSet:
    """Tabulated aerodynamic force coefficients at one Mach number.

    Attributes
    ----------
    label : str
        Group name in the model file (``/aero/<label>``).
    mach : float
    k : ndarray, shape (nk,)
        Reduced frequencies k = w L / V, strictly increasing, >= 0.
    Q_hh : ndarray, shape (nk, n, n), complex128
        Generalized aerodynamic forces per unit modal displacement (divided by q).
    Q_hj : ndarray, shape (nk, n, nj), complex128, optional
        Generalized force per unit downwash angle of box j.
    x_j : ndarray, shape (nj,)
        Streamwise box positions, m.
    n_z : ndarray, shape (nj,)
        Normal component of each box along the gust direction.
    zone : ndarray, shape (nj,), int
        Aerodynamic zone of each box (seed Eqs. 33-35); zeros if absent.
    Q_hG : ndarray, shape (nk, n), complex128, optional
        Ready gust column referenced to ``x0_G`` (used when Q_hj is absent).
    x0_G : float, optional
        Reference point of ``Q_hG``, m.
    Q_hc : ndarray, shape (nk, n, nc), optional
        Generalized forces per unit control deflection (rad).
    Q_yh, Q_yc : ndarray, shape (nk, ny, n) and (nk, ny, nc), optional
        Aero parts of the outputs per unit modal displacement / deflection.
    Q_yj : ndarray, shape (nk, ny, nj), optional
        Aero part of the outputs per unit box downwash angle.
    Q_yG : ndarray, shape (nk, ny), optional
        Ready output gust column, referenced to ``x0_G``.
    """

    label: str
    mach: float
    k: np.ndarray
    Q_hh: np.ndarray
    Q_hj: np.ndarray | None = None
    x_j: np.ndarray | None = None
    n_z: np.ndarray | None = None
    zone: np.ndarray | None = None
    Q_hG: np.ndarray | None = None
    x0_G: float | None = None
    Q_hc: np.ndarray | None = None
    Q_yh: np.ndarray | None = None
    Q_yc: np.ndarray | None = None
    Q_yj: np.ndarray | None = None
    Q_yG: np.ndarray | None = None

    def validate(self, n: int, nc: int, ny: int) -> None:
        """Check every array against the model sizes; store read-only copies.

        Raises
        ------
        ModelError
            Naming ``/aero/<label>/<dataset>`` and what was expected.
        """
        p = f"/aero/{self.label}/"
        mach = float(self.mach)
        if not np.isfinite(mach) or mach < 0:
            raise ModelError(f"/aero/{self.label}@mach: expected a finite Mach number >= 0, "
                             f"got {self.mach}")
        k = _check(p + "k", self.k, (None,), "real")
        nk = k.size
        if nk < 2:
            raise ModelError(f"{p}k: expected at least 2 reduced frequencies, got {nk}")
        if k[0] < 0:
            raise ModelError(f"{p}k: expected k >= 0, got {k[0]}")
        if np.any(np.diff(k) <= 0):
            i = int(np.argmax(np.diff(k) <= 0))
            raise ModelError(f"{p}k: expected strictly increasing values, k[{i}]={k[i]} "
                             f">= k[{i + 1}]={k[i + 1]}")
        set_ = lambda name, v: object.__setattr__(self, name, v)  # noqa: E731
        set_("mach", mach)
        set_("k", k)
        set_("Q_hh", _check(p + "Q_hh", self.Q_hh, (nk, n, n), "complex"))
        if self.Q_hj is not None:
            Q_hj = _check(p + "Q_hj", self.Q_hj, (nk, n, None), "complex")
            nj = Q_hj.shape[2]
            set_("Q_hj", Q_hj)
            if self.x_j is None:
                raise ModelError(f"{p}x_j: required with Q_hj")
            set_("x_j", _check(p + "x_j", self.x_j, (nj,), "real"))
            n_z = np.ones(nj) if self.n_z is None else self.n_z
            set_("n_z", _check(p + "n_z", n_z, (nj,), "real"))
            zone = np.zeros(nj, dtype=np.int64) if self.zone is None else self.zone
            z = np.asarray(zone)
            if z.shape != (nj,) or not np.issubdtype(z.dtype, np.integer):
                raise ModelError(f"{p}zone: expected ({nj},) integers, got {z.shape} {z.dtype}")
            set_("zone", _frozen(z.astype(np.int64)))
            if self.Q_yj is not None:
                set_("Q_yj", _check(p + "Q_yj", self.Q_yj, (nk, ny, nj), "complex"))
            if self.Q_yG is not None:
                raise ModelError(f"{p}Q_yG: give either Q_yj (with Q_hj) or Q_yG (with Q_hG)")
        elif self.Q_hG is not None:
            set_("Q_hG", _check(p + "Q_hG", self.Q_hG, (nk, n), "complex"))
            if self.x0_G is None or not np.isfinite(float(self.x0_G)):
                raise ModelError(f"{p}Q_hG@x0: the reference point x0 (m) is required")
            set_("x0_G", float(self.x0_G))
            if self.Q_yG is not None:
                set_("Q_yG", _check(p + "Q_yG", self.Q_yG, (nk, ny), "complex"))
            if self.Q_yj is not None:
                raise ModelError(f"{p}Q_yj: give either Q_yj (with Q_hj) or Q_yG (with Q_hG)")
        else:
            raise ModelError(f"{p}: expected a gust forcing, either Q_hj (with x_j, n_z) or Q_hG")
        if self.Q_hc is not None:
            set_("Q_hc", _check(p + "Q_hc", self.Q_hc, (nk, n, nc), "complex"))
        elif nc:
            set_("Q_hc", _frozen(np.zeros((nk, n, nc), complex)))
        if self.Q_yh is not None:
            set_("Q_yh", _check(p + "Q_yh", self.Q_yh, (nk, ny, n), "complex"))
        if self.Q_yc is not None:
            set_("Q_yc", _check(p + "Q_yc", self.Q_yc, (nk, ny, nc), "complex"))

    @property
    def has_boxes(self) -> bool:
        """True when the gust forcing is given per box (Q_hj)."""
        return self.Q_hj is not None


@dataclass(frozen=True)
class Controls:
    """Control surfaces.

    Attributes
    ----------
    names : tuple of str, length nc
    M_hc : ndarray, shape (n, nc)
        Inertial coupling of the surfaces into the modes, per rad.
    """

    names: tuple[str, ...]
    M_hc: np.ndarray

    def validate(self, n: int) -> None:
        nc = len(self.names)
        object.__setattr__(self, "names", _names("/controls/names", self.names, nc))
        object.__setattr__(self, "M_hc", _check("/controls/M_hc", self.M_hc, (n, nc), "real"))

    @property
    def nc(self) -> int:
        return len(self.names)


@dataclass(frozen=True)
class Outputs:
    """Output (load and sensor) recovery.

    Attributes
    ----------
    names, units : tuple of str, length ny
    D0, D1, D2 : ndarray, shape (ny, n)
        Coefficients of xi, xi-dot and xi-double-dot.
    D2c : ndarray, shape (ny, nc), optional
        Coefficient of the control-surface acceleration.
    """

    names: tuple[str, ...]
    units: tuple[str, ...]
    D0: np.ndarray
    D1: np.ndarray
    D2: np.ndarray
    D2c: np.ndarray | None = None

    def validate(self, n: int, nc: int) -> None:
        ny = len(self.names)
        object.__setattr__(self, "names", _names("/outputs/names", self.names, ny))
        object.__setattr__(self, "units", _names("/outputs/units", self.units, ny))
        if len(set(self.names)) != ny:
            raise ModelError("/outputs/names: output names must be unique")
        for d in ("D0", "D1", "D2"):
            object.__setattr__(self, d, _check(f"/outputs/{d}", getattr(self, d), (ny, n), "real"))
        if self.D2c is not None:
            object.__setattr__(self, "D2c", _check("/outputs/D2c", self.D2c, (ny, nc), "real"))

    @property
    def ny(self) -> int:
        return len(self.names)


@dataclass(frozen=True)
class Model:
    """A complete aeroelastic model (model file format_version 1).

    Attributes
    ----------
    name : str
    reference_length : float
        L in m; the reduced frequency is k = w L / V.
    structure : Structure
    aero : tuple of AeroSet
        One per Mach number, distinct Mach numbers.
    outputs : Outputs
    controls : Controls, optional
    gust_reference_x : float, optional
        Default gust reference point x0, m.
    description : str
    """

    name: str
    reference_length: float
    structure: Structure
    aero: tuple[AeroSet, ...]
    outputs: Outputs
    controls: Controls | None = None
    gust_reference_x: float | None = None
    description: str = ""
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        L = float(self.reference_length)
        if not np.isfinite(L) or L <= 0:
            raise ModelError(f"@reference_length: expected a positive length in m, got "
                             f"{self.reference_length}")
        object.__setattr__(self, "reference_length", L)
        if self.gust_reference_x is not None:
            x0 = float(self.gust_reference_x)
            if not np.isfinite(x0):
                raise ModelError("@gust_reference_x: expected a finite position in m")
            object.__setattr__(self, "gust_reference_x", x0)
        n = self.structure.n
        nc = 0
        if self.controls is not None:
            self.controls.validate(n)
            nc = self.controls.nc
        self.outputs.validate(n, nc)
        aero = tuple(self.aero)
        if not aero:
            raise ModelError("/aero: the model has no aerodynamic set")
        for a in aero:
            a.validate(n, nc, self.outputs.ny)
        machs = sorted(a.mach for a in aero)
        if any(b - a <= MACH_TOLERANCE for a, b in zip(machs, machs[1:])):
            raise ModelError("/aero: two aero sets have the same Mach number")
        labels = [a.label for a in aero]
        if len(set(labels)) != len(labels):
            raise ModelError("/aero: aero set labels must be unique")
        object.__setattr__(self, "aero", aero)

    @property
    def n_modes(self) -> int:
        return self.structure.n

    @property
    def warnings(self) -> tuple[str, ...]:
        """Model-level warnings (see :attr:`Structure.warnings`), to be carried by every
        case of the model."""
        return self.structure.warnings

    @property
    def n_controls(self) -> int:
        return 0 if self.controls is None else self.controls.nc

    @property
    def n_outputs(self) -> int:
        return self.outputs.ny

    @property
    def machs(self) -> tuple[float, ...]:
        return tuple(a.mach for a in self.aero)

    def aero_for_mach(self, mach: float, tol: float = MACH_TOLERANCE) -> AeroSet:
        """The aero set whose Mach number is within ``tol`` of ``mach``.

        Raises
        ------
        ModelError
            When no tabulated Mach number is close enough.
        """
        best = min(self.aero, key=lambda a: abs(a.mach - mach))
        if abs(best.mach - mach) > tol:
            have = ", ".join(f"{m:g}" for m in self.machs)
            raise ModelError(f"model '{self.name}': no aero set at Mach {mach:g} "
                             f"(tolerance {tol:g}); tabulated: {have}")
        return best
