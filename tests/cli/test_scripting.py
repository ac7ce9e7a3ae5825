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
    assert len(doc["values"]) == doc["n_values_beyond"]
    # the rest of the count: the deck's sha256, its text and the recorded inputs
    (prov,) = [o for o in doc["other"] if o["what"].startswith("provenance")]
    assert sorted(prov["first"]) == ["deck_sha256", "deck_text", "inputs"]
    assert doc["n_differences"] == doc["n_values_beyond"] + prov["count"] == 18 + 3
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


def _piped(monkeypatch, data: bytes):
    """Make ``data`` the in-process CLI's stdin (binary, not a terminal)."""
    import io

    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(data)))


@pytest.fixture
def spooled(tmp_path, capsys, monkeypatch):
    """(spool folder of the stdin copies, a CLEAN results file, its bytes)."""
    import tempfile

    spool = tmp_path / "spool"
    spool.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(spool))  # where the stdin copy goes
    deck = tmp_path / "clean.yaml"
    deck.write_text(CLEAN)
    out = tmp_path / "o.h5"
    assert gl(capsys, "run", deck, "-o", out, "-q")[0] == 0
    return spool, out, out.read_bytes()


def test_dash_reads_every_hdf5_input_from_stdin(tmp_path, capsys, monkeypatch, spooled):
    """info, info --verify, envelope, diff (A or B), export, report and plot take '-' for the
    results file: the same output as by path, the file named <stdin>, no temporary left."""
    spool, out, data = spooled
    ref = tmp_path / "ref.h5"
    ref.write_bytes(data)

    def both(*args):
        by_path = gl(capsys, *[out if a is out else a for a in args])
        _piped(monkeypatch, data)
        piped = gl(capsys, *["-" if a is out else a for a in args])
        assert list(spool.iterdir()) == [], "the stdin copy was left behind"
        return by_path, piped

    for args in (("info", out), ("info", out, "--verify"), ("envelope", out, "--json", "-"),
                 ("diff", out, ref, "--json")):
        (c1, o1, e1), (c2, o2, e2) = both(*args)
        assert c1 == c2 == 0, (args, e1, e2)
        assert o2 == o1.replace(str(out), "<stdin>"), args
        assert "gustloads-stdin-" not in o2 + e2
        if args[0] == "info" and len(args) == 2:
            assert "results file: <stdin>" in o2
        if args[0] == "envelope":
            assert strict_json(o2)["results"] == "<stdin>"
    _piped(monkeypatch, data)
    assert strict_json(gl(capsys, "info", "-", "--json")[1])["path"] == "<stdin>"
    _piped(monkeypatch, data)
    code, text, _ = gl(capsys, "diff", ref, "-")  # B from stdin
    assert (code, text) == (0, gl(capsys, "diff", ref, out)[1])
    # export: the same CSV files
    assert gl(capsys, "export", out, "--csv", tmp_path / "by_path")[0] == 0
    _piped(monkeypatch, data)
    assert gl(capsys, "export", "-", "--csv", tmp_path / "piped")[0] == 0
    names = sorted(p.name for p in (tmp_path / "by_path").iterdir())
    assert names and names == sorted(p.name for p in (tmp_path / "piped").iterdir())
    for n in names:
        assert (tmp_path / "piped" / n).read_bytes() == (tmp_path / "by_path" / n).read_bytes()
    # report and plot
    _piped(monkeypatch, data)
    code, _, err = gl(capsys, "report", "-", "-o", tmp_path / "r.html", "--no-solve")
    assert code == 0, err
    html = (tmp_path / "r.html").read_text()
    assert "gustloads report: &lt;stdin&gt;" in html and str(spool) not in html
    pytest.importorskip("matplotlib")
    _piped(monkeypatch, data)
    code, _, err = gl(capsys, "plot", "-", "--kind", "envelope", "-o", tmp_path / "e.png")
    assert code == 0, err
    assert (tmp_path / "e.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert list(spool.iterdir()) == []


def test_dash_as_hdf5_input_refuses_bad_streams_in_one_line(capsys, monkeypatch, spooled):
    from gustloads.cli import dash

    spool, out, data = spooled
    cases = [
        (b"", "info", "error: <stdin>: empty: expected an HDF5 results or model file"),
        (CLEAN.encode(), "info", "error: <stdin>: not an HDF5 file (it does not start with "
                                 "the HDF5 signature); '-' expects a results or model file"),
        (data[:4096], "envelope", "error: <stdin>: "),  # torn: the reader's refusal
        (data, "diff", "error: diff: only one of A and B can be '-' (stdin)"),
        (data, "envelope --store", "error: --store writes /envelope into the results file; "
                                   "one read from stdin ('-') has no file to store it in"),
    ]
    for stream, command, expected in cases:
        _piped(monkeypatch, stream)
        args = command.split() + ["-"] + (["-"] if command == "diff" else [])
        code, stdout, err = gl(capsys, *args)
        assert code == 2, (command, err)
        assert err.startswith(expected) and err.count("\n") == 1, (command, err)
        assert "gustloads-stdin-" not in err and stdout == ""
        assert list(spool.iterdir()) == []
    # the size bound: nothing beyond it is read into the temporary file
    monkeypatch.setattr(dash, "STDIN_MAX_BYTES", 4096)
    _piped(monkeypatch, data)
    code, _, err = gl(capsys, "info", "-")
    assert code == 2
    assert err == ("error: <stdin>: more than 4096 bytes; pass a file this large by its path "
                   "instead of '-'\n")
    assert list(spool.iterdir()) == []


def test_deck_on_stdin_is_bounded_like_a_deck_file(tmp_path, capsys, monkeypatch):
    from gustloads.deck import MAX_BYTES

    _piped(monkeypatch, b"# padding\n" * (MAX_BYTES // 10 + 1))
    code, out, err = gl(capsys, "validate", "-")
    assert (code, out) == (2, "")
    assert err == (f"error: <stdin>: the deck is larger than the limit of {MAX_BYTES} bytes "
                   f"(5 MiB)\n")
    _piped(monkeypatch, b"format: gustloads-deck/1\nname: \xff\n")
    code, _, err = gl(capsys, "validate", "-")
    assert code == 2 and err == "error: <stdin>:2: not valid UTF-8 text (byte offset 31)\n"
    _piped(monkeypatch, CLEAN.encode())
    code, out, err = gl(capsys, "validate", "-")
    assert code == 0, err
    assert "6 cases" in out + err


def test_aero_mach_accepted_by_the_deck_does_not_warn_and_strict_passes(tmp_path, capsys):
    """A deck that states aero_mach_tolerance runs its flight points within it without an
    aero-mach warning (--strict exit 0); a point beyond it, or a deck that states none,
    still warns and fails --strict."""
    deck = tmp_path / "am.yaml"
    accepted = AERO_MACH.replace("aero_mach: 0.0}", "aero_mach: 0.0, aero_mach_tolerance: 0.36}")
    assert accepted != AERO_MACH
    deck.write_text(accepted)
    out = tmp_path / "ok.h5"
    code, _, err = gl(capsys, "run", deck, "-o", out, "-q", "--strict")
    assert code == 0, err
    assert "aero-mach" not in err and "beyond the model's aerodynamic tables" not in err
    r = read_results(out)
    assert r.cases["mach"][0] == pytest.approx(0.353, abs=1e-3) and r.cases["aero_mach"][0] == 0
    assert str(r.cases["warnings"][0]) == ""
    # a tolerance the flight point exceeds: the warning names the deck's own key
    deck.write_text(accepted.replace("aero_mach_tolerance: 0.36", "aero_mach_tolerance: 0.3"))
    code, _, err = gl(capsys, "run", deck, "-o", tmp_path / "no.h5", "-q", "--strict")
    assert code == 1 and "aero-mach" in err
    w = str(read_results(tmp_path / "no.h5").cases["warnings"][0])
    assert "by more than aero_mach_tolerance 0.3" in w
    # none stated: warned against mach_tolerance, --strict fails
    deck.write_text(AERO_MACH)
    code, _, err = gl(capsys, "run", deck, "-o", tmp_path / "none.h5", "-q", "--strict")
    assert code == 1 and "--strict: 1 cases with warnings" in err
    assert "by more than mach_tolerance 0.01" in str(
        read_results(tmp_path / "none.h5").cases["warnings"][0])


@pytest.mark.parametrize("flight,message", [
    ("{altitude_m: 3000, eas_mps: 100.0, aero_mach_tolerance: 0.4}",
     "key 'flight.aero_mach_tolerance': aero_mach_tolerance accepts a flight Mach away from "
     "aero_mach, but the flight section sets no aero_mach"),
    ("{altitude_m: 3000, eas_mps: 100.0, aero_mach: 0.0, aero_mach_tolerance: [0.1, 0.4]}",
     "key 'flight.aero_mach_tolerance': expected a single number, got a list"),
    ("{altitude_m: 3000, eas_mps: 100.0, aero_mach: 0.0, aero_mach_tolerance: -0.1}",
     "key 'flight.aero_mach_tolerance'"),
])
def test_aero_mach_tolerance_is_checked(tmp_path, capsys, flight, message):
    deck = tmp_path / "bad.yaml"
    deck.write_text(AERO_MACH.replace(
        "{altitude_m: 3000, eas_mps: 100.0, aero_mach: 0.0}", flight))
    code, out, err = gl(capsys, "validate", deck)
    assert (code, out) == (2, "")
    assert err.startswith(f"error: {deck}:3, {message}") and err.count("\n") == 1, err


def test_dash_writes_reports_plots_and_models_to_stdout(tmp_path, capsysbinary, monkeypatch):
    """report, plot and the model writers take -o - (the bytes on stdout, their notes on
    stderr, no file named '-'); export-ss, whose format is its suffix, refuses it."""
    monkeypatch.chdir(tmp_path)
    deck = tmp_path / "clean.yaml"
    deck.write_text(CLEAN)
    out = tmp_path / "o.h5"
    assert gl(capsysbinary, "run", deck, "-o", out, "-q")[0] == 0
    code, html, err = gl(capsysbinary, "report", out, "-o", "-", "--no-solve")
    assert code == 0, err
    assert html.startswith(b"<!DOCTYPE html>") and html.rstrip().endswith(b"</html>")
    assert err.startswith(b"wrote stdout: ")
    code, model, err = gl(capsysbinary, "model", "build", "typical-section", "-o", "-")
    assert code == 0, err
    assert model[:8] == b"\x89HDF\r\n\x1a\n" and err == b"wrote stdout: model typical-section\n"
    (tmp_path / "m.h5").write_bytes(model)
    code, text, _ = gl(capsysbinary, "info", tmp_path / "m.h5")
    assert code == 0 and b"typical-section" in text
    code, text, err = gl(capsysbinary, "model", "export-ss", deck, "-o", "-")
    assert (code, text) == (2, b"")
    assert err == (b"error: -o -: the state-space format is chosen by the file's suffix (.mat "
                   b"or .npz) and stdout has none; give a file name\n")
    pytest.importorskip("matplotlib")
    code, png, err = gl(capsysbinary, "plot", out, "--kind", "envelope", "-o", "-")
    assert code == 0, err
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and err == b"wrote stdout (PNG)\n"
    # a failing command sends nothing to stdout
    code, text, err = gl(capsysbinary, "plot", out, "--kind", "potato", "--output", "lift",
                         "-o", "-")
    assert code == 2 and text == b"" and err.startswith(b"error: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clean.yaml", "m.h5", "o.h5"]


def test_an_interrupted_run_to_stdout_says_nothing_is_kept(tmp_path, capsysbinary, monkeypatch):
    """`run -o -` runs into a temporary file, which goes with the process: its Ctrl-C
    message named that file's .partial and a `--resume` of it, which no longer existed.
    Now it says that nothing is kept (exit 130, nothing on stdout, no temporary left)."""
    import tempfile

    from cli_in_process import interrupt_after_batches

    deck = tmp_path / "clean.yaml"
    deck.write_text(CLEAN)
    spool = tmp_path / "tmp"
    spool.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(spool))  # where the temporary file goes
    interrupt_after_batches(monkeypatch)
    code, out, err = gl(capsysbinary, "run", deck, "-o", "-", "-q")
    err = err.decode()
    assert code == 130 and out == b""
    assert "none kept" in err and "--resume" not in err and ".partial" not in err
    assert list(spool.iterdir()) == []
