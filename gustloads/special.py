"""Special functions the run needs, in numpy alone.

Importing any scipy submodule costs about a third of a second (scipy's array-API layer
copies numpy's namespace and so imports numpy.f2py, numpy.testing and numpy.ma); the
frequency-domain run of an open-loop deck needs only the integer-order Bessel functions
here, so it does without.
"""

from __future__ import annotations

import numpy as np

MILLER_MARGIN = 30
"""Orders above max(count, x) at which the backward recurrence starts (plus sqrt(40 max)):
the start's error is damped by more than 1e-16 by the time it reaches the orders returned."""
_RESCALE = 1e250
"""The recurrence's values are divided by this when they exceed it (no overflow)."""
SMALL_X = 1e-8
"""Below this x, J_m(x) = (x/2)^m / m! to within x^2/4 relative (first term of the series)."""


def bessel_j(count: int, x: float) -> np.ndarray:
    """Bessel functions of the first kind J_0(x) ... J_{count-1}(x), real x >= 0.

    Miller's backward recurrence J_{m-1} = (2m/x) J_m - J_{m+1} from far above the
    largest order asked for, normalised by J_0 + 2 sum_k J_2k = 1. The recurrence
    is stable downwards, so every order comes with a small *relative* error, also
    where J_m(x) is tiny (m well above x): what a truncation rule on the tail of
    a series of J_m needs.

    Parameters
    ----------
    count : int
        Number of orders (>= 1).
    x : float
        Argument, >= 0.

    Returns
    -------
    ndarray, shape (count,)
    """
    count = int(count)
    x = float(x)
    if count < 1:
        return np.zeros(0)
    if not x >= 0:
        raise ValueError(f"bessel_j: x must be >= 0 and finite, got {x!r}")
    m = np.arange(count)
    if x == 0:
        return (m == 0).astype(float)
    if x < SMALL_X:  # (x/2)^m / m! by logs (no overflow of m!)
        return np.exp(m * np.log(x / 2) - np.cumsum(np.log(np.maximum(m, 1))))
    top = max(count, int(x))
    start = top + MILLER_MARGIN + int(np.sqrt(40 * top))
    start += start % 2  # even: the normalisation sum ends on an even order
    vals = np.zeros(start + 2)
    vals[start] = 1e-300
    for k in range(start, 0, -1):
        vals[k - 1] = (2 * k / x) * vals[k] - vals[k + 1]
        if abs(vals[k - 1]) > _RESCALE:
            vals[k - 1:] /= _RESCALE
    norm = vals[0] + 2 * vals[2:start + 1:2].sum()
    return vals[:count] / norm
