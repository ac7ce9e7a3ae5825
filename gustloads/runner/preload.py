"""Models loaded in the fork server before it forks any worker (``GUSTLOADS_PRELOAD_MODELS``).

Imported by the fork server only, last of :data:`gustloads.forkserver.WORKER_PRELOAD`: each
model reference the variable names (one a line; ``gustloads run -j N`` sets it from the deck,
:func:`gustloads.cli.run.deck_models`) is loaded and fingerprinted into this process's
caches (:func:`gustloads.runner.models.load_model`), so that every worker forked afterwards
starts with it in memory, its pages shared, instead of reading and checking the file itself
(about 0.1 s of CPU a worker for the built-in GTA, before its first job). A reference that
does not load is left to the workers, whose cases report why. Without the variable: nothing.
The server closes the file it read: no HDF5 file is open when it forks.

The server also ends without the interpreter's teardown (:func:`_end_quickly`): at the end
of a run it holds the run's stdout and stderr until it is gone, so whoever reads them
through a pipe waits for it.
"""

from __future__ import annotations

import atexit
import os

from gustloads.exits import end_process
from gustloads.forkserver import FORK_SERVER_ENV, PRELOAD_MODELS_ENV
from gustloads.runner.models import fingerprints_used
from gustloads.timeline import mark


def preload_models() -> dict[str, str]:
    """Load and fingerprint the models :data:`PRELOAD_MODELS_ENV` names; {ref: sha256}."""
    return fingerprints_used(r for r in os.environ.get(PRELOAD_MODELS_ENV, "").split("\n")
                             if r)


def _end_quickly() -> None:
    """End the fork server at once when it exits (its "alive" pipe closed by the run).

    Registered after every module it preloads, so it runs before their exit handlers,
    which have nothing to do in the server (no file open, no child of its own to join:
    its workers are the pools' and exit with their pools; a worker forked from it exits
    through ``os._exit`` and never runs these handlers); then no teardown of numpy,
    h5py, the solver and the models (about 0.05-0.1 s).
    """
    end_process(0)  # a failed flush (a closed pipe) is ignored: nothing left to say


preload_models()
mark("fork server preloaded")  # its workers can be forked from here on (the timeline)
if os.environ.get(FORK_SERVER_ENV):  # the fork server of start_fork_server, no other process
    atexit.register(_end_quickly)
