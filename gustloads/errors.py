"""One exception hierarchy for everything gustloads refuses.

The CLI turns any :class:`GustloadsError` into one line on stderr and exit
code 2; library code never calls ``sys.exit``.
"""

from __future__ import annotations


class GustloadsError(Exception):
    """Base class of every error gustloads raises on purpose."""


class DeckError(GustloadsError):
    """A case deck is malformed: the message names file, key path and line."""

    def __init__(self, message: str, *, file: str | None = None, path: str | None = None,
                 line: int | None = None):
        self.file = file
        self.path = path
        self.line = line
        super().__init__(located(message, file=file, path=path, line=line))


class DeckErrors(DeckError):
    """Several independent errors of one deck, found in one pass (first one's place).

    Attributes
    ----------
    errors : tuple of DeckError
        In the order of their lines.
    """

    def __init__(self, errors):
        self.errors = tuple(errors)
        first = self.errors[0]
        Exception.__init__(self, "\n".join(str(e) for e in self.errors))
        self.file, self.path, self.line = first.file, first.path, first.line
        self.message = getattr(first, "message", None)


def located(message: str, *, file=None, path: str | None = None, line: int | None = None) -> str:
    """``FILE:LINE, key 'a.b': message`` (the parts that are known)."""
    where = []
    if file:
        where.append(str(file) + (f":{line}" if line else ""))
    if path:
        where.append(f"key '{path}'")
    prefix = ", ".join(where)
    return f"{prefix}: {message}" if prefix else message


class ModelError(GustloadsError):
    """A model (file or in-memory) is inconsistent: the message names the dataset."""


class SolveError(GustloadsError):
    """A case cannot be solved (singular system, non-finite result, extrapolation refused)."""


class ResultsError(GustloadsError):
    """A results file is missing, foreign, of a newer format or locked."""


class OutputError(GustloadsError):
    """An output is refused before anything is written.

    It is an input, a folder, or it exists and ``--overwrite`` was not given
    (:func:`gustloads.atomic.check_output`).
    """
