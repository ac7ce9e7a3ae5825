"""The one in-process CLI runner of the tests (no subprocess: capsys sees the output)."""

from __future__ import annotations

from gustloads.cli import main


def cli_in_process(capsys, *args) -> tuple[int, str, str]:
    """Run ``gustloads ARGS`` through ``gustloads.cli.main``; (exit code, stdout, stderr)."""
    capsys.readouterr()
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err
