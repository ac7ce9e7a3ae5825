"""The HDF5 results file, format_version 1 (contract: ``docs/results-format.md``).

:class:`ResultsWriter` creates ``OUT.partial``, fills it batch by batch and
renames it to ``OUT`` only in :meth:`ResultsWriter.finish`, so an existing
``OUT`` survives any failed or interrupted run. :func:`read_results` loads a
file (complete or partial) into a :class:`Results`, :func:`summarize` formats
it for ``gustloads info`` and :func:`open_file_kind` tells model files from
results files.
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import fcntl
import functools
import hashlib
import json
import math
import os
import re
import shutil
import sys
import threading
import time
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import h5py
import numpy as np

from gustloads.atomic import fsync, replacing
from gustloads.bounded import BoundExceeded, run_bounded
from gustloads.codeid import code_sha256 as this_code
from gustloads.errors import ResultsError
from gustloads.exits import end_process
from gustloads.inplace import Rows, block_crc, correlated_block
from gustloads.jobs import Case, CaseResult, ResultColumns, case_columns, result_columns
from gustloads.model.hdf5 import open_hdf5
from gustloads.warnsummary import join_warnings

FORMAT = "gustloads-results"
FORMAT_VERSION = 1
MODEL_FORMAT = "gustloads-model"

STATUSES = ("ok", "failed", "unstable", "pending")
"""Values of /cases/status; workers report the first three."""
UNWRITTEN = ""
"""/cases/status of a case not written yet in a file being written (HDF5's fill): read as
"pending" (:func:`read_results`); a kept unfinished file has "pending" written there."""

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
_ROWS_BLOCK = 65536
"""Cases whose /cases rows are built at a time when a file is created."""
_CORR_CHUNK_BYTES = 128 << 10
_CHUNK_BYTES = 4 << 20  # keep a chunk near the HDF5 cache size even for very many outputs

_DRIFT_PREFIX = "rigid-body drift: outputs "
"""How the solvers' warnings name outputs that drift (no finite peak or rms, by design)."""
_LOAD_ARRAYS = {"discrete": ("peak_max", "peak_min", "limit_max", "limit_min"),
                "continuous": ("rms", "limit_max", "limit_min")}
"""The loads of an ok case by gust kind, which must be finite outside drifting outputs
(the other kind's columns are NaN by definition)."""

_KEPT_STRING_CASES = 200_000
"""Up to this many cases the writer keeps its own copy of the /cases strings, so that
:meth:`ResultsWriter.finish` hashes them without reading them back through HDF5."""

_STAGE_BYTES = 64 << 20
"""Rows staged in memory beyond whole chunks are written out past this size."""

_STR = h5py.string_dtype("utf-8")

CORRELATED_MODES = ("all", "critical")
"""Which discrete cases keep their correlated values in /correlated: every one, or only
those critical for an output (largest ``limit_max``, smallest ``limit_min`` of the
discrete cases, per output and gust direction)."""


_CONTIGUOUS_BYTES = 256 << 20
"""A new file's float datasets (/results, /covariance, /correlated) are contiguous when
they come to at most this much in all: a batch's rows then go in place, with no chunk
index for HDF5 to update at every flush (a chunked /correlated's flushes were 0.17 s of
CPU in the CS-25 run's writing, 108 MiB); HDF5 fills /results and /covariance with NaN
once, when first written, and /correlated is written in place, unfilled
(:mod:`gustloads.inplace`). Larger files keep chunks, so that only the chunks written take
room and time."""


def _float_bytes(ncase: int, ny: int, n_correlated: int, n_covariance: int) -> int:
    """Bytes of a file's /results, /correlated and /covariance datasets."""
    return 8 * ny * (ncase * len(RESULT_UNITS) + ny * (2 * n_correlated + n_covariance))


def _create_correlated(f: h5py.File, index: np.ndarray, ny: int, kept: str,
                       contiguous: bool = False) -> h5py.Group:
    """Create the /correlated group: case_index (nd,), max and min (nd, ny, ny), NaN-filled.

    ``contiguous``: one contiguous extent each (see :data:`_CONTIGUOUS_BYTES`), else chunks.
    """
    g = f.create_group("correlated")
    g.attrs["kept"] = kept
    g.create_dataset("case_index", data=np.asarray(index, np.int64))
    nd = int(index.size)
    # small chunks: a batch writes a few rows, and a chunk larger than HDF5's 1 MiB cache
    # would be read and rewritten whole on every write
    chunk = None if contiguous or not nd else (
        max(1, min(nd, _CORR_CHUNK_BYTES // (8 * ny * ny or 8))), ny, ny)
    extra = {}
    if chunk is None and kept == "all" and nd and ny:
        # one extent placed now and never filled: every row is written once, in place
        # (:class:`gustloads.inplace.Rows`; HDF5 would write the NaN fill over all of it
        # at the first write)
        dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
        dcpl.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
        extra = dict(dcpl=dcpl, fill_time="never")
    for name in ("max", "min"):
        ds = g.create_dataset(name, shape=(nd, ny, ny), dtype="f8", chunks=chunk,
                              fillvalue=np.nan, **extra)
        ds.attrs["units"] = "output units"
    return g


def _slab_rows(ncase: int, ny: int) -> int:
    """Rows of a /results chunk, and of a slab the writer stages (about 4 MiB at most)."""
    return max(1, min(ncase, _CHUNK_ROWS, max(1, _CHUNK_BYTES // (8 * max(ny, 1)))))


def _each_joined(warnings, join) -> list[str]:
    """Return ``join(w)`` of each case's warnings, each distinct tuple joined once.

    A group's cases share their warnings (the same few texts for a hundred cases), as the
    same tuple objects (:func:`gustloads.runner.executors._warnings_of`): looked up by
    identity, not by hashing each tuple's texts again (``warnings`` keeps them alive).
    """
    done: dict = {}
    out = []
    for w in warnings:
        text = done.get(id(w))
        if text is None:
            text = done[id(w)] = join(w)
        out.append(text)
    return out


def _obj_array(strings) -> np.ndarray:
    """Return a 1-D object array of the given str values (no conversion)."""
    out = np.empty(len(strings), object)
    out[:] = strings
    return out


def _str_array(values) -> np.ndarray:
    return np.array([str(v) for v in values], dtype=object)


_ABANDONED: list = []
"""HDF5 files whose writes failed (disk full ...): kept open, never closed."""


_INIT_RESERVE_BYTES = 256 << 10
_INIT_BYTES_PER_CASE = 1 << 10
"""Space a new .partial must be able to take before HDF5 writes it: HDF5 2.0 can crash
(SIGSEGV) in a flush that fails, so a disk too full for the file's first write is found
by a plain write first (about 1 KiB a case is what /cases takes)."""


def _reserve(path: str, nbytes: int, exclusive: bool) -> None:
    """Write ``nbytes`` of zeros to ``path`` and remove it again.

    ``path`` is created exclusively unless told otherwise; a disk that refuses is one
    clean ResultsError, before any HDF5 call.
    """
    flags = os.O_WRONLY | os.O_CREAT | (os.O_EXCL if exclusive else os.O_TRUNC)
    try:
        fd = os.open(path, flags, 0o644)
    except FileExistsError:
        return  # the exclusive HDF5 open refuses it in its own words
    except OSError as exc:
        raise ResultsError(f"{path}: cannot create ({exc.strerror or exc})") from None
    try:
        block = bytes(1 << 20)
        left = nbytes
        while left > 0:
            left -= os.write(fd, block[:min(left, len(block))])
        os.fsync(fd)
    except OSError as exc:
        raise ResultsError(f"{path}: no room for the results file ({exc.strerror or exc}; "
                           f"it needs at least {nbytes >> 10} KiB to start): free space, "
                           f"then run again") from None
    finally:
        os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(path)


def _abandon(f: h5py.File) -> None:
    """Leave a file whose writes failed alone for the rest of the process.

    HDF5 2.0 crashes (SIGSEGV) closing a file whose flush failed, also when the library
    shuts down at exit, and h5py prints a traceback for each object freed meanwhile. So
    the file is never closed, and the process ends without the HDF5 shutdown: an exit
    handler flushes stdout and stderr and ends it with ``os._exit`` (exit code 2, a
    refusal: a run whose results could not be written has failed). The ``.partial`` on
    disk stays as it was; its journal holds every batch for ``--resume``.
    """
    _ABANDONED.append(f)
    if len(_ABANDONED) == 1:
        atexit.register(_exit_without_hdf5_shutdown)


def _exit_without_hdf5_shutdown() -> None:
    end_process(2)  # a refusal: the run's results could not be written


def _is_failed_dealloc(exc) -> bool:
    return isinstance(exc, RuntimeError) and "decrement id ref count" in str(exc)


def _quiet_failed_deallocs() -> None:
    """Silence h5py's "Can't decrement id ref count" tracebacks.

    Once a disk is full, each object of the file complains when freed (Cython prints
    them through sys.excepthook and sys.unraisablehook), hundreds of lines for one full
    disk. The writer reports the failure itself, in one line.
    """
    if getattr(sys.unraisablehook, "gustloads_filter", False):
        return
    unraisable, excepthook = sys.unraisablehook, sys.excepthook

    def quiet_unraisable(u, previous=unraisable):
        if not _is_failed_dealloc(u.exc_value):
            previous(u)

    def quiet_excepthook(kind, value, tb, previous=excepthook):
        if not _is_failed_dealloc(value):
            previous(kind, value, tb)

    quiet_unraisable.gustloads_filter = True
    sys.unraisablehook, sys.excepthook = quiet_unraisable, quiet_excepthook


class _OutputLock:
    """An exclusive lock on an output (``OUT + '.lock'``).

    Taken before any of its files is opened for writing, and held while a writer has them.

    A second run on the same output, ``--resume`` included, finds it held and is refused
    before it touches anything. ``flock`` on a lock file of its own (HDF5 locks the
    .partial file itself, and a process's second lock on it would fight the first); the
    file is removed when the lock is released, and a run that finds the file replaced
    under it tries again.
    """

    def __init__(self, out: str):
        self.path = out + ".lock"
        self.fd: int | None = None
        for _ in range(3):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise ResultsError(f"{out}: another gustloads run is writing it (its lock "
                                   f"{self.path} is held); refusing to touch its files") \
                    from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self.fd = fd
                return
            os.close(fd)  # the holder removed it as we opened it: take the new one
        raise ResultsError(f"{out}: cannot take its lock {self.path}")

    def release(self, keep_file: bool = False) -> None:
        """Release the lock and remove its file (``keep_file``: leave the file)."""
        if self.fd is not None:
            if not keep_file:
                with contextlib.suppress(OSError):
                    os.unlink(self.path)
            os.close(self.fd)
            self.fd = None


def flock_held(path: str) -> bool:
    """Tell whether a live process holds an exclusive ``flock`` on ``path`` (left as it is).

    A missing or unreadable file is not held. A killed process's lock goes with it.
    """
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)  # the lock, if taken, goes with it
    return False


def stale_leftovers(out) -> list[str]:
    """Return what a finished run killed while it cleaned up left beside its complete file.

    ``OUT.partial.journal`` and ``OUT.lock`` while ``OUT`` exists, ``OUT.partial`` does not,
    and no live run holds the lock: :meth:`ResultsWriter.finish` renames the file into
    place, then removes the journal and the lock. [] otherwise.
    """
    out = os.fspath(out)
    if not os.path.lexists(out) or os.path.lexists(out + ".partial"):
        return []
    found = [p for p in (out + ".partial.journal", out + ".lock") if os.path.lexists(p)]
    return [] if found and flock_held(out + ".lock") else found


def remove_stale_leftovers(out, *, deck_sha256: str, model_sha256: str) -> None:
    """Remove :func:`stale_leftovers` of ``out`` once ``out`` is shown to be their run's.

    ``out`` must verify (content checksum), say complete and be of this deck and model;
    the output's lock is held meanwhile.

    Raises
    ------
    ResultsError
        Why not (nothing is removed then): another run holds the lock, ``out`` does not
        verify, is unfinished, or is another deck's or model's.
    """
    out = os.fspath(out)
    lock = _OutputLock(out)
    try:
        ok, msg = verify(out)
        if not ok:
            raise ResultsError(msg)
        with _open(out) as f:
            attrs = {k: str(_native(f.attrs.get(k, ""))) for k in ("deck_sha256",
                                                                 "model_sha256")}
            complete = bool(f.attrs.get("complete", False))
        if not complete:
            raise ResultsError(f"{out}: not complete")
        for name, want in (("deck_sha256", deck_sha256), ("model_sha256", model_sha256)):
            if attrs[name] != want:
                raise ResultsError(f"{out}: made from a different {name.split('_')[0]} "
                                   f"({name} {attrs[name][:12]}... != {want[:12]}...)")
    except BaseException:
        lock.release(keep_file=True)
        raise
    shutil.rmtree(out + ".partial.journal", ignore_errors=True)
    lock.release()


def remove_headless_journal(out) -> bool:
    """Remove ``OUT.partial.journal`` if it has no header and there is no ``OUT.partial``.

    A run killed while it made its journal (its first step, before the .partial file) left
    it so: nothing was written, and a ``--resume`` starts afresh instead of refusing the
    journal. Under the output's lock (a live run's journal is never touched: it holds the
    lock). Returns whether it was removed.
    """
    out = os.fspath(out)
    journal = out + ".partial.journal"
    try:
        lock = _OutputLock(out)
    except ResultsError:
        return False  # a live run: its own
    try:
        if os.path.lexists(out + ".partial") or not os.path.isdir(journal) or \
                os.path.lexists(os.path.join(journal, "header.json")):
            return False
        shutil.rmtree(journal, ignore_errors=True)
        return not os.path.lexists(journal)
    finally:
        lock.release()


def output_locked(out) -> bool:
    """Tell whether a live gustloads run holds the lock of output ``out`` (``OUT.lock``)."""
    try:
        _OutputLock(os.fspath(out)).release()
    except ResultsError:
        return True
    return False


class _Writeback:
    """Send a growing file's data to disk while it is written (a daemon thread).

    After each flush of the HDF5 file, :meth:`kick` wakes a thread that fdatasyncs it, so
    the dirty pages go to disk while the workers solve and the fsync before the rename in
    :meth:`ResultsWriter.finish` finds little left to write (about 0.2 s of the CS-25
    run's 146 MB when all of it is left for the end). Durability never rests on it: finish
    still fsyncs, and reports a failure; this thread ignores its own.
    """

    def __init__(self, path: str):
        self._fd = os.open(path, os.O_RDONLY)
        self._wake = threading.Event()
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="gustloads-writeback",
                                        daemon=True)
        self._thread.start()

    def kick(self) -> None:
        """Ask for a writeback of what has been written so far (returns at once)."""
        self._wake.set()

    def _run(self) -> None:
        try:
            while True:
                self._wake.wait()
                self._wake.clear()
                if self._stop:
                    return
                with contextlib.suppress(OSError):
                    os.fdatasync(self._fd)
        finally:
            with contextlib.suppress(OSError):
                os.close(self._fd)

    def close(self, wait: bool = True) -> None:
        """Stop the thread, which closes its descriptor; with ``wait``, after it has.

        Without ``wait`` a writeback under way goes on beside the caller (the finish's own
        fsync then waits for those pages, not for the thread first).
        """
        self._stop = True
        self._wake.set()
        if wait:
            self._thread.join()


def _start_writeback(path: str) -> _Writeback | None:
    try:
        return _Writeback(path)
    except OSError:  # no descriptor to spare: the final fsync does all the writing
        return None


_BACKGROUND_DEPTH = 2
"""Batches a background writer holds at most before :meth:`ResultsWriter.write` waits."""


class _Background:
    """The thread of :meth:`ResultsWriter.write_in_background`: stores batches in order.

    ``error``: the first failure of ``store``; the batches after it are dropped (a run
    that failed to write is over; the journal holds every batch stored before).
    """

    def __init__(self, store):
        import queue

        self._store = store
        self._queue = queue.Queue(maxsize=_BACKGROUND_DEPTH)
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="gustloads-results",
                                        daemon=True)
        self._thread.start()

    def put(self, cols) -> None:
        """Hand a batch over (waits while ``_BACKGROUND_DEPTH`` are pending); raise a failure."""
        if self.error is not None:
            raise self.error
        self._queue.put(cols)

    def _run(self) -> None:
        while True:
            cols = self._queue.get()
            try:
                if cols is None:
                    return
                if self.error is None:
                    self._store(cols)
            except BaseException as exc:  # noqa: BLE001 - raised in the caller's thread
                self.error = exc
            finally:
                self._queue.task_done()

    def drain(self) -> None:
        """Wait until every batch handed over is stored (or dropped after a failure)."""
        self._queue.join()

    def close(self) -> None:
        """End the thread (after the batches handed over)."""
        self._queue.put(None)
        self._thread.join()


class _Slab:
    """Rows ``start .. stop-1`` of every written dataset, staged until written as one slab."""

    def __init__(self, start: int, stop: int, ny: int):
        n = stop - start
        self.start = start
        self.mask = np.zeros(n, bool)  # rows staged
        self.cols = {"status": np.empty(n, object), "error": np.empty(n, object),
                     "warnings": np.empty(n, object),
                     **{k: np.zeros(n, np.int64) for k in ("n_extrapolated", "n_frf",
                                                           "n_unstable")}}
        self.blocks = {name: np.full((n, ny), np.nan) for name in RESULT_UNITS}
        self.cov: dict = {}  # case index -> (ny, ny) array, or None (NaN)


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
    code_sha256 : str, optional
        Digest of the code that makes the file (root attribute ``code_sha256``); default
        this process's, :func:`gustloads.codeid.code_sha256`.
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
                 inputs: Sequence[tuple] = (), correlated: str = "all",
                 code_sha256: str | None = None, _lock: _OutputLock | None = None):
        if correlated not in CORRELATED_MODES:
            raise ResultsError(f"results: correlated must be one of {', '.join(CORRELATED_MODES)}"
                               f", got {correlated!r}")
        self.correlated = correlated
        self.path = os.fspath(path)
        self.partial_path = self.path + ".partial"
        self._f: h5py.File | None = None
        cases = sorted(cases, key=lambda c: c.index)
        self._check_inputs(cases, output_names, output_units)
        parent = Path(self.path).parent
        if not parent.is_dir():
            raise ResultsError(f"{self.path}: folder {parent} does not exist")
        self._lock = _lock or _OutputLock(self.path)
        self.inputs = _inputs_json(inputs)
        self.code_sha256 = str(code_sha256 if code_sha256 is not None else this_code())
        try:
            self._create(cases, output_names, output_units, deck_sha256, deck_text, deck_file,
                         model_name, model_sha256, generated_by, overwrite_partial, journal)
        except BaseException:
            self._lock.release()
            raise

    def _create(self, cases, output_names, output_units, deck_sha256, deck_text, deck_file,
                model_name, model_sha256, generated_by, overwrite_partial, journal) -> None:
        self.n_cases = len(cases)
        self.output_names = tuple(str(s) for s in output_names)
        self.output_units = tuple(str(s) for s in output_units)
        self._ids = tuple(c.id for c in cases)
        self._kinds = tuple(c.gust.kind for c in cases)
        self._init_correlated(cases)

        if Path(self.path).is_dir():
            raise ResultsError(f"{self.path}: is a folder, cannot write results there")
        if os.path.lexists(self.partial_path) and not overwrite_partial:
            raise ResultsError(f"{self.partial_path}: exists (a run in progress or an "
                               f"interrupted one); remove it or overwrite it explicitly")
        _quiet_failed_deallocs()
        self.journal_path = self.partial_path + ".journal"
        self._seq = 0
        if journal:
            # first: a run killed while it makes the .partial leaves a journal with it, and
            # a --resume rebuilds the file (before, a torn .partial without a journal was
            # refused, and a whole one resumed without journalling its batches)
            try:
                _start_journal(self.journal_path, deck_sha256=deck_sha256,
                               model_sha256=model_sha256, ids=self._ids,
                               outputs=self.output_names, inputs=self.inputs,
                               generated_by=str(generated_by), code_sha256=self.code_sha256)
            except OSError as exc:
                shutil.rmtree(self.journal_path, ignore_errors=True)
                raise ResultsError(f"{self.journal_path}: cannot create the journal "
                                   f"({_short(exc)}); free space, then run again") from exc
        try:
            _reserve(self.partial_path,
                     _INIT_RESERVE_BYTES + _INIT_BYTES_PER_CASE * len(cases),
                     exclusive=not overwrite_partial)
            try:
                # "x" makes creation exclusive: a concurrent run cannot share the file.
                self._f = h5py.File(self.partial_path, "w" if overwrite_partial else "x")
            except OSError as exc:
                raise ResultsError(f"{self.partial_path}: cannot create ({exc})") from exc
        except BaseException:
            if journal:
                shutil.rmtree(self.journal_path, ignore_errors=True)
            raise
        self._writeback = _start_writeback(self.partial_path)
        try:
            self._init_file(cases, deck_sha256=deck_sha256, deck_text=deck_text,
                            deck_file=deck_file, model_name=model_name,
                            model_sha256=model_sha256, generated_by=generated_by)
            self._f.flush()
            self._init_staging()
            _quiet_failed_deallocs()
        except BaseException as exc:
            # The file is ours and half-initialised: it is useless for a resume.
            self._stop_writeback()
            self._close_rows()
            f, self._f = self._f, None
            disk = isinstance(exc, OSError | RuntimeError)
            if disk:
                _abandon(f)  # closing a file whose flush failed crashes HDF5
            else:
                f.close()
            with contextlib.suppress(OSError):
                os.unlink(self.partial_path)
            if journal:
                shutil.rmtree(self.journal_path, ignore_errors=True)
            if disk:
                m = re.search(r"error message = '([^']*)'", str(exc))
                raise ResultsError(f"{self.partial_path}: cannot create the results file "
                                   f"({m.group(1) if m else _short(exc)}); free space, then "
                                   f"run again") from exc
            raise

    @staticmethod
    def _check_inputs(cases, output_names, output_units) -> None:
        texts = [str(t) for t in (*(c.id for c in cases), *output_names, *output_units)]
        joined = "\n".join(texts)  # one search and one encoding; the culprit named after
        if "\0" in joined or not _utf8(joined):
            for text in texts:
                if "\0" in text or not _utf8(text):
                    raise ResultsError(f"results: {text!r} cannot be stored (NUL or not "
                                       f"UTF-8)")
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
        if self.code_sha256:  # "": a resumed run of a gustloads before the digest, unknown
            f.attrs["code_sha256"] = self.code_sha256
        f.attrs["created"] = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
        for name in ("deck_sha256", "deck_text", "deck_file", "model_name", "model_sha256"):
            f.attrs[name] = str(attrs[name])
        f.attrs["n_cases"] = np.int64(ncase)
        f.attrs["complete"] = np.bool_(False)
        f.attrs["inputs"] = self.inputs

        g = f.create_group("cases")
        fixed = {"status": "pending", "error": "", "warnings": "", "n_extrapolated": 0,
                 "n_frf": 0, "n_unstable": 0}
        # the parameter columns filled from case rows a block at a time: a million cases'
        # row dicts never exist at once
        cols = {name: np.empty(ncase, object) if kind == "str" else np.empty(ncase)
                for name, kind in CASE_COLUMNS.items() if name not in fixed}
        for a in range(0, ncase, _ROWS_BLOCK):
            block = case_columns(cases[a:a + _ROWS_BLOCK])
            for name, col in cols.items():
                vals = block[name]
                col[a:a + len(vals)] = [str(v) for v in vals] if col.dtype == object else vals
        # the writer's own copy of the /cases strings, for the checksum (:meth:`finish`)
        self._strings = {} if ncase <= _KEPT_STRING_CASES else None
        for name, kind in CASE_COLUMNS.items():
            dtype = _STR if kind == "str" else kind
            if name in fixed:
                # HDF5's own fill (empty string, zero): nothing to write. A status not
                # written yet is "" in the file, read as "pending" (:data:`UNWRITTEN`):
                # overwriting a stored "pending" frees it, 4 us a row in HDF5
                v = fixed[name]
                g.create_dataset(name, shape=(ncase,), dtype=dtype)
                data = np.full(ncase, v, object if kind == "str" else np.int64)
            else:
                data = cols.pop(name)
                g.create_dataset(name, data=data, dtype=dtype)
            if kind == "str" and self._strings is not None:
                self._strings[f"/cases/{name}"] = data

        o = f.create_group("outputs")
        o.create_dataset("name", data=_str_array(self.output_names), dtype=_STR)
        o.create_dataset("unit", data=_str_array(self.output_units), dtype=_STR)

        cont = np.array([c.index for c in cases if c.gust.kind == "continuous"], np.int64)
        nd = self._disc.size if self.correlated == "all" else 0
        float_bytes = _float_bytes(ncase, ny, nd, cont.size)
        contiguous = float_bytes <= _CONTIGUOUS_BYTES
        chunks = None
        if ncase and ny and not contiguous:
            chunks = (_slab_rows(ncase, ny), ny)
        r = f.create_group("results")
        for name, units in RESULT_UNITS.items():
            # The fill value makes every row NaN until written, without writing it.
            ds = r.create_dataset(name, shape=(ncase, ny), dtype="f8", chunks=chunks,
                                  fillvalue=np.nan)
            ds.attrs["units"] = units
        if cont.size:
            g = f.create_group("covariance")
            g.create_dataset("case_index", data=cont)
            ds = g.create_dataset("value", shape=(cont.size, ny, ny), dtype="f8",
                                  chunks=None if contiguous else (
                                      min(cont.size, max(1, _CHUNK_BYTES // (8 * ny * ny
                                                                             or 8))), ny, ny),
                                  fillvalue=np.nan)
            ds.attrs["units"] = "products of output units"
        if self.correlated == "all" and self._disc.size:
            _create_correlated(f, self._disc, ny, "all", contiguous=contiguous)

    def _init_correlated(self, cases) -> None:
        """Set up the discrete cases (rows of /correlated) and the critical-case candidates."""
        self._is_disc = np.array([c.gust.kind == "discrete" for c in cases], bool)
        self._disc = np.flatnonzero(self._is_disc).astype(np.int64)
        # gust axis (lateral gusts): critical cases are kept per axis
        self._direction = tuple(str(getattr(c.gust, "angle_deg", "")) for c in cases)
        self._candidates: dict = {}  # (direction, side, j) -> (limit value, index, max, min)

    def _init_staging(self) -> None:
        f = self._f
        ds = f["results"]["peak_max"]
        # whole chunks, or as many rows of a contiguous file (few writes of its strings)
        self._slab_rows = max(1, ds.chunks[0] if ds.chunks else
                              _slab_rows(self.n_cases, len(self.output_names)))
        self._slabs: dict[int, _Slab] = {}
        self._done = np.zeros(self.n_cases, bool)  # cases written (staged) by this writer
        idx = f["covariance"]["case_index"][()] if "covariance" in f else ()
        self._cov_rows = {int(i): k for k, i in enumerate(idx)}
        ny = max(1, len(self.output_names))
        row_bytes = 8 * ny * (len(RESULT_UNITS) + (ny if self._cov_rows else 0)) + 64
        self._max_staged_rows = max(self._slab_rows, _STAGE_BYTES // row_bytes)
        # the datasets every batch writes, looked up once (an h5py lookup makes an object)
        self._ds = {f"{g}/{name}": f[g][name] for g in ("cases", "results", "correlated",
                                                      "covariance") if g in f
                    for name in f[g] if isinstance(f[g][name], h5py.Dataset)}
        self._raw = self._open_rows()

    def _open_rows(self) -> Rows | None:
        """Return /correlated's two extents for writing in place, or None (HDF5 writes).

        Only where each is one contiguous extent placed already, as a fresh file's are
        (:func:`_create_correlated`; files of older versions, and chunked ones, are
        written through HDF5).
        """
        ds = [self._ds.get(f"correlated/{n}") for n in ("max", "min")]
        if self.correlated != "all" or any(d is None for d in ds):
            return None
        offsets = []
        for d in ds:
            if d.chunks is not None or d.dtype != np.float64 or d.ndim != 3 or \
                    d.id.get_storage_size() != d.size * 8:
                return None
            offsets.append(d.id.get_offset())
        ny = len(self.output_names)
        if None in offsets or ds[0].shape != ds[1].shape or ds[0].shape[1:] != (ny, ny):
            return None
        try:
            fd = os.open(self.partial_path, os.O_WRONLY | getattr(os, "O_CLOEXEC", 0))
        except OSError:
            return None
        return Rows(fd, (int(offsets[0]), int(offsets[1])), ny, int(ds[0].shape[0]))

    def _close_rows(self) -> None:
        raw, self._raw = getattr(self, "_raw", None), None
        if raw is not None:
            with contextlib.suppress(OSError):
                os.close(raw.fd)

    def _corr_row_of(self) -> np.ndarray:
        """Return the row of /correlated of each case index (-1: a continuous case)."""
        rows = getattr(self, "_corr_rows", None)
        if rows is None:
            rows = self._corr_rows = np.full(self.n_cases, -1, np.int64)
            rows[self._disc] = np.arange(self._disc.size)
        return rows

    def _dataset(self, name: str) -> h5py.Dataset:
        """Return the open file's dataset ``name`` ("group/name"), looked up once."""
        ds = self._ds.get(name)
        if ds is None:
            ds = self._ds[name] = self._f[name]
        return ds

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
                shape = v.shape if isinstance(v, np.ndarray) else np.shape(v)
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

    def write(self, results: Sequence[CaseResult] | ResultColumns,
              stack_crc: tuple | None = None) -> int:
        """Store a batch of case results in their rows.

        Rows are chosen by the case index; the batch may be in any
        order and a row may be rewritten by a later batch. Arrays that are
        None stay NaN, and so do all arrays of a case whose status is not
        ``ok`` (a failed or unstable case never yields a valid load).

        With a journal (the default) the batch is journalled at once and its
        rows are staged in memory, to be written to the HDF5 file as whole
        slabs when a slab's rows are all in (and at
        :meth:`finish`/:meth:`abort`): few large writes instead of many small
        ones, and each string row stored once. Without a journal every batch
        is written and flushed before this returns. The arrays given must not
        change afterwards: :meth:`finish` hashes the rows written from them.

        Parameters
        ----------
        results : sequence of CaseResult, or ResultColumns
            Each array, when given, has shape (ny,) (matrices (ny, ny)). Columns
            (:class:`~gustloads.jobs.ResultColumns`, what the workers send) are written
            as they are, without a CaseResult per case.
        stack_crc : (int, int), optional
            CRC-32 of the columns' correlated stacks ``cmx`` and ``cmn``
            (:func:`gustloads.inplace.block_crc`), computed where they were made (the
            worker): the journal record's CRCs where the batch's /correlated block is those
            stacks, as in the usual batch (else the writer computes them).

        Returns
        -------
        int
            The number of the batch's cases stored with a status other than ``ok``:
            those it came with, and the ``ok`` cases whose loads are not finite, which
            are stored ``failed`` (the count a run's summary and exit code are made from).

        Raises
        ------
        ResultsError
            When the writer is closed or a result is inconsistent (index out
            of range or repeated, unknown status, wrong shape); the batch is
            then not written at all. Also when the disk refuses a write (full,
            read-only, I/O error): one line; the journalled batches are intact.
        """
        f = self._require_open()
        cols = self._columns(results)
        if not len(cols):
            return 0
        cols = self._finite_or_failed(cols)
        bg = getattr(self, "_bg", None)
        if bg is not None:
            bg.put((cols, stack_crc))  # raises the failure of an earlier batch
        else:
            self._store(f, cols, stack_crc)
        return cols.n_failed

    def write_in_background(self) -> None:
        """Store the batches of later :meth:`write` calls in a thread of this writer's own.

        :meth:`write` then checks a batch and returns; the thread journals it and writes
        it to the HDF5 file, in order, while the caller solves the next one (a run in
        one process: the writing goes to another core). A failure (a full disk) is
        raised by the next :meth:`write`, or by :meth:`finish`, and no batch after it is
        stored; :meth:`finish` and :meth:`abort` wait for the batches handed over.
        """
        if getattr(self, "_bg", None) is None and self._f is not None:
            self._bg = _Background(lambda batch: self._store(self._f, *batch))

    def _drain(self, stop: bool = False) -> BaseException | None:
        """Wait for the background thread's batches; return its failure (None: all stored)."""
        bg = getattr(self, "_bg", None)
        if bg is None:
            return None
        bg.drain()
        if stop:
            self._bg = None
            bg.close()
        return bg.error

    def _store(self, f: h5py.File, cols: ResultColumns, stack_crc: tuple | None = None) -> None:
        """Journal a checked batch and write it to the HDF5 file (:meth:`write`)."""
        journal = getattr(self, "_journal_on", True) and os.path.isdir(self.journal_path)
        # with a journal, /correlated rows (most of a discrete batch's bytes) are not copied
        # into it: they are written to the file and out of HDF5's buffers first, and the
        # record names them with their CRC, so that a rebuild takes them from the old file
        # where they verify (and runs their cases again where they do not)
        in_file = None
        if journal and self.correlated == "all" and "correlated" in f:
            try:
                block = self._write_correlated(f, cols)
                if block is not None:
                    ks, mx, mn = block
                    if self._raw is None:
                        f.flush()
                    if stack_crc is not None and mx is cols.cmx and mn is cols.cmn:
                        in_file = (ks, int(stack_crc[0]), int(stack_crc[1]))
                    else:
                        in_file = (ks, block_crc(mx), block_crc(mn))
                    self._kick()
            except (OSError, RuntimeError) as exc:
                raise self._disk_error(exc, "writing results") from exc
        if journal:
            # the journal is what survives a kill in mid-write of the HDF5 file
            now = time.monotonic()
            sync = now - getattr(self, "_synced", -math.inf) >= JOURNAL_FSYNC_S
            try:
                _journal_batch(self.journal_path, self._seq, cols, sync, corr_in_file=in_file)
            except ResultsError:
                self._disk_failed = True  # the disk refuses: leave the HDF5 file alone now
                raise
            if sync:
                self._synced = now
            self._seq += 1
        try:
            self._stage(cols)
            if not journal or self.correlated != "all":
                self._write_correlated(f, cols)
            for row, ts in sorted(cols.timeseries.items()):
                if cols.status[row] == "ok":  # streamed: histories never pile up
                    self._write_timeseries(f, int(cols.index[row]), ts)
            if not journal and not getattr(self, "_deferred", False):
                self._flush_staged()
            else:
                self._flush_staged(full_only=True)
        except (OSError, RuntimeError) as exc:
            raise self._disk_error(exc, "writing results") from exc

    def _columns(self, results) -> ResultColumns:
        """Return the batch as columns in increasing case order, checked (indices, statuses).

        A fault is named by :meth:`_check_batch` (the case and the array).
        """
        ny = len(self.output_names)
        if isinstance(results, ResultColumns):
            try:  # a batch of failed cases only may have 0 outputs (no model loaded)
                cols = results.with_outputs(ny)
            except ValueError as exc:
                raise ResultsError(f"{self.partial_path}: {exc}") from None
            batch = None
        else:
            batch = list(results)
            try:
                batch.sort(key=lambda r: r.index)
                cols = result_columns(batch, ny)  # every array stacked once, shapes checked
            except (TypeError, ValueError):
                self._check_batch(batch)  # names the case and the array
                raise ResultsError(f"{self.partial_path}: a batch of results that cannot be "
                                   f"stacked (arrays of ({ny},) and ({ny}, {ny}) floats "
                                   f"expected)") from None
        idx = cols.index
        if idx.size > 1 and not bool(np.all(np.diff(idx) > 0)):
            cols = cols.take(np.argsort(idx, kind="stable"))
            idx = cols.index
        if idx.size and (idx[0] < 0 or idx[-1] >= self.n_cases or np.any(np.diff(idx) == 0)
                         or any(s not in STATUSES[:3] for s in cols.status)):
            self._check_batch(batch if batch is not None else cols.results())  # raises
        return cols

    def _finite_or_failed(self, cols: ResultColumns) -> ResultColumns:
        """Turn ``ok`` cases whose loads are not finite into ``failed``, with the reason.

        The only non-finite values an ok case may carry are in outputs its warnings name
        as drifting rigid-body displacements ("rigid-body drift: outputs a, b ...").
        The finite test runs on the columns; warnings are parsed only for the ok cases
        with a non-finite load.
        """
        names = list(RESULT_UNITS)
        disc = self._is_disc[cols.index]
        ok = np.array([s == "ok" for s in cols.status], bool)
        nonfinite = ~np.isfinite(cols.loads) & cols.given[:, :, None]  # (nres, k, ny)
        bad = np.zeros(cols.loads.shape[1:], bool)
        for kind, sel in (("discrete", disc), ("continuous", ~disc)):
            rows = [names.index(n) for n in _LOAD_ARRAYS[kind]]
            bad |= nonfinite[rows].any(axis=0) & sel[:, None]
        suspect = np.flatnonzero(ok & bad.any(axis=1))
        if not suspect.size:
            return cols
        status, error = list(cols.status), list(cols.error)
        for i in suspect.tolist():
            drifting = set()
            for w in cols.warnings[i]:
                if w.startswith(_DRIFT_PREFIX):
                    listed = w[len(_DRIFT_PREFIX):].split(" grow ")[0].split(" have ")[0]
                    drifting.update(listed.split(", "))
            keep = np.array([n not in drifting for n in self.output_names], bool)
            out = [n for n, b in zip(self.output_names, bad[i] & keep, strict=True) if b]
            if not out:
                continue
            shown = ", ".join(out[:5]) + (f" and {len(out) - 5} more" if len(out) > 5 else "")
            status[i] = "failed"
            error[i] = (f"non-finite loads (NaN or infinite) in outputs {shown}; no load is "
                        f"reported")
        return dataclasses.replace(cols, status=tuple(status), error=tuple(error))

    def _write_correlated(self, f: h5py.File, cols: ResultColumns):
        """Write the batch's /correlated rows (NaN unless ``ok``); return (rows, max, min).

        None when the batch has no discrete case (or the mode is "critical", where the
        candidates are kept for :meth:`finish`).
        """
        if self.correlated == "critical":
            for pos, i in enumerate(cols.corr_rows.tolist()):
                if cols.status[i] == "ok":
                    self._offer_candidate(cols, i, pos)
            return None
        if "correlated" not in f:
            return None
        at = self._corr_row_of()[cols.index]  # the batch is sorted by index: these increase
        if not bool(np.any(at >= 0)):
            return None
        _sel, ks, _take, mx, mn = correlated_block(cols, at)
        if self._raw is not None:
            self._raw.write(ks, mx, mn)
            return ks, mx, mn
        ds_max, ds_min = self._dataset("correlated/max"), self._dataset("correlated/min")
        # contiguous rows as slab writes
        starts = np.concatenate(([0], np.flatnonzero(np.diff(ks) != 1) + 1, [len(ks)]))
        for a, b in zip(starts[:-1], starts[1:], strict=True):
            rows_ = slice(int(ks[a]), int(ks[b - 1]) + 1)
            ds_max[rows_] = mx[a:b]
            ds_min[rows_] = mn[a:b]
        return ks, mx, mn

    def _nan_unwritten_rows(self) -> None:
        """Write NaN to the /correlated rows of the cases not written (an unfinished file).

        In place, the rows are not filled when the file is made: a kept .partial file
        shows NaN for its pending cases, as HDF5's fill would.
        """
        raw = getattr(self, "_raw", None)
        if raw is None:
            return
        ks = self._corr_row_of()[self._disc[~self._done[self._disc]]]
        if ks.size:
            nan = np.full((min(ks.size, 1024), raw.ny, raw.ny), np.nan)
            for a in range(0, ks.size, nan.shape[0]):
                part = ks[a:a + nan.shape[0]]
                raw.write(part, nan[:part.size], nan[:part.size])

    def _mark_pending(self, f: h5py.File) -> None:
        """Write "pending" to the status of the cases not written (an unfinished file kept).

        Their status is "" (:data:`UNWRITTEN`) until written; a kept file says "pending".
        """
        todo = np.concatenate(([False], ~self._done, [False]))
        edges = np.flatnonzero(todo[1:] != todo[:-1])
        if not edges.size:
            return
        ds = self._dataset("cases/status")
        for a, b in zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True):
            ds[a:b] = _obj_array(["pending"] * (b - a))

    def _offer_candidate(self, cols: ResultColumns, i: int, pos: int) -> None:
        """Keep row ``i``'s correlated values where it is the most critical case so far.

        ``pos``: its row in the batch's correlated stacks.
        """
        index = int(cols.index[i])
        d = self._direction[index]
        nf = list(RESULT_UNITS)
        for side, field_, better in (("max", "limit_max", np.greater),
                                     ("min", "limit_min", np.less)):
            j = nf.index(field_)
            if not cols.given[j, i]:
                continue
            for out, v in enumerate(cols.loads[j, i].tolist()):
                if not math.isfinite(v):
                    continue
                key = (d, side, out)
                old = self._candidates.get(key)
                # ties keep the earlier case (deck order), as the envelope does
                if old is None or better(v, old[0]) or (v == old[0] and index < old[1]):
                    # copies: a row view would keep its whole batch's stacks in memory
                    self._candidates[key] = (v, index, np.array(cols.cmx[pos]),
                                             np.array(cols.cmn[pos]))

    def _store_critical_correlated(self, f: h5py.File) -> None:
        if self.correlated != "critical" or not self._candidates:
            return
        chosen = {}
        for _v, i, mx, mn in self._candidates.values():
            chosen[i] = (mx, mn)
        idx = np.array(sorted(chosen), np.int64)
        g = _create_correlated(f, idx, len(self.output_names), "critical",
                               contiguous=True)
        g["max"][...] = np.array([chosen[i][0] for i in idx], np.float64)
        g["min"][...] = np.array([chosen[i][1] for i in idx], np.float64)

    def _disk_error(self, exc: BaseException, what: str) -> ResultsError:
        self._disk_failed = True  # the HDF5 file must not be closed now (see _abandon)
        kept = ("the journal keeps every batch written so far; free space, then rerun with "
                "--resume") if os.path.isdir(self.journal_path) else (
                "free space, then rerun")
        # HDF5 buries the system's reason in a long report: "... error message = '...' ..."
        m = re.search(r"error message = '([^']*)'", str(exc))
        why = m.group(1) if m else _short(exc)
        return ResultsError(f"{self.partial_path}: {what} failed ({why}); {kept}")

    # --- staging: rows wait in memory until their chunk is whole ---------------------

    def _slab_of(self, index: int) -> _Slab:
        rows = self._slab_rows
        k = index // rows
        slab = self._slabs.get(k)
        if slab is None:
            start = k * rows
            slab = self._slabs[k] = _Slab(start, min(start + rows, self.n_cases),
                                          len(self.output_names))
        return slab

    def _stage(self, cols: ResultColumns) -> None:
        """Copy a batch into its slabs; its loads become NaN unless ``ok``."""
        idx = cols.index
        ok = np.array([s == "ok" for s in cols.status], bool)
        loads = np.where(ok[None, :, None], cols.loads, np.nan)
        strings = {"status": _obj_array(cols.status), "error": _obj_array(cols.error),
                   "warnings": _obj_array(_each_joined(cols.warnings, join_warnings)),
                   **{name: cols.counts[:, j] for j, name in
                      enumerate(("n_extrapolated", "n_frf", "n_unstable"))}}
        self._done[idx] = True
        kept = getattr(self, "_strings", None)
        if kept is not None:
            for name in ("status", "error", "warnings"):
                kept[f"/cases/{name}"][idx] = strings[name]
        which = idx // self._slab_rows
        for k in sorted(set(which.tolist())):  # np.unique would import numpy.ma
            sel = np.flatnonzero(which == k)
            slab = self._slab_of(int(idx[sel[0]]))
            rows = idx[sel] - slab.start
            slab.mask[rows] = True
            for name, col in strings.items():
                slab.cols[name][rows] = col[sel]
            for j, block in enumerate(slab.blocks.values()):
                block[rows] = loads[j, sel]
        if self._cov_rows:
            cov_at = dict(zip(cols.cov_rows.tolist(), range(cols.cov_rows.size)))
            for i, (index, good) in enumerate(zip(idx.tolist(), ok.tolist(), strict=True)):
                if index in self._cov_rows:
                    p = cov_at.get(i)
                    self._slab_of(index).cov[index] = (  # a copy: not the batch's pages
                        np.array(cols.cov[p]) if good and p is not None else None)

    def _flush_staged(self, full_only: bool = False) -> None:
        """Write staged slabs (only the complete ones with ``full_only``), then flush."""
        f = self._f
        wrote = False
        staged = sum(int(s.mask.sum()) for s in self._slabs.values())
        for k in sorted(self._slabs):
            slab = self._slabs[k]
            if full_only and not slab.mask.all() and staged <= self._max_staged_rows:
                continue
            staged -= int(slab.mask.sum())
            self._write_slab(f, slab)
            del self._slabs[k]
            wrote = True
        if wrote:
            f.flush()
            self._kick()

    def _write_slab(self, f: h5py.File, slab: _Slab) -> None:
        # Whole slab in one write per dataset; a partly staged one by its contiguous runs.
        m = np.concatenate(([False], slab.mask, [False]))
        edges = np.flatnonzero(m[1:] != m[:-1])
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            rows = slice(slab.start + int(a), slab.start + int(b))
            for name, data in slab.cols.items():
                self._dataset(f"cases/{name}")[rows] = data[a:b]
            for name, block in slab.blocks.items():
                self._dataset(f"results/{name}")[rows] = block[a:b]
        if slab.cov:
            ny = len(self.output_names)
            ds = self._dataset("covariance/value")
            ks = sorted((self._cov_rows[i], i) for i in slab.cov)
            run = [ks[0]]
            for item in ks[1:] + [None]:
                if item is not None and item[0] == run[-1][0] + 1:
                    run.append(item)
                    continue
                block = np.full((len(run), ny, ny), np.nan)
                for j, (_, i) in enumerate(run):
                    if slab.cov[i] is not None:
                        block[j] = slab.cov[i]
                ds[run[0][0]:run[-1][0] + 1] = block
                if item is not None:
                    run = [item]

    def _write_timeseries(self, f: h5py.File, index: int, ts: dict) -> None:
        g = f.require_group("timeseries")
        name = f"{index:07d}"
        if name in g:
            del g[name]
        c = g.create_group(name)
        c.attrs["id"] = self._ids[index]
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
               model_sha256: str, rebuild: dict | None = None, inputs=None,
               generated_by: str | None = None, any_version: bool = False,
               code_sha256: str | None = None) -> tuple[ResultsWriter, frozenset[int]]:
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
        rebuild : dict, optional
        inputs : sequence of (role, path, sha256), optional
            This run's input files: with them, the run's recorded inputs, version and
            code must be this run's (:func:`check_provenance`).
        generated_by : str, optional
            This program's version (default: ``rebuild``'s).
        any_version : bool
            Accept a run started by another version or other code (recorded).
        code_sha256 : str, optional
            This program's code digest (default: ``rebuild``'s, else this process's).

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
        lock = _OutputLock(os.fspath(path))  # before anything of the output is opened
        prov = None if inputs is None else dict(
            inputs=tuple(inputs), version=generated_by or (rebuild or {}).get(
                "generated_by", ""), any_version=any_version,
            code=code_sha256 or (rebuild or {}).get("code_sha256") or this_code())
        try:
            return cls._resume_locked(path, lock, cases=cases, deck_sha256=deck_sha256,
                                      model_sha256=model_sha256, rebuild=rebuild, prov=prov)
        except BaseException:
            lock.release()
            raise

    @classmethod
    def _resume_locked(cls, path, lock, *, cases, deck_sha256, model_sha256, rebuild, prov):
        journal = os.fspath(path) + ".partial.journal"
        if rebuild is not None and os.path.isdir(journal):
            return cls._rebuild(path, journal, cases=cases, deck_sha256=deck_sha256,
                                model_sha256=model_sha256, _lock=lock, _prov=prov, **rebuild)
        self = cls.__new__(cls)
        self._lock = lock
        self.path = os.fspath(path)
        self.partial_path = self.path + ".partial"
        self.journal_path = self.partial_path + ".journal"
        self._seq = 0
        self._journal_on = False
        self._f = None
        if not os.path.exists(self.partial_path):
            raise ResultsError(f"{self.partial_path}: nothing to resume (no interrupted run)")
        answer = probe(self.partial_path)  # bounded: a damaged heap cannot hang the resume
        if "error" in answer:
            raise ResultsError(f"{self.partial_path}: damaged, cannot resume "
                               f"({answer['error']}); remove it and run again")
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
            if prov is not None:
                rec = f.attrs.get("inputs")
                check_provenance(self.partial_path,
                                 None if rec is None else json.loads(_native(rec)),
                                 prov["inputs"], str(_native(f.attrs.get("generated_by", ""))),
                                 prov["version"], prov["any_version"],
                                 _native(f.attrs.get("code_sha256")), prov["code"])
                if prov["any_version"] or not f.attrs.get("code_sha256"):
                    _note_resume(f, prov["version"], code=prov["code"],
                                 any_version=prov["any_version"])
            ids = [_native(v) for v in f["cases"]["id"][()]]
            cases = sorted(cases, key=lambda c: c.index)
            if ids != [c.id for c in cases]:
                raise ResultsError(f"{self.partial_path}: its cases differ from the deck's")
            status = [_native(v) for v in f["cases"]["status"][()]]
            self.n_cases = len(ids)
            self.output_names = tuple(_native(v) for v in f["outputs"]["name"][()])
            self.output_units = tuple(_native(v) for v in f["outputs"]["unit"][()])
            self._ids = tuple(ids)
            self._kinds = tuple(c.gust.kind for c in cases)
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
        self._writeback = _start_writeback(self.partial_path)
        self._init_staging()
        self._strings = None  # the file's strings are not this writer's: read back
        done = frozenset(i for i, st in enumerate(status) if st not in ("pending", UNWRITTEN))
        self._done[list(done)] = True
        return self, done

    @classmethod
    def _rebuild(cls, path, journal, *, cases, deck_sha256, model_sha256, _lock, _prov=None,
                 **kw):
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
        if _prov is not None:
            check_provenance(part, head.get("inputs"), _prov["inputs"],
                             str(head.get("generated_by", "")), _prov["version"],
                             _prov["any_version"], head.get("code_sha256"), _prov["code"])
            kw["inputs"] = _prov["inputs"]
            if head.get("generated_by"):
                kw["generated_by"] = head["generated_by"]  # the run's, not the resumer's
            # likewise its code; a journal of an older gustloads has none: unknown (not this
            # code's, which made only the rest), and the resume is recorded
            kw["code_sha256"] = head.get("code_sha256") or ""
        if head.get("ids_sha256") != _ids_hash(ids):
            raise ResultsError(f"{part}: its cases differ from the deck's; refusing to resume")
        if list(head.get("outputs", [])) != list(kw.get("output_names", [])):
            raise ResultsError(f"{part}: its outputs differ from the model's")
        batches, skipped = _read_journal(journal, len(kw["output_names"]))
        batches, lost = _with_recovered(batches, part, journal, cases)
        skipped += lost
        batches = _without_lost_histories(batches, cases)
        self = cls(path, cases=cases, deck_sha256=deck_sha256, model_sha256=model_sha256,
                   overwrite_partial=True, journal=False, _lock=_lock, **kw)
        if _prov is not None and (_prov["any_version"] or not head.get("code_sha256")):
            _note_resume(self._f, _prov["version"], head.get("resumed_by"), code=_prov["code"],
                         any_version=_prov["any_version"])
        elif head.get("resumed_by"):  # earlier resumes by other code, whose records these are
            self._f.attrs["resumed_by"] = json.dumps(head["resumed_by"])
        # the header now names every code whose records the journal holds (the records
        # appended from here on are this code's), in this version's format
        seen = self._f.attrs.get("resumed_by")
        stamped = dict(head, format=JOURNAL_FORMAT, version=2)
        if seen is not None:
            stamped["resumed_by"] = json.loads(_native(seen))
        if stamped != head:
            try:
                _write_journal_header(journal, stamped)
            except OSError as exc:
                self.abort()
                raise ResultsError(f"{journal}: cannot update the journal header "
                                   f"({_short(exc)})") from exc
        self._journal_on = False
        self._deferred = True  # replayed rows are written as whole slabs at the end
        done = set()
        try:
            for batch in batches:
                self.write(batch)
                done.update(r.index for r in batch)
            self._flush_staged()
            self._f.flush()  # the replayed /correlated rows, which the records name
        except BaseException:
            self.abort()
            raise
        self._deferred = False
        self._journal_on = True
        self.journal_skipped = skipped
        # new records go after every file there, the skipped ones too: never over a record
        self._seq = len(batches) + skipped
        return self, frozenset(done)

    def finish(self) -> None:
        """Mark the file complete, close it and rename it to ``path``.

        Raises
        ------
        ResultsError
            When the writer is already closed, a case was never written
            (still ``pending``: a file that says complete is complete), or the
            disk or the rename fails (the .partial file is then kept).
        """
        f = self._require_open()
        failed = self._drain(stop=True)
        if failed is not None:
            self.abort()
            raise failed
        try:
            self._flush_staged()
            pending = self.n_cases - int(np.count_nonzero(self._done))
            if pending:
                self.abort()
                raise ResultsError(f"{self.partial_path}: {pending} of {self.n_cases} cases "
                                   f"were never written; the file stays unfinished")
            self._store_critical_correlated(f)
            f.attrs["complete"] = np.bool_(True)
            f.attrs["content_sha256_scheme"] = np.int64(CHECKSUM_SCHEME)
            f.flush()  # every byte in the file, for its raw extents
            kept = getattr(self, "_strings", None)
            f.attrs["content_sha256"] = _checksum_from_file(f, self.partial_path, kept)
            texts = None if kept is None else tuple(kept["/cases/warnings"])
            if texts is not None and "\0" not in "".join(texts):
                # what /cases/id and /cases/warnings hold (HDF5 ends a string at a NUL),
                # for run's summary
                self.case_warnings = (self._ids, texts)
            self._strings = None
            f.close()
        except (OSError, RuntimeError) as exc:
            err = self._disk_error(exc, "finishing the results file")
            self.abort()
            raise err from exc
        self._f = None
        self._stop_writeback(wait=False)  # its fdatasync under way, beside the fsync
        try:
            fsync(self.partial_path)
            os.replace(self.partial_path, self.path)
        except OSError as exc:
            self._release()
            raise ResultsError(f"{self.path}: cannot move {self.partial_path} into place "
                               f"({exc})") from exc
        shutil.rmtree(getattr(self, "journal_path", self.partial_path + ".journal"),
                      ignore_errors=True)
        self._release()

    def _kick(self) -> None:
        wb = getattr(self, "_writeback", None)
        if wb is not None:
            wb.kick()

    def _stop_writeback(self, wait: bool = True) -> None:
        wb, self._writeback = getattr(self, "_writeback", None), None
        if wb is not None:
            wb.close(wait)

    def _release(self) -> None:
        self._stop_writeback()
        self._close_rows()
        lock = getattr(self, "_lock", None)
        if lock is not None:
            lock.release()

    def abort(self) -> None:
        """Write what is staged, close the file and keep ``path + '.partial'``; idempotent.

        Never raises on a disk error: the journal holds every batch, and a
        ``--resume`` rebuilds the .partial file from it.
        """
        self._drain(stop=True)  # its failure is the caller's to report; the journal is whole
        if self._f is not None:
            f = self._f
            if not getattr(self, "_disk_failed", False):
                try:
                    self._flush_staged()
                    self._nan_unwritten_rows()
                    self._mark_pending(f)
                    f.flush()
                except Exception:  # noqa: BLE001 - e.g. a full disk; the journal has the rows
                    self._disk_failed = True
            self._f = None
            self._stop_writeback()
            if getattr(self, "_disk_failed", False):
                _abandon(f)
            else:
                f.close()
        self._release()

    @property
    def closed(self) -> bool:
        """True once the writer has finished or aborted."""
        return self._f is None

    def __enter__(self) -> ResultsWriter:
        """Return the writer itself."""
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        """Finish the file on a clean exit, abort it (kept for resume) on an exception."""
        if self._f is not None:
            if exc_type is None:
                self.finish()
            else:
                self.abort()
        return False


@contextlib.contextmanager
def amend(path):
    """Add to a finished results file (e.g. ``/envelope``) and seal it again, atomically.

    The file must verify first (its stored checksum matches), so no damage is
    ever sealed in. The block gets a copy of it open for writing (a temporary
    file in the same folder); on leaving the block normally the copy's
    ``content_sha256`` is recomputed (scheme 2, whatever the file had) and the
    copy replaces ``path`` (fsync, ``os.replace``); on an exception the copy is
    removed and ``path`` is untouched.

    Raises
    ------
    ResultsError
        The file is unfinished, does not verify, or the disk refuses the copy.
    """
    p = os.fspath(path)
    r = read_results(p)  # refuses a damaged file, and one whose checksum does not match
    if not r.complete or not r.attrs.get("content_sha256"):
        raise ResultsError(f"{p}: the run is not complete (or the file has no checksum); "
                           f"finish it (--resume) first")

    def refused(exc):
        return ResultsError(f"{p}: cannot update the results file ({_short(exc)}); it is "
                            f"unchanged")

    sealed = False  # an OSError after sealing is the rename's; before, the caller's
    try:
        with replacing(p) as tmp:
            try:
                shutil.copyfile(p, tmp)
                f = h5py.File(tmp, "r+")
            except (OSError, RuntimeError) as exc:
                raise refused(exc) from exc
            try:
                yield f  # the caller's own errors pass through unchanged
                try:
                    f.attrs["content_sha256_scheme"] = np.int64(CHECKSUM_SCHEME)
                    f.attrs["content_sha256"] = content_checksum(f)
                    f.close()
                except (OSError, RuntimeError) as exc:
                    raise refused(exc) from exc
            finally:
                if f.id.valid:
                    f.close()
            sealed = True
    except OSError as exc:
        if not sealed:
            raise
        raise refused(exc) from exc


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
        """Return the (ny, ny) output covariance of case ``index``, or None (not continuous)."""
        k = np.flatnonzero(self.covariance_index == index)
        return None if k.size == 0 or self.covariance is None else self.covariance[k[0]]

    @property
    def n_cases(self) -> int:
        """The number of cases of the file (root attribute ``n_cases``)."""
        return int(self.attrs["n_cases"])

    @property
    def complete(self) -> bool:
        """True when every case is written (root attribute ``complete``)."""
        return bool(self.attrs["complete"])


def _utf8(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _inputs_json(inputs) -> str:
    """Return the root attribute ``inputs``: JSON list of {role, path, sha256}, in order."""
    return json.dumps([{"role": str(r), "path": str(p), "sha256": str(h)}
                       for r, p, h in inputs])


def check_provenance(where: str, recorded, inputs, recorded_version, version,
                     any_version: bool = False, recorded_code: str | None = None,
                     code: str | None = None) -> None:
    """Refuse to resume when any input file, the gustloads version or its code changed.

    Parameters
    ----------
    where : str
        The file named in the refusal.
    recorded : list of dict or None
        The run's recorded ``inputs`` (None: not recorded, an older file).
    inputs : sequence of (role, path, sha256)
        This run's inputs.
    recorded_version, version : str
        ``generated_by`` of the run and of this program.
    any_version : bool
        Accept another version or other code (``--resume-any-version``).
    recorded_code, code : str, optional
        ``code_sha256`` of the run (None: not recorded, an older gustloads: not checked)
        and of this program.

    Raises
    ------
    ResultsError
        Naming the first input that changed, appeared or went away, the versions, or the
        code digests.
    """
    if recorded_version != version and not any_version:
        raise ResultsError(f"{where}: started by {recorded_version or 'an unknown version'}, "
                           f"this is {version}; refusing to resume (--resume-any-version "
                           f"accepts it, and is recorded)")
    if recorded_code and code and recorded_code != code and not any_version:
        raise ResultsError(f"{where}: started by other code of {version} (code_sha256 "
                           f"{recorded_code[:16]}..., this is {code[:16]}...); refusing to "
                           f"resume (--resume-any-version accepts it, and is recorded)")
    if recorded is None:
        if any_version:
            return
        raise ResultsError(f"{where}: its input files were not recorded (an older "
                           f"gustloads); refusing to resume: run again")
    old = {(e["role"], e["path"]): e["sha256"] for e in recorded}
    new = {(r, p): h for r, p, h in inputs}
    for key, h in new.items():
        if key not in old:
            raise ResultsError(f"{where}: {key[1]} ({key[0]}) is an input now but was not "
                               f"when the run started; refusing to resume")
        if old[key] != h:
            raise ResultsError(f"{where}: {key[1]} ({key[0]}) changed since the run started "
                               f"(sha256 {old[key][:12]}... != {h[:12]}...); refusing to "
                               f"resume")
    for key in old.keys() - new.keys():
        raise ResultsError(f"{where}: {key[1]} ({key[0]}) was an input of the run and is "
                           f"not now; refusing to resume")


def _note_resume(f: h5py.File, version: str, earlier=None, code: str | None = None,
                 any_version: bool = True) -> None:
    """Record a resume by ``version`` (and ``code``) in ``resumed_by``.

    Under --resume-any-version, and whenever the run's own code is not recorded (a run
    of a gustloads before ``code_sha256``): the file then holds results of two codes.
    """
    try:
        seen = json.loads(_native(f.attrs.get("resumed_by", "[]")))
    except (TypeError, ValueError):
        seen = []
    seen = list(earlier or []) + [e for e in seen if e not in (earlier or [])]
    seen.append({"by": version, "any_version": bool(any_version),
                 "at": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")}
                | ({"code_sha256": code} if code else {}))
    f.attrs["resumed_by"] = json.dumps(seen)


def _with_recovered(batches: list, part: str, journal: str, cases) -> tuple[list, int]:
    """Give the journal's batches their /correlated rows back from the interrupted file.

    Records that name rows in the file (:class:`_InFile`) get them where they verify;
    where they do not, the record's ok cases with such a row are left out (they are run
    again; its other cases have nothing in /correlated). Returns (batches, records not
    recovered).
    """
    disc = np.array([c.index for c in cases if c.gust.kind == "discrete"], np.int64)

    def named(b) -> bool:  # rows of this deck's /correlated (a damaged record names others)
        rows = b.ref[0]
        return bool(rows.size) and int(rows.min()) >= 0 and int(rows.max()) < disc.size

    wanted = [(i, b.ref[0].tolist(), b.ref[1], b.ref[2]) for i, b in enumerate(batches)
              if isinstance(b, _InFile) and named(b)]
    if not any(isinstance(b, _InFile) for b in batches):
        return batches, 0
    got = _recover_correlated(part, journal, wanted)
    out, lost = [], 0
    for i, b in enumerate(batches):
        if not isinstance(b, _InFile):
            out.append(b)
            continue
        if not named(b):  # no row to take back: every discrete case of it runs again
            lost += 1
            kinds = {c.index: c.gust.kind for c in cases}
            out.append([r for r in b if kinds.get(r.index) != "discrete" or r.status != "ok"])
            continue
        at = {int(c): k for k, c in enumerate(disc[b.ref[0]])}
        if i not in got:
            lost += 1
            out.append([r for r in b if r.index not in at or r.status != "ok"])
            continue
        mx, mn = got[i]
        out.append([dataclasses.replace(r, correlated_max=mx[at[r.index]],
                                        correlated_min=mn[at[r.index]])
                    if r.index in at and r.status == "ok" else r for r in b])
    return out, lost


def _without_lost_histories(batches: list, cases) -> list:
    """Leave out of the journal's batches the ok cases whose kept history they lack.

    A record holds no time history (``--keep-time``: megabytes a case, written to the
    HDF5 file only, after the record), so a rebuild from the journal would finish those
    cases without their ``/timeseries`` group: they are run again instead, histories
    included (the plan of a resume keeps each group's grid and window, so they come out
    as in an uninterrupted run). Records of the first layout, which held the
    histories, keep their cases.
    """
    kept = {c.index for c in cases if c.keep_time is not None}
    if not kept:
        return batches
    return [[r for r in b if r.index not in kept or r.status != "ok" or r.timeseries is not None]
            for b in batches]


def _ids_hash(ids) -> str:
    return hashlib.sha256("\n".join(ids).encode()).hexdigest()


def _start_journal(journal: str, *, deck_sha256, model_sha256, ids, outputs, inputs="[]",
                   generated_by="", code_sha256="") -> None:
    """Create the journal folder and its header.

    The header holds the sha256 of deck and model, ids, outputs, every input file with its
    sha256, the gustloads version and its code digest.
    """
    if os.path.lexists(journal):
        shutil.rmtree(journal, ignore_errors=True)
    os.makedirs(journal)
    head = {"format": JOURNAL_FORMAT, "version": 2, "deck_sha256": deck_sha256,
            "model_sha256": model_sha256, "ids_sha256": _ids_hash(ids),
            "outputs": list(outputs), "inputs": json.loads(inputs),
            "generated_by": generated_by, "code_sha256": code_sha256}
    _write_journal_header(journal, head)


JOURNAL_FORMAT = "gustloads-journal-2"
"""The ``format`` of the journal header this version writes. Every gustloads before it
refuses a journal whose format is not ``"gustloads-journal"`` (one line, exit 2, even with
--resume-any-version): they could not resume this version's journal correctly (the first
layouts see no ``.rec`` record and append their own records under the run's header, which a
later resume by the run's code then took for its own; none reruns the kept histories the
records lack). This version reads both formats, and stamps a journal of the older one when
it resumes it, before it appends a record."""
_JOURNAL_FORMATS = ("gustloads-journal", JOURNAL_FORMAT)


def _write_journal_header(journal: str, head: dict) -> None:
    """Write the journal's header (``header.json``) atomically."""
    with replacing(os.path.join(journal, "header.json")) as tmp, open(tmp, "x") as fh:
        json.dump(head, fh)


def _read_journal_header(journal: str) -> dict:
    try:
        with open(os.path.join(journal, "header.json")) as fh:
            head = json.load(fh)
    except (OSError, ValueError) as exc:
        raise ResultsError(f"{journal}: unreadable journal header ({exc})") from exc
    if head.get("format") not in _JOURNAL_FORMATS:
        raise ResultsError(f"{journal}: not a gustloads journal")
    return head


JOURNAL_FSYNC_S = 2.0
"""Journal records are fsynced at most this often (s). A killed process loses nothing
either way (the kernel holds what was written); after a power loss a record that did not
reach the disk whole fails its record CRC-32 and is skipped on resume: its cases are run again."""


def _journal_batch(journal: str, seq: int, cols: ResultColumns, sync: bool = True,
                   corr_in_file: tuple | None = None) -> None:
    """Store one batch atomically (temporary file, rename): numbers exactly as given.

    One stacked array per kind (loads, covariances, correlated values) in one CRC-sealed
    buffer (:data:`_RECORD_SUFFIX` records), so a record is one file of a few arrays
    whatever the batch size. ``sync`` fsyncs the record before
    the rename. ``corr_in_file``: (rows, CRC-32 of the max block, of the min block) of
    /correlated rows in the file already, out of HDF5's buffers
    (:meth:`ResultsWriter._write_correlated`); the record then holds those rows and the
    CRCs instead of the values
    (:func:`_recover_correlated`).
    """
    strings = {"status": list(cols.status), "error": list(cols.error),
               "warnings": _each_joined(cols.warnings, "\x1f".join)}
    arrays = {"index": cols.index, "counts": cols.counts, "loads": cols.loads,
              "cov_rows": cols.cov_rows,
              # which arrays were given: None and NaN differ (an ok case's loads must be
              # finite, arrays it does not have are None)
              "given": cols.given, "cov": cols.cov}
    if corr_in_file is None:
        # correlated loads stacked like the covariances (one member each, not two per case)
        arrays.update(corr_rows=cols.corr_rows, cmx=cols.cmx, cmn=cols.cmn)
    else:
        ks, crc_max, crc_min = corr_in_file
        arrays.update(corr_file_rows=np.asarray(ks, np.int64),
                      corr_file_crc=np.array([crc_max, crc_min], np.int64))
    try:
        # a hidden temporary: the journal reader skips it (a killed process may leave one)
        with (replacing(os.path.join(journal, f"{seq:08d}{_RECORD_SUFFIX}"), sync=sync)
              as tmp, open(tmp, "xb") as fh):
            _write_record(fh, strings, arrays)
    except OSError as exc:
        # the records already renamed into place are whole; only this batch is not kept
        raise ResultsError(f"{journal}: journalling a batch failed ({_short(exc)}); the "
                           f"{seq} batches journalled before are intact: free space, then "
                           f"rerun with --resume") from exc


_RECORD_SUFFIX = ".rec"
_RECORD_MAGIC = b"GLJREC01"
"""A journal record (``NNNNNNNN.rec``): this magic, the length of a JSON header (8 bytes,
little-endian), the header (the batch's strings, and the name, dtype and shape of each
array that follows), the arrays' bytes one after the other (C order), then the CRC-32 of
everything before it (8 bytes). One write of a few buffers, where a zip of a dozen .npy
members cost about twice the CPU; records of the first layouts (``.npz``) still read."""


def _write_record(fh, strings: dict, arrays: dict) -> None:
    """Write one journal record (:data:`_RECORD_MAGIC`) to the binary file ``fh``."""
    header = json.dumps({"strings": strings, "arrays": [
        [k, a.dtype.str, list(a.shape)] for k, a in arrays.items()]}).encode()
    bufs = [_RECORD_MAGIC, len(header).to_bytes(8, "little"), header,
            *(np.ascontiguousarray(a).reshape(-1).view(np.uint8) for a in arrays.values())]
    crc = 0
    for b in bufs:
        crc = zlib.crc32(b, crc)
        fh.write(b)
    fh.write(crc.to_bytes(8, "little"))


def _read_record(path: str) -> dict:
    """Return a journal record's arrays and strings by name (either layout).

    Raises
    ------
    ValueError
        A record that is torn (its CRC does not match, or it is cut short) or not one.
    """
    if path.endswith(".npz"):
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    with open(path, "rb") as fh:
        data = fh.read()
    if len(data) < 24 or data[:8] != _RECORD_MAGIC:
        raise ValueError(f"{path}: not a journal record")
    if zlib.crc32(memoryview(data)[:-8]) != int.from_bytes(data[-8:], "little"):
        raise ValueError(f"{path}: torn journal record (CRC mismatch)")
    n = int.from_bytes(data[8:16], "little")
    head = json.loads(data[16:16 + n])
    out = {k: list(v) for k, v in head["strings"].items()}
    pos = 16 + n
    for name, dtype, shape in head["arrays"]:
        dt = np.dtype(dtype)
        if dt.hasobject:
            raise ValueError(f"{path}: an object array in a journal record")
        count = math.prod(shape)
        if pos + count * dt.itemsize > len(data) - 8:
            raise ValueError(f"{path}: journal record cut short")
        out[name] = np.frombuffer(data, dt, count, pos).reshape(shape)
        pos += count * dt.itemsize
    return out


def _recover_child(part: str, wanted: list, out: str) -> dict:
    """In the reader child: the /correlated rows of ``wanted`` records that verify, to ``out``.

    ``wanted``: (record number, rows, crc max, crc min). Returns ``{"ok": [record numbers]}``.
    """
    found = {}
    try:
        with _open(part) as f:
            g = f["correlated"]
            for i, rows, c_mx, c_mn in wanted:
                rows = np.asarray(rows, np.int64)
                a, b = int(rows.min()), int(rows.max()) + 1
                if a < 0 or b > g["max"].shape[0]:
                    continue
                mx = g["max"][a:b][rows - a]
                mn = g["min"][a:b][rows - a]
                if block_crc(mx) == c_mx and block_crc(mn) == c_mn:
                    found[f"mx{i}"], found[f"mn{i}"] = mx, mn
    except Exception:  # noqa: BLE001 - a damaged file: whatever verified so far is kept
        pass
    with open(out, "xb") as fh:
        np.savez(fh, **found)
    return {"ok": sorted({int(k[2:]) for k in found})}


def _recover_correlated(part: str, journal: str, wanted: list) -> dict:
    """Read back from an interrupted file the /correlated rows that journal records name.

    Read in a bounded child (a damaged file cannot crash or hang the resume); only
    blocks whose CRC-32 matches the record's are returned, ``{record number: (max,
    min)}``. The cases of a record left out are run again.
    """
    if not wanted or not os.path.isfile(part):
        return {}
    out = os.path.join(journal, f".recovered-{os.getpid()}.npz")
    with contextlib.suppress(FileNotFoundError):
        os.unlink(out)
    try:
        budget = READ_BUDGET_S + os.path.getsize(part) * READ_BUDGET_RATE
        answer = run_bounded(lambda: _recover_child(part, wanted, out), budget)
        with np.load(out, allow_pickle=False) as z:
            return {i: (z[f"mx{i}"], z[f"mn{i}"]) for i in answer.get("ok", [])}
    except (BoundExceeded, OSError, ValueError, KeyError):
        return {}
    finally:
        with contextlib.suppress(OSError):
            os.unlink(out)


def _read_journal(journal: str, ny: int) -> tuple[list, int]:
    """Read the journal's batches as lists of CaseResult, in write order.

    Also returns how many records were unreadable (torn by a power loss: skipped, their
    cases are run again).
    """
    out, skipped = [], 0
    names = sorted(n for n in os.listdir(journal)
                   if n.endswith((".npz", _RECORD_SUFFIX)) and n[0] != ".")
    for n in names:
        try:
            d = _read_record(os.path.join(journal, n))
            batch = _journal_record(d, ny)
            if "corr_file_rows" in d:  # /correlated rows to take from the file (rebuild)
                ref = (d["corr_file_rows"].astype(np.int64),
                       *(int(c) for c in d["corr_file_crc"]))
                if ref[0].size:
                    batch = _InFile(batch, ref)
        except Exception:  # noqa: BLE001 - a torn record (bad CRC, short file) is skipped
            skipped += 1
            continue
        out.append(batch)
    return out, skipped


class _InFile(list):
    """A journal record's batch whose /correlated rows are in the interrupted file.

    ``ref``: (rows of /correlated, CRC-32 of the max block, of the min block).
    """

    def __init__(self, batch, ref):
        super().__init__(batch)
        self.ref = ref


def _journal_record(d: dict, ny: int) -> list:
    k = d["index"].size
    given = None
    if "loads" in d:
        loads = {name: d["loads"][j] for j, name in enumerate(RESULT_UNITS)}
        if "given" in d:
            given = {name: d["given"][j] for j, name in enumerate(RESULT_UNITS)}
        counts = d["counts"]
        covs = dict(zip(d["cov_rows"].tolist(), d["cov"], strict=True))
    else:  # the first journal layout: one array per name, cov{i} per case
        loads = {name: d[name] for name in RESULT_UNITS}
        counts = np.stack([d["n_extrapolated"], d["n_frf"], d["n_unstable"]], axis=1)
        covs = {i: d[f"cov{i}"] for i in range(k) if f"cov{i}" in d}
    for a in loads.values():
        if a.shape != (k, ny):
            raise ValueError("journal record of another output count")
    corr = ({i: (mx, mn) for i, mx, mn in zip(d["corr_rows"].tolist(), d["cmx"], d["cmn"],
                                              strict=True)} if "corr_rows" in d else {})
    batch = []
    for i in range(k):
        ts = None
        if f"ts{i}_x" in d:
            kind, outs, units = (str(v) for v in d[f"ts{i}_meta"])
            ts = {"kind": kind, "x": d[f"ts{i}_x"], "y": d[f"ts{i}_y"],
                  "outputs": outs.split("\x1f"), "units": units.split("\x1f")}
        w = str(d["warnings"][i])
        if i in corr:
            extra = {"correlated_max": corr[i][0], "correlated_min": corr[i][1]}
        else:  # the first layout: cmx{i}, cmn{i} per case
            extra = ({"correlated_max": d[f"cmx{i}"], "correlated_min": d[f"cmn{i}"]}
                     if f"cmx{i}" in d else {})
        batch.append(CaseResult(
            **extra, index=int(d["index"][i]), status=str(d["status"][i]), error=str(d["error"][i]),
            warnings=tuple(w.split("\x1f")) if w else (),
            n_extrapolated=int(counts[i, 0]), n_frf=int(counts[i, 1]),
            n_unstable=int(counts[i, 2]), timeseries=ts, covariance=covs.get(i),
            **{name: loads[name][i] if given is None or given[name][i] else None
               for name in RESULT_UNITS}))
    return batch


CHECKSUM_SCHEME = 2
"""``content_sha256_scheme`` of the files this version writes. Scheme 1 (files without
the attribute) covers /cases, /outputs, /results and /covariance; scheme 2 every dataset
and attribute of the file, /envelope and /timeseries included."""

_UNHASHED_ROOT_ATTRS = frozenset({"content_sha256"})
_HASH_SLAB_BYTES = 16 << 20
_MAX_OBJECTS = 1_000_000
_MAX_DEPTH = 32


def _checksum_v1(f: h5py.File) -> str:
    """Compute checksum scheme 1.

    sha256 over /cases, /outputs, /results, /covariance, /correlated and an /envelope
    marked ``checksummed`` (names, shapes, bytes).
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


def _feed(h, value, where: str) -> None:
    """Hash a value with its type: strings length-prefixed (UTF-8), numbers as raw bytes."""
    if isinstance(value, str | bytes):
        value = np.array([value], dtype=object)
    a = np.asarray(value)
    if a.dtype.kind in "OSU":
        items = [v if isinstance(v, bytes) else str(v).encode("utf-8", "surrogateescape")
                 for v in a.ravel()]
        # the lengths, then the bytes: unambiguous, and two C-level calls per slab
        h.update(b"s")
        h.update(np.fromiter(map(len, items), np.uint64, len(items)).astype("<u8").tobytes())
        h.update(b"".join(items))
    elif a.dtype.kind in "biufc":
        h.update(a.dtype.str.encode())
        # the same bytes as tobytes(), hashed through the buffer instead of a copy
        h.update(np.ascontiguousarray(a).reshape(-1).view(np.uint8))
    else:
        raise ResultsError(f"{where}: unexpected dtype {a.dtype} in a results file")


def _checksum_v2(f: h5py.File, path="", raw=None, strings: dict | None = None) -> str:
    """Scheme 2: sha256 over every group, dataset and attribute (names, dtypes, shapes, values).

    Objects are visited in sorted name order; only hard links are followed, each object
    once. Datasets are read in slabs of about 16 MiB, so memory stays bounded. ``raw``:
    the file's bytes (a read-only mmap of it, flushed): a contiguous numeric dataset is
    hashed from its extent there instead of read through HDF5 (the same bytes, in the
    same slabs; :func:`_raw_extent`). ``strings``: {name: str values}, string datasets'
    values as written (:func:`_string_pieces`), hashed instead of read back.
    """
    h = hashlib.sha256()
    seen: set = set()
    n_cases = _native(f.attrs.get("n_cases"))

    def attrs(obj, name: str) -> None:
        for key in sorted(obj.attrs):
            if name == "/" and key in _UNHASHED_ROOT_ATTRS:
                continue
            v = obj.attrs[key]
            h.update(f"@{name}@{key}{np.shape(v)}".encode())
            _feed(h, v, f"{path}: {name} @{key}")

    def dataset(ds: h5py.Dataset, name: str) -> None:
        if ds.is_virtual or ds.external:
            raise ResultsError(f"{path}: {name}: data stored in other files (virtual or "
                               f"external dataset); a results file must be self-contained")
        if name.startswith(("/results/", "/covariance/")):
            # rows of pending cases are legitimately unwritten; n_cases is checked
            if ds.ndim and isinstance(n_cases, int) and ds.shape[0] > max(n_cases, 0):
                raise ResultsError(f"{path}: {name}: {ds.shape[0]} rows for {n_cases} cases")
        elif ds.size * ds.dtype.itemsize > _MAX_UNBACKED_BYTES + 2048 * \
                ds.id.get_storage_size():
            raise ResultsError(f"{path}: {name}: declares shape {ds.shape} but the file "
                               f"stores {ds.id.get_storage_size()} bytes of it (damaged or "
                               f"hostile file)")
        is_str = h5py.check_string_dtype(ds.dtype) is not None
        h.update(f"D{name}:{'str' if is_str else ds.dtype.str}{ds.shape}".encode())
        attrs(ds, name)
        if ds.ndim == 0 or ds.size == 0:
            _feed(h, ds[()], f"{path}: {name}")
            return
        row = max(1, ds.size // ds.shape[0] * (16 if is_str else ds.dtype.itemsize))
        step = max(1, _HASH_SLAB_BYTES // row)
        pieces = None
        if is_str and strings and name in strings and ds.ndim == 1 and ds.shape[0] <= step:
            pieces = _string_pieces(strings[name], ds.shape[0])
        if pieces is not None:  # as _feed hashes ds[0:step], the one slab
            for p in pieces:
                h.update(p)
            return
        extent = None if raw is None or is_str else _raw_extent(ds, raw)
        if extent is not None:
            kind = ds.dtype.str.encode()
            for a in range(0, ds.shape[0], step):  # as _feed hashes ds[a:a + step]
                h.update(kind)
                h.update(extent[a * row:min(ds.shape[0], a + step) * row])
            return
        for a in range(0, ds.shape[0], step):
            _feed(h, ds[a:a + step], f"{path}: {name}")

    def group(g: h5py.Group, name: str, depth: int) -> None:
        if depth > _MAX_DEPTH:
            raise ResultsError(f"{path}: {name}: groups nested deeper than {_MAX_DEPTH}")
        h.update(f"G{name}".encode())
        attrs(g, name)
        for key in sorted(g):
            child = name.rstrip("/") + "/" + key
            link = g.get(key, getlink=True)
            if not isinstance(link, h5py.HardLink):
                raise ResultsError(f"{path}: {child}: a {type(link).__name__}; a results "
                                   f"file holds only its own groups and datasets")
            obj = g[key]
            addr = h5py.h5o.get_info(obj.id).addr
            if addr in seen or len(seen) > _MAX_OBJECTS:
                raise ResultsError(f"{path}: {child}: an object linked twice (a link loop)"
                                   if addr in seen else f"{path}: more than {_MAX_OBJECTS} "
                                   f"objects")
            seen.add(addr)
            if isinstance(obj, h5py.Group):
                group(obj, child, depth + 1)
            elif isinstance(obj, h5py.Dataset):
                dataset(obj, child)
            else:
                raise ResultsError(f"{path}: {child}: a named datatype; not a results file")

    group(f, "/", 0)
    return h.hexdigest()


def _raw_extent(ds: h5py.Dataset, raw) -> memoryview | None:
    """Return the bytes of a contiguous numeric dataset in ``raw`` (the file's), or None.

    None unless the dataset is one contiguous, allocated extent of integers or floats of
    this machine's byte order (what HDF5 would hand back unchanged) lying inside ``raw``.
    """
    dt = ds.dtype
    if dt.kind not in "iuf" or dt.byteorder not in "=<|" or ds.chunks is not None \
            or (dt.byteorder == "=" and sys.byteorder != "little"):
        return None
    offset = ds.id.get_offset()
    nbytes = ds.size * dt.itemsize
    if offset is None or ds.id.get_storage_size() != nbytes or offset + nbytes > len(raw):
        return None
    return memoryview(raw)[offset:offset + nbytes]


def _string_pieces(values, n: int) -> tuple | None:
    """Return what :func:`_feed` hashes for a slab of these str values, or None.

    None unless they are ``n`` str objects that HDF5 stores as given (UTF-8, no NUL,
    which would end a stored string).
    """
    if len(values) != n:
        return None
    try:
        # str.encode of each (UTF-8, strict): TypeError for a value that is not a str, as
        # an isinstance test would find, in one C-level pass instead of two Python ones
        items = list(map(str.encode, values))
    except (TypeError, UnicodeEncodeError):
        return None
    joined = b"".join(items)
    if b"\0" in joined:
        return None
    lengths = np.fromiter(map(len, items), np.uint64, len(items)).astype("<u8")
    return b"s", lengths.tobytes(), joined


def _checksum_from_file(f: h5py.File, path: str, strings: dict | None = None) -> str:
    """:func:`content_checksum` of an open file this process wrote (and flushed).

    Its contiguous datasets (:data:`_CONTIGUOUS_BYTES`: most of its bytes) are hashed
    from a read-only map of the file itself, without HDF5's copies (:func:`_raw_extent`);
    ``strings``: {dataset name: the str values written}, the writer's copy of string
    datasets, hashed instead of read back where they are exactly what HDF5 stored.
    """
    import mmap

    try:
        with open(path, "rb") as fh:
            mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    except (OSError, ValueError):  # no map (an empty file, a filesystem without mmap)
        return content_checksum(f)
    try:
        return _checksum_v2(f, f.filename, raw=mm, strings=strings)
    finally:
        with contextlib.suppress(BufferError):  # a view held by a traceback: the GC unmaps
            mm.close()


def content_checksum(f: h5py.File, scheme: int = CHECKSUM_SCHEME) -> str:
    """sha256 of a results file's content, by checksum scheme (1 or 2).

    Scheme 2, which this version writes: every group, dataset and attribute
    (names, dtypes, shapes, values, sorted; the ``content_sha256`` attribute
    itself excluded). Scheme 1 (older files): /cases, /outputs, /results and
    /covariance only. Stored as the root attribute ``content_sha256``, with
    ``content_sha256_scheme``, when a run finishes; ``gustloads info
    --verify`` recomputes it.
    """
    if scheme == 1:
        return _checksum_v1(f)
    if scheme == 2:
        return _checksum_v2(f, f.filename)
    raise ResultsError(f"{f.filename}: unknown content checksum scheme {scheme} (written by "
                       f"a newer gustloads?)")


def _scheme_of(f: h5py.File) -> int:
    v = _native(f.attrs.get("content_sha256_scheme", 1))
    if not isinstance(v, int) or isinstance(v, bool):
        raise ResultsError(f"{f.filename}: @content_sha256_scheme: expected an integer, "
                           f"got {v!r}")
    return v


READ_BUDGET_S = 5.0
"""Wall time, s, that reading a small results file may take before it counts as damaged
(HDF5 loops on some damaged heaps); larger files get READ_BUDGET_RATE more per byte."""
READ_BUDGET_RATE = 1.0 / (10 << 20)
"""Extra budget, s per byte of file: a sound file reads at far more than 10 MiB/s."""


def _probe_child(path: str) -> dict:
    """In the reader child: the reader's checks, then the whole file read once and hashed."""
    try:
        with _open(path) as f:
            fmt = _format_of(f)
        if fmt != FORMAT:
            return {"format": fmt}
        _read_results_net(path)  # the refusals a damaged file gets in the parent too
        with _open(path) as f:
            stored = _native(f.attrs.get("content_sha256", ""))
            scheme = _scheme_of(f) if stored else CHECKSUM_SCHEME
            now = content_checksum(f, scheme)
            if scheme != 2:
                _checksum_v2(f, path)  # read everything, also what scheme 1 leaves out
        return {"format": fmt, "stored": stored if isinstance(stored, str) else repr(stored),
                "scheme": scheme, "now": now}
    except ResultsError as exc:
        return {"error": str(exc)}
    except Exception as exc:  # noqa: BLE001 - HDF5 damage of any kind is one refusal
        return {"error": f"{path}: damaged or unreadable results file "
                         f"({type(exc).__name__}: {_short(exc)})"}


def _short(exc: BaseException) -> str:
    """Return an exception's message on one line, at most 200 characters (never file contents)."""
    text = " ".join(str(exc).split())
    return text if len(text) <= 200 else text[:197] + "..."


_SETTLED_NS = 50_000_000
"""A file unchanged for this long (ns; the kernel's file timestamps tick every few ms)
keeps its probe answer while its stat is the same."""


@functools.lru_cache(maxsize=16)
def _probe_cached(path: str, stamp: tuple) -> dict:
    budget = READ_BUDGET_S + stamp[1] * READ_BUDGET_RATE
    try:
        return run_bounded(lambda: _probe_child(path), budget)
    except BoundExceeded as exc:
        return {"error": f"{path}: damaged results file: {exc.reason}"}


def probe(path) -> dict:
    """Read a whole file once in a bounded child process (see :mod:`gustloads.bounded`).

    Returns ``{"format", "stored", "scheme", "now"}`` (root ``format``, stored and
    recomputed checksum), only ``{"format"}`` for a file that is not a results file,
    or ``{"error": message}``; cached per file state (inode, size, mtime), so the
    readers of one command read a file's content once more, not once each.
    """
    p = os.fspath(path)
    if not os.path.isfile(p):
        with _open(p):  # the usual refusal of a missing file or a folder
            pass
    st = os.stat(p)
    stamp = (st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_dev)
    if time.time_ns() - max(st.st_mtime_ns, st.st_ctime_ns) < _SETTLED_NS:
        # a file changed within a timestamp tick may change again unseen: never cached
        return _probe_cached.__wrapped__(p, stamp)
    return _probe_cached(p, stamp)


def _not_results(path, fmt) -> str:
    what = "a gustloads model file" if fmt == MODEL_FORMAT else (
        "no root attribute 'format'" if fmt is None else f"format '{fmt}'")
    return f"{path}: not a gustloads results file ({what})"


def _require_readable(path) -> dict:
    answer = probe(path)
    if "error" in answer:
        raise ResultsError(answer["error"])
    return answer


def verify(path) -> tuple[bool, str]:
    """Recompute a finished results file's content checksum.

    Returns
    -------
    ok : bool
    message : str

    Raises
    ------
    ResultsError
        When the file cannot be read at all (missing, not HDF5, damaged HDF5
        structures: bounded in time, see :func:`probe`).
    """
    answer = _require_readable(path)
    if answer["format"] != FORMAT:
        raise ResultsError(_not_results(path, answer["format"]))
    stored, now = answer["stored"], answer["now"]
    if not stored:
        return False, f"{path}: no content checksum (an unfinished run, or an older file)"
    if now != stored:
        return False, (f"{path}: content checksum MISMATCH (stored {stored[:16]}..., "
                       f"now {now[:16]}...)")
    scope = "every dataset and attribute" if answer["scheme"] == 2 else (
        "scheme 1: /cases, /outputs, /results, /covariance")
    return True, f"{path}: content checksum ok ({now[:16]}..., {scope})"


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
    def child() -> dict:
        try:
            with _open(path) as f:
                return {"format": _format_of(f)}
        except ResultsError as exc:
            return {"error": str(exc)}
        except Exception as exc:  # noqa: BLE001 - damaged HDF5 structures
            return {"error": f"{path}: damaged or unreadable file ({type(exc).__name__}: "
                             f"{_short(exc)})"}

    try:
        answer = run_bounded(child, READ_BUDGET_S)
    except BoundExceeded as exc:
        raise ResultsError(f"{path}: damaged file: {exc.reason}") from None
    if "error" in answer:
        raise ResultsError(answer["error"])
    fmt = answer["format"]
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
    answer = _require_readable(path)  # bounded: a damaged file cannot hang this process
    if answer["format"] != FORMAT:
        raise ResultsError(_not_results(path, answer["format"]))
    r = _read_results_net(path)
    stored = answer["stored"]
    if stored and stored != answer["now"]:
        raise ResultsError(f"{path}: content checksum mismatch (stored {stored[:16]}..., now "
                           f"{answer['now'][:16]}...): the file is damaged or was changed "
                           f"after its run")
    pending = int(np.sum(r.cases["status"] == "pending"))
    if r.complete and pending:
        raise ResultsError(f"{path}: says complete but {pending} cases are pending")
    return r


def _read_results_net(path) -> Results:
    try:
        return _read_results(path)
    except ResultsError:
        raise
    except (KeyError, OSError, RuntimeError, TypeError, ValueError, MemoryError) as exc:
        # HDF5 damage the checks did not foresee (a link loop ...): still one clean refusal
        raise ResultsError(f"{path}: damaged or unreadable results file "
                           f"({type(exc).__name__}: {_short(exc)})") from exc


def _read_results(path) -> Results:
    """:func:`read_results` without its net for unforeseen HDF5 errors (and unbounded)."""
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
        st = cases.get("status")
        if st is not None and st.size and bool(np.any(st == UNWRITTEN)):
            # a file being written: its cases not written yet
            cases["status"] = np.where(st == UNWRITTEN, "pending", st)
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


def read_case_warnings(path, rows: int = 65536):
    """Yield ``/cases/id`` and ``/cases/warnings`` of a file this process has just written.

    For ``run``'s closing summary: the writer has checksummed and renamed the
    file moments before, so it is neither probed in a bounded child nor read
    whole (its /correlated is most of it) as :func:`read_results` does; the two
    columns are read ``rows`` cases at a time (a million cases' warning texts
    as one fixed-width array would take gigabytes).

    Yields
    ------
    ids, warnings : ndarray of str objects, shape (<= rows,)
    """
    with _open(path) as f:
        ids, texts = f.get("/cases/id"), f.get("/cases/warnings")
        for name, ds in (("/cases/id", ids), ("/cases/warnings", texts)):
            if not isinstance(ds, h5py.Dataset) or ds.ndim != 1 or \
                    h5py.check_string_dtype(ds.dtype) is None:
                raise ResultsError(f"{path}: missing dataset {name} (1-D strings)")
        if ids.shape != texts.shape:
            raise ResultsError(f"{path}: /cases/warnings: expected shape {ids.shape}, got "
                               f"{texts.shape}")
        for a in range(0, ids.shape[0], rows):
            yield ids.asstr()[a:a + rows], texts.asstr()[a:a + rows]


# --------------------------------------------------------------------------- summary

def read_timeseries(path, index: int) -> dict | None:
    """Read the kept time history or response PSD of case ``index`` (``/timeseries/{index:07d}``).

    Returns
    -------
    dict or None
        ``kind`` ("time" or "psd"), ``x`` (t in s, or frequency in Hz, shape (n,)),
        ``y`` (shape (n, nkept)), ``outputs`` and ``units`` (lists of str); None when
        the case kept none.
    """
    _require_readable(path)  # bounded: the whole file was read once without harm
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
    # verified first, sealed again (checksum scheme 2), replaced atomically
    with amend(path) as f:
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
        g.attrs["checksummed"] = np.bool_(True)  # as scheme 1 marks a covered /envelope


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
    """Return a multi-line human summary of a results file (for ``gustloads info``).

    Shows format and version, completeness, provenance (generated_by with the
    code digest, created, deck, model), the number of cases by status and, per output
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
        f"generated by: {a['generated_by']}"
        + (f" (code sha256 {a['code_sha256']})" if a.get("code_sha256") else ""),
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
