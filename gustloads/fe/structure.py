"""Finite-element structure import: grids, coordinate systems, DOF sets, matrices.

The stiffness and mass matrices come as Nastran exports them:

* the HDF5 matrix export (``*.mtx.h5``, ``/NASTRAN/RESULT/MATRIX/GENERAL``
  with its ``IDENTITY``, ``COLUMN`` and ``DATA`` tables), read with h5py;
* OP4 (text or binary, :mod:`gustloads.op4`).

Either the g-set matrices (KGG, MGG, with GM for the multipoint constraints)
or already reduced a-set matrices (KAA, MAA, whose DOFs the spec then names).
The g-set order is Nastran's: grids by increasing id, six components each.
The m-set (dependent DOFs) follows from the RBE2 cards or from a USET table
(``uset.op2``), the s-set from SPC1 cards.

Axes: the bdf's basic system (for the aircraft models here: x aft, y right,
z up). Units are the file's; the model build expects SI (kg, m, s).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gustloads.errors import ModelError
from gustloads.fe.bdf import Bulk

# --------------------------------------------------------------------------- coordinates


@dataclass(frozen=True)
class Coord:
    """A rectangular coordinate system: ``x_basic = origin + R @ x_local``."""

    cid: int
    origin: np.ndarray  # (3,)
    R: np.ndarray  # (3, 3), columns: local axes in basic

    def to_basic(self, x) -> np.ndarray:
        return self.origin + self.R @ np.asarray(x, float)


BASIC = Coord(0, np.zeros(3), np.eye(3))


def coords_from_bulk(bulk: Bulk) -> dict:
    """CORD2R systems of a :class:`Bulk` resolved to basic (their RID chains followed).

    Returns
    -------
    dict
        cid -> :class:`Coord`, including 0 (basic).

    Raises
    ------
    ModelError
        Unknown RID, a reference loop, or degenerate defining points (FILE:LINE).
    """
    cards = bulk.by_id("CORD2R")
    out = {0: BASIC}

    def resolve(cid: int, chain: tuple) -> Coord:
        if cid in out:
            return out[cid]
        if cid not in cards:
            raise ModelError(f"coordinate system {cid} is not defined (CORD2R), needed by "
                             f"{chain[-1] if chain else 'a card'}")
        c = cards[cid]
        if cid in chain:
            raise c.fail(f"reference loop through coordinate system {cid}")
        rid = c.int(1, 0)
        ref = resolve(rid, chain + (cid,))
        a = ref.to_basic([c.real(i, 0.0) for i in (2, 3, 4)])
        b = ref.to_basic([c.real(i, 0.0) for i in (5, 6, 7)])
        cc = ref.to_basic([c.real(i, 0.0) for i in (8, 9, 10)])
        ez = b - a
        if np.linalg.norm(ez) == 0:
            raise c.fail("points A and B coincide")
        ez = ez / np.linalg.norm(ez)
        ey = np.cross(ez, cc - a)
        if np.linalg.norm(ey) < 1e-12 * max(1.0, np.linalg.norm(cc - a)):
            raise c.fail("point C lies on the z axis")
        ey = ey / np.linalg.norm(ey)
        ex = np.cross(ey, ez)
        co = Coord(cid, a, np.column_stack([ex, ey, ez]))
        out[cid] = co
        return co

    for cid in cards:
        resolve(cid, ())
    return out


# --------------------------------------------------------------------------- grids


@dataclass(frozen=True)
class Grids:
    """Structural grid points in g-set order (increasing id).

    Attributes
    ----------
    ids : ndarray of int, shape (ng,)
    xyz : ndarray, shape (ng, 3)
        Positions in the basic system, m.
    Rcd : ndarray, shape (ng, 3, 3)
        Rotation of each grid's displacement system (CD) to basic.
    """

    ids: np.ndarray
    xyz: np.ndarray
    Rcd: np.ndarray

    @property
    def n(self) -> int:
        return int(self.ids.size)

    def index(self, ids, what: str = "grid") -> np.ndarray:
        """Positions of grid ids in the table; unknown ids raise ModelError."""
        ids = np.asarray(ids, dtype=np.int64)
        pos = np.searchsorted(self.ids, ids)
        pos = np.clip(pos, 0, self.n - 1)
        bad = self.ids[pos] != ids
        if np.any(bad):
            missing = ids[bad][:5].tolist()
            raise ModelError(f"{what}: grid id(s) {missing} are not defined")
        return pos


def grids_from_bulk(bulk: Bulk, coords: dict) -> Grids:
    """The GRID cards of a :class:`Bulk`, positions resolved to basic."""
    cards = bulk.by_id("GRID")
    if not cards:
        raise ModelError(f"no GRID cards in {', '.join(bulk.files) or 'the bdf files'}")
    ids = np.array(sorted(cards), dtype=np.int64)
    xyz = np.empty((ids.size, 3))
    R = np.empty((ids.size, 3, 3))
    for i, gid in enumerate(ids):
        c = cards[int(gid)]
        cp, cd = c.int(1, 0), c.int(5, 0)
        for cid in (cp, cd):
            if cid not in coords:
                raise c.fail(f"coordinate system {cid} is not defined (CORD2R)")
        if c.raw(6):
            # PS (permanent single-point constraints) would change the f-set silently
            raise c.fail("field 8 (PS) is not supported; give the constraints as SPC1")
        xyz[i] = coords[cp].to_basic([c.real(j, 0.0) for j in (2, 3, 4)])
        R[i] = coords[cd].R
    return Grids(ids=ids, xyz=xyz, Rcd=R)


# --------------------------------------------------------------------------- matrices


def read_mtx_h5(path, names=None) -> dict:
    """Matrices of a Nastran HDF5 matrix export (``*.mtx.h5``) as dense arrays.

    Parameters
    ----------
    path : str or os.PathLike
    names : iterable of str, optional
        The matrices wanted (default: all).

    Returns
    -------
    dict
        name -> ndarray (float64), shape (ROW, COLUMN) of the IDENTITY table.

    Raises
    ------
    ModelError
        Missing file, a layout other than ``/NASTRAN/RESULT/MATRIX/GENERAL``,
        or a wanted matrix not in the file (the message lists what is).
    """
    import h5py  # the numerical core stays free of h5py

    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: no such matrix file")
    base = "NASTRAN/RESULT/MATRIX/GENERAL"
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise ModelError(f"{path}: not an HDF5 file ({exc})") from exc
    with f:
        if base not in f or any(k not in f[base] for k in ("IDENTITY", "COLUMN", "DATA")):
            raise ModelError(f"{path}: expected the Nastran HDF5 matrix export "
                             f"/{base}/IDENTITY, COLUMN, DATA")
        ident = f[base]["IDENTITY"][()]
        col = f[base]["COLUMN"][()]["POSITION"]
        data = f[base]["DATA"][()]
    available = [r["NAME"].decode().strip() for r in ident]
    wanted = available if names is None else list(names)
    out = {}
    for name in wanted:
        if name not in available:
            raise ModelError(f"{path}: no matrix '{name}' (the file has "
                             f"{', '.join(available)})")
        r = ident[available.index(name)]
        nr, nc, cp = int(r["ROW"]), int(r["COLUMN"]), int(r["COLUMN_POS"])
        pos = col[cp:cp + nc + 1]
        if pos.size != nc + 1 or np.any(np.diff(pos) < 0) or pos[-1] > data.size:
            raise ModelError(f"{path}: matrix '{name}': column table inconsistent with "
                             f"{nc} columns")
        counts = np.diff(pos)
        cols = np.repeat(np.arange(nc), counts)
        d = data[pos[0]:pos[-1]]
        a = np.zeros((nr, nc))
        a[d["ROW"], cols] = d["VALUE"]
        out[name] = a
    return out


def read_matrices(path, names) -> dict:
    """Matrices by name from ``*.mtx.h5`` or an OP4 file (by suffix)."""
    path = Path(path)
    if path.suffix.lower() == ".op4":
        from gustloads.op4 import read_op4

        mats = read_op4(path)
        out = {}
        for n in names:
            if n not in mats:
                raise ModelError(f"{path}: no matrix '{n}' (the file has "
                                 f"{', '.join(mats)})")
            a = np.asarray(mats[n])
            if np.iscomplexobj(a):
                raise ModelError(f"{path}: matrix '{n}' is complex; expected real")
            out[n] = a.astype(float)
        return out
    return read_mtx_h5(path, names)


def read_uset_op2(path) -> np.ndarray:
    """The USET table of a Nastran OP2 file (one 32-bit word of set flags per g-set DOF).

    Only the layout Nastran writes for ``OUTPUT2 USET`` (a table named USET
    whose data record holds one integer per DOF) is read.

    Returns
    -------
    ndarray of int64, shape (n_g,)

    Raises
    ------
    ModelError
        When the file is not such a table.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: no such OP2 file")
    raw = path.read_bytes()
    records = []
    pos = 0
    while pos + 4 <= len(raw):
        n = int.from_bytes(raw[pos:pos + 4], "little", signed=True)
        if n < 0 or pos + 8 + n > len(raw):
            break
        end = int.from_bytes(raw[pos + 4 + n:pos + 8 + n], "little", signed=True)
        if end != n:
            raise ModelError(f"{path}: Fortran record at byte {pos} is not closed "
                             f"(expected a little-endian OP2 file)")
        records.append(raw[pos + 4:pos + 4 + n])
        pos += 8 + n
    names = [r[:8].decode("latin-1").strip() for r in records if len(r) == 8]
    if "USET" not in names:
        raise ModelError(f"{path}: no USET table (records named {names})")
    # the header record (7 words: table code, 0, n_g, ...) then a record of n_g words
    n_g = None
    for r in records:
        if len(r) == 28:
            w = np.frombuffer(r, "<i4")
            n_g = int(w[2])
            break
    big = [r for r in records if n_g and len(r) == 4 * n_g]
    if n_g is None or not big:
        raise ModelError(f"{path}: USET data record with one word per DOF not found")
    return np.frombuffer(big[0], "<i4").astype(np.int64)


USET_M = 1
"""USET bit of the m-set (dependent DOFs of multipoint constraints)."""
USET_A = 2
"""USET bit the free-free export carries on every independent DOF."""


# --------------------------------------------------------------------------- dof sets


@dataclass(frozen=True)
class DofSets:
    """g-set partition: dependent (m), constrained (s) and free (f = a) DOFs.

    Attributes
    ----------
    m, s, f : ndarray of int
        g-set indices (6 * grid position + component - 1), increasing.
    n : ndarray of int
        The independent DOFs (g minus m), increasing: the columns of GM.
    """

    m: np.ndarray
    s: np.ndarray
    n: np.ndarray
    f: np.ndarray


def _components(text: str, card) -> list[int]:
    if not text or any(ch not in "123456" for ch in text):
        raise card.fail(f"components '{text}': expected digits 1-6")
    return sorted({int(ch) for ch in text})


def dof_sets(bulk: Bulk, grids: Grids, uset=None) -> DofSets:
    """DOF sets from the RBE2 and SPC1 cards, checked against USET when given.

    Without RBE2 cards the m-set is USET's (the bdf then needs only the grids).

    Raises
    ------
    ModelError
        A DOF dependent twice, an unknown grid, or a USET that disagrees.
    """
    ng = 6 * grids.n
    dep = np.zeros(ng, bool)
    for c in bulk.get("RBE2"):
        gn = c.int(1, what="GN")
        cm = _components(c.raw(2), c)
        gms = [int(v) for v in c.fields[3:] if v != "" and _is_int(v)]
        if not gms:
            raise c.fail("no dependent grids")
        idx = grids.index(gms, what=c.where)
        grids.index([gn], what=c.where)
        for i in idx:
            for comp in cm:
                k = 6 * i + comp - 1
                if dep[k]:
                    raise c.fail(f"grid {grids.ids[i]} component {comp} is dependent twice")
                dep[k] = True
    spc = np.zeros(ng, bool)
    for c in bulk.get("SPC1"):
        comps = _components(c.raw(1), c)
        for i in grids.index(c.id_list(2), what=c.where):
            for comp in comps:
                spc[6 * i + comp - 1] = True
    if np.any(spc & dep):
        raise ModelError("a DOF is both constrained (SPC1) and dependent (RBE2)")
    if uset is not None:
        uset = np.asarray(uset)
        if uset.size != ng:
            raise ModelError(f"USET has {uset.size} DOFs, the grids {ng}")
        other = uset & ~(USET_M | USET_A)
        if np.any(other):
            raise ModelError("USET carries set flags other than m (1) and a (2), which "
                             "are not decoded here; give the constraints as SPC1 cards")
        um = (uset & USET_M) != 0
        if not bulk.get("RBE2"):
            dep = um  # no constraint cards: the USET table is the DOF map
        if np.any(um != dep):
            k = int(np.flatnonzero(um != dep)[0])
            raise ModelError(f"USET and the RBE2 cards disagree on grid "
                             f"{grids.ids[k // 6]} component {k % 6 + 1}")
    g = np.arange(ng)
    return DofSets(m=g[dep], s=g[spc], n=g[~dep], f=g[~dep & ~spc])


def _is_int(s: str) -> bool:
    try:
        int(s)
    except ValueError:
        return False
    return True


# --------------------------------------------------------------------------- reduction


@dataclass(frozen=True)
class FeStructure:
    """The structure reduced to the f-set, with the map back to the g-set.

    Attributes
    ----------
    grids : Grids
    K, M : ndarray, shape (nf, nf)
        Stiffness (N/m, N m/rad ...) and mass (kg, kg m^2) on the f-set.
    T : ndarray, shape (6 ng, nf)
        g-set displacements per f-set displacement (rows in g order, each
        grid's six components in its CD system).
    Mgg : ndarray, shape (6 ng, 6 ng)
        The g-set mass matrix (for force summation).
    fixed : ndarray of int
        g-set DOFs held at zero (SPC1), so rigid motions that move them are not free.
    """

    grids: Grids
    K: np.ndarray
    M: np.ndarray
    T: np.ndarray
    Mgg: np.ndarray
    fixed: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    def basic(self, phi_g: np.ndarray) -> np.ndarray:
        """g-set vectors (6 ng, ...) with each grid's components rotated to basic."""
        ng = self.grids.n
        v = phi_g.reshape(ng, 2, 3, -1)
        out = np.einsum("gab,gkbm->gkam", self.grids.Rcd, v)
        return out.reshape(phi_g.shape)


def reduce_structure(grids: Grids, sets: DofSets, Kgg, Mgg, GM=None) -> FeStructure:
    """Apply the multipoint constraints (u_m = GM u_n) and the SPCs.

    Raises
    ------
    ModelError
        Matrix sizes inconsistent with the grids or the m-/n-sets.
    """
    ng = 6 * grids.n
    Kgg, Mgg = np.asarray(Kgg, float), np.asarray(Mgg, float)
    for name, a in (("KGG", Kgg), ("MGG", Mgg)):
        if a.shape != (ng, ng):
            raise ModelError(f"{name} is {a.shape[0]} x {a.shape[1]}; the {grids.n} grids "
                             f"give {ng} g-set DOFs")
    T = np.zeros((ng, sets.n.size))
    T[sets.n, np.arange(sets.n.size)] = 1.0
    if sets.m.size:
        if GM is None:
            raise ModelError(f"{sets.m.size} dependent DOFs (RBE2) but no GM matrix")
        GM = np.asarray(GM, float)
        if GM.shape != (sets.m.size, sets.n.size):
            raise ModelError(f"GM is {GM.shape[0]} x {GM.shape[1]}; expected "
                             f"{sets.m.size} x {sets.n.size} (m-set x n-set)")
        T[sets.m] = GM
    keep = np.isin(sets.n, sets.f)
    T = T[:, keep]
    K = T.T @ Kgg @ T
    M = T.T @ Mgg @ T
    return FeStructure(grids=grids, K=0.5 * (K + K.T), M=0.5 * (M + M.T), T=T, Mgg=Mgg,
                       fixed=sets.s)


def rigid_body_g(grids: Grids, ref) -> np.ndarray:
    """The six rigid-body motions in the g-set, about the point ``ref``.

    Returns
    -------
    ndarray, shape (6 ng, 6)
        Columns: unit translations x, y, z (m), unit rotations about x, y, z
        (rad) at ``ref``; each grid's components in its CD system.
    """
    ng = grids.n
    out = np.zeros((ng, 6, 6))
    r = grids.xyz - np.asarray(ref, float)
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        out[:, 0:3, k] = e
        out[:, 0:3, 3 + k] = np.cross(e, r)
        out[:, 3:6, 3 + k] = e
    # to each grid's displacement system: u_cd = R^T u_basic
    loc = np.einsum("gba,gbm->gam", grids.Rcd, out[:, 0:3])
    rot = np.einsum("gba,gbm->gam", grids.Rcd, out[:, 3:6])
    return np.concatenate([loc, rot], axis=1).reshape(6 * ng, 6)


def mass_properties(st: FeStructure) -> tuple[float, np.ndarray, np.ndarray]:
    """Total mass (kg), centre of gravity (m) and inertia tensor about it (kg m^2)."""
    R0 = rigid_body_g(st.grids, np.zeros(3))
    M6 = R0.T @ st.Mgg @ R0
    m = M6[0, 0]
    if m <= 0:
        raise ModelError("the mass matrix has no positive total mass")
    # M6[0:3, 3:6] = m [r_cg]x^T ...: r_cg from the first-moment block
    S = M6[0:3, 3:6] / m
    cg = np.array([S[1, 2], S[2, 0], S[0, 1]])
    Rc = rigid_body_g(st.grids, cg)
    Mc = Rc.T @ st.Mgg @ Rc
    return float(m), cg, Mc[3:6, 3:6]
