"""Built-in generic transport aircraft (GTA-like) model of the seed paper.

A straight-wing, T-tail transport of the seed's "Numerical Example": total
mass 7203.7 kg, span 19.0 m, uniform wing chord 2.3 m, length 22.0 m,
height 6.0 m, nine symmetric modes (heave, pitch and seven elastic),
symmetric ailerons, a wing-tip accelerometer and wing loads by force
summation; doublet-lattice aerodynamics (DLR ``panelaero``) at Mach 0.3 on
17 reduced frequencies k = omega L / V from 0 to 3.0 with L = 1.15 m (half
the wing chord). ``docs/gta.md`` describes the model and its data.

Axes: x aft from the nose, y to the right wing tip, z up (the aerodynamic
axes of Nastran / ZAERO). Pitch is the rotation about +y (nose up).

The structure is a half model (right side; fuselage and fin with half
stiffness and half mass, symmetric boundary conditions at the centreline)
and the aerodynamics are those of the right half of an explicitly mirrored
full-span lattice. Every generalized matrix (M_hh, B_hh, K_hh, M_hc, Q_hh,
Q_hc, Q_hj) is that of the complete aircraft, i.e. twice the half model's;
the outputs are the physical loads of the right wing.

:func:`build_gta` is pure (numpy, scipy; ``panelaero`` imported lazily).
The committed ``data/gta.h5`` is its output, written by :func:`write_gta`.
"""

from __future__ import annotations

import copy
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg

from gustloads.model import AeroSet, Controls, Model, Outputs, Structure

# --------------------------------------------------------------------------- data

TOTAL_MASS = 7203.7
"""Total aircraft mass, kg (seed)."""
SPAN = 19.0
"""Wing span, m (seed)."""
CHORD = 2.3
"""Uniform wing chord, m (seed)."""
LENGTH = 22.0
"""Fuselage length, m (seed)."""
HEIGHT = 6.0
"""Height from the fuselage bottom (z = -1) to the horizontal tail (z = 5), m (seed)."""
REFERENCE_LENGTH = CHORD / 2
"""L = half the wing chord, m; k = omega L / V."""
X_WING_LE = 6.9
"""Wing leading edge, m aft of the nose: the seed's gust reference point x0."""
MACH = 0.3
K_TABLE = np.array([0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.2,
                    1.5, 1.8, 2.2, 2.6, 3.0])
"""The 17 tabulated reduced frequencies, k = omega L / V."""
ZETA = 0.02
"""Structural damping ratio of the elastic modes."""
N_ELASTIC = 7

SEMISPAN = SPAN / 2
X_WING_EA = X_WING_LE + 0.40 * CHORD
"""Wing elastic axis (40 % chord), m: the torsion reference line of the loads."""
FUSELAGE_RADIUS = 1.0
X_HINGE = X_WING_LE + 0.75 * CHORD
"""Aileron hinge line (75 % chord), m."""
Y_AILERON = (5.7, 8.55)
"""Aileron span, m: outboard 30 % of the semispan."""

FIN_LE, FIN_CHORD, FIN_Z = 19.0, 2.5, (1.0, 5.0)
X_FIN_EA = FIN_LE + 0.40 * FIN_CHORD
HT_LE, HT_CHORD, HT_SEMISPAN, HT_Z = 19.9, 1.6, 3.3, 5.0
X_HT_EA = HT_LE + 0.40 * HT_CHORD

Y_ENGINE, X_ENGINE, M_ENGINE, I_ENGINE = 3.2, 6.6, 430.0, 300.0
"""Turboprop engine (each side): spanwise and x position of its CG, m; mass, kg;
pitch inertia about its CG, kg m^2."""

LOAD_STATIONS = (("root", 0.95), ("40", 0.40 * SEMISPAN), ("70", 0.70 * SEMISPAN))
"""Wing load stations (suffix, y in m): the wing root at the fuselage side, 40 % and
70 % semispan."""
Y_ACCELEROMETER = SEMISPAN
"""Wing-tip accelerometer at the tip, on the elastic axis."""

# Masses of the complete aircraft, kg (the fuselage's two parts are solved for the
# total mass and the CG below).
M_WING_STRUCTURE = 580.0  # each side, incl. the carry-through, linear taper 1.4 -> 0.6
M_FUEL = 450.0  # each side, y = 0.95 ... 6.175, at 40 % chord
M_AILERON = 14.0  # each side
M_FIN = 160.0
M_HT = 60.0  # each side
X_CG_TARGET = 7.70
"""Design CG, m aft of the nose (34.8 % chord)."""

# Stiffnesses of the complete aircraft (fuselage and fin halved in the half model).
EI_FUSELAGE = 5.2e8  # N m^2 at the wing, tapered to 25 % at the tail
EI_WING = 1.4e7  # N m^2 at the root, linear to 20 % at the tip
GJ_WING = 1.5e7  # N m^2 at the root, linear to 25 % at the tip
EI_FIN = 1.2e7  # N m^2 (fore-aft bending) at the root, linear to 40 % at the tip
EI_HT = 1.2e7
GJ_HT = 3.0e6
EI_CARRY_THROUGH = 1.0e9  # stiff wing box inside the fuselage


# --------------------------------------------------------------------------- stick model

_UX, _UZ, _TX, _TY = range(4)  # node map rows: x and z displacement, rotation about x, y


def _hermite(xi: float, le: float) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Hermite values and d/ds on an element of length ``le`` at xi in [0, 1]."""
    n = np.array([1 - 3 * xi**2 + 2 * xi**3, le * (xi - 2 * xi**2 + xi**3),
                  3 * xi**2 - 2 * xi**3, le * (-xi**2 + xi**3)])
    dn = np.array([-6 * xi + 6 * xi**2, le * (1 - 4 * xi + 3 * xi**2),
                   6 * xi - 6 * xi**2, le * (-2 * xi + 3 * xi**2)]) / le
    return n, dn


@dataclass
class _Beam:
    """A straight beam of the half model with its node maps.

    ``T[i]`` (4, nq) gives (u_x, u_z, theta_x, theta_y) of node i from the
    independent coordinates q.
    """

    name: str
    axis: int  # 0: along x (fuselage), 1: along y (wing, HT), 2: along z (fin)
    s: np.ndarray  # node stations along the axis, m
    origin: np.ndarray  # the point of the axis at s = 0, m
    EI: np.ndarray  # per element, N m^2
    GJ: np.ndarray | None = None  # per element, N m^2 (torsion about y)
    T: list = field(default_factory=list)

    @property
    def bending(self) -> tuple[int, int, float]:
        """Displacement row, rotation row and sign with v' = sign * rotation."""
        return {0: (_UZ, _TY, -1.0), 1: (_UZ, _TX, 1.0), 2: (_UX, _TY, 1.0)}[self.axis]

    def point(self, s: float) -> np.ndarray:
        p = self.origin.copy()
        p[self.axis] += s
        return p

    def node_point(self, i: int) -> np.ndarray:
        return self.point(self.s[i])

    def at(self, s: float) -> np.ndarray:
        """Map (4, nq) of the beam axis at station ``s``: Hermite bending, linear rest."""
        s = float(np.clip(s, self.s[0], self.s[-1]))
        e = int(np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, self.s.size - 2))
        le = self.s[e + 1] - self.s[e]
        xi = (s - self.s[e]) / le
        ta, tb = self.T[e], self.T[e + 1]
        out = (1 - xi) * ta + xi * tb
        v, r, sg = self.bending
        n, dn = _hermite(xi, le)
        nodal = np.array([ta[v], sg * ta[r], tb[v], sg * tb[r]])
        out[v] = n @ nodal
        out[r] = (dn @ nodal) / sg
        return out

    def rigid_point(self, p) -> np.ndarray:
        """Map (4, nq) of a point rigidly attached to the axis (offset normal to it)."""
        p = np.asarray(p, float)
        t = self.at(p[self.axis] - self.origin[self.axis])
        return _offset(t, p - self.point(p[self.axis] - self.origin[self.axis]))


def _offset(t: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Move a node map by a rigid arm r = (rx, ry, rz): u += theta x r."""
    out = t.copy()
    out[_UX] = t[_UX] + t[_TY] * r[2]
    out[_UZ] = t[_UZ] + t[_TX] * r[1] - t[_TY] * r[0]
    return out


@dataclass
class _Structure:
    """Half-model stick model: matrices, mass points and component beams."""

    nq: int
    K: np.ndarray
    M: np.ndarray
    beams: dict
    dof_kind: list  # per q: (point, kind) with kind in {"ux", "uz", "tx", "ty"}
    points: list  # mass points: dict(name, comp, xyz, m, Iyy, T)


def _stations(a: float, b: float, n: int) -> np.ndarray:
    return np.linspace(a, b, n + 1)


def _linear(s: np.ndarray, root: float, tip_ratio: float) -> np.ndarray:
    """Per-element values tapering linearly from ``root`` to root*tip_ratio."""
    mid = 0.5 * (s[1:] + s[:-1])
    return root * (1 + (tip_ratio - 1) * (mid - s[0]) / (s[-1] - s[0]))


def hermite_beam_matrix(le: float) -> np.ndarray:
    """Return the cubic (Hermite) bending element matrix, shape (4, 4), times EI / le^3.

    Rows and columns: deflection, rotation at the first node, then at the second.
    """
    return np.array([[12, 6 * le, -12, 6 * le], [6 * le, 4 * le**2, -6 * le, 2 * le**2],
                     [-12, -6 * le, 12, -6 * le], [6 * le, 2 * le**2, -6 * le, 4 * le**2]])


def bending_element_stiffness(ta, tb, bending, EI: float, le: float) -> np.ndarray:
    """Return one beam element's bending stiffness in generalized coordinates, shape (nq, nq).

    Parameters
    ----------
    ta, tb : ndarray, shape (n_components, nq)
        The nodal displacement components of the element's two nodes.
    bending : (int, int, float)
        Rows of the bending deflection and rotation, and the rotation's sign.
    EI : float
        Bending stiffness, N m^2.
    le : float
        Element length, m.
    """
    v, r, sg = bending
    sel = np.array([ta[v], sg * ta[r], tb[v], sg * tb[r]])
    return sel.T @ (EI / le**3 * hermite_beam_matrix(le)) @ sel


def torsion_element_stiffness(ta, tb, twist: int, GJ: float, le: float) -> np.ndarray:
    """Return one beam element's torsional stiffness, shape (nq, nq); GJ in N m^2, le in m."""
    st = np.array([ta[twist], tb[twist]])
    return GJ / le * (st.T @ np.array([[1.0, -1.0], [-1.0, 1.0]]) @ st)


def _build_structure() -> _Structure:
    """Assemble the half model's stiffness and mass matrices in coordinates q."""
    xs_f = np.unique(np.concatenate([np.arange(0.0, LENGTH + 0.5, 1.0), [X_WING_EA]]))
    ys_w = _stations(0.0, SEMISPAN, 20)
    zs_fin = _stations(0.0, FIN_Z[1] - FIN_Z[0], 4)
    ys_ht = _stations(0.0, HT_SEMISPAN, 10)

    ei_f = EI_FUSELAGE * np.interp(0.5 * (xs_f[1:] + xs_f[:-1]),
                                   [0.0, 3.0, X_WING_EA, 12.0, LENGTH],
                                   [0.20, 0.55, 1.0, 0.75, 0.25])
    ei_w = _linear(ys_w, EI_WING, 0.2)
    ei_w[0:2] = EI_CARRY_THROUGH  # inside the fuselage (y < 0.95)
    fus = _Beam("fuselage", 0, xs_f, np.zeros(3), 0.5 * ei_f)
    wing = _Beam("wing", 1, ys_w, np.array([X_WING_EA, 0.0, 0.0]), ei_w,
                 _linear(ys_w, GJ_WING, 0.25))
    fin = _Beam("fin", 2, zs_fin, np.array([X_FIN_EA, 0.0, FIN_Z[0]]),
                0.5 * _linear(zs_fin, EI_FIN, 0.4))
    ht = _Beam("htail", 1, ys_ht, np.array([X_HT_EA, 0.0, HT_Z]), _linear(ys_ht, EI_HT, 0.3),
               _linear(ys_ht, GJ_HT, 0.3))

    # independent coordinates: fuselage surge, fuselage (w, theta_y) per node, then the
    # active dofs of every other beam's non-root nodes
    dof_kind: list = []

    def new(point, kind):
        dof_kind.append((np.asarray(point, float), kind))
        return len(dof_kind) - 1

    surge = new(np.zeros(3), "ux")
    fus_dofs = [(new(fus.node_point(i), "uz"), new(fus.node_point(i), "ty"))
                for i in range(xs_f.size)]
    active = {"wing": ("uz", "tx", "ty"), "fin": ("ux", "ty"), "htail": ("uz", "tx", "ty")}
    beam_dofs = {}
    for b in (wing, fin, ht):
        beam_dofs[b.name] = [[new(b.node_point(i), kd) for kd in active[b.name]]
                             for i in range(1, b.s.size)]
    nq = len(dof_kind)
    row = {"ux": _UX, "uz": _UZ, "tx": _TX, "ty": _TY}

    for i in range(xs_f.size):
        t = np.zeros((4, nq))
        t[_UX, surge] = 1.0  # axially rigid fuselage, on the (z = 0) axis
        t[_UZ, fus_dofs[i][0]] = 1.0
        t[_TY, fus_dofs[i][1]] = 1.0
        fus.T.append(t)
    for b, parent in ((wing, fus), (fin, fus), (ht, fin)):
        root = parent.rigid_point(b.node_point(0))
        b.T.append(root)
        for i in range(1, b.s.size):
            t = root.copy()  # inactive components follow the root rigidly
            for d, kd in zip(beam_dofs[b.name][i - 1], active[b.name]):
                t[row[kd]] = 0.0
                t[row[kd], d] = 1.0
            b.T.append(t)

    K = np.zeros((nq, nq))
    for b in (fus, wing, fin, ht):
        for e in range(b.s.size - 1):
            le = b.s[e + 1] - b.s[e]
            K += bending_element_stiffness(b.T[e], b.T[e + 1], b.bending, b.EI[e], le)
            if b.GJ is not None:
                K += torsion_element_stiffness(b.T[e], b.T[e + 1], _TY, b.GJ[e], le)

    points = _mass_points(fus, wing, fin, ht)
    M = np.zeros((nq, nq))
    for p in points:
        t = p["T"]
        M += p["m"] * (np.outer(t[_UX], t[_UX]) + np.outer(t[_UZ], t[_UZ]))
        M += p["Iyy"] * np.outer(t[_TY], t[_TY])
    return _Structure(nq=nq, K=0.5 * (K + K.T), M=0.5 * (M + M.T),
                      beams={b.name: b for b in (fus, wing, fin, ht)},
                      dof_kind=dof_kind, points=points)


def _mass_points(fus: _Beam, wing: _Beam, fin: _Beam, ht: _Beam) -> list:
    """Lumped masses of the half model (centreline items halved), each with its map."""
    pts = []

    def add(name, comp, beam, xyz, m, iyy=0.0):
        xyz = np.asarray(xyz, float)
        pts.append(dict(name=name, comp=comp, xyz=xyz, m=float(m), Iyy=float(iyy),
                        T=beam.rigid_point(xyz)))

    # wing: structure at 45 % chord, fuel at 40 %, per element midpoint
    ys = wing.s
    mid = 0.5 * (ys[1:] + ys[:-1])
    dy = np.diff(ys)
    shape = 1.4 - 0.8 * mid / SEMISPAN
    m_s = M_WING_STRUCTURE * shape * dy / np.sum(shape * dy)
    wet = (mid > 0.95) & (mid < 6.175)
    m_f = np.where(wet, dy, 0.0)
    m_f = M_FUEL * m_f / m_f.sum()
    for y, ms, mf in zip(mid, m_s, m_f):
        add("wing", "wing", wing, (X_WING_LE + 0.45 * CHORD, y, 0.0), ms,
            ms * (0.28 * CHORD) ** 2)
        if mf:
            add("fuel", "wing", wing, (X_WING_LE + 0.40 * CHORD, y, 0.0), mf,
                mf * (0.22 * CHORD) ** 2)
    add("engine", "wing", wing, (X_ENGINE, Y_ENGINE, 0.0), M_ENGINE, I_ENGINE)
    for y, m in zip(*_aileron_points()):
        add("aileron", "wing", wing, (X_HINGE + 0.30 * (X_WING_LE + CHORD - X_HINGE), y, 0.0),
            m)
    # fin and horizontal tail at 45 % chord, per element midpoint (fin halved)
    zs = 0.5 * (fin.s[1:] + fin.s[:-1])
    for z in zs:
        add("fin", "fin", fin, (FIN_LE + 0.45 * FIN_CHORD, 0.0, FIN_Z[0] + z),
            0.5 * M_FIN / zs.size, 0.5 * M_FIN / zs.size * (0.28 * FIN_CHORD) ** 2)
    yh = ht.s
    midh = 0.5 * (yh[1:] + yh[:-1])
    shape = 1.3 - 0.6 * midh / HT_SEMISPAN
    for y, m in zip(midh, M_HT * shape / shape.sum()):
        add("htail", "htail", ht, (HT_LE + 0.45 * HT_CHORD, y, HT_Z), m,
            m * (0.28 * HT_CHORD) ** 2)
    # fuselage: structure plus payload/systems, the two sized for total mass and CG
    xs = fus.s
    w_node = 0.5 * (np.diff(xs, prepend=xs[0]) + np.diff(xs, append=xs[-1]))  # tributary
    s1 = np.interp(xs, [0.0, 2.0, 12.0, 18.0, LENGTH], [0.4, 1.0, 1.0, 0.8, 0.3]) * w_node
    s2 = np.where((xs >= 1.0) & (xs <= 11.0), 1.0, 0.0) * w_node
    s1, s2 = s1 / s1.sum(), s2 / s2.sum()
    m_rest = sum(2 * p["m"] for p in pts)  # every half-model mass counts twice
    mx_rest = sum(2 * p["m"] * p["xyz"][0] for p in pts)
    m_fus = TOTAL_MASS - m_rest
    # m1 + m2 = m_fus, m1 x1 + m2 x2 = X_CG_TARGET * TOTAL_MASS - mx_rest
    a = np.array([[1.0, 1.0], [s1 @ xs, s2 @ xs]])
    m1, m2 = np.linalg.solve(a, [m_fus, X_CG_TARGET * TOTAL_MASS - mx_rest])
    for x, m in zip(xs, 0.5 * (m1 * s1 + m2 * s2)):
        add("fuselage", "fuselage", fus, (x, 0.0, 0.0), m, m * (0.5 * FUSELAGE_RADIUS**2 + 0.1))
    return pts


def _aileron_points() -> tuple[np.ndarray, np.ndarray]:
    """Spanwise positions (m) and masses (kg) of one aileron's three mass points."""
    y = Y_AILERON[0] + (np.arange(3) + 0.5) * (Y_AILERON[1] - Y_AILERON[0]) / 3
    return y, np.full(3, M_AILERON / 3)


# --------------------------------------------------------------------------- modes

_SE_LABELS = {"wing_B": "wing bending", "wing_T": "wing torsion",
              "fuselage_B": "fuselage bending", "fin_B": "fin fore-aft bending",
              "htail_B": "stabilizer bending", "htail_T": "stabilizer torsion"}


@dataclass
class _Modes:
    """Normal modes of the half model.

    Attributes
    ----------
    phi : ndarray, shape (nq, 9)
        Heave (1 m), pitch about the CG (1 rad, nose up), then seven elastic
        modes scaled to a largest translation of 1 m (that entry positive).
    freq : ndarray, shape (9,)
        Natural frequencies, Hz (exactly 0 for the rigid modes).
    names : tuple of str
    cg : ndarray, shape (3,)
        Centre of gravity, m.
    strain_shares : list of dict
        Strain-energy share per beam part of each elastic mode.
    """

    phi: np.ndarray
    freq: np.ndarray
    names: tuple
    cg: np.ndarray
    strain_shares: list


def _rigid(st: _Structure, tx: float, tz: float, th: float, c: np.ndarray) -> np.ndarray:
    """Coordinates q of a rigid motion: translation (tx, tz), rotation th about y at c."""
    q = np.zeros(st.nq)
    for i, (p, kind) in enumerate(st.dof_kind):
        if kind == "ux":
            q[i] = tx + th * (p[2] - c[2])
        elif kind == "uz":
            q[i] = tz - th * (p[0] - c[0])
        elif kind == "ty":
            q[i] = th
    return q


def _strain_shares(st: _Structure, q: np.ndarray) -> dict:
    """Strain energy of a deformation q split by beam and kind (B bending, T torsion)."""
    e = {}
    for b in st.beams.values():
        v, r, sg = b.bending
        eb = et = 0.0
        for i in range(b.s.size - 1):
            le = b.s[i + 1] - b.s[i]
            ta, tb = b.T[i] @ q, b.T[i + 1] @ q
            d = np.array([ta[v], sg * ta[r], tb[v], sg * tb[r]])
            ke = b.EI[i] / le**3 * np.array([[12, 6 * le, -12, 6 * le],
                                             [6 * le, 4 * le**2, -6 * le, 2 * le**2],
                                             [-12, -6 * le, 12, -6 * le],
                                             [6 * le, 2 * le**2, -6 * le, 4 * le**2]])
            eb += 0.5 * d @ ke @ d
            if b.GJ is not None:
                et += 0.5 * b.GJ[i] / le * (tb[_TY] - ta[_TY]) ** 2
        e[b.name + "_B"] = eb
        if b.GJ is not None:
            e[b.name + "_T"] = et
    total = sum(e.values())
    return {k: v / total for k, v in e.items()}


def _elastic_modes(K: np.ndarray, M: np.ndarray, rigid: np.ndarray, n_elastic: int):
    """Compute the lowest elastic modes M-orthogonal to given rigid motions.

    Solved in the subspace M-orthogonal to ``rigid`` (nq, nr), so the rigid
    modes stay exact; massless directions of that subspace are condensed
    statically (exact for massless coordinates).

    Returns
    -------
    w2 : ndarray, shape (n_elastic,)
        Squared circular frequencies, (rad/s)^2.
    phi : ndarray, shape (nq, n_elastic)
        Mode shapes (unscaled).
    """
    basis = scipy.linalg.null_space(rigid.T @ M)
    Kb = basis.T @ K @ basis
    Mb = basis.T @ M @ basis
    lam, U = np.linalg.eigh(Mb)
    massive = lam > 1e-9 * lam.max()
    ur, un = U[:, massive], U[:, ~massive]
    G = ur - un @ np.linalg.solve(un.T @ Kb @ un, un.T @ Kb @ ur)
    w2, V = scipy.linalg.eigh(G.T @ Kb @ G, G.T @ Mb @ G, subset_by_index=(0, n_elastic - 1))
    return w2, basis @ G @ V


def _modes(st: _Structure, n_elastic: int = N_ELASTIC) -> _Modes:
    """Free-free symmetric modes: explicit rigid modes, elastic ones by eigh.

    The elastic problem is solved in the subspace M-orthogonal to the three
    rigid motions (surge, heave, pitch), so the rigid modes are exact; the
    massless directions of that subspace are condensed statically (exact for
    massless coordinates). Surge has no aerodynamic force and is not kept.
    """
    m = sum(p["m"] for p in st.points)
    cg = sum(p["m"] * p["xyz"] for p in st.points) / m
    rigid = np.column_stack([_rigid(st, 1, 0, 0, cg), _rigid(st, 0, 1, 0, cg),
                             _rigid(st, 0, 0, 1, cg)])
    w2, elastic = _elastic_modes(st.K, st.M, rigid, n_elastic)
    # scale: largest translation of any mass point 1 m, positive
    shares, names, counts = [], [], {}
    for i in range(n_elastic):
        u = np.concatenate([p["T"][[_UX, _UZ]] @ elastic[:, i] for p in st.points])
        elastic[:, i] /= u[np.argmax(np.abs(u))]
        sh = _strain_shares(st, elastic[:, i])
        label = _SE_LABELS[max(sh, key=sh.get)]
        counts[label] = counts.get(label, 0) + 1
        names.append(f"{label} {counts[label]}")
        shares.append(sh)
    phi = np.column_stack([rigid[:, 1], rigid[:, 2], elastic])
    freq = np.concatenate([[0.0, 0.0], np.sqrt(w2) / (2 * np.pi)])
    return _Modes(phi=phi, freq=freq, names=("heave", "pitch", *names), cg=cg,
                  strain_shares=shares)


# --------------------------------------------------------------------------- aero grid

_GRID_KEYS = ("l", "A", "N", "offset_l", "offset_k", "offset_j", "offset_P1", "offset_P3")


def _surface(p1, p4, chord: float, n_chord: int, n_span: int) -> dict:
    """Return a flat, constant-chord panel of boxes in panelaero's aerogrid layout.

    ``p1`` and ``p4`` are the leading-edge corners, left to right (panelaero
    wants left-to-right boxes: normal l x b with l streamwise, b from p1 to p4).
    Points: l at 25 % of the box chord (doublet line, force point), k at 50 %,
    j at 75 % (control point), mid-span of the box.
    """
    p1, p4 = np.asarray(p1, float), np.asarray(p4, float)
    lvec = np.array([chord, 0.0, 0.0])
    g = {k: [] for k in _GRID_KEYS}
    for i in range(n_span):
        a = p1 + (p4 - p1) * i / n_span
        b = p1 + (p4 - p1) * (i + 1) / n_span
        for j in range(n_chord):
            x0, x1 = j / n_chord, (j + 1) / n_chord
            c1, c4 = a + x0 * lvec, b + x0 * lvec
            l1 = (x1 - x0) * lvec
            b1 = c4 - c1
            n = np.cross(l1, b1)
            g["l"].append(l1[0])
            g["A"].append(np.linalg.norm(n))
            g["N"].append(n / np.linalg.norm(n))
            for key, f in (("offset_l", 0.25), ("offset_k", 0.5), ("offset_j", 0.75)):
                g[key].append(c1 + f * l1 + 0.5 * b1)
            g["offset_P1"].append(c1 + 0.25 * l1)
            g["offset_P3"].append(c4 + 0.25 * l1)
    out = {k: np.array(v, float) for k, v in g.items()}
    out["n"] = len(g["l"])
    return out


def _mirror(g: dict) -> dict:
    """Return the mirror image y -> -y, still left to right (so the normal stays +z)."""
    m = {k: np.array(g[k], copy=True) for k in _GRID_KEYS}
    for key in ("offset_l", "offset_k", "offset_j", "offset_P1", "offset_P3"):
        m[key][:, 1] *= -1
    m["offset_P1"], m["offset_P3"] = m["offset_P3"], m["offset_P1"]
    m["n"] = g["n"]
    return m


def _join(*grids: dict) -> dict:
    out = {k: np.concatenate([g[k] for g in grids]) for k in _GRID_KEYS}
    out["n"] = sum(g["n"] for g in grids)
    return out


@dataclass
class _Boxes:
    """The lattice: right-side surfaces (the model's boxes) plus mirror and fin."""

    right: dict  # wing then horizontal tail, right side
    zone: np.ndarray  # per model box (right side then fin)
    full: dict  # right, mirrored left (same order), fin
    n_right: int
    n_fin: int
    aileron: np.ndarray  # bool per right box


def _boxes(n_chord_wing=8, n_span_wing=30, n_chord_ht=6, n_span_ht=10, n_chord_fin=6,
           n_span_fin=8, fin=True) -> _Boxes:
    wing = _surface((X_WING_LE, 0.0, 0.0), (X_WING_LE, SEMISPAN, 0.0), CHORD, n_chord_wing,
                    n_span_wing)
    ht = _surface((HT_LE, 0.0, HT_Z), (HT_LE, HT_SEMISPAN, HT_Z), HT_CHORD, n_chord_ht,
                  n_span_ht)
    right = _join(wing, ht)
    parts = [right, _mirror(right)]
    n_fin = 0
    if fin:
        # bottom to top: normal -y; its downwash is lateral, zero in symmetric motion
        fn = _surface((FIN_LE, 0.0, FIN_Z[0]), (FIN_LE, 0.0, FIN_Z[1]), FIN_CHORD,
                      n_chord_fin, n_span_fin)
        parts.append(fn)
        n_fin = fn["n"]
    zone = np.concatenate([np.zeros(wing["n"], np.int64), np.ones(ht["n"], np.int64),
                           np.full(n_fin, 2, np.int64)])
    xl, yl = right["offset_l"][:, 0], right["offset_l"][:, 1]
    aileron = ((zone[:right["n"]] == 0) & (xl > X_HINGE) & (yl > Y_AILERON[0])
               & (yl < Y_AILERON[1]))
    return _Boxes(right=right, zone=zone, full=_join(*parts), n_right=right["n"], n_fin=n_fin,
                  aileron=aileron)


def _symmetric_aic(boxes: _Boxes, mach: float, k, L: float) -> np.ndarray:
    """Pressure coefficient per downwash of the right side in symmetric motion.

    The AIC of the whole mirrored lattice is computed (panelaero DLM, VLM steady
    part) and folded: Q_sym = Q_RR + Q_RL, the right boxes loaded by the right
    ones plus their mirror images carrying the same downwash. The fin's rows and
    columns drop out: its (lateral) downwash is zero in symmetric motion.
    ``DLM.calc_Qjjs(..., xz_symmetry=True)`` is not used: in panelaero 2025.8 its
    oscillatory part is wrong (docs/gta.md).

    Parameters
    ----------
    k : array_like, shape (nk,)
        Reduced frequencies k = omega L / V; panelaero takes omega / V (1/m).

    Returns
    -------
    ndarray, shape (nk, n_right, n_right), complex
        Delta c_p (positive along the box normal, +z) per unit upwash angle
        (positive: relative flow through the box along its normal).
    """
    from panelaero import DLM  # lazy: only the generator needs it

    n = boxes.n_right
    level = logging.getLogger().level
    try:
        Q = DLM.calc_Qjjs(copy.deepcopy(boxes.full), [float(mach)],
                          np.asarray(k, float) / L)[0]
    finally:
        logging.getLogger().setLevel(level)
    return Q[:, :n, :n] + Q[:, :n, n:2 * n]


# --------------------------------------------------------------------------- splines

@dataclass
class _Splines:
    """Modal quantities at the boxes of the right side (then the fin), per mode.

    z_force : (nj, n) displacement (m) at the force points (25 % box chord)
    z_ctrl, slope : (nj, n) displacement (m) and dz/dx at the control points (75 %)
    zc_force, zc_ctrl, slope_c : (nj,) the same for a unit aileron rotation
    """

    z_force: np.ndarray
    z_ctrl: np.ndarray
    slope: np.ndarray
    zc_force: np.ndarray
    zc_ctrl: np.ndarray
    slope_c: np.ndarray

    def downwash(self, k: float, L: float) -> tuple[np.ndarray, np.ndarray]:
        """Downwash angles W = dz/dx + i k z / L of the modes (nj, n) and aileron (nj, 1).

        The upwash the lattice sees is -W (relative flow through the box along +z).
        """
        wh = self.slope + 1j * (k / L) * self.z_ctrl
        wc = self.slope_c + 1j * (k / L) * self.zc_ctrl
        return wh, wc[:, None]


def _splines(st: _Structure, modes: _Modes, boxes: _Boxes) -> _Splines:
    """Beam splines: rigid chordwise arms from the beam (Hermite along the span)."""
    r = boxes.right
    nj = boxes.n_right + boxes.n_fin
    n = modes.phi.shape[1]
    zf, zj, sl = np.zeros((nj, n)), np.zeros((nj, n)), np.zeros((nj, n))
    beam = {0: st.beams["wing"], 1: st.beams["htail"]}
    for i in range(boxes.n_right):
        b = beam[int(boxes.zone[i])]
        tl = b.rigid_point(r["offset_l"][i])
        tj = b.rigid_point(r["offset_j"][i])
        zf[i] = tl[_UZ] @ modes.phi
        zj[i] = tj[_UZ] @ modes.phi
        sl[i] = -tj[_TY] @ modes.phi  # z = w - theta_y (x - x_axis)
    # the fin's rows stay zero: symmetric modes have no lateral motion
    zcf, zcj, slc = np.zeros(nj), np.zeros(nj), np.zeros(nj)
    a = np.flatnonzero(boxes.aileron)
    zcf[a] = -(r["offset_l"][a, 0] - X_HINGE)  # trailing edge down positive
    zcj[a] = -(r["offset_j"][a, 0] - X_HINGE)
    slc[a] = -1.0
    return _Splines(zf, zj, sl, zcf, zcj, slc)


# --------------------------------------------------------------------------- outputs

def _arm(kind: str, x, y, ys: float):
    """Load per unit upward force at (x, y) for a station at ys.

    Shear: 1. Bending about +x at the station (tip up positive): y - ys.
    Torsion about +y on the elastic axis (nose up positive): X_WING_EA - x.
    """
    if kind == "shear":
        return np.ones_like(np.asarray(x, float))
    if kind == "bending":
        return np.asarray(y, float) - ys
    return X_WING_EA - np.asarray(x, float)


def _output_rows(st: _Structure, modes: _Modes, boxes: _Boxes):
    """Force-summation rows of the wing loads and the tip accelerometer.

    Returns
    -------
    names, units : tuple of str, length ny
    D2 : ndarray, shape (ny, n)
        Inertial part per unit modal acceleration.
    D2c : ndarray, shape (ny, 1)
        Inertial part per unit aileron acceleration (rad/s^2).
    arms : ndarray, shape (ny, nj)
        Aerodynamic load per unit box force (N, along +z) of the right boxes
        (zero for boxes not outboard of the station, the tail and the fin).
    """
    names, units, d2, d2c, arms = [], [], [], [], []
    r = boxes.right
    nj = boxes.n_right + boxes.n_fin
    tip = st.beams["wing"].rigid_point((X_WING_EA, Y_ACCELEROMETER, 0.0))
    names.append("wingtip_acc")
    units.append("m/s^2")
    d2.append(tip[_UZ] @ modes.phi)
    d2c.append(0.0)
    arms.append(np.zeros(nj))
    wing_pts = [p for p in st.points if p["comp"] == "wing"]
    xb, yb = r["offset_l"][:, 0], r["offset_l"][:, 1]
    wing_box = boxes.zone[:boxes.n_right] == 0
    for suffix, ys in LOAD_STATIONS:
        out = [p for p in wing_pts if p["xyz"][1] > ys]
        for kind, unit in (("shear", "N"), ("bending", "N*m"), ("torsion", "N*m")):
            names.append(f"root_{kind}" if suffix == "root" else f"{kind}_{suffix}")
            units.append(unit)
            row = np.zeros(modes.phi.shape[1])
            rc = 0.0
            for p in out:  # inertia forces -m a of the masses outboard
                arm = _arm(kind, p["xyz"][0], p["xyz"][1], ys)
                zc = -(p["xyz"][0] - X_HINGE) if p["name"] == "aileron" else 0.0
                row -= p["m"] * arm * (p["T"][_UZ] @ modes.phi)
                rc -= p["m"] * arm * zc
                if kind == "torsion":  # and their pitch inertia (aileron points have none)
                    row -= p["Iyy"] * (p["T"][_TY] @ modes.phi)
            d2.append(row)
            d2c.append(rc)
            a = np.zeros(nj)
            a[:boxes.n_right] = np.where(wing_box & (yb > ys), _arm(kind, xb, yb, ys), 0.0)
            arms.append(a)
    return (tuple(names), tuple(units), np.array(d2), np.array(d2c)[:, None], np.array(arms))


# --------------------------------------------------------------------------- model

_DEFAULTS = dict(k=tuple(K_TABLE), mach=MACH, zeta=ZETA, n_chord_wing=8, n_span_wing=30,
                 n_chord_ht=6, n_span_ht=10, n_chord_fin=6, n_span_fin=8, fin=True,
                 lateral=True, span="half", modes="both")


def build_gta(**options) -> Model:
    """Generate the GTA-like model.

    Parameters
    ----------
    **options
        k : sequence of float, default :data:`K_TABLE`
            Reduced frequencies k = omega L / V (L = 1.15 m), increasing, from 0.
        mach : float, default 0.3
        zeta : float, default 0.02
            Damping ratio of the elastic modes (B_hh = 2 zeta omega M_hh).
        n_chord_wing, n_span_wing : int, default 8, 30
            Boxes of one wing (chordwise, spanwise); the aileron needs
            n_chord_wing divisible by 4 and n_span_wing by 10.
        n_chord_ht, n_span_ht, n_chord_fin, n_span_fin : int, default 6, 10, 6, 8
        fin : bool, default True
            Keep the fin in the lattice (it carries no load in symmetric
            motion; only with ``lateral=False``).
        lateral : bool, default True
            True: symmetric and antisymmetric modes (issue 15), the committed
            file. False: the symmetric model of format 1.0 alone (nine modes,
            one aero set, control ``aileron``, ten wing outputs), as before.
        span : {"half", "full"}, default "half"
            With ``lateral``: a symmetric and an antisymmetric aero set on the
            right-side boxes (+ fin), or one full-span set on all boxes
            (:mod:`gustloads.builtin.gta_lateral`).
        modes : {"both", "symmetric", "antisymmetric"}, default "both"
            With ``lateral``: the mode families kept.

    Returns
    -------
    Model
        With ``lateral``: 9 symmetric + 9 antisymmetric modes, aero sets ``"M0.30"``
        (symmetric) and ``"M0.30-anti"`` (antisymmetric) with per-box gust
        data (nj = right wing + right tail + fin boxes), controls
        ``aileron``, ``roll_aileron``, ``rudder``, and 16 outputs (the ten
        wing outputs, fin-root shear/bending/torsion, fuselage lateral
        bending, lateral accelerations at the fin tip and the cockpit).

    Raises
    ------
    TypeError
        On an unknown option.
    ImportError
        When ``panelaero`` is not installed.
    """
    unknown = set(options) - set(_DEFAULTS)
    if unknown:
        raise TypeError(f"build_gta: unknown option(s) {sorted(unknown)}; "
                        f"known: {sorted(_DEFAULTS)}")
    o = {**_DEFAULTS, **options}
    if o["lateral"]:
        if o["span"] not in ("half", "full") or o["modes"] not in ("both", "symmetric",
                                                                   "antisymmetric"):
            raise TypeError(f"build_gta: span must be 'half' or 'full' and modes 'both', "
                            f"'symmetric' or 'antisymmetric'; got {o['span']!r}, {o['modes']!r}")
        from gustloads.builtin.gta_lateral import build_gta_lateral

        return build_gta_lateral(o, span=o["span"], modes=o["modes"])
    L = REFERENCE_LENGTH
    k = np.asarray(o["k"], float)

    st = _build_structure()
    modes = _modes(st)
    boxes = _boxes(**{key: o[key] for key in ("n_chord_wing", "n_span_wing", "n_chord_ht",
                                              "n_span_ht", "n_chord_fin", "n_span_fin",
                                              "fin")})
    spl = _splines(st, modes, boxes)
    names, units, D2, D2c, arms = _output_rows(st, modes, boxes)

    # generalized matrices of the complete aircraft: twice the half model's
    phi = modes.phi
    gm = 2.0 * phi.T @ st.M @ phi
    d = np.sqrt(np.diag(gm))
    off = np.abs(gm - np.diag(np.diag(gm))) / np.outer(d, d)
    if off.max() > 1e-8:  # diagonal M_hh and K_hh below rely on it
        raise RuntimeError(f"build_gta: modes not mass-orthogonal ({off.max():.2e})")
    m_gen = np.diag(gm).copy()
    omega = 2 * np.pi * modes.freq
    M_hh = np.diag(m_gen)
    K_hh = np.diag(m_gen * omega**2)
    B_hh = np.diag(2.0 * float(o["zeta"]) * omega * m_gen)
    ail = [p for p in st.points if p["name"] == "aileron"]
    M_hc = 2.0 * sum(p["m"] * (p["T"][_UZ] @ phi) * -(p["xyz"][0] - X_HINGE)
                     for p in ail)[:, None]

    # box forces: F[k, i, j] = force (N / q) on right box i per unit upwash angle of box j
    nr = boxes.n_right
    nj = nr + boxes.n_fin
    Qs = _symmetric_aic(boxes, o["mach"], k, L)
    F = boxes.right["A"][None, :, None] * Qs
    n, ny, nk = phi.shape[1], len(names), k.size
    Q_hj = np.zeros((nk, n, nj), complex)
    Q_hj[:, :, :nr] = 2.0 * np.einsum("ih,kij->khj", spl.z_force[:nr], F)
    Q_yj = np.zeros((nk, ny, nj), complex)
    Q_yj[:, :, :nr] = -np.einsum("yi,kij->kyj", arms[:, :nr], F)
    Q_hh = np.empty((nk, n, n), complex)
    Q_hc = np.empty((nk, n, 1), complex)
    Q_yh = np.empty((nk, ny, n), complex)
    Q_yc = np.empty((nk, ny, 1), complex)
    for i, ki in enumerate(k):
        wh, wc = spl.downwash(ki, L)
        Q_hh[i], Q_hc[i] = Q_hj[i] @ wh, Q_hj[i] @ wc
        Q_yh[i], Q_yc[i] = Q_yj[i] @ wh, Q_yj[i] @ wc

    fin_grid = boxes.full
    x_j = np.concatenate([boxes.right["offset_j"][:, 0], fin_grid["offset_j"][2 * nr:, 0]])
    n_z = np.concatenate([boxes.right["N"][:, 2], fin_grid["N"][2 * nr:, 2]])
    mach = float(o["mach"])
    aero = AeroSet(label=f"M{mach:.2f}", mach=mach, k=k, Q_hh=Q_hh, Q_hj=Q_hj, x_j=x_j,
                   n_z=np.where(np.abs(n_z) < 1e-12, 0.0, n_z), zone=boxes.zone, Q_hc=Q_hc,
                   Q_yh=Q_yh, Q_yc=Q_yc, Q_yj=Q_yj)
    ny0 = np.zeros((ny, n))
    description = (
        "Generic transport aircraft (GTA-like) of the seed's numerical example: straight "
        "wing, T-tail, symmetric modes. Half stick model, generalized matrices of the "
        f"complete aircraft (mass {2 * sum(p['m'] for p in st.points):.1f} kg, CG x = "
        f"{modes.cg[0]:.3f} m, z = {modes.cg[2]:.3f} m). Modes: heave 1 m, pitch 1 rad about "
        "the CG, elastic scaled to 1 m largest translation. DLM (panelaero) on the "
        f"explicitly mirrored lattice, {fin_grid['n']} boxes; k = omega L / V with L = "
        f"{L} m (half chord). Loads of the right wing by force summation (docs/gta.md).")
    return Model(name="gta", reference_length=L,
                 structure=Structure(M_hh=M_hh, B_hh=B_hh, K_hh=K_hh, mode_names=modes.names),
                 aero=(aero,),
                 outputs=Outputs(names=names, units=units, D0=ny0, D1=ny0, D2=D2, D2c=D2c),
                 controls=Controls(names=("aileron",), M_hc=M_hc),
                 gust_reference_x=X_WING_LE, description=description)


def write_gta(path=None, **options) -> Path:
    """Generate the model and write it as a model file.

    Parameters
    ----------
    path : str or os.PathLike, optional
        Default: ``data/gta.h5`` beside this module (the committed file).
    **options
        Passed to :func:`build_gta`.

    Returns
    -------
    Path
        The file written.
    """
    from gustloads.model.hdf5 import write_model

    path = Path(__file__).with_name("data") / "gta.h5" if path is None else Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_model(build_gta(**options), path)
    return path


if __name__ == "__main__":  # python -m gustloads.builtin.gta [path]
    import sys

    print(write_gta(sys.argv[1] if len(sys.argv) > 1 else None))
