"""Exchange with Nastran (OP4 matrices plus a YAML side file) and CSV export of results.

:func:`import_nastran` builds a :class:`~gustloads.model.Model` from OUTPUT4
files (``MHH``, ``BHH``, ``KHH``, ``QHH``, ``QHJ`` or a gust column ``QHG``,
optional control and output matrices) and a side file that holds what OP4
cannot: the (Mach, k) list, the reference length, the box table, names and
units. :func:`export_op4` writes a model the same way, so a model survives
export and import bit for bit. :func:`export_csv` writes a results file as
CSV tables. The layout, the sign conventions and the Nastran DMAP recipe are
in ``docs/interop.md``.

Aerodynamic matrices come one block per (Mach, k) pair, in the order of the
side file's list, either as separate matrices of the same name (what
Nastran's OUTPUT4 writes for QHH and QHJ) or as one matrix with the blocks
side by side (columns) or stacked (rows).
"""

from __future__ import annotations

import csv
import difflib
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml

from gustloads.atomic import check_output, replacing
from gustloads.errors import ModelError, ResultsError
from gustloads.model import MACH_TOLERANCE, AeroSet, Controls, Model, Outputs, Structure
from gustloads.op4 import Op4Matrix, read_op4_list, write_op4

SIDE_FORMAT = "gustloads-nastran-side/1"
"""Value of the optional ``format`` key of a side file."""

ROLES = ("MHH", "BHH", "KHH", "QHH", "QHJ", "QHG", "QHC", "MHC",
         "D0", "D1", "D2", "D2C", "QYH", "QYC", "QYJ", "QYG", "QHGY", "QYGY")
"""Matrix roles; the side file's ``matrices`` maps a role to the OP4 name (default: the role)."""

DEFAULT_SIGNS = {"QHH": -1, "QHC": -1, "QHJ": 1, "QHG": -1,
                 "QYH": 1, "QYC": 1, "QYJ": -1, "QYG": 1, "QHGY": -1, "QYGY": 1}
"""gustloads array = sign x OP4 matrix. The OP4 side follows Nastran: generalized aerodynamic
force on the structure (or output) per unit q, per unit displacement (QHH, QHC, QYH, QYC) or
per unit downwash angle (QHJ, QYJ) or gust angle w_G/V (QHG, QYG; QHGY, QYGY for the lateral
gust v_G/V, format 1.1)."""

_SIDE_KEYS = ("format", "name", "description", "reference_length", "refc",
              "gust_reference_x", "mach", "k", "pairs", "labels", "boxes", "gust_x0",
              "matrices", "signs", "transpose", "mode_names", "outputs", "controls",
              "symmetry")

_BOX_COLUMNS = {"x": "x", "x_m": "x", "n_z": "n_z", "nz": "n_z", "zone": "zone",
                "n_y": "n_y", "ny": "n_y"}


# --------------------------------------------------------------------------- side file


class _Side:
    """A parsed side file; every error names the file."""

    def __init__(self, path):
        self.path = Path(path)
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise ModelError(f"{path}: no such side file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ModelError(f"{path}: cannot read the side file ({exc})") from exc
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f"{path}:{mark.line + 1}" if mark is not None else f"{path}"
            raise ModelError(f"{where}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
        if not isinstance(data, dict):
            raise ModelError(f"{path}: expected a YAML mapping of keys (mach, k, "
                             f"reference_length, ...), got {type(data).__name__}")
        for key in data:
            if key not in _SIDE_KEYS:
                match = difflib.get_close_matches(str(key), _SIDE_KEYS, n=1)
                hint = f" (did you mean '{match[0]}'?)" if match else ""
                raise ModelError(f"{path}: unknown key '{key}'{hint}; allowed: "
                                 + ", ".join(_SIDE_KEYS))
        self.data = data
        fmt = data.get("format")
        if fmt is not None and fmt != SIDE_FORMAT:
            raise ModelError(f"{path}: format: expected '{SIDE_FORMAT}', got {fmt!r}")

    def fail(self, message: str) -> ModelError:
        return ModelError(f"{self.path}: {message}")

    def number(self, value, key: str, *, positive=False, nonneg=False) -> float:
        v = value
        if isinstance(v, str):  # PyYAML reads 1e-3 (no dot) as a string
            try:
                v = float(v)
            except ValueError:
                raise self.fail(f"{key}: expected a number, got {value!r}") from None
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.fail(f"{key}: expected a finite number, got {value!r}")
        if positive and v <= 0:
            raise self.fail(f"{key}: expected a number > 0, got {value!r}")
        if nonneg and v < 0:
            raise self.fail(f"{key}: expected a number >= 0, got {value!r}")
        return float(v)

    def numbers(self, value, key: str, **checks) -> list[float]:
        if not isinstance(value, list) or not value:
            raise self.fail(f"{key}: expected a non-empty list of numbers, got {value!r}")
        return [self.number(v, f"{key}[{i}]", **checks) for i, v in enumerate(value)]

    def strings(self, key: str, n: int | None = None) -> tuple[str, ...] | None:
        value = self.data.get(key)
        if value is None:
            return None
        if not isinstance(value, list) or not all(isinstance(s, str) for s in value):
            raise self.fail(f"{key}: expected a list of strings")
        if n is not None and len(value) != n:
            raise self.fail(f"{key}: expected {n} names, got {len(value)}")
        return tuple(value)

    def string(self, key: str, default: str) -> str:
        value = self.data.get(key, default)
        if not isinstance(value, str):
            raise self.fail(f"{key}: expected a string, got {value!r}")
        return value

    def reference_length(self) -> float:
        d = self.data
        if "reference_length" in d and "refc" in d:
            raise self.fail("give either reference_length (L, m) or refc (Nastran REFC, m; "
                            "L = REFC/2), not both")
        if "reference_length" in d:
            return self.number(d["reference_length"], "reference_length", positive=True)
        if "refc" in d:
            return 0.5 * self.number(d["refc"], "refc", positive=True)
        raise self.fail("missing key 'reference_length': expected L in m, the length of the "
                        "reduced frequency k = omega L / V (Nastran: REFC/2), or 'refc'")

    def pairs(self) -> list[tuple[float, float]]:
        """Return the (Mach, k) list in the order of the OP4 blocks."""
        d = self.data
        if "pairs" in d:
            if "mach" in d or "k" in d:
                raise self.fail("give either 'pairs' or 'mach' with 'k', not both")
            p = d["pairs"]
            if not isinstance(p, list) or not p:
                raise self.fail("pairs: expected a non-empty list of [mach, k] pairs")
            out = []
            for i, item in enumerate(p):
                if not isinstance(item, list) or len(item) != 2:
                    raise self.fail(f"pairs[{i}]: expected [mach, k], got {item!r}")
                out.append((self.number(item[0], f"pairs[{i}] mach", nonneg=True),
                            self.number(item[1], f"pairs[{i}] k", nonneg=True)))
            return out
        if "mach" not in d:
            raise self.fail("missing key 'mach': expected the Mach number(s) of the aero "
                            "matrices, e.g. 'mach: [0.6, 0.8]' (or 'pairs' listing "
                            "[mach, k] in the order of the OP4 blocks)")
        if "k" not in d:
            raise self.fail("missing key 'k': expected the reduced frequencies k = omega L / V "
                            "of the aero matrices, e.g. 'k: [0.0, 0.1, 0.2]' (or 'pairs')")
        m = d["mach"]
        machs = (self.numbers(m, "mach", nonneg=True) if isinstance(m, list)
                 else [self.number(m, "mach", nonneg=True)])
        k = d["k"]
        if not isinstance(k, list) or not k:
            raise self.fail("k: expected a non-empty list of reduced frequencies")
        if all(isinstance(v, list) for v in k):
            if len(k) != len(machs):
                raise self.fail(f"k: {len(k)} lists for {len(machs)} Mach numbers; give one "
                                f"k list per Mach or a single list shared by all")
            ks = [self.numbers(v, f"k[{i}]", nonneg=True) for i, v in enumerate(k)]
        else:
            ks = [self.numbers(k, "k", nonneg=True)] * len(machs)
        # Mach-major: all k of the first Mach, then the next Mach
        return [(mach, kk) for mach, klist in zip(machs, ks) for kk in klist]

    def mapping(self, key: str, allowed, kind) -> dict:
        value = self.data.get(key) or {}
        if not isinstance(value, dict):
            raise self.fail(f"{key}: expected a mapping, got {value!r}")
        out = {}
        for role, v in value.items():
            r = str(role).upper()
            if r not in allowed:
                raise self.fail(f"{key}: unknown role '{role}'; known: " + ", ".join(allowed))
            out[r] = kind(v, f"{key}.{role}")
        return out


def _op4_name(side: _Side):
    def check(v, key):
        if not isinstance(v, str) or not v.strip():
            raise side.fail(f"{key}: expected an OP4 matrix name, got {v!r}")
        return v.strip().upper()
    return check


def _sign(side: _Side):
    def check(v, key):
        if isinstance(v, bool) or v not in (1, -1):
            raise side.fail(f"{key}: expected 1 or -1, got {v!r}")
        return int(v)
    return check


def _read_boxes(path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Return x (m), n_z, zone and n_y (None without the column) of each box from a CSV table."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise ModelError(f"{path}: no such box table (CSV with columns x, n_z, zone)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"{path}: cannot read the box table ({exc})") from exc
    rows = [(i + 1, r) for i, r in enumerate(rows) if any(c.strip() for c in r)]
    if not rows:
        raise ModelError(f"{path}: empty box table; expected a header 'x,n_z,zone' and one "
                         f"row per box")
    line, header = rows[0]
    cols = {}
    for j, h in enumerate(header):
        key = _BOX_COLUMNS.get(h.strip().lower())
        if key is None:
            raise ModelError(f"{path}:{line}: unknown column '{h.strip()}'; expected x (m), "
                             f"n_z, zone and optionally n_y")
        cols[key] = j
    if "x" not in cols:
        raise ModelError(f"{path}:{line}: missing column 'x' (streamwise box position, m)")
    x, nz, zone, ny = [], [], [], []
    for line, r in rows[1:]:
        if len(r) != len(header):
            raise ModelError(f"{path}:{line}: expected {len(header)} fields, got {len(r)}")
        try:
            x.append(float(r[cols["x"]]))
            nz.append(float(r[cols["n_z"]]) if "n_z" in cols else 1.0)
            ny.append(float(r[cols["n_y"]]) if "n_y" in cols else 0.0)
            z = float(r[cols["zone"]]) if "zone" in cols else 0.0
        except ValueError:
            raise ModelError(f"{path}:{line}: expected numbers, got {r}") from None
        if not (math.isfinite(x[-1]) and math.isfinite(nz[-1]) and math.isfinite(ny[-1])) \
                or z != int(z):
            raise ModelError(f"{path}:{line}: expected finite x, n_z, n_y and an integer zone, "
                             f"got {r}")
        zone.append(int(z))
    if not x:
        raise ModelError(f"{path}: the box table has a header but no box")
    return (np.array(x), np.array(nz), np.array(zone, dtype=np.int64),
            np.array(ny) if "n_y" in cols else None)


# --------------------------------------------------------------------------- import


class _Matrices:
    """The OP4 matrices of several files, by upper-case name, in file order."""

    def __init__(self, files: Sequence, side: _Side, names: dict, signs: dict,
                 transpose: frozenset = frozenset()):
        self.entries: dict[str, list[tuple[str, Op4Matrix]]] = {}
        flip = {names.get(r, r) for r in transpose}
        for f in files:
            for m in read_op4_list(f):
                if m.name.upper() in flip:  # e.g. a QJH (boxes down the rows) given as QHJ
                    m = Op4Matrix(name=m.name, data=m.data.T, form=m.form, ntype=m.ntype)
                self.entries.setdefault(m.name.upper(), []).append((os.fspath(f), m))
        self.files = ", ".join(os.fspath(f) for f in files)
        self.side = side
        self.names = names
        self.signs = signs

    def name(self, role: str) -> str:
        return self.names.get(role, role)

    def has(self, role: str) -> bool:
        return self.name(role) in self.entries

    def _where(self, role: str) -> str:
        return f"{self.name(role)} ({role})" if self.name(role) != role else role

    def single(self, role: str, shape: tuple, what: str, *, real: bool = True,
               required: bool = False):
        """Return the one matrix of ``role`` with ``shape`` (None entries: any size), or None."""
        e = self.entries.get(self.name(role))
        if not e:
            if required:
                raise self.side.fail(f"matrix {self._where(role)} not found in the OP4 files "
                                     f"({self.files}); expected {what}")
            return None
        if len(e) > 1:
            raise ModelError(f"{e[1][0]}: matrix {self._where(role)} occurs {len(e)} times; "
                             f"expected one ({what})")
        file, m = e[0]
        a = m.data
        if any(s is not None and s != d for s, d in zip(shape, a.shape)):
            want = " x ".join("*" if s is None else str(s) for s in shape)
            raise ModelError(f"{file}: {self._where(role)} is {a.shape[0]} x {a.shape[1]}; "
                             f"expected {want} ({what})")
        if real:
            if np.iscomplexobj(a) and np.any(a.imag != 0):
                raise ModelError(f"{file}: {self._where(role)} is complex; expected a real "
                                 f"matrix ({what})")
            return np.ascontiguousarray(a.real, dtype=np.float64)
        return a.astype(np.complex128)

    def rows(self, role: str) -> int | None:
        e = self.entries.get(self.name(role))
        return None if not e else e[0][1].data.shape[0]

    def blocks(self, role: str, rows: int, cols: int, npairs: int, what: str):
        """Per-pair blocks, shape (npairs, rows, cols), complex128, sign applied; or None."""
        e = self.entries.get(self.name(role))
        if not e:
            return None
        who = self._where(role)
        if len(e) == 1:
            file, m = e[0]
            a = m.data.astype(np.complex128)
            if a.shape == (rows, cols * npairs):
                b = a.reshape(rows, npairs, cols).transpose(1, 0, 2)
            elif a.shape == (rows * npairs, cols):
                b = a.reshape(npairs, rows, cols)
            else:
                raise ModelError(
                    f"{file}: {who} is {a.shape[0]} x {a.shape[1]}; expected {rows} x "
                    f"{cols * npairs} (the {npairs} (Mach, k) pairs of {self.side.path}, one "
                    f"{rows} x {cols} block each, side by side), {rows * npairs} x {cols} "
                    f"(blocks stacked) or {npairs} separate {rows} x {cols} matrices; {what}")
        else:
            if len(e) != npairs:
                raise ModelError(f"{e[0][0]}: {who} occurs {len(e)} times; expected one "
                                 f"matrix per (Mach, k) pair of {self.side.path}, {npairs} in "
                                 f"all ({what})")
            for file, m in e:
                if m.data.shape != (rows, cols):
                    raise ModelError(f"{file}: a {who} block is {m.data.shape[0]} x "
                                     f"{m.data.shape[1]}; expected {rows} x {cols} ({what})")
            b = np.stack([m.data.astype(np.complex128) for _, m in e])
        b = np.ascontiguousarray(b)
        # np.negative flips signs exactly (complex * -1 would not, for signed zeros)
        return -b if self.signs.get(role, DEFAULT_SIGNS.get(role, 1)) < 0 else b


def _labels(side: _Side, machs: list[float]) -> list[str]:
    given = side.strings("labels", len(machs))
    if given is not None:
        return list(given)
    for fmt in ("M{:.2f}", "M{:.4f}", "M{!r}"):
        labels = [fmt.format(m) for m in machs]
        if len(set(labels)) == len(labels):
            return labels
    return [f"M{i}" for i in range(len(machs))]  # pragma: no cover - distinct reprs


def side_file_inputs(side_file) -> list[str]:
    """Return the files a side file brings in (its box table), besides itself.

    Inputs an import must never write over (:func:`gustloads.atomic.check_output`).
    """
    from gustloads.atomic import named_files

    side = _Side(side_file)
    return named_files(side.data, side.path.parent)


def import_nastran(op4_files, *, side_file) -> Model:
    """Build a model from Nastran OUTPUT4 matrices and a side file.

    Parameters
    ----------
    op4_files : sequence of str or os.PathLike
        Text or binary OP4 files holding the matrices (any split across
        files; a name repeated within or across files, in the order given,
        is a list of per-(Mach, k) blocks).
    side_file : str or os.PathLike
        YAML side file: (Mach, k) list (``mach`` + ``k``, or ``pairs``),
        ``reference_length`` (m) or ``refc``, ``boxes`` CSV (x in m, n_z,
        zone; with QHJ), ``gust_x0`` (m; with QHG), names and units,
        ``matrices`` (role to OP4 name), ``signs``, ``transpose`` (roles
        whose OP4 matrices are stored transposed); see ``docs/interop.md``.

    Returns
    -------
    Model
        Structure MHH, BHH, KHH (n, n); one aero set per Mach number with
        k ascending: Q_hh (nk, n, n) = -QHH, Q_hj (nk, n, nj) = QHJ or
        Q_hG (nk, n) = -QHG, and the optional control and output terms
        (signs: :data:`DEFAULT_SIGNS`, overridable by the side file). Without
        any output matrix the outputs are the modal coordinates (D0 = I).

    Raises
    ------
    ModelError
        Naming the side file, OP4 file or box table and what was expected: a
        missing key (mach, k, reference_length), a missing or misshaped
        matrix (e.g. QHH not divisible into n x n blocks per pair), a
        repeated (Mach, k) pair, and any check of the model data classes.
    """
    side = _Side(side_file)
    files = [op4_files] if isinstance(op4_files, str | os.PathLike) else list(op4_files)
    if not files:
        raise side.fail("no OP4 file given")
    L = side.reference_length()
    pairs = side.pairs()
    npairs = len(pairs)
    names = side.mapping("matrices", ROLES, _op4_name(side))
    signs = side.mapping("signs", tuple(DEFAULT_SIGNS), _sign(side))
    transpose = side.strings("transpose") or ()
    bad = [r for r in transpose if r.upper() not in ROLES]
    if bad:
        raise side.fail(f"transpose: unknown role '{bad[0]}'; known: " + ", ".join(ROLES))
    mats = _Matrices(files, side, names, signs, frozenset(r.upper() for r in transpose))

    M = mats.single("MHH", (None, None), "the generalized mass, n x n", required=True)
    n = M.shape[0]
    sq = (n, n)
    K = mats.single("KHH", sq, f"the generalized stiffness, {n} x {n}", required=True)
    B = mats.single("BHH", sq, f"the generalized damping, {n} x {n}")
    structure = Structure(M_hh=M, B_hh=np.zeros(sq) if B is None else B, K_hh=K,
                          mode_names=side.strings("mode_names", n) or ())

    # control surfaces
    cnames = side.strings("controls")
    M_hc = mats.single("MHC", (n, None if cnames is None else len(cnames)),
                       f"the inertial coupling of the surfaces, {n} x nc")
    if cnames is None and M_hc is not None:
        cnames = tuple(f"surface{i + 1}" for i in range(M_hc.shape[1]))
    if cnames is None and mats.has("QHC"):
        raise side.fail("QHC found but no 'controls' names; list the control surfaces")
    nc = len(cnames or ())
    controls = None
    if nc:
        controls = Controls(names=cnames, M_hc=np.zeros((n, nc)) if M_hc is None else M_hc)

    # outputs: their count comes from the side file or the first output matrix found
    outs = side.data.get("outputs")
    if outs is not None and (not isinstance(outs, list) or not all(
            isinstance(o, dict) and isinstance(o.get("name"), str) for o in outs)):
        raise side.fail("outputs: expected a list of {name: ..., unit: ...} mappings")
    out_roles = ("D0", "D1", "D2", "D2C", "QYH", "QYC", "QYJ", "QYG")
    found = [r for r in out_roles if mats.has(r)]
    if outs is not None:
        ny = len(outs)
    elif found:
        ny = mats.rows(found[0])
    else:
        ny = None
    if ny is None:  # no recovery given: the modal coordinates are the outputs
        outputs = Outputs(names=structure.mode_names, units=("1",) * n, D0=np.eye(n),
                          D1=np.zeros(sq), D2=np.zeros(sq))
    elif ny == 0:
        outputs = Outputs(names=(), units=(), D0=np.zeros((0, n)), D1=np.zeros((0, n)),
                          D2=np.zeros((0, n)))
    else:
        if not found:
            raise side.fail(f"outputs listed but none of the output matrices "
                            f"{', '.join(out_roles)} is in the OP4 files")
        D = {r: mats.single(r, (ny, n), f"output recovery, {ny} outputs x {n} modes")
             for r in ("D0", "D1", "D2")}
        D2c = mats.single("D2C", (ny, nc), f"{ny} outputs x {nc} surfaces") if nc else None
        onames = tuple(o["name"] for o in outs) if outs else tuple(
            f"y{i + 1}" for i in range(ny))
        ounits = tuple(str(o.get("unit", "")) for o in outs) if outs else ("",) * ny
        outputs = Outputs(names=onames, units=ounits,
                          D0=np.zeros((ny, n)) if D["D0"] is None else D["D0"],
                          D1=np.zeros((ny, n)) if D["D1"] is None else D["D1"],
                          D2=np.zeros((ny, n)) if D["D2"] is None else D["D2"], D2c=D2c)
    ny = outputs.ny

    # aerodynamics, one block per (Mach, k) pair
    qhh = mats.blocks("QHH", n, n, npairs, f"generalized aerodynamic forces, {n} x {n} per "
                      f"pair")
    if qhh is None:
        raise side.fail(f"matrix {mats._where('QHH')} not found in the OP4 files "
                        f"({mats.files})")
    symmetry = side.string("symmetry", "symmetric")
    x_j = n_z = n_y = zone = None
    qhj = qhg = qhgy = qygy = None
    x0 = None
    if mats.has("QHJ"):
        if "boxes" not in side.data:
            raise side.fail("QHJ given but no 'boxes': expected the box table CSV (x, n_z, "
                            "zone), relative to the side file")
        x_j, n_z, zone, n_y = _read_boxes(side.path.parent / str(side.data["boxes"]))
        nj = x_j.size
        qhj = mats.blocks("QHJ", n, nj, npairs, f"{n} modes x {nj} boxes per pair")
        qyj = mats.blocks("QYJ", ny, nj, npairs, f"{ny} outputs x {nj} boxes per pair")
        qyg = None
    elif mats.has("QHG") or mats.has("QHGY"):
        if "gust_x0" not in side.data:
            raise side.fail("QHG given but no 'gust_x0': expected its reference point x0, m")
        x0 = side.number(side.data["gust_x0"], "gust_x0")

        def column(role, rows, what):
            b = mats.blocks(role, rows, 1, npairs, f"{what} x 1 per pair")
            return None if b is None else b[:, :, 0]

        qhg = column("QHG", n, f"{n} modes")
        qyg = column("QYG", ny, f"{ny} outputs")
        qhgy = column("QHGY", n, f"{n} modes")
        qygy = column("QYGY", ny, f"{ny} outputs")
        qyj = None
    else:
        raise side.fail(f"no gust forcing: expected {mats._where('QHJ')} (with 'boxes') or "
                        f"{mats._where('QHG')} (with 'gust_x0') in the OP4 files ({mats.files})")
    qhc = mats.blocks("QHC", n, nc, npairs, f"{n} modes x {nc} surfaces per pair") if nc else None
    qyh = mats.blocks("QYH", ny, n, npairs, f"{ny} outputs x {n} modes per pair")
    qyc = mats.blocks("QYC", ny, nc, npairs, f"{ny} outputs x {nc} surfaces per pair") if nc \
        else None

    # group the pairs by Mach number, k ascending within each
    machs: list[float] = []
    for m, _ in pairs:
        if not any(abs(m - u) <= MACH_TOLERANCE for u in machs):
            machs.append(m)
    machs.sort()
    labels = _labels(side, machs)
    aero = []
    for label, mach in zip(labels, machs):
        idx = np.array([i for i, (m, _) in enumerate(pairs) if abs(m - mach) <= MACH_TOLERANCE])
        ks = np.array([pairs[i][1] for i in idx])
        order = np.argsort(ks, kind="stable")
        idx, ks = idx[order], ks[order]
        dup = np.flatnonzero(np.diff(ks) == 0)
        if dup.size:
            raise side.fail(f"the (Mach, k) pair ({mach:g}, {ks[dup[0]]:g}) is listed twice")
        pick = lambda b, idx=idx: None if b is None else b[idx]  # noqa: E731
        aero.append(AeroSet(label=label, mach=mach, k=ks, Q_hh=qhh[idx], Q_hj=pick(qhj),
                            x_j=x_j, n_z=n_z, zone=zone, Q_hG=pick(qhg), x0_G=x0,
                            Q_hc=pick(qhc), Q_yh=pick(qyh), Q_yc=pick(qyc), Q_yj=pick(qyj),
                            Q_yG=pick(qyg), n_y=n_y, symmetry=symmetry, Q_hG_y=pick(qhgy),
                            Q_yG_y=pick(qygy)))
    gx = side.data.get("gust_reference_x")
    try:
        return Model(name=side.string("name", side.path.stem),
                     reference_length=L, structure=structure, aero=tuple(aero),
                     outputs=outputs, controls=controls,
                     gust_reference_x=None if gx is None else side.number(gx, "gust_reference_x"),
                     description=side.string("description", ""),
                     meta={"side_file": os.fspath(side.path),
                           "op4_files": [os.fspath(f) for f in files]})
    except ModelError as exc:
        raise side.fail(f"the model built from {mats.files} is invalid: {exc}") from exc


# --------------------------------------------------------------------------- export


def _signed(a: np.ndarray, role: str) -> np.ndarray:
    return -a if DEFAULT_SIGNS.get(role, 1) < 0 else a


def export_op4(model: Model, folder, *, binary: bool = False, precision: str = "double",
               overwrite: bool = False, inputs=()) -> Path:
    """Write a model as OP4 matrices plus a side file that :func:`import_nastran` reads.

    Files written in ``folder``: ``model.op4`` (MHH, BHH, KHH, MHC, D0, D1,
    D2, D2C, then per (Mach, k) pair, Mach ascending then k ascending, one
    QHH, QHJ or QHG, QHC, QYH, QYC, QYJ or QYG matrix each, as Nastran's
    OUTPUT4 writes lists), ``side.yaml`` and, with per-box gust data,
    ``boxes.csv``. Text double precision round-trips every value exactly.

    Parameters
    ----------
    model : Model
    folder : str or os.PathLike
        Created if missing.
    binary : bool
        Binary OP4 (little endian) instead of text.
    precision : {"double", "single"}
        "single" rounds every matrix to float32 (not a lossless export).
    overwrite : bool
        Replace existing files (default: refuse before writing any).
    inputs : iterable
        Files never to write over, e.g. the model file read
        (:func:`gustloads.atomic.check_output`).

    Returns
    -------
    Path
        The side file, to pass to :func:`import_nastran` with ``model.op4``.

    Raises
    ------
    ModelError
        When the aero sets cannot share one stacked layout (different gust
        forms, box tables, reference points or optional matrices), when a
        file exists and ``overwrite`` is False, or a file cannot be written.
    """
    if not isinstance(model, Model):
        raise ModelError(f"{folder}: export_op4 expects a gustloads Model, got "
                         f"{type(model).__name__}")
    folder = Path(folder)
    sets = sorted(model.aero, key=lambda a: a.mach)
    first = sets[0]
    if len(set(model.machs)) != len(sets):
        raise ModelError(f"{folder}: the model has a symmetric and an antisymmetric aero set "
                         f"at one Mach number; the OP4 layout holds one symmetry (export each "
                         f"half as its own model)")
    opt = ("Q_hc", "Q_yh", "Q_yc", "Q_yj", "Q_yG", "Q_hG", "Q_hG_y", "Q_yG_y", "n_y")
    for a in sets[1:]:
        same = (a.has_boxes == first.has_boxes and a.symmetry == first.symmetry
                and all((getattr(a, f) is None) == (getattr(first, f) is None) for f in opt))
        if same and a.has_boxes:
            same = all(np.array_equal(getattr(a, f), getattr(first, f))
                       for f in ("x_j", "n_z", "zone") + (("n_y",) if a.n_y is not None else ()))
        elif same:
            same = a.x0_G == first.x0_G
        if not same:
            raise ModelError(f"{folder}: aero sets {first.label} and {a.label} differ in their "
                             f"gust form, box table, gust reference point or optional "
                             f"matrices; the OP4 layout lists every (Mach, k) pair under the "
                             f"same matrix names, so they must match")
    op4 = folder / "model.op4"
    side_path = folder / "side.yaml"
    boxes = folder / "boxes.csv"
    targets = [op4, side_path] + ([boxes] if first.has_boxes else [])
    for t in targets:
        check_output(t, inputs, overwrite=overwrite, what="OP4 export")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ModelError(f"{folder}: cannot create the folder ({exc})") from exc

    st, out = model.structure, model.outputs
    mats: list[tuple[str, np.ndarray]] = [("MHH", st.M_hh), ("BHH", st.B_hh), ("KHH", st.K_hh)]
    if model.controls is not None:
        mats.append(("MHC", model.controls.M_hc))
    if out.ny:
        mats += [("D0", out.D0), ("D1", out.D1), ("D2", out.D2)]
        if out.D2c is not None and out.D2c.size:
            mats.append(("D2C", out.D2c))
    fields = [("QHH", "Q_hh")]
    fields += [("QHJ", "Q_hj")] if first.has_boxes else [("QHG", "Q_hG"), ("QHGY", "Q_hG_y")]
    fields += [("QHC", "Q_hc"), ("QYH", "Q_yh"), ("QYC", "Q_yc"), ("QYJ", "Q_yj"),
               ("QYG", "Q_yG"), ("QYGY", "Q_yG_y")]
    for role, f in fields:
        if getattr(first, f) is None or getattr(first, f).size == 0:
            continue
        for a in sets:
            for blk in getattr(a, f):
                blk = blk[:, None] if blk.ndim == 1 else blk
                mats.append((role, _signed(blk, role)))
    write_op4(op4, mats, binary=binary, precision=precision)

    side: dict = {"format": SIDE_FORMAT, "name": model.name}
    if model.description:
        side["description"] = model.description
    side["reference_length"] = float(model.reference_length)
    if model.gust_reference_x is not None:
        side["gust_reference_x"] = float(model.gust_reference_x)
    side["mach"] = [float(a.mach) for a in sets]
    if all(np.array_equal(a.k, first.k) for a in sets):
        side["k"] = [float(v) for v in first.k]
    else:
        side["k"] = [[float(v) for v in a.k] for a in sets]
    side["labels"] = [a.label for a in sets]
    if first.symmetry != "symmetric":
        side["symmetry"] = first.symmetry
    if first.has_boxes:
        side["boxes"] = boxes.name
    else:
        side["gust_x0"] = float(first.x0_G)
    side["mode_names"] = list(st.mode_names)
    side["outputs"] = [{"name": nm, "unit": u} for nm, u in zip(out.names, out.units)]
    if model.controls is not None:
        side["controls"] = list(model.controls.names)
    side["signs"] = dict(DEFAULT_SIGNS)
    try:
        if first.has_boxes:
            with replacing(boxes) as tmp, open(tmp, "x", newline="", encoding="utf-8") as fh:
                w = csv.writer(fh, lineterminator="\n")
                lat = first.n_y is not None
                w.writerow(["x", "n_z", "zone"] + (["n_y"] if lat else []))
                ny_ = first.n_y if lat else np.zeros(first.x_j.size)
                for x, nz, z, nyv in zip(first.x_j, first.n_z, first.zone, ny_):
                    w.writerow([repr(float(x)), repr(float(nz)), int(z)]
                               + ([repr(float(nyv))] if lat else []))
        with replacing(side_path) as tmp, open(tmp, "x", encoding="utf-8") as fh:
            fh.write("# gustloads side file for model.op4 (docs/interop.md)\n")
            yaml.safe_dump(side, fh, sort_keys=False, default_flow_style=None, width=100)
    except OSError as exc:
        raise ModelError(f"{folder}: cannot write the side file or box table ({exc})") from exc
    return side_path


# --------------------------------------------------------------------------- CSV


def _cell(v) -> str:
    if isinstance(v, float | np.floating):
        f = float(v)
        return "" if math.isnan(f) else repr(f)
    if isinstance(v, np.integer):
        return str(int(v))
    return str(v)


LOAD_BASIS = {"peak_max": "incremental", "peak_min": "incremental", "rms": "incremental",
              "a_bar": "incremental", "p_1g": "1-g", "limit_max": "total",
              "limit_min": "total"}
"""What the loads of each /results array are, in the exported column headers."""


def _result_units(name: str, units: Sequence[str]) -> list[str]:
    try:
        from gustloads.results import RESULT_UNITS
    except ImportError:  # pragma: no cover - older results module
        RESULT_UNITS = {}
    spec = RESULT_UNITS.get(name, "")
    if spec == "output units":
        return list(units)
    if spec == "output units per m/s":
        return [f"{u}/(m/s)" if u else "1/(m/s)" for u in units]
    return [spec] * len(units)


def export_csv(results_path, folder, *, overwrite: bool = False, inputs=()) -> list[Path]:
    """Write a results file as CSV tables.

    ``cases.csv``: one row per case, columns ``index`` then every /cases
    column; ``outputs.csv``: name and unit of each output; ``<result>.csv``
    for every /results array (peak_max, rms, ...): rows = cases (``index``,
    ``id``), columns = outputs, headers ``name [unit]``, loads followed by
    ``incremental``, ``total`` or ``1-g``. Floats are written with 17
    significant digits at most (``repr``, exact); NaN is an empty field.
    ``covariance.csv`` (with continuous cases): one row per case and output
    pair i <= j, its covariance (of the incremental loads) and correlation
    coefficient.

    Parameters
    ----------
    results_path : str or os.PathLike
    folder : str or os.PathLike
        Created if missing.
    overwrite : bool
        Replace existing CSV files of the same names (default: refuse before writing any).
    inputs : iterable
        Further files never to write over (:func:`gustloads.atomic.check_output`); the
        results file itself is always one.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ResultsError
        When the results file cannot be read or a CSV cannot be written.
    GustloadsError
        A CSV name is an input, or exists without ``overwrite`` (nothing written then).
    """
    from gustloads.results import read_results

    r = read_results(results_path)
    folder = Path(folder)
    written = []
    ids = r.cases["id"]
    ncase = len(ids)

    tables = []

    def write(name, header, rows):  # collected: every name is guarded before any write
        tables.append((folder / name, header, list(rows)))  # now: the loops rebind

    cols = list(r.cases)
    write("cases.csv", ["index"] + cols,
          ([i] + [_cell(r.cases[c][i]) for c in cols] for i in range(ncase)))
    write("outputs.csv", ["name", "unit"], zip(r.output_names, r.output_units))
    for name, arr in r.results.items():
        units = _result_units(name, r.output_units)
        basis = LOAD_BASIS.get(name, "")
        header = ["index", "id"] + [f"{o} [{u}]" + (f" {basis}" if basis else "")
                                    for o, u in zip(r.output_names, units)]
        write(f"{name}.csv", header,
              ([i, ids[i]] + [_cell(v) for v in arr[i]] for i in range(ncase)))
    if r.covariance is not None and r.covariance_index.size:
        # long format: one row per continuous case and output pair (i <= j)
        names, units = r.output_names, r.output_units
        iu, ju = np.triu_indices(len(names))
        write("covariance.csv", ["index", "id", "output_i", "output_j", "unit",
                                 "covariance incremental", "correlation"],
              ([int(k), ids[k], names[a], names[b], f"({units[a]})*({units[b]})",
                _cell(c[a, b]), _cell(c[a, b] / np.sqrt(c[a, a] * c[b, b])
                                      if c[a, a] > 0 and c[b, b] > 0 else np.nan)]
               for k, c in zip(r.covariance_index, r.covariance) for a, b in zip(iu, ju)))
    ins = [("results file", results_path), *inputs]
    for path, _, _ in tables:
        check_output(path, ins, overwrite=overwrite, what="CSV table")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ResultsError(f"{folder}: cannot create the folder ({exc})") from exc
    for path, header, rows in tables:
        try:
            with replacing(path) as tmp, open(tmp, "x", newline="", encoding="utf-8") as fh:
                w = csv.writer(fh, lineterminator="\n")
                w.writerow(header)
                w.writerows(rows)
        except OSError as exc:
            raise ResultsError(f"{path}: cannot write ({exc})") from exc
        written.append(path)
    return written
