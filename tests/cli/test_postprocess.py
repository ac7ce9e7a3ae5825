"""expand, envelope, diff, and failure isolation across mass cases."""

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from gustloads.builtin.typical_section import TypicalSectionParams, make_model
from gustloads.jobs import CASE_ROW_COLUMNS
from gustloads.model import Structure
from gustloads.model.hdf5 import write_model
from gustloads.results import read_results

DECK = """format: gustloads-deck/1
name: masses
models:
  nominal: nominal.h5
  stiff: stiff.h5
  missing: no_such_model.h5
model: [nominal, stiff, missing]
one_g: {lift: 700.0}
add_1g: true
flight:
  mach: 0.0
  tas_mps: [80.0, 100.0]
  density_kgm3: 1.225
gusts:
  - kind: discrete
    gradient_m: [10.0, 30.0]
    amplitude_mps: 3.0
    direction: both
  - kind: continuous
    spectrum: von-karman
    sigma_mps: 2.0
solver:
  psd_grid: {kind: log, fmin_hz: 0.001, n: 300}
"""


def gl(*args):
    return subprocess.run([sys.executable, "-m", "gustloads.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def _models(tmp_path, stiffen=1.0):
    m = make_model(TypicalSectionParams())
    write_model(m, tmp_path / "nominal.h5")
    st = m.structure
    stiff = replace(m, structure=Structure(st.M_hh, st.B_hh, st.K_hh * stiffen, st.mode_names))
    write_model(stiff, tmp_path / "stiff.h5")


def test_failing_mass_case_is_recorded_and_the_rest_complete(tmp_path):
    _models(tmp_path, stiffen=1.2)
    deck = tmp_path / "d.yaml"
    deck.write_text(DECK)
    out = tmp_path / "out.h5"
    r = gl("run", deck, "-o", out)
    assert r.returncode == 3, r.stderr  # some cases failed
    res = read_results(out)
    names = list(res.cases["model_name"])
    status = list(res.cases["status"])
    assert len(status) == 3 * 2 * 5
    assert all(s == "ok" for s, n in zip(status, names) if n != "missing")
    bad = [e for e, n in zip(res.cases["error"], names) if n == "missing"]
    assert len(bad) == 10 and all("no_such_model.h5" in str(e) for e in bad)
    # total loads include the 1-g lift
    i = res.output_names.index("lift")
    ok = np.array(status) == "ok"
    np.testing.assert_allclose(res.results["limit_max"][ok, i] - res.results["p_1g"][ok, i],
                               np.where(np.isnan(res.results["peak_max"][ok, i]),
                                        res.results["rms"][ok, i],
                                        res.results["peak_max"][ok, i]))
    env = gl("envelope", out, "--csv", tmp_path / "env.csv", "--store")
    assert env.returncode == 0 and "lift" in env.stdout
    assert (tmp_path / "env.csv").read_text().startswith(
        "direction,output,unit,side,case_id,gust_kind,total,incremental,p_1g")
    import h5py

    with h5py.File(out, "r") as f:
        vmax = f["envelope"]["max"][i]
    assert vmax == np.nanmax(np.where(ok, res.results["limit_max"][:, i], np.nan))


def test_diff_self_is_clean_and_a_perturbed_model_is_reported(tmp_path):
    _models(tmp_path)
    deck = tmp_path / "d.yaml"
    deck.write_text(DECK.replace("  missing: no_such_model.h5\n", "").replace(
        "[nominal, stiff, missing]", "[nominal, stiff]"))
    a = tmp_path / "a.h5"
    assert gl("run", deck, "-o", a, "-q").returncode == 0
    same = gl("diff", a, a)
    assert same.returncode == 0 and "no differences" in same.stdout
    # perturb the 'stiff' mass case by 1 % and rerun
    _models(tmp_path, stiffen=1.01)
    b = tmp_path / "b.h5"
    assert gl("run", deck, "-o", b, "-q").returncode == 0
    d = gl("diff", a, b, "--rtol", "1e-6")
    assert d.returncode == 1
    assert "stiff/" in d.stdout and "nominal/" not in d.stdout
    assert "peak_max" in d.stdout
    # the outputs that moved come first, largest relative change first; the gust itself
    # (the same 1-cos and turbulence) did not move and comes last
    lines = d.stdout.splitlines()
    head = lines.index(next(x for x in lines if x.startswith("outputs, largest")))
    rows = [x.split() for x in lines[head + 2:head + 6]]
    assert [r[0] for r in rows][-1] == "gust_velocity" and float(rows[-1][1]) == 0.0
    rel = [float(r[1]) for r in rows[:3]]
    assert rel == sorted(rel, reverse=True) and rel[-1] > 1e-6
    assert all(int(r[3]) > 0 for r in rows[:3])
    # the values beyond tolerance follow, sorted by relative change
    vals = [float(x.split()[1]) for x in lines if x.startswith("  rel ")]
    assert vals and vals == sorted(vals, reverse=True)
    assert "(20 of " in d.stdout and "--all" in d.stdout
    every = gl("diff", a, b, "--rtol", "1e-6", "--all")
    n = int(every.stdout.splitlines()[-1].split()[0])
    # every value beyond tolerance is listed; the rest of the count is the provenance: the
    # stiffened model file's sha256, in the model and in the recorded inputs
    prov = next(x for x in every.stdout.splitlines() if x.startswith("provenance (root"))
    assert prov.startswith("provenance (root attributes): 2 (") and "model_sha256" in prov
    assert "inputs" in prov
    assert sum(x.startswith("  rel ") for x in every.stdout.splitlines()) == n - 2


def test_expand_formats(tmp_path):
    _models(tmp_path)
    deck = tmp_path / "d.yaml"
    deck.write_text(DECK)
    assert gl("expand", deck, "--format", "count").stdout.strip() == "30"
    csv = gl("expand", deck, "--format", "csv").stdout.splitlines()
    assert csv[0] == ",".join(["index", *CASE_ROW_COLUMNS]) and len(csv) == 31


def test_envelope_correlated_values_from_kept_time_histories(tmp_path):
    import h5py

    deck = tmp_path / "d.yaml"
    deck.write_text("""format: gustloads-deck/1
model: builtin:typical-section
flight: {mach: 0.0, tas_mps: [80.0, 100.0], density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: [10.0, 25.0], amplitude_mps: 1.0, direction: both}
""")
    out = tmp_path / "out.h5"
    r = gl("run", deck, "-o", out, "-q", "--keep-time", "*")
    assert r.returncode == 0, r.stderr
    assert gl("envelope", out, "--store").returncode == 0
    res = read_results(out)
    ids = list(res.cases["id"])
    with h5py.File(out, "r") as f:
        corr = f["envelope"]["max_correlated"][()]
        cases = [c.decode() for c in f["envelope"]["max_case"][()]]
    for i, name in enumerate(res.output_names[:3]):
        k = ids.index(cases[i])
        # the critical output's own value at its peak instant is its peak
        np.testing.assert_allclose(corr[i, i], res.results["peak_max"][k, i], rtol=1e-12)
        assert np.all(np.isfinite(corr[i])), name


def test_envelope_correlated_values_of_continuous_cases_from_the_covariance(tmp_path):
    import h5py

    deck = tmp_path / "d.yaml"
    deck.write_text("""format: gustloads-deck/1
model: builtin:typical-section
flight: {mach: 0.0, tas_mps: [80.0, 100.0], density_kgm3: 1.225}
gusts:
  - {kind: continuous, spectrum: von-karman, scale_m: 762.0, sigma_mps: 10.0}
""")
    out = tmp_path / "out.h5"
    assert gl("run", deck, "-o", out, "-q").returncode == 0
    assert gl("envelope", out, "--store").returncode == 0
    res = read_results(out)
    ids = list(res.cases["id"])
    with h5py.File(out, "r") as f:
        hi = f["envelope"]["max_correlated"][()]
        lo = f["envelope"]["min_correlated"][()]
        cases = [c.decode() for c in f["envelope"]["max_case"][()]]
    for j in range(3):
        k = ids.index(cases[j])
        cov = res.covariance_of(k)
        np.testing.assert_allclose(hi[j, j], res.results["rms"][k, j], rtol=1e-12)  # +sigma_j
        np.testing.assert_allclose(hi[j], cov[:, j] / np.sqrt(cov[j, j]), rtol=1e-12)
        rho = hi[j] / np.sqrt(np.diag(cov))
        assert np.all(np.abs(rho[:3]) <= 1 + 1e-12)  # a correlation coefficient
    np.testing.assert_array_equal(np.abs(lo[:3]), np.abs(hi[:3]))


@pytest.mark.slow  # an interrupted run and its resume (10 s at load 11)
def test_envelope_states_missing_cases_and_refuses_an_unfinished_run(tmp_path, capsys,
                                                                     monkeypatch):
    """The envelope of a .partial reported extremes 11 % low with no word that cases were
    missing (issue 20): it is refused unless --partial, and every envelope says how many
    cases have no load (pending, failed, unstable)."""
    from cli_in_process import cli_in_process

    from gustloads.runner import pipeline

    _models(tmp_path)
    deck = tmp_path / "d.yaml"
    deck.write_text(DECK)  # the 'missing' mass case fails its 10 cases
    out = tmp_path / "out.h5"
    real = pipeline.run_cases

    def first_batch_only(*a, **kw):
        for i, batch in enumerate(real(*a, **kw)):
            if i == 1:
                raise KeyboardInterrupt
            yield batch

    monkeypatch.setattr(pipeline, "run_cases", first_batch_only)
    assert cli_in_process(capsys, "run", deck, "-o", out, "-q")[0] == 130
    monkeypatch.setattr(pipeline, "run_cases", real)
    partial = f"{out}.partial"
    r = read_results(partial)
    status = np.asarray(r.cases["status"]).astype(str)
    n, pending = r.n_cases, int(np.sum(status == "pending"))
    assert 0 < pending < n
    code, text, err = cli_in_process(capsys, "envelope", partial)
    assert code == 2 and err.count("\n") == 1 and text == ""
    assert f"the run is not complete ({pending} of {n} cases pending)" in err
    assert "--partial" in err and "--resume" in err
    code, text, err = cli_in_process(capsys, "envelope", partial, "--partial")
    failed = int(np.sum(status == "failed"))
    assert code == 0 and text
    assert (f"warning: {pending + failed} of {n} cases have no load (pending {pending}, "
            f"failed {failed}, unstable 0)") in err
    code, text, _ = cli_in_process(capsys, "envelope", partial, "--partial", "--json", "-")
    doc = json.loads(text)
    assert doc["complete"] is False and doc["cases"] == {
        "ok": n - pending - failed, "pending": pending, "failed": failed, "unstable": 0}
    code, _, err = cli_in_process(capsys, "envelope", partial, "--partial", "--store")
    assert code == 2 and "/envelope is stored only in a finished file" in err
    # the finished run: no pending case, the failed ones still said
    assert cli_in_process(capsys, "run", deck, "-o", out, "-q", "--resume")[0] == 3
    code, text, err = cli_in_process(capsys, "envelope", out)
    assert code == 0 and "warning: 10 of 30 cases have no load (pending 0, failed 10, " \
                         "unstable 0)" in err
    assert "envelope over 20 ok cases" in text
