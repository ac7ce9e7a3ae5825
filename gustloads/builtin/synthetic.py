"""Synthetic models of any size, for benchmarks and scaling studies.

The aerodynamics are smooth, conjugate-symmetric rational functions of k
(so interpolation behaves as with real AIC tables), the structure is
modal (M = I, K = diag(w^2), B = diag(2 zeta w)) and the gust enters
through boxes spread along the x axis. Every draw uses a seeded
``numpy.random.default_rng``.
"""

from __future__ import annotations

import numpy as np

from gustloads.model import AeroSet, Controls, Model, Outputs, Structure

PRESET_LOADS_KERNEL = dict(n_modes=25, n_boxes=1056, n_k=8, n_outputs=10, n_mach=1)
PRESET_DC3 = dict(n_modes=25, n_boxes=1056, n_k=32, n_outputs=10, n_mach=1, n_rigid=5)
"""Loads Kernel's DC3 size (issue 19): 25 modes of which 5 rigid (free flying), 1056 boxes, 32 k."""
"""The size of DLR Loads Kernel's reference case: 25 modes, 1056 boxes, 8 reduced frequencies."""


def synthetic_model(n_modes: int = 25, n_boxes: int = 1056, n_k: int = 8, n_outputs: int = 10,
                    n_mach: int = 1, n_controls: int = 1, k_max: float = 2.0,
                    seed: int = 0, n_rigid: int | None = None) -> Model:
    """Build a synthetic aeroelastic model.

    Parameters
    ----------
    n_modes, n_boxes, n_k, n_outputs, n_mach, n_controls : int
        Sizes: modes n, gust boxes nj, tabulated reduced frequencies, outputs ny,
        aero sets (Mach 0.1, 0.2, ...), control surfaces nc.
    k_max : float
        Largest tabulated reduced frequency (L = 1 m).
    seed : int
    n_rigid : int, optional
        Free-flying variant: this many rigid-body modes (zero frequency) with no
        static aerodynamic force on their displacements and aerodynamic damping on
        their rates (positive definite), as a free aircraft's heave-like modes, so
        the model is stable with rigid-body roots at 0; structural damping 5 %
        (2 % otherwise). Default: two zero-frequency
        modes with random aerodynamics (the historical model).

    Returns
    -------
    Model
    """
    rng = np.random.default_rng(seed)
    n, nj, ny, nc = n_modes, n_boxes, n_outputs, n_controls
    nr = 2 if n_rigid is None else int(n_rigid)
    f = np.concatenate([np.zeros(nr), np.geomspace(1.5, 40.0, max(n - nr, 0))])[:n]
    w = 2 * np.pi * f
    zeta = 0.02 if n_rigid is None else 0.05  # the free-flying variant: with aero damping
    st = Structure(np.eye(n), np.diag(2 * zeta * w), np.diag(w**2))
    k = np.concatenate([[0.0], np.geomspace(0.02, k_max, n_k - 1)])
    p = 1j * k[:, None, None]
    x_j = np.sort(rng.uniform(0.0, 20.0, nj))
    sets = []
    for im in range(n_mach):
        scale = 1.0 / np.sqrt(1 - (0.1 * (im + 1)) ** 2)
        A0 = rng.standard_normal((n, n)) * 0.05 * scale
        A1 = rng.standard_normal((n, n)) * 0.05 * scale
        if n_rigid is not None:  # free rigid modes: no force on their displacements
            A0[:, :nr] = 0.0
            R = rng.standard_normal((nr, nr)) * 0.05
            A1[:nr, :nr] = R @ R.T + 0.5 * np.eye(nr)  # aerodynamic damping of the rates
            A1[:nr, nr:] *= 0.1
            A1[nr:, :nr] *= 0.1
        Q_hh = A0 + A1 * p / (1 + 0.5 * p)
        base = rng.standard_normal((n, nj)) * (0.05 / np.sqrt(nj))
        Q_hj = base[None] / (1 + 0.3 * p)
        Q_hc = (rng.standard_normal((n, nc)) * 0.05)[None] / (1 + 0.2 * p)
        Q_yh = (rng.standard_normal((ny, n)) * 0.05)[None] * (1 + 0.1 * p)
        if n_rigid is not None:  # loads do not see the free displacements, only their rates
            Q_yh[:, :, :nr] = (rng.standard_normal((ny, nr)) * 0.05)[None] * (0.1 * p)
        Q_yj = (rng.standard_normal((ny, nj)) * (0.05 / np.sqrt(nj)))[None] / (1 + 0.3 * p)
        sets.append(AeroSet(label=f"M{0.1 * (im + 1):.2f}", mach=0.1 * (im + 1), k=k,
                            Q_hh=Q_hh, Q_hj=Q_hj, x_j=x_j, n_z=np.ones(nj), Q_hc=Q_hc,
                            Q_yh=Q_yh, Q_yj=Q_yj))
    outs = Outputs(names=tuple(f"y{i}" for i in range(ny)), units=("N",) * ny,
                   D0=np.zeros((ny, n)), D1=np.zeros((ny, n)),
                   D2=rng.standard_normal((ny, n)) * 0.1)
    controls = Controls(names=tuple(f"c{i}" for i in range(nc)),
                        M_hc=rng.standard_normal((n, nc)) * 1e-3) if nc else None
    return Model(name=f"synthetic-{n}x{nj}", reference_length=1.0, structure=st,
                 aero=tuple(sets), outputs=outs, controls=controls, gust_reference_x=0.0)
