"""A -j N run's start: the jobs go out before the parent has checked the models, which
then checks the workers' model fingerprints itself; the fork server preloads the deck's
model. Same results and reasons as when the workers checked their models."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from gustloads.cli import main
from gustloads.cli.run import deck_models
from gustloads.deck import load_deck, parse_deck
from gustloads.results import read_results
from gustloads.runner import pipeline

ROOT = Path(__file__).resolve().parents[2]
DECK = """format: gustloads-deck/1
name: start
model: builtin:typical-section
flight: {mach: 0.0, tas_mps: [60.0, 70.0, 80.0], density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: [9.0, 30.0], amplitude_mps: 1.0}
"""


def cli(*args) -> int:
    try:
        main([str(a) for a in args])
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


def test_the_guessed_model_is_the_one_the_deck_reader_resolves(tmp_path):
    """A hint for the fork server: a builtin name as it is, a file from the deck's folder
    (resolved as the reader does), nothing where the line is not a plain reference."""
    assert deck_models(str(ROOT / "decks" / "gta_cs25.yaml")) == ("builtin:gta",)
    assert {c.model for c in load_deck(ROOT / "decks" / "gta_cs25.yaml").cases} == {
        "builtin:gta"}
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "m.h5").write_bytes(b"")
    deck = sub / "d.yaml"
    deck.write_text(DECK.replace("builtin:typical-section", "'m.h5'   # the model"))
    got = deck_models(os.path.relpath(deck))
    assert got == (str((sub / "m.h5").resolve()),)
    from gustloads.deck.context import _Ctx
    from gustloads.deck.expansion import _model

    assert _model(_Ctx(os.path.relpath(deck), {}, Path(os.path.relpath(deck)).parent),
                  "m.h5") == got[0]
    for text in (DECK.replace("model: builtin:typical-section", "model: [a.h5, b.h5]"),
                 DECK + "models:\n  a: a.h5\n", DECK.replace("model:", "# model:")):
        deck.write_text(text)
        assert deck_models(str(deck)) == ()
    assert deck_models("-") == () and deck_models(str(tmp_path / "missing.yaml")) == ()
    fifo = tmp_path / "deck.fifo"  # a pipe (bash's <(...)): not opened, so not consumed
    os.mkfifo(fifo)
    assert deck_models(str(fifo)) == ()


def test_the_fork_servers_preload_loads_and_fingerprints_the_named_models(monkeypatch):
    from gustloads.forkserver import PRELOAD_MODELS_ENV
    from gustloads.runner import models
    from gustloads.runner.preload import preload_models

    ref = "builtin:typical-section"
    monkeypatch.setenv(PRELOAD_MODELS_ENV, f"{ref}\nbuiltin:no-such-model\n")
    got = preload_models()  # a reference that does not load is left to the workers
    assert got == {ref: models.model_info(ref)[1]}
    monkeypatch.delenv(PRELOAD_MODELS_ENV)
    assert preload_models() == {}


@pytest.fixture()
def deck(tmp_path):
    (tmp_path / "deck.yaml").write_text(DECK)
    return tmp_path / "deck.yaml"


def test_a_two_worker_run_fails_the_cases_of_a_model_other_than_the_runs(deck, monkeypatch):
    """The jobs go out before the parent fingerprints the model: the workers send the
    fingerprint they solved with, and a case solved on another model than the one the
    results record fails with the reason (here the parent's fingerprint is made to
    differ: as if the file had been replaced after the workers read it)."""
    real = pipeline.model_info
    monkeypatch.setattr(pipeline, "model_info", lambda ref: (real(ref)[0], "f" * 64))
    out = deck.parent / "out.h5"
    assert cli("run", deck, "-o", out, "-q", "-j", "2") == 3
    r = read_results(out)
    assert set(r.cases["status"]) == {"failed"}
    assert all(str(e).startswith("builtin:typical-section: the model changed during the run "
                                 "(fingerprint ") and "!= the run's ffffffffffff..." in str(e)
               for e in r.cases["error"])


def test_a_job_retried_alone_is_checked_against_the_runs_model_too(deck, monkeypatch):
    """A worker killed on a job: the job is retried alone in a fresh worker, whose model
    fingerprint the parent checks as well."""
    from gustloads.runner.executors import FAULT_KILL_ENV

    cases = load_deck(deck).cases
    victim = cases[0].id
    its_job = {c.id for c in cases if c.frf_key == cases[0].frf_key}  # fail with it
    monkeypatch.setenv(FAULT_KILL_ENV, victim)
    real = pipeline.model_info
    monkeypatch.setattr(pipeline, "model_info", lambda ref: (real(ref)[0], "f" * 64))
    out = deck.parent / "out.h5"
    assert cli("run", deck, "-o", out, "-q", "-j", "2") == 3
    r = read_results(out)
    errors = dict(zip(r.cases["id"], map(str, r.cases["error"])))
    assert all("died twice" in errors[i] for i in its_job)  # the victim kills its retry
    assert len(its_job) < len(errors)
    assert all("the model changed during the run" in e for i, e in errors.items()
               if i not in its_job)


def test_a_two_worker_run_with_the_runs_model_matches_one_worker(deck):
    out1, out2 = deck.parent / "one.h5", deck.parent / "two.h5"
    assert cli("run", deck, "-o", out1, "-q", "-j", "1") == 0
    assert cli("run", deck, "-o", out2, "-q", "-j", "2") == 0
    a, b = read_results(out1), read_results(out2)
    assert list(b.cases["status"]) == ["ok"] * 6
    for name in a.results:
        np.testing.assert_array_equal(a.results[name], b.results[name], err_msg=name)
    np.testing.assert_array_equal(a.correlated_max, b.correlated_max)
    assert parse_deck(DECK).cases[0].model == "builtin:typical-section"


def test_only_the_fork_server_ends_without_its_exit_status(tmp_path):
    """The preload module makes its process end at once (os._exit(0), no teardown) only
    where start_fork_server started it; anywhere else (a test importing it) the exit status
    stays the process's own."""
    import subprocess
    import sys

    from gustloads.forkserver import FORK_SERVER_ENV

    code = (f"import sys; sys.path.insert(0, {str(ROOT)!r}); import gustloads.runner.preload; "
            f"sys.exit(3)")
    env = {k: v for k, v in os.environ.items() if k != FORK_SERVER_ENV}
    assert subprocess.run([sys.executable, "-c", code], env=env).returncode == 3
    env[FORK_SERVER_ENV] = "1"
    assert subprocess.run([sys.executable, "-c", code], env=env).returncode == 0
    assert FORK_SERVER_ENV not in os.environ  # set only while a server starts


def test_run_collects_again_after_its_start_up_whatever_happens(deck):
    """The start-up runs without the cyclic collector; an in-process caller gets it back
    as it was, after a run and after a deck refused, with nothing left frozen."""
    import gc

    assert gc.isenabled()
    assert cli("run", deck, "-o", deck.parent / "out.h5", "-q") == 0
    assert gc.isenabled() and gc.get_freeze_count() == 0
    bad = deck.parent / "bad.yaml"
    bad.write_text(DECK.replace("tas_mps:", "tas_mph:"))
    assert cli("run", bad, "-o", deck.parent / "bad.h5", "-q") == 2
    assert gc.isenabled() and gc.get_freeze_count() == 0
    gc.disable()
    try:
        assert cli("run", deck, "-o", deck.parent / "off.h5", "-q") == 0
        assert not gc.isenabled()  # a caller's choice is kept
    finally:
        gc.enable()
