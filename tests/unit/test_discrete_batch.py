"""discrete_batch's per-process reuse: the gust spectra and the gust velocity's peaks kept
for the next control law of a flight condition give the numbers of a fresh computation."""

import dataclasses

import numpy as np

import gustloads.solver as solver
from gustloads.jobs import DiscreteGust
from gustloads.solver import FrequencyResponse, TimeGrid, discrete_batch


def _frf(rng, grid, ny, V):
    w = grid.omega
    H = (rng.normal(size=(w.size, ny + 1)) + 1j * rng.normal(size=(w.size, ny + 1))) \
        / (1 + w[:, None]) ** 2
    H[:, 2] = 0.0  # an output identically zero (a held surface): not transformed
    H[:, -1] = 1.0  # the gust velocity
    return FrequencyResponse(omega=w, H=H, xi=np.zeros((w.size, 1), complex), x0=0.0, V=V,
                             drift=np.zeros(ny + 1, bool), n_extrapolated=0,
                             max_condition=1.0, warnings=())


def _numbers(responses):
    out = []
    for r in responses:
        out += [r.peaks.peak_max, r.peaks.peak_min, r.peaks.t_peak_max, r.peaks.t_peak_min,
                r.at_max, r.at_min, np.array([r.tail_ratio])]
    return out


def test_kept_spectra_and_gust_velocity_peaks_equal_a_fresh_computation(monkeypatch):
    rng = np.random.default_rng(2)
    grid = TimeGrid(t0=-0.4, T=6.0, fmax_hz=20.0)
    V = 120.0
    gusts = [DiscreteGust(gradient_m=H, amplitude_mps=U)
             for H, U in ((9.0, 12.0), (30.0, 10.0), (107.0, 7.5))]
    law_a, law_b = _frf(rng, grid, 5, V), _frf(rng, grid, 5, V)
    monkeypatch.setattr(solver, "_SPECTRA", {})
    discrete_batch(law_a, gusts, grid, keep_time=False)  # keeps the spectra and peaks
    entry = next(iter(solver._SPECTRA.values()))
    assert entry[3], "the gust velocity's peaks were not kept"
    reused = discrete_batch(law_b, gusts, grid, keep_time=False)
    monkeypatch.setattr(solver, "_SPECTRA", {})
    fresh = discrete_batch(law_b, gusts, grid, keep_time=False)
    for a, b in zip(_numbers(reused), _numbers(fresh)):
        np.testing.assert_array_equal(a, b)
    # another gust set on the same grid is no hit: its own gust velocity
    other = [dataclasses.replace(g, amplitude_mps=2 * g.amplitude_mps) for g in gusts]
    twice = discrete_batch(law_b, other, grid, keep_time=False)
    for r, g in zip(twice, fresh):
        np.testing.assert_allclose(r.peaks.peak_max[-1], 2 * g.peaks.peak_max[-1], rtol=1e-12)


REUSE_TOL = 1e-12
"""discrete_batch's peaks against a direct transform of fresh arrays, over the largest |peak|:
round-off of another grouping of the same operations (a zero padding left over from another
call would be of the order of the peaks themselves)."""


def _direct(frf, gusts, grid):
    """Peaks of the live outputs, gust by gust, from numpy's own zero padding: (ng, ml)."""
    from gustloads.gusts import one_minus_cosine_transform
    from gustloads.stats import bandlimited_peaks

    w, nf = frf.omega, frf.omega.size
    nt = 8 * solver.fast_length(-(-2 * nf * solver.PEAK_OVERSAMPLE // 8))
    W = one_minus_cosine_transform(w[:, None], np.array([g.gradient_m for g in gusts]),
                                   np.array([g.amplitude_mps for g in gusts]), frf.V)
    e = np.exp(1j * w * grid.t0) * (nt / grid.T)
    live = np.flatnonzero(np.any(frf.H != 0, axis=0))
    Hl = np.ascontiguousarray(frf.H[:, live].T)  # (ml, nf)
    curv = np.abs(Hl) @ (np.abs(W) * (w**2)[:, None] * (2.0 / grid.T))  # (ml, ng)
    pmax, pmin = [], []
    for b in range(len(gusts)):
        y = np.fft.irfft(Hl * (W[:, b] * e)[None, :], n=nt, axis=-1)
        p = bandlimited_peaks(y, grid.t0, grid.T / nt, curv[:, b], solver.PEAK_OVERSAMPLE)
        pmax.append(p.peak_max)
        pmin.append(p.peak_min)
    return np.array(pmax), np.array(pmin), live


def _assert_direct_peaks(frf, gusts, grid):
    """discrete_batch's peaks against the direct transform's, to REUSE_TOL of the largest."""
    got = discrete_batch(frf, gusts, grid, keep_time=False)
    pmax, pmin, live = _direct(frf, gusts, grid)
    scale = np.abs(np.concatenate([pmax, pmin])).max()
    np.testing.assert_allclose(np.array([r.peaks.peak_max[live] for r in got]), pmax,
                               rtol=0, atol=REUSE_TOL * scale)
    np.testing.assert_allclose(np.array([r.peaks.peak_min[live] for r in got]), pmin,
                               rtol=0, atol=REUSE_TOL * scale)


def test_reused_transform_buffers_give_the_numbers_of_fresh_ones(monkeypatch):
    # the spectra and samples live in buffers kept per thread (solver._scratch), the spectra's
    # zero padding written only where the last call's may not hold: calls of other grids,
    # gust counts and output counts in between must not leave anything behind
    rng = np.random.default_rng(7)
    V = 120.0
    gusts = [DiscreteGust(gradient_m=H, amplitude_mps=U)
             for H, U in ((9.0, 12.0), (30.0, 10.0), (107.0, 7.5))]
    # 121 and 124 frequencies: the same transform length (512), other padded bins
    grids = [TimeGrid(t0=-0.4, T=6.0, fmax_hz=20.0), TimeGrid(t0=-0.4, T=6.0, fmax_hz=20.5),
             TimeGrid(t0=-0.3, T=9.0, fmax_hz=20.0)]
    assert [g.omega.size for g in grids[:2]] == [121, 124]
    cases = [(grids[0], _frf(rng, grids[0], 5, V), gusts),
             (grids[1], _frf(rng, grids[1], 5, V), gusts),  # more bins, same length
             (grids[0], _frf(rng, grids[0], 7, V), gusts[:2]),  # more outputs, fewer gusts
             (grids[2], _frf(rng, grids[2], 3, V), gusts),
             (grids[0], _frf(rng, grids[0], 5, V), gusts)]
    for grid, frf, gs in cases + cases[::-1]:
        monkeypatch.setattr(solver, "_SPECTRA", {})  # no kept gust velocity: all rows anew
        _assert_direct_peaks(frf, gs, grid)


def _spectra_bytes(monkeypatch, frf, gusts, grid):
    """Bytes of the largest spectra array discrete_batch asks solver._scratch for."""
    seen, real = [], solver._scratch

    def spy(name, shape, dtype):
        if name == "spectra":
            seen.append(int(np.prod(shape)) * np.dtype(dtype).itemsize)
        return real(name, shape, dtype)

    monkeypatch.setattr(solver, "_scratch", spy)
    discrete_batch(frf, gusts, grid, keep_time=False)
    monkeypatch.setattr(solver, "_scratch", real)
    return max(seen)


def test_an_oversized_call_between_kept_ones_leaves_no_stale_padding(monkeypatch):
    # a spectra array over buffers.MAX_BYTES is a fresh one, not the kept buffer: its zeroing
    # must not be taken for the kept buffer's (the kept buffer's padding then still holds a
    # call of another row length, whose spectra would be transformed as this call's)
    import threading

    import gustloads.buffers as buffers

    rng = np.random.default_rng(11)
    V = 120.0
    gusts = [DiscreteGust(gradient_m=H, amplitude_mps=U)
             for H, U in ((9.0, 12.0), (30.0, 10.0), (60.0, 9.0), (107.0, 7.5))]
    g_short, g_long = TimeGrid(t0=-0.4, T=6.0, fmax_hz=20.0), TimeGrid(t0=-0.3, T=9.0, fmax_hz=20.0)
    f_short, f_long = _frf(rng, g_short, 5, V), _frf(rng, g_long, 5, V)
    monkeypatch.setattr(solver, "_SPECTRA", {})
    s_c = _spectra_bytes(monkeypatch, f_short, gusts[:1], g_short)   # the kept call
    s_b = _spectra_bytes(monkeypatch, f_short, gusts, g_short)       # the oversized one
    s_p = _spectra_bytes(monkeypatch, f_long, gusts[:1], g_long)     # another row length
    limit = (max(s_c, s_p) + s_b) // 2
    assert s_c <= s_p <= limit < s_b  # P's buffer holds C without a new allocation
    monkeypatch.setattr(buffers, "MAX_BYTES", limit)
    monkeypatch.setattr(buffers, "KEPT", threading.local())
    for frf, gs, grid in ((f_long, gusts[:1], g_long), (f_short, gusts, g_short),
                          (f_short, gusts, g_short), (f_short, gusts[:1], g_short)):
        monkeypatch.setattr(solver, "_SPECTRA", {})
        _assert_direct_peaks(frf, gs, grid)


GUST_RATE_TOL = 1e-9
"""The 1-cos rate against a central difference of the profile, relative to its peak
(h = 1e-6 of the gust's duration: truncation ~1e-12, rounding ~1e-10 of it)."""


def test_gust_profile_and_rate_of_the_state_space_inputs():
    """The state-space inputs' 1-cos velocity is one_minus_cosine's, bit for bit, and its rate
    is the profile's derivative, zero off the support (both ends included)."""
    from gustloads.gusts import one_minus_cosine
    from gustloads.statespace import _one_minus_cosine_and_rate

    H, Ua, V = 25.0, 3.0, 120.0
    tau = 2 * H / V
    t = np.concatenate([np.linspace(-0.1, tau + 0.1, 2001), [0.0, tau]])
    w, r = _one_minus_cosine_and_rate(t, H, Ua, V)
    np.testing.assert_array_equal(w, one_minus_cosine(t, H, Ua, V))
    h = 1e-6 * tau
    inner = (t > h) & (t < tau - h)
    fd = (one_minus_cosine(t[inner] + h, H, Ua, V)
          - one_minus_cosine(t[inner] - h, H, Ua, V)) / (2 * h)
    peak = 0.5 * Ua * 2 * np.pi / tau
    assert np.max(np.abs(r[inner] - fd)) <= GUST_RATE_TOL * peak
    assert np.all(r[(t < 0) | (t > tau)] == 0.0)
    assert abs(r[-2]) <= GUST_RATE_TOL * peak and abs(r[-1]) <= GUST_RATE_TOL * peak


def test_state_space_batch_inputs_are_each_zones_profile_on_the_whole_window():
    """A batch's inputs, evaluated per gust on each zone's support and written by slices, are
    bit for bit each zone's shifted profile and rate on every step (zero off the supports),
    also for a zone whose support runs past the window's end; the gust velocity is
    one_minus_cosine at x0 on every step. A zone marked as acting nowhere is left zero."""
    from gustloads.gusts import one_minus_cosine
    from gustloads.statespace import _gust_inputs, _one_minus_cosine_and_rate

    V, dt = 110.0, 1.3e-3
    t = -0.05 + dt * np.arange(700)
    gusts = [DiscreteGust(gradient_m=H, amplitude_mps=U)
             for H, U in ((9.0, 12.0), (30.0, -4.0), (40.0, 7.5))]
    shifts = np.array([[0.0, 0.013, 0.2], [0.0, 0.05, 0.6], [0.01, 0.1, 0.35]])
    U, w_case = (a.copy() for a in _gust_inputs(t, shifts, gusts, V, 6))
    assert U.shape[0] == t.size  # the third zone's support reaches the last step
    for b, g in enumerate(gusts):
        for z, s in enumerate(shifts[b]):
            w, r = _one_minus_cosine_and_rate(t - s, g.gradient_m, g.amplitude_mps, V)
            np.testing.assert_array_equal(U[:, 2 * z, b], w)
            np.testing.assert_array_equal(U[:, 2 * z + 1, b], r)
        np.testing.assert_array_equal(w_case[:, b],
                                      one_minus_cosine(t, g.gradient_m, g.amplitude_mps, V))
    assert np.any(U[-1] != 0)
    short = _gust_inputs(t, shifts[:1, :2], gusts[:1], V, 4)[0]
    assert short.shape[0] < t.size and not np.any(short[-1])  # one zero step after the last
    # a zone that acts nowhere: its inputs left zero, the others' unchanged, and the steps
    # held end after the last acting zone's support
    some, w_some = (a.copy() for a in _gust_inputs(t, shifts, gusts, V, 6,
                                                    np.array([True, True, False])))
    assert not np.any(some[:, 4:]) and some.shape[0] < t.size
    np.testing.assert_array_equal(some[:, :4], U[:some.shape[0], :4])
    assert not np.any(U[some.shape[0]:, :4])
    np.testing.assert_array_equal(w_some, w_case)


def test_state_space_batch_inputs_do_not_depend_on_the_batches_before_them(monkeypatch):
    """The inputs live in this thread's reused buffers, zeroed only where the last batch
    wrote: each batch's inputs and gust velocity are bit for bit those of a fresh process,
    whatever batches (other steps, windows, gust counts) came before it."""
    import threading

    from gustloads import buffers
    from gustloads.statespace import _gust_inputs

    V = 110.0
    batches = []
    for dt, nt, spec, x in ((1.3e-3, 700, ((9.0, 12.0), (30.0, -4.0), (40.0, 7.5)), 0.0),
                            (0.7e-3, 900, ((12.0, 3.0), (20.0, 5.0)), 0.02),
                            (2.1e-3, 400, ((50.0, 1.0),), -0.01),
                            (1.3e-3, 700, ((9.0, 12.0), (35.0, 2.0), (40.0, 7.5)), 0.03)):
        t = -0.05 + dt * np.arange(nt)
        gusts = [DiscreteGust(gradient_m=H, amplitude_mps=U) for H, U in spec]
        shifts = x + np.array([[0.0, 0.013, 0.2], [0.0, 0.05, 0.6], [0.01, 0.1, 0.35]])
        batches.append((t, shifts[:len(gusts)], gusts))
    fresh = []
    for t, shifts, gusts in batches:
        monkeypatch.setattr(buffers, "KEPT", threading.local())
        fresh.append([a.copy() for a in _gust_inputs(t, shifts, gusts, V, 6)])
    monkeypatch.setattr(buffers, "KEPT", threading.local())
    for _ in range(2):
        for (t, shifts, gusts), (U0, w0) in zip(batches, fresh):
            U, w_case = _gust_inputs(t, shifts, gusts, V, 6)
            np.testing.assert_array_equal(U, U0)
            np.testing.assert_array_equal(w_case, w0)
            assert not np.signbit(w_case[w0 == 0]).any()  # zeros are +0.0, as np.zeros
    # a batch stopped while writing (nothing recorded): the buffers all zeroed again
    for name in ("statespace_inputs", "statespace_gust"):
        getattr(buffers.KEPT, name)[...] = np.nan
        setattr(buffers.KEPT, name + "_zero", None)
    for k in (2, 0, 1):
        (t, shifts, gusts), (U0, w0) = batches[k], fresh[k]
        U, w_case = _gust_inputs(t, shifts, gusts, V, 6)
        np.testing.assert_array_equal(U, U0)
        np.testing.assert_array_equal(w_case, w0)
