"""Aerodynamic boxes from CAERO1 cards and their doublet-lattice AIC (panelaero).

Box geometry (per CAERO1): the leading edge from P1 to P4, chords X12 and
X43 along the x axis of the card's CP system, divided by NSPAN/NCHORD equal
parts or by the AEFACT lists LSPAN/LCHORD (fractions 0 ... 1). Boxes are
numbered from EID chordwise first, then spanwise (Nastran's numbering), and
per box: the doublet line at 25 % of the box chord (its mid point is the
force point ``offset_l``), the box centre ``offset_k`` and the control point
at 75 % (``offset_j``). The normal is chord x span (P1 -> P4), so cards must
run left to right for an upward normal, as panelaero expects.

``DLM.calc_Qjjs(..., xz_symmetry=True)`` of panelaero 2025.8 has a wrong
oscillatory part (docs/gta.md); a half-span lattice is mirrored explicitly
here (:func:`mirror`) and its AIC folded for symmetric motion.
"""

from __future__ import annotations

import copy
import logging
from dataclasses import dataclass

import numpy as np

from gustloads.errors import ModelError
from gustloads.fe.bdf import Bulk

_GRID_KEYS = ("l", "A", "N", "offset_l", "offset_k", "offset_j", "offset_P1", "offset_P3")


@dataclass(frozen=True)
class Boxes:
    """Aerodynamic boxes.

    Attributes
    ----------
    ids : ndarray of int, shape (nj,)
        Box ids (Nastran numbering from the CAERO1 EID).
    caero : ndarray of int, shape (nj,)
        The CAERO1 id of each box.
    corners : ndarray, shape (nj, 4, 3)
        Leading-edge inboard, leading-edge outboard, trailing-edge outboard,
        trailing-edge inboard corner (basic, m) — "inboard" meaning the P1 side.
    l : ndarray, shape (nj,)
        Mean box chord, m.
    A : ndarray, shape (nj,)
        Box area, m^2.
    N : ndarray, shape (nj, 3)
        Unit normal (chord x span).
    offset_l, offset_k, offset_j, offset_P1, offset_P3 : ndarray, shape (nj, 3)
        Force point (25 %), centre (50 %), control point (75 %), doublet-line ends.
    """

    ids: np.ndarray
    caero: np.ndarray
    corners: np.ndarray
    l: np.ndarray
    A: np.ndarray
    N: np.ndarray
    offset_l: np.ndarray
    offset_k: np.ndarray
    offset_j: np.ndarray
    offset_P1: np.ndarray
    offset_P3: np.ndarray

    @property
    def n(self) -> int:
        return int(self.ids.size)

    def aerogrid(self) -> dict:
        """The panelaero ``aerogrid`` dictionary (fresh copies)."""
        g = {k: np.array(getattr(self, k), float, copy=True) for k in _GRID_KEYS}
        g["n"] = self.n
        return g

    def index(self, ids, what: str = "box") -> np.ndarray:
        ids = np.asarray(ids, np.int64)
        order = np.argsort(self.ids)
        pos = np.searchsorted(self.ids[order], ids)
        pos = np.clip(pos, 0, self.n - 1)
        bad = self.ids[order][pos] != ids
        if np.any(bad):
            raise ModelError(f"{what}: box id(s) {ids[bad][:5].tolist()} are not defined")
        return order[pos]


def _divisions(card, n_field: int, l_field: int, aefact: dict, what: str) -> np.ndarray:
    n = card.int(n_field, 0)
    lid = card.int(l_field, 0)
    if n > 0:
        return np.linspace(0.0, 1.0, n + 1)
    if lid <= 0:
        raise card.fail(f"neither N{what} nor L{what} is given")
    if lid not in aefact:
        raise card.fail(f"L{what} = {lid}: no AEFACT {lid}")
    a = aefact[lid]
    vals = np.array([a.real(i) for i in range(1, len(a.fields)) if a.raw(i) != ""])
    if vals.size < 2 or np.any(np.diff(vals) <= 0) or abs(vals[0]) > 1e-9 \
            or abs(vals[-1] - 1) > 1e-9:
        raise a.fail("expected increasing fractions from 0.0 to 1.0")
    return vals


def boxes_from_bulk(bulk: Bulk, coords: dict, caero_ids=None) -> Boxes:
    """Boxes of the CAERO1 cards (all, or those listed), in increasing CAERO1 id.

    Raises
    ------
    ModelError
        Unknown CP, AEFACT or PAERO1 trouble, degenerate boxes (FILE:LINE).
    """
    cards = bulk.by_id("CAERO1")
    aefact = bulk.by_id("AEFACT")
    paero = bulk.by_id("PAERO1")
    for p in paero.values():
        if any(v != "" for v in p.fields[1:]):
            raise p.fail("interference bodies (B1 ...) are not supported (no body elements "
                         "in the doublet lattice used)")
    ids = sorted(cards) if caero_ids is None else list(caero_ids)
    rows = {k: [] for k in ("ids", "caero", "corners")}
    for cid in ids:
        if cid not in cards:
            raise ModelError(f"CAERO1 {cid} is not defined")
        c = cards[cid]
        cp = c.int(2, 0)
        if cp not in coords:
            raise c.fail(f"CP = {cp}: coordinate system not defined")
        igid = c.int(7, what="IGID")
        del igid  # interference groups are irrelevant without bodies
        co = coords[cp]
        p1 = co.to_basic([c.real(i, 0.0) for i in (8, 9, 10)])
        x12 = c.real(11, what="X12")
        p4 = co.to_basic([c.real(i, 0.0) for i in (12, 13, 14)])
        x43 = c.real(15, 0.0)
        ex = co.R[:, 0]
        if x12 <= 0 or x43 < 0:
            raise c.fail("chords X12 > 0 and X43 >= 0 expected")
        fs = _divisions(c, 3, 5, aefact, "SPAN")
        fc = _divisions(c, 4, 6, aefact, "CHORD")
        eid = cid
        def pt(s, t, p1=p1, p4=p4, x12=x12, x43=x43, ex=ex):
            # leading edge linear from P1 to P4, chord linear from X12 to X43 along x
            return p1 + s * (p4 - p1) + t * (x12 + s * (x43 - x12)) * ex

        for i in range(fs.size - 1):
            for j in range(fc.size - 1):
                rows["corners"].append([pt(fs[i], fc[j]), pt(fs[i + 1], fc[j]),
                                        pt(fs[i + 1], fc[j + 1]), pt(fs[i], fc[j + 1])])
                rows["ids"].append(eid + i * (fc.size - 1) + j)
                rows["caero"].append(cid)
    if not rows["ids"]:
        raise ModelError("no CAERO1 boxes")
    return _boxes(np.array(rows["ids"], np.int64), np.array(rows["caero"], np.int64),
                  np.array(rows["corners"], float))


def _boxes(ids, caero, C) -> Boxes:
    a, b, c, d = C[:, 0], C[:, 1], C[:, 2], C[:, 3]
    cr = np.cross(c - a, b - d)  # chord x span, twice the area
    area2 = np.linalg.norm(cr, axis=1)
    if np.any(area2 <= 0):
        k = int(np.argmin(area2))
        raise ModelError(f"box {ids[k]} (CAERO1 {caero[k]}) has no area")
    p1 = a + 0.25 * (d - a)
    p3 = b + 0.25 * (c - b)
    mid = lambda f: 0.5 * ((a + f * (d - a)) + (b + f * (c - b)))  # noqa: E731
    chord = 0.5 * (np.linalg.norm(d - a, axis=1) + np.linalg.norm(c - b, axis=1))
    return Boxes(ids=ids, caero=caero, corners=C, l=chord, A=0.5 * area2,
                 N=cr / area2[:, None], offset_l=0.5 * (p1 + p3), offset_k=mid(0.5),
                 offset_j=mid(0.75), offset_P1=p1, offset_P3=p3)


def mirror(boxes: Boxes, id_offset: int) -> Boxes:
    """The mirror image y -> -y, defined left to right (so the normals keep their z sign).

    Box ids of the image are the originals plus ``id_offset``.
    """
    C = boxes.corners.copy()
    C[..., 1] *= -1
    # swap the span ends so the image runs left to right again: (a, b, c, d) -> (b, a, d, c)
    C = C[:, [1, 0, 3, 2]]
    return _boxes(boxes.ids + id_offset, boxes.caero + id_offset, C)


def join(*parts: Boxes) -> Boxes:
    fields = ("ids", "caero", "corners", "l", "A", "N", "offset_l", "offset_k", "offset_j",
              "offset_P1", "offset_P3")
    out = Boxes(**{f: np.concatenate([getattr(p, f) for p in parts]) for f in fields})
    if np.unique(out.ids).size != out.n:
        raise ModelError("box ids repeat in the lattice (mirror id offset too small?)")
    return out


def aic(boxes: Boxes, mach: float, k_red, reference_length: float) -> np.ndarray:
    """Pressure coefficients per unit upwash angle: panelaero DLM (VLM at k = 0).

    Parameters
    ----------
    k_red : array_like, shape (nk,)
        Reduced frequencies k = omega L / V (panelaero takes omega / V in 1/m).

    Returns
    -------
    ndarray, shape (nk, nj, nj), complex
        Delta c_p of box i (positive along its normal) per unit upwash angle of
        box j (relative flow through the box along its normal).
    """
    try:
        from panelaero import DLM
    except ImportError as exc:  # pragma: no cover - install problem
        raise ModelError("the doublet lattice needs panelaero (pip install "
                         "panelaero==2025.8)") from exc
    level = logging.getLogger().level
    try:
        Q = DLM.calc_Qjjs(copy.deepcopy(boxes.aerogrid()), [float(mach)],
                          np.asarray(k_red, float) / reference_length)[0]
    finally:
        logging.getLogger().setLevel(level)  # panelaero resets the root logger
    return np.asarray(Q)


def folded_aic(half: Boxes, mach: float, k_red, reference_length: float,
               id_offset: int) -> np.ndarray:
    """Symmetric-motion AIC of a half-span lattice, mirrored explicitly.

    Q_sym = Q_RR + Q_RL: the right boxes loaded by themselves and by their
    images, which carry the same upwash.
    """
    n = half.n
    Q = aic(join(half, mirror(half, id_offset)), mach, k_red, reference_length)
    return Q[:, :n, :n] + Q[:, :n, n:]
