"""Per-case warnings by kind: what ``run`` prints at its end and ``info`` counts.

A case's warnings are stored as free text in ``/cases/warnings``. Each kind
below is recognised by a phrase its messages always contain; a case counts
once per kind. ``method`` is the label every state-space, hybrid or Lyapunov
case carries (its rational fit error): informational, listed but not a
warning for ``run --strict``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

KINDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("k-extrapolation", ("beyond the tabulated k range",)),
    ("k-below-table", ("below the first tabulated k",)),
    ("window", ("has not decayed",)),
    ("precursor", ("non-causal precursor:",)),
    ("gust-truncation", ("the transform is truncated",)),
    ("rigid-body-drift", ("rigid-body drift",)),
    ("stability", ("stability count inconclusive", "near-zero rigid-body root")),
    ("unstable-solved", ("solved anyway (solver.stability: warn)",)),
    ("rational-fit", ("rational approximation error", "rational fit (")),
    ("turbulence-filter", ("von Karman fit (order",)),
    ("white-noise", ("white-noise feed-through", "have a white-noise part")),
    ("aero-mach", ("aero_mach",)),
    ("method", ("rational fit error",)),
)
"""(kind, phrases): a warning text containing any phrase is of that kind."""
INFORMATIONAL = frozenset({"method"})
"""Kinds that are labels, not warnings: ``run --strict`` ignores them."""
FIRST_IDS = 3
"""Case ids shown per kind."""


SEPARATOR = "\n"
"""Between the messages of one case in ``/cases/warnings``. Messages contain "; "
themselves, which files before 2026-12-18 also used between them: there the
messages cannot be told apart, and a multi-message text counts as one message."""


def join_warnings(messages: Iterable[str]) -> str:
    """One case's messages as the ``/cases/warnings`` text (a newline in a message is a space)."""
    return SEPARATOR.join(m.replace(SEPARATOR, " ") for m in messages)


def split_warnings(text: str) -> list[str]:
    """Split a ``/cases/warnings`` text into its messages (an older file's text is one)."""
    return [m for m in text.split(SEPARATOR) if m] if text else []


def message_pieces(text: str) -> list[str]:
    """Cut a ``/cases/warnings`` text at newlines and at "; ", either file's separator.

    An older file's text cannot be told from one message with "; " in it: cut the same
    way, texts of either age that hold the same messages give the same pieces.
    """
    return [p for m in split_warnings(text) for p in m.split("; ") if p]


def same_warnings(a: str, b: str) -> bool:
    """Whether two ``/cases/warnings`` texts hold the same messages, either separator."""
    return a == b or message_pieces(a) == message_pieces(b)


def kinds_of(text: str) -> list[str]:
    """Warning kinds in one case's warning text, in :data:`KINDS` order.

    Each message is matched on its own: one that no kind recognises adds "other",
    even beside recognised ones (so ``run --strict`` cannot miss it).
    """
    found: set[str] = set()
    other = False
    for message in split_warnings(text):
        kinds = {kind for kind, phrases in KINDS if any(p in message for p in phrases)}
        found |= kinds
        other = other or not kinds
    return [k for k, _ in KINDS if k in found] + (["other"] if other else [])


@dataclass(frozen=True)
class KindCount:
    """Cases with one kind of warning.

    Attributes
    ----------
    kind : str
    n_cases : int
    first_ids : tuple of str
        The first (in deck order) at most :data:`FIRST_IDS` case ids.
    informational : bool
        True for a label that ``--strict`` ignores.
    """

    kind: str
    n_cases: int
    first_ids: tuple[str, ...]
    informational: bool


@dataclass(frozen=True)
class WarningSummary:
    """Warnings of a results file by kind.

    Attributes
    ----------
    n_cases : int
        Cases of the file.
    n_warned : int
        Cases with at least one warning that is not informational.
    kinds : tuple of KindCount
        In the order of :data:`KINDS`, "other" last; only kinds that occur.
    """

    n_cases: int
    n_warned: int
    kinds: tuple[KindCount, ...]

    def lines(self) -> list[str]:
        """Human lines: a headline, then one per kind with its first case ids."""
        if not self.kinds:
            return [f"warnings: none in {self.n_cases} cases"]
        out = [f"warnings: {self.n_warned} of {self.n_cases} cases (texts in /cases/warnings)"]
        w = max(len(k.kind) for k in self.kinds)
        for k in self.kinds:
            more = ", ..." if k.n_cases > len(k.first_ids) else ""
            note = " (informational)" if k.informational else ""
            out.append(f"  {k.kind:<{w}}  {k.n_cases:>7} cases{note}: "
                       f"{', '.join(k.first_ids)}{more}")
        return out

    def as_dict(self) -> dict:
        """Return the summary as JSON-ready data (docs/cli-json.md)."""
        return {"n_cases": self.n_cases, "n_warned": self.n_warned,
                "kinds": [{"kind": k.kind, "n_cases": k.n_cases, "first_ids": list(k.first_ids),
                           "informational": k.informational} for k in self.kinds]}


def summarize_warnings(ids: Sequence[str], texts: Iterable[str]) -> WarningSummary:
    """Count cases per warning kind.

    Parameters
    ----------
    ids : sequence of str, length n
        Case ids, in deck order.
    texts : iterable of str, length n
        Each case's warning text (``/cases/warnings``).
    """
    order = [k for k, _ in KINDS] + ["other"]
    counts: dict[str, list] = {}
    warned = 0
    n = 0
    for cid, text in zip(ids, texts, strict=True):
        n += 1
        if not text:  # most cases: no warning, no kind (kinds_of("") is empty)
            continue
        kinds = kinds_of(str(text))
        if any(k not in INFORMATIONAL for k in kinds):
            warned += 1
        for k in kinds:
            entry = counts.setdefault(k, [0, []])
            entry[0] += 1
            if len(entry[1]) < FIRST_IDS:
                entry[1].append(str(cid))
    kinds = tuple(KindCount(k, counts[k][0], tuple(counts[k][1]), k in INFORMATIONAL)
                  for k in order if k in counts)
    return WarningSummary(n, warned, kinds)


def results_warnings(results) -> WarningSummary:
    """:func:`summarize_warnings` of a :class:`gustloads.results.Results`."""
    c = results.cases
    return summarize_warnings([str(i) for i in c["id"]], [str(w) for w in c["warnings"]])
