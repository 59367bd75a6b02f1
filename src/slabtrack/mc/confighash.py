"""Canonical JSON, hashing and comparison of run configurations.

A Monte Carlo store remembers the configuration it was computed for as canonical JSON (sorted
keys, no insignificant whitespace, no NaN/inf) together with its SHA-256 hash. Resuming a store
compares the hash; when it differs, :func:`config_diff` names the differing entries as dotted
keys so that the user sees what changed.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np

from slabtrack.errors import ConfigError

__all__ = ["canonical_json", "config_hash", "normalise_config", "flatten", "config_diff"]

_MISSING = object()


def _to_json_native(value: Any) -> Any:
    """``json.dumps`` hook for numpy scalars and arrays."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON-serialisable")


def canonical_json(config: dict) -> str:
    """The canonical JSON text of ``config``.

    Raises
    ------
    ConfigError
        If ``config`` is not a dict or holds values JSON cannot represent exactly
        (objects, NaN, infinities).
    """
    if not isinstance(config, dict):
        raise ConfigError("config", type(config).__name__, "must be a dict")
    try:
        return json.dumps(
            config,
            sort_keys=True,
            separators=(",", ":"),
            ensure_ascii=True,
            allow_nan=False,
            default=_to_json_native,
        )
    except (TypeError, ValueError) as exc:
        raise ConfigError("config", "<dict>", f"must be JSON-serialisable ({exc})") from None


def normalise_config(config: dict) -> dict:
    """``config`` after a JSON round trip (tuples become lists, numpy scalars plain numbers)."""
    return json.loads(canonical_json(config))


def config_hash(config: dict) -> str:
    """SHA-256 hex digest of the canonical JSON of ``config``."""
    return hashlib.sha256(canonical_json(config).encode("ascii")).hexdigest()


def flatten(config: dict, prefix: str = "") -> dict[str, Any]:
    """Nested dicts flattened to ``{"a.b.c": value}``; lists are kept as leaf values."""
    flat: dict[str, Any] = {}
    for key, value in config.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            flat.update(flatten(value, dotted + "."))
        else:
            flat[dotted] = value
    return flat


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
