"""The state-space batches: the FFT convolution and modal outputs written where the histories
lie, the peak search, the stability check."""

import numpy as np
import pytest
from foh_reference import foh as _foh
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
    # the steps with inputs, given (as the modal evaluation knows them): the same outputs
    known = _convolved_outputs(h, U, n_out, h0, nonzero=np.any(U != 0, axis=(1, 2)))
    np.testing.assert_array_equal(known, ref)
    # ... and they set the span transformed: inputs at steps called zero are not read
    late = U.copy()
    late[-2:] = 1e3
    mask = np.any(U != 0, axis=(1, 2))
    np.testing.assert_array_equal(_convolved_outputs(h, late, n_out, h0, nonzero=mask), ref)


@pytest.mark.parametrize("ny", [5, 1])
def test_convolution_in_blocks_of_gusts_is_the_whole_batch_bit_for_bit(ny, monkeypatch):
    """The convolution runs CONV_GUSTS gusts at a time (never one gust alone), so its reused
    buffers hold a block's spectra and products, not the batch's: bit for bit the outputs
    of the whole batch at once for every batch size (the transforms are per series; this
    OpenBLAS's zgemm rounds each column as in its group of 4, and a single column would go
    through zgemv), written into the histories the same way."""
    import threading

    import gustloads.buffers as buffers
    import gustloads.solver as solver
    import gustloads.statespace as statespace

    rec, C, D = _system(6, ny=ny)
    n_out = 500
    h = impulse_response(rec, C, D, n_out)
    for nb in range(1, 18):
        U = _inputs(7 + nb, 320, 3, nb)
        monkeypatch.setattr(statespace, "CONV_GUSTS", 1 << 20)
        whole = statespace._convolved_outputs(h, U, n_out,
                                              out=np.full((ny, nb, 2000), np.nan)).copy()
        monkeypatch.setattr(statespace, "CONV_GUSTS", 8)
        got, kept = {}, {}

        def run(U=U, nb=nb, got=got, kept=kept):  # a fresh thread: its own reused buffers
            got["Y"] = statespace._convolved_outputs(h, U, n_out,
                                                     out=np.full((ny, nb, 2000), np.nan)).copy()
            kept.update({k: getattr(buffers.KEPT, k).size for k in ("conv_u", "conv_yf")})

        t = threading.Thread(target=run)
        t.start()
        t.join()
        np.testing.assert_array_equal(got["Y"], whole, err_msg=f"nb = {nb}")
        N = solver.fast_length(n_out + 317)  # the inputs end at step 316
        g = max(b.stop - b.start for b in statespace._gust_blocks(nb, 1 << 20))
        assert g == (nb if nb <= 9 else 9 if nb == 17 else 8)
        # (the products' buffer, floats, first holds the zero-padded impulse responses)
        assert kept == {"conv_u": N * 3 * g,
                        "conv_yf": max(2 * (N // 2 + 1) * ny * g, ny * 3 * N)}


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
    ref = []
    for m in (n, 2 * n):
        ref.append(_modal_outputs(rec, C, D, U, m, ref_state, every_sample=False).copy())
        ref[-1][:, :, _left_out(ref_state, m)] = 0.0  # (not written: undefined)
    assert ref_state["left_out"]
    buf = np.full(4 * 6 * 2 * n, np.nan)
    state: dict = {}
    for m, r in zip((n, 2 * n), ref):
        out = buf[:4 * 6 * m].reshape(4, 6, m)
        got = _modal_outputs(rec, C, D, U, m, state, every_sample=False, out=out)
        assert got is out
        assert state["left_out"] == ref_state["left_out"] or m == n
        got[:, :, _left_out(state, m)] = 0.0
        np.testing.assert_array_equal(got, r)


def _left_out(state, n):
    """The steps the modal evaluation left out in every gust, as a mask of n steps."""
    mask = np.zeros(n, bool)
    for a, b in state["left_out"]:
        mask[a:b] = True
    return mask


@pytest.mark.parametrize("zeros_to", [0, 1, 40])
def test_extremes_skipping_known_steps_are_the_full_scans(zeros_to, monkeypatch):
    """The peak search reading the zeros before the inputs as one and not reading the
    steps left out (no first extreme there) finds bit for bit numpy's argmax and argmin of
    the full histories: the first of equal values, the first NaN, all-negative, all-zero
    and all-positive histories, ties with the zeros; in blocks of a few rows too."""
    import gustloads.statespace as statespace

    rng = np.random.default_rng(11)
    rows, nb, n = 3, 7, 500
    Y = rng.normal(size=(rows, nb, n))
    left_out = [(120, 200), (260, 300), (300, 330)]
    Y[:, :, :zeros_to] = 0.0
    Y[0, 0, zeros_to:] = -np.abs(Y[0, 0, zeros_to:]) - 1.0  # below zero
    Y[0, 1, zeros_to:] = np.abs(Y[0, 1, zeros_to:]) + 1.0  # above zero
    Y[0, 2] = 0.0  # identically zero
    Y[0, 3, 400] = Y[0, 3, 410] = 9.0  # equal maxima
    Y[0, 3, 420] = Y[0, 3, 430] = -9.0  # equal minima
    Y[1, 0, 450], Y[1, 0, 460] = np.nan, np.nan
    Y[1, 1, 450] = 0.0  # largest sample 0 after the zeros (with zeros_to: -0.0 too)
    Y[1, 1, zeros_to:450] = -np.abs(Y[1, 1, zeros_to:450]) - 1.0
    Y[1, 1, 451:] = -1.0 - np.abs(Y[1, 1, 451:])
    Y[1, 2, 450] = -0.0
    Y[1, 2, zeros_to:450] = -1.0
    Y[1, 2, 451:] = -2.0
    Y[2, 0, 200], Y[2, 1, 330] = 50.0, -50.0  # at the first step after a range left out
    # the steps left out: inside each history's extremes elsewhere (as the modal evaluation
    # proves them)
    read = np.ones(n, bool)
    for a, b in left_out:
        read[a:b] = False
    mid = 0.5 * (np.nanmax(Y[:, :, read], axis=2) + np.nanmin(Y[:, :, read], axis=2))
    for a, b in left_out:
        Y[:, :, a:b] = mid[:, :, None] + 1e-3 * (mid[:, :, None] != 0) * rng.uniform(
            -1, 1, size=(rows, nb, b - a)) * np.abs(mid[:, :, None])
    flat = Y.reshape(rows * nb, n)
    ref = (np.argmax(flat, axis=1).reshape(rows, nb), np.argmin(flat, axis=1).reshape(rows, nb))
    for block in (statespace.EXTREMES_BLOCK, 700):
        monkeypatch.setattr(statespace, "EXTREMES_BLOCK", block)
        got = statespace._extremes(Y, zeros_to, left_out)
        np.testing.assert_array_equal(got[0], ref[0])
        np.testing.assert_array_equal(got[1], ref[1])
    np.testing.assert_array_equal(statespace._extremes(Y)[0], ref[0])


def test_check_stable_refuses_a_root_in_the_right_half_plane():
    """From the eigenvalues alone: a stable model passes, one root above STABILITY_TOL x V/L
    is refused with that root in the message, with or without the rigid-body excuse."""
    from gustloads.builtin import load_builtin
    from gustloads.errors import SolveError
    from gustloads.statespace import STABILITY_TOL, StateSpaceModel, check_stable

    rng = np.random.default_rng(5)
    nx, V, L = 6, 50.0, 2.0
    A = rng.normal(size=(nx, nx))
    A -= np.eye(nx) * (np.max(np.linalg.eigvals(A).real) + 1.0)

    def model(A):
        return StateSpaceModel(A=A, B=np.ones((nx, 1)), C=np.ones((1, nx)), D=np.zeros((1, 1)),
                               state_names=[f"x{i}" for i in range(nx)], input_names=["u"],
                               output_names=["y"], output_units=["-"], n_modes=3,
                               gust_x0=[0.0], V=V)

    check_stable(model(A), L)
    grow = 1e3 * STABILITY_TOL * V / L
    A_bad = A.copy()
    A_bad[:, 0] = 0.0
    A_bad[0, 0] = grow  # one real root exactly at +grow
    for m in (None, load_builtin("typical-section")):
        with pytest.raises(SolveError, match=f"eigenvalue {grow:.5g}"):
            check_stable(model(A_bad), L, m)


def test_batch_reads_no_sample_of_its_histories_buffer_it_did_not_write(monkeypatch):
    """The modal branch writes a batch's histories into a reused buffer whose contents are
    undefined (stale samples of another batch): filled with NaN first, the peaks, their
    times, the correlated values and the tail ratios are bit for bit those of a zeroed one,
    with steps left out of the free response (quiet blocks, not written where not read)."""
    import gustloads.statespace as statespace
    from gustloads.builtin.typical_section import TypicalSectionParams, make_model
    from gustloads.jobs import DiscreteGust, FlightCondition, SolverSettings
    from gustloads.rfa import RfaSettings, fit_model

    m = make_model(TypicalSectionParams(), k=np.linspace(0.0, 4.0, 201))
    flight = FlightCondition(mach=0.0, tas_mps=100.0, density_kgm3=1.225)
    gusts = [DiscreteGust(H, 10.0) for H in (10.0, 12.0, 15.0, 20.0)]
    rfa = fit_model(m, settings=RfaSettings(n_lags=4))
    left = []
    real_outputs = statespace._modal_outputs

    def outputs(*a, **k):
        Y = real_outputs(*a, **k)
        left.append(sum(b - a_ for a_, b in a[5].get("left_out", [])))
        return Y

    monkeypatch.setattr(statespace, "_modal_outputs", outputs)
    runs = {}
    for fill in (0.0, np.nan):
        def histories(n_rows, nb, n, modal, fill=fill):
            return None if modal is None else np.full((n_rows, nb, n), fill)

        monkeypatch.setattr(statespace, "_histories", histories)
        runs[fill] = statespace.state_space_discrete(
            m, flight, gusts, SolverSettings(time_window_s=20.0), rfa=rfa).responses
    assert max(left) > 0  # steps were left out
    for a, b in zip(runs[0.0], runs[np.nan]):
        for f in ("peak_max", "peak_min", "t_peak_max", "t_peak_min"):
            np.testing.assert_array_equal(getattr(a.peaks, f), getattr(b.peaks, f))
        np.testing.assert_array_equal(a.at_max, b.at_max)
        np.testing.assert_array_equal(a.at_min, b.at_min)
        assert a.tail_ratio == b.tail_ratio


EXPM_TOL = 1e-13
"""Relative error allowed in the discrete model (Phi, G0, G1) of a badly scaled system."""


def test_discrete_model_of_fast_states_beside_slow_ones_is_accurate():
    """A system like a closed loop's, two actuator states 2^18 and 2^20 times faster in their
    units than the structure's (three columns of the FOH matrix of 1-norm about 7e5, 17
    squarings unbalanced), has Phi, G0 and G1 to EXPM_TOL of the exact ones: those of its
    tame similar system (exact powers of 2 apart). ab384aa's unbalanced exponential lost
    4e-7 here (4e-6 on the GTA's 250-kt eq48 model). A tame matrix (fewer than BALANCE_FROM
    squarings: the open loop's 5-6) keeps the unbalanced algorithm, bit for bit."""
    from gustloads.statespace import BALANCE_FROM, _expm_scaled, _squarings, discretize_foh, expm

    rng = np.random.default_rng(0)
    nx, nu, dt = 8, 2, 1e-3
    Aq = (rng.normal(size=(nx, nx)) - 2 * np.eye(nx)) * (0.5 / dt)
    Bq = rng.normal(size=(nx, nu)) * (0.3 / dt)
    d = np.exp2([0, 0, 0, 0, 0, 0, 18, 20])
    P, G0, G1 = _foh(Aq, Bq, dt)
    refs = (P * d[:, None] / d[None, :], G0 * d[:, None], G1 * d[:, None])
    got = discretize_foh(Aq * d[:, None] / d[None, :], Bq * d[:, None], dt)
    for g, r in zip(got, refs):
        assert np.max(np.abs(g - r)) <= EXPM_TOL * np.max(np.abs(r))
    tame = Aq * (4 * dt)
    s = _squarings(np.max(np.sum(np.abs(tame), axis=0)))
    assert 0 < s < BALANCE_FROM
    np.testing.assert_array_equal(expm(tame), _expm_scaled(tame, s))


def test_state_space_buffers_are_made_without_huge_pages(monkeypatch):
    """statespace._scratch's new buffers are anonymous mappings of their own, marked
    MADV_NOHUGEPAGE (their first touch on a fresh huge page cost 0.17-0.32 s in some
    processes), writable, reused by the next call of the same name, and numpy's own
    allocations (its process-wide huge-page switch) are left alone."""
    import mmap
    import threading

    import gustloads.buffers as buffers
    import gustloads.statespace as statespace

    advised = []
    real = mmap.mmap

    class Spy(real):
        def madvise(self, option, *a):
            advised.append(option)
            return super().madvise(option, *a)

    monkeypatch.setattr(mmap, "mmap", Spy)
    monkeypatch.setattr(buffers, "KEPT", threading.local())
    flip = np._core.multiarray._set_madvise_hugepage
    on = flip(True)
    flip(on)
    a = statespace._scratch("probe", (600, 1000), float)  # 4.8 MB: numpy would madvise it
    owner = a
    while isinstance(owner, np.ndarray):
        owner = owner.base
    owner = owner.obj if isinstance(owner, memoryview) else owner
    assert isinstance(owner, real)  # the buffer's memory: a mapping of its own
    if hasattr(mmap, "MADV_NOHUGEPAGE"):
        assert advised == [mmap.MADV_NOHUGEPAGE]
    a[...] = 1.5
    b = statespace._scratch("probe", (1000, 600), float)
    assert np.shares_memory(a, b) and np.all(b == 1.5) and len(advised) <= 1
    assert flip(on) == on  # numpy's switch untouched
