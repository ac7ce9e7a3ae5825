"""The program's end (``gustloads.cli.main()`` without argv): no interpreter teardown, but
the same exit status, every byte of output, the exit handlers and non-daemon threads."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _program(tmp_path, argv, before="") -> subprocess.CompletedProcess:
    """Run ``main()`` as the program does, with ``argv`` and some set-up code first."""
    code = (f"import sys; sys.path.insert(0, {str(ROOT)!r})\n{before}\n"
            f"sys.argv = ['gustloads', *{list(map(str, argv))!r}]\n"
            f"from gustloads.cli import main\nmain()\nprint('not reached')\n")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)


def test_the_program_ends_with_its_output_flushed_and_exit_handlers_run(tmp_path):
    mark = tmp_path / "handler-ran"
    r = _program(tmp_path, ["deck-schema"], before=(
        f"import atexit\natexit.register(lambda: open({str(mark)!r}, 'w').write('ran'))"))
    assert r.returncode == 0, r.stderr[-2000:]
    assert "not reached" not in r.stdout
    assert json.loads(r.stdout)["$schema"]  # the whole document, flushed
    assert mark.read_text() == "ran"


def test_the_program_keeps_the_commands_exit_status(tmp_path):
    r = _program(tmp_path, ["run", "missing.yaml", "-o", "x.h5"])
    assert r.returncode == 2
    assert r.stderr.startswith("error: ") and "missing.yaml" in r.stderr
    assert not (tmp_path / "x.h5").exists()
    r = _program(tmp_path, ["no-such-command"])
    assert r.returncode == 2 and "no-such-command" in r.stderr
    r = _program(tmp_path, ["--version"])
    assert r.returncode == 0 and "gustloads" in r.stdout and "not reached" not in r.stdout


def test_the_program_waits_for_a_non_daemon_thread_as_a_normal_exit_does(tmp_path):
    done = tmp_path / "thread-done"
    r = _program(tmp_path, ["--version"], before=(
        "import threading, time\n"
        f"def late():\n    time.sleep(0.5)\n    open({str(done)!r}, 'w').write('done')\n"
        "threading.Thread(target=late).start()"))
    assert r.returncode == 0, r.stderr[-2000:]
    assert done.read_text() == "done"


def test_ctrl_c_while_the_commands_are_imported_is_aborted_not_a_traceback(tmp_path):
    """REVIEW11 F3: the command modules (and numpy, h5py ...) were imported with
    ``gustloads.cli`` itself, before ``main`` could catch anything: a Ctrl-C in a run's
    first half second was a traceback and exit 1. They are imported when the command line
    is read now, inside ``main``: ``aborted``, exit 130 (a KeyboardInterrupt raised by an
    import hook plays the Ctrl-C)."""
    deck = tmp_path / "deck.yaml"
    deck.write_text("format: gustloads-deck/1\nmodel: builtin:typical-section\n"
                    "flight: {mach: 0.0, tas_mps: 100.0, density_kgm3: 1.225}\n"
                    "gusts: [{kind: discrete, gradient_m: 10.0, amplitude_mps: 1.0}]\n")
    r = _program(tmp_path, ["validate", deck], before=(
        "class Interrupting:\n"
        "    def find_spec(self, name, path, target=None):\n"
        "        if name == 'gustloads.cli.inspect':\n"
        "            raise KeyboardInterrupt\n"
        "sys.meta_path.insert(0, Interrupting())"))
    assert r.returncode == 130, r.stderr[-2000:]
    assert "Traceback" not in r.stderr and r.stderr.strip().endswith("aborted")
