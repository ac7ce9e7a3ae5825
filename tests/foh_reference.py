"""The first-order-hold discretisation from scipy's matrix exponential, the tests' reference
for gustloads' own (importable: tests/ is on sys.path through tests/conftest.py)."""

import numpy as np
from scipy.linalg import expm


def foh(A, B, dt):
    """Return Phi, G0, G1 of x+ = Phi x + G0 u_k + G1 u_k+1 (first-order hold, step dt).

    A (nx, nx), B (nx, nu): one exponential of the augmented (nx + 2 nu) square matrix.
    """
    nx, nu = B.shape
    M = np.zeros((nx + 2 * nu, nx + 2 * nu))
    M[:nx, :nx] = A * dt
    M[:nx, nx:nx + nu] = B * dt
    M[nx:nx + nu, nx + nu:] = np.eye(nu)
    F = expm(M)
    return F[:nx, :nx], F[:nx, nx:nx + nu] - F[:nx, nx + nu:], F[:nx, nx + nu:]
