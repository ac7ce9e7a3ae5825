"""1-g tables per mass case and flight condition: matching, units, and errors that name the
table, the row and the case."""

import pytest

from gustloads.atmosphere import FT, KT
from gustloads.errors import DeckError
from gustloads.jobs import FlightCondition
from gustloads.one_g import parse_csv, table_from_rows

CSV = """\
# 1-g wing-root loads
model,altitude_ft,eas_kt,root_shear,root_bending
heavy,0,150,18000,68000
heavy,20000,,17000,64000
light,,,12000,45000
"""


def flight(alt_m, eas):
    # at sea-level density EAS = TAS
    return FlightCondition(mach=0.3, tas_mps=eas, density_kgm3=1.225, altitude_m=alt_m)


def test_csv_rows_match_by_mass_case_and_flight(tmp_path):
    p = tmp_path / "one_g.csv"
    p.write_text(CSV)
    t = parse_csv(p.read_bytes(), p)
    assert t.keys == ("model", "altitude_ft", "eas_kt")
    assert t.outputs == ("root_shear", "root_bending")
    assert t.loads_for("heavy", flight(0.0, 150 * KT)) == (("root_shear", 18000.0),
                                                          ("root_bending", 68000.0))
    # an empty key cell matches any value; altitude in ft against the case's metres
    assert t.loads_for("heavy", flight(20000 * FT, 99.0))[1] == ("root_bending", 64000.0)
    assert t.loads_for("light", flight(1234.0, 80.0))[0] == ("root_shear", 12000.0)
    with pytest.raises(DeckError, match=r"one_g.csv: no 1-g row for case 'X' \(model heavy, "
                                        r"altitude 100 m"):
        t.loads_for("heavy", flight(100.0, 150 * KT), "X")


def test_ambiguous_and_bad_tables(tmp_path):
    t = table_from_rows(["mach", "lift"], [[0.3, 1.0], ["", 2.0]], "deck.yaml: one_g.table")
    with pytest.raises(DeckError, match=r"rows 1, 2 all match"):
        t.loads_for("m", flight(0.0, 100.0), "C")
    with pytest.raises(DeckError, match="no output column"):
        table_from_rows(["mach"], [[0.3]], "s")
    with pytest.raises(DeckError, match="column 'mach' appears twice"):
        table_from_rows(["mach", "mach", "x"], [], "s")
    with pytest.raises(DeckError, match=r"row 4, column 'lift': expected a number, got 'abc'"):
        table_from_rows(["mach", "lift"], [[0.3, "abc"]], "s", lines=[4])
    with pytest.raises(DeckError, match=r"row 1: 1 values for 2 columns"):
        table_from_rows(["mach", "lift"], [[0.3]], "s")
    with pytest.raises(DeckError, match="altitude_m or altitude_ft, not both"):
        table_from_rows(["altitude_m", "altitude_ft", "x"], [], "s")
    with pytest.raises(DeckError, match="not UTF-8 text at byte 5"):
        parse_csv(b"mach,\xff", "t.csv")
    # a file's cells are never quoted (it may be a file of another kind), its place is
    with pytest.raises(DeckError, match=r"^t.csv: row 2, column 'lift': expected a number$"):
        parse_csv(b"mach,lift\n0.3,token=s3cr3t\n", "t.csv")


DECK = """\
format: gustloads-deck/1
models:
  heavy: builtin:typical-section
  light:
    model: builtin:typical-section
    one_g: {lift: 300.0}
model: [heavy, light]
add_1g: true
one_g:
  moment_ea: 7.0
  table:
    columns: [model, tas_mps, lift]
    rows:
      - [heavy, 80, 800.0]
      - [heavy, 100, 1000.0]
flight: {mach: 0.0, tas_mps: [80.0, 100.0], density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: 10.0, amplitude_mps: 1.0}
"""


def test_deck_table_per_mass_case_and_flight_condition(tmp_path):
    from gustloads.deck import parse_deck

    d = parse_deck(DECK, file="d.yaml")
    got = {c.id: dict(c.one_g) for c in d.cases}
    assert got["heavy/M0.000-V80.0-rho1.2250/dH10.0-U+1.00"] == {"moment_ea": 7.0, "lift": 800.0}
    assert got["heavy/M0.000-V100.0-rho1.2250/dH10.0-U+1.00"] == {"moment_ea": 7.0,
                                                                  "lift": 1000.0}
    # a mass case with its own one_g replaces the deck's constants and table
    assert got["light/M0.000-V80.0-rho1.2250/dH10.0-U+1.00"] == {"lift": 300.0}
    missing = DECK.replace("      - [heavy, 100, 1000.0]\n", "")
    with pytest.raises(DeckError, match=r"d.yaml:\d+, key 'one_g.table': 1-g table: no 1-g "
                                        r"row for case 'heavy/M0.000-V100.0-rho1.2250'"):
        parse_deck(missing, file="d.yaml")
    both = DECK.replace("moment_ea: 7.0", "lift: 7.0")
    with pytest.raises(DeckError, match="output lift is given both as a constant and in"):
        parse_deck(both, file="d.yaml")
    csv_deck = DECK.replace("""  table:
    columns: [model, tas_mps, lift]
    rows:
      - [heavy, 80, 800.0]
      - [heavy, 100, 1000.0]
""", "  table: one_g.csv\n")
    (tmp_path / "one_g.csv").write_text("model,tas_mps,lift\nheavy,80,800\nheavy,100,1000\n")
    (tmp_path / "d.yaml").write_text(csv_deck)
    from gustloads.deck import load_deck

    d2 = load_deck(tmp_path / "d.yaml")
    assert [c.one_g for c in d2.cases] == [c.one_g for c in d.cases]
    (tmp_path / "one_g.csv").write_text("model,tas_mps,lift\nheavy,80,x\n")
    with pytest.raises(DeckError, match=r"one_g.csv: row 2, column 'lift': expected a number"):
        load_deck(tmp_path / "d.yaml")
