"""What the command modules share: exit codes and click settings."""

EXIT_DIFFERENT = 1
"""diff: a change beyond tolerance; info --verify: a checksum mismatch."""
EXIT_WARNINGS = 1
"""run --strict: the run is complete and ok, but some case carries a warning."""
EXIT_BAD_INPUT = 2
EXIT_CASES_FAILED = 3

CONTEXT = {"help_option_names": ["-h", "--help"]}
"""click context settings of every command."""


def refuse_input_as_output(out, inputs, what: str) -> None:
    """Refuse an output path naming one of the files being read.

    Refused before anything is opened, --overwrite or not (``envelope --csv`` could
    replace the results file).

    Raises
    ------
    GustloadsError
    """
    import os

    from gustloads.errors import GustloadsError

    for path in inputs:
        if os.path.realpath(out) == os.path.realpath(path):
            raise GustloadsError(f"{out}: is the file being read ({path}); refusing to write "
                                 f"the {what} over it, --overwrite or not")


def write_text_atomically(out, text: str, *, overwrite: bool, what: str) -> None:
    """Write ``text`` to ``out`` through a temporary file in its folder (fsync, rename).

    An existing ``out`` is replaced only with ``overwrite``, and never half-written.

    Raises
    ------
    GustloadsError
        ``out`` exists without ``overwrite``, is a folder, or the disk refuses (one line;
        ``out`` is then untouched).
    """
    import os

    from gustloads.errors import GustloadsError

    out = os.fspath(out)
    if os.path.isdir(out):
        raise GustloadsError(f"{out}: is a folder, cannot write the {what} there")
    if os.path.lexists(out) and not overwrite:
        raise GustloadsError(f"{out}: exists; pass --overwrite to replace it")
    from gustloads.atomic import replacing

    try:
        with replacing(out) as tmp, open(tmp, "x", newline="", encoding="utf-8") as fh:
            fh.write(text)
    except OSError as exc:
        raise GustloadsError(f"{out}: cannot write the {what} ({exc.strerror or exc}); it is "
                             f"unchanged") from None
