"""Critical cases of a results file and their correlated loads, incremental and total.

Per output j and side (max, min), the critical case is the ok case with the
largest ``limit_max`` (smallest ``limit_min``): the total load, P_1g added.
Its correlated loads are the values of every output that go with that
critical value, incremental as solved and total with the case's own 1-g
loads (which may differ by mass case and flight condition):

* discrete case: every output at the instant of output j's peak, from
  ``/correlated`` (:mod:`gustloads.correlated`);
* continuous case: +-cov_kj / sigma_j from ``/covariance`` (CS-25.341(b)).

With gust directions in the file (a ``/cases`` column of :data:`DIRECTION_COLUMNS`)
the critical cases are found per direction and over all of them.

Works on a :class:`gustloads.results.Results` in memory; reads no file itself.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass

import numpy as np

from gustloads.correlated import continuous_correlated

DIRECTION_COLUMNS = ("gust_axis", "gust_direction_axis")
"""/cases columns naming a gust's direction (vertical, lateral, an angle), first found."""
ALL_DIRECTIONS = "all"
"""The direction label of the envelope over every direction."""
SIDES = ("max", "min")


@dataclass(frozen=True)
class CriticalCase:
    """The critical case of one output and side, with its correlated loads.

    Attributes
    ----------
    output : int
        Column j of the output whose envelope this case sets.
    side : {"max", "min"}
    direction : str
        :data:`ALL_DIRECTIONS`, or the gust direction the search was limited to.
    index : int
        Row of the case in ``/cases``.
    case_id, kind : str
        Case id; ``discrete`` or ``continuous``.
    incremental : float
        Output j's incremental value: the peak (discrete) or +-rms (continuous).
    total : float
        ``incremental`` plus the case's P_1g of output j (``limit_max`` / ``limit_min``).
    p_1g : ndarray, shape (ny,)
        The case's 1-g loads of every output (zeros if the deck adds none).
    correlated : ndarray, shape (ny,)
        Incremental value of every output that goes with this critical value
        (entry j is ``incremental``); NaN where not stored.
    source : str
        Where ``correlated`` comes from: ``"peak instant"``, ``"covariance"``,
        ``"not stored"``, or ``"not excited"`` (output j is exactly zero on this
        side in every case: the case is the first one and the other correlated
        values are NaN).
    """

    output: int
    side: str
    direction: str
    index: int
    case_id: str
    kind: str
    incremental: float
    total: float
    p_1g: np.ndarray
    correlated: np.ndarray
    source: str

    @property
    def correlated_total(self) -> np.ndarray:
        """Total correlated loads (P_1g added), shape (ny,)."""
        return self.correlated + self.p_1g


@dataclass(frozen=True)
class LoadsEnvelope:
    """Critical cases of every output, side and direction.

    Attributes
    ----------
    outputs, units : tuple of str, length ny
    directions : tuple of str
        :data:`ALL_DIRECTIONS` first, then each direction when the file has several.
    critical : tuple of CriticalCase
        By direction, then output, then side; only outputs with an ok value.
    has_1g : bool
        Whether any case carries a non-zero 1-g load (totals differ from increments).
    n_ok : int
        Ok cases the envelope is over.
    """

    outputs: tuple[str, ...]
    units: tuple[str, ...]
    directions: tuple[str, ...]
    critical: tuple[CriticalCase, ...]
    has_1g: bool
    n_ok: int

    def get(self, output: int, side: str, direction: str = ALL_DIRECTIONS
            ) -> CriticalCase | None:
        """Return the critical case of one output and side, or None."""
        for c in self.critical:
            if c.output == output and c.side == side and c.direction == direction:
                return c
        return None


def _column(r, name):
    v = r.results.get(name)
    return None if v is None else np.asarray(v, float)


def directions_of(r) -> np.ndarray | None:
    """Return the gust direction of every case as strings, or None when the file has none."""
    for name in DIRECTION_COLUMNS:
        if name in r.cases:
            return np.asarray(r.cases[name]).astype(str)
    return None


def loads_envelope(r, outputs=None) -> LoadsEnvelope:
    """Critical cases and correlated loads of a results file in memory.

    Parameters
    ----------
    r : gustloads.results.Results
    outputs : sequence of int, optional
        Output columns to find critical cases for (default: all); the
        correlated loads always cover every output.

    Returns
    -------
    LoadsEnvelope
    """
    ny = len(r.output_names)
    n = r.n_cases
    ok = np.asarray(r.cases["status"]).astype(str) == "ok"
    kind = np.asarray(r.cases["gust_kind"]).astype(str)
    ids = np.asarray(r.cases["id"]).astype(str)
    p1g = _column(r, "p_1g")
    p1g = np.zeros((n, ny)) if p1g is None else np.nan_to_num(p1g)
    disc = kind == "discrete"
    inc = {"max": np.where(disc[:, None], _column(r, "peak_max"), _column(r, "rms")),
           "min": np.where(disc[:, None], _column(r, "peak_min"), -_column(r, "rms"))}
    tot = {}
    for side in SIDES:
        lim = _column(r, f"limit_{side}")
        tot[side] = inc[side] + p1g if lim is None else lim
    dirs = directions_of(r)
    labels = [ALL_DIRECTIONS]
    if dirs is not None and len(set(dirs[ok])) > 1:
        labels += sorted(set(dirs[ok]))
    cols = range(ny) if outputs is None else outputs
    cov_rows = {int(i): k for k, i in enumerate(r.covariance_index)}
    found = []
    for d in labels:
        mask = ok if d == ALL_DIRECTIONS else ok & (dirs == d)
        for j in cols:
            for side in SIDES:
                col = np.where(mask, tot[side][:, j], np.nan)
                if not np.isfinite(col).any():
                    continue
                # ties: the first case in deck order
                i = int(np.nanargmax(col) if side == "max" else np.nanargmin(col))
                corr, src = _correlated(r, i, j, side, disc[i], cov_rows, ny)
                if inc[side][i, j] == 0.0:
                    # the extreme is exactly zero: no case excites the output on this side
                    # (a lateral output under vertical gusts); the case is only the first
                    # one, and the instant of a zero "peak" has no loads that go with it
                    corr, src = np.full(ny, np.nan), "not excited"
                    corr[j] = 0.0
                found.append(CriticalCase(
                    output=j, side=side, direction=d, index=i, case_id=str(ids[i]),
                    kind=str(kind[i]), incremental=float(inc[side][i, j]),
                    total=float(tot[side][i, j]), p_1g=p1g[i].copy(), correlated=corr,
                    source=src))
    return LoadsEnvelope(outputs=tuple(r.output_names), units=tuple(r.output_units),
                         directions=tuple(labels), critical=tuple(found),
                         has_1g=bool(np.any(p1g[ok] != 0)), n_ok=int(ok.sum()))


def _correlated(r, i, j, side, discrete, cov_rows, ny):
    if discrete:
        got = r.correlated_of(i)
        if got is None:
            return np.full(ny, np.nan), "not stored"
        return np.array(got[0 if side == "max" else 1][j], float), "peak instant"
    k = cov_rows.get(i)
    if k is None or r.covariance is None:
        return np.full(ny, np.nan), "not stored"
    at_max, at_min = continuous_correlated(r.covariance[k])
    return np.array((at_max if side == "max" else at_min)[j], float), "covariance"


# --------------------------------------------------------------------------- formats

def _fmt(v: float) -> str:
    return "-" if not math.isfinite(v) else f"{v:.6g}"


def _basis(env: LoadsEnvelope) -> str:
    return ("total = incremental + 1-g load" if env.has_1g
            else "total = incremental (no 1-g load in this file)")


def table_text(env: LoadsEnvelope, columns=None, direction: str | None = None) -> str:
    """Return the envelope as text: per direction, one line per output and side.

    Parameters
    ----------
    env : LoadsEnvelope
    columns : sequence of int, optional
        Correlated outputs to show (default: every output).
    direction : str, optional
        Only this direction (default: every one).

    Returns
    -------
    str
    """
    cols = list(range(len(env.outputs))) if columns is None else list(columns)
    lines = [f"envelope over {env.n_ok} ok cases; critical = largest total max / smallest "
             f"total min; {_basis(env)}; correlated loads are incremental (add the case's "
             f"1-g loads for totals)"]
    for d in env.directions:
        if direction is not None and d != direction:
            continue
        rows = [c for c in env.critical if c.direction == d]
        if not rows:
            continue
        if len(env.directions) > 1:
            lines.append(f"direction: {d}")
        header = ["output", "side", "total", "incremental", "1-g", "case", "kind"] + [
            f"{env.outputs[k]} incr." for k in cols]
        body = [[f"{env.outputs[c.output]} [{env.units[c.output]}]", c.side, _fmt(c.total),
                 _fmt(c.incremental), _fmt(float(c.p_1g[c.output])), c.case_id,
                 c.source if c.source == "not excited" else c.kind]
                + [_fmt(float(c.correlated[k])) for k in cols] for c in rows]
        widths = [max(len(x[i]) for x in [header, *body]) for i in range(len(header))]
        for row in [header, *body]:
            lines.append("  " + "  ".join(x.ljust(w) for x, w in zip(row, widths)).rstrip())
    return "\n".join(lines)


def csv_text(env: LoadsEnvelope) -> str:
    """One row per critical case and output; every correlated output as columns.

    Columns: direction, output, unit, side, case_id, gust_kind, total, incremental,
    p_1g, correlated_source, then ``<output> incremental [unit]`` and
    ``<output> total [unit]`` for every output.
    """
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["direction", "output", "unit", "side", "case_id", "gust_kind",
                "total", "incremental", "p_1g", "correlated_source"]
               + [f"{n} incremental [{u}]" for n, u in zip(env.outputs, env.units)]
               + [f"{n} total [{u}]" for n, u in zip(env.outputs, env.units)])
    for c in env.critical:
        w.writerow([c.direction, env.outputs[c.output], env.units[c.output], c.side, c.case_id,
                    c.kind, repr(c.total), repr(c.incremental), repr(float(c.p_1g[c.output])),
                    c.source] + [repr(float(v)) for v in c.correlated]
                   + [repr(float(v)) for v in c.correlated_total])
    return buf.getvalue()


def as_json(env: LoadsEnvelope) -> dict:
    """Return the envelope as JSON-ready data (NaN as null)."""
    def num(v):
        v = float(v)
        return v if math.isfinite(v) else None

    return {
        "outputs": [{"name": n, "unit": u} for n, u in zip(env.outputs, env.units)],
        "basis": _basis(env), "n_ok": env.n_ok, "directions": list(env.directions),
        "critical": [{
            "direction": c.direction, "output": env.outputs[c.output], "side": c.side,
            "case_id": c.case_id, "gust_kind": c.kind, "total": num(c.total),
            "incremental": num(c.incremental), "p_1g": num(c.p_1g[c.output]),
            "correlated_source": c.source,
            "correlated_incremental": {n: num(v) for n, v in zip(env.outputs, c.correlated)},
            "correlated_total": {n: num(v) for n, v in zip(env.outputs, c.correlated_total)},
        } for c in env.critical]}


def json_text(env: LoadsEnvelope) -> str:
    """:func:`as_json` as indented text."""
    return json.dumps(as_json(env), indent=2)
