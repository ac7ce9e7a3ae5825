"""Antisymmetric half and full-span versions of the built-in GTA (issue 15).

The symmetric half model of :mod:`gustloads.builtin.gta` is left as it is.
This module adds the antisymmetric half (sway, roll, yaw and elastic
antisymmetric modes, the fin's lateral aerodynamics, rudder and roll
aileron, fin and fuselage lateral loads) and joins both halves into one
model with a symmetric and an antisymmetric aero set (model format 1.1), or
into a full-span model whose single ``full`` aero set covers the whole
mirrored lattice (used to check the halves). ``docs/gta.md`` describes the
data.

Node maps here have six rows (u_x, u_y, u_z, theta_x, theta_y, theta_z). For
motion antisymmetric about the x-z plane the centreline keeps u_y, theta_x
and theta_z (u_x = u_z = theta_y = 0 there).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gustloads.builtin import gta as g
from gustloads.model import AeroSet, Controls, Model, Outputs, Structure

UX, UY, UZ, TX, TY, TZ = range(6)

N_ELASTIC_ANTI = 6
"""Elastic antisymmetric modes kept (with sway, roll and yaw: 9 antisymmetric modes)."""

# Stiffnesses of the complete aircraft for antisymmetric motion (halved on the centreline)
EI_FUSELAGE_LATERAL = g.EI_FUSELAGE  # circular section: as in the vertical plane
GJ_FUSELAGE = 4.0e8  # N m^2 at the wing, same distribution as EI
EI_FIN_LATERAL = 8.0e6  # N m^2 (out-of-plane bending) at the root, linear to 40 % at the tip
GJ_FIN = 4.0e6  # N m^2 at the root, linear to 40 % at the tip
X_RUDDER_HINGE = g.FIN_LE + 0.70 * g.FIN_CHORD
"""Rudder hinge line (70 % fin chord), m; the rudder spans the whole fin height."""
X_FUSELAGE_STATION = 14.0
"""Station of the fuselage lateral bending output, m aft of the nose."""
X_COCKPIT = 1.5
"""Cockpit lateral accelerometer, on the fuselage axis, m aft of the nose."""


def _offset6(t: np.ndarray, r) -> np.ndarray:
    """Move a six-row node map by a rigid arm r: u += theta x r."""
    rx, ry, rz = r
    out = t.copy()
    out[UX] = t[UX] + t[TY] * rz - t[TZ] * ry
    out[UY] = t[UY] + t[TZ] * rx - t[TX] * rz
    out[UZ] = t[UZ] + t[TX] * ry - t[TY] * rx
    return out


@dataclass
class _Beam6:
    """A beam of the antisymmetric half model (six-row node maps ``T``)."""

    name: str
    axis: int
    s: np.ndarray
    origin: np.ndarray
    EI: np.ndarray
    GJ: np.ndarray
    bend: tuple  # (displacement row, rotation row, sign with v' = sign * rotation)
    twist: int  # torsion rotation row
    T: list = field(default_factory=list)

    def point(self, s: float) -> np.ndarray:
        p = self.origin.copy()
        p[self.axis] += s
        return p

    def at(self, s: float) -> np.ndarray:
        s = float(np.clip(s, self.s[0], self.s[-1]))
        e = int(np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, self.s.size - 2))
        le = self.s[e + 1] - self.s[e]
        xi = (s - self.s[e]) / le
        ta, tb = self.T[e], self.T[e + 1]
        out = (1 - xi) * ta + xi * tb
        v, r, sg = self.bend
        n, dn = g._hermite(xi, le)
        nodal = np.array([ta[v], sg * ta[r], tb[v], sg * tb[r]])
        out[v] = n @ nodal
        out[r] = (dn @ nodal) / sg
        return out

    def rigid_point(self, p) -> np.ndarray:
        p = np.asarray(p, float)
        s = p[self.axis] - self.origin[self.axis]
        return _offset6(self.at(s), p - self.point(s))


@dataclass
class _AntiStructure:
    nq: int
    K: np.ndarray
    M: np.ndarray
    beams: dict
    dof_kind: list
    points: list  # dict(name, comp, xyz, m, Ixx, Iyy, Izz, T)


def _build_anti_structure() -> _AntiStructure:
    """Stiffness and mass of the half model in antisymmetric motion."""
    sym = g._build_structure()  # same stations, masses and symmetric stiffness data
    fs, ws, ns, hs = (sym.beams[k] for k in ("fuselage", "wing", "fin", "htail"))
    ratio = fs.EI / (0.5 * g.EI_FUSELAGE)  # the fuselage's distribution along x
    fus = _Beam6("fuselage", 0, fs.s, np.zeros(3), 0.5 * EI_FUSELAGE_LATERAL * ratio,
                 0.5 * GJ_FUSELAGE * ratio, (UY, TZ, 1.0), TX)
    wing = _Beam6("wing", 1, ws.s, ws.origin.copy(), ws.EI.copy(), ws.GJ.copy(), (UZ, TX, 1.0),
                  TY)
    fin = _Beam6("fin", 2, ns.s, ns.origin.copy(), 0.5 * g._linear(ns.s, EI_FIN_LATERAL, 0.4),
                 0.5 * g._linear(ns.s, GJ_FIN, 0.4), (UY, TX, -1.0), TZ)
    ht = _Beam6("htail", 1, hs.s, hs.origin.copy(), hs.EI.copy(), hs.GJ.copy(), (UZ, TX, 1.0), TY)

    dof_kind: list = []

    def new(point, kind):
        dof_kind.append((np.asarray(point, float), kind))
        return len(dof_kind) - 1

    row = {"uy": UY, "uz": UZ, "tx": TX, "ty": TY, "tz": TZ}
    fus_dofs = [[new(fus.point(s), kd) for kd in ("uy", "tz", "tx")] for s in fus.s]
    active = {"wing": ("uz", "tx", "ty"), "fin": ("uy", "tx", "tz"), "htail": ("uz", "tx", "ty")}
    beam_dofs = {b.name: [[new(b.point(s), kd) for kd in active[b.name]] for s in b.s[1:]]
                 for b in (wing, fin, ht)}
    nq = len(dof_kind)
    for dofs in fus_dofs:
        t = np.zeros((6, nq))
        for d, kd in zip(dofs, ("uy", "tz", "tx")):
            t[row[kd], d] = 1.0
        fus.T.append(t)
    for b, parent in ((wing, fus), (fin, fus), (ht, fin)):
        root = parent.rigid_point(b.point(0.0))
        b.T.append(root)
        for s, dofs in zip(b.s[1:], beam_dofs[b.name]):
            r = np.zeros(3)
            r[b.axis] = s
            t = _offset6(root, r)  # inactive components follow the root rigidly
            for d, kd in zip(dofs, active[b.name]):
                t[row[kd]] = 0.0
                t[row[kd], d] = 1.0
            b.T.append(t)

    K = np.zeros((nq, nq))
    for b in (fus, wing, fin, ht):
        for e in range(b.s.size - 1):
            le = b.s[e + 1] - b.s[e]
            K += g.bending_element_stiffness(b.T[e], b.T[e + 1], b.bend, b.EI[e], le)
            K += g.torsion_element_stiffness(b.T[e], b.T[e + 1], b.twist, b.GJ[e], le)

    beams = {b.name: b for b in (fus, wing, fin, ht)}
    points = []
    for p in sym.points:
        c = p["comp"]
        ixx = {"fuselage": p["m"] * 0.5 * g.FUSELAGE_RADIUS**2}.get(c, 0.0)
        if p["name"] == "engine":
            ixx = 100.0
        points.append(dict(name=p["name"], comp=c, xyz=p["xyz"], m=p["m"], Ixx=ixx,
                           Iyy=p["Iyy"], Izz=p["Iyy"], T=beams[c].rigid_point(p["xyz"])))
    M = np.zeros((nq, nq))
    for p in points:
        t = p["T"]
        for rr, mm in ((UX, p["m"]), (UY, p["m"]), (UZ, p["m"]), (TX, p["Ixx"]),
                       (TY, p["Iyy"]), (TZ, p["Izz"])):
            if mm:
                M += mm * np.outer(t[rr], t[rr])
    return _AntiStructure(nq=nq, K=0.5 * (K + K.T), M=0.5 * (M + M.T), beams=beams,
                          dof_kind=dof_kind, points=points)


def _rigid6(st: _AntiStructure, sway: float, roll: float, yaw: float, c) -> np.ndarray:
    """Coordinates of a rigid antisymmetric motion (rotations about axes through c)."""
    q = np.zeros(st.nq)
    th = np.array([roll, 0.0, yaw])
    for i, (p, kind) in enumerate(st.dof_kind):
        u = np.array([0.0, sway, 0.0]) + np.cross(th, p - c)
        q[i] = {"uy": u[1], "uz": u[2], "tx": roll, "ty": 0.0, "tz": yaw}[kind]
    return q


_LABELS = {"fuselage_B": "fuselage lateral bending", "fuselage_T": "fuselage torsion",
           "wing_B": "wing antisymmetric bending", "wing_T": "wing antisymmetric torsion",
           "fin_B": "fin bending", "fin_T": "fin torsion",
           "htail_B": "stabilizer antisymmetric bending",
           "htail_T": "stabilizer antisymmetric torsion"}


def _strain_shares(st: _AntiStructure, q) -> dict:
    e = {}
    for b in st.beams.values():
        v, r, sg = b.bend
        eb = et = 0.0
        for i in range(b.s.size - 1):
            le = b.s[i + 1] - b.s[i]
            ta, tb = b.T[i] @ q, b.T[i + 1] @ q
            d = np.array([ta[v], sg * ta[r], tb[v], sg * tb[r]])
            eb += 0.5 * d @ (b.EI[i] / le**3 * g.hermite_beam_matrix(le)) @ d
            et += 0.5 * b.GJ[i] / le * (tb[b.twist] - ta[b.twist]) ** 2
        e[b.name + "_B"], e[b.name + "_T"] = eb, et
    total = sum(e.values())
    return {k: v / total for k, v in e.items()}


def _anti_modes(st: _AntiStructure, n_elastic: int = N_ELASTIC_ANTI):
    """Sway (1 m), roll and yaw (1 rad about axes through the CG), then elastic modes."""
    m = sum(p["m"] for p in st.points)
    cg = sum(p["m"] * p["xyz"] for p in st.points) / m
    rigid = np.column_stack([_rigid6(st, 1, 0, 0, cg), _rigid6(st, 0, 1, 0, cg),
                             _rigid6(st, 0, 0, 1, cg)])
    w2, elastic = g._elastic_modes(st.K, st.M, rigid, n_elastic)
    names, counts = [], {}
    for i in range(n_elastic):
        u = np.concatenate([p["T"][[UX, UY, UZ]] @ elastic[:, i] for p in st.points])
        elastic[:, i] /= u[np.argmax(np.abs(u))]
        sh = _strain_shares(st, elastic[:, i])
        label = _LABELS[max(sh, key=sh.get)]
        counts[label] = counts.get(label, 0) + 1
        names.append(f"{label} {counts[label]}")
    phi = np.column_stack([rigid, elastic])
    freq = np.concatenate([[0.0, 0.0, 0.0], np.sqrt(w2) / (2 * np.pi)])
    return phi, freq, ("sway", "roll", "yaw", *names), cg


# --------------------------------------------------------------------------- aero

def _anti_aic(Q: np.ndarray, nr: int, nf: int) -> np.ndarray:
    """Antisymmetric fold of the mirrored lattice's AIC (right boxes, then the fin).

    Left boxes carry minus the right boxes' downwash (their normals are +z
    too), the fin (on the centreline) its own:
    [[Q_RR - Q_RL, Q_RF], [Q_FR - Q_FL, Q_FF]].
    """
    R, L, F = slice(0, nr), slice(nr, 2 * nr), slice(2 * nr, 2 * nr + nf)
    top = np.concatenate([Q[:, R, R] - Q[:, R, L], Q[:, R, F]], axis=2)
    bot = np.concatenate([Q[:, F, R] - Q[:, F, L], Q[:, F, F]], axis=2)
    return np.concatenate([top, bot], axis=1)


@dataclass
class _BoxKinematics:
    """Displacement along each box normal and its x-slope, per mode and control.

    d_force, d_ctrl, slope : (nb, n) at the force (25 %) and control (75 %) points
    dc_force, dc_ctrl, slope_c : (nb, nc)
    """

    d_force: np.ndarray
    d_ctrl: np.ndarray
    slope: np.ndarray
    dc_force: np.ndarray
    dc_ctrl: np.ndarray
    slope_c: np.ndarray

    def downwash(self, k: float, L: float):
        """W = slope + i k d / L of the modes (nb, n) and controls (nb, nc); upwash is -W."""
        return (self.slope + 1j * (k / L) * self.d_ctrl,
                self.slope_c + 1j * (k / L) * self.dc_ctrl)


def _anti_kinematics(st: _AntiStructure, phi, boxes: g._Boxes) -> _BoxKinematics:
    """Right wing and tail boxes (normal +z), then the fin boxes (normal -y)."""
    r, full = boxes.right, boxes.full
    nr, nf = boxes.n_right, boxes.n_fin
    fin = slice(2 * nr, 2 * nr + nf)
    pl = np.vstack([r["offset_l"], full["offset_l"][fin]])
    pj = np.vstack([r["offset_j"], full["offset_j"][fin]])
    nb, n = nr + nf, phi.shape[1]
    d_f, d_j, sl = np.zeros((nb, n)), np.zeros((nb, n)), np.zeros((nb, n))
    beam = {0: st.beams["wing"], 1: st.beams["htail"], 2: st.beams["fin"]}
    for i in range(nb):
        zone = int(boxes.zone[i])
        tl, tj = beam[zone].rigid_point(pl[i]), beam[zone].rigid_point(pj[i])
        if zone < 2:  # normal +z: d = u_z, dz/dx = -theta_y
            d_f[i], d_j[i], sl[i] = tl[UZ] @ phi, tj[UZ] @ phi, -tj[TY] @ phi
        else:  # normal -y: d = -u_y, d(-u_y)/dx = -theta_z
            d_f[i], d_j[i], sl[i] = -tl[UY] @ phi, -tj[UY] @ phi, -tj[TZ] @ phi
    # controls: roll aileron (right trailing edge down), rudder (trailing edge to -y)
    dcf, dcj, slc = np.zeros((nb, 2)), np.zeros((nb, 2)), np.zeros((nb, 2))
    a = np.flatnonzero(boxes.aileron)
    dcf[a, 0] = -(pl[a, 0] - g.X_HINGE)
    dcj[a, 0] = -(pj[a, 0] - g.X_HINGE)
    slc[a, 0] = -1.0
    rud = np.flatnonzero((boxes.zone == 2) & (pl[:, 0] > X_RUDDER_HINGE))
    # u_y = -(x - x_h) delta, so d = -u_y = (x - x_h) delta and d' = delta
    dcf[rud, 1] = pl[rud, 0] - X_RUDDER_HINGE
    dcj[rud, 1] = pj[rud, 0] - X_RUDDER_HINGE
    slc[rud, 1] = 1.0
    return _BoxKinematics(d_f, d_j, sl, dcf, dcj, slc)


LATERAL_OUTPUTS = (("fin_root_shear", "N"), ("fin_root_bending", "N*m"),
                   ("fin_root_torsion", "N*m"), ("fuselage_lateral_bending", "N*m"),
                   ("fintip_lateral_acc", "m/s^2"), ("cockpit_lateral_acc", "m/s^2"))
"""Outputs added for lateral loads (docs/gta.md)."""


def _lateral_coeffs(kind: int, x, y, z):
    """Load per unit force (f_x, f_y, f_z) at (x, y, z), as three arrays.

    0 fin-root shear sum f_y; 1 fin-root bending sum (z - z_r) f_y - y f_z
    (minus the moment about +x: tip pushed to +y positive); 2 fin-root torsion
    sum (x - x_ea) f_y - y f_x (about +z on the fin's elastic axis); 3 fuselage
    lateral bending at X_FUSELAGE_STATION, sum (x - x_s) f_y - y f_x over
    everything aft (about +z).
    """
    x, y, z = (np.asarray(v, float) for v in (x, y, z))
    zero, one = np.zeros_like(x), np.ones_like(x)
    if kind == 0:
        return zero, one, zero
    if kind == 1:
        return zero, z - g.FIN_Z[0], -y
    if kind == 2:
        return -y, x - g.X_FIN_EA, zero
    return -y, x - X_FUSELAGE_STATION, zero


def _in_lateral(kind: int, comp, x) -> np.ndarray:
    """Which items (mass points or boxes of component/zone ``comp``) a lateral load sums."""
    comp, x = np.asarray(comp), np.asarray(x, float)
    if kind < 3:  # fin and the T-tail on it
        return (comp == "fin") | (comp == "htail")
    return x > X_FUSELAGE_STATION


def _lateral_d2(pts: list, beams: dict, phi) -> np.ndarray:
    """D2 rows (6, n) of the lateral outputs for antisymmetric modes.

    Masses on the centreline (fuselage, fin) are the half model's and each
    right-side item has a mirror image loading the same way in antisymmetric
    motion, so the complete aircraft's inertia loads are twice the half model's.
    """
    n = phi.shape[1]
    D2 = np.zeros((6, n))
    for kind in range(4):
        for p in pts:
            if not _in_lateral(kind, p["comp"], p["xyz"][0]):
                continue
            c = _lateral_coeffs(kind, *p["xyz"])
            acc = sum(float(ci) * (p["T"][row] @ phi) for ci, row in zip(c, (UX, UY, UZ)))
            D2[kind] -= 2.0 * p["m"] * acc  # inertia force -m a
    D2[4] = beams["fin"].rigid_point((g.X_FIN_EA, 0.0, g.FIN_Z[1]))[UY] @ phi
    D2[5] = beams["fuselage"].rigid_point((X_COCKPIT, 0.0, 0.0))[UY] @ phi
    return D2


def _lateral_arms(xyz: np.ndarray, zone: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """Aero arms (6, nb): lateral load per unit box force along the box normal.

    Wing and tail boxes have normal +z (f_z = F), fin boxes -y (f_y = -F);
    ``factor`` counts the mirror image of right-side boxes in a half model.
    """
    comp = np.where(zone == 1, "htail", np.where(zone == 2, "fin", "wing"))
    arms = np.zeros((6, zone.size))
    for kind in range(4):
        cx, cy, cz = _lateral_coeffs(kind, xyz[:, 0], xyz[:, 1], xyz[:, 2])
        a = np.where(zone == 2, -cy, cz) * factor
        arms[kind] = np.where(_in_lateral(kind, comp, xyz[:, 0]), a, 0.0)
    return arms


def _wing_rows_anti(st: _AntiStructure, phi, boxes: g._Boxes, nb: int):
    """Return the ten wing outputs (as gta._output_rows) for antisymmetric modes."""
    r = boxes.right
    tip = st.beams["wing"].rigid_point((g.X_WING_EA, g.Y_ACCELEROMETER, 0.0))
    d2, d2c, arms = [tip[UZ] @ phi], [np.zeros(2)], [np.zeros(nb)]
    wing_pts = [p for p in st.points if p["comp"] == "wing"]
    xb, yb = r["offset_l"][:, 0], r["offset_l"][:, 1]
    wing_box = boxes.zone[:boxes.n_right] == 0
    for _, ys in g.LOAD_STATIONS:
        out = [p for p in wing_pts if p["xyz"][1] > ys]
        for kind in ("shear", "bending", "torsion"):
            row = np.zeros(phi.shape[1])
            rc = np.zeros(2)
            for p in out:
                arm = g._arm(kind, p["xyz"][0], p["xyz"][1], ys)
                row -= p["m"] * arm * (p["T"][UZ] @ phi)
                if p["name"] == "aileron":
                    rc[0] -= p["m"] * arm * -(p["xyz"][0] - g.X_HINGE)
                if kind == "torsion":
                    row -= p["Iyy"] * (p["T"][TY] @ phi)
            d2.append(row)
            d2c.append(rc)
            a = np.zeros(nb)
            a[:boxes.n_right] = np.where(wing_box & (yb > ys), g._arm(kind, xb, yb, ys), 0.0)
            arms.append(a)
    return np.array(d2), np.array(d2c), np.array(arms)


# --------------------------------------------------------------------------- model

def build_gta_lateral(o: dict, span: str = "half", modes: str = "both") -> Model:
    """Build the GTA with symmetric and antisymmetric modes (called by ``gta.build_gta``).

    Parameters
    ----------
    o : dict
        The options of :func:`gustloads.builtin.gta.build_gta`, defaults filled in.
    span : {"half", "full"}
        ``half``: a symmetric and an antisymmetric aero set on the right boxes
        (+ fin); ``full``: one ``full`` set on all 648 boxes of the mirrored
        lattice, modes expanded to both sides.
    modes : {"both", "symmetric", "antisymmetric"}
        Which mode families to keep (the other family's aero set is left out).
    """
    L = g.REFERENCE_LENGTH
    k = np.asarray(o["k"], float)
    nk = k.size
    mach = float(o["mach"])
    st_s = g._build_structure()
    ms = g._modes(st_s)
    st_a = _build_anti_structure()
    phi_a, f_a, names_a, _ = _anti_modes(st_a)
    boxes = g._boxes(**{key: o[key] for key in ("n_chord_wing", "n_span_wing", "n_chord_ht",
                                                "n_span_ht", "n_chord_fin", "n_span_fin")})
    nr, nf = boxes.n_right, boxes.n_fin
    nb = nr + nf
    keep_s, keep_a = modes in ("both", "symmetric"), modes in ("both", "antisymmetric")
    ns_, na_ = (ms.phi.shape[1] if keep_s else 0), (phi_a.shape[1] if keep_a else 0)
    n = ns_ + na_
    S, A = slice(0, ns_), slice(ns_, n)

    # structure: complete aircraft (twice the half model's)
    def gen(st, phi, freq, n_rigid):
        m = 2.0 * phi.T @ st.M @ phi
        m = 0.5 * (m + m.T)
        el = np.arange(n_rigid, phi.shape[1])
        mm = np.zeros_like(m)
        mm[:n_rigid, :n_rigid] = m[:n_rigid, :n_rigid]  # rigid block (roll-yaw coupled)
        mm[el, el] = m[el, el]
        w = 2 * np.pi * freq
        return mm, np.diag(np.diag(mm) * w**2), np.diag(2.0 * float(o["zeta"]) * w * np.diag(mm))

    M_hh, K_hh, B_hh = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    mode_names: list = []
    if keep_s:
        md = 2.0 * np.diag(ms.phi.T @ st_s.M @ ms.phi)
        w = 2 * np.pi * ms.freq
        M_hh[S, S], K_hh[S, S] = np.diag(md), np.diag(md * w**2)
        B_hh[S, S] = np.diag(2.0 * float(o["zeta"]) * w * md)
        mode_names += list(ms.names)
    if keep_a:
        M_hh[A, A], K_hh[A, A], B_hh[A, A] = gen(st_a, phi_a, f_a, 3)
        mode_names += list(names_a)

    # box kinematics of both families on the model boxes (right, then fin)
    spl = g._splines(st_s, ms, boxes)  # symmetric: fin rows zero
    kin_a = _anti_kinematics(st_a, phi_a, boxes)
    nc = 3  # aileron (symmetric), roll_aileron, rudder
    d_f, d_j, sl = np.zeros((nb, n)), np.zeros((nb, n)), np.zeros((nb, n))
    dcf, dcj, slc = np.zeros((nb, nc)), np.zeros((nb, nc)), np.zeros((nb, nc))
    if keep_s:
        d_f[:, S], d_j[:, S], sl[:, S] = spl.z_force, spl.z_ctrl, spl.slope
        dcf[:, 0], dcj[:, 0], slc[:, 0] = spl.zc_force, spl.zc_ctrl, spl.slope_c
    if keep_a:
        d_f[:, A], d_j[:, A], sl[:, A] = kin_a.d_force, kin_a.d_ctrl, kin_a.slope
        dcf[:, 1:], dcj[:, 1:], slc[:, 1:] = kin_a.dc_force, kin_a.dc_ctrl, kin_a.slope_c

    # inertial control coupling and outputs
    M_hc = np.zeros((n, nc))
    ail = [p for p in st_s.points if p["name"] == "aileron"]
    if keep_s:
        M_hc[S, 0] = 2.0 * sum(p["m"] * (p["T"][g._UZ] @ ms.phi) * -(p["xyz"][0] - g.X_HINGE)
                               for p in ail)
    if keep_a:
        ail_a = [p for p in st_a.points if p["name"] == "aileron"]
        M_hc[A, 1] = 2.0 * sum(p["m"] * (p["T"][UZ] @ phi_a) * -(p["xyz"][0] - g.X_HINGE)
                               for p in ail_a)
        # the rudder's mass is not modelled separately (part of the fin's)
    names_w, units_w, D2s, D2cs, arms_s = g._output_rows(st_s, ms, boxes)
    D2a, D2ca, arms_a = _wing_rows_anti(st_a, phi_a, boxes, nb)
    pl = np.vstack([boxes.right["offset_l"], boxes.full["offset_l"][2 * nr:]])
    D2lat = _lateral_d2(st_a.points, st_a.beams, phi_a)
    arms_lat = _lateral_arms(pl, boxes.zone, np.where(boxes.zone < 2, 2.0, 1.0))
    names = tuple(names_w) + tuple(nm for nm, _ in LATERAL_OUTPUTS)
    units = tuple(units_w) + tuple(u for _, u in LATERAL_OUTPUTS)
    ny, nw = len(names), len(names_w)
    D2 = np.zeros((ny, n))
    D2c = np.zeros((ny, nc))
    if keep_s:
        D2[:nw, S] = D2s
        D2c[:nw, 0] = D2cs[:, 0]
    if keep_a:
        D2[:nw, A] = D2a
        D2c[:nw, 1:] = D2ca
        D2[nw:, A] = D2lat
    arms = np.zeros((ny, nb))
    arms[:nw] = arms_s  # the wing arms do not depend on the symmetry
    arms[nw:] = arms_lat

    # aerodynamics
    Qf = _full_aic(boxes, mach, k, L)
    A_box = np.concatenate([boxes.right["A"], boxes.full["A"][2 * nr:]])
    x_j = np.concatenate([boxes.right["offset_j"][:, 0], boxes.full["offset_j"][2 * nr:, 0]])
    n_z = np.where(boxes.zone < 2, 1.0, 0.0)
    n_y = np.where(boxes.zone == 2, -1.0, 0.0)
    common = dict(mach=mach, k=k)

    def assemble(Fq, dF, dJ, SL, DCF, DCJ, SLC, arm, rows_factor):
        """Q_hj, Q_hh, Q_hc, Q_yj, Q_yh, Q_yc from box forces F (nk, nb', nb')."""
        Q_hj = np.einsum("ih,kij->khj", dF * rows_factor[:, None], Fq)
        Q_yj = -np.einsum("yi,kij->kyj", arm, Fq)
        out = dict(Q_hj=Q_hj, Q_yj=Q_yj, Q_hh=np.empty((nk, n, n), complex),
                   Q_hc=np.empty((nk, n, nc), complex), Q_yh=np.empty((nk, ny, n), complex),
                   Q_yc=np.empty((nk, ny, nc), complex))
        for i, ki in enumerate(k):
            wh = SL + 1j * (ki / L) * dJ
            wc = SLC + 1j * (ki / L) * DCJ
            out["Q_hh"][i], out["Q_hc"][i] = Q_hj[i] @ wh, Q_hj[i] @ wc
            out["Q_yh"][i], out["Q_yc"][i] = Q_yj[i] @ wh, Q_yj[i] @ wc
        return out

    sets = []
    if span == "half":
        # forces on the right boxes count twice (mirror), the fin's once
        twice = np.where(boxes.zone < 2, 2.0, 1.0)
        if keep_s:
            Qs = np.zeros((nk, nb, nb), complex)
            Qs[:, :nr, :nr] = Qf[:, :nr, :nr] + Qf[:, :nr, nr:2 * nr]
            zs = np.zeros((nb, n))
            zs[:, S] = d_f[:, S]
            zsj, sls = np.zeros((nb, n)), np.zeros((nb, n))
            zsj[:, S], sls[:, S] = d_j[:, S], sl[:, S]
            cs = np.zeros((nb, nc))
            csf, csj, css = cs.copy(), cs.copy(), cs.copy()
            csf[:, 0], csj[:, 0], css[:, 0] = dcf[:, 0], dcj[:, 0], slc[:, 0]
            arm_s = arms.copy()
            arm_s[nw:] = 0.0  # symmetric pressures give no lateral load
            q = assemble(A_box[None, :, None] * Qs, zs, zsj, sls, csf, csj, css, arm_s, twice)
            sets.append(AeroSet(label=f"M{mach:.2f}", symmetry="symmetric", x_j=x_j,
                                n_z=n_z, zone=boxes.zone, **common, **q))
        if keep_a:
            Qa = _anti_aic(Qf, nr, nf)
            za, zaj, sla = np.zeros((nb, n)), np.zeros((nb, n)), np.zeros((nb, n))
            za[:, A], zaj[:, A], sla[:, A] = d_f[:, A], d_j[:, A], sl[:, A]
            caf, caj, cas = np.zeros((nb, nc)), np.zeros((nb, nc)), np.zeros((nb, nc))
            caf[:, 1:], caj[:, 1:], cas[:, 1:] = dcf[:, 1:], dcj[:, 1:], slc[:, 1:]
            q = assemble(A_box[None, :, None] * Qa, za, zaj, sla, caf, caj, cas, arms, twice)
            sets.append(AeroSet(label=f"M{mach:.2f}-anti", symmetry="antisymmetric", x_j=x_j,
                                n_z=np.zeros(nb), n_y=n_y, zone=boxes.zone, **common, **q))
    else:
        # full span: right, mirrored left, fin; left boxes see +-(right) per family
        sign = np.ones(n)
        sign[A] = -1.0
        left = lambda a, s_: a[:nr] * s_  # noqa: E731
        csign = np.array([1.0, -1.0, -1.0])
        ext = lambda a, s_: np.vstack([a[:nr], left(a, s_), a[nr:]])  # noqa: E731
        dF, dJ, SL = ext(d_f, sign), ext(d_j, sign), ext(sl, sign)
        DCF, DCJ, SLC = ext(dcf, csign), ext(dcj, csign), ext(slc, csign)
        nb2 = 2 * nr + nf
        zone2 = np.concatenate([boxes.zone[:nr], boxes.zone[:nr], boxes.zone[nr:]])
        arm2 = np.zeros((ny, nb2))
        arm2[:nw, :nr] = arms[:nw, :nr]  # right-wing loads: right boxes only
        arm2[nw:] = _lateral_arms(boxes.full["offset_l"], zone2, np.ones(nb2))
        F = boxes.full["A"][None, :, None] * Qf
        q = assemble(F, dF, dJ, SL, DCF, DCJ, SLC, arm2, np.ones(nb2))
        sets.append(AeroSet(label=f"M{mach:.2f}", symmetry="full",
                            x_j=boxes.full["offset_j"][:, 0],
                            n_z=np.where(zone2 < 2, 1.0, 0.0),
                            n_y=np.where(zone2 == 2, -1.0, 0.0), zone=zone2, **common, **q))
    desc = (f"Generic transport aircraft (GTA-like) of the seed's numerical example with "
            f"symmetric and antisymmetric modes ({span} span, modes {modes}; docs/gta.md). "
            f"Generalized matrices of the complete aircraft; DLM (panelaero) on the mirrored "
            f"lattice of {boxes.full['n']} boxes; k = omega L / V with L = {L} m.")
    return Model(name="gta", reference_length=L,
                 structure=Structure(M_hh=M_hh, B_hh=B_hh, K_hh=K_hh,
                                     mode_names=tuple(mode_names)),
                 aero=tuple(sets),
                 outputs=Outputs(names=names, units=units, D0=np.zeros((ny, n)),
                                 D1=np.zeros((ny, n)), D2=D2, D2c=D2c),
                 controls=Controls(names=("aileron", "roll_aileron", "rudder"), M_hc=M_hc),
                 gust_reference_x=g.X_WING_LE, description=desc)


def _full_aic(boxes: g._Boxes, mach: float, k, L: float) -> np.ndarray:
    """Delta c_p per unit upwash of the whole mirrored lattice (right, left, fin).

    Shape (nk, nb, nb), complex; read-only. The last few lattices are kept, so
    the half and full-span variants of one lattice cost one DLM run.
    """
    key = (boxes.full["offset_j"].tobytes(), float(mach), np.asarray(k, float).tobytes(),
           float(L))
    return _aic_cached(key, boxes)


_AIC_MEMO: dict = {}
_AIC_MEMO_SIZE = 2


def _aic_cached(key, boxes):
    hit = _AIC_MEMO.get(key)
    if hit is not None:
        return hit
    import copy
    import logging

    from panelaero import DLM

    _, mach, kb, L = key
    level = logging.getLogger().level
    try:
        Q = DLM.calc_Qjjs(copy.deepcopy(boxes.full), [mach], np.frombuffer(kb) / L)[0]
    finally:
        logging.getLogger().setLevel(level)
    Q.setflags(write=False)
    if len(_AIC_MEMO) >= _AIC_MEMO_SIZE:
        _AIC_MEMO.pop(next(iter(_AIC_MEMO)))
    _AIC_MEMO[key] = Q
    return Q


COARSE = dict(k=(0.0, 0.2, 0.6, 1.2), n_chord_wing=4, n_span_wing=10, n_chord_ht=2,
              n_span_ht=4, n_chord_fin=2, n_span_fin=4)
"""A coarse lattice on four k values: the test models of tests/regression/data."""


def write_coarse(folder) -> list:
    """Write the coarse half and full-span test models (``gta_coarse_half.h5``, ``..._full.h5``).

    ``python -m gustloads.builtin.gta_lateral FOLDER`` regenerates them.
    """
    from pathlib import Path

    from gustloads.builtin.gta import build_gta
    from gustloads.model.hdf5 import write_model

    out = []
    for span in ("half", "full"):
        path = Path(folder) / f"gta_coarse_{span}.h5"
        write_model(build_gta(lateral=True, span=span, **COARSE), path)
        out.append(path)
    return out


if __name__ == "__main__":  # python -m gustloads.builtin.gta_lateral FOLDER
    import sys

    for p in write_coarse(sys.argv[1]):
        print(p)
