"""The HDF5 model file, format_version 1 (contract: ``docs/model-format.md``).

:func:`read_model` validates the whole file and returns an immutable
:class:`~gustloads.model.Model`; every refusal is a :class:`ModelError`
whose message starts with the file path and names the dataset or attribute.
:func:`write_model` writes atomically (temp file in the target folder, then
``os.replace``). :func:`model_sha256` hashes a file, :func:`model_fingerprint`
hashes an in-memory model (for builtin models, which have no file).
"""

from __future__ import annotations

import hashlib
import struct
from pathlib import Path

import h5py
import numpy as np

from gustloads.atomic import replacing
from gustloads.errors import ModelError
from gustloads.model import AeroSet, Controls, Model, Outputs, Structure

FORMAT = "gustloads-model"
FORMAT_VERSION = 1
FORMAT_MINOR = 1
"""Minor version written (1.1: n_y, symmetry, lateral ready columns); every 1.0 file reads."""

_GZIP_MIN_BYTES = 1 << 20
"""Arrays larger than this may be written gzip-compressed; smaller ones gain nothing."""

_GZIP_MIN_SAVING = 0.25
"""Compress a large array only if deflate (after byte shuffling) saves at least this share
of its bytes. Aerodynamic influence coefficients of full precision save 5-15 %, and
inflating them costs more than the rest of a DC3-size model read (0.07 s of CPU for a
13.5 MB Q_hj against 0.005 s stored plain), on every run; tables with structure (zeros,
repeated values) save far more and stay compressed."""

_GZIP_SAMPLE_BLOCKS = 16
_GZIP_SAMPLE_BYTES = 64 << 10
"""An array's saving is estimated on this many blocks of this many bytes, spread evenly
over it (its leading rows alone mislead: the k = 0 row of a table is real)."""

_MAX_UNBACKED_BYTES = 64 << 20
"""A dataset may declare more bytes than the file stores for it (compression, unwritten
chunks) by at most this plus 2048 times what is stored (deflate expands at most ~1032x):
a small hostile file cannot make the reader allocate gigabytes."""

# Array fields of an aero set in file (and fingerprint) order.
_AERO_ARRAYS = ("k", "Q_hh", "Q_hj", "x_j", "n_z", "zone", "Q_hG",
                "Q_hc", "Q_yh", "Q_yc", "Q_yj", "Q_yG")
_AERO_ARRAYS_1_1 = ("n_y", "Q_hG_y", "Q_yG_y")
"""Format 1.1 arrays (file order after the 1.0 ones; hashed only when present)."""


# --------------------------------------------------------------------------- write

def _shuffled(a: np.ndarray) -> bytes:
    """Return the bytes of ``a`` as HDF5's shuffle filter orders them (byte 0 of each, ...)."""
    return np.ascontiguousarray(a).reshape(-1).view(np.uint8).reshape(
        a.size, a.itemsize).T.tobytes()


def _deflate_saving(a: np.ndarray) -> float:
    """Share of bytes deflate saves on ``a`` with HDF5's shuffle, estimated on a sample."""
    import zlib

    flat = np.ascontiguousarray(a).reshape(-1)
    n = max(1, _GZIP_SAMPLE_BYTES // max(1, a.itemsize))
    raw = saved = 0
    for start in np.linspace(0, max(0, flat.size - n), _GZIP_SAMPLE_BLOCKS).astype(int):
        b = _shuffled(flat[start:start + n])
        raw += len(b)
        saved += len(b) - len(zlib.compress(b, 4))
    return saved / max(1, raw)


def _write_array(group: h5py.Group, name: str, value) -> h5py.Dataset:
    a = np.asarray(value)
    if a.nbytes > _GZIP_MIN_BYTES and a.ndim == 3 and a.shape[1] > 1:
        return _write_table(group, name, a)
    if a.nbytes > _GZIP_MIN_BYTES and _deflate_saving(a) >= _GZIP_MIN_SAVING:
        return group.create_dataset(name, data=a, compression="gzip", compression_opts=4,
                                    shuffle=True)
    return group.create_dataset(name, data=a)


def _write_table(group: h5py.Group, name: str, a: np.ndarray) -> h5py.Dataset:
    """Write a large table (k, rows, columns) one row a chunk, each compressed only if it pays.

    An aero set's tables have rows of one structure and rows of another: the rows of
    the other half's modes and outputs in a symmetric or antisymmetric set are zero
    (or -0.0) at every k, the rest full-precision coefficients. A chunk deflate shrinks
    by :data:`_GZIP_MIN_SAVING` is stored shuffled and deflated, any other raw (its
    filters skipped, HDF5's per-chunk filter mask): the reader inflates only what
    compression saved room for, and a chunk of zero bits is not stored at all (HDF5
    reads it as its default fill, 0). The bytes read back are the array's, -0.0 included.
    """
    import zlib

    chunks = [np.ascontiguousarray(a[:, i:i + 1, :]) for i in range(a.shape[1])]
    packed = []
    for c in chunks:
        z = zlib.compress(_shuffled(c), 4) if c.view(np.uint8).any() else None
        packed.append(z if z is None or len(z) <= (1 - _GZIP_MIN_SAVING) * c.nbytes else c)
    if all(p is chunks[i] for i, p in enumerate(packed)):
        return group.create_dataset(name, data=a)  # nothing to gain: contiguous, plain
    ds = group.create_dataset(name, shape=a.shape, dtype=a.dtype,
                              chunks=(a.shape[0], 1, a.shape[2]), compression="gzip",
                              compression_opts=4, shuffle=True)
    for i, p in enumerate(packed):
        if p is None:
            continue  # all bits zero: left to the fill value
        raw = isinstance(p, np.ndarray)
        # filter mask: bit 0 the shuffle, bit 1 deflate (the pipeline's order); set = skipped
        ds.id.write_direct_chunk((0, i, 0), p.tobytes() if raw else p,
                                 filter_mask=0b11 if raw else 0)
    return ds


def _write_strings(group: h5py.Group, name: str, values) -> None:
    group.create_dataset(name, data=np.array(list(values), dtype=object),
                         dtype=h5py.string_dtype("utf-8"))


def _check_label(label: str) -> None:
    # An HDF5 link name cannot contain '/' and '.' means the group itself.
    if not isinstance(label, str) or not label or "/" in label or label == ".":
        raise ModelError(f"/aero/{label}: not a valid HDF5 group name for an aero set label")


def _write_contents(f: h5py.File, model: Model) -> None:
    f.attrs["format"] = FORMAT
    f.attrs["format_version"] = np.int64(FORMAT_VERSION)
    f.attrs["format_minor_version"] = np.int64(FORMAT_MINOR)
    f.attrs["name"] = model.name
    f.attrs["reference_length"] = np.float64(model.reference_length)
    if model.gust_reference_x is not None:
        f.attrs["gust_reference_x"] = np.float64(model.gust_reference_x)
    if model.description:
        f.attrs["description"] = model.description

    s = f.create_group("structure")
    for name in ("M_hh", "B_hh", "K_hh"):
        _write_array(s, name, getattr(model.structure, name))
    _write_strings(s, "mode_names", model.structure.mode_names)

    aero = f.create_group("aero")
    for a in model.aero:
        _check_label(a.label)
        g = aero.create_group(a.label)
        g.attrs["mach"] = np.float64(a.mach)
        g.attrs["symmetry"] = a.symmetry
        for name in _AERO_ARRAYS + _AERO_ARRAYS_1_1:
            value = getattr(a, name)
            if value is None and name == "Q_hG" and a.Q_hG_y is not None:
                # antisymmetric form B: a zero vertical column, so that a 1.0 reader
                # (which requires Q_hG and ignores the rest) sees no vertical forcing
                value = np.zeros_like(a.Q_hG_y)
            if value is None:
                continue
            ds = _write_array(g, name, value)
            if name in ("Q_hG", "Q_hG_y"):
                ds.attrs["x0"] = np.float64(a.x0_G)

    if model.controls is not None:
        c = f.create_group("controls")
        _write_strings(c, "names", model.controls.names)
        _write_array(c, "M_hc", model.controls.M_hc)

    o = f.create_group("outputs")
    _write_strings(o, "names", model.outputs.names)
    _write_strings(o, "units", model.outputs.units)
    for name in ("D0", "D1", "D2", "D2c"):
        value = getattr(model.outputs, name)
        if value is not None:
            _write_array(o, name, value)


def write_model(model: Model, path) -> None:
    """Write ``model`` to ``path`` as a format_version 1 model file.

    The file is written to a temporary name in the same folder and renamed
    over ``path`` only when complete, so a failed write leaves any previous
    file untouched and no partial file behind.

    Parameters
    ----------
    model : Model
        An already validated model; it is not modified.
    path : str or os.PathLike
        Destination file; overwritten if it exists.

    Raises
    ------
    ModelError
        When ``model`` is not a Model, an aero label is not a valid group
        name, or the file cannot be written (message names the file).
    """
    if not isinstance(model, Model):
        raise ModelError(f"{path}: write_model expects a gustloads Model, got "
                         f"{type(model).__name__}")
    path = Path(path)
    if not path.parent.is_dir():
        raise ModelError(f"{path}: folder {path.parent} does not exist")
    try:
        with replacing(path) as tmp, h5py.File(tmp, "x") as f:
            _write_contents(f, model)
    except ModelError as exc:
        raise ModelError(f"{path}: {exc}") from exc
    except OSError as exc:
        raise ModelError(f"{path}: cannot write the model file ({exc})") from exc


# --------------------------------------------------------------------------- read

class _Reader:
    """Read datasets and attributes with messages naming file and HDF5 path."""

    def __init__(self, f: h5py.File, path):
        self.f = f
        self.path = path

    def fail(self, message: str) -> ModelError:
        return ModelError(f"{self.path}: {message}")

    def get(self, name: str):
        """Return the object at ``name`` (None if absent); links out of the file are refused."""
        try:
            here = ""
            for part in [p for p in name.split("/") if p]:
                here = f"{here}/{part}"
                link = self.f.get(here, getlink=True)
                if link is None:
                    return None
                if isinstance(link, h5py.ExternalLink):
                    raise self.fail(f"{here}: external link to {link.filename}:{link.path} "
                                    f"(a model file must be self-contained)")
            return self.f.get(name)
        except (KeyError, OSError, RuntimeError, TypeError, ValueError) as exc:
            raise self.fail(f"{name}: cannot be read ({exc})") from exc

    def _own_storage(self, obj: h5py.Dataset, name: str) -> None:
        """Refuse datasets whose data live in other files (they could read any file)."""
        if obj.is_virtual:
            raise self.fail(f"{name}: a virtual dataset (data from other files); a model file "
                            f"must be self-contained")
        if obj.external:
            raise self.fail(f"{name}: raw data stored in external file "
                            f"{obj.external[0][0]!r}; a model file must be self-contained")

    def _lookup(self, name: str, required: bool):
        """Return the dataset object at ``name``, or None if absent and optional."""
        obj = self.get(name)
        if obj is None:
            if required:
                raise self.fail(f"missing dataset {name}")
            return None
        if not isinstance(obj, h5py.Dataset):
            raise self.fail(f"{name}: expected a dataset, found a group")
        return obj

    def dataset(self, name: str, required: bool = True):
        """Return the dataset's values as an ndarray, or None if absent and optional."""
        obj = self._lookup(name, required)
        if obj is None:
            return None
        if h5py.check_string_dtype(obj.dtype) is not None:
            raise self.fail(f"{name}: expected numbers, got strings")
        self._own_storage(obj, name)
        declared = obj.size * obj.dtype.itemsize
        stored = obj.id.get_storage_size()
        if declared > _MAX_UNBACKED_BYTES + 2048 * stored:
            raise self.fail(f"{name}: declares shape {obj.shape} ({declared} bytes) but the "
                            f"file stores {stored} bytes of it (damaged or hostile file)")
        try:
            return np.asarray(obj[()])
        except (OSError, TypeError, ValueError, MemoryError) as exc:
            raise self.fail(f"{name}: cannot be read ({exc})") from exc

    def strings(self, name: str, required: bool = True):
        obj = self._lookup(name, required)
        if obj is None:
            return None
        if h5py.check_string_dtype(obj.dtype) is None:
            raise self.fail(f"{name}: expected strings, got dtype {obj.dtype}")
        self._own_storage(obj, name)
        if obj.ndim != 1:
            raise self.fail(f"{name}: expected a 1-D list of strings, got shape {obj.shape}")
        return tuple(str(s) for s in obj.asstr()[()])

    def attr(self, obj, name: str, where: str, kind: str, required: bool = True):
        """Read attribute ``name`` of ``obj``; kind is 'str', 'float' or 'int'."""
        label = f"{where}@{name}" if where != "/" else f"@{name}"
        if name not in obj.attrs:
            if required:
                raise self.fail(f"missing attribute {label}")
            return None
        v = obj.attrs[name]
        if isinstance(v, np.ndarray) and v.shape in ((), (1,)):
            v = v.reshape(())[()]
        if isinstance(v, np.generic) and not isinstance(v, np.bytes_ | np.str_):
            v = v.item()  # messages show 1.5, not np.float64(1.5)
        if kind == "str":
            if isinstance(v, bytes | np.bytes_):
                v = v.decode("utf-8", errors="replace")
            if not isinstance(v, str):
                raise self.fail(f"{label}: expected a string, got {v!r}")
            return v
        if isinstance(v, bool | np.bool_) or not isinstance(v, int | float | np.integer
                                                            | np.floating):
            raise self.fail(f"{label}: expected a number, got {v!r}")
        if kind == "int":
            if not np.isfinite(float(v)) or float(v) != int(v):
                raise self.fail(f"{label}: expected an integer, got {v!r}")
            return int(v)
        return float(v)


def open_hdf5(path, error=ModelError, noun: str = "model file",
              cannot_read: str = "cannot read the model file",
              kind: str = "a gustloads model file") -> h5py.File:
    """Open an existing HDF5 file read-only, or raise ``error`` naming it.

    The words let model and results files say what they are in one place.
    """
    p = Path(path)
    if not p.exists():
        raise error(f"{path}: no such {noun}")
    if p.is_dir():
        raise error(f"{path}: is a folder, not a {noun}")
    try:
        with open(p, "rb"):
            pass
    except OSError as exc:
        raise error(f"{path}: {cannot_read} ({exc})") from exc
    if not h5py.is_hdf5(p):
        raise error(f"{path}: not an HDF5 file, so not {kind}")
    try:
        return h5py.File(p, "r")
    except OSError as exc:
        raise error(f"{path}: cannot open the HDF5 file ({exc})") from exc


def _check_header(r: _Reader) -> int:
    fmt = r.attr(r.f, "format", "/", "str", required=False)
    if fmt is None:
        raise r.fail(f"not a gustloads model file (no root attribute 'format'; "
                     f"expected '{FORMAT}')")
    if fmt != FORMAT:
        raise r.fail(f"not a gustloads model file (format '{fmt}', expected '{FORMAT}')")
    version = r.attr(r.f, "format_version", "/", "int")
    # a newer minor version only adds fields, which this reader ignores
    r.attr(r.f, "format_minor_version", "/", "int", required=False)
    if version > FORMAT_VERSION:
        raise r.fail(f"written by a newer gustloads (format_version {version}, "
                     f"this reads {FORMAT_VERSION})")
    if version < 1:
        raise r.fail(f"@format_version: expected 1, got {version}")
    return version


def _read_aero(r: _Reader, label: str) -> AeroSet:
    p = f"/aero/{label}"
    g = r.get(p)
    if not isinstance(g, h5py.Group):
        raise r.fail(f"{p}: expected a group per Mach number, found a dataset")
    mach = r.attr(g, "mach", p, "float")
    symmetry = r.attr(g, "symmetry", p, "str", required=False) or "symmetric"
    arrays = {"k": r.dataset(f"{p}/k"), "Q_hh": r.dataset(f"{p}/Q_hh")}
    if f"{p}/Q_hj" in r.f:
        arrays["Q_hj"] = r.dataset(f"{p}/Q_hj")
        arrays["x_j"] = r.dataset(f"{p}/x_j")
        arrays["n_z"] = r.dataset(f"{p}/n_z")
        arrays["zone"] = r.dataset(f"{p}/zone", required=False)
        arrays["Q_yj"] = r.dataset(f"{p}/Q_yj", required=False)
        x0 = None
    elif f"{p}/Q_hG" in r.f or f"{p}/Q_hG_y" in r.f:
        name = "Q_hG" if f"{p}/Q_hG" in r.f else "Q_hG_y"
        arrays[name] = r.dataset(f"{p}/{name}")
        x0 = r.attr(r.f[f"{p}/{name}"], "x0", f"{p}/{name}", "float")
    else:
        raise r.fail(f"missing dataset {p}/Q_hj (or {p}/Q_hG): the gust forcing")
    # Read both forms' output columns so the data class reports a mixed file.
    for name in ("Q_hc", "Q_yh", "Q_yc", "Q_yj", "Q_yG") + _AERO_ARRAYS_1_1:
        if name not in arrays:
            arrays[name] = r.dataset(f"{p}/{name}", required=False)
    return AeroSet(label=label, mach=mach, x0_G=x0, symmetry=symmetry, **arrays)


def _read_contents(r: _Reader, version: int) -> Model:
    f = r.f
    name = r.attr(f, "name", "/", "str")
    reference_length = r.attr(f, "reference_length", "/", "float")
    gust_reference_x = r.attr(f, "gust_reference_x", "/", "float", required=False)
    description = r.attr(f, "description", "/", "str", required=False) or ""

    structure = Structure(
        M_hh=r.dataset("/structure/M_hh"),
        B_hh=r.dataset("/structure/B_hh"),
        K_hh=r.dataset("/structure/K_hh"),
        mode_names=r.strings("/structure/mode_names", required=False) or (),
    )
    if "aero" not in f or not isinstance(f["aero"], h5py.Group):
        raise r.fail("missing group /aero")
    aero = [_read_aero(r, label) for label in f["aero"]]
    # Canonical order, independent of how the writer ordered the groups.
    aero.sort(key=lambda a: float(a.mach))

    controls = None
    if "controls" in f:
        controls = Controls(names=r.strings("/controls/names"),
                            M_hc=r.dataset("/controls/M_hc"))
    outputs = Outputs(
        names=r.strings("/outputs/names"),
        units=r.strings("/outputs/units"),
        D0=r.dataset("/outputs/D0"),
        D1=r.dataset("/outputs/D1"),
        D2=r.dataset("/outputs/D2"),
        D2c=r.dataset("/outputs/D2c", required=False),
    )
    return Model(name=name, reference_length=reference_length, structure=structure,
                 aero=tuple(aero), outputs=outputs, controls=controls,
                 gust_reference_x=gust_reference_x, description=description,
                 meta={"path": str(r.path), "format_version": version})


def read_model(path) -> Model:
    """Read and validate a model file.

    Parameters
    ----------
    path : str or os.PathLike
        An HDF5 file with root attribute ``format = "gustloads-model"``.

    Returns
    -------
    Model
        Aero sets in increasing Mach order; ``meta`` holds ``path`` and
        ``format_version``. Complex datasets stored as real are cast.

    Raises
    ------
    ModelError
        Message starts with ``path`` and names the dataset or attribute:
        missing/unreadable file, foreign or newer format, missing dataset,
        wrong shape or dtype, non-finite entry, non-increasing ``k`` ...
    """
    with open_hdf5(path) as f:
        r = _Reader(f, path)
        try:
            version = _check_header(r)
            return _read_contents(r, version)
        except ModelError as exc:
            if str(exc).startswith(f"{path}: "):
                raise
            raise ModelError(f"{path}: {exc}") from exc
        except (KeyError, OSError, RuntimeError, TypeError, ValueError, MemoryError) as exc:
            # HDF5 damage the checks above did not foresee: still one clean refusal
            raise ModelError(f"{path}: damaged or unreadable model file "
                             f"({type(exc).__name__}: {exc})") from exc


# --------------------------------------------------------------------------- hashes

def model_sha256(path) -> str:
    """SHA-256 of a model file's bytes.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    str
        64 lowercase hex digits.

    Raises
    ------
    ModelError
        When the file cannot be read.
    """
    h = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    except OSError as exc:
        raise ModelError(f"{path}: cannot read the model file ({exc})") from exc
    return h.hexdigest()


def _feed(h, tag: str, value) -> None:
    """Hash one named item with its type, shape and little-endian bytes."""
    h.update(tag.encode() + b"\0")
    if value is None:
        h.update(b"none\0")
    elif isinstance(value, str):
        b = value.encode("utf-8")
        h.update(b"str\0" + struct.pack("<q", len(b)) + b)
    elif isinstance(value, tuple):
        h.update(b"strs\0" + struct.pack("<q", len(value)))
        for i, s in enumerate(value):
            _feed(h, f"{tag}[{i}]", s)
    elif isinstance(value, float | int):
        h.update(b"f8\0" + struct.pack("<d", float(value)))
    else:
        a = np.asarray(value)
        a = np.ascontiguousarray(a, dtype=a.dtype.newbyteorder("<"))
        h.update(a.dtype.str.encode() + b"\0" + struct.pack(f"<{a.ndim + 1}q", a.ndim, *a.shape))
        h.update(a.tobytes())


def model_fingerprint(model: Model) -> str:
    """SHA-256 of a model's content, independent of any file.

    Covers name, description, scalars, every array (dtype, shape, bytes) and
    every name list, in a fixed order (aero sets by increasing Mach), so it is
    stable across runs and equal before and after a write/read round trip.
    ``meta`` is not covered.

    Parameters
    ----------
    model : Model

    Returns
    -------
    str
        64 lowercase hex digits.
    """
    h = hashlib.sha256(b"gustloads-model-fingerprint-v1\0")
    _feed(h, "name", model.name)
    _feed(h, "description", model.description)
    _feed(h, "reference_length", model.reference_length)
    _feed(h, "gust_reference_x", model.gust_reference_x)
    s = model.structure
    for name in ("M_hh", "B_hh", "K_hh", "mode_names"):
        _feed(h, f"structure/{name}", getattr(s, name))
    for a in sorted(model.aero, key=lambda a: a.mach):
        p = f"aero/{a.label}/"
        _feed(h, p + "label", a.label)
        _feed(h, p + "mach", a.mach)
        for name in _AERO_ARRAYS:
            _feed(h, p + name, getattr(a, name))
        _feed(h, p + "x0_G", a.x0_G)
        # format 1.1 items only when they differ from 1.0 (1.0 fingerprints unchanged)
        if a.symmetry != "symmetric":
            _feed(h, p + "symmetry", a.symmetry)
        for name in _AERO_ARRAYS_1_1:
            if getattr(a, name) is not None:
                _feed(h, p + name, getattr(a, name))
    c = model.controls
    _feed(h, "controls", None if c is None else "present")
    if c is not None:
        _feed(h, "controls/names", c.names)
        _feed(h, "controls/M_hc", c.M_hc)
    o = model.outputs
    for name in ("names", "units", "D0", "D1", "D2", "D2c"):
        _feed(h, f"outputs/{name}", getattr(o, name))
    return h.hexdigest()
