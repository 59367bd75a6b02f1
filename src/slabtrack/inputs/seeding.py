"""Explicit, reproducible randomness: one root seed, one seed per sample and stream.

Every Monte Carlo realisation draws its random inputs from its own
:class:`numpy.random.SeedSequence`, derived from the run's root seed and the sample index
only, so a sample's inputs never depend on the executor, the number of workers or how the
samples were chunked. Independent inputs of one sample (bed stiffness, pad stiffness, rail
irregularity) use separate streams so that switching one of them on or off leaves the
others unchanged.
"""

from __future__ import annotations

import numpy as np

__all__ = ["STREAMS", "sample_seed", "sample_rng"]

#: Stream identifiers of the independent random inputs of one sample.
STREAMS = {"bed": 0, "pad": 1, "irregularity": 2}


def sample_seed(root_seed: int, index: int, stream: str) -> np.random.SeedSequence:
    """Seed sequence of sample ``index`` for the random input ``stream``.

    Parameters
    ----------
    root_seed : int
        Non-negative root seed of the run.
    index : int
        Sample index (0-based, global over the whole run).
    stream : {"bed", "pad", "irregularity"}
        Which random input.
    """
    return np.random.SeedSequence(int(root_seed), spawn_key=(int(index), STREAMS[stream]))


def sample_rng(root_seed: int, index: int, stream: str) -> np.random.Generator:
    """A fresh PCG64 generator for (root seed, sample index, stream)."""
    return np.random.Generator(np.random.PCG64(sample_seed(root_seed, index, stream)))
