"""Gust axes: vertical, lateral and any angle between them, from two FRFs.

A gust at angle theta in the y-z plane has its velocity along
(0, sin theta, cos theta): theta = 0 is the vertical gust (+z), theta = 90 deg
the lateral gust (+y). The normalwash of box j is n_j . v = w (cos theta n_z,j
+ sin theta n_y,j), and the system is linear, so

    H(theta) = cos theta H_vertical + sin theta H_lateral

for every output. The solver computes the FRF of each axis once per flight
condition (:func:`directional_responses`) and :func:`along` forms any angle
without another solve.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from gustloads.model import AXES, Controls, Model, Outputs, Structure


def axis_weights(angle_deg: float) -> tuple[float, float]:
    """(cos, sin) of a gust angle, exact (0 or +-1) at multiples of 90 degrees.

    Parameters
    ----------
    angle_deg : float
        Gust angle, degrees (0 vertical, 90 lateral).

    Returns
    -------
    (float, float)
        Weights of the vertical and lateral responses.
    """
    a = float(angle_deg)
    if not math.isfinite(a):
        raise ValueError(f"gust angle must be finite, got {angle_deg}")
    r = a % 360.0
    exact = {0.0: (1.0, 0.0), 90.0: (0.0, 1.0), 180.0: (-1.0, 0.0), 270.0: (0.0, -1.0)}
    if r in exact:
        return exact[r]
    t = math.radians(a)
    return math.cos(t), math.sin(t)


def axes_needed(angles_deg) -> tuple[str, ...]:
    """Return the axes whose FRF an angle list needs (vertical first)."""
    w = [axis_weights(a) for a in angles_deg]
    out = []
    if any(c != 0.0 for c, _ in w):
        out.append("vertical")
    if any(s != 0.0 for _, s in w):
        out.append("lateral")
    return tuple(out)


def along(frfs: dict, angle_deg: float):
    """Combine the per-axis responses into that of a gust at ``angle_deg``.

    Parameters
    ----------
    frfs : dict
        ``{"vertical": FrequencyResponse, "lateral": FrequencyResponse}`` on the
        same grid and reference point (an axis whose weight is zero may be absent).
    angle_deg : float

    Returns
    -------
    FrequencyResponse
        H and xi combined (cos, sin), the gust-velocity column 1 (the velocity
        along the gust axis), drift of any contributing axis, the warnings of
        both. At 0 and 90 degrees the axis's own response, unchanged.
    """
    c, s = axis_weights(angle_deg)
    parts = [(w, frfs[ax]) for w, ax in zip((c, s), AXES) if w != 0.0]
    if len(parts) == 1 and parts[0][0] == 1.0:
        return parts[0][1]
    (w0, f0) = parts[0]
    H = w0 * f0.H
    xi = w0 * f0.xi
    drift = f0.drift.copy()
    warnings = list(f0.warnings)
    for w, f in parts[1:]:
        if f.omega.shape != f0.omega.shape or np.any(f.omega != f0.omega) or f.x0 != f0.x0:
            raise ValueError("the axes' responses must share the frequency grid and x0")
        H = H + w * f.H
        xi = xi + w * f.xi
        drift |= f.drift
        warnings += [m for m in f.warnings if m not in warnings]
    H[:, -1] = 1.0  # the gust velocity along its own axis
    return replace(f0, H=H, xi=xi, drift=drift, warnings=tuple(warnings),
                   n_extrapolated=max(f.n_extrapolated for _, f in parts),
                   max_condition=max(f.max_condition for _, f in parts))


def axis_label(angle_deg: float) -> str:
    """``vertical``, ``lateral`` or ``angle<deg>`` (for case ids and tables)."""
    a = float(angle_deg)
    if a == 0.0:
        return "vertical"
    if a == 90.0:
        return "lateral"
    return f"angle{a:g}"


def mode_families(model) -> tuple[np.ndarray, np.ndarray] | None:
    """Symmetric and antisymmetric mode indices of a model built from two halves.

    A model whose every Mach number has a symmetric and an antisymmetric aero
    set (format 1.1) and whose structure does not couple the two families
    splits into them: a mode with aerodynamic forces in an antisymmetric set
    is antisymmetric, every other mode symmetric.

    Returns
    -------
    (ndarray, ndarray) of int, or None
        None when the model does not split (a single set at some Mach, a
        full-span set, structural coupling).
    """
    sets = model.aero
    machs = model.machs
    if len(sets) != 2 * len(machs) or any(a.symmetry == "full" for a in sets):
        return None
    n = model.n_modes
    anti = np.zeros(n, bool)
    for a in sets:
        if a.symmetry == "antisymmetric":
            anti |= np.any(a.Q_hh != 0, axis=(0, 2)) | np.any(a.Q_hh != 0, axis=(0, 1))
            if a.has_boxes:
                anti |= np.any(a.Q_hj != 0, axis=(0, 2))
    s, t = np.flatnonzero(~anti), np.flatnonzero(anti)
    st = model.structure
    for m in (st.M_hh, st.B_hh, st.K_hh):
        if np.any(m[np.ix_(s, t)] != 0) or np.any(m[np.ix_(t, s)] != 0):
            return None
    return s, t


def family_model(model, axes, drives=(), sensors=()):
    """Return the part of a model that the gust axes excite, when it decouples.

    A vertical gust forces only the symmetric modes of a two-halves model
    and a lateral one only the antisymmetric modes; when the structure and
    the control law keep the families apart, the other family stays exactly
    at rest and the case is solved on the excited family alone (its modes,
    its aero sets, every output and control kept). The law keeps them apart
    when its driven surfaces force the excited family only, or when its
    sensors do not see the excited family at all (their commands stay zero).
    Otherwise the model is returned unchanged.

    Parameters
    ----------
    model : Model
    axes : sequence of {"vertical", "lateral"}
        The gust axes of the cases.
    drives : sequence of str
        Control surfaces a control law drives.
    sensors : sequence of str
        Model outputs the control law reads.

    Returns
    -------
    Model
        The family's model (``meta['family']`` says which) or ``model``.
    """
    fam = mode_families(model)
    axes = tuple(dict.fromkeys(axes))
    if fam is None or len(axes) != 1:
        return model
    keep_sym = axes[0] == "vertical"
    idx, other = fam if keep_sym else fam[::-1]
    want = "symmetric" if keep_sym else "antisymmetric"
    names = model.controls.names if model.controls is not None else ()

    def crosses(c) -> bool:  # surface c forces the other family
        if c not in names:
            return True
        j = names.index(c)
        return bool(np.any(model.controls.M_hc[other, j] != 0) or any(
            a.Q_hc is not None and np.any(a.Q_hc[:, other, j] != 0) for a in model.aero))

    def sees(y) -> bool:  # output y responds to the excited family or its gust
        if y not in model.outputs.names:
            return True
        i = model.outputs.names.index(y)
        o = model.outputs
        if any(np.any(d[i, idx] != 0) for d in (o.D0, o.D1, o.D2)):
            return True
        for a in model.aero:
            if a.Q_yh is not None and np.any(a.Q_yh[:, i][:, idx] != 0):
                return True
            if a.symmetry == want and (a.Q_yj is not None and np.any(a.Q_yj[:, i] != 0)
                                       or any(v is not None and np.any(v[:, i] != 0)
                                              for v in (a.Q_yG, a.Q_yG_y))):
                return True
        return False

    if any(crosses(c) for c in drives) and any(sees(y) for y in sensors):
        return model
    ix = np.ix_(idx, idx)
    st = model.structure
    structure = Structure(M_hh=st.M_hh[ix], B_hh=st.B_hh[ix], K_hh=st.K_hh[ix],
                          mode_names=tuple(st.mode_names[i] for i in idx))
    sets = []
    for a in model.aero:
        if a.symmetry != want:
            continue
        cut = {"Q_hh": a.Q_hh[:, idx][:, :, idx]}
        for name, sl in (("Q_hj", np.s_[:, idx]), ("Q_hc", np.s_[:, idx]),
                         ("Q_yh", np.s_[:, :, idx]), ("Q_hG", np.s_[:, idx]),
                         ("Q_hG_y", np.s_[:, idx])):
            v = getattr(a, name)
            cut[name] = None if v is None else v[sl]
        sets.append(replace(a, **cut))
    o = model.outputs
    outputs = Outputs(names=o.names, units=o.units, D0=o.D0[:, idx], D1=o.D1[:, idx],
                      D2=o.D2[:, idx], D2c=o.D2c)
    controls = (None if model.controls is None else
                Controls(names=model.controls.names, M_hc=model.controls.M_hc[idx]))
    return Model(name=model.name, reference_length=model.reference_length, structure=structure,
                 aero=tuple(sets), outputs=outputs, controls=controls,
                 gust_reference_x=model.gust_reference_x, description=model.description,
                 meta={**model.meta, "family": want})
