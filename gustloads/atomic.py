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

from gustloads.errors import OutputError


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


def same_file(a, b) -> bool:
    """Tell whether paths ``a`` and ``b`` name one file.

    The same resolved path (symbolic links followed), or the same inode (a hard
    link, another mount of the folder).
    """
    a, b = os.fspath(a), os.fspath(b)
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        sa, sb = os.stat(a), os.stat(b)
    except OSError:  # one of them does not exist (or cannot be seen): not the same file
        return False
    return (sa.st_dev, sa.st_ino) == (sb.st_dev, sb.st_ino)


def check_output(out, inputs=(), *, overwrite: bool, what: str, companions=()) -> None:
    """Refuse an output that is an input, a folder, or exists without ``overwrite``.

    The one guard every output of every command passes before anything is
    opened for writing. An output that is one of the inputs (the results file
    being read, the deck, an include, a model, a controller, a PSD or 1-g
    table, an OP4 or side file) is refused, ``overwrite`` or not: outputs never
    replace what they are computed from. A folder is refused; an existing file
    (a dangling link included) is replaced only with ``overwrite``, and the
    caller then writes it atomically (:func:`replacing`).

    Parameters
    ----------
    out : str or os.PathLike
        The file to write.
    inputs : iterable
        Paths, or ``(role, path, ...)`` tuples (the role names the input in the refusal).
    overwrite : bool
        ``--overwrite`` was given.
    what : str
        What is written ("plot", "report", ...), for the messages.
    companions : iterable of str
        Suffixes of files written beside ``out`` (``.partial`` ...): each must not be an
        input either.

    Raises
    ------
    OutputError
        One line naming ``out`` and, for an input, its role and path.
    """
    out = os.fspath(out)
    named = []
    for item in inputs:
        role, path = (item[0], item[1]) if isinstance(item, tuple) else ("input", item)
        if path is not None and not str(path).startswith(("builtin:", "<")):
            named.append((role, os.fspath(path)))
    for target in [out] + [out + sfx for sfx in companions]:
        for role, path in named:
            if same_file(target, path):
                raise OutputError(f"{out}: is an input ({role} {path}); refusing to write "
                                     f"the {what} there, --overwrite or not")
    if os.path.isdir(out):
        raise OutputError(f"{out}: is a folder; cannot write the {what} there")
    if os.path.lexists(out) and not overwrite:
        raise OutputError(f"{out}: exists; pass --overwrite to replace it")


def named_files(data, folder) -> list[str]:
    """Return the existing files a parsed YAML document names, relative to ``folder``.

    Every string of a build-fe spec or an OP4 side file that names a file: the
    inputs such a document brings in, for :func:`check_output`.
    """
    found, todo = [], [data]
    while todo:
        v = todo.pop()
        if isinstance(v, dict):
            todo.extend(v.values())
        elif isinstance(v, list | tuple):
            todo.extend(v)
        elif isinstance(v, str) and v and "\0" not in v and len(v) < 4096:
            p = os.path.join(os.fspath(folder), v)
            if os.path.isfile(p):
                found.append(p)
    return found
