"""Entry points: read a deck file or text and expand it."""

from __future__ import annotations

import dataclasses
import hashlib
import os
from pathlib import Path

from gustloads.deck.context import _INPUTS, _Ctx, record_input
from gustloads.deck.expansion import Deck, _build
from gustloads.deck.schema import MAX_BYTES
from gustloads.deck.yamlio import _compose, _read_limited, _with_includes
from gustloads.errors import DeckError


def load_deck(path, *, max_cases: int | None = None,
              allow_outside_includes: bool = False) -> Deck:
    """Read, validate and expand a deck file.

    Parameters
    ----------
    path : str or os.PathLike
        Deck file (UTF-8 YAML). Relative paths inside it (``model``,
        ``psd_file``) are resolved against its folder.
    max_cases : int, optional
        Largest number of cases accepted; overrides the deck's
        ``limits.max_cases`` (default 1_000_000).

    Returns
    -------
    Deck

    Raises
    ------
    DeckError
        If the file cannot be read, is too large, is not UTF-8 or the deck is
        invalid.
    """
    file = os.fspath(path)
    token = _INPUTS.set([])
    try:
        data = _read_limited(file, file=file, path=None, line=None, what="the deck",
                             regular=False)
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = data[: exc.start].count(b"\n") + 1
            raise DeckError(f"not valid UTF-8 text (byte offset {exc.start})", file=file,
                            line=line) from None
        record_input("deck", file, data)
        return parse_deck(text, file=file, base_dir=Path(file).parent, max_cases=max_cases,
                          allow_outside_includes=allow_outside_includes)
    finally:
        _INPUTS.reset(token)


def parse_deck(text: str, *, file: str = "<string>", base_dir=None,
               max_cases: int | None = None, allow_outside_includes: bool = False) -> Deck:
    """Validate and expand deck text.

    Parameters
    ----------
    text : str
        The YAML text.
    file : str, optional
        Name used in error messages, `Deck.file` and the default deck name.
    base_dir : str or os.PathLike, optional
        Folder that relative ``model`` and ``psd_file`` paths are resolved
        against; default: the folder of `file`, or the current directory when
        `file` is a pseudo-name such as ``"<string>"``.
    max_cases : int, optional
        Largest number of cases accepted; overrides ``limits.max_cases``.
    allow_outside_includes : bool
        Let ``include`` reach files outside the deck's folder.

    Returns
    -------
    Deck

    Raises
    ------
    DeckError
        If the deck is invalid; the message names file, key path and line.
    """
    if not isinstance(text, str):
        raise TypeError(f"text must be a str, got {type(text).__name__}")
    if max_cases is not None and (isinstance(max_cases, bool) or not isinstance(max_cases, int)
                                  or max_cases < 1):
        raise ValueError(f"max_cases must be a positive integer, got {max_cases!r}")
    if _INPUTS.get() is None:  # called directly (text, not a file): its own record
        token = _INPUTS.set([])
        try:
            return parse_deck(text, file=file, base_dir=base_dir, max_cases=max_cases,
                              allow_outside_includes=allow_outside_includes)
        finally:
            _INPUTS.reset(token)
    file = str(file)
    try:
        data = text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise DeckError(f"text cannot be encoded as UTF-8: {exc.reason}", file=file) from None
    if len(data) > MAX_BYTES:
        raise DeckError(f"deck is {len(data)} bytes, more than the limit of {MAX_BYTES} (5 MiB)",
                        file=file)
    if base_dir is None:
        base_dir = Path.cwd() if file.startswith("<") else Path(file).parent
    root, lines = _compose(text, file)
    files: dict[str, str] = {}
    if isinstance(root, dict) and "include" in root:
        root, lines, files = _with_includes(root, lines, file, Path(base_dir),
                                            allow_outside_includes, [])
    ctx = _Ctx(file, lines, Path(base_dir), files)
    deck = _build(ctx, root, text, hashlib.sha256(data).hexdigest(), max_cases)
    return dataclasses.replace(deck, inputs=tuple(_INPUTS.get()))
