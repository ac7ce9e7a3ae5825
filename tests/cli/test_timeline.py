"""GUSTLOADS_TIMELINE: the time stamps of a run's phases, parent and workers, for benchmarks."""

import os
import subprocess
import sys
from pathlib import Path

from gustloads import timeline

ROOT = Path(__file__).resolve().parents[2]
DECK = """format: gustloads-deck/1
model: builtin:typical-section
flight: {mach: 0.0, tas_mps: [80.0, 100.0], density_kgm3: 1.225}
gusts:
  - {kind: discrete, gradient_m: [10.0, 25.0], amplitude_mps: 1.0}
"""
"""Two flight conditions: two jobs, so that -j 2 starts two workers."""


def test_mark_appends_one_json_line_only_when_asked(tmp_path, monkeypatch):
    path = tmp_path / "tl.jsonl"
    monkeypatch.delenv(timeline.TIMELINE_ENV, raising=False)
    timeline.mark("nothing")
    assert not path.exists()
    monkeypatch.setenv(timeline.TIMELINE_ENV, str(path))
    timeline.mark("a", cases=3)
    timeline.mark("b")
    ev = timeline.read(path)
    assert [e["event"] for e in ev] == ["a", "b"] and ev[0]["cases"] == 3
    assert ev[0]["pid"] == os.getpid() and ev[0]["t"] <= ev[1]["t"]


def test_a_j2_run_records_the_parent_and_its_workers(tmp_path):
    path = tmp_path / "tl.jsonl"
    deck = tmp_path / "two.yaml"
    deck.write_text(DECK)
    env = {**os.environ, timeline.TIMELINE_ENV: str(path)}
    r = subprocess.run([sys.executable, "-m", "gustloads.cli", "run", str(deck), "-o",
                        str(tmp_path / "o.h5"), "-j", "2", "-q"], capture_output=True,
                       text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    ev = timeline.read(path)
    parent = ev[0]["pid"]
    mine = [e["event"] for e in ev if e["pid"] == parent]
    # the fork server starts before this process imports numpy and the runner
    order = ["run command", "fork server started", "imports", "deck read", "writer open",
             "finishing", "finished", "run command done"]
    assert [e for e in mine if e in order] == order
    received = [e["cases"] for e in ev if e["pid"] == parent and e["event"] == "batch received"]
    assert sum(received) == 4
    workers = {e["pid"] for e in ev if e["event"] == "task start"}
    assert workers and parent not in workers
    ends = [e for e in ev if e["event"] == "task end"]
    assert len(ends) == sum(e["event"] == "task start" for e in ev)


def test_the_fork_server_module_imports_no_numpy():
    code = ("import sys, gustloads.forkserver; "
            "print(','.join(m for m in ('numpy', 'h5py', 'yaml', 'gustloads.runner') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == ""


def test_workers_import_the_parents_gustloads_not_the_current_folders(tmp_path):
    """Run from a folder holding another 'gustloads' (a checkout), -j 2 workers still run
    the code the parent imported: the fork server gets the parent's module path."""
    # another gustloads there: importable (a fork server would preload it), but empty
    for mod in ("__init__", "runner/__init__", "runner/solve_job", "runner/executors",
                "model/__init__", "model/hdf5"):
        f = tmp_path / "gustloads" / f"{mod}.py"
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text("")
    deck = tmp_path / "two.yaml"
    deck.write_text(DECK)
    code = (f"import sys; sys.path.insert(0, {str(ROOT)!r}); "
            f"from gustloads.cli import main; main()")
    r = subprocess.run([sys.executable, "-c", code, "run", str(deck), "-o",
                        str(tmp_path / "o.h5"), "-j", "2", "-q"], capture_output=True,
                       text=True, cwd=tmp_path, timeout=300,
                       env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"})
    assert r.returncode == 0, r.stderr[-2000:]
    from gustloads.results import read_results

    assert list(read_results(tmp_path / "o.h5").cases["status"]) == ["ok"] * 4
