"""Every input of a run is recorded, resume refuses any change, outputs are never inputs."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import pytest
from cli_in_process import interrupt_after_batches

from gustloads.cli import main
from gustloads.results import read_results
from gustloads.runner import pipeline

DECK = """format: gustloads-deck/1
name: prov
model: builtin:typical-section
include: common.yaml
flight:
  mach: 0.0
  tas_mps: [60.0, 70.0, 80.0]
  density_kgm3: 1.225
gusts:
  - kind: discrete
    gradient_m: [9.0, 30.0]
    amplitude_mps: 1.0
  - kind: continuous
    spectrum: tabulated
    psd_file: table.csv
"""
COMMON = """solver:
  psd_grid: {kind: log, fmin_hz: 0.01, fmax_hz: 20.0, n: 200}
"""
TABLE = "frequency_hz,value\n0.0,4.0\n1.0,1.0\n10.0,0.01\n100.0,0.0001\n"


@pytest.fixture()
def files(tmp_path):
    (tmp_path / "deck.yaml").write_text(DECK)
    (tmp_path / "common.yaml").write_text(COMMON)
    (tmp_path / "table.csv").write_text(TABLE)
    return tmp_path


def cli(*args) -> tuple[int, str]:
    try:
        main([str(a) for a in args])
    except SystemExit as exc:
        return int(exc.code or 0), ""
    return 0, ""


def interrupted_run(files, monkeypatch, capsys):
    """A run that stops (Ctrl-C) after its first job's results are written."""
    undo = interrupt_after_batches(monkeypatch)
    code, _ = cli("run", files / "deck.yaml", "-o", files / "out.h5", "-q")
    undo()
    assert code == 130
    capsys.readouterr()
    assert (files / "out.h5.partial.journal").is_dir()


def test_every_input_file_is_recorded(files, capsys):
    assert cli("run", files / "deck.yaml", "-o", files / "out.h5", "-q")[0] == 0
    r = read_results(files / "out.h5")
    roles = {(e["role"], Path(e["path"]).name) for e in json.loads(r.attrs["inputs"])}
    assert roles == {("deck", "deck.yaml"), ("include", "common.yaml"), ("psd", "table.csv")}


@pytest.mark.parametrize("edit", ["table.csv", "common.yaml"])
def test_resume_refuses_an_edited_input(files, monkeypatch, capsys, edit):
    """After an edit of an included file a resumed run mixed old and new rows (issue 20)."""
    interrupted_run(files, monkeypatch, capsys)
    target = files / edit
    target.write_text(target.read_text().replace("4.0", "4.4").replace("200", "201"))
    before = (files / "out.h5.partial").read_bytes()
    code, _ = cli("run", files / "deck.yaml", "-o", files / "out.h5", "--resume", "-q")
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert f"{target} ({'psd' if edit.endswith('.csv') else 'include'}) changed since the " \
           f"run started" in err and "refusing to resume" in err
    assert (files / "out.h5.partial").read_bytes() == before and not (files / "out.h5").exists()


def test_resume_by_another_version_needs_the_flag_and_is_recorded(files, monkeypatch,
                                                                  capsys):
    interrupted_run(files, monkeypatch, capsys)
    monkeypatch.setattr(pipeline, "__version__", "9.9.9")
    code, _ = cli("run", files / "deck.yaml", "-o", files / "out.h5", "--resume", "-q")
    err = capsys.readouterr().err
    assert code == 2 and "started by gustloads 0" in err and "this is gustloads 9.9.9" in err
    code, _ = cli("run", files / "deck.yaml", "-o", files / "out.h5", "--resume",
                  "--resume-any-version", "-q")
    assert code == 0
    r = read_results(files / "out.h5")
    assert r.attrs["generated_by"] != "gustloads 9.9.9"  # the run's version is kept
    assert [e["by"] for e in json.loads(r.attrs["resumed_by"])] == ["gustloads 9.9.9"]


def test_unchanged_inputs_resume_identically(files, monkeypatch, capsys):
    assert cli("run", files / "deck.yaml", "-o", files / "ref.h5", "-q")[0] == 0
    interrupted_run(files, monkeypatch, capsys)
    assert cli("run", files / "deck.yaml", "-o", files / "out.h5", "--resume", "-q")[0] == 0
    from gustloads.compare import compare_files

    changes = [c for c in compare_files(files / "ref.h5", files / "out.h5", rtol=0.0)]
    assert changes == []


@pytest.mark.parametrize("victim", ["deck.yaml", "common.yaml", "table.csv"])
def test_output_naming_an_input_is_refused_even_with_overwrite(files, capsys, victim):
    """-o naming the deck, an include or a PSD file replaced that input (issue 20)."""
    before = {p.name: p.read_bytes() for p in files.iterdir()}
    code, _ = cli("run", files / "deck.yaml", "-o", files / victim, "--overwrite", "-q")
    err = capsys.readouterr().err
    assert code == 2 and ": is an input (" in err and err.count("\n") == 1
    assert {p.name: p.read_bytes() for p in files.iterdir()} == before


def test_inputs_attribute_is_covered_by_the_checksum(files, capsys):
    assert cli("run", files / "deck.yaml", "-o", files / "out.h5", "-q")[0] == 0
    with h5py.File(files / "out.h5", "r+") as f:
        f.attrs["inputs"] = "[]"
    code, _ = cli("info", "--verify", files / "out.h5")
    assert code == 1


def test_a_worker_refuses_a_model_other_than_the_runs():
    """A model file replaced during a -j 2 run was picked up by the workers while the results
    kept the old fingerprint (issue 20): the loader the workers use checks it."""
    from gustloads.errors import ModelError
    from gustloads.runner.models import load_checked_model, model_info

    ref = "builtin:typical-section"
    good = {ref: model_info(ref)[1]}
    assert load_checked_model(ref, good) is not None
    with pytest.raises(ModelError, match=r"builtin:typical-section: the model changed during "
                                         r"the run \(fingerprint [0-9a-f]{12}\.\.\. != the "
                                         r"run's 000000000000\.\.\.\)"):
        load_checked_model(ref, {ref: "0" * 64})


def test_a_run_in_one_process_fingerprints_its_model_once(files, monkeypatch):
    """The parent's fingerprint for the results file is the one its own -j1 check reuses
    (a DC3-size model costs a hash per pass); a new model object is hashed afresh."""
    from gustloads.model import hdf5 as mh
    from gustloads.runner import models

    calls = []
    real = mh.model_fingerprint
    monkeypatch.setattr(mh, "model_fingerprint", lambda m: calls.append(m) or real(m))
    fps = []
    for _ in range(2):
        models.load_model.cache_clear()  # the second run: another model object
        del calls[:]
        code, _ = cli("run", files / "deck.yaml", "-o", files / "out.h5", "-q", "-j", "1",
                      "--overwrite")
        assert code == 0 and len(calls) == 1
        fps.append(read_results(files / "out.h5").attrs["model_sha256"])
    assert fps[0] == fps[1] == real(models.load_model("builtin:typical-section"))


def test_a_model_file_replaced_during_the_run_fails_its_cases(files, monkeypatch, capsys):
    """The run records the fingerprint it saw; cases solved after a swap are failed."""
    from gustloads.runner import models

    real = models.load_checked_model
    monkeypatch.setattr(pipeline, "load_checked_model",
                        lambda ref, expected: real(ref, {k: "f" * 64 for k in expected}))
    code, _ = cli("run", files / "deck.yaml", "-o", files / "out.h5", "-q")
    assert code == 3
    r = read_results(files / "out.h5")
    assert set(r.cases["status"]) == {"failed"}
    assert all("the model changed during the run" in str(e) for e in r.cases["error"])


def test_a_results_file_records_the_code_that_made_it(files, capsys):
    """code_sha256 (gustloads.codeid): the digest of the package's source, shown by info."""
    from gustloads.codeid import code_sha256

    assert cli("run", files / "deck.yaml", "-o", files / "out.h5", "-q")[0] == 0
    digest = read_results(files / "out.h5").attrs["code_sha256"]
    assert digest == code_sha256() and len(digest) == 64 and int(digest, 16) >= 0
    capsys.readouterr()
    assert cli("info", files / "out.h5")[0] == 0
    assert f"(code sha256 {digest})" in capsys.readouterr().out
    assert cli("info", files / "out.h5", "--json")[0] == 0
    assert json.loads(capsys.readouterr().out)["provenance"]["code_sha256"] == digest
    assert cli("info", "--verify", files / "out.h5")[0] == 0  # covered by the checksum


def _forget_journal(files):
    import shutil

    shutil.rmtree(files / "out.h5.partial.journal")


@pytest.mark.parametrize("journal", [True, False])
def test_resume_by_other_code_needs_the_flag_and_is_recorded(files, monkeypatch, capsys,
                                                            journal):
    """The same version, other code (another checkout, edited files): refused as another
    version is, both digests named; --resume-any-version accepts it and records it. With
    the journal (the .partial rebuilt from it) and without (the .partial reopened)."""
    interrupted_run(files, monkeypatch, capsys)
    if not journal:
        _forget_journal(files)
    run_code = read_results(files / "out.h5.partial").attrs["code_sha256"]
    before = (files / "out.h5.partial").read_bytes()
    monkeypatch.setattr(pipeline, "code_sha256", lambda: "f" * 64)
    code, _ = cli("run", files / "deck.yaml", "-o", files / "out.h5", "--resume", "-q")
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert f"code_sha256 {run_code[:16]}..., this is {'f' * 16}..." in err
    assert "refusing to resume" in err and "--resume-any-version" in err
    assert (files / "out.h5.partial").read_bytes() == before and not (files / "out.h5").exists()
    code, _ = cli("run", files / "deck.yaml", "-o", files / "out.h5", "--resume",
                  "--resume-any-version", "-q")
    assert code == 0
    r = read_results(files / "out.h5")
    assert r.attrs["code_sha256"] == run_code  # the run's code is kept
    assert [e.get("code_sha256") for e in json.loads(r.attrs["resumed_by"])] == ["f" * 64]


@pytest.mark.parametrize("journal", [True, False])
def test_a_run_of_older_code_without_a_digest_resumes_as_before(files, monkeypatch, capsys,
                                                                journal):
    """A .partial (and journal) of a gustloads before code_sha256: no digest to compare."""
    interrupted_run(files, monkeypatch, capsys)
    with h5py.File(files / "out.h5.partial", "r+") as f:
        del f.attrs["code_sha256"]
    header = files / "out.h5.partial.journal" / "header.json"
    head = json.loads(header.read_text())
    del head["code_sha256"]
    header.write_text(json.dumps(head))
    if not journal:
        _forget_journal(files)
    monkeypatch.setattr(pipeline, "code_sha256", lambda: "e" * 64)
    code, _ = cli("run", files / "deck.yaml", "-o", files / "out.h5", "--resume", "-q")
    assert code == 0, capsys.readouterr().err
    assert cli("info", "--verify", files / "out.h5")[0] == 0
    # REVIEW9 #7: two codes made the file; it names neither as its maker, and records the
    # resumer (both paths alike)
    r = read_results(files / "out.h5")
    assert "code_sha256" not in r.attrs
    assert [(e.get("code_sha256"), e["any_version"]) for e in json.loads(r.attrs["resumed_by"])
            ] == [("e" * 64, False)]


def test_diff_shows_other_code_without_counting_it_as_a_difference(files, monkeypatch,
                                                                   capsys):
    """New code with the same numbers is no regression (the nightly diff passes), but the
    report says that the files come from different code."""
    assert cli("run", files / "deck.yaml", "-o", files / "a.h5", "-q")[0] == 0
    monkeypatch.setattr(pipeline, "code_sha256", lambda: "d" * 64)
    assert cli("run", files / "deck.yaml", "-o", files / "b.h5", "-q")[0] == 0
    capsys.readouterr()
    code, _ = cli("diff", files / "a.h5", files / "b.h5", "--rtol", "0")
    out = capsys.readouterr().out
    assert code == 0, out
    assert "warning: the files differ in code" in out and "d" * 64 in out


@pytest.mark.parametrize("refusal", ["exists", "other-version", "output-is-input",
                                     "dask-without-scheduler", "resume-to-stdout"])
def test_a_refused_run_prints_the_decks_plausibility_warnings_once_first(files, monkeypatch,
                                                                          capsys, refusal):
    """``run`` warns of an implausible deck (docs/deck.md) when it refuses to run, too:
    before, a run refused before solving (an existing output without --overwrite, an
    output naming an input, ...) printed only its error line."""
    deck = files / "deck.yaml"
    deck.write_text(DECK.replace("gradient_m: [9.0, 30.0]", "gradient_m: [5.0, 30.0]"))
    out, args = files / "out.h5", ()
    if refusal == "exists":
        assert cli("run", deck, "-o", out, "-q")[0] == 0
        assert capsys.readouterr().err.count("warning: ") == 1  # a run warns once
    elif refusal == "other-version":
        interrupted_run(files, monkeypatch, capsys)
        monkeypatch.setattr(pipeline, "__version__", "9.9.9")
        args = ("--resume",)
    elif refusal == "output-is-input":
        out, args = files / "common.yaml", ("--overwrite",)
    elif refusal == "dask-without-scheduler":
        args = ("--executor", "dask")
    else:
        out, args = "-", ("--resume",)
    capsys.readouterr()
    code, _ = cli("run", deck, "-o", out, "-q", *args)
    lines = capsys.readouterr().err.splitlines()
    assert code == 2 and len(lines) == 2, lines
    assert lines[0].startswith(f"warning: {deck}: gusts: a gradient outside CS-25's")
    assert lines[1].startswith("error: ")


def test_a_resume_by_other_code_stays_recorded_through_later_resumes(files, monkeypatch,
                                                                       capsys):
    """Code A starts a run, code B resumes it (--resume-any-version) and is interrupted
    too, A resumes again (no flag: the journal's header is A's): the finished file held
    B's results and named A alone (no resumed_by). The header now records B's resume."""
    interrupted_run(files, monkeypatch, capsys)
    run_code = read_results(files / "out.h5.partial").attrs["code_sha256"]
    monkeypatch.setattr(pipeline, "code_sha256", lambda: "b" * 64)
    undo = interrupt_after_batches(monkeypatch)
    code, _ = cli("run", files / "deck.yaml", "-o", files / "out.h5", "--resume",
                  "--resume-any-version", "-q")
    undo()
    assert code == 130
    head = json.loads((files / "out.h5.partial.journal" / "header.json").read_text())
    assert [e.get("code_sha256") for e in head["resumed_by"]] == ["b" * 64]
    monkeypatch.setattr(pipeline, "code_sha256", lambda: run_code)
    code, _ = cli("run", files / "deck.yaml", "-o", files / "out.h5", "--resume", "-q")
    assert code == 0, capsys.readouterr().err
    r = read_results(files / "out.h5")
    assert r.attrs["code_sha256"] == run_code
    assert [e.get("code_sha256") for e in json.loads(r.attrs["resumed_by"])] == ["b" * 64]
    assert cli("info", "--verify", files / "out.h5")[0] == 0


def test_the_journal_is_stamped_so_that_an_older_gustloads_refuses_it(files, monkeypatch,
                                                                       capsys):
    """Every gustloads before this one resumes a journal only if its header's format is
    "gustloads-journal" (results.py's _read_journal_header since the journal's first
    commit, 14e3804), and resumed this version's journals wrongly (see
    results.JOURNAL_FORMAT): this version's header has another format, so they refuse
    it in one line, --resume-any-version or not. This version still resumes a journal of
    the older format, and stamps it (records of this code follow)."""
    interrupted_run(files, monkeypatch, capsys)
    header = files / "out.h5.partial.journal" / "header.json"
    head = json.loads(header.read_text())
    assert head["format"].startswith("gustloads-journal")
    assert head["format"] != "gustloads-journal"  # what the older code requires
    header.write_text(json.dumps(dict(head, format="gustloads-journal", version=1)))
    undo = interrupt_after_batches(monkeypatch)
    code, _ = cli("run", files / "deck.yaml", "-o", files / "out.h5", "--resume", "-q")
    undo()
    assert code == 130
    assert json.loads(header.read_text()) == head  # stamped before its records were added
    code, _ = cli("run", files / "deck.yaml", "-o", files / "out.h5", "--resume", "-q")
    assert code == 0 and read_results(files / "out.h5").complete
