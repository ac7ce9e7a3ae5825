"""The modal recursion against the dense first-order-hold recursion it replaces."""

import numpy as np
import pytest
from scipy.linalg import expm

from gustloads.modal import free_states, modal_recursion, simulate_modal

MODAL_TOL = 1e-9
"""Largest output difference over the output's largest |value| (issue 19: 1e-9 relative;
measured ~1e-13 for these systems: cond(V) * eps)."""


def _foh(A, B, dt):
    nx, nu = B.shape
    M = np.zeros((nx + 2 * nu, nx + 2 * nu))
    M[:nx, :nx] = A * dt
    M[:nx, nx:nx + nu] = B * dt
    M[nx:nx + nu, nx + nu:] = np.eye(nu)
    F = expm(M)
    return F[:nx, :nx], F[:nx, nx:nx + nu] - F[:nx, nx + nu:], F[:nx, nx + nu:]


def _dense(Phi, G0, G1, C, D, U, x0):
    nt = U.shape[0]
    X = np.empty((nt,) + x0.shape)
    X[0] = x0
    for k in range(nt - 1):
        X[k + 1] = Phi @ X[k] + G0 @ U[k] + G1 @ U[k + 1]
    return X, np.einsum("yx,txb->tyb", C, X) + np.einsum("yu,tub->tyb", D, U)


def _free_flying(rng, n_el=5, nu=2, ny=4):
    """Damped elastic modes and lags, a heave/pitch-like pair fed by them, and a rigid mode
    with no force on it but the input's (the defective pair: x' = v, v' = b u)."""
    nr = 2 * n_el + 2
    A_rr = rng.normal(size=(nr, nr)) * 0.3
    A_rr -= np.eye(nr) * (np.max(np.real(np.linalg.eigvals(A_rr))) + 0.5)  # stable
    nx = nr + 3
    A = np.zeros((nx, nx))
    A[:nr, :nr] = A_rr
    A[nr, :nr] = rng.normal(size=nr)  # a displacement integrating the rest (free)
    A[nr + 1, nr + 2] = 1.0  # x' = v: the Jordan pair at 0
    B = rng.normal(size=(nx, nu))
    B[nr + 1] = 0.0  # the displacement of the pair is driven through its rate only
    C = rng.normal(size=(ny, nx))
    D = rng.normal(size=(ny, nu)) * 0.1
    return A, B, C, D


def test_free_states_find_the_integrator_chain():
    A, *_ = _free_flying(np.random.default_rng(1))
    nr = A.shape[0] - 3
    np.testing.assert_array_equal(free_states(A), [nr, nr + 1, nr + 2])


@pytest.mark.parametrize("keep", [False, True])
def test_modal_recursion_is_the_dense_one(keep):
    rng = np.random.default_rng(2)
    A, B, C, D = _free_flying(rng)
    dt = 0.01
    Phi, G0, G1 = _foh(A, B, dt)
    rec = modal_recursion(A, Phi, G0, G1, dt)
    assert rec is not None and rec.free.size == 3
    # the Jordan pair's step is exact: [[1, dt], [0, 1]]
    np.testing.assert_allclose(rec.Phi_ff[1:, 1:], [[1.0, dt], [0.0, 1.0]], rtol=0, atol=1e-15)
    nt, nb = 2500, 3
    t = np.arange(nt) * dt
    U = np.stack([np.sin(np.outer(t, [1.0 + b, 2.0]) + b) for b in range(nb)], axis=2)
    x0 = rng.normal(size=(A.shape[0], nb))
    Xd, Yd = _dense(Phi, G0, G1, C, D, U, x0)
    X, Y, x_last = simulate_modal(rec, C, D, U, x_init=x0, keep_states=keep)
    scale = np.abs(Yd).max(axis=(0, 2))
    assert (np.abs(Y - Yd).max(axis=(0, 2)) / scale).max() < MODAL_TOL
    np.testing.assert_allclose(x_last, Xd[-1], rtol=0, atol=MODAL_TOL * np.abs(Xd).max())
    if keep:
        assert np.abs(X - Xd).max() < MODAL_TOL * np.abs(Xd).max()
    else:
        assert X is None


def test_modal_recursion_continues_from_a_state():
    rng = np.random.default_rng(3)
    A, B, C, D = _free_flying(rng)
    dt = 0.02
    rec = modal_recursion(A, *_foh(A, B, dt), dt)
    U = rng.normal(size=(801, B.shape[1], 2))
    _, Y, _ = simulate_modal(rec, C, D, U)
    _, Ya, xa = simulate_modal(rec, C, D, U[:401])
    _, Yb, _ = simulate_modal(rec, C, D, U[400:], x_init=xa)
    scale = np.abs(Y).max()
    np.testing.assert_allclose(np.concatenate([Ya, Yb[1:]]), Y, rtol=0, atol=MODAL_TOL * scale)


def test_chunked_scan_is_the_single_scan(monkeypatch):
    import gustloads.modal as modal

    rng = np.random.default_rng(4)
    A, B, C, D = _free_flying(rng)
    dt = 0.01
    rec = modal_recursion(A, *_foh(A, B, dt), dt)
    U = rng.normal(size=(3001, B.shape[1], 2))
    _, Y, _ = simulate_modal(rec, C, D, U)
    monkeypatch.setattr(modal, "CHUNK_ELEMENTS", 64)  # chunks of 16 steps
    _, Yc, _ = simulate_modal(rec, C, D, U)
    np.testing.assert_allclose(Yc, Y, rtol=0, atol=MODAL_TOL * np.abs(Y).max())


def test_nearly_defective_system_is_left_to_the_dense_recursion():
    A = np.array([[-1.0, 1.0], [0.0, -1.0 - 1e-12]])
    B = np.ones((2, 1))
    assert modal_recursion(A, *_foh(A, B, 0.1), 0.1) is None
