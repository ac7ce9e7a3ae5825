"""Nastran OUTPUT4 (OP4) matrix files: a small reader and writer of our own.

No pyNastran: its release 1.4.1 pins ``numpy<2`` and ``scipy<2``, which
gustloads cannot accept. The layout implemented here (``docs/interop.md``
has the full description) is the one MSC/NX Nastran's ``OUTPUT4`` module
writes:

* header: ``NCOL NROW NF NTYPE NAME`` (text: ``4I8,A8`` then the Fortran
  format of the values, e.g. ``1P,5E16.9``); ``NROW < 0`` flags BIGMAT;
* one record per non-null column: ``ICOL IROW NW`` followed by the values
  from row IROW on (dense form, IROW > 0), or ``ICOL 0 NW`` followed by
  strings of consecutive non-zeros (sparse form: string header
  ``IS = IROW + 65536 (L + 1)``, or ``L+1, IROW`` with BIGMAT);
* a last record ``NCOL+1 1 1`` with one dummy value.

NTYPE 1 real single (RS), 2 real double (RD), 3 complex single (CS),
4 complex double (CD); complex values are stored re, im interleaved.

Binary files are Fortran unformatted sequential files: every record is
framed by a length marker before and after it. Endianness and the marker
size (4 bytes, or 8 as old g77 wrote) are detected from the first record;
files from 64-bit-integer Nastran builds (8-byte words, header record of 48
bytes) are read too. NW counts 4-byte words in binary files (2 per real
double, 4 per complex double) and in sparse strings; in dense text columns
it counts the numbers printed, as Nastran writes it (the 4-byte-word count
of NASTRAN-95 is accepted as well).

The writer produces the dense form, text (``1P,3E23.16`` for double,
``1P,5E16.9`` for single precision, 17 and 10 significant digits: a text
round trip is exact in either precision) or binary, little or big endian.

Every refusal is an :class:`Op4Error` (a :class:`~gustloads.errors.ModelError`)
whose message starts with the file name.
"""

from __future__ import annotations

import os
import re
import struct
import uuid
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gustloads.errors import ModelError

NTYPES = {1: "real single (RS)", 2: "real double (RD)", 3: "complex single (CS)",
          4: "complex double (CD)"}
"""Nastran matrix types (the NTYPE header word)."""

FORMS = {1: "square", 2: "rectangular", 3: "diagonal", 4: "lower triangular",
         5: "upper triangular", 6: "symmetric", 8: "identity", 9: "pseudo-identity"}
"""Nastran matrix forms (the NF header word); the reader stores every form as full columns."""

TEXT_FORMATS = {"double": (3, 23, 16), "single": (5, 16, 9)}
"""Values per line, field width and digits of the text writer: 1P,3E23.16 / 1P,5E16.9."""

_BIGMAT_ROWS = 65536  # the IS string header holds the row in 16 bits
MAX_MATRIX_BYTES = 1 << 30
"""Largest dense matrix (NROW x NCOL x the number's size) a header may declare: a header
claiming 2e6 x 2e6 is refused before anything is allocated."""


def _check_size(nrow: int, ncol: int, ntype: int, fail) -> None:
    nbytes = nrow * ncol * _dtype(ntype).itemsize
    if nbytes > MAX_MATRIX_BYTES:
        raise fail(f"declares {nrow} x {ncol} ({nbytes / 2**30:.3g} GiB dense), over the "
                   f"{MAX_MATRIX_BYTES >> 30} GiB limit of the reader")
_NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+)(?:[EeDd][-+]?\d+|[-+]\d+)?")
_NO_E_EXPONENT = re.compile(r"^([-+]?(?:\d+\.\d*|\.\d+))([-+]\d+)$")


class Op4Error(ModelError):
    """An OP4 file cannot be read or written; the message names the file."""


@dataclass(frozen=True)
class Op4Matrix:
    """One matrix of an OP4 file.

    Attributes
    ----------
    name : str
        Matrix name (at most 8 characters), as stored.
    data : ndarray, shape (nrow, ncol)
        float32 (RS), float64 (RD), complex64 (CS) or complex128 (CD).
    form : int
        Nastran form NF (see :data:`FORMS`); informative only.
    ntype : int
        Nastran type NTYPE, 1 to 4.
    """

    name: str
    data: np.ndarray
    form: int
    ntype: int


def _dtype(ntype: int) -> np.dtype:
    return np.dtype({1: np.float32, 2: np.float64, 3: np.complex64, 4: np.complex128}[ntype])


def _is_double(ntype: int) -> bool:
    return ntype in (2, 4)


def _is_complex(ntype: int) -> bool:
    return ntype in (3, 4)


def _bad_ntype(where: str, name: str, ntype: int) -> str:
    return (f"{where}: matrix '{name}': NTYPE {ntype} is not one of 1 (real single), "
            f"2 (real double), 3 (complex single) or 4 (complex double)")


def _store(a: np.ndarray, nrow: int, row0: int, values: np.ndarray, ntype: int, col: int,
           fail) -> None:
    """Put the numbers of one string (re, im interleaved if complex) into column ``col``."""
    if _is_complex(ntype):
        if values.size % 2:
            raise fail(f"column {col + 1}: odd count of numbers ({values.size}) in a complex "
                       f"matrix")
        # a view, not re + 1j*im: the arithmetic would lose the sign of zero parts
        values = np.ascontiguousarray(values, dtype=np.float64).view(np.complex128)
    if row0 < 0 or row0 + values.size > nrow:
        raise fail(f"column {col + 1}: rows {row0 + 1} to {row0 + values.size} beyond "
                   f"NROW = {nrow}")
    a[row0:row0 + values.size, col] = values


# --------------------------------------------------------------------------- text


def _parse_number(token: str) -> float:
    t = token.replace("D", "E").replace("d", "E")
    m = _NO_E_EXPONENT.match(t)
    if m:  # Fortran drops the E of a 3-digit exponent: 1.0+100
        t = m.group(1) + "E" + m.group(2)
    return float(t)


class _TextCursor:
    """Line cursor over a text OP4 file that skips blank lines."""

    def __init__(self, path, text: str):
        self.path = path
        self.lines = text.splitlines()
        self.i = 0
        self.dense_words = None  # NW of dense double columns counts words (NASTRAN-95)?

    def fail(self, message: str, line: int | None = None) -> Op4Error:
        where = f"{self.path}" + (f":{line}" if line else "")
        return Op4Error(f"{where}: {message}")

    def _skip_blank(self) -> None:
        while self.i < len(self.lines) and not self.lines[self.i].strip():
            self.i += 1

    def at_end(self) -> bool:
        self._skip_blank()
        return self.i >= len(self.lines)

    def peek_is_values(self) -> bool:
        # Fortran E/D fields always hold a decimal point; record headers never do.
        return not self.at_end() and "." in self.lines[self.i]

    def line(self) -> tuple[str, int]:
        self._skip_blank()
        if self.i >= len(self.lines):
            return "", -1
        self.i += 1
        return self.lines[self.i - 1], self.i

    def ints(self, n: tuple[int, ...], what: str, truncated: str) -> tuple[list[int], int]:
        text, lineno = self.line()
        if lineno < 0:
            raise self.fail(f"file ends {truncated} (truncated?)")
        tokens = text.split()
        try:
            vals = [int(t) for t in tokens]
        except ValueError:
            vals = []
        if len(vals) not in n:
            want = " or ".join(str(k) for k in n)
            # the place, not the text: a file read as OP4 may hold anything
            raise self.fail(f"expected {what} ({want} integers), got {len(tokens)} "
                            f"fields", lineno)
        return vals, lineno

    def values(self) -> np.ndarray:
        """All numbers of the value lines that follow, as float64."""
        tokens: list[str] = []
        while self.peek_is_values():
            text, lineno = self.line()
            found = _NUMBER.findall(text)
            if "".join(found) != "".join(text.split()):
                raise self.fail("cannot read the numbers of this line", lineno)
            tokens.extend(found)
        try:
            return np.array(tokens, dtype=np.float64)
        except ValueError:
            return np.array([_parse_number(t) for t in tokens], dtype=np.float64)


def _text_header(cur: _TextCursor):
    text, lineno = cur.line()
    try:  # the Nastran layout: 4I8, name in columns 33-40, then the format
        ints = [int(text[i:i + 8]) for i in (0, 8, 16, 24)]
        name, fmt = text[32:40].strip(), text[40:].strip()
    except ValueError:
        m = re.match(r"^\s*(-?\d+)\s+(-?\d+)\s+(-?\d+)\s+(-?\d+)\s*(\S*)\s*(.*)$", text)
        if not m:
            raise cur.fail("expected a matrix header 'NCOL NROW NF NTYPE NAME FORMAT'",
                           lineno) from None
        ints = [int(g) for g in m.groups()[:4]]
        name, fmt = m.group(5), m.group(6)
    if not name:
        raise cur.fail("matrix header without a name", lineno)
    return ints, name, fmt, lineno


def _read_text(path, text: str) -> list[Op4Matrix]:
    cur = _TextCursor(path, text)
    out = []
    while not cur.at_end():
        (ncol, nrow, form, ntype), name, _fmt, hline = _text_header(cur)
        if ntype not in NTYPES:
            raise Op4Error(_bad_ntype(f"{path}:{hline}", name, ntype))
        bigmat = nrow < 0 or nrow >= _BIGMAT_ROWS
        nrow = abs(nrow)
        if ncol < 0:
            raise cur.fail(f"matrix '{name}': NCOL = {ncol} is negative", hline)
        _check_size(nrow, ncol, ntype, lambda m, name=name, hline=hline: cur.fail(
            f"matrix '{name}' (header line {hline}): {m}", hline))
        a = np.zeros((nrow, ncol), _dtype(ntype))
        wpn = 2 if _is_double(ntype) else 1  # 4-byte words per number

        def fail(message, line=None, name=name, hline=hline):
            return cur.fail(f"matrix '{name}' (header line {hline}): {message}", line)

        truncated = (f"inside matrix '{name}' (header line {hline}) before its terminating "
                     f"record '{ncol + 1} 1 1'")
        while True:
            (icol, irow, nw), cline = cur.ints((3,), "a column record 'ICOL IROW NW'", truncated)
            if icol > ncol:
                if not cur.peek_is_values():
                    raise fail("terminating record without its dummy value", cline)
                cur.line()
                break
            if icol < 1:
                raise fail(f"column number {icol} out of range 1..{ncol}", cline)
            if irow > 0:
                v = cur.values()
                # Nastran counts numbers here, NASTRAN-95 counted 4-byte words: the first
                # dense double column fixes the convention for the file
                words = wpn == 2 and 2 * v.size == nw
                if cur.dense_words is None and wpn == 2 and (words or v.size == nw):
                    cur.dense_words = words
                want = 2 * v.size if (wpn == 2 and cur.dense_words) else v.size
                if want != nw:
                    raise fail(f"column {icol}: NW = {nw} but {v.size} numbers follow "
                               f"(truncated?)", cline)
                _store(a, nrow, irow - 1, v, ntype, icol - 1, lambda m, ln=cline: fail(m, ln))
            elif irow == 0:
                left = nw
                while left > 0:
                    hdr, sline = cur.ints((2,) if bigmat else (1,), "a string header "
                                          + ("'L IROW'" if bigmat else "'IS'"), truncated)
                    if bigmat:
                        words, row, used = hdr[0] - 1, hdr[1], 2
                    else:
                        words = (hdr[0] >> 16) - 1
                        row, used = hdr[0] - ((words + 1) << 16), 1
                    v = cur.values()
                    if v.size * wpn != words and v.size != words:
                        raise fail(f"column {icol}: string of {words} words but {v.size} "
                                   f"numbers follow (truncated?)", sline)
                    _store(a, nrow, row - 1, v, ntype, icol - 1, lambda m, ln=sline: fail(m, ln))
                    left -= used + words
                if left != 0:
                    raise fail(f"column {icol}: strings overrun NW = {nw}", cline)
            else:
                raise fail("negative IROW (NASTRAN-95 sparse text strings) is not supported",
                           cline)
        out.append(Op4Matrix(name=name, data=a, form=form, ntype=ntype))
    return out


# --------------------------------------------------------------------------- binary


def _binary_layout(data: bytes) -> tuple[str, int] | None:
    """(endian, record marker bytes) if ``data`` starts with a framed OP4 header record."""
    for msize in (4, 8):
        for endian in ("<", ">"):
            if len(data) < msize:
                continue
            n = int.from_bytes(data[:msize], "little" if endian == "<" else "big", signed=True)
            if n not in (24, 32, 48) or len(data) < 2 * msize + n:
                continue
            tail = data[msize + n:2 * msize + n]
            if int.from_bytes(tail, "little" if endian == "<" else "big", signed=True) == n:
                return endian, msize
    return None


def _records(path, data: bytes, endian: str, msize: int) -> list[tuple[int, memoryview]]:
    order = "little" if endian == "<" else "big"
    view = memoryview(data)
    out, pos, size = [], 0, len(data)
    while pos < size:
        if size - pos < msize:
            raise Op4Error(f"{path}: truncated: {size - pos} stray bytes at byte {pos}, "
                           f"expected a {msize}-byte record marker")
        n = int.from_bytes(data[pos:pos + msize], order, signed=True)
        if n < 0:
            raise Op4Error(f"{path}: record at byte {pos} has a negative length {n} (Fortran "
                           f"subrecords of files over 2 GiB are not supported)")
        end = pos + msize + n
        if end + msize > size:
            raise Op4Error(f"{path}: truncated: the record at byte {pos} claims {n} bytes, "
                           f"only {max(size - pos - 2 * msize, 0)} remain")
        if int.from_bytes(data[end:end + msize], order, signed=True) != n:
            raise Op4Error(f"{path}: corrupt record at byte {pos}: leading and trailing "
                           f"length markers differ")
        out.append((pos, view[pos + msize:end]))
        pos = end + msize
    return out


def _read_binary(path, data: bytes, endian: str, msize: int) -> list[Op4Matrix]:
    recs = _records(path, data, endian, msize)
    out = []
    r = 0
    while r < len(recs):
        off, hdr = recs[r]
        r += 1
        if len(hdr) == 48:  # 64-bit-integer Nastran: 8-byte words, 16-byte name
            wsize, ifmt = 8, "q"
            ncol, nrow, form, ntype = struct.unpack(endian + "4q", hdr[:32])
            raw = bytes(hdr[32:48])
        elif len(hdr) in (24, 32):
            wsize, ifmt = 4, "i"
            ncol, nrow, form, ntype = struct.unpack(endian + "4i", hdr[:16])
            raw = bytes(hdr[16:24])
        else:
            raise Op4Error(f"{path}: record at byte {off}: expected a matrix header of 24 "
                           f"or 48 bytes, got {len(hdr)} bytes")
        name = raw.decode("ascii", errors="replace").strip().strip("\0")
        where = f"{path}: matrix '{name}' (header at byte {off})"
        if ntype not in NTYPES:
            raise Op4Error(_bad_ntype(f"{path} (byte {off})", name, ntype))
        bigmat = nrow < 0 or nrow >= _BIGMAT_ROWS
        nrow = abs(nrow)
        if ncol < 0:
            raise Op4Error(f"{where}: NCOL = {ncol} is negative")
        _check_size(nrow, ncol, ntype, lambda m, where=where: Op4Error(f"{where}: {m}"))
        a = np.zeros((nrow, ncol), _dtype(ntype))
        # bytes per number and words per number
        nbytes = 8 if (_is_double(ntype) or wsize == 8) else 4
        wpn = nbytes // wsize
        real = np.dtype(endian + ("f8" if nbytes == 8 else "f4"))
        ints3 = struct.Struct(endian + "3" + ifmt)
        while True:
            if r >= len(recs):
                raise Op4Error(f"{where}: file ends before the terminating record "
                               f"'{ncol + 1} 1 1' (truncated?)")
            coff, rec = recs[r]
            r += 1
            if len(rec) < 3 * wsize:
                raise Op4Error(f"{where}: record at byte {coff} is too short for "
                               f"'ICOL IROW NW'")
            icol, irow, nw = ints3.unpack(rec[:3 * wsize])
            if icol > ncol:
                break
            if icol < 1:
                raise Op4Error(f"{where}: column number {icol} out of range 1..{ncol}")
            body = rec[3 * wsize:]
            if len(body) != nw * wsize:
                raise Op4Error(f"{where}: column {icol} record at byte {coff} holds "
                               f"{len(body)} bytes, NW = {nw} words need {nw * wsize}")

            def fail(m, where=where):
                return Op4Error(f"{where}: {m}")

            if irow > 0:
                v = np.frombuffer(body, real).astype(np.float64)
                _store(a, nrow, irow - 1, v, ntype, icol - 1, fail)
                continue
            if irow < 0:
                raise fail(f"column {icol}: negative IROW {irow}")
            pos, end = 0, len(body)
            while pos < end:
                if bigmat:
                    lw, row = struct.unpack(endian + "2" + ifmt, body[pos:pos + 2 * wsize])
                    words, pos = lw - 1, pos + 2 * wsize
                else:
                    (IS,) = struct.unpack(endian + ifmt, body[pos:pos + wsize])
                    words = (IS >> 16) - 1
                    row, pos = IS - ((words + 1) << 16), pos + wsize
                stop = pos + words * wsize
                if words < 0 or stop > end or words % wpn:
                    raise fail(f"column {icol}: string header at byte {coff + pos} claims "
                               f"{words} words, inconsistent with the record")
                v = np.frombuffer(body[pos:stop], real).astype(np.float64)
                _store(a, nrow, row - 1, v, ntype, icol - 1, fail)
                pos = stop
        out.append(Op4Matrix(name=name, data=a, form=form, ntype=ntype))
    return out


# --------------------------------------------------------------------------- read


def read_op4_list(path) -> list[Op4Matrix]:
    """Read every matrix of an OP4 file, in file order (names may repeat).

    Parameters
    ----------
    path : str or os.PathLike
        Text or binary OP4 file (detected from its first bytes).

    Returns
    -------
    list of Op4Matrix

    Raises
    ------
    Op4Error
        Missing or unreadable file, neither binary nor text OP4, a truncated
        file, an NTYPE other than 1-4, a record inconsistent with its header.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise Op4Error(f"{path}: no such OP4 file") from None
    except IsADirectoryError:
        raise Op4Error(f"{path}: is a folder, not an OP4 file") from None
    except OSError as exc:
        raise Op4Error(f"{path}: cannot read the OP4 file ({exc})") from exc
    if not data.strip():
        raise Op4Error(f"{path}: empty file, no OP4 matrix")
    layout = _binary_layout(data)
    if layout is not None:
        return _read_binary(path, data, *layout)
    if b"\0" in data[:64]:
        raise Op4Error(f"{path}: not an OP4 file (binary, but the first record is not a "
                       f"24- or 48-byte matrix header)")
    return _read_text(path, data.decode("latin-1"))


def read_op4(path) -> dict[str, np.ndarray]:
    """Read an OP4 file into a dict of matrices by name.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    dict of str to ndarray
        Each (nrow, ncol); float32, float64, complex64 or complex128 as the
        file's NTYPE says; in file order.

    Raises
    ------
    Op4Error
        As :func:`read_op4_list`, and when a name occurs more than once (as
        when Nastran writes one QHH per Mach and k): use :func:`read_op4_list`.
    """
    out: dict[str, np.ndarray] = {}
    for m in read_op4_list(path):
        if m.name in out:
            raise Op4Error(f"{path}: matrix '{m.name}' occurs more than once; read it with "
                           f"read_op4_list (one entry per occurrence)")
        out[m.name] = m.data
    return out


# --------------------------------------------------------------------------- write


def _fortran_e(values: np.ndarray, width: int, digits: int) -> list[str]:
    out = []
    for v in values.tolist():
        mant, exp = f"{v:.{digits}E}".split("E")
        e = int(exp)
        # Fortran Ew.d drops the E for a 3-digit exponent so the field keeps its width
        s = f"{mant}{e:+04d}" if abs(e) > 99 else f"{mant}E{e:+03d}"
        out.append(s.rjust(width))
    return out


def _nonzero(a: np.ndarray) -> np.ndarray:
    """Entries to write: non-zero, or a signed zero (so -0.0 survives a round trip)."""
    if np.iscomplexobj(a):
        return (a != 0) | np.signbit(a.real) | np.signbit(a.imag)
    return (a != 0) | np.signbit(a)


def _prepare(path, matrices, precision: str):
    if precision not in TEXT_FORMATS:
        raise Op4Error(f"{path}: precision must be 'double' or 'single', got {precision!r}")
    items = list(matrices.items()) if isinstance(matrices, Mapping) else list(matrices)
    out = []
    for item in items:
        try:
            name, value = item
        except (TypeError, ValueError):
            raise Op4Error(f"{path}: expected (name, array) pairs or a mapping") from None
        if (not isinstance(name, str) or not 1 <= len(name) <= 8 or not name.isascii()
                or not name.isprintable() or any(c.isspace() for c in name)):
            raise Op4Error(f"{path}: matrix name {name!r}: expected 1 to 8 printable ASCII "
                           f"characters without blanks")
        a = np.asarray(value)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2:
            raise Op4Error(f"{path}: matrix '{name}': expected a 2-D array, got shape "
                           f"{a.shape}")
        if not np.issubdtype(a.dtype, np.number) or np.issubdtype(a.dtype, np.timedelta64):
            raise Op4Error(f"{path}: matrix '{name}': expected numbers, got dtype {a.dtype}")
        if not np.all(np.isfinite(a)):
            raise Op4Error(f"{path}: matrix '{name}': non-finite entries cannot be written")
        cplx = np.iscomplexobj(a)
        ntype = (3 if cplx else 1) if precision == "single" else (4 if cplx else 2)
        a = a.astype(_dtype(ntype))
        nrow, ncol = a.shape
        form = 2
        if nrow == ncol:
            form = 6 if np.array_equal(a, a.T) else 1
        out.append((name, a, form, ntype))
    return out


def _columns(a: np.ndarray):
    """(icol, irow, values) of each non-null column, first to last non-zero, 1-based."""
    nz = _nonzero(a)
    for j in range(a.shape[1]):
        idx = np.flatnonzero(nz[:, j])
        if idx.size:
            yield j + 1, int(idx[0]) + 1, a[idx[0]:idx[-1] + 1, j]


def _numbers(v: np.ndarray) -> np.ndarray:
    """Values as real numbers, re and im interleaved for complex."""
    if np.iscomplexobj(v):
        return np.ascontiguousarray(v).view(v.real.dtype)
    return v


def _text_lines(mats, precision: str) -> Iterable[str]:
    perline, width, digits = TEXT_FORMATS[precision]
    fmt = f"1P,{perline}E{width}.{digits}"
    for name, a, form, ntype in mats:
        nrow, ncol = a.shape
        yield f"{ncol:8d}{nrow:8d}{form:8d}{ntype:8d}{name:<8s}{fmt}"
        for icol, irow, v in _columns(a):
            x = _numbers(v).astype(np.float64)
            yield f"{icol:8d}{irow:8d}{x.size:8d}"  # NW: numbers in the column (dense text)
            fields = _fortran_e(x, width, digits)
            for i in range(0, len(fields), perline):
                yield "".join(fields[i:i + perline])
        yield f"{ncol + 1:8d}{1:8d}{1:8d}"
        yield _fortran_e(np.ones(1), width, digits)[0]


def _binary_bytes(mats, endian: str, marker: int) -> Iterable[bytes]:
    mk = struct.Struct(endian + ("i" if marker == 4 else "q"))

    def record(payload: bytes) -> bytes:
        n = mk.pack(len(payload))
        return n + payload + n

    for name, a, form, ntype in mats:
        nrow, ncol = a.shape
        real = np.dtype(endian + ("f8" if _is_double(ntype) else "f4"))
        wpn = 2 if _is_double(ntype) else 1
        yield record(struct.pack(endian + "4i8s", ncol, nrow, form, ntype,
                                 name.ljust(8).encode("ascii")))
        for icol, irow, v in _columns(a):
            x = _numbers(v).astype(real)
            yield record(struct.pack(endian + "3i", icol, irow, x.size * wpn) + x.tobytes())
        yield record(struct.pack(endian + "3i", ncol + 1, 1, 1) + np.ones(1, real).tobytes())


def write_op4(path, matrices, binary: bool = False, precision: str = "double", *,
              endian: str = "little", record_marker: int = 4) -> None:
    """Write matrices to an OP4 file in the dense form Nastran's OUTPUT4 writes.

    Parameters
    ----------
    path : str or os.PathLike
        Destination; written to a temporary name and renamed into place.
    matrices : mapping of str to array_like, or iterable of (str, array_like)
        Names of 1 to 8 printable ASCII characters (pairs may repeat a name);
        arrays 2-D (1-D: one column), real or complex, finite.
    binary : bool
        Fortran unformatted sequential records instead of text.
    precision : {"double", "single"}
        NTYPE 2/4 (text 1P,3E23.16) or 1/3 (text 1P,5E16.9).
    endian : {"little", "big"}
        Byte order of a binary file.
    record_marker : {4, 8}
        Bytes of a binary record's length markers (8: old g77 layout).

    Raises
    ------
    Op4Error
        Bad name, shape, dtype or non-finite value, bad option, or the file
        cannot be written (message names the file).
    """
    if endian not in ("little", "big"):
        raise Op4Error(f"{path}: endian must be 'little' or 'big', got {endian!r}")
    if record_marker not in (4, 8):
        raise Op4Error(f"{path}: record_marker must be 4 or 8, got {record_marker!r}")
    mats = _prepare(path, matrices, precision)
    p = Path(path)
    if not p.parent.is_dir():
        raise Op4Error(f"{path}: folder {p.parent} does not exist")
    tmp = p.with_name(f".{p.name}.{uuid.uuid4().hex}.tmp")
    try:
        if binary:
            with open(tmp, "xb") as fh:
                for chunk in _binary_bytes(mats, "<" if endian == "little" else ">",
                                           record_marker):
                    fh.write(chunk)
        else:
            with open(tmp, "x", encoding="ascii", newline="\n") as fh:
                for line in _text_lines(mats, precision):
                    fh.write(line + "\n")
        os.replace(tmp, p)
    except OSError as exc:
        raise Op4Error(f"{path}: cannot write the OP4 file ({exc})") from exc
    finally:
        if tmp.exists():
            tmp.unlink()
