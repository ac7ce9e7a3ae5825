"""A small Nastran bulk-data reader for the cards a model build needs.

Reads free-field (comma separated), small-field (8 characters) and
large-field (16 characters, ``NAME*``) cards, their continuations (a line
starting with ``+``, ``*``, ``,`` or a blank first field) and ``INCLUDE``
statements (a path in quotes, relative to the including file). Comments
(``$`` to the end of the line), ``BEGIN BULK`` and blank lines are skipped;
``ENDDATA`` ends a file.

Every card keeps its file and line, so later checks can say where a value
came from. A card whose name is neither parsed here (:data:`CARDS`) nor one
of the structural cards whose content is in the exported matrices
(:data:`STRUCTURAL_CARDS`, skipped and counted) is refused with
``FILE:LINE: unsupported card 'NAME'``.

Pure python; no dependency on pyNastran.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from gustloads.errors import ModelError

CARDS = frozenset({
    "GRID", "CORD2R", "RBE2", "SPC1", "SET1", "CAERO1", "PAERO1", "AEFACT", "AELIST",
    "AESURF", "SPLINE1", "SPLINE2", "SPLINE4", "SPLINE5", "MONPNT1", "AECOMP",
})
"""Cards read into :class:`Bulk` (everything a build-fe model uses)."""

STRUCTURAL_CARDS = frozenset({
    "CBAR", "PBAR", "PBARL", "CBEAM", "PBEAM", "PBEAML", "CROD", "PROD", "CONROD",
    "CQUAD4", "CQUAD8", "CTRIA3", "CTRIA6", "PSHELL", "PCOMP", "CSHEAR", "PSHEAR",
    "CELAS1", "CELAS2", "PELAS", "CBUSH", "PBUSH", "CONM1", "CONM2", "CMASS1", "CMASS2",
    "PMASS", "MAT1", "MAT2", "MAT8", "CHEXA", "CPENTA", "CTETRA", "PSOLID", "DMI",
})
"""Cards whose content is already in the exported stiffness and mass matrices.

They are skipped (and counted in :attr:`Bulk.skipped`), so a bdf that also
defines the elements of the finite-element model reads as it is.
"""


class BdfError(ModelError):
    """A bulk-data file cannot be read: the message starts with FILE:LINE."""


_SHORT_EXP = re.compile(r"^([+-]?(?:\d+\.?\d*|\.\d+))([+-]\d+)$")
_NUMBER = re.compile(r"^[+-]?(?:\d+\.?\d*|\.\d+)(?:E[+-]?\d+)?$")


def parse_real(text: str) -> float:
    """A Nastran real: ``1.5``, ``1.5E-3``, ``1.5D-3`` or the short form ``1.5-3``.

    Raises
    ------
    ValueError
        When ``text`` is not a finite real number.
    """
    s = text.strip().upper().replace("D", "E")
    m = _SHORT_EXP.match(s)
    if m:
        return float(f"{m.group(1)}E{m.group(2)}")
    if not _NUMBER.match(s):
        raise ValueError(text)
    return float(s)


@dataclass(frozen=True)
class Card:
    """One bulk-data card.

    Attributes
    ----------
    name : str
        Card name, upper case, without the large-field ``*``.
    fields : tuple of str
        Data fields (Nastran fields 2-9, 12-19, ...), stripped; blank is ``""``.
    file : str
    line : int
        Where the card starts (1-based).
    """

    name: str
    fields: tuple
    file: str
    line: int

    @property
    def where(self) -> str:
        return f"{self.file}:{self.line}"

    def fail(self, message: str) -> BdfError:
        return BdfError(f"{self.where}: {self.name}: {message}")

    def raw(self, i: int) -> str:
        return self.fields[i] if i < len(self.fields) else ""

    def int(self, i: int, default=None, what: str = "") -> int:
        """Data field ``i`` (0-based after the name) as an integer."""
        s = self.raw(i)
        if s == "":
            if default is None:
                raise self.fail(f"field {i + 2} ({what or 'integer'}) is blank")
            return default
        try:
            return int(s)
        except ValueError:
            raise self.fail(f"field {i + 2} ({what or 'integer'}): expected an integer, "
                            f"got '{s}'") from None

    def real(self, i: int, default=None, what: str = "") -> float:
        """Data field ``i`` as a real (Nastran forms accepted)."""
        s = self.raw(i)
        if s == "":
            if default is None:
                raise self.fail(f"field {i + 2} ({what or 'real'}) is blank")
            return default
        try:
            return parse_real(s)
        except ValueError:
            raise self.fail(f"field {i + 2} ({what or 'real'}): expected a real number, "
                            f"got '{s}'") from None

    def str(self, i: int, default: str = "") -> str:
        s = self.raw(i)
        return s.upper() if s else default

    def id_list(self, start: int) -> list[int]:
        """Integers from field ``start`` on, with ``A THRU B`` ranges expanded."""
        out: list[int] = []
        vals = [s for s in self.fields[start:] if s != ""]
        i = 0
        while i < len(vals):
            s = vals[i].upper()
            if s == "THRU":
                if not out or i + 1 >= len(vals):
                    raise self.fail("THRU without both ends")
                try:
                    b = int(vals[i + 1])
                except ValueError:
                    raise self.fail(f"expected an integer after THRU, got '{vals[i + 1]}'") \
                        from None
                a = out[-1]
                if b < a:
                    raise self.fail(f"{a} THRU {b}: the range must increase")
                out.extend(range(a + 1, b + 1))
                i += 2
                continue
            try:
                out.append(int(s))
            except ValueError:
                raise self.fail(f"expected an integer or THRU, got '{vals[i]}'") from None
            i += 1
        return out


@dataclass
class Bulk:
    """Cards read from one or more bdf files, by name.

    Attributes
    ----------
    cards : dict
        name -> list of :class:`Card` in file order.
    skipped : dict
        name -> count of the :data:`STRUCTURAL_CARDS` skipped.
    files : list of str
        Every file read (INCLUDEs expanded), in order.
    """

    cards: dict = field(default_factory=dict)
    skipped: dict = field(default_factory=dict)
    files: list = field(default_factory=list)

    def get(self, name: str) -> list:
        return self.cards.get(name, [])

    def by_id(self, name: str) -> dict:
        """Cards of one kind keyed by their first field (an integer id).

        Raises
        ------
        BdfError
            On a repeated id, naming both places.
        """
        out: dict = {}
        for c in self.get(name):
            key = c.int(0, what="id")
            if key in out:
                raise c.fail(f"id {key} is defined twice (also at {out[key].where})")
            out[key] = c
        return out

    def merge(self, other: Bulk) -> None:
        for k, v in other.cards.items():
            self.cards.setdefault(k, []).extend(v)
        for k, v in other.skipped.items():
            self.skipped[k] = self.skipped.get(k, 0) + v
        self.files.extend(other.files)


# --------------------------------------------------------------------------- reading

_INCLUDE = re.compile(r"^\s*INCLUDE\s+['\"]?([^'\"]+?)['\"]?\s*$", re.IGNORECASE)
_MAX_INCLUDE_DEPTH = 20


def _split_line(text: str, first: bool, where: str) -> tuple[str, list[str], bool]:
    """Split one physical line into (name or marker, data fields, large-field flag)."""
    if "," in text:
        parts = [p.strip() for p in text.split(",")]
        head, data = parts[0], parts[1:]
        large = head.endswith("*")
        per_line = 4 if large else 8
        if len(data) > per_line + 1:
            raise BdfError(f"{where}: free-field line with {len(data)} data fields; at most "
                           f"{per_line} and a continuation marker are allowed")
        data = (data + [""] * per_line)[:per_line]
        return head, data, large
    line = text.rstrip("\n").expandtabs(8)
    head = line[:8].strip()
    large = head.endswith("*")
    if large:
        data = [line[8 + 16 * i:24 + 16 * i].strip() for i in range(4)]
    else:
        data = [line[8 + 8 * i:16 + 8 * i].strip() for i in range(8)]
    return head, data, large


def _is_continuation(text: str) -> bool:
    if not text.strip():
        return False
    c = text[0]
    return c in "+*," or text.expandtabs(8)[:8].strip() == ""


def read_bdf(path, *, _depth: int = 0, _seen: tuple = ()) -> Bulk:
    """Read a bulk-data file and its INCLUDEs.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Bulk

    Raises
    ------
    BdfError
        Missing file, INCLUDE loop, unsupported card, malformed field layout;
        the message starts with ``FILE:LINE``.
    """
    path = Path(path)
    shown = str(path)
    if not path.is_file():
        raise BdfError(f"{shown}: no such bulk-data file")
    if path.resolve() in _seen or _depth > _MAX_INCLUDE_DEPTH:
        raise BdfError(f"{shown}: INCLUDE loop or nesting deeper than {_MAX_INCLUDE_DEPTH}")
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as exc:
        raise BdfError(f"{shown}: cannot be read ({exc})") from exc
    bulk = Bulk(files=[shown])
    current: list | None = None  # [name, fields, line]

    def flush():
        nonlocal current
        if current is None:
            return
        name, fields, line = current
        current = None
        while fields and fields[-1] == "":
            fields.pop()
        card = Card(name=name, fields=tuple(fields), file=shown, line=line)
        if name in CARDS:
            bulk.cards.setdefault(name, []).append(card)
        elif name in STRUCTURAL_CARDS:
            bulk.skipped[name] = bulk.skipped.get(name, 0) + 1
        else:
            raise BdfError(f"{shown}:{line}: unsupported card '{name}' (read: "
                           f"{', '.join(sorted(CARDS))}; skipped as part of the matrices: "
                           f"{', '.join(sorted(STRUCTURAL_CARDS))})")

    for no, raw in enumerate(lines, start=1):
        text = raw.split("$", 1)[0]
        if not text.strip():
            continue
        where = f"{shown}:{no}"
        m = _INCLUDE.match(text)
        if m:
            flush()
            inc = (path.parent / m.group(1).strip()).resolve()
            if not inc.is_file():
                raise BdfError(f"{where}: INCLUDE '{m.group(1).strip()}': no such file "
                               f"({inc})")
            bulk.merge(read_bdf(inc, _depth=_depth + 1, _seen=_seen + (path.resolve(),)))
            continue
        upper = text.strip().upper()
        if upper.startswith("BEGIN") and "BULK" in upper:
            flush()
            continue
        if upper.startswith("ENDDATA"):
            break
        if _is_continuation(text):
            if current is None:
                raise BdfError(f"{where}: continuation line without a card before it")
            _, data, _ = _split_line(text, False, where)
            current[1].extend(data)
            continue
        flush()
        head, data, large = _split_line(text, True, where)
        name = head.rstrip("*").upper()
        if not re.fullmatch(r"[A-Z][A-Z0-9]*", name):
            raise BdfError(f"{where}: expected a card name in the first field, got '{head}'")
        current = [name, list(data), no]
    flush()
    return bulk


def read_bdfs(paths) -> Bulk:
    """Read several bulk-data files into one :class:`Bulk` (in the given order)."""
    out = Bulk()
    for p in paths:
        out.merge(read_bdf(p))
    return out
