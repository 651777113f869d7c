"""Where evaluations run: in-process, a spawn process pool or a Dask cluster (:class:`EvalPool`)."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import sys
from collections.abc import Callable, Iterable

THREAD_VARS = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")

# --------------------------------------------------------------------------------------------
# evaluation pool
# --------------------------------------------------------------------------------------------
def limit_threads() -> None:
    """Give this process one Numba, torch and BLAS thread (worker initialiser).

    ``NUMBA_NUM_THREADS`` is only set while Numba is not imported yet: Numba re-reads it at
    every compilation and refuses a value that differs from the thread pool it launched
    (which happens when a spawned worker re-imports a main module that imports ``dem``).
    Otherwise ``numba.set_num_threads(1)`` limits the pool without touching the variable.
    """
    for var in THREAD_VARS:
        if var != "NUMBA_NUM_THREADS" or "numba" not in sys.modules:
            os.environ[var] = "1"
    if "numba" in sys.modules:
        try:
            sys.modules["numba"].set_num_threads(1)
        except Exception:  # pragma: no cover - numba refuses once parallel threads run
            pass
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


def _dask_init() -> None:  # pragma: no cover - runs on dask workers
    limit_threads()


class EvalPool:
    """Where evaluations run: in-process, a spawn process pool, or a Dask cluster.

    Args:
        workers: parallel evaluations; None = ``os.cpu_count()``, 0 = in this process.
        scheduler: a Dask scheduler address ("tcp://host:port"); overrides ``workers``.
        client: a ``dask.distributed.Client``; overrides both (not closed by :meth:`close`).

    ``submit(fn, *args)`` returns a future with ``result()`` and ``done()``; :meth:`wait_any`
    blocks until at least one of the given futures has finished.
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None, client=None):
        self._own_client = False
        self._executor: cf.Executor | None = None
        self.client = client
        if client is None and scheduler:
            from dask.distributed import Client

            self.client = Client(scheduler)
            self._own_client = True
        if self.client is not None:
            self.kind = "dask"
            self.client.run(_dask_init)
            info = self.client.scheduler_info()
            self.slots = max(1, sum(w.get("nthreads", 1) for w in info["workers"].values()))
            return
        n = (os.cpu_count() or 1) if workers is None else int(workers)
        if n < 0:
            raise ValueError(f"workers must be >= 0, got {n}")
        if n == 0:
            self.kind, self.slots = "serial", 1
            return
        self.kind, self.slots = "process", n
        self._executor = cf.ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn"),
                                                initializer=limit_threads)

    def __repr__(self) -> str:
        return f"EvalPool(kind={self.kind!r}, slots={self.slots})"

    def submit(self, fn: Callable, *args):
        """Run ``fn(*args)`` somewhere; returns a future."""
        if self.kind == "dask":
            return self.client.submit(fn, *args, pure=False)
        if self.kind == "process":
            return self._executor.submit(fn, *args)
        return _DeferredFuture(fn, args)

    def wait_any(self, futures: Iterable) -> tuple[list, list]:
        """Block until one of ``futures`` is done; returns (done, pending)."""
        futures = list(futures)
        if self.kind == "serial":  # run the first unfinished one now, in this process
            todo = [f for f in futures if not f.done()]
            if todo:
                todo[0].run()
            return [f for f in futures if f.done()], [f for f in futures if not f.done()]
        if self.kind == "dask":
            from dask.distributed import wait

            done, pending = wait(futures, return_when="FIRST_COMPLETED")
        else:
            done, pending = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
        order = {id(f): k for k, f in enumerate(futures)}
        return sorted(done, key=lambda f: order[id(f)]), sorted(pending, key=lambda f: order[id(f)])

    def close(self, cancel: bool = False) -> None:
        """Shut the pool down (cancelling queued work when ``cancel``)."""
        if self._executor is not None:
            self._executor.shutdown(wait=not cancel, cancel_futures=cancel)
            self._executor = None
        if self._own_client and self.client is not None:
            self.client.close()
            self.client = None

    def __enter__(self) -> EvalPool:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(cancel=exc_type is not None)


class _DeferredFuture:
    """A future of the in-process pool: runs when the evaluator waits on it, one at a time."""

    def __init__(self, fn: Callable, args: tuple):
        self._fn, self._args = fn, args
        self._future: cf.Future = cf.Future()

    def run(self) -> None:
        try:
            self._future.set_result(self._fn(*self._args))
        except Exception as exc:  # handed to the caller through result()
            self._future.set_exception(exc)

    def done(self) -> bool:
        return self._future.done()

    def result(self):
        if not self.done():
            self.run()
        return self._future.result()
