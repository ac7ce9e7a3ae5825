"""``gustloads run`` and ``gustloads validate``: parse options, call the pipeline, print."""

from __future__ import annotations

import sys
import time

import click

from gustloads.cli.common import EXIT_CASES_FAILED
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


@click.command()
@click.argument("deck", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False),
              help="Results file (HDF5) to create.")
@click.option("-j", "--jobs", default=1, show_default=True, type=click.IntRange(1, 512),
              help="Worker processes.")
@click.option("--overwrite", is_flag=True, help="Replace an existing results file.")
@click.option("--resume", is_flag=True,
              help="Finish an interrupted run from OUTPUT.partial (same deck and model only).")
@click.option("--resume-any-version", "any_version", is_flag=True,
              help="With --resume: accept a .partial started by another gustloads version "
                   "(recorded in the file as resumed_by).")
@click.option("--job-timeout", type=click.FloatRange(min=0, min_open=True), default=None,
              metavar="SECONDS", help="A job (group of cases) still running after this "
              "long is stopped and retried once; then its cases fail (process executors).")
@click.option("-q", "--quiet", is_flag=True, help="No progress output.")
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
def run(deck, out, jobs, overwrite, resume, any_version, job_timeout, quiet, executor,
        scheduler, allow_outside_includes, keep, keep_outputs, correlated):
    """Run every case of DECK and write peak and rms loads to OUTPUT."""
    from gustloads.deck import keep_time, load_deck
    from gustloads.runner import RunInterrupted, run_deck

    d = load_deck(deck, allow_outside_includes=allow_outside_includes)
    if keep:
        d = keep_time(d, keep, keep_outputs)
    if executor == "dask" and not scheduler:
        raise GustloadsError("--executor dask needs --scheduler ADDRESS (or use dask-local)")
    progress = None

    def start(done: int, todo: int):
        nonlocal progress
        progress = _Progress(todo, quiet)
        if done and not quiet:
            click.echo(f"resuming: {done} cases already done, {todo} to go", err=True)

    try:
        s = run_deck(d, out, deck_file=deck, executor=executor, processes=jobs,
                     scheduler=scheduler, overwrite=overwrite, resume=resume,
                     resume_any_version=any_version, job_timeout=job_timeout,
                     correlated=correlated,
                     warn=lambda msg: click.echo(f"warning: {msg}", err=True),
                     on_start=start, on_batch=lambda n, failed: progress.update(n, failed))
    except RunInterrupted as exc:
        click.echo(f"\ninterrupted: {exc.written} of {exc.total} cases kept in {out}.partial; "
                   f"finish with: gustloads run {deck} -o {out} --resume", err=True)
        sys.exit(130)
    if not quiet:
        click.echo(f"wrote {out}: {s.n_run} cases run ({s.n_run - s.n_failed} ok, "
                   f"{s.n_failed} not ok), {s.n_frf} frequency-response evaluations, in "
                   f"{s.elapsed_s:.2f} s", err=True)
    if s.n_failed:
        sys.exit(EXIT_CASES_FAILED)


@click.command()
@click.argument("deck", type=click.Path(dir_okay=False))
@click.option("--allow-outside-includes", is_flag=True,
              help="Let the deck include files outside its folder.")
def validate(deck, allow_outside_includes):
    """Check DECK and its models without solving."""
    from gustloads.deck import load_deck
    from gustloads.runner import validate_deck

    v = validate_deck(load_deck(deck, allow_outside_includes=allow_outside_includes))
    click.echo(f"{deck}: ok, {v.n_cases} cases in {v.n_groups} frequency-response groups")
