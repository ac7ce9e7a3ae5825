"""``gustloads model``: import and export models, export a case's state space, build built-ins."""

from __future__ import annotations

import os

import click

from gustloads.cli.common import CONTEXT
from gustloads.errors import GustloadsError


@click.group("model", context_settings=CONTEXT)
def model_group():
    """Convert models: Nastran OP4 import and export, state-space export (docs/interop.md)."""


def _shown(out: str) -> str:
    """How the closing line names ``out`` (which goes to stderr for ``-``)."""
    return "stdout" if out == "-" else out


@model_group.command("import-nastran", context_settings=CONTEXT)
@click.option("--op4", "op4_files", multiple=True, required=True,
              type=click.Path(dir_okay=False),
              help="OP4 file with MHH, KHH, QHH, QHJ ... (repeat for several files).")
@click.option("--side", "side", required=True, type=click.Path(dir_okay=False),
              help="YAML side file: (Mach, k) list, reference length, boxes, names.")
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False),
              help="Model file (HDF5) to write ('-': stdout, once complete).")
@click.option("--overwrite", is_flag=True, help="Replace an existing model file.")
def import_nastran_cmd(op4_files, side, out, overwrite):
    """Build a gustloads model file from Nastran OUTPUT4 matrices."""
    from gustloads.atomic import check_output
    from gustloads.cli.dash import file_output
    from gustloads.interop import import_nastran, side_file_inputs
    from gustloads.model.hdf5 import write_model

    if out != "-":  # outputs are never inputs; nothing replaced unasked
        inputs = [("OP4 file", f) for f in op4_files] + [("side file", side)]
        check_output(out, inputs, overwrite=overwrite, what="model")
        inputs += [("box table", f) for f in side_file_inputs(side)]
        check_output(out, inputs, overwrite=overwrite, what="model")
    model = import_nastran(list(op4_files), side_file=side)
    with file_output(out, suffix=".h5") as target:
        write_model(model, target)
    sets = ", ".join(f"{a.label} ({a.k.size} k)" for a in model.aero)
    click.echo(f"wrote {_shown(out)}: model {model.name}, {model.n_modes} modes, "
               f"{model.n_controls} control surfaces, {model.n_outputs} outputs; aero {sets}",
               err=out == "-")


@model_group.command("export-op4", context_settings=CONTEXT)
@click.argument("model")
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Folder for model.op4, side.yaml and boxes.csv (created if missing).")
@click.option("--binary", is_flag=True, help="Binary (little-endian) OP4 instead of text.")
@click.option("--single", is_flag=True,
              help="Single precision (rounds to float32: not a lossless export).")
@click.option("--overwrite", is_flag=True, help="Replace existing files in the folder.")
def export_op4_cmd(model, out_dir, binary, single, overwrite):
    """Write MODEL (a model file or builtin:<name>) as OP4 matrices plus a side file."""
    from gustloads.interop import export_op4
    from gustloads.runner import load_model

    m = load_model(model)
    side = export_op4(m, out_dir, binary=binary, precision="single" if single else "double",
                      overwrite=overwrite, inputs=[("model", model)])
    click.echo(f"wrote {os.path.join(out_dir, 'model.op4')} and {side}")


@model_group.command("export-ss", context_settings=CONTEXT)
@click.argument("deck", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False),
              help="State-space file: .mat (MATLAB ss(A, B, C, D)) or .npz.")
@click.option("--case", "pattern", default=None, metavar="PATTERN",
              help="Glob on case ids: the first match sets the flight condition and the "
                   "control law (default: the first case).")
@click.option("--zone-inputs", is_flag=True,
              help="Keep one {w_G, w_G'} input pair per aerodynamic zone instead of joining "
                   "them by Pade delay filters.")
@click.option("--overwrite", is_flag=True, help="Replace an existing file.")
def export_ss_cmd(deck, out, pattern, zone_inputs, overwrite):
    """Write the state-space model (seed Eqs. 16-22) of a deck case for control design."""
    import numpy as np

    from gustloads.runner import export_state_space

    if out == "-":
        raise GustloadsError("-o -: the state-space format is chosen by the file's suffix "
                             "(.mat or .npz) and stdout has none; give a file name")
    case, ss, rfa = export_state_space(deck, out, pattern=pattern, zone_inputs=zone_inputs,
                                       overwrite=overwrite)
    top = float(np.max(ss.eigenvalues().real))
    click.echo(f"wrote {out}: case {case.id}, {ss.nx} states, inputs "
               f"{', '.join(ss.input_names)}, {ss.ny} outputs; rational fit "
               f"{rfa.form} error {rfa.error:.2e}; largest eigenvalue real part {top:.3g} 1/s")


@model_group.command(name="build")
@click.argument("name", type=click.Choice(["gta", "typical-section", "typical-section-flap"]))
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False),
              help="Model file (HDF5) to write ('-': stdout, once complete).")
@click.option("--overwrite", is_flag=True, help="Replace an existing model file.")
def build(name, out, overwrite):
    """Regenerate a built-in model into a model file (gta needs the [build] extra)."""
    from gustloads.atomic import check_output
    from gustloads.cli.dash import file_output

    if out != "-":
        check_output(out, (), overwrite=overwrite, what="model")
    from gustloads.model.hdf5 import write_model

    if name == "gta":
        from gustloads.builtin.gta import build_gta

        try:
            model = build_gta()
        except ImportError as exc:
            raise GustloadsError(f"building gta needs panelaero: pip install "
                                 f"'gustloads[build]' ({exc})") from exc
    else:
        from gustloads.builtin import load_builtin

        model = load_builtin(name)
    with file_output(out, suffix=".h5") as target:
        write_model(model, target)
    click.echo(f"wrote {_shown(out)}: model {model.name}", err=out == "-")


@model_group.command("build-fe", context_settings=CONTEXT)
@click.argument("spec", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False),
              help="Model file (HDF5) to write ('-': stdout, once complete).")
@click.option("--overwrite", is_flag=True, help="Replace an existing model file.")
@click.option("-q", "--quiet", is_flag=True, help="Only the final line.")
def build_fe_cmd(spec, out, overwrite, quiet):
    """Build a model from finite-element matrices and panel cards (docs/own-aircraft.md).

    SPEC is a YAML file naming the bdf files (grids, RBE2, CAERO1, SET1, MONPNT1 ...),
    the exported KGG/MGG/GM matrices (*.mtx.h5 or OP4) and the modes, Mach numbers,
    reduced frequencies, splines and monitor stations wanted.
    """
    from gustloads.cli.dash import file_output
    from gustloads.fe.build import build_fe_file

    err = out == "-"  # stdout carries the model: every line goes to stderr
    say = (lambda s: None) if quiet else (lambda s: click.echo(s, err=err))
    with file_output(out, suffix=".h5") as target:
        model, rep, fp = build_fe_file(spec, target, overwrite=overwrite, log=say)
    if not quiet:
        for line in rep.lines():
            click.echo(line, err=err)
    sets = ", ".join(f"{a.label} ({a.k.size} k)" for a in model.aero)
    click.echo(f"wrote {_shown(out)}: model {model.name}, {model.n_modes} modes, "
               f"{model.aero[0].x_j.size} boxes, {model.n_outputs} outputs; aero {sets}; "
               f"fingerprint {fp[:16]}", err=err)
