"""End to end: build the DC3 from its files with the CLI, run decks/dc3_cs25.yaml on it.

Slow (two full builds of 1056 boxes x 14 k, about 2-4 min each on 2 cores): make test-slow.
"""

import subprocess
import sys
from pathlib import Path

import h5py
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.slow


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "gustloads.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=1800, cwd=cwd)


def _fingerprint(stdout: str) -> str:
    return stdout.strip().splitlines()[-1].rsplit("fingerprint ", 1)[1]


def test_dc3_builds_twice_identically_and_its_deck_runs_all_ok(tmp_path):
    pytest.importorskip("panelaero")
    spec = ROOT / "examples" / "dc3" / "dc3.yaml"
    a = _cli("model", "build-fe", spec, "-o", tmp_path / "a.h5", "-q")
    assert a.returncode == 0, a.stderr
    b = _cli("model", "build-fe", spec, "-o", tmp_path / "b.h5", "-q")
    assert b.returncode == 0, b.stderr
    assert _fingerprint(a.stdout) == _fingerprint(b.stdout)

    deck = yaml.safe_load((ROOT / "decks" / "dc3_cs25.yaml").read_text())
    deck["model"] = str(tmp_path / "a.h5")
    dpath = tmp_path / "dc3_cs25.yaml"
    dpath.write_text(yaml.safe_dump(deck, sort_keys=False))
    r = _cli("run", dpath, "-o", tmp_path / "out.h5", "-q")
    assert r.returncode == 0, r.stderr
    with h5py.File(tmp_path / "out.h5", "r") as f:
        status = [s.decode() for s in f["cases/status"][()]]
    assert len(status) == 21 and set(status) == {"ok"}
