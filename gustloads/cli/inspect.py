"""Reading results and decks: info, expand, envelope, diff and CSV export."""

from __future__ import annotations

import os
import sys

import click

from gustloads.cli.common import CONTEXT, EXIT_DIFFERENT
from gustloads.errors import GustloadsError


@click.command()
@click.argument("path")
@click.option("--verify", is_flag=True, help="Check a results file's content checksum "
              "(exit 1 on mismatch).")
def info(path, verify):
    """Summarise a model file, a results file or a builtin:<name> model."""
    if verify:
        from gustloads.results import verify as check

        ok, msg = check(path)
        click.echo(msg)
        if not ok:
            sys.exit(EXIT_DIFFERENT)
        return
    if path.startswith("builtin:"):
        from gustloads.runner.models import describe_model, load_model

        click.echo(describe_model(load_model(path)))
        return
    from gustloads.results import open_file_kind, summarize

    kind = open_file_kind(path)
    if kind == "results":
        click.echo(summarize(path))
    else:
        from gustloads.model.hdf5 import read_model
        from gustloads.runner.models import describe_model

        click.echo(describe_model(read_model(path)))


@click.command()
@click.argument("deck", type=click.Path(dir_okay=False))
@click.option("--format", "fmt", type=click.Choice(["count", "table", "json", "csv"]),
              default="table", show_default=True)
def expand(deck, fmt):
    """Print the job list of DECK without solving."""
    import csv
    import json

    from gustloads.deck import load_deck

    d = load_deck(deck)
    rows = []
    for c in d.cases:
        f, g = c.flight, c.gust
        rows.append({
            "index": c.index, "id": c.id, "model": c.model_name or c.model,
            "control": c.control, "mach": f.mach, "tas_mps": f.tas_mps, "eas_mps": f.eas_mps,
            "altitude_m": f.altitude_m, "density_kgm3": f.density_kgm3,
            "gust_kind": g.kind,
            "gradient_m": getattr(g, "gradient_m", None),
            "amplitude_mps": getattr(g, "amplitude_mps", None),
            "spectrum": getattr(g, "spectrum", None),
            "sigma_mps": getattr(g, "sigma_mps", None),
        })
    if fmt == "count":
        click.echo(len(rows))
    elif fmt == "json":
        click.echo(json.dumps(rows, indent=1, default=float))
    elif fmt == "csv":
        w = csv.DictWriter(sys.stdout, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    else:
        click.echo(f"{len(rows)} cases")
        for r in rows:
            click.echo(f"{r['index']:>7}  {r['id']}")


@click.command()
@click.argument("results", type=click.Path(dir_okay=False))
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False),
              help="Also write the envelope table to this CSV file.")
@click.option("--no-store", is_flag=True, help="Do not store /envelope in the results file.")
@click.option("--overwrite", is_flag=True, help="Replace an existing --csv file.")
@click.option("--partial", "allow_partial", is_flag=True,
              help="Accept an unfinished run (.partial): the envelope of the cases done so far.")
def envelope(results, csv_path, no_store, overwrite, allow_partial):
    """Per-output maximum and minimum total load over all ok cases, with the critical case."""
    import csv
    import io

    import numpy as np

    from gustloads.cli.common import refuse_input_as_output, write_text_atomically
    from gustloads.postprocess import envelope as compute
    from gustloads.postprocess import store_envelope
    from gustloads.results import STATUSES, read_results

    if csv_path:
        refuse_input_as_output(csv_path, [results, results + ".partial"], "envelope table")
        if os.path.lexists(csv_path) and not overwrite:
            raise GustloadsError(f"{csv_path}: exists; pass --overwrite to replace it")
    r = read_results(results)
    status = np.asarray(r.cases["status"]).astype(str)
    counts = {s: int(np.sum(status == s)) for s in STATUSES}
    if not r.complete and not allow_partial:
        raise GustloadsError(f"{results}: the run is not complete ({counts['pending']} of "
                             f"{r.n_cases} cases pending): its envelope would miss them; "
                             f"finish it with --resume, or pass --partial")
    env = compute(results)
    rows = list(zip(env.outputs, env.units, env.max, env.max_case, env.min, env.min_case))
    # the envelope is over the ok cases only: say how many are not
    click.echo(f"cases: {r.n_cases} ({', '.join(f'{s} {n}' for s, n in counts.items())}); "
               f"envelope over the {counts['ok']} ok cases")
    if counts["pending"] or counts["failed"] or counts["unstable"]:
        click.echo(f"warning: {counts['pending'] + counts['failed'] + counts['unstable']} "
                   f"cases have no load (pending {counts['pending']}, failed "
                   f"{counts['failed']}, unstable {counts['unstable']}); the envelope does not "
                   f"cover them", err=True)
    w = max([len(r[0]) for r in rows] + [6])
    click.echo(f"{'output':<{w}}  {'unit':<8} {'max':>14}  {'min':>14}  critical cases (max; min)")
    for name, unit, vmax, cmax, vmin, cmin in rows:
        click.echo(f"{name:<{w}}  {unit:<8} {vmax:>14.6g}  {vmin:>14.6g}  {cmax}; {cmin}")
    if csv_path:
        buf = io.StringIO(newline="")
        cw = csv.writer(buf)
        cw.writerow(["output", "unit", "max", "max_case", "min", "min_case"])
        cw.writerows(rows)
        write_text_atomically(csv_path, buf.getvalue(), overwrite=overwrite,
                              what="envelope table")
    if not no_store and r.complete:
        store_envelope(results, env)


@click.command(name="diff")
@click.argument("a", type=click.Path(dir_okay=False))
@click.argument("b", type=click.Path(dir_okay=False))
@click.option("--rtol", default=1e-9, show_default=True, type=float)
@click.option("--atol", default=0.0, show_default=True, type=float)
@click.option("--most", default=50, show_default=True, type=int, help="Rows to list.")
def diff_cmd(a, b, rtol, atol, most):
    """Compare two results files; exit 1 if anything differs beyond tolerance.

    Everything is compared (gustloads.compare): results, covariances, case parameters,
    statuses, errors, warnings, outputs and provenance.
    """
    from gustloads.compare import compare_files

    d = compare_files(a, b, rtol=rtol, atol=atol)
    if not d:
        click.echo(f"no differences (rtol={rtol:g}, atol={atol:g})")
        return

    def show(v):
        return f"{v:.10g}" if isinstance(v, float) else repr(v)

    click.echo(f"{len(d)} differences beyond rtol={rtol:g}, atol={atol:g}:")
    for x in d[:most]:
        what = "  ".join(p for p in (x.kind, x.case, x.item, x.quantity) if p)
        click.echo(f"  {what}: {show(x.a)} -> {show(x.b)}")
    if len(d) > most:
        click.echo(f"  ... {len(d) - most} more")
    sys.exit(EXIT_DIFFERENT)



@click.command("export", context_settings=CONTEXT)
@click.argument("results", type=click.Path(dir_okay=False))
@click.option("--csv", "csv_dir", required=True, type=click.Path(file_okay=False),
              help="Folder for cases.csv, outputs.csv and one CSV per result array.")
def export_cmd(results, csv_dir):
    """Export a results file as CSV tables (rows = cases, columns = outputs)."""
    from gustloads.interop import export_csv

    files = export_csv(results, csv_dir)
    if not files:  # pragma: no cover - export_csv always writes cases.csv
        raise GustloadsError(f"{results}: nothing exported")
    click.echo(f"wrote {len(files)} CSV files to {csv_dir}")
