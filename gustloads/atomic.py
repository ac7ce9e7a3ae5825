"""Atomic file replacement: the one way gustloads writes a file that must never be torn.

Every file a reader may open while it is being written (model, OP4 and its side
files, state-space exports, the results journal and its header, an amended
results file, the envelope CSV/JSON, CSV exports, plots, the HTML report) is
written under a temporary name beside the target, flushed to disk and renamed
onto it, so a crash leaves either the old file or the new one. The results file
itself grows as ``OUT.partial`` and is flushed (:func:`fsync`) and renamed by
:meth:`gustloads.results.ResultsWriter.finish`.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def fsync(path) -> None:
    """Flush a written file's data to disk (before it is renamed into place)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def replacing(target, *, sync: bool = True) -> Iterator[Path]:
    """Yield a fresh temporary name beside ``target``, renamed onto it when the block succeeds.

    The caller creates the file (``h5py.File(tmp, "x")``, ``open(tmp, "x")``,
    ``numpy.savez``), so it gets the usual umask permissions (``mkstemp`` would
    make it owner-only). The name is ``.{name}.{random hex}.tmp{suffix}``: hidden,
    unique, and with the target's suffix (numpy appends ``.npz`` otherwise). When
    the block raises, the temporary file is removed and ``target`` is untouched.

    Parameters
    ----------
    target : str or os.PathLike
    sync : bool
        Flush the file to disk before the rename (default). Without it the rename is
        still atomic against a crash of the process, not against a power loss (the
        results journal fsyncs its records at most every few seconds).

    Yields
    ------
    Path
        The temporary name to write.
    """
    p = Path(target)
    tmp = p.with_name(f".{p.name}.{uuid.uuid4().hex}.tmp{p.suffix}")
    try:
        yield tmp
        if sync:
            fsync(tmp)
        os.replace(tmp, p)
    finally:
        if os.path.lexists(tmp):
            os.unlink(tmp)
