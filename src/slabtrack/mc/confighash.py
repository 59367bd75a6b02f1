"""Canonical JSON, hashing and comparison of run configurations.

A Monte Carlo store remembers the configuration it was computed for as canonical JSON (sorted
keys, no insignificant whitespace, no NaN/inf) together with its SHA-256 hash. Resuming a store
compares the hash; when it differs, :func:`config_diff` names the differing entries as dotted
keys so that the user sees what changed.

The canonical JSON, hash and flattening live in :mod:`slabtrack.base.canonical` (below the config
layer) and are re-exported here.
"""

from __future__ import annotations

import json
from typing import Any

from slabtrack.base.canonical import canonical_json, config_hash, flatten, normalise_config

__all__ = ["canonical_json", "config_hash", "normalise_config", "flatten", "config_diff"]

_MISSING = object()


def _text(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def config_diff(stored: dict, given: dict) -> list[tuple[str, Any, Any]]:
    """Entries that differ between two configurations.

    Returns
    -------
    list of (key, stored_value, given_value)
        Sorted by dotted key; a value missing on one side is reported as ``"<missing>"``.
    """
    a = flatten(normalise_config(stored))
    b = flatten(normalise_config(given))
    out = []
    for key in sorted(set(a) | set(b)):
        va, vb = a.get(key, _MISSING), b.get(key, _MISSING)
        if va is _MISSING or vb is _MISSING or _text(va) != _text(vb):
            out.append(
                (
                    key,
                    "<missing>" if va is _MISSING else va,
                    "<missing>" if vb is _MISSING else vb,
                )
            )
    return out
