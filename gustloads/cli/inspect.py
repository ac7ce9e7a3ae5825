"""Reading results and decks: info, expand, envelope, report, diff and CSV export."""

from __future__ import annotations

import os
import sys

import click

from gustloads.cli.common import CONTEXT, EXIT_DIFFERENT
from gustloads.errors import GustloadsError

JSON_HELP = "Print a JSON document (docs/cli-json.md) on stdout instead of the text."


def _results_json(path) -> dict:
    """``info --json`` of a results file."""
    import numpy as np

    from gustloads.results import STATUSES, read_results
    from gustloads.warnsummary import results_warnings

    r = read_results(path)
    c = r.cases
    status = np.asarray(c["status"]).astype(str)
    ids = np.asarray(c["id"]).astype(str)
    kinds = np.asarray(c["gust_kind"]).astype(str)
    ok = status == "ok"

    def extreme(q, mask, largest, j):
        v = r.results[q][:, j]
        m = mask & np.isfinite(v)
        if not m.any():
            return {"value": None, "case": None}
        rows = np.flatnonzero(m)
        k = rows[np.argmax(v[rows]) if largest else np.argmin(v[rows])]
        return {"value": float(v[k]), "case": str(ids[k])}

    counts = {s: int(np.sum(status == s)) for s in STATUSES}
    counts.update({s: int(np.sum(status == s)) for s in sorted(set(status) - set(STATUSES))})
    a = r.attrs
    return {
        "kind": "results", "path": str(path),
        "file_format": a.get("format"), "file_format_version": a.get("format_version"),
        "complete": bool(r.complete),
        "provenance": {k: a.get(k) for k in ("generated_by", "code_sha256", "created",
                                               "deck_file", "deck_sha256", "model_name",
                                               "model_sha256")},
        "n_cases": int(r.n_cases), "status": counts,
        "warnings": results_warnings(r).as_dict(),
        "outputs": [{"name": n, "unit": u,
                     "max_peak_max": extreme("peak_max", ok & (kinds == "discrete"), True, j),
                     "min_peak_min": extreme("peak_min", ok & (kinds == "discrete"), False, j),
                     "max_rms": extreme("rms", ok & (kinds == "continuous"), True, j)}
                    for j, (n, u) in enumerate(zip(r.output_names, r.output_units))],
    }


def _model_json(m) -> dict:
    """``info --json`` of a model."""
    return {"kind": "model", "name": m.name, "n_modes": m.n_modes,
            "n_controls": m.n_controls, "n_outputs": m.n_outputs,
            "reference_length_m": m.reference_length, "gust_reference_x_m": m.gust_reference_x,
            "modes": list(m.structure.mode_names),
            "aero_sets": [{"label": a.label, "mach": a.mach, "n_k": int(a.k.size),
                           "k_min": float(a.k[0]), "k_max": float(a.k[-1])} for a in m.aero],
            "outputs": [{"name": n, "unit": u} for n, u in zip(m.outputs.names,
                                                                m.outputs.units)],
            "controls": list(m.controls.names) if m.controls is not None else []}


@click.command()
@click.argument("path")
@click.option("--verify", is_flag=True, help="Check a results file's content checksum "
              "(exit 1 on mismatch).")
@click.option("--json", "as_json", is_flag=True, help=JSON_HELP)
def info(path, verify, as_json):
    """Summarise a model file, a results file or a builtin:<name> model.

    PATH '-' reads a results or model file from stdin. For a results file:
    provenance, cases by status, per-output extremes and the cases with warnings
    by kind.
    """
    from gustloads.cli.dash import hdf5_input
    from gustloads.cli.jsonout import document, dumps

    if path.startswith("builtin:"):
        if verify:
            raise GustloadsError(f"{path}: --verify checks a results file's checksum; a "
                                 f"built-in model has none")
        from gustloads.runner.models import describe_model, load_model

        m = load_model(path)
        click.echo(dumps(document("info", **_model_json(m))) if as_json else describe_model(m))
        return
    with hdf5_input(path) as inp:
        if verify:
            from gustloads.results import verify as check

            ok, msg = check(inp.path)
            msg = inp.show(msg)
            click.echo(dumps(document("info", kind="verify", path=inp.show(inp.path),
                                      checksum_ok=ok, message=msg)) if as_json else msg)
            if not ok:
                sys.exit(EXIT_DIFFERENT)
            return
        from gustloads.results import open_file_kind, summarize

        kind = open_file_kind(inp.path)
        if kind == "results":
            click.echo(dumps(document("info", **inp.shown(_results_json(inp.path))))
                       if as_json else inp.show(summarize(inp.path)))
        else:
            from gustloads.model.hdf5 import read_model
            from gustloads.runner.models import describe_model

            m = read_model(inp.path)
            click.echo(dumps(document("info", **inp.shown(_model_json(m)))) if as_json
                       else inp.show(describe_model(m)))


@click.command()
@click.argument("deck", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--format", "fmt", type=click.Choice(["count", "table", "json", "csv"]),
              default="table", show_default=True, help="json: the same as --json.")
@click.option("--json", "as_json", is_flag=True, help=JSON_HELP)
def expand(deck, fmt, as_json):
    """Print the job list of DECK (or '-': stdin) without solving."""
    import csv
    import math

    from gustloads.cli.run import read_deck
    from gustloads.jobs import CASE_ROW_COLUMNS, case_row

    d = read_deck(deck)
    # the /cases columns of the results file, by the one flattener (jobs.case_row)
    rows = [{"index": c.index, **case_row(c)} for c in d.cases]
    if fmt == "count" and not as_json:
        click.echo(len(rows))
    elif fmt == "json" or as_json:
        from gustloads.cli.jsonout import document, dumps

        click.echo(dumps(document("expand", deck=deck, n_cases=len(rows), cases=rows)))
    elif fmt == "csv":
        w = csv.DictWriter(click.get_text_stream("stdout"),
                           fieldnames=["index", *CASE_ROW_COLUMNS])
        w.writeheader()
        # a value that does not apply (NaN) is an empty cell, as null in the JSON document
        w.writerows({k: "" if isinstance(v, float) and math.isnan(v) else v
                     for k, v in r.items()} for r in rows)
    else:
        click.echo(f"{len(rows)} cases")
        for r in rows:
            click.echo(f"{r['index']:>7}  {r['id']}")


@click.command()
@click.argument("results", type=click.Path(dir_okay=False))
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False),
              help="Write the critical cases to this CSV file: one row per critical case and "
                   "output, every output's correlated value as columns (incremental and total).")
@click.option("--json", "json_path", type=click.Path(dir_okay=False),
              help="Write the critical cases with their correlated loads as JSON ('-': stdout).")
@click.option("--output", "outputs", multiple=True, metavar="NAME",
              help="Correlated outputs shown on screen (repeatable; default the first model "
                   "outputs; files always hold all).")
@click.option("--direction", default=None, help="Only this gust direction on screen.")
@click.option("--store", is_flag=True,
              help="Also store /envelope in the results file (the content checksum is "
                   "resealed to cover it). Without it the file is only read.")
@click.option("--no-store", is_flag=True, hidden=True,
              help="Accepted for old scripts: reading only is the default now.")
@click.option("--overwrite", is_flag=True, help="Replace existing --csv / --json files.")
@click.option("--partial", "allow_partial", is_flag=True,
              help="Accept an unfinished run (.partial): the envelope of the cases done so far.")
def envelope(results, csv_path, json_path, outputs, direction, store, no_store, overwrite,
             allow_partial):
    """Critical cases per output (max and min, per gust direction) with correlated loads.

    Critical = largest total max / smallest total min (total = incremental +
    the case's 1-g load). Correlated loads: every output's value at the
    instant of the peak (discrete) or +-cov/sigma (continuous). Read-only
    unless --store. RESULTS '-' reads the results file from stdin.
    """
    from gustloads.cli.dash import STDIN, hdf5_input

    if results == "-" and store:
        raise GustloadsError("--store writes /envelope into the results file; one read from "
                             "stdin ('-') has no file to store it in")
    with hdf5_input(results) as inp:
        _envelope(inp, STDIN if results == "-" else results, csv_path, json_path, outputs,
                  direction, store, no_store, overwrite, allow_partial)


def _envelope(inp, results, csv_path, json_path, outputs, direction, store, no_store,
              overwrite, allow_partial):
    """Run the envelope command on ``inp.path``; ``results`` is the name messages show."""
    import numpy as np

    from gustloads.atomic import check_output
    from gustloads.cli.common import results_inputs, write_text_atomically
    from gustloads.critical import csv_text, loads_envelope, table_text
    from gustloads.postprocess import envelope_from, store_envelope
    from gustloads.report import default_outputs
    from gustloads.results import STATUSES, read_results

    if store and no_store:
        raise GustloadsError("--store and --no-store contradict each other")
    files = [p for p in (csv_path, json_path) if p and p != "-"]
    if len(files) == 2 and os.path.abspath(files[0]) == os.path.abspath(files[1]):
        raise GustloadsError(f"{files[0]}: named by both --csv and --json")
    if files:  # outputs are never inputs; nothing replaced unasked; before any write
        inputs = results_inputs(inp.path)
        for path in files:
            check_output(path, inputs, overwrite=overwrite, what="envelope")
    r = read_results(inp.path)
    status = np.asarray(r.cases["status"]).astype(str)
    counts = {s: int(np.sum(status == s)) for s in STATUSES}
    if not r.complete and not allow_partial:
        raise GustloadsError(f"{results}: the run is not complete ({counts['pending']} of "
                             f"{r.n_cases} cases pending): its envelope would miss them; "
                             f"finish it with --resume, or pass --partial")
    if store and not r.complete:
        raise GustloadsError(f"{results}: the run is not complete; /envelope is stored only in "
                             f"a finished file")
    missing = counts["pending"] + counts["failed"] + counts["unstable"]
    if missing:  # the envelope is over the ok cases only: say how many are not
        click.echo(f"warning: {missing} of {r.n_cases} cases have no load (pending "
                   f"{counts['pending']}, failed {counts['failed']}, unstable "
                   f"{counts['unstable']}); the envelope does not cover them", err=True)
    env = loads_envelope(r)
    names = list(r.output_names)
    for n in outputs:
        if n not in names:
            raise GustloadsError(f"{results}: no output '{n}'; outputs: " + ", ".join(names))
    if direction is not None and direction not in env.directions:
        raise GustloadsError(f"{results}: no gust direction '{direction}'; directions: "
                             + ", ".join(env.directions))
    cols = [names.index(n) for n in outputs] if outputs else default_outputs(names)
    if json_path != "-":
        click.echo(table_text(env, columns=cols, direction=direction))
    def json_doc(env):  # strict JSON, with format and format_version (docs/cli-json.md)
        from gustloads.cli.jsonout import document, dumps
        from gustloads.critical import as_json

        # the envelope covers the ok cases only: say how many are not, for scripts too
        return dumps(document("envelope", results=str(results), complete=bool(r.complete),
                              cases={s: counts[s] for s in ("ok", "pending", "failed",
                                                            "unstable")},
                              **as_json(env)))

    for path, text in ((csv_path, csv_text), (json_path, json_doc)):
        if not path:
            continue
        if path == "-":
            click.echo(text(env))
            continue
        write_text_atomically(path, text(env), what="envelope")
    if store:
        store_envelope(inp.path, envelope_from(r, env))
        click.echo(f"stored /envelope in {results} (content checksum resealed)", err=True)


@click.command()
@click.argument("results", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False),
              help="The HTML file to write ('-': stdout, once complete).")
@click.option("--load", "outputs", multiple=True, metavar="NAME",
              help="Outputs of the tables and plots (repeatable; default the first 4 model "
                   "outputs).")
@click.option("--pair", "pairs", multiple=True, metavar="A,B",
              help="A potato of outputs A and B (repeatable; default shear-bending and "
                   "bending-torsion of one station).")
@click.option("--n-sigma", default=1.0, show_default=True, type=float,
              help="Level of the continuous cases' ellipses.")
@click.option("--no-solve", is_flag=True,
              help="Skip the re-solved time histories and PSDs.")
@click.option("--overwrite", is_flag=True, help="Replace an existing report.")
def report(results, out, outputs, pairs, n_sigma, no_solve, overwrite):
    """Write a self-contained HTML report of RESULTS (readable offline).

    Provenance, run summary with warnings by kind, envelope, critical cases
    with correlated loads, whole-sweep potatoes, time histories of the
    critical discrete cases (re-solved for the report only) and PSDs of the
    critical continuous cases. The results file is only read; RESULTS '-' reads it
    from stdin.
    """
    from gustloads.atomic import check_output
    from gustloads.cli.common import results_inputs
    from gustloads.cli.dash import STDIN, file_output, hdf5_input
    from gustloads.report import build_report

    prs = []
    for p in pairs:
        parts = [x.strip() for x in p.split(",")]
        if len(parts) != 2 or not all(parts):
            raise GustloadsError(f"--pair {p!r}: expected two output names, A,B")
        prs.append(tuple(parts))
    with hdf5_input(results) as inp:
        if out != "-":  # outputs are never inputs; nothing replaced unasked
            check_output(out, results_inputs(inp.path), overwrite=overwrite, what="report")
        with file_output(out, suffix=".html") as target:
            info = build_report(inp.path, target, outputs=list(outputs) or None,
                                pairs_=prs or None, n_sigma=n_sigma, solve=not no_solve,
                                source_name=STDIN if results == "-" else None)
    click.echo(f"wrote {'stdout' if out == '-' else out}: {len(info.sections)} sections, "
               f"{info.n_images} images, in {info.seconds:.1f} s", err=True)


DIFF_EPILOG = """\b
Exit codes: 0 no value beyond tolerance; 1 differences (listed); 2 bad input
(a file that cannot be read, a negative tolerance). A value differs when
|a - b| > atol + rtol |b| (B is the reference); NaN equals NaN. Correlated
loads and covariances are relative to the larger of |b| and their load's own
peak (rms) in B's case: round-off of a value near zero is no change.
"""


@click.command(name="diff", epilog=DIFF_EPILOG)
@click.argument("a", type=click.Path(dir_okay=False))
@click.argument("b", type=click.Path(dir_okay=False))
@click.option("--rtol", default=1e-9, show_default=True, type=click.FloatRange(min=0.0),
              help="Relative tolerance (>= 0), of |b|.")
@click.option("--atol", default=0.0, show_default=True, type=click.FloatRange(min=0.0),
              help="Absolute tolerance (>= 0).")
@click.option("--top", "--most", "top", default=20, show_default=True,
              type=click.IntRange(min=0), help="Values beyond tolerance to list.")
@click.option("--all", "show_all", is_flag=True, help="List every value beyond tolerance.")
@click.option("--json", "as_json", is_flag=True, help=JSON_HELP)
def diff_cmd(a, b, rtol, atol, top, show_all, as_json):
    """Compare results file A against the reference B; exit 1 if anything moved.

    One of A and B may be '-': read from stdin. Prints the provenance of both
    files (a warning when deck, model or version differ), each output's largest
    relative and absolute change, the envelope change, then the values beyond
    tolerance, largest relative change first.
    """
    from gustloads.cli.dash import hdf5_input
    from gustloads.diffreport import diff_report, report_lines

    if a == "-" and b == "-":
        raise GustloadsError("diff: only one of A and B can be '-' (stdin)")
    with hdf5_input(a) as ia, hdf5_input(b) as ib:
        r = diff_report(ia.path, ib.path, rtol=rtol, atol=atol)
        limit = None if show_all else top
        show = ia.show if a == "-" else ib.show
        if as_json:
            from gustloads.cli.jsonout import document, dumps

            d = r.as_dict(limit)
            click.echo(dumps(document("diff", **(ia.shown(d) if a == "-" else ib.shown(d)))))
        else:
            for line in report_lines(r, limit):
                click.echo(show(line))
    if r:
        sys.exit(EXIT_DIFFERENT)


@click.command("export", context_settings=CONTEXT)
@click.argument("results", type=click.Path(dir_okay=False))
@click.option("--csv", "csv_dir", required=True, type=click.Path(file_okay=False),
              help="Folder for cases.csv, outputs.csv and one CSV per result array.")
@click.option("--overwrite", is_flag=True, help="Replace CSV files of the same names.")
def export_cmd(results, csv_dir, overwrite):
    """Export a results file as CSV tables (rows = cases, columns = outputs).

    RESULTS '-' reads the results file from stdin.
    """
    from gustloads.cli.common import results_inputs
    from gustloads.cli.dash import hdf5_input
    from gustloads.interop import export_csv

    with hdf5_input(results) as inp:
        files = export_csv(inp.path, csv_dir, overwrite=overwrite,
                           inputs=results_inputs(inp.path))
    if not files:  # pragma: no cover - export_csv always writes cases.csv
        raise GustloadsError(f"{results}: nothing exported")
    click.echo(f"wrote {len(files)} CSV files to {csv_dir}")


@click.command("deck-schema", context_settings=CONTEXT)
def deck_schema_cmd():
    """Print the JSON Schema of the deck language (for editors; docs/deck.md).

    The loader stays the authority: the schema accepts nothing it refuses, except
    for the rules listed in the schema's description (cross-field rules, files,
    models, YAML limits).
    """
    import json

    from gustloads.deck.json_schema import deck_schema

    click.echo(json.dumps(deck_schema(), indent=1, allow_nan=False))
