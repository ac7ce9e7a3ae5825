"""The HDF5 results file, format_version 1 (contract: ``docs/results-format.md``).

:class:`ResultsWriter` creates ``OUT.partial``, fills it batch by batch and
renames it to ``OUT`` only in :meth:`ResultsWriter.finish`, so an existing
``OUT`` survives any failed or interrupted run. :func:`read_results` loads a
file (complete or partial) into a :class:`Results`, :func:`summarize` formats
it for ``gustloads info`` and :func:`open_file_kind` tells model files from
results files.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import h5py
import numpy as np

from gustloads.directions import axis_label
from gustloads.errors import ResultsError
from gustloads.jobs import Case, CaseResult
from gustloads.model.hdf5 import open_hdf5

FORMAT = "gustloads-results"
FORMAT_VERSION = 1
MODEL_FORMAT = "gustloads-model"

STATUSES = ("ok", "failed", "unstable", "pending")
"""Values of /cases/status; workers report the first three."""

CASE_COLUMNS = {
    "id": "str", "status": "str", "error": "str", "warnings": "str",
    "mach": "f8", "aero_mach": "f8", "tas_mps": "f8", "eas_mps": "f8", "density_kgm3": "f8",
    "q_pa": "f8",
    "altitude_m": "f8", "gust_kind": "str", "gust_gradient_m": "f8",
    "gust_amplitude_mps": "f8", "gust_spectrum": "str", "gust_scale_m": "f8",
    "gust_x0_m": "f8", "control": "str", "model": "str", "model_name": "str",
    "n_extrapolated": "i8", "n_frf": "i8", "n_unstable": "i8",
    "gust_axis": "str", "gust_angle_deg": "f8",
}
"""The /cases columns (one 1-D dataset each) and their kinds, in file order."""

RESULT_UNITS = {
    "peak_max": "output units", "peak_min": "output units",
    "t_peak_max": "s", "t_peak_min": "s",
    "rms": "output units", "a_bar": "output units per m/s", "n0": "Hz",
    "p_1g": "output units", "limit_max": "output units", "limit_min": "output units",
}
"""The /results datasets, (ncase, ny) float64, and their ``units`` attribute."""

ADDED_CASE_COLUMNS = frozenset({"model_name", "n_unstable", "gust_axis", "gust_angle_deg",
                                "aero_mach"})
"""Columns added to format_version 1 after its first files: optional when reading."""
ADDED_RESULTS = frozenset({"p_1g", "limit_max", "limit_min"})
"""Result datasets added to format_version 1 later: optional when reading."""

ROOT_ATTRS = ("format", "format_version", "generated_by", "created", "deck_sha256",
              "deck_text", "deck_file", "model_name", "model_sha256", "n_cases", "complete")
"""Required root attributes; a finished file also has ``content_sha256``."""

_CHUNK_ROWS = 4096
_CORR_CHUNK_BYTES = 128 << 10
_CHUNK_BYTES = 4 << 20  # keep a chunk near the HDF5 cache size even for very many outputs

_STR = h5py.string_dtype("utf-8")

CORRELATED_MODES = ("all", "critical")
"""Which discrete cases keep their correlated values in /correlated: every one, or only
those critical for an output (largest ``limit_max``, smallest ``limit_min`` of the
discrete cases, per output and gust direction)."""


def _case_row(case: Case) -> dict:
    """The /cases parameter columns of one case (status columns excluded)."""
    f, g = case.flight, case.gust
    discrete = g.kind == "discrete"
    return {
        "id": case.id,
        "mach": f.mach, "aero_mach": f.aero_set_mach, "tas_mps": f.tas_mps,
        "eas_mps": f.eas_mps, "density_kgm3": f.density_kgm3, "q_pa": f.q_pa,
        "altitude_m": f.altitude_m,
        "gust_kind": g.kind,
        "gust_gradient_m": g.gradient_m if discrete else math.nan,
        "gust_amplitude_mps": g.amplitude_mps if discrete else g.sigma_mps,
        "gust_spectrum": "" if discrete else g.spectrum,
        "gust_scale_m": math.nan if discrete else g.scale_m,
        "gust_x0_m": math.nan if g.x0_m is None else g.x0_m,
        "control": case.control, "model": case.model, "model_name": case.model_name,
        "gust_axis": axis_label(getattr(g, "angle_deg", 0.0)),
        "gust_angle_deg": float(getattr(g, "angle_deg", 0.0)),
    }


def _str_array(values) -> np.ndarray:
    return np.array([str(v) for v in values], dtype=object)


def _create_correlated(f: h5py.File, index: np.ndarray, ny: int, kept: str) -> h5py.Group:
    """The /correlated group: case_index (nd,), max and min (nd, ny, ny), NaN-filled."""
    g = f.create_group("correlated")
    g.attrs["kept"] = kept
    g.create_dataset("case_index", data=np.asarray(index, np.int64))
    nd = int(index.size)
    # small chunks: a batch writes a few rows, and a chunk larger than HDF5's 1 MiB cache
    # would be read and rewritten whole on every write
    chunk = (max(1, min(nd, _CORR_CHUNK_BYTES // (8 * ny * ny or 8))), ny, ny)
    for name in ("max", "min"):
        ds = g.create_dataset(name, shape=(nd, ny, ny), dtype="f8", chunks=chunk,
                              fillvalue=np.nan)
        ds.attrs["units"] = "output units"
    return g


def _fsync(path: str) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class ResultsWriter:
    """Write a results file case batch by case batch.

    Creates ``path + '.partial'`` on construction with every /cases
    parameter column (status ``pending``), /outputs and NaN-filled /results;
    :meth:`write` stores batches of :class:`CaseResult`; :meth:`finish` sets
    ``complete = True`` and renames the file to ``path``. ``path`` itself is
    never touched before that rename. Only the parent process uses a writer.

    Parameters
    ----------
    path : str or os.PathLike
        Final file name OUT.
    cases : sequence of Case
        All cases of the run; their ``index`` values must be 0 .. ncase-1
        (any order) and their ids unique. Row i of every dataset is case i.
    output_names, output_units : sequence of str, length ny
    deck_sha256, deck_text, deck_file : str
        Provenance of the case deck.
    model_name, model_sha256 : str
        Provenance of the model.
    generated_by : str
        E.g. ``"gustloads 0.1.0"``.
    overwrite_partial : bool
        Replace an existing ``path + '.partial'`` (default: refuse).
    correlated : {"all", "critical"}
        Discrete cases whose correlated values (``CaseResult.correlated_max``,
        ``correlated_min``) go to /correlated: all of them (written batch by
        batch), or only the critical ones (kept in memory, written by
        :meth:`finish`); see :data:`CORRELATED_MODES`.

    Raises
    ------
    ResultsError
        When the .partial file exists (and ``overwrite_partial`` is False),
        the folder is missing, ``path`` is a folder, or the inputs are
        inconsistent. Nothing is left behind in that case.

    Examples
    --------
    >>> with ResultsWriter("out.h5", cases=cases, ...) as w:  # doctest: +SKIP
    ...     w.write(batch)
    """

    def __init__(self, path, *, cases: Sequence[Case], output_names: Sequence[str],
                 output_units: Sequence[str], deck_sha256: str, deck_text: str,
                 deck_file: str, model_name: str, model_sha256: str, generated_by: str,
                 overwrite_partial: bool = False, journal: bool = True,
                 correlated: str = "all"):
        if correlated not in CORRELATED_MODES:
            raise ResultsError(f"results: correlated must be one of {', '.join(CORRELATED_MODES)}"
                               f", got {correlated!r}")
        self.correlated = correlated
        self.path = os.fspath(path)
        self.partial_path = self.path + ".partial"
        self._f: h5py.File | None = None
        cases = sorted(cases, key=lambda c: c.index)
        self._check_inputs(cases, output_names, output_units)
        self.n_cases = len(cases)
        self.output_names = tuple(str(s) for s in output_names)
        self.output_units = tuple(str(s) for s in output_units)
        self._ids = tuple(c.id for c in cases)
        self._init_correlated(cases)

        parent = Path(self.path).parent
        if not parent.is_dir():
            raise ResultsError(f"{self.path}: folder {parent} does not exist")
        if Path(self.path).is_dir():
            raise ResultsError(f"{self.path}: is a folder, cannot write results there")
        if os.path.lexists(self.partial_path) and not overwrite_partial:
            raise ResultsError(f"{self.partial_path}: exists (a run in progress or an "
                               f"interrupted one); remove it or overwrite it explicitly")
        try:
            # "x" makes creation exclusive: a concurrent run cannot share the file.
            self._f = h5py.File(self.partial_path, "w" if overwrite_partial else "x")
        except OSError as exc:
            raise ResultsError(f"{self.partial_path}: cannot create ({exc})") from exc
        self.journal_path = self.partial_path + ".journal"
        self._seq = 0
        try:
            self._init_file(cases, deck_sha256=deck_sha256, deck_text=deck_text,
                            deck_file=deck_file, model_name=model_name,
                            model_sha256=model_sha256, generated_by=generated_by)
            self._f.flush()
            if journal:
                _start_journal(self.journal_path, deck_sha256=deck_sha256,
                               model_sha256=model_sha256, ids=self._ids,
                               outputs=self.output_names)
        except BaseException:
            # The file is ours and half-initialised: it is useless for a resume.
            self._f.close()
            self._f = None
            os.unlink(self.partial_path)
            raise

    @staticmethod
    def _check_inputs(cases, output_names, output_units) -> None:
        if [c.index for c in cases] != list(range(len(cases))):
            raise ResultsError("results: case indices must be 0 .. ncase-1, each once")
        ids = [c.id for c in cases]
        if len(set(ids)) != len(ids):
            dup = next(i for i in ids if ids.count(i) > 1)
            raise ResultsError(f"results: case id '{dup}' is not unique")
        if len(output_names) != len(output_units):
            raise ResultsError(f"results: {len(output_names)} output names but "
                               f"{len(output_units)} units")

    def _init_file(self, cases, **attrs) -> None:
        f = self._f
        ncase, ny = self.n_cases, len(self.output_names)
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = np.int64(FORMAT_VERSION)
        f.attrs["generated_by"] = str(attrs["generated_by"])
        f.attrs["created"] = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
        for name in ("deck_sha256", "deck_text", "deck_file", "model_name", "model_sha256"):
            f.attrs[name] = str(attrs[name])
        f.attrs["n_cases"] = np.int64(ncase)
        f.attrs["complete"] = np.bool_(False)

        rows = [_case_row(c) for c in cases]
        g = f.create_group("cases")
        for name, kind in CASE_COLUMNS.items():
            if name == "status":
                data = _str_array(["pending"] * ncase)
            elif name in ("error", "warnings"):
                data = _str_array([""] * ncase)
            elif name in ("n_extrapolated", "n_frf", "n_unstable"):
                data = np.zeros(ncase, np.int64)
            elif kind == "str":
                data = _str_array(r[name] for r in rows)
            else:
                data = np.array([r[name] for r in rows], dtype=np.float64)
            g.create_dataset(name, data=data, dtype=_STR if kind == "str" else kind)

        o = f.create_group("outputs")
        o.create_dataset("name", data=_str_array(self.output_names), dtype=_STR)
        o.create_dataset("unit", data=_str_array(self.output_units), dtype=_STR)

        chunks = None
        if ncase and ny:
            chunks = (min(ncase, _CHUNK_ROWS, max(1, _CHUNK_BYTES // (8 * ny))), ny)
        r = f.create_group("results")
        for name, units in RESULT_UNITS.items():
            # The fill value makes every row NaN until written, without writing it.
            ds = r.create_dataset(name, shape=(ncase, ny), dtype="f8", chunks=chunks,
                                  fillvalue=np.nan)
            ds.attrs["units"] = units
        cont = np.array([c.index for c in cases if c.gust.kind == "continuous"], np.int64)
        if cont.size:
            g = f.create_group("covariance")
            g.create_dataset("case_index", data=cont)
            ds = g.create_dataset("value", shape=(cont.size, ny, ny), dtype="f8",
                                  chunks=(min(cont.size, max(1, _CHUNK_BYTES // (8 * ny * ny
                                                                             or 8))), ny, ny),
                                  fillvalue=np.nan)
            ds.attrs["units"] = "products of output units"
        if self.correlated == "all" and self._disc.size:
            _create_correlated(f, self._disc, ny, "all")

    def _init_correlated(self, cases) -> None:
        """The discrete cases (rows of /correlated) and the critical-case candidates."""
        self._disc = np.array([c.index for c in cases if c.gust.kind == "discrete"], np.int64)
        # gust axis (lateral gusts): critical cases are kept per axis
        self._direction = tuple(str(getattr(c.gust, "angle_deg", "")) for c in cases)
        self._candidates: dict = {}  # (direction, side, j) -> (limit value, index, max, min)

    def _require_open(self) -> h5py.File:
        if self._f is None:
            raise ResultsError(f"{self.partial_path}: the results writer is closed")
        return self._f

    def _check_batch(self, results: Sequence[CaseResult]) -> list[CaseResult]:
        batch = sorted(results, key=lambda r: r.index)
        ny = len(self.output_names)
        seen = set()
        for r in batch:
            if not (isinstance(r.index, int | np.integer) and 0 <= r.index < self.n_cases):
                raise ResultsError(f"{self.partial_path}: case index {r.index!r} out of "
                                   f"range 0 .. {self.n_cases - 1}")
            if r.index in seen:
                raise ResultsError(f"{self.partial_path}: case index {r.index} twice in "
                                   f"one batch")
            seen.add(r.index)
            if r.status not in STATUSES[:3]:
                raise ResultsError(f"{self.partial_path}: case '{self._ids[r.index]}': status "
                                   f"'{r.status}' is not one of ok, failed, unstable")
            for name in RESULT_UNITS:
                v = getattr(r, name)
                if v is None:
                    continue
                shape = np.shape(v)
                if shape != (ny,):
                    raise ResultsError(f"{self.partial_path}: case '{self._ids[r.index]}': "
                                       f"{name} has shape {shape}, expected ({ny},)")
            for name in ("correlated_max", "correlated_min"):
                v = getattr(r, name, None)
                if v is not None and np.shape(v) != (ny, ny):
                    raise ResultsError(f"{self.partial_path}: case '{self._ids[r.index]}': "
                                       f"{name} has shape {np.shape(v)}, expected ({ny}, {ny})")
            cov = getattr(r, "covariance", None)
            if cov is not None and np.shape(cov) != (ny, ny):
                raise ResultsError(f"{self.partial_path}: case '{self._ids[r.index]}': "
                                   f"covariance has shape {np.shape(cov)}, expected ({ny}, {ny})")
        return batch

    def write(self, results: Sequence[CaseResult]) -> None:
        """Store a batch of case results in their rows and flush the file.

        Rows are chosen by ``CaseResult.index``; the batch may be in any
        order and a row may be rewritten by a later batch. Arrays that are
        None stay NaN, and so do all arrays of a case whose status is not
        ``ok`` (a failed or unstable case never yields a valid load).

        Parameters
        ----------
        results : sequence of CaseResult
            Each array, when given, has shape (ny,).

        Raises
        ------
        ResultsError
            When the writer is closed or a result is inconsistent (index out
            of range or repeated, unknown status, wrong shape); the batch is
            then not written at all.
        """
        f = self._require_open()
        batch = self._check_batch(results)
        if not batch:
            return
        if getattr(self, "_journal_on", True) and os.path.isdir(self.journal_path):
            # the journal is what survives a kill in mid-write of the HDF5 file
            _journal_batch(self.journal_path, self._seq, batch, len(self.output_names))
            self._seq += 1
        ny = len(self.output_names)
        idx = np.array([r.index for r in batch], dtype=np.int64)
        blocks = {name: np.full((len(batch), ny), np.nan) for name in RESULT_UNITS}
        for i, r in enumerate(batch):
            if r.status != "ok":
                continue
            for name, block in blocks.items():
                v = getattr(r, name)
                if v is not None:
                    block[i] = np.asarray(v, dtype=np.float64)
        columns = {
            "status": _str_array(r.status for r in batch),
            "error": _str_array(r.error for r in batch),
            "warnings": _str_array("; ".join(r.warnings) for r in batch),
            "n_extrapolated": np.array([r.n_extrapolated for r in batch], np.int64),
            "n_frf": np.array([r.n_frf for r in batch], np.int64),
            "n_unstable": np.array([r.n_unstable for r in batch], np.int64),
        }
        # Contiguous runs of rows become slice writes (fast, unlike point selections).
        starts = np.concatenate(([0], np.flatnonzero(np.diff(idx) != 1) + 1, [len(idx)]))
        for a, b in zip(starts[:-1], starts[1:], strict=True):
            rows = slice(int(idx[a]), int(idx[b - 1]) + 1)
            for name, data in columns.items():
                f["cases"][name][rows] = data[a:b]
            for name, block in blocks.items():
                f["results"][name][rows] = block[a:b]
        for r in batch:
            if r.timeseries is not None and r.status == "ok":
                self._write_timeseries(f, r)
        self._write_covariance(f, batch)
        self._write_correlated(f, batch)
        f.flush()

    def _write_correlated(self, f: h5py.File, batch) -> None:
        with_values = [r for r in batch if r.status == "ok"
                       and getattr(r, "correlated_max", None) is not None]
        if self.correlated == "critical":
            for r in with_values:
                self._offer_candidate(r)
            return
        if "correlated" not in f:
            return
        rows = getattr(self, "_corr_rows", None)
        if rows is None:
            rows = self._corr_rows = {int(i): k for k, i in enumerate(self._disc)}
        ny = len(self.output_names)
        ks, mx, mn = [], [], []
        for r in batch:
            k = rows.get(r.index)
            if k is None:
                continue
            ok = r.status == "ok" and getattr(r, "correlated_max", None) is not None
            ks.append(k)
            mx.append(np.asarray(r.correlated_max, np.float64) if ok else np.full((ny, ny),
                                                                                   np.nan))
            mn.append(np.asarray(r.correlated_min, np.float64) if ok else np.full((ny, ny),
                                                                                   np.nan))
        if not ks:
            return
        order = np.argsort(ks, kind="stable")
        ks = np.asarray(ks)[order]
        mx, mn = np.asarray(mx)[order], np.asarray(mn)[order]
        g = f["correlated"]
        # contiguous rows as slab writes
        starts = np.concatenate(([0], np.flatnonzero(np.diff(ks) != 1) + 1, [len(ks)]))
        for a, b in zip(starts[:-1], starts[1:], strict=True):
            rows_ = slice(int(ks[a]), int(ks[b - 1]) + 1)
            g["max"][rows_] = mx[a:b]
            g["min"][rows_] = mn[a:b]

    def _offer_candidate(self, r) -> None:
        """Keep ``r``'s correlated values where it is the most critical discrete case so far."""
        d = self._direction[r.index]
        for side, lim, better in (("max", r.limit_max, np.greater), ("min", r.limit_min,
                                                                        np.less)):
            if lim is None:
                continue
            for j, v in enumerate(np.asarray(lim, np.float64)):
                if not np.isfinite(v):
                    continue
                key = (d, side, j)
                old = self._candidates.get(key)
                # ties keep the earlier case (deck order), as the envelope does
                if old is None or better(v, old[0]) or (v == old[0] and r.index < old[1]):
                    self._candidates[key] = (v, r.index, r.correlated_max, r.correlated_min)

    def _store_critical_correlated(self, f: h5py.File) -> None:
        if self.correlated != "critical" or not self._candidates:
            return
        chosen = {}
        for _v, i, mx, mn in self._candidates.values():
            chosen[i] = (mx, mn)
        idx = np.array(sorted(chosen), np.int64)
        g = _create_correlated(f, idx, len(self.output_names), "critical")
        g["max"][...] = np.array([chosen[i][0] for i in idx], np.float64)
        g["min"][...] = np.array([chosen[i][1] for i in idx], np.float64)

    def _write_covariance(self, f: h5py.File, batch) -> None:
        if "covariance" not in f:
            return
        rows = getattr(self, "_cov_rows", None)
        if rows is None:
            idx = f["covariance"]["case_index"][()]
            rows = self._cov_rows = {int(i): k for k, i in enumerate(idx)}
        ny = len(self.output_names)
        ds = f["covariance"]["value"]
        for r in batch:
            k = rows.get(r.index)
            if k is None:
                continue
            cov = getattr(r, "covariance", None)
            ok = r.status == "ok" and cov is not None
            ds[k] = np.asarray(cov, np.float64) if ok else np.full((ny, ny), np.nan)

    def _write_timeseries(self, f: h5py.File, r: CaseResult) -> None:
        ts = r.timeseries
        g = f.require_group("timeseries")
        name = f"{r.index:07d}"
        if name in g:
            del g[name]
        c = g.create_group(name)
        c.attrs["id"] = self._ids[r.index]
        c.attrs["kind"] = ts["kind"]
        y = np.asarray(ts["y"], np.float64)
        c.create_dataset("t" if ts["kind"] == "time" else "frequency_hz",
                         data=np.asarray(ts["x"], np.float64), compression="gzip")
        c.create_dataset("y", data=y, chunks=(min(y.shape[0], 4096), max(y.shape[1], 1)),
                         compression="gzip", shuffle=True)
        c.create_dataset("outputs", data=_str_array(ts["outputs"]), dtype=_STR)
        c.create_dataset("units", data=_str_array(ts["units"]), dtype=_STR)

    @classmethod
    def resume(cls, path, *, cases: Sequence[Case], deck_sha256: str,
               model_sha256: str, rebuild: dict | None = None
               ) -> tuple[ResultsWriter, frozenset[int]]:
        """Reopen the ``.partial`` file of an interrupted run.

        With ``rebuild`` (the constructor's other keyword arguments) and a
        journal next to the file, the .partial file is written anew from the
        journal (each batch of which was stored atomically before the HDF5
        write), so a kill in the middle of an HDF5 write loses nothing. Without
        a journal the .partial file itself is reopened.

        Parameters
        ----------
        path : str or Path
            The final results path (the writer opens ``path + '.partial'``).
        cases : sequence of Case
            The deck's cases; their ids must match the file's.
        deck_sha256, model_sha256 : str
            Must equal the file's: a results file made from another deck or
            model is refused.

        Returns
        -------
        writer : ResultsWriter
        done : frozenset of int
            Indices of the cases already written (status not ``pending``).

        Raises
        ------
        ResultsError
            No .partial file, a foreign or newer file, a different deck or model,
            or a file held open by another run.
        """
        journal = os.fspath(path) + ".partial.journal"
        if rebuild is not None and os.path.isdir(journal):
            return cls._rebuild(path, journal, cases=cases, deck_sha256=deck_sha256,
                                model_sha256=model_sha256, **rebuild)
        self = cls.__new__(cls)
        self.path = os.fspath(path)
        self.partial_path = self.path + ".partial"
        self.journal_path = self.partial_path + ".journal"
        self._seq = 0
        self._journal_on = False
        self._f = None
        if not os.path.exists(self.partial_path):
            raise ResultsError(f"{self.partial_path}: nothing to resume (no interrupted run)")
        try:
            f = h5py.File(self.partial_path, "r+")
        except OSError as exc:
            raise ResultsError(f"{self.partial_path}: cannot reopen (in use by another run, or "
                               f"damaged: {exc})") from exc
        try:
            if _format_of(f) != FORMAT:
                raise ResultsError(f"{self.partial_path}: not a gustloads results file")
            version = int(_native(f.attrs.get("format_version", 0)))
            if version > FORMAT_VERSION:
                raise ResultsError(f"{self.partial_path}: written by a newer gustloads "
                                   f"(format_version {version}, this reads {FORMAT_VERSION})")
            for name, want in (("deck_sha256", deck_sha256), ("model_sha256", model_sha256)):
                have = str(_native(f.attrs.get(name, "")))
                if have != want:
                    what = name.split("_")[0]
                    raise ResultsError(f"{self.partial_path}: made from a different {what} "
                                       f"({name} {have[:12]}... != {want[:12]}...); "
                                       f"refusing to resume")
            ids = [_native(v) for v in f["cases"]["id"][()]]
            cases = sorted(cases, key=lambda c: c.index)
            if ids != [c.id for c in cases]:
                raise ResultsError(f"{self.partial_path}: its cases differ from the deck's")
            status = [_native(v) for v in f["cases"]["status"][()]]
            self.n_cases = len(ids)
            self.output_names = tuple(_native(v) for v in f["outputs"]["name"][()])
            self.output_units = tuple(_native(v) for v in f["outputs"]["unit"][()])
            self._ids = tuple(ids)
            self._init_correlated(cases)
            if "correlated" in f and f["correlated"].attrs.get("kept") == "critical":
                self.correlated = "critical"
            elif "correlated" not in f and self._disc.size:
                # critical mode (group written at finish); the candidates of the batches
                # before the interruption are lost without a journal
                self.correlated = "critical"
            else:
                self.correlated = "all"
        except (KeyError, OSError, RuntimeError, TypeError, ValueError) as exc:
            f.close()  # e.g. a heap left inconsistent by a kill in mid-write
            raise ResultsError(f"{self.partial_path}: damaged, cannot resume "
                               f"({type(exc).__name__}: {exc}); remove it and run again") from exc
        except BaseException:
            f.close()
            raise
        self._f = f
        return self, frozenset(i for i, st in enumerate(status) if st != "pending")

    @classmethod
    def _rebuild(cls, path, journal, *, cases, deck_sha256, model_sha256, **kw):
        head = _read_journal_header(journal)
        part = os.fspath(path) + ".partial"
        cases = sorted(cases, key=lambda c: c.index)
        ids = [c.id for c in cases]
        for name, want in (("deck_sha256", deck_sha256), ("model_sha256", model_sha256)):
            if head.get(name) != want:
                what = name.split("_")[0]
                raise ResultsError(f"{part}: made from a different {what} ({name} "
                                   f"{str(head.get(name))[:12]}... != {want[:12]}...); "
                                   f"refusing to resume")
        if head.get("ids_sha256") != _ids_hash(ids):
            raise ResultsError(f"{part}: its cases differ from the deck's; refusing to resume")
        if list(head.get("outputs", [])) != list(kw.get("output_names", [])):
            raise ResultsError(f"{part}: its outputs differ from the model's")
        batches = _read_journal(journal, len(kw["output_names"]))
        self = cls(path, cases=cases, deck_sha256=deck_sha256, model_sha256=model_sha256,
                   overwrite_partial=True, journal=False, **kw)
        self._journal_on = False
        done = set()
        for batch in batches:
            self.write(batch)
            done.update(r.index for r in batch)
        self._journal_on = True
        self._seq = len(batches)
        return self, frozenset(done)

    def finish(self) -> None:
        """Mark the file complete, close it and rename it to ``path``.

        Raises
        ------
        ResultsError
            When the writer is already closed or the rename fails (the
            .partial file is then kept).
        """
        f = self._require_open()
        self._store_critical_correlated(f)
        f.attrs["complete"] = np.bool_(True)
        f.attrs["content_sha256"] = content_checksum(f)
        f.close()
        self._f = None
        try:
            _fsync(self.partial_path)
            os.replace(self.partial_path, self.path)
        except OSError as exc:
            raise ResultsError(f"{self.path}: cannot move {self.partial_path} into place "
                               f"({exc})") from exc
        shutil.rmtree(getattr(self, "journal_path", self.partial_path + ".journal"),
                      ignore_errors=True)

    def abort(self) -> None:
        """Close the file and keep ``path + '.partial'`` for inspection; idempotent."""
        if self._f is not None:
            self._f.close()
            self._f = None

    @property
    def closed(self) -> bool:
        return self._f is None

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        if self._f is not None:
            if exc_type is None:
                self.finish()
            else:
                self.abort()
        return False


# --------------------------------------------------------------------------- read

@dataclass(frozen=True)
class Results:
    """A results file in memory (arrays read-only).

    Attributes
    ----------
    attrs : dict
        Root attributes as Python values (str, int, bool).
    cases : dict of str to ndarray, each shape (ncase,)
        The /cases columns; strings as numpy str arrays.
    output_names, output_units : tuple of str, length ny
    results : dict of str to ndarray, each shape (ncase, ny), float64
        The /results datasets, NaN where not applicable or not computed.
    path : str
        The file read.
    covariance_index : ndarray, shape (nc,), int64
        Indices of the continuous cases (empty without any).
    covariance : ndarray, shape (nc, ny, ny), float64
        Their output covariances (NaN unless ok), products of output units.
    correlated_index : ndarray, shape (nd,), int64
        Discrete cases with correlated values (empty without /correlated).
    correlated_max, correlated_min : ndarray, shape (nd, ny, ny), float64, or None
        Row j: every output's incremental value at output j's peak-max
        (peak-min) instant.
    """

    attrs: dict
    cases: dict
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    results: dict
    path: str = field(default="")
    covariance_index: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    covariance: np.ndarray | None = None
    correlated_index: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    correlated_max: np.ndarray | None = None
    correlated_min: np.ndarray | None = None

    def correlated_of(self, index: int) -> tuple[np.ndarray, np.ndarray] | None:
        """(at_max, at_min), each (ny, ny), of discrete case ``index``, or None (not kept)."""
        if self.correlated_max is None:
            return None
        k = np.searchsorted(self.correlated_index, index)
        if k >= self.correlated_index.size or self.correlated_index[k] != index:
            return None
        return self.correlated_max[k], self.correlated_min[k]

    def covariance_of(self, index: int) -> np.ndarray | None:
        """The (ny, ny) output covariance of case ``index``, or None (not continuous)."""
        k = np.flatnonzero(self.covariance_index == index)
        return None if k.size == 0 or self.covariance is None else self.covariance[k[0]]

    @property
    def n_cases(self) -> int:
        return int(self.attrs["n_cases"])

    @property
    def complete(self) -> bool:
        return bool(self.attrs["complete"])


def _ids_hash(ids) -> str:
    return hashlib.sha256("\n".join(ids).encode()).hexdigest()


def _start_journal(journal: str, *, deck_sha256, model_sha256, ids, outputs) -> None:
    """Create the journal folder and its header (sha256 of deck and model, ids, outputs)."""
    if os.path.lexists(journal):
        shutil.rmtree(journal, ignore_errors=True)
    os.makedirs(journal)
    head = {"format": "gustloads-journal", "version": 1, "deck_sha256": deck_sha256,
            "model_sha256": model_sha256, "ids_sha256": _ids_hash(ids),
            "outputs": list(outputs)}
    tmp = os.path.join(journal, ".header.tmp")
    with open(tmp, "w") as fh:
        json.dump(head, fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, os.path.join(journal, "header.json"))


def _read_journal_header(journal: str) -> dict:
    try:
        with open(os.path.join(journal, "header.json")) as fh:
            head = json.load(fh)
    except (OSError, ValueError) as exc:
        raise ResultsError(f"{journal}: unreadable journal header ({exc})") from exc
    if head.get("format") != "gustloads-journal":
        raise ResultsError(f"{journal}: not a gustloads journal")
    return head


def _journal_batch(journal: str, seq: int, batch, ny: int) -> None:
    """Store one batch atomically (temporary file, fsync, rename): numbers exactly as given."""
    k = len(batch)
    arrays = {"index": np.array([r.index for r in batch], np.int64),
              "status": np.array([r.status for r in batch], dtype=np.str_),
              "error": np.array([r.error for r in batch], dtype=np.str_),
              "warnings": np.array(["\x1f".join(r.warnings) for r in batch], dtype=np.str_),
              "n_extrapolated": np.array([r.n_extrapolated for r in batch], np.int64),
              "n_frf": np.array([r.n_frf for r in batch], np.int64),
              "n_unstable": np.array([r.n_unstable for r in batch], np.int64)}
    for name in RESULT_UNITS:
        block = np.full((k, ny), np.nan)
        for i, r in enumerate(batch):
            v = getattr(r, name)
            if v is not None:
                block[i] = np.asarray(v, np.float64)
        arrays[name] = block
    for i, r in enumerate(batch):
        if getattr(r, "covariance", None) is not None:
            arrays[f"cov{i}"] = np.asarray(r.covariance, np.float64)
        if getattr(r, "correlated_max", None) is not None:
            arrays[f"cmx{i}"] = np.asarray(r.correlated_max, np.float64)
            arrays[f"cmn{i}"] = np.asarray(r.correlated_min, np.float64)
        ts = r.timeseries
        if ts is not None:
            arrays[f"ts{i}_x"] = np.asarray(ts["x"], np.float64)
            arrays[f"ts{i}_y"] = np.asarray(ts["y"], np.float64)
            arrays[f"ts{i}_meta"] = np.array([ts["kind"], "\x1f".join(ts["outputs"]),
                                              "\x1f".join(ts["units"])], dtype=np.str_)
    tmp = os.path.join(journal, f".{seq:08d}.tmp.npz")
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, os.path.join(journal, f"{seq:08d}.npz"))


def _read_journal(journal: str, ny: int) -> list:
    """The journal's batches as lists of CaseResult, in write order."""
    out = []
    names = sorted(n for n in os.listdir(journal) if n.endswith(".npz") and n[0] != ".")
    for n in names:
        try:
            with np.load(os.path.join(journal, n), allow_pickle=False) as z:
                d = {k: z[k] for k in z.files}
        except Exception as exc:
            raise ResultsError(f"{journal}/{n}: unreadable journal record ({exc})") from exc
        batch = []
        for i in range(d["index"].size):
            ts = None
            if f"ts{i}_x" in d:
                kind, outs, units = (str(v) for v in d[f"ts{i}_meta"])
                ts = {"kind": kind, "x": d[f"ts{i}_x"], "y": d[f"ts{i}_y"],
                      "outputs": outs.split("\x1f"), "units": units.split("\x1f")}
            w = str(d["warnings"][i])
            extra = ({"correlated_max": d[f"cmx{i}"], "correlated_min": d[f"cmn{i}"]}
                     if f"cmx{i}" in d else {})
            batch.append(CaseResult(**extra,
                index=int(d["index"][i]), status=str(d["status"][i]), error=str(d["error"][i]),
                warnings=tuple(w.split("\x1f")) if w else (),
                n_extrapolated=int(d["n_extrapolated"][i]), n_frf=int(d["n_frf"][i]),
                n_unstable=int(d["n_unstable"][i]), timeseries=ts,
                covariance=d.get(f"cov{i}"), **{name: d[name][i] for name in RESULT_UNITS}))
        out.append(batch)
    return out


def content_checksum(f: h5py.File) -> str:
    """sha256 over /cases, /outputs, /results, /covariance and /correlated (names, shapes,
    bytes, sorted).

    Stored as the root attribute ``content_sha256`` when a run finishes;
    ``gustloads info --verify`` recomputes it.
    """
    h = hashlib.sha256()
    for group in ("cases", "outputs", "results", "covariance", "correlated", "envelope"):
        if group not in f:
            continue
        if group == "envelope" and not bool(f[group].attrs.get("checksummed", False)):
            continue  # stored by an older gustloads, outside the checksum
        for name in sorted(f[group]):
            ds = f[group][name]
            data = ds[()]
            h.update(f"{group}/{name}{ds.shape}".encode())
            if data.dtype.kind == "O":
                for v in data:
                    h.update(v if isinstance(v, bytes) else str(v).encode())
                    h.update(b"\0")
            else:
                h.update(np.ascontiguousarray(data).tobytes())
    return h.hexdigest()


def verify(path) -> tuple[bool, str]:
    """Recompute a finished results file's content checksum.

    Returns
    -------
    ok : bool
    message : str
    """
    with _open(path) as f:
        stored = _native(f.attrs.get("content_sha256", ""))
        if not stored:
            return False, f"{path}: no content checksum (an unfinished run, or an older file)"
        now = content_checksum(f)
    if now != stored:
        return False, (f"{path}: content checksum MISMATCH (stored {stored[:16]}..., "
                       f"now {now[:16]}...)")
    return True, f"{path}: content checksum ok ({now[:16]}...)"


def _native(v):
    if isinstance(v, bytes | np.bytes_):
        return v.decode("utf-8", errors="replace")
    if isinstance(v, np.generic):
        return v.item()
    return v


def _open(path) -> h5py.File:
    return open_hdf5(path, ResultsError, noun="file", cannot_read="cannot read",
                     kind="a gustloads file")


def _format_of(f: h5py.File):
    v = _native(f.attrs.get("format"))
    return v if isinstance(v, str) else None


def open_file_kind(path) -> str:
    """Tell a model file from a results file by the root ``format`` attribute.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    str
        ``"model"`` or ``"results"``.

    Raises
    ------
    ResultsError
        When the file is missing, not HDF5 or neither kind (names the file).
    """
    with _open(path) as f:
        fmt = _format_of(f)
    if fmt == MODEL_FORMAT:
        return "model"
    if fmt == FORMAT:
        return "results"
    found = "no root attribute 'format'" if fmt is None else f"format '{fmt}'"
    raise ResultsError(f"{path}: not a gustloads model or results file ({found})")


_MAX_UNBACKED_BYTES = 64 << 20
"""/cases and /outputs are written whole when a file is created: one that declares far more
than it stores (beyond deflate's ~1032x) is damaged or hostile, and is not read into memory."""


def _dataset(f: h5py.File, path, name: str, shape: tuple, kind: str | None = None,
             backed: bool = False) -> np.ndarray:
    obj = f.get(name)
    if not isinstance(obj, h5py.Dataset):
        raise ResultsError(f"{path}: missing dataset {name}")
    if obj.shape != shape:
        raise ResultsError(f"{path}: {name}: expected shape {shape}, got {obj.shape}")
    if obj.is_virtual or obj.external:
        raise ResultsError(f"{path}: {name}: data stored in other files (virtual or external "
                           f"dataset); a results file must be self-contained")
    is_str = h5py.check_string_dtype(obj.dtype) is not None
    if kind == "str" and not is_str:
        raise ResultsError(f"{path}: {name}: expected strings, got dtype {obj.dtype}")
    if kind == "num" and (is_str or not np.issubdtype(obj.dtype, np.number)):
        got = "strings" if is_str else f"dtype {obj.dtype}"
        raise ResultsError(f"{path}: {name}: expected numbers, got {got}")
    declared, stored = obj.size * obj.dtype.itemsize, obj.id.get_storage_size()
    if backed and declared > _MAX_UNBACKED_BYTES + 2048 * stored:
        raise ResultsError(f"{path}: {name}: declares shape {obj.shape} ({declared} bytes) but "
                           f"the file stores {stored} bytes of it (damaged or hostile file)")
    if is_str:
        a = obj.asstr()[()].astype(str) if obj.size else np.zeros(shape, dtype=str)
    else:
        a = np.asarray(obj[()])
    a.setflags(write=False)
    return a


def _case_index(f: h5py.File, path, group: str, ncase: int, increasing: bool = False
                ) -> np.ndarray:
    """``/<group>/case_index``: 1-D int64 rows of /cases (increasing, if asked)."""
    ids_ds = f.get(f"/{group}/case_index")
    if not isinstance(ids_ds, h5py.Dataset) or ids_ds.ndim != 1:
        raise ResultsError(f"{path}: missing dataset /{group}/case_index (1-D)")
    idx = _dataset(f, path, f"/{group}/case_index", ids_ds.shape, "num").astype(np.int64)
    if np.any((idx < 0) | (idx >= ncase)):
        raise ResultsError(f"{path}: /{group}/case_index: indices outside 0 .. {ncase - 1}")
    if increasing and np.any(np.diff(idx) <= 0):
        raise ResultsError(f"{path}: /{group}/case_index: expected increasing indices")
    return idx


def read_results(path) -> Results:
    """Read a results file (complete, or a .partial one) into memory.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Results

    Raises
    ------
    ResultsError
        Naming the file: missing, not HDF5, foreign (e.g. a model file),
        written by a newer format_version, a missing/misshaped dataset or one
        of the wrong kind, or HDF5 damage.
    """
    try:
        return _read_results(path)
    except ResultsError:
        raise
    except (KeyError, OSError, RuntimeError, TypeError, ValueError, MemoryError) as exc:
        # HDF5 damage the checks did not foresee (a link loop ...): still one clean refusal
        raise ResultsError(f"{path}: damaged or unreadable results file "
                           f"({type(exc).__name__}: {exc})") from exc


def _read_results(path) -> Results:
    """:func:`read_results` without its net for unforeseen HDF5 errors."""
    with _open(path) as f:
        fmt = _format_of(f)
        if fmt != FORMAT:
            what = "a gustloads model file" if fmt == MODEL_FORMAT else (
                "no root attribute 'format'" if fmt is None else f"format '{fmt}'")
            raise ResultsError(f"{path}: not a gustloads results file ({what})")
        attrs = {k: _native(v) for k, v in f.attrs.items()}
        version = attrs.get("format_version")
        if not isinstance(version, int) or isinstance(version, bool):
            raise ResultsError(f"{path}: @format_version: expected an integer, got {version!r}")
        if version > FORMAT_VERSION:
            raise ResultsError(f"{path}: written by a newer gustloads (format_version "
                               f"{version}, this reads {FORMAT_VERSION})")
        missing = [a for a in ROOT_ATTRS if a not in attrs]
        if missing:
            raise ResultsError(f"{path}: missing attribute @{missing[0]}")
        ncase = attrs["n_cases"]
        if not isinstance(ncase, int) or isinstance(ncase, bool) or ncase < 0:
            raise ResultsError(f"{path}: @n_cases: expected an integer >= 0, got {ncase!r}")
        name_ds = f.get("/outputs/name")
        if not isinstance(name_ds, h5py.Dataset) or name_ds.ndim != 1:
            raise ResultsError(f"{path}: missing dataset /outputs/name (1-D)")
        ny = name_ds.shape[0]
        names = _dataset(f, path, "/outputs/name", (ny,), "str", backed=True)
        units = _dataset(f, path, "/outputs/unit", (ny,), "str", backed=True)
        # Columns and results beyond the version-1 set are read too (fields may be added).
        present = set(f.get("cases", {}))
        col_names = [n for n in CASE_COLUMNS if n in present or n not in ADDED_CASE_COLUMNS]
        col_names += [n for n in present if n not in CASE_COLUMNS]
        kinds = {n: "str" if k == "str" else "num" for n, k in CASE_COLUMNS.items()}
        cases = {n: _dataset(f, path, f"/cases/{n}", (ncase,), kinds.get(n), backed=True)
                 for n in col_names}
        present = set(f.get("results", {}))
        res_names = [n for n in RESULT_UNITS if n in present or n not in ADDED_RESULTS]
        res_names += [n for n in present if n not in RESULT_UNITS]
        results = {n: _dataset(f, path, f"/results/{n}", (ncase, ny), "num") for n in res_names}
        cov_index, cov = np.zeros(0, np.int64), None
        if "covariance" in f:  # added to format_version 1 later: optional
            cov_index = _case_index(f, path, "covariance", ncase)
            cov = _dataset(f, path, "/covariance/value", (cov_index.size, ny, ny), "num")
        corr_index, corr = np.zeros(0, np.int64), (None, None)
        if "correlated" in f:  # added to format_version 1 later: optional
            corr_index = _case_index(f, path, "correlated", ncase, increasing=True)
            corr = tuple(_dataset(f, path, f"/correlated/{n}", (corr_index.size, ny, ny), "num")
                         for n in ("max", "min"))
    return Results(attrs=attrs, cases=cases, output_names=tuple(str(s) for s in names),
                   output_units=tuple(str(s) for s in units), results=results,
                   path=os.fspath(path), covariance_index=cov_index, covariance=cov,
                   correlated_index=corr_index, correlated_max=corr[0], correlated_min=corr[1])


# --------------------------------------------------------------------------- summary

def read_timeseries(path, index: int) -> dict | None:
    """The kept time history or response PSD of case ``index`` (``/timeseries/{index:07d}``).

    Returns
    -------
    dict or None
        ``kind`` ("time" or "psd"), ``x`` (t in s, or frequency in Hz, shape (n,)),
        ``y`` (shape (n, nkept)), ``outputs`` and ``units`` (lists of str); None when
        the case kept none.
    """
    with _open(path) as f:
        g = f.get(f"timeseries/{int(index):07d}")
        if g is None:
            return None
        kind = _native(g.attrs.get("kind"))
        return {"kind": kind, "x": g["t" if kind == "time" else "frequency_hz"][()],
                "y": g["y"][()],
                "outputs": [_native(v) if isinstance(v, bytes) else str(v)
                            for v in g["outputs"][()]],
                "units": [_native(v) if isinstance(v, bytes) else str(v)
                          for v in g["units"][()]]}


def write_envelope(path, *, max, min, max_case, min_case, max_correlated=None,
                   min_correlated=None) -> None:
    """Write ``/envelope`` into a complete results file (replacing one there).

    Parameters
    ----------
    path : str
    max, min : ndarray, shape (ny,)
        Extreme total loads, output units.
    max_case, min_case : sequence of str, length ny
        The critical case ids.
    max_correlated, min_correlated : ndarray, shape (ny, ny), optional
        The loads that go with each critical value.

    Raises
    ------
    ResultsError
        The run is not complete, or the file cannot be written.
    """
    r = read_results(path)
    if not r.complete:
        raise ResultsError(f"{path}: the run is not complete; finish it (--resume) first")
    try:
        with h5py.File(path, "r+") as f:
            if "envelope" in f:
                del f["envelope"]
            g = f.create_group("envelope")
            g.attrs["source"] = "limit_max / limit_min of ok cases"
            g.create_dataset("max", data=max)
            g.create_dataset("min", data=min)
            g.create_dataset("max_case", data=np.array(max_case, dtype=object), dtype=_STR)
            g.create_dataset("min_case", data=np.array(min_case, dtype=object), dtype=_STR)
            if max_correlated is not None:
                g.create_dataset("max_correlated", data=max_correlated)
                g.create_dataset("min_correlated", data=min_correlated)
            # the checksum now covers what was stored (groups marked so; older files' are not)
            g.attrs["checksummed"] = np.bool_(True)
            f.attrs["content_sha256"] = content_checksum(f)
    except OSError as exc:
        raise ResultsError(f"{path}: cannot write the envelope ({exc})") from exc


def _extreme(values: np.ndarray, ids: np.ndarray, mask: np.ndarray, largest: bool) -> str:
    """``'value (case id)'`` of the largest/smallest finite value among ``mask``, or '-'."""
    ok = mask & np.isfinite(values)
    if not ok.any():
        return "-"
    rows = np.flatnonzero(ok)
    pick = rows[np.argmax(values[rows]) if largest else np.argmin(values[rows])]
    return f"{values[pick]:.6g} ({ids[pick]})"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], indent: str) -> list[str]:
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]

    def fmt(row):
        return (indent + "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True))).rstrip()

    return [fmt(header), *(fmt(r) for r in rows)]


def summarize(path) -> str:
    """A multi-line human summary of a results file (for ``gustloads info``).

    Shows format and version, completeness, provenance (generated_by,
    created, deck, model), the number of cases by status and, per output
    with its unit, max(peak_max) and min(peak_min) over ``ok`` discrete
    cases and max(rms) over ``ok`` continuous cases, each with its case id;
    then the cases with warnings, by kind (:mod:`gustloads.warnsummary`).

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    str
        Lines joined by newlines, no trailing newline.

    Raises
    ------
    ResultsError
        As :func:`read_results`.
    """
    r = read_results(path)
    a, c = r.attrs, r.cases
    status = c["status"]
    counts = ", ".join(f"{s} {int(np.sum(status == s))}" for s in STATUSES)
    others = sorted(set(status.tolist()) - set(STATUSES))
    if others:
        counts += ", " + ", ".join(f"{s} {int(np.sum(status == s))}" for s in others)
    lines = [
        f"results file: {path}",
        f"format: {a['format']} (format_version {a['format_version']})",
        "complete: " + ("yes" if r.complete else "no (run interrupted or still running)"),
        f"generated by: {a['generated_by']}",
        f"created: {a['created']}",
        f"deck: {a['deck_file']} (sha256 {a['deck_sha256']})",
        f"model: {a['model_name']} (sha256 {a['model_sha256']})",
        f"cases: {r.n_cases} ({counts})",
        f"outputs: {len(r.output_names)}",
    ]
    ok = status == "ok"
    discrete = ok & (c["gust_kind"] == "discrete")
    continuous = ok & (c["gust_kind"] == "continuous")
    rows = []
    for j, (name, unit) in enumerate(zip(r.output_names, r.output_units, strict=True)):
        rows.append([name, unit,
                     _extreme(r.results["peak_max"][:, j], c["id"], discrete, True),
                     _extreme(r.results["peak_min"][:, j], c["id"], discrete, False),
                     _extreme(r.results["rms"][:, j], c["id"], continuous, True)])
    if rows:
        lines.append("  loads below are incremental (no 1-g load; `gustloads envelope` gives "
                     "totals)")
        lines += _table(["output", "unit", "max peak_max incr. (case)",
                         "min peak_min incr. (case)", "max rms incr. (case)"], rows, indent="  ")
    from gustloads.warnsummary import results_warnings

    lines += results_warnings(r).lines()
    return "\n".join(lines)
