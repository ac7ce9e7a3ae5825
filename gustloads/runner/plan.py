"""The job list: cases grouped by the frequency responses they share."""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass

from gustloads.control import ControlLaw
from gustloads.jobs import OPEN_LOOP, Case


@dataclass(frozen=True)
class Job:
    """Cases that share one set of frequency responses.

    Attributes
    ----------
    cases : tuple of Case
    law : ControlLaw or None
        The cases' control law (None: open loop).
    returns : tuple of int or None
        Indices of the cases whose results the job returns (None: every case). A
        group split for its kept histories (:data:`KEPT_CASES_PER_JOB`) is solved
        whole by each of its jobs, so every part has the group's frequency grid and
        window, and its numbers are the whole group's bitwise; each part returns
        its own cases.
    """

    cases: tuple[Case, ...]
    law: ControlLaw | None = None
    returns: tuple[int, ...] | None = None

    def __post_init__(self):
        """Check that ``returns`` is a non-empty subset of the job's case indices."""
        if self.returns is not None:
            own = {c.index for c in self.cases}
            if not self.returns or any(i not in own for i in self.returns):
                raise ValueError(f"Job.returns {self.returns!r}: expected a non-empty subset "
                                 f"of the job's case indices")

    def returned(self) -> tuple[Case, ...]:
        """Return the cases whose results this job returns, in job order."""
        if self.returns is None:
            return self.cases
        keep = set(self.returns)
        return tuple(c for c in self.cases if c.index in keep)


KEPT_CASES_PER_JOB = 8
"""Cases that keep their time history or PSD (``--keep-time``) per job at most.

A job's results, histories included, travel from its worker to the parent as one
message, and a few jobs are in flight at a time: this bounds the memory the
histories hold on their way to disk (a GTA case's history is about 1.5 MiB) whatever
the number of cases kept. Each part of a split group solves the whole group again
(its grid and window depend on all its gusts): the price of a history is its
transform and its bytes, against which the solve is small."""


def _parts(cases: list[Case], only=None) -> list[tuple[int, ...] | None]:
    """Return what each job of one frequency-response group returns (:attr:`Job.returns`)."""
    mine = cases if only is None else [c for c in cases if c.index in only]
    if not mine:
        return []
    kept = [c.index for c in mine if c.keep_time is not None]
    if len(kept) <= KEPT_CASES_PER_JOB:
        return [None if len(mine) == len(cases) else tuple(c.index for c in mine)]
    rest = tuple(c.index for c in mine if c.keep_time is None)
    parts = [tuple(kept[i:i + KEPT_CASES_PER_JOB])
             for i in range(0, len(kept), KEPT_CASES_PER_JOB)]
    return ([rest] if rest else []) + parts


def plan(cases: Sequence[Case], control_laws: Mapping[str, ControlLaw] | None = None,
         only: Collection[int] | None = None) -> list[Job]:
    """Group cases by :attr:`Case.frf_key`, in order of first appearance.

    A group with more than :data:`KEPT_CASES_PER_JOB` cases that keep their
    histories becomes several jobs, each returning at most that many of them (and
    one returning the group's other cases).

    Parameters
    ----------
    cases : sequence of Case
        Every case of the deck: a group's grid and window depend on all its gusts.
    control_laws : mapping, optional
    only : collection of int, optional
        Indices of the cases to return (a resumed run's cases still to do): the
        jobs solve whole groups and return only these, so that a group cut by an
        interruption gives the numbers of an uninterrupted run.

    Raises
    ------
    KeyError
        A case names a control law that ``control_laws`` lacks.
    """
    laws = control_laws or {}
    groups: dict[tuple, list[Case]] = {}
    for c in cases:
        groups.setdefault(c.frf_key, []).append(c)
    wanted = None if only is None else frozenset(only)
    return [Job(tuple(v), None if v[0].control == OPEN_LOOP else laws[v[0].control], part)
            for v in groups.values() for part in _parts(v, wanted)]
