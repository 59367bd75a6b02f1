"""Exceptions shared by the whole package.

``ConfigError`` is the one error type for bad user input: its message is a single line naming
the offending key, the value given and the constraint it violates. The CLI prints it and exits
with status 2. ``SimulationError`` reports numerical trouble (divergence) during a run.
"""

from __future__ import annotations

__all__ = ["ConfigError", "SimulationError", "shown"]


def shown(value: object) -> str:
    """A value as a user reads it in a message: strings quoted, plain numbers (never numpy
    reprs), ``true``/``false`` for booleans, "(not given)" for a missing value."""
    if value is None:
        return "(not given)"
    if isinstance(value, bool):
        return "true" if value else "false"
    item = getattr(value, "item", None)
    if callable(item) and getattr(value, "ndim", None) == 0:  # numpy scalar
        return shown(item())
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):  # numpy array
        return shown(value.tolist())
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(shown(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {shown(v)}" for k, v in value.items()) + "}"
    return repr(value)


class ConfigError(ValueError):
    """Invalid user input.

    Parameters
    ----------
    key : str
        Dotted key of the offending entry, e.g. ``"track.rail.EI"``.
    value : object
        The value that was given (shown with :func:`shown`: plain numbers, quoted strings).
    constraint : str
        What the value must satisfy, e.g. ``"must be > 0"``.
    """

    def __init__(self, key: str, value: object, constraint: str):
        self.key = key
        self.value = value
        self.constraint = constraint
        super().__init__(f"{key} = {shown(value)}: {' '.join(str(constraint).split())}")


class SimulationError(RuntimeError):
    """A run that could not be completed (diverged, lost contact beyond a bound, ...)."""
