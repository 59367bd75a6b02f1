"""Exceptions shared by the whole package.

``ConfigError`` is the one error type for bad user input: its message is a single line naming
the offending key, the value given and the constraint it violates. The CLI prints it and exits
with status 2. ``SimulationError`` reports numerical trouble (divergence) during a run.
"""

from __future__ import annotations

__all__ = ["ConfigError", "SimulationError"]


class ConfigError(ValueError):
    """Invalid user input.

    Parameters
    ----------
    key : str
        Dotted key of the offending entry, e.g. ``"track.rail.EI"``.
    value : object
        The value that was given (shown with ``repr``).
    constraint : str
        What the value must satisfy, e.g. ``"must be > 0"``.
    """

    def __init__(self, key: str, value: object, constraint: str):
        self.key = key
        self.value = value
        self.constraint = constraint
        super().__init__(f"{key} = {value!r}: {constraint}")


class SimulationError(RuntimeError):
    """A run that could not be completed (diverged, lost contact beyond a bound, ...)."""
