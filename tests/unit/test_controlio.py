"""Controller files (.mat, .npz, .h5): read only as their format, within stated bounds."""

from __future__ import annotations

import io
import tracemalloc
import zipfile

import h5py
import numpy as np
import pytest
from scipy.io import savemat

from gustloads import controlio
from gustloads.control import StateSpace
from gustloads.controlio import load_state_space, save_state_space
from gustloads.errors import ModelError

PEAK_MEMORY_BYTES = 32 << 20
"""A refused hostile controller file may cost at most this much memory."""

SS = StateSpace(np.array([[-1.0, 0.5], [0.0, -2.0]]), np.array([[1.0], [0.0]]),
                np.array([[0.0, 3.0]]), np.array([[0.0]]))


@pytest.mark.parametrize("suffix", [".mat", ".npz", ".h5"])
def test_round_trip(tmp_path, suffix):
    path = tmp_path / f"c{suffix}"
    save_state_space(path, SS)
    back = load_state_space(path)
    for k in "ABCD":
        np.testing.assert_array_equal(getattr(back, k), getattr(SS, k))


def _npy(shape, dtype="<f8", payload=b"") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": dtype, "fortran_order": False,
                                               "shape": shape})
    return buf.getvalue() + payload


def test_npz_declaring_2_gib_is_refused_before_allocating(tmp_path):
    """A 2 MB .npz that expands to 2 GB (issue 20): the .npy header is read first."""
    path = tmp_path / "bomb.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("A.npy", _npy((16384, 16384), payload=bytes(2 << 20)))
        z.writestr("B.npy", _npy((16384, 1), payload=bytes(8)))
        z.writestr("C.npy", _npy((1, 16384), payload=bytes(8)))
    tracemalloc.start()
    with pytest.raises(ModelError, match=r"bomb\.npz: the controller matrices declare \d+ bytes "
                                         r"\(matrix 'A' 2147483648\), over the 256 MiB limit"):
        load_state_space(path)
    assert tracemalloc.get_traced_memory()[1] < PEAK_MEMORY_BYTES
    tracemalloc.stop()


@pytest.mark.parametrize("suffix", [".npz", ".mat", ".h5"])
def test_truthful_expansion_over_the_limit_is_refused(tmp_path, monkeypatch, suffix):
    monkeypatch.setattr(controlio, "MAX_ARRAY_BYTES", 1 << 20)
    big = StateSpace(-np.eye(400), np.ones((400, 1)), np.ones((1, 400)), np.zeros((1, 1)))
    path = tmp_path / f"big{suffix}"
    if suffix == ".npz":
        np.savez_compressed(path, A=big.A, B=big.B, C=big.C, D=big.D)
    elif suffix == ".mat":
        savemat(path, {k: getattr(big, k) for k in "ABCD"}, do_compression=True)
    else:
        with h5py.File(path, "w") as f:
            for k in "ABCD":
                f.create_dataset(k, data=getattr(big, k), compression="gzip")
    assert path.stat().st_size < 1 << 20
    with pytest.raises(ModelError, match=r"declare \d+ bytes \(matrix 'A' 1280000\), over the "
                                         r"1 MiB limit"):
        load_state_space(path)


def test_file_size_bound(tmp_path, monkeypatch):
    monkeypatch.setattr(controlio, "MAX_FILE_BYTES", 1000)
    path = tmp_path / "c.npz"
    np.savez(path, A=np.zeros((20, 20)), B=np.zeros((20, 1)), C=np.zeros((1, 20)))
    with pytest.raises(ModelError, match=r"c\.npz: controller file of \d+ bytes, over the 0 MiB"):
        load_state_space(path)


def test_h5_external_storage_and_links_are_refused(tmp_path):
    raw = tmp_path / "raw.bin"
    raw.write_bytes(np.eye(2).tobytes())
    ext = tmp_path / "ext.h5"
    with h5py.File(ext, "w") as f:
        f.create_dataset("A", shape=(2, 2), dtype="<f8", external=[(str(raw), 0, 32)])
        f["B"], f["C"] = np.ones((2, 1)), np.ones((1, 2))
    with pytest.raises(ModelError, match=r"ext\.h5: /A: data stored in other files"):
        load_state_space(ext)
    other = tmp_path / "other.h5"
    save_state_space(other, SS)
    for kind, link in (("ExternalLink", h5py.ExternalLink(str(other), "A")),
                       ("SoftLink", h5py.SoftLink("/B"))):
        path = tmp_path / f"{kind}.h5"
        with h5py.File(path, "w") as f:
            f["A"] = link
            f["B"], f["C"] = np.ones((2, 1)), np.ones((1, 2))
        with pytest.raises(ModelError, match=rf"/A: a {kind}; a controller file must hold"):
            load_state_space(path)


@pytest.mark.parametrize("suffix", [".mat", ".npz", ".h5"])
def test_a_file_of_another_kind_is_refused_without_echoing_it(tmp_path, suffix):
    path = tmp_path / f"secret{suffix}"
    path.write_text("AWS_SECRET_ACCESS_KEY=wJalrXUtnFEMI/K7MDENG\n")
    with pytest.raises(ModelError) as info:
        load_state_space(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: cannot read the file as a {suffix} controller")
    assert "wJalr" not in msg and "AWS" not in msg and "\n" not in msg


def test_a_folder_or_fifo_is_not_a_controller(tmp_path):
    import os

    fifo = tmp_path / "c.npz"
    os.mkfifo(fifo)
    with pytest.raises(ModelError, match="not a regular file"):
        load_state_space(fifo)
    with pytest.raises(ModelError, match="not a regular file"):
        load_state_space(tmp_path)
