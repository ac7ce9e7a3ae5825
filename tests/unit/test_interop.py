"""Nastran OP4 import/export of models, CSV export of results, and their CLI commands."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import click
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from gustloads.cli.inspect import export_cmd
from gustloads.cli.model import model_group
from gustloads.errors import ModelError, OutputError
from gustloads.interop import DEFAULT_SIGNS, export_csv, export_op4, import_nastran
from gustloads.jobs import FlightCondition
from gustloads.model import AeroSet, Model
from gustloads.model.hdf5 import model_fingerprint, read_model
from gustloads.op4 import read_op4_list, write_op4
from gustloads.plots import gust_column_table
from gustloads.results import read_results
from gustloads.runner import load_model
from gustloads.solver import frequency_response

ROOT = Path(__file__).resolve().parents[2]
DECK = ROOT / "decks" / "typical_section.yaml"

_AERO = ("label", "mach", "k", "Q_hh", "Q_hj", "x_j", "n_z", "zone", "Q_hG", "x0_G", "Q_hc",
         "Q_yh", "Q_yc", "Q_yj", "Q_yG")


def _same(a, b) -> bool:
    """Identical values (signed zeros included) or both None."""
    if a is None or b is None:
        return a is None and b is None
    if isinstance(a, str | float | tuple):
        return a == b
    a, b = np.asarray(a), np.asarray(b)
    return (a.dtype == b.dtype and a.shape == b.shape
            and np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes())


def assert_same_model(m1: Model, m2: Model) -> None:
    assert model_fingerprint(m1) == model_fingerprint(m2)
    for f in ("name", "description", "reference_length", "gust_reference_x"):
        assert getattr(m1, f) == getattr(m2, f), f
    for f in ("M_hh", "B_hh", "K_hh", "mode_names"):
        assert _same(getattr(m1.structure, f), getattr(m2.structure, f)), f
    for f in ("names", "units", "D0", "D1", "D2", "D2c"):
        assert _same(getattr(m1.outputs, f), getattr(m2.outputs, f)), f
    assert (m1.controls is None) == (m2.controls is None)
    if m1.controls is not None:
        assert m1.controls.names == m2.controls.names
        assert _same(m1.controls.M_hc, m2.controls.M_hc)
    s1 = sorted(m1.aero, key=lambda a: a.mach)
    s2 = sorted(m2.aero, key=lambda a: a.mach)
    assert len(s1) == len(s2)
    for a, b in zip(s1, s2):
        for f in _AERO:
            assert _same(getattr(a, f), getattr(b, f)), (a.label, f)


def _frf(model, mach=0.0, x0=None):
    flight = FlightCondition(mach=mach, tas_mps=100.0, density_kgm3=1.225)
    omega = np.linspace(0.0, 2 * np.pi * 20.0, 241)  # k up to 1.26 with L = 1 m
    return frequency_response(model, flight, omega, x0=x0)


def _form_b_model() -> Model:
    """Typical section with a ready gust column (Q_hG, Q_yG) and two Mach numbers."""
    base = load_model("builtin:typical-section")
    a = base.aero[0]
    x0 = -0.5
    qhg = gust_column_table(base, a, x0)
    # the output gust column from the per-box form, Q_yG = Q_yj phi
    phi = qhg[:, :1] / a.Q_hj[:, :1, 0]
    qyg = a.Q_yj[:, :, 0] * phi
    sets = []
    c = np.ascontiguousarray  # strided tables would change BLAS rounding, not the model
    for label, mach, keep in (("low", 0.0, slice(None)), ("high", 0.3, slice(0, None, 2))):
        sets.append(AeroSet(label=label, mach=mach, k=c(a.k[keep]), Q_hh=c(a.Q_hh[keep]),
                            Q_hG=c(qhg[keep]), x0_G=x0, Q_yh=c(a.Q_yh[keep]),
                            Q_yG=c(qyg[keep])))
    return Model(name="ts-ready-gust", reference_length=base.reference_length,
                 structure=base.structure, aero=tuple(sets), outputs=base.outputs,
                 gust_reference_x=0.25, description="")


@pytest.mark.parametrize("binary", [False, True], ids=["text", "binary"])
@pytest.mark.parametrize("name", ["typical-section", "typical-section-flap"])
def test_export_import_identical(tmp_path, name, binary):
    m = load_model(f"builtin:{name}")
    side = export_op4(m, tmp_path, binary=binary)
    m2 = import_nastran([tmp_path / "model.op4"], side_file=side)
    assert_same_model(m, m2)
    r1, r2 = _frf(m), _frf(m2)
    assert np.array_equal(r1.H, r2.H) and np.array_equal(r1.xi, r2.xi)


def test_export_import_ready_gust_two_machs(tmp_path):
    m = _form_b_model()
    side = export_op4(m, tmp_path)
    s = yaml.safe_load(side.read_text())
    assert s["mach"] == [0.0, 0.3] and isinstance(s["k"][0], list)  # one k list per Mach
    assert s["gust_x0"] == -0.5 and "boxes" not in s
    m2 = import_nastran(tmp_path / "model.op4", side_file=side)
    assert_same_model(m, m2)
    for mach in (0.0, 0.3):
        assert np.array_equal(_frf(m, mach, x0=2.0).H, _frf(m2, mach, x0=2.0).H)


def test_exported_layout_is_one_block_per_pair(tmp_path):
    m = load_model("builtin:typical-section")
    export_op4(m, tmp_path)
    mats = read_op4_list(tmp_path / "model.op4")
    names = [x.name for x in mats]
    nk = m.aero[0].k.size
    assert names[:3] == ["MHH", "BHH", "KHH"]
    assert names.count("QHH") == nk and names.count("QHJ") == nk
    qhh = [x.data for x in mats if x.name == "QHH"]
    assert qhh[5].shape == (2, 2) and mats[names.index("QHH")].ntype == 4
    assert np.array_equal(qhh[5], -m.aero[0].Q_hh[5])  # Nastran sign: force on the structure
    assert DEFAULT_SIGNS["QHH"] == -1 and DEFAULT_SIGNS["QHJ"] == 1


def _nastran_files(tmp_path, m: Model, layout: str, order):
    """OP4 and side file as Nastran would give them: (Mach, k) pairs in ``order``."""
    a = m.aero[0]
    n = m.n_modes
    q = [-a.Q_hh[i] for i in order]
    j = [a.Q_hj[i] for i in order]
    mats = [("MHH", m.structure.M_hh), ("BHH", m.structure.B_hh), ("KHH", m.structure.K_hh),
            ("D0", m.outputs.D0), ("D1", m.outputs.D1), ("D2", m.outputs.D2)]
    if layout == "list":
        mats += [("QHH", b) for b in q] + [("QHJ", b) for b in j]
    elif layout == "columns":
        mats += [("QHH", np.hstack(q)), ("QHJ", np.hstack(j))]
    else:
        mats += [("QHH", np.vstack(q)), ("QHJ", np.vstack(j))]
    mats += [("QYH", b) for b in (a.Q_yh[i] for i in order)]
    mats += [("QYJ", -a.Q_yj[i]) for i in order]
    # a second file: the split across files does not matter
    write_op4(tmp_path / "struct.op4", mats[:6], binary=True, endian="big")
    write_op4(tmp_path / "aero.op4", mats[6:])
    (tmp_path / "boxes.csv").write_text("x_m,n_z\n0.0,1.0\n")
    side = {"name": m.name, "description": m.description, "refc": 2.0 * m.reference_length,
            "gust_reference_x": m.gust_reference_x, "boxes": "boxes.csv",
            "pairs": [[0.0, float(a.k[i])] for i in order], "labels": [a.label],
            "mode_names": list(m.structure.mode_names),
            "outputs": [{"name": x, "unit": u} for x, u in zip(m.outputs.names, m.outputs.units)]}
    (tmp_path / "side.yaml").write_text(yaml.safe_dump(side))
    assert n == 2
    return [tmp_path / "struct.op4", tmp_path / "aero.op4"], tmp_path / "side.yaml"


@pytest.mark.parametrize("layout", ["list", "columns", "rows"])
def test_import_nastran_layouts_and_pair_order(tmp_path, layout):
    m = load_model("builtin:typical-section")
    nk = m.aero[0].k.size
    # MKAERO1 cards give the pairs card by card, not sorted: shuffle them
    order = list(np.random.default_rng(3).permutation(nk))
    files, side = _nastran_files(tmp_path, m, layout, order)
    m2 = import_nastran(files, side_file=side)
    assert_same_model(m, m2)


def test_import_without_outputs_gives_modal_coordinates(tmp_path):
    m = load_model("builtin:typical-section")
    a = m.aero[0]
    write_op4(tmp_path / "m.op4", [("MHH", m.structure.M_hh), ("KHH", m.structure.K_hh)]
              + [("QHH", -q) for q in a.Q_hh] + [("QHJ", q) for q in a.Q_hj])
    (tmp_path / "b.csv").write_text("x,n_z,zone\n0.0,1.0,0\n")
    (tmp_path / "s.yaml").write_text(f"reference_length: 1.0\nmach: 0.0\nk: "
                                     f"{[float(v) for v in a.k]}\nboxes: b.csv\n")
    m2 = import_nastran([tmp_path / "m.op4"], side_file=tmp_path / "s.yaml")
    assert m2.outputs.names == ("mode1", "mode2") and np.array_equal(m2.outputs.D0, np.eye(2))
    assert m2.name == "s" and m2.aero[0].label == "M0.00"
    assert np.array_equal(m2.aero[0].Q_hh, a.Q_hh)
    assert not np.any(m2.structure.B_hh)  # BHH absent: no damping


# --------------------------------------------------------------------------- errors


@pytest.fixture
def exported(tmp_path):
    m = load_model("builtin:typical-section")
    side = export_op4(m, tmp_path / "x")
    return m, tmp_path / "x" / "model.op4", side


def _edit_side(side: Path, drop=(), **set_):
    s = yaml.safe_load(side.read_text())
    for k in drop:
        s.pop(k)
    s.update(set_)
    side.write_text(yaml.safe_dump(s))


def test_side_missing_k(exported):
    _, op4, side = exported
    _edit_side(side, drop=["k"])
    with pytest.raises(ModelError, match=rf"{side}: missing key 'k': expected the reduced "
                                         r"frequencies"):
        import_nastran([op4], side_file=side)


def test_side_missing_mach(exported):
    _, op4, side = exported
    _edit_side(side, drop=["mach"])
    with pytest.raises(ModelError, match=rf"{side}: missing key 'mach': expected the Mach"):
        import_nastran([op4], side_file=side)


def test_side_unknown_key_and_missing_length(exported):
    _, op4, side = exported
    _edit_side(side, machs=[0.0])
    with pytest.raises(ModelError, match=r"unknown key 'machs' \(did you mean 'mach'\?\)"):
        import_nastran([op4], side_file=side)
    _edit_side(side, drop=["machs", "reference_length"])
    with pytest.raises(ModelError, match="missing key 'reference_length'"):
        import_nastran([op4], side_file=side)


def test_qhh_size_not_divisible(tmp_path, exported):
    m, op4, side = exported
    a = m.aero[0]
    nk = a.k.size
    mats = [(x.name, x.data) for x in read_op4_list(op4) if x.name != "QHH"]
    bad = np.hstack([-q for q in a.Q_hh])[:, :-1]  # 2 x (2 nk - 1)
    write_op4(op4, mats + [("QHH", bad)])
    with pytest.raises(ModelError) as e:
        import_nastran([op4], side_file=side)
    msg = str(e.value)
    assert msg.startswith(f"{op4}: QHH is 2 x {2 * nk - 1}; expected 2 x {2 * nk}")
    assert f"{nk} separate 2 x 2 matrices" in msg
    write_op4(op4, mats + [("QHH", -q) for q in a.Q_hh[:-1]])
    with pytest.raises(ModelError, match=rf"QHH occurs {nk - 1} times; expected one matrix "
                                         rf"per \(Mach, k\) pair .*{nk} in all"):
        import_nastran([op4], side_file=side)


def test_missing_matrix_and_boxes(exported):
    _, op4, side = exported
    _edit_side(side, matrices={"MHH": "MGG"})
    with pytest.raises(ModelError, match=r"matrix MGG \(MHH\) not found in the OP4 files"):
        import_nastran([op4], side_file=side)
    _edit_side(side, drop=["matrices", "boxes"])
    with pytest.raises(ModelError, match="QHJ given but no 'boxes'"):
        import_nastran([op4], side_file=side)
    (side.parent / "boxes.csv").write_text("x,n_z,zone\n0.0,1.0,0\n1.0,1.0,0\n")
    _edit_side(side, boxes="boxes.csv")
    with pytest.raises(ModelError, match=r"model\.op4: a QHJ block is 2 x 1; expected 2 x 2 "
                                         r"\(2 modes x 2 boxes per pair\)"):
        import_nastran([op4], side_file=side)


def test_repeated_pair_and_bad_sign(exported):
    m, op4, side = exported
    k = [float(v) for v in m.aero[0].k]
    k[1] = k[2]
    _edit_side(side, k=k)
    with pytest.raises(ModelError, match=r"the \(Mach, k\) pair \(0, 0.005\) is listed twice"):
        import_nastran([op4], side_file=side)
    _edit_side(side, k=[float(v) for v in m.aero[0].k], signs={"QHH": 2})
    with pytest.raises(ModelError, match=r"signs.QHH: expected 1 or -1"):
        import_nastran([op4], side_file=side)


def test_export_refuses_overwrite_and_mixed_sets(tmp_path, exported):
    m, op4, side = exported
    with pytest.raises(OutputError, match="exists; pass --overwrite"):
        export_op4(m, op4.parent)
    export_op4(m, op4.parent, overwrite=True)
    base = load_model("builtin:typical-section")
    b = _form_b_model().aero[1]
    mixed = Model(name="mixed", reference_length=1.0, structure=base.structure,
                  aero=(base.aero[0], b), outputs=base.outputs)
    with pytest.raises(ModelError, match="differ in their gust form"):
        export_op4(mixed, tmp_path / "mixed")


# --------------------------------------------------------------------------- CSV and CLI


@pytest.fixture(scope="module")
def results_file(tmp_path_factory):
    from gustloads.cli import cli

    out = tmp_path_factory.mktemp("run") / "out.h5"
    res = CliRunner().invoke(cli, ["run", str(DECK), "-o", str(out), "-q"])
    assert res.exit_code == 0, res.output
    return out


def test_export_csv(tmp_path, results_file):
    files = export_csv(results_file, tmp_path / "csv")
    r = read_results(results_file)
    names = {f.name for f in files}
    assert {"cases.csv", "outputs.csv", "peak_max.csv", "rms.csv"} <= names
    with open(tmp_path / "csv" / "cases.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:3] == ["index", "id", "status"] and len(rows) == 1 + r.n_cases
    assert [row[1] for row in rows[1:]] == list(r.cases["id"])
    with open(tmp_path / "csv" / "peak_max.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["index", "id", "lift [N/m] incremental",
                       "moment_ea [N*m/m] incremental", "plunge_acc [m/s^2] incremental",
                       "gust_velocity [m/s] incremental"]
    for i, row in enumerate(rows[1:]):
        want = r.results["peak_max"][i]
        got = np.array([float(v) if v else math.nan for v in row[2:]])
        assert np.array_equal(got, want, equal_nan=True)  # exact (repr), NaN empty
    assert rows[3][2:] == ["", "", "", ""]  # the continuous case has no peaks
    with open(tmp_path / "csv" / "a_bar.csv", newline="") as fh:
        assert next(csv.reader(fh))[2] == "lift [N/m/(m/s)] incremental"
    with open(tmp_path / "csv" / "limit_max.csv", newline="") as fh:
        assert next(csv.reader(fh))[2] == "lift [N/m] total"
    with open(tmp_path / "csv" / "t_peak_max.csv", newline="") as fh:
        assert next(csv.reader(fh))[2] == "lift [s]"
    with open(tmp_path / "csv" / "covariance.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    ny = len(r.output_names)
    assert rows[0] == ["index", "id", "output_i", "output_j", "unit", "covariance incremental",
                       "correlation"] and len(rows) == 1 + ny * (ny + 1) // 2
    k = int(r.covariance_index[0])
    cov = r.covariance_of(k)
    for row in rows[1:]:
        a, b = r.output_names.index(row[2]), r.output_names.index(row[3])
        assert int(row[0]) == k and float(row[5]) == cov[a, b]  # exact
        if a == b:
            assert float(row[5]) == pytest.approx(r.results["rms"][k, a] ** 2, rel=1e-12)
            assert float(row[6]) == pytest.approx(1.0, rel=1e-12)


def _group():
    g = click.Group()
    g.add_command(model_group)
    g.add_command(export_cmd)
    return g


def test_cli_export_import(tmp_path):
    g, runner = _group(), CliRunner()
    res = runner.invoke(g, ["model", "export-op4", "builtin:typical-section-flap", "-o",
                            str(tmp_path / "op4")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "op4" / "model.op4").exists() and (tmp_path / "op4" / "side.yaml").exists()
    out = tmp_path / "m.h5"
    args = ["model", "import-nastran", "--op4", str(tmp_path / "op4" / "model.op4"), "--side",
            str(tmp_path / "op4" / "side.yaml"), "-o", str(out)]
    res = runner.invoke(g, args)
    assert res.exit_code == 0, res.output
    assert "4 outputs" in res.output
    assert model_fingerprint(read_model(out)) == model_fingerprint(
        load_model("builtin:typical-section-flap"))
    res = runner.invoke(g, args)  # refuses to overwrite
    assert isinstance(res.exception, OutputError) and "--overwrite" in str(res.exception)
    assert runner.invoke(g, args + ["--overwrite"]).exit_code == 0
    # export again into the same folder: refused without --overwrite
    res = runner.invoke(g, ["model", "export-op4", "builtin:typical-section-flap", "-o",
                            str(tmp_path / "op4")])
    assert isinstance(res.exception, OutputError) and "exists" in str(res.exception)


def test_cli_import_error_names_side_file(tmp_path, exported):
    _, op4, side = exported
    _edit_side(side, drop=["k"])
    res = CliRunner().invoke(_group(), ["model", "import-nastran", "--op4", str(op4), "--side",
                                        str(side), "-o", str(tmp_path / "m.h5")])
    assert res.exit_code != 0 and isinstance(res.exception, ModelError)
    assert str(side) in str(res.exception) and not (tmp_path / "m.h5").exists()


def test_cli_export_csv(tmp_path, results_file):
    res = CliRunner().invoke(_group(), ["export", str(results_file), "--csv",
                                        str(tmp_path / "c")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "c" / "cases.csv").exists() and (tmp_path / "c" / "rms.csv").exists()


def test_transposed_qhj_and_renamed_matrices(tmp_path, exported):
    m, op4, side = exported
    mats = []
    for x in read_op4_list(op4):
        if x.name == "QHJ":
            mats.append(("QJH", x.data.T))  # boxes down the rows, modes across
        else:
            mats.append(("MGG" if x.name == "MHH" else x.name, x.data))
    write_op4(op4, mats)
    _edit_side(side, matrices={"MHH": "MGG", "QHJ": "QJH"}, transpose=["QHJ"])
    assert_same_model(m, import_nastran([op4], side_file=side))
