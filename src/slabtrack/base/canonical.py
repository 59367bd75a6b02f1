"""Canonical JSON, hashing and dotted flattening of configurations (no slabtrack dependencies).

A configuration is stored, hashed and compared as *canonical JSON*: sorted keys, no
insignificant whitespace, ASCII only, no NaN/inf. This module sits in the lowest layer of the
package (next to :mod:`slabtrack.base.errors`), so that the config layer and the Monte Carlo package
(:mod:`slabtrack.mc.confighash`, which re-exports these names) share one definition without the
config layer importing the Monte Carlo package.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np

from .errors import ConfigError

__all__ = ["canonical_json", "config_hash", "normalise_config", "flatten"]


def _to_json_native(value: Any) -> Any:
    """``json.dumps`` hook for numpy scalars and arrays."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON-serialisable")


def canonical_json(config: dict) -> str:
    """The canonical JSON text of ``config``.

    Parameters
    ----------
    config : dict
        Nested dict of JSON-representable values (numpy scalars and arrays are converted).

    Returns
    -------
    str
        Sorted keys, separators ``","`` and ``":"``, ASCII only.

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
    """SHA-256 hex digest (64 characters) of the canonical JSON of ``config``."""
    return hashlib.sha256(canonical_json(config).encode("ascii")).hexdigest()


def flatten(config: dict, prefix: str = "") -> dict[str, Any]:
    """Nested dicts flattened to ``{"a.b.c": value}``; lists are kept as leaf values.

    Parameters
    ----------
    config : dict
        Nested dict.
    prefix : str, default ""
        Prepended to every dotted key.

    Returns
    -------
    dict
        Dotted key -> leaf value (an empty dict is a leaf).
    """
    flat: dict[str, Any] = {}
    for key, value in config.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            flat.update(flatten(value, dotted + "."))
        else:
            flat[dotted] = value
    return flat
