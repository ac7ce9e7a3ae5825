"""1-g loads per mass case and flight condition: a table in the deck or a CSV file.

A table has key columns, which select the cases a row applies to, and one
column per output with its steady 1-g load (output units):

``model``
    the mass case (the model's name in the deck); empty or absent: any.
``altitude_m``, ``altitude_ft``, ``eas_mps``, ``eas_kt``, ``tas_mps``, ``tas_kt``, ``mach``
    the flight condition; an empty cell matches any value.

Every case must match exactly one row (within :data:`MATCH_RTOL`): a case
without a row, or with two, is an error that names the table, the row and
the case, never a silent zero. CSV files may hold ``#`` comment lines.
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass

from gustloads.atmosphere import FT, KT
from gustloads.errors import DeckError

KEY_COLUMNS = {"model": None, "altitude_m": 1.0, "altitude_ft": FT, "eas_mps": 1.0,
               "eas_kt": KT, "tas_mps": 1.0, "tas_kt": KT, "mach": 1.0}
"""Key columns and their factor to SI (None: the mass case name)."""
_FLIGHT_FIELD = {"altitude_m": "altitude_m", "altitude_ft": "altitude_m", "eas_mps": "eas_mps",
                 "eas_kt": "eas_mps", "tas_mps": "tas_mps", "tas_kt": "tas_mps",
                 "mach": "mach"}
MATCH_RTOL = 1e-6
"""Relative tolerance of a key value against the case's (unit conversions round)."""
MATCH_ATOL = {"altitude_m": 1e-3, "eas_mps": 1e-6, "tas_mps": 1e-6, "mach": 1e-9}
"""Absolute tolerance per flight field (altitude 0 m, ...)."""


@dataclass(frozen=True)
class OneGTable:
    """A parsed 1-g table.

    Attributes
    ----------
    source : str
        The file, or the deck key path, for messages.
    keys : tuple of str
        Key columns, in table order.
    outputs : tuple of str
        Output columns.
    rows : tuple of (dict, tuple of float, int)
        Per row: key values (SI; None for an empty cell), the outputs' 1-g loads
        and the row's line (CSV) or position (deck).
    """

    source: str
    keys: tuple[str, ...]
    outputs: tuple[str, ...]
    rows: tuple

    def loads_for(self, model_name: str, flight, case_id: str = "") -> tuple:
        """Return the ((output, value), ...) of the one row matching a case.

        Parameters
        ----------
        model_name : str
            The case's mass case.
        flight : FlightCondition
        case_id : str
            For messages.

        Raises
        ------
        DeckError
            No row matches, or several do.
        """
        hits = [row for row in self.rows if _matches(row[0], model_name, flight)]
        where = f"case '{case_id}' (model {model_name}, {_describe(flight)})"
        if not hits:
            raise DeckError(f"{self.source}: no 1-g row for {where}; add one (key columns: "
                            f"{', '.join(self.keys)})")
        if len(hits) > 1:
            lines = ", ".join(str(h[2]) for h in hits)
            raise DeckError(f"{self.source}: rows {lines} all match {where}; make the key "
                            f"columns select one")
        return tuple(zip(self.outputs, hits[0][1]))


def _describe(f) -> str:
    alt = "altitude -" if f.altitude_m is None or not math.isfinite(f.altitude_m) else \
        f"altitude {f.altitude_m:g} m"
    return f"{alt}, EAS {f.eas_mps:.6g} m/s, TAS {f.tas_mps:.6g} m/s, Mach {f.mach:g}"


def _matches(keys: dict, model_name: str, flight) -> bool:
    for k, v in keys.items():
        if v is None:
            continue
        if k == "model":
            if v != model_name:
                return False
            continue
        field = _FLIGHT_FIELD[k]
        have = getattr(flight, field)
        if have is None or not math.isfinite(have):
            return False
        if abs(have - v) > MATCH_ATOL[field] + MATCH_RTOL * abs(v):
            return False
    return True


NAME_PATTERN = re.compile(r"[A-Za-z_][\w.\-\[\]()/*^ ]{0,79}")
"""What a column name of a 1-g CSV file may look like (key columns, output names): a
header that does not is another kind of file, refused without echoing it."""


def table_from_rows(columns, rows, source: str, lines=None, *, echo: bool = True
                    ) -> OneGTable:
    """Return a table from its header and rows (deck lists or CSV records).

    Parameters
    ----------
    columns : sequence of str
    rows : sequence of sequence
        Cells: numbers or numeric strings; key cells may be empty (any).
    source : str
        Named in every message.
    lines : sequence of int, optional
        Each row's line in the file (default: 1-based positions).
    echo : bool
        Quote offending cells in the messages (a deck's own table). False for a file
        the deck names: its messages name the line and column, never its text, and a
        header cell that is not a name (:data:`NAME_PATTERN`) is refused.

    Raises
    ------
    DeckError
        Duplicate or no output columns, a row of the wrong length, a cell
        that is not a number.
    """
    cols = [str(c).strip() for c in columns]
    if not echo:
        for k, c in enumerate(cols, start=1):
            if not NAME_PATTERN.fullmatch(c):
                raise DeckError(f"{source}:1: header column {k} is not a column name "
                                f"(expected key columns such as mass_case, altitude_m, "
                                f"eas_mps, and output names): not a 1-g table")
    if len(set(cols)) != len(cols):
        dup = next(c for c in cols if cols.count(c) > 1)
        raise DeckError(f"{source}: column '{dup}' appears twice")
    keys = [c for c in cols if c in KEY_COLUMNS]
    outs = [c for c in cols if c not in KEY_COLUMNS]
    if not outs:
        raise DeckError(f"{source}: no output column (columns: {', '.join(cols)}); expected "
                        f"key columns ({', '.join(KEY_COLUMNS)}) and output names")
    for a, b in (("altitude_m", "altitude_ft"), ("eas_mps", "eas_kt"), ("tas_mps", "tas_kt")):
        if a in keys and b in keys:
            raise DeckError(f"{source}: give {a} or {b}, not both")
    lines = list(lines) if lines is not None else list(range(1, len(rows) + 1))
    parsed = []
    for row, line in zip(rows, lines):
        cells = list(row)
        if len(cells) != len(cols):
            raise DeckError(f"{source}: row {line}: {len(cells)} values for {len(cols)} "
                            f"columns ({', '.join(cols)})")
        kv, vals = {}, []
        for c, cell in zip(cols, cells):
            text = "" if cell is None else str(cell).strip()
            if c == "model":
                kv[c] = text or None
                continue
            if c in KEY_COLUMNS and text == "":
                kv[c] = None
                continue
            got = f", got {text!r}" if echo else ""
            try:
                x = float(cell)
            except (TypeError, ValueError):
                raise DeckError(f"{source}: row {line}, column '{c}': expected a number"
                                f"{got}") from None
            if not math.isfinite(x):
                raise DeckError(f"{source}: row {line}, column '{c}': expected a finite "
                                f"number{got}")
            if c in KEY_COLUMNS:
                kv[c] = x * KEY_COLUMNS[c]
            else:
                vals.append(x)
        parsed.append((kv, tuple(vals), line))
    return OneGTable(source=source, keys=tuple(keys), outputs=tuple(outs), rows=tuple(parsed))


def parse_csv(data: bytes, path) -> OneGTable:
    """Return a 1-g table from a CSV file's bytes.

    Header line first; ``#`` lines are comments. The caller reads the file with
    its size bound (``deck.yamlio``). Errors name the file, line and column,
    never the file's text (it may be a file of another kind).

    Raises
    ------
    DeckError
        Not UTF-8 CSV, or as :func:`table_from_rows`.
    """
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DeckError(f"{path}: cannot read the 1-g table (not UTF-8 text at byte "
                        f"{exc.start})") from None
    try:
        reader = csv.reader(io.StringIO(text, newline=""))
        records = [(i, r) for i, r in enumerate(reader, start=1)
                   if r and not r[0].lstrip().startswith("#")]
    except csv.Error as exc:
        raise DeckError(f"{path}: cannot read the 1-g table ({exc})") from None
    if not records:
        raise DeckError(f"{path}: empty 1-g table (expected a header line)")
    (_, header), rest = records[0], records[1:]
    return table_from_rows(header, [r for _, r in rest], str(path),
                           lines=[i for i, _ in rest], echo=False)
