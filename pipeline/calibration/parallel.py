"""Model runs spread over worker processes, in chunks large enough to carry real work."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor

import numpy as np


def default_workers() -> int:
    """Worker processes to use: the CPUs this process may run on."""
    return max(
        1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    )


def _run_chunk(func: Callable[[np.ndarray], np.ndarray], rows: np.ndarray) -> np.ndarray:
    return np.array([func(r) for r in rows])


def map_rows(
    func: Callable[[np.ndarray], np.ndarray],
    rows: np.ndarray,
    *,
    workers: int | None = None,
    chunk: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> np.ndarray:
    """``[func(row) for row in rows]`` on ``workers`` processes (1: in this process).

    ``func`` must be picklable (a module-level function or a ``functools.partial`` of one).
    ``progress`` is called with the number of rows done after each chunk.
    """
    rows = np.asarray(rows)
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if workers == 1 or len(rows) < 2 * workers:
        out = []
        for r in rows:
            out.append(func(r))
            if progress:
                progress(1)
        return np.array(out)
    chunk = chunk or max(1, min(256, len(rows) // (4 * workers)))
    pieces = [rows[i : i + chunk] for i in range(0, len(rows), chunk)]
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(method)) as pool:
        futures = [pool.submit(_run_chunk, func, p) for p in pieces]
        results = []
        for f, p in zip(futures, pieces, strict=True):
            results.append(f.result())
            if progress:
                progress(len(p))
    return np.concatenate(results)


_CALLS: list[Callable[[], object]] = []


def _call(i: int) -> object:
    return _CALLS[i]()


def map_calls(calls: list[Callable[[], object]], workers: int = 1) -> list:
    """``[call() for call in calls]`` on up to ``workers`` forked processes, results in order.

    The calls are inherited by the forked workers, not pickled (a refit's closure over its
    model need not pickle); only the results travel back.  Runs in this process when
    ``workers`` is 1, when there is one call, where ``fork`` is unavailable, or inside a daemonic
    process (which may not have children).
    """
    global _CALLS
    workers = min(int(workers), len(calls))
    daemonic = multiprocessing.current_process().daemon
    if workers <= 1 or daemonic or "fork" not in multiprocessing.get_all_start_methods():
        return [call() for call in calls]
    _CALLS = list(calls)
    try:
        ctx = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
            return list(pool.map(_call, range(len(calls))))
    finally:
        _CALLS = []
