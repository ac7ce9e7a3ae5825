"""The comparison core of ``gustloads diff``: every difference is found, nothing else."""

from __future__ import annotations

import dataclasses

import numpy as np

from gustloads.compare import compare, compare_files
from gustloads.jobs import Case, CaseResult, ContinuousGust, DiscreteGust, FlightCondition
from gustloads.results import ResultsWriter

NAMES = ("WRBM", "nz")
UNITS = ("N m", "m/s^2")
PROVENANCE = dict(deck_sha256="d" * 64, deck_text="name: c\n", deck_file="/d.yaml",
                  model_name="demo", model_sha256="m" * 64, generated_by="gustloads 0.1.0")
COV = np.array([[4.0, 0.5], [0.5, 1.0]])


def cases(tas=150.0):
    f = FlightCondition(mach=0.5, tas_mps=tas, density_kgm3=0.9)
    return [Case(0, "d30", "builtin:demo", f, DiscreteGust(30.0, 15.0)),
            Case(1, "d90", "builtin:demo", f, DiscreteGust(90.0, 15.0)),
            Case(2, "vk", "builtin:demo", f, ContinuousGust("von-karman", 762.0, 25.9))]


def results():
    return [CaseResult(0, "ok", peak_max=np.array([1.0, 2.0]), peak_min=np.array([-1.0, -2.0])),
            CaseResult(1, "ok", peak_max=np.array([3.0, 4.0]), peak_min=np.array([-3.0, -4.0]),
                       warnings=("w",)),
            CaseResult(2, "ok", rms=np.array([2.0, 1.0]), covariance=COV)]


def write(path, case_list=None, rows=None, **prov):
    with ResultsWriter(path, cases=case_list or cases(), output_names=NAMES,
                       output_units=UNITS, **{**PROVENANCE, **prov}) as w:
        w.write(rows or results())
    return path


def test_identical_runs_compare_equal(tmp_path):
    a, b = write(tmp_path / "a.h5"), write(tmp_path / "b.h5")
    assert compare_files(a, b, rtol=0.0) == []


def test_every_kind_of_difference_is_found(tmp_path):
    a = write(tmp_path / "a.h5")
    rows = results()
    rows[0] = dataclasses.replace(rows[0], peak_max=np.array([1.0, 2.0 + 1e-6]))
    rows[1] = dataclasses.replace(rows[1], warnings=("w", "extra"))
    rows[2] = dataclasses.replace(rows[2], covariance=COV + np.array([[0, 1e-3], [1e-3, 0]]))
    b = write(tmp_path / "b.h5", rows=rows, model_sha256="n" * 64, deck_text="x" * 200)
    got = {(c.kind, c.case, c.item, c.quantity) for c in compare_files(a, b)}
    assert got == {("provenance", "", "model_sha256", ""), ("provenance", "", "deck_text", ""),
                   ("result", "d30", "nz", "peak_max"), ("warnings", "d90", "warnings", ""),
                   ("covariance", "vk", "WRBM", "WRBM,nz")}
    deck = next(c for c in compare_files(a, b) if c.item == "deck_text")
    assert deck.b == "<200 characters>"  # a deck's text is not dumped into the report
    assert compare_files(a, b, rtol=1e-2) == [c for c in compare_files(a, b)
                                              if c.kind == "provenance" or c.kind == "warnings"]


def test_status_error_parameters_and_cases(tmp_path):
    a = write(tmp_path / "a.h5")
    rows = results()
    rows[1] = CaseResult(1, "failed", error="singular system")
    other = cases(tas=151.0)
    other[2] = dataclasses.replace(other[2], id="vk2")
    b = write(tmp_path / "b.h5", case_list=other, rows=rows)
    got = {(c.kind, c.case, c.item) for c in compare(*map(_read, (a, b)))}
    assert ("status", "d90", "status") in got and ("error", "d90", "error") in got
    assert ("warnings", "d90", "warnings") in got
    assert ("parameter", "d30", "tas_mps") in got and ("parameter", "d30", "eas_mps") in got
    assert ("cases", "vk", "case only in A") in got and ("cases", "vk2", "case only in B") in got
    assert ("result", "d90", "WRBM") in got  # ok value -> NaN of a failed case


def _read(path):
    from gustloads.results import read_results

    return read_results(path)


CORR = (np.array([[1.0e3, 2.0e-14], [0.2, 2.0]]), np.array([[-1.0e3, -0.4], [-0.2, -2.0]]))
"""Correlated loads of case d30: WRBM's 1e3 N m peak, nz at it 2e-14 (zero up to round-off)."""


def test_correlated_values_near_zero_move_relative_to_their_loads_peak(tmp_path):
    """REVIEW9 #8: nz = 2e-14 at WRBM's peak is nz's value to within round-off of nz's
    own peak (2): a move to 1.7e-14 is no change at rtol 1e-9, a move of 3e-9 (1.5e-9 of
    nz's peak) is one, and at rtol 0 any move is.
    """
    def with_corr(path, nz_at_wrbm):
        rows = results()
        cmax = CORR[0].copy()
        cmax[0, 1] = nz_at_wrbm
        rows[0] = dataclasses.replace(rows[0], correlated_max=cmax, correlated_min=CORR[1])
        return write(path, rows=rows)

    ref = with_corr(tmp_path / "ref.h5", 2.0e-14)
    roundoff = with_corr(tmp_path / "roundoff.h5", 1.7e-14)
    moved = with_corr(tmp_path / "moved.h5", 3.0e-9)
    assert compare_files(roundoff, ref, rtol=1e-9) == []
    got = [(c.kind, c.case, c.item, c.quantity) for c in compare_files(moved, ref, rtol=1e-9)]
    assert got == [("correlated", "d30", "WRBM", "max: nz at WRBM")]
    assert len(compare_files(roundoff, ref, rtol=0.0)) == 1


def test_covariance_near_zero_moves_relative_to_the_rms(tmp_path):
    cov = np.array([[4.0, 1e-15], [1e-15, 1.0]])  # rms 2 and 1: C_12 zero to round-off
    rows = results()
    rows[2] = dataclasses.replace(rows[2], covariance=cov)
    ref = write(tmp_path / "ref.h5", rows=rows)
    rows[2] = dataclasses.replace(rows[2], covariance=cov + np.array([[0, 5e-16], [5e-16, 0]]))
    roundoff = write(tmp_path / "roundoff.h5", rows=rows)
    rows[2] = dataclasses.replace(rows[2], covariance=cov + np.array([[0, 5e-9], [5e-9, 0]]))
    moved = write(tmp_path / "moved.h5", rows=rows)
    assert compare_files(roundoff, ref, rtol=1e-9) == []
    assert [(c.kind, c.quantity) for c in compare_files(moved, ref, rtol=1e-9)] == [
        ("covariance", "WRBM,nz")]
