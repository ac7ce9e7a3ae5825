"""Model file format_version 1: round trips, refusals and hashes."""

from __future__ import annotations

import hashlib

import h5py
import numpy as np
import pytest

from gustloads.errors import ModelError
from gustloads.model import AeroSet, Controls, Model, Outputs, Structure
from gustloads.model import hdf5 as mh
from gustloads.model.hdf5 import model_fingerprint, model_sha256, read_model, write_model

N, NC, NY, NJ, NK = 2, 1, 2, 3, 4


def _c(rng, *shape):
    return rng.standard_normal(shape) + 1j * rng.standard_normal(shape)


def _structure():
    return Structure(M_hh=np.array([[2.0, 0.1], [0.1, 1.0]]),
                     B_hh=np.array([[0.01, 0.0], [0.0, 0.02]]),
                     K_hh=np.array([[400.0, -5.0], [-5.0, 900.0]]),
                     mode_names=("heave", "pitch\u00e9"))


def _outputs():
    rng = np.random.default_rng(7)
    return Outputs(names=("WRBM", "nz_cg"), units=("N m", "m/s^2"),
                   D0=rng.standard_normal((NY, N)), D1=rng.standard_normal((NY, N)),
                   D2=rng.standard_normal((NY, N)), D2c=rng.standard_normal((NY, NC)))


def box_model() -> Model:
    """n=2, nc=1, ny=2, nj=3, two aero sets with per-box gust forcing."""
    rng = np.random.default_rng(1)
    aero = tuple(
        AeroSet(label=label, mach=mach, k=np.array([0.0, 0.1, 0.5, 2.0]),
                Q_hh=_c(rng, NK, N, N), Q_hj=_c(rng, NK, N, NJ),
                x_j=np.array([1.0, 2.5, 4.0]), n_z=np.array([1.0, 0.9, 0.0]),
                zone=np.array([0, 0, 1]), Q_hc=_c(rng, NK, N, NC),
                Q_yh=_c(rng, NK, NY, N), Q_yc=_c(rng, NK, NY, NC), Q_yj=_c(rng, NK, NY, NJ))
        for label, mach in (("M0.50", 0.5), ("M0.80", 0.8)))
    return Model(name="box-demo", reference_length=1.5, structure=_structure(), aero=aero,
                 outputs=_outputs(),
                 controls=Controls(names=("elevator",), M_hc=np.array([[0.01], [0.2]])),
                 gust_reference_x=-3.0, description="hand-built test model")


def column_model() -> Model:
    """Same sizes, one aero set with a ready gust column Q_hG / Q_yG, no controls."""
    rng = np.random.default_rng(2)
    aero = (AeroSet(label="M0.30", mach=0.3, k=np.array([0.0, 0.2, 1.0]),
                    Q_hh=_c(rng, 3, N, N), Q_hG=_c(rng, 3, N), x0_G=2.0,
                    Q_yh=_c(rng, 3, NY, N), Q_yG=_c(rng, 3, NY)),)
    o = _outputs()
    outputs = Outputs(names=o.names, units=o.units, D0=o.D0, D1=o.D1, D2=o.D2)
    return Model(name="column-demo", reference_length=2.0, structure=_structure(),
                 aero=aero, outputs=outputs)


def _assert_models_equal(a: Model, b: Model) -> None:
    for attr in ("name", "reference_length", "gust_reference_x", "description"):
        assert getattr(a, attr) == getattr(b, attr)
    for name in ("M_hh", "B_hh", "K_hh"):
        np.testing.assert_array_equal(getattr(a.structure, name), getattr(b.structure, name))
    assert a.structure.mode_names == b.structure.mode_names
    assert [s.label for s in a.aero] == [s.label for s in b.aero]
    for sa, sb in zip(a.aero, b.aero, strict=True):
        assert sa.mach == sb.mach and sa.x0_G == sb.x0_G
        for name in mh._AERO_ARRAYS:
            va, vb = getattr(sa, name), getattr(sb, name)
            assert (va is None) == (vb is None), name
            if va is not None:
                assert va.dtype == vb.dtype, name
                np.testing.assert_array_equal(va, vb, err_msg=name)
    assert (a.controls is None) == (b.controls is None)
    if a.controls is not None:
        assert a.controls.names == b.controls.names
        np.testing.assert_array_equal(a.controls.M_hc, b.controls.M_hc)
    assert a.outputs.names == b.outputs.names and a.outputs.units == b.outputs.units
    for name in ("D0", "D1", "D2", "D2c"):
        va, vb = getattr(a.outputs, name), getattr(b.outputs, name)
        assert (va is None) == (vb is None), name
        if va is not None:
            np.testing.assert_array_equal(va, vb)


@pytest.mark.parametrize("build", [box_model, column_model])
def test_round_trip(tmp_path, build):
    model = build()
    path = tmp_path / "model.h5"
    write_model(model, path)
    back = read_model(path)
    _assert_models_equal(model, back)
    assert back.meta == {"path": str(path), "format_version": 1}
    assert model_fingerprint(back) == model_fingerprint(model)
    assert model_fingerprint(build()) == model_fingerprint(model)
    assert [p.name for p in tmp_path.iterdir()] == ["model.h5"]  # no temp file left


def test_file_layout(tmp_path):
    path = tmp_path / "model.h5"
    write_model(box_model(), path)
    with h5py.File(path, "r") as f:
        assert dict(f.attrs) == {"format": "gustloads-model", "format_version": 1,
                                 "format_minor_version": 1, "name": "box-demo",
                                 "reference_length": 1.5, "gust_reference_x": -3.0,
                                 "description": "hand-built test model"}
        assert set(f) == {"structure", "aero", "controls", "outputs"}
        assert set(f["aero"]) == {"M0.50", "M0.80"}
        g = f["aero/M0.80"]
        assert g.attrs["mach"] == 0.8 and g.attrs["symmetry"] == "symmetric"
        assert set(g) == {"k", "Q_hh", "Q_hj", "x_j", "n_z", "zone", "Q_hc", "Q_yh", "Q_yc",
                          "Q_yj"}
        assert g["Q_hh"].dtype == np.complex128 and g["Q_hh"].shape == (NK, N, N)
        assert g["zone"].dtype == np.int64
        assert f["structure/K_hh"].dtype == np.float64
        for name in ("structure/mode_names", "outputs/names", "outputs/units", "controls/names"):
            info = h5py.check_string_dtype(f[name].dtype)
            assert info is not None and info.encoding == "utf-8" and info.length is None
        assert f["structure/K_hh"].compression is None  # small arrays stay uncompressed
    path2 = tmp_path / "column.h5"
    write_model(column_model(), path2)
    with h5py.File(path2, "r") as f:
        assert set(f) == {"structure", "aero", "outputs"}
        assert "gust_reference_x" not in f.attrs and "description" not in f.attrs
        assert set(f["aero/M0.30"]) == {"k", "Q_hh", "Q_hG", "Q_yh", "Q_yG"}
        assert f["aero/M0.30/Q_hG"].attrs["x0"] == 2.0


def test_large_arrays_are_compressed(tmp_path, monkeypatch):
    monkeypatch.setattr(mh, "_GZIP_MIN_BYTES", 0)
    monkeypatch.setattr(mh, "_GZIP_MIN_SAVING", -1.0)  # whatever deflate saves
    path = tmp_path / "model.h5"
    model = box_model()
    write_model(model, path)
    with h5py.File(path, "r") as f:
        assert f["aero/M0.50/Q_hh"].compression == "gzip"
    _assert_models_equal(model, read_model(path))


def test_only_arrays_deflate_shrinks_are_compressed(tmp_path, monkeypatch):
    # full-precision noise (like influence coefficients) saves ~10 %: stored plain, read
    # without inflating; a table with structure saves most of its bytes: compressed
    monkeypatch.setattr(mh, "_GZIP_MIN_BYTES", 1000)
    rng = np.random.default_rng(3)
    noise = rng.normal(size=(40, 30, 20)) + 1j * rng.normal(size=(40, 30, 20))
    sparse = np.zeros((40, 30, 20), complex)
    sparse[::7, :, ::3] = noise[::7, :, ::3]
    assert mh._deflate_saving(noise) < mh._GZIP_MIN_SAVING < mh._deflate_saving(sparse)
    path = tmp_path / "arrays.h5"
    with h5py.File(path, "w") as f:
        mh._write_array(f, "noise", noise)
        mh._write_array(f, "sparse", sparse)
        mh._write_array(f, "small", noise[:1, :2, :2])
    with h5py.File(path, "r") as f:
        assert f["noise"].compression is None and f["small"].compression is None
        assert f["sparse"].compression == "gzip"
        assert f["sparse"].id.get_storage_size() < (1 - mh._GZIP_MIN_SAVING) * sparse.nbytes
        for name, a in (("noise", noise), ("sparse", sparse)):
            np.testing.assert_array_equal(f[name][()], a)


def test_a_tables_rows_are_stored_each_as_it_pays_and_read_back_bitwise(tmp_path, monkeypatch):
    # an aero set's table: rows of zeros (the other half's modes), of -0.0 (a product
    # of zeros), of full-precision noise and of structure; each row a chunk: zero bits
    # not stored, noise raw (no inflating on read), the rest deflated
    monkeypatch.setattr(mh, "_GZIP_MIN_BYTES", 1000)
    rng = np.random.default_rng(5)
    a = rng.normal(size=(12, 5, 40)) + 1j * rng.normal(size=(12, 5, 40))
    a[:, 1] = 0.0
    a[:, 2] = -0.0
    a[:, 4, ::3] = 0.0
    a[:, 4, 1::3] = 2.5
    path = tmp_path / "table.h5"
    with h5py.File(path, "w") as f:
        mh._write_array(f, "table", a)
    with h5py.File(path, "r") as f:
        ds = f["table"]
        assert ds.chunks == (12, 1, 40) and ds.compression == "gzip"
        assert ds[()].tobytes() == a.tobytes()  # -0.0 included
        info = {ds.id.get_chunk_info(i).chunk_offset[1]: ds.id.get_chunk_info(i)
                for i in range(ds.id.get_num_chunks())}
        assert sorted(info) == [0, 2, 3, 4]  # the row of zero bits is not stored
        assert info[0].filter_mask == info[3].filter_mask == 0b11  # noise: raw
        assert info[2].filter_mask == info[4].filter_mask == 0  # deflated
        assert info[2].size < 200 and info[0].size == a[:, 0].nbytes
    noise = rng.normal(size=(12, 5, 40))
    with h5py.File(path, "w") as f:  # nothing deflate shrinks: contiguous and plain
        mh._write_array(f, "noise", noise)
    with h5py.File(path, "r") as f:
        assert f["noise"].chunks is None and f["noise"][()].tobytes() == noise.tobytes()


def test_aero_sets_read_in_mach_order(tmp_path):
    m = box_model()
    reversed_model = Model(name=m.name, reference_length=m.reference_length,
                           structure=m.structure, aero=m.aero[::-1], outputs=m.outputs,
                           controls=m.controls, gust_reference_x=m.gust_reference_x,
                           description=m.description)
    assert model_fingerprint(reversed_model) == model_fingerprint(m)
    path = tmp_path / "model.h5"
    write_model(reversed_model, path)
    assert read_model(path).machs == (0.5, 0.8)


def test_fingerprint_sees_changes():
    m = box_model()
    s = m.structure
    K = s.K_hh.copy()
    K[0, 0] += 1e-9
    changed = Model(name=m.name, reference_length=m.reference_length,
                    structure=Structure(M_hh=s.M_hh, B_hh=s.B_hh, K_hh=K,
                                        mode_names=s.mode_names),
                    aero=m.aero, outputs=m.outputs, controls=m.controls,
                    gust_reference_x=m.gust_reference_x, description=m.description)
    assert model_fingerprint(changed) != model_fingerprint(m)
    assert len(model_fingerprint(m)) == 64


def test_model_sha256(tmp_path):
    path = tmp_path / "model.h5"
    write_model(box_model(), path)
    assert model_sha256(path) == hashlib.sha256(path.read_bytes()).hexdigest()
    with pytest.raises(ModelError, match="nope.h5"):
        model_sha256(tmp_path / "nope.h5")


def test_complex_dataset_stored_real_is_accepted(tmp_path):
    path = _written(tmp_path)
    with h5py.File(path, "r+") as f:
        real = f["aero/M0.50/Q_hh"][()].real
        del f["aero/M0.50/Q_hh"]
        f["aero/M0.50/Q_hh"] = real
    back = read_model(path)
    assert back.aero[0].Q_hh.dtype == np.complex128
    np.testing.assert_array_equal(back.aero[0].Q_hh, real)


def test_failed_write_leaves_previous_file(tmp_path, monkeypatch):
    path = tmp_path / "model.h5"
    write_model(column_model(), path)
    before = path.read_bytes()

    def boom(f, model):
        f.attrs["format"] = "half-written"
        raise OSError("disk full")

    monkeypatch.setattr(mh, "_write_contents", boom)
    with pytest.raises(ModelError, match="disk full"):
        write_model(box_model(), path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["model.h5"]


def test_write_refuses_missing_folder_and_non_models(tmp_path):
    with pytest.raises(ModelError, match="does not exist"):
        write_model(box_model(), tmp_path / "no" / "model.h5")
    with pytest.raises(ModelError, match="expects a gustloads Model"):
        write_model({"name": "x"}, tmp_path / "model.h5")


# --------------------------------------------------------------------------- refusals

def _written(tmp_path, build=box_model):
    path = tmp_path / "model.h5"
    write_model(build(), path)
    return path


def _replace(f, name, value):
    del f[name]
    f[name] = value


def _edit_missing(f):
    del f["structure/K_hh"]


def _edit_shape(f):
    _replace(f, "structure/B_hh", np.zeros((3, 3)))


def _edit_nonfinite(f):
    q = f["aero/M0.80/Q_hh"][()]
    q[2, 1, 0] = np.nan
    _replace(f, "aero/M0.80/Q_hh", q)


def _edit_k(f):
    _replace(f, "aero/M0.50/k", np.array([0.0, 0.5, 0.5, 2.0]))


def _edit_real_as_complex(f):
    _replace(f, "structure/K_hh", f["structure/K_hh"][()] + 0j)


def _edit_missing_x0(f):
    del f["aero/M0.30/Q_hG"].attrs["x0"]


def _edit_missing_mach(f):
    del f["aero/M0.50"].attrs["mach"]


@pytest.mark.parametrize("edit, build, expected", [
    (_edit_missing, box_model, ["missing dataset /structure/K_hh"]),
    (_edit_shape, box_model, ["/structure/B_hh", "expected shape (2, 2), got (3, 3)"]),
    (_edit_nonfinite, box_model, ["/aero/M0.80/Q_hh", "non-finite entry at index (2, 1, 0)"]),
    (_edit_k, box_model, ["/aero/M0.50/k", "strictly increasing"]),
    (_edit_real_as_complex, box_model, ["/structure/K_hh", "got complex"]),
    (_edit_missing_x0, column_model, ["missing attribute /aero/M0.30/Q_hG@x0"]),
    (_edit_missing_mach, box_model, ["missing attribute /aero/M0.50@mach"]),
])
def test_invalid_content_names_file_and_dataset(tmp_path, edit, build, expected):
    path = _written(tmp_path, build)
    with h5py.File(path, "r+") as f:
        edit(f)
    with pytest.raises(ModelError) as info:
        read_model(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: "), msg
    for part in expected:
        assert part in msg, msg


def test_wrong_format_attribute(tmp_path):
    path = _written(tmp_path)
    with h5py.File(path, "r+") as f:
        f.attrs["format"] = "gustloads-results"
    with pytest.raises(ModelError, match="not a gustloads model file") as info:
        read_model(path)
    assert str(info.value).startswith(f"{path}: ")
    assert "format 'gustloads-results'" in str(info.value)
    with h5py.File(path, "r+") as f:
        del f.attrs["format"]
    with pytest.raises(ModelError, match="no root attribute 'format'"):
        read_model(path)


def test_newer_format_version(tmp_path):
    path = _written(tmp_path)
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = np.int64(2)
    with pytest.raises(ModelError) as info:
        read_model(path)
    assert str(info.value) == (f"{path}: written by a newer gustloads "
                               f"(format_version 2, this reads 1)")


def test_not_an_hdf5_file(tmp_path):
    path = tmp_path / "model.h5"
    path.write_text("name: not hdf5\n")
    with pytest.raises(ModelError, match="not an HDF5 file") as info:
        read_model(path)
    assert str(info.value).startswith(f"{path}: ")


def test_missing_file(tmp_path):
    path = tmp_path / "absent.h5"
    with pytest.raises(ModelError, match="no such model file") as info:
        read_model(path)
    assert str(info.value).startswith(f"{path}: ")


def test_unknown_additions_are_ignored(tmp_path):
    # Fields may be added to format_version 1 later; a reader of today ignores them.
    path = _written(tmp_path)
    with h5py.File(path, "r+") as f:
        f.attrs["future_attr"] = "x"
        f["aero/M0.50/future_dataset"] = np.zeros(3)
    _assert_models_equal(box_model(), read_model(path))


def test_non_symmetric_stiffness_is_warned_not_hidden():
    """A non-symmetric K_hh was accepted silently (issue 20); M_hh is refused outright."""
    s = _structure()
    assert s.warnings == ()
    K = s.K_hh.copy()
    K[0, 1] += 1e-3 * np.max(np.abs(K))
    bad = Structure(s.M_hh, s.B_hh, K, s.mode_names)
    assert bad.warnings == ("/structure/K_hh is not symmetric (max |K - K^T| = 0.001 of "
                            "max |K|)",)
    M = s.M_hh.copy()
    M[0, 1] += 1e-3 * np.max(np.abs(M))
    with pytest.raises(ModelError, match="M_hh: expected a symmetric matrix"):
        Structure(M, s.B_hh, s.K_hh, s.mode_names)
    m = box_model()
    assert m.warnings == ()
