"""Everything two results files differ in: the comparison core of ``gustloads diff``.

:func:`compare` matches cases by id and outputs by name and reports, as
:class:`Change` records, every difference in the results, the output
covariances, the case parameters, statuses, errors and warnings, the
outputs and units, the correlated loads of discrete cases, and the provenance (root
attributes). Presentation is the
caller's (the CLI prints and counts them).

Not compared, on purpose: ``created`` (every run has its own), the checksum
attributes (they differ whenever anything else does, which is reported),
``code_sha256`` (which code made each file: new code with the same numbers is no
difference; ``gustloads diff`` shows both digests and warns when they differ), and
``n_frf`` (bookkeeping of which case of a group was charged with the
frequency responses; it changes with the job split of a resume, not with any
result).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gustloads.results import Results, read_results
from gustloads.warnsummary import same_warnings

KINDS = ("provenance", "outputs", "cases", "status", "error", "warnings", "parameter",
         "result", "covariance", "correlated")
"""Values of :attr:`Change.kind`."""

UNCOMPARED_ATTRS = frozenset({"created", "content_sha256", "content_sha256_scheme",
                              "code_sha256"})
UNCOMPARED_COLUMNS = frozenset({"id", "n_frf"})
TEXT_LIMIT = 80
"""Longer text values (a deck's text) are reported by their length, not their content."""


@dataclass(frozen=True)
class Change:
    """One difference between files A and B.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    case : str
        Case id ("" for file-level changes).
    item : str
        Output name (result, covariance), column (parameter), attribute
        (provenance), or what is missing ("case only in A" ...).
    quantity : str
        The results dataset (result), ``"output_i,output_j"`` (covariance), or "".
    a, b : float or str
        The values in A and B (NaN or "" when absent).
    """

    kind: str
    case: str
    item: str
    quantity: str
    a: float | str
    b: float | str


def _text(v) -> str:
    s = str(v)
    return s if len(s) <= TEXT_LIMIT else f"<{len(s)} characters>"


def _close(va: np.ndarray, vb: np.ndarray, rtol: float, atol: float,
           scale: np.ndarray | float = 0.0) -> np.ndarray:
    """Elementwise: equal within |a - b| <= atol + rtol max(|b|, scale), NaN equal to NaN.

    ``scale`` (broadcast against the values): the magnitude the values' accuracy is
    relative to where it is not their own (a correlated value or a covariance near
    zero is only as accurate as its load's peak or rms), 0 elsewhere.
    """
    va, vb = np.asarray(va, np.float64), np.asarray(vb, np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        near = np.abs(va - vb) <= atol + rtol * np.maximum(np.abs(vb), scale)
    return near | (np.isnan(va) & np.isnan(vb)) | (va == vb)


def _load_scale(mb_max: np.ndarray, mb_min: np.ndarray) -> np.ndarray:
    """Return the loads' own peak magnitudes of a case, shape (1, m): B's diagonals.

    Column q of a correlated matrix holds load q at each output's peak; its diagonal
    entry is load q at its own peak (max side) or trough (min side).
    """
    with np.errstate(invalid="ignore"):
        s = np.fmax(np.abs(np.diagonal(mb_max)), np.abs(np.diagonal(mb_min)))
    return np.nan_to_num(s, nan=0.0)[None, :]


def compare(a: Results, b: Results, rtol: float = 1e-9, atol: float = 0.0) -> list[Change]:
    """Every difference between two results files in memory.

    Parameters
    ----------
    a, b : Results
    rtol, atol : float
        Numbers (results, numeric case parameters) differ when
        |a - b| > atol + rtol |b|; NaN equals NaN. A correlated value (load q
        at another output's peak) differs when |a - b| > atol + rtol max(|b|,
        s_q), s_q the larger of load q's own peak and trough in B's case; a
        covariance entry C_pq when |a - b| > atol + rtol max(|b|, sqrt(C_pp
        C_qq)) of B's: values near zero are only as accurate as their loads'
        peaks or rms, so round-off there is not a change. Strings and integers
        (statuses, errors, warnings, counts, provenance) must be equal.

    Returns
    -------
    list of Change
        File-level changes first (provenance, outputs, cases on one side),
        then per case in A's order: status, error, warnings, parameters,
        results, covariance.
    """
    out: list[Change] = []
    for key in sorted((a.attrs.keys() | b.attrs.keys()) - UNCOMPARED_ATTRS):
        va, vb = a.attrs.get(key, ""), b.attrs.get(key, "")
        if va != vb:
            out.append(Change("provenance", "", key, "", _text(va), _text(vb)))

    names_a, names_b = list(a.output_names), list(b.output_names)
    for n in names_a:
        if n not in names_b:
            out.append(Change("outputs", "", n, "output only in A", n, ""))
    for n in names_b:
        if n not in names_a:
            out.append(Change("outputs", "", n, "output only in B", "", n))
    common = [n for n in names_a if n in names_b]
    ja = np.array([names_a.index(n) for n in common], int)
    jb = np.array([names_b.index(n) for n in common], int)
    units_a = dict(zip(names_a, a.output_units, strict=True))
    units_b = dict(zip(names_b, b.output_units, strict=True))
    for n in common:
        if units_a[n] != units_b[n]:
            out.append(Change("outputs", "", n, "unit", units_a[n], units_b[n]))

    ids_a = [str(c) for c in a.cases["id"]]
    ids_b = [str(c) for c in b.cases["id"]]
    ib = {c: i for i, c in enumerate(ids_b)}
    ia = {c: i for i, c in enumerate(ids_a)}
    for c in ids_a:
        if c not in ib:
            out.append(Change("cases", c, "case only in A", "", c, ""))
    for c in ids_b:
        if c not in ia:
            out.append(Change("cases", c, "case only in B", "", "", c))
    shared = [c for c in ids_a if c in ib]
    ra = np.array([ia[c] for c in shared], int)
    rb = np.array([ib[c] for c in shared], int)
    per_case: dict[str, list[Change]] = {c: [] for c in shared}

    columns = [n for n in a.cases if n in b.cases and n not in UNCOMPARED_COLUMNS]
    for n in sorted((a.cases.keys() ^ b.cases.keys()) - UNCOMPARED_COLUMNS):
        out.append(Change("cases", "", n, "column only in " + ("A" if n in a.cases else "B"),
                          "", ""))
    kind_of = {"status": "status", "error": "error", "warnings": "warnings"}
    for n in columns:
        ca, cb = np.asarray(a.cases[n])[ra], np.asarray(b.cases[n])[rb]
        numeric = ca.dtype.kind in "fc" and cb.dtype.kind in "fc"
        if numeric:
            same = _close(ca, cb, rtol, atol)
        elif n == "warnings":  # the separator between messages changed on 2026-12-18
            same = np.array([same_warnings(str(x), str(y)) for x, y in zip(ca, cb, strict=True)],
                            bool)
        else:
            same = ca.astype(str) == cb.astype(str)
        for i in np.flatnonzero(~same):
            va, vb = (float(ca[i]), float(cb[i])) if numeric else (_text(ca[i]), _text(cb[i]))
            per_case[shared[i]].append(Change(kind_of.get(n, "parameter"), shared[i], n, "",
                                              va, vb))

    if shared and common:
        for q in [q for q in a.results if q in b.results]:
            va = a.results[q][np.ix_(ra, ja)]
            vb = b.results[q][np.ix_(rb, jb)]
            for i, j in zip(*np.nonzero(~_close(va, vb, rtol, atol)), strict=True):
                per_case[shared[i]].append(Change("result", shared[i], common[j], q,
                                                  float(va[i, j]), float(vb[i, j])))
        for q in sorted(a.results.keys() ^ b.results.keys()):
            out.append(Change("outputs", "", q, "results dataset only in " + (
                "A" if q in a.results else "B"), "", ""))

    _compare_covariance(a, b, shared, ra, rb, ja, jb, common, rtol, atol, per_case)
    _compare_correlated(a, b, shared, ra, rb, ja, jb, common, rtol, atol, per_case)
    for c in shared:
        out.extend(per_case[c])
    return out


def _compare_covariance(a, b, shared, ra, rb, ja, jb, common, rtol, atol, per_case) -> None:
    ka = {int(i): k for k, i in enumerate(a.covariance_index)}
    kb = {int(i): k for k, i in enumerate(b.covariance_index)}
    for c, i, k in zip(shared, ra.tolist(), rb.tolist(), strict=True):
        has_a, has_b = i in ka and a.covariance is not None, k in kb and b.covariance is not None
        if not (has_a or has_b):
            continue
        if has_a != has_b:
            per_case[c].append(Change("covariance", c, "", "covariance only in " + (
                "A" if has_a else "B"), "", ""))
            continue
        ma = a.covariance[ka[i]][np.ix_(ja, ja)]
        mb = b.covariance[kb[k]][np.ix_(jb, jb)]
        d = np.sqrt(np.abs(np.diagonal(mb)))
        bad = ~_close(ma, mb, rtol, atol, np.nan_to_num(np.outer(d, d), nan=0.0))
        for p, q in zip(*np.nonzero(np.triu(bad)), strict=True):  # symmetric: i <= j
            per_case[c].append(Change("covariance", c, common[p], f"{common[p]},{common[q]}",
                                      float(ma[p, q]), float(mb[p, q])))


def _compare_correlated(a, b, shared, ra, rb, ja, jb, common, rtol, atol, per_case) -> None:
    """/correlated: each discrete case's loads at every output's peak (rows), both sides."""
    for c, i, k in zip(shared, ra.tolist(), rb.tolist(), strict=True):
        va, vb = a.correlated_of(i), b.correlated_of(k)
        if va is None and vb is None:
            continue
        if (va is None) != (vb is None):
            per_case[c].append(Change("correlated", c, "", "correlated only in " + (
                "A" if va is not None else "B"), "", ""))
            continue
        scale = _load_scale(vb[0][np.ix_(jb, jb)], vb[1][np.ix_(jb, jb)])
        for side, ma, mb in (("max", va[0], vb[0]), ("min", va[1], vb[1])):
            ma, mb = ma[np.ix_(ja, ja)], mb[np.ix_(jb, jb)]
            for p, q in zip(*np.nonzero(~_close(ma, mb, rtol, atol, scale)), strict=True):
                per_case[c].append(Change("correlated", c, common[p],
                                          f"{side}: {common[q]} at {common[p]}",
                                          float(ma[p, q]), float(mb[p, q])))


def compare_files(path_a, path_b, rtol: float = 1e-9, atol: float = 0.0) -> list[Change]:
    """:func:`compare` of two files (each read and verified by :func:`read_results`)."""
    return compare(read_results(path_a), read_results(path_b), rtol=rtol, atol=atol)
