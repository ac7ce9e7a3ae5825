"""The modal recursion against the dense first-order-hold recursion it replaces."""

import numpy as np
import pytest
from foh_reference import foh as _foh
from scipy.linalg import expm

from gustloads.modal import free_states, modal_recursion, simulate_modal

MODAL_TOL = 1e-9
"""Largest output difference over the output's largest |value| (issue 19: 1e-9 relative;
measured ~1e-13 for these systems: cond(V) * eps)."""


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


PHI_ROUNDING = 1e-10
"""Relative perturbation of Phi standing for a matrix exponential's rounding (the GTA's, some
1e-12, made larger so that exp(lambda dt) would miss the dense recursion by far more than
MODAL_TOL over the steps below)."""


def test_modal_recursion_takes_the_powers_of_the_given_phi():
    """The modal data diagonalise Phi itself, not A (exp(lambda dt)): with a Phi off expm(A dt)
    by PHI_ROUNDING (its block-triangular zeros kept), the modal recursion still follows the
    dense recursion with that Phi over 20,000 steps, where exp(lambda dt) would drift from
    it by about steps x PHI_ROUNDING."""
    rng = np.random.default_rng(7)
    A, B, C, D = _free_flying(rng)
    dt = 0.002
    Phi, G0, G1 = _foh(A, B, dt)
    E = rng.normal(size=Phi.shape) * PHI_ROUNDING * np.abs(Phi).max()
    E[Phi == 0] = 0.0  # (the structure: Phi_rf = 0, the free chain)
    Phi = Phi + E
    rec = modal_recursion(A, Phi, G0, G1, dt)
    assert rec is not None
    nt, nb = 20000, 2
    t = np.arange(nt) * dt
    U = np.zeros((nt, B.shape[1], nb))
    U[:500] = np.stack([np.sin(np.outer(t[:500], [3.0, 5.0]) + b) for b in range(nb)], axis=2)
    x0 = np.zeros((A.shape[0], nb))
    _, Yd = _dense(Phi, G0, G1, C, D, U, x0)
    _, Y, _ = simulate_modal(rec, C, D, U)
    scale = np.abs(Yd).max(axis=(0, 2))
    assert (np.abs(Y - Yd).max(axis=(0, 2)) / scale).max() < MODAL_TOL
    rest = rec.rest
    lam = np.linalg.eigvals(A[np.ix_(rest, rest)])
    # the drift this guards against: exp(lambda dt) is not Phi's spectrum at this level
    off = np.min(np.abs(np.exp(lam * dt)[:, None] - rec.phi[None, :]), axis=0)
    assert np.max(off) > 10 * np.finfo(float).eps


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


def test_nearly_defective_system_is_one_block_or_left_to_the_dense_recursion(monkeypatch):
    """Its eigenvectors are refused; the block-diagonal form keeps the pair as one 2x2
    block (its outputs the dense recursion's), and with no block form allowed (a largest
    block of 1) the system is left to the dense recursion."""
    import gustloads.modal as modal
    from gustloads.statespace import _modal_outputs

    A = np.array([[-1.0, 1.0], [0.0, -1.0 - 1e-12]])
    B = np.ones((2, 1))
    Phi, G0, G1 = _foh(A, B, 0.1)
    rec = modal_recursion(A, Phi, G0, G1, 0.1)
    assert rec.phi.size == 0 and rec.blocks == ((0, 2),)
    C, D = np.array([[1.0, 0.0], [0.3, -2.0]]), np.zeros((2, 1))
    U = np.zeros((40, 1, 1))
    U[1:30, 0, 0] = np.sin(np.linspace(0, np.pi, 29))
    _, Yd = _dense(Phi, G0, G1, C, D, np.concatenate([U, np.zeros((160, 1, 1))]),
                   np.zeros((2, 1)))
    Ym = _modal_outputs(rec, C, D, U, 200, {})
    np.testing.assert_allclose(Ym, Yd.transpose(1, 2, 0), rtol=0,
                               atol=MODAL_TOL * np.abs(Yd).max())
    monkeypatch.setattr(modal, "MAX_BLOCK", 1)
    assert modal_recursion(A, Phi, G0, G1, 0.1) is None


def _decaying_system(rng, n_el=6, nu=2, ny=5):
    """Damped modes (a few lightly damped) and lags, no free states: every output decays."""
    A_rr = rng.normal(size=(2 * n_el, 2 * n_el)) * 0.3
    A_rr -= np.eye(2 * n_el) * (np.max(np.real(np.linalg.eigvals(A_rr))) + 0.05)
    B = rng.normal(size=(2 * n_el, nu))
    C = rng.normal(size=(ny, 2 * n_el))
    C[-1] = 0.0  # an output the inputs never reach
    return A_rr, B, C, rng.normal(size=(ny, nu)) * 0.1


@pytest.mark.parametrize("system", ["free-flying", "decaying"])
def test_left_out_free_decay_keeps_every_extreme(system, monkeypatch):
    """A pulse, then a long free decay: the chunks left out by the bound change no checked
    output's largest or smallest sample (value and index) nor their neighbours, and the
    exact tail and the final state only by rounding; and some chunks are left out, or the
    test would prove nothing."""
    import gustloads.modal as modal

    rng = np.random.default_rng(5)
    A, B, C, D = (_free_flying if system == "free-flying" else _decaying_system)(rng)
    dt = 0.01
    rec = modal_recursion(A, *_foh(A, B, dt), dt)
    C[:2, rec.free] = 0.0  # outputs that read no integrator (the others drift)
    nt, nb = 6000, 3
    t = np.arange(nt) * dt
    U = np.zeros((nt, B.shape[1], nb))
    for b in range(nb):  # one-period sine pulses of different lengths, over by t = 3 s: every
        tau = 1.0 + b    # output swings both ways (a one-signed one could not be left out)
        on = t <= tau
        U[on, :, b] = np.sin(2 * np.pi * t[on] / tau)[:, None] * [1.0, -0.5]
    monkeypatch.setattr(modal, "CHUNK_ELEMENTS", 4096)  # many chunks
    _, Y, x_last = simulate_modal(rec, C, D, U)
    # a free-flying model's drifting outputs (reading the integrators) are not checked
    check = np.abs(C[:, rec.free]).max(axis=1, initial=0.0) == 0
    exact_from = int(0.9 * nt)
    _, Ys, xs = simulate_modal(rec, C, D, U, extremes_of=check, exact_from=exact_from)
    left_out = np.all(Ys[:, check] == 0, axis=(1, 2)) & np.any(Y[:, check] != 0, axis=(1, 2))
    assert left_out.mean() > 0.3
    Yc, Ysc = Y[:, check], Ys[:, check]
    for f in (np.argmax, np.argmin):
        np.testing.assert_array_equal(f(Ysc, axis=0), f(Yc, axis=0))
    i = np.argmax(Yc, axis=0)
    np.testing.assert_array_equal(np.take_along_axis(Ysc, i[None], 0),
                                  np.take_along_axis(Yc, i[None], 0))
    # the neighbours of every extreme (the peak parabola's samples) are the full recursion's
    for f in (np.argmax, np.argmin):
        for off in (-1, 1):
            j = np.clip(f(Yc, axis=0) + off, 0, nt - 1)
            np.testing.assert_array_equal(np.take_along_axis(Ysc, j[None], 0),
                                          np.take_along_axis(Yc, j[None], 0))
    # the free states step through the left-out chunks by their own (smaller) product:
    # the same to rounding
    np.testing.assert_allclose(Ys[exact_from:], Y[exact_from:], rtol=0,
                               atol=MODAL_TOL * np.abs(Y).max())
    np.testing.assert_allclose(xs, x_last, rtol=0, atol=MODAL_TOL * np.abs(x_last).max())


def _two_halves(rng):
    """Two decoupled decaying blocks (a symmetric and an antisymmetric half), the input on
    the first; output 0 reads the first half, output 1 the half the input does not reach."""
    A1, B1, *_ = _decaying_system(rng, n_el=4, nu=1, ny=2)
    A2, *_ = _decaying_system(rng, n_el=3, nu=1, ny=2)
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.zeros((n1 + n2, n1 + n2))
    A[:n1, :n1], A[n1:, n1:] = A1, A2
    B = np.zeros((n1 + n2, 1))
    B[:n1] = B1
    C = np.zeros((2, n1 + n2))
    C[0, :n1] = 1.0
    C[1, n1:] = 1.0
    return A, B, C, n1


def test_decoupled_halves_stay_exactly_apart():
    """Two decoupled blocks (a symmetric and an antisymmetric half): the outputs of the half
    the input does not reach are exactly 0, as in the dense recursion, not rounding."""
    from gustloads.modal import decoupled_blocks

    rng = np.random.default_rng(6)
    A, B, C, n1 = _two_halves(rng)
    perm = rng.permutation(A.shape[0])  # interleaved, as a model's modes may be
    A, B, C = A[np.ix_(perm, perm)], B[perm], C[:, perm]
    blocks = decoupled_blocks(A)
    assert sorted(map(tuple, blocks)) == sorted([tuple(np.sort(np.argsort(perm)[:n1])),
                                                 tuple(np.sort(np.argsort(perm)[n1:]))])
    dt = 0.01
    rec = modal_recursion(A, *_foh(A, B, dt), dt)
    U = rng.normal(size=(500, 1, 2))
    _, Y, _ = simulate_modal(rec, C, np.zeros((2, 1)), U)
    assert np.all(Y[:, 1] == 0.0) and np.any(Y[:, 0] != 0.0)


@pytest.mark.parametrize("system", ["free-flying", "decaying"])
def test_impulse_response_convolution_is_the_dense_recursion(system):
    """The state-space simulation's path: the modal impulse response (the free integrators,
    the Jordan pair at s = 0 among them, stepped exactly) convolved with the inputs by FFT,
    against the dense recursion from rest; inputs non-zero at the first step too (the G1 part
    of h_0), a pulse followed by a long decay, and outputs beyond the inputs' end."""
    from gustloads.modal import impulse_response
    from gustloads.statespace import _convolved_outputs

    rng = np.random.default_rng(7)
    A, B, C, D = (_free_flying if system == "free-flying" else _decaying_system)(rng)
    dt = 0.01
    Phi, G0, G1 = _foh(A, B, dt)
    rec = modal_recursion(A, Phi, G0, G1, dt)
    assert rec is not None
    if system == "free-flying":
        assert rec.free.size == 3 and np.any(C[:, rec.free])  # the integrators are read
    nt, nb, n_out = 900, 3, 2000
    t = np.arange(nt) * dt
    U = np.zeros((nt, B.shape[1], nb))
    U[:, :, 0] = rng.normal(size=(nt, B.shape[1]))  # non-zero from the first step
    for b in (1, 2):
        on = t <= 2.0 * b
        U[on, :, b] = np.sin(np.pi * t[on] / b)[:, None] * [1.0, -0.5]
    Ud = np.concatenate([U, np.zeros((n_out - nt,) + U.shape[1:])])
    _, Yd = _dense(Phi, G0, G1, C, D, Ud, np.zeros((A.shape[0], nb)))
    h = impulse_response(rec, C, D, n_out)
    h0 = impulse_response(rec, C, D, n_out, first_step=True)
    Y = _convolved_outputs(h, U, n_out, h0).transpose(2, 0, 1)
    scale = np.abs(Yd).max(axis=(0, 2))
    assert (np.abs(Y - Yd).max(axis=(0, 2)) / scale).max() < MODAL_TOL


def test_convolution_blocks_of_gusts_are_one_transform(monkeypatch):
    """Gusts transformed a few at a time (bounded memory) give the same outputs as all at
    once, to the transform's rounding."""
    import gustloads.statespace as statespace
    from gustloads.modal import impulse_response

    rng = np.random.default_rng(8)
    A, B, C, D = _decaying_system(rng)
    dt = 0.01
    rec = modal_recursion(A, *_foh(A, B, dt), dt)
    U = rng.normal(size=(300, B.shape[1], 5))
    h = impulse_response(rec, C, D, 700)
    U[0] = 0.0
    Y = statespace._convolved_outputs(h, U, 700)
    monkeypatch.setattr(statespace, "CONV_BLOCK_ELEMENTS", 1)  # one gust at a time
    Yb = statespace._convolved_outputs(h, U, 700)
    np.testing.assert_allclose(Yb, Y, rtol=0, atol=MODAL_TOL * np.abs(Y).max())


def test_impulse_response_keeps_decoupled_halves_exactly_apart():
    """As the recursion: the outputs of the half the input does not reach are exactly 0."""
    from gustloads.modal import impulse_response
    from gustloads.statespace import _convolved_outputs

    A, B, C, _ = _two_halves(np.random.default_rng(9))
    rng = np.random.default_rng(10)
    dt = 0.01
    rec = modal_recursion(A, *_foh(A, B, dt), dt)
    h = impulse_response(rec, C, np.zeros((2, 1)), 400)
    U = rng.normal(size=(200, 1, 2))
    U[0] = 0.0
    Y = _convolved_outputs(h, U, 400)
    assert np.all(Y[1] == 0.0) and np.any(Y[0] != 0.0)


def _continued(Phi, G0, G1, C, D, U, n_out):
    """The dense recursion from rest over U's steps, then continued from its last state
    with zero input (no drive in the step after the window): outputs (n_out, ny, nb)."""
    nt, _, nb = U.shape
    X = np.zeros((n_out, Phi.shape[0], nb))
    for k in range(n_out - 1):
        X[k + 1] = Phi @ X[k]
        if k + 1 < nt:
            X[k + 1] += G0 @ U[k] + G1 @ U[k + 1]
    Y = np.einsum("yx,txb->tyb", C, X)
    Y[:nt] += np.einsum("yu,tub->tyb", D, U)
    return Y


@pytest.mark.parametrize("system, first, to_end", [("free-flying", False, False),
                                                   ("free-flying", True, True),
                                                   ("decaying", False, False),
                                                   ("decaying", False, True)])
def test_modal_outputs_are_the_dense_recursion(system, first, to_end):
    """The state-space simulation's path: rest until the inputs start, the driven steps by
    the FFT convolution, the state they leave (powers against the inputs) and its free
    response (modes that have decayed left out) over a window longer than the inputs:
    against the dense recursion; inputs from the first step, or lasting to the window's
    end (the recursion continued with no drive), and the free integrators read."""
    from gustloads.statespace import _modal_outputs

    rng = np.random.default_rng(12)
    A, B, C, D = (_free_flying if system == "free-flying" else _decaying_system)(rng)
    if system == "decaying":
        D = D.copy()
        D[-1] = 0.0  # (C[-1] = 0: an output the inputs never reach)
    dt = 0.01
    Phi, G0, G1 = _foh(A, B, dt)
    rec = modal_recursion(A, Phi, G0, G1, dt)
    nt, nb, n_out = 700, 3, 2500
    U = np.zeros((nt, B.shape[1], nb))
    for b in range(nb):
        a, e = (0 if first else 50 + 40 * b), (nt if to_end else 300 + 100 * b)
        U[a:e, :, b] = np.sin(np.linspace(0, np.pi * (b + 1), e - a))[:, None] * [1.0, -0.5]
        if first:
            U[0, :, b] = 1.0
    Y = _modal_outputs(rec, C, D, U, n_out, {}).transpose(2, 0, 1)
    Yd = _continued(Phi, G0, G1, C, D, U, n_out)
    scale = np.maximum(np.abs(Yd).max(axis=(0, 2)), np.finfo(float).tiny)
    assert (np.abs(Y - Yd).max(axis=(0, 2)) / scale).max() < MODAL_TOL
    if system == "decaying":
        assert np.all(Y[:, -1] == 0.0)  # exactly 0, as in the recursion


def test_state_at_is_the_recursions_last_state():
    """The modal state after the inputs, from the powers of phi against them, is the
    dense recursion's last state."""
    from gustloads.modal import state_at

    rng = np.random.default_rng(13)
    A, B, C, D = _decaying_system(rng)
    dt = 0.01
    Phi, G0, G1 = _foh(A, B, dt)
    rec = modal_recursion(A, Phi, G0, G1, dt)
    U = rng.normal(size=(400, B.shape[1], 4))
    X, _ = _dense(Phi, G0, G1, C, D, U, np.zeros((A.shape[0], 4)))
    x = (rec.V * rec.weight @ state_at(rec, U)).real
    assert np.abs(x - X[-1][rec.rest]).max() < MODAL_TOL * np.abs(X[-1]).max()


def test_free_response_leaves_out_only_decayed_modes():
    """With a scale, the modes whose terms have decayed below DECAY_TOL of it are left out
    of the later steps (fewer steps for the fast modes than for the slow ones), and the
    response is the full one to that tolerance."""
    from gustloads.modal import DECAY_TOL, decay_steps, free_response

    rng = np.random.default_rng(14)
    A, B, C, D = _decaying_system(rng)
    A = A.copy()
    A[:3, :3] -= 40.0 * np.eye(3)  # three fast states: they decay within the window
    dt = 0.01
    Phi, G0, G1 = _foh(A, B, dt)
    rec = modal_recursion(A, Phi, G0, G1, dt)
    z = rec.G0 @ rng.normal(size=(B.shape[1], 3))
    xf = np.zeros((0, 3))
    n = 3000
    full = free_response(rec, C, z, xf, n)
    scale = np.abs(full).max(axis=2)
    left = free_response(rec, C, z, xf, n, scale)
    Vw = rec.V * rec.weight
    W = (C[:, rec.rest] @ Vw)[:, None, :] * z.T[None]
    steps = decay_steps(rec.phi, W, scale, n)
    assert steps.min() < n // 10 and steps.max() == n  # something was left out
    # the terms left out, and the rounding of a sum taken in another order
    bound = rec.phi.size * DECAY_TOL * scale + 64 * np.finfo(float).eps * np.abs(W).sum(axis=2)
    assert np.all(np.abs(left - full).max(axis=2) <= bound)


def _free_decay(seed, n, dt=0.01):
    """A decaying system's modal data, every output read, and its full free response
    from 4 random modal states over n steps: (rec, C, z, xf, full)."""
    from gustloads.modal import free_response

    rng = np.random.default_rng(seed)
    A, B, C, D = _decaying_system(rng)
    C = C[:-1]  # (every output read)
    rec = modal_recursion(A, *_foh(A, B, dt), dt)
    z = rec.G0 @ rng.normal(size=(B.shape[1], 4))
    xf = np.zeros((0, 4))
    return rec, C, z, xf, free_response(rec, C, z, xf, n)


def test_free_response_leaves_out_quiet_blocks_but_no_extreme():
    """Given the extremes so far, the blocks where a column provably stays inside them are
    zeros but for their two first and two last samples; every column's largest and
    smallest samples (value and index), the samples beside them, and everything from
    exact_from on are the full response's; and some block was left out."""
    from gustloads.modal import POWER_BLOCK, free_response

    n = 8 * POWER_BLOCK
    rec, C, z, xf, full = _free_decay(15, n)
    # the extremes "so far": as if a driven part had reached beyond the decay's first values
    hi, lo = 2.0 * np.abs(full[:, :, :5]).max(axis=2), -2.0 * np.abs(full[:, :, :5]).max(axis=2)
    exact_from = 7 * POWER_BLOCK
    blocks: list = []
    part = free_response(rec, C, z, xf, n, extremes=(hi, lo), exact_from=exact_from,
                         left_out=blocks)
    left = (part == 0) & (full != 0)
    assert left.any()  # some samples were left out
    # the blocks reported left out in every column: zeros there, their ends computed,
    # and each of them before exact_from
    assert blocks
    for a, b in blocks:
        assert 2 <= a < b <= exact_from - 2
        assert not np.any(part[:, :, a:b]) and np.all(left[:, :, a:b] | (full[:, :, a:b] == 0))
        np.testing.assert_array_equal(part[:, :, [a - 2, a - 1, b, b + 1]],
                                      full[:, :, [a - 2, a - 1, b, b + 1]])
    np.testing.assert_array_equal(part[:, :, exact_from:], full[:, :, exact_from:])
    np.testing.assert_array_equal(part[~left], full[~left])
    for f in (np.argmax, np.argmin):
        i = f(full, axis=2)
        np.testing.assert_array_equal(f(part, axis=2), i)
        for d in (-1, 1):
            j = np.clip(i + d, 0, n - 1)[:, :, None]
            np.testing.assert_array_equal(np.take_along_axis(part, j, 2),
                                          np.take_along_axis(full, j, 2))



@pytest.mark.parametrize("form", ["diagonal", "blocks"])
def test_free_response_run_left_out_reaches_into_the_block_of_exact_from(form):
    """A run of blocks left out in every column goes on into the block exact_from falls in:
    it ends two steps before exact_from (not at the block before), the samples from there on
    are the full response's (the cluster blocks' part too), and no extreme nor its
    neighbours is in the run."""
    from gustloads.modal import POWER_BLOCK, free_response

    n = 8 * POWER_BLOCK
    if form == "diagonal":
        rec, C, z, xf, full = _free_decay(15, n)
    else:
        rec, C, z, _ = _block_free_decay(n, rate=-2.0)
        xf = np.zeros((rec.free.size, z.shape[1]))
        full = free_response(rec, C, z, xf, n)
    hi, lo = 2.0 * np.abs(full[:, :, :5]).max(axis=2), -2.0 * np.abs(full[:, :, :5]).max(axis=2)
    exact_from = 6 * POWER_BLOCK + 300
    blocks: list = []
    out = np.full(full.shape, np.nan)
    free_response(rec, C, z, xf, n, extremes=(hi, lo), exact_from=exact_from,
                  left_out=blocks, out=out, zero_left_out=False)
    assert blocks and blocks[-1][1] == exact_from - 2
    skipped = np.zeros(n, bool)
    for a, b in blocks:
        skipped[a:b] = True
    assert np.all(np.isnan(out[:, :, skipped])) and not np.any(np.isnan(out[:, :, ~skipped]))
    np.testing.assert_array_equal(out[:, :, exact_from - 2:], full[:, :, exact_from - 2:])
    for f in (np.argmax, np.argmin):
        i = f(full, axis=2)
        for d in (-1, 0, 1):
            assert not np.any(skipped[np.clip(i + d, 0, n - 1)])


def test_free_response_can_leave_the_left_out_steps_unwritten():
    """zero_left_out=False: the steps recorded in left_out keep what ``out`` held (here NaN),
    the end samples of a block merged into a longer run too (none of them is written: a
    page per history nobody reads), every other sample is the zero_left_out=True run's, bit
    for bit, and the same steps are recorded."""
    from gustloads.modal import POWER_BLOCK, free_response

    n = 8 * POWER_BLOCK
    rec, C, z, xf, full = _free_decay(15, n)
    hi, lo = 2.0 * np.abs(full[:, :, :5]).max(axis=2), -2.0 * np.abs(full[:, :, :5]).max(axis=2)
    runs = []
    for zero in (True, False):
        blocks: list = []
        out = np.full(full.shape, np.nan)
        free_response(rec, C, z, xf, n, extremes=(hi.copy(), lo.copy()),
                      exact_from=7 * POWER_BLOCK, left_out=blocks, out=out,
                      zero_left_out=zero)
        runs.append((out, blocks))
    (zeroed, blocks), (unwritten, blocks2) = runs
    assert blocks and blocks2 == blocks
    skipped = np.zeros(n, bool)
    for a, b in blocks:
        skipped[a:b] = True
    assert np.all(np.isnan(unwritten[:, :, skipped])) and not np.any(zeroed[:, :, skipped])
    np.testing.assert_array_equal(unwritten[:, :, ~skipped], zeroed[:, :, ~skipped])
    assert not np.any(np.isnan(zeroed))

def test_free_response_with_every_mode_decayed_and_quiet_blocks():
    """Both shortcuts at once: once every mode has decayed below DECAY_TOL of the scale, a
    block's product has no mode left, and the quiet blocks' end samples must still be
    written (this raised "cannot reshape array of size 0" in the runner's hybrid method on
    a long window). The response is the full one to the decay bound; extremes unchanged."""
    from gustloads.modal import DECAY_TOL, POWER_BLOCK, decay_steps, free_response

    n = 6 * POWER_BLOCK
    rec, C, z, xf, _ = _free_decay(16, n, dt=0.5)  # every mode decays within the window
    full = free_response(rec, C, z, xf, n)
    scale = np.abs(full).max(axis=2)
    W = (C[:, rec.rest] @ (rec.V * rec.weight))[:, None, :] * z.T[None]
    assert decay_steps(rec.phi, W, scale, n).max() < n - 2 * POWER_BLOCK  # none left at the end
    hi, lo = full[:, :, :5].max(axis=2), full[:, :, :5].min(axis=2)
    part = free_response(rec, C, z, xf, n, scale, extremes=(hi, lo), exact_from=n)
    bound = rec.phi.size * DECAY_TOL * scale + 64 * np.finfo(float).eps * np.abs(W).sum(axis=2)
    # where a column is computed its samples are the full ones to the bound; where left
    # out they are zeros, and the extremes (index) are unchanged
    kept = part != 0
    assert np.all(np.where(kept, np.abs(part - full), 0.0).max(axis=2) <= bound)
    for f in (np.argmax, np.argmin):
        np.testing.assert_array_equal(f(part, axis=2), f(full, axis=2))
    assert not kept[:, :, -POWER_BLOCK:].any()  # the last block: no mode left


def test_peak_search_over_the_left_out_steps_is_the_full_ones():
    """The state-space peak search and tail ratio read the histories with the steps the
    modal evaluation left out in every gust (zeros, provably no extreme): the peaks
    (values and times, found in place without negating the histories) and tail ratios are
    bit for bit stats.peaks' and _tails' of the full histories."""
    from gustloads.modal import POWER_BLOCK, free_response
    from gustloads.statespace import _extremes, _refined, _search, _tails
    from gustloads.stats import peaks

    dt = 0.01
    n = 10 * POWER_BLOCK
    rec, C, z, xf, full = _free_decay(16, n, dt)
    # the extremes so far: samples of the history itself (its first, always computed)
    hi, lo = full[:, :, :5].max(axis=2), full[:, :, :5].min(axis=2)
    exact_from = int(0.9 * n)
    blocks: list = []
    part = free_response(rec, C, z, xf, n, extremes=(hi, lo), exact_from=exact_from,
                         left_out=blocks)
    assert sum(b - a for a, b in blocks) > 0.5 * n  # most steps left out
    t = 0.25 + dt * np.arange(n)
    rows, nb = part.shape[:2]
    a = peaks(t, full.reshape(rows * nb, n).T)
    ext = _extremes(part)
    (vmax, tmax), (vmin, tmin) = _refined(part, ext[0], t, 1.0), _refined(part, ext[1], t, -1.0)
    for f, got in (("peak_max", vmax), ("peak_min", vmin), ("t_peak_max", tmax),
                   ("t_peak_min", tmin)):
        np.testing.assert_array_equal(getattr(a, f), got.ravel())
    valid = np.ones(rows, bool)
    top = np.maximum(full.max(axis=2), -full.min(axis=2))
    end = full[:, :, int(0.9 * n):]
    ref = np.max(np.maximum(end.max(axis=2), -end.min(axis=2)) / top, axis=0)
    # (the extremes and the tail's samples from one reading, as _run_batch has them)
    np.testing.assert_array_equal(_tails(part, valid, *_search(part, 0, (), int(0.9 * n))), ref)
    np.testing.assert_array_equal(_tails(full, valid, *_search(full, 0, (), int(0.9 * n))), ref)


FOLD_ROUNDING = 1e-13
"""Largest difference, relative to the largest |value|, between the cluster blocks' part of a
free response through their own powers (folded into the modes' product:
``_BlockOutputs.folded``) and through the output table the bounds read (``values``): two
sums of the same terms in other orders and products, a few 1e-16 each, over some 10^3 steps
of powers made by doubling (measured: 4.8e-16 folded against the table, 2.2e-16 over the
bound)."""
EXPM_TOL = 1e-13
"""|expm - scipy.linalg.expm| over max |scipy's|, both scaling and squaring with Pade 13
(measured <= 5e-15 for norms up to 30, 3e-13 at 800 where the squarings amplify rounding)."""


@pytest.mark.parametrize("n, scale", [(4, 1e-3), (20, 1.0), (110, 3.0), (12, 10.0)])
def test_numpy_expm_is_scipys(n, scale):
    """The state-space discretisation's matrix exponential (numpy, so that a discrete run
    imports no scipy) against scipy's."""
    from gustloads.statespace import expm as expm_numpy

    A = np.random.default_rng(n).normal(size=(n, n)) * scale
    ref = expm(A)
    assert np.abs(expm_numpy(A) - ref).max() <= EXPM_TOL * np.abs(ref).max()


def test_foh_discretisation_is_scipys_with_the_exact_jordan_step():
    """discretize_foh's Phi, G0, G1 (numpy expm) against the same block exponential by
    scipy, and its free integrators' block exactly the Jordan step (a unit diagonal: the
    modal forms then step the chain by cumulative sums)."""
    from gustloads.statespace import discretize_foh

    rng = np.random.default_rng(12)
    A, B, *_ = _free_flying(rng)
    dt = 0.01
    got = discretize_foh(A, B, dt)
    for g, ref in zip(got, _foh(A, B, dt)):
        assert np.abs(g - ref).max() <= EXPM_TOL * np.abs(ref).max()
    f = free_states(A)
    np.testing.assert_array_equal(got[0][np.ix_(f, f)][1:, 1:], [[1.0, dt], [0.0, 1.0]])
    np.testing.assert_array_equal(np.diag(got[0][np.ix_(f, f)]), 1.0)


def _clustered(rng, nu=2, ny=4, rate=-2.0):
    """A free-flying system whose rest has a near-defective cluster (a Jordan-like chain of
    three eigenvalues 1e-6 1/s apart at ``rate`` 1/s, as a closed loop's lag states), a pair,
    real modes, a random similarity (cond ~ 1e2) and the defective rigid pair at 0 (x' = v,
    v' = b u)."""
    J = np.array([[rate, 1.0, 0.0], [0.0, rate + 1e-6, 1.0], [0.0, 0.0, rate + 2e-6]])
    Ar = np.zeros((9, 9))
    Ar[:3, :3] = J
    Ar[3:5, 3:5] = [[-0.3, 6.0], [-6.0, -0.3]]
    Ar[5:, 5:] = np.diag([-0.5, -1.0, -5.0, -8.0])
    Ar[:5, 5:] = rng.normal(size=(5, 4))  # coupled, still block triangular: same spectrum
    S = np.eye(9) + 0.3 * rng.normal(size=(9, 9))
    Ar = S @ Ar @ np.linalg.inv(S)
    nx = 11
    A = np.zeros((nx, nx))
    A[:9, :9] = Ar
    A[9, 10] = 1.0
    B = rng.normal(size=(nx, nu))
    B[9] = 0.0
    C = rng.normal(size=(ny, nx))
    D = rng.normal(size=(ny, nu)) * 0.1
    return A, B, C, D


def _clustered_form():
    """:func:`_clustered`'s rest stepped at 0.01 s, P; its block_diagonal(P); the blocks' mask."""
    from gustloads.modal import block_diagonal

    A, *_ = _clustered(np.random.default_rng(3))
    P = expm(A[:9, :9] * 0.01)
    got = block_diagonal(P)
    mask = np.zeros(P.shape, bool)
    for a, b in got[3]:
        mask[a:b, a:b] = True
    return P, got, mask

def test_block_diagonal_splits_the_clusters_apart():
    """P = T S T^-1 with S block diagonal; the near-defective cluster is one block (its
    eigenvectors would be too ill-conditioned), the others are 1x1 or a pair's 2x2."""
    from gustloads.modal import MAX_BLOCK

    P, (S, T, Ti, blocks, cond), mask = _clustered_form()
    assert not np.any(S[~mask])
    np.testing.assert_allclose(T @ S @ Ti, P, atol=1e-12)
    np.testing.assert_allclose(Ti @ T, np.eye(9), atol=1e-11)
    assert sorted(b - a for a, b in blocks) == [1, 1, 1, 1, 2, 3]
    assert 1 <= cond < 1e7 and MAX_BLOCK >= 3
    # its eigenvectors: the diagonal form refuses them
    v = np.linalg.eig(P)[1]
    assert np.linalg.cond(v, 1) > 1e7


def test_block_diagonal_merges_clusters_too_close_to_split(monkeypatch):
    """Bavely-Stewart: with a Sylvester limit below what the split needs, the clusters are
    merged (here all of them: one block, refused past MAX_BLOCK)."""
    import gustloads.modal as modal

    A, *_ = _clustered(np.random.default_rng(3))
    P = expm(A[:9, :9] * 0.01)
    monkeypatch.setattr(modal, "SPLIT_NORM_LIMIT", 0.0)
    S, T, Ti, blocks, _ = modal.block_diagonal(P)
    assert blocks == [(0, 9)]
    np.testing.assert_allclose(T @ S @ Ti, P, atol=1e-12)
    monkeypatch.setattr(modal, "MAX_BLOCK", 8)
    assert modal.block_diagonal(P) is None



def test_refined_similarity_removes_a_coupling_between_the_blocks():
    """A block-diagonal form whose transformation carries a coupling of 1e-8 between the
    blocks (T (I + F), F off the blocks; its inverse exact): one Newton step removes it to
    second order. Residuals in extended precision (the double ones are rounding-bound)."""
    from gustloads.modal import refined_similarity

    P, (S, T, Ti, blocks, _), inside = _clustered_form()
    F = np.where(inside, 0.0, 1e-8 * np.random.default_rng(5).normal(size=S.shape))
    Tp, Tip = T @ (np.eye(9) + F), np.linalg.solve(np.eye(9) + F, Ti)
    L = np.longdouble

    def coupling(S, T, Ti):
        M = Ti.astype(L) @ P.astype(L) @ T.astype(L)
        return float(np.max(np.abs(M[~inside]))), float(np.max(np.abs((M - S)[inside])))

    assert coupling(S, Tp, Tip)[0] > 1e-9
    given = [x.copy() for x in (P, S, Tp, Tip)]
    S2, T2, Ti2 = refined_similarity(P, S, Tp, Tip, blocks)
    assert all(np.array_equal(x, y) for x, y in zip(given, (P, S, Tp, Tip)))
    assert not np.any(S2[~inside])
    off, diag = coupling(S2, T2, Ti2)
    assert off < 1e-13 and diag < 1e-13
    np.testing.assert_allclose(T2 @ S2 @ Ti2, P, atol=1e-12)
    np.testing.assert_allclose(Ti2 @ T2, np.eye(9), atol=1e-11)
    # a form with no coupling but the rounding's stays one
    S3, T3, Ti3 = refined_similarity(P, S, T, Ti, blocks)
    assert coupling(S3, T3, Ti3)[0] < 1e-13


def test_similarity_residual_is_exact_to_its_own_rounding():
    """modal._residual: P T - T S of a block form whose T is badly scaled (rows 1e-3 to 1e3,
    as the balancing leaves it) and whose residual is 1e-12 of the products, against
    exact rational arithmetic: to 1e-6 of its largest entry (the products' rounding
    2^-75 and less), the plain double residual 1e4 times further off."""
    from fractions import Fraction

    from gustloads.modal import _residual

    P, (S, T, _, _, _), _ = _clustered_form()
    rng = np.random.default_rng(7)
    d = 10.0 ** rng.uniform(-3, 3, size=9)
    Pd, Td = P * d[:, None] / d[None, :], T * d[:, None]  # (D P D^-1, D T: the same form)
    Td = Td * (1 + 1e-12 * rng.normal(size=Td.shape))  # (a residual of 1e-12 of the form)
    exact = np.array([[float(sum(Fraction(Pd[i, k]) * Fraction(Td[k, j])
                                 - Fraction(Td[i, k]) * Fraction(S[k, j]) for k in range(9)))
                       for j in range(9)] for i in range(9)])
    scale = np.abs(Pd) @ np.abs(Td) + np.abs(Td) @ np.abs(S)  # (the products' size)
    assert np.max(np.abs(exact) / scale) < 1e-10  # (a residual far below the products)
    top = np.max(np.abs(exact))
    err = np.max(np.abs(_residual(Pd, Td, S) - exact))
    plain = np.max(np.abs(Pd @ Td - Td @ S - exact))
    assert err < 1e-6 * top and plain > 1e4 * err

@pytest.mark.parametrize("first", [False, True])
def test_block_recursion_is_the_dense_one(first):
    """The cluster block, the pair and the real modes, and the Jordan pair at 0: the modal
    evaluation (impulse response's convolution, the state at the inputs' end, the free
    response) against the dense recursion, 1e-9 relative, a first input or none."""
    from gustloads.statespace import _modal_outputs

    rng = np.random.default_rng(4)
    A, B, C, D = _clustered(rng)
    dt = 0.01
    Phi, G0, G1 = _foh(A, B, dt)
    rec = modal_recursion(A, Phi, G0, G1, dt)
    assert rec is not None and [b - a for a, b in rec.blocks] == [3]
    nt, n = 300, 1500
    U = np.zeros((nt, 2, 3))
    t = np.arange(nt) * dt
    for b, L in enumerate((0.3, 1.0, 2.9)):
        U[:, :, b] = (np.where(t < L, 1 - np.cos(2 * np.pi * t / L), 0.0)[:, None]
                      * rng.normal(size=2))
    if first:
        U[0] = rng.normal(size=(2, 3))
    Uf = np.zeros((n, 2, 3))
    Uf[:nt] = U
    _, Yd = _dense(Phi, G0, G1, C, D, Uf, np.zeros((A.shape[0], 3)))
    Yd = Yd.transpose(1, 2, 0)
    Ym = _modal_outputs(rec, C, D, U, n, {})
    scale = np.max(np.abs(Yd), axis=2, keepdims=True)
    assert np.max(np.abs(Ym - Yd) / scale) < MODAL_TOL
    with pytest.raises(ValueError, match="block-diagonal"):
        simulate_modal(rec, C, D, U)


def test_a_real_negative_eigenvalue_of_phi_is_not_dropped():
    # a pair of A at the step's Nyquist (Im(lambda) dt = pi) gives Phi = -exp(Re lambda dt) I:
    # two real negative eigenvalues of Phi that are no rounded-away decay; the modal form
    # must step them (or leave the batch to the dense recursion), never zero them
    dt, sigma = 0.01, -5.0
    A = np.array([[sigma, np.pi / dt], [-np.pi / dt, sigma]])
    Phi = -np.exp(sigma * dt) * np.eye(2)
    rng = np.random.default_rng(12)
    G0, G1 = rng.normal(size=(2, 1)), rng.normal(size=(2, 1))
    rec = modal_recursion(A, Phi, G0, G1, dt)
    if rec is None:  # the runner steps the dense recursion: exact
        return
    C, D = rng.normal(size=(1, 2)), np.zeros((1, 1))
    U = rng.normal(size=(200, 1, 1))
    _, Y, _ = simulate_modal(rec, C, D, U)
    _, ref = _dense(Phi, G0, G1, C, D, U, np.zeros((2, 1)))
    np.testing.assert_allclose(Y, ref, rtol=0, atol=MODAL_TOL * np.abs(ref).max())


def _block_free_decay(n, dt=0.01, seed=22, rate=-0.2):
    """The clustered system's block-diagonal modal data (the cluster at ``rate`` 1/s, by
    default the slowest: a cluster block, a pair, real modes; the defective pair not read),
    four states reached by random inputs, and the dense recursion's free decay from them
    over n steps: (rec, C, z, Y) with Y (ny, 4, n)."""
    from gustloads.modal import state_at

    rng = np.random.default_rng(seed)
    A, B, C, D = _clustered(rng, rate=rate)
    Phi, G0, G1 = _foh(A, B, dt)
    rec = modal_recursion(A, Phi, G0, G1, dt)
    assert rec is not None and rec.blocks
    C = C.copy()
    C[:, rec.free] = 0.0  # (the free states' part is the cumulative sums, tested elsewhere)
    U = np.zeros((60, B.shape[1], 4))
    U[1:-1] = rng.normal(size=(58, B.shape[1], 4))
    z = state_at(rec, U)
    X, _ = _dense(Phi, G0, G1, C, D, U, np.zeros((A.shape[0], 4)))
    Uf = np.zeros((n, B.shape[1], 4))
    _, Y = _dense(Phi, G0, G1, C, D, Uf, X[-1])
    return rec, C, z, Y.transpose(1, 2, 0)


@pytest.mark.parametrize("system", ["decaying", "clustered"])
def test_state_at_with_no_driving_input_is_at_rest(system):
    """With every input a feed-through (B = 0: the inputs reach the outputs through D
    alone) the state after the drive is zero, as the recursion's: no product over an empty
    set of inputs, whatever their samples."""
    from gustloads.modal import state_at

    rng = np.random.default_rng(31)
    A, B, _, _ = (_decaying_system(rng) if system == "decaying"
                  else _clustered(rng, rate=-0.2))
    dt = 0.01
    rec = modal_recursion(A, *_foh(A, np.zeros_like(B), dt), dt)
    assert rec is not None
    U = rng.normal(size=(300, B.shape[1], 3))
    z = state_at(rec, U)
    assert z.shape == (rec.phi.size + rec.nk, 3)
    assert not np.any(z)


@pytest.mark.parametrize("system", ["decaying", "clustered"])
def test_state_at_reads_only_the_inputs_that_drive_a_state(system):
    """A feed-through input (a column of B that is zero: it reaches the outputs through D
    alone) takes no part in the state after the drive: its samples (NaN here) do not reach
    it, and the state is the recursion's, of the diagonal and the block form alike."""
    from gustloads.modal import state_at

    rng = np.random.default_rng(31)
    A, B, C, D = (_decaying_system(rng) if system == "decaying"
                  else _clustered(rng, rate=-0.2))
    B = np.hstack([B[:, :1], np.zeros((B.shape[0], 1)), B[:, 1:]])  # input 1: feed-through
    D = np.hstack([D[:, :1], rng.normal(size=(D.shape[0], 1)), D[:, 1:]])
    dt = 0.01
    Phi, G0, G1 = _foh(A, B, dt)
    rec = modal_recursion(A, Phi, G0, G1, dt)
    assert rec is not None and bool(rec.blocks) == (system == "clustered")
    U = rng.normal(size=(300, B.shape[1], 3))
    X, _ = _dense(Phi, G0, G1, C, D, U, np.zeros((A.shape[0], 3)))
    U[:, 1] = np.nan
    z = state_at(rec, U)
    nm = rec.phi.size
    x = (rec.V * rec.weight @ z[:nm]).real + rec.T @ z[nm:].real
    assert np.all(np.isfinite(z))
    assert np.abs(x - X[-1][rec.rest]).max() < MODAL_TOL * np.abs(X[-1]).max()


@pytest.mark.parametrize("small", [3, 0])
def test_block_state_at_is_the_recursions_last_state(small, monkeypatch):
    """The block states after the inputs (each chunk of steps one product of the blocks'
    powers B^j G with the inputs, past one chunk of powers) and the modes' together are the
    dense recursion's last state, an input at the first step included; the 3 x 3 block
    applied elementwise or by matrix products (``SMALL_BLOCK``)."""
    import gustloads.modal as modal
    from gustloads.modal import POWER_BLOCK, state_at

    monkeypatch.setattr(modal, "SMALL_BLOCK", small)

    rng = np.random.default_rng(22)
    A, B, C, D = _clustered(rng, rate=-0.2)  # (the first input's term not yet decayed)
    dt = 0.01
    Phi, G0, G1 = _foh(A, B, dt)
    rec = modal_recursion(A, Phi, G0, G1, dt)
    assert rec is not None and rec.blocks
    nt = 2 * POWER_BLOCK + 300
    U = rng.normal(size=(nt, B.shape[1], 3))
    X, _ = _dense(Phi, G0, G1, C, D, U, np.zeros((A.shape[0], 3)))
    z = state_at(rec, U)
    nm = rec.phi.size
    x = (rec.V * rec.weight @ z[:nm]).real + rec.T @ z[nm:].real
    assert np.abs(x - X[-1][rec.rest]).max() < MODAL_TOL * np.abs(X[-1]).max()


@pytest.mark.parametrize("small, rate", [(3, -0.2), (0, -0.2), (3, -2.0)])
def test_block_free_response_is_the_dense_decay_and_leaves_out_no_extreme(small, rate,
                                                                          monkeypatch):
    """The cluster blocks' free response (their output rows' powers against each chunk's
    states) is the dense recursion's over several chunks; with the extremes so far the
    chunks the bound proves quiet are left out (zeros but their two first and last samples)
    and every column's extremes, their neighbours and the samples from exact_from on are
    the full response's; with a scale, the blocks and modes decayed below DECAY_TOL of it
    are left out to that bound. The block elementwise or by matrix products; a slow cluster
    (its powers grow over a chunk: each chunk bounded on its own) or a fast one (the bound
    ahead leaves out one run of chunks, the blocks' states still live)."""
    import gustloads.modal as modal
    from gustloads.modal import DECAY_TOL, POWER_BLOCK, free_response

    monkeypatch.setattr(modal, "SMALL_BLOCK", small)
    n = 8 * POWER_BLOCK
    rec, C, z, Y = _block_free_decay(n, rate=rate)
    xf = np.zeros((rec.free.size, 4))
    full = free_response(rec, C, z, xf, n)
    scale = np.abs(Y).max(axis=2)
    assert np.max(np.abs(full - Y) / scale[:, :, None]) < MODAL_TOL
    # the extremes "so far": as if a driven part had reached beyond the decay's first values
    big = np.abs(full[:, :, :5]).max(axis=2)
    exact_from = 7 * POWER_BLOCK
    blocks: list = []
    part = free_response(rec, C, z, xf, n, extremes=(2.0 * big, -2.0 * big),
                         exact_from=exact_from, left_out=blocks)
    assert blocks  # some chunk was left out in every column
    # the fast cluster: one run of several chunks
    assert (max(b - a for a, b in blocks) > POWER_BLOCK) == (rate == -2.0)
    for a, b in blocks:
        assert 2 <= a < b <= exact_from - 2 and not np.any(part[:, :, a:b])
    # (a chunk's end samples are products of another shape than the full chunk's: their
    # rounding may differ)
    rounding = 64 * np.finfo(float).eps * np.abs(full).max()
    np.testing.assert_array_equal(part[:, :, exact_from:], full[:, :, exact_from:])
    kept = part != 0
    np.testing.assert_allclose(part[kept], full[kept], rtol=0, atol=rounding)
    for f in (np.argmax, np.argmin):
        i = f(full, axis=2)
        np.testing.assert_array_equal(f(part, axis=2), i)
        for d in (-1, 0, 1):
            j = np.clip(i + d, 0, n - 1)[:, :, None]
            np.testing.assert_allclose(np.take_along_axis(part, j, 2),
                                       np.take_along_axis(full, j, 2), rtol=0, atol=rounding)
    decayed = free_response(rec, C, z, xf, n, scale=scale)
    terms = rec.phi.size + len(rec.blocks)
    bound = terms * DECAY_TOL * scale + 64 * np.finfo(float).eps * scale
    assert np.all(np.abs(decayed - full).max(axis=2) <= bound)


def test_block_form_lapack_is_scipys_without_importing_scipy_linalg():
    """block_diagonal's balancing and Schur form are scipy.linalg's matrix_balance and
    schur bit for bit, and a fresh process that builds a block form has not imported
    scipy.linalg (0.15-0.3 s of CPU); scipy.linalg imported after it shares the wrappers."""
    import subprocess
    import sys

    from scipy.linalg import matrix_balance, schur

    from gustloads.modal import _balanced_schur

    P = expm(_clustered(np.random.default_rng(3))[0][:9, :9] * 0.01)
    Pb, sc, S, Q = _balanced_schur(P)
    Pb2, (sc2, _) = matrix_balance(P, permute=False, separate=True)
    S2, Q2 = schur(Pb2, output="real")
    for a, b in ((Pb, Pb2), (sc, sc2), (S, S2), (Q, Q2)):
        np.testing.assert_array_equal(a, b)
    code = ("import sys, numpy as np\n"
            "from gustloads.modal import _lapack, block_diagonal\n"
            "rng = np.random.default_rng(1)\n"
            "assert block_diagonal(np.diag(np.linspace(0.1, 0.9, 6)) + 0.01 * rng.normal("
            "size=(6, 6))) is not None\n"
            "assert 'scipy.linalg' not in sys.modules, 'scipy.linalg imported'\n"
            "import scipy.linalg.lapack as lp\n"
            "assert lp.dtrsen is _lapack()[2]\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("rate", [-0.2, -2.0])
def test_block_bounds_hold_over_their_steps(rate):
    """The cluster blocks' bounds that let free_response leave chunks out: over each chunk,
    ``bound`` is at least every |output| of the blocks there, and ``ahead`` at least every
    |output| from the chunk on (infinite for a block whose powers grow over a chunk, the
    slow cluster's)."""
    from gustloads.modal import POWER_BLOCK, _BlockOutputs, free_response

    n = 6 * POWER_BLOCK
    rec, C, z, _ = _block_free_decay(n, rate=rate)
    nm = rec.phi.size
    zb = z.copy()
    zb[:nm] = 0.0  # the blocks' part alone
    Yb = free_response(rec, C, zb, np.zeros((rec.free.size, 4)), n)
    F = C[:, rec.rest] @ rec.T
    blocks = _BlockOutputs(rec, F, z[nm:].real, n)
    finite = False
    # (to rounding: where few blocks are live free_response computes their part through
    # the blocks' own powers, not the table the bounds read; free_response compares the
    # bounds with SKIP_MARGIN = 1e-9)
    tight = 1.0 + FOLD_ROUNDING
    for a in range(0, n, POWER_BLOCK):
        chunk = np.abs(Yb[:, :, a:a + POWER_BLOCK]).max(axis=2)
        assert np.all(blocks.bound() * tight >= chunk)
        ahead = blocks.ahead()
        assert np.all(ahead * tight >= np.abs(Yb[:, :, a:]).max(axis=2))
        finite |= bool(np.all(np.isfinite(ahead)) and a > 0 and np.abs(Yb[:, :, a:]).max() > 0)
        blocks.advance()
    assert finite == (rate == -2.0)  # the fast cluster's bound ahead is a number


def test_blocks_part_folded_into_the_product_is_the_tables(monkeypatch):
    """With few cluster blocks live, their part of a free response as terms of the modes'
    product (W F X-weights, P the blocks' own powers: _BlockOutputs.folded) is the output
    table's product (values) to rounding, over a whole chunk and over its later steps;
    with more live terms than FOLD_TERMS there is no folding."""
    import gustloads.modal as modal
    from gustloads.modal import POWER_BLOCK, _BlockOutputs

    rec, C, z, _ = _block_free_decay(2 * POWER_BLOCK, rate=-2.0)
    nm = rec.phi.size
    F = C[:, rec.rest] @ rec.T
    blocks = _BlockOutputs(rec, F, z[nm:].real, 2 * POWER_BLOCK)
    rows, ncols = F.shape[0], z.shape[1]
    for steps in (slice(0, POWER_BLOCK), slice(300, POWER_BLOCK)):
        W, P = blocks.folded(steps)
        got = (W @ P).reshape(rows, ncols, -1)
        ref = blocks.values(steps.stop, start=steps.start)
        np.testing.assert_allclose(got, ref, rtol=0, atol=FOLD_ROUNDING * np.abs(ref).max())
    monkeypatch.setattr(modal, "FOLD_TERMS", sum((b - a) ** 2 for a, b in rec.blocks) - 1)
    assert blocks.folded(slice(0, POWER_BLOCK)) is None


def test_decoupled_blocks_and_clusters_are_the_graphs_components():
    """decoupled_blocks: the connected components of A's pattern (an edge either way),
    each increasing, in the order of their first states: here a long chain (a diameter of
    many steps), a permuted dense block, isolated states, and no states at all; _clusters:
    the same components of |lam_i - lam_j| < gap, numbered in that order."""
    from gustloads.modal import _clusters, decoupled_blocks

    rng = np.random.default_rng(31)
    n = 40
    perm = rng.permutation(n)
    groups = [perm[:15], perm[15:22], perm[22:23], perm[23:]]
    A = np.zeros((n, n))
    chain = groups[0]
    A[chain[1:], chain[:-1]] = 1.0  # one direction only: a 15-state chain
    A[np.ix_(groups[1], groups[1])] = rng.normal(size=(7, 7))
    for g in groups[3]:
        A[g, g] = -1.0  # isolated (a diagonal entry links a state to itself only)
    want = sorted((np.sort(g) for g in [chain, groups[1], groups[2]] + [[g] for g in groups[3]]),
                  key=lambda g: g[0])
    got = decoupled_blocks(A)
    assert len(got) == len(want) and all(np.array_equal(a, b) for a, b in zip(got, want))
    assert decoupled_blocks(np.zeros((0, 0))) == []
    lam = np.array([0.5, 0.9 + 0.1j, 0.5 + 1e-6, 0.3, 0.9 + 0.1j + 2e-6, 0.5 + 2e-6j])
    np.testing.assert_array_equal(_clusters(lam, 1e-5), [0, 1, 0, 2, 1, 0])
    assert _clusters(np.zeros(0, complex), 1e-5).size == 0


def test_evaluations_share_the_recursions_first_powers(monkeypatch):
    """The powers of phi over the first POWER_BLOCK steps are built once per recursion
    (``first_powers``, each mode's row its own :func:`_powers` bit for bit, whatever the
    length asked) and read by the impulse response, the state after the drive and the free
    response: no other call builds a table of more than one step but the state's steps past
    the first block; the state is the one from powers built over all its steps."""
    import gustloads.modal as modal
    from gustloads.modal import (
        POWER_BLOCK,
        POWER_FLOOR,
        _powers,
        free_response,
        impulse_response,
        state_at,
    )

    rng = np.random.default_rng(31)
    A, B, C, D = _decaying_system(rng)
    dt = 0.01
    Phi, G0, G1 = _foh(A, B, dt)
    rec = modal_recursion(A, Phi, G0, G1, dt)
    re = rec.phi.imag == 0
    assert re.any() and (~re).any()
    tr, tc = rec.first_powers
    assert tr.dtype == float and tr.shape == (re.sum(), POWER_BLOCK)
    assert tc.shape == ((~re).sum(), POWER_BLOCK)
    for tab, ph in ((tr, rec.phi[re].real), (tc, rec.phi[~re])):
        np.testing.assert_array_equal(tab, _powers(ph, 0, POWER_BLOCK))
        np.testing.assert_array_equal(tab[1::2, :37], _powers(ph[1::2], 0, 37))
    calls = []

    def counted(phi, j0, n):
        calls.append((j0, n))
        return _powers(phi, j0, n)

    monkeypatch.setattr(modal, "_powers", counted)
    rec = modal_recursion(A, Phi, G0, G1, dt)  # (a fresh one: its table not yet built)
    nt = POWER_BLOCK + 300
    U = rng.normal(size=(nt, B.shape[1], 3))
    impulse_response(rec, C, D, 2 * POWER_BLOCK)
    z = state_at(rec, U)
    y = free_response(rec, C, z, np.zeros((rec.free.size, 3)), 3 * POWER_BLOCK,
                      scale=np.ones((C.shape[0], 3)))
    assert np.all(np.isfinite(y))
    wide = [c for c in calls if c[1] > 1]
    assert wide == [(0, POWER_BLOCK)] * 2 + [(POWER_BLOCK, nt - 1 - POWER_BLOCK)] * 2
    # the state from powers over all nt - 1 steps at once
    X = U[:-1].reshape(nt - 1, -1)
    G = rec.G0 + rec.phi[:, None] * rec.G1
    want = np.zeros((rec.phi.size, 3), complex)
    for sel, ph in ((re, rec.phi[re].real), (~re, rec.phi[~re])):
        P = _powers(ph, 0, nt - 1)[:, ::-1]
        P[np.abs(P) < POWER_FLOOR] = 0.0
        Ax = (P @ X if sel is re else (P.real @ X) + 1j * (P.imag @ X)).reshape(-1, *U.shape[1:])
        want[sel] = np.einsum("mu,mub->mb", G[sel], Ax)
    want += rec.G1 @ U[-1] - (rec.phi ** (nt - 1))[:, None] * (rec.G1 @ U[0])
    np.testing.assert_array_equal(z, want)


def test_free_response_leaves_out_a_quiet_first_block():
    """The first block (the steps right after the drive) is left out too in a column whose
    bound from the block's first step stays inside the extremes so far: zeros there but for
    its two first and two last samples, which are the full response's to rounding; the
    other columns are the full response's, and no block is recorded as left out in every
    column."""
    from gustloads.modal import POWER_BLOCK, free_response

    n = 3 * POWER_BLOCK
    rec, C, z, xf, full = _free_decay(15, n)
    W = (C[:, rec.rest] @ (rec.V * rec.weight))[:, None, :] * z.T[None]
    assert np.all(np.abs(rec.phi) <= 1)
    # columns 0, 1: extremes so far beyond the bound at step 0; columns 2, 3: the decay's own
    hi = full.max(axis=2)
    lo = full.min(axis=2)
    hi[:, :2] = 1.01 * np.abs(W[:, :2]).sum(axis=2)
    lo[:, :2] = -hi[:, :2]
    blocks: list = []
    part = free_response(rec, C, z, xf, n, extremes=(hi, lo), exact_from=n, left_out=blocks)
    m = POWER_BLOCK
    assert not np.any(part[:, :2, 2:m - 2]) and np.all(full[:, :2, 2:m - 2] != 0)
    rounding = 64 * np.finfo(float).eps * np.abs(full).max()
    ends = [0, 1, m - 2, m - 1]
    np.testing.assert_allclose(part[:, :2, ends], full[:, :2, ends], rtol=0, atol=rounding)
    np.testing.assert_allclose(part[:, 2:, :m], full[:, 2:, :m], rtol=0, atol=rounding)
    assert not any(a < m for a, _ in blocks)


def test_block_powers_written_into_a_given_buffer():
    """block_powers(..., out=buf) writes the very table of a fresh call into buf (a kept
    buffer's old contents overwritten) and returns it; a buffer of another shape or layout
    is refused."""
    from gustloads.modal import block_powers

    rng = np.random.default_rng(4)
    A, B, C, D = _clustered(rng)
    dt = 0.01
    rec = modal_recursion(A, *_foh(A, B, dt), dt)
    assert rec is not None and rec.blocks
    F = C[:, rec.rest] @ rec.T
    fresh = block_powers(rec, F, 37)
    buf = np.full((F.shape[0], rec.nk, 37), np.nan)
    got = block_powers(rec, F, 37, out=buf)
    assert got is buf
    np.testing.assert_array_equal(buf, fresh)
    # the powers themselves: F B^i
    np.testing.assert_allclose(buf[:, :, 5], F @ np.linalg.matrix_power(rec.B, 5),
                               rtol=0, atol=1e-12 * np.abs(F).max())
    for bad in (np.empty((F.shape[0], rec.nk, 36)), np.empty((rec.nk, F.shape[0], 37)).T,
                np.empty((F.shape[0], rec.nk, 37), np.float32)):
        with pytest.raises(ValueError, match="out must be"):
            block_powers(rec, F, 37, out=bad)


def test_cluster_splits_flag_the_accepted_splits(monkeypatch):
    """_cluster_splits' acceptance flags are max|Y| <= SPLIT_NORM_LIMIT of each cluster's own
    Y, and block_diagonal with them is its form without them (every cluster's Y tested):
    the same blocks and bits, with the clusters merged where the limit refuses a split."""
    import gustloads.modal as modal

    P, _, _ = _clustered_form()
    splits = []
    orig = modal._cluster_splits

    def recorded(S, bounds):
        got = orig(S, bounds)
        splits.append(got)
        return got

    monkeypatch.setattr(modal, "_cluster_splits", recorded)
    for limit in (1e2, 1e-3, 0.0):
        monkeypatch.setattr(modal, "SPLIT_NORM_LIMIT", limit)
        splits.clear()
        got = modal.block_diagonal(P)
        (Y, small), = splits
        assert Y and set(small) == set(Y)
        assert all(small[a] == (np.max(np.abs(y)) <= limit) for a, y in Y.items())
        # the same form with every flag False: each split tested by its own max|Y| again
        monkeypatch.setattr(modal, "_cluster_splits",
                            lambda S, bounds: (orig(S, bounds)[0], {}))
        ref = modal.block_diagonal(P)
        monkeypatch.setattr(modal, "_cluster_splits", recorded)
        assert (got is None) == (ref is None)
        if got is not None:
            assert got[3] == ref[3]
            for x, y in zip(got[:3], ref[:3]):
                np.testing.assert_array_equal(x, y)


def test_modal_outputs_keep_the_block_powers_in_the_threads_buffer(monkeypatch):
    """statespace._modal_outputs builds the cluster blocks' powers in this thread's kept
    buffer (solver._scratch), and its outputs are those of a fresh table, bit for bit."""
    import gustloads.statespace as statespace
    from gustloads.solver import _is_kept

    rng = np.random.default_rng(4)
    A, B, C, D = _clustered(rng)
    dt = 0.01
    rec = modal_recursion(A, *_foh(A, B, dt), dt)
    assert rec is not None and rec.blocks
    C = C.copy()
    C[:, rec.free] = 0.0  # (an output reading a free state has its own table)
    U = np.zeros((300, 2, 3))
    U[1:200] = rng.normal(size=(199, 2, 3))
    state: dict = {}
    Y = statespace._modal_outputs(rec, C, D, U, 1500, state)
    powers = state["driven"][5]
    assert powers is not None and _is_kept("statespace_block_powers", powers)
    fresh = statespace.block_powers
    monkeypatch.setattr(statespace, "block_powers",
                        lambda rec, F, m0, out=None: fresh(rec, F, m0))
    state2: dict = {}
    Y2 = statespace._modal_outputs(rec, C, D, U, 1500, state2)
    assert not _is_kept("statespace_block_powers", state2["driven"][5])
    np.testing.assert_array_equal(Y, Y2)


REUSE_TOL = 1e-12
"""Largest output difference, over the output's largest |value|, between the modal
evaluation of a block form reused from another step and that of the step's own form (both
agree with the dense recursion to MODAL_TOL; measured 4.4e-15 on the test below)."""


def _block_step_pair(dt1=0.01, dt2=0.0045):
    """:func:`_clustered` (its rest a cluster block, a pair, real modes) discretised at two
    steps: (A, B, C, D, disc1, disc2)."""
    A, B, C, D = _clustered(np.random.default_rng(4))
    return A, B, C, D, _foh(A, B, dt1), _foh(A, B, dt2)


def test_block_form_of_another_step_is_reused(monkeypatch):
    """modal_recursion(..., like=rec) with rec the same system's form at another step: no
    Schur form of its own (block_diagonal not called), rec's block structure and
    similarity, Phi_rr T - T B and Phi_rr V - V diag(phi) at the own form's level (in
    extended precision), and the modal evaluation the own form's to REUSE_TOL and the
    dense recursion's to MODAL_TOL."""
    import gustloads.modal as modal
    from gustloads.statespace import _modal_outputs

    A, B, C, D, d1, d2 = _block_step_pair()
    rec1 = modal_recursion(A, *d1, 0.01)
    assert rec1 is not None and rec1.blocks and rec1.form is not None
    calls = []
    real = modal.block_diagonal
    monkeypatch.setattr(modal, "block_diagonal", lambda P: calls.append(1) or real(P))
    fresh = modal_recursion(A, *d2, 0.0045)
    assert len(calls) == 1
    rec2 = modal_recursion(A, *d2, 0.0045, like=rec1)
    assert len(calls) == 1  # (reused: no block form made)
    assert rec2.blocks == rec1.blocks
    assert all(x is y for x, y in zip(rec2.form.similarities[0], rec1.form.similarities[0]))
    L, LC = np.longdouble, np.clongdouble
    P = d2[0][np.ix_(rec2.rest, rec2.rest)].astype(L)

    def residuals(rec):
        T, V = rec.T.astype(L), rec.V.astype(LC)
        return (float(np.abs(P @ T - T @ rec.B.astype(L)).max()),
                float(np.abs(P @ V - V * rec.phi.astype(LC)).max()))

    for got, own in zip(residuals(rec2), residuals(fresh)):
        assert got <= 10 * own + 1e-16
    U = np.zeros((400, 2, 3))
    U[1:300] = np.random.default_rng(9).normal(size=(299, 2, 3))
    Uf = np.zeros((2000, 2, 3))
    Uf[:400] = U
    _, Yd = _dense(*d2, C, D, Uf, np.zeros((A.shape[0], 3)))
    Yd = Yd.transpose(1, 2, 0)
    Ym = _modal_outputs(rec2, C, D, U, 2000, {})
    Yo = _modal_outputs(fresh, C, D, U, 2000, {})
    assert np.max(np.abs(Ym - Yo) / np.max(np.abs(Yo), axis=2, keepdims=True)) < REUSE_TOL
    assert np.max(np.abs(Ym - Yd) / np.max(np.abs(Yd), axis=2, keepdims=True)) < MODAL_TOL


def test_block_form_is_not_reused_where_it_does_not_fit(monkeypatch):
    """Another system's form (A not the same), or a Phi that is no exponential of this A at
    the other step to REUSE_COUPLING (here 1e-8 of it perturbed), is not reused: the form
    is made afresh, bit for bit that of a call without ``like``."""
    import dataclasses

    import gustloads.modal as modal

    A, B, C, D, d1, d2 = _block_step_pair()
    rec1 = modal_recursion(A, *d1, 0.01)
    other = A.copy()
    other[0, 0] += 1e-9
    noisy = (d2[0] + 1e-8 * np.random.default_rng(3).normal(size=d2[0].shape)
             * (d2[0] != 0), d2[1], d2[2])
    calls = []
    real = modal.block_diagonal
    monkeypatch.setattr(modal, "block_diagonal", lambda P: calls.append(1) or real(P))
    for A2, disc in ((other, d2), (A, noisy)):
        calls.clear()
        got = modal_recursion(A2, *disc, 0.0045, blocks_first=True, like=rec1)
        ref = modal_recursion(A2, *disc, 0.0045, blocks_first=True)
        assert len(calls) == 2 and got.blocks  # (each made its own block form)
        for f in dataclasses.fields(got):
            if f.name != "form":
                x, y = getattr(got, f.name), getattr(ref, f.name)
                assert (np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y), f.name


def test_free_response_busy_blocks_through_a_kept_buffer_read_only_where_written():
    """The products of the blocks that a column does not leave out go through this thread's
    kept buffer (no fresh 4 MB array per block, no huge page): a call after the buffer is
    poisoned with NaN, or grown by a larger call, gives the same samples bit for bit."""
    import gustloads.buffers as buffers
    import gustloads.modal as modal
    from gustloads.modal import POWER_BLOCK, free_response

    n = 8 * POWER_BLOCK
    rec, C, z, xf, full = _free_decay(15, n)
    hi, lo = 2.0 * np.abs(full[:, :, :5]).max(axis=2), -2.0 * np.abs(full[:, :, :5]).max(axis=2)

    def part():
        return free_response(rec, C, z, xf, n, extremes=(hi.copy(), lo.copy()),
                             exact_from=7 * POWER_BLOCK)

    first = part()
    buf = getattr(buffers.KEPT, modal.FREE_WORK)
    buf[...] = np.nan
    np.testing.assert_array_equal(part(), first)
    modal._kept_buffer(modal.FREE_WORK, buf.size + 1)[...] = np.nan  # a new, larger buffer
    assert getattr(buffers.KEPT, modal.FREE_WORK) is not buf
    np.testing.assert_array_equal(part(), first)


def test_evaluations_share_the_recursions_block_powers(monkeypatch):
    """The cluster blocks' step over a chunk, B^POWER_BLOCK, is made once per recursion
    (``derived``) for its impulse response and its free response, and both are bit for bit
    what each gives on a recursion of its own."""
    import gustloads.modal as modal
    from gustloads.modal import POWER_BLOCK, _floored_power, free_response, impulse_response

    n = 3 * POWER_BLOCK
    rec, C, z, _ = _block_free_decay(n)
    D = np.zeros((C.shape[0], rec.G0.shape[1]))
    xf = np.zeros((rec.free.size, z.shape[1]))

    def evaluations(r):
        h = impulse_response(r, C, D, 2 * POWER_BLOCK + 7)
        y = free_response(r, C, z, xf, n, scale=np.ones((C.shape[0], z.shape[1])))
        return h, y

    alone = [evaluations(modal_recursion(*_block_step_args()))[0],
             evaluations(modal_recursion(*_block_step_args()))[1]]
    chunk_steps = []

    def counted(B, k):
        if k == POWER_BLOCK:
            chunk_steps.append(k)
        return _floored_power(B, k)

    monkeypatch.setattr(modal, "_floored_power", counted)
    shared = modal_recursion(*_block_step_args())
    h, y = evaluations(shared)
    assert chunk_steps == [POWER_BLOCK]
    assert ("power", POWER_BLOCK) in shared.derived
    np.testing.assert_array_equal(h, alone[0])
    np.testing.assert_array_equal(y, alone[1])


def _block_step_args(dt=0.01, seed=22, rate=-0.2):
    """:func:`_block_free_decay`'s system, as modal_recursion's arguments."""
    rng = np.random.default_rng(seed)
    A, B, _, _ = _clustered(rng, rate=rate)
    return (A, *_foh(A, B, dt), dt)


@pytest.mark.parametrize("n, exact, k, f", [(3 * 1024, 2 * 1024, 1, 1.0),
                                            (6 * 1024 - 3, 4 * 1024 + 2, 2, 5.0),
                                            (6 * 1024 - 3, 6 * 1024 - 3, 4, 1.2)])
def test_block_free_response_leaving_out_computes_the_full_samples(n, exact, k, f):
    """In the block form with few cluster blocks live, the samples a free response with
    leave-out computes (the busy columns of a block, the end samples of the quiet ones) are
    the full response's bit for bit: the blocks' part folded into their products as into a
    block computed in every column; every other sample is 0 or left out."""
    from gustloads.modal import free_response

    rec, C, z, _ = _block_free_decay(n, rate=-2.0)
    xf = np.zeros((rec.free.size, z.shape[1]))
    full = free_response(rec, C, z, xf, n)
    hi = np.maximum(f * full[:, :, :k].max(axis=2), 0.0)
    lo = np.minimum(f * full[:, :, :k].min(axis=2), 0.0)
    left: list = []
    out = np.full(full.shape, np.nan)
    free_response(rec, C, z, xf, n, extremes=(hi, lo), exact_from=exact, left_out=left,
                  out=out, zero_left_out=False)
    written = ~np.isnan(out)
    for a, b in left:
        assert not written[:, :, a:b].any()
    got = out[written]
    assert np.all((got == full[written]) | (got == 0.0))
    assert np.count_nonzero(got) > 0
