"""``gustloads diff`` compares everything through the one core (``gustloads.compare``):
a change in results, covariance, correlated loads, case parameters, statuses, errors,
warnings or provenance is reported at --rtol 0 and exits 1 (issue 20)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from cli_in_process import cli_in_process

from gustloads.jobs import Case, CaseResult, ContinuousGust, DiscreteGust, FlightCondition
from gustloads.results import ResultsWriter

NAMES = ("WRBM", "nz")
UNITS = ("N m", "m/s^2")
PROVENANCE = dict(deck_sha256="d" * 64, deck_text="name: c\n", deck_file="/d.yaml",
                  model_name="demo", model_sha256="m" * 64, generated_by="gustloads 0.1.0")
COV = np.array([[4.0, 0.5], [0.5, 1.0]])
CORR = (np.array([[1.0, 0.4], [0.2, 2.0]]), np.array([[-1.0, -0.4], [-0.2, -2.0]]))
TINY = 1e-12
"""A relative change far below any default tolerance: only --rtol 0 sees it."""


def cases(tas=150.0):
    f = FlightCondition(mach=0.5, tas_mps=tas, density_kgm3=0.9)
    return [Case(0, "d30", "builtin:demo", f, DiscreteGust(30.0, 15.0)),
            Case(1, "d90", "builtin:demo", f, DiscreteGust(90.0, 15.0)),
            Case(2, "vk", "builtin:demo", f, ContinuousGust("von-karman", 762.0, 25.9))]


def rows():
    return [CaseResult(0, "ok", peak_max=np.array([1.0, 2.0]), peak_min=np.array([-1.0, -2.0]),
                       correlated_max=CORR[0], correlated_min=CORR[1]),
            CaseResult(1, "failed", error="singular system at 3.2 Hz"),
            CaseResult(2, "ok", rms=np.array([2.0, 1.0]), covariance=COV, warnings=("w",))]


def write(path, case_list=None, results=None, **prov):
    with ResultsWriter(path, cases=case_list or cases(), output_names=NAMES,
                       output_units=UNITS, **{**PROVENANCE, **prov}) as w:
        w.write(results or rows())
    return path


def _replace(i, **kw):
    r = rows()
    r[i] = dataclasses.replace(r[i], **kw)
    return r


# one change of each kind, and where `diff --json` must report it
CHANGES = {
    "result": (dict(results=_replace(0, peak_max=np.array([1.0, 2.0 * (1 + TINY)]))),
               ("values", "d30", "nz", "peak_max")),
    "covariance": (dict(results=_replace(2, covariance=COV * (1 + TINY))),
                   ("values", "vk", "WRBM", "covariance WRBM,nz")),
    "correlated": (dict(results=_replace(0, correlated_max=CORR[0] * (1 + TINY))),
                   ("values", "d30", "nz", "correlated max: nz at nz")),
    "case parameter": (dict(case_list=cases(tas=150.0 * (1 + TINY))),
                       ("other", "case parameter tas_mps", "d30: ")),
    "status": (dict(results=_replace(1, status="unstable")),
               ("other", "status", "d90: failed -> unstable")),
    "error": (dict(results=_replace(1, error="singular system at 3.3 Hz")),
              ("other", "error text", "d90")),
    "warnings": (dict(results=_replace(2, warnings=("w", "k-extrapolation"))),
                 ("other", "warnings", "vk")),
    "provenance": (dict(model_sha256="n" * 64), ("other", "provenance (root attributes)",
                                                "model_sha256")),
    "case only in one file": (dict(case_list=[*cases()[:2], dataclasses.replace(
        cases()[2], id="vk2")]), ("other", "case only in B", "vk2")),
}


def diff_json(capsys, a, b, *extra):
    code, out, err = cli_in_process(capsys, "diff", a, b, "--rtol", "0", "--json", "--all",
                                    *extra)
    return code, json.loads(out)


def test_identical_files_have_no_difference_at_rtol_0(tmp_path, capsys):
    a, b = write(tmp_path / "a.h5"), write(tmp_path / "b.h5")
    code, doc = diff_json(capsys, a, b)
    assert code == 0 and doc["n_differences"] == 0 and not doc["different"]


@pytest.mark.parametrize("kind", list(CHANGES))
def test_a_change_of_each_kind_is_reported_at_rtol_0(tmp_path, capsys, kind):
    change, (where, *key) = CHANGES[kind]
    a, b = write(tmp_path / "a.h5"), write(tmp_path / "b.h5", **change)
    code, doc = diff_json(capsys, a, b)
    assert code == 1 and doc["different"]
    if where == "values":
        got = [(v["case"], v["output"], v["quantity"]) for v in doc["values"]]
        assert tuple(key) in got, got
    else:
        what, item = key
        found = {o["what"]: o["first"] for o in doc["other"]}
        assert what in found and any(f.startswith(item) for f in found[what]), found
    n_other = sum(o["count"] for o in doc["other"])
    assert doc["n_differences"] == doc["n_values_beyond"] + n_other >= 1
    # the text report shows it too, and a loose tolerance hides only the numbers
    code, text, _ = cli_in_process(capsys, "diff", a, b, "--rtol", "0")
    assert code == 1 and "differences" in text.splitlines()[-1]
    loose = cli_in_process(capsys, "diff", a, b, "--rtol", "1e-6")[0]
    assert loose == (0 if where == "values" or kind == "case parameter" else 1)
