"""Plots of results files and models; matplotlib is an optional extra.

Five kinds (:data:`KINDS`), each written to PNG, PDF or SVG by the file suffix:

``time``
    Time histories of outputs for discrete cases, solved again on demand: the
    deck stored in the results file (``deck_text``) is expanded again and each
    case's job goes through :func:`gustloads.runner.run_job`, as in the run
    (:func:`solved_cases`), with its time histories kept; the peaks marked are
    the file's to the last digit.
``psd``
    Output PSDs |H|^2 Phi of continuous cases on the case's integration grid,
    solved again the same way.
``envelope``
    Per output, bars of the largest peak_max, smallest peak_min and largest
    rms over the ``ok`` cases, each labelled with its critical case id.
``potato``
    Correlated loads of two outputs over the whole sweep: the convex hull of
    every discrete case's correlated pairs (``/correlated``) and the
    equal-probability ellipse of every continuous case from the output
    covariance; with ``--case``, the chosen discrete cases' time histories
    (y_a(t), y_b(t)) and continuous cases' ellipses instead.
``spiral``
    The Q_hG gust column of one mode in the complex plane over k for a gust
    reference point x0: tabulated points and the curve
    :func:`gustloads.aero.interpolate_aero` interpolates.

The 1-g level of an output (``/results/p_1g``, when the file has it) is added
to the loads of the time and potato plots, and their axes say "total
(incremental + 1 g)"; the envelope bars are incremental and say so.
matplotlib is imported only when a figure is drawn (object-oriented API, no
pyplot state); without it a :class:`GustloadsError` says how to install it.
"""

from __future__ import annotations

import math
import textwrap
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from gustloads.errors import GustloadsError, ResultsError

KINDS = ("time", "psd", "envelope", "potato", "spiral")
"""Plot kinds of :func:`plot` and ``gustloads plot --kind``."""

SUFFIXES = (".png", ".pdf", ".svg")
MAX_DEFAULT_CASES = 8
"""Cases drawn when none is selected (the first ones of the kind, in deck order)."""


def _figure(**kw):
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise GustloadsError("plots need matplotlib, an optional dependency of gustloads: "
                             "pip install matplotlib") from exc
    return Figure(**kw)


def _check_out(out) -> Path:
    p = Path(out)
    if p.suffix.lower() not in SUFFIXES:
        raise GustloadsError(f"{out}: unknown plot format '{p.suffix}'; use "
                             + ", ".join(SUFFIXES))
    if not p.parent.is_dir():
        raise GustloadsError(f"{out}: folder {p.parent} does not exist")
    return p


def _save(fig, out: Path) -> Path:
    from gustloads.atomic import replacing

    try:  # atomically: a failed or interrupted save leaves an existing file whole
        with replacing(out) as tmp:
            fig.savefig(tmp, dpi=150, format=Path(out).suffix[1:].lower())
    except OSError as exc:
        raise GustloadsError(f"{out}: cannot write the plot ({exc})") from exc
    return out


def _title(prefix: str, ids, width: int = 80) -> str:
    """``prefix`` and the case ids, wrapped to ``width`` characters a line."""
    ids = list(ids)
    shown = ", ".join(ids[:4]) + (f" (+{len(ids) - 4} more)" if len(ids) > 4 else "")
    text = f"{prefix}, case{'s' if len(ids) > 1 else ''} {shown}" if ids else prefix
    return textwrap.fill(text, width, break_on_hyphens=False)


# --------------------------------------------------------------------------- recompute


@dataclass
class _Run:
    """A results file with its deck re-expanded (cases by id)."""

    path: str
    results: object
    deck: object
    by_id: dict

    def status(self, cid: str) -> str:
        return str(self.results.cases["status"][self.by_id[cid].index])

    def kind(self, cid: str) -> str:
        return self.by_id[cid].gust.kind

    def p_1g(self, cid: str) -> np.ndarray:
        r = self.results.results.get("p_1g")
        ny = len(self.results.output_names)
        if r is None:
            return np.zeros(ny)
        return np.nan_to_num(np.asarray(r[self.by_id[cid].index], float))


def _load_run(results_path, results=None) -> _Run:
    """Return the results file with its stored deck expanded again (``results``: already read)."""
    from gustloads.deck import parse_deck
    from gustloads.results import read_results

    r = read_results(results_path) if results is None else results
    text = r.attrs.get("deck_text")
    if not isinstance(text, str) or not text.strip():
        raise ResultsError(f"{results_path}: no deck_text attribute; cannot recompute its cases")
    deck = parse_deck(text, file=str(r.attrs.get("deck_file", "<deck>")))
    ids = [c.id for c in deck.cases]
    if ids != [str(i) for i in r.cases["id"]]:
        raise ResultsError(f"{results_path}: the stored deck no longer expands to the file's "
                           f"cases (different ids); cannot recompute them")
    return _Run(path=str(results_path), results=r, deck=deck, by_id={c.id: c for c in deck.cases})


MAX_GLOB_CASES = 64
"""Most cases one ``--case`` glob may select (a plot of more is unreadable)."""


def _expand_globs(run: _Run, ids, kind: str | None) -> list[str]:
    """``ids`` with each glob (``*?[``) replaced by the ok cases of ``kind`` it matches."""
    import fnmatch

    out: list[str] = []
    for pattern in ids:
        if not any(ch in pattern for ch in "*?[") or pattern in run.by_id:
            out.append(pattern)
            continue
        hits = [c.id for c in run.deck.cases if fnmatch.fnmatchcase(c.id, pattern)
                and (kind is None or c.gust.kind == kind) and run.status(c.id) == "ok"]
        if not hits:
            what = f"ok {kind} case" if kind else "ok case"
            raise ResultsError(f"{run.path}: no {what} matches '{pattern}'")
        if len(hits) > MAX_GLOB_CASES:
            raise ResultsError(f"{run.path}: '{pattern}' matches {len(hits)} cases, more than "
                               f"{MAX_GLOB_CASES}; narrow the pattern")
        out.extend(h for h in hits if h not in out)
    return out


def _pick_cases(run: _Run, ids, kind: str | None) -> list[str]:
    """Return the selected case ids (when none: the first ok cases of ``kind``, at most 8)."""
    if not ids:
        pick = [c.id for c in run.deck.cases if (kind is None or c.gust.kind == kind)
                and run.status(c.id) == "ok"]
        if not pick:
            what = f"{kind} case" if kind else "case"
            raise ResultsError(f"{run.path}: no {what} with status ok to plot")
        return pick[:MAX_DEFAULT_CASES]
    out = []
    for cid in _expand_globs(run, ids, kind):
        if cid not in run.by_id:
            import difflib

            close = difflib.get_close_matches(cid, list(run.by_id), n=3)
            hint = f"; close: {', '.join(close)}" if close else ""
            raise ResultsError(f"{run.path}: no case '{cid}'{hint}")
        if kind is not None and run.kind(cid) != kind:
            raise ResultsError(f"{run.path}: case '{cid}' is a {run.kind(cid)} gust case; this "
                               f"plot needs {kind} cases")
        if run.status(cid) != "ok":
            raise ResultsError(f"{run.path}: case '{cid}' has status {run.status(cid)}; it has "
                               f"no valid response to plot")
        out.append(cid)
    return out


def _pick_outputs(results, names, path, *, default_all=True) -> list[int]:
    have = list(results.output_names)
    if not names:
        if not default_all:
            return []
        # the gust velocity pseudo-output is the input, not a load
        return [j for j, n in enumerate(have) if n != "gust_velocity"] or list(range(len(have)))
    out = []
    for n in names:
        if n not in have:
            raise ResultsError(f"{path}: no output '{n}'; outputs: " + ", ".join(have))
        out.append(have.index(n))
    return out


def solved_cases(results_path, case_ids) -> dict:
    """Solve cases of a results file again, exactly as the runner solved them.

    The deck stored in the file is expanded again and every job holding a
    selected case goes through :func:`gustloads.runner.run_job`, whatever the
    case's method (frequency domain, state space, hybrid, Lyapunov), with the
    time history (discrete) or response PSD (continuous) of every output kept.
    The peaks, rms and covariances are therefore the file's to the last digit,
    as long as the model is the one the file was computed with (a warning says
    when its fingerprint is not).

    Parameters
    ----------
    results_path : str or os.PathLike
    case_ids : sequence of str
        Cases with status ok (see :func:`time_histories` for the checks).

    Returns
    -------
    dict of str to gustloads.jobs.CaseResult
        In the order of ``case_ids``; ``timeseries`` holds the kept arrays.

    Raises
    ------
    ResultsError
        No stored deck, an unknown case, or a case that fails when solved again.
    """
    run = _load_run(results_path)
    return _solve(run, _pick_cases(run, list(case_ids), None))


def _solve(run: _Run, ids) -> dict:
    from gustloads.model.hdf5 import model_fingerprint
    from gustloads.runner import Job, load_model, plan, run_job

    wanted = set(ids)
    known = set(str(run.results.attrs.get("model_sha256", "")).split(";"))
    out = {}
    for job in plan(run.deck.cases, run.deck.control_laws):
        if not any(c.id in wanted for c in job.returned()):
            continue
        ref = job.cases[0].model
        if model_fingerprint(load_model(ref)) not in known:
            warnings.warn(f"{run.path}: model {ref} is not the one the results "
                          f"were computed with (fingerprint not in @model_sha256); the plot "
                          f"shows the model as it is now", stacklevel=3)
        # the whole job's gusts of the wanted kinds, so that the time window and grids are
        # the run's (run_job solves a job's discrete and continuous gusts apart)
        kinds = {c.gust.kind for c in job.cases if c.id in wanted}
        cases = tuple(replace(c, keep_time=()) if c.id in wanted else c for c in job.cases
                      if c.gust.kind in kinds)
        for c, r in zip(cases, run_job(Job(cases, job.law))):
            if c.id not in wanted:
                continue
            if r.status != "ok":
                raise ResultsError(f"{run.path}: case '{c.id}' did not solve again "
                                   f"({r.status}: {r.error})")
            out[c.id] = r
    return {cid: out[cid] for cid in ids}


def _basis(run: _Run, ids) -> str:
    """Return how the plotted loads of these cases are meant: with their 1-g loads or not."""
    if any(np.any(run.p_1g(cid) != 0) for cid in ids):
        return "total (incremental + 1 g)"
    return "incremental (no 1-g load: = total)"


def time_histories(results_path, case_ids=None, *, run=None) -> dict:
    """Return the time histories of discrete cases of a results file, solved again.

    Each case's job is solved as the runner solved it (:func:`solved_cases`).

    Parameters
    ----------
    results_path : str or os.PathLike
    case_ids : sequence of str, optional
        Discrete cases with status ok; default: the first
        :data:`MAX_DEFAULT_CASES` of them.
    run : optional
        The file with its deck expanded (``_load_run``), to reuse.

    Returns
    -------
    dict of str to (t, y)
        Per case id: t, shape (nt,), s (t = 0: gust front at x0), and the
        incremental responses y, shape (nt, ny), in the results file's
        output order and units.

    Raises
    ------
    ResultsError
        Unknown case id, a case that is not discrete or not ok, no stored deck.
    """
    run = _load_run(results_path) if run is None else run
    ids = _pick_cases(run, case_ids, "discrete")
    return {cid: (r.timeseries["x"], r.timeseries["y"]) for cid, r in _solve(run, ids).items()}


def response_psds(results_path, case_ids=None, *, run=None) -> dict:
    """Return the output PSDs of continuous cases of a results file, solved again.

    Each case's job is solved as the runner solved it (:func:`solved_cases`).

    Parameters
    ----------
    results_path : str or os.PathLike
    case_ids : sequence of str, optional
        Continuous cases with status ok; default: the first
        :data:`MAX_DEFAULT_CASES` of them.
    run : optional
        The file with its deck expanded (``_load_run``), to reuse.

    Returns
    -------
    dict of str to (f, psd)
        Per case id: f, shape (nf,), Hz (the case's integration grid), and the
        one-sided output PSDs |H|^2 Phi per Hz, shape (nf, ny), in the results
        file's output order.
    """
    run = _load_run(results_path) if run is None else run
    ids = _pick_cases(run, case_ids, "continuous")
    return {cid: (r.timeseries["x"], r.timeseries["y"]) for cid, r in _solve(run, ids).items()}


def _ellipse(cov2: np.ndarray, n_sigma: float, n: int = 241) -> np.ndarray:
    """Points (n, 2) of the ellipse x^T cov^-1 x = n_sigma^2, tangent to +-n_sigma sqrt(cov_ii)."""
    lam, vec = np.linalg.eigh(cov2)
    t = np.linspace(0.0, 2 * np.pi, n)
    circle = np.vstack([np.cos(t), np.sin(t)])
    return (n_sigma * vec @ (np.sqrt(np.maximum(lam, 0.0))[:, None] * circle)).T


# --------------------------------------------------------------------------- plots


def plot_time(results_path, out, *, cases=None, outputs=None) -> Path:
    """Time histories of outputs (one panel each) for discrete cases (one line each).

    Parameters
    ----------
    results_path : str or os.PathLike
    out : str or os.PathLike
        .png, .pdf or .svg.
    cases : sequence of str, optional
        Discrete case ids (default: the first ones, see :func:`time_histories`).
    outputs : sequence of str, optional
        Output names (default: every output but the gust velocity).

    Returns
    -------
    Path
    """
    out = _check_out(out)
    run = _load_run(results_path)
    ids = _pick_cases(run, cases, "discrete")
    cols = _pick_outputs(run.results, outputs, results_path)
    solved = _solve(run, ids)
    names, units = run.results.output_names, run.results.output_units
    fig = _figure(figsize=(8.0, 1.0 + 2.2 * len(cols)), layout="constrained")
    axes = fig.subplots(len(cols), 1, sharex=True, squeeze=False)[:, 0]
    for ax, j in zip(axes, cols):
        for cid in ids:
            r = solved[cid]
            t, y = r.timeseries["x"], r.timeseries["y"]
            p = run.p_1g(cid)[j]
            line, = ax.plot(t, y[:, j] + p, lw=1.2, label=cid)
            # the peaks as the file holds them (refined between samples)
            ax.plot([r.t_peak_max[j], r.t_peak_min[j]], [r.peak_max[j] + p, r.peak_min[j] + p],
                    "v", ms=4, color=line.get_color())
        ax.set_ylabel(f"{names[j]} [{units[j]}]\n{_basis(run, ids)}", fontsize="small")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]  (t = 0: gust front at x0)")
    axes[0].legend(fontsize="small", loc="best")
    fig.suptitle(_title("Time histories", ids), fontsize="medium")
    return _save(fig, out)


def plot_psd(results_path, out, *, cases=None, outputs=None) -> Path:
    """Output PSDs |H|^2 Phi (per Hz, log-log) of continuous cases.

    Parameters
    ----------
    results_path, out : str or os.PathLike
    cases : sequence of str, optional
        Continuous case ids (default: the first ones of the file).
    outputs : sequence of str, optional

    Returns
    -------
    Path
    """
    out = _check_out(out)
    run = _load_run(results_path)
    ids = _pick_cases(run, cases, "continuous")
    cols = _pick_outputs(run.results, outputs, results_path)
    solved = _solve(run, ids)
    names, units = run.results.output_names, run.results.output_units
    fig = _figure(figsize=(8.0, 1.0 + 2.2 * len(cols)), layout="constrained")
    axes = fig.subplots(len(cols), 1, sharex=True, squeeze=False)[:, 0]
    for ax, j in zip(axes, cols):
        for cid in ids:
            f, s = solved[cid].timeseries["x"], solved[cid].timeseries["y"][:, j]  # per Hz
            keep = (f > 0) & (s > 0)
            ax.loglog(f[keep], s[keep], lw=1.2, label=cid)
        ax.set_ylabel(f"PSD {names[j]}, incremental\n[({units[j]})$^2$/Hz]")
        ax.grid(True, which="both", alpha=0.3)
    axes[-1].set_xlabel("f [Hz]")
    axes[0].legend(fontsize="small", loc="best")
    fig.suptitle(_title("Output PSDs", ids), fontsize="medium")
    return _save(fig, out)


def _critical(values, ids, mask, largest):
    ok = mask & np.isfinite(values)
    if not ok.any():
        return math.nan, ""
    rows = np.flatnonzero(ok)
    i = rows[np.argmax(values[rows]) if largest else np.argmin(values[rows])]
    return float(values[i]), str(ids[i])


def plot_envelope(results_path, out, *, outputs=None) -> Path:
    """Bar charts of the load envelope per output with the critical case ids.

    Bars: largest peak_max and smallest peak_min over ``ok`` discrete cases,
    largest rms over ``ok`` continuous cases (incremental values, as stored).

    Parameters
    ----------
    results_path, out : str or os.PathLike
    outputs : sequence of str, optional

    Returns
    -------
    Path
    """
    from gustloads.results import read_results

    out = _check_out(out)
    r = read_results(results_path)
    cols = _pick_outputs(r, outputs, results_path)
    ids, st, kind = r.cases["id"], r.cases["status"], r.cases["gust_kind"]
    disc = (st == "ok") & (kind == "discrete")
    cont = (st == "ok") & (kind == "continuous")
    if not (disc.any() or cont.any()):
        raise ResultsError(f"{results_path}: no case with status ok; nothing to plot")
    bars = [("max peak_max", "peak_max", disc, True), ("min peak_min", "peak_min", disc, False),
            ("max rms", "rms", cont, True)]
    ncol = min(3, len(cols))
    nrow = math.ceil(len(cols) / ncol)
    fig = _figure(figsize=(4.6 * ncol, 3.8 * nrow), layout="constrained")
    axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
    for ax in axes[len(cols):]:
        ax.set_visible(False)
    for ax, j in zip(axes, cols):
        labels, values, who = [], [], []
        for label, name, mask, largest in bars:
            if name not in r.results or not mask.any():
                continue
            v, cid = _critical(r.results[name][:, j], ids, mask, largest)
            labels.append(label)
            values.append(v)
            who.append(cid)
        x = np.arange(len(values))
        colors = ["tab:red", "tab:blue", "tab:green"][:len(values)]
        ax.bar(x, np.nan_to_num(values), color=colors, width=0.6)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xticks(x, [f"{lab}\n" + cid.replace("/", "/\n") for lab, cid in zip(labels, who)],
                      fontsize="x-small")
        for xi, v in zip(x, values):
            if math.isfinite(v):
                ax.annotate(f"{v:.4g}", (xi, v), ha="center",
                            va="bottom" if v >= 0 else "top", fontsize="small")
        ax.set_ylabel(f"{r.output_names[j]} [{r.output_units[j]}], incremental")
        ax.set_title(r.output_names[j])
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(f"Incremental envelope of {Path(results_path).name} (no 1-g load; "
                 f"`gustloads envelope` gives totals): {int(disc.sum())} discrete, "
                 f"{int(cont.sum())} continuous ok cases (critical case under each bar)",
                 fontsize="medium")
    return _save(fig, out)


def plot_potato(results_path, out, *, outputs, cases=None, n_sigma: float = 1.0) -> Path:
    """Correlated loads of two outputs: discrete time histories and PSD ellipses.

    Parameters
    ----------
    results_path, out : str or os.PathLike
    outputs : sequence of two str
        x-axis and y-axis outputs.
    cases : sequence of str, optional
        Discrete ids give curves (y_a(t), y_b(t)), continuous ids ellipses.
        Default: the whole sweep (no re-solve): the convex hull of every
        discrete case's correlated pairs from ``/correlated`` and the ellipse
        of every continuous case, critical cases marked
        (:func:`gustloads.report.potato_figure`).
    n_sigma : float
        Ellipse level: x^T cov^-1 x = n_sigma^2 (1: tangent to +-rms).

    Returns
    -------
    Path
    """
    out = _check_out(out)
    run = _load_run(results_path)
    if outputs is None or len(outputs) != 2:
        raise ResultsError(f"{results_path}: the potato plot needs exactly two outputs "
                           f"(--output A --output B), got {list(outputs or [])}")
    ja, jb = _pick_outputs(run.results, outputs, results_path)
    if not (n_sigma > 0 and math.isfinite(n_sigma)):
        raise ResultsError(f"{results_path}: n_sigma must be a positive number, got {n_sigma}")
    if not cases:
        from gustloads.critical import loads_envelope
        from gustloads.report import potato_figure

        r = run.results
        if not np.any(np.asarray(r.cases["status"]).astype(str) == "ok"):
            raise ResultsError(f"{results_path}: no case with status ok to plot")
        fig, _ = potato_figure(r, loads_envelope(r), ja, jb, n_sigma)
        return _save(fig, out)
    for cid in cases:
        _pick_cases(run, [cid], None)
    disc = [c for c in cases if run.kind(c) == "discrete"]
    cont = [c for c in cases if run.kind(c) == "continuous"]
    names, units = run.results.output_names, run.results.output_units
    fig = _figure(figsize=(7.0, 6.0), layout="constrained")
    ax = fig.subplots()
    if disc:
        for cid, r in _solve(run, disc).items():
            y = r.timeseries["y"]
            p = run.p_1g(cid)
            line, = ax.plot(y[:, ja] + p[ja], y[:, jb] + p[jb], lw=1.0, label=cid)
            ia, ib = np.argmax(np.abs(y[:, ja])), np.argmax(np.abs(y[:, jb]))
            ax.plot(y[[ia, ib], ja] + p[ja], y[[ia, ib], jb] + p[jb], "o", ms=4,
                    color=line.get_color())
    if cont:
        # the covariance stored with the results (PSD or Lyapunov, as solved); else solved again
        stored = {cid: run.results.covariance_of(run.by_id[cid].index) for cid in cont}
        missing = [cid for cid, c in stored.items()
                   if c is None or not np.all(np.isfinite(c[np.ix_([ja, jb], [ja, jb])]))]
        if missing:
            stored.update({cid: r.covariance for cid, r in _solve(run, missing).items()})
        covs = {cid: c[np.ix_([ja, jb], [ja, jb])] for cid, c in stored.items()}
        for cid in cont:
            cov = covs[cid]
            e = _ellipse(cov, n_sigma) + run.p_1g(cid)[[ja, jb]]
            ax.plot(e[:, 0], e[:, 1], "--", lw=1.5, label=f"{n_sigma:g} sigma ellipse, {cid}")
    basis = _basis(run, disc + cont)
    ax.set_xlabel(f"{names[ja]} [{units[ja]}], {basis}")
    ax.set_ylabel(f"{names[jb]} [{units[jb]}], {basis}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="x-small", loc="best")
    ax.set_title(_title(f"Correlated loads {names[ja]} / {names[jb]}", disc + cont, 70),
                 fontsize="medium")
    return _save(fig, out)


def _resolve_model(model):
    from gustloads.model import Model

    if isinstance(model, Model):
        return model
    from gustloads.runner import load_model

    return load_model(str(model))


def gust_column_table(model, aero, x0: float) -> np.ndarray:
    """Q_hG at the tabulated k of an aero set, referenced to ``x0``, shape (nk, n)."""
    from gustloads.aero import gust_phase, shift_reference

    L = model.reference_length
    if aero.has_boxes:
        phi = -gust_phase(aero.k, aero.x_j, x0, L) * aero.n_z  # (nk, nj)
        return np.einsum("knj,kj->kn", aero.Q_hj, phi)
    return shift_reference(aero.Q_hG, aero.k, aero.x0_G, x0, L)


def plot_spiral(model, out, *, mode=0, x0: float | None = None, mach: float | None = None,
                interpolation: str = "spline", n_points: int = 400,
                mach_tolerance: float = 0.01) -> Path:
    """Return the Q_hG spiral of one mode: Re against Im over k, table and interpolation.

    Parameters
    ----------
    model : Model, or str
        A model, a model file path or ``builtin:<name>``.
    out : str or os.PathLike
    mode : int or str
        Mode index (0-based) or name.
    x0 : float, optional
        Gust reference point, m (default: the model's, else 0).
    mach : float, optional
        Aero set (default: the first), matched within ``mach_tolerance``.
    interpolation : {"spline", "linear"}
    n_points : int
        Points of the interpolated curve, k from 0 to the largest tabulated k.

    Returns
    -------
    Path
    """
    from gustloads.aero import interpolate_aero

    out = _check_out(out)
    m = _resolve_model(model)
    aero = m.aero[0] if mach is None else m.aero_for_mach(mach, mach_tolerance)
    names = m.structure.mode_names
    if isinstance(mode, str) and not mode.lstrip("-").isdigit():
        if mode not in names:
            raise GustloadsError(f"model '{m.name}': no mode '{mode}'; modes: "
                                 + ", ".join(names))
        i = names.index(mode)
    else:
        i = int(mode)
        if not 0 <= i < m.n_modes:
            raise GustloadsError(f"model '{m.name}': mode index {i} out of range "
                                 f"0..{m.n_modes - 1}")
    if x0 is None:
        x0 = m.gust_reference_x if m.gust_reference_x is not None else 0.0
    L = m.reference_length
    table = gust_column_table(m, aero, x0)[:, i]
    kq = np.linspace(0.0, float(aero.k[-1]), n_points)
    ia = interpolate_aero(aero, kq, L=L, x0=x0, x_smooth=m.gust_reference_x,
                          method=interpolation, extrapolation="hold")
    curve = ia.Q_hG[:, i]
    fig = _figure(figsize=(7.0, 6.5), layout="constrained")
    ax = fig.subplots()
    ax.plot(curve.real, curve.imag, "-", lw=1.2, label=f"{interpolation} interpolation")
    ax.plot(table.real, table.imag, "o", ms=4, label="tabulated k")
    step = max(1, aero.k.size // 8)
    for kk, z in zip(aero.k[::step], table[::step]):
        ax.annotate(f"k={kk:g}", (z.real, z.imag), fontsize="x-small", xytext=(4, 4),
                    textcoords="offset points")
    ax.set_xlabel(f"Re Q_hG [{names[i]}]  (generalized force / q per unit w_G/V)")
    ax.set_ylabel(f"Im Q_hG [{names[i]}]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title(textwrap.fill(f"Q_hG spiral: model {m.name}, {aero.label} (Mach "
                               f"{aero.mach:g}), mode {names[i]}, x0 = {x0:g} m", 70),
                 fontsize="medium")
    return _save(fig, out)


def plot(results_path, out, kind: str, *, cases=(), outputs=(), n_sigma: float = 1.0,
         mode=0, x0: float | None = None, mach: float | None = None) -> Path:
    """Draw one plot kind of :data:`KINDS` (dispatcher of the ``plot`` command).

    For ``spiral``, ``results_path`` may also be a model file or
    ``builtin:<name>``; with a results file the model (and Mach, unless
    given) of the first selected case, or of the first case, is used.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    GustloadsError
        Unknown kind or format, missing matplotlib, or a selection error
        (:class:`ResultsError`).
    """
    if kind not in KINDS:
        raise GustloadsError(f"unknown plot kind '{kind}'; known: " + ", ".join(KINDS))
    if kind == "time":
        return plot_time(results_path, out, cases=cases, outputs=outputs)
    if kind == "psd":
        return plot_psd(results_path, out, cases=cases, outputs=outputs)
    if kind == "envelope":
        return plot_envelope(results_path, out, outputs=outputs)
    if kind == "potato":
        return plot_potato(results_path, out, outputs=list(outputs) or None, cases=cases,
                           n_sigma=n_sigma)
    ref = str(results_path)
    if not ref.startswith("builtin:"):
        from gustloads.results import open_file_kind

        if open_file_kind(ref) == "results":
            run = _load_run(ref)
            cid = _pick_cases(run, list(cases)[:1], None)[0] if cases else run.deck.cases[0].id
            case = run.by_id[cid]
            ref = case.model
            mach = case.flight.aero_set_mach if mach is None else mach
    return plot_spiral(ref, out, mode=mode, x0=x0, mach=mach)
