"""The thread pools of the ray tracing: a function mapped over fixed work items by background
threads, the caller helping at the end (:class:`BackgroundMap`); the threads a process may use
(:func:`usable_threads`); the fixed ray ranges and their random streams (:func:`ray_ranges`).

The radiation step uses it to trace its rays while the conduction solve runs: the multigrid
CG keeps one core busy (BLAS pinned to one thread; pyamg's smoothers and scipy's products are
serial), so on ``n`` cores ``n - 1`` helper threads trace ray ranges alongside it, and when the
solve needs the rays, :meth:`BackgroundMap.result` makes the calling thread trace the ranges
still left too.  The work items are fixed in advance and every result is stored under its
item's index, so the result never depends on which thread did what (each ray range has its
own random stream).  The mapped function must release the GIL for its heavy parts (Embree's
queries and the ``nogil`` numba kernels do), or the helpers only interleave with the caller.
"""

from __future__ import annotations

import os
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["CHUNKS", "BackgroundMap", "ray_ranges", "usable_threads"]

#: Fixed number of ray ranges (independent random streams) of the tracer.
CHUNKS = 8


class BackgroundMap:
    """``[fn(*item) for item in items]``, started now on ``helpers`` daemon threads.

    Parameters
    ----------
    fn : callable
        Applied to every item (unpacked).
    items : sequence of tuples
        The work, in result order.
    helpers : int
        Background threads (>= 0; 0: nothing runs before :meth:`result`).
    finish : callable, optional
        Applied to the list of results by the thread that ends the last item (a helper, when
        the work is done before the caller needs it), its value kept as :attr:`final`.
    """

    def __init__(
        self,
        fn: Callable[..., Any],
        items: Sequence[tuple],
        helpers: int,
        finish: Callable[[list[Any]], Any] | None = None,
    ):
        self._fn = fn
        self._finish = finish
        self._left = len(items)
        #: ``finish(results)`` once every item has ended (None before, or without ``finish``).
        self.final: Any = None
        self._todo = deque(enumerate(items))
        self._out: list[Any] = [None] * len(items)
        self._lock = threading.Lock()
        self._error: BaseException | None = None
        self._cancelled = False
        #: ``time.perf_counter()`` when the first item started and the last one ended.
        self.first_start: float | None = None
        self.last_end: float | None = None
        self._threads = [
            threading.Thread(target=self._work, daemon=True)
            for _ in range(max(0, min(int(helpers), len(items))))
        ]
        for t in self._threads:
            t.start()

    def _work(self) -> None:
        while True:
            with self._lock:
                if not self._todo or self._error is not None:
                    return
                i, item = self._todo.popleft()
                if self.first_start is None:
                    self.first_start = time.perf_counter()
            try:
                self._out[i] = self._fn(*item)
                with self._lock:
                    self.last_end = time.perf_counter()
                    self._left -= 1
                    last = self._left == 0
                if last and self._finish is not None:
                    self.final = self._finish(self._out)
            except BaseException as e:  # re-raised in result()
                with self._lock:
                    self._error = self._error or e
                return

    def cancel(self) -> None:
        """Drop the items not started yet and wait for the running ones (at most one per
        helper) to end, so that no work goes on behind the caller; if any item was dropped,
        :meth:`result` then raises."""
        with self._lock:
            self._cancelled = self._cancelled or bool(self._todo)
            self._todo.clear()
        for t in self._threads:
            t.join()

    def result(self) -> list[Any]:
        """Work through the items left in this thread, wait for the helpers, return all."""
        try:
            self._work()
            for t in self._threads:
                t.join()
        except BaseException:  # e.g. KeyboardInterrupt: stop the helpers
            self.cancel()
            raise
        if self._error is not None:
            raise self._error
        if self._cancelled:
            raise RuntimeError("the work was cancelled; its results are incomplete")
        return self._out


def usable_threads() -> int:
    """Threads for the ray tracing: the CPUs this process may use, at most ``OMP_NUM_THREADS``
    where that is set (the study runner's workers set it to 1: the pool is the parallelism)."""
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        n = os.cpu_count() or 1
    limit = os.environ.get("OMP_NUM_THREADS", "").strip()
    if limit.isdigit() and int(limit) > 0:
        n = min(n, int(limit))
    return max(n, 1)


def ray_ranges(n_total: int, seed) -> list[tuple[int, int, np.random.Generator]]:
    """The rays ``0 .. n_total`` in :data:`CHUNKS` fixed consecutive ranges ``(lo, hi, rng)``
    (empty ones left out), each with its own random stream spawned from ``seed``, so the
    result does not depend on the number of threads that trace them."""
    bounds = np.linspace(0, n_total, CHUNKS + 1).astype(np.int64)
    streams = np.random.SeedSequence(seed).spawn(CHUNKS)
    return [
        (int(bounds[c]), int(bounds[c + 1]), np.random.default_rng(streams[c]))
        for c in range(CHUNKS)
        if bounds[c + 1] > bounds[c]
    ]
