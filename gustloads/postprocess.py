"""Post-processing of results files: envelopes and case-by-case regression diffs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gustloads.critical import ALL_DIRECTIONS
from gustloads.results import read_results, read_timeseries, write_envelope

KEPT_OVERSAMPLE = 8
"""Samples per Nyquist sample of a kept frequency-domain time history
(``gustloads.solver.OVERSAMPLE``)."""


@dataclass(frozen=True)
class Envelope:
    """Extreme total loads over all ok cases.

    Attributes
    ----------
    outputs, units : tuple of str, length ny
    max, min : ndarray, shape (ny,)
        Largest ``limit_max`` and smallest ``limit_min`` (P_1g included when
        the deck adds it), NaN where no ok case has a value.
    max_case, min_case : tuple of str
        The critical case ids ("" where none).
    max_correlated, min_correlated : ndarray, shape (ny, ny)
        Row j: every output's incremental value that goes with output j's
        critical value: at the instant of its peak for a discrete case (from
        ``/correlated``, or a kept time history for older files); cov_kj /
        sigma_j (times the sign) for a continuous case, from the stored output
        covariance.
    """

    outputs: tuple[str, ...]
    units: tuple[str, ...]
    max: np.ndarray
    min: np.ndarray
    max_case: tuple[str, ...]
    min_case: tuple[str, ...]
    max_correlated: np.ndarray | None = None
    min_correlated: np.ndarray | None = None


def envelope(path) -> Envelope:
    """Per-output envelope of a results file (ok cases only), with correlated loads.

    The critical cases and their correlated values come from
    :func:`gustloads.critical.loads_envelope` (over every gust direction).
    A discrete critical case of a file without ``/correlated`` (written
    before correlated loads were stored) falls back to its kept time history,
    read at the peak instant on its band-limited interpolant
    (:func:`gustloads.stats.values_at_times`).
    """
    from gustloads.critical import loads_envelope

    r = read_results(path)
    return envelope_from(r, loads_envelope(r), path=path)


def envelope_from(r, env, path=None) -> Envelope:
    """Return the :class:`Envelope` (all directions) of a loads envelope.

    ``env`` is a :class:`~gustloads.critical.LoadsEnvelope`.

    Parameters
    ----------
    r : gustloads.results.Results
    env : gustloads.critical.LoadsEnvelope
    path : str, optional
        Where to look for kept time histories when a correlated row is not stored.
    """
    from gustloads.stats import values_at_times

    ny = len(r.output_names)
    vals = {s: np.full(ny, np.nan) for s in ("max", "min")}
    who = {s: [""] * ny for s in ("max", "min")}
    corr = {s: np.full((ny, ny), np.nan) for s in ("max", "min")}
    histories: dict = {}  # a case's kept time history, read once
    for c in env.critical:
        if c.direction != ALL_DIRECTIONS:
            continue
        j, side = c.output, c.side
        vals[side][j] = c.total
        who[side][j] = c.case_id
        corr[side][j] = c.correlated
        if c.source == "not stored" and c.kind == "discrete" and path is not None:
            if c.index not in histories:
                histories[c.index] = _history(path, c.index, r.output_names)
            hist = histories[c.index]
            t_star = r.results[f"t_peak_{side}"][c.index, j]
            if hist is not None and np.isfinite(t_star):
                # a kept frequency-domain history is one period of the 8x transform:
                # read it on its band-limited interpolant, as the peaks are found
                t, y = hist
                corr[side][j] = values_at_times(y.T[None], t[0], t[1] - t[0], [[t_star]],
                                                oversample=KEPT_OVERSAMPLE)[0, 0]
    return Envelope(tuple(r.output_names), tuple(r.output_units), vals["max"], vals["min"],
                    tuple(who["max"]), tuple(who["min"]), corr["max"], corr["min"])


def _history(path, index: int, names) -> tuple[np.ndarray, np.ndarray] | None:
    """Return a kept discrete time history of case ``index`` with every output, or None."""
    ts = read_timeseries(path, index)
    if ts is None or ts["kind"] != "time" or ts["outputs"] != list(names):
        return None
    return ts["x"], ts["y"]


def store_envelope(path, env: Envelope) -> None:
    """Write ``/envelope`` into a complete results file; the content checksum covers it."""
    write_envelope(path, max=env.max, min=env.min, max_case=env.max_case,
                   min_case=env.min_case, max_correlated=env.max_correlated,
                   min_correlated=env.min_correlated)
