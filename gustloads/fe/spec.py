"""The build-fe spec: a YAML file naming the finite-element and panel files.

Parsed into plain values with the line of every key path, so each refusal
says ``SPEC:LINE, key 'a.b[2].c': ...``. Keys and their meaning are listed in
docs/own-aircraft.md; :data:`SCHEMA` is the source of the allowed keys.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from gustloads.errors import ModelError, located

FORMAT = "gustloads-fe-spec/1"

SCHEMA = {
    "": {"format", "name", "description", "reference_length", "gust_reference_x",
         "structure", "modes", "aero", "splines", "monitors", "accelerations"},
    "structure": {"bdf", "mass_case", "mass_cases", "stiffness", "stiffness_matrix",
                  "mass_matrix", "gm_matrix", "uset", "a_set"},
    "modes": {"free_free", "rigid", "n_elastic", "fmax_hz", "damping_ratio", "reference_hz",
              "reference_rtol"},
    "aero": {"bdf", "caero", "mach", "k", "mirror", "controls"},
    "aero.mirror": {"id_offset"},
    "splines": {"bdf", "list"},
    "splines.list[]": {"kind", "caero", "boxes", "set", "grids", "axis"},
    "monitors": {"bdf", "stations", "components", "extra"},
    "monitors.extra[]": {"name", "point", "axes", "grids", "boxes"},
    "monitors.extra[].grids": {"ids", "set", "x_min", "x_max", "y_min", "y_max", "z_min",
                               "z_max", "of"},
    "monitors.extra[].boxes": {"ids", "caero", "x_min", "x_max", "y_min", "y_max", "z_min",
                               "z_max"},
    "accelerations[]": {"name", "grid", "component"},
}


class SpecError(ModelError):
    """A build-fe spec is malformed: the message names file, line and key path."""

    def __init__(self, message: str, *, file: str | None = None, path: str | None = None,
                 line: int | None = None):
        super().__init__(located(message, file=file, path=path, line=line))


class Spec:
    """A parsed spec: ``data`` (plain values), ``lines`` (key path -> line), ``folder``."""

    def __init__(self, data: dict, lines: dict, file: str, folder: Path):
        self.data = data
        self.lines = lines
        self.file = file
        self.folder = folder

    def fail(self, path: str, message: str) -> SpecError:
        line = self.lines.get(path)
        probe = path
        while line is None and probe:
            probe = probe.rsplit(".", 1)[0] if "." in probe else ""
            probe = probe.split("[")[0] if probe.endswith("]") else probe
            line = self.lines.get(probe)
        return SpecError(message, file=self.file, path=path or None, line=line)

    def get(self, path: str, default=None):
        cur = self.data
        for part in path.split("."):
            key, *idx = part.split("[")
            if not isinstance(cur, dict) or key not in cur:
                return default
            cur = cur[key]
            for i in idx:
                i = int(i.rstrip("]"))
                if not isinstance(cur, list) or i >= len(cur):
                    return default
                cur = cur[i]
        return cur

    def require(self, path: str, what: str):
        v = self.get(path)
        if v is None:
            raise self.fail(path, f"missing required key: {what}")
        return v

    def path(self, key_path: str, value) -> Path:
        if not isinstance(value, str) or not value:
            raise self.fail(key_path, f"expected a file path, got {value!r}")
        p = (self.folder / value).resolve()
        if not p.exists():
            raise self.fail(key_path, f"no such file: {value} (resolved to {p})")
        return p

    def paths(self, key_path: str) -> list[Path]:
        v = self.get(key_path)
        if v is None:
            return []
        items = [v] if isinstance(v, str) else v
        if not isinstance(items, list):
            raise self.fail(key_path, "expected a path or a list of paths")
        return [self.path(f"{key_path}[{i}]" if not isinstance(v, str) else key_path, s)
                for i, s in enumerate(items)]

    def number(self, path: str, default=None, *, positive=False, minimum=None) -> float:
        v = self.get(path, default)
        if v is None:
            raise self.fail(path, "missing required key: a number")
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(path, f"expected a number, got {v!r}")
        if positive and not v > 0:
            raise self.fail(path, f"expected a number > 0, got {v}")
        if minimum is not None and v < minimum:
            raise self.fail(path, f"expected a number >= {minimum}, got {v}")
        return float(v)

    def numbers(self, path: str, *, increasing=False, minimum=None) -> list[float]:
        v = self.get(path)
        if not isinstance(v, list) or not v:
            raise self.fail(path, "expected a non-empty list of numbers")
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise self.fail(f"{path}[{i}]", f"expected a number, got {x!r}")
            if minimum is not None and x < minimum:
                raise self.fail(f"{path}[{i}]", f"expected >= {minimum}, got {x}")
            out.append(float(x))
        if increasing and any(b <= a for a, b in zip(out, out[1:])):
            raise self.fail(path, "expected strictly increasing values")
        return out


def _walk(node, path: str, lines: dict, file: str):
    lines.setdefault(path, node.start_mark.line + 1)
    if isinstance(node, yaml.ScalarNode):
        return yaml.constructor.SafeConstructor().construct_object(node)
    if isinstance(node, yaml.SequenceNode):
        return [_walk(v, f"{path}[{i}]", lines, file) for i, v in enumerate(node.value)]
    out = {}
    for k, v in node.value:
        if not isinstance(k, yaml.ScalarNode):
            raise SpecError("mapping keys must be plain names", file=file,
                            line=k.start_mark.line + 1)
        kp = f"{path}.{k.value}" if path else k.value
        if k.value in out:
            raise SpecError(f"duplicate key '{k.value}'", file=file, path=kp,
                            line=k.start_mark.line + 1)
        lines[kp] = k.start_mark.line + 1
        out[k.value] = _walk(v, kp, lines, file)
    return out


def _check_keys(data, path: str, schema_path: str, spec: Spec) -> None:
    if isinstance(data, dict):
        allowed = SCHEMA.get(schema_path)
        if allowed is None:
            return
        for k, v in data.items():
            kp = f"{path}.{k}" if path else k
            if k not in allowed:
                raise spec.fail(kp, f"unknown key '{k}'; allowed here: "
                                    f"{', '.join(sorted(allowed))}")
            _check_keys(v, kp, f"{schema_path}.{k}" if schema_path else k, spec)
    elif isinstance(data, list):
        for i, v in enumerate(data):
            _check_keys(v, f"{path}[{i}]", f"{schema_path}[]", spec)


def load_spec(path, overrides=None) -> Spec:
    """Read and check the keys of a build-fe spec.

    ``overrides`` (dotted key path -> value, e.g. ``{"aero.k": [0.0, 0.5]}``)
    replace values of the file before the checks (tests, quick looks).

    Raises
    ------
    SpecError
        Missing file, YAML syntax, not a mapping, wrong ``format``, unknown keys.
    """
    path = Path(path)
    shown = str(path)
    if not path.is_file():
        raise SpecError("no such spec file", file=shown)
    text = path.read_text(encoding="utf-8")
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise SpecError(f"YAML syntax error: {getattr(exc, 'problem', exc)}", file=shown,
                        line=mark.line + 1 if mark else None) from exc
    if not isinstance(node, yaml.MappingNode):
        raise SpecError("expected a mapping of spec keys", file=shown)
    lines: dict = {}
    data = _walk(node, "", lines, shown)
    spec = Spec(data, lines, shown, path.parent.resolve())
    fmt = data.get("format", FORMAT)
    if fmt != FORMAT:
        raise spec.fail("format", f"expected '{FORMAT}', got {fmt!r}")
    # the splines section is a mapping with a 'list'; let a bare list mean the same
    if isinstance(data.get("splines"), list):
        data["splines"] = {"list": data["splines"]}
    for key, value in (overrides or {}).items():
        cur = data
        *head, last = key.split(".")
        for part in head:
            cur = cur.setdefault(part, {})
        cur[last] = value
    _check_keys(data, "", "", spec)
    return spec
