"""A self-contained HTML report of a results file (``gustloads report``).

One file, readable offline: images are PNGs embedded as base64 ``data:``
URIs, the style sheet is inline, there is no script and no external link.
Sections: provenance (deck, model, version, checksums), run summary with
warnings by kind, the envelope per direction, the critical cases with their
correlated loads, potatoes over the whole sweep for chosen output pairs,
time histories of the critical discrete cases (re-solved for the report
only, nothing is written to the results file) and PSDs of the critical
continuous cases.

Every load is labelled incremental or total (1 g added); the 1-g loads are
the case's own (``/results/p_1g``), which may differ by mass case and
flight condition.
"""

from __future__ import annotations

import base64
import html
import io
import math
import re
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gustloads.correlated import convex_hull, ellipse, hull_contains, pairs
from gustloads.critical import ALL_DIRECTIONS, LoadsEnvelope, loads_envelope
from gustloads.errors import DeckError, ResultsError
from gustloads.warnsummary import message_pieces

DEFAULT_OUTPUTS = 4
"""Outputs of the short report when none is chosen: the model's first ones (not the control
surface or gust pseudo-outputs)."""
PNG_DPI = 100
"""Resolution of the embedded images: 640 px wide potatoes, a few hundred kB of HTML."""
LABEL_MERGE = 0.04
"""Critical-case marks of a potato closer than this fraction of the axes share one label."""
DENSITY_BINS = 200
"""Bins per axis of the potatoes' density image of the discrete pairs."""
PSD_DECADES = 10
"""Decades of PSD shown below each critical case's largest value."""
PSEUDO_SUFFIXES = (".delta", ".rate", ".acc")
GUST_OUTPUT = "gust_velocity"
_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


@dataclass(frozen=True)
class ReportInfo:
    """What :func:`build_report` wrote.

    Attributes
    ----------
    path : Path
    n_images : int
    seconds : float
        Wall time of the build.
    sections : tuple of str
    """

    path: Path
    n_images: int
    seconds: float
    sections: tuple[str, ...]


# --------------------------------------------------------------------------- choices

def default_outputs(names) -> list[int]:
    """Return the short report's outputs: the first :data:`DEFAULT_OUTPUTS` model outputs."""
    model = [j for j, n in enumerate(names)
             if n != GUST_OUTPUT and not n.endswith(PSEUDO_SUFFIXES)]
    return (model or list(range(len(names))))[:DEFAULT_OUTPUTS]


def default_pairs(names) -> list[tuple[int, int]]:
    """Shear-bending and bending-torsion pairs of one station, else the first two outputs."""
    out = []
    for j, n in enumerate(names):
        if "bending" not in n:
            continue
        for other, first in ((n.replace("bending", "shear"), True),
                             (n.replace("bending", "torsion"), False)):
            if other in names:
                k = list(names).index(other)
                out.append((k, j) if first else (j, k))
        if out:
            break
    if not out:
        cols = default_outputs(names)
        if len(cols) >= 2:
            out.append((cols[0], cols[1]))
    return out[:2]


def deck_choices(r) -> dict:
    """Return the ``report`` section of the deck stored in a results file ({} without one).

    Only that section is read (the deck is not expanded again); a deck that
    no longer parses gives {} here, and the re-solves report the error.
    """
    from gustloads.deck.yamlio import _compose  # the deck reader's YAML limits

    try:
        root, _ = _compose(str(r.attrs.get("deck_text", "")), "<stored deck>")
    except DeckError:
        return {}
    sec = root.get("report") if isinstance(root, dict) else None
    if not isinstance(sec, dict):
        return {}
    out = {}
    if isinstance(sec.get("outputs"), list):
        out["outputs"] = [str(x) for x in sec["outputs"]]
    if isinstance(sec.get("pairs"), list):
        out["pairs"] = [tuple(map(str, p)) for p in sec["pairs"]
                        if isinstance(p, list) and len(p) == 2]
    if isinstance(sec.get("n_sigma"), int | float):
        out["n_sigma"] = float(sec["n_sigma"])
    return out


def _index(names, name: str, path) -> int:
    if name not in names:
        raise ResultsError(f"{path}: no output '{name}'; outputs: " + ", ".join(names))
    return list(names).index(name)


# --------------------------------------------------------------------------- html pieces

def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _num(v) -> str:
    v = float(v)
    return "&ndash;" if not math.isfinite(v) else _e(f"{v:.6g}")


def _table(header, rows, cls="") -> str:
    head = "".join(f"<th>{h}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    c = f' class="{cls}"' if cls else ""
    return f"<table{c}><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=PNG_DPI)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _img(fig, alt: str) -> str:
    return (f'<figure><img alt="{_e(alt)}" src="data:image/png;base64,{_png(fig)}">'
            f"<figcaption>{_e(alt)}</figcaption></figure>")


def _figure(**kw):
    from gustloads.plots import _figure as figure  # matplotlib imported only here

    return figure(**kw)


STYLE = """
body{font-family:sans-serif;max-width:1200px;margin:1em auto;padding:0 1em;color:#222}
h1{font-size:1.5em}h2{font-size:1.25em;border-bottom:1px solid #ccc;margin-top:1.6em}
table{border-collapse:collapse;margin:.5em 0;font-size:.85em}
th,td{border:1px solid #ccc;padding:.2em .45em;text-align:right}
th{background:#f0f0f0}td:first-child,th:first-child{text-align:left}
td.l{text-align:left}pre{background:#f7f7f7;padding:.5em;overflow-x:auto;font-size:.8em}
figure{margin:.8em 0}img{max-width:100%}figcaption{font-size:.85em;color:#555}
.note{color:#555;font-size:.9em}
"""


# --------------------------------------------------------------------------- sections

def _provenance(r, verified: tuple[bool, str]) -> str:
    a = r.attrs
    rows = [("results file", _e(r.path)),
            ("format", _e(f"{a.get('format')} (format_version {a.get('format_version')})")),
            ("complete", "yes" if r.complete else "no (run interrupted or still running)"),
            ("generated by", _e(a.get("generated_by", ""))),
            ("created", _e(a.get("created", ""))),
            ("deck", _e(a.get("deck_file", ""))),
            ("deck sha256", f"<code>{_e(a.get('deck_sha256', ''))}</code>"),
            ("model", _e(a.get("model_name", ""))),
            ("model sha256", f"<code>{_e(a.get('model_sha256', ''))}</code>"),
            ("content sha256", f"<code>{_e(a.get('content_sha256', '(none)'))}</code>"),
            ("checksum now", _e(verified[1]))]
    deck = a.get("deck_text", "")
    return ("<h2>Provenance</h2>" + _table(["item", "value"], [[k, v] for k, v in rows])
            + f"<details><summary>deck text</summary><pre>{_e(deck)}</pre></details>")


def warning_kinds(texts) -> list[tuple[str, int, str]]:
    """Group messages by kind (numbers replaced by #): (kind, cases, first example).

    Parameters
    ----------
    texts : sequence of str
        One entry per case (``/cases/warnings``): messages one per line, or joined by ``"; "``
        in files before 2026-12-18.
    """
    count: Counter = Counter()
    example: dict = {}
    for t in texts:
        kinds = set()
        for m in message_pieces(str(t)):  # the same pieces whichever file they come from
            m = m.strip()
            if not m:
                continue
            k = _NUMBER.sub("#", m)
            kinds.add(k)
            example.setdefault(k, m)
        count.update(kinds)
    return [(k, n, example[k]) for k, n in count.most_common()]


def _summary(r) -> str:
    st = np.asarray(r.cases["status"]).astype(str)
    kind = np.asarray(r.cases["gust_kind"]).astype(str)
    rows = []
    for k in ("discrete", "continuous"):
        m = kind == k
        rows.append([k, str(int(m.sum()))] + [str(int(np.sum(m & (st == s))))
                                             for s in ("ok", "failed", "unstable", "pending")])
    out = ["<h2>Run summary</h2>",
           _table(["gust kind", "cases", "ok", "failed", "unstable", "pending"], rows)]
    n_frf = int(np.sum(r.cases.get("n_frf", np.zeros(1))))
    n_ext = int(np.sum(np.asarray(r.cases.get("n_extrapolated", np.zeros(1))) > 0))
    out.append(f'<p class="note">{n_frf} frequency-response evaluations; {n_ext} cases '
               f"with frequencies beyond the tabulated k.</p>")
    wk = warning_kinds(r.cases.get("warnings", []))
    if wk:
        out.append("<h3>Warnings by kind</h3>")
        out.append(_table(["kind (numbers as #)", "cases", "first example"],
                          [[f'<span class="l">{_e(k)}</span>', str(n), _e(ex)]
                           for k, n, ex in wk]))
    else:
        out.append("<p>No warnings.</p>")
    errs = warning_kinds(np.asarray(r.cases["error"])[st != "ok"]) if (st != "ok").any() else []
    if errs:
        out.append("<h3>Failures by reason</h3>")
        out.append(_table(["reason (numbers as #)", "cases", "first example"],
                          [[_e(k), str(n), _e(ex)] for k, n, ex in errs]))
    return "\n".join(out)


def _basis(env: LoadsEnvelope) -> str:
    return ("total = incremental + the case's 1-g load" if env.has_1g
            else "no 1-g load in this file: total = incremental")


def _envelope(env: LoadsEnvelope, cols) -> str:
    out = ["<h2>Envelope</h2>",
           f'<p class="note">Over {env.n_ok} ok cases. Critical case = largest total max, '
           f"smallest total min ({_e(_basis(env))}). Continuous cases: incremental = "
           f"&plusmn;rms (CS-25.341(b), &sigma; = U&sigma;).</p>"]
    for d in env.directions:
        if len(env.directions) > 1:
            out.append(f"<h3>Direction: {_e(d)}</h3>")
        rows = []
        for j in cols:
            for side in ("max", "min"):
                c = env.get(j, side, d)
                if c is None:
                    continue
                rows.append([_e(f"{env.outputs[j]} [{env.units[j]}]"), side, _num(c.total),
                             _num(c.incremental), _num(c.p_1g[j]), _e(c.case_id),
                             c.source if c.source == "not excited" else c.kind])
        out.append(_table(["output", "side", "total", "incremental", "1-g load", "case",
                           "kind"], rows))
    return "\n".join(out)


def _critical(env: LoadsEnvelope, cols) -> str:
    out = ["<h2>Critical cases with correlated loads</h2>",
           '<p class="note">Row: the critical case of one output and side; columns: the '
           "value of each output that goes with it &mdash; at the instant of the peak "
           "(discrete) or &plusmn;cov<sub>kj</sub>/&sigma;<sub>j</sub> (continuous). "
           "Incremental and total (incremental + the case's 1-g loads) tables.</p>"]
    names = [f"{env.outputs[k]} [{env.units[k]}]" for k in cols]
    for basis in ("incremental", "total"):
        rows = []
        for j in cols:
            for side in ("max", "min"):
                c = env.get(j, side, ALL_DIRECTIONS)
                if c is None:
                    continue
                vals = c.correlated if basis == "incremental" else c.correlated_total
                rows.append([_e(f"{env.outputs[j]} {side}"), _e(c.case_id), c.source]
                            + [_num(vals[k]) for k in cols])
        out.append(f"<h3>Correlated loads, {basis}</h3>")
        out.append(_table(["critical output", "case", "from"]
                          + [_e(f"{n} {basis}") for n in names], rows))
    return "\n".join(out)


def _axis_label(name, unit, env: LoadsEnvelope) -> str:
    return (f"{name} [{unit}], total (incremental + 1 g)" if env.has_1g
            else f"{name} [{unit}], incremental (no 1-g load: = total)")


def potato_figure(r, env: LoadsEnvelope, a: int, b: int, n_sigma: float = 1.0):
    """Return the potato of outputs a and b over the whole sweep.

    The convex hull of every discrete case's correlated pairs (at the peak
    instants of every output), the n_sigma ellipse of every continuous case,
    and the critical cases of a and b marked; total loads.

    Returns
    -------
    fig : matplotlib.figure.Figure
    stats : dict
        ``n_cases``, ``n_points``, ``n_hull`` (vertices), ``contains_all`` (bool),
        ``n_ellipses``.
    """
    ny = len(r.output_names)
    p1g = r.results.get("p_1g")
    p1g = np.zeros((r.n_cases, ny)) if p1g is None else np.nan_to_num(np.asarray(p1g))
    ok = np.asarray(r.cases["status"]).astype(str) == "ok"
    fig = _figure(figsize=(6.4, 5.6))
    fig.subplots_adjust(left=0.15, right=0.97, top=0.94, bottom=0.185)
    ax = fig.subplots()
    info = {"n_cases": 0, "n_points": 0, "n_hull": 0, "contains_all": True, "n_ellipses": 0}
    if r.correlated_max is not None and r.correlated_index.size:
        idx = r.correlated_index
        keep = ok[idx]
        pts = pairs(r.correlated_max[keep], r.correlated_min[keep], a, b)
        pts = pts + p1g[idx[keep]][:, None, [a, b]]
        flat = pts.reshape(-1, 2)
        flat = flat[np.all(np.isfinite(flat), axis=1)]
        if flat.size:
            hull = convex_hull(flat)
            closed = np.vstack([hull, hull[:1]])
            ax.fill(closed[:, 0], closed[:, 1], color="tab:blue", alpha=0.15, lw=0)
            ax.plot(closed[:, 0], closed[:, 1], "-", color="tab:blue", lw=1.5,
                    label=f"hull of {len(flat)} discrete correlated pairs "
                          f"({int(keep.sum())} cases)")
            # the pairs' density as an image: one draw call, whatever the number of cases
            lo, hi = hull.min(axis=0), hull.max(axis=0)
            span = np.where(hi > lo, hi - lo, 1.0)
            hist, xe, ye = np.histogram2d(flat[:, 0], flat[:, 1], bins=DENSITY_BINS,
                                          range=[[lo[0], lo[0] + span[0]],
                                                 [lo[1], lo[1] + span[1]]])
            img = ax.imshow(np.ma.masked_equal(hist.T, 0), origin="lower", aspect="auto",
                            extent=(xe[0], xe[-1], ye[0], ye[-1]), cmap="Blues",
                            norm="log", alpha=0.8, interpolation="nearest")
            img.set_in_layout(False)
            info.update(n_cases=int(keep.sum()), n_points=len(flat), n_hull=len(hull),
                        contains_all=bool(hull_contains(hull, flat).all()))
    if r.covariance is not None:
        curves = []
        for k, i in enumerate(r.covariance_index):
            c2 = r.covariance[k][np.ix_([a, b], [a, b])]
            if not (ok[i] and np.all(np.isfinite(c2))):
                continue
            curves.append(ellipse(c2, n_sigma) + p1g[i, [a, b]])
            curves.append(np.full((1, 2), np.nan))  # a break between ellipses
        if curves:  # one line of all ellipses: one draw call
            e = np.vstack(curves)
            ax.plot(e[:, 0], e[:, 1], "-", color="tab:orange", lw=0.6, alpha=0.6,
                    label=f"{n_sigma:g}-sigma ellipses of the continuous cases")
            info["n_ellipses"] = len(curves) // 2
    labels: dict = {}  # one label per marked point: a case may set several extremes
    for j, marker in ((a, "^"), (b, "s")):
        for side in ("max", "min"):
            c = env.get(j, side, ALL_DIRECTIONS)
            if c is None:
                continue
            x, y = c.correlated_total[a], c.correlated_total[b]
            if np.isfinite(x) and np.isfinite(y):
                ax.plot(x, y, marker, color="tab:red", ms=7, mfc="none", mew=1.5)
                labels.setdefault((c.case_id, float(x), float(y)), []).append(
                    f"{r.output_names[j]} {side}")
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    groups: list = []  # marks closer than LABEL_MERGE of the axes share one text
    for (cid, x, y), what in labels.items():
        for g in groups:
            if (abs(x - g[0]) <= LABEL_MERGE * (x1 - x0)
                    and abs(y - g[1]) <= LABEL_MERGE * (y1 - y0)):
                g[2].append(f"{', '.join(what)}: {cid}")
                break
        else:
            groups.append((x, y, [f"{', '.join(what)}: {cid}"]))
    for x, y, lines in groups:  # the text towards the middle of the axes, off the frame
        right, top = x > 0.5 * (x0 + x1), y > 0.5 * (y0 + y1)
        ax.annotate("\n".join(lines), (x, y), fontsize=5.5, xytext=(-7 if right else 7,
                                                                    -5 if top else 5),
                    textcoords="offset points", ha="right" if right else "left",
                    va="top" if top else "bottom")
    ax.plot([], [], "^", color="tab:red", mfc="none", label="critical cases of "
            f"{r.output_names[a]} (^) and {r.output_names[b]} (s)")
    ax.use_sticky_edges = False  # the density image would pin the limits to the hull
    ax.margins(0.06)  # the critical markers sit on the hull: keep them off the frame
    ax.set_xlabel(_axis_label(r.output_names[a], r.output_units[a], env), fontsize="small")
    ax.set_ylabel(_axis_label(r.output_names[b], r.output_units[b], env), fontsize="small")
    ax.grid(True, alpha=0.3)
    ax.tick_params(labelsize="small")
    # below the axes, clear of the hull and its labels ("best" would also test every point)
    ax.legend(fontsize="xx-small", loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2,
              frameon=False)
    ax.set_title(f"Potato {r.output_names[a]} / {r.output_names[b]}, whole sweep",
                 fontsize="medium")
    return fig, info


def _potatoes(r, env, prs, n_sigma) -> tuple[str, int]:
    out = ["<h2>Potatoes</h2>",
           '<p class="note">Every case of the sweep: the convex hull of the discrete cases\' '
           "correlated pairs (both outputs at the peak instant of every output, max and min) "
           "and the equal-probability ellipse x<sup>T</sup>C<sup>-1</sup>x = n<sup>2</sup> "
           "of each continuous case; critical cases marked.</p>"]
    n = 0
    for a, b in prs:
        fig, info = potato_figure(r, env, a, b, n_sigma)
        out.append(_img(fig, f"Potato {r.output_names[a]} / {r.output_names[b]}"))
        out.append(f'<p class="note">{info["n_points"]} pairs of {info["n_cases"]} discrete '
                   f'cases, hull of {info["n_hull"]} vertices (contains every pair: '
                   f'{"yes" if info["contains_all"] else "NO"}); {info["n_ellipses"]} '
                   f"ellipses.</p>")
        n += 1
    if r.correlated_max is None:
        out.append('<p class="note">This file has no /correlated group (written before '
                   "correlated loads were stored): no discrete pairs.</p>")
    return "\n".join(out), n


def _discrete_critical(r, cols) -> dict:
    """Per output column: the (max, min) critical discrete case ids (by total)."""
    st = np.asarray(r.cases["status"]).astype(str)
    kind = np.asarray(r.cases["gust_kind"]).astype(str)
    ids = np.asarray(r.cases["id"]).astype(str)
    m = (st == "ok") & (kind == "discrete")
    out = {}
    if not m.any():
        return out
    for j in cols:
        hi = np.where(m, r.results["limit_max"][:, j], np.nan)
        lo = np.where(m, r.results["limit_min"][:, j], np.nan)
        if np.isfinite(hi).any():
            out[j] = (str(ids[int(np.nanargmax(hi))]), str(ids[int(np.nanargmin(lo))]))
    return out


def _continuous_critical(r, cols) -> dict:
    """Per output column: the continuous case id of the largest rms."""
    st = np.asarray(r.cases["status"]).astype(str)
    kind = np.asarray(r.cases["gust_kind"]).astype(str)
    ids = np.asarray(r.cases["id"]).astype(str)
    cont = (st == "ok") & (kind == "continuous")
    out = {}
    if not cont.any():
        return out
    for j in cols:
        rms = np.where(cont, r.results["rms"][:, j], np.nan)
        if np.isfinite(rms).any():
            out[j] = str(ids[int(np.nanargmax(rms))])
    return out


def _time_section(r, env, crit, th) -> tuple[str, int]:
    """``crit``: :func:`_discrete_critical`; ``th``: {id: (t, y)} of those cases."""
    out = ["<h2>Time histories of the critical discrete cases</h2>"]
    if not crit:
        out.append("<p>No ok discrete case.</p>")
        return "\n".join(out), 0
    row_of = {str(c): i for i, c in enumerate(r.cases["id"])}
    p1g = r.results.get("p_1g")
    fig = _figure(figsize=(7.0, 0.9 + 1.9 * len(crit)))
    axes = fig.subplots(len(crit), 1, squeeze=False, sharex=True)[:, 0]
    for ax, (j, (cmax, cmin)) in zip(axes, crit.items()):
        for cid, side, color in ((cmax, "max", "tab:red"), (cmin, "min", "tab:blue")):
            t, y = th[cid]
            i = row_of[cid]
            off = 0.0 if p1g is None else float(np.nan_to_num(p1g[i, j]))
            ax.plot(t, y[:, j] + off, color=color, lw=1.0, label=f"{side}: {cid}")
            tp = r.results[f"t_peak_{side}"][i, j]
            ax.plot(tp, r.results[f"limit_{side}"][i, j], "o", color=color, ms=4)
        ax.set_ylabel(_axis_label(r.output_names[j], r.output_units[j], env).replace(
            ", ", "\n", 1), fontsize="x-small")
        ax.tick_params(labelsize="x-small")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="xx-small", loc="upper right")  # the responses decay there
    axes[-1].set_xlabel("t [s]  (t = 0: gust front at x0)", fontsize="small")
    fig.suptitle("Critical discrete cases per output (re-solved for this report; dots: "
                 "the stored peaks)", fontsize="small")
    _margins(fig, len(crit))
    out.append(_img(fig, "Time histories of the critical discrete cases"))
    return "\n".join(out), 1


def _psd_section(r, env, crit, data) -> tuple[str, int]:
    """``crit``: :func:`_continuous_critical`; ``data``: {id: (f_hz, psd)} of those cases."""
    out = ["<h2>PSDs of the critical continuous cases</h2>"]
    if not crit:
        out.append("<p>No ok continuous case.</p>")
        return "\n".join(out), 0
    fig = _figure(figsize=(7.0, 0.9 + 1.9 * len(crit)))
    axes = fig.subplots(len(crit), 1, squeeze=False, sharex=True)[:, 0]
    for ax, (j, cid) in zip(axes, crit.items()):
        f, psd = data[cid]
        s = psd[:, j]
        keep = (f > 0) & (s > 0)
        ax.loglog(f[keep], s[keep], lw=1.0, label=f"largest rms: {cid}")
        if keep.any():  # PSD_DECADES below the top: the rest carries no variance to see
            top = float(s[keep].max())
            ax.set_ylim(top * 10.0 ** -PSD_DECADES, top * 3.0)
        ax.set_ylabel(f"PSD {r.output_names[j]}, incremental\n"
                      f"[({r.output_units[j]})$^2$/Hz]", fontsize="x-small")
        ax.tick_params(labelsize="x-small")
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(fontsize="xx-small", loc="lower left")  # the spectra fall to the right
    axes[-1].set_xlabel("f [Hz]", fontsize="small")
    fig.suptitle("Output PSDs (incremental) of the critical continuous cases (re-solved)",
                 fontsize="small")
    _margins(fig, len(crit))
    out.append(_img(fig, "PSDs of the critical continuous cases"))
    return "\n".join(out), 1


def _margins(fig, rows: int) -> None:
    """Set fixed margins for stacked panels (a constrained layout costs a draw per figure)."""
    h = fig.get_figheight()
    fig.subplots_adjust(left=0.16, right=0.98, top=1 - 0.45 / h, bottom=0.5 / h,
                        hspace=0.12 if rows > 1 else 0.2)


def _resolve(r, t_ids, p_ids) -> tuple[dict, dict]:
    """Time histories of ``t_ids`` and PSDs of ``p_ids``, solved again in one pass.

    Each job holding a wanted case is solved once for both sections, its deck
    expanded once (:func:`gustloads.plots.solved_cases`, on the results ``r``
    already read).
    """
    from gustloads.plots import _load_run, _solve

    ids = list(dict.fromkeys(list(t_ids) + list(p_ids)))
    if not ids:
        return {}, {}
    solved = _solve(_load_run(r.path, r), ids)
    pick = {cid: (res.timeseries["x"], res.timeseries["y"]) for cid, res in solved.items()}
    return {c: pick[c] for c in t_ids}, {c: pick[c] for c in p_ids}


# --------------------------------------------------------------------------- build

def build_report(results_path, out, *, outputs=None, pairs_=None, n_sigma: float | None = None,
                 solve: bool = True, time_solver=None, psd_solver=None,
                 source_name: str | None = None) -> ReportInfo:
    """Write the HTML report of a results file.

    Parameters
    ----------
    results_path : str or os.PathLike
    out : str or os.PathLike
        The .html file to write (replaced if it exists; written to a temporary
        file first).
    outputs : sequence of str, optional
        Outputs of the tables and plots (default: the deck's ``report.outputs``,
        else :func:`default_outputs`).
    pairs_ : sequence of (str, str), optional
        Potato pairs (default: the deck's ``report.pairs``, else :func:`default_pairs`).
    n_sigma : float, optional
        Level of the continuous ellipses (default: ``report.n_sigma``, else 1).
    solve : bool
        Re-solve the critical cases for time histories and PSDs (False: skip
        those sections).
    time_solver, psd_solver : callable, optional
        ``(path, ids) -> {id: (t, y)}`` and ``(path, ids) -> {id: (f_hz, psd_per_hz)}``
        (default: both solved again through ``run_job`` in one pass, each job
        once, as :func:`gustloads.plots.solved_cases` does).
    source_name : str, optional
        How the report names the results file (default its path; the command line
        passes ``<stdin>`` for a file read from stdin).

    Returns
    -------
    ReportInfo

    Raises
    ------
    ResultsError
        Unreadable results, unknown outputs, or a folder that does not exist.
    """
    from gustloads.results import read_results, verify

    t0 = time.perf_counter()
    out = Path(out)
    if not out.parent.is_dir():
        raise ResultsError(f"{out}: folder {out.parent} does not exist")
    if n_sigma is not None and not (n_sigma > 0 and math.isfinite(n_sigma)):
        raise ResultsError(f"{results_path}: n_sigma must be a positive number, got {n_sigma}")
    r = read_results(results_path)
    names = r.output_names
    if not outputs or pairs_ is None:
        chosen = deck_choices(r)  # the deck's report section, below the flags
        outputs = outputs or chosen.get("outputs")
        pairs_ = chosen.get("pairs") if pairs_ is None else pairs_
        if n_sigma is None:
            n_sigma = chosen.get("n_sigma")
    n_sigma = 1.0 if n_sigma is None else n_sigma
    cols = (default_outputs(names) if not outputs
            else [_index(names, n, results_path) for n in outputs])
    prs = (default_pairs(names) if pairs_ is None
           else [(_index(names, a, results_path), _index(names, b, results_path))
                 for a, b in pairs_])
    try:
        verified = verify(results_path)
    except ResultsError as exc:
        verified = (False, str(exc))
    env = loads_envelope(r)
    parts = [_provenance(r, verified), _summary(r), _envelope(env, cols), _critical(env, cols)]
    sections = ["provenance", "summary", "envelope", "critical"]
    pot, n_img = _potatoes(r, env, prs, n_sigma)
    parts.append(pot)
    sections.append("potatoes")
    if solve:
        crit_t, crit_p = _discrete_critical(r, cols), _continuous_critical(r, cols)
        t_ids = list(dict.fromkeys(c for pair in crit_t.values() for c in pair))
        p_ids = list(dict.fromkeys(crit_p.values()))
        if time_solver is None and psd_solver is None:
            th, ps = _resolve(r, t_ids, p_ids)
        else:
            from gustloads.plots import response_psds, time_histories

            th = (time_solver or time_histories)(results_path, t_ids) if t_ids else {}
            ps = (psd_solver or response_psds)(results_path, p_ids) if p_ids else {}
        for text, k in (_time_section(r, env, crit_t, th), _psd_section(r, env, crit_p, ps)):
            parts.append(text)
            n_img += k
        sections += ["time", "psd"]
    took = time.perf_counter() - t0
    shown = str(r.path) if source_name is None else source_name
    title = f"gustloads report: {Path(shown).name if source_name is None else shown}"
    doc = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
           f"<title>{_e(title)}</title><style>{STYLE}</style></head><body>"
           f"<h1>{_e(title)}</h1>"
           f'<p class="note">{_e(r.attrs.get("model_name", ""))}, {r.n_cases} cases; '
           f"{_e(_basis(env))}. Built in {took:.1f} s.</p>\n"
           + "\n".join(parts) + "\n</body></html>\n")
    if source_name is not None:  # the path also appears in the provenance and checksum rows
        doc = doc.replace(_e(str(r.path)), _e(source_name))
    from gustloads.atomic import replacing

    try:
        with replacing(out) as tmp, open(tmp, "x", encoding="utf-8") as fh:
            fh.write(doc)
    except OSError as exc:
        raise ResultsError(f"{out}: cannot write the report ({exc})") from exc
    return ReportInfo(path=out, n_images=n_img, seconds=took, sections=tuple(sections))
