"""Models by reference, loaded once per process."""

from __future__ import annotations

import functools
import weakref

from gustloads.directions import axes_needed, family_model
from gustloads.model import Model


@functools.lru_cache(maxsize=16)
def load_model(ref: str) -> Model:
    """Load a model by reference (``builtin:<name>`` or an HDF5 path); cached per process."""
    if ref.startswith("builtin:"):
        from gustloads.builtin import load_builtin

        return load_builtin(ref[len("builtin:"):])
    from gustloads.model.hdf5 import read_model

    return read_model(ref)


def model_info(ref: str) -> tuple[str, str]:
    """Model name and fingerprint for the results file.

    Parameters
    ----------
    ref : str
        A model reference (``builtin:<name>`` or an HDF5 path).

    Returns
    -------
    name : str
    sha256 : str
        :func:`gustloads.model.hdf5.model_fingerprint` of the model.
    """
    m = load_model(ref)
    return m.name, _fingerprint(m)


def describe_model(m: Model) -> str:
    """Return a few lines on a model: sizes, natural frequencies in vacuo, aero sets, outputs.

    Parameters
    ----------
    m : Model

    Returns
    -------
    str
        The text ``gustloads info`` prints (no trailing newline).
    """
    import numpy as np
    from scipy.linalg import eigh

    lines = [f"model {m.name}: {m.n_modes} modes, {m.n_controls} control surfaces, "
             f"{m.n_outputs} outputs, L = {m.reference_length:g} m"
             + ("" if m.gust_reference_x is None else f", x0 = {m.gust_reference_x:g} m")]
    if m.description:
        lines.append(f"  {m.description}")
    st = m.structure
    lam = eigh(st.K_hh, st.M_hh, eigvals_only=True)
    freqs = np.sqrt(np.clip(lam, 0.0, None)) / (2 * np.pi)
    lines.append("  coordinates: " + ", ".join(st.mode_names))
    lines.append("  natural frequencies in vacuo (Hz): " + ", ".join(
        f"{f:.4g}" for f in np.sort(freqs)))
    for a in m.aero:
        if a.has_boxes:
            zones = np.unique(a.zone)
            gust = (f"{a.Q_hj.shape[2]} gust boxes, x from {a.x_j.min():g} to {a.x_j.max():g} m, "
                    f"zones {', '.join(str(z) for z in zones)}")
        else:
            gust = f"ready Q_hG at x0 = {a.x0_G:g} m"
        lines.append(f"  aero {a.label}: Mach {a.mach:g}, {a.k.size} k from {a.k[0]:g} to "
                     f"{a.k[-1]:g}, {gust}")
    lines.append("  outputs: " + ", ".join(f"{n} [{u}]" for n, u in
                                         zip(m.outputs.names, m.outputs.units)))
    if m.controls is not None:
        lines.append("  controls: " + ", ".join(m.controls.names))
    return "\n".join(lines)


_FINGERPRINTS: dict = {}
"""id(model) -> (weak reference to the model, fingerprint), in this process (load_model
caches the models themselves)."""


def _fingerprint(m: Model) -> str:
    """:func:`gustloads.model.hdf5.model_fingerprint` of ``m``, computed once per process.

    The parent fingerprints each model for the results file and, at -j1, checks the same
    object again before solving: one hash of a 19 MB model instead of two.
    """
    from gustloads.model.hdf5 import model_fingerprint

    hit = _FINGERPRINTS.get(id(m))
    if hit is not None and hit[0]() is m:  # an id is reused once its object is gone
        return hit[1]
    fp = model_fingerprint(m)
    _FINGERPRINTS[id(m)] = (weakref.ref(m), fp)
    return fp


def load_checked_model(ref: str, expected: dict) -> Model:
    """:func:`load_model`, refusing a model whose fingerprint is not the run's.

    Workers load the models themselves: a model file replaced during a run would be
    picked up by them while the results record the fingerprint the parent saw.

    Raises
    ------
    ModelError
        The model differs from the one the run started with (its cases fail).
    """
    from gustloads.errors import ModelError

    m = load_model(ref)
    want = expected.get(ref)
    if want is None:
        return m
    have = _fingerprint(m)
    if have != want:
        raise ModelError(model_changed(ref, have, want))
    return m


def model_changed(ref: str, have: str, want: str) -> str:
    """Return why a case fails: its model's fingerprint ``have`` is not the run's ``want``."""
    return (f"{ref}: the model changed during the run (fingerprint {have[:12]}... != the "
            f"run's {want[:12]}...); its cases are not solved with another model than the "
            f"results record")


def fingerprints_used(refs) -> dict[str, str]:
    """Fingerprints of the models ``refs`` as this process loads them (cached), {ref: sha256}.

    A process-pool worker sends them with its results, for the parent to check them
    against the run's (:meth:`gustloads.runner.executors.ProcessExecutor.expect`); a model
    that does not load is left out (its cases have failed with the reason).
    """
    out = {}
    for ref in sorted(set(refs)):
        try:
            out[ref] = _fingerprint(load_model(ref))
        except Exception:  # noqa: BLE001 - a model that does not load: its cases said why
            continue
    return out


def solved_on(model: Model, law, angles_deg) -> Model:
    """Return the model the runner solves a job on: ``model``, or the mode family excited.

    A model of two decoupled halves is solved on the family its gust axes excite
    (:func:`gustloads.directions.family_model`) when the control law's surfaces and
    sensors keep the families apart; otherwise, and for a one-family model, ``model``.
    :func:`gustloads.runner.run_job` and ``model export-ss``
    (:func:`gustloads.runner.methods.case_state_space`) both choose through here, so the
    exported state space is the one the state-space method solves.

    Parameters
    ----------
    model : Model
    law : ControlLaw or None
        The job's control law (None: open loop).
    angles_deg : sequence of float
        The gust angles of the job's cases (0: vertical, 90: lateral).

    Returns
    -------
    Model
    """
    drives = () if law is None else tuple(s for a in law.actuators for s in a.surfaces)
    sensors = () if law is None else tuple(law.sensors)
    axes = tuple(axes_needed(list(angles_deg)))
    # the same family object for every job of a model in this process: its aero sets stay
    # the same objects, so gustloads.aero's per-set caches (scaled box tables, interpolated
    # aerodynamics) serve every control law and flight condition
    key = (id(model), axes, drives, sensors)
    hit = _known(key, model)
    if hit is not None:
        return hit
    fam = family_model(model, axes, drives, sensors)
    if fam is not model:
        # the family's content depends on the model and the family alone (the law only
        # decides whether the model splits): one object for every law that splits it
        fkey = (id(model), fam.meta["family"])
        same = _known(fkey, model)
        if same is not None:
            fam = same
        else:
            _remember(fkey, model, fam)
    _remember(key, model, fam)
    return fam


def family_of(model: Model, family: str) -> Model:
    """Return the mode family ``family`` of ``model``, the object :func:`solved_on` gives.

    The rational fit of a job solved on a family (:func:`gustloads.runner.methods.
    solved_model`) then is made on the very model the job simulates, not on a second
    copy of it made for the fit (about 2-5 ms of CPU for the GTA, once per process).

    Parameters
    ----------
    model : Model
        A model of two decoupled halves.
    family : {"symmetric", "antisymmetric"}
        ``meta['family']`` of the family wanted.

    Returns
    -------
    Model
    """
    fkey = (id(model), family)
    same = _known(fkey, model)
    if same is not None:
        return same
    fam = family_model(model, [_FAMILY_AXIS[family]])
    _remember(fkey, model, fam)
    return fam


def _known(key, model: Model) -> Model | None:
    """Return the family kept under ``key`` for this very ``model`` (None if none)."""
    hit = _FAMILIES.get(key)
    return hit[1] if hit is not None and hit[0]() is model else None


def _remember(key, model: Model, fam: Model) -> None:
    """Keep ``fam`` under ``key`` while ``model`` lives (the oldest entry dropped when full)."""
    if key not in _FAMILIES and len(_FAMILIES) >= _FAMILIES_SIZE:
        _FAMILIES.pop(next(iter(_FAMILIES)))
    _FAMILIES[key] = (weakref.ref(model), fam)


_FAMILIES: dict[tuple, tuple] = {}
_FAMILIES_SIZE = 16
_FAMILY_AXIS = {"symmetric": "vertical", "antisymmetric": "lateral"}
"""The gust axis that excites each mode family (:func:`gustloads.directions.family_model`)."""

