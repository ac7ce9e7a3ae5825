"""Plots of the typical-section example: every kind renders; recomputed data match the file."""

from __future__ import annotations

import sys
from pathlib import Path

import click
import numpy as np
import pytest
from click.testing import CliRunner

pytest.importorskip("matplotlib")

from gustloads import plots  # noqa: E402
from gustloads.cli.plot import plot_cmd  # noqa: E402
from gustloads.errors import GustloadsError, ResultsError  # noqa: E402
from gustloads.results import read_results  # noqa: E402
from gustloads.stats import output_covariance  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
DECK = ROOT / "decks" / "typical_section.yaml"
PNG = b"\x89PNG\r\n\x1a\n"
PSD_VARIANCE_RTOL = 1e-12
"""The kept PSD, integrated again, against the covariance of the same solve."""


@pytest.fixture(scope="module")
def results_file(tmp_path_factory):
    from gustloads.cli import cli

    out = tmp_path_factory.mktemp("run") / "out.h5"
    res = CliRunner().invoke(cli, ["run", str(DECK), "-o", str(out), "-q"])
    assert res.exit_code == 0, res.output
    return out


def _ids(path):
    r = read_results(path)
    kind = r.cases["gust_kind"]
    return list(r.cases["id"][kind == "discrete"]), list(r.cases["id"][kind == "continuous"])


def _assert_png(path: Path):
    data = path.read_bytes()
    assert data[:8] == PNG and len(data) > 10_000


@pytest.mark.parametrize("kind", plots.KINDS)
def test_each_kind_renders_png(tmp_path, results_file, kind):
    out = tmp_path / f"{kind}.png"
    kw = {"outputs": ["lift", "moment_ea"]} if kind == "potato" else {}
    assert plots.plot(results_file, out, kind, **kw) == out
    _assert_png(out)


def test_a_failed_write_leaves_the_old_plot(tmp_path, results_file, monkeypatch):
    """A plot is written beside its target and renamed: a disk that refuses mid-write
    leaves the previous file whole and no temporary behind."""
    import errno

    from matplotlib.figure import Figure

    out = tmp_path / "time.png"
    assert plots.plot(results_file, out, "time") == out
    before = out.read_bytes()

    def torn(self, fname, **kw):
        Path(fname).write_bytes(PNG)  # half a file, then the disk is full
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", torn)
    with pytest.raises(GustloadsError, match=r"time\.png: cannot write the plot .*No space"):
        plots.plot(results_file, out, "time")
    assert out.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["time.png"]


def test_selected_cases_outputs_and_pdf(tmp_path, results_file):
    disc, cont = _ids(results_file)
    out = plots.plot_time(results_file, tmp_path / "t.pdf", cases=[disc[1]],
                          outputs=["plunge_acc"])
    assert out.read_bytes()[:5] == b"%PDF-"
    _assert_png(plots.plot_psd(results_file, tmp_path / "p.png", cases=cont, outputs=["lift"]))
    _assert_png(plots.plot_envelope(results_file, tmp_path / "e.png", outputs=["lift"]))
    _assert_png(plots.plot_potato(results_file, tmp_path / "k.png",
                                  outputs=["lift", "plunge_acc"], cases=disc + cont,
                                  n_sigma=3.0))
    _assert_png(plots.plot_spiral("builtin:typical-section-flap", tmp_path / "s.png",
                                  mode="alpha", x0=-5.0))


def test_time_histories_reproduce_the_stored_peaks(results_file):
    r = read_results(results_file)
    disc, _ = _ids(results_file)
    th = plots.time_histories(results_file, disc)
    for cid, (t, y) in th.items():
        i = list(r.cases["id"]).index(cid)
        # the file's peaks are refined between samples, the samples bracket them from below
        assert np.allclose(y.max(axis=0)[:3], r.results["peak_max"][i, :3], rtol=2e-4)
        assert np.allclose(y.min(axis=0)[:3], r.results["peak_min"][i, :3], rtol=2e-4,
                           atol=1e-3)
        assert t[0] < 0 < t[-1]


def test_covariance_diagonal_is_rms_squared(results_file):
    r = read_results(results_file)
    _, cont = _ids(results_file)
    solved = plots.solved_cases(results_file, cont)[cont[0]]
    f, psd = solved.timeseries["x"], solved.timeseries["y"]  # one-sided, per Hz
    cov = solved.covariance
    i = list(r.cases["id"]).index(cont[0])
    assert np.array_equal(cov, r.covariance_of(i))
    # the kept PSD integrates to the variances (trapezoid rule on the case's own grid)
    w = 2 * np.pi * f
    H_phi = output_covariance(w, np.sqrt(psd / (2 * np.pi)), np.ones_like(w))
    assert np.allclose(np.diag(H_phi)[:3], np.diag(cov)[:3], rtol=PSD_VARIANCE_RTOL)
    assert np.allclose(cov, cov.T)
    e = plots._ellipse(cov[:2, :2], 1.0)
    assert np.allclose(np.abs(e).max(axis=0), np.sqrt(np.diag(cov)[:2]), rtol=1e-3)


def _with_solver(tmp_path, solver: str) -> Path:
    deck = tmp_path / "deck.yaml"
    deck.write_text(DECK.read_text() + f"solver: {solver}\n")
    return deck


@pytest.mark.parametrize("solver", [
    "{}",                                                   # frequency domain, PSD
    "{method: state-space, continuous: lyapunov}",          # time simulation, Lyapunov
    "{method: hybrid}",
])
def test_plotted_values_are_the_files_to_the_last_digit(tmp_path, solver):
    """Plots solve again through runner.run_job: every method gives the file's numbers."""
    from gustloads.cli import cli

    out = tmp_path / "out.h5"
    res = CliRunner().invoke(cli, ["run", str(_with_solver(tmp_path, solver)), "-o", str(out),
                                   "-q"])
    assert res.exit_code == 0, res.output
    r = read_results(out)
    ids = list(r.cases["id"])
    solved = plots.solved_cases(out, ids)
    for cid, s in solved.items():
        i = ids.index(cid)
        for name in ("peak_max", "peak_min", "t_peak_max", "t_peak_min", "rms", "a_bar", "n0",
                     "limit_max", "limit_min"):
            assert np.array_equal(getattr(s, name), r.results[name][i], equal_nan=True), \
                (cid, name)
        if s.covariance is not None:
            assert np.array_equal(s.covariance, r.covariance_of(i))
    disc, _ = _ids(out)
    for cid, (_t, y) in plots.time_histories(out, disc).items():
        i = ids.index(cid)
        # the samples of the plotted curve bracket the file's refined peak from below
        assert np.all(y.max(axis=0)[:3] <= r.results["peak_max"][i, :3] + 1e-12)
        assert np.allclose(y.max(axis=0)[:3], r.results["peak_max"][i, :3], rtol=2e-3)
    _assert_png(plots.plot_time(out, tmp_path / "t.png"))


def test_selection_errors(tmp_path, results_file):
    disc, cont = _ids(results_file)
    with pytest.raises(ResultsError, match="no case 'nope'"):
        plots.plot_time(results_file, tmp_path / "x.png", cases=["nope"])
    with pytest.raises(ResultsError, match="is a continuous gust case; this plot needs discrete"):
        plots.plot_time(results_file, tmp_path / "x.png", cases=cont)
    with pytest.raises(ResultsError, match="no output 'torque'"):
        plots.plot_time(results_file, tmp_path / "x.png", outputs=["torque"])
    with pytest.raises(ResultsError, match="exactly two outputs"):
        plots.plot_potato(results_file, tmp_path / "x.png", outputs=["lift"])
    with pytest.raises(GustloadsError, match=r"x\.jpg: unknown plot format"):
        plots.plot_time(results_file, tmp_path / "x.jpg")
    with pytest.raises(GustloadsError, match="no mode 'twist'"):
        plots.plot_spiral("builtin:typical-section", tmp_path / "x.png", mode="twist")
    assert not list(tmp_path.iterdir())


def test_missing_matplotlib_is_a_clear_error(tmp_path, results_file, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)  # import now fails
    with pytest.raises(GustloadsError, match="pip install matplotlib"):
        plots.plot_envelope(results_file, tmp_path / "e.png")


def test_cli_plot(tmp_path, results_file):
    g = click.Group()
    g.add_command(plot_cmd)
    runner = CliRunner()
    disc, _ = _ids(results_file)
    out = tmp_path / "t.png"
    res = runner.invoke(g, ["plot", str(results_file), "--kind", "time", "--case", disc[0],
                            "--output", "lift", "--output", "plunge_acc", "-o", str(out)])
    assert res.exit_code == 0, res.output
    _assert_png(out)
    out = tmp_path / "s.png"
    res = runner.invoke(g, ["plot", "builtin:typical-section", "--kind", "spiral", "--mode", "h",
                            "--x0", "-3", "-o", str(out)])
    assert res.exit_code == 0, res.output
    _assert_png(out)
    res = runner.invoke(g, ["plot", str(results_file), "--kind", "potato", "--output", "lift",
                            "-o", str(tmp_path / "p.png")])
    assert isinstance(res.exception, ResultsError)

    # --case takes globs on the command line too (issue 17)
    out = tmp_path / "g.png"
    res = runner.invoke(g, ["plot", str(results_file), "--kind", "time", "--case", "*dH*",
                            "--output", "lift", "-o", str(out)])
    assert res.exit_code == 0, res.output
    _assert_png(out)
    res = runner.invoke(g, ["plot", str(results_file), "--kind", "time", "--case", "*nomatch*",
                            "-o", str(tmp_path / "n.png")])
    assert isinstance(res.exception, ResultsError)
    assert str(res.exception) == f"{results_file}: no ok discrete case matches '*nomatch*'"


def test_case_globs_select_the_ok_cases_of_the_needed_kind(tmp_path, results_file):
    disc, cont = _ids(results_file)
    run = plots._load_run(results_file)
    assert plots._pick_cases(run, ["*"], "discrete") == disc  # the continuous case left out
    assert plots._pick_cases(run, ["*dH25*"], "discrete") == [d for d in disc if "dH25" in d]
    assert plots._pick_cases(run, ["*vk*"], "continuous") == cont
    with pytest.raises(ResultsError, match="no ok discrete case matches"):
        plots._pick_cases(run, ["*vk*"], "discrete")
    res = CliRunner().invoke(plot_cmd, [str(results_file), "--kind", "time", "--case",
                                        "*dH1*", "-o", str(tmp_path / "g.png")])
    assert res.exit_code == 0, res.output
    _assert_png(tmp_path / "g.png")
