"""The build-fe bulk-data reader: every card form, INCLUDE, and refusals with FILE:LINE."""

import pytest

from gustloads.fe.bdf import BdfError, parse_real, read_bdf


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def _grid(bulk, gid):
    c = bulk.by_id("GRID")[gid]
    return [c.real(i) for i in (2, 3, 4)]


def test_small_field_grid_and_short_exponents(tmp_path):
    p = _write(tmp_path, "a.bdf",
               "$ comment\n"
               "GRID    64090001         8.01838 5.97-18 .197264\n"
               "GRID           2       0     1.0 -2.5+1    3.E-1\n")
    b = read_bdf(p)
    assert _grid(b, 64090001) == [8.01838, 5.97e-18, 0.197264]
    assert _grid(b, 2) == [1.0, -25.0, 0.3]


@pytest.mark.parametrize("text,value", [("1.5", 1.5), ("1.5-3", 1.5e-3), ("-.5+2", -50.0),
                                        ("2.0D+1", 20.0), ("7", 7.0), ("1.E4", 1e4)])
def test_parse_real(text, value):
    assert parse_real(text) == value


def test_free_field_and_free_continuation(tmp_path):
    p = _write(tmp_path, "f.bdf",
               "GRID,7,,1.0,2.0,3.0\n"
               "CAERO1,101,1001,0,4,2,,,1,+C1\n"
               "+C1,0.0,0.0,0.0,1.0,0.0,5.0,0.0,1.0\n")
    b = read_bdf(p)
    assert _grid(b, 7) == [1.0, 2.0, 3.0]
    c = b.by_id("CAERO1")[101]
    assert c.int(3) == 4 and c.real(12) == 0.0 and c.real(13) == 5.0 and c.real(15) == 1.0


def test_large_field_with_continuation(tmp_path):
    p = _write(tmp_path, "l.bdf",
               "GRID*   12                              1.25            2.5\n"
               "*       3.75\n")
    assert _grid(read_bdf(p), 12) == [1.25, 2.5, 3.75]


def test_small_field_continuations_plus_and_blank(tmp_path):
    p = _write(tmp_path, "s.bdf",
               "".join(f"{v:>8}" if i else f"{v:<8}" for i, v in enumerate(
                   ["SET1", 332, 33290001, "THRU", 33290004, 33290101, "THRU", 33290103,
                    "", "+"])) + "\n"
               "+              5    THRU       7\n"
               "CORD2R       641       0     0.0     0.0     0.0     0.0     0.0     1.0\n"
               "             1.0     0.0     0.0\n")
    b = read_bdf(p)
    assert b.by_id("SET1")[332].id_list(1) == [33290001, 33290002, 33290003, 33290004,
                                               33290101, 33290102, 33290103, 5, 6, 7]
    assert b.by_id("CORD2R")[641].real(8) == 1.0


def test_include_relative_to_the_including_file(tmp_path):
    (tmp_path / "sub").mkdir()
    _write(tmp_path / "sub", "grids.csv", "GRID           5            1.0     2.0     3.0\n")
    p = _write(tmp_path, "main.bdf", "BEGIN BULK\ninclude 'sub/grids.csv'\n"
                                     "GRID,6,,0.,0.,0.\nENDDATA\nGRID,7,,0.,0.,0.\n")
    b = read_bdf(p)
    assert sorted(b.by_id("GRID")) == [5, 6]
    assert len(b.files) == 2


def test_structural_cards_are_skipped_and_counted(tmp_path):
    p = _write(tmp_path, "e.bdf", "CBAR,1,1,1,2,0.,0.,1.\nMAT1,1,7.e10,,0.3\n")
    assert read_bdf(p).skipped == {"CBAR": 1, "MAT1": 1}


def test_unsupported_card_is_refused_with_file_and_line(tmp_path):
    p = _write(tmp_path, "u.bdf", "GRID,1,,0.,0.,0.\n$ note\nRBE3    1\n")
    with pytest.raises(BdfError, match=r"u\.bdf:3: unsupported card 'RBE3'"):
        read_bdf(p)


def test_unsupported_card_in_an_include_names_that_file(tmp_path):
    _write(tmp_path, "inc.bdf", "\n\nMPC,1,2,3,1.0\n")
    p = _write(tmp_path, "top.bdf", "INCLUDE 'inc.bdf'\n")
    with pytest.raises(BdfError, match=r"inc\.bdf:3: unsupported card 'MPC'"):
        read_bdf(p)


def test_missing_include_and_bad_fields(tmp_path):
    p = _write(tmp_path, "m.bdf", "INCLUDE 'nope.bdf'\n")
    with pytest.raises(BdfError, match=r"m\.bdf:1: INCLUDE 'nope\.bdf': no such file"):
        read_bdf(p)
    q = _write(tmp_path, "b.bdf", "GRID,1,,x.y,0.,0.\n")
    with pytest.raises(BdfError, match=r"b\.bdf:1: GRID: field 4 .*expected a real"):
        read_bdf(q).by_id("GRID")[1].real(2)
    r = _write(tmp_path, "c.bdf", "+cont  1\n")
    with pytest.raises(BdfError, match=r"c\.bdf:1: continuation line without a card"):
        read_bdf(r)


def test_repeated_id_names_both_places(tmp_path):
    p = _write(tmp_path, "d.bdf", "GRID,1,,0.,0.,0.\nGRID,1,,1.,0.,0.\n")
    with pytest.raises(BdfError, match=r"d\.bdf:2: GRID: id 1 is defined twice .*d\.bdf:1"):
        read_bdf(p).by_id("GRID")
