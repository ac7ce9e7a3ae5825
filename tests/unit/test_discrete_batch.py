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
