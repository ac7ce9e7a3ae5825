"""Reading YAML with bounded cost (size, depth, node and alias limits) and ``include``."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import yaml

from gustloads.deck.context import _describe, _short, _top, record_input
from gustloads.deck.schema import (
    _EXP_FLOAT,
    _TAG,
    FORMAT,
    MAX_ALIASES,
    MAX_BYTES,
    MAX_DEPTH,
    MAX_INCLUDE_DEPTH,
    MAX_NODES,
)
from gustloads.errors import DeckError

_MERGED_KEYS = ("models", "control_laws", "cs25", "one_g", "solver", "limits")


def _with_includes(root: dict, lines: dict, file: str, base_dir: Path, allow_outside: bool,
                   stack: list):
    """Merge ``include``d deck files under this one (this deck's keys win).

    Mappings under ``models``, ``control_laws``, ``cs25``, ``one_g``, ``solver``
    and ``limits`` merge key by key; other keys are replaced whole. Paths are
    relative to the including file; leaving its folder is refused unless
    allowed, and so is a cycle.
    """
    here = Path(file).resolve() if not file.startswith("<") else None
    stack = stack + ([here] if here else [])
    if len(stack) > MAX_INCLUDE_DEPTH:
        raise DeckError(f"includes nested deeper than {MAX_INCLUDE_DEPTH}", file=file,
                        path="include", line=lines.get("include"))
    inc = root["include"]
    items = inc if isinstance(inc, list) else [inc]
    merged: dict = {}
    mlines: dict = {}
    mfiles: dict = {}
    for i, item in enumerate(items):
        ipath = "include" if not isinstance(inc, list) else f"include[{i}]"
        where = dict(file=file, path=ipath, line=lines.get(ipath, lines.get("include")))
        if not isinstance(item, str):
            raise DeckError(f"expected a deck file path, got {_describe(item)}", **where)
        target = (base_dir / Path(item).expanduser()).resolve()
        root_dir = base_dir.resolve()
        if not allow_outside and root_dir not in target.parents:
            raise DeckError(f"include '{item}' leaves the deck's folder {root_dir} (refused; "
                            f"allow it with --allow-outside-includes)", **where)
        if target in stack:
            raise DeckError(f"include cycle: {' -> '.join(str(p) for p in stack + [target])}",
                            **where)
        data = _read_limited(str(target), what="an included deck", **where)
        try:
            sub_text = data.decode("utf-8")
        except UnicodeDecodeError:
            raise DeckError(f"included file {target} is not UTF-8 text", **where) from None
        sub, sub_lines = _compose(sub_text, str(target))
        if not isinstance(sub, dict):
            raise DeckError("an included deck is a mapping of keys", file=str(target), line=1)
        if "format" in sub and sub["format"] != FORMAT:
            raise DeckError(f"unsupported deck format in included file; expected '{FORMAT}'",
                            file=str(target), path="format", line=sub_lines.get("format"))
        sub_files: dict = {}
        if "include" in sub:
            sub, sub_lines, sub_files = _with_includes(sub, sub_lines, str(target),
                                                       target.parent, allow_outside, stack)
        _merge_into(merged, mlines, mfiles, sub, sub_lines, sub_files, str(target))
    own = {k: v for k, v in root.items() if k != "include"}
    _merge_into(merged, mlines, mfiles, own, lines, {}, file)
    return merged, mlines, mfiles


def _merge_into(dst, dlines, dfiles, src, slines, sfiles, sfile):
    for key, value in src.items():
        owner = sfiles.get(key, sfile)
        if key in _MERGED_KEYS and isinstance(value, dict) and isinstance(dst.get(key), dict):
            dst[key] = {**dst[key], **value}
        else:
            dst[key] = value
            for p in [p for p in dlines if _top(p) == key]:
                del dlines[p]
        for p, ln in slines.items():
            if _top(p) == key:
                dlines[p] = ln
        dfiles[key] = owner


# --------------------------------------------------------------------------- reading


def _read_limited(name, *, file, path, line, what, regular: bool = True) -> bytes:
    """Read at most MAX_BYTES from a file; larger or unreadable: DeckError.

    Files a deck names (includes, PSD tables) must be regular files: opening a
    FIFO blocks until someone writes to it. The deck itself (``regular=False``)
    may be a pipe the user chose, e.g. /dev/stdin.
    """
    too_big = f"{what} is larger than the limit of {MAX_BYTES} bytes (5 MiB)"
    try:
        st = os.stat(name)
        if regular and not stat.S_ISREG(st.st_mode):
            raise DeckError(f"{what} {name!r} is not a regular file", file=file, path=path,
                            line=line)
        if st.st_size > MAX_BYTES:
            raise DeckError(too_big, file=file, path=path, line=line)
        with open(name, "rb") as fh:
            # stat can lie (pipes, /proc, growing files): bound the read itself.
            data = fh.read(MAX_BYTES + 1)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise DeckError(f"cannot read {what} {name!r}: {reason}", file=file, path=path,
                        line=line) from None
    if len(data) > MAX_BYTES:
        raise DeckError(too_big, file=file, path=path, line=line)
    if regular:  # the deck itself is recorded by load_deck (it may be a pipe)
        record_input(_ROLES.get(what, what), name, data)
    return data


_ROLES = {"an included deck": "include", "the PSD file": "psd", "a PSD file": "psd",
          "the 1-g table": "1-g table"}


def _compose(text: str, file: str):
    """YAML text -> (plain value tree, {key path: line})."""
    try:
        _prescan(text, file)
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        raise _syntax_error(exc, text, file) from None
    if root is None:
        raise DeckError("the deck is empty", file=file, line=1)
    walker = _Walker(file)
    value = walker.walk(root, "", 1)
    _storable_strings(value, walker.lines, file)
    return value, walker.lines


def _storable_strings(value, lines: dict, file: str, path: str = "") -> None:
    """Refuse strings the results file cannot store (UTF-8, no NUL): names become case ids."""
    stack = [(value, path)]
    while stack:
        v, p = stack.pop()
        if isinstance(v, dict):
            for k, x in v.items():
                kp = f"{p}.{k}" if p else str(k)
                _check_string(k, kp, lines, file)
                stack.append((x, kp))
        elif isinstance(v, list):
            stack.extend((x, f"{p}[{i}]") for i, x in enumerate(v))
        else:
            _check_string(v, p, lines, file)


def _check_string(v, path: str, lines: dict, file: str) -> None:
    if not isinstance(v, str):
        return
    bad = "a NUL character" if "\0" in v else None
    if bad is None:
        try:
            v.encode("utf-8")
        except UnicodeEncodeError:
            bad = "a lone surrogate (not UTF-8)"
    if bad:
        line, lp = lines.get(path), path
        while line is None and lp:
            lp = lp.rsplit(".", 1)[0] if "." in lp else ""
            line = lines.get(lp)
        raise DeckError(f"text with {bad}: names and values must be storable UTF-8",
                        file=file, path=path or None, line=line)


def _prescan(text: str, file: str) -> None:
    """Refuse deep nesting and alias/node floods from the event stream.

    The parser is iterative, the composer recursive: checking the depth here
    keeps a ``[[[[...`` bomb from reaching the composer's recursion limit.
    libyaml's parser (when PyYAML has it) makes this pass ~10x faster; on any
    YAML error it gives way to the pure-Python parser, whose messages are the
    documented ones.
    """
    fast = getattr(yaml, "CSafeLoader", None)
    if fast is not None:
        try:
            _count_events(yaml.parse(text, Loader=fast), file)
            return
        except yaml.YAMLError:
            pass
    _count_events(yaml.parse(text, Loader=yaml.SafeLoader), file)


def _count_events(events, file: str) -> None:
    depth = nodes = aliases = 0
    for event in events:
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            nodes += 1
            if depth > MAX_DEPTH:
                raise DeckError(f"nesting deeper than {MAX_DEPTH} levels: refused",
                                file=file, line=event.start_mark.line + 1)
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1
        elif isinstance(event, yaml.ScalarEvent):
            nodes += 1
        elif isinstance(event, yaml.AliasEvent):
            nodes += 1
            aliases += 1
            if aliases > MAX_ALIASES:
                raise DeckError(f"more than {MAX_ALIASES} YAML aliases: refused",
                                file=file, line=event.start_mark.line + 1)
        if nodes > MAX_NODES:
            raise DeckError(f"more than {MAX_NODES} YAML nodes: refused", file=file,
                            line=event.start_mark.line + 1)


def _syntax_error(exc: yaml.YAMLError, text: str, file: str) -> DeckError:
    """DeckError at the line of a PyYAML exception."""
    if isinstance(exc, yaml.reader.ReaderError):
        line = text[: exc.position].count("\n") + 1
        char = exc.character
        shown = f"U+{char:04X}" if isinstance(char, int) else repr(char)
        return DeckError(f"YAML error: {exc.reason} (character {shown})", file=file, line=line)
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    context = getattr(exc, "context", None)
    start = getattr(exc, "context_mark", None)
    if (context and context.startswith("while") and start is not None and mark is not None
            and start.line != mark.line):
        # e.g. an unclosed quote is found at the end of the file: say where it began
        context = f"{context} from line {start.line + 1}"
    message = f"YAML syntax error: {problem}" + (f" ({context})" if context else "")
    return DeckError(message, file=file, line=mark.line + 1 if mark is not None else None)


class _Walker:
    """Turn a composed node graph into plain values, recording each path's line."""

    def __init__(self, file: str):
        self.file = file
        self.lines: dict[str, int] = {}
        self.visits = 0
        self._constructor = yaml.constructor.SafeConstructor()

    def _error(self, message, node, path):
        shown = path if len(path) <= 120 else path[:117] + "..."  # recursive aliases
        return DeckError(message, file=self.file, path=shown or None,
                         line=node.start_mark.line + 1)

    def walk(self, node, path: str, depth: int):
        # Alias re-visits count too: that is what bounds a "billion laughs".
        self.visits += 1
        if self.visits > MAX_NODES:
            raise self._error(f"more than {MAX_NODES} YAML nodes (counting alias expansions): "
                              "refused", node, path)
        if depth > MAX_DEPTH:
            raise self._error(f"nesting deeper than {MAX_DEPTH} levels (recursive alias?): "
                              "refused", node, path)
        self.lines.setdefault(path, node.start_mark.line + 1)
        if isinstance(node, yaml.ScalarNode):
            return self._scalar(node, path)
        if isinstance(node, yaml.SequenceNode):
            if node.tag != _TAG + "seq":
                raise self._error(f"unsupported YAML tag {node.tag!r}", node, path)
            return [self.walk(item, f"{path}[{i}]", depth + 1) for i, item in enumerate(node.value)]
        if node.tag != _TAG + "map":
            raise self._error(f"unsupported YAML tag {node.tag!r}", node, path)
        out = {}
        for key_node, value_node in node.value:
            self.visits += 1
            if not isinstance(key_node, yaml.ScalarNode):
                raise self._error("mapping keys must be plain names", key_node, path)
            key = key_node.value
            key_path = f"{path}.{key}" if path else key
            if key_node.tag == _TAG + "merge":
                raise self._error("YAML merge keys ('<<') are not supported", key_node, path)
            if key in out:
                raise self._error(f"duplicate key '{key}'", key_node, key_path)
            self.lines[key_path] = key_node.start_mark.line + 1
            out[key] = self.walk(value_node, key_path, depth + 1)
        return out

    def _scalar(self, node, path):
        tag = node.tag
        try:
            if tag == _TAG + "str":
                if node.style is None and _EXP_FLOAT.fullmatch(node.value):
                    return float(node.value)
                return node.value
            if tag == _TAG + "timestamp":
                return node.value  # keep dates as text (e.g. in a description)
            if tag == _TAG + "int":
                return self._constructor.construct_yaml_int(node)
            if tag == _TAG + "float":
                return self._constructor.construct_yaml_float(node)
            if tag == _TAG + "bool":
                return self._constructor.construct_yaml_bool(node)
            if tag == _TAG + "null":
                return None
        except (ValueError, OverflowError):
            raise self._error(f"invalid number {_short(node.value)!r}", node, path) from None
        raise self._error(f"unsupported YAML tag {tag!r}", node, path)
