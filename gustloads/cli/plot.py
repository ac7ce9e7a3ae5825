"""``gustloads plot``: figures of a results file or a model."""

from __future__ import annotations

import click

from gustloads.cli.common import CONTEXT


@click.command("plot", context_settings=CONTEXT)
@click.argument("source")
@click.option("--kind", required=True, type=click.Choice(["time", "psd", "envelope", "potato",
                                                          "spiral"]),
              help="time histories, output PSDs, load envelope, correlated-load potato, "
                   "or Q_hG spiral.")
@click.option("--case", "cases", multiple=True, help="Case id or glob on case ids "
              "(repeatable; a glob selects the ok cases of the needed kind it matches); "
              "default: the first cases of the needed kind.")
@click.option("--output", "outputs", multiple=True, help="Output name (repeatable); potato "
              "needs exactly two.")
@click.option("-o", "--out", "out", required=True, type=click.Path(dir_okay=False),
              help="Image file: .png, .pdf or .svg ('-': PNG on stdout).")
@click.option("--n-sigma", default=1.0, show_default=True, type=float,
              help="potato: ellipse level in rms.")
@click.option("--mode", default="0", show_default=True,
              help="spiral: mode name or 0-based index.")
@click.option("--x0", type=float, default=None, help="spiral: gust reference point, m.")
@click.option("--mach", type=float, default=None, help="spiral: Mach number of the aero set.")
@click.option("--overwrite", is_flag=True, help="Replace an existing image file.")
def plot_cmd(source, kind, cases, outputs, out, n_sigma, mode, x0, mach, overwrite):
    """Plot SOURCE, a results file (spiral: also a model file or builtin:<name>).

    SOURCE '-' reads the file from stdin. Needs matplotlib (pip install matplotlib).
    """
    from gustloads.atomic import check_output
    from gustloads.cli.dash import file_output, hdf5_input
    from gustloads.plots import plot

    with hdf5_input(source) as inp:
        if out != "-":  # outputs are never inputs; nothing replaced unasked
            check_output(out, _inputs(inp.path), overwrite=overwrite, what="plot")
        with file_output(out, suffix=".png") as target:
            path = plot(inp.path, target, kind, cases=list(cases), outputs=list(outputs),
                        n_sigma=n_sigma, mode=mode, x0=x0, mach=mach)
    # with -o - stdout carries the image: the note goes to stderr
    click.echo(f"wrote {'stdout (PNG)' if out == '-' else path}", err=out == "-")


def _inputs(source) -> list:
    """Return what a plot of SOURCE reads: a results file and its run's inputs, or a model."""
    if source.startswith("builtin:"):
        return []
    from gustloads.results import open_file_kind

    if open_file_kind(source) == "results":
        from gustloads.cli.common import results_inputs

        return results_inputs(source)
    return [("model", source)]
