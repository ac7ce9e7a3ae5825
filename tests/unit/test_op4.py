"""OP4 reader and writer: exact round trips, hand-written Nastran layouts, clear errors."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from gustloads.errors import ModelError
from gustloads.op4 import Op4Error, read_op4, read_op4_list, write_op4


def _bits_equal(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal values and dtypes, signed zeros included."""
    return (a.dtype == b.dtype and a.shape == b.shape
            and np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes())


def _matrices(rng):
    real = rng.standard_normal((5, 5))
    cplx = rng.standard_normal((3, 7)) + 1j * rng.standard_normal((3, 7))  # non-square
    sparse = np.zeros((6, 4))
    sparse[2:4, 1] = rng.standard_normal(2)  # leading and trailing zeros in a column
    sparse[5, 3] = -0.0  # a signed zero must survive
    sparse[0, 3] = 1.0
    col = rng.standard_normal(4) * 1e3  # 1-D: one column
    return {"REAL": real, "CPLX": cplx, "SPARSE": sparse, "COL": col}


@pytest.mark.parametrize("binary", [False, True], ids=["text", "binary"])
@pytest.mark.parametrize("precision", ["double", "single"])
def test_round_trip_exact(tmp_path, binary, precision):
    rng = np.random.default_rng(20240611)
    mats = _matrices(rng)
    path = tmp_path / "m.op4"
    write_op4(path, mats, binary=binary, precision=precision)
    back = read_op4(path)
    assert list(back) == list(mats)
    for name, a in mats.items():
        a = np.asarray(a)
        a = a[:, None] if a.ndim == 1 else a
        if precision == "single":
            want = a.astype(np.complex64 if np.iscomplexobj(a) else np.float32)
        else:
            want = a.astype(np.complex128 if np.iscomplexobj(a) else np.float64)
        assert _bits_equal(back[name], want), name


def test_round_trip_extreme_exponents_text(tmp_path):
    # 3-digit exponents are written the Fortran way (no E) and read back exactly
    a = np.array([[1e-300, -1e300], [5e-324, -0.0], [1.7976931348623157e308, 2.5e-308]])
    c = a + 1j * a[::-1]
    write_op4(tmp_path / "x.op4", {"A": a, "C": c})
    text = (tmp_path / "x.op4").read_text()
    assert "1.0000000000000000-300" in text and "E+300" not in text
    back = read_op4(tmp_path / "x.op4")
    assert _bits_equal(back["A"], a) and _bits_equal(back["C"], c)
    s = np.array([[1.0e-38, -3.0e38], [1.0e-45, 0.1]], dtype=np.float32)
    write_op4(tmp_path / "s.op4", {"S": s}, precision="single")
    assert _bits_equal(read_op4(tmp_path / "s.op4")["S"], s)


@pytest.mark.parametrize("endian", ["little", "big"])
@pytest.mark.parametrize("marker", [4, 8])
def test_binary_endian_and_record_markers(tmp_path, endian, marker):
    rng = np.random.default_rng(7)
    a = rng.standard_normal((4, 3)) + 1j * rng.standard_normal((4, 3))
    b = rng.standard_normal((2, 2)).astype(np.float32)
    path = tmp_path / "b.op4"
    write_op4(path, [("A", a), ("B", b)], binary=True, endian=endian, record_marker=marker)
    head = path.read_bytes()[:marker]
    assert int.from_bytes(head, endian) == 24  # the header record length
    back = read_op4(path)
    assert _bits_equal(back["A"], a) and np.array_equal(back["B"], b.astype(np.float64))


def test_text_layout_is_nastran_dense(tmp_path):
    write_op4(tmp_path / "t.op4", {"KHH": np.array([[2.0, 0.0], [0.0, 3.0]])})
    lines = (tmp_path / "t.op4").read_text().splitlines()
    assert lines == [
        "       2       2       6       2KHH     1P,3E23.16",
        "       1       1       1",
        " 2.0000000000000000E+00",
        "       2       2       1",
        " 3.0000000000000000E+00",
        "       3       1       1",
        " 1.0000000000000000E+00",
    ]
    write_op4(tmp_path / "s.op4", {"Q": np.array([[1 + 2j, 3 - 4j, 5.0]])}, precision="single")
    lines = (tmp_path / "s.op4").read_text().splitlines()
    assert lines[0] == "       3       1       2       3Q       1P,5E16.9"
    assert lines[1:3] == ["       1       1       2", " 1.000000000E+00 2.000000000E+00"]


# A hand-written file in the exact OUTPUT4 formatted layout: header 4I8,A8,format;
# per column ICOL IROW NW (3I8) then the numbers (NW = numbers in a dense text column);
# a null column is left out; the last record NCOL+1 1 1 carries one dummy value.
NASTRAN_TEXT = """\
       3       2       2       2RMAT    1P,3E23.16
       1       1       2
 1.0000000000000000E+00 2.0000000000000000+100
       3       2       1
-3.5000000000000000E+00
       4       1       1
 1.0000000000000000E+00
       2       2       1       4CMAT    1P,3E23.16
       1       1       4
 1.0000000000000000E+00-2.0000000000000000E+00 3.0000000000000000E+00
 4.0000000000000000E-01
       2       2       2
-5.0000000000000000E-01 6.0000000000000000D+00
       3       1       1
 1.0000000000000000E+00
       2       3       2       1SMAT    1P,5E16.9
       1       1       3
 1.500000000E+00-2.500000000E-01 1.000000000E-30
       2       2       1
 7.000000000E+00
       3       1       1
 1.000000000E+00
       1       4       2       2SPARSE  1P,3E23.16
       1       0       8
  196609
 1.0000000000000000E+00
  327683
 3.0000000000000000E+00 4.0000000000000000E+00
       2       1       1
 1.0000000000000000E+00
       1      -4       2       2BIG     1P,3E23.16
       1       0      10
       3       1
 1.0000000000000000E+00
       5       3
 3.0000000000000000E+00 4.0000000000000000E+00
       2       1       1
 1.0000000000000000E+00
"""


def test_hand_written_nastran_text(tmp_path):
    path = tmp_path / "nastran.op4"
    path.write_text(NASTRAN_TEXT)
    mats = read_op4_list(path)
    assert [m.name for m in mats] == ["RMAT", "CMAT", "SMAT", "SPARSE", "BIG"]
    assert [m.ntype for m in mats] == [2, 4, 1, 2, 2]
    r, c, s, sp, big = (m.data for m in mats)
    assert r.dtype == np.float64 and r.shape == (2, 3)
    assert np.array_equal(r, [[1.0, 0.0, 0.0], [2e100, 0.0, -3.5]])  # column-major order
    assert c.dtype == np.complex128 and c.shape == (2, 2)
    assert np.array_equal(c, [[1 - 2j, 0], [3 + 0.4j, -0.5 + 6j]])  # re, im interleaved
    assert s.dtype == np.float32 and s.shape == (3, 2)
    assert np.array_equal(s, np.array([[1.5, 0], [-0.25, 7.0], [1e-30, 0]], np.float32))
    # sparse strings: IS = IROW + 65536 (L + 1), L in 4-byte words; BIGMAT: L+1, IROW
    assert np.array_equal(sp[:, 0], [1.0, 0.0, 3.0, 4.0])
    assert np.array_equal(big[:, 0], [1.0, 0.0, 3.0, 4.0])


def _rec(payload: bytes, endian="<", marker=4) -> bytes:
    n = struct.pack(endian + ("i" if marker == 4 else "q"), len(payload))
    return n + payload + n


@pytest.mark.parametrize("endian", ["<", ">"])
def test_hand_built_binary(tmp_path, endian):
    # Fortran unformatted records: header (4 ints + 8-char name), columns
    # ICOL IROW NW + values (NW in 4-byte words: 2 per double), last record NCOL+1 1 1.
    e = endian
    data = _rec(struct.pack(e + "4i8s", 2, 3, 2, 2, b"DMAT    "), e)
    data += _rec(struct.pack(e + "3i", 1, 2, 4) + struct.pack(e + "2d", 5.0, -6.0), e)
    data += _rec(struct.pack(e + "3i", 3, 1, 1) + struct.pack(e + "d", 1.0), e)
    # complex single, sparse column: ICOL 0 NW, string IS = 2 + 65536 * (2 + 1)
    data += _rec(struct.pack(e + "4i8s", 1, 2, 2, 3, b"CS      "), e)
    data += _rec(struct.pack(e + "4i", 1, 0, 3, 2 + 65536 * 3) + struct.pack(e + "2f", 1.5,
                                                                              -2.0), e)
    data += _rec(struct.pack(e + "3i", 2, 1, 1) + struct.pack(e + "f", 1.0), e)
    path = tmp_path / "h.op4"
    path.write_bytes(data)
    m = read_op4(path)
    assert np.array_equal(m["DMAT"], [[0.0, 0.0], [5.0, 0.0], [-6.0, 0.0]])
    assert m["CS"].dtype == np.complex64 and np.array_equal(m["CS"], [[0], [1.5 - 2j]])


def test_repeated_names(tmp_path):
    blocks = [np.full((2, 2), float(i)) for i in range(3)]
    write_op4(tmp_path / "r.op4", [("QHH", b) for b in blocks])
    got = read_op4_list(tmp_path / "r.op4")
    assert [m.name for m in got] == ["QHH"] * 3
    assert all(np.array_equal(m.data, b) for m, b in zip(got, blocks))
    with pytest.raises(Op4Error, match="occurs more than once"):
        read_op4(tmp_path / "r.op4")


# --------------------------------------------------------------------------- errors


def test_truncated_text(tmp_path):
    path = tmp_path / "cut.op4"
    path.write_text("\n".join(NASTRAN_TEXT.splitlines()[:5]) + "\n")
    with pytest.raises(ModelError) as e:
        read_op4(path)
    msg = str(e.value)
    assert str(path) in msg and "truncated" in msg and "RMAT" in msg and "4 1 1" in msg


def test_truncated_number_count(tmp_path):
    lines = NASTRAN_TEXT.splitlines()
    del lines[10]  # the second line of CMAT's first column
    path = tmp_path / "short.op4"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ModelError, match=r"short\.op4:9: .*CMAT.*NW = 4 but 3 numbers"):
        read_op4(path)


def test_truncated_binary(tmp_path):
    path = tmp_path / "cut.op4"
    write_op4(path, {"A": np.eye(3)}, binary=True)
    data = path.read_bytes()
    path.write_bytes(data[:-10])
    with pytest.raises(ModelError, match=r"cut\.op4: truncated: the record at byte \d+ claims"):
        read_op4(path)
    path.write_bytes(data[:-28])  # whole records missing: no terminating record
    with pytest.raises(ModelError, match=r"cut\.op4: matrix 'A'.*terminating record"):
        read_op4(path)


def test_wrong_ntype(tmp_path):
    path = tmp_path / "t.op4"
    path.write_text(NASTRAN_TEXT.replace("       2RMAT", "       7RMAT"))
    with pytest.raises(ModelError, match=r"t\.op4:1: matrix 'RMAT': NTYPE 7 is not one of 1 "
                                         r"\(real single\), 2 \(real double\)"):
        read_op4(path)
    b = tmp_path / "b.op4"
    b.write_bytes(_rec(struct.pack("<4i8s", 1, 1, 2, 5, b"BAD     "))
                  + _rec(struct.pack("<3i", 2, 1, 1) + struct.pack("<d", 1.0)))
    with pytest.raises(ModelError, match=r"b\.op4 \(byte 0\): matrix 'BAD': NTYPE 5"):
        read_op4(b)


def test_not_op4(tmp_path):
    p = tmp_path / "x.op4"
    p.write_text("hello world\n")
    with pytest.raises(ModelError, match=r"x\.op4:1: expected a matrix header"):
        read_op4(p)
    p.write_bytes(b"\x00\x01\x02" * 20)
    with pytest.raises(ModelError, match="not an OP4 file"):
        read_op4(p)
    p.write_bytes(b"")
    with pytest.raises(ModelError, match="empty file"):
        read_op4(p)
    with pytest.raises(ModelError, match="no such OP4 file"):
        read_op4(tmp_path / "missing.op4")


def test_write_refusals(tmp_path):
    p = tmp_path / "w.op4"
    with pytest.raises(Op4Error, match="1 to 8 printable ASCII"):
        write_op4(p, {"TOOLONGNAME": np.eye(2)})
    with pytest.raises(Op4Error, match="non-finite"):
        write_op4(p, {"A": np.array([[np.nan]])})
    with pytest.raises(Op4Error, match="2-D array"):
        write_op4(p, {"A": np.zeros((2, 2, 2))})
    with pytest.raises(Op4Error, match="precision"):
        write_op4(p, {"A": np.eye(2)}, precision="half")
    assert not p.exists()


def test_dense_text_nw_in_words_nastran95(tmp_path):
    # NASTRAN-95 counted 4-byte words in dense text columns (2 per real double)
    path = tmp_path / "n95.op4"
    path.write_text("       1       3       2       2N95     1P,3E23.16\n"
                    "       1       2       4\n"
                    " 1.0000000000000000E+00 2.0000000000000000E+00\n"
                    "       2       1       1\n"
                    " 1.0000000000000000E+00\n")
    assert np.array_equal(read_op4(path)["N95"][:, 0], [0.0, 1.0, 2.0])


@pytest.mark.parametrize("binary", [False, True], ids=["text", "binary"])
def test_header_claiming_a_huge_matrix_is_refused_before_allocating(tmp_path, binary):
    """A 2e6 x 2e6 header (32 TB dense) gave a MemoryError traceback (issue 20)."""
    import tracemalloc

    p = tmp_path / "huge.op4"
    if binary:
        p.write_bytes(_rec(struct.pack("<4i", 2_000_000, 2_000_000, 1, 2) + b"KAA     ")
                      + _rec(struct.pack("<3i", 2_000_001, 1, 1) + struct.pack("<d", 1.0)))
        where = r"huge\.op4: matrix 'KAA' \(header at byte 0\)"
    else:
        p.write_text(f"{2_000_000:8d}{2_000_000:8d}{1:8d}{2:8d}KAA     1P,3E23.16\n"
                     f"{2_000_001:8d}{1:8d}{1:8d}\n 1.0000000000000000E+00\n")
        where = r"huge\.op4:1: matrix 'KAA' \(header line 1\)"
    tracemalloc.start()
    with pytest.raises(Op4Error, match=where + r": declares 2000000 x 2000000 \(2.98e\+04 GiB "
                                               r"dense\), over the 1 GiB limit"):
        read_op4(p)
    assert tracemalloc.get_traced_memory()[1] < 16 << 20
    tracemalloc.stop()


def test_errors_never_echo_the_file_contents(tmp_path):
    """A file read as OP4 may be anything (a secret): errors name the line, not its text."""
    p = tmp_path / "x.op4"
    p.write_text("SECRET_TOKEN=hunter2 and more\n")
    with pytest.raises(Op4Error) as info:
        read_op4(p)
    assert "SECRET" not in str(info.value) and "hunter2" not in str(info.value)
    p.write_text(f"{1:8d}{1:8d}{1:8d}{2:8d}A       1P,3E23.16\nAPI_KEY=s3cr3t\n")
    with pytest.raises(Op4Error) as info:
        read_op4(p)
    assert "s3cr3t" not in str(info.value) and ":2" in str(info.value)
