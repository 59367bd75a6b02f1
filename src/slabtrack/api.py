"""High-level entry points: one deterministic run → one Dataset."""

from __future__ import annotations

import numpy as np
import xarray as xr

from . import kernel
from .errors import SimulationError
from .results import to_dataset
from .solver import build_model, run_batch

__all__ = ["simulate"]


def simulate(config=None, *, irregularity=None) -> xr.Dataset:
    """Run one vehicle passage and return its results.

    Parameters
    ----------
    config : path, dict or None
        Configuration (see docs/config.md); None runs the paper case.
    irregularity : (grid, x0, dx), optional
        Rail irregularity on a uniform grid (m), overriding the config's ``[irregularity]``.

    Returns
    -------
    xarray.Dataset
        Time histories at the observation points, contact forces, wheel positions, vehicle
        DOFs, envelopes over the measured zone, and the resolved configuration in ``attrs``.

    Raises
    ------
    ConfigError
        Invalid input.
    SimulationError
        The run diverged (the message names the time step and the wheel position).
    """
    model = build_model(config)
    batch = run_batch(model, model.props.k_bed[None, :], None, irregularity, record=True)
    if batch.status[0] != kernel.OK:
        raise SimulationError(batch.error_message(0))
    return to_dataset(batch, 0)
