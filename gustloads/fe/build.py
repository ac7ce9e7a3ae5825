"""Build a gustloads model from finite-element matrices and panel cards.

The orchestration of ``gustloads model build-fe SPEC.yaml -o MODEL.h5``:
structure (bdf grids and constraints, exported KGG/MGG/GM or KAA/MAA) ->
modes -> CAERO1 boxes and doublet-lattice AIC (panelaero) -> splines ->
generalized aerodynamics in gust form A -> monitor-station loads and grid
accelerations. docs/own-aircraft.md describes the spec and the conventions.

Generalized aerodynamics (as builtin:gta, docs/gta.md): with F_ij = A_i
Qjj_ij the force (N per unit q) along the normal of box i per unit upwash
angle of box j, z_ih the displacement along the normal of box i (force
point) in mode h and W_jh = dz_jh/dx + i k z_jh / L the downwash of mode h at
the control point of box j:

    Q_hj = sum_i z_ih F_ij,   Q_hh = Q_hj W_h,   Q_hc = Q_hj W_c
    Q_yj = -sum_i arm_yi F_ij,   Q_yh = Q_yj W_h,   Q_yc = Q_yj W_c
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from gustloads.errors import ModelError
from gustloads.fe.bdf import Bulk, read_bdfs
from gustloads.fe.lattice import Boxes, aic, boxes_from_bulk, folded_aic, join, mirror
from gustloads.fe.loads import COMPONENTS, Station, station_rows
from gustloads.fe.modes import compute_modes
from gustloads.fe.spec import Spec, load_spec
from gustloads.fe.splines import SPLINE_KINDS, beam_spline, surface_spline
from gustloads.fe.structure import (
    FeStructure,
    Grids,
    coords_from_bulk,
    dof_sets,
    grids_from_bulk,
    read_matrices,
    read_uset_op2,
    reduce_structure,
)
from gustloads.model import AeroSet, Controls, Model, Outputs, Structure

ORTHOGONALITY_TOL = 1e-6
"""Largest |Phi^T M Phi - I| (and |Phi^T K Phi - diag(omega^2)| / omega_max^2) accepted."""

DEFAULT_COMPONENTS = ("Fz", "Mx", "My")


@dataclass
class BuildReport:
    """What a build measured, for the CLI summary and the checks."""

    mass: float = 0.0
    cg: tuple = ()
    freq_hz: tuple = ()
    rigid_roots_hz: tuple = ()
    reference_max_rel: float | None = None
    n_grids: int = 0
    n_boxes: int = 0
    n_outputs: int = 0
    orthogonality: float = 0.0
    skipped_cards: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)

    def lines(self) -> list[str]:
        """Return the report as text lines (structure, modes, frequencies, checks)."""
        out = [f"structure: {self.n_grids} grids, mass {self.mass:.3f} kg, CG "
               f"({', '.join(f'{c:.4f}' for c in self.cg)}) m",
               f"modes: {len(self.freq_hz)} kept, rigid-body roots "
               f"{', '.join(f'{f:.2e}' for f in self.rigid_roots_hz)} Hz",
               "frequencies (Hz): " + ", ".join(f"{f:.4f}" for f in self.freq_hz)]
        if self.reference_max_rel is not None:
            out.append(f"reference frequencies: largest relative difference "
                       f"{self.reference_max_rel:.2e}")
        out.append(f"aero: {self.n_boxes} boxes; outputs: {self.n_outputs}")
        if self.skipped_cards:
            out.append("skipped (in the matrices): " + ", ".join(
                f"{k} {v}" for k, v in sorted(self.skipped_cards.items())))
        out.append("time (s): " + ", ".join(f"{k} {v:.1f}" for k, v in self.seconds.items()))
        return out


# --------------------------------------------------------------------------- structure

def _structure(spec: Spec, bulk: Bulk, coords: dict) -> tuple[FeStructure, Grids]:
    grids = grids_from_bulk(bulk, coords)
    cases = spec.get("structure.mass_cases")
    case = spec.get("structure.mass_case")
    if not isinstance(cases, dict) or not cases:
        raise spec.fail("structure.mass_cases", "expected a mapping of mass-case names to "
                        "matrix files (*.mtx.h5 or *.op4)")
    if case not in cases:
        raise spec.fail("structure.mass_case", f"expected one of {sorted(cases)}, got "
                        f"{case!r}")
    mfile = spec.path(f"structure.mass_cases.{case}", cases[case])
    kname = spec.get("structure.stiffness_matrix", "KGG")
    mname = spec.get("structure.mass_matrix", "MGG")
    gname = spec.get("structure.gm_matrix", "GM")
    kfile = spec.path("structure.stiffness", spec.get("structure.stiffness")) \
        if spec.get("structure.stiffness") else mfile
    a_set = spec.get("structure.a_set")
    if a_set is not None:
        return _a_set_structure(spec, grids, kfile, mfile, kname, mname, a_set), grids
    uset = None
    if spec.get("structure.uset"):
        uset = read_uset_op2(spec.path("structure.uset", spec.get("structure.uset")))
    sets = dof_sets(bulk, grids, uset)
    K = read_matrices(kfile, [kname])[kname]
    mats = read_matrices(mfile, [mname] + ([gname] if sets.m.size else []))
    return reduce_structure(grids, sets, K, mats[mname], mats.get(gname)), grids


def _a_set_structure(spec, grids, kfile, mfile, kname, mname, a_set) -> FeStructure:
    """KAA/MAA given on a listed a-set: [[grid, 'components'], ...] in matrix order."""
    if not isinstance(a_set, list) or not a_set:
        raise spec.fail("structure.a_set", "expected a list of [grid, components] pairs")
    dofs = []
    for i, item in enumerate(a_set):
        if (not isinstance(item, list) or len(item) != 2
                or not all(ch in "123456" for ch in str(item[1]))):
            raise spec.fail(f"structure.a_set[{i}]", "expected [grid id, 'components']")
        g = int(grids.index([int(item[0])], what=f"structure.a_set[{i}]")[0])
        dofs += [6 * g + int(ch) - 1 for ch in str(item[1])]
    K = read_matrices(kfile, [kname])[kname]
    M = read_matrices(mfile, [mname])[mname]
    na = len(dofs)
    if K.shape != (na, na) or M.shape != (na, na):
        raise spec.fail("structure.a_set", f"{na} DOFs listed; {kname} is {K.shape}, "
                        f"{mname} {M.shape}")
    ng = 6 * grids.n
    T = np.zeros((ng, na))
    T[dofs, np.arange(na)] = 1.0
    Mgg = T @ M @ T.T  # mass seen by force summation: a-set DOFs only
    return FeStructure(grids=grids, K=0.5 * (K + K.T), M=0.5 * (M + M.T), T=T, Mgg=Mgg)


# --------------------------------------------------------------------------- splines

def _set_grids(bulk: Bulk, sid: int, where: str) -> list[int]:
    sets = bulk.by_id("SET1")
    if sid not in sets:
        raise ModelError(f"{where}: SET1 {sid} is not defined")
    return sets[sid].id_list(1)


def _aelist(bulk: Bulk, lid: int, where: str) -> list[int]:
    lists = bulk.by_id("AELIST")
    if lid not in lists:
        raise ModelError(f"{where}: AELIST {lid} is not defined")
    return lists[lid].id_list(1)


def _spline_items(spec: Spec, bulk: Bulk, boxes: Boxes) -> list[dict]:
    """Every spline as (kind, box positions, grid ids, axis, where)."""
    items = []
    for i, s in enumerate(spec.get("splines.list") or []):
        p = f"splines.list[{i}]"
        kind = s.get("kind", "ips")
        if kind not in SPLINE_KINDS:
            raise spec.fail(f"{p}.kind", f"expected one of {list(SPLINE_KINDS)}, got {kind!r}")
        if "caero" in s:
            cae = s["caero"] if isinstance(s["caero"], list) else [s["caero"]]
            pos = np.flatnonzero(np.isin(boxes.caero, cae))
            missing = set(cae) - set(boxes.caero.tolist())
            if missing:
                raise spec.fail(f"{p}.caero", f"CAERO1 {sorted(missing)} not in the lattice")
        elif "boxes" in s:
            ids = s["boxes"] if isinstance(s["boxes"], list) else _aelist(bulk, s["boxes"], p)
            pos = boxes.index(ids, what=p)
        else:
            raise spec.fail(p, "missing key: caero or boxes")
        if "set" in s:
            gids = _set_grids(bulk, int(s["set"]), f"{spec.file}, key '{p}.set'")
        elif "grids" in s:
            gids = list(s["grids"])
        else:
            raise spec.fail(p, "missing key: set (a SET1 id) or grids")
        items.append(dict(kind=kind, boxes=pos, grids=gids, axis=s.get("axis"), where=p))
    for name in ("SPLINE1", "SPLINE2", "SPLINE4", "SPLINE5"):
        for c in bulk.get(name):
            caero = c.int(1, what="CAERO")
            if name in ("SPLINE1", "SPLINE2"):
                b1, b2 = c.int(2, what="BOX1"), c.int(3, what="BOX2")
                pos = boxes.index(list(range(b1, b2 + 1)), what=c.where)
            else:
                pos = boxes.index(_aelist(bulk, c.int(2, what="AELIST"), c.where),
                                  what=c.where)
            if np.any(boxes.caero[pos] != caero):
                raise c.fail(f"boxes outside CAERO {caero}")
            setg = c.int(4, what="SETG")
            if name in ("SPLINE1", "SPLINE4"):
                kind = {"IPS": "ips", "TPS": "tps", "": "ips"}.get(c.str(6))
                if kind is None:
                    raise c.fail(f"METH '{c.raw(6)}': IPS or TPS supported")
                if c.real(5, 0.0) != 0.0:
                    raise c.fail("DZ (smoothing) other than 0 is not supported")
                axis = None
            else:
                kind = "beam"
                cid = c.int(7, 0)
                axis = None
                if cid:
                    co = coords_from_bulk(bulk)
                    if cid not in co:
                        raise c.fail(f"CID {cid} not defined")
                    axis = co[cid].R[:, 1].tolist()  # the beam runs along the y axis
            items.append(dict(kind=kind, boxes=pos, grids=_set_grids(bulk, setg, c.where),
                              axis=axis, where=c.where))
    return items


def _splines(items, boxes: Boxes, grids: Grids):
    nj, ng = boxes.n, grids.n
    zf = np.zeros((nj, 6 * ng))
    zj = np.zeros((nj, 6 * ng))
    sl = np.zeros((nj, 6 * ng))
    attach = np.full(nj, -1)
    owner = np.full(nj, -1)
    for k, it in enumerate(items):
        pos = it["boxes"]
        clash = pos[owner[pos] >= 0]
        if clash.size:
            raise ModelError(f"{it['where']}: box {boxes.ids[clash[0]]} is already splined "
                             f"by {items[owner[clash[0]]]['where']}")
        owner[pos] = k
        gp = grids.index(it["grids"], what=it["where"])
        xyz = grids.xyz[gp]
        args = (xyz, gp, ng, boxes.offset_l[pos], boxes.offset_j[pos], boxes.N[pos])
        try:
            if it["kind"] == "beam":
                r = beam_spline(*args, axis=it["axis"])
            elif it["kind"] in ("ips", "tps"):
                # one plane per CAERO1 panel, as Nastran's SPLINE1 works per panel
                for cid in np.unique(boxes.caero[pos]):
                    sub = pos[boxes.caero[pos] == cid]
                    rs = surface_spline(xyz, gp, ng, boxes.offset_l[sub], boxes.offset_j[sub],
                                        boxes.N[sub])
                    zf[sub], zj[sub], sl[sub], attach[sub] = (rs.z_force, rs.z_ctrl,
                                                              rs.slope, rs.attach)
                continue
        except ModelError as exc:
            raise ModelError(f"{it['where']}: {exc}") from exc
        zf[pos], zj[pos], sl[pos], attach[pos] = r.z_force, r.z_ctrl, r.slope, r.attach
    if np.any(owner < 0):
        free = boxes.ids[owner < 0]
        raise ModelError(f"splines: {free.size} boxes have no spline (first: box "
                         f"{free[0]} of CAERO1 {boxes.caero[owner < 0][0]}); every box needs "
                         "one, or it would not move")
    return zf, zj, sl, attach


# --------------------------------------------------------------------------- controls

def _controls(spec: Spec, bulk: Bulk, coords: dict, boxes: Boxes):
    """Unit-rotation shapes of the AESURF surfaces: names, z_force, z_ctrl, slope (nj, nc)."""
    want = spec.get("aero.controls", "all")
    cards = bulk.get("AESURF")
    if want in (None, "none", []):
        cards = []
    elif want != "all":
        if not isinstance(want, list):
            raise spec.fail("aero.controls", "expected 'all', 'none' or a list of AESURF "
                            "labels")
        labels = {c.str(1): c for c in cards}
        missing = [w for w in want if str(w).upper() not in labels]
        if missing:
            raise spec.fail("aero.controls", f"no AESURF labelled {missing} (labels: "
                            f"{sorted(labels)})")
        cards = [labels[str(w).upper()] for w in want]
    names, zf, zj, sl = [], [], [], []
    for c in cards:
        f, j, s = (np.zeros(boxes.n) for _ in range(3))
        for cid_f, al_f in ((2, 3), (4, 5)):
            if not c.raw(al_f):
                continue
            cid = c.int(cid_f, what="CID")
            if cid not in coords:
                raise c.fail(f"CID {cid} not defined")
            co = coords[cid]
            hinge = co.R[:, 1]  # hinge line along the y axis of CID (Loads Kernel's 'y')
            pos = boxes.index(_aelist(bulk, c.int(al_f, what="ALID"), c.where), what=c.where)
            for out, pts in ((f, boxes.offset_l), (j, boxes.offset_j)):
                u = np.cross(hinge, pts[pos] - co.origin)  # unit rotation about the hinge
                out[pos] = np.einsum("ij,ij->i", boxes.N[pos], u)
            s[pos] = boxes.N[pos] @ np.cross(hinge, [1.0, 0.0, 0.0])
        names.append(c.str(1).lower())
        zf.append(f)
        zj.append(j)
        sl.append(s)
    nc = len(names)
    shape = (boxes.n, nc)
    return (tuple(names), np.array(zf).T.reshape(shape), np.array(zj).T.reshape(shape),
            np.array(sl).T.reshape(shape))


# --------------------------------------------------------------------------- monitors

def _grid_select(spec, p, sel, grids: Grids) -> np.ndarray:
    if "ids" in sel:
        return grids.index(sel["ids"], what=p)
    mask = np.ones(grids.n, bool)
    if "of" in sel:
        mask &= np.isin(grids.ids, sel["of"])
    for k, (ax, op) in {"x_min": (0, ">="), "x_max": (0, "<="), "y_min": (1, ">="),
                        "y_max": (1, "<="), "z_min": (2, ">="), "z_max": (2, "<=")}.items():
        if k in sel:
            v = float(sel[k])
            mask &= grids.xyz[:, ax] >= v if op == ">=" else grids.xyz[:, ax] <= v
    return np.flatnonzero(mask)


def _monitors(spec: Spec, bulk: Bulk, coords: dict, grids: Grids, boxes: Boxes,
              attach: np.ndarray) -> list[Station]:
    stations = []
    aecomp = {c.str(0): c for c in bulk.get("AECOMP")}
    want = spec.get("monitors.stations", "all")
    mon = bulk.get("MONPNT1")
    names = [c.str(0) for c in mon]
    if want != "all":
        if not isinstance(want, list):
            raise spec.fail("monitors.stations", "expected 'all' or a list of names")
        missing = [w for w in want if str(w).upper() not in names]
        if missing:
            raise spec.fail("monitors.stations", f"no MONPNT1 named {missing}")
        mon = [mon[names.index(str(w).upper())] for w in want]
    for c in mon:
        name = c.str(0)
        comp = c.str(9)
        if comp not in aecomp:
            raise c.fail(f"COMP '{comp}': no AECOMP of that name")
        a = aecomp[comp]
        cp, cd = c.int(10, 0), c.int(14, 0)
        for cid in (cp, cd):
            if cid not in coords:
                raise c.fail(f"coordinate system {cid} not defined")
        point = coords[cp].to_basic([c.real(i, 0.0) for i in (11, 12, 13)])
        kind = a.str(1)
        lids = [int(v) for v in a.fields[2:] if v]
        if kind == "SET1":
            gids = sorted({g for lid in lids for g in _set_grids(bulk, lid, a.where)})
            gpos = grids.index(gids, what=a.where)
            bpos = np.flatnonzero(np.isin(attach, gpos))
        elif kind in ("AELIST", "CAERO"):
            gpos = np.zeros(0, np.int64)
            if kind == "AELIST":
                bpos = boxes.index([b for lid in lids for b in _aelist(bulk, lid, a.where)],
                                   what=a.where)
            else:
                bpos = np.flatnonzero(np.isin(boxes.caero, lids))
        else:
            raise a.fail(f"LISTTYPE '{kind}': SET1, AELIST or CAERO supported")
        stations.append(Station(name, point, coords[cd].R, np.asarray(gpos),
                                np.asarray(bpos)))
    for i, e in enumerate(spec.get("monitors.extra") or []):
        p = f"monitors.extra[{i}]"
        name = e.get("name")
        if not isinstance(name, str) or not name:
            raise spec.fail(f"{p}.name", "expected a station name")
        point = np.array(spec.numbers(f"{p}.point"))
        if point.size != 3:
            raise spec.fail(f"{p}.point", "expected [x, y, z]")
        axes = np.eye(3) if e.get("axes") is None else np.array(e["axes"], float).T
        if axes.shape != (3, 3) or abs(abs(np.linalg.det(axes)) - 1) > 1e-6:
            raise spec.fail(f"{p}.axes", "expected three orthonormal axes [x, y, z]")
        sel = e.get("grids") or {}
        gpos = _grid_select(spec, f"{p}.grids", sel, grids) if sel else np.zeros(0, int)
        bsel = e.get("boxes")
        if bsel is None:
            bpos = np.flatnonzero(np.isin(attach, gpos))
        elif "ids" in bsel:
            bpos = boxes.index(bsel["ids"], what=f"{p}.boxes")
        else:
            mask = np.ones(boxes.n, bool)
            if "caero" in bsel:
                mask &= np.isin(boxes.caero, bsel["caero"])
            for k, ax in (("x_min", 0), ("y_min", 1), ("z_min", 2)):
                if k in bsel:
                    mask &= boxes.offset_l[:, ax] >= float(bsel[k])
            for k, ax in (("x_max", 0), ("y_max", 1), ("z_max", 2)):
                if k in bsel:
                    mask &= boxes.offset_l[:, ax] <= float(bsel[k])
            bpos = np.flatnonzero(mask)
        if name.upper() in [s.name for s in stations]:
            raise spec.fail(f"{p}.name", f"station '{name}' is defined twice")
        stations.append(Station(name.upper(), point, axes, np.asarray(gpos),
                                np.asarray(bpos)))
    return stations


# --------------------------------------------------------------------------- build

def build_fe(spec_path, *, log=None, overrides=None) -> tuple[Model, BuildReport]:
    """Build the model a spec describes.

    Parameters
    ----------
    spec_path : str or os.PathLike
    log : callable, optional
        Called with progress lines (str).
    overrides : dict, optional
        Dotted key path -> value replacing spec values (see :func:`load_spec`).

    Returns
    -------
    (Model, BuildReport)

    Raises
    ------
    ModelError
        Any refusal of the spec, the bdf files, the matrices or the checks
        (SpecError and BdfError are ModelErrors); nothing is written.
    """
    say = log or (lambda s: None)
    rep = BuildReport()
    t0 = time.perf_counter()
    spec = load_spec(spec_path, overrides)
    name = spec.get("name") or spec.folder.name
    L = spec.number("reference_length", positive=True)
    x0 = spec.get("gust_reference_x")
    x0 = None if x0 is None else spec.number("gust_reference_x")

    files = {}
    for sect in ("structure", "aero", "splines", "monitors"):
        files[sect] = spec.paths(f"{sect}.bdf")
    if not files["structure"]:
        raise spec.fail("structure.bdf", "missing required key: the bdf file(s) with GRID "
                        "and RBE2 cards")
    bulks = {k: read_bdfs(v) for k, v in files.items()}
    allb = Bulk()
    for b in bulks.values():
        allb.merge(b)
    coords = coords_from_bulk(allb)
    rep.skipped_cards = dict(allb.skipped)

    st, grids = _structure(spec, bulks["structure"], coords)
    rep.n_grids = grids.n
    rep.seconds["structure"] = time.perf_counter() - t0
    say(f"structure: {grids.n} grids, {st.K.shape[0]} f-set DOFs")

    # modes
    t = time.perf_counter()
    free = spec.get("modes.free_free", True)
    rigid = spec.get("modes.rigid", ["heave", "pitch"] if free else [])
    nel = spec.get("modes.n_elastic")
    fmax = spec.get("modes.fmax_hz")
    md = compute_modes(st, n_elastic=None if nel is None else int(nel),
                       fmax_hz=None if fmax is None else float(fmax), rigid=tuple(rigid),
                       free_free=bool(free))
    rep.mass, rep.cg = md.mass, tuple(md.cg)
    rep.freq_hz, rep.rigid_roots_hz = tuple(md.freq_hz), tuple(md.rigid_roots_hz)
    ref = spec.get("modes.reference_hz")
    if ref is not None:
        ref = np.array(spec.numbers("modes.reference_hz", minimum=0.0))
        rtol = spec.number("modes.reference_rtol", 1e-6, positive=True)
        got = md.all_elastic_hz[:ref.size]
        if got.size < ref.size:
            raise spec.fail("modes.reference_hz", f"{ref.size} reference frequencies, "
                            f"{got.size} elastic modes computed")
        rel = np.abs(got / ref - 1)
        rep.reference_max_rel = float(rel.max())
        if rel.max() > rtol:
            i = int(np.argmax(rel))
            raise spec.fail("modes.reference_hz", f"elastic mode {i + 1}: {got[i]:.6f} Hz "
                            f"computed, {ref[i]:.6f} Hz given (relative difference "
                            f"{rel[i]:.2e} > reference_rtol {rtol:g})")
    phi_g = st.T @ md.phi
    phi_b = st.basic(phi_g)
    n = md.phi.shape[1]
    Mh = md.phi.T @ st.M @ md.phi
    Kh = md.phi.T @ st.K @ md.phi
    w = 2 * np.pi * md.freq_hz
    scale = max(1.0, w.max() ** 2)
    rep.orthogonality = float(max(np.abs(Mh - np.eye(n)).max(),
                                  np.abs(Kh - np.diag(w**2)).max() / scale))
    if rep.orthogonality > ORTHOGONALITY_TOL:
        raise ModelError(f"modes: not orthonormal ({rep.orthogonality:.2e} > "
                         f"{ORTHOGONALITY_TOL})")
    zeta = spec.number("modes.damping_ratio", 0.0, minimum=0.0)
    rep.seconds["modes"] = time.perf_counter() - t

    # aero
    t = time.perf_counter()
    if not files["aero"]:
        raise spec.fail("aero.bdf", "missing required key: the bdf file(s) with CAERO1")
    boxes = boxes_from_bulk(bulks["aero"], coords, spec.get("aero.caero"))
    machs = spec.numbers("aero.mach", increasing=True, minimum=0.0)
    if any(m >= 1.0 for m in machs):
        raise spec.fail("aero.mach", "the doublet lattice is subsonic: Mach < 1")
    k = np.array(spec.numbers("aero.k", increasing=True, minimum=0.0))
    if k.size < 2:
        raise spec.fail("aero.k", "expected at least 2 reduced frequencies")
    mir = spec.get("aero.mirror")
    factor = 1.0
    if mir:
        off = int((mir or {}).get("id_offset", 10_000_000)) if isinstance(mir, dict) \
            else 10_000_000
        factor = 2.0  # a half model of a symmetric aircraft: generalized matrices doubled
    rep.n_boxes = boxes.n
    all_b = Bulk()
    for key in ("aero", "splines"):
        all_b.merge(bulks[key])
    items = _spline_items(spec, all_b, boxes)
    zf, zj, sl, attach = _splines(items, boxes, grids)
    Zf, Zj, Sl = zf @ phi_b, zj @ phi_b, sl @ phi_b
    cnames, czf, czj, csl = _controls(spec, bulks["aero"], coords, boxes)
    rep.seconds["splines"] = time.perf_counter() - t

    # outputs
    stations = _monitors(spec, bulks["monitors"] if files["monitors"] else Bulk(), coords,
                         grids, boxes, attach) if spec.get("monitors") else []
    comps = spec.get("monitors.components", list(DEFAULT_COMPONENTS))
    onames, units, D2, arms = station_rows(stations, comps, grids.xyz, grids.Rcd, st.Mgg,
                                           phi_g, boxes.offset_l, boxes.N)
    D2 = list(D2)
    arms = list(arms)
    for i, a in enumerate(spec.get("accelerations") or []):
        p = f"accelerations[{i}]"
        g = int(grids.index([a.get("grid")], what=p)[0])
        comp = a.get("component", "z")
        if comp not in ("x", "y", "z"):
            raise spec.fail(f"{p}.component", f"expected x, y or z, got {comp!r}")
        onames.append(a.get("name") or f"acc_{grids.ids[g]}_{comp}")
        units.append("m/s^2")
        D2.append(phi_b[6 * g + "xyz".index(comp)])
        arms.append(np.zeros(boxes.n))
    if not onames:
        raise spec.fail("monitors", "no outputs: give monitor stations or accelerations")
    if len(set(onames)) != len(onames):
        raise spec.fail("accelerations", "output names repeat")
    D2 = np.array(D2)
    arms = np.array(arms)
    ny = len(onames)
    rep.n_outputs = ny

    aero_sets = []
    for mach in machs:
        t = time.perf_counter()
        say(f"doublet lattice: {boxes.n} boxes, Mach {mach}, {k.size} k values ...")
        if mir:
            Q = folded_aic(boxes, mach, k, L, off)
        else:
            Q = aic(boxes, mach, k, L)
        F = boxes.A[None, :, None] * Q
        Q_hj = factor * np.einsum("ih,kij->khj", Zf, F)
        Q_yj = -np.einsum("yi,kij->kyj", arms, F)
        Q_hh = np.empty((k.size, n, n), complex)
        Q_yh = np.empty((k.size, ny, n), complex)
        nc = len(cnames)
        Q_hc = np.empty((k.size, n, nc), complex)
        Q_yc = np.empty((k.size, ny, nc), complex)
        for i, ki in enumerate(k):
            Wh = Sl + 1j * (ki / L) * Zj
            Wc = csl + 1j * (ki / L) * czj
            Q_hh[i], Q_yh[i] = Q_hj[i] @ Wh, Q_yj[i] @ Wh
            Q_hc[i], Q_yc[i] = Q_hj[i] @ Wc, Q_yj[i] @ Wc
        nz = boxes.N[:, 2]
        aero_sets.append(AeroSet(
            label=f"M{mach:.2f}", mach=mach, k=k, Q_hh=Q_hh, Q_hj=Q_hj,
            x_j=boxes.offset_j[:, 0], n_z=np.where(np.abs(nz) < 1e-12, 0.0, nz),
            zone=np.searchsorted(np.unique(boxes.caero), boxes.caero),
            Q_hc=Q_hc if nc else None, Q_yh=Q_yh, Q_yc=Q_yc if nc else None, Q_yj=Q_yj))
        rep.seconds[f"dlm M{mach:.2f}"] = time.perf_counter() - t
    controls = None
    if cnames:
        # no control-surface inertia: the surfaces' masses are lumped on the grids
        controls = Controls(names=cnames, M_hc=np.zeros((n, len(cnames))))
    w = 2 * np.pi * md.freq_hz
    zeta_v = np.where(md.freq_hz > 0, zeta, 0.0)
    zero = np.zeros((ny, n))
    desc = (f"Built by gustloads build-fe from {spec.file}: {grids.n} grids, mass "
            f"{md.mass:.3f} kg, CG ({md.cg[0]:.4f}, {md.cg[1]:.4f}, {md.cg[2]:.4f}) m; "
            f"{n} mass-normalised modes ({md.n_rigid} rigid); {boxes.n} doublet-lattice "
            f"boxes (panelaero); k = omega L / V with L = {L} m; loads by force summation "
            f"at {len(stations)} monitor stations.")
    spec_desc = spec.get("description")
    model = Model(
        name=str(name), reference_length=L,
        structure=Structure(M_hh=factor * np.eye(n), B_hh=factor * np.diag(2 * zeta_v * w),
                            K_hh=factor * np.diag(w**2), mode_names=md.names),
        aero=tuple(aero_sets),
        outputs=Outputs(names=tuple(onames), units=tuple(units), D0=zero, D1=zero, D2=D2,
                        D2c=np.zeros((ny, len(cnames))) if cnames else None),
        controls=controls, gust_reference_x=x0,
        description=(str(spec_desc).strip() + " " if spec_desc else "") + desc)
    rep.seconds["total"] = time.perf_counter() - t0
    return model, rep


def build_fe_file(spec_path, out, *, overwrite: bool = False, log=None) -> tuple:
    """Build the model of a spec and write it as a model file.

    Nothing is overwritten unless ``overwrite``; the file is written
    atomically (:func:`gustloads.model.hdf5.write_model`), so a failed build
    leaves an existing file untouched.

    Returns
    -------
    (Model, BuildReport, fingerprint)

    Raises
    ------
    GustloadsError
        ``OUT: exists`` without ``overwrite``, ``OUT`` is the spec or a file it names
        (:func:`gustloads.atomic.check_output`), and every refusal of :func:`build_fe`.
    """
    from pathlib import Path

    from gustloads.atomic import check_output, named_files
    from gustloads.model.hdf5 import model_fingerprint, write_model

    out = Path(out)
    spec = load_spec(spec_path)  # the files it names are inputs, never the output
    inputs = [("spec", spec_path)] + [("file named by the spec", p)
                                      for p in named_files(spec.data, spec.folder)]
    check_output(out, inputs, overwrite=overwrite, what="model")
    model, rep = build_fe(spec_path, log=log)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_model(model, out)
    return model, rep, model_fingerprint(model)


__all__ = ["build_fe", "build_fe_file", "BuildReport", "COMPONENTS", "mirror", "join"]
