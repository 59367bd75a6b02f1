"""slabtrack — vertical vehicle–slab-track interaction with random track-bed stiffness.

Public API::

    cfg = slabtrack.load_config("my_track.toml")   # or a dict, or None for the paper case
    ds = slabtrack.simulate(cfg)                     # xarray.Dataset with units in attrs
"""

from __future__ import annotations

__version__ = "0.1.0"

from . import analytical
from .api import simulate
from .config.loader import load_config
from .base.errors import ConfigError, SimulationError

__all__ = ["__version__", "analytical", "load_config", "simulate", "ConfigError", "SimulationError"]
