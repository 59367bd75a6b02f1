"""Run a Monte Carlo study chunk by chunk on any executor and store it as it goes.

The evaluation of samples is supplied by the caller as a picklable top-level function with
the contract documented in :func:`run_monte_carlo`. The runner decides which samples still
have to be computed, cuts them into chunks, keeps a bounded number of chunks in flight on the
executor and writes every finished chunk to the store at once, from the main process only.
"""

from __future__ import annotations

import math
import pickle
import sys
import warnings
from collections import deque
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, CancelledError, wait
from numbers import Integral
from pathlib import Path
from typing import Callable

import numpy as np
from tqdm import tqdm

from slabtrack.base.errors import ConfigError
from slabtrack.mc.executors import check_executor_kind, check_workers, make_executor
from slabtrack.mc.confighash import canonical_json
from slabtrack.mc.store import (StoreWriter, check_creatable, check_resumable, consolidate, create_store,
                                repair_store)
from slabtrack.mc.types import ChunkResult, check_chunk_result

__all__ = ["run_monte_carlo", "default_chunk_size", "evaluate_chunk", "collect_result", "ChunkResult", "ExecutorFailure",
           "store_finished"]

#: Most samples of one run.
MAX_SAMPLES = 10_000_000
#: Largest chunk chosen by default.
MAX_DEFAULT_CHUNK = 64


class ExecutorFailure(RuntimeError):
    """The executor itself broke (worker pool died, dask gave up on a task).

    Every chunk finished before the failure is stored; run again with ``resume=True``.
    ``reason`` is the one-line cause (without the advice to resume).
    """

    def __init__(self, reason: str):
        self.reason = " ".join(str(reason).split())
        super().__init__(f"{self.reason}; the finished chunks are stored, run again with resume=True")


def default_chunk_size(remaining: int, n_workers: int) -> int:
    """``ceil(remaining / (16 * n_workers))`` rounded up to a multiple of the lane count of the
    compiled kernel (4 realisations advance together) and clipped to ``[4, 64]``.

    Sixteen chunks per worker keep every worker busy until close to the end: the last chunk to
    finish delays the run by at most 1/16 of one worker's share (with four chunks per worker,
    rounded up to whole lane groups, one worker ran 112 of 200 samples: 30 s instead of 26 s,
    measured). They also make the progress bar move; the upper bound keeps the work lost by an
    interruption and the memory of a chunk result small, and the per-chunk overhead (pickling,
    one store write, ≈ 10 ms) stays small against a lane group of ≈ 1 s.
    """
    from slabtrack.solve.kernelgen import LANES  # light import: no numba in the runner

    size = math.ceil(max(1, math.ceil(remaining / (16 * max(1, n_workers)))) / LANES) * LANES
    return int(min(MAX_DEFAULT_CHUNK, size))


def _positive_int(key: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral) or value <= 0:
        raise ConfigError(key, value, "must be a positive integer")
    return int(value)


def evaluate_chunk(evaluate, config, indices, root_seed, n_samples, history_indices):
    """Worker side: call ``evaluate`` and turn any exception into a failed chunk."""
    try:
        result = evaluate(config, indices, root_seed, n_samples, history_indices)
    except Exception as exc:  # noqa: BLE001 - a broken chunk must not stop the run
        return ChunkResult.failed(indices, f"chunk failed: {type(exc).__name__}: {exc}")
    try:
        return check_chunk_result(result, indices)
    except ValueError as exc:
        return ChunkResult.failed(indices, f"chunk failed: invalid result: {exc}")


def _is_executor_failure(exc: BaseException) -> bool:
    if isinstance(exc, (BrokenExecutor, CancelledError)):
        return True
    distributed = sys.modules.get("distributed")
    killed = getattr(distributed, "KilledWorker", None)
    return killed is not None and isinstance(exc, killed)


def _failure_text(exc: BaseException) -> str:
    return f"executor failed ({type(exc).__name__}: {exc})"


def collect_result(future, indices: np.ndarray, writer: StoreWriter) -> ChunkResult:
    """The checked result of a finished chunk; raises :class:`ExecutorFailure`."""
    try:
        result = future.result()
    except BaseException as exc:
        if _is_executor_failure(exc) or not isinstance(exc, Exception):
            raise ExecutorFailure(_failure_text(exc)) from exc
        return ChunkResult.failed(indices, f"chunk failed: {type(exc).__name__}: {exc}")
    try:
        result = check_chunk_result(result, indices)
    except ValueError as exc:
        return ChunkResult.failed(indices, f"chunk failed: invalid result: {exc}")
    problem = writer.schema_problem(result)
    if problem is not None:
        text = f"chunk failed: result does not fit the store: {problem}"
        return ChunkResult.failed(indices, text)
    return result


def _run_chunks(submit, chunks: deque, limit: int, writer: StoreWriter, bar) -> None:
    """Keep up to ``limit`` chunks in flight and store each one as soon as it finishes.

    ``submit(indices)`` returns a future. When the executor breaks down, the chunks that did
    finish are still stored before :class:`ExecutorFailure` is raised; on any exit the
    futures still pending are cancelled.
    """
    in_flight: dict = {}
    n_failed = 0

    def store(future) -> None:
        nonlocal n_failed
        indices = in_flight.pop(future)
        result = collect_result(future, indices, writer)
        writer.write_chunk(result)
        failed = sum(1 for text in result.errors if text)
        if failed:
            n_failed += failed
            bar.set_postfix(failed=n_failed, refresh=False)
        bar.update(len(indices))

    try:
        while chunks or in_flight:
            while chunks and len(in_flight) < limit:
                indices = chunks.popleft()
                try:
                    in_flight[submit(indices)] = indices
                except Exception as exc:
                    if not _is_executor_failure(exc):
                        raise
                    raise ExecutorFailure(_failure_text(exc)) from exc
            finished, _ = wait(list(in_flight), return_when=FIRST_COMPLETED)
            for future in finished:
                store(future)
    except (ExecutorFailure, KeyboardInterrupt):
        # an interrupt or a broken executor: keep every chunk that did finish, then stop
        store_finished(in_flight, store)
        raise
    finally:
        for future in in_flight:
            future.cancel()


def store_finished(in_flight: dict, store) -> None:
    """Call ``store(future)`` for every future of ``in_flight`` that finished with a result.

    Used when a run stops early (Ctrl-C, a broken executor): what is finished is kept. A
    further interrupt while storing is ignored until the chunk being written is complete.
    """
    import signal
    import threading

    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        for future in list(in_flight):
            try:
                ok = future.done() and not future.cancelled() and future.exception(timeout=0) is None
            except BaseException:  # noqa: BLE001 - a future that cannot say is not finished
                ok = False
            if ok:
                try:
                    store(future)
                except ExecutorFailure:
                    pass
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)


def _check_history_indices(history_indices, n_samples: int) -> frozenset[int]:
    try:
        wanted = frozenset(int(i) for i in history_indices)
    except (TypeError, ValueError):
        raise ConfigError(
            "history_indices", history_indices, "must be an iterable of sample indices"
        ) from None
    bad = sorted(i for i in wanted if not 0 <= i < n_samples)
    if bad:
        raise ConfigError("history_indices", bad[:5], f"must lie in [0, {n_samples})")
    return wanted


def run_monte_carlo(
    config: dict,
    n_samples: int,
    store_path,
    *,
    evaluate: Callable,
    executor: str = "processes",
    workers: int | None = None,
    scheduler: str | None = None,
    seed: int = 0,
    chunk_size: int | None = None,
    history_indices=(),
    resume: bool = False,
    force: bool = False,
    progress: bool = True,
    max_in_flight: int | None = None,
) -> Path:
    """Evaluate ``n_samples`` realisations of ``config`` and store them in ``store_path``.

    Evaluate contract::

        evaluate(config: dict, indices: np.ndarray[int], root_seed: int, n_samples: int, history_indices: frozenset[int]) -> ChunkResult

    ``evaluate`` must be a picklable top-level function (importable by module and name in
    worker processes). It computes the samples ``indices`` (int64, sorted) of the run with
    root seed ``root_seed`` and ``n_samples`` samples; the random inputs of sample ``i`` must
    depend only on ``(config, root_seed, n_samples, i)``, drawn from
    ``slabtrack.inputs.seeding.sample_rng(root_seed, i, stream)``, which makes the stored results
    bit-identical whatever the executor, number of workers and chunk size. It returns a
    :class:`~slabtrack.mc.types.ChunkResult` whose ``indices`` are those samples, with
    ``summaries`` (float64 (n,), NaN where a sample failed), ``inputs`` ((n, ...)), ``errors``
    (``""`` for success, else the message), ``units`` and ``histories`` (full time histories
    as :class:`xarray.Dataset`, only for the samples in ``history_indices``, which the runner
    passes as the requested indices that lie in this chunk). ``evaluate`` catches the
    exceptions of a single sample itself and reports them in ``errors``; an exception that
    escapes it, or a result that does not satisfy this contract, is recorded as the error of
    every sample of the chunk and the run continues.

    Parameters
    ----------
    config : dict
        JSON-serialisable configuration; stored with its SHA-256 hash.
    n_samples : int
        Number of samples N (> 0).
    store_path : str or path-like
        Directory of the Zarr store of the run (see :mod:`slabtrack.mc.store`).
    evaluate : callable
        The evaluation function, see above.
    executor : {"processes", "serial", "dask"}, default "processes"
        Where chunks run, see :func:`~slabtrack.mc.executors.make_executor`.
    workers : int, optional
        Worker processes (default: one per core).
    scheduler : str, optional
        ``"tcp://HOST:PORT"`` of a dask scheduler (``executor="dask"`` only).
    seed : int, default 0
        Non-negative root seed.
    chunk_size : int, optional
        Samples per chunk; default :func:`default_chunk_size` of the samples still to do and
        the executor's worker count (``ceil(remaining / (4 * workers))`` clipped to [1, 64]).
    history_indices : iterable of int, default ()
        Samples whose full time histories are kept in the store.
    resume : bool, default False
        Continue an existing store: only samples not flagged ``done`` are computed. The store
        must have the same config hash, ``n_samples`` and seed. A missing store is created.
    force : bool, default False
        Replace an existing store.
    progress : bool, default True
        Show a progress bar (samples done, samples/s, ETA) when stderr is a terminal.
    max_in_flight : int, optional
        Chunks submitted but not yet collected; default ``2 * workers`` (1 for serial), so
        every worker has one chunk running and one queued.

    Returns
    -------
    pathlib.Path
        The store path.

    Raises
    ------
    ConfigError
        Invalid arguments, an existing store without ``force``/``resume``, a store that does
        not match on resume, or an unreachable scheduler.
    ExecutorFailure
        The executor broke down; finished chunks are stored and ``resume=True`` continues.
    """
    n_samples = _positive_int("n_samples", n_samples)
    if n_samples > MAX_SAMPLES:
        raise ConfigError("n_samples", n_samples, f"at most {MAX_SAMPLES} samples per run (the store holds a row per sample)")
    if chunk_size is not None:
        chunk_size = _positive_int("chunk_size", chunk_size)
    if max_in_flight is not None:
        max_in_flight = _positive_int("max_in_flight", max_in_flight)
    workers = check_workers(workers)
    executor = check_executor_kind(executor)
    if isinstance(seed, bool) or not isinstance(seed, Integral) or not 0 <= seed <= 2**63 - 1:
        raise ConfigError("seed", seed, "must be an integer in 0 … 2^63 − 1")
    seed = int(seed)
    if not callable(evaluate):
        raise ConfigError("evaluate", evaluate, "must be callable")
    if executor == "processes":
        try:
            pickle.dumps(evaluate)
        except Exception:  # noqa: BLE001 - any pickling problem means the same
            raise ConfigError(
                "evaluate", evaluate, "must be a picklable top-level function for 'processes'"
            ) from None
    if resume and force:
        raise ConfigError("force", force, "cannot be combined with resume")
    if scheduler is not None and executor != "dask":
        raise ConfigError("scheduler", scheduler, "only used with executor 'dask'")
    wanted = _check_history_indices(history_indices, n_samples)

    # Check the store before starting any executor, create it once the executor is up, so
    # that neither a bad store nor an unreachable scheduler costs the other.
    store_path = Path(store_path)
    resuming = resume and store_path.exists()
    if resuming:
        check_resumable(store_path, config, n_samples, seed)
        repaired = repair_store(store_path)
        if repaired:
            warnings.warn(f"store {store_path} was damaged ({repaired[0]}"
                          + (f" and {len(repaired) - 1} more" if len(repaired) > 1 else "")
                          + "); the samples whose results could not be read are run again", stacklevel=2)
        remaining = StoreWriter(store_path).pending()
        if len(remaining) == 0:
            consolidate(store_path)
            return store_path
    else:
        canonical_json(config)
        check_creatable(store_path, force)

    preload = (getattr(evaluate, "__module__", None) or "",)
    with make_executor(executor, workers=workers, scheduler=scheduler, preload=preload) as pool:
        if not resuming:
            create_store(store_path, config, n_samples, seed, force=force)
        writer = StoreWriter(store_path)
        writer.add_history_indices(wanted)
        remaining = writer.pending()
        n_workers = getattr(pool, "n_workers", 1)
        size = chunk_size or default_chunk_size(len(remaining), n_workers)
        limit = max_in_flight or (1 if executor == "serial" else 2 * n_workers)
        chunks = deque(
            remaining[start : start + size] for start in range(0, len(remaining), size)
        )
        bar = tqdm(
            total=n_samples,
            initial=n_samples - len(remaining),
            unit="sample",
            desc="Monte Carlo",
            disable=not (progress and sys.stderr.isatty()),
            smoothing=0.1,
        )
        with bar:

            def submit(indices):
                mine = frozenset(int(i) for i in indices if int(i) in wanted)
                args = (evaluate, config, indices, seed, n_samples, mine)
                return pool.submit(evaluate_chunk, *args)

            try:
                _run_chunks(submit, chunks, limit, writer, bar)
            finally:
                consolidate(store_path)
    return store_path
