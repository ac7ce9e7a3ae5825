"""Built-in models, referenced in decks as ``builtin:<name>``.

``typical-section``
    2-D pitch-plunge airfoil (Theodorsen/Sears), outputs lift, moment_ea,
    plunge_acc; see :mod:`gustloads.builtin.typical_section`.
``typical-section-flap``
    The same with a trailing-edge flap (control ``flap``, nc = 1) and a
    ``hinge_moment`` output.
``gta``
    A generic transport aircraft like the seed's GTA: beam stick model, nine
    symmetric and nine antisymmetric modes, doublet-lattice aerodynamics
    (panelaero) in a symmetric and an antisymmetric aero set, ailerons (both
    and differential) and rudder, wing, fin and fuselage loads by force
    summation; stored in ``data/gta.h5`` (regenerate: ``gustloads model build gta``).
"""

from __future__ import annotations

from gustloads.errors import ModelError
from gustloads.model import Model

BUILTIN_NAMES = ("typical-section", "typical-section-flap", "gta", "free-flying")
"""Names accepted by :func:`load_builtin`."""


def load_builtin(name: str) -> Model:
    """Build a built-in model with its default parameters.

    Parameters
    ----------
    name : str
        One of :data:`BUILTIN_NAMES`, without the ``builtin:`` prefix.

    Returns
    -------
    Model

    Raises
    ------
    ModelError
        For an unknown name; the message lists the known names.
    """
    if name in ("typical-section", "typical-section-flap"):
        # imported only here: its Theodorsen and Sears functions need scipy.special
        from gustloads.builtin import typical_section as ts

        return ts.make_model(ts.TypicalSectionParams(), flap=name == "typical-section-flap")
    if name == "free-flying":
        from gustloads.builtin.free_flying import free_flying_model

        return free_flying_model()
    if name == "gta":
        from pathlib import Path

        from gustloads.model.hdf5 import read_model

        return read_model(Path(__file__).parent / "data" / "gta.h5")
    known = ", ".join(BUILTIN_NAMES)
    hint = " (give the name without the 'builtin:' prefix)" if str(name).startswith(
        "builtin:") else ""
    raise ModelError(f"unknown builtin model '{name}'{hint}; known: {known}")
