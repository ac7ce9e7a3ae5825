"""``gustloads run`` and ``gustloads validate``: parse options, call the pipeline, print."""

from __future__ import annotations

import os
import sys
import time

import click

from gustloads.cli.common import EXIT_BAD_INPUT, EXIT_CASES_FAILED, EXIT_WARNINGS
from gustloads.errors import GustloadsError


class _Progress:
    """Cases/s and ETA on a TTY, plain periodic lines otherwise, nothing when quiet."""

    def __init__(self, total: int, quiet: bool):
        self.total = total
        self.quiet = quiet
        self.done = 0
        self.t0 = time.monotonic()
        self.last = 0.0
        self.tty = sys.stderr.isatty()

    def update(self, n: int, failed: int):
        self.done += n
        if self.quiet:
            return
        now = time.monotonic()
        if not (self.tty or now - self.last >= 10 or self.done == self.total):
            return
        self.last = now
        el = max(now - self.t0, 1e-9)
        rate = self.done / el
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        msg = (f"{self.done}/{self.total} cases, {rate:.1f} cases/s, ETA {eta:.0f} s"
               + (f", {failed} failed" if failed else ""))
        if self.tty:
            click.echo("\r" + msg.ljust(70), err=True, nl=self.done == self.total)
        else:
            click.echo(msg, err=True)


def deck_models(deck: str) -> tuple[str, ...]:
    """Guess the model of a deck file from its top-level ``model:`` line, before reading it.

    For the fork server to load it while this process reads the deck
    (:mod:`gustloads.runner.preload`). The reference resolved as the deck reader does
    (``builtin:`` names as they are, files from the deck's folder); () for stdin, a file
    that is not a regular one (a pipe is not read here), an unreadable file, a mass-case
    sweep (``models``), a list or no such line. Only a hint:
    a wrong guess costs the server one model load, never a result (the workers solve on
    the models of the deck as read).
    """
    import re
    import stat
    from pathlib import Path

    if deck == "-":
        return ()
    try:
        if not stat.S_ISREG(os.stat(deck).st_mode):  # a pipe must be left to the reader
            return ()
        with open(deck, "rb") as fh:
            text = fh.read(1 << 20).decode("utf-8", "replace")
    except OSError:
        return ()
    if re.search(r"^models[ \t]*:", text, re.M):
        return ()
    found = re.findall(r"^model[ \t]*:[ \t]*(['\"]?)([^'\"\s#\[{]+)\1[ \t]*(?:#.*)?$", text,
                       re.M)
    if len(found) != 1:
        return ()
    ref = found[0][1]
    if ref.startswith("builtin:"):
        return (ref,)
    p = Path(ref).expanduser()
    return (str((p if p.is_absolute() else Path(deck).parent / p).resolve()),)


def read_deck(deck: str, **kw):
    """Load DECK, or the deck text on stdin for ``-`` (relative paths from the current folder)."""
    from gustloads.deck import MAX_BYTES, load_deck, parse_deck
    from gustloads.errors import DeckError

    if deck == "-":
        from gustloads.cli.dash import binary_stream

        # the same size limit as a deck file, read no further than one byte past it
        data = binary_stream("stdin").read(MAX_BYTES + 1)
        if len(data) > MAX_BYTES:
            raise DeckError(f"the deck is larger than the limit of {MAX_BYTES} bytes (5 MiB)",
                            file="<stdin>")
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise DeckError(f"not valid UTF-8 text (byte offset {exc.start})", file="<stdin>",
                            line=data[: exc.start].count(b"\n") + 1) from None
        return parse_deck(text, file="<stdin>", base_dir=os.getcwd(), **kw)
    return load_deck(deck, **kw)


RUN_EPILOG = """\b
Exit codes: 0 every case ok (warnings are summarised on stderr);
1 --strict and some case has a warning; 2 bad input or refused (nothing
written); 3 some cases failed (recorded in /cases); 130 interrupted (resume
with --resume). DECK '-' reads the deck from stdin; -o - writes the results
file to stdout when the run is complete.
"""


@click.command(epilog=RUN_EPILOG)
@click.argument("deck", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("-o", "--output", "out", required=True,
              type=click.Path(dir_okay=False, allow_dash=True),
              help="Results file (HDF5) to create; '-': stdout, once complete.")
@click.option("-j", "--jobs", default=1, show_default=True, type=click.IntRange(1, 512),
              help="Worker processes.")
@click.option("--overwrite", is_flag=True, help="Replace an existing results file, and a "
              "stale OUTPUT.partial that no live run holds.")
@click.option("--resume", is_flag=True,
              help="Finish an interrupted run from OUTPUT.partial (same deck and model only); "
                   "with nothing to resume, start a fresh run (with a notice).")
@click.option("--resume-any-version", "any_version", is_flag=True,
              help="With --resume: accept a .partial started by another gustloads version "
                   "(recorded in the file as resumed_by).")
@click.option("--job-timeout", type=click.FloatRange(min=0, min_open=True), default=None,
              metavar="SECONDS", help="A job (group of cases) still running after this "
              "long is stopped and retried once; then its cases fail (process executors; refused "
              "with dask, docs/scale-out.md).")
@click.option("--strict", is_flag=True,
              help="Exit 1 when any case carries a warning (informational labels aside).")
@click.option("-q", "--quiet", is_flag=True,
              help="No progress output (the warning summary is still printed).")
@click.option("--executor", type=click.Choice(["process", "dask", "dask-local"]),
              default="process", show_default=True,
              help="Where jobs run: local processes, a dask scheduler, or a local dask cluster.")
@click.option("--scheduler", default=None, help="dask scheduler address (--executor dask).")
@click.option("--allow-outside-includes", is_flag=True,
              help="Let the deck include files outside its folder.")
@click.option("--keep-time", "keep", multiple=True, metavar="PATTERN",
              help="Keep time histories / PSDs in /timeseries for case ids matching this glob "
                   "(repeatable).")
@click.option("--keep-output", "keep_outputs", multiple=True, metavar="NAME",
              help="With --keep-time: only these outputs (repeatable; default all).")
@click.option("--correlated", type=click.Choice(["all", "critical"]), default="all",
              show_default=True,
              help="Discrete cases whose correlated loads go to /correlated: every one "
                   "(2 ny^2 x 8 bytes a case), or only the envelope-critical ones.")
def run(deck, out, jobs, overwrite, resume, any_version, job_timeout, strict, quiet,
        executor, scheduler, allow_outside_includes, keep, keep_outputs, correlated):
    """Run every case of DECK and write peak and rms loads to OUTPUT."""
    import gc

    from gustloads.timeline import mark

    mark("run command")
    # no cyclic collection during the start-up's imports and deck expansion (10-15 % of
    # their CPU: each collection walks every module object made so far, and none of them
    # is garbage); a forked fork server starts so too, and enables it after its preload
    collecting = gc.isenabled()
    gc.disable()
    try:
        if jobs > 1 and executor == "process":
            from gustloads.forkserver import start_fork_server

            # first: the workers' imports, and the deck's model, beside this process's
            # own imports and deck reading
            start_fork_server(models=deck_models(deck))
            mark("fork server started")
        from gustloads.deck import keep_time
        from gustloads.runner import run_deck  # noqa: F401 - imported here, timed as imports

        mark("imports")
        d = read_deck(deck, allow_outside_includes=allow_outside_includes)
        mark("deck read", cases=len(d.cases))
        if keep:
            d = keep_time(d, keep, keep_outputs)
        # the deck's cases live for the whole run: the collector need not walk them again
        # at every collection the run's allocations trigger (about 0.05 s of the CS-25
        # run's parent); unfrozen after it (a process running commands in turn frees them)
        gc.freeze()
    finally:
        if collecting:
            gc.enable()
    try:
        return _run(d, deck, out, jobs, overwrite, resume, any_version, job_timeout, strict,
                    quiet, executor, scheduler, correlated)
    finally:
        gc.unfreeze()


def _run(d, deck, out, jobs, overwrite, resume, any_version, job_timeout, strict, quiet,
         executor, scheduler, correlated):
    """Run a read deck: the ``run`` command after its start-up (summary, exit status)."""
    from gustloads.deck.plausibility import plausibility
    from gustloads.runner import load_model
    from gustloads.timeline import mark

    printed = []

    def plausible():  # while the workers start (run_deck calls it); once
        if printed:
            return
        printed.append(True)
        for w in plausibility(d, load_model):
            click.echo(f"warning: {w}", err=True)
        mark("plausibility checked")

    try:
        return _run_checked(d, deck, out, jobs, overwrite, resume, any_version, job_timeout,
                            strict, quiet, executor, scheduler, correlated, plausible)
    except GustloadsError:
        plausible()  # a refused run warns too, before its error line (no-op if printed)
        raise


def _run_checked(d, deck, out, jobs, overwrite, resume, any_version, job_timeout, strict,
                 quiet, executor, scheduler, correlated, plausible):
    """:func:`_run` with ``plausible``, the deck's warnings printed once, before solving."""
    from gustloads.runner import RunInterrupted, run_deck
    from gustloads.timeline import mark

    if executor == "dask" and not scheduler:
        raise GustloadsError("--executor dask needs --scheduler ADDRESS (or use dask-local)")
    to_stdout = out == "-"
    folder = None
    if to_stdout:
        if resume:
            raise GustloadsError("-o -: nothing to resume on stdout; write to a file")
        from gustloads import owned

        # an owned folder: removed on exit, and by the next run if this one is killed
        folder = owned.make(owned.RUN_PREFIX)
        out = os.path.join(folder, "results.h5")
    try:
        progress = None

        def start(done: int, todo: int):
            nonlocal progress
            progress = _Progress(todo, quiet)
            if done and not quiet:
                click.echo(f"resuming: {done} cases already done, {todo} to go", err=True)

        try:
            s = run_deck(d, out, deck_file="<stdin>" if deck == "-" else deck, executor=executor,
                         processes=jobs, scheduler=scheduler, overwrite=overwrite, resume=resume,
                         resume_any_version=any_version, job_timeout=job_timeout,
                         correlated=correlated, before_solving=plausible,
                         warn=lambda msg: click.echo(f"warning: {msg}", err=True),
                         on_start=start, on_batch=lambda n, failed: progress.update(n, failed))
        except RunInterrupted as exc:
            if to_stdout:  # the temporary file goes with this process: nothing to resume
                click.echo(f"\ninterrupted: {exc.written} of {exc.total} cases done, none kept "
                           f"(-o - sends the results file only once it is complete); run again",
                           err=True)
                sys.exit(130)
            click.echo(f"\ninterrupted: {exc.written} of {exc.total} cases kept in {out}.partial; "
                       f"finish with: gustloads run {deck} -o {out} --resume", err=True)
            sys.exit(130)
        mark("run returned")
        if s.already_complete:
            click.echo(f"{out}: complete, nothing to resume (removed the journal and lock its "
                       f"finished run left)", err=True)
            return
        if jobs > 1 and executor == "process":
            from gustloads.forkserver import release_fork_server

            release_fork_server()  # its teardown beside this process's summary and exit
        summary = _warning_summary(out, s.case_warnings)
        where = "stdout" if to_stdout else out
        if not quiet:
            click.echo(f"wrote {where}: {s.n_run} cases run ({s.n_run - s.n_failed} ok, "
                       f"{s.n_failed} not ok), {s.n_frf} frequency-response evaluations, in "
                       f"{s.elapsed_s:.3f} s", err=True)
        if summary.kinds:
            for line in summary.lines():
                click.echo(line, err=True)
        if to_stdout:
            import shutil

            from gustloads.cli.dash import binary_stream

            with open(out, "rb") as fh:
                shutil.copyfileobj(fh, binary_stream("stdout"))
        mark("run command done")
        if s.n_failed:
            sys.exit(EXIT_CASES_FAILED)
        if strict and summary.n_warned:
            click.echo(f"--strict: {summary.n_warned} cases with warnings", err=True)
            sys.exit(EXIT_WARNINGS)
    finally:
        if folder is not None:
            owned.release(folder)


def _warning_summary(path, kept=None):
    """Return the warning summary of the cases of a results file just written.

    ``kept``: (ids, texts) as the writer kept them (:attr:`RunSummary.case_warnings`),
    instead of reading the two columns back from the file.
    """
    import itertools

    from gustloads.results import read_case_warnings
    from gustloads.warnsummary import summarize_warnings

    if kept is not None:
        return summarize_warnings(*kept)

    # streamed a block of cases at a time: zip takes the two tees in step, so neither
    # buffers more than one case
    pairs = (p for ids, texts in read_case_warnings(path) for p in zip(ids, texts))
    a, b = itertools.tee(pairs)
    return summarize_warnings((p[0] for p in a), (p[1] for p in b))


VALIDATE_EPILOG = """\b
Exit codes: 0 valid (plausibility warnings on stderr); 2 invalid: every
error found, up to --max-errors, one per line as file:line: key: message.
"""


@click.command(epilog=VALIDATE_EPILOG)
@click.argument("deck", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--allow-outside-includes", is_flag=True,
              help="Let the deck include files outside its folder.")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON document "
              "(docs/cli-json.md) on stdout instead of the text line (also when invalid).")
@click.option("--max-errors", default=20, show_default=True, type=click.IntRange(min=1),
              help="Errors listed at most.")
def validate(deck, allow_outside_includes, as_json, max_errors):
    """Check DECK and its models without solving; list every error found in one pass."""
    from gustloads.cli import error_lines
    from gustloads.cli.jsonout import document, dumps
    from gustloads.deck.plausibility import plausibility
    from gustloads.errors import DeckErrors
    from gustloads.runner import load_model, validate_deck

    try:
        d = read_deck(deck, allow_outside_includes=allow_outside_includes)
        v = validate_deck(d)
    except GustloadsError as exc:
        if as_json:
            errs = exc.errors if isinstance(exc, DeckErrors) else (exc,)
            click.echo(dumps(document("validate", deck=deck, valid=False, n_cases=None,
                                      n_groups=None, n_errors=len(errs), errors=[
                {"file": getattr(e, "file", None), "line": getattr(e, "line", None),
                 "key": getattr(e, "path", None), "message": str(e)}
                for e in errs[:max_errors]], warnings=[])))
        for line in error_lines(exc, max_errors):
            click.echo(f"error: {line}", err=True)
        sys.exit(EXIT_BAD_INPUT)
    warns = plausibility(d, load_model)
    for w in warns:
        click.echo(f"warning: {w}", err=True)
    if as_json:
        click.echo(dumps(document("validate", deck=deck, valid=True, n_cases=v.n_cases,
                                  n_groups=v.n_groups, n_errors=0, errors=[],
                                  warnings=warns)))
        return
    click.echo(f"{deck}: ok, {v.n_cases} cases in {v.n_groups} frequency-response groups")
