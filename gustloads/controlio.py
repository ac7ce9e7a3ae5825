"""State-space files: controllers (A, B, C, D) read from .mat, .npz and HDF5, and the
aircraft's state-space model (:class:`gustloads.statespace.StateSpaceModel`) written to
and read from .mat and .npz.

Kept apart from :mod:`gustloads.control` and :mod:`gustloads.statespace` so that the
numerical core does no file IO and does not import h5py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gustloads.control import StateSpace
from gustloads.errors import ModelError
from gustloads.statespace import StateSpaceModel

KEYS = ("A", "B", "C", "D")

MAX_FILE_BYTES = 64 << 20
"""Largest controller file read (a controller of 1000 states is 8 MB)."""
MAX_ARRAY_BYTES = 256 << 20
"""Largest total size the matrices may declare once expanded (a .npz or a compressed .mat
of 2 MB must not become 2 GB)."""


def _check_declared(p: Path, sizes: dict) -> None:
    """Refuse declared matrix sizes (name -> bytes) beyond MAX_ARRAY_BYTES, before reading."""
    total = sum(sizes.values())
    if total > MAX_ARRAY_BYTES:
        big = max(sizes, key=sizes.get)
        raise ModelError(f"{p}: the controller matrices declare {total} bytes (matrix "
                         f"'{big}' {sizes[big]}), over the {MAX_ARRAY_BYTES >> 20} MiB limit")


def _read_npz(p: Path) -> dict:
    import zipfile

    with zipfile.ZipFile(p) as z:
        sizes = {}
        for info in z.infolist():
            key = info.filename.removesuffix(".npy")
            if key not in KEYS:
                continue
            with z.open(info) as fh:  # the .npy header states the shape numpy allocates
                version = np.lib.format.read_magic(fh)
                if version == (1, 0):
                    shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
                elif version == (2, 0):
                    shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
                else:
                    raise ModelError(f"{p}: controller matrix '{key}': .npy format "
                                     f"{version} is not read")
            if dtype.kind not in "biuf":
                raise ModelError(f"{p}: controller matrix '{key}': expected real numbers, "
                                 f"got dtype {dtype}")
            sizes[key] = int(np.prod(shape, dtype=object)) * dtype.itemsize
            if info.file_size > sizes[key] + (64 << 10):  # header and padding only
                raise ModelError(f"{p}: controller matrix '{key}': {info.file_size} bytes "
                                 f"stored for a {shape} array")
        _check_declared(p, sizes)
    with np.load(p, allow_pickle=False) as z:
        return {k: z[k] for k in KEYS if k in z}


def _read_mat(p: Path) -> dict:
    from scipy.io import loadmat, whosmat

    sizes = {name: int(np.prod(shape, dtype=object)) * 8
             for name, shape, _ in whosmat(p) if name in KEYS}
    _check_declared(p, sizes)
    raw = loadmat(p, variable_names=[k for k in KEYS if k in sizes])
    return {k: raw[k] for k in KEYS if k in raw}


def _read_h5(p: Path) -> dict:
    import h5py

    with h5py.File(p, "r") as f:
        sizes, data = {}, {}
        for k in KEYS:
            link = f.get(k, getlink=True)
            if link is None:
                continue
            if not isinstance(link, h5py.HardLink):
                raise ModelError(f"{p}: /{k}: a {type(link).__name__}; a controller file must "
                                 f"hold its matrices itself")
            ds = f[k]
            if not isinstance(ds, h5py.Dataset):
                raise ModelError(f"{p}: /{k}: expected a dataset, got a group")
            if ds.is_virtual or ds.external:
                raise ModelError(f"{p}: /{k}: data stored in other files (virtual or external "
                                 f"dataset); a controller file must be self-contained")
            if ds.dtype.kind not in "biuf":
                raise ModelError(f"{p}: /{k}: expected real numbers, got dtype {ds.dtype}")
            sizes[k] = ds.size * ds.dtype.itemsize
        _check_declared(p, sizes)
        for k in sizes:
            data[k] = f[k][()]
    return data


def load_state_space(path) -> StateSpace:
    """Load a controller's state-space matrices.

    Parameters
    ----------
    path : str or Path
        ``.mat`` (variables A, B, C, D, as MATLAB's ``save`` writes them),
        ``.npz`` (arrays A, B, C, D) or ``.h5``/``.hdf5`` (datasets /A, /B,
        /C, /D). A missing D means zero feed-through.

    Raises
    ------
    ModelError
        Naming the file and the missing or malformed matrix.
    """
    p = Path(path)
    if not p.exists():
        raise ModelError(f"{p}: controller file not found")
    if not p.is_file():
        raise ModelError(f"{p}: not a regular file (a controller must be a .mat, .npz or "
                         f".h5 file)")
    suffix = p.suffix.lower()
    size = p.stat().st_size
    if size > MAX_FILE_BYTES:
        raise ModelError(f"{p}: controller file of {size} bytes, over the "
                         f"{MAX_FILE_BYTES >> 20} MiB limit")
    try:
        if suffix == ".mat":
            data = _read_mat(p)
        elif suffix == ".npz":
            data = _read_npz(p)
        elif suffix in (".h5", ".hdf5"):
            data = _read_h5(p)
        else:
            raise ModelError(f"{p}: unknown controller file type '{suffix}'; expected .mat, "
                             f".npz, .h5 or .hdf5")
    except ModelError:
        raise
    except Exception as exc:
        # the kind of failure, never the file's bytes (a controller path may name anything)
        raise ModelError(f"{p}: cannot read the file as a {suffix} controller "
                         f"({type(exc).__name__})") from exc
    for k in ("A", "B", "C"):
        if k not in data:
            raise ModelError(f"{p}: missing controller matrix '{k}' (expected {', '.join(KEYS)})")
    A = np.atleast_2d(np.asarray(data["A"], float))
    B = np.atleast_2d(np.asarray(data["B"], float))
    C = np.atleast_2d(np.asarray(data["C"], float))
    D = np.atleast_2d(np.asarray(data.get("D", np.zeros((C.shape[0], B.shape[1]))), float))
    if A.shape[0] != A.shape[1] or B.shape[0] != A.shape[0] or C.shape[1] != A.shape[0] \
            or D.shape != (C.shape[0], B.shape[1]):
        raise ModelError(f"{p}: inconsistent controller shapes A{A.shape} B{B.shape} "
                         f"C{C.shape} D{D.shape}")
    try:
        return StateSpace(A, B, C, D)
    except ModelError as exc:
        raise ModelError(f"{p}: {exc}") from exc


def save_state_space(path, ss: StateSpace) -> None:
    """Write a controller in the format given by the suffix (.mat, .npz or .h5)."""
    p = Path(path)
    arrays = {k: np.asarray(getattr(ss, k)) for k in KEYS}
    if p.suffix.lower() == ".mat":
        from scipy.io import savemat

        savemat(p, arrays)
    elif p.suffix.lower() == ".npz":
        np.savez(p, **arrays)
    else:
        import h5py

        with h5py.File(p, "w") as f:
            for k, v in arrays.items():
                f[k] = v


def export_state_space_model(path, ss: StateSpaceModel) -> Path:
    """Write (A, B, C, D), names and units to ``.mat`` (scipy.io.savemat) or ``.npz``.

    The .mat file holds double matrices ``A B C D``, cell arrays of strings
    ``state_names input_names output_names output_units`` and the scalars
    ``n_modes``, ``V`` (m/s), ``gust_x0`` (m, row vector) and ``kind``, as
    MATLAB's ``ss(A, B, C, D)`` and ``load`` expect. The file is written beside
    the target and renamed into place, so an interrupted export leaves no torn file.

    Returns
    -------
    Path
    """
    import os
    import tempfile

    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".mat", ".npz"):
        raise ValueError(f"{p}: export to .mat or .npz, got '{p.suffix}'")
    fd, tmp = tempfile.mkstemp(suffix=suffix, dir=os.path.dirname(os.path.abspath(p)))
    os.close(fd)
    try:
        _write_state_space_model(Path(tmp), ss)
        os.replace(tmp, p)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return p


def _write_state_space_model(p: Path, ss: StateSpaceModel) -> None:
    data = {"A": ss.A, "B": ss.B, "C": ss.C, "D": ss.D,
            "n_modes": np.array(ss.n_modes, float), "V": np.array(ss.V, float),
            "gust_x0": np.asarray(ss.gust_x0, float), "kind": ss.kind}
    names = {k: getattr(ss, k) for k in ("state_names", "input_names", "output_names",
                                         "output_units")}
    suffix = p.suffix.lower()
    if suffix == ".mat":
        from scipy.io import savemat

        cells = {k: np.array(list(v) or np.zeros((0,)), dtype=object).reshape(-1, 1)
                 for k, v in names.items()}
        savemat(p, {**data, **cells}, do_compression=True)
    elif suffix == ".npz":
        np.savez(p, **data, **{k: np.array(v, dtype=str) for k, v in names.items()})


def load_state_space_model(path) -> StateSpaceModel:
    """Read a model written by :func:`export_state_space_model`.

    Raises
    ------
    ModelError
        Missing file or variable.
    """
    p = Path(path)
    if not p.is_file():
        raise ModelError(f"{p}: state-space file not found")
    keys = ("A", "B", "C", "D", "state_names", "input_names", "output_names", "output_units",
            "n_modes", "V", "gust_x0", "kind")
    suffix = p.suffix.lower()
    if suffix == ".mat":
        from scipy.io import loadmat

        raw = loadmat(p)
        missing = [k for k in keys if k not in raw]
        if missing:
            raise ModelError(f"{p}: missing variables {missing}")

        def strings(a):
            return tuple(str(np.squeeze(x)) if np.size(x) else "" for x in a.ravel())

        nx = raw["A"].shape[0]
        return StateSpaceModel(
            A=raw["A"].reshape(nx, nx) if nx else np.zeros((0, 0)),
            B=raw["B"].reshape(nx, -1) if nx else np.zeros((0, raw["D"].shape[1])),
            C=raw["C"].reshape(raw["D"].shape[0], nx), D=raw["D"],
            state_names=strings(raw["state_names"]), input_names=strings(raw["input_names"]),
            output_names=strings(raw["output_names"]),
            output_units=strings(raw["output_units"]), n_modes=int(raw["n_modes"].item()),
            gust_x0=tuple(np.asarray(raw["gust_x0"], float).ravel()), V=float(raw["V"].item()),
            kind=str(np.squeeze(raw["kind"])))
    if suffix == ".npz":
        with np.load(p, allow_pickle=False) as z:
            missing = [k for k in keys if k not in z]
            if missing:
                raise ModelError(f"{p}: missing arrays {missing}")
            return StateSpaceModel(
                A=z["A"], B=z["B"], C=z["C"], D=z["D"],
                state_names=tuple(z["state_names"].tolist()),
                input_names=tuple(z["input_names"].tolist()),
                output_names=tuple(z["output_names"].tolist()),
                output_units=tuple(z["output_units"].tolist()), n_modes=int(z["n_modes"]),
                gust_x0=tuple(np.asarray(z["gust_x0"], float).ravel()), V=float(z["V"]),
                kind=str(z["kind"]))
    raise ValueError(f"{p}: load .mat or .npz, got '{p.suffix}'")
