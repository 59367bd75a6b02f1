"""Monte Carlo runs of slabtrack: chunked evaluation on any executor, resumable Zarr store.

Public API
----------
run_monte_carlo
    Evaluate N samples of a configuration and store them (:mod:`slabtrack.mc.runner`).
ChunkResult
    What an evaluation function returns for a chunk of samples (:mod:`slabtrack.mc.types`).
make_executor
    Serial, local-process or dask executors (:mod:`slabtrack.mc.executors`).
create_store, open_store, load_history, store_info
    The Zarr store of a run (:mod:`slabtrack.mc.store`).
"""

from slabtrack.mc.executors import EXECUTORS, make_executor
from slabtrack.mc.runner import ExecutorFailure, default_chunk_size, run_monte_carlo
from slabtrack.mc.store import create_store, load_history, open_store, store_info
from slabtrack.mc.types import ChunkResult

__all__ = [
    "EXECUTORS",
    "ChunkResult",
    "ExecutorFailure",
    "create_store",
    "default_chunk_size",
    "load_history",
    "make_executor",
    "open_store",
    "run_monte_carlo",
    "store_info",
]
