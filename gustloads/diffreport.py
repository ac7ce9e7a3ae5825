"""A regression diff worth reading: what moved most, first (``gustloads diff``).

Built on :func:`gustloads.compare.compare`, the one comparison core, which
decides what differs (results, covariances, correlated loads, case
parameters, statuses, errors, warnings, outputs and units, provenance):
per-output largest changes over every shared case, the values beyond
tolerance sorted by relative change, every other difference by kind, the
envelope change, and the provenance of both files with a warning when deck,
model, version or code (where both files record it) differ.

The relative change of a pair is ``|a - b| / max(|a|, |b|)`` (0 for two
zeros, never infinite); whether a value *differs* is the tolerance rule of
:func:`~gustloads.compare.compare`, ``|a - b| > atol + rtol |b|`` (for correlated
loads and covariances, of the larger of |b| and their load's own peak or rms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PROVENANCE = (("deck", "deck_sha256"), ("model", "model_sha256"), ("model name", "model_name"),
              ("version", "generated_by"), ("code", "code_sha256"), ("deck file", "deck_file"))
"""(label, root attribute) compared between the two files; the first five warn (the code
only where both files record it: older files do not)."""
_WARN_ON = ("deck_sha256", "model_sha256", "model_name", "generated_by", "code_sha256")


def relative_change(a, b) -> np.ndarray:
    """Return ``|a - b| / max(|a|, |b|)``, 0 where both are 0, NaN where either is NaN."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.maximum(np.abs(a), np.abs(b))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(scale > 0, np.abs(a - b) / np.where(scale > 0, scale, 1.0), 0.0)


@dataclass(frozen=True)
class OutputChange:
    """The largest change of one output over every shared case and compared quantity.

    Attributes
    ----------
    output, unit : str
    max_rel, max_abs : float
        Largest relative and absolute change (NaN when nothing is comparable).
    rel_quantity, rel_case : str
        Where the largest relative change is.
    n_beyond : int
        Values of this output beyond tolerance.
    """

    output: str
    unit: str
    max_rel: float
    max_abs: float
    rel_quantity: str
    rel_case: str
    n_beyond: int


@dataclass(frozen=True)
class ValueChange:
    """One value beyond tolerance, with its change."""

    case: str
    output: str
    quantity: str
    a: float
    b: float
    abs: float
    rel: float


@dataclass(frozen=True)
class EnvelopeChange:
    """Envelope (max of limit_max, min of limit_min, ok cases) of one output in A and B."""

    output: str
    max_a: float
    max_b: float
    max_rel: float
    max_case_a: str
    max_case_b: str
    min_a: float
    min_b: float
    min_rel: float
    min_case_a: str
    min_case_b: str


@dataclass(frozen=True)
class DiffReport:
    """Everything ``gustloads diff`` prints; ``bool(report)`` is True when A and B differ.

    Attributes
    ----------
    a, b : str
        The two files.
    rtol, atol : float
    provenance : tuple of (label, value A, value B)
    provenance_warnings : tuple of str
    outputs : tuple of OutputChange
        Largest relative change first.
    values : tuple of ValueChange
        Every value beyond tolerance, largest relative change first.
    other : tuple of (what, count, first items)
        Differences that are not an output's value, by kind: provenance attributes,
        outputs and units, cases or columns in one file only, statuses, errors,
        warnings and case parameters (each item names the case and, for statuses
        and parameters, the two values).
    envelope : tuple of EnvelopeChange
    n_differences : int
        Every difference :func:`~gustloads.compare.compare` reports
        (``len(values)`` + the counts of ``other``).
    """

    a: str
    b: str
    rtol: float
    atol: float
    provenance: tuple
    provenance_warnings: tuple[str, ...]
    outputs: tuple[OutputChange, ...]
    values: tuple[ValueChange, ...]
    other: tuple
    envelope: tuple[EnvelopeChange, ...]
    n_differences: int

    def __bool__(self) -> bool:
        """Tell whether anything differs beyond tolerance."""
        return self.n_differences > 0

    def as_dict(self, top: int | None = None) -> dict:
        """JSON-ready data (docs/cli-json.md); ``top`` values beyond tolerance (None: all)."""
        shown = self.values if top is None else self.values[:top]
        return {
            "a": self.a, "b": self.b, "rtol": self.rtol, "atol": self.atol,
            "different": bool(self), "n_differences": self.n_differences,
            "provenance": {"fields": [{"name": n, "a": x, "b": y, "same": x == y}
                                      for n, x, y in self.provenance],
                           "warnings": list(self.provenance_warnings)},
            "outputs": [vars(o) for o in self.outputs],
            "envelope": [vars(e) for e in self.envelope],
            "n_values_beyond": len(self.values),
            "values": [vars(v) for v in shown],
            "other": [{"what": w, "count": n, "first": list(first)} for w, n, first in self.other],
        }


def _env(path):
    from gustloads.postprocess import envelope

    try:
        return envelope(path)
    except Exception:  # an envelope needs ok cases; a diff must still report the rest
        return None


def diff_report(path_a, path_b, rtol: float = 1e-9, atol: float = 0.0) -> DiffReport:
    """Compare two results files (see the module docstring).

    Parameters
    ----------
    path_a, path_b : str or os.PathLike
        A is the new file, B the reference (``rtol`` scales |b|).
    rtol, atol : float
        Tolerances, >= 0.

    Raises
    ------
    ValueError
        A negative or non-finite tolerance.
    ResultsError
        A file that cannot be read.
    """
    from gustloads.compare import compare
    from gustloads.results import RESULT_UNITS, read_results

    for name, v in (("rtol", rtol), ("atol", atol)):
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {v}")
    ra, rb = read_results(path_a), read_results(path_b)
    changes = compare(ra, rb, rtol=rtol, atol=atol)
    compared = tuple(RESULT_UNITS)

    prov = tuple((label, str(ra.attrs.get(key, "")), str(rb.attrs.get(key, "")))
                 for label, key in PROVENANCE)
    warns = tuple(f"the files differ in {label}: {x!r} (A) vs {y!r} (B)"
                  for (label, x, y), (_, key) in zip(prov, PROVENANCE, strict=True)
                  if key in _WARN_ON and x != y and (key != "code_sha256" or (x and y)))

    ia = {str(k): i for i, k in enumerate(ra.cases["id"])}
    ib = {str(k): i for i, k in enumerate(rb.cases["id"])}
    shared = sorted(ia.keys() & ib.keys(), key=lambda c: ia[c])
    names_b = list(rb.output_names)
    common = [n for n in ra.output_names if n in names_b]
    units = dict(zip(ra.output_names, ra.output_units, strict=True))
    rows_a = np.array([ia[c] for c in shared], dtype=int)
    rows_b = np.array([ib[c] for c in shared], dtype=int)

    values, other_items = [], {}
    for c in changes:
        value = _value_quantity(c)
        if value is not None:
            values.append(ValueChange(c.case, c.item, value, float(c.a), float(c.b),
                                      float(abs(c.a - c.b)), float(relative_change(c.a, c.b))))
            continue
        what, label = _other(c)
        entry = other_items.setdefault(what, [0, []])
        entry[0] += 1
        if len(entry[1]) < 5:
            entry[1].append(label)
    # NaN against a number (a case that newly fails to give a value) ranks first
    values.sort(key=lambda v: (-(np.inf if np.isnan(v.rel) else v.rel), v.case, v.output))
    beyond = {}
    for v in values:
        beyond[v.output] = beyond.get(v.output, 0) + 1

    outputs = []
    for n in common:
        ja, jb = list(ra.output_names).index(n), names_b.index(n)
        best = (np.nan, np.nan, "", "")
        for q in compared:
            if q not in ra.results or q not in rb.results or not shared:
                continue
            va, vb = ra.results[q][rows_a, ja], rb.results[q][rows_b, jb]
            rel = relative_change(va, vb)
            ab = np.abs(va - vb)
            if np.any(np.isfinite(rel)):
                k = int(np.nanargmax(rel))
                if not rel[k] <= best[0]:  # also replaces the initial NaN
                    # no place to show for an output that did not move at all
                    best = (float(rel[k]), best[1], q if rel[k] > 0 else "",
                            shared[k] if rel[k] > 0 else "")
            if np.any(np.isfinite(ab)):
                m = float(np.nanmax(ab))
                if not m <= best[1]:
                    best = (best[0], m, best[2], best[3])
        outputs.append(OutputChange(n, units.get(n, ""), best[0], best[1], best[2], best[3],
                                    beyond.get(n, 0)))
    outputs.sort(key=lambda o: (-(o.max_rel if np.isfinite(o.max_rel) else -1.0),
                                -beyond.get(o.output, 0)))

    env = []
    ea, eb = _env(path_a), _env(path_b)
    if ea is not None and eb is not None:
        for j, n in enumerate(ea.outputs):
            if n not in eb.outputs:
                continue
            k = eb.outputs.index(n)
            env.append(EnvelopeChange(
                n, float(ea.max[j]), float(eb.max[k]), float(relative_change(ea.max[j],
                                                                             eb.max[k])),
                ea.max_case[j], eb.max_case[k], float(ea.min[j]), float(eb.min[k]),
                float(relative_change(ea.min[j], eb.min[k])), ea.min_case[j], eb.min_case[k]))
    other = tuple((w, n, tuple(first)) for w, (n, first) in other_items.items())
    return DiffReport(str(path_a), str(path_b), float(rtol), float(atol), prov, warns,
                      tuple(outputs), tuple(values), other, tuple(env), len(changes))


def _value_quantity(c) -> str | None:
    """Return the quantity shown for a change of an output's value, else None."""
    if not (isinstance(c.a, float) and isinstance(c.b, float)) or not c.item:
        return None
    if c.kind == "result":
        return c.quantity
    if c.kind in ("covariance", "correlated"):
        return f"{c.kind} {c.quantity}"
    return None


def _other(c) -> tuple[str, str]:
    """Return (what, item) of a change that is not an output's value (:attr:`DiffReport.other`)."""
    if c.kind == "provenance":
        return "provenance (root attributes)", c.item
    if c.kind == "outputs":
        return f"outputs: {c.quantity}", c.item
    if c.kind == "cases":
        return (c.item, c.case) if c.case else (f"/cases {c.quantity}", c.item)
    if c.kind in ("status", "parameter"):
        what = "status" if c.kind == "status" else f"case parameter {c.item}"
        return what, f"{c.case}: {c.a} -> {c.b}"
    if c.kind in ("covariance", "correlated"):  # present on one side only
        return c.quantity, c.case
    return {"error": "error text", "warnings": "warnings"}.get(c.kind, c.kind), c.case


def report_lines(r: DiffReport, top: int | None = 20) -> list[str]:
    """Return the human report: provenance, outputs, envelope, then the values.

    ``top`` values beyond tolerance are listed (None: all).
    """
    g = "{:.4g}".format
    out = ["provenance (A | B):"]
    for label, x, y in r.provenance:
        x, y = x or "(not recorded)", y or "(not recorded)"  # an older file's missing one
        out.append(f"  {label:<10} {x}" + ("  (same)" if x == y else f"  |  {y}"))
    out += [f"warning: {w}" for w in r.provenance_warnings]
    out.append("quantities: peak_max, peak_min, rms and a_bar are incremental loads; "
               "limit_max and limit_min are total (the case's 1-g load added); p_1g is the "
               "1-g load")
    out.append(f"outputs, largest relative change first (|a-b|/max(|a|,|b|); beyond "
               f"rtol={r.rtol:g}, atol={r.atol:g}):")
    if r.outputs and not any(o.rel_quantity or o.max_rel == 0 for o in r.outputs):
        out.append("  (no case id in both files: nothing to compare case by case)")
    elif r.outputs:
        w = max(len(o.output) for o in r.outputs)
        out.append(f"  {'output':<{w}}  {'max rel':>10}  {'max abs':>10}  {'beyond':>7}  "
                   f"where (quantity, case)")
        for o in r.outputs:
            out.append(f"  {o.output:<{w}}  {g(o.max_rel):>10}  {g(o.max_abs):>10}  "
                       f"{o.n_beyond:>7}  {o.rel_quantity} {o.rel_case}".rstrip())
    if r.envelope:
        out.append("envelope of the total loads (incremental + the case's 1-g load; ok cases; "
                   "A -> B):")
        for e in r.envelope:
            out.append(f"  {e.output}: max {g(e.max_a)} -> {g(e.max_b)} (rel {g(e.max_rel)})"
                       + ("" if e.max_case_a == e.max_case_b else
                          f" critical {e.max_case_a} -> {e.max_case_b}")
                       + f"; min {g(e.min_a)} -> {g(e.min_b)} (rel {g(e.min_rel)})"
                       + ("" if e.min_case_a == e.min_case_b else
                          f" critical {e.min_case_a} -> {e.min_case_b}"))
    for what, n, first in r.other:
        more = ", ..." if n > len(first) else ""
        out.append(f"{what}: {n}" + (f" ({', '.join(first)}{more})" if any(first) else ""))
    if r.values:
        shown = r.values if top is None else r.values[:top]
        out.append(f"values beyond tolerance, largest relative change first ({len(shown)} of "
                   f"{len(r.values)}" + ("" if len(shown) == len(r.values) else
                                         "; --all lists every one") + "):")
        for v in shown:
            out.append(f"  rel {g(v.rel):>10}  abs {g(v.abs):>10}  {v.case}  {v.output}  "
                       f"{v.quantity}: {v.a:.10g} -> {v.b:.10g}")
    out.append(f"{r.n_differences} differences" if r else
               f"no differences (rtol={r.rtol:g}, atol={r.atol:g})")
    return out
