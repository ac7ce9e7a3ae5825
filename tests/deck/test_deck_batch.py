"""Certification-scale deck language: zip groups, models, includes, filters, CS-25, 1-g."""

import math
from pathlib import Path

import numpy as np
import pytest

from gustloads import cs25
from gustloads.atmosphere import isa
from gustloads.deck import load_deck, parse_deck
from gustloads.errors import DeckError
from gustloads.runner import plan, run_job

FT = 0.3048
HEAD = "format: gustloads-deck/1\nmodel: builtin:typical-section\n"
GUST = "gusts:\n  - kind: discrete\n    gradient_m: 10.0\n    amplitude_mps: 1.0\n"


def test_zip_group_zips_and_joins_the_product():
    d = parse_deck(HEAD + """flight:
  aero_mach: 0.0
  zip:
    altitude_ft: [0, 10000, 20000]
    eas_kt: [250, 260, 270]
""" + GUST)
    assert len(d.cases) == 3
    alts = [c.flight.altitude_m / FT for c in d.cases]
    assert alts == pytest.approx([0, 10000, 20000])
    eas = [c.flight.eas_mps / (1852 / 3600) for c in d.cases]
    assert eas == pytest.approx([250, 260, 270], rel=1e-3)


def test_zip_length_mismatch_is_an_error():
    with pytest.raises(DeckError, match=r"zipped lists must have equal lengths \(altitude_ft: "
                                        r"3, eas_kt: 2\)"):
        parse_deck(HEAD + """flight:
  zip:
    altitude_ft: [0, 10000, 20000]
    eas_kt: [250, 260]
""" + GUST)


def test_zip_product_with_other_keys():
    d = parse_deck(HEAD + """flight:
  aero_mach: [0.0, 0.005]
  mach_tolerance: 0.01
  zip: {altitude_m: [0, 1000], tas_mps: [100, 110]}
""" + GUST)
    assert len(d.cases) == 4


def test_models_mapping_swept(tmp_path):
    d = parse_deck("""format: gustloads-deck/1
models:
  light: builtin:typical-section
  flap: {model: builtin:typical-section-flap, one_g: {lift: 100.0}}
model: [light, flap]
add_1g: true
flight: {mach: 0.0, tas_mps: 100.0, density_kgm3: 1.225}
""" + GUST, base_dir=tmp_path)
    assert [c.model_name for c in d.cases] == ["light", "flap"]
    assert d.cases[0].id.startswith("light/") and d.cases[1].id.startswith("flap/")
    assert d.cases[1].one_g == (("lift", 100.0),) and d.cases[0].one_g == ()


def test_unknown_model_name_in_sweep():
    with pytest.raises(DeckError, match="unknown model 'hevy'.*did you mean 'heavy'"):
        parse_deck("""format: gustloads-deck/1
models: {light: builtin:typical-section, heavy: builtin:typical-section-flap}
model: [light, hevy]
flight: {mach: 0.0, tas_mps: 100.0, density_kgm3: 1.225}
""" + GUST)


def test_exclude_filter():
    d = parse_deck(HEAD + """flight:
  altitude_ft: [0, 10000, 20000]
  eas_kt: [200, 250]
  aero_mach: 0.0
  mach_tolerance: 1.0
exclude:
  - {altitude_ft: {min: 15000}, eas_mps: {min: 120}}
  - {altitude_ft: 0, direction: down}
gusts:
  - kind: discrete
    gradient_m: 10.0
    amplitude_mps: 1.0
    direction: both
""")
    # 3 x 2 x 2 = 12, less 2 (20000 ft at 250 kt, up and down), less 2 (sea level, down)
    assert len(d.cases) == 8
    assert [c.index for c in d.cases] == list(range(8))
    assert not any(c.flight.altitude_m == 0 and c.gust.amplitude_mps < 0 for c in d.cases)


def test_include_merges_and_own_keys_win(tmp_path):
    (tmp_path / "base.yaml").write_text(HEAD + """flight: {mach: 0.0, tas_mps: 100.0,
  density_kgm3: 1.225}
solver: {interpolation: linear}
""" + GUST)
    (tmp_path / "top.yaml").write_text("""format: gustloads-deck/1
include: base.yaml
name: top
solver: {psd_rule: nastran}
""")
    d = load_deck(tmp_path / "top.yaml")
    assert d.name == "top" and len(d.cases) == 1
    assert d.cases[0].solver.interpolation == "linear" and d.cases[0].solver.psd_rule == "nastran"


def test_include_errors_name_the_included_file(tmp_path):
    (tmp_path / "base.yaml").write_text(HEAD + "flight: {mach: 0.0, tas_mps: -1.0, "
                                        "density_kgm3: 1.225}\n" + GUST)
    (tmp_path / "top.yaml").write_text("format: gustloads-deck/1\ninclude: base.yaml\n")
    with pytest.raises(DeckError, match=r"base\.yaml:3, key 'flight\.tas_mps': must be > 0"):
        load_deck(tmp_path / "top.yaml")


def test_include_cycle_and_escape_refused(tmp_path):
    (tmp_path / "a.yaml").write_text("format: gustloads-deck/1\ninclude: b.yaml\n")
    (tmp_path / "b.yaml").write_text("include: a.yaml\n")
    with pytest.raises(DeckError, match="include cycle"):
        load_deck(tmp_path / "a.yaml")
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "c.yaml").write_text("format: gustloads-deck/1\ninclude: ../a.yaml\n")
    with pytest.raises(DeckError, match="leaves the deck's folder"):
        load_deck(sub / "c.yaml")


def test_cs25_discrete_and_continuous_expansion():
    d = parse_deck(HEAD + """cs25: {fg: 0.9}
flight:
  altitude_ft: [0, 20000]
  eas_kt: 200
  aero_mach: 0.0
  mach_tolerance: 1.0
gusts:
  - kind: discrete
    gradient_ft: cs25
    n_gradients: 3
    amplitude: cs25
    direction: both
  - kind: continuous
    sigma: cs25
""")
    assert len(d.cases) == 2 * (3 * 2 + 1)
    c = d.cases[0]
    assert c.gust.gradient_m == pytest.approx(30 * FT)
    # U_ds = 56 ft/s x 0.9 x (30/350)^(1/6) EAS = TAS at sea level
    assert c.gust.amplitude_mps == pytest.approx(37.18464 * FT * 0.9, rel=1e-6)
    assert d.cases[1].gust.amplitude_mps == pytest.approx(-c.gust.amplitude_mps)
    assert c.id.endswith("dH9.1-cs25-up")
    # at 20 000 ft: U_ref = 44 - (5/45)(23.14) = 41.428889 ft/s EAS, TAS = EAS sqrt(rho0/rho)
    high = [x for x in d.cases if x.flight.altitude_m > 0 and x.gust.kind == "discrete"]
    rho = isa(20000 * FT).density_kgm3
    want = 41.428889 * FT * 0.9 * (350 / 350) ** (1 / 6) * math.sqrt(1.225 / rho)
    top = max(high, key=lambda x: x.gust.gradient_m)
    assert top.gust.amplitude_mps == pytest.approx(want, rel=1e-6)
    cont = [x for x in d.cases if x.gust.kind == "continuous"]
    assert cont[0].gust.sigma_mps == pytest.approx(90 * FT * 0.9, rel=1e-9)
    # 20 000 ft: 90 - (20/24) 11 = 80.833333 ft/s TAS
    assert cont[1].gust.sigma_mps == pytest.approx(80.833333 * FT * 0.9, rel=1e-6)


def test_cs25_needs_altitude():
    with pytest.raises(DeckError, match="need the altitude"):
        parse_deck(HEAD + """flight: {mach: 0.0, tas_mps: 100.0, density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: 10.0, amplitude: cs25}
""")


def test_frf_reuse_count_and_down_gust_is_negated_up():
    d = parse_deck(HEAD + """flight:
  mach: 0.0
  tas_mps: [90.0, 100.0]
  density_kgm3: 1.225
one_g: {lift: 500.0}
add_1g: true
gusts:
  - kind: discrete
    gradient_m: [10.0, 20.0, 40.0]
    amplitude_mps: 2.0
    direction: both
  - kind: continuous
    spectrum: dryden
solver:
  psd_grid: {kind: log, fmin_hz: 0.001, n: 300}
""")
    jobs = plan(d.cases)
    assert len(jobs) == 2  # one per flight condition
    results = [r for job in jobs for r in run_job(job)]
    # each group: discrete FRFs (1 unless the window had to grow) + 1 continuous FRF
    per_group = [sum(r.n_frf for r in run) for run in (results[:7], results[7:])]
    assert all(n >= 2 for n in per_group)
    assert sum(per_group) == sum(r.n_frf for r in results)
    assert sum(r.n_frf > 0 for r in results) == 4  # one charged case per FRF solve kind/group
    up, down = results[0], results[1]
    np.testing.assert_array_equal(down.peak_max, -up.peak_min)
    np.testing.assert_array_equal(down.peak_min, -up.peak_max)
    i = 0  # lift
    assert up.p_1g[i] == 500.0 and up.limit_max[i] == 500.0 + up.peak_max[i]
    cont = results[6]
    assert cont.limit_min[i] == pytest.approx(500.0 - cont.rms[i])


def test_gta_cs25_deck_expands_to_over_ten_thousand_cases():
    root = Path(__file__).resolve().parents[2]
    d = load_deck(root / "decks" / "gta_cs25.yaml")
    assert len(d.cases) >= 10_000
    assert len({c.id for c in d.cases}) == len(d.cases)
    assert len(plan(d.cases, d.control_laws)) == 117
    assert {c.control for c in d.cases} == {"open-loop", "eq48", "eq48-half"}
    assert cs25.u_ref_eas(0.0) > 0


@pytest.mark.parametrize("rules", [
    "  - {altitude_ft: 35000, eas_mps: {min: 125.0}}\n",  # once per flight point
    "  - {mach: {max: 0.3}}\n"
    "  - {altitude_m: {min: 9000.0}, tas_mps: {min: 200.0}}\n",  # once per flight point
    "  - {altitude_ft: 35000, direction: down, gradient_ft: {max: 100}}\n",  # and gust
    "  - {altitude_ft: 35000, eas_mps: {min: 125.0}}\n"
    "  - {control: eq48, direction: down, gradient_ft: {max: 100}}\n",  # case by case
])
def test_exclude_rules_leave_out_exactly_the_cases_they_match(rules):
    """The expansion decides rules on the flight point alone once per flight point, and a
    rule without a control law once for all laws of a flight point and gust; either way
    the cases left are those of the whole product that no rule matches, checked case by
    case (same ids, order, indices and gusts)."""
    from gustloads.deck.expansion import _case_values, _exclude_rules, _excluded

    root = Path(__file__).resolve().parents[2]
    text = (root / "decks" / "gta_cs25.yaml").read_text()
    head, _, tail = text.partition("exclude:\n")
    tail = tail[tail.index("gusts:"):]
    every = parse_deck(head + tail, file=str(root / "decks" / "x.yaml"),
                       base_dir=root / "decks").cases
    d = parse_deck(head + "exclude:\n" + rules + tail, file=str(root / "decks" / "x.yaml"),
                   base_dir=root / "decks")

    import yaml

    from gustloads.deck.context import _Ctx

    parsed = _exclude_rules(_Ctx("x.yaml", {}, root), yaml.safe_load("exclude:\n" + rules)
                            ["exclude"])
    kept = [c for c in every if not _excluded(parsed, _case_values(c))]
    assert len(kept) < len(every)
    assert [c.id for c in d.cases] == [c.id for c in kept]
    assert [c.index for c in d.cases] == list(range(len(kept)))
    assert [c.gust for c in d.cases] == [c.gust for c in kept]
    assert any(c.control == "eq48" for c in d.cases)


@pytest.mark.parametrize("name", ["gta_cs25_lateral.yaml", "typical_section.yaml"])
def test_case_columns_are_the_case_rows_stacked(name):
    """jobs.case_columns (the results file's /cases columns) equals case_row case by case:
    NaN where a value does not apply, lateral and angled gusts, control laws."""
    from gustloads.jobs import CASE_ROW_COLUMNS, case_columns, case_row

    root = Path(__file__).resolve().parents[2]
    cases = load_deck(root / "decks" / name).cases
    cols = case_columns(cases)
    assert list(cols) == list(CASE_ROW_COLUMNS)
    for i, c in enumerate(cases):
        row = case_row(c)
        for k in CASE_ROW_COLUMNS:
            v = cols[k][i]
            assert v == row[k] or (v != v and row[k] != row[k]), (c.id, k)
