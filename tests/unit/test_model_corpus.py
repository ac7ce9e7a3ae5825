"""The bad-file corpus for model and results files, and the solver's numerical guards.

Each model case starts from ``write_model(load_builtin('typical-section'))``
and corrupts one thing with h5py (or writes something that is no model file
at all); each results case starts from a complete results file of the
example deck. Every case must be refused

* in-process by ``read_model`` / ``summarize`` with exactly the expected
  message, which names the file and the dataset or attribute;
* by ``gustloads.cli.main`` in-process: ``info FILE`` (and, for model files,
  ``validate`` of a deck that uses the model) with exit code 2 and exactly
  ``error: <message>`` on stderr;
* for a subset, by the real CLI in subprocesses, leaving an existing output
  file byte-identical.

No case may execute code: one plants a pickle payload that would create a
file when unpickled, and every reader is run with ``pickle`` disabled.

The last part covers models that pass the reader but are numerically
hostile: the condition-number guard, the non-finite guard, refused and
counted extrapolation, unstable flutter flagged, and failure isolation.
"""

from __future__ import annotations

import os
import pickle
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import h5py
import numpy as np
import pytest
from cli_in_process import cli_in_process

from gustloads.builtin import load_builtin
from gustloads.builtin.typical_section import make_model
from gustloads.deck import load_deck
from gustloads.errors import ModelError, ResultsError, SolveError
from gustloads.jobs import Case, ContinuousGust, DiscreteGust, FlightCondition, SolverSettings
from gustloads.model import AeroSet, Model, Outputs, Structure
from gustloads.model.hdf5 import read_model, write_model
from gustloads.results import ResultsWriter, read_results, summarize
from gustloads.runner import Job, run_cases, run_job
from gustloads.solver import RESIDUAL_LIMIT, frequency_response

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "decks" / "typical_section.yaml"
A = "/aero/M0.00"  # the typical section's only aero set


# --------------------------------------------------------------------------- editing helpers


def _put(f, name, value, **kw):
    """Replace (or create) dataset ``name``."""
    if name in f:
        del f[name]
    f.create_dataset(name, data=value, **kw)


def _set_entry(name, index, value):
    def edit(f):
        a = f[name][()]
        a[index] = value
        _put(f, name, a)
    return edit


def _delete(name):
    def edit(f):
        del f[name]
    return edit


def _attr(obj, key, value):
    def edit(f):
        if value is None:
            del f[obj].attrs[key]
        else:
            f[obj].attrs[key] = value
    return edit


def _dataset(name, value, **kw):
    def edit(f):
        _put(f, name, value, **kw)
    return edit


def _scaled(name, factor):
    def edit(f):
        _put(f, name, f[name][()] * factor)
    return edit


def _k_repeated(f):
    k = f[f"{A}/k"][()]
    k[4] = k[3]
    _put(f, f"{A}/k", k)


def _k_reversed(f):
    _put(f, f"{A}/k", f[f"{A}/k"][()][::-1])


def _no_gust_forcing(f):
    for name in ("Q_hj", "x_j", "n_z", "zone", "Q_yj"):
        del f[f"{A}/{name}"]


def _form_b_without_x0(f):
    q = f[f"{A}/Q_hj"][()][:, :, 0]
    for name in ("Q_hj", "x_j", "n_z", "zone", "Q_yj"):
        del f[f"{A}/{name}"]
    _put(f, f"{A}/Q_hG", q)  # the @x0 attribute is left out


def _mixed_gust_forms(f):
    _put(f, f"{A}/Q_yG", np.zeros((40, 3), complex))


def _same_mach_twice(f):
    f.copy(f[A], "/aero/M0.00-copy")


def _unbacked_huge_dataset(f):
    del f[f"{A}/k"]
    # 1 TiB declared, nothing stored: the file stays a few kB
    f.create_dataset(f"{A}/k", shape=(1 << 37,), dtype="f8", chunks=(1 << 16,))


def _external_link(f):
    del f["structure/K_hh"]
    f["structure/K_hh"] = h5py.ExternalLink("/etc/other-model.h5", "/structure/K_hh")


def _external_raw_storage(f):
    del f["structure/K_hh"]  # the raw bytes of another file would be read as K_hh
    f.create_dataset("structure/K_hh", shape=(2, 2), dtype="f8",
                     external=[("/etc/hostname", 0, 32)])


def _virtual_dataset(f):
    layout = h5py.VirtualLayout(shape=(2, 2), dtype="f8")
    layout[:] = h5py.VirtualSource("/etc/other-model.h5", "structure/K_hh", shape=(2, 2))
    del f["structure/K_hh"]
    f.create_virtual_dataset("structure/K_hh", layout)


def _results_external_storage(f):
    del f["results/rms"]
    f.create_dataset("results/rms", shape=(3, 4), dtype="f8",
                     external=[("/etc/hostname", 0, 96)])


def _soft_link_loop(f):
    del f["structure/M_hh"]
    f["structure/M_hh"] = h5py.SoftLink("/structure/M_hh")


class _Payload:
    """Unpickling this creates the file ``marker`` (it must never happen)."""

    def __init__(self, marker):
        self.marker = Path(marker)

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def _pickle_payload(f):
    """M_hh as opaque blobs holding a pickle that creates ``<model>.pwned`` when loaded."""
    data = pickle.dumps(_Payload(Path(f.filename).with_suffix(".pwned")))
    blob = np.void(data.ljust(512, b"."))  # pickle ignores what follows its STOP opcode
    _put(f, "structure/M_hh", np.array([[blob, blob], [blob, blob]]))


def _object_references(f):
    refs = np.array([f["structure/K_hh"].ref, f["structure/B_hh"].ref], dtype=h5py.ref_dtype)
    _put(f, "structure/M_hh", refs, dtype=h5py.ref_dtype)


def _group_for_dataset(f):
    del f["structure/M_hh"]
    f.create_group("structure/M_hh")


# --------------------------------------------------------------------------- model cases


@dataclass(frozen=True)
class BadFile:
    name: str
    expect: str  # {file} stands for the file's path
    edit: object = None  # h5py edit of a good file, or make(path) when `whole` is set
    whole: bool = False
    info: str | None = None  # what `gustloads info` says, when it is not `expect`
    deck: bool = True  # also refused through `validate` of a deck that uses it


def _text_file(path):
    path.write_text("format: gustloads-model\nname: not really\n")


def _empty_file(path):
    path.write_bytes(b"")


def _truncated(path):
    write_model(load_builtin("typical-section"), path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _folder(path):
    path.mkdir()


def _absent(path):
    pass


MODEL_CASES = [
    # non-finite entries
    BadFile("nan_in_Q_hh", "{file}: /aero/M0.00/Q_hh: non-finite entry at index (3, 1, 0)",
            _set_entry(f"{A}/Q_hh", (3, 1, 0), np.nan)),
    BadFile("inf_in_Q_hj", "{file}: /aero/M0.00/Q_hj: non-finite entry at index (7, 0, 0)",
            _set_entry(f"{A}/Q_hj", (7, 0, 0), complex(np.inf, 0))),
    BadFile("nan_in_M_hh", "{file}: /structure/M_hh: non-finite entry at index (1, 1)",
            _set_entry("structure/M_hh", (1, 1), np.nan)),
    BadFile("inf_in_K_hh", "{file}: /structure/K_hh: non-finite entry at index (0, 1)",
            _set_entry("structure/K_hh", (0, 1), -np.inf)),
    BadFile("nan_in_k", "{file}: /aero/M0.00/k: non-finite entry at index (5,)",
            _set_entry(f"{A}/k", 5, np.nan)),
    BadFile("nan_in_D0", "{file}: /outputs/D0: non-finite entry at index (2, 0)",
            _set_entry("outputs/D0", (2, 0), np.nan)),
    BadFile("inf_in_x_j", "{file}: /aero/M0.00/x_j: non-finite entry at index (0,)",
            _set_entry(f"{A}/x_j", 0, np.inf)),
    # wrong shapes
    BadFile("M_hh_not_square", "{file}: /structure/M_hh: expected a square matrix, got (2, 3)",
            _dataset("structure/M_hh", np.ones((2, 3)))),
    BadFile("B_hh_wrong_shape", "{file}: /structure/B_hh: expected shape (2, 2), got (3, 3)",
            _dataset("structure/B_hh", np.zeros((3, 3)))),
    BadFile("Q_hh_wrong_nk",
            "{file}: /aero/M0.00/Q_hh: expected shape (40, 2, 2), got (39, 2, 2)",
            _dataset(f"{A}/Q_hh", np.zeros((39, 2, 2), complex))),
    BadFile("Q_hj_wrong_modes",
            "{file}: /aero/M0.00/Q_hj: expected shape (40, 2, *), got (40, 3, 1)",
            _dataset(f"{A}/Q_hj", np.zeros((40, 3, 1), complex))),
    BadFile("x_j_wrong_length", "{file}: /aero/M0.00/x_j: expected shape (1), got (2,)",
            _dataset(f"{A}/x_j", np.zeros(2))),
    BadFile("D1_wrong_shape", "{file}: /outputs/D1: expected shape (3, 2), got (3, 3)",
            _dataset("outputs/D1", np.zeros((3, 3)))),
    BadFile("k_scalar", "{file}: /aero/M0.00/k: expected shape (*), got ()",
            _dataset(f"{A}/k", 1.0)),
    BadFile("too_many_mode_names", "{file}: /structure/mode_names: expected 2 names, got 3",
            _dataset("structure/mode_names", np.array(["h", "a", "b"], dtype=object),
                     dtype=h5py.string_dtype())),
    BadFile("too_few_units", "{file}: /outputs/units: expected 3 names, got 2",
            _dataset("outputs/units", np.array(["N", "N m"], dtype=object),
                     dtype=h5py.string_dtype())),
    BadFile("no_modes", "{file}: /structure/M_hh: the model has no modes",
            _dataset("structure/M_hh", np.zeros((0, 0)))),
    # reduced frequencies
    BadFile("k_repeated", "{file}: /aero/M0.00/k: expected strictly increasing values, "
            "k[3]=0.01 >= k[4]=0.01", _k_repeated),
    BadFile("k_decreasing", "{file}: /aero/M0.00/k: expected strictly increasing values, "
            "k[0]=4.0 >= k[1]=3.75", _k_reversed),
    BadFile("k_negative", "{file}: /aero/M0.00/k: expected k >= 0, got -0.1",
            _set_entry(f"{A}/k", 0, -0.1)),
    BadFile("k_single", "{file}: /aero/M0.00/k: expected at least 2 reduced frequencies, got 1",
            _dataset(f"{A}/k", np.array([0.5]))),
    # the mass matrix
    BadFile("M_hh_not_symmetric", "{file}: /structure/M_hh: expected a symmetric matrix",
            _set_entry("structure/M_hh", (0, 1), 5.0)),
    BadFile("M_hh_indefinite", "{file}: /structure/M_hh: expected a positive definite matrix",
            _scaled("structure/M_hh", -1.0)),
    BadFile("M_hh_singular", "{file}: /structure/M_hh: expected a positive definite matrix",
            _dataset("structure/M_hh", np.array([[1.0, 1.0], [1.0, 1.0]]))),
    # missing datasets, groups, attributes
    BadFile("missing_K_hh", "{file}: missing dataset /structure/K_hh", _delete("structure/K_hh")),
    BadFile("missing_M_hh", "{file}: missing dataset /structure/M_hh", _delete("structure/M_hh")),
    BadFile("missing_Q_hh", "{file}: missing dataset /aero/M0.00/Q_hh", _delete(f"{A}/Q_hh")),
    BadFile("missing_k", "{file}: missing dataset /aero/M0.00/k", _delete(f"{A}/k")),
    BadFile("missing_x_j", "{file}: missing dataset /aero/M0.00/x_j", _delete(f"{A}/x_j")),
    BadFile("missing_D2", "{file}: missing dataset /outputs/D2", _delete("outputs/D2")),
    BadFile("missing_output_names", "{file}: missing dataset /outputs/names",
            _delete("outputs/names")),
    BadFile("missing_aero_group", "{file}: missing group /aero", _delete("aero")),
    BadFile("missing_gust_forcing", "{file}: missing dataset /aero/M0.00/Q_hj (or "
            "/aero/M0.00/Q_hG): the gust forcing", _no_gust_forcing),
    BadFile("missing_mach", "{file}: missing attribute /aero/M0.00@mach", _attr(A, "mach", None)),
    BadFile("missing_reference_length", "{file}: missing attribute @reference_length",
            _attr("/", "reference_length", None)),
    BadFile("missing_name", "{file}: missing attribute @name", _attr("/", "name", None)),
    BadFile("missing_Q_hG_x0", "{file}: missing attribute /aero/M0.00/Q_hG@x0",
            _form_b_without_x0),
    # attributes with bad values
    BadFile("reference_length_negative",
            "{file}: @reference_length: expected a positive length in m, got -1.0",
            _attr("/", "reference_length", -1.0)),
    BadFile("reference_length_text",
            "{file}: @reference_length: expected a number, got 'one metre'",
            _attr("/", "reference_length", "one metre")),
    BadFile("mach_negative",
            "{file}: /aero/M0.00@mach: expected a finite Mach number >= 0, got -0.5",
            _attr(A, "mach", -0.5)),
    BadFile("gust_reference_nan", "{file}: @gust_reference_x: expected a finite position in m",
            _attr("/", "gust_reference_x", np.nan)),
    # format and version
    BadFile("format_is_results", "{file}: not a gustloads model file (format "
            "'gustloads-results', expected 'gustloads-model')",
            _attr("/", "format", "gustloads-results"),
            info="{file}: missing attribute @generated_by"),  # info reads it as results
    BadFile("format_missing", "{file}: not a gustloads model file (no root attribute "
            "'format'; expected 'gustloads-model')", _attr("/", "format", None),
            info="{file}: not a gustloads model or results file (no root attribute 'format')"),
    BadFile("format_foreign", "{file}: not a gustloads model file (format 'nastran-op2', "
            "expected 'gustloads-model')", _attr("/", "format", "nastran-op2"),
            info="{file}: not a gustloads model or results file (format 'nastran-op2')"),
    BadFile("format_version_newer", "{file}: written by a newer gustloads (format_version 2, "
            "this reads 1)", _attr("/", "format_version", np.int64(2))),
    BadFile("format_version_zero", "{file}: @format_version: expected 1, got 0",
            _attr("/", "format_version", np.int64(0))),
    BadFile("format_version_text", "{file}: @format_version: expected a number, got '1'",
            _attr("/", "format_version", "1")),
    BadFile("format_version_fraction", "{file}: @format_version: expected an integer, got 1.5",
            _attr("/", "format_version", 1.5)),
    BadFile("format_version_missing", "{file}: missing attribute @format_version",
            _attr("/", "format_version", None)),
    # dtypes and kinds of object
    BadFile("K_hh_complex", "{file}: /structure/K_hh: expected real float64 values, got complex",
            _scaled("structure/K_hh", 1 + 0j)),
    BadFile("k_strings", "{file}: /aero/M0.00/k: expected numbers, got strings",
            _dataset(f"{A}/k", np.array(["0", "1"], dtype=object), dtype=h5py.string_dtype())),
    BadFile("M_hh_booleans", "{file}: /structure/M_hh: expected float64 values, got dtype bool",
            _dataset("structure/M_hh", np.eye(2, dtype=bool))),
    BadFile("M_hh_compound", "{file}: /structure/M_hh: expected float64 values, got dtype "
            "[('a', '<f8'), ('b', '<i4')]",
            _dataset("structure/M_hh", np.zeros((2, 2), dtype=[("a", "f8"), ("b", "i4")]))),
    BadFile("output_names_numbers", "{file}: /outputs/names: expected strings, got dtype int64",
            _dataset("outputs/names", np.arange(3))),
    BadFile("output_names_repeated", "{file}: /outputs/names: output names must be unique",
            _dataset("outputs/names", np.array(["lift", "lift", "x"], dtype=object),
                     dtype=h5py.string_dtype())),
    BadFile("zone_floats", "{file}: /aero/M0.00/zone: expected (1,) integers, got (1,) float64",
            _dataset(f"{A}/zone", np.zeros(1))),
    BadFile("mixed_gust_forms",
            "{file}: /aero/M0.00/Q_yG: give either Q_yj (with Q_hj) or Q_yG (with Q_hG)",
            _mixed_gust_forms),
    BadFile("group_for_dataset", "{file}: /structure/M_hh: expected a dataset, found a group",
            _group_for_dataset),
    BadFile("aero_set_is_a_dataset",
            "{file}: /aero/M0.50: expected a group per Mach number, found a dataset",
            _dataset("aero/M0.50", np.zeros(3))),
    BadFile("same_mach_twice", "{file}: /aero: two aero sets have the same Mach number (...",
            _same_mach_twice),
    # hostile files
    BadFile("unbacked_1TiB_dataset", "{file}: /aero/M0.00/k: declares shape (137438953472,) "
            "(1099511627776 bytes) but the file stores 0 bytes of it (damaged or hostile file)",
            _unbacked_huge_dataset),
    BadFile("external_link", "{file}: /structure/K_hh: external link to "
            "/etc/other-model.h5:/structure/K_hh (a model file must be self-contained)",
            _external_link),
    BadFile("external_raw_storage", "{file}: /structure/K_hh: raw data stored in external file "
            "'/etc/hostname'; a model file must be self-contained", _external_raw_storage),
    BadFile("virtual_dataset", "{file}: /structure/K_hh: a virtual dataset (data from other "
            "files); a model file must be self-contained", _virtual_dataset),
    BadFile("soft_link_loop", "{file}: /structure/M_hh: cannot be read (Special link traversal "
            "failed (too many links))", _soft_link_loop),
    BadFile("pickle_payload", "{file}: /structure/M_hh: expected float64 values, got dtype |V512",
            _pickle_payload),
    BadFile("object_references", "{file}: /structure/M_hh: expected shape (*, *), got (2,)",
            _object_references),
    # not a model file at all
    BadFile("text_file", "{file}: not an HDF5 file, so not a gustloads model file", _text_file,
            whole=True, info="{file}: not an HDF5 file, so not a gustloads file"),
    BadFile("empty_file", "{file}: not an HDF5 file, so not a gustloads model file", _empty_file,
            whole=True, info="{file}: not an HDF5 file, so not a gustloads file"),
    # the rest of this message is the HDF5 library's own words (they vary with its version)
    BadFile("truncated_file", "{file}: cannot open the HDF5 file (...", _truncated, whole=True),
    BadFile("folder", "{file}: is a folder, not a model file", _folder, whole=True,
            info="{file}: is a folder, not a file", deck=False),
    BadFile("missing_file", "{file}: no such model file", _absent, whole=True,
            info="{file}: no such file", deck=False),
]
MODEL_BY_NAME = {c.name: c for c in MODEL_CASES}


def matches(message: str, template: str, path) -> bool:
    """Exact match; a template ending in '...' matches as a prefix."""
    want = template.replace("{file}", str(path))
    if want.endswith("..."):
        return message.startswith(want[:-3])
    return message == want


@pytest.fixture(scope="module")
def good_model(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("good") / "model.h5"
    write_model(load_builtin("typical-section"), path)
    return path


def build(case: BadFile, folder: Path, good: Path) -> Path:
    path = (folder / f"{case.name}.h5").resolve()
    if case.whole:
        case.edit(path)
    else:
        shutil.copyfile(good, path)
        with h5py.File(path, "r+") as f:
            case.edit(f)
    return path


def deck_using(model: Path, folder: Path) -> Path:
    deck = folder / f"uses_{model.stem}.yaml"
    deck.write_text(f"format: gustloads-deck/1\nmodel: {model}\nflight:\n  mach: 0.0\n"
                    f"  tas_mps: 100.0\n  density_kgm3: 1.225\ngusts:\n  - kind: discrete\n"
                    f"    gradient_m: 10.0\n    amplitude_mps: 1.0\n")
    return deck


@pytest.fixture
def no_pickle(monkeypatch):
    """Make any unpickling fail loudly (it must never be needed)."""
    def refuse(*args, **kwargs):
        raise AssertionError("a gustloads reader tried to unpickle data")

    for name in ("load", "loads", "Unpickler"):
        monkeypatch.setattr(pickle, name, refuse)


@pytest.mark.parametrize("case", MODEL_CASES, ids=[c.name for c in MODEL_CASES])
def test_bad_model_file_refused(case, tmp_path, good_model, capsys, record, no_pickle):
    with record(f"model:{case.name}"):
        path = build(case, tmp_path, good_model)
        with pytest.raises(ModelError) as info:
            read_model(path)
        assert matches(str(info.value), case.expect, path), str(info.value)
        code, out, err = cli_in_process(capsys, "info", path)
        assert code == 2 and out == ""
        assert err.endswith("\n") and err.count("\n") == 1
        assert matches(err[len("error: "):-1], case.info or case.expect, path), err
        if case.deck:
            code, out, err = cli_in_process(capsys, "validate", deck_using(path, tmp_path))
            assert code == 2 and out == ""
            assert err.count("\n") == 1 and matches(err[len("error: "):-1], case.expect, path)
        # nothing was unpickled, nothing executed
        assert not any(p.suffix == ".pwned" for p in tmp_path.iterdir())


# --------------------------------------------------------------------------- results cases


def _res_attr(key, value):
    def edit(f):
        if value is None:
            del f.attrs[key]
        else:
            f.attrs[key] = value
    return edit


def _strings(values):
    return np.array(values, dtype=object)


def _unbacked_cases(f):
    f.attrs["n_cases"] = np.int64(1 << 34)
    del f["cases/id"]
    f.create_dataset("cases/id", shape=(1 << 34,), dtype=h5py.string_dtype(),
                     chunks=(1 << 16,))


def _results_soft_loop(f):
    del f["results/rms"]
    f["results/rms"] = h5py.SoftLink("/results/rms")


RESULTS_CASES = [
    BadFile("results_newer_version", "{file}: written by a newer gustloads (format_version 2, "
            "this reads 1)", _res_attr("format_version", np.int64(2))),
    BadFile("results_version_text", "{file}: @format_version: expected an integer, got '1'",
            _res_attr("format_version", "1")),
    BadFile("results_version_missing",
            "{file}: @format_version: expected an integer, got None",
            _res_attr("format_version", None)),
    BadFile("results_format_foreign", "{file}: not a gustloads results file (format "
            "'csv-export')", _res_attr("format", "csv-export"),
            info="{file}: not a gustloads model or results file (format 'csv-export')"),
    BadFile("results_missing_n_cases", "{file}: missing attribute @n_cases",
            _res_attr("n_cases", None)),
    BadFile("results_n_cases_text", "{file}: @n_cases: expected an integer >= 0, got 'three'",
            _res_attr("n_cases", "three")),
    BadFile("results_n_cases_negative", "{file}: @n_cases: expected an integer >= 0, got -1",
            _res_attr("n_cases", np.int64(-1))),
    BadFile("results_missing_complete", "{file}: missing attribute @complete",
            _res_attr("complete", None)),
    BadFile("results_missing_rms", "{file}: missing dataset /results/rms",
            _delete("results/rms")),
    BadFile("results_covariance_index_outside",
            "{file}: /covariance/case_index: indices outside 0 .. 2",
            _dataset("covariance/case_index", np.array([7], np.int64))),
    BadFile("results_covariance_value_shape",
            "{file}: /covariance/value: expected shape (1, 4, 4), got (1, 3, 4)",
            _dataset("covariance/value", np.zeros((1, 3, 4)))),
    BadFile("results_peak_max_shape",
            "{file}: /results/peak_max: expected shape (3, 4), got (2, 4)",
            _dataset("results/peak_max", np.zeros((2, 4)))),
    BadFile("results_peak_max_strings", "{file}: /results/peak_max: expected numbers, got strings",
            _dataset("results/peak_max", _strings([["a"] * 4] * 3), dtype=h5py.string_dtype())),
    BadFile("results_status_numbers", "{file}: /cases/status: expected strings, got dtype int64",
            _dataset("cases/status", np.arange(3))),
    BadFile("results_status_length", "{file}: /cases/status: expected shape (3,), got (2,)",
            _dataset("cases/status", _strings(["ok", "ok"]), dtype=h5py.string_dtype())),
    BadFile("results_missing_output_names", "{file}: missing dataset /outputs/name (1-D)",
            _delete("outputs/name")),
    BadFile("results_pickle_in_error", "{file}: /cases/error: expected strings, got dtype |V256",
            _dataset("cases/error", np.array([np.void(b"\x80\x04junk".ljust(256, b"."))] * 3))),
    BadFile("results_unbacked_cases", "{file}: /cases/id: declares shape (17179869184,) "
            "(137438953472 bytes) but the file stores 0 bytes of it (damaged or hostile file)",
            _unbacked_cases),
    BadFile("results_external_storage", "{file}: /results/rms: data stored in other files "
            "(virtual or external dataset); a results file must be self-contained",
            _results_external_storage),
    BadFile("results_soft_link_loop", "{file}: damaged or unreadable results file (RuntimeError: "
            "Special link traversal failed (too many links))", _results_soft_loop),
    BadFile("results_text_file", "{file}: not an HDF5 file, so not a gustloads file",
            _text_file, whole=True),
    BadFile("results_missing_file", "{file}: no such file", _absent, whole=True),
]
RESULTS_BY_NAME = {c.name: c for c in RESULTS_CASES}


def _write_results(path: Path) -> None:
    d = load_deck(EXAMPLE)
    model = load_builtin("typical-section")
    from gustloads.solver import output_names

    names, units = output_names(model)
    with ResultsWriter(path, cases=d.cases, output_names=names, output_units=units,
                       deck_sha256=d.sha256, deck_text=d.text, deck_file=str(EXAMPLE),
                       model_name=model.name, model_sha256="0" * 64,
                       generated_by="gustloads test") as w:
        for batch in run_cases(d.cases, model_loader=lambda ref: model):
            w.write(batch)


@pytest.fixture(scope="module")
def good_results(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("good") / "out.h5"
    _write_results(path)
    summarize(path)  # a good file: it reads
    return path


@pytest.mark.parametrize("case", RESULTS_CASES, ids=[c.name for c in RESULTS_CASES])
def test_bad_results_file_refused(case, tmp_path, good_results, capsys, record, no_pickle):
    with record(f"results:{case.name}"):
        path = build(case, tmp_path, good_results)
        with pytest.raises(ResultsError) as info:
            summarize(path)  # what `gustloads info` shows; it reads the file with read_results
        assert matches(str(info.value), case.expect, path), str(info.value)
        code, out, err = cli_in_process(capsys, "info", path)
        assert code == 2 and out == "" and err.count("\n") == 1
        assert matches(err[len("error: "):-1], case.info or case.expect, path), err


def test_model_file_is_not_a_results_file(good_model, record):
    with record("results:model_file_given"):
        with pytest.raises(ResultsError) as info:
            read_results(good_model)
        assert str(info.value) == (f"{good_model}: not a gustloads results file (a gustloads "
                                   f"model file)")


def test_damaged_partial_is_refused_on_resume(tmp_path, capsys, record):
    """A .partial whose /cases/status cannot be read (as after a kill in mid-write)."""
    from gustloads.runner import model_info

    with record("results:damaged_partial_on_resume"):
        d = load_deck(EXAMPLE)
        out = tmp_path / "out.h5"
        w = ResultsWriter(out, cases=d.cases, output_names=["lift"], output_units=["N/m"],
                          deck_sha256=d.sha256, deck_text=d.text, deck_file=str(EXAMPLE),
                          model_name="typical-section",
                          model_sha256=model_info("builtin:typical-section")[1],
                          generated_by="test")
        w.abort()
        partial = Path(str(out) + ".partial")
        # without its journal (which --resume would rebuild the file from; see
        # tests/cli/test_faults.py) the damaged file itself must be refused
        import shutil

        shutil.rmtree(str(partial) + ".journal")
        with h5py.File(partial, "r+") as f:
            del f["cases/status"]
            f["cases/status"] = h5py.SoftLink("/cases/status")
        before = partial.read_bytes()
        code, stdout, err = cli_in_process(capsys, "run", EXAMPLE, "-o", out, "--resume", "-q")
        assert code == 2 and stdout == "" and err.count("\n") == 1
        assert err.startswith(f"error: {partial}: damaged, cannot resume (")
        assert err.endswith("); remove it and run again\n")
        assert partial.read_bytes() == before and not out.exists()


# --------------------------------------------------------------------------- no code execution


def test_readers_never_unpickle(good_model, good_results, tmp_path, no_pickle):
    """Good files of every kind read with pickle disabled: nothing needs it."""
    read_model(good_model)
    read_results(good_results)
    summarize(good_results)
    load_deck(EXAMPLE)
    from gustloads.controlio import load_state_space

    np.savez(tmp_path / "ctrl.npz", A=-np.eye(1), B=np.eye(1), C=np.eye(1), D=np.zeros((1, 1)))
    load_state_space(tmp_path / "ctrl.npz")


def test_pickle_payload_is_refused_without_running(tmp_path, good_model):
    case = MODEL_BY_NAME["pickle_payload"]
    path = build(case, tmp_path, good_model)
    marker = path.with_suffix(".pwned")
    with h5py.File(path, "r") as f:  # the payload is real: unpickling it would run code
        assert f["structure/M_hh"].dtype.kind == "V"
    with pytest.raises(ModelError):
        read_model(path)
    assert not marker.exists()
    with h5py.File(path, "r") as f:
        blob = bytes(f["structure/M_hh"][0, 0])
    pickle.loads(blob)  # on purpose, here only
    assert marker.exists()  # ... as this proves


def test_a_controller_npz_with_objects_is_refused(tmp_path):
    from gustloads.controlio import load_state_space

    path = tmp_path / "ctrl.npz"
    np.savez(path, A=np.array([_Payload(tmp_path / "x.pwned")], dtype=object), B=np.eye(1),
             C=np.eye(1))
    with pytest.raises(ModelError, match="controller matrix 'A': expected real numbers, got "
                                         "dtype object"):
        load_state_space(path)
    assert not (tmp_path / "x.pwned").exists()


UNSAFE = [r"\bpickle\b", r"\bmarshal\b", r"(?<!_)\beval\(", r"\bexec\(", r"yaml\.load\(",
          r"yaml\.unsafe_load", r"yaml\.full_load", r"\bUnsafeLoader\b", r"\bFullLoader\b",
          r"Loader=yaml\.Loader", r"allow_pickle\s*=\s*True", r"shell\s*=\s*True"]


def test_no_code_execution_paths_in_the_package():
    """No unpickling, eval/exec or unsafe YAML loader anywhere in gustloads/."""
    bad = []
    for py in sorted((ROOT / "gustloads").rglob("*.py")):
        for n, line in enumerate(py.read_text().splitlines(), 1):
            code = line.split("#", 1)[0]
            for pat in UNSAFE:
                if re.search(pat, code):
                    bad.append(f"{py.relative_to(ROOT)}:{n}: {line.strip()}")
            if "np.load(" in code and "allow_pickle=False" not in code:
                bad.append(f"{py.relative_to(ROOT)}:{n}: np.load without allow_pickle=False")
    assert not bad, "\n".join(bad)


# --------------------------------------------------------------------------- the real CLI

SUBPROCESS = {  # case -> how the CLI meets it
    "nan_in_Q_hh": "run", "M_hh_indefinite": "run", "unbacked_1TiB_dataset": "run",
    "results_newer_version": "info",
}


@pytest.fixture(scope="module")
def cli_runs(tmp_path_factory, good_model, good_results):
    precious = good_results.read_bytes()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    procs = {}
    for name, how in SUBPROCESS.items():
        work = tmp_path_factory.mktemp(name)
        if how == "run":
            case = MODEL_BY_NAME[name]
            path = build(case, work, good_model)
            out = work / "out.h5"
            out.write_bytes(precious)
            args = ["run", deck_using(path, work), "-o", out, "--overwrite", "-q"]
        else:
            case = RESULTS_BY_NAME[name]
            path = out = build(case, work, good_results)
            args = ["info", path]
        before = {p.name: p.read_bytes() for p in work.iterdir()}
        cmd = [sys.executable, "-m", "gustloads.cli", *map(str, args)]
        procs[name] = (case, path, work, before, subprocess.Popen(
            cmd, cwd=work, env=env, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE))
    runs = {}
    for name, (case, path, work, before, p) in procs.items():
        try:
            stdout, stderr = p.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            p.kill()
            stdout, stderr = p.communicate()
        runs[name] = (case, path, work, before, p.returncode, stdout, stderr)
    return runs


@pytest.mark.parametrize("name", list(SUBPROCESS))
def test_real_cli_refuses_bad_files_and_touches_nothing(name, cli_runs, record):
    with record(("results:" if name in RESULTS_BY_NAME else "model:") + name):
        case, path, work, before, code, stdout, stderr = cli_runs[name]
        assert "Traceback" not in stderr
        assert code == 2, stderr
        lines = stderr.splitlines()
        assert len(lines) == 1 and matches(lines[0][len("error: "):], case.expect, path), stderr
        assert stdout == ""
        assert {p.name: p.read_bytes() for p in work.iterdir()} == before  # all byte-identical


def test_corpus_size():
    assert len(MODEL_CASES) + len(RESULTS_CASES) >= 60


# --------------------------------------------------------------------------- numerical guards

FLIGHT = FlightCondition(mach=0.0, tas_mps=100.0, density_kgm3=1.225)


def _undamped_oscillator(f_n: float) -> Model:
    """One mode at f_n Hz, no damping, no aerodynamic stiffness: singular at f_n."""
    w = 2 * np.pi * f_n
    return Model(name="undamped", reference_length=1.0,
                 structure=Structure(M_hh=np.eye(1), B_hh=np.zeros((1, 1)),
                                     K_hh=np.array([[w * w]])),
                 aero=(AeroSet(label="M0", mach=0.0, k=np.array([0.0, 10.0]),
                               Q_hh=np.zeros((2, 1, 1)), Q_hj=np.ones((2, 1, 1)),
                               x_j=np.zeros(1)),),
                 outputs=Outputs(names=("x",), units=("m",), D0=np.ones((1, 1)),
                                 D1=np.zeros((1, 1)), D2=np.zeros((1, 1))))


def test_condition_number_guard_refuses_a_singular_system():
    w = 2 * np.pi * 2.0
    with pytest.raises(SolveError, match=r"singular system at f = 2 Hz \(condition number"):
        frequency_response(_undamped_oscillator(2.0), FLIGHT, np.array([0.0, w / 2, w, 2 * w]))
    r = frequency_response(_undamped_oscillator(2.0), FLIGHT, np.array([0.0, w / 2, 1.5 * w]))
    assert np.isfinite(r.max_condition) and r.max_condition < 1e13


def _overflowing_model() -> Model:
    ts = make_model()
    a = ts.aero[0]
    return replace(ts, aero=(replace(a, Q_yh=np.full(a.Q_yh.shape, 1e308, complex)),))


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # overflow is the point
def test_non_finite_guard_fails_the_case_not_the_batch():
    cases = (Case(0, "d", "m", FLIGHT, DiscreteGust(10.0, 1.0)),
             Case(1, "c", "m", FLIGHT, ContinuousGust("von-karman", 762.0, 1.0)))
    with pytest.raises(SolveError, match="non-finite response at f ="):
        frequency_response(_overflowing_model(), FLIGHT, np.linspace(0.0, 100.0, 11))
    results = run_job(Job(cases, None), model_loader=lambda ref: _overflowing_model())
    assert [r.status for r in results] == ["failed", "failed"]
    assert all(r.error.startswith("non-finite response at f =") for r in results)


def test_extrapolation_refused_by_default_and_counted_when_allowed():
    over = SolverSettings(fmax_hz=100.0)  # the table ends at k = 4, i.e. 63.7 Hz at 100 m/s
    case = Case(0, "d", "m", FLIGHT, DiscreteGust(10.0, 1.0), over)
    model = make_model()
    (r,) = run_job(Job((case,), None), model_loader=lambda ref: model)
    assert r.status == "failed"
    assert "exceeds the largest tabulated k=4" in r.error and "'error'" in r.error
    held = replace(case, solver=replace(over, extrapolation="hold"))
    (r,) = run_job(Job((held,), None), model_loader=lambda ref: model)
    assert r.status == "ok" and r.n_extrapolated > 0
    assert any("beyond the tabulated k range" in w for w in r.warnings)
    inside = replace(case, solver=SolverSettings())
    (r,) = run_job(Job((inside,), None), model_loader=lambda ref: model)
    assert r.status == "ok" and r.n_extrapolated == 0


@pytest.mark.parametrize("residual, status", [(0.3, "failed"), (RESIDUAL_LIMIT, "failed"),
                                               (0.5 * RESIDUAL_LIMIT, "ok")])
def test_an_inconclusive_stability_count_is_not_ok(monkeypatch, capsys, tmp_path, residual,
                                                   status):
    """A winding number far from an integer proves nothing (issue 20): no load, the reason
    recorded, unless ``solver.stability: warn``, which solves with the warning."""
    import gustloads.runner.solve_job as sj

    real = sj.stability
    monkeypatch.setattr(sj, "stability", lambda *a, **kw: replace(real(*a, **kw),
                                                                  residual=residual))
    cases = (Case(0, "d", "m", FLIGHT, DiscreteGust(10.0, 1.0)),
             Case(1, "c", "m", FLIGHT, ContinuousGust("von-karman", 762.0, 1.0)))
    model = make_model()
    got = run_job(Job(cases, None), model_loader=lambda ref: model)
    assert [r.status for r in got] == [status, status]
    if status == "failed":
        assert all(r.error.startswith("open loop: stability count inconclusive (winding "
                                      f"residual {residual:.2f})") for r in got)
        assert all("solver.stability: warn" in r.error for r in got)
    else:
        assert not any("inconclusive" in w for r in got for w in r.warnings)
    warned = run_job(Job(tuple(replace(c, solver=replace(c.solver, stability="warn"))
                               for c in cases), None), model_loader=lambda ref: model)
    assert [r.status for r in warned] == ["ok", "ok"]
    assert all(any(w.startswith("stability count inconclusive") for w in r.warnings)
               == (status == "failed") for r in warned)
    if status == "ok":
        return
    # the command line: the cases are recorded failed with the reason, exit 3
    deck = tmp_path / "d.yaml"
    deck.write_text("format: gustloads-deck/1\nname: unsure\nmodel: builtin:typical-section\n"
                    "flight: {mach: 0.0, tas_mps: 100.0, density_kgm3: 1.225}\n"
                    "gusts:\n  - {kind: discrete, gradient_m: 10.0, amplitude_mps: 1.0}\n")
    code, _, err = cli_in_process(capsys, "run", deck, "-o", tmp_path / "r.h5", "-q")
    assert code == 3, err
    r = read_results(tmp_path / "r.h5")
    assert list(np.asarray(r.cases["status"]).astype(str)) == ["failed"]
    assert "stability count inconclusive" in str(r.cases["error"][0])
    assert np.all(np.isnan(r.results["peak_max"]))


def test_open_loop_flutter_is_flagged_unstable_with_no_load():
    fast = FlightCondition(mach=0.0, tas_mps=200.0, density_kgm3=1.225)  # V_F is ~139 m/s
    model = make_model()
    (r,) = run_job(Job((Case(0, "d", "m", fast, DiscreteGust(10.0, 1.0)),), None),
                   model_loader=lambda ref: model)
    assert r.status == "unstable" and "unstable" in r.error
    assert r.peak_max is None and r.rms is None


def test_an_internal_error_fails_its_cases_and_never_escapes():
    def broken(ref):
        raise ZeroDivisionError("a bug")

    cases = (Case(0, "d", "m", FLIGHT, DiscreteGust(10.0, 1.0)),)
    (r,) = run_job(Job(cases, None), model_loader=broken)
    assert r.status == "failed" and r.error == "internal error: ZeroDivisionError: a bug"


def test_zz_every_bad_file_was_rejected_cleanly(bad_input_tally):
    """Last in this module: every case above ran and none failed."""
    tally = bad_input_tally
    tried = tally.bad_tried.get(__name__, set())
    failed = tally.bad_failed.get(__name__, set())
    if not tried:
        pytest.skip("run together with the corpus tests")
    assert len(tried) >= 60
    assert not failed, f"not rejected cleanly: {sorted(failed)}"
