"""The bad-deck corpus: every malformed deck is refused with its exact message.

Each ``corpus/*.yaml`` file is one bad deck (``corpus/includes/`` holds what
they include). Its first comment lines say what is wrong and the exact error:

    # bad input: <what is wrong>
    # expect: <the exact message>
    # load_deck: {"max_cases": 1}     (optional: keyword arguments of load_deck)
    # hostile: ...                    (optional: its peak memory is bounded too)

In ``expect``, ``{file}`` is the deck's path, ``{dir}`` the corpus folder, and
``{TOP_KEYS}``, ``{FLIGHT_KEYS}`` ... the allowed-key lists of
:mod:`gustloads.deck` (adding a key to the language does not break the corpus).

Every case runs three ways:

* in-process, as ``gustloads validate`` does it (``load_deck``, then the
  model checks): a :class:`DeckError` with exactly the expected message, that
  names a file and a line (hostile ones within 64 MiB of traced memory; no time is
  asserted: speed belongs to benchmarks/);
* through ``gustloads.cli.main(["validate", DECK])`` in-process: exit code 2,
  stdout empty, stderr exactly ``error: <message>``;
* a representative subset through the real CLI in subprocesses
  (``gustloads run DECK -o OUT --overwrite``): exit 2, one stderr line, no
  traceback, OUT byte-identical and nothing else written.

Decks that cannot live in the repository (a 5 MiB file, a 100 000-node
flood, a missing file) are generated in ``tmp_path`` with the same checks.
The tally of all bad inputs, here and in ``tests/unit/test_model_corpus.py``,
ends the pytest run: ``bad inputs tried N, rejected cleanly N``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tracemalloc
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from cli_in_process import cli_in_process
from hang_guard import hang_guard

from gustloads import deck as deck_module
from gustloads.builtin import BUILTIN_NAMES
from gustloads.deck import MAX_BYTES, load_deck
from gustloads.errors import DeckError, GustloadsError
from gustloads.jobs import CaseResult
from gustloads.results import ResultsWriter
from gustloads.runner import validate_deck

HERE = Path(__file__).resolve().parent
CORPUS = HERE / "corpus"
EXAMPLE = HERE.parents[1] / "decks" / "typical_section.yaml"
MEMORY_LIMIT = 64 << 20
"""Peak traced bytes of refusing a hostile deck: a bound on work, not a timing."""
HANG_GUARD_S = 30
"""Watchdog of a refusal that could block (a FIFO opened for reading): a hang fails the
test instead of stopping the run; no speed is asserted."""

_LISTS = {name: ", ".join(getattr(deck_module, name)) for name in (
    "TOP_KEYS", "FLIGHT_KEYS", "DISCRETE_KEYS", "CONTINUOUS_KEYS", "SOLVER_KEYS",
    "PSD_GRID_KEYS", "LIMITS_KEYS")}
_LISTS["BUILTIN_NAMES"] = ", ".join(BUILTIN_NAMES)


# --------------------------------------------------------------------------- the corpus


@dataclass(frozen=True)
class BadDeck:
    name: str
    path: Path
    what: str
    expect: str
    load_kwargs: dict = field(default_factory=dict)
    hostile: bool = False

    def message(self) -> str:
        return expand(self.expect, self.path)


def expand(template: str, path: Path) -> str:
    text = template.replace("{file}", str(path)).replace("{dir}", str(CORPUS))
    for name, joined in _LISTS.items():
        text = text.replace("{" + name + "}", joined)
    return text


def _read_case(path: Path) -> BadDeck:
    head = {}
    # latin-1 reads any byte: one corpus deck is deliberately not UTF-8
    for line in path.read_bytes().decode("latin-1").splitlines():
        if not line.startswith("# ") or ": " not in line:
            break
        key, _, value = line[2:].partition(": ")
        head[key] = value
    assert "bad input" in head and "expect" in head, f"{path.name}: header incomplete"
    return BadDeck(name=path.stem, path=path, what=head["bad input"], expect=head["expect"],
                   load_kwargs=json.loads(head.get("load_deck", "{}")),
                   hostile="hostile" in head)


CASES = [_read_case(p) for p in sorted(CORPUS.glob("*.yaml"))]
BY_NAME = {c.name: c for c in CASES}


def validate_in_process(path, **load_kwargs):
    """``gustloads validate`` without the command line (the same library call); the refusal."""
    try:
        validate_deck(load_deck(path, **load_kwargs))
    except GustloadsError as exc:
        return exc
    return None


def _check_refusal(err, expected: str, *, needs_line: bool = True) -> None:
    assert isinstance(err, DeckError), f"not refused as a DeckError: {err!r}"
    assert str(err) == expected
    assert err.file, "the message must name the file"
    if needs_line:
        assert err.line, "the message must name the line"


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_deck_refused_with_exact_message(case, record):
    with record(case.name):
        err = validate_in_process(str(case.path), **case.load_kwargs)
        _check_refusal(err, case.message())
        if case.hostile:
            tracemalloc.start()
            try:
                validate_in_process(str(case.path), **case.load_kwargs)
                peak = tracemalloc.get_traced_memory()[1]
            finally:
                tracemalloc.stop()
            assert peak < MEMORY_LIMIT, f"{case.name}: {peak / 2**20:.1f} MiB"


CLI_CASES = [c for c in CASES if not c.load_kwargs]


@pytest.mark.parametrize("case", CLI_CASES, ids=[c.name for c in CLI_CASES])
def test_bad_deck_cli_validate_one_line_exit_2(case, capsys, record):
    with record(case.name):
        code, out, err = cli_in_process(capsys, "validate", case.path)
        assert code == 2
        assert out == ""
        assert err == f"error: {case.message()}\n"


def test_corpus_is_large_and_every_kind_is_there():
    assert len(CASES) >= 60
    prefixes = {c.name.split("_")[0] for c in CASES}
    for kind in ("yaml", "unknown", "type", "missing", "speed", "density", "gradient",
                 "mach", "empty", "max", "alias", "deep", "python", "include"):
        assert kind in prefixes, kind
    for c in CASES:
        assert c.what and "TODO" not in c.expect, c.name


# --------------------------------------------------------------------------- generated decks


def _huge_file(tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_bytes(b"# padding\n" * (MAX_BYTES // 10) + b"#" * (MAX_BYTES % 10 + 1))
    return path, f"{path}: the deck is larger than the limit of {MAX_BYTES} bytes (5 MiB)", False


def _huge_scalar_under_the_limit(tmp_path):
    path = tmp_path / "long.yaml"
    path.write_text("format: gustloads-deck/1\ndescription: " + "x" * (MAX_BYTES - 1024) + "\n")
    return (path, f"{path}:1: missing required key 'model' at the top level (builtin:<name> "
                  f"or a model file)", True)


def _node_flood(tmp_path):
    path = tmp_path / "nodes.yaml"
    path.write_text("format: gustloads-deck/1\nname: [" + ", ".join(["1"] * 100_001) + "]\n")
    return path, f"{path}:2: more than 100000 YAML nodes: refused", True


def _deep_flood(tmp_path):
    path = tmp_path / "deep.yaml"
    path.write_text("format: gustloads-deck/1\nname: " + "[" * 100_000 + "]" * 100_000 + "\n")
    return path, f"{path}:2: nesting deeper than 64 levels: refused", True


def _missing_file(tmp_path):
    path = tmp_path / "absent.yaml"
    return (path, f"{path}: cannot read the deck '{path}': No such file or directory", False)


def _fifo_include(tmp_path):
    # a named pipe in the deck's folder: opening it would wait for a writer forever
    os.mkfifo(tmp_path / "common.yaml")
    path = tmp_path / "top.yaml"
    path.write_text("format: gustloads-deck/1\ninclude: common.yaml\n")
    return (path, f"{path}:2, key 'include': an included deck '{tmp_path / 'common.yaml'}' is "
                  f"not a regular file", True)


def _fifo_psd_file(tmp_path):
    os.mkfifo(tmp_path / "psd.csv")
    path = tmp_path / "deck.yaml"
    path.write_text("format: gustloads-deck/1\nmodel: builtin:typical-section\n"
                    "flight: {mach: 0.0, tas_mps: 100.0, density_kgm3: 1.225}\n"
                    "gusts:\n  - kind: continuous\n    spectrum: tabulated\n"
                    "    psd_file: psd.csv\n")
    return (path, f"{path}:7, key 'gusts[0].psd_file': the PSD file "
                  f"'{tmp_path / 'psd.csv'}' is not a regular file", True)


def _one_g_deck(tmp_path, table: str):
    path = tmp_path / "deck.yaml"
    path.write_text("format: gustloads-deck/1\nmodel: builtin:typical-section\n"
                    "flight: {mach: 0.0, tas_mps: 100.0, density_kgm3: 1.225}\n"
                    "gusts:\n  - {kind: discrete, gradient_m: 10.0, amplitude_mps: 1.0}\n"
                    f"one_g: {{table: {table}}}\n")
    return path


def _fifo_one_g_table(tmp_path):
    os.mkfifo(tmp_path / "one_g.csv")  # reading it blocked validate forever (issue 20)
    path = _one_g_deck(tmp_path, "one_g.csv")
    return (path, f"{path}:6, key 'one_g.table': the 1-g table "
                  f"'{tmp_path / 'one_g.csv'}' is not a regular file", True)


SECRET = "API_TOKEN=s3cr3t-value"


def _one_g_table_of_another_kind(tmp_path):
    """A file of another kind named as a 1-g table: refused without echoing its text."""
    (tmp_path / "env").write_text(f"{SECRET}\nHOME=/root\n")
    path = _one_g_deck(tmp_path, "env")
    return (path, f"{path}:6, key 'one_g.table': {tmp_path / 'env'}:1: header column 1 is "
                  f"not a column name (expected key columns such as mass_case, altitude_m, "
                  f"eas_mps, and output names): not a 1-g table", True)


def _one_g_table_with_a_secret_cell(tmp_path):
    (tmp_path / "t.csv").write_text(f"eas_mps,lift\n{SECRET},700.0\n")
    path = _one_g_deck(tmp_path, "t.csv")
    return (path, f"{path}:6, key 'one_g.table': {tmp_path / 't.csv'}: row 2, column "
                  f"'eas_mps': expected a number", True)


GENERATED = {"huge_file": _huge_file, "huge_scalar_under_the_limit": _huge_scalar_under_the_limit,
             "node_flood": _node_flood, "deep_flood_100000": _deep_flood,
             "missing_file": _missing_file, "fifo_include": _fifo_include,
             "fifo_psd_file": _fifo_psd_file, "fifo_one_g_table": _fifo_one_g_table,
             "one_g_table_of_another_kind": _one_g_table_of_another_kind,
             "one_g_table_with_a_secret_cell": _one_g_table_with_a_secret_cell}
# the 5 MiB parse is the slow tier's (~4 s); the fast tier keeps the size refusal (huge_file)
SLOW_GENERATED = {"huge_scalar_under_the_limit"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW_GENERATED
                                  else n for n in GENERATED])
def test_generated_bad_deck(name, tmp_path, capsys, record):
    with record(f"generated:{name}"):
        path, expected, needs_line = GENERATED[name](tmp_path)
        with hang_guard(HANG_GUARD_S, f"validate {name}"):  # a blocking open (a FIFO)
            err = validate_in_process(str(path))
        _check_refusal(err, expected, needs_line=needs_line)
        code, out, stderr = cli_in_process(capsys, "validate", path)
        assert (code, out, stderr) == (2, "", f"error: {expected}\n")


def test_deck_that_is_a_folder_is_refused_by_the_library(tmp_path, record):
    # (the command line refuses a folder already as a click usage error)
    with record("generated:folder"):
        err = validate_in_process(str(tmp_path))
        _check_refusal(err, f"{tmp_path}: cannot read the deck '{tmp_path}': Is a directory",
                       needs_line=False)


def test_outside_include_is_read_when_allowed(tmp_path):
    """The escape refused in the corpus works when the caller allows it."""
    (tmp_path / "common.yaml").write_text(
        "model: builtin:typical-section\nflight: {mach: 0.0, tas_mps: 100.0, "
        "density_kgm3: 1.225}\ngusts:\n  - {kind: discrete, gradient_m: 10.0, "
        "amplitude_mps: 1.0}\n")
    sub = tmp_path / "sub"
    sub.mkdir()
    top = sub / "top.yaml"
    top.write_text("format: gustloads-deck/1\ninclude: ../common.yaml\n")
    with pytest.raises(DeckError, match="leaves the deck's folder"):
        load_deck(top)
    assert len(load_deck(top, allow_outside_includes=True).cases) == 1


def test_max_cases_is_a_refusal_unless_forced():
    case = BY_NAME["max_cases_argument"]
    with pytest.raises(DeckError):
        load_deck(case.path, max_cases=1)
    assert len(load_deck(case.path).cases) == 2  # the default limit lets it through
    big = BY_NAME["max_cases_in_deck"]
    assert len(load_deck(big.path, max_cases=3).cases) == 3  # the caller overrides the deck


# --------------------------------------------------------------------------- the real CLI

SUBPROCESS_CASES = ("yaml_unclosed_flow_list", "unknown_flight_key", "type_speed_word",
                    "missing_model", "speed_nan", "mach_outside_aero_sets", "max_cases_in_deck",
                    "alias_bomb", "python_object_new", "include_escape")


@pytest.fixture(scope="module")
def precious(tmp_path_factory) -> bytes:
    """The bytes of a real, complete results file (what a bad run must not touch)."""
    d = load_deck(EXAMPLE)
    out = tmp_path_factory.mktemp("precious") / "out.h5"
    with ResultsWriter(out, cases=d.cases, output_names=["lift"], output_units=["N/m"],
                       deck_sha256=d.sha256, deck_text=d.text, deck_file=str(EXAMPLE),
                       model_name="typical-section", model_sha256="0" * 64,
                       generated_by="test") as w:
        w.write([CaseResult(c.index, "failed", error="not run") for c in d.cases])
    return out.read_bytes()


@pytest.fixture(scope="module")
def cli_runs(tmp_path_factory, precious):
    """Every subprocess case, started at once (each is a fresh interpreter: ~1 s)."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(HERE.parents[1]),
                                                      env.get("PYTHONPATH")]))
    procs = {}
    for name in SUBPROCESS_CASES:
        work = tmp_path_factory.mktemp(name)
        out = work / "out.h5"
        out.write_bytes(precious)
        cmd = [sys.executable, "-m", "gustloads.cli", "run", str(BY_NAME[name].path), "-o",
               str(out), "--overwrite", "-q"]
        procs[name] = (work, out, subprocess.Popen(cmd, cwd=work, env=env, text=True,
                                                   stdout=subprocess.PIPE,
                                                   stderr=subprocess.PIPE))
    runs = {}
    for name, (work, out, p) in procs.items():
        try:
            stdout, stderr = p.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            p.kill()
            stdout, stderr = p.communicate()
        runs[name] = (work, out, p.returncode, stdout, stderr)
    return runs


@pytest.mark.parametrize("name", SUBPROCESS_CASES)
def test_real_cli_run_refuses_and_leaves_the_output_alone(name, cli_runs, precious, record):
    with record(name):
        work, out, code, stdout, stderr = cli_runs[name]
        assert "Traceback" not in stderr
        assert code == 2, stderr
        assert stderr.splitlines() == [f"error: {BY_NAME[name].message()}"]
        assert stdout == ""
        assert out.read_bytes() == precious
        assert sorted(p.name for p in work.iterdir()) == ["out.h5"]  # no .partial, no "pwned"


def test_subset_covers_enough_of_the_corpus():
    assert len(SUBPROCESS_CASES) >= 10
    assert set(SUBPROCESS_CASES) <= set(BY_NAME)


def test_zz_every_bad_deck_was_rejected_cleanly(bad_input_tally):
    """Last in this module: every case above ran and none failed."""
    tally = bad_input_tally
    tried = tally.bad_tried.get(__name__, set())
    failed = tally.bad_failed.get(__name__, set())
    if not tried:
        pytest.skip("run together with the corpus tests")
    assert len(tried) >= 60
    assert not failed, f"not rejected cleanly: {sorted(failed)}"
