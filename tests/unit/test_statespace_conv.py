"""The state-space batches' FFT convolution and modal outputs written where the histories lie."""

import numpy as np
import pytest
from scipy.linalg import expm

from gustloads.modal import impulse_response, modal_recursion


def _system(seed, nx=12, nu=3, ny=4, dt=0.01):
    """A stable random system's modal recursion and output matrices: (rec, C, D)."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(nx, nx)) * 0.4
    A -= np.eye(nx) * (np.max(np.linalg.eigvals(A).real) + 0.3)
    B = rng.normal(size=(nx, nu))
    C, D = rng.normal(size=(ny, nx)), rng.normal(size=(ny, nu)) * 0.1
    M = np.zeros((nx + 2 * nu, nx + 2 * nu))
    M[:nx, :nx], M[:nx, nx:nx + nu] = A * dt, B * dt
    M[nx:nx + nu, nx + nu:] = np.eye(nu)
    F = expm(M)
    rec = modal_recursion(A, F[:nx, :nx], F[:nx, nx:nx + nu] - F[:nx, nx + nu:],
                          F[:nx, nx + nu:], dt)
    assert rec is not None and not rec.blocks
    return rec, C, D


def _inputs(seed, nt, nu, nb, first=False):
    rng = np.random.default_rng(seed)
    U = np.zeros((nt, nu, nb))
    U[5:nt - 3] = rng.normal(size=(nt - 8, nu, nb))
    if first:
        U[0] = rng.normal(size=(nu, nb))
    return U


@pytest.mark.parametrize("first", [False, True])
@pytest.mark.parametrize("room", [0, 3000])
def test_convolution_into_a_given_buffer_is_bitwise_the_same(first, room):
    """The outputs written into ``out`` (the inverse transform itself where ``out`` covers
    its length, else copied) are a view of it and bit for bit those of a fresh array."""
    from gustloads.statespace import _convolved_outputs

    rec, C, D = _system(1)
    n_out = 400
    U = _inputs(2, 300, 3, 5, first)
    h = impulse_response(rec, C, D, n_out)
    h0 = impulse_response(rec, C, D, n_out, first_step=True) if first else None
    ref = _convolved_outputs(h, U, n_out, h0)
    buf = np.full((4, 5, n_out + room), np.nan)
    got = _convolved_outputs(h, U, n_out, h0, out=buf)
    assert np.shares_memory(got, buf) and got.shape == ref.shape
    np.testing.assert_array_equal(got, ref)
    np.testing.assert_array_equal(buf[:, :, :n_out], ref)


def test_modal_outputs_in_a_reused_buffer_over_a_longer_window():
    """As :func:`gustloads.statespace._run_batch` calls it: the first window and then a
    doubled one written into the same reused buffer (its driven samples kept from the
    first call) give bit for bit the outputs of fresh arrays, quiet blocks left out."""
    from gustloads.modal import POWER_BLOCK
    from gustloads.statespace import _modal_outputs

    rec, C, D = _system(3)
    n = 6 * POWER_BLOCK
    U = _inputs(4, 300, 3, 6)
    ref_state: dict = {}
    ref = [_modal_outputs(rec, C, D, U, m, ref_state, every_sample=False).copy()
           for m in (n, 2 * n)]
    buf = np.full(4 * 6 * 2 * n, np.nan)
    state: dict = {}
    for m, r in zip((n, 2 * n), ref):
        out = buf[:4 * 6 * m].reshape(4, 6, m)
        got = _modal_outputs(rec, C, D, U, m, state, every_sample=False, out=out)
        assert got is out
        np.testing.assert_array_equal(got, r)
    assert state["left_out"] == ref_state["left_out"]
