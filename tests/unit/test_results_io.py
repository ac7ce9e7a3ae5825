"""Results file format_version 1: layout, batch writes, atomic finish, reading, summary."""

from __future__ import annotations

import atexit
import math
import re

import h5py
import numpy as np
import pytest

from gustloads import results
from gustloads.codeid import code_sha256
from gustloads.errors import ResultsError
from gustloads.inplace import block_crc
from gustloads.jobs import (
    Case,
    CaseResult,
    ContinuousGust,
    DiscreteGust,
    FlightCondition,
    result_columns,
)
from gustloads.results import (
    ResultsWriter,
    open_file_kind,
    read_results,
    summarize,
    verify,
)

NAMES = ("WRBM", "nz_cg")
UNITS = ("N m", "m/s^2")
PROVENANCE = dict(deck_sha256="d" * 64, deck_text="cases: []\n", deck_file="/decks/demo.yaml",
                  model_name="demo", model_sha256="m" * 64, generated_by="gustloads 0.1.0")


def make_cases() -> list[Case]:
    low = FlightCondition(mach=0.5, tas_mps=170.0, density_kgm3=0.9, altitude_m=3000.0)
    high = FlightCondition(mach=0.8, tas_mps=240.0, density_kgm3=0.5)
    return [
        Case(0, "d-H30", "builtin:demo", low, DiscreteGust(30.0, 15.0)),
        Case(1, "d-H90", "builtin:demo", low, DiscreteGust(90.0, -17.0, x0_m=2.5)),
        Case(2, "d-H120", "builtin:demo", high, DiscreteGust(120.0, 18.0), control="gla"),
        Case(3, "c-vk", "builtin:demo", low, ContinuousGust("von-karman", 762.0, 25.9)),
        Case(4, "c-dr", "builtin:demo", high, ContinuousGust("dryden", 500.0, 20.0)),
    ]


def discrete(index, pmax, pmin, **kw):
    return CaseResult(index, "ok", peak_max=np.array(pmax), peak_min=np.array(pmin),
                      t_peak_max=np.array([0.1, 0.2]), t_peak_min=np.array([0.3, 0.4]), **kw)


def continuous(index, rms, **kw):
    return CaseResult(index, "ok", rms=np.array(rms), a_bar=np.array(rms) / 2,
                      n0=np.array([1.5, 2.5]), **kw)


def writer(path, cases=None, **kw):
    return ResultsWriter(path, cases=make_cases() if cases is None else cases,
                         output_names=NAMES, output_units=UNITS, **PROVENANCE, **kw)


def full_run(path):
    with writer(path) as w:
        # Two batches, each out of order; case 1 failed.
        w.write([continuous(4, [5.0, 0.5], n_frf=12), discrete(0, [10.0, 1.0], [-4.0, -1.0])])
        w.write([
            CaseResult(1, "failed", error="singular system", warnings=("w1", "w2")),
            continuous(3, [7.0, 0.25], n_extrapolated=3, n_frf=40),
            discrete(2, [8.0, 3.0], [-9.0, -0.5], n_frf=25),
        ])


def rest_failed(done) -> list[CaseResult]:
    """The cases of make_cases() not in ``done``, failed: a writer finishes only when all are in."""
    return [CaseResult(i, "failed", error="not run in this test") for i in range(5)
            if i not in done]


def _layout(path):
    items = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: items.__setitem__(
            name, (type(obj).__name__, getattr(obj, "shape", None), dict(obj.attrs))))
        root = dict(f.attrs)
    return root, items


CASE_COLUMNS = ["id", "status", "error", "warnings", "mach", "aero_mach", "tas_mps", "eas_mps",
                "density_kgm3", "q_pa", "altitude_m", "gust_kind", "gust_gradient_m",
                "gust_amplitude_mps", "gust_spectrum", "gust_scale_m", "gust_x0_m", "control",
                "model", "model_name", "n_extrapolated", "n_frf", "n_unstable", "gust_axis",
                "gust_angle_deg"]
RESULTS = {"peak_max": "output units", "peak_min": "output units", "t_peak_max": "s",
           "t_peak_min": "s", "rms": "output units", "a_bar": "output units per m/s",
           "n0": "Hz", "p_1g": "output units", "limit_max": "output units",
           "limit_min": "output units"}


def test_layout(tmp_path):
    path = tmp_path / "out.h5"
    full_run(path)
    root, items = _layout(path)
    assert set(root) == {"format", "format_version", "generated_by", "created", "deck_sha256",
                         "deck_text", "deck_file", "model_name", "model_sha256", "n_cases",
                         "complete", "content_sha256", "content_sha256_scheme", "inputs",
                         "code_sha256"}
    assert root["format"] == "gustloads-results" and root["format_version"] == 1
    assert root["n_cases"] == 5 and root["complete"] == True  # noqa: E712 (numpy bool)
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", root["created"])
    for key, value in PROVENANCE.items():
        assert root[key] == value
    expected = {"cases": ("Group", None, {}), "outputs": ("Group", None, {}),
                "results": ("Group", None, {}),
                "outputs/name": ("Dataset", (2,), {}), "outputs/unit": ("Dataset", (2,), {})}
    expected.update({f"cases/{c}": ("Dataset", (5,), {}) for c in CASE_COLUMNS})
    expected.update({f"results/{r}": ("Dataset", (5, 2), {"units": u})
                     for r, u in RESULTS.items()})
    expected.update({"covariance": ("Group", None, {}),
                     "covariance/case_index": ("Dataset", (2,), {}),
                     "covariance/value": ("Dataset", (2, 2, 2),
                                          {"units": "products of output units"})})
    expected.update({"correlated": ("Group", None, {"kept": "all"}),
                     "correlated/case_index": ("Dataset", (3,), {}),
                     "correlated/max": ("Dataset", (3, 2, 2), {"units": "output units"}),
                     "correlated/min": ("Dataset", (3, 2, 2), {"units": "output units"})})
    assert items == expected
    with h5py.File(path, "r") as f:
        for c in CASE_COLUMNS:
            ds = f["cases"][c]
            if c in ("n_extrapolated", "n_frf", "n_unstable"):
                assert ds.dtype == np.int64
            elif ds.dtype.kind == "f":
                assert ds.dtype == np.float64
            else:
                info = h5py.check_string_dtype(ds.dtype)
                assert info.encoding == "utf-8" and info.length is None, c
        for r in RESULTS:
            assert f["results"][r].dtype == np.float64
            # a small file's float datasets are contiguous (written in place, no chunk index)
            assert f["results"][r].chunks is None
        assert f["correlated"]["max"].chunks is None and f["covariance"]["value"].chunks is None


def test_a_large_file_keeps_chunks_and_both_layouts_hold_the_same(tmp_path, monkeypatch):
    """Above results._CONTIGUOUS_BYTES the float datasets are chunked along cases; the
    content is the same either way, and rows never written read NaN in both (a partial
    file's pending cases)."""
    from gustloads import results

    contents = []
    for cap in (results._CONTIGUOUS_BYTES, 0):
        monkeypatch.setattr(results, "_CONTIGUOUS_BYTES", cap)
        path = tmp_path / f"out{cap}.h5"
        w = writer(path)
        w.write([discrete(0, [10.0, 1.0], [-4.0, -1.0], correlated_max=np.eye(2),
                          correlated_min=-np.eye(2)), continuous(4, [5.0, 0.5])])
        w.abort()  # cases 1, 2, 3 pending
        with h5py.File(str(path) + ".partial", "r") as f:
            chunked = f["results"]["peak_max"].chunks is not None
            assert chunked == (cap == 0)
            assert (f["correlated"]["max"].chunks is not None) == chunked
            assert (f["covariance"]["value"].chunks is not None) == chunked
            if chunked:
                assert f["results"]["peak_max"].chunks == (5, 2)
            got = {k: f[k][()] for k in ("results/peak_max", "results/rms", "correlated/max",
                                           "correlated/min", "covariance/value")}
        assert np.isnan(got["results/peak_max"][1:4]).all()
        assert np.isnan(got["correlated/max"][1:]).all()  # cases 1 and 2: pending
        assert np.isnan(got["covariance/value"][0]).all()  # case 3: pending
        np.testing.assert_array_equal(got["correlated/max"][0], np.eye(2))
        contents.append(got)
    for k in contents[0]:
        np.testing.assert_array_equal(contents[0][k], contents[1][k])


def test_read_back(tmp_path):
    path = tmp_path / "out.h5"
    full_run(path)
    r = read_results(path)
    assert r.complete and r.n_cases == 5
    assert r.output_names == NAMES and r.output_units == UNITS
    c = r.cases
    assert set(c) == set(CASE_COLUMNS)
    assert list(c["id"]) == ["d-H30", "d-H90", "d-H120", "c-vk", "c-dr"]
    assert list(c["status"]) == ["ok", "failed", "ok", "ok", "ok"]
    assert list(c["error"]) == ["", "singular system", "", "", ""]
    assert list(c["warnings"]) == ["", "w1\nw2", "", "", ""]
    assert list(c["gust_kind"]) == ["discrete"] * 3 + ["continuous"] * 2
    assert list(c["gust_spectrum"]) == ["", "", "", "von-karman", "dryden"]
    assert list(c["gust_axis"]) == ["vertical"] * 5
    np.testing.assert_array_equal(c["gust_angle_deg"], np.zeros(5))
    assert list(c["control"]) == ["open-loop", "open-loop", "gla", "open-loop", "open-loop"]
    assert list(c["model"]) == ["builtin:demo"] * 5
    np.testing.assert_array_equal(c["mach"], [0.5, 0.5, 0.8, 0.5, 0.8])
    np.testing.assert_array_equal(c["tas_mps"], [170.0, 170.0, 240.0, 170.0, 240.0])
    np.testing.assert_array_equal(c["q_pa"][:2], [0.5 * 0.9 * 170.0**2] * 2)
    np.testing.assert_allclose(c["eas_mps"][2], 240.0 * math.sqrt(0.5 / 1.225))
    np.testing.assert_array_equal(c["altitude_m"], [3000.0, 3000.0, np.nan, 3000.0, np.nan])
    np.testing.assert_array_equal(c["gust_gradient_m"], [30.0, 90.0, 120.0, np.nan, np.nan])
    np.testing.assert_array_equal(c["gust_amplitude_mps"], [15.0, -17.0, 18.0, 25.9, 20.0])
    np.testing.assert_array_equal(c["gust_scale_m"], [np.nan] * 3 + [762.0, 500.0])
    np.testing.assert_array_equal(c["gust_x0_m"], [np.nan, 2.5, np.nan, np.nan, np.nan])
    np.testing.assert_array_equal(c["n_extrapolated"], [0, 0, 0, 3, 0])
    np.testing.assert_array_equal(c["n_frf"], [0, 0, 25, 40, 12])
    res = r.results
    assert set(res) == set(RESULTS)
    np.testing.assert_array_equal(res["peak_max"],
                                  [[10, 1], [np.nan] * 2, [8, 3], [np.nan] * 2, [np.nan] * 2])
    np.testing.assert_array_equal(res["peak_min"][2], [-9.0, -0.5])
    np.testing.assert_array_equal(res["rms"],
                                  [[np.nan] * 2] * 3 + [[7.0, 0.25], [5.0, 0.5]])
    np.testing.assert_array_equal(res["a_bar"][3], [3.5, 0.125])
    assert np.all(np.isnan(res["rms"][:3])) and np.all(np.isnan(res["n0"][1]))
    assert not res["rms"].flags.writeable


def test_partial_renamed_only_at_finish_and_pending_rows_nan(tmp_path):
    path = tmp_path / "out.h5"
    partial = tmp_path / "out.h5.partial"
    w = writer(path, journal=False)  # without a journal every batch is in the file at once
    assert partial.exists() and not path.exists()
    r = read_results(partial)
    assert not r.complete
    assert list(r.cases["status"]) == ["pending"] * 5
    assert all(np.all(np.isnan(a)) for a in r.results.values())
    w.write([discrete(2, [1.0, 2.0], [0.0, 0.0])])
    assert partial.exists() and not path.exists()
    r = read_results(partial)
    assert list(r.cases["status"]) == ["pending", "pending", "ok", "pending", "pending"]
    assert np.all(np.isnan(r.results["peak_max"][[0, 1, 3, 4]]))
    with pytest.raises(ResultsError, match=r"out\.h5\.partial: 4 of 5 cases were never "
                                           r"written; the file stays unfinished"):
        w.finish()
    assert partial.exists() and not path.exists() and not read_results(partial).complete
    w = ResultsWriter.resume(path, cases=make_cases(), deck_sha256="d" * 64,
                             model_sha256="m" * 64)[0]
    w.write(rest_failed({2}))
    w.finish()
    assert path.exists() and not partial.exists()
    assert read_results(path).complete
    with pytest.raises(ResultsError, match="closed"):
        w.write([discrete(0, [1.0, 2.0], [0.0, 0.0])])


def test_abort_keeps_existing_output(tmp_path):
    path = tmp_path / "out.h5"
    path.write_bytes(b"previous results")
    with pytest.raises(RuntimeError, match="worker crashed"):
        with writer(path) as w:
            w.write([discrete(0, [1.0, 2.0], [0.0, 0.0])])
            raise RuntimeError("worker crashed")
    assert path.read_bytes() == b"previous results"
    partial = read_results(tmp_path / "out.h5.partial")
    assert not partial.complete and list(partial.cases["status"])[:2] == ["ok", "pending"]


def test_existing_partial_is_refused_unless_overwrite(tmp_path):
    path = tmp_path / "out.h5"
    (tmp_path / "out.h5.partial").write_bytes(b"someone else's run")
    with pytest.raises(ResultsError, match=r"out\.h5\.partial: exists"):
        writer(path)
    assert (tmp_path / "out.h5.partial").read_bytes() == b"someone else's run"
    with writer(path, overwrite_partial=True) as w:
        w.write([discrete(0, [1.0, 2.0], [0.0, 0.0])])
        w.write(rest_failed({0}))
    assert read_results(path).cases["status"][0] == "ok"


def test_bad_batch_writes_nothing(tmp_path):
    path = tmp_path / "out.h5"
    w = writer(path)
    good = discrete(0, [1.0, 2.0], [0.0, 0.0])
    with pytest.raises(ResultsError, match=r"case 'd-H90': peak_max has shape \(3,\)"):
        w.write([good, discrete(1, [1.0, 2.0, 3.0], [0.0, 0.0])])
    with pytest.raises(ResultsError, match="out of range"):
        w.write([CaseResult(5, "ok")])
    with pytest.raises(ResultsError, match="twice"):
        w.write([good, good])
    with pytest.raises(ResultsError, match="status 'pending'"):
        w.write([CaseResult(0, "pending")])
    w.abort()
    r = read_results(tmp_path / "out.h5.partial")
    assert list(r.cases["status"]) == ["pending"] * 5


def test_unstable_results_are_not_stored(tmp_path):
    path = tmp_path / "out.h5"
    with writer(path) as w:
        w.write([CaseResult(0, "unstable", error="closed loop unstable",
                            peak_max=np.array([1.0, 2.0]))])
        w.write(rest_failed({0}))
    r = read_results(path)
    assert r.cases["status"][0] == "unstable"
    assert np.all(np.isnan(r.results["peak_max"][0]))


def test_inconsistent_cases_refused(tmp_path):
    cases = make_cases()
    with pytest.raises(ResultsError, match="indices"):
        writer(tmp_path / "a.h5", cases=cases[1:])
    dup = [*cases[:4], Case(4, "d-H30", "builtin:demo", cases[0].flight, cases[0].gust)]
    with pytest.raises(ResultsError, match="'d-H30' is not unique"):
        writer(tmp_path / "a.h5", cases=dup)
    with pytest.raises(ResultsError, match="does not exist"):
        writer(tmp_path / "no" / "a.h5")
    assert list(tmp_path.iterdir()) == []


def test_cases_given_out_of_order_land_in_their_rows(tmp_path):
    path = tmp_path / "out.h5"
    with writer(path, cases=make_cases()[::-1]) as w:
        w.write(rest_failed(()))
    assert list(read_results(path).cases["id"]) == ["d-H30", "d-H90", "d-H120", "c-vk", "c-dr"]


def test_newer_version_refused(tmp_path):
    path = tmp_path / "out.h5"
    full_run(path)
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = np.int64(3)
    with pytest.raises(ResultsError) as info:
        read_results(path)
    assert str(info.value) == (f"{path}: written by a newer gustloads (format_version 3, "
                               f"this reads 1)")


def test_foreign_files(tmp_path):
    model = tmp_path / "model.h5"
    with h5py.File(model, "w") as f:
        f.attrs["format"] = "gustloads-model"
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = np.zeros(2)
    text = tmp_path / "text.h5"
    text.write_text("hello")
    out = tmp_path / "out.h5"
    full_run(out)
    assert open_file_kind(model) == "model"
    assert open_file_kind(out) == "results"
    with pytest.raises(ResultsError, match=rf"^{re.escape(str(model))}: .*model file"):
        read_results(model)
    for path, why in ((other, "no root attribute 'format'"), (text, "not an HDF5 file"),
                      (tmp_path / "absent.h5", "no such file")):
        with pytest.raises(ResultsError, match=rf"^{re.escape(str(path))}: .*{why}"):
            open_file_kind(path)
        with pytest.raises(ResultsError, match=rf"^{re.escape(str(path))}: .*{why}"):
            read_results(path)


def test_missing_dataset_named(tmp_path):
    path = tmp_path / "out.h5"
    full_run(path)
    with h5py.File(path, "r+") as f:
        del f["results/rms"]
    with pytest.raises(ResultsError, match=r"missing dataset /results/rms"):
        read_results(path)


def test_summarize(tmp_path):
    path = tmp_path / "out.h5"
    full_run(path)
    lines = summarize(path).splitlines()
    assert lines[:9] == [
        f"results file: {path}",
        "format: gustloads-results (format_version 1)",
        "complete: yes",
        f"generated by: gustloads 0.1.0 (code sha256 {code_sha256()})",
        lines[4],
        f"deck: /decks/demo.yaml (sha256 {'d' * 64})",
        f"model: demo (sha256 {'m' * 64})",
        "cases: 5 (ok 4, failed 1, unstable 0, pending 0)",
        "outputs: 2",
    ]
    assert re.fullmatch(r"created: \d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", lines[4])
    assert lines[9].strip().startswith("loads below are incremental")
    table = [line.split() for line in lines[10:13]]
    # the failed case's two unrecognised warnings: kind "other"
    assert lines[13] == "warnings: 1 of 5 cases (texts in /cases/warnings)"
    assert lines[14].split() == ["other", "1", "cases:", "d-H90"]
    assert table == [
        ["output", "unit", "max", "peak_max", "incr.", "(case)", "min", "peak_min", "incr.",
         "(case)", "max", "rms", "incr.", "(case)"],
        ["WRBM", "N", "m", "10", "(d-H30)", "-9", "(d-H120)", "7", "(c-vk)"],
        ["nz_cg", "m/s^2", "3", "(d-H120)", "-1", "(d-H30)", "0.5", "(c-dr)"],
    ]


def test_summarize_partial_without_results(tmp_path):
    path = tmp_path / "out.h5"
    writer(path).abort()
    text = summarize(tmp_path / "out.h5.partial")
    assert "complete: no (run interrupted or still running)" in text
    assert "cases: 5 (ok 0, failed 0, unstable 0, pending 5)" in text
    assert text.splitlines()[-2].split() == ["nz_cg", "m/s^2", "-", "-", "-"]
    assert text.splitlines()[-1] == "warnings: none in 5 cases"


def test_zero_cases(tmp_path):
    path = tmp_path / "out.h5"
    with writer(path, cases=[]) as w:
        w.write([])
    r = read_results(path)
    assert r.n_cases == 0 and r.results["peak_max"].shape == (0, 2)
    assert "cases: 0" in summarize(path)


def test_covariance_rows_round_trip_and_survive_a_journal_rebuild(tmp_path):
    path = tmp_path / "out.h5"
    cov4 = np.array([[25.0, 1.5], [1.5, 0.25]])
    with writer(path) as w:
        w.write([continuous(4, [5.0, 0.5], covariance=cov4), discrete(0, [1.0, 1.0], [0, 0])])
        w.write([CaseResult(3, "failed", error="x", covariance=np.eye(2))])
        w.write(rest_failed({0, 3, 4}))
    r = read_results(path)
    assert list(r.covariance_index) == [3, 4]
    np.testing.assert_array_equal(r.covariance_of(4), cov4)
    assert np.isnan(r.covariance_of(3)).all()  # a failed case never yields a load
    assert r.covariance_of(0) is None  # discrete
    # an interrupted run: the .partial is rebuilt from the journal with its covariances
    part = tmp_path / "p.h5"
    w = writer(part)
    w.write([continuous(4, [5.0, 0.5], covariance=cov4)])
    w._f.close()  # as if the process were killed: its file closed, its lock gone
    w._f = None
    w._release()
    w2, done = ResultsWriter.resume(part, cases=make_cases(), deck_sha256="d" * 64,
                                    model_sha256="m" * 64,
                                    rebuild=dict(output_names=NAMES, output_units=UNITS,
                                                 deck_text=PROVENANCE["deck_text"],
                                                 deck_file=PROVENANCE["deck_file"],
                                                 model_name="demo",
                                                 generated_by="gustloads 0.1.0"))
    assert done == {4}
    w2.write([discrete(i, [1.0, 1.0], [0, 0]) for i in (0, 1, 2)] + [continuous(3, [1, 1])])
    w2.finish()
    np.testing.assert_array_equal(read_results(part).covariance_of(4), cov4)


def test_covariance_of_the_wrong_shape_is_refused(tmp_path):
    with writer(tmp_path / "out.h5") as w:
        with pytest.raises(ResultsError, match=r"covariance has shape \(3,\), expected \(2, 2\)"):
            w.write([continuous(4, [5.0, 0.5], covariance=np.ones(3))])
        w.write(rest_failed(()))


def _with_corr(index, pmax, pmin, seed):
    rng = np.random.default_rng(seed)
    mx, mn = rng.normal(size=(2, 2)), rng.normal(size=(2, 2))
    np.fill_diagonal(mx, pmax)
    np.fill_diagonal(mn, pmin)
    return discrete(index, pmax, pmin, limit_max=np.array(pmax), limit_min=np.array(pmin),
                    correlated_max=mx, correlated_min=mn)


def test_correlated_all_and_critical(tmp_path):
    batches = [[_with_corr(0, [10.0, 1.0], [-4.0, -1.0], 1)],
               [CaseResult(1, "failed", error="x"), _with_corr(2, [8.0, 3.0], [-9.0, -0.5], 2)]]
    r_all, r_crit = tmp_path / "all.h5", tmp_path / "crit.h5"
    for path, mode in ((r_all, "all"), (r_crit, "critical")):
        with writer(path, correlated=mode) as w:
            for b in batches:
                w.write(b)
            w.write(rest_failed({0, 1, 2}))
    a, c = read_results(r_all), read_results(r_crit)
    np.testing.assert_array_equal(a.correlated_index, [0, 1, 2])
    assert np.all(np.isnan(a.correlated_of(1)[0]))  # the failed case
    np.testing.assert_array_equal(a.correlated_of(2)[0], batches[1][1].correlated_max)
    # critical: case 0 has output 0's max, case 2 output 1's max and output 0's min
    np.testing.assert_array_equal(c.correlated_index, [0, 2])
    for i, b in ((0, batches[0][0]), (2, batches[1][1])):
        np.testing.assert_array_equal(c.correlated_of(i)[1], b.correlated_min)
    assert c.correlated_of(1) is None and c.correlated_of(3) is None
    with h5py.File(r_crit) as f:
        assert f["correlated"].attrs["kept"] == "critical"
    with pytest.raises(ResultsError, match="correlated must be one of"):
        writer(tmp_path / "x.h5", correlated="some")
    bad = _with_corr(0, [1.0, 1.0], [0.0, 0.0], 3)
    with writer(tmp_path / "y.h5") as w:
        with pytest.raises(ResultsError, match="correlated_max has"):
            w.write([CaseResult(0, "ok", correlated_max=np.zeros(3),
                                correlated_min=bad.correlated_min)])
        w.write(rest_failed(()))


def _killed(w) -> None:
    """As if the writing process were killed: its file closed as it is, its lock gone."""
    w._f.close()
    w._f = None
    w._release()


def _killed_after_one_correlated_batch(part) -> np.ndarray:
    """Write case 0 (discrete, correlated values eye(2)) and case 4, then kill the writer."""
    w = writer(part)
    mx = np.eye(2)
    w.write([discrete(0, [1.0, 2.0], [-1.0, 0.0], correlated_max=mx, correlated_min=-mx),
             continuous(4, [5.0, 0.5])])
    _killed(w)
    return mx


def _resume(path):
    return ResultsWriter.resume(path, cases=make_cases(), deck_sha256="d" * 64,
                                model_sha256="m" * 64,
                                rebuild=dict(output_names=NAMES, output_units=UNITS,
                                             deck_text=PROVENANCE["deck_text"],
                                             deck_file=PROVENANCE["deck_file"],
                                             model_name="demo", generated_by="gustloads 0.1.0"))


@pytest.mark.parametrize("tamper", [False, True])
def test_journal_names_correlated_rows_in_the_file_and_a_rebuild_verifies_them(tmp_path,
                                                                               tamper):
    """/correlated rows are not copied into the journal: a record names them with their
    CRC, a rebuild takes them from the interrupted file where they verify, and the cases
    of a record whose rows do not verify are run again."""
    from gustloads import results

    part = tmp_path / "p.h5"
    rng = np.random.default_rng(3)
    vals = {i: (rng.normal(size=(2, 2)), rng.normal(size=(2, 2))) for i in (0, 1, 2)}

    def corr(i, **kw):
        return discrete(i, [1.0, 2.0], [-1.0, 0.0], correlated_max=vals[i][0],
                        correlated_min=vals[i][1], **kw)

    w = writer(part)
    w.write([corr(0), continuous(4, [5.0, 0.5])])
    w.write([corr(2)])
    records = sorted((tmp_path / "p.h5.partial.journal").glob("*.rec"))
    d = results._read_record(str(records[0]))  # no correlated values in the record itself
    assert "cmx" not in d and "corr_file_rows" in d
    _killed(w)
    if tamper:  # the second batch's row damaged in the file: its CRC no longer matches
        with h5py.File(tmp_path / "p.h5.partial", "r+") as f:
            f["correlated/max"][2] = [[9.0, 9.0], [9.0, 9.0]]
    w2, done = _resume(part)
    assert done == ({0, 4} if tamper else {0, 2, 4})
    w2.write([corr(1)] + [corr(i) for i in (2,) if i not in done]
             + [continuous(3, [1.0, 1.0])])
    w2.finish()
    r = read_results(part)
    for i in (0, 1, 2):
        np.testing.assert_array_equal(r.correlated_of(i)[0], vals[i][0])
        np.testing.assert_array_equal(r.correlated_of(i)[1], vals[i][1])


def test_a_rebuild_from_an_unreadable_file_runs_the_correlated_cases_again(tmp_path):
    part = tmp_path / "p.h5"
    mx = _killed_after_one_correlated_batch(part)
    torn = tmp_path / "p.h5.partial"
    torn.write_bytes(torn.read_bytes()[:4096])
    w2, done = _resume(part)
    assert done == {4}  # the discrete case's record is left out: its case runs again
    assert w2.journal_skipped == 1
    w2.write([discrete(i, [1.0, 2.0], [-1.0, 0.0], correlated_max=mx, correlated_min=-mx)
              for i in (0, 1, 2)] + [continuous(3, [1.0, 1.0])])
    w2.finish()
    np.testing.assert_array_equal(read_results(part).correlated_of(0)[0], mx)


def test_a_journal_record_naming_rows_out_of_range_runs_its_cases_again(tmp_path):
    """A record whose /correlated rows are not the deck's (damaged, yet a whole record) is
    not trusted: its discrete cases run again, its other cases are kept, nothing crashes."""
    from gustloads import results

    part = tmp_path / "p.h5"
    mx = _killed_after_one_correlated_batch(part)
    record = sorted((tmp_path / "p.h5.partial.journal").glob("*.rec"))[0]
    d = results._read_record(str(record))
    d["corr_file_rows"] = np.array([99], np.int64)
    strings = {k: d.pop(k) for k in ("status", "error", "warnings")}
    with open(record, "wb") as fh:  # a whole record (its CRC right) naming another row
        results._write_record(fh, strings, d)
    w2, done = _resume(part)
    assert done == {4} and w2.journal_skipped == 1
    w2.write([discrete(i, [1.0, 2.0], [-1.0, 0.0], correlated_max=mx, correlated_min=-mx)
              for i in (0, 1, 2)] + [continuous(3, [1.0, 1.0])])
    w2.finish()
    np.testing.assert_array_equal(read_results(part).correlated_of(0)[1], -mx)


def test_finish_hashes_the_files_own_bytes_to_the_checksum_read_through_hdf5(tmp_path,
                                                                            monkeypatch):
    """The writer hashes its contiguous datasets from a map of the file itself instead of
    reading them through HDF5; the stored checksum is the one HDF5's reading gives (a row
    rewritten by a later batch, failed cases' NaN rows, and a chunked file read back)."""
    import gustloads.results as results

    mapped = []
    real = results._raw_extent

    def spy(ds, raw):
        extent = real(ds, raw)
        if extent is not None:
            mapped.append(ds.name)
        return extent

    monkeypatch.setattr(results, "_raw_extent", spy)
    strings = []
    real_pieces = results._string_pieces

    def pieces(values, n):
        got = real_pieces(values, n)
        strings.append(got is not None)
        return got

    monkeypatch.setattr(results, "_string_pieces", pieces)
    for cap, again in ((results._CONTIGUOUS_BYTES, False), (results._CONTIGUOUS_BYTES, True),
                       (0, True)):
        monkeypatch.setattr(results, "_CONTIGUOUS_BYTES", cap)
        mapped.clear()
        path = tmp_path / f"k{cap}{again}.h5"
        with writer(path) as w:
            w.write([_with_corr(0, [10.0, 1.0], [-4.0, -1.0], 1), continuous(4, [5.0, 0.5])])
            w.write([CaseResult(1, "failed", error="x: σ ≥ 1 ü", warnings=("é", "")),
                     _with_corr(2, [8.0, 3.0], [-9.0, 0.5], 2),
                     continuous(3, [7.0, 0.25], covariance=np.array([[49.0, 1.0], [1.0, 0.0625]]))])
            if again:
                w.write([_with_corr(0, [11.0, 1.0], [-4.0, -2.0], 5)])  # case 0 again
        with h5py.File(path) as f:
            # through HDF5: the raw extents and the writer's strings hash the same bytes
            assert f.attrs["content_sha256"] == results.content_checksum(f)
            assert f["cases/error"][1].decode() == "x: σ ≥ 1 ü"
            assert f["results/peak_max"][0, 0] == (11.0 if again else 10.0)
        assert results.verify(path)[0]
        floats = {"/covariance/value", "/correlated/max", "/correlated/min",
                  *(f"/results/{n}" for n in results.RESULT_UNITS)}
        assert strings and all(strings)  # every /cases string column from the writer's copy
        strings.clear()
        if cap:
            assert floats <= set(mapped)
        else:  # chunked: read through HDF5
            assert not floats & set(mapped)


def test_journal_records_round_trip_and_a_torn_or_old_one_is_handled(tmp_path):
    """A journal record reads back exactly (strings, dtypes, shapes, empty arrays); one cut
    short or with a flipped byte is refused (its batch is then skipped on resume); a record
    of the earlier .npz layout still reads."""
    from gustloads import results

    rng = np.random.default_rng(5)
    strings = {"status": ["ok", "failed"], "error": ["", "x"], "warnings": ["a\x1fb", ""]}
    arrays = {"index": np.array([3, 7], np.int64), "loads": rng.normal(size=(10, 2, 3)),
              "given": np.array([[True, False]] * 10), "cov": np.zeros((0, 3, 3)),
              "counts": np.array([[1, 2, 3], [4, 5, 6]], np.int64)}
    path = tmp_path / "00000000.rec"
    with open(path, "wb") as fh:
        results._write_record(fh, strings, arrays)
    d = results._read_record(str(path))
    assert {k: d[k] for k in strings} == strings
    for k, a in arrays.items():
        assert d[k].dtype == a.dtype and d[k].shape == a.shape
        np.testing.assert_array_equal(d[k], a)
    data = path.read_bytes()
    for bad in (data[:-1], data[:len(data) // 2], data[:10],
                data[:40] + bytes([data[40] ^ 1]) + data[41:]):
        path.write_bytes(bad)
        with pytest.raises(ValueError):
            results._read_record(str(path))
    old = tmp_path / "00000001.npz"
    with open(old, "wb") as fh:
        np.savez(fh, **arrays, status=np.array(strings["status"]))
    d = results._read_record(str(old))
    np.testing.assert_array_equal(d["loads"], arrays["loads"])
    assert [str(s) for s in d["status"]] == strings["status"]


def test_a_background_writer_writes_the_same_file_and_reports_a_failure_later(
        tmp_path, monkeypatch):
    """write_in_background: the batches are journalled and written by the writer's thread,
    in order, to the same file as in the caller's thread; a failure there (the journal's
    disk full) comes out of the next write (or finish), no later batch is stored, and the
    journal keeps the batches stored before it for --resume."""
    from gustloads import results

    def run(path, background):
        with writer(path) as w:
            if background:
                w.write_in_background()
            w.write([continuous(4, [5.0, 0.5], n_frf=12), discrete(0, [10.0, 1.0], [-4.0, -1.0])])
            w.write([CaseResult(1, "failed", error="singular system"),
                     continuous(3, [7.0, 0.25]), discrete(2, [8.0, 3.0], [-9.0, -0.5])])
        return read_results(path)

    a, b = run(tmp_path / "sync.h5", False), run(tmp_path / "bg.h5", True)
    for k in a.results:
        np.testing.assert_array_equal(a.results[k], b.results[k])
    assert list(a.cases["status"]) == list(b.cases["status"])

    real = results._journal_batch
    calls = []

    def full(journal, seq, cols, sync=True, corr_in_file=None):
        calls.append(seq)
        if seq >= 1:
            raise ResultsError(f"{journal}: journalling a batch failed (No space left on "
                               f"device)")
        return real(journal, seq, cols, sync, corr_in_file)

    monkeypatch.setattr(results, "_journal_batch", full)
    path = tmp_path / "full.h5"
    n_abandoned = len(results._ABANDONED)
    w = writer(path)
    w.write_in_background()
    w.write([discrete(0, [10.0, 1.0], [-4.0, -1.0])])
    w.write([discrete(2, [8.0, 3.0], [-9.0, -0.5])])  # fails in the thread
    with pytest.raises(ResultsError, match="No space left"):
        for i in (1, 3, 4):  # raised by a later write at the latest ...
            w.write([CaseResult(i, "failed", error="x")])
        w.finish()  # ... or by finish
    w.abort()
    assert calls == [0, 1]  # nothing stored after the failure
    records = sorted((tmp_path / "full.h5.partial.journal").glob("*.rec"))
    assert len(records) == 1
    assert not path.exists()
    # the writer abandoned the file as it would on a full disk, and that ends the process
    # with exit 2 at its exit (results._abandon): this disk is not full, so close it here,
    # or the whole pytest run would exit 2 after every test passed
    assert len(results._ABANDONED) == n_abandoned + 1
    results._ABANDONED.pop().close()
    if not results._ABANDONED:
        atexit.unregister(results._exit_without_hdf5_shutdown)


def test_an_id_or_output_that_cannot_be_stored_is_named(tmp_path):
    """A case id with a NUL, or an output name that is not UTF-8 (a lone surrogate), is
    refused before anything is created, naming the text."""
    cases = make_cases()
    bad = [Case(c.index, c.id + ("\0x" if c.index == 3 else ""), c.model, c.flight, c.gust)
           for c in cases]
    with pytest.raises(ResultsError, match=r"'c-vk\\x00x' cannot be stored"):
        writer(tmp_path / "a.h5", cases=bad)
    with pytest.raises(ResultsError, match="cannot be stored"):
        ResultsWriter(tmp_path / "b.h5", cases=cases, output_names=("WRBM", "nz\udc80"),
                      output_units=UNITS, **PROVENANCE)
    assert list(tmp_path.iterdir()) == []


# --- /correlated rows written in place, the journal's CRCs from the workers' digests ---


def _batches():
    rng = np.random.default_rng(7)

    def corr(i, **kw):
        return discrete(i, [1.0 + i, 2.0], [-1.0, 0.0], correlated_max=rng.normal(size=(2, 2)),
                        correlated_min=rng.normal(size=(2, 2)), **kw)

    return [[corr(0), continuous(4, [5.0, 0.5])],
            [CaseResult(1, "failed", error="x"), corr(2)],
            [continuous(3, [1.0, 1.0])]]


def _with_crc(batch):
    """A batch as a worker sends it: columns, and the CRC-32 of its correlated stacks."""
    cols = result_columns(batch, len(NAMES))
    return cols, (block_crc(cols.cmx), block_crc(cols.cmn))


def _datasets(path):
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda n, o: out.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset)
                     else None)
    return out


def _records(tmp_path, name="p.h5"):
    return [results._read_record(str(r))
            for r in sorted((tmp_path / f"{name}.partial.journal").glob("*.rec"))]


def test_the_rows_are_written_in_place_and_the_workers_crc_is_the_journals(tmp_path):
    """The file is the same with or without the workers' digests; the journal's CRC of a
    block is the digest where the block is the batch's stacks, and the rows' own CRC
    (computed here) where it is not (a failed case's row is NaN)."""
    own, dig = tmp_path / "own.h5", tmp_path / "p.h5"
    with writer(own) as w:
        for b in _batches():
            w.write(b)
    w = writer(dig)
    for b in _batches():
        cols, crc = _with_crc(b)
        w.write(cols, stack_crc=crc)
    recs = _records(tmp_path)
    with h5py.File(str(dig) + ".partial", "r") as f:  # the rows each record names
        for d in recs:
            if "corr_file_rows" in d:
                rows = d["corr_file_rows"]
                held = f["correlated/max"][rows[0]:rows[-1] + 1], \
                    f["correlated/min"][rows[0]:rows[-1] + 1]
                np.testing.assert_array_equal(d["corr_file_crc"],
                                              [block_crc(held[0]), block_crc(held[1])])
    w.finish()
    a, b = _datasets(own), _datasets(dig)
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert verify(dig)[0] and verify(own)[0]
    assert np.all(np.isnan(read_results(dig).correlated_of(1)[0]))  # the failed case


def test_a_wrong_digest_makes_a_rebuild_run_the_cases_again(tmp_path):
    """A digest that is not of the rows written (a damaged spool file) fails the rebuild's
    CRC check: its cases run again, nothing wrong is kept."""
    part = tmp_path / "p.h5"
    batches = _batches()
    w = writer(part)
    cols, crc = _with_crc(batches[0])
    w.write(cols, stack_crc=(crc[0] ^ 1, crc[1]))
    cols, crc = _with_crc(batches[1])
    w.write(cols, stack_crc=crc)
    _killed(w)
    w2, done = _resume(part)
    assert done == {1, 2, 4}  # case 0's record does not verify; case 4 (continuous) kept
    w2.write([batches[0][0]] + batches[2])
    w2.finish()
    r = read_results(part)
    np.testing.assert_array_equal(r.correlated_of(0)[0], batches[0][0].correlated_max)
    np.testing.assert_array_equal(r.correlated_of(2)[1], batches[1][1].correlated_min)


def test_a_case_the_writer_fails_gets_a_nan_row_and_its_own_crc(tmp_path):
    """A case ok in the worker but failed by the writer (a non-finite load): its row is NaN
    and the journal's CRC is that of the rows written, not the worker's digest."""
    mx = np.arange(4.0).reshape(2, 2)
    bad = discrete(0, [np.inf, 2.0], [-1.0, 0.0], correlated_max=mx, correlated_min=-mx)
    good = discrete(2, [1.0, 2.0], [-1.0, 0.0], correlated_max=mx + 1, correlated_min=-mx)
    w = writer(tmp_path / "p.h5")
    cols, crc = _with_crc([bad, good])
    w.write(cols, stack_crc=crc)
    d = _records(tmp_path)[0]
    w.write([CaseResult(i, "failed", error="not run") for i in (1, 3, 4)])
    w.finish()
    r = read_results(tmp_path / "p.h5")
    assert r.cases["status"][0] == "failed"
    assert np.all(np.isnan(r.correlated_of(0)[0])) and np.all(np.isnan(r.correlated_of(0)[1]))
    np.testing.assert_array_equal(r.correlated_of(2)[0], mx + 1)
    with h5py.File(tmp_path / "p.h5") as f:
        held = f["correlated/max"][[0, 2]], f["correlated/min"][[0, 2]]
    np.testing.assert_array_equal(d["corr_file_crc"], [block_crc(held[0]), block_crc(held[1])])
    assert list(d["corr_file_crc"]) != list(crc)


def test_an_unfinished_file_shows_nan_for_the_rows_not_written(tmp_path):
    """The rows are not filled when the file is made (no NaN written twice); a kept
    .partial file still shows NaN for its pending cases."""
    part = tmp_path / "p.h5"
    w = writer(part)
    w.write(_batches()[0])
    w.abort()
    r = read_results(str(part) + ".partial")
    np.testing.assert_array_equal(r.correlated_index, [0, 1, 2])
    assert np.isfinite(r.correlated_of(0)[0]).all()
    for i in (1, 2):
        assert np.all(np.isnan(r.correlated_of(i)[0])) and np.all(np.isnan(r.correlated_of(i)[1]))


def test_a_status_not_written_is_read_as_pending_and_kept_files_say_so(tmp_path):
    """A case's status is HDF5's empty fill until written (no stored "pending" to free on
    every overwrite): read as pending, resumed as pending, and written "pending" when an
    unfinished file is kept."""
    path = tmp_path / "out.h5"
    part = tmp_path / "out.h5.partial"
    w = writer(path, journal=False)
    w.write([discrete(2, [1.0, 2.0], [0.0, 0.0])])
    with h5py.File(part, "r") as f:  # the file as it is: 2 written, the others not yet
        assert [v.decode() for v in f["cases/status"][()]] == ["", "", "ok", "", ""]
    assert list(read_results(part).cases["status"]) == ["pending"] * 2 + ["ok"] + \
        ["pending"] * 2
    _killed(w)  # a killed run, no journal: the file itself is resumed
    w2, done = ResultsWriter.resume(path, cases=make_cases(), deck_sha256="d" * 64,
                                    model_sha256="m" * 64)
    assert done == {2}
    w2.write([continuous(3, [1.0, 1.0])])
    w2.abort()
    with h5py.File(part, "r") as f:  # kept unfinished: the rows not written say pending
        assert [v.decode() for v in f["cases/status"][()]] == ["pending"] * 2 + ["ok", "ok",
                                                                                 "pending"]
