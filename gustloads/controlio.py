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
    if not p.is_file():
        raise ModelError(f"{p}: controller file not found")
    suffix = p.suffix.lower()
    try:
        if suffix == ".mat":
            from scipy.io import loadmat

            raw = loadmat(p)
            data = {k: raw[k] for k in KEYS if k in raw}
        elif suffix == ".npz":
            with np.load(p, allow_pickle=False) as z:
                data = {k: z[k] for k in KEYS if k in z}
        elif suffix in (".h5", ".hdf5"):
            import h5py

            with h5py.File(p, "r") as f:
                data = {k: f[k][()] for k in KEYS if k in f}
        else:
            raise ModelError(f"{p}: unknown controller file type '{suffix}'; expected .mat, "
                             f".npz, .h5 or .hdf5")
    except ModelError:
        raise
    except Exception as exc:
        raise ModelError(f"{p}: cannot read controller ({type(exc).__name__}: {exc})") from exc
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
