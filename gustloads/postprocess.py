"""Post-processing of results files: envelopes and case-by-case regression diffs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gustloads.results import RESULT_UNITS, read_results, read_timeseries, write_envelope

COMPARED = tuple(RESULT_UNITS)


@dataclass(frozen=True)
class Envelope:
    """Extreme total loads over all ok cases.

    Attributes
    ----------
    outputs, units : tuple of str, length ny
    max, min : ndarray, shape (ny,)
        Largest ``limit_max`` and smallest ``limit_min`` (P_1g included when
        the deck adds it), NaN where no ok case has a value.
    max_case, min_case : tuple of str
        The critical case ids ("" where none).
    max_correlated, min_correlated : ndarray, shape (ny, ny)
        Row j: every output's incremental value that goes with output j's
        critical value: at the instant of its peak for a discrete case (NaN
        unless that case's time history was kept for all outputs,
        ``--keep-time``); cov_kj / sigma_j (times the sign) for a continuous
        case, from the stored output covariance.
    """

    outputs: tuple[str, ...]
    units: tuple[str, ...]
    max: np.ndarray
    min: np.ndarray
    max_case: tuple[str, ...]
    min_case: tuple[str, ...]
    max_correlated: np.ndarray | None = None
    min_correlated: np.ndarray | None = None


def envelope(path) -> Envelope:
    """Per-output envelope of a results file (ok cases only)."""
    r = read_results(path)
    ok = np.asarray(r.cases["status"]).astype(str) == "ok"
    ids = np.asarray(r.cases["id"]).astype(str)
    hi = np.where(ok[:, None], r.results["limit_max"], np.nan)
    lo = np.where(ok[:, None], r.results["limit_min"], np.nan)
    ny = len(r.output_names)
    rows = {"max": [_critical(hi[:, j], True) for j in range(ny)],
            "min": [_critical(lo[:, j], False) for j in range(ny)]}
    histories: dict = {}  # a case's kept time history, read once
    corr = {}
    for label, tkey in (("max", "t_peak_max"), ("min", "t_peak_min")):
        m = np.full((ny, ny), np.nan)
        for j, i in enumerate(rows[label]):
            if i < 0:
                continue
            cov = r.covariance_of(i)
            if cov is not None:
                # continuous: the loads that go with +-sigma_j of output j, cov_kj / sigma_j
                # (CS-25.341(b) correlated loads; the same sign as output j's increment)
                sj = np.sqrt(cov[j, j])
                if np.isfinite(sj) and sj > 0:
                    m[j] = (1.0 if label == "max" else -1.0) * cov[:, j] / sj
                continue
            if i not in histories:
                histories[i] = _history(path, i, r.output_names)
            hist = histories[i]
            t_star = r.results[tkey][i, j]
            if hist is not None and np.isfinite(t_star):
                t, y = hist
                m[j] = [np.interp(t_star, t, y[:, k]) for k in range(ny)]
        corr[label] = m

    def values(col, picks):
        return np.array([col[i, j] if i >= 0 else np.nan for j, i in enumerate(picks)])

    def cases(picks):
        return tuple(ids[i] if i >= 0 else "" for i in picks)

    return Envelope(tuple(r.output_names), tuple(r.output_units), values(hi, rows["max"]),
                    values(lo, rows["min"]), cases(rows["max"]), cases(rows["min"]),
                    corr["max"], corr["min"])


def _critical(col: np.ndarray, largest: bool) -> int:
    """Row of the largest (smallest) non-NaN value of ``col``, -1 when all are NaN."""
    if np.all(np.isnan(col)):
        return -1
    return int(np.nanargmax(col) if largest else np.nanargmin(col))


def _history(path, index: int, names) -> tuple[np.ndarray, np.ndarray] | None:
    """A kept discrete time history of case ``index`` with every output, or None."""
    ts = read_timeseries(path, index)
    if ts is None or ts["kind"] != "time" or ts["outputs"] != list(names):
        return None
    return ts["x"], ts["y"]


def store_envelope(path, env: Envelope) -> None:
    """Write ``/envelope`` (max, min, max_case, min_case) into a complete results file."""
    write_envelope(path, max=env.max, min=env.min, max_case=env.max_case,
                   min_case=env.min_case, max_correlated=env.max_correlated,
                   min_correlated=env.min_correlated)


@dataclass(frozen=True)
class Difference:
    """One value that moved beyond tolerance (or a case present on one side only)."""

    case: str
    output: str
    quantity: str
    a: float
    b: float


def diff(path_a, path_b, rtol: float = 1e-9, atol: float = 0.0) -> list[Difference]:
    """Compare two results files case by case (matched by id) and output by output.

    A value differs when |a - b| > atol + rtol |b|; NaN equals NaN. A status
    change, a case or an output present in one file only is a difference too.
    """
    a, b = read_results(path_a), read_results(path_b)
    out: list[Difference] = []
    ia = {str(k): i for i, k in enumerate(a.cases["id"])}
    ib = {str(k): i for i, k in enumerate(b.cases["id"])}
    for cid in ia.keys() - ib.keys():
        out.append(Difference(cid, "", "case only in A", np.nan, np.nan))
    for cid in ib.keys() - ia.keys():
        out.append(Difference(cid, "", "case only in B", np.nan, np.nan))
    names_b = list(b.output_names)
    for name in set(a.output_names) ^ set(b.output_names):
        out.append(Difference("", name, "output only in one file", np.nan, np.nan))
    common = [n for n in a.output_names if n in names_b]
    ja = [list(a.output_names).index(n) for n in common]
    jb = [names_b.index(n) for n in common]
    shared = sorted(ia.keys() & ib.keys(), key=lambda c: ia[c])
    rows_a = np.array([ia[c] for c in shared], dtype=int)
    rows_b = np.array([ib[c] for c in shared], dtype=int)
    sa, sb = np.asarray(a.cases["status"]).astype(str), np.asarray(b.cases["status"]).astype(str)
    for c, i, k in zip(shared, rows_a, rows_b):
        if sa[i] != sb[k]:
            out.append(Difference(c, "", f"status {sa[i]} -> {sb[k]}", np.nan, np.nan))
    for q in COMPARED:
        if q not in a.results or q not in b.results or not shared:
            continue
        va = a.results[q][np.ix_(rows_a, ja)]
        vb = b.results[q][np.ix_(rows_b, jb)]
        both_nan = np.isnan(va) & np.isnan(vb)
        with np.errstate(invalid="ignore"):
            bad = ~both_nan & ~(np.abs(va - vb) <= atol + rtol * np.abs(vb))
        for i, j in zip(*np.nonzero(bad)):
            out.append(Difference(shared[i], common[j], q, float(va[i, j]), float(vb[i, j])))
    return out
