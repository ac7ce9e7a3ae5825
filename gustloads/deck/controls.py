"""Control laws: actuators, sensors, controllers (transfer functions, state space, files)."""

from __future__ import annotations

from gustloads.deck.context import _Ctx, _join, _short, _suggest, record_input
from gustloads.deck.schema import (
    ACTUATOR_KEYS,
    CONTROL_LAW_KEYS,
    CONTROLLER_KEYS,
    GAIN_KEYS,
    SS_KEYS,
    TF_KEYS,
)
from gustloads.jobs import OPEN_LOOP


def _matrix(ctx: _Ctx, value, path: str):
    """A matrix as a list of rows (a scalar or a flat list is one row)."""
    import numpy as np

    if not isinstance(value, list):
        return np.array([[ctx.number(value, path)]])
    if value and all(not isinstance(v, list) for v in value):
        return np.array([ctx.number_list(value, path)])
    rows = [ctx.number_list(r, f"{path}[{i}]") for i, r in enumerate(value)]
    if len({len(r) for r in rows}) > 1:
        raise ctx.error("rows of unequal length", path)
    return np.array(rows) if rows else np.zeros((0, 0))


def _tf(ctx: _Ctx, value, path: str):
    tf = ctx.mapping(value, path, "num and den coefficient lists, highest power first")
    ctx.check_keys(tf, path, TF_KEYS, "for a transfer function")
    num = ctx.number_list(ctx.require(tf, path, "num", "numerator"), _join(path, "num"))
    den = ctx.number_list(ctx.require(tf, path, "den", "denominator"), _join(path, "den"))
    if len(num) > len(den):
        raise ctx.error(f"improper transfer function: numerator of degree {len(num) - 1} over "
                        f"denominator of degree {len(den) - 1}", path)
    if all(d == 0 for d in den):
        raise ctx.error("the denominator is zero", _join(path, "den"))
    return tuple(num), tuple(den)


def _controller(ctx: _Ctx, value, path: str):
    from gustloads.control import StateSpace
    from gustloads.errors import ModelError

    spec = ctx.mapping(value, path, "one of " + ", ".join(CONTROLLER_KEYS))
    ctx.check_keys(spec, path, CONTROLLER_KEYS, "for a controller")
    key = ctx.one_of(spec, path, CONTROLLER_KEYS, required=True)
    kpath = _join(path, key)
    try:
        if key == "transfer_function":
            return StateSpace.from_tf(*_tf(ctx, spec[key], kpath))
        if key == "transfer_functions":
            rows = spec[key]
            if not isinstance(rows, list) or not all(isinstance(r, list) for r in rows):
                raise ctx.error("expected a list of rows of transfer functions", kpath)
            return StateSpace.from_tf_matrix(
                [[None if tf is None else _tf(ctx, tf, f"{kpath}[{i}][{j}]")
                  for j, tf in enumerate(r)] for i, r in enumerate(rows)])
        if key == "gain":
            return StateSpace.gain(_matrix(ctx, spec[key], kpath))
        if key == "state_space":
            ss = ctx.mapping(spec[key], kpath, "A, B, C, D")
            ctx.check_keys(ss, kpath, SS_KEYS, "for a state-space controller")
            m = {k: _matrix(ctx, ctx.require(ss, kpath, k, "a matrix"), _join(kpath, k))
                 for k in SS_KEYS}
            nx = m["A"].shape[0]
            if m["A"].shape != (nx, nx) or m["B"].shape[0] != nx or m["C"].shape[1] != nx \
                    or m["D"].shape != (m["C"].shape[0], m["B"].shape[1]):
                raise ctx.error(f"inconsistent shapes A{m['A'].shape} B{m['B'].shape} "
                                f"C{m['C'].shape} D{m['D'].shape}", kpath)
            return StateSpace(**m)
        from gustloads.controlio import load_state_space

        target = ctx.resolve(ctx.string(spec[key], kpath))
        ss = load_state_space(target)
        record_input("controller", target)
        return ss
    except ModelError as exc:
        raise ctx.error(str(exc), kpath) from None


def _control_laws(ctx: _Ctx, value):
    """Parse ``control_laws`` into {name: ControlLaw} and {name: line}."""
    from gustloads.control import Actuator, ControlLaw
    from gustloads.errors import ModelError

    if value is None:
        return {}, {}
    laws_in = ctx.mapping(value, "control_laws", "named control laws")
    laws, lines = {}, {}
    for name, spec in laws_in.items():
        path = f"control_laws.{name}"
        if name == OPEN_LOOP:
            raise ctx.error(f"'{OPEN_LOOP}' is reserved for the uncontrolled aircraft", path)
        spec = ctx.mapping(spec, path, "actuators, sensors, controller")
        ctx.check_keys(spec, path, CONTROL_LAW_KEYS, "for a control law")
        acts = ctx.require(spec, path, "actuators", "a list of actuators")
        if not isinstance(acts, list) or not acts:
            raise ctx.error("expected a non-empty list of actuators", _join(path, "actuators"))
        actuators = []
        for i, a in enumerate(acts):
            ap = f"{path}.actuators[{i}]"
            a = ctx.mapping(a, ap, "name, surfaces, num, den")
            ctx.check_keys(a, ap, ACTUATOR_KEYS, "for an actuator")
            surfaces = ctx.require(a, ap, "surfaces", "the driven control surfaces")
            if not isinstance(surfaces, list) or not surfaces:
                raise ctx.error("expected a non-empty list of surface names",
                                _join(ap, "surfaces"))
            surfaces = tuple(ctx.string(s, f"{ap}.surfaces[{j}]") for j, s in enumerate(surfaces))
            num, den = _tf(ctx, {"num": ctx.require(a, ap, "num", "numerator"),
                                 "den": ctx.require(a, ap, "den", "denominator")}, ap)
            scale = tuple(ctx.number_list(a["scale"], _join(ap, "scale"))) if "scale" in a else ()
            if scale and len(scale) != len(surfaces):
                raise ctx.error(f"{len(scale)} scale factors for {len(surfaces)} surfaces",
                                _join(ap, "scale"))
            actuators.append(Actuator(name=ctx.string(a.get("name", f"actuator{i}"), ap),
                                      surfaces=surfaces, num=num, den=den, scale=scale))
        sensors = ctx.require(spec, path, "sensors", "a list of sensor (output) names")
        if not isinstance(sensors, list) or not sensors:
            raise ctx.error("expected a non-empty list of sensor names", _join(path, "sensors"))
        sensors = tuple(ctx.string(s, f"{path}.sensors[{j}]") for j, s in enumerate(sensors))
        controller = _controller(ctx, ctx.require(spec, path, "controller", "the controller"),
                                 _join(path, "controller"))
        gains = {}
        if "gains" in spec:
            g = ctx.mapping(spec["gains"], _join(path, "gains"), ", ".join(GAIN_KEYS))
            ctx.check_keys(g, _join(path, "gains"), GAIN_KEYS, "for gains")
            gains = {k: _matrix(ctx, v, f"{path}.gains.{k}") for k, v in g.items()}
        stable = spec.get("require_stable_controller", False)
        if not isinstance(stable, bool):
            raise ctx.error("expected true or false", _join(path, "require_stable_controller"))
        try:
            laws[name] = ControlLaw(name=name, actuators=tuple(actuators), sensors=sensors,
                                    controller=controller, require_stable_controller=stable,
                                    **gains)
        except ModelError as exc:
            raise ctx.error(str(exc), path) from None
        lines[name] = ctx.line(path)
        for p_, ln in ctx.lines.items():
            if p_.startswith(path + "."):
                lines[p_] = ln
    return laws, lines


def _control_sweep(ctx: _Ctx, root, laws) -> list[str]:
    if "control" not in root:
        return [OPEN_LOOP]
    value = root["control"]
    items = ctx.values(root, "", "control")
    names = []
    for v, p in items:
        name = ctx.string(v, p)
        if name != OPEN_LOOP and name not in laws:
            known = [OPEN_LOOP, *laws]
            raise ctx.error(f"unknown control law '{_short(name)}'{_suggest(name, known)}; "
                            f"defined: {', '.join(known)}", p)
        if name in names:
            raise ctx.error(f"control law '{name}' listed twice", p)
        names.append(name)
    del value
    return names
