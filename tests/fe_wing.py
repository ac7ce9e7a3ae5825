"""A synthetic finite-element wing written as bdf, OP4 and a build-fe spec (test helper).

A straight beam along y (Euler-Bernoulli bending in z and in x, St Venant torsion,
axial), six components per node at the elastic axis x = X_EA, with a leading- and a
trailing-edge grid per node tied to it by an RBE2. The full model spans y = -b ... b;
the half model y = 0 ... b has the centre node's mass halved and the symmetry
constraints SPC1 246 there, so its modes are the full model's symmetric ones.
"""

from pathlib import Path

import numpy as np
import yaml

from gustloads.op4 import write_op4

SPAN = 8.0  # semispan b, m
CHORD = 2.0
X_EA, X_LE, X_TE = 0.8, 0.2, 1.7  # beam, leading- and trailing-edge grids, m
X_HINGE = 1.5  # aileron hinge line (75 % chord)
EI_Z, EI_X, GJ, EA = 2.0e6, 4.0e7, 1.5e6, 1.0e9  # N m^2, N m^2, N m^2, N
M_BEAM, M_LE, M_TE = 20.0, 8.0, 6.0  # kg per station (centre station full)
N_EL = 16  # elements per half span
LSPAN = (0.0, 0.1, 0.25, 0.45, 0.7, 0.85, 1.0)  # AEFACT spanwise fractions


def _frame_y(L: float) -> np.ndarray:
    """12 x 12 stiffness of a beam element along +y, global components per node."""
    k = np.zeros((12, 12))

    def bend(w, r, sign, EI):
        # (w, slope) with slope = sign * rotation dof
        m = EI / L**3 * np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L**2, -6 * L, 2 * L**2],
                                  [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L**2, -6 * L, 4 * L**2]])
        idx = [w, r, 6 + w, 6 + r]
        s = np.diag([1.0, sign, 1.0, sign])
        k[np.ix_(idx, idx)] += s @ m @ s

    bend(2, 3, 1.0, EI_Z)  # uz, dw/dy = theta_x
    bend(0, 5, -1.0, EI_X)  # ux, dux/dy = -theta_z
    for d, c in ((1, EA / L), (4, GJ / L)):  # axial uy, torsion theta_y
        k[np.ix_([d, 6 + d], [d, 6 + d])] += c * np.array([[1, -1], [-1, 1]])
    return k


def wing_matrices(half: bool):
    """Grid table and KGG, MGG, GM of the beam with its edge grids."""
    n = N_EL + 1 if half else 2 * N_EL + 1
    ys = np.linspace(0.0 if half else -SPAN, SPAN, n)
    beam = [1000 + i for i in range(n)]
    grids = {}
    for i, y in enumerate(ys):
        grids[beam[i]] = (X_EA, y, 0.0)
        grids[2000 + i] = (X_LE, y, 0.0)
        grids[3000 + i] = (X_TE, y, 0.0)
    ids = sorted(grids)
    pos = {g: i for i, g in enumerate(ids)}
    ng = 6 * len(ids)
    K = np.zeros((ng, ng))
    for i in range(n - 1):
        a, b = 6 * pos[beam[i]], 6 * pos[beam[i + 1]]
        d = np.r_[a:a + 6, b:b + 6]
        K[np.ix_(d, d)] += _frame_y(ys[i + 1] - ys[i])
    M = np.zeros(ng)
    centre = 0 if half else N_EL
    for i in range(n):
        f = 0.5 if i in (0, n - 1) else 1.0  # tributary length of the end nodes
        if half and i == centre:
            f = 0.5  # the symmetry plane cuts the centre station
        for g, m in ((beam[i], M_BEAM), (2000 + i, M_LE), (3000 + i, M_TE)):
            M[6 * pos[g]:6 * pos[g] + 3] = f * m
        M[6 * pos[beam[i]] + 3:6 * pos[beam[i]] + 6] = f * 0.01  # small rotary inertia
    dep = [g for g in ids if g >= 2000]
    m_dofs = [6 * pos[g] + c for g in dep for c in range(6)]
    n_dofs = [d for d in range(ng) if d not in set(m_dofs)]
    GM = np.zeros((len(m_dofs), len(n_dofs)))
    col = {d: j for j, d in enumerate(n_dofs)}
    for g in dep:
        i = g % 1000
        b = beam[i]
        r = np.array(grids[g]) - np.array(grids[b])
        for c in range(6):
            row = m_dofs.index(6 * pos[g] + c)
            GM[row, col[6 * pos[b] + c]] = 1.0
            if c < 3:  # u = u_b + theta_b x r
                e = np.zeros(3)
                e[c] = 1.0
                for t in range(3):
                    th = np.zeros(3)
                    th[t] = 1.0
                    GM[row, col[6 * pos[b] + 3 + t]] += np.cross(th, r)[c]
    return grids, beam, ys, K, np.diag(M), GM


def _fmt(name, fields):
    """A free-field card, eight data fields a line, continued with +n markers."""
    f = [str(v) for v in fields]
    chunks = [f[i:i + 8] for i in range(0, max(len(f), 1), 8)]
    lines = []
    for i, c in enumerate(chunks):
        head = name if i == 0 else f"+{i}"
        tail = [""] * (8 - len(c)) + [f"+{i + 1}"] if i + 1 < len(chunks) else []
        lines.append(",".join([head, *c, *tail]))
    return "\n".join(lines) + "\n"


def write_wing(folder: Path, *, half: bool, spline: str = "yaml-ips", spc: str | None = None,
               k=(0.0, 0.5), controls="all") -> Path:
    """Write the bdf, OP4 and spec files of the wing; return the spec path.

    ``spline``: ``yaml-ips`` (splines in the spec), ``card-ips`` (SPLINE1 cards) or
    ``card-beam`` (SPLINE5 cards on the beam nodes). ``spc``: components constrained at
    the centre node instead of the symmetry ones (e.g. "123456": a cantilever).
    """
    folder.mkdir(parents=True, exist_ok=True)
    grids, beam, ys, K, M, GM = wing_matrices(half)
    write_op4(folder / "wing.op4", {"KGG": K, "MGG": M, "GM": GM}, binary=True,
              precision="double")
    s = "$ synthetic wing\n"
    for g, (x, y, z) in sorted(grids.items()):
        s += _fmt("GRID", [g, "", x, y, z])
    for i, b in enumerate(beam):
        s += _fmt("RBE2", [90000 + i, b, 123456, 2000 + i, 3000 + i])
    centre = beam[0] if half else beam[N_EL]
    comps = spc or ("246" if half else None)
    if comps:
        s += _fmt("SPC1", [1, comps, centre])
    (folder / "struct.bdf").write_text(s)

    sides = [("R", 10001, (0.0, 0.0, 0.0), (0.0, SPAN, 0.0))]
    if not half:
        sides.append(("L", 20001, (0.0, -SPAN, 0.0), (0.0, 0.0, 0.0)))
    a = _fmt("AEFACT", [50, *LSPAN])
    a += _fmt("AEFACT", [51, *[round(1.0 - f, 12) for f in LSPAN[::-1]]])  # left: tip to root
    a += "CORD2R,31,0,1.5,0.,0.,1.5,0.,1.,+H\n+H,2.5,0.,0.\n"  # hinge line: its y axis
    nchord = 4
    for side, eid, p1, p4 in sides:
        lspan = 50 if side == "R" else 51  # the left wing's image of the right's division
        a += _fmt("CAERO1", [eid, 1, 0, "", nchord, lspan, "", 1, *p1, CHORD, *p4, CHORD])
    # aileron: the aft chordwise box of the two outboard strips of the right wing
    nstrip = len(LSPAN) - 1
    ail = [10001 + i * nchord + 3 for i in (nstrip - 2, nstrip - 1)]
    a += _fmt("AELIST", [60, *ail])
    a += _fmt("AESURF", [70, "AILR", 31, 60])
    (folder / "aero.bdf").write_text(a)

    right = [g for g, p in grids.items() if p[1] >= 0]
    left = [g for g, p in grids.items() if p[1] <= 0]
    sp = _fmt("SET1", [100, *sorted(right)]) + _fmt("SET1", [200, *sorted(left)])
    sp += _fmt("SET1", [101, *sorted(g for g in right if g < 2000)])
    sp += _fmt("SET1", [201, *sorted(g for g in left if g < 2000)])
    nbox = nchord * nstrip
    for side, eid, _, _ in sides:
        sid = 100 if side == "R" else 200
        if spline == "card-ips":
            sp += _fmt("SPLINE1", [eid + 5000, eid, eid, eid + nbox - 1, sid, 0.0, "IPS"])
        elif spline == "card-beam":
            sp += _fmt("AELIST", [eid + 7000, eid, "THRU", eid + nbox - 1])
            sp += _fmt("SPLINE5", [eid + 5000, eid, eid + 7000, "", sid + 1])
    (folder / "splines.bdf").write_text(sp)

    mon = _fmt("MONPNT1", ["ROOT", "", "", "", "", "", "", "", 123456, "RC", 0, X_EA, 0.0,
                           0.0, 0])
    mon += _fmt("AECOMP", ["RC", "SET1", 300])
    mon += _fmt("SET1", [300, *sorted(g for g, p in grids.items() if p[1] > 1e-9)])
    (folder / "monitors.bdf").write_text(mon)

    spec = {
        "name": "wing-half" if half else "wing-full",
        "reference_length": CHORD / 2,
        "gust_reference_x": 0.0,
        "structure": {"bdf": "struct.bdf", "mass_cases": {"a": "wing.op4"}, "mass_case": "a"},
        "modes": {"free_free": spc is None, "rigid": [] if spc else ["heave", "pitch"],
                  "n_elastic": 6, "damping_ratio": 0.02},
        "aero": {"bdf": "aero.bdf", "mach": [0.2], "k": list(k), "controls": controls},
        "splines": {"bdf": "splines.bdf"},
        "monitors": {"bdf": "monitors.bdf", "components": ["Fz", "Mx", "My"]},
        "accelerations": [{"name": "tip", "grid": beam[-1], "component": "z"}],
    }
    if half:
        spec["aero"]["mirror"] = {"id_offset": 100000}
    if spline == "yaml-ips":
        spec["splines"]["list"] = [{"kind": "ips", "caero": [eid], "set": 100 if s_ == "R"
                                    else 200} for s_, eid, _, _ in sides]
    p = folder / "spec.yaml"
    p.write_text(yaml.safe_dump(spec, sort_keys=False))
    return p
