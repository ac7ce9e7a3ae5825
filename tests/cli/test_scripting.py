"""The scripting surface of the CLI (issue #17): warnings that reach the user, --strict,
flight and aero Mach, JSON everywhere, '-' as stdin/stdout, the stale .partial story,
exit codes in --help."""

import json
import os
import subprocess
import sys

import h5py
import numpy as np
import pytest
from cli_in_process import cli_in_process as gl

from gustloads.jobs import CASE_ROW_COLUMNS
from gustloads.results import read_results

# a PSD grid above the top of the typical section's table: k-extrapolation warnings
WARNED = """format: gustloads-deck/1
model: builtin:typical-section
flight: {mach: 0.0, tas_mps: 100.0, density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: 10.0, amplitude_mps: 1.0}
  - {kind: continuous, spectrum: von-karman}
solver:
  extrapolation: hold
  psd_grid: {kind: log, fmin_hz: 0.001, fmax_hz: 400.0, n: 300}
"""
CLEAN = """format: gustloads-deck/1
model: builtin:typical-section
flight: {mach: 0.0, tas_mps: [90.0, 100.0], density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: [10.0, 25.0], amplitude_mps: 1.0}
  - {kind: continuous, spectrum: von-karman}
solver:
  psd_grid: {kind: log, fmin_hz: 0.001, n: 300}
"""
# 3000 m, 100 m/s EAS: flight Mach 0.353, run on the Mach 0 tables
AERO_MACH = """format: gustloads-deck/1
model: builtin:typical-section
flight: {altitude_m: 3000, eas_mps: 100.0, aero_mach: 0.0}
gusts:
  - {kind: discrete, gradient_m: 10.0, amplitude_mps: 1.0}
"""


def gl_sub(*args, cwd, stdin=None):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        filter(None, [str(__import__("pathlib").Path(__file__).resolve().parents[2]),
                      env.get("PYTHONPATH")]))
    return subprocess.run([sys.executable, "-m", "gustloads.cli", *map(str, args)],
                          input=stdin, capture_output=True, cwd=cwd, env=env, timeout=300)


def strict_json(text: str):
    """json.loads that refuses NaN/Infinity (which json.loads accepts by default)."""
    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")

    assert "NaN" not in text and "Infinity" not in text
    return json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="module")
def warned(tmp_path_factory):
    d = tmp_path_factory.mktemp("warned")
    deck = d / "warned.yaml"
    deck.write_text(WARNED)
    return deck


def test_run_summarises_warnings_by_kind_and_strict_exits_1(warned, tmp_path, capsys):
    out = tmp_path / "w.h5"
    code, stdout, err = gl(capsys, "run", warned, "-o", out, "-q")
    assert code == 0 and stdout == ""
    lines = err.splitlines()
    head = next(i for i, x in enumerate(lines) if x.startswith("warnings:"))
    assert lines[head].startswith("warnings: 1 of 2 cases")
    kind = lines[head + 1].split()
    assert kind[:3] == ["k-extrapolation", "1", "cases:"]
    assert kind[3] == "M0.000-V100.0-rho1.2250/vk762.0-s1.00"
    code, _, err = gl(capsys, "run", warned, "-o", out, "-q", "--overwrite", "--strict")
    assert code == 1 and "--strict: 1 cases with warnings" in err
    assert read_results(out).complete  # the results are written all the same
    # info counts them
    code, text, _ = gl(capsys, "info", out)
    assert code == 0 and "warnings: 1 of 2 cases" in text and "k-extrapolation" in text
    code, text, _ = gl(capsys, "info", out, "--json")
    doc = strict_json(text)
    assert doc["format"] == "gustloads-info" and doc["format_version"] == 1
    assert doc["warnings"]["n_warned"] == 1
    assert doc["warnings"]["kinds"][0]["kind"] == "k-extrapolation"


def test_a_clean_run_prints_no_warning_summary_and_strict_passes(tmp_path, capsys):
    deck = tmp_path / "clean.yaml"
    deck.write_text(CLEAN)
    code, _, err = gl(capsys, "run", deck, "-o", tmp_path / "c.h5", "--strict")
    assert code == 0 and "warnings:" not in err
    code, text, _ = gl(capsys, "info", tmp_path / "c.h5")
    assert "warnings: none in 6 cases" in text


def test_flight_and_aero_mach_are_stored_apart_and_a_mismatch_warns(tmp_path, capsys):
    deck = tmp_path / "am.yaml"
    deck.write_text(AERO_MACH)
    out = tmp_path / "am.h5"
    code, _, err = gl(capsys, "run", deck, "-o", out, "-q")
    assert code == 0 and "aero-mach" in err
    r = read_results(out)
    assert r.cases["mach"][0] == pytest.approx(0.353, abs=1e-3)  # 116.1 m/s TAS / 328.6 m/s
    assert r.cases["aero_mach"][0] == 0.0
    assert str(r.cases["id"][0]).startswith("M0.353-A0.000-V116.1-h3000/")
    assert "differs from the flight Mach 0.353" in str(r.cases["warnings"][0])
    # without aero_mach the refusal says how to run the tables anyway
    deck.write_text(AERO_MACH.replace(", aero_mach: 0.0", ""))
    code, _, err = gl(capsys, "validate", deck)
    assert code == 2 and "no aero set at Mach 0.353" in err and "flight.aero_mach" in err


def test_json_documents_are_strict_json(warned, tmp_path, capsys):
    out = tmp_path / "w.h5"
    assert gl(capsys, "run", warned, "-o", out, "-q")[0] == 0
    docs = {}
    for name, args in {"validate": ["validate", warned, "--json"],
                       "expand": ["expand", warned, "--json"],
                       "info": ["info", out, "--json"],
                       "info-model": ["info", "builtin:typical-section", "--json"],
                       "envelope": ["envelope", out, "--json", "-"],
                       "diff": ["diff", out, out, "--json"]}.items():
        code, text, err = gl(capsys, *args)
        assert code == 0, (name, err)
        docs[name] = strict_json(text)
        assert docs[name]["format_version"] == (2 if name == "expand" else 1), name
        assert docs[name]["format"] == "gustloads-" + name.split("-")[0]
    assert docs["validate"]["valid"] is True and docs["validate"]["n_cases"] == 2
    cases = docs["expand"]["cases"]
    assert cases[0]["altitude_m"] is None  # NaN in explicit mode: null, not NaN
    assert cases[1]["gust_gradient_m"] is None and cases[1]["gust_spectrum"] == "von-karman"
    # the results file's /cases columns, by the same flattener and under the same names
    with h5py.File(out, "r") as f:
        assert list(cases[0]) == ["index", *CASE_ROW_COLUMNS]
        for c in cases:
            for k in CASE_ROW_COLUMNS:
                stored = f["cases"][k][c["index"]]
                stored = stored.decode() if isinstance(stored, bytes) else stored
                if isinstance(stored, float | np.floating) and np.isnan(stored):
                    assert c[k] is None, k
                else:
                    assert c[k] == stored, k
    # a discrete case has no rms: the info extremes are null where no case has a value
    assert docs["info"]["outputs"][0]["max_rms"]["value"] > 0
    assert docs["info-model"]["kind"] == "model" and docs["info-model"]["n_modes"] == 2
    assert {o["name"] for o in docs["envelope"]["outputs"]} >= {"lift", "plunge_acc"}
    assert docs["envelope"]["critical"] and docs["envelope"]["basis"]
    assert docs["diff"]["different"] is False and docs["diff"]["n_differences"] == 0
    # the old spelling of expand's JSON is the same document
    assert strict_json(gl(capsys, "expand", warned, "--format", "json")[1]) == docs["expand"]


def test_dash_is_stdin_and_stdout(tmp_path):
    deck = CLEAN.encode()
    r = gl_sub("run", "-", "-o", "-", "-q", cwd=tmp_path, stdin=deck)
    assert r.returncode == 0, r.stderr
    (tmp_path / "piped.h5").write_bytes(r.stdout)
    res = read_results(tmp_path / "piped.h5")
    assert res.complete and res.n_cases == 6 and res.attrs["deck_file"] == "<stdin>"
    e = gl_sub("envelope", tmp_path / "piped.h5", "--json", "-", cwd=tmp_path)
    assert e.returncode == 0, e.stderr
    assert strict_json(e.stdout.decode())["format"] == "gustloads-envelope"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["piped.h5"]  # no file named '-'


def test_stale_partial_is_replaced_by_overwrite_and_a_live_one_is_not(tmp_path, capsys):
    deck = tmp_path / "clean.yaml"
    deck.write_text(CLEAN)
    out = tmp_path / "o.h5"
    partial = tmp_path / "o.h5.partial"
    partial.write_bytes(b"left by a killed run")
    code, _, err = gl(capsys, "run", deck, "-o", out, "-q")
    assert code == 2 and ".partial: exists" in err  # without --overwrite: refused, untouched
    assert partial.read_bytes() == b"left by a killed run"
    code, _, err = gl(capsys, "run", deck, "-o", out, "-q", "--overwrite")
    assert code == 0 and "replacing a stale partial file" in err
    assert read_results(out).complete and not partial.exists()
    with h5py.File(partial, "w"):  # a live writer: HDF5 holds its lock while open
        code, _, err = gl(capsys, "run", deck, "-o", out, "-q", "--overwrite")
        assert code == 2 and "held open by a live run" in err
    assert read_results(out).complete  # the earlier results are untouched


def test_resume_with_nothing_to_resume_starts_fresh_with_a_notice(tmp_path, capsys):
    deck = tmp_path / "clean.yaml"
    deck.write_text(CLEAN)
    code, _, err = gl(capsys, "run", deck, "-o", tmp_path / "r.h5", "--resume", "-q")
    assert code == 0 and "nothing to resume" in err and "starting a fresh run" in err
    assert read_results(tmp_path / "r.h5").complete


def test_diff_refuses_negative_tolerances_and_warns_on_other_provenance(tmp_path, capsys):
    deck = tmp_path / "clean.yaml"
    deck.write_text(CLEAN)
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    assert gl(capsys, "run", deck, "-o", a, "-q")[0] == 0
    for opt in ("--rtol", "--atol"):
        code, _, err = gl(capsys, "diff", a, a, opt, "-1")
        assert code == 2 and "x>=0" in err
    deck.write_text(CLEAN + "one_g: {lift: 100.0}\nadd_1g: true\n")  # the same case ids
    assert gl(capsys, "run", deck, "-o", b, "-q")[0] == 0
    code, text, _ = gl(capsys, "diff", a, b)
    assert code == 1 and "warning: the files differ in deck" in text
    doc = strict_json(gl(capsys, "diff", a, b, "--json", "--all")[1])
    assert doc["different"] and doc["provenance"]["warnings"]
    assert not next(f for f in doc["provenance"]["fields"] if f["name"] == "deck")["same"]
    # 100 N/m of 1-g lift added to the limit loads: lift moved, nothing else did
    top, *rest = doc["outputs"]
    assert top["output"] == "lift" and top["max_abs"] == pytest.approx(100.0, rel=1e-12)
    assert top["n_beyond"] == 3 * 6 and top["rel_quantity"] in ("p_1g", "limit_max", "limit_min")
    assert all(o["max_rel"] == 0 and o["n_beyond"] == 0 for o in rest)
    assert {v["quantity"] for v in doc["values"]} == {"p_1g", "limit_max", "limit_min"}
    rel = [v["rel"] for v in doc["values"]]
    assert rel == sorted(rel, reverse=True) and rel[0] >= 1.0  # p_1g: 0 -> 100 gives 1
    assert len(doc["values"]) == doc["n_values_beyond"] == doc["n_differences"]
    env = {e["output"]: e for e in doc["envelope"]}
    lift = env["lift"]
    assert lift["max_rel"] == pytest.approx(abs(lift["max_a"] - lift["max_b"])
                                            / max(abs(lift["max_a"]), abs(lift["max_b"])))


def test_plain_gustloads_prints_help_and_help_lists_exit_codes(capsys):
    code, out, err = gl(capsys)
    assert code == 0 and out.startswith("Usage: gustloads") and err == ""
    assert "Exit codes:" in out and "130" in out
    for command in ("run", "diff", "validate"):
        code, out, _ = gl(capsys, command, "--help")
        assert code == 0 and "Exit codes:" in out, command


@pytest.mark.slow  # ten CLI processes (~8 s)
def test_nightly_script_fails_on_change_and_keeps_the_report(tmp_path):
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "nightly-ci.md").read_text()
    script = doc.split("```sh\n", 1)[1].split("```", 1)[0]
    (tmp_path / "nightly.sh").write_text(script)
    deck, archive = tmp_path / "deck.yaml", tmp_path / "archive"
    deck.write_text(CLEAN)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(Path(__file__).resolve().parents[2]),
                                                      env.get("PYTHONPATH")]))

    def night():
        return subprocess.run(["bash", str(tmp_path / "nightly.sh"), str(deck), str(archive)],
                              capture_output=True, text=True, env=env, timeout=600)

    first = night()
    assert first.returncode == 0, first.stderr
    assert (archive / "last.h5").exists()
    (day,) = [p for p in archive.iterdir() if p.is_dir()]
    # the same night again: no change, exit 0
    again = night()
    assert again.returncode == 0, again.stdout + again.stderr
    assert strict_json((day / "diff.json").read_text())["different"] is False
    deck.write_text(CLEAN + "one_g: {lift: 100.0}\nadd_1g: true\n")  # lift limits move
    changed = night()
    assert changed.returncode == 1, changed.stderr
    report = strict_json((day / "diff.json").read_text())
    assert report["different"] and report["outputs"][0]["output"] == "lift"
    assert "warning: the files differ in deck" in (day / "diff.txt").read_text()
    assert strict_json((day / "info.json").read_text())["complete"] is True


def test_fault_hook_is_inert_in_the_parent(tmp_path, capsys, monkeypatch):
    from gustloads.runner import FAULT_KILL_ENV

    deck = tmp_path / "clean.yaml"
    deck.write_text(CLEAN)
    monkeypatch.setenv(FAULT_KILL_ENV, "M0.000-V90.0-rho1.2250/dH10.0-U+1.00")
    code, _, err = gl(capsys, "run", deck, "-o", tmp_path / "o.h5", "-q")  # -j 1: no worker
    assert code == 0, err
    assert set(read_results(tmp_path / "o.h5").cases["status"]) == {"ok"}


def test_every_deck_of_decks_validates(capsys):
    """Include fragments live in decks/include/: every decks/*.yaml is a runnable deck."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    decks = sorted((root / "decks").glob("*.yaml"))
    assert len(decks) >= 4
    for deck in decks:
        code, text, err = gl(capsys, "validate", deck, "--json")
        built = root / "build"
        if code == 2 and f"model file not found: {built}" in err:
            continue  # a model made by a build step (make dc3): not an include fragment
        assert code == 0, (deck.name, err)
        assert strict_json(text)["n_cases"] > 0


PLAUSIBLE = """format: gustloads-deck/1
model: builtin:typical-section
cs25: {fg: 1.0, vd_eas_kt: 180}
flight: {altitude_m: 3000, eas_mps: [90.0, 100.0], aero_mach: 0.0, mach_tolerance: 0.5}
gusts:
  - {kind: discrete, gradient_m: [5.0, 30.0], amplitude_mps: 1.0}
  - {kind: discrete, gradient_ft: 100.0, amplitude_mps: 50.0}
  - {kind: continuous, spectrum: dryden, sigma_mps: 85.0}
"""


def test_validate_warns_of_implausible_but_valid_input(tmp_path, capsys):
    deck = tmp_path / "p.yaml"
    deck.write_text(PLAUSIBLE)
    code, out, err = gl(capsys, "validate", deck)
    assert code == 0 and out.startswith(f"{deck}: ok, 8 cases")
    warns = [x for x in err.splitlines() if x.startswith("warning: ")]
    assert len(warns) == 4, err
    assert any("gradient outside CS-25's 30-350 ft" in w and "(2 cases:" in w for w in warns)
    assert any("amplitude above 40 m/s (ft/s given as m/s?" in w and "(2 cases:" in w
               for w in warns)
    assert any("rms gust velocity above 40 m/s" in w for w in warns)
    # 180 kt EAS is 92.6 m/s: the 100 m/s points are above V_D, the 90 m/s ones are not
    vd = next(w for w in warns if "V_D" in w)
    assert "(4 cases:" in vd and "-V116.1-" in vd and "-V104.5-" not in vd  # TAS at 3000 m
    doc = strict_json(gl(capsys, "validate", deck, "--json")[1])
    assert len(doc["warnings"]) == 4
    # flight Mach 0.31-0.35 beyond the Mach 0 tables when the tolerance is the default
    deck.write_text(PLAUSIBLE.replace(", mach_tolerance: 0.5", ""))
    code, _, err = gl(capsys, "validate", deck)
    assert code == 0 and "beyond the model's aerodynamic tables (Mach 0)" in err
    assert "(8 cases:" in err.split("aerodynamic tables")[1].splitlines()[0]


TYPOS = """format: gustloads-deck/1
model: builtin:typical-section
colour: blue
flight: {mach: 0.0, tas_mps: 100.0, density_kgm3: 1.225, altitud_m: 3}
gusts:
  - {kind: discrete, gradient_m: -10.0, amplitude_mps: 1.0}
  - {kind: continous}
solver: {interpolation: cubic}
"""


def test_validate_reports_every_error_in_one_pass(tmp_path, capsys):
    deck = tmp_path / "typos.yaml"
    deck.write_text(TYPOS)
    code, out, err = gl(capsys, "validate", deck)
    assert code == 2 and out == ""
    lines = err.splitlines()
    assert [x.split(",")[0] for x in lines] == [f"error: {deck}:{n}" for n in (3, 4, 6, 7, 8)]
    for key in ("'colour'", "'flight.altitud_m'", "'gusts[0].gradient_m'", "'gusts[1].kind'",
                "'solver.interpolation'"):
        assert sum(f"key {key}" in x for x in lines) == 1, key
    assert "did you mean 'altitude_m'?" in lines[1] and "did you mean 'continuous'?" in lines[3]
    code, _, err = gl(capsys, "validate", deck, "--max-errors", "2")
    assert code == 2 and err.splitlines()[-1] == "error: ... 3 more errors (--max-errors)"
    code, text, _ = gl(capsys, "validate", deck, "--json")
    doc = strict_json(text)
    assert code == 2 and doc["valid"] is False and doc["n_errors"] == 5
    assert [(e["line"], e["key"]) for e in doc["errors"]][:2] == [(3, "colour"),
                                                                  (4, "flight.altitud_m")]
    # run refuses the same way, every error listed, nothing written
    code, _, err = gl(capsys, "run", deck, "-o", tmp_path / "o.h5")
    assert code == 2 and len(err.splitlines()) == 5 and not (tmp_path / "o.h5").exists()
