"""``-`` as a file name: an HDF5 input read from stdin, a binary output sent to stdout.

HDF5 needs random access, and the readers check every file in a bounded child
process by its path (:func:`gustloads.results.probe`), so stdin is first copied,
at most :data:`STDIN_MAX_BYTES`, to a private temporary file that is removed
afterwards. Messages and printed text name ``<stdin>``, never that file.

An output ``-`` (``report -o -``, ``plot -o -``, ``model ... -o -``) is written
to a temporary file the same way and copied to stdout only once the command
succeeded: a failed command sends nothing, never half a file.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys

from gustloads import owned
from gustloads.errors import GustloadsError, ModelError, ResultsError, SolveError

STDIN = "<stdin>"
"""How messages name a file read from stdin."""
STDOUT = "<stdout>"
"""How messages name a file written to stdout."""

STDIN_MAX_BYTES = 4 << 30
"""Largest HDF5 file read from stdin (4 GiB; the CS-25 sweep's results are ~40 MB): a
bound on what a stray pipe can fill the temporary folder with. Pass a larger file by path."""

_CHUNK = 1 << 20

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


class StdinFile:
    """A path to read in place of ``-``, and the text rewriting that hides it."""

    def __init__(self, path: str, temporary: bool):
        self.path = path
        self.temporary = temporary

    def show(self, text: str) -> str:
        """``text`` with the temporary file's path replaced by ``<stdin>``."""
        return text.replace(self.path, STDIN) if self.temporary else text

    def shown(self, value):
        """:meth:`show` through the strings of a JSON-ready dict or list."""
        if isinstance(value, str):
            return self.show(value)
        if isinstance(value, dict):
            return {k: self.shown(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [self.shown(v) for v in value]
        return value



def binary_stream(name: str):
    """Return the binary layer of sys.stdin or sys.stdout (click's CliRunner swaps both)."""
    stream = getattr(sys, name)
    return getattr(stream, "buffer", stream)


def _copy_stdin(dst: str, limit: int) -> int:
    """Copy stdin to ``dst`` and return its size in bytes.

    Refuses a terminal, more than ``limit`` bytes, an empty stream and a stream that is
    not HDF5 (by its signature, before the rest is read).
    """
    stream = binary_stream("stdin")
    if stream.isatty():
        raise GustloadsError(f"{STDIN}: '-' reads an HDF5 file from stdin, which is a "
                             f"terminal; pipe or redirect one (gustloads info - < out.h5)")
    n = 0
    with open(dst, "wb") as fh:
        while True:
            chunk = stream.read(_CHUNK)
            if not chunk:
                break
            if n == 0 and not chunk.startswith(_HDF5_SIGNATURE[:len(chunk)]):
                raise GustloadsError(f"{STDIN}: not an HDF5 file (it does not start with the "
                                     f"HDF5 signature); '-' expects a results or model file")
            n += len(chunk)
            if n > limit:
                raise GustloadsError(f"{STDIN}: more than {limit} bytes; pass a file this "
                                     f"large by its path instead of '-'")
            fh.write(chunk)
    if n < len(_HDF5_SIGNATURE):
        raise GustloadsError(f"{STDIN}: " + ("empty" if n == 0 else f"only {n} bytes")
                             + ": expected an HDF5 results or model file")
    return n


def _renamed(exc: GustloadsError, tmp: str, name: str = STDIN) -> GustloadsError:
    """Return the same refusal, naming ``name`` instead of the temporary file."""
    text = str(exc).replace(tmp, name)
    cls = type(exc) if type(exc) in (GustloadsError, ResultsError, ModelError,
                                     SolveError) else GustloadsError
    return cls(text)


@contextlib.contextmanager
def hdf5_input(path: str, *, limit: int | None = None):
    """Yield a :class:`StdinFile` for ``path``: the file itself, or stdin for ``-``.

    Stdin is copied to a temporary file, removed on exit.

    Raises
    ------
    GustloadsError
        Stdin is a terminal, empty, not HDF5 or larger than ``limit`` bytes (default
        :data:`STDIN_MAX_BYTES`); refusals raised inside the block name ``<stdin>``.
    """
    if path != "-":
        yield StdinFile(path, temporary=False)
        return
    folder = owned.make(owned.STDIN_PREFIX)  # a killed command's is removed by the next
    tmp = os.path.join(folder, "stdin.h5")
    try:
        _copy_stdin(tmp, STDIN_MAX_BYTES if limit is None else limit)
        try:
            yield StdinFile(tmp, temporary=True)
        except GustloadsError as exc:
            raise _renamed(exc, tmp) from None
    finally:
        owned.release(folder)


@contextlib.contextmanager
def file_output(out: str, *, suffix: str = ""):
    """Yield the path to write ``out`` to; for ``-``, a temporary file sent to stdout.

    The temporary file is named with ``suffix`` (e.g. ``.png``: some writers choose
    the format by it); its bytes reach stdout only when the block succeeds.

    Raises
    ------
    GustloadsError
        Refusals raised inside the block name ``<stdout>`` instead of the temporary file.
    """
    if out != "-":
        yield out
        return
    folder = owned.make(owned.STDOUT_PREFIX)
    tmp = os.path.join(folder, "stdout" + suffix)
    try:
        try:
            yield tmp
        except GustloadsError as exc:
            raise _renamed(exc, tmp, STDOUT) from None
        with open(tmp, "rb") as fh:
            shutil.copyfileobj(fh, binary_stream("stdout"))
    finally:
        owned.release(folder)
