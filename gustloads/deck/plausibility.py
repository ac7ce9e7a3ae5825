"""Plausibility warnings of an expanded deck: valid, but probably not what was meant.

``gustloads validate`` (and ``run``) print them; they never refuse a deck.
Each names the deck file and key, the number of cases and the first case ids.
"""

from __future__ import annotations

from collections.abc import Callable

from gustloads import atmosphere

GRADIENT_RANGE_FT = (30.0, 350.0)
"""CS-25.341(a): gust gradients H from 30 to 350 ft."""
GRADIENT_SLACK = 0.02
"""Relative slack on the gradient range: metric roundings of 30 and 350 ft (9 m, 107 m) are
inside it."""
MAX_PLAUSIBLE_MPS = 40.0
"""Largest plausible gust velocity, m/s TAS: CS-25's largest, U_ref 56 ft/s EAS at V_C, is
17.1 m/s EAS and about 31 m/s TAS at 35 000 ft; 40 m/s is 131 ft/s, what ft/s typed as
m/s looks like."""
FIRST = 3
"""Case ids shown per warning."""


def _line(what: str, ids: list[str]) -> str:
    more = ", ..." if len(ids) > FIRST else ""
    return f"{what} ({len(ids)} cases: {', '.join(ids[:FIRST])}{more})"


def plausibility(deck, model_loader: Callable | None = None) -> list[str]:
    """Warnings on a loaded deck.

    Parameters
    ----------
    deck : gustloads.deck.Deck
    model_loader : callable, optional
        Maps a model reference to a Model; with it, a flight Mach beyond the
        model's aerodynamic tables is checked too (cases run with ``aero_mach``).

    Returns
    -------
    list of str
        One line each, starting with the deck file and the key concerned.
    """
    lo, hi = (h * atmosphere.FT for h in GRADIENT_RANGE_FT)
    short, big_u, big_s, vd, beyond = [], [], [], [], []
    tables: dict = {}
    for c in deck.cases:
        g, f = c.gust, c.flight
        if g.kind == "discrete":
            if not (lo * (1 - GRADIENT_SLACK) <= g.gradient_m <= hi * (1 + GRADIENT_SLACK)):
                short.append(c.id)
            if abs(g.amplitude_mps) > MAX_PLAUSIBLE_MPS:
                big_u.append(c.id)
        elif g.sigma_mps > MAX_PLAUSIBLE_MPS:
            big_s.append(c.id)
        limit = deck.vd_eas_mps.get(c.model_name)
        if limit and f.eas_mps > limit * (1 + 1e-9):
            vd.append(c.id)
        if model_loader is not None and f.aero_mach is not None:
            if c.model not in tables:
                try:
                    m = model_loader(c.model)
                    tables[c.model] = (min(m.machs), max(m.machs))
                except Exception:  # an unloadable model is reported where it is loaded
                    tables[c.model] = None
            span = tables[c.model]
            tol = c.solver.mach_tolerance
            accepted = c.solver.aero_mach_tolerance  # the deck's own, stated acceptance
            if accepted is not None and abs(f.mach - f.aero_mach) <= accepted:
                continue
            if span and not (span[0] - tol <= f.mach <= span[1] + tol):
                beyond.append(c.id)
    file = deck.file
    out = []
    if short:
        out.append(_line(f"{file}: gusts: a gradient outside CS-25's {GRADIENT_RANGE_FT[0]:g}-"
                         f"{GRADIENT_RANGE_FT[1]:g} ft ({lo:.2f}-{hi:.2f} m)", short))
    if big_u:
        out.append(_line(f"{file}: gusts: a gust amplitude above {MAX_PLAUSIBLE_MPS:g} m/s "
                         f"(ft/s given as m/s? amplitude_fps takes ft/s)", big_u))
    if big_s:
        out.append(_line(f"{file}: gusts: an rms gust velocity above {MAX_PLAUSIBLE_MPS:g} m/s "
                         f"(ft/s given as m/s? sigma_fps takes ft/s)", big_s))
    if vd:
        out.append(_line(f"{file}: flight: EAS above the V_D stated in cs25.vd_eas_*", vd))
    if beyond:
        spans = sorted({s for s in tables.values() if s})
        have = ", ".join(f"{a:g}-{b:g}" if a != b else f"{a:g}" for a, b in spans)
        out.append(_line(f"{file}: flight: a flight Mach number beyond the model's aerodynamic "
                         f"tables (Mach {have}), run on them through aero_mach", beyond))
    return out
