"""Models loaded in the fork server before it forks any worker (``GUSTLOADS_PRELOAD_MODELS``).

Imported by the fork server only, last of :data:`gustloads.forkserver.WORKER_PRELOAD`: each
model reference the variable names (one a line; ``gustloads run -j N`` sets it from the deck,
:func:`gustloads.cli.run.deck_models`) is loaded and fingerprinted into this process's
caches (:func:`gustloads.runner.models.load_model`), so that every worker forked afterwards
starts with it in memory, its pages shared, instead of reading and checking the file itself
(about 0.1 s of CPU a worker for the built-in GTA, before its first job). A reference that
does not load is left to the workers, whose cases report why. Without the variable: nothing.
The server closes the file it read: no HDF5 file is open when it forks.
"""

from __future__ import annotations

import os

from gustloads.forkserver import PRELOAD_MODELS_ENV
from gustloads.runner.models import fingerprints_used


def preload_models() -> dict[str, str]:
    """Load and fingerprint the models :data:`PRELOAD_MODELS_ENV` names; {ref: sha256}."""
    return fingerprints_used(r for r in os.environ.get(PRELOAD_MODELS_ENV, "").split("\n")
                             if r)


preload_models()
