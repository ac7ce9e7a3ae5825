"""Every output of every command goes through one guard (issue 20): an output naming an
input is refused before anything is written, ``--overwrite`` or not; an existing output is
replaced only with ``--overwrite``, and atomically (a failed write leaves it whole)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from cli_in_process import cli_in_process

from gustloads.errors import OutputError

DECK = """format: gustloads-deck/1
name: outputs
model: model.h5
include: common.yaml
flight:
  mach: 0.0
  tas_mps: [60.0, 80.0]
  density_kgm3: 1.225
gusts:
  - kind: discrete
    gradient_m: [9.0, 30.0]
    amplitude_mps: 1.0
  - kind: continuous
    spectrum: tabulated
    psd_file: table.csv
"""
COMMON = "solver:\n  psd_grid: {kind: log, fmin_hz: 0.01, fmax_hz: 20.0, n: 200}\n"
TABLE = "frequency_hz,value\n0.0,4.0\n1.0,1.0\n10.0,0.01\n100.0,0.0001\n"
SIDE = "reference_length: 1.0\nboxes: boxes.csv\n"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A finished run of a deck with an include, a PSD table and a model file."""
    d = tmp_path_factory.mktemp("outputs")
    (d / "deck.yaml").write_text(DECK)
    (d / "common.yaml").write_text(COMMON)
    (d / "table.csv").write_text(TABLE)
    from gustloads.cli import main

    for args in (["model", "build", "typical-section", "-o", d / "model.h5"],
                 ["run", d / "deck.yaml", "-o", d / "r.h5", "-q"]):
        try:
            main([str(a) for a in args])
        except SystemExit as exc:
            assert exc.code in (0, None), args
    return d


def snapshot(folder: Path) -> dict:
    """Every file under ``folder`` (links by their target) with its bytes."""
    return {p.relative_to(folder).as_posix(): (os.readlink(p) if p.is_symlink()
                                               else p.read_bytes())
            for p in sorted(folder.rglob("*")) if p.is_file() or p.is_symlink()}


def refused(capsys, *args, expect: str) -> None:
    code, out, err = cli_in_process(capsys, *args)
    assert code == 2, (args, out, err)
    assert err.count("\n") == 1 and err.startswith("error: ") and expect in err, err
    assert "Traceback" not in err


# every command that writes, with an output naming one of its inputs ({d}: the run folder)
OVER_INPUTS = {
    "run -o model": ("run {d}/deck.yaml -o {d}/model.h5 --overwrite -q", "(model "),
    "envelope --csv results": ("envelope {d}/r.h5 --csv {d}/r.h5 --overwrite",
                               "(results file "),
    "envelope --json deck": ("envelope {d}/r.h5 --json {d}/deck.yaml --overwrite", "(deck "),
    "envelope --csv psd table": ("envelope {d}/r.h5 --csv {d}/table.csv --overwrite",
                                 "table.csv"),
    "report -o results": ("report {d}/r.h5 -o {d}/r.h5 --overwrite --no-solve",
                          "(results file "),
    "report -o include": ("report {d}/r.h5 -o {d}/common.yaml --overwrite --no-solve",
                          "common.yaml"),
    "report -o model": ("report {d}/r.h5 -o {d}/model.h5 --overwrite --no-solve", "(model "),
    "plot -o results": ("plot {d}/r.h5 --kind envelope -o {d}/r.h5 --overwrite",
                        "(results file "),
    "plot -o deck": ("plot {d}/r.h5 --kind envelope -o {d}/deck.yaml --overwrite", "(deck "),
    "plot spiral -o model": ("plot {d}/model.h5 --kind spiral -o {d}/model.h5 --overwrite",
                             "(model "),
    "plot -o link to the model": ("plot {d}/r.h5 --kind envelope -o {d}/link/model.png "
                                  "--overwrite", "(model "),
    "export --csv folder holding the results": ("export {d}/link/cases_r.h5 --csv {d}/link "
                                                "--overwrite", "(results file "),
    "model export-op4 over its model": ("model export-op4 {d}/link/model.op4 -o {d}/link "
                                        "--overwrite", "(model "),
    "model export-ss over the PSD table": ("model export-ss {d}/deck.yaml -o {d}/link/ss.npz "
                                           "--overwrite", "table.csv"),
    "model import-nastran over the side file": (
        "model import-nastran --op4 {d}/table.csv --side {d}/link/side.yaml "
        "-o {d}/link/side.yaml --overwrite", "(side file "),
    "model import-nastran over its box table": (
        "model import-nastran --op4 {d}/table.csv --side {d}/link/side.yaml "
        "-o {d}/link/boxes.csv --overwrite", "(box table "),
    "model build-fe over a file the spec names": (
        "model build-fe {d}/link/spec.yaml -o {d}/link/grid.bdf --overwrite",
        "(file named by the spec "),
}


@pytest.mark.parametrize("name", list(OVER_INPUTS))
def test_an_output_naming_an_input_is_refused_even_with_overwrite(run_dir, tmp_path, capsys,
                                                                  name):
    link = tmp_path
    (link / "model.png").symlink_to(run_dir / "model.h5")  # a link to an input is the input
    (link / "model.op4").symlink_to(run_dir / "model.h5")
    (link / "ss.npz").symlink_to(run_dir / "table.csv")
    os.link(run_dir / "r.h5", link / "cases_r.h5")  # a hard link is the same file too
    (link / "cases.csv").symlink_to(link / "cases_r.h5")
    (link / "side.yaml").write_text(SIDE)
    (link / "boxes.csv").write_text("x,n_z,zone\n0.0,1.0,0\n")
    (link / "spec.yaml").write_text("structure:\n  bdf: grid.bdf\n")
    (link / "grid.bdf").write_text("GRID,1,,0.0,0.0,0.0\n")
    before = snapshot(run_dir), snapshot(link)
    args, expect = OVER_INPUTS[name]
    code, out, err = cli_in_process(
        capsys, *args.replace("{d}/link", str(link)).format(d=run_dir).split())
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, (out, err)
    assert ": is an input (" in err and expect in err and "--overwrite or not" in err, err
    assert (snapshot(run_dir), snapshot(link)) == before  # nothing written, nothing created


# every command that writes, with an existing output and no --overwrite ({o}: that output)
EXISTING = {
    "run": "run {d}/deck.yaml -o {o} -q",
    "envelope --csv": "envelope {d}/r.h5 --csv {o}",
    "envelope --json": "envelope {d}/r.h5 --json {o}",
    "report": "report {d}/r.h5 -o {o} --no-solve",
    "plot": "plot {d}/r.h5 --kind envelope -o {o}",
    "model build": "model build typical-section -o {o}",
    "model export-ss": "model export-ss {d}/deck.yaml -o {o}",
    "model import-nastran": "model import-nastran --op4 {d}/table.csv --side {d}/table.csv "
                            "-o {o}",
}
SUFFIX = {"report": ".html", "plot": ".png", "model export-ss": ".npz", "envelope --csv": ".csv",
          "envelope --json": ".json"}


@pytest.mark.parametrize("name", list(EXISTING))
def test_an_existing_output_is_replaced_only_with_overwrite(run_dir, tmp_path, capsys, name):
    out = tmp_path / ("old" + SUFFIX.get(name, ".h5"))
    out.write_bytes(b"keep me")
    refused(capsys, *EXISTING[name].format(d=run_dir, o=out).split(),
            expect=f"{out}: exists; pass --overwrite")
    assert out.read_bytes() == b"keep me" and sorted(tmp_path.iterdir()) == [out]
    if name == "model import-nastran":
        return  # its inputs here are not an OP4 file: the guard is all this test reaches
    code, _, err = cli_in_process(capsys, *EXISTING[name].format(d=run_dir, o=out).split(),
                                  "--overwrite")
    assert code == 0, err
    assert out.read_bytes() != b"keep me" and sorted(tmp_path.iterdir()) == [out]


def test_export_csv_and_op4_refuse_existing_files_before_writing_any(run_dir, tmp_path,
                                                                     capsys):
    csv_dir = tmp_path / "csv"
    csv_dir.mkdir()
    (csv_dir / "rms.csv").write_text("keep me")  # one of the tables, not the first
    refused(capsys, "export", run_dir / "r.h5", "--csv", csv_dir,
            expect=f"{csv_dir / 'rms.csv'}: exists; pass --overwrite")
    assert [p.name for p in csv_dir.iterdir()] == ["rms.csv"]  # no table written
    assert cli_in_process(capsys, "export", run_dir / "r.h5", "--csv", csv_dir,
                          "--overwrite")[0] == 0
    assert (csv_dir / "rms.csv").read_text().startswith("index,id,")
    op4 = tmp_path / "op4"
    op4.mkdir()
    (op4 / "side.yaml").write_text("keep me")
    refused(capsys, "model", "export-op4", run_dir / "model.h5", "-o", op4,
            expect="side.yaml: exists; pass --overwrite")
    assert [p.name for p in op4.iterdir()] == ["side.yaml"]


def test_a_failed_write_leaves_the_existing_output_whole(run_dir, tmp_path, capsys,
                                                         monkeypatch):
    """The plot is saved beside the target and renamed: a disk error mid-save keeps it."""
    from matplotlib.figure import Figure

    out = tmp_path / "p.png"
    out.write_bytes(b"old picture")

    def half_then_full_disk(self, fname, **kw):
        Path(fname).write_bytes(b"half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", half_then_full_disk)
    refused(capsys, "plot", run_dir / "r.h5", "--kind", "envelope", "-o", out, "--overwrite",
            expect="No space left on device")
    assert out.read_bytes() == b"old picture" and sorted(tmp_path.iterdir()) == [out]


def test_the_guard_itself(tmp_path):
    from gustloads.atomic import check_output

    a = tmp_path / "a"
    a.write_text("x")
    with pytest.raises(OutputError, match=r"is an input \(deck "):
        check_output(tmp_path / "." / "a", [("deck", a)], overwrite=True, what="t")
    with pytest.raises(OutputError, match="is an input"):  # a companion file of the output
        check_output(tmp_path / "b", [("model", tmp_path / "b.partial")], overwrite=True,
                     what="t", companions=(".partial",))
    with pytest.raises(OutputError, match="is a folder"):
        check_output(tmp_path, [], overwrite=True, what="t")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    with pytest.raises(OutputError, match="exists"):
        check_output(tmp_path / "dangling", [], overwrite=False, what="t")
    check_output(tmp_path / "new", [a, ("model", "builtin:gta"), ("deck", "<stdin>")],
                 overwrite=False, what="t")


def test_an_os_error_anywhere_is_one_line_and_exit_2(run_dir, tmp_path, capsys, monkeypatch):
    """A full disk or another OS error that no command words itself is still one line."""
    import errno

    import gustloads.interop

    def full(*a, **kw):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "csv"))

    monkeypatch.setattr(gustloads.interop, "export_csv", full)
    refused(capsys, "export", run_dir / "r.h5", "--csv", tmp_path / "csv",
            expect=f"error: {tmp_path / 'csv'}: No space left on device")
    with pytest.raises(OSError):  # --debug: the traceback instead
        cli_in_process(capsys, "--debug", "export", run_dir / "r.h5", "--csv", tmp_path / "c")
