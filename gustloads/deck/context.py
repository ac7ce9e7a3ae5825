"""Validation context: key paths, lines and the checks that name them in a DeckError."""

from __future__ import annotations

import contextvars
import difflib
import hashlib
import itertools
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

from gustloads.errors import DeckError


def _top(path: str) -> str:
    return re.split(r"[.\[]", path, maxsplit=1)[0]


def _short(s, n=40):
    s = str(s)
    return s if len(s) <= n else s[: n - 3] + "..."


def _describe(v) -> str:
    """How a wrong value is shown in a message."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return f"{'true' if v else 'false'} (a boolean)"
    if isinstance(v, str):
        return repr(_short(v))
    if isinstance(v, dict):
        return "a mapping"
    if isinstance(v, list):
        return "a list"
    return _short(repr(v))


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _parent(path: str) -> str:
    return path[: max(path.rfind("."), path.rfind("["), 0)]


def _suggest(word, choices) -> str:
    match = difflib.get_close_matches(str(word), choices, n=1)
    return f" (did you mean '{match[0]}'?)" if match else ""


class _Ctx:
    """File name, line map and base folder shared by the checks."""

    def __init__(self, file: str, lines: dict, base_dir: Path, files: dict | None = None):
        self.file = file
        self.lines = lines
        self.base_dir = base_dir
        self.files = files or {}  # top-level key -> the included file it came from

    def line(self, path: str):
        while True:
            if path in self.lines:
                return self.lines[path]
            if not path:
                return None
            path = _parent(path)

    def error(self, message: str, path: str) -> DeckError:
        file = self.files.get(_top(path), self.file) if path else self.file
        return DeckError(message, file=file, path=path or None, line=self.line(path))

    def mapping(self, value, path: str, what: str) -> dict:
        if not isinstance(value, dict):
            raise self.error(f"expected a mapping ({what}), got {_describe(value)}", path)
        return value

    def check_keys(self, mapping: dict, path: str, allowed, what: str) -> None:
        """Refuse unknown keys: every one of them (DeckErrors when there are several)."""
        from gustloads.errors import DeckErrors

        bad = [self.error(f"unknown key '{_short(key)}'{_suggest(key, allowed)}; "
                          f"allowed keys {what}: {', '.join(allowed)}", _join(path, key))
               for key in mapping if key not in allowed]
        if len(bad) == 1:
            raise bad[0]
        if bad:
            raise DeckErrors(bad)

    def require(self, mapping: dict, path: str, key: str, what: str):
        if key not in mapping:
            where = f"in '{path}'" if path else "at the top level"
            raise self.error(f"missing required key '{key}' {where} ({what})", path)
        return mapping[key]

    def one_of(self, mapping: dict, path: str, keys, *, required: bool):
        """Return the one key of `keys` present in `mapping` (None if none and optional)."""
        present = [k for k in keys if k in mapping]
        if len(present) > 1:
            raise self.error(f"give only one of {', '.join(keys)} (found {', '.join(present)})",
                             _join(path, present[1]))
        if not present:
            if required:
                raise self.error(f"missing required key: one of {', '.join(keys)}", path)
            return None
        return present[0]

    def number(self, value, path: str, *, positive=False, nonneg=False, nonzero=False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(f"expected a number, got {_describe(value)}", path)
        try:
            x = float(value)
        except OverflowError:
            raise self.error("number too large", path) from None
        if not math.isfinite(x):
            raise self.error(f"expected a finite number, got {_describe(value)}", path)
        if positive and not x > 0:
            raise self.error(f"must be > 0, got {_describe(value)}", path)
        if nonneg and x < 0:
            raise self.error(f"must be >= 0, got {_describe(value)}", path)
        if nonzero and x == 0:
            raise self.error("must be non-zero", path)
        return x + 0.0  # no -0.0 in ids

    def optional_number(self, mapping, path, key, default, **checks):
        if key not in mapping or mapping[key] is None:
            return default
        return self.number(mapping[key], _join(path, key), **checks)

    def integer(self, value, path: str, *, minimum: int, maximum: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(f"expected an integer, got {_describe(value)}", path)
        if value < minimum:
            raise self.error(f"must be >= {minimum}, got {value}", path)
        if maximum is not None and value > maximum:
            raise self.error(f"must be <= {maximum} (the limit of gustloads), got {value}",
                             path)
        return value

    def string(self, value, path: str) -> str:
        if not isinstance(value, str):
            raise self.error(f"expected a string, got {_describe(value)} (quote it)", path)
        return value

    def choice(self, mapping, path, key, allowed, default):
        if key not in mapping:
            return default
        kpath = _join(path, key)
        value = self.string(mapping[key], kpath)
        if value not in allowed:
            raise self.error(f"unknown value '{_short(value)}'{_suggest(value, allowed)}; "
                             f"allowed: {', '.join(allowed)}", kpath)
        return value

    def values(self, mapping, path, key):
        """Return a scalar-or-list key as [(raw value, element path), ...]."""
        kpath = _join(path, key)
        value = mapping[key]
        if isinstance(value, dict):
            raise self.error("expected a number or a list of numbers, got a mapping", kpath)
        if not isinstance(value, list):
            return [(value, kpath)]
        if not value:
            raise self.error("empty list: give at least one value (an empty list would "
                             "expand to zero cases)", kpath)
        return [(v, f"{kpath}[{i}]") for i, v in enumerate(value)]

    def number_list(self, value, path, *, min_len=1, **checks):
        """Return a list of numbers (not a scalar)."""
        if not isinstance(value, list):
            raise self.error(f"expected a list of numbers, got {_describe(value)}", path)
        if len(value) < min_len:
            raise self.error(f"expected at least {min_len} values, got {len(value)}", path)
        return [self.number(v, f"{path}[{i}]", **checks) for i, v in enumerate(value)]

    def resolve(self, name: str) -> Path:
        p = Path(name).expanduser() if name.startswith("~") else Path(name)
        return (p if p.is_absolute() else self.base_dir / p).resolve()


def _increasing(values, where) -> None:
    """Raise where(i, message) at the first value not above its predecessor."""
    for i in range(1, len(values)):
        if not values[i] > values[i - 1]:
            raise where(i, f"frequencies must be strictly increasing: {values[i]:g} after "
                           f"{values[i - 1]:g}")


# --------------------------------------------------------------------------- sections


@dataclass(frozen=True)
class _Expansion:
    """One point of a product: the object, its id part, and where it came from."""

    obj: object
    id: str
    base: str
    paths: tuple[str, ...]


class _Product:
    """A lazily expanded product of per-key value lists (first list outermost)."""

    def __init__(self, base: str, dims, build):
        self.base = base
        self.dims = dims  # [[(value, element path), ...], ...]
        self.build = build  # (*values) -> (object, id)
        self._varying = [len(d) > 1 for d in dims]

    def __len__(self) -> int:
        return math.prod(len(d) for d in self.dims)

    def __iter__(self):
        for combo in itertools.product(*self.dims):
            obj, ident = self.build(*(v for v, _ in combo))
            paths = tuple(p for (_, p), vary in zip(combo, self._varying, strict=True) if vary)
            yield _Expansion(obj, ident, self.base, paths)


_INPUTS: contextvars.ContextVar = contextvars.ContextVar("gustloads_deck_inputs", default=None)
"""The files read while a deck is parsed (role, absolute path, sha256), for provenance."""


def record_input(role: str, path, data: bytes | None = None) -> None:
    """Note a file the deck made us read.

    Its role ("deck", "include", "psd", "controller"), its absolute path and the sha256
    of the bytes read (or of the file).
    """
    seen = _INPUTS.get()
    if seen is None:
        return
    p = os.path.abspath(os.fspath(path))
    if data is None:
        h = hashlib.sha256()
        with open(p, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
        digest = h.hexdigest()
    else:
        digest = hashlib.sha256(data).hexdigest()
    entry = (role, p, digest)
    if entry not in seen:
        seen.append(entry)
