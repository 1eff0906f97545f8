"""Executors: where the jobs of a study run, behind one interface.

``make_executor(spec)`` returns an :class:`Executor` whose :meth:`~Executor.map_unordered`
runs ``fn(item)`` for every item and yields ``(position, result)`` as each finishes:

* ``serial``: in this process, one after the other (tests may monkeypatch the job function);
* ``process``: a local :class:`concurrent.futures.ProcessPoolExecutor`. Workers start from a
  *forkserver* (``spawn`` where there is none) whose server process imports the pipeline and
  runs one tiny job first (:mod:`optiporous.study._forkserver_preload`), so every worker is
  forked with the numba kernels already loaded, from a process that has started no thread
  pools (numba's GNU OpenMP layer and TBB do not survive a fork). The environment variable
  ``OPTIPOROUS_START_METHOD`` (fork | forkserver | spawn) overrides the method.
* ``dask``: ``dask.distributed``: a ``LocalCluster(n_workers, threads_per_worker=1,
  processes=True)`` by default, or the running scheduler at ``scheduler`` (its workers need
  optiporous installed and the files that the jobs read, such as a ``pores_file``).

At most ``2 × workers`` jobs are handed out at a time, so that :meth:`~Executor.stop` (no new
jobs; the ones already started finish and are reported) and a killed run lose little. ``fn``
is expected to catch the job's own errors; an error *of the executor* (a worker process that
died, a lost Dask worker) becomes ``crashed(item, exc)``'s result. A dead worker breaks a
process pool and every job in it: those jobs are rerun one at a time in fresh pools, so only
the job that kills its worker again fails (Dask retries lost tasks itself).
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from optiporous.errors import OptiporousError
from optiporous.study.schema import ExecutorSpec

__all__ = ["DaskExecutor", "Executor", "ProcessExecutor", "SerialExecutor", "make_executor"]

Crashed = Callable[[Any, BaseException], Any]

_DASK_MISSING = (
    "the dask executor needs dask.distributed, which is not installed here; "
    "install it with  pip install 'optiporous[dask]'  (or  pip install "
    "'dask[distributed]'), or run with --executor process"
)


class Executor:
    """Runs jobs; subclasses define :meth:`map_unordered`.

    Attributes
    ----------
    kind
        ``serial``, ``process`` or ``dask``.
    workers
        Jobs that run at the same time.
    """

    kind = "serial"

    def __init__(self, workers: int = 1):
        self.workers = max(int(workers), 1)
        self._stopped = False

    def stop(self) -> None:
        """Start no further jobs; the ones already started still finish and are yielded."""
        self._stopped = True

    def map_unordered(
        self, fn: Callable[[Any], Any], items: Sequence[Any], crashed: Crashed
    ) -> Iterator[tuple[int, Any]]:
        """Yield ``(position in items, fn(item))`` for every item, as each finishes."""
        raise NotImplementedError

    def describe(self) -> str:
        """One line for the progress output."""
        return f"{self.kind} ({self.workers} worker{'s' if self.workers != 1 else ''})"

    def close(self) -> None:
        """Release the workers."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class SerialExecutor(Executor):
    """Jobs in this process, in order."""

    kind = "serial"

    def map_unordered(self, fn, items, crashed):
        for i in range(len(items)):
            if self._stopped:
                return
            yield i, fn(items[i])


def _mp_context():
    method = os.environ.get("OPTIPOROUS_START_METHOD", "").strip()
    methods = mp.get_all_start_methods()
    if method and method not in methods:
        raise OptiporousError(
            f"OPTIPOROUS_START_METHOD must be one of {', '.join(methods)}, but got {method!r}"
        )
    method = method or ("forkserver" if "forkserver" in methods else "spawn")
    ctx = mp.get_context(method)
    if method == "forkserver":
        ctx.set_forkserver_preload(["optiporous.study._forkserver_preload"])
    return ctx


class ProcessExecutor(Executor):
    """A local process pool."""

    kind = "process"

    def __init__(self, workers: int):
        super().__init__(workers)
        self._ctx = _mp_context()
        self._pool = self._new_pool()

    def _new_pool(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=self.workers, mp_context=self._ctx)

    def describe(self) -> str:
        return f"process pool ({self.workers} workers, {self._ctx.get_start_method()})"

    def map_unordered(self, fn, items, crashed):
        window = 2 * self.workers
        pending: dict[Any, int] = {}
        nxt = 0
        while True:
            while not self._stopped and nxt < len(items) and len(pending) < window:
                try:
                    pending[self._pool.submit(fn, items[nxt])] = nxt
                except BrokenProcessPool:  # a worker died: its futures tell which jobs
                    if not pending:
                        self._renew()
                    break
                nxt += 1
            if self._stopped:
                for f in [f for f in pending if f.cancel()]:
                    del pending[f]
            if not pending:
                if self._stopped or nxt >= len(items):
                    return
                continue
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            broken: list[int] = []
            for f in done:
                i = pending.pop(f)
                try:
                    res = f.result()
                except BrokenProcessPool:
                    broken.append(i)
                    continue
                except Exception as exc:  # noqa: BLE001 - an executor error is the job's row
                    res = crashed(items[i], exc)
                yield i, res
            if not broken:
                continue
            # a dead worker breaks the whole pool: every pending future fails the same way
            for f in list(pending):
                i = pending.pop(f)
                try:
                    res = f.result()
                except Exception:  # noqa: BLE001
                    broken.append(i)
                    continue
                yield i, res
            # rerun the jobs of the broken pool one at a time: the one that kills its
            # worker again is the culprit; the others just finish
            for i in sorted(broken):
                self._renew()
                try:
                    res = self._pool.submit(fn, items[i]).result()
                except BrokenProcessPool:
                    res = crashed(
                        items[i],
                        BrokenProcessPool(
                            "the worker process running this job died (killed, out of memory, "
                            "or a crash in compiled code); it died again when run alone"
                        ),
                    )
                except Exception as exc:  # noqa: BLE001
                    res = crashed(items[i], exc)
                yield i, res
            self._renew()

    def _renew(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = self._new_pool()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def __exit__(self, exc_type, *rest) -> None:
        if exc_type is None:
            self.close()
            return
        # interrupted: end the running jobs now (a numba kernel does not see Ctrl-C until it
        # returns, and the interpreter would wait for the workers at exit)
        procs = list((getattr(self._pool, "_processes", None) or {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            try:
                proc.terminate()
            except (OSError, ValueError, AttributeError):
                pass


class DaskExecutor(Executor):
    """Jobs on a Dask cluster (a LocalCluster, or a running scheduler)."""

    kind = "dask"

    def __init__(self, workers: int, scheduler: str | None = None):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as exc:
            raise OptiporousError(f"{_DASK_MISSING} ({exc})") from None
        super().__init__(workers)
        self._cluster = None
        self.scheduler = scheduler
        if scheduler:
            try:
                self._client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise OptiporousError(
                    f"cannot connect to the Dask scheduler at {scheduler} ({exc}); start one "
                    "(dask scheduler; dask worker <address>) or leave out --scheduler for a "
                    "local cluster"
                ) from None
            n = len(self._client.scheduler_info().get("workers", {}))
            self.workers = max(n, 1)
        else:
            import dask

            # dask sets MALLOC_TRIM_THRESHOLD_ in its workers to return memory early; that
            # also turns off glibc's adaptive mmap threshold, so every large temporary array
            # is mapped and faulted in anew: jobs ran ~20 % slower. Keep glibc's default.
            env = dict(dask.config.get("distributed.nanny.pre-spawn-environ", None) or {})
            env.pop("MALLOC_TRIM_THRESHOLD_", None)
            # the workers' statistical profiler (a stack sample every 10 ms) and GIL monitor
            # (every 1 ms) take the GIL from the job's Python code: off for long CPU jobs; the
            # event-loop tick (20 ms), memory monitor (100 ms) and system monitor (500 ms) of
            # every process slowed down (an idle 2-worker cluster used 8 % of a core, now 1.5 %)
            with dask.config.set(
                {
                    "distributed.nanny.pre-spawn-environ": env,
                    "distributed.worker.profile.enabled": False,
                    "distributed.admin.system-monitor.gil.enabled": False,
                    "distributed.admin.tick.interval": "1s",
                    "distributed.worker.memory.monitor-interval": "1s",
                    "distributed.admin.system-monitor.interval": "5s",
                }
            ):
                self._cluster = LocalCluster(
                    n_workers=self.workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
            self._client = Client(self._cluster)

    def describe(self) -> str:
        where = self.scheduler or "LocalCluster"
        return f"dask ({where}, {self.workers} workers)"

    def map_unordered(self, fn, items, crashed):
        from dask.distributed import as_completed

        window = 2 * self.workers
        pending: dict[str, int] = {}
        ac = as_completed()
        nxt = 0

        def fill() -> None:
            nonlocal nxt
            while not self._stopped and nxt < len(items) and len(pending) < window:
                f = self._client.submit(fn, items[nxt], pure=False)
                pending[f.key] = nxt
                ac.add(f)
                nxt += 1

        fill()
        for f in ac:
            i = pending.pop(f.key)
            try:
                res = f.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker, lost connection, ...
                res = crashed(items[i], exc)
            yield i, res
            fill()

    def close(self) -> None:
        try:
            self._client.close()
        finally:
            if self._cluster is not None:
                self._cluster.close()


def make_executor(spec: ExecutorSpec, n_jobs: int | None = None) -> Executor:
    """The executor of ``spec``.

    Parameters
    ----------
    spec
        Kind, workers, scheduler.
    n_jobs
        Jobs to run: a local pool starts no more workers than that.

    Raises
    ------
    OptiporousError
        If dask is asked for but not installed, or its scheduler cannot be reached.
    """
    workers = spec.n_workers()
    if n_jobs is not None:
        workers = max(min(workers, n_jobs), 1)
    if spec.kind == "serial":
        return SerialExecutor(1)
    if spec.kind == "process":
        return ProcessExecutor(workers)
    if spec.kind == "dask":
        return DaskExecutor(workers, spec.scheduler)
    raise OptiporousError(f"unknown executor {spec.kind!r}; use serial, process or dask")
