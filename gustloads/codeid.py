"""The digest of the code that runs: sha256 over the package's own Python files.

``generated_by`` names a version, which stays the same across the commits of one release;
two results files of one version may still come from different code (two checkouts, a
working tree with edits, a ``python -m`` run that imported the package of its working
folder instead of the one on PYTHONPATH). Results files record this digest beside the
version (root attribute ``code_sha256``), ``gustloads info`` shows it, and a resume by
other code is refused as a resume by another version is. The standard library only.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
"""The folder of the gustloads package this process imported."""


def tree_sha256(root: Path) -> str:
    """Return sha256 over the ``.py`` files below ``root``, hex.

    Files in sorted order of their paths relative to ``root`` (POSIX form); each
    contributes its path, a NUL, its length in bytes (8 bytes, little-endian) and its
    bytes, so that a renamed, added, removed or edited file changes the digest and no
    two trees share one by concatenation. Other files (bytecode, data) do not count.
    """
    h = hashlib.sha256()
    files = sorted((p.relative_to(root).as_posix(), p) for p in root.rglob("*.py")
                   if p.is_file())
    for rel, path in files:
        data = path.read_bytes()
        h.update(rel.encode("utf-8", "surrogateescape") + b"\0")
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()


@functools.cache
def code_sha256() -> str:
    """Return :func:`tree_sha256` of this process's gustloads package, once per process.

    Read when a results file is created or resumed (the parent only; a few ms for the
    package's source), from the files as they are then: an edit during a run is not seen.
    """
    return tree_sha256(PACKAGE)
