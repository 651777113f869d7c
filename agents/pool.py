"""Where evaluations run: in-process, a spawn process pool or a Dask cluster (:class:`EvalPool`).

A worker that dies mid-evaluation (an out-of-memory kill, a signal, a crash) does not end the
study: the pool retries the evaluation once on a fresh worker and, when it is lost a second time,
its future raises :class:`WorkerLost`, which the consumers store as a failed row.
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import multiprocessing as mp
import os
import signal
import sys
import time
from collections.abc import Callable, Iterable
from typing import Any

THREAD_VARS = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")

#: how many times an evaluation may be lost with its worker before it is recorded as failed
MAX_LOSSES = 2
#: worker deaths in a row that no evaluation can be blamed for before the pool gives up
MAX_UNATTRIBUTED = 3


class WorkerLost(RuntimeError):
    """An evaluation lost with its worker twice (killed: out of memory, a signal, a crash).

    Raised by ``result()`` of an :class:`EvalPool` future after the pool's one retry. It is not a
    ``shake_env.DemError``: the engine did not refuse the run, its process vanished. Consumers store
    it as a failed row with :meth:`row_fields` (``failure="worker-lost"``).

    Attributes:
        what: the evaluation (its ``eval_id`` when the first argument is a task dict).
        cause: how the worker ended, e.g. ``"signal 9, SIGKILL"`` or a Dask worker address.
        attempts: how many times it was started.
        pid: the worker process id of the last attempt (None when unknown).
    """

    label = "worker-lost"

    def __init__(self, what: str, cause: str, attempts: int = MAX_LOSSES, pid: int | None = None):
        super().__init__(f"the worker running {what} died {attempts} times (last: {cause})")
        self.what, self.cause, self.attempts, self.pid = what, cause, attempts, pid

    def row_fields(self) -> dict[str, Any]:
        """``status``, ``error`` and ``failure`` of the failed results row."""
        return {"status": "failed", "error": f"{type(self).__name__}: {self}"[:500], "failure": self.label}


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


_STARTS = None  # in a process-pool worker: where a task says that it starts, and on which pid


def _process_init(starts) -> None:  # pragma: no cover - runs in the spawned workers
    global _STARTS
    _STARTS = starts
    limit_threads()


def _tracked_call(token: int, fn: Callable, args: tuple):  # pragma: no cover - runs in the workers
    """Run ``fn(*args)`` in a pool worker after telling the driver which process runs ``token``."""
    if _STARTS is not None:
        _STARTS.put((token, os.getpid()))
    try:
        return fn(*args)
    except (SystemExit, KeyboardInterrupt) as exc:
        # a SIGTERM/SIGINT answered by the task (shake_env.checkpoint has written its checkpoint):
        # end this worker as the signal asks. concurrent.futures would otherwise send the exception
        # back and keep the process waiting for work, alive after its driver is gone. The pool
        # sees a lost worker (resubmitted once: the evaluation resumes from its checkpoint).
        code = exc.code if isinstance(exc, SystemExit) and isinstance(exc.code, int) else 130
        os._exit(code)


def _describe(fn: Callable, args: tuple) -> str:
    """The evaluation in a message: the ``eval_id`` of a task dict, else the function's name."""
    if args and isinstance(args[0], dict) and args[0].get("eval_id") is not None:
        return str(args[0]["eval_id"])
    return getattr(fn, "__name__", repr(fn))


def _exit_text(code: int | None) -> str:
    if code is None:
        return "exit status unknown"
    if code < 0:
        try:
            return f"signal {-code}, {signal.Signals(-code).name}"
        except ValueError:
            return f"signal {-code}"
    return f"exit code {code}"


def _say(msg: str) -> None:
    """One line on stderr (above a tqdm progress bar when one is shown)."""
    line = f"shake-env: {msg}"
    tqdm = sys.modules.get("tqdm")
    if tqdm is not None and hasattr(tqdm, "tqdm"):
        tqdm.tqdm.write(line, file=sys.stderr)
    else:
        print(line, file=sys.stderr, flush=True)


class EvalPool:
    """Where evaluations run: in-process, a spawn process pool, or a Dask cluster.

    Args:
        workers: parallel evaluations; None = ``os.cpu_count()``, 0 = in this process.
        scheduler: a Dask scheduler address ("tcp://host:port"); overrides ``workers``.
        client: a ``dask.distributed.Client``; overrides both (not closed by :meth:`close`).

    ``submit(fn, *args)`` returns a future with ``result()`` and ``done()`` (and the ``fn`` and
    ``args`` it runs); :meth:`wait_any` blocks until at least one of the given futures has finished.

    Worker faults: when a worker dies mid-evaluation (an out-of-memory kill, a signal, a segfault)
    the evaluation is run again once on a fresh worker; lost a second time, its future's ``result()``
    raises :class:`WorkerLost` (consumers store it as a failed row, ``failure="worker-lost"``). Each
    such event prints one ``shake-env: a worker died ...`` line on stderr. In a process pool one dead
    worker breaks the whole ``ProcessPoolExecutor``: a fresh pool replaces it and every other
    evaluation in flight is resubmitted too (without counting as a loss); the evaluation that was
    running on the dead process is found from a start message each task sends. On Dask the scheduler's
    ``allowed-failures`` is set to 0 while the pool is open (restored by :meth:`close`), so a lost
    worker's tasks come back as ``KilledWorker`` and the pool does the one retry itself; the scheduler
    cannot tell a task that was running from one queued on that worker, so both count as lost there.
    The in-process pool (``workers=0``) has no worker to lose.
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None, client=None):
        self._own_client = False
        self._executor: cf.Executor | None = None
        self._starts = None
        self._tokens = itertools.count()
        self._by_token: dict[int, PoolFuture] = {}  # unfinished futures by the token of their attempt
        self._last_start: dict[int, int] = {}  # worker pid -> token of the last task it started
        self._unattributed = 0
        self._prev_allowed_failures = None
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
            self._prev_allowed_failures = self._set_allowed_failures(0)
            return
        n = (os.cpu_count() or 1) if workers is None else int(workers)
        if n < 0:
            raise ValueError(f"workers must be >= 0, got {n}")
        if n == 0:
            self.kind, self.slots = "serial", 1
            return
        self.kind, self.slots = "process", n
        self._new_executor()

    def __repr__(self) -> str:
        return f"EvalPool(kind={self.kind!r}, slots={self.slots})"

    # -- backends ------------------------------------------------------------------------------
    def _new_executor(self) -> None:
        ctx = mp.get_context("spawn")
        self._starts = ctx.SimpleQueue()  # a fresh one: a killed writer may leave the old one dirty
        self._last_start = {}
        self._executor = cf.ProcessPoolExecutor(max_workers=self.slots, mp_context=ctx,
                                                initializer=_process_init, initargs=(self._starts,))

    def _set_allowed_failures(self, value: int | None) -> int | None:
        """Set the Dask scheduler's ``allowed_failures``; returns the previous value (None: unknown)."""
        def swap(dask_scheduler=None, value=value):  # nested, so it pickles by value
            old = dask_scheduler.allowed_failures
            dask_scheduler.allowed_failures = value
            return old

        try:
            return self.client.run_on_scheduler(swap)
        except Exception as exc:  # pragma: no cover - a scheduler that refuses remote calls
            _say(f"could not set the Dask scheduler's allowed-failures ({exc}); Dask retries lost "
                 "workers' tasks itself")
            return None

    def _launch(self, fut: PoolFuture) -> None:
        """Start (or restart) ``fut``'s call on the current backend."""
        token = next(self._tokens)
        fut._token, fut._pid = token, None
        self._by_token[token] = fut
        if self.kind == "dask":
            fut._inner = self.client.submit(fut.fn, *fut.args, pure=False)
            return
        try:
            fut._inner = self._executor.submit(_tracked_call, token, fut.fn, fut.args)
        except cf.process.BrokenProcessPool:  # broke since the last look: heal, then go on the new one
            del self._by_token[token]
            fut._inner = None
            self._heal()
            if fut._inner is None:
                self._launch(fut)

    def submit(self, fn: Callable, *args):
        """Run ``fn(*args)`` somewhere; returns a future (``result()``, ``done()``, ``fn``, ``args``)."""
        if self.kind == "serial":
            return _DeferredFuture(fn, args)
        fut = PoolFuture(self, fn, args)
        self._launch(fut)
        return fut

    # -- worker faults -------------------------------------------------------------------------
    def _drain_starts(self) -> None:
        """Read the start messages of the process pool's tasks (token, pid)."""
        q = self._starts
        while q is not None and not q.empty():
            token, pid = q.get()
            self._last_start[pid] = token
            fut = self._by_token.get(token)
            if fut is not None:
                fut._pid = pid

    @staticmethod
    def _is_loss(inner) -> bool:
        """Did this backend future end because its worker died?"""
        if isinstance(inner, cf.Future):
            return inner.done() and not inner.cancelled() and isinstance(inner.exception(),
                                                                         cf.process.BrokenProcessPool)
        if getattr(inner, "status", None) != "error":
            return False
        from distributed import KilledWorker

        return isinstance(inner.exception(), KilledWorker)

    def _heal(self) -> None:
        """Replace a broken process pool / retry tasks of lost Dask workers (see the class docs)."""
        if self.kind == "dask":
            for fut in [f for f in list(self._by_token.values()) if self._is_loss(f._inner)]:
                exc = fut._inner.exception()
                worker = getattr(getattr(exc, "last_worker", None), "address", None) or "a Dask worker"
                self._lost_once(fut, f"worker {worker} lost")
            return
        ex = self._executor
        if ex is None or not getattr(ex, "_broken", False):
            return
        thread = getattr(ex, "_executor_manager_thread", None)
        if thread is not None:  # it terminates the other workers: then every exit code is known
            thread.join(timeout=30)
        self._drain_starts()
        exits = {pid: p.exitcode for pid, p in (getattr(ex, "_processes", None) or {}).items()}
        victims = [f for f in self._by_token.values() if f._inner is not None and self._is_loss(f._inner)]
        # the dead: exited on their own (the executor ends the others with SIGTERM after the break)
        dead = {pid: code for pid, code in exits.items() if code is not None and code != -signal.SIGTERM}
        culprits = {}
        for pid, code in dead.items():
            fut = self._by_token.get(self._last_start.get(pid, -1))
            if fut is not None and fut in victims:
                culprits[id(fut)] = (fut, code)
        ex.shutdown(wait=False)
        for fut in victims:
            del self._by_token[fut._token]
            fut._inner = None
        self._new_executor()
        others = sum(f._pid is not None for f in victims) - len(culprits)  # started ones, not queued
        also = f"; {others} other evaluation{'s' * (others > 1)} in flight restarted too" if others else ""
        if culprits:
            self._unattributed = 0
        else:
            self._unattributed += 1
            codes = ", ".join(_exit_text(c) for c in dead.values()) or "exit status unknown"
            if self._unattributed > MAX_UNATTRIBUTED:
                raise cf.process.BrokenProcessPool(
                    f"worker processes died {self._unattributed} times in a row outside any evaluation "
                    f"(last: {codes}); giving up")
            _say(f"a worker process died ({codes}) outside any evaluation; restarting the pool{also}")
        for fut, code in culprits.values():
            self._lost_once(fut, _exit_text(code), also)
            also = ""
        for fut in victims:
            if fut._inner is None and fut._lost is None:
                self._launch(fut)

    def _lost_once(self, fut: PoolFuture, cause: str, also: str = "") -> None:
        """``fut`` lost its worker: retry it once, or end it as :class:`WorkerLost`."""
        fut.losses += 1
        what = _describe(fut.fn, fut.args)
        if fut.losses >= MAX_LOSSES:
            fut._lost = WorkerLost(what, cause, fut.losses, fut._pid)
            self._by_token.pop(fut._token, None)
            _say(f"a worker died ({cause}) during {what} again; recorded as failed (worker-lost){also}")
            return
        _say(f"a worker died ({cause}) during {what}; retrying it once on a fresh worker{also}")
        if self.kind == "dask":
            self._by_token.pop(fut._token, None)
            self._launch(fut)
        # a process-pool future is relaunched by _heal, on the new executor

    def _check(self) -> None:
        """Heal when any unfinished future lost its worker (called before every look at futures)."""
        if self.kind == "process":
            self._drain_starts()
            if getattr(self._executor, "_broken", False) or any(
                    f._inner is not None and self._is_loss(f._inner) for f in self._by_token.values()):
                self._heal()
        elif self.kind == "dask":
            self._heal()

    # -- waiting -------------------------------------------------------------------------------
    def wait_any(self, futures: Iterable, timeout: float | None = None) -> tuple[list, list]:
        """Block until one of ``futures`` is done, or ``timeout`` seconds pass; returns (done, pending).

        A future whose worker died is resubmitted here (see the class docs) and stays pending; one
        lost twice is done and its ``result()`` raises :class:`WorkerLost`. With a ``timeout``
        (s), ``done`` is empty when none finished in time (a caller refreshing a progress display
        waits this way); the in-process pool runs the next future to its end and ignores it.
        """
        futures = list(futures)
        if self.kind == "serial":  # run the first unfinished one now, in this process
            todo = [f for f in futures if not f.done()]
            if todo:
                todo[0].run()
            return [f for f in futures if f.done()], [f for f in futures if not f.done()]
        if timeout is not None and timeout < 0:
            raise ValueError(f"timeout must be >= 0 seconds or None, got {timeout}")
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            self._check()
            done = [f for f in futures if f.done()]
            if done or not futures:
                return done, [f for f in futures if not f.done()]
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                return [], futures
            inner = [f._inner for f in futures]
            if self.kind == "dask":
                from dask.distributed import wait

                try:
                    wait(inner, timeout=left, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    pass
            else:
                cf.wait(inner, timeout=left, return_when=cf.FIRST_COMPLETED)

    def close(self, cancel: bool = False) -> None:
        """Shut the pool down (cancelling queued work when ``cancel``)."""
        if self._executor is not None:
            self._executor.shutdown(wait=not cancel, cancel_futures=cancel)
            self._executor = None
        if self.kind == "dask" and self.client is not None and self._prev_allowed_failures is not None:
            try:
                self._set_allowed_failures(self._prev_allowed_failures)
            except Exception:  # pragma: no cover - the scheduler is gone already
                pass
            self._prev_allowed_failures = None
        if self._own_client and self.client is not None:
            self.client.close()
            self.client = None

    def __enter__(self) -> EvalPool:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(cancel=exc_type is not None)


class PoolFuture:
    """A future of a process or Dask pool that survives its worker: see :class:`EvalPool`.

    Attributes:
        fn, args: the call, kept so that the pool can resubmit it.
        losses: how many times its worker died under it.
    """

    def __init__(self, pool: EvalPool, fn: Callable, args: tuple):
        self._pool, self.fn, self.args = pool, fn, args
        self.losses = 0
        self._inner = None
        self._token = -1
        self._pid: int | None = None
        self._lost: WorkerLost | None = None

    def __repr__(self) -> str:
        return f"<PoolFuture {_describe(self.fn, self.args)} losses={self.losses}>"

    def done(self) -> bool:
        """Finished: a result, an exception of ``fn``, or lost for good (not: lost once, rerunning)."""
        if self._lost is not None:
            return True
        if self._inner is not None and self._inner.done() and not EvalPool._is_loss(self._inner):
            self._pool._by_token.pop(self._token, None)
            self._pool._unattributed = 0  # the pool works: deaths outside evaluations count anew
            return True
        if self._inner is None or self._inner.done():  # its worker died: heal, look again
            self._pool._check()
            return self._lost is not None or (self._inner is not None and self._inner.done()
                                              and not EvalPool._is_loss(self._inner))
        return False

    def result(self, timeout: float | None = None):
        """``fn(*args)``'s value (waiting, through retries); raises :class:`WorkerLost` when lost twice."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            if self._lost is not None:
                raise self._lost
            if self.done():
                if self._lost is not None:
                    raise self._lost
                self._pool._by_token.pop(self._token, None)
                return self._inner.result()
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            if left == 0.0:
                raise TimeoutError(f"{self!r} not done")
            self._pool.wait_any([self]) if left is None else _wait_one(self._inner, left)


def _wait_one(inner, timeout: float) -> None:
    if isinstance(inner, cf.Future):
        cf.wait([inner], timeout=timeout)
    else:
        from dask.distributed import wait

        try:
            wait([inner], timeout=timeout)
        except Exception:  # dask raises on timeout
            pass


class _DeferredFuture:
    """A future of the in-process pool: runs when the evaluator waits on it, one at a time."""

    def __init__(self, fn: Callable, args: tuple):
        self.fn, self.args = fn, args
        self._future: cf.Future = cf.Future()

    def run(self) -> None:
        try:
            self._future.set_result(self.fn(*self.args))
        except Exception as exc:  # handed to the caller through result()
            self._future.set_exception(exc)

    def done(self) -> bool:
        return self._future.done()

    def result(self):
        if not self.done():
            self.run()
        return self._future.result()
