"""What the command modules share: exit codes and click settings."""

EXIT_DIFFERENT = 1
"""diff: a change beyond tolerance; info --verify: a checksum mismatch."""
EXIT_WARNINGS = 1
"""run --strict: the run is complete and ok, but some case carries a warning."""
EXIT_BAD_INPUT = 2
EXIT_CASES_FAILED = 3

CONTEXT = {"help_option_names": ["-h", "--help"]}
"""click context settings of every command."""


def results_inputs(path) -> list[tuple[str, str]]:
    """Return the files a command reading the results file ``path`` must not write over.

    The file itself (and its ``.partial``) and every input its run recorded
    (deck, includes, models, controllers, PSD and 1-g tables).

    Raises
    ------
    GustloadsError
        ``path`` is not a readable results file (one line).
    """
    import json

    from gustloads.results import read_results

    r = read_results(path)
    found = [("results file", str(path)), ("results file", f"{path}.partial")]
    try:
        recorded = json.loads(str(r.attrs.get("inputs", "[]")))
    except ValueError:  # an older file without the record: its deck is still known
        recorded = []
    found += [(e["role"], e["path"]) for e in recorded
              if isinstance(e, dict) and isinstance(e.get("path"), str)]
    deck = str(r.attrs.get("deck_file", ""))
    if deck and not deck.startswith("<"):
        found.append(("deck", deck))
    return found


def write_text_atomically(out, text: str, *, what: str) -> None:
    """Write ``text`` to ``out`` atomically.

    Through :func:`gustloads.atomic.replacing` (a temporary file beside it,
    fsync, rename). The caller has passed :func:`gustloads.atomic.check_output`.

    Raises
    ------
    GustloadsError
        The disk refuses (one line; ``out`` is then untouched).
    """
    from gustloads.atomic import replacing
    from gustloads.errors import GustloadsError

    try:
        with replacing(out) as tmp, open(tmp, "x", newline="", encoding="utf-8") as fh:
            fh.write(text)
    except OSError as exc:
        raise GustloadsError(f"{out}: cannot write the {what} ({exc.strerror or exc}); it is "
                             f"unchanged") from None
