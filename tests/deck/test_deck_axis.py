"""Deck gust axes (issue 15): gusts[].axis, case ids, /cases, envelope per axis, methods."""

from __future__ import annotations

import numpy as np
import pytest

from gustloads.builtin import load_builtin
from gustloads.deck import parse_deck
from gustloads.errors import DeckError
from gustloads.runner import plan, run_job
from gustloads.solver import output_names

DECK = """format: gustloads-deck/1
model: builtin:gta
flight: {mach: 0.3, tas_mps: 102.9, density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: [20.0], amplitude_mps: 5.0, direction: both, AXIS}
  - {kind: continuous, spectrum: von-karman, sigma_mps: 1.0, AXIS}
solver: {extrapolation: hold, METHOD psd_grid: {kind: log, fmin_hz: 0.01, fmax_hz: 40.0, n: 400}}
"""


def _deck(axis="axis: [vertical, lateral, {angle_deg: 30}]", method=""):
    return parse_deck(DECK.replace("AXIS", axis).replace("METHOD", method))


def test_axis_expands_innermost_with_ids_and_angles():
    d = _deck()
    ids = [c.id.split("/")[1] for c in d.cases]
    assert ids == ["dH20.0-U+5.00", "dH20.0-U+5.00-lat", "dH20.0-U+5.00-angle30",
                   "dH20.0-U-5.00", "dH20.0-U-5.00-lat", "dH20.0-U-5.00-angle30",
                   "vk762.0-s1.00", "vk762.0-s1.00-lat", "vk762.0-s1.00-angle30"]
    assert [c.gust.angle_deg for c in d.cases[:3]] == [0.0, 90.0, 30.0]
    # the default axis keeps the ids of decks written before gust axes
    assert [c.id.split("/")[1] for c in _deck("x0_m: 6.9").cases] == [
        "dH20.0-U+5.00", "dH20.0-U-5.00", "vk762.0-s1.00"]
    lat = parse_deck(DECK.replace("AXIS", "axis: lateral, lateral_scale_ft: 1750").replace(
        "METHOD", "").replace("direction: both, axis: lateral, lateral_scale_ft: 1750",
                              "axis: lateral"))
    c = lat.cases[-1]
    assert c.id.endswith("vk762.0-s1.00-lat-Lv533.4")
    assert c.gust.lateral_scale_m == pytest.approx(533.4, abs=0.01)


@pytest.mark.parametrize("axis, where, message", [
    ("axis: sideways", "gusts[0].axis", "expected vertical, lateral or {angle_deg: ...}"),
    ("axis: [lateral, {angle_deg: 90}]", "gusts[0].axis[1].angle_deg", "given twice"),
    ("axis: {angle: 10}", "gusts[0].axis", "angle"),
    ("axis: {angle_deg: [0, 400]}", "gusts[0].axis.angle_deg[1]", "within -360 ... 360"),
    ("axis: []", "gusts[0].axis", "at least one gust axis"),
])
def test_bad_axis_names_the_key(axis, where, message):
    with pytest.raises(DeckError) as info:
        _deck(axis)
    assert where in str(info.value) and message in str(info.value)


def test_one_frf_per_axis_and_the_family_solved():
    d = _deck()
    jobs = plan(d.cases)
    assert len(jobs) == 3  # vertical, lateral, angled: separate jobs
    res = {}
    for job in jobs:
        for c, r in zip(job.cases, run_job(job)):
            assert r.status == "ok", r.error
            res[c.id.split("/")[1]] = r
    # the vertical job on the 9 symmetric modes, the lateral one on the 9 antisymmetric:
    # one FRF each per grid (continuous: one grid; discrete: one per window tried), the
    # angled job one per axis and grid, never one per angle
    assert res["vk762.0-s1.00"].n_frf == 1 and res["vk762.0-s1.00-lat"].n_frf == 1
    assert res["vk762.0-s1.00-angle30"].n_frf == 2
    assert res["dH20.0-U+5.00-angle30"].n_frf % 2 == 0
    names = list(output_names(load_builtin("gta"))[0])
    fin, wing = names.index("fin_root_shear"), names.index("root_bending")
    # a vertical gust does not load the fin; a lateral one loads it
    assert res["dH20.0-U+5.00"].peak_max[fin] == 0.0
    assert res["dH20.0-U+5.00-lat"].peak_max[fin] > 1e3
    assert res["vk762.0-s1.00"].rms[fin] == 0.0 and res["vk762.0-s1.00-lat"].rms[fin] > 100
    # the down gust is the negated up gust on every axis
    for ax in ("", "-lat", "-angle30"):
        up, dn = res[f"dH20.0-U+5.00{ax}"], res[f"dH20.0-U-5.00{ax}"]
        np.testing.assert_array_equal(up.peak_max, -dn.peak_min)
    # the angled gust loads the wing about as cos 30 of the vertical one
    ratio = res["vk762.0-s1.00-angle30"].rms[wing] / res["vk762.0-s1.00"].rms[wing]
    assert 0.8 < ratio < 1.0


def test_state_space_methods_refuse_off_axis_gusts_only():
    d = _deck(method="method: state-space, continuous: lyapunov,")
    out = {}
    for job in plan(d.cases):
        for c, r in zip(job.cases, run_job(job)):
            out[c.id.split("/")[1]] = r
    assert out["dH20.0-U+5.00"].status == "ok" and out["vk762.0-s1.00"].status == "ok"
    for k in ("dH20.0-U+5.00-lat", "vk762.0-s1.00-angle30"):
        assert out[k].status == "failed"
        assert "solved in the frequency domain only" in out[k].error


def test_cases_table_and_envelope_per_axis(tmp_path):
    from gustloads.critical import loads_envelope
    from gustloads.postprocess import envelope
    from gustloads.results import read_results
    from gustloads.runner import run_deck

    d = _deck()
    out = str(tmp_path / "r.h5")
    run_deck(d, out, deck_file="deck.yaml")
    r = read_results(out)
    assert list(np.asarray(r.cases["gust_axis"]).astype(str)[:3]) == ["vertical", "lateral",
                                                                      "angle30"]
    np.testing.assert_array_equal(r.cases["gust_angle_deg"][:3], [0.0, 90.0, 30.0])
    env = loads_envelope(r)
    assert set(env.directions) == {"all", "vertical", "lateral", "angle30"}
    j = list(r.output_names).index("fin_root_shear")
    per = {a: env.get(j, "max", a) for a in ("vertical", "lateral", "angle30")}
    assert env.get(j, "max").total == max(c.total for c in per.values())
    assert per["lateral"].case_id.split("/")[1].endswith("-lat")
    # a vertical gust does not load the fin: its envelope there is 0
    assert per["vertical"].total == 0.0
    assert envelope(out).max[j] == env.get(j, "max").total
