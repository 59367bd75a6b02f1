"""Parsing of numbers with units (pint) into SI floats.

Every configuration value may be a plain number, taken as SI, or a string such as
``"80 km/h"`` or ``"40 MN/m^2"``, converted to the SI unit expected for the key. A unit of
the wrong dimension, NaN or infinity is a :class:`~slabtrack.errors.ConfigError`.
"""

from __future__ import annotations

import math
from functools import lru_cache

from .errors import ConfigError

__all__ = ["to_si"]


@lru_cache(maxsize=1)
def _registry():
    import pint

    return pint.UnitRegistry()


def _plain_float(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def to_si(key: str, value: object, unit: str) -> float:
    """Convert ``value`` to a float in ``unit`` (an SI unit string understood by pint).

    Parameters
    ----------
    key : str
        Dotted config key, used in error messages.
    value : float, int or str
        A number (already SI) or a string with a unit.
    unit : str
        Target unit, e.g. ``"m/s"``, ``"N/m^2"``; ``""`` for dimensionless.

    Returns
    -------
    float
    """
    if isinstance(value, bool):
        raise ConfigError(key, value, f"must be a number in {unit or '1'}")
    if isinstance(value, (int, float)):
        out = float(value)
    elif isinstance(value, str) and _plain_float(value) is not None:
        out = _plain_float(value)
    elif isinstance(value, str):
        ureg = _registry()
        try:
            q = ureg.Quantity(value.strip())
        except Exception:
            raise ConfigError(key, value, f"not a number with a unit (expected {unit or 'a plain number'})") from None
        try:
            out = float(q.to(unit or "dimensionless").magnitude) if hasattr(q, "to") else float(q)
        except Exception:
            raise ConfigError(key, value, f"unit does not fit this key (expected {unit or 'dimensionless'})") from None
    else:
        raise ConfigError(key, value, f"must be a number or a string with a unit ({unit or 'dimensionless'})")
    if not math.isfinite(out):
        raise ConfigError(key, value, "must be finite (not NaN or inf)")
    return out
