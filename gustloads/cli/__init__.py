"""Command-line interface: a thin click layer over the library.

One module per command family, each only parsing options, calling the
library and printing: :mod:`~gustloads.cli.run` (run, validate),
:mod:`~gustloads.cli.inspect` (info, expand, envelope, report, diff, export),
:mod:`~gustloads.cli.model` (model import-nastran | export-op4 | export-ss | build)
and :mod:`~gustloads.cli.plot` (plot).

Exit codes (:data:`EXIT_CODES`, also in ``gustloads --help``): 0 success; 1
``diff`` found differences, ``info --verify`` a checksum mismatch, or
``run --strict`` warnings; 2 bad input or refused operation (one line on
stderr, a traceback only with ``--debug``); 3 the run finished but some
cases failed (recorded in ``/cases``); 130 interrupted.
"""

from __future__ import annotations

import contextlib
import sys

import click

from gustloads import __version__
from gustloads.cli.common import CONTEXT, EXIT_BAD_INPUT, EXIT_CASES_FAILED, EXIT_DIFFERENT
from gustloads.errors import GustloadsError
from gustloads.threads import one_blas_thread

__all__ = ["EXIT_BAD_INPUT", "EXIT_CASES_FAILED", "EXIT_CODES", "EXIT_DIFFERENT", "cli", "main"]


EXIT_CODES = """\b
Exit codes:
  0    success
  1    diff: differences beyond tolerance; info --verify: checksum mismatch;
       run --strict: some case carries a warning
  2    bad input or refused operation (one line on stderr; --debug: traceback)
  3    run finished, but some cases failed (recorded in /cases)
  130  interrupted (run: resume with --resume)
'-' as a file name is stdin (a deck or an HDF5 input) or stdout (an output).
"""


class _Commands(click.Group):
    """The command group, its command modules imported when a command line is read.

    Not when :mod:`gustloads.cli` is: the imports (numpy, h5py ...) then run inside
    :func:`main`, where a Ctrl-C is ``aborted``, exit 130, not a traceback (REVIEW11 F3).
    """

    def get_command(self, ctx, cmd_name):
        """Return the command ``cmd_name``, the command modules imported first."""
        _register()
        return super().get_command(ctx, cmd_name)

    def list_commands(self, ctx):
        """Return the command names, the command modules imported first."""
        _register()
        return super().list_commands(ctx)


@click.group(cls=_Commands, context_settings=CONTEXT, epilog=EXIT_CODES,
             invoke_without_command=True)
@click.version_option(__version__, prog_name="gustloads")
@click.option("--debug", is_flag=True, help="Show tracebacks on errors.")
@click.pass_context
def cli(ctx, debug):
    """gustloads: batch aeroservoelastic gust loads (first-order, transcendental aero)."""
    ctx.obj = {"debug": debug}
    if ctx.invoked_subcommand is None:  # plain `gustloads`: the help, not an error
        click.echo(ctx.get_help())


def _register() -> None:
    """Add the commands to :data:`cli`: their modules are imported here (then cached)."""
    from gustloads.cli import inspect, model, plot, run

    for command in (run.run, run.validate, inspect.info, inspect.expand, inspect.envelope,
                    inspect.report, inspect.diff_cmd, model.model_group, plot.plot_cmd,
                    inspect.export_cmd, inspect.deck_schema_cmd):
        cli.add_command(command)  # idempotent: the same name, the same command


MAX_ERRORS = 20
"""Errors of one deck printed (validate --max-errors changes it)."""


def error_lines(exc: GustloadsError, limit: int = MAX_ERRORS) -> list[str]:
    """One line per error: the errors of a DeckErrors (up to ``limit``), else the one."""
    from gustloads.errors import DeckErrors

    if not isinstance(exc, DeckErrors):
        return [str(exc)]
    lines = [str(e) for e in exc.errors[:limit]]
    if len(exc.errors) > limit:
        lines.append(f"... {len(exc.errors) - limit} more errors (--max-errors)")
    return lines


def main(argv=None):
    """Entry point: turn GustloadsError into one line and exit code 2.

    Called without ``argv`` (the ``gustloads`` program, ``python -m gustloads.cli``), the
    process then ends once the command has: stdout and stderr flushed and the exit
    handlers run (:func:`_end_process`), without the interpreter's teardown of every
    module and object (about 0.05-0.1 s after a run, paid by whoever waits for the
    process). With ``argv`` (in-process callers, tests) it raises SystemExit as before.
    """
    if argv is not None:
        return _main(list(argv))
    try:
        _main(sys.argv[1:])
    except SystemExit as exc:
        _end_process(exc.code)
        raise
    _end_process(None)


def _end_process(code) -> None:
    """End this process with ``sys.exit(code)``'s status, skipping the interpreter teardown.

    Only when nothing but daemon threads is left (a non-daemon thread would be joined
    at a normal exit; then this returns and the caller exits normally). The exit
    handlers (:mod:`atexit`: h5py, multiprocessing, logging, an abandoned results file's
    own handler) run first, as at a normal exit; then stdout and stderr are flushed.
    """
    import atexit
    import threading

    from gustloads.exits import end_process

    if any(t.is_alive() and not t.daemon for t in threading.enumerate()
           if t is not threading.main_thread()):
        return
    if code is None:
        status = 0
    elif isinstance(code, int):
        status = code & 0xFF
    else:  # sys.exit("message"): the message on stderr, status 1
        with contextlib.suppress(Exception):
            print(code, file=sys.stderr)
        status = 1
    atexit._run_exitfuncs()
    end_process(status, flush_failed=120)  # a failed flush: 120, as Python's own exit


def _main(args: list) -> None:
    """Run the command line ``args``; GustloadsError as one line and SystemExit(2)."""
    one_blas_thread()
    debug = "--debug" in args
    try:
        cli.main(args=args, prog_name="gustloads", standalone_mode=False)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.ClickException as exc:
        if debug:
            raise
        # one line, like every other refusal (click's own form adds usage lines)
        ctx = getattr(exc, "ctx", None)
        where = ctx.command_path if ctx is not None else "gustloads"
        click.echo(f"error: {exc.format_message()} (see {where} --help)", err=True)
        sys.exit(EXIT_BAD_INPUT)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    except GustloadsError as exc:
        if debug:
            raise
        for line in error_lines(exc):
            click.echo(f"error: {line}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    except OSError as exc:  # a full disk, a permission, anywhere a command reads or writes
        if debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        click.echo(f"error: {where}{exc.strerror or exc}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        sys.exit(130)
