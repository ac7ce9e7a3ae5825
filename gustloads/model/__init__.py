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

SYMMETRIES = ("symmetric", "antisymmetric", "full")
"""Values of an aero set's ``symmetry`` (docs/model-format.md, format 1.1)."""
AXES = ("vertical", "lateral")
"""Gust axes: vertical (gust velocity along +z) and lateral (along +y)."""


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
        dtype = np.float64
    else:
        if not (np.issubdtype(a.dtype, np.number)):
            raise ModelError(f"{name}: expected complex128 values, got dtype {a.dtype}")
        dtype = np.complex128
    # one copy, cast and contiguous at once (as _frozen): a model's tables are megabytes,
    # and each copy of them is as many fresh pages for a process loading it
    a = np.array(a, dtype=dtype, order="C")
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        raise ModelError(f"{name}: non-finite entry at index {tuple(int(i) for i in bad)}")
    a.setflags(write=False)
    return a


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
        """Check shapes, symmetry and definiteness of the structural matrices."""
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
        """What is legal but suspicious; empty when nothing is.

        A non-symmetric K_hh or B_hh (a structural matrix of a conservative system is
        symmetric; an asymmetric one is often a transposed or mixed-up file).
        """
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
    n_y : ndarray, shape (nj,), optional
        Lateral component of each box normal (format 1.1; absent: zero).
    symmetry : str
        ``"symmetric"`` (default, every format-1.0 set), ``"antisymmetric"``
        or ``"full"``: the boundary condition at the x-z plane the set's
        aerodynamics were computed with (format 1.1). A symmetric set is forced
        by vertical gusts only, an antisymmetric one by lateral gusts only, a
        full (full-span) set by both through ``n_z`` and ``n_y``.
    Q_hG_y, Q_yG_y : ndarray, shapes (nk, n) and (nk, ny), optional
        Ready lateral gust columns (form B, format 1.1), referenced to ``x0_G``.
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
    n_y: np.ndarray | None = None
    symmetry: str = "symmetric"
    Q_hG_y: np.ndarray | None = None
    Q_yG_y: np.ndarray | None = None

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
        sym = self.symmetry
        if sym not in SYMMETRIES:
            raise ModelError(f"/aero/{self.label}@symmetry: expected one of "
                             f"{', '.join(SYMMETRIES)}, got {sym!r}")
        if self.Q_hj is not None:
            Q_hj = _check(p + "Q_hj", self.Q_hj, (nk, n, None), "complex")
            nj = Q_hj.shape[2]
            set_("Q_hj", Q_hj)
            if self.x_j is None:
                raise ModelError(f"{p}x_j: required with Q_hj")
            set_("x_j", _check(p + "x_j", self.x_j, (nj,), "real"))
            # v1 default n_z = 1; an antisymmetric set has no vertical forcing
            default_nz = np.zeros(nj) if sym == "antisymmetric" else np.ones(nj)
            n_z = default_nz if self.n_z is None else self.n_z
            set_("n_z", _check(p + "n_z", n_z, (nj,), "real"))
            if self.n_y is not None:
                set_("n_y", _check(p + "n_y", self.n_y, (nj,), "real"))
            # a vertical gust is symmetric about the x-z plane, a lateral one antisymmetric
            if sym == "antisymmetric" and np.any(self.n_z != 0):
                raise ModelError(f"{p}n_z: must be zero in an antisymmetric set (a vertical "
                                 f"gust has no antisymmetric part)")
            if sym == "symmetric" and self.n_y is not None and np.any(self.n_y != 0):
                raise ModelError(f"{p}n_y: must be zero or absent in a symmetric set (a lateral "
                                 f"gust has no symmetric part)")
            if sym == "antisymmetric" and self.n_y is None:
                raise ModelError(f"{p}n_y: required in an antisymmetric set (its lateral "
                                 f"gust forcing)")
            zone = np.zeros(nj, dtype=np.int64) if self.zone is None else self.zone
            z = np.asarray(zone)
            if z.shape != (nj,) or not np.issubdtype(z.dtype, np.integer):
                raise ModelError(f"{p}zone: expected ({nj},) integers, got {z.shape} {z.dtype}")
            set_("zone", _frozen(z.astype(np.int64)))
            if self.Q_yj is not None:
                set_("Q_yj", _check(p + "Q_yj", self.Q_yj, (nk, ny, nj), "complex"))
            if self.Q_yG is not None:
                raise ModelError(f"{p}Q_yG: give either Q_yj (with Q_hj) or Q_yG (with Q_hG)")
            for name in ("Q_yG_y", "Q_hG_y"):
                if getattr(self, name) is not None:
                    raise ModelError(f"{p}{name}: give either Q_hj with n_y or ready lateral "
                                     f"columns (Q_hG_y, Q_yG_y), not both")
        elif self.Q_hG is not None or self.Q_hG_y is not None:
            for name, w in (("Q_hG", n), ("Q_yG", ny), ("Q_hG_y", n), ("Q_yG_y", ny)):
                if getattr(self, name) is not None:
                    set_(name, _check(p + name, getattr(self, name), (nk, w), "complex"))
            if self.Q_hG is None and self.Q_yG is not None:
                raise ModelError(f"{p}Q_yG: given without Q_hG")
            if self.Q_hG_y is None and self.Q_yG_y is not None:
                raise ModelError(f"{p}Q_yG_y: given without Q_hG_y")
            if self.x0_G is None or not np.isfinite(float(self.x0_G)):
                raise ModelError(f"{p}Q_hG@x0: the reference point x0 (m) is required")
            set_("x0_G", float(self.x0_G))
            if sym == "antisymmetric":
                # written as zeros for format-1.0 readers; no vertical forcing either way
                for name in ("Q_hG", "Q_yG"):
                    a = getattr(self, name)
                    if a is not None and np.any(a != 0):
                        raise ModelError(f"{p}{name}: must be zero in an antisymmetric set (a "
                                         f"vertical gust has no antisymmetric part)")
                    set_(name, None)
                if self.Q_hG_y is None:
                    raise ModelError(f"{p}Q_hG_y: required in an antisymmetric form-B set")
            elif self.Q_hG is None:
                raise ModelError(f"{p}Q_hG: required (the vertical gust column)")
            if sym == "symmetric" and self.Q_hG_y is not None:
                raise ModelError(f"{p}Q_hG_y: not allowed in a symmetric set (a lateral gust "
                                 f"has no symmetric part)")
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

    def normals(self, axis: str) -> np.ndarray | None:
        """Per-box normal components along a gust axis, or None (no forcing).

        Parameters
        ----------
        axis : {"vertical", "lateral"}

        Returns
        -------
        ndarray, shape (nj,), or None
            ``n_z`` or ``n_y``; None when the set is not forced along ``axis``
            (a symmetric set laterally, an antisymmetric one vertically, an
            absent or all-zero ``n_y``).
        """
        if axis not in AXES:
            raise ValueError(f"unknown gust axis {axis!r}; expected one of {AXES}")
        if axis == "vertical":
            return None if self.symmetry == "antisymmetric" else self.n_z
        if self.symmetry == "symmetric" or self.n_y is None or not np.any(self.n_y):
            return None
        return self.n_y

    def forced(self, axis: str) -> bool:
        """Tell whether a gust along ``axis`` forces this set (a non-zero gust column)."""
        if self.has_boxes:
            return self.normals(axis) is not None
        return (self.Q_hG if axis == "vertical" else self.Q_hG_y) is not None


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
        """Check the arrays against n modes; raise ModelError naming the dataset."""
        nc = len(self.names)
        object.__setattr__(self, "names", _names("/controls/names", self.names, nc))
        object.__setattr__(self, "M_hc", _check("/controls/M_hc", self.M_hc, (n, nc), "real"))

    @property
    def nc(self) -> int:
        """Number of control surfaces."""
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
        """Check the arrays against n modes and nc surfaces; raise ModelError naming the dataset."""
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
        """Number of outputs."""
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
        One per Mach number, or a symmetric and an antisymmetric set sharing
        one (format 1.1); sorted by Mach, then symmetry.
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
    _by_mach: tuple = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self):
        """Check the parts against each other (sizes, aero sets, names)."""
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
        aero = tuple(sorted(aero, key=lambda a: (a.mach, SYMMETRIES.index(a.symmetry))))
        labels = [a.label for a in aero]
        if len(set(labels)) != len(labels):
            raise ModelError("/aero: aero set labels must be unique")
        groups: list[list[AeroSet]] = []
        for a in aero:
            if groups and a.mach - groups[-1][0].mach <= MACH_TOLERANCE:
                groups[-1].append(a)
            else:
                groups.append([a])
        combined = []
        for g in groups:
            kinds = [a.symmetry for a in g]
            if len(g) > 1 and sorted(kinds) != ["antisymmetric", "symmetric"]:
                raise ModelError(f"/aero: two aero sets have the same Mach number "
                                 f"({', '.join(a.label for a in g)}: {', '.join(kinds)}); "
                                 f"only a symmetric and an antisymmetric set may share one")
            combined.append(g[0] if len(g) == 1 else _combine_halves(*g, n=n, nc=nc,
                                                                   ny=self.outputs.ny))
        object.__setattr__(self, "aero", aero)
        object.__setattr__(self, "_by_mach", tuple(combined))

    @property
    def n_modes(self) -> int:
        """Number of modes n."""
        return self.structure.n

    @property
    def warnings(self) -> tuple[str, ...]:
        """Model-level warnings (see :attr:`Structure.warnings`).

        Every case of the model carries them.
        """
        return self.structure.warnings

    @property
    def n_controls(self) -> int:
        """Number of control surfaces (0 without controls)."""
        return 0 if self.controls is None else self.controls.nc

    @property
    def n_outputs(self) -> int:
        """Number of model outputs."""
        return self.outputs.ny

    @property
    def machs(self) -> tuple[float, ...]:
        """The distinct tabulated Mach numbers, increasing."""
        return tuple(a.mach for a in self._by_mach)

    def aero_for_mach(self, mach: float, tol: float = MACH_TOLERANCE) -> AeroSet:
        """Return the aero set whose Mach number is within ``tol`` of ``mach``.

        Raises
        ------
        ModelError
            When no tabulated Mach number is close enough.
        """
        best = min(self._by_mach, key=lambda a: abs(a.mach - mach))
        if abs(best.mach - mach) > tol:
            have = ", ".join(f"{m:g}" for m in self.machs)
            raise ModelError(f"model '{self.name}': no aero set at Mach {mach:g} "
                             f"(tolerance {tol:g}); tabulated: {have}")
        return best

    def forced(self, axis: str, mach: float, tol: float = MACH_TOLERANCE) -> bool:
        """Tell whether a gust along ``axis`` forces the model at ``mach`` (non-zero column)."""
        return self.aero_for_mach(mach, tol).forced(axis)


def _combine_halves(a: AeroSet, b: AeroSet, *, n: int, nc: int, ny: int) -> AeroSet:
    """One full-symmetry aero set from a symmetric and an antisymmetric one at one Mach.

    The two halves' aerodynamic forces add (each carries zeros in the modes of
    the other symmetry, checked here); per-box forms are joined box list after
    box list, the symmetric boxes forced by n_z only, the antisymmetric ones by
    n_y only; ready columns are taken from their own half.
    """
    sym, anti = (a, b) if a.symmetry == "symmetric" else (b, a)
    where = f"/aero/{sym.label} and /aero/{anti.label}"
    if sym.k.shape != anti.k.shape or np.any(sym.k != anti.k):
        raise ModelError(f"{where}: a symmetric and an antisymmetric set at one Mach number "
                         f"need the same k table")
    if sym.has_boxes != anti.has_boxes:
        raise ModelError(f"{where}: both sets must use the same gust form (Q_hj or Q_hG)")

    def active(s: AeroSet) -> np.ndarray:
        act = np.any(s.Q_hh != 0, axis=(0, 2)) | np.any(s.Q_hh != 0, axis=(0, 1))
        if s.has_boxes:
            act |= np.any(s.Q_hj != 0, axis=(0, 2))
        return act

    both = np.flatnonzero(active(sym) & active(anti))
    if both.size:
        raise ModelError(f"{where}: mode {int(both[0]) + 1} has aerodynamic forces in both "
                         f"the symmetric and the antisymmetric set; each set must be zero in "
                         f"the modes of the other symmetry")

    def add(x, y):
        if x is None:
            return y
        return x if y is None else x + y

    kw = dict(label=f"{sym.label}+{anti.label}", mach=sym.mach, k=sym.k,
              Q_hh=sym.Q_hh + anti.Q_hh, Q_hc=add(sym.Q_hc, anti.Q_hc),
              Q_yh=add(sym.Q_yh, anti.Q_yh), Q_yc=add(sym.Q_yc, anti.Q_yc), symmetry="full")
    if sym.has_boxes:
        njs, nja = sym.x_j.size, anti.x_j.size
        nk = sym.k.size

        def yj(s, nj):
            return np.zeros((nk, ny, nj), complex) if s.Q_yj is None else s.Q_yj

        kw.update(Q_hj=np.concatenate([sym.Q_hj, anti.Q_hj], axis=2),
                  x_j=np.concatenate([sym.x_j, anti.x_j]),
                  n_z=np.concatenate([sym.n_z, np.zeros(nja)]),
                  n_y=np.concatenate([np.zeros(njs), anti.n_y]),
                  zone=np.concatenate([sym.zone, anti.zone]))
        if sym.Q_yj is not None or anti.Q_yj is not None:
            kw["Q_yj"] = np.concatenate([yj(sym, njs), yj(anti, nja)], axis=2)
    else:
        if sym.x0_G != anti.x0_G:
            raise ModelError(f"{where}: the ready gust columns need the same Q_hG@x0")
        kw.update(Q_hG=sym.Q_hG, Q_yG=sym.Q_yG, Q_hG_y=anti.Q_hG_y, Q_yG_y=anti.Q_yG_y,
                  x0_G=sym.x0_G)
    out = AeroSet(**kw)
    out.validate(n, nc, ny)
    return out
