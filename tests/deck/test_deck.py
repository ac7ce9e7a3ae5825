"""Deck loading: schema, line numbers, expansion order, ids and hostile input."""

import hashlib
import math
import textwrap

import numpy as np
import pytest

import gustloads.deck.gusts as deck_gusts
import gustloads.deck.yamlio as yamlio
from gustloads.atmosphere import FPS, FT, KT
from gustloads.deck import Deck, load_deck, parse_deck
from gustloads.errors import DeckError
from gustloads.jobs import ContinuousGust, DiscreteGust, SolverSettings

MINIMAL = """\
format: gustloads-deck/1
name: example
model: builtin:typical-section      # or a model file path, relative to the deck
flight:
  mach: 0.0
  tas_mps: 100.0                    # or a list; alternatives: altitude + eas/tas/mach \
through the ISA
  density_kgm3: 1.225
gusts:
  - kind: discrete
    profile: one-minus-cosine       # default
    gradient_m: [10.0, 25.0]        # H; the gust lasts 2H/V
    amplitude_mps: 1.0              # peak velocity, TAS
    x0_m: -1.0                      # gust reference point; default from the model
  - kind: continuous
    spectrum: von-karman            # or dryden
    scale_m: 762.0
"""

HEAD = """\
format: gustloads-deck/1
model: builtin:typical-section
"""

EXPLICIT = """\
flight:
  mach: 0.0
  tas_mps: 100.0
  density_kgm3: 1.225
"""

ONE_GUST = """\
gusts:
  - kind: discrete
    gradient_m: 10.0
    amplitude_mps: 1.0
"""


def write(tmp_path, text, name="deck.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def load(tmp_path, text, **kwargs):
    return load_deck(write(tmp_path, text), **kwargs)


def deck_error(tmp_path, text, **kwargs) -> DeckError:
    with pytest.raises(DeckError) as info:
        load(tmp_path, text, **kwargs)
    return info.value


def ids(deck: Deck):
    return [c.id for c in deck.cases]


# --------------------------------------------------------------------------- minimal deck


def test_minimal_deck(tmp_path):
    path = write(tmp_path, MINIMAL)
    deck = load_deck(path)
    assert deck.name == "example"
    assert deck.file == str(path)
    assert deck.text == MINIMAL
    assert deck.sha256 == hashlib.sha256(MINIMAL.encode()).hexdigest()
    assert deck.description == ""
    assert ids(deck) == [
        "M0.000-V100.0-rho1.2250/dH10.0-U+1.00",
        "M0.000-V100.0-rho1.2250/dH25.0-U+1.00",
        "M0.000-V100.0-rho1.2250/vk762.0-s1.00",
    ]
    assert [c.index for c in deck.cases] == [0, 1, 2]
    for case in deck.cases:
        assert case.model == "builtin:typical-section"
        assert case.control == "open-loop"
        assert case.solver == SolverSettings()
        assert case.flight.mach == 0.0
        assert case.flight.tas_mps == 100.0
        assert case.flight.density_kgm3 == 1.225
        assert math.isnan(case.flight.altitude_m)
    assert deck.cases[0].gust == DiscreteGust(gradient_m=10.0, amplitude_mps=1.0,
                                              profile="one-minus-cosine", x0_m=-1.0)
    assert deck.cases[1].gust.gradient_m == 25.0
    assert deck.cases[2].gust == ContinuousGust(spectrum="von-karman", scale_m=762.0,
                                                sigma_mps=1.0)


def test_parse_deck_string_defaults():
    deck = parse_deck(HEAD + EXPLICIT + ONE_GUST)
    assert deck.file == "<string>"
    assert deck.name == "<string>"
    assert len(deck.cases) == 1


def test_name_defaults_to_file_stem_and_description(tmp_path):
    path = write(tmp_path, HEAD + "description: two words\n" + EXPLICIT + ONE_GUST,
                 name="my_deck.yaml")
    deck = load_deck(path)
    assert deck.name == "my_deck"
    assert deck.description == "two words"


def test_example_deck_in_repo():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "decks" / "typical_section.yaml"
    deck = load_deck(path)
    assert len(deck.cases) == 3


# --------------------------------------------------------------------------- expansion


def test_flight_product_in_file_order(tmp_path):
    deck = load(tmp_path, HEAD + """\
flight:
  tas_mps: [100.0, 150.0, 200.0]
  density_kgm3: [1.225, 0.5]
  mach: 0.3
""" + ONE_GUST)
    assert len(deck.cases) == 6
    got = [(c.flight.tas_mps, c.flight.density_kgm3) for c in deck.cases]
    # first key (tas_mps) outermost
    assert got == [(100.0, 1.225), (100.0, 0.5), (150.0, 1.225), (150.0, 0.5),
                   (200.0, 1.225), (200.0, 0.5)]
    assert deck.cases[1].id == "M0.300-V100.0-rho0.5000/dH10.0-U+1.00"


def test_gust_product_and_deck_order(tmp_path):
    deck = load(tmp_path, HEAD + """\
flight:
  mach: 0.0
  tas_mps: [100.0, 120.0]
  density_kgm3: 1.225
gusts:
  - kind: discrete
    gradient_m: [10.0, 20.0, 30.0]
    amplitude_mps: [1.0, -1.0]
  - kind: continuous
    spectrum: dryden
    scale_m: [300.0, 762.0]
    sigma_mps: 2.0
""")
    assert len(deck.cases) == 2 * (3 * 2 + 2)
    assert ids(deck)[:8] == [
        "M0.000-V100.0-rho1.2250/dH10.0-U+1.00",
        "M0.000-V100.0-rho1.2250/dH10.0-U-1.00",
        "M0.000-V100.0-rho1.2250/dH20.0-U+1.00",
        "M0.000-V100.0-rho1.2250/dH20.0-U-1.00",
        "M0.000-V100.0-rho1.2250/dH30.0-U+1.00",
        "M0.000-V100.0-rho1.2250/dH30.0-U-1.00",
        "M0.000-V100.0-rho1.2250/dr300.0-s2.00",
        "M0.000-V100.0-rho1.2250/dr762.0-s2.00",
    ]
    assert ids(deck)[8] == "M0.000-V120.0-rho1.2250/dH10.0-U+1.00"
    assert [c.index for c in deck.cases] == list(range(16))
    assert len(set(ids(deck))) == 16


def test_isa_mode_eas(tmp_path):
    deck = load(tmp_path, HEAD + """\
flight:
  altitude_m: 3000
  eas_mps: 100
""" + ONE_GUST)
    (case,) = deck.cases
    f = case.flight
    # T = 268.65 K, p = 70108.53 Pa, rho = p/(R T), a = sqrt(1.4 R T), V = EAS sqrt(1.225/rho)
    assert f.altitude_m == 3000.0
    assert f.density_kgm3 == pytest.approx(0.909121861, rel=1e-8)
    assert f.tas_mps == pytest.approx(116.0798916, rel=1e-8)
    assert f.mach == pytest.approx(116.0798916 / 328.5779283, rel=1e-8)
    assert f.eas_mps == pytest.approx(100.0, rel=1e-12)
    assert case.id == "M0.353-V116.1-h3000/dH10.0-U+1.00"


def test_isa_mode_mach_and_tas(tmp_path):
    deck = load(tmp_path, HEAD + """\
flight:
  altitude_m: [3000, 11000]
  mach: 0.5
""" + ONE_GUST)
    assert deck.cases[0].flight.tas_mps == pytest.approx(0.5 * 328.5779283, rel=1e-8)
    assert deck.cases[0].flight.mach == pytest.approx(0.5, rel=1e-12)
    assert deck.cases[1].flight.tas_mps == pytest.approx(0.5 * 295.0694935, rel=1e-8)
    assert ids(deck) == ["M0.500-V164.3-h3000/dH10.0-U+1.00",
                         "M0.500-V147.5-h11000/dH10.0-U+1.00"]
    deck = load(tmp_path, HEAD + """\
flight:
  altitude_m: 0
  tas_mps: 170.1469940
""" + ONE_GUST)
    assert deck.cases[0].flight.mach == pytest.approx(0.5, rel=1e-8)
    assert deck.cases[0].flight.density_kgm3 == pytest.approx(1.225, rel=1e-7)


def test_units_ft_kt_fps(tmp_path):
    deck = load(tmp_path, HEAD + """\
flight:
  altitude_ft: 10000
  eas_kt: 250
gusts:
  - kind: discrete
    gradient_ft: 350
    amplitude_fps: -50
  - kind: continuous
    scale_ft: 2500
    sigma_fps: 3.28084
""")
    f = deck.cases[0].flight
    assert f.altitude_m == pytest.approx(3048.0)
    assert f.eas_mps == pytest.approx(250 * KT, rel=1e-12)
    assert f.tas_mps == pytest.approx(149.6612553, rel=1e-8)
    assert f.mach == pytest.approx(0.4557464873, rel=1e-8)
    g = deck.cases[0].gust
    assert g.gradient_m == pytest.approx(350 * FT)
    assert g.amplitude_mps == pytest.approx(-50 * FPS)
    c = deck.cases[1].gust
    assert c.scale_m == pytest.approx(2500 * FT)
    assert c.sigma_mps == pytest.approx(1.0, rel=1e-5)
    assert ids(deck) == ["M0.456-V149.7-h3048/dH106.7-U-15.24",
                         "M0.456-V149.7-h3048/vk762.0-s1.00"]


def test_explicit_tas_kt(tmp_path):
    deck = load(tmp_path, HEAD + """\
flight:
  mach: 0.2
  tas_kt: 100
  density_kgm3: 1.0
""" + ONE_GUST)
    assert deck.cases[0].flight.tas_mps == pytest.approx(100 * 1852 / 3600)


def test_aero_mach_picks_the_tables_and_the_flight_mach_names_the_case(tmp_path):
    deck = load(tmp_path, HEAD + """\
flight:
  altitude_m: 5000
  mach: 0.6
  aero_mach: 0.0
  mach_tolerance: 0.02
""" + ONE_GUST)
    f = deck.cases[0].flight
    assert f.mach == pytest.approx(0.6) and f.aero_mach == 0.0 and f.aero_set_mach == 0.0
    assert f.tas_mps == pytest.approx(0.6 * 320.5293944, rel=1e-8)
    assert deck.cases[0].id.startswith("M0.600-A0.000-V192.3-h5000/")


def test_exponent_without_dot_is_a_number(tmp_path):
    deck = load(tmp_path, HEAD + EXPLICIT + """\
gusts:
  - kind: discrete
    gradient_m: 1e1
    amplitude_mps: 1.0
""")
    assert deck.cases[0].gust.gradient_m == 10.0


def test_aliases_expand(tmp_path):
    deck = load(tmp_path, HEAD + EXPLICIT + """\
gusts:
  - kind: discrete
    gradient_m: &h [10.0, 20.0]
    amplitude_mps: 1.0
  - kind: discrete
    gradient_m: *h
    amplitude_mps: -1.0
""")
    assert len(deck.cases) == 4


def test_solver_settings(tmp_path):
    deck = load(tmp_path, HEAD + EXPLICIT + ONE_GUST + """\
solver:
  interpolation: linear
  extrapolation: hold
  fmax_hz: 50
  time_window_s: 4.0
  t_before_s: 0
  psd_rule: nastran
  psd_grid:
    kind: uniform
    fmin_hz: 0.0
    fmax_hz: 20.0
    n: 401
""")
    s = deck.cases[0].solver
    assert s.interpolation == "linear"
    assert s.extrapolation == "hold"
    assert s.fmax_hz == 50.0
    assert s.time_window_s == 4.0
    assert s.t_before_s == 0.0
    assert s.psd_rule == "nastran"
    assert (s.psd_grid.kind, s.psd_grid.fmin_hz, s.psd_grid.fmax_hz, s.psd_grid.n) == (
        "uniform", 0.0, 20.0, 401)
    hash(deck.cases[0].frf_key)


def test_psd_grid_list(tmp_path):
    deck = load(tmp_path, HEAD + EXPLICIT + ONE_GUST + """\
solver:
  psd_grid:
    kind: list
    frequencies_hz: [0, 0.5, 1, 2]
""")
    assert deck.cases[0].solver.psd_grid.frequencies_hz == (0.0, 0.5, 1.0, 2.0)
    err = deck_error(tmp_path, HEAD + EXPLICIT + ONE_GUST + """\
solver:
  psd_grid:
    kind: list
    frequencies_hz: [0, 1, 1]
""")
    assert "deck.yaml:14" in str(err)
    assert "key 'solver.psd_grid.frequencies_hz[2]'" in str(err)
    assert "strictly increasing" in str(err)


# --------------------------------------------------------------------------- tabulated PSD


TWO_PI = 2.0 * math.pi


def test_tabulated_psd_inline(tmp_path):
    deck = load(tmp_path, HEAD + EXPLICIT + """\
gusts:
  - kind: continuous
    spectrum: tabulated
    sigma_mps: 2.0
    psd:
      frequency_hz: [0.0, 1.0, 10.0]
      value: [2.0, 1.0, 0.5]
  - kind: continuous
    spectrum: tabulated
    psd:
      frequency_hz: [0.0, 1.0, 10.0]
      value: [2.0, 1.0, 0.5]
      unit: per_rad_s
""")
    a, b = (c.gust for c in deck.cases)
    assert a.spectrum == "tabulated"
    assert a.psd_omega == pytest.approx((0.0, TWO_PI, 10 * TWO_PI))
    # sigma_mps given: the table (per Hz, its rms^2 = 1.5 + 6.75) is scaled to that rms
    scale = 2.0**2 / (0.5 * (2.0 + 1.0) * 1.0 + 0.5 * (1.0 + 0.5) * 9.0)
    assert a.psd_values == pytest.approx(tuple(scale * v / TWO_PI for v in (2.0, 1.0, 0.5)))
    assert a.sigma_mps == 2.0
    assert np.trapezoid(a.psd_values, a.psd_omega) == pytest.approx(4.0)
    # no sigma: the table as given, and its own rms is what the case states
    assert b.psd_omega == a.psd_omega
    assert b.psd_values == pytest.approx((2.0, 1.0, 0.5))
    rms_b = math.sqrt(np.trapezoid(b.psd_values, b.psd_omega))
    assert b.sigma_mps == pytest.approx(rms_b)
    ida, idb = ids(deck)
    assert ida.startswith("M0.000-V100.0-rho1.2250/tab762.0-s2.00-")
    assert idb.startswith(f"M0.000-V100.0-rho1.2250/tab762.0-s{rms_b:.2f}-")
    assert ida.split("-")[-1] != idb.split("-")[-1]


def test_tabulated_psd_file(tmp_path):
    (tmp_path / "psd").mkdir()
    (tmp_path / "psd" / "spectrum.csv").write_text(
        "frequency_hz,value\n0.0,4.0\n0.5,2.0\n\n2.0,1.0\n", encoding="utf-8")
    deck = load(tmp_path, HEAD + EXPLICIT + """\
gusts:
  - kind: continuous
    spectrum: tabulated
    psd_file: psd/spectrum.csv
""")
    g = deck.cases[0].gust
    assert g.psd_omega == pytest.approx((0.0, 0.5 * TWO_PI, 2.0 * TWO_PI))
    assert g.psd_values == pytest.approx((4.0 / TWO_PI, 2.0 / TWO_PI, 1.0 / TWO_PI))


def test_tabulated_psd_file_errors(tmp_path):
    csv_path = tmp_path / "bad.csv"
    csv_path.write_text("frequency_hz,value\n0.0,4.0\n0.5,abc\n", encoding="utf-8")
    text = HEAD + EXPLICIT + """\
gusts:
  - kind: continuous
    spectrum: tabulated
    psd_file: bad.csv
"""
    err = deck_error(tmp_path, text)
    assert f"{csv_path}:3" in str(err)
    assert "key 'gusts[0].psd_file'" in str(err)
    assert "expected two numbers" in str(err) and "abc" not in str(err)  # no echo

    csv_path.write_text("f,v\n0.0,4.0\n0.5,1\n", encoding="utf-8")
    assert "expected the header line 'frequency_hz,value'" in str(deck_error(tmp_path, text))

    csv_path.write_text("frequency_hz,value\n1.0,4.0\n0.5,1\n", encoding="utf-8")
    err = deck_error(tmp_path, text)
    assert f"{csv_path}:3" in str(err) and "strictly increasing" in str(err)

    csv_path.unlink()
    err = deck_error(tmp_path, text)
    assert "deck.yaml:10" in str(err)
    assert "key 'gusts[0].psd_file'" in str(err)
    assert "cannot read the PSD file" in str(err)


def test_tabulated_psd_inline_errors(tmp_path):
    err = deck_error(tmp_path, HEAD + EXPLICIT + """\
gusts:
  - kind: continuous
    spectrum: tabulated
    psd:
      frequency_hz: [0.0, 1.0, 10.0]
      value: [2.0, 1.0]
""")
    assert "deck.yaml:12" in str(err)
    assert "key 'gusts[0].psd.value'" in str(err)
    assert "2 values for 3 frequencies" in str(err)

    err = deck_error(tmp_path, HEAD + EXPLICIT + """\
gusts:
  - kind: continuous
    spectrum: tabulated
""")
    assert "deck.yaml:8" in str(err)
    assert "key 'gusts[0]'" in str(err)
    assert "missing required key: one of psd, psd_file" in str(err)

    err = deck_error(tmp_path, HEAD + EXPLICIT + """\
gusts:
  - kind: continuous
    psd:
      frequency_hz: [0.0, 1.0]
      value: [2.0, 1.0]
""")
    assert "key 'gusts[0].psd'" in str(err)
    assert "only for spectrum: tabulated" in str(err)


# --------------------------------------------------------------------------- model path


def test_model_path_relative_to_deck(tmp_path):
    (tmp_path / "models").mkdir()
    model = tmp_path / "models" / "wing.h5"
    model.write_bytes(b"")
    sub = tmp_path / "decks"
    sub.mkdir()
    text = "format: gustloads-deck/1\nmodel: ../models/wing.h5\n" + EXPLICIT + ONE_GUST
    (sub / "d.yaml").write_text(text, encoding="utf-8")
    deck = load_deck(sub / "d.yaml")
    assert deck.cases[0].model == str(model.resolve())
    deck = parse_deck(text, base_dir=sub)
    assert deck.cases[0].model == str(model.resolve())


def test_model_missing_file(tmp_path):
    err = deck_error(tmp_path, """\
format: gustloads-deck/1

model: nowhere/wing.h5
""" + EXPLICIT + ONE_GUST)
    assert "deck.yaml:3" in str(err)
    assert "key 'model'" in str(err)
    assert "model file not found" in str(err)
    assert str(tmp_path / "nowhere" / "wing.h5") in str(err)
    assert (err.path, err.line) == ("model", 3)


def test_missing_model(tmp_path):
    err = deck_error(tmp_path, "format: gustloads-deck/1\n" + EXPLICIT + ONE_GUST)
    assert str(err).startswith(f"{tmp_path / 'deck.yaml'}:1: ")
    assert "missing required key 'model' at the top level" in str(err)


# --------------------------------------------------------------------------- schema errors


def test_unknown_key_with_suggestion(tmp_path):
    err = deck_error(tmp_path, HEAD + """\
flight:
  mach: 0.0
  tas_mp: 100.0
  density_kgm3: 1.225
""" + ONE_GUST)
    msg = str(err)
    assert msg.startswith(f"{tmp_path / 'deck.yaml'}:5, key 'flight.tas_mp': ")
    assert "unknown key 'tas_mp' (did you mean 'tas_mps'?)" in msg
    assert "allowed keys in 'flight': mach, tas_mps, tas_kt" in msg
    assert (err.file, err.path, err.line) == (str(tmp_path / "deck.yaml"), "flight.tas_mp", 5)


def test_unknown_gust_key(tmp_path):
    err = deck_error(tmp_path, HEAD + EXPLICIT + """\
gusts:
  - kind: discrete
    gradient_m: 10.0
    amplitude_mps: 1.0
  - kind: discrete
    gradient_m: 10.0
    amplitude_mp: 2.0
""")
    assert "deck.yaml:13, key 'gusts[1].amplitude_mp'" in str(err)
    assert "did you mean 'amplitude_mps'?" in str(err)
    assert "allowed keys for a discrete gust" in str(err)


def test_unknown_top_level_key(tmp_path):
    err = deck_error(tmp_path, HEAD + "gust: []\n" + EXPLICIT + ONE_GUST)
    assert "deck.yaml:3, key 'gust'" in str(err)
    assert "did you mean 'gusts'?" in str(err)


def test_wrong_type_with_line(tmp_path):
    err = deck_error(tmp_path, HEAD + EXPLICIT + """\
gusts:
  - kind: discrete
    gradient_m:
      - 10.0
      - abc
    amplitude_mps: 1.0
""")
    assert "deck.yaml:11, key 'gusts[0].gradient_m[1]': expected a number, got 'abc'" in str(err)


@pytest.mark.parametrize(("value", "message"), [
    ("true", "expected a number, got true (a boolean)"),
    ("-1", "must be > 0, got -1"),
    ("0", "must be > 0, got 0"),
    (".inf", "expected a finite number, got inf"),
    ("null", "expected a number, got null"),
    ("{a: 1}", "expected a number or a list of numbers, got a mapping"),
    ("[]", "empty list"),
])
def test_bad_speed_values(tmp_path, value, message):
    err = deck_error(tmp_path, HEAD + f"""\
flight:
  mach: 0.0
  tas_mps: {value}
  density_kgm3: 1.225
""" + ONE_GUST)
    assert "deck.yaml:5, key 'flight.tas_mps'" in str(err)
    assert message in str(err)


def test_zero_amplitude_refused(tmp_path):
    err = deck_error(tmp_path, HEAD + EXPLICIT + """\
gusts:
  - kind: discrete
    gradient_m: 10.0
    amplitude_mps: [1.0, 0.0]
""")
    assert "deck.yaml:10, key 'gusts[0].amplitude_mps[1]': must be non-zero" in str(err)


def test_wrong_format(tmp_path):
    err = deck_error(tmp_path, "format: gustloads-deck/2\n")
    assert "deck.yaml:1, key 'format'" in str(err)
    assert "unsupported deck format 'gustloads-deck/2'" in str(err)
    err = deck_error(tmp_path, "name: x\n")
    assert "missing required top-level key 'format'" in str(err)


def test_missing_gust_key_names_parent(tmp_path):
    err = deck_error(tmp_path, HEAD + EXPLICIT + """\
gusts:
  - kind: discrete
    amplitude_mps: 1.0
""")
    assert "deck.yaml:8, key 'gusts[0]'" in str(err)
    assert "missing required key: one of gradient_m, gradient_ft" in str(err)
    err = deck_error(tmp_path, HEAD + EXPLICIT + "gusts:\n  - gradient_m: 1\n")
    assert "deck.yaml:8, key 'gusts[0]': missing required key 'kind' in 'gusts[0]'" in str(err)


def test_bad_gust_kind(tmp_path):
    err = deck_error(tmp_path, HEAD + EXPLICIT + "gusts:\n  - kind: discrete-gust\n")
    assert "key 'gusts[0].kind'" in str(err)
    assert "unknown value 'discrete-gust' (did you mean 'discrete'?)" in str(err)


@pytest.mark.parametrize("flight", [
    "  mach: 0.3\n  tas_mps: 100\n",  # no density, no altitude
    "  tas_mps: 100\n  density_kgm3: 1.2\n",  # explicit without mach
    "  mach: 0.3\n  tas_mps: 100\n  tas_kt: 100\n  density_kgm3: 1.2\n",  # two speeds
    "  altitude_m: 0\n  eas_mps: 100\n  mach: 0.3\n",  # ISA with two speeds
    "  altitude_m: 0\n  altitude_ft: 0\n  eas_mps: 100\n",  # two altitudes
    "  altitude_m: 0\n  eas_mps: 100\n  density_kgm3: 1.2\n",  # mixed
    "  mach: 0.3\n  eas_mps: 100\n  density_kgm3: 1.2\n",  # EAS needs the ISA
])
def test_flight_combinations(tmp_path, flight):
    err = deck_error(tmp_path, HEAD + "flight:\n" + flight + ONE_GUST)
    assert "deck.yaml:3, key 'flight'" in str(err)
    assert "allowed combinations are (a) explicit" in str(err)


def test_altitude_out_of_range(tmp_path):
    err = deck_error(tmp_path, HEAD + """\
flight:
  altitude_ft: [10000, 70000]
  mach: 0.5
""" + ONE_GUST)
    assert "deck.yaml:4, key 'flight.altitude_ft[1]'" in str(err)
    assert "outside the standard atmosphere model range" in str(err)


def test_mach_tolerance_is_scalar(tmp_path):
    err = deck_error(tmp_path, HEAD + EXPLICIT + "  mach_tolerance: [0.1]\n" + ONE_GUST)
    assert "key 'flight.mach_tolerance'" in str(err)
    assert "expected a single number" in str(err)


def test_solver_errors(tmp_path):
    err = deck_error(tmp_path, HEAD + EXPLICIT + ONE_GUST + "solver:\n  interpolation: cubic\n")
    assert "deck.yaml:12, key 'solver.interpolation'" in str(err)
    assert "allowed: spline, linear" in str(err)
    err = deck_error(tmp_path, HEAD + EXPLICIT + ONE_GUST + "solver:\n  psd_grid:\n    n: 1.5\n")
    assert "deck.yaml:13, key 'solver.psd_grid.n': expected an integer, got 1.5" in str(err)
    err = deck_error(tmp_path, HEAD + EXPLICIT + ONE_GUST + "solver:\n  psd_grid: {kind: list}\n")
    assert "missing required key 'frequencies_hz' in 'solver.psd_grid'" in str(err)


def test_duplicate_yaml_key(tmp_path):
    err = deck_error(tmp_path, HEAD + EXPLICIT + "  mach: 0.1\n" + ONE_GUST)
    assert "deck.yaml:7, key 'flight.mach': duplicate key 'mach'" in str(err)


def test_unsafe_tag_refused(tmp_path):
    err = deck_error(tmp_path, HEAD + "name: !!python/object/apply:os.system ['true']\n"
                     + EXPLICIT + ONE_GUST)
    assert "deck.yaml:3" in str(err)
    assert "tag:yaml.org,2002:python/object/apply:os.system" in str(err)


# --------------------------------------------------------------------------- YAML & hostile input


def test_yaml_syntax_error_line(tmp_path):
    err = deck_error(tmp_path, HEAD + """\
flight:
  mach: 0.0
  tas_mps: [100.0, 120.0
  density_kgm3: 1.225
""")
    assert str(err).startswith(f"{tmp_path / 'deck.yaml'}:")
    assert "YAML syntax error" in str(err)
    assert err.line == 6


def test_yaml_syntax_error_indentation(tmp_path):
    err = deck_error(tmp_path, "format: gustloads-deck/1\nmodel: x\n  bad: 1\n")
    assert "deck.yaml:3: YAML syntax error: mapping values are not allowed here" in str(err)


def test_alias_bomb_refused_within_the_node_limit(tmp_path, monkeypatch):
    levels = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, 10):
        refs = ", ".join([f"*a{i - 1}"] * 9)
        levels.append(f"a{i}: &a{i} [{refs}]")
    text = "format: gustloads-deck/1\n" + "\n".join(levels) + "\n"
    # bounded in work, not timed: the walk over the composed graph stops at the node limit
    # instead of expanding all 9**10 alias nodes
    walks = {"n": 0}
    real_walk = yamlio._Walker.walk

    def counting_walk(self, node, path, depth):
        walks["n"] += 1
        return real_walk(self, node, path, depth)

    monkeypatch.setattr(yamlio._Walker, "walk", counting_walk)
    err = deck_error(tmp_path, text)
    assert 0 < walks["n"] <= yamlio.MAX_NODES + 1
    assert "more than 100000 YAML nodes (counting alias expansions)" in str(err)


def test_many_aliases_refused(tmp_path):
    text = "a: &x 1\nb: [" + ", ".join(["*x"] * 1001) + "]\n"
    err = deck_error(tmp_path, text)
    assert "deck.yaml:2: more than 1000 YAML aliases" in str(err)


def test_recursive_alias_refused(tmp_path):
    err = deck_error(tmp_path, "format: gustloads-deck/1\nname: &a [*a]\n")
    assert "refused" in str(err)


def test_deep_nesting_refused(tmp_path, monkeypatch):
    # bounded in work: the event scan stops at the 65th level, the composer never runs
    composed = []
    monkeypatch.setattr(yamlio.yaml, "compose", lambda *a, **k: composed.append(a))
    err = deck_error(tmp_path, "format: " + "[" * 100_000 + "]" * 100_000 + "\n")
    assert composed == []
    assert "deck.yaml:1: nesting deeper than 64 levels" in str(err)
    monkeypatch.undo()
    # 64 levels are still fine as YAML (the schema then refuses the value)
    err = deck_error(tmp_path, "name: " + "[" * 63 + "]" * 63 + "\n")
    assert "deeper than" not in str(err)


def test_too_many_nodes_refused(tmp_path):
    err = deck_error(tmp_path, "a: [" + ", ".join(["1"] * 100_001) + "]\n")
    assert "more than 100000 YAML nodes" in str(err)


def test_file_too_large(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_bytes(b"#" * (5 * 1024 * 1024 + 1))
    with pytest.raises(DeckError, match="larger than the limit"):
        load_deck(path)
    with pytest.raises(DeckError, match="more than the limit"):
        parse_deck("#" * (5 * 1024 * 1024 + 1))


def test_unreadable_and_not_utf8(tmp_path):
    with pytest.raises(DeckError, match="cannot read the deck"):
        load_deck(tmp_path / "missing.yaml")
    path = tmp_path / "latin1.yaml"
    path.write_bytes(b"format: gustloads-deck/1\nname: caf\xe9\n")
    with pytest.raises(DeckError, match=r"latin1.yaml:2: not valid UTF-8"):
        load_deck(path)


def test_empty_and_non_mapping(tmp_path):
    assert "the deck is empty" in str(deck_error(tmp_path, "# nothing\n"))
    assert "a deck is a mapping of keys, got a list" in str(deck_error(tmp_path, "- 1\n"))


# --------------------------------------------------------------------------- case set checks


def test_duplicate_case_in_gusts(tmp_path):
    err = deck_error(tmp_path, HEAD + EXPLICIT + """\
gusts:
  - kind: discrete
    gradient_m: [10.0, 20.0]
    amplitude_mps: 1.0
  - kind: discrete
    gradient_m: 20.0
    amplitude_mps: 1.0
""")
    msg = str(err)
    assert "deck.yaml:11, key 'gusts[1]'" in msg
    assert "duplicate case 'M0.000-V100.0-rho1.2250/dH20.0-U+1.00'" in msg
    assert "from 'gusts[0]'" in msg


def test_duplicate_case_within_list(tmp_path):
    err = deck_error(tmp_path, HEAD + """\
flight:
  mach: 0.0
  tas_mps: [100.0, 150.0, 100.01]
  density_kgm3: 1.225
""" + ONE_GUST)
    assert "deck.yaml:5, key 'flight.tas_mps[2]'" in str(err)
    assert "duplicate case 'M0.000-V100.0-rho1.2250/dH10.0-U+1.00'" in str(err)
    assert "from 'flight.tas_mps[0]'" in str(err)


def test_zero_cases_refused(tmp_path):
    err = deck_error(tmp_path, HEAD + EXPLICIT + "gusts: []\n")
    assert "deck.yaml:7, key 'gusts'" in str(err)
    assert "expands to zero cases" in str(err)


def test_max_cases(tmp_path):
    text = HEAD + """\
flight:
  mach: 0.0
  tas_mps: [100.0, 110.0, 120.0]
  density_kgm3: [1.0, 1.1]
gusts:
  - kind: discrete
    gradient_m: [10.0, 20.0]
    amplitude_mps: 1.0
"""
    assert len(load(tmp_path, text).cases) == 12
    err = deck_error(tmp_path, text, max_cases=11)
    assert ("expands to 12 cases (1 models x 6 flight points x 1 control laws x 2 gusts), "
            "more than max_cases = 11") in str(err)
    err = deck_error(tmp_path, text + "limits:\n  max_cases: 5\n")
    assert "deck.yaml:12, key 'limits.max_cases'" in str(err)
    assert "more than max_cases = 5" in str(err)
    # the caller's limit overrides the deck's
    assert len(load(tmp_path, text + "limits:\n  max_cases: 5\n", max_cases=12).cases) == 12


def test_huge_product_refused_without_expanding(tmp_path, monkeypatch):
    values = "[" + ", ".join(str(10.0 + i) for i in range(2000)) + "]"
    text = HEAD + EXPLICIT + f"""\
gusts:
  - kind: discrete
    gradient_m: {values}
    amplitude_mps: {values}
"""
    # bounded in work: the count comes from the sweep sizes, no gust of the product is built
    built = {"n": 0}
    real_gust = deck_gusts.DiscreteGust

    def counting_gust(*args, **kwargs):
        built["n"] += 1
        return real_gust(*args, **kwargs)

    monkeypatch.setattr(deck_gusts, "DiscreteGust", counting_gust)
    err = deck_error(tmp_path, text)
    assert built["n"] == 0
    assert "expands to 4000000 cases" in str(err)


def test_inputs_not_mutated_and_deck_frozen(tmp_path):
    deck = load(tmp_path, MINIMAL)
    with pytest.raises(AttributeError):
        deck.name = "x"
    assert isinstance(deck.cases, tuple)


def test_tabulated_psd_scaled_to_sigma_end_to_end(tmp_path):
    from gustloads.runner import run_cases

    deck = load(tmp_path, HEAD + EXPLICIT + """\
gusts:
  - kind: continuous
    spectrum: tabulated
    sigma_mps: [0.5, 2.0]
    psd:
      frequency_hz: [0.0, 1.0, 40.0]
      value: [2.0, 1.0, 0.0]
""")
    res = [r for rs in run_cases(deck.cases) for r in rs]
    # the gust velocity output's rms is the stated sigma (grid to the table's 40 Hz top)
    assert [r.rms[-1] for r in res] == pytest.approx([0.5, 2.0], rel=1e-3)
    assert res[1].rms[0] == pytest.approx(4.0 * res[0].rms[0], rel=1e-12)


def test_tabulated_psd_of_zero_is_refused(tmp_path):
    with pytest.raises(DeckError, match="integrates to zero"):
        load(tmp_path, HEAD + EXPLICIT + """\
gusts:
  - kind: continuous
    spectrum: tabulated
    psd:
      frequency_hz: [0.0, 1.0]
      value: [0.0, 0.0]
""")
