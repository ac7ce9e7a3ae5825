"""JSON documents of the CLI's ``--json`` options (schema: docs/cli-json.md).

Every document is one JSON object with ``format`` (``gustloads-<command>``) and
``format_version`` first. The output is strict JSON: NaN and infinities
become ``null`` (never the bare ``NaN`` that ``json.dumps`` writes by default),
numpy scalars and arrays become numbers and lists.
"""

from __future__ import annotations

import json
import math

FORMAT_VERSION = 1
"""Version of the ``--json`` documents; fields are only ever added within a version."""

DOCUMENT_VERSIONS = {"expand": 2}
"""Documents at another version than :data:`FORMAT_VERSION`: ``gustloads-expand`` 2 has
the results file's /cases names (:func:`gustloads.jobs.case_row`; 1 had its own)."""


def _clean(value):
    """Return a JSON-ready copy of ``value``: NaN/inf -> None, numpy -> Python, tuples -> lists."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    # numpy scalars and arrays (imported lazily: this module is used by light commands too)
    tolist = getattr(value, "tolist", None)
    if tolist is not None:
        return _clean(tolist())
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    return str(value)


def document(command: str, **fields) -> dict:
    """Return the JSON object of ``command``: format, format_version, then ``fields`` in order."""
    return {"format": f"gustloads-{command}",
            "format_version": DOCUMENT_VERSIONS.get(command, FORMAT_VERSION), **fields}


def dumps(doc: dict) -> str:
    """Strict JSON text of ``doc`` (``allow_nan=False`` after NaN -> null)."""
    return json.dumps(_clean(doc), indent=1, allow_nan=False)
