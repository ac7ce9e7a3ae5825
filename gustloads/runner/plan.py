"""The job list: cases grouped by the frequency responses they share."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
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
    """

    cases: tuple[Case, ...]
    law: ControlLaw | None = None


def plan(cases: Sequence[Case], control_laws: Mapping[str, ControlLaw] | None = None
         ) -> list[Job]:
    """Group cases by :attr:`Case.frf_key`, in order of first appearance.

    Raises
    ------
    KeyError
        A case names a control law that ``control_laws`` lacks.
    """
    laws = control_laws or {}
    groups: dict[tuple, list[Case]] = {}
    for c in cases:
        groups.setdefault(c.frf_key, []).append(c)
    return [Job(tuple(v), None if v[0].control == OPEN_LOOP else laws[v[0].control])
            for v in groups.values()]
