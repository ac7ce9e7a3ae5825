"""solver.method and solver.continuous select the state-space, hybrid and Lyapunov paths."""

from pathlib import Path

import numpy as np
import pytest

from gustloads.builtin import load_builtin
from gustloads.deck import load_deck, parse_deck
from gustloads.runner import plan, run_job

METHOD_PEAK_TOL = 5e-3  # typical section: the rational fit is good to 2e-4
LYAPUNOV_RMS_TOL = 1e-2

DECK = """format: gustloads-deck/1
model: builtin:typical-section
flight: {mach: 0.0, tas_mps: 100.0, density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: [10.0, 30.0], amplitude_mps: 1.0, direction: both}
  - {kind: continuous, spectrum: dryden}
solver: {method: METHOD, continuous: CONT, psd_grid: {kind: log, fmin_hz: 0.0001, n: 3000}}
"""


def _run(method, cont):
    d = parse_deck(DECK.replace("METHOD", method).replace("CONT", cont))
    return [r for job in plan(d.cases) for r in run_job(job)]


def test_state_space_hybrid_and_lyapunov_agree_with_frequency_domain():
    ref = _run("frequency-domain", "psd")
    for method in ("state-space", "hybrid"):
        got = _run(method, "lyapunov")
        assert all(r.status == "ok" for r in got)
        assert any(method in w for w in got[0].warnings)
        scale = np.max([np.abs(r.peak_max[:3]) for r in ref[:4]], axis=0)
        for a, b in zip(got[:4], ref[:4]):
            for x, y in ((a.peak_max, b.peak_max), (a.peak_min, b.peak_min)):
                # near-zero extremes (a down gust's maximum) are ringing, not loads
                big = np.abs(y[:3]) > 0.05 * scale
                np.testing.assert_allclose(x[:3][big], y[:3][big], rtol=METHOD_PEAK_TOL)
        np.testing.assert_allclose(got[4].rms[:3], ref[4].rms[:3], rtol=LYAPUNOV_RMS_TOL)
        assert got[4].rms[3] == np.float64(1.0) or abs(got[4].rms[3] - 1.0) < 1e-6


TABLE1_TOL = 1e-2
"""GTA, seed Table 1: state-space and hybrid peaks, Lyapunov rms vs frequency domain (1 %)."""
CORRELATION_TOL = 1e-2
"""Correlation coefficient of two outputs, Lyapunov vs PSD (absolute)."""
DECKS = Path(__file__).resolve().parents[2] / "decks"
WIDE_GRID = "{kind: log, fmin_hz: 0.001, fmax_hz: 2000.0, n: 12000}"


def _gta(tmp_path, deck, method, cont="psd", wide=False):
    text = (DECKS / deck).read_text().replace(
        "solver:\n", f"solver:\n  method: {method}\n  continuous: {cont}\n", 1)
    if wide:  # Lyapunov integrates all frequencies: the reference covers them too
        head, _, tail = text.partition("  psd_grid:")
        text = head + f"  psd_grid: {WIDE_GRID}\n" + tail.partition("\n")[2]
    (tmp_path / "include").mkdir(exist_ok=True)
    (tmp_path / "include" / "gta_controls.yaml").write_text(
        (DECKS / "include" / "gta_controls.yaml").read_text())
    f = tmp_path / f"{method}_{cont}_{deck}"
    f.write_text(text)
    d = load_deck(f)
    return {job.cases[0].control: run_job(job)[0] for job in plan(d.cases, d.control_laws)}


@pytest.mark.slow  # ~12 s; the fast tier keeps test_state_space_hybrid_and_lyapunov_agree_...
def test_gta_table_1_methods_agree_within_one_percent(tmp_path):
    """benchmarks/compare_methods.py, as a test: open loop and the Eq. (48) law."""
    fd = _gta(tmp_path, "gta_discrete.yaml", "frequency-domain")
    names = load_builtin("gta").outputs.names
    j = names.index("wingtip_acc")

    def peak(r):
        return max(r.peak_max[j], -r.peak_min[j])

    for method in ("state-space", "hybrid"):
        got = _gta(tmp_path, "gta_discrete.yaml", method)
        for law in ("open-loop", "eq48"):
            assert got[law].status == "ok" and got[law].n_frf == (method == "hybrid")
            assert abs(peak(got[law]) / peak(fd[law]) - 1) < TABLE1_TOL, (method, law)
    psd = _gta(tmp_path, "gta_continuous.yaml", "frequency-domain", wide=True)
    lyap = _gta(tmp_path, "gta_continuous.yaml", "frequency-domain", "lyapunov")
    k = names.index("root_bending")
    for law in ("open-loop", "eq48"):
        assert abs(lyap[law].rms[j] / psd[law].rms[j] - 1) < TABLE1_TOL, law
        # correlated loads: the two covariances agree (Lyapunov C X C^T vs the PSD integral)
        rho = [c.covariance[j, k] / np.sqrt(c.covariance[j, j] * c.covariance[k, k])
               for c in (psd[law], lyap[law])]
        assert abs(rho[0] - rho[1]) < CORRELATION_TOL, (law, rho)


def test_state_space_time_history_is_its_own(tmp_path):
    """--keep-time with method state-space stores the simulated history, not a transform."""
    d = parse_deck(DECK.replace("METHOD", "state-space").replace("CONT", "psd")
                   + "timeseries: {cases: [\"*\"]}\n")
    res = [r for job in plan(d.cases) for r in run_job(job)]
    up, down = res[0], res[1]
    ts = up.timeseries
    assert ts is not None and ts["kind"] == "time"
    dt = np.diff(ts["x"])
    np.testing.assert_allclose(dt, dt[0], rtol=1e-9)
    k = int(np.argmax(ts["y"][:, 0]))
    assert ts["y"][k, 0] == pytest.approx(up.peak_max[0], rel=1e-3)
    np.testing.assert_array_equal(down.timeseries["y"], -ts["y"])
    assert up.n_frf == 0  # no frequency-domain solve behind it


def test_deck_rfa_overrides_reach_the_fit():
    text = DECK.replace("METHOD", "state-space").replace("CONT", "psd").replace(
        "solver: {", "solver: {rfa: {form: minimum-state, n_lags: 4, k_corner: null}, ")
    d = parse_deck(text)
    assert d.cases[0].solver.rfa == (("form", "minimum-state"), ("k_corner", None),
                                     ("n_lags", 4))
    got = [r for job in plan(d.cases) for r in run_job(job)]
    ref = _run("frequency-domain", "psd")
    fits = {w for r in got for w in r.warnings if "rational fit error" in w}
    default = {w for r in _run("state-space", "psd") for w in r.warnings
               if "rational fit error" in w}
    assert fits and fits != default  # another approximation was fitted
    np.testing.assert_allclose(got[0].peak_max[:3], ref[0].peak_max[:3], rtol=METHOD_PEAK_TOL)


def test_an_unconverged_or_unconstrained_fit_is_never_silent():
    """A minimum-state fit stopped at its iteration limit warns in every case it solves."""
    from dataclasses import replace

    from gustloads.runner.methods import fit_warnings, rational_fit
    from gustloads.warnsummary import kinds_of

    d = parse_deck(DECK.replace("METHOD", "state-space").replace("CONT", "lyapunov"))
    capped = (("form", "minimum-state"), ("max_iter", 1))
    cases = [replace(c, solver=replace(c.solver, rfa=capped)) for c in d.cases]
    fit = rational_fit(cases[0])
    assert not fit.converged and fit.n_iterations == 1
    got = [r for job in plan(cases) for r in run_job(job)]
    assert all(r.status == "ok" for r in got)
    for r in got:  # discrete (state-space) and continuous (Lyapunov) alike
        assert any("rational fit (minimum-state) not converged after 1 iterations" in w
                   for w in r.warnings), r.warnings
        # a warning run --strict counts, beside the informational method label
        assert {"method", "rational-fit"} <= set(kinds_of("\n".join(r.warnings)))
    # the runner's own Roger fit converges and meets its constraints: nothing to say
    assert fit_warnings(rational_fit(d.cases[0])) == ()
    assert fit_warnings(replace(fit, converged=True, constraint_residual=1e-6)) == (
        "rational fit (minimum-state): exact-fit constraints met only to 1.0e-06 "
        "(relative; expected <= 1e-08)",)
