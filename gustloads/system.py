"""The system interface the frequency-domain solver works with.

:class:`AeroelasticSystem` is what :func:`gustloads.solver.frequency_response`,
:func:`~gustloads.solver.discrete_responses`, :func:`~gustloads.solver.continuous_responses`
and :func:`~gustloads.solver.stability` take as ``system``. Two classes implement it:
:class:`gustloads.solver.FirstOrderSystem` (the open-loop plant of seed Eq. 6, and any
descriptor system with aerodynamic feedback through the modes) and
:class:`gustloads.control.ClosedLoopSystem` (the closed loop of seed Eqs. 11-13).

Shapes: nf frequencies, n modes, nc control surfaces, ns states. Frequencies
are rad/s, q the dynamic pressure (Pa) and V the true airspeed (m/s).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:  # annotations only: the solver imports nothing from here at run time
    from gustloads.aero import InterpolatedAero
    from gustloads.model import Model
    from gustloads.solver import ReducedSystem


@runtime_checkable
class AeroelasticSystem(Protocol):
    """A first-order system s E X = A(s) X + gust forcing, evaluated batched over frequency.

    Attributes
    ----------
    ns : int
        Number of states X.
    """

    @property
    def ns(self) -> int:
        """Number of states."""
        ...

    def assemble_matrices(self, model: Model, ia: InterpolatedAero, omega: np.ndarray,
                          q: float, V: float) -> tuple[np.ndarray, np.ndarray]:
        """Return the full system per frequency.

        Parameters
        ----------
        model : Model
        ia : InterpolatedAero
            Aerodynamics interpolated at k = omega L / V (Q_hh not lazy).
        omega : ndarray, shape (nf,)
        q, V : float

        Returns
        -------
        Z : ndarray, shape (nf, ns, ns), complex
            i omega E - A(i omega).
        rhs : ndarray, shape (nf, ns), complex
            Per unit gust velocity at x0.
        """
        ...

    def reduced(self, model: Model, ia: InterpolatedAero, omega: np.ndarray, q: float,
                V: float, rhs: bool = True, det: bool = True) -> ReducedSystem | None:
        """Return the same system in the modal coordinates alone, or None where there is none.

        The solver uses it when present (exact elimination; n x n solves instead
        of ns x ns) and falls back to :meth:`assemble_matrices` where it is singular.
        ``rhs=False`` skips the gust right-hand side (stability only); ``det=False``
        skips the eliminated blocks' share of the determinant (responses only:
        ``log_det_rest`` is then None and must not be read).
        """
        ...

    def xi_delta(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Modal coordinates and surface motion from the states.

        Parameters
        ----------
        X : ndarray, shape (nf, ns)

        Returns
        -------
        xi : ndarray, shape (nf, n)
        delta, rate, acc : ndarray, shape (nf, nc)
            Deflection, s delta and s^2 delta (nc = 0 without driven surfaces).
        """
        ...
