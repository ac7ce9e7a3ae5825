"""envelope (read-only unless --store, table / CSV / JSON with correlated loads), run
--correlated critical, and report, through the command line."""

import csv
import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gustloads.results import read_results

ROOT = Path(__file__).resolve().parents[2]
DECK = """\
format: gustloads-deck/1
model: builtin:typical-section
one_g: {lift: 500.0}
add_1g: true
flight: {mach: 0.0, tas_mps: [80.0, 100.0], density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: [10.0, 25.0], amplitude_mps: 1.0, direction: both}
  - {kind: continuous, spectrum: von-karman, scale_m: 762.0, sigma_mps: 1.0}
"""


def gl(*args):
    return subprocess.run([sys.executable, "-m", "gustloads.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    d = tmp_path_factory.mktemp("loads_cli")
    (d / "d.yaml").write_text(DECK)
    out = d / "out.h5"
    p = gl("run", d / "d.yaml", "-o", out, "-q")
    assert p.returncode == 0, p.stderr
    return out


def test_envelope_is_read_only_unless_told_to_store(results, tmp_path):
    f = tmp_path / "r.h5"
    f.write_bytes(results.read_bytes())
    before = sha(f)
    p = gl("envelope", f, "--csv", tmp_path / "e.csv", "--json", tmp_path / "e.json")
    assert p.returncode == 0, p.stderr
    assert sha(f) == before  # byte-identical
    assert "total = incremental + 1-g load" in p.stdout and "lift incr." in p.stdout
    p = gl("envelope", f, "--store")
    assert p.returncode == 0, p.stderr
    assert sha(f) != before
    v = gl("info", f, "--verify")
    assert v.returncode == 0 and "checksum ok" in v.stdout, v.stdout
    # the stored envelope is covered: changing it breaks the checksum
    import h5py

    with h5py.File(f, "r+") as h:
        h["envelope"]["max"][0] += 1.0
    assert gl("info", f, "--verify").returncode == 1


def test_envelope_csv_and_json_rows(results, tmp_path):
    p = gl("envelope", results, "--csv", tmp_path / "e.csv", "--json", tmp_path / "e.json")
    assert p.returncode == 0, p.stderr
    r = read_results(results)
    rows = list(csv.DictReader((tmp_path / "e.csv").open()))
    ny = len(r.output_names)
    assert len(rows) == 2 * ny  # one row per critical case and output (max, min)
    for name in r.output_names:
        unit = r.output_units[r.output_names.index(name)]
        assert f"{name} incremental [{unit}]" in rows[0] and f"{name} total [{unit}]" in rows[0]
    lift = next(x for x in rows if x["output"] == "lift" and x["side"] == "max")
    i = list(r.cases["id"]).index(lift["case_id"])
    assert float(lift["total"]) == r.results["limit_max"][i, 0]
    assert float(lift["p_1g"]) == 500.0
    assert float(lift["lift total [N/m]"]) == pytest.approx(float(lift["lift incremental [N/m]"])
                                                            + 500.0, rel=1e-15)
    j = json.loads((tmp_path / "e.json").read_text())
    assert len(j["critical"]) == 2 * ny and j["basis"].startswith("total = incremental")
    stdout_json = gl("envelope", results, "--json", "-")
    assert json.loads(stdout_json.stdout) == j
    bad = gl("envelope", results, "--output", "nope")
    assert bad.returncode == 2 and "no output 'nope'" in bad.stderr


def test_run_correlated_critical_keeps_only_critical_cases(tmp_path):
    (tmp_path / "d.yaml").write_text(DECK)
    a, c = tmp_path / "a.h5", tmp_path / "c.h5"
    assert gl("run", tmp_path / "d.yaml", "-o", a, "-q").returncode == 0
    assert gl("run", tmp_path / "d.yaml", "-o", c, "-q", "--correlated", "critical"
              ).returncode == 0
    ra, rc = read_results(a), read_results(c)
    assert ra.correlated_index.size == 8 and 0 < rc.correlated_index.size < 8
    for i in rc.correlated_index:
        for x, y in zip(ra.correlated_of(i), rc.correlated_of(i)):
            np.testing.assert_array_equal(x, y)
    ea = gl("envelope", a, "--json", "-").stdout
    ec = gl("envelope", c, "--json", "-").stdout
    assert json.loads(ea)["critical"] == json.loads(ec)["critical"]
    assert gl("info", c, "--verify").returncode == 0


def test_report_command(results, tmp_path):
    out = tmp_path / "r.html"
    before = sha(results)
    p = gl("report", results, "-o", out, "--pair", "lift,moment_ea")
    assert p.returncode == 0, p.stderr
    assert "wrote" in p.stderr and out.read_text().startswith("<!DOCTYPE html>")
    assert sha(results) == before
    again = gl("report", results, "-o", out)
    assert again.returncode == 2 and "exists" in again.stderr
    bad = gl("report", results, "-o", tmp_path / "x.html", "--pair", "lift")
    assert bad.returncode == 2 and "two output names" in bad.stderr
