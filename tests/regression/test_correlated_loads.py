"""Correlated loads of discrete cases, from the frequency-domain pass, against the kept time
histories of the same cases (typical section and GTA, up and down gusts, closed loop)."""

import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from gustloads.correlated import sample_at
from gustloads.results import read_results

ROOT = Path(__file__).resolve().parents[2]
KEPT_HISTORY_RTOL = 1e-9
"""Correlated values against a kept time history at the same (stored) peak instants, relative
to each output's largest |value| in the history (a correlated value may be near zero); issue
16's figure. The kept history is read exactly (its own Fourier series, :func:`_exact_at`); the
stored values come from the 2x transform's interpolant, within about 2e-12
(:data:`gustloads.stats.KERNEL_HALF_WIDTH`)."""
KEPT_OVERSAMPLE = 8
"""Kept histories are 8x oversampled (:data:`gustloads.solver.OVERSAMPLE`): no harmonic at or
above nt / (2 * 8) beyond round-off."""
BAND_EDGE_RTOL = 1e-12
"""Largest Fourier coefficient of a kept history above its band, over its largest one."""

GTA_DECK = """\
format: gustloads-deck/1
name: gta-correlated
include: gta_controls.yaml
model: builtin:gta
one_g: {root_shear: 18000.0, root_bending: 68000.0}
add_1g: true
control: [open-loop, eq48]
flight:
  altitude_ft: 0
  eas_kt: 200
  aero_mach: 0.3
  mach_tolerance: 0.01
gusts:
  - kind: discrete
    gradient_ft: [30, 150, 350]
    amplitude_fps: 40.0
    direction: both
    x0_m: 6.9
  - kind: continuous
    spectrum: von-karman
    scale_ft: 2500.0
    sigma_fps: 30.0
solver:
  extrapolation: hold
  psd_grid: {kind: log, fmin_hz: 0.001, fmax_hz: 50.0, n: 400}
"""


def gl(*args):
    return subprocess.run([sys.executable, "-m", "gustloads.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def _kept(path):
    out = {}
    with h5py.File(path, "r") as f:
        for g in f["timeseries"].values():
            if g.attrs["kind"] == "time":
                out[int(g.name.rsplit("/", 1)[1])] = (g["t"][()], g["y"][()])
    return out


def _exact_at(t, y, tp):
    """A kept frequency-domain history (one period, band-limited) at instants tp, exactly.

    Its own Fourier series: the rfft of the period, summed at each instant (no kernel, no
    interpolation error); checks first that the history has no content above its band.
    """
    nt = t.size
    T = nt * (t[1] - t[0])
    c = np.fft.rfft(y, axis=0)  # (nt // 2 + 1, ny)
    band = nt // (2 * KEPT_OVERSAMPLE)
    assert np.abs(c[band:]).max() <= BAND_EDGE_RTOL * np.abs(c).max()
    k = np.arange(band)
    tau = np.where(np.isfinite(tp), tp - t[0], 0.0)
    z = np.exp(2j * np.pi * np.outer(tau, k) / T)  # (m, band)
    return (2.0 * (z @ c[:band]).real - c[0].real) / nt


def _check_against_histories(path, read_at=_exact_at):
    """``read_at(t, y, instants)``: the kept history's exact Fourier series, or ``sample_at``
    (the parabola the state-space methods' correlated values use)."""
    r = read_results(path)
    kept = _kept(path)
    disc = np.flatnonzero(r.cases["gust_kind"] == "discrete")
    assert disc.size and set(disc) == set(kept)
    np.testing.assert_array_equal(r.correlated_index, disc)
    for i in disc:
        t, y = kept[i]
        mx, mn = r.correlated_of(i)
        scale = np.max(np.abs(y), axis=0)
        for stored, tkey, pkey in ((mx, "t_peak_max", "peak_max"), (mn, "t_peak_min",
                                                                   "peak_min")):
            tp = r.results[tkey][i]
            good = np.isfinite(tp)
            read = read_at(t, y, tp)
            np.testing.assert_allclose(stored[good], read[good], rtol=0,
                                       atol=KEPT_HISTORY_RTOL * scale.max())
            err = np.abs(stored[good] - read[good]) / np.maximum(scale, 1e-300)
            assert np.all(err <= KEPT_HISTORY_RTOL)
            # row j, column j is the output's own peak
            np.testing.assert_allclose(np.diag(stored)[good], r.results[pkey][i][good],
                                       rtol=KEPT_HISTORY_RTOL)
    return r


def test_typical_section_correlated_equal_kept_history(tmp_path):
    out = tmp_path / "ts.h5"
    p = gl("run", ROOT / "decks" / "typical_section.yaml", "-o", out, "--keep-time", "*")
    assert p.returncode == 0, p.stderr
    r = _check_against_histories(out)
    assert r.correlated_max.shape == (2, 4, 4)


@pytest.fixture(scope="module")
def gta_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("gta_corr")
    shutil.copy(ROOT / "decks" / "include" / "gta_controls.yaml", d)
    deck = d / "deck.yaml"
    deck.write_text(GTA_DECK)
    out = d / "gta.h5"
    p = gl("run", deck, "-o", out, "--keep-time", "*")
    assert p.returncode == 0, p.stderr
    return out


def test_gta_correlated_equal_kept_history_up_and_down_closed_loop(gta_run):
    r = _check_against_histories(gta_run)
    ids = list(r.cases["id"])
    amp = r.cases["gust_amplitude_mps"]
    up = [i for i in range(len(ids)) if r.cases["gust_kind"][i] == "discrete" and amp[i] > 0]
    assert len(up) == 6  # 2 control laws x 3 gradients
    for i in up:
        j = ids.index(ids[i].replace("-U+", "-U-"))
        mx_u, mn_u = r.correlated_of(i)
        mx_d, mn_d = r.correlated_of(j)
        np.testing.assert_array_equal(mx_d, -mn_u)
        np.testing.assert_array_equal(mn_d, -mx_u)


@pytest.mark.parametrize("method", ["state-space", "hybrid"])
def test_state_space_methods_correlated_equal_kept_history(tmp_path, method):
    deck = tmp_path / "d.yaml"
    deck.write_text(f"""format: gustloads-deck/1
model: builtin:typical-section
flight: {{mach: 0.0, tas_mps: 100.0, density_kgm3: 1.225}}
gusts:
  - {{kind: discrete, gradient_m: [10.0, 25.0], amplitude_mps: 1.0, direction: both}}
solver: {{method: {method}}}
""")
    out = tmp_path / "ss.h5"
    p = gl("run", deck, "-o", out, "--keep-time", "*")
    assert p.returncode == 0, p.stderr
    r = _check_against_histories(out, read_at=sample_at)
    assert np.isfinite(r.correlated_max).all()


def test_older_file_without_correlated_falls_back_to_kept_histories(tmp_path):
    from gustloads.postprocess import envelope

    out = tmp_path / "ts.h5"
    p = gl("run", ROOT / "decks" / "typical_section.yaml", "-o", out, "--keep-time", "*")
    assert p.returncode == 0, p.stderr
    new = envelope(out)
    old = tmp_path / "old.h5"
    shutil.copy(out, old)
    with h5py.File(old, "r+") as f:
        del f["correlated"]  # as written before correlated loads were stored
        # such a file was sealed without /correlated: reseal, as its run did
        from gustloads.results import content_checksum
        f.attrs["content_sha256"] = content_checksum(f)
    back = envelope(old)
    for a, b in ((new.max_correlated, back.max_correlated),
                 (new.min_correlated, back.min_correlated)):
        np.testing.assert_allclose(b, a, rtol=KEPT_HISTORY_RTOL, atol=0)
