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


def interrupt_after_batches(monkeypatch, n: int = 1):
    """Make the runs that follow stop as Ctrl-C does after their first ``n`` batches.

    ``gustloads.runner.pipeline.run_cases`` raises KeyboardInterrupt when asked for batch
    ``n``; returns the undo (the real ``run_cases`` back).
    """
    from gustloads.runner import pipeline

    real = pipeline.run_cases

    def stopping(*a, **kw):
        for i, batch in enumerate(real(*a, **kw)):
            if i == n:
                raise KeyboardInterrupt
            yield batch

    monkeypatch.setattr(pipeline, "run_cases", stopping)
    return lambda: monkeypatch.setattr(pipeline, "run_cases", real)
