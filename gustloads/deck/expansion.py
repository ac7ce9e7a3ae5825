"""Expansion of a validated deck into cases: models, solver settings, exclusions."""

from __future__ import annotations

import fnmatch
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from gustloads import atmosphere
from gustloads import one_g as one_g_tables
from gustloads.deck.context import _Ctx, _describe, _increasing, _join, _short, _suggest
from gustloads.deck.controls import _control_laws, _control_sweep
from gustloads.deck.flight import _flight
from gustloads.deck.gusts import _cs25_params, _gust, _resolve_gust
from gustloads.deck.schema import (
    CONTINUOUS_METHODS,
    DEFAULT_MAX_CASES,
    EXCLUDE_KEYS,
    EXTRAPOLATIONS,
    FORMAT,
    INTERPOLATIONS,
    LIMITS_KEYS,
    MAX_PSD_POINTS,
    METHODS,
    MODEL_ENTRY_KEYS,
    PSD_GRID_KEYS,
    PSD_GRID_KINDS,
    PSD_RULES,
    REPORT_KEYS,
    RFA_FORMS,
    RFA_KEYS,
    RFA_MAX_LAGS,
    SOLVER_KEYS,
    STABILITY_POLICIES,
    TIMESERIES_KEYS,
    TOP_KEYS,
)
from gustloads.deck.yamlio import _read_limited
from gustloads.errors import DeckError, DeckErrors
from gustloads.jobs import OPEN_LOOP, Case, PsdGrid, SolverSettings, case_row


@dataclass(frozen=True)
class Deck:
    """A parsed and expanded deck.

    Attributes
    ----------
    name : str
        Deck name (``name`` key; default: the file stem).
    file : str
        The file the deck was read from, as given (``"<string>"`` for text).
    text : str
        The deck text exactly as read.
    sha256 : str
        Hex SHA-256 of the UTF-8 bytes of `text`.
    cases : tuple of Case
        The expanded cases, in deck order; ``cases[i].index == i``.
    description : str
        ``description`` key ("" when absent).
    report : dict
        ``report`` key: ``outputs`` (tuple of str), ``pairs`` (tuple of (str, str)),
        ``n_sigma`` (float), each present only when given (``gustloads report``).
    """

    name: str
    file: str
    text: str = field(repr=False)
    sha256: str
    cases: tuple[Case, ...] = field(repr=False)
    description: str = ""
    control_laws: dict = field(default_factory=dict, repr=False)
    control_lines: dict = field(default_factory=dict, repr=False)
    vd_eas_mps: dict = field(default_factory=dict, repr=False)
    """V_D (EAS, m/s) per model entry name, where ``cs25.vd_eas_*`` states it."""
    report: dict = field(default_factory=dict, repr=False)
    inputs: tuple = field(default=(), repr=False)
    """Every file read for the deck, as (role, absolute path, sha256): the deck itself
    ("deck", when read from a file), each "include", "psd" table and "controller"."""

    def model_check(self, model_loader) -> None:
        """Check every control law against the models of its cases.

        Raises
        ------
        DeckError
            Naming the deck file, ``control_laws.<name>`` with its line, and
            what does not fit (unknown sensor or surface, dimensions ...).
        """
        from gustloads.control import assemble
        from gustloads.errors import ModelError

        seen: dict = {}
        checked = set()
        for c in self.cases:
            # one check per model and table Mach (a CS-25 deck: 40 of 10,647 cases); the
            # first case of a key that fails is the first case that fails, as before
            key = (c.model, c.flight.aero_set_mach, c.solver.mach_tolerance)
            if key in checked:
                continue
            checked.add(key)
            try:
                model = seen.get(c.model) or seen.setdefault(c.model, model_loader(c.model))
            except ModelError:
                continue
            try:
                model.aero_for_mach(c.flight.aero_set_mach, c.solver.mach_tolerance)
            except ModelError as exc:
                hint = ("; flight.aero_mach: M runs the tables of Mach M at this flight "
                        "point (an approximation, warned per case unless "
                        "flight.aero_mach_tolerance accepts it)" if c.flight.aero_mach is None
                        else f" (flight.aero_mach {c.flight.aero_mach:g})")
                raise DeckError(f"case '{c.id}': {exc}{hint}", file=self.file, path="flight",
                                line=self.control_lines.get("flight")) from None
        pairs = {(c.model, c.control) for c in self.cases if c.control != OPEN_LOOP}
        for ref, name in sorted(pairs):
            try:
                model = model_loader(ref)
            except ModelError:
                continue  # an unloadable model fails its own cases, not the deck
            try:
                assemble(model, self.control_laws[name])
            except ModelError as exc:
                path = f"control_laws.{name}"
                line = self.control_lines.get(name)
                key = getattr(exc, "key", None)
                if key:
                    path = f"{path}.{key}"
                    line = self.control_lines.get(path, line)
                raise DeckError(str(exc), file=self.file, path=path, line=line) from None


def _solver(ctx: _Ctx, solver) -> SolverSettings:
    path = "solver"
    solver = ctx.mapping(solver, path, "numerical settings")
    ctx.check_keys(solver, path, SOLVER_KEYS, "in 'solver'")
    d = SolverSettings()
    grid = d.psd_grid
    if "psd_grid" in solver:
        grid = _psd_grid(ctx, solver["psd_grid"], _join(path, "psd_grid"))
    return SolverSettings(
        interpolation=ctx.choice(solver, path, "interpolation", INTERPOLATIONS, d.interpolation),
        extrapolation=ctx.choice(solver, path, "extrapolation", EXTRAPOLATIONS, d.extrapolation),
        fmax_hz=ctx.optional_number(solver, path, "fmax_hz", d.fmax_hz, positive=True),
        time_window_s=ctx.optional_number(solver, path, "time_window_s", d.time_window_s,
                                          positive=True),
        t_before_s=ctx.optional_number(solver, path, "t_before_s", d.t_before_s, nonneg=True),
        psd_grid=grid,
        psd_rule=ctx.choice(solver, path, "psd_rule", PSD_RULES, d.psd_rule),
        method=ctx.choice(solver, path, "method", METHODS, d.method),
        continuous=ctx.choice(solver, path, "continuous", CONTINUOUS_METHODS, d.continuous),
        rfa=_rfa(ctx, solver["rfa"], _join(path, "rfa")) if "rfa" in solver else d.rfa,
        stability=ctx.choice(solver, path, "stability", STABILITY_POLICIES, d.stability),
    )


def _rfa(ctx: _Ctx, value, path: str) -> tuple:
    """Return the overrides of the state-space methods' rational fit, sorted (key, value) pairs."""
    m = ctx.mapping(value, path, ", ".join(RFA_KEYS))
    ctx.check_keys(m, path, RFA_KEYS, "in 'solver.rfa'")
    out = {}
    if "form" in m:
        out["form"] = ctx.choice(m, path, "form", RFA_FORMS, None)
    for key in ("n_lags", "gust_lags"):
        if key in m and m[key] is not None:
            n = ctx.integer(m[key], _join(path, key), minimum=1)
            if n > RFA_MAX_LAGS:
                raise ctx.error(f"must be <= {RFA_MAX_LAGS}, got {n}", _join(path, key))
            out[key] = n
    if "k_corner" in m:  # null: uniform weights in k
        out["k_corner"] = ctx.optional_number(m, path, "k_corner", None, positive=True)
    return tuple(sorted(out.items()))


def _psd_grid(ctx: _Ctx, grid, path: str) -> PsdGrid:
    grid = ctx.mapping(grid, path, "kind, fmin_hz, fmax_hz, n, frequencies_hz")
    ctx.check_keys(grid, path, PSD_GRID_KEYS, "in 'psd_grid'")
    d = PsdGrid()
    kind = ctx.choice(grid, path, "kind", PSD_GRID_KINDS, d.kind)
    if kind == "list":
        for key in ("fmin_hz", "fmax_hz", "n"):
            if key in grid:
                raise ctx.error(f"'{key}' is not used with kind: list (give frequencies_hz)",
                                _join(path, key))
        fpath = _join(path, "frequencies_hz")
        freq = ctx.number_list(ctx.require(grid, path, "frequencies_hz", "needed by kind: list"),
                               fpath, min_len=2, nonneg=True)
        _increasing(freq, lambda i, msg: ctx.error(msg, f"{fpath}[{i}]"))
        return PsdGrid(kind="list", frequencies_hz=tuple(freq))
    if "frequencies_hz" in grid:
        raise ctx.error(f"'frequencies_hz' is only used with kind: list (this grid is {kind})",
                        _join(path, "frequencies_hz"))
    fmin = ctx.optional_number(grid, path, "fmin_hz", d.fmin_hz,
                               positive=kind == "log", nonneg=True)
    fmax = ctx.optional_number(grid, path, "fmax_hz", d.fmax_hz, positive=True)
    if fmax is not None and not fmax > fmin:
        raise ctx.error(f"fmax_hz ({fmax:g}) must be > fmin_hz ({fmin:g})", _join(path, "fmax_hz"))
    n = d.n if "n" not in grid else ctx.integer(grid["n"], _join(path, "n"), minimum=2,
                                                maximum=MAX_PSD_POINTS)
    return PsdGrid(kind=kind, fmin_hz=fmin, fmax_hz=fmax, n=n)


def _model(ctx: _Ctx, value, path: str = "model", must_exist: bool = True) -> str:
    """Return a model reference; a mass case of a ``models`` sweep may be missing (cases fail)."""
    name = ctx.string(value, path)
    if not name.strip():
        raise ctx.error("empty model reference", path)
    if name.startswith("builtin:"):
        short = name[len("builtin:"):]
        if not short:
            raise ctx.error("missing builtin model name after 'builtin:'", path)
        from gustloads.builtin import BUILTIN_NAMES

        if short not in BUILTIN_NAMES:  # a typo can never load: refuse it here, with its line
            raise ctx.error(f"unknown builtin model '{_short(short)}'"
                            f"{_suggest(short, BUILTIN_NAMES)}; known: "
                            f"{', '.join(BUILTIN_NAMES)}", path)
        return name
    target = ctx.resolve(name)
    if must_exist and not target.is_file():
        state = "is not a file" if target.exists() else "not found"
        raise ctx.error(f"model file {state}: {target}", path)
    return str(target)


def _max_cases(ctx: _Ctx, root: dict) -> int:
    if "limits" not in root:
        return DEFAULT_MAX_CASES
    limits = ctx.mapping(root["limits"], "limits", "max_cases")
    ctx.check_keys(limits, "limits", LIMITS_KEYS, "in 'limits'")
    if "max_cases" not in limits:
        return DEFAULT_MAX_CASES
    return ctx.integer(limits["max_cases"], "limits.max_cases", minimum=1)


def _refuse_repeats(ctx: _Ctx, expansions, full_id) -> None:
    """Refuse the first expansion whose id repeats an earlier one, at its own key path."""
    seen: dict[str, int] = {}
    for j, e in enumerate(expansions):
        i = seen.setdefault(e.id, j)
        if i == j:
            continue
        first = expansions[i]
        path, first_path = e.base, first.base
        if first.base == e.base:
            differing = [(p, q) for p, q in zip(e.paths, first.paths, strict=True) if p != q]
            if differing:
                path, first_path = differing[0]
        raise ctx.error(f"duplicate case '{full_id(j)}': same id as an earlier case (from "
                        f"'{first_path}'); cases must differ in a value shown in the id", path)


@dataclass(frozen=True)
class _ModelEntry:
    name: str
    ref: str
    cs25: dict
    one_g: tuple
    path: str
    one_g_table: tuple | None = None  # (OneGTable, its deck key path)


def _one_g(ctx: _Ctx, value, path: str) -> tuple:
    """(constants ((output, value), ...), (table, key path) or None) of a ``one_g`` mapping.

    ``table`` is a CSV file (relative to the deck) or ``{columns: [...], rows: [[...]]}``:
    1-g loads per mass case and flight condition (:mod:`gustloads.one_g`).
    """
    if value is None:
        return (), None
    m = ctx.mapping(value, path, "steady 1-g load per output name, and/or table")
    table = None
    if "table" in m:
        tp = _join(path, "table")
        spec = m["table"]
        try:
            if isinstance(spec, str):
                target = str(ctx.resolve(spec))  # a regular file, <= 5 MiB, recorded
                data = _read_limited(target, file=ctx.file, path=tp, line=ctx.line(tp),
                                     what="the 1-g table")
                table = one_g_tables.parse_csv(data, target)
            elif isinstance(spec, dict):
                ctx.check_keys(spec, tp, ("columns", "rows"), "in a 1-g table")
                cols = ctx.require(spec, tp, "columns", "a list of column names")
                rows = ctx.require(spec, tp, "rows", "a list of rows (lists of values)")
                if not isinstance(cols, list) or not isinstance(rows, list) or not all(
                        isinstance(r, list) for r in rows):
                    raise ctx.error("expected columns: [names] and rows: [[values], ...]", tp)
                table = one_g_tables.table_from_rows(cols, rows, "1-g table")
            else:
                raise ctx.error(f"expected a CSV file name or {{columns, rows}}, got "
                                f"{_describe(spec)}", tp)
        except DeckError as exc:
            if exc.path:
                raise
            raise ctx.error(str(exc), tp) from None
        table = (table, tp)
    consts = tuple((str(k), ctx.number(v, _join(path, str(k)))) for k, v in m.items()
                   if k != "table")
    if table is not None:
        both = sorted(set(table[0].outputs) & {k for k, _ in consts})
        if both:
            raise ctx.error(f"output {both[0]} is given both as a constant and in the table",
                            _join(path, both[0]))
    return consts, table


def _models(ctx: _Ctx, root) -> list[_ModelEntry]:
    """Return the swept models: ``model`` names entries of ``models`` or is a reference itself."""
    base_cs25 = _cs25_params(ctx, root.get("cs25"), "cs25")
    base_1g, base_table = _one_g(ctx, root.get("one_g"), "one_g")
    table = {}
    if "models" in root:
        mm = ctx.mapping(root["models"], "models", "named model references (mass cases)")
        for name, entry in mm.items():
            mp = f"models.{name}"
            if isinstance(entry, dict):
                ctx.check_keys(entry, mp, MODEL_ENTRY_KEYS, "for a model entry")
                ref = _model(ctx, ctx.require(entry, mp, "model", "builtin:<name> or a file"),
                             _join(mp, "model"), must_exist=False)
                own = _one_g(ctx, entry.get("one_g"), _join(mp, "one_g"))
                one_g, one_table = own if (own[0] or own[1]) else (base_1g, base_table)
                table[name] = _ModelEntry(
                    name, ref, _cs25_params(ctx, entry.get("cs25"), _join(mp, "cs25"),
                                            base_cs25), one_g, mp, one_table)
            else:
                table[name] = _ModelEntry(name, _model(ctx, entry, mp, must_exist=False),
                                          base_cs25, base_1g, mp, base_table)
    out = []
    for raw, p in ctx.values(root, "", "model"):
        name = ctx.string(raw, p)
        if name in table:
            out.append(table[name])
        elif "models" in root and not name.startswith("builtin:") and len(
                ctx.values(root, "", "model")) > 1:
            raise ctx.error(f"unknown model '{_short(name)}'{_suggest(name, list(table))}; "
                            f"'models' defines: {', '.join(table)}", p)
        else:
            ref = _model(ctx, name, p)
            out.append(_ModelEntry(Path(name).stem if not name.startswith("builtin:")
                                   else name[8:], ref, base_cs25, base_1g, p, base_table))
    names = [e.name for e in out]
    if len(set(names)) != len(names):
        raise ctx.error("a model is listed twice", "model")
    return out


def _timeseries(ctx: _Ctx, value):
    """(case id patterns, outputs) of ``timeseries``: which cases keep their histories."""
    if value is None:
        return (), ()
    m = ctx.mapping(value, "timeseries", "cases (id patterns) and outputs to keep")
    ctx.check_keys(m, "timeseries", TIMESERIES_KEYS, "in 'timeseries'")
    pats = m.get("cases", ["*"])
    pats = pats if isinstance(pats, list) else [pats]
    pats = tuple(ctx.string(p, f"timeseries.cases[{i}]") for i, p in enumerate(pats))
    outs = m.get("outputs", [])
    outs = outs if isinstance(outs, list) else [outs]
    outs = tuple(ctx.string(o, f"timeseries.outputs[{i}]") for i, o in enumerate(outs))
    return pats, outs


def _report(ctx: _Ctx, value) -> dict:
    """Return the ``report`` section: outputs and potato pairs of ``gustloads report``."""
    if value is None:
        return {}
    m = ctx.mapping(value, "report", "outputs, pairs and n_sigma of the report")
    ctx.check_keys(m, "report", REPORT_KEYS, "in 'report'")
    out = {}
    if "outputs" in m:
        v = m["outputs"] if isinstance(m["outputs"], list) else [m["outputs"]]
        out["outputs"] = tuple(ctx.string(o, f"report.outputs[{i}]") for i, o in enumerate(v))
    if "pairs" in m:
        if not isinstance(m["pairs"], list):
            raise ctx.error(f"expected a list of [output, output] pairs, got "
                            f"{_describe(m['pairs'])}", "report.pairs")
        pairs = []
        for i, p in enumerate(m["pairs"]):
            if not (isinstance(p, list) and len(p) == 2):
                raise ctx.error(f"expected [output, output], got {_describe(p)}",
                                f"report.pairs[{i}]")
            pairs.append(tuple(ctx.string(x, f"report.pairs[{i}][{k}]")
                               for k, x in enumerate(p)))
        out["pairs"] = tuple(pairs)
    if "n_sigma" in m:
        out["n_sigma"] = ctx.number(m["n_sigma"], "report.n_sigma", positive=True)
    return out


def keep_time(deck: Deck, patterns, outputs=()) -> Deck:
    """Return the deck with time histories kept for the cases whose id matches a glob pattern."""
    cases = tuple(replace(c, keep_time=tuple(outputs)) if any(
        fnmatch.fnmatchcase(c.id, p) for p in patterns) else c for c in deck.cases)
    return replace(deck, cases=cases)


def _exclude_rules(ctx: _Ctx, value) -> list:
    if value is None:
        return []
    if not isinstance(value, list):
        raise ctx.error("expected a list of conditions (each a mapping; a case matching all "
                        "keys of any one is left out)", "exclude")
    rules = []
    for i, item in enumerate(value):
        p = f"exclude[{i}]"
        item = ctx.mapping(item, p, "conditions on case parameters")
        ctx.check_keys(item, p, EXCLUDE_KEYS, "in an exclude condition")
        rule = {}
        for k, v in item.items():
            kp = _join(p, k)
            if k in ("model", "control", "gust_kind", "direction"):
                vals = v if isinstance(v, list) else [v]
                rule[k] = ("in", {ctx.string(x, kp) for x in vals})
            elif isinstance(v, dict):
                ctx.check_keys(v, kp, ("min", "max"), "for a range")
                lo = ctx.optional_number(v, kp, "min", -math.inf)
                hi = ctx.optional_number(v, kp, "max", math.inf)
                rule[k] = ("range", (lo, hi))
            else:
                vals = v if isinstance(v, list) else [v]
                rule[k] = ("near", [ctx.number(x, kp) for x in vals])
        rules.append(rule)
    return rules


_FLIGHT_RULE_KEYS = frozenset({"model", "mach", "tas_mps", "eas_mps", "altitude_m",
                               "altitude_ft", "density_kgm3"})
"""``exclude`` keys whose values (:func:`_case_values`) are the same for every gust and
control law of a model's flight point."""


def _case_values(case: Case) -> dict:
    """Return the values ``exclude`` rules match, by deck key name, from :func:`case_row`."""
    row = case_row(case)
    vals = {"model": row["model_name"], "control": row["control"],
            "gust_kind": row["gust_kind"], "mach": row["mach"], "tas_mps": row["tas_mps"],
            "eas_mps": row["eas_mps"], "altitude_m": row["altitude_m"],
            "altitude_ft": row["altitude_m"] / atmosphere.FT,
            "density_kgm3": row["density_kgm3"]}
    if row["gust_kind"] == "discrete":
        h = row["gust_gradient_m"]
        vals.update(gradient_m=h, gradient_ft=h / atmosphere.FT,
                    direction="up" if row["gust_amplitude_mps"] > 0 else "down")
    return vals


def _excluded(rules, vals) -> bool:
    for rule in rules:
        hit = True
        for k, (op, arg) in rule.items():
            v = vals.get(k)
            if v is None or (isinstance(v, float) and math.isnan(v)):
                hit = False
            elif op == "in":
                hit = v in arg
            elif op == "range":
                hit = arg[0] <= v <= arg[1]
            else:
                hit = any(abs(v - a) <= 1e-9 * max(1.0, abs(a)) for a in arg)
            if not hit:
                break
        if hit:
            return True
    return False


def _build(ctx: _Ctx, root, text: str, sha256: str, max_cases: int | None) -> Deck:
    if not isinstance(root, dict):
        raise ctx.error(f"a deck is a mapping of keys, got {_describe(root)}", "")
    if "format" not in root:
        raise ctx.error(f"missing required top-level key 'format' (expected '{FORMAT}')", "")
    if root["format"] != FORMAT:
        raise ctx.error(f"unsupported deck format {_describe(root['format'])}; "
                        f"this version reads '{FORMAT}'", "format")
    # Every section is checked even when an earlier one fails, so that one pass reports
    # all the independent errors; a section whose input is missing or broken is skipped
    # (its errors would only repeat the first).
    errors: list[DeckError] = []

    def attempt(fn, *args, default=None):
        try:
            return fn(*args)
        except DeckErrors as exc:
            errors.extend(exc.errors)
        except DeckError as exc:
            errors.append(exc)
        return default

    attempt(ctx.check_keys, root, "", TOP_KEYS, "at the top level")
    # a misspelt key ('gust') is also a missing one: say it once
    for key, what in (("model", "builtin:<name> or a model file"),
                      ("flight", "the flight conditions"), ("gusts", "a list of gusts")):
        if not errors:
            attempt(ctx.require, root, "", key, what)

    name = Path(ctx.file).stem
    if "name" in root:
        name = attempt(ctx.string, root["name"], "name", default=name)
    description = (attempt(ctx.string, root["description"], "description", default="")
                   if "description" in root else "")
    models = attempt(_models, ctx, root) if "model" in root else None
    flights = None
    if "flight" in root:
        fmap = attempt(ctx.mapping, root["flight"], "flight", "the flight conditions")
        flights = attempt(_flight, ctx, fmap) if fmap is not None else None
    gusts = None
    gust_items = root.get("gusts")
    if "gusts" in root:
        if not isinstance(gust_items, list):
            errors.append(ctx.error(f"expected a list of gusts, got {_describe(gust_items)}",
                                    "gusts"))
        elif not gust_items:
            errors.append(ctx.error("'gusts' is an empty list: the deck expands to zero cases",
                                    "gusts"))
        else:
            gusts = [attempt(_gust, ctx, item, f"gusts[{i}]")
                     for i, item in enumerate(gust_items)]
            gusts = None if any(g is None for g in gusts) else gusts
    solver = (attempt(_solver, ctx, root["solver"]) if "solver" in root
              else SolverSettings())
    fl = root["flight"] if isinstance(root.get("flight"), dict) else {}
    if "mach_tolerance" in fl and solver is not None and flights is not None:
        # checked with the flight section: a number >= 0 here
        solver = replace(solver, mach_tolerance=ctx.number(
            fl["mach_tolerance"], "flight.mach_tolerance", nonneg=True))
    if "aero_mach_tolerance" in fl and solver is not None and flights is not None:
        solver = replace(solver, aero_mach_tolerance=ctx.number(
            fl["aero_mach_tolerance"], "flight.aero_mach_tolerance", nonneg=True))
    limit = attempt(_max_cases, ctx, root)
    if max_cases is not None:
        limit = max_cases
    add_1g = root.get("add_1g", False)
    if not isinstance(add_1g, bool):
        errors.append(ctx.error("expected true or false", "add_1g"))
    rules = attempt(_exclude_rules, ctx, root.get("exclude"))
    keep = attempt(_timeseries, ctx, root.get("timeseries"))
    n_before = len(errors)
    laws_lines = attempt(_control_laws, ctx, root.get("control_laws"))
    controls = (attempt(_control_sweep, ctx, root, laws_lines[0])
                if laws_lines is not None and len(errors) == n_before else None)
    if errors:
        errors.sort(key=lambda e: e.line or 0)  # stable: same-line errors keep their order
        raise errors[0] if len(errors) == 1 else DeckErrors(errors)
    laws, law_lines = laws_lines
    keep_patterns, keep_outputs = keep

    n_gust = sum(len(g) for g in gusts)
    n_cases = len(models) * len(flights) * len(controls) * n_gust
    if n_cases == 0:
        raise ctx.error("the deck expands to zero cases", "gusts")
    if n_cases > limit:
        raise ctx.error(f"the deck expands to {n_cases} cases ({len(models)} models x "
                        f"{len(flights)} flight points x {len(controls)} control laws x "
                        f"{n_gust} gusts), more than max_cases = {limit}",
                        "limits.max_cases" if "max_cases" in root.get("limits", {}) else "")

    gust_exp = [e for g in gusts for e in g]
    flight_exp = list(flights)
    # Gust repeats show up in the first flight block, before any flight repeat.
    first_gust = gust_exp[0].id
    _refuse_repeats(ctx, gust_exp, lambda j: f"{flight_exp[0].id}/{gust_exp[j].id}")
    _refuse_repeats(ctx, flight_exp, lambda j: f"{flight_exp[j].id}/{first_gust}")

    cases = []
    tag_control = "control" in root
    tag_model = "models" in root
    # a rule that names the control law is matched case by case; the others once per
    # flight point and gust, for all its laws
    by_law = any("control" in rule for rule in rules or ())
    # rules on the model and flight point alone: one verdict per flight point, for all
    # its gusts and laws (CS-25 decks: 40 row lookups instead of 3640)
    per_flight = bool(rules) and all(set(rule) <= _FLIGHT_RULE_KEYS for rule in rules)
    for me in models:
        one_g = me.one_g if add_1g else ()
        for f in flight_exp:
            if add_1g and me.one_g_table is not None:
                tab, tp = me.one_g_table
                try:
                    one_g = me.one_g + tab.loads_for(me.name, f.obj, (f"{me.name}/" if tag_model
                                                                      else "") + f.id)
                except DeckError as exc:
                    raise ctx.error(str(exc), tp) from None
            # the gusts of this flight point, the same for each of its control laws
            gusts_f = [_resolve_gust(ctx, g.obj, f.obj, me.cs25) for g in gust_exp]
            prefix = (f"{me.name}/" if tag_model else "") + f"{f.id}/"
            if per_flight:
                probe = Case(index=len(cases), id=prefix + gust_exp[0].id, model=me.ref,
                             flight=f.obj, gust=gusts_f[0], solver=solver,
                             control=controls[0], one_g=one_g, model_name=me.name)
                if _excluded(rules, _case_values(probe)):
                    continue
            out = [None] * len(gust_exp) if rules and not (by_law or per_flight) else None
            for law in controls:
                for j, (g, gust) in enumerate(zip(gust_exp, gusts_f)):
                    cid = prefix + g.id + (f"/{law}" if tag_control else "")
                    case = Case(index=len(cases), id=cid, model=me.ref, flight=f.obj,
                                gust=gust, solver=solver, control=law, one_g=one_g,
                                model_name=me.name)
                    if out is not None:
                        if out[j] is None:
                            out[j] = _excluded(rules, _case_values(case))
                        if out[j]:
                            continue
                    elif rules and not per_flight and _excluded(rules, _case_values(case)):
                        continue
                    if keep_patterns and any(fnmatch.fnmatchcase(cid, p)
                                             for p in keep_patterns):
                        case = replace(case, keep_time=keep_outputs)
                    cases.append(case)
    if not cases:
        raise ctx.error("every case is excluded: the deck expands to zero cases", "exclude")
    law_lines["flight"] = ctx.line("flight")
    return Deck(name=name, file=ctx.file, text=text, sha256=sha256, cases=tuple(cases),
                description=description, control_laws=laws, control_lines=law_lines,
                vd_eas_mps={me.name: me.cs25["vd_eas_mps"] for me in models
                            if me.cs25.get("vd_eas_mps")},
                report=_report(ctx, root.get("report")))
