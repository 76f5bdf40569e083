"""Where jobs run: this process, local worker processes, or a Dask cluster.

Every executor implements :class:`Executor`; :func:`make_executor` picks one from the
config's ``executor`` section, and callers use nothing but the protocol.  All three run
the same pure :func:`harness.run.jobs.execute`, so they write bit-identical files.
"""

from __future__ import annotations

import asyncio
import os
import threading
import uuid
from collections.abc import Callable, Iterable
from concurrent.futures import CancelledError as _FuturesCancelled, Future
from dataclasses import replace
from typing import Any, Protocol

from harness import UserError
from harness.run.jobs import execute, limit_threads, with_threads, worker_init

#: what a future of a cancelled or lost task raises (asyncio's is not a subclass since 3.8)
CancelledError = (_FuturesCancelled, asyncio.CancelledError)


class Executor(Protocol):
    """What :func:`harness.run.driver.execute_plan` and ``samplerbench run`` need of an executor.

    ``submit`` queues a job and returns a future; ``wait_any`` returns the subset of
    the given futures that finished (possibly empty, after at most about half a
    second); ``outcome`` turns a finished future into ``(result, None)`` or
    ``(None, exception)``; ``dispatch`` starts queued jobs on idle workers now;
    ``submit_call`` runs ``fn(*args)`` (module-level, picklable) for the work after
    the jobs -- curve fits, report figures -- and returns a
    :class:`concurrent.futures.Future`; ``warm_up`` imports modules in the workers
    that ran jobs, ahead of such calls; ``close`` ends the workers (``kill``: queued
    work never starts).
    """

    def submit(self, job) -> Any: ...

    def wait_any(self, futures: Iterable) -> set: ...

    def outcome(self, fut) -> tuple[Any, BaseException | None]: ...

    def dispatch(self) -> None: ...

    def submit_call(self, fn: Callable, *args) -> Future: ...

    def warm_up(self, modules: Iterable[str]) -> None: ...

    def close(self, kill: bool = False) -> None: ...


def warm_imports(modules) -> None:
    """Import ``modules`` (a worker's call before the fits and figures that need them)."""
    import importlib

    for m in modules:
        importlib.import_module(m)


#: What the work after the jobs imports in a worker: pandas (fits), and for a report
#: its sections and scipy.stats (the sampler view's discrepancies; the page's plots are
#: drawn by the browser, so no matplotlib).
FIT_IMPORTS = ("pandas", "harness.stats.convergence")
REPORT_IMPORTS = ("harness.report.builder", "harness.report.sections", "scipy.stats")


def _future_outcome(fut):
    """(result, None) or (None, exception) of a finished concurrent.futures.Future."""
    exc = fut.exception()
    return (None, exc) if exc else (fut.result(), None)


def _call_here(fn, *args) -> Future:
    """``fn(*args)`` in this process, as a finished Future (its result or its exception)."""
    fut = Future()
    try:
        fut.set_result(fn(*args))
    except Exception as exc:  # noqa: BLE001 - the caller's fut.result() raises it
        fut.set_exception(exc)
    return fut


class InlineExecutor:
    """Runs jobs one at a time in this process (``workers: 1``): no worker start-up cost."""

    def __init__(self, threads: int):
        # this process is the worker: the renderer's and BLAS's thread counts are its
        limit_threads(threads)
        os.environ["SAMPLERBENCH_THREADS"] = str(threads)
        self.threads = threads
        self._queue: list = []

    def submit(self, job):
        fut = Future()
        self._queue.append((fut, job))
        return fut

    def wait_any(self, futures):
        wanted = set(futures)
        for i, (fut, job) in enumerate(self._queue):
            if fut in wanted:
                del self._queue[i]
                try:
                    fut.set_result(execute(job))
                except Exception as exc:  # noqa: BLE001 - reported per job like the pools do
                    fut.set_exception(exc)
                return {fut}
        return set()

    outcome = staticmethod(_future_outcome)

    def dispatch(self) -> None:
        """Nothing to start early: jobs run inside ``wait_any``."""

    def submit_call(self, fn, *args) -> Future:
        """``fn(*args)`` now, in this process (there are no workers)."""
        return _call_here(fn, *args)

    def warm_up(self, modules) -> None:
        """Nothing to warm: calls run in this process, which imports on first use."""

    def close(self, kill: bool = False):
        self._queue.clear()


class LocalExecutor:
    """Worker processes (``spawn``: no forked Dr.Jit/Embree thread state), one job each.

    Each worker is a one-process pool and this class decides which job goes where.
    Jobs of the renderers in ``exclusive`` (Mitsuba, Dr.Jit's LLVM backend) never run
    two at a time: two Dr.Jit processes rendering at once on the 2-core sandbox gave
    1.1x throughput.  ``policy``:

    ``"lane"`` (default)
        exclusive renders run back-to-back on worker 0, whose process keeps Dr.Jit's
        compiled kernels warm (a warm 32x32 Mitsuba render is ~10-60 ms, the first
        one ~0.4 s of compilation); all other jobs fill the free workers, worker 0
        included when no exclusive job is queued.  A Dr.Jit process with one thread
        uses one core (measured: CPU time == wall time), so embree jobs beside it
        only share the machine the usual way;
    ``"alone"``
        an exclusive job starts only when every worker is idle and nothing else
        starts while it runs (``SAMPLERBENCH_DISPATCH=alone``).

    With more than one worker an exclusive render job is split: its render phase
    runs under the policy above, its metrics (~20 ms of numpy/FLIP per 32x32 row,
    as long as the warm render itself) are queued first as an ordinary job, and its
    future resolves after both, so under "alone" the metrics of a Mitsuba row do not
    hold the other workers idle.
    """

    POLICIES = ("lane", "alone")

    def __init__(self, workers: int, threads: int, exclusive=("mitsuba",), policy: str = "lane"):
        if policy not in self.POLICIES:
            raise ValueError(f"unknown dispatch policy {policy!r}; allowed: {', '.join(self.POLICIES)}")
        self.workers, self.threads, self.policy = workers, threads, policy
        self.exclusive = set(exclusive)
        self._pools: list = [None] * workers
        self._busy: list = [None] * workers  # (real future, proxy future, exclusive?) per worker
        self._queue: list = []  # (proxy future, job), in submission order
        self._split: dict = {}  # proxy -> job whose render phase runs now
        self._render_wall: dict = {}  # proxy -> seconds of its render phase
        self._calls_lock = threading.Lock()  # submit_call's queue, fed from result callbacks
        self._calls: list = []  # (proxy, fn, args) waiting
        self._calls_busy = [False] * workers

    def _pool(self, i):
        if self._pools[i] is None:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            self._pools[i] = ProcessPoolExecutor(
                1, mp_context=mp.get_context("spawn"), initializer=worker_init, initargs=(self.threads,)
            )
        return self._pools[i]

    def _is_exclusive(self, job) -> bool:
        # the metrics phase of a split render reads the EXR only: no Dr.Jit
        return job.renderer.name in self.exclusive and job.phase != "metrics"

    def _start(self, i, proxy, job, exclusive):
        if exclusive and job.kind == "render" and self.workers > 1:
            # render on the Dr.Jit worker, then queue its metrics as an ordinary job:
            # metrics are ~25 ms of a ~30 ms warm Mitsuba job at 32x32
            self._split[proxy] = job
            job = replace(job, phase="render")
        self._busy[i] = (self._pool(i).submit(execute, job), proxy, exclusive)

    def _dispatch(self):
        if self.policy == "alone":
            if any(b is not None and b[2] for b in self._busy):
                return  # an exclusive job runs alone
            for i in range(self.workers):
                if self._busy[i] is not None:
                    continue
                pick = next((k for k, (_, j) in enumerate(self._queue) if not self._is_exclusive(j)), None)
                if pick is None:
                    break
                proxy, job = self._queue.pop(pick)
                self._start(i, proxy, job, False)
            if all(b is None for b in self._busy) and self._queue:
                proxy, job = self._queue.pop(0)  # only exclusive jobs are left queued
                self._start(0, proxy, job, True)
            return
        # "lane": exclusive jobs one at a time, always on worker 0, whose process keeps
        # Dr.Jit's compiled kernels warm; every other job runs on any free worker
        for i in range(self.workers):
            if self._busy[i] is not None:
                continue
            pick = None
            if i == 0:
                pick = next((k for k, (_, j) in enumerate(self._queue) if self._is_exclusive(j)), None)
            if pick is None:
                pick = next((k for k, (_, j) in enumerate(self._queue) if not self._is_exclusive(j)), None)
            if pick is None:
                continue
            proxy, job = self._queue.pop(pick)
            self._start(i, proxy, job, self._is_exclusive(job))

    def submit(self, job):
        proxy = Future()
        # queued only: wait_any dispatches, so it chooses among all jobs submitted so far
        self._queue.append((proxy, job))
        return proxy

    def dispatch(self) -> None:
        """Start queued jobs on idle workers now (wait_any also does)."""
        self._dispatch()

    def started(self) -> bool:
        """Whether any worker process was started (jobs ran)."""
        return any(p is not None for p in self._pools)

    def warm_up(self, modules) -> None:
        """Queue ``warm_imports(modules)`` once per worker, if jobs started the workers.

        A fully cached rerun started no worker and starts none here.
        """
        if self.started():
            for _ in range(self.workers):
                self.submit_call(warm_imports, tuple(modules))

    def wait_any(self, futures):
        from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, wait

        self._dispatch()
        real = [b[0] for b in self._busy if b is not None]
        if not real:
            return set()
        done, _ = wait(real, timeout=0.5, return_when=FIRST_COMPLETED)
        out = set()
        for i, b in enumerate(self._busy):
            if b is None or b[0] not in done:
                continue
            fut, proxy, _ = b
            self._busy[i] = None
            exc = fut.exception()
            if exc is not None:
                proxy.set_exception(exc)
                if isinstance(exc, BrokenExecutor):  # the worker died: a fresh one next time
                    self._pools[i].shutdown(wait=False, cancel_futures=True)
                    self._pools[i] = None
            elif proxy in self._split:
                # first phase of a split render done: its metrics go first in the queue
                job = self._split.pop(proxy)
                res = fut.result()
                self._render_wall[proxy] = res["seconds"]
                self._queue.insert(0, (proxy, replace(job, phase="metrics", rendered_before=res["rendered"])))
                continue
            else:
                res = fut.result()
                if self._render_wall.get(proxy):
                    res = dict(res, seconds=res["seconds"] + self._render_wall.pop(proxy))
                proxy.set_result(res)
            out.add(proxy)
        self._dispatch()
        return out

    outcome = staticmethod(_future_outcome)

    def submit_call(self, fn, *args):
        """``fn(*args)`` on the next idle worker; returns a Future.

        For the work after the jobs (convergence fits, report figures): the job queue
        must be empty, the worker processes are warm and otherwise idle.  Calls wait in
        one queue and each worker takes the next when it finishes one, so calls of
        uneven length keep every worker busy to the end.
        """
        if self._queue or any(b is not None for b in self._busy):
            raise RuntimeError("submit_call while jobs are running")
        proxy = Future()
        with self._calls_lock:
            self._calls.append((proxy, fn, args))
        self._next_call()
        return proxy

    def _next_call(self, worker: int | None = None) -> None:
        # called by submit_call and by each call's done-callback (a pool thread)
        with self._calls_lock:
            if worker is not None:
                self._calls_busy[worker] = False
            idle = [i for i in range(self.workers) if not self._calls_busy[i]]
            starts = []
            while idle and self._calls:
                i = idle.pop(0)
                self._calls_busy[i] = True
                starts.append((i, self._calls.pop(0)))
        for i, (proxy, fn, args) in starts:
            try:
                fut = self._pool(i).submit(fn, *args)
            except Exception as exc:  # noqa: BLE001 - a broken or shut-down pool
                proxy.set_exception(exc)
                self._next_call(i)
                continue
            fut.add_done_callback(lambda f, i=i, proxy=proxy: self._call_done(f, i, proxy))

    def _call_done(self, fut, worker: int, proxy) -> None:
        exc = fut.exception() if not fut.cancelled() else RuntimeError("cancelled")
        if exc is not None:
            proxy.set_exception(exc)
        else:
            proxy.set_result(fut.result())
        self._next_call(worker)

    def close(self, kill: bool = False):
        self._queue.clear()
        self._split.clear()
        with self._calls_lock:
            waiting, self._calls[:] = list(self._calls), []
        for proxy, _, _ in waiting:
            proxy.cancel()
        self._render_wall.clear()
        idle = not any(b is not None for b in self._busy) and not any(self._calls_busy)
        for i, pool in enumerate(self._pools):
            if pool is None:
                continue
            if kill or idle:
                # idle workers hold no half-written file (every write is atomic and their
                # futures are done): ending them skips an interpreter teardown with
                # Dr.Jit, numba and matplotlib loaded, ~0.5-1 s each at the end of a run
                for proc in list(getattr(pool, "_processes", {}).values()):
                    try:
                        proc.terminate()
                    except Exception:  # noqa: BLE001 - already gone
                        pass
                pool.shutdown(wait=True, cancel_futures=True)
            else:
                pool.shutdown(wait=True)
            self._pools[i] = None
        self._busy = [None] * self.workers


class SchedulerLost(UserError):
    """The Dask scheduler went away mid-run (finished jobs are on disk; a rerun resumes)."""


class DaskExecutor:
    """Jobs as Dask ``distributed`` tasks (workers must see the same file system).

    A lost worker is the scheduler's business (its tasks are rescheduled on the other
    workers; each job's writes are atomic, so a half-done job leaves nothing that
    verifies).  A lost scheduler ends the run with :class:`SchedulerLost`: one line
    saying that a rerun (locally or with another ``--scheduler``) resumes it.
    """

    def __init__(self, address: str, threads: int | None):
        self.address, self.threads = address, threads
        self._client = None
        self._futures: set = set()

    def _lost(self, exc) -> SchedulerLost:
        return SchedulerLost(
            f"lost the Dask scheduler {self.address} mid-run ({type(exc).__name__}); the "
            f"finished jobs are kept: rerun `samplerbench run` (locally, or with "
            f"--scheduler ADDR) to resume"
        )

    def _scheduler_gone(self) -> bool:
        return self._client is None or self._client.status not in ("running", "newly-created")

    def _confirm_gone(self) -> bool:
        """After a connection error: whether the scheduler is gone.

        The client's status lags the error (a result fetch can fail with a closed
        connection while the client still says "running"), so the scheduler's port is
        asked too: nothing listening there means it is gone.
        """
        if self._scheduler_gone():
            return True
        try:
            check_scheduler(self.address, timeout=2.0)
        except UserError:
            return True
        return False

    def connect(self, timeout: float = 10.0):
        import logging

        from distributed import Client

        # the client logs each failed reconnection attempt with a traceback; a lost
        # scheduler is reported once, as SchedulerLost
        logging.getLogger("distributed.client").setLevel(logging.CRITICAL)
        try:
            # the default client: distributed.wait() finds it (closed again in close())
            self._client = Client(self.address, timeout=timeout, set_as_default=True)
        except (OSError, TimeoutError) as exc:
            raise UserError(
                f"cannot reach the Dask scheduler {self.address} ({type(exc).__name__})", key="executor.scheduler"
            ) from None
        return self

    def submit(self, job):
        if self._client is None:
            self.connect()
        job = with_threads(job, self.threads or 1)
        fut = self._client.submit(execute, job, pure=False, key=f"{job.id}-{uuid.uuid4().hex[:8]}")
        self._futures.add(fut)
        return fut

    def wait_any(self, futures):
        from distributed import TimeoutError as DaskTimeout, wait

        try:
            done, _ = wait(list(futures), timeout=0.5, return_when="FIRST_COMPLETED")
        except (TimeoutError, DaskTimeout):
            if self._scheduler_gone():
                raise self._lost(ConnectionError("no connection")) from None
            return set()
        except (OSError, *CancelledError) as exc:
            raise self._lost(exc) from None
        return done

    def outcome(self, fut):
        if fut.status == "error":
            exc = fut.exception()
            if isinstance(exc, OSError) and self._confirm_gone():
                raise self._lost(exc)
            return None, exc
        if fut.status in ("cancelled", "lost") and self._scheduler_gone():
            raise self._lost(RuntimeError(fut.status))
        if fut.status == "cancelled":
            return None, RuntimeError("cancelled")
        try:
            return fut.result(), None
        except (OSError, *CancelledError) as exc:  # fetching the result from a dead cluster
            if isinstance(exc, CancelledError) or self._confirm_gone():
                raise self._lost(exc) from None
            raise

    def dispatch(self) -> None:
        """Nothing to start early: the scheduler starts tasks as they are submitted."""

    def submit_call(self, fn, *args) -> Future:
        """``fn(*args)`` now, in this process: the fits and figures read the run folder's
        tables, which this process has just loaded, and are short next to the renders."""
        return _call_here(fn, *args)

    def warm_up(self, modules) -> None:
        """Nothing to warm: calls run in this process."""

    def close(self, kill: bool = False):
        if self._client is not None:
            try:
                if kill and not self._scheduler_gone():
                    # queued tasks never start; running ones finish their atomic writes
                    self._client.cancel([f for f in self._futures if not f.done()])
                self._client.close(timeout=5)
            except (OSError, TimeoutError, *CancelledError):
                pass  # the scheduler is gone: nothing left to cancel
            self._client = None
        self._futures.clear()


def check_scheduler(
    address: str, timeout: float = 3.0, file: str | None = None, key: str = "executor.scheduler"
) -> None:
    """Fail fast (UserError) if nothing listens at a tcp:// scheduler address."""
    import socket

    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    if not host:
        host, port = hostport, "8786"
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as exc:
        raise UserError(
            f"cannot reach the Dask scheduler {address}: {exc.strerror or exc}",
            file=file,
            key=key,
            allowed="a running `dask scheduler` address",
        ) from None


def workers_threads(spec) -> tuple[int, int]:
    """(worker processes, renderer threads per job) of a local ``executor`` config section."""
    cores = os.cpu_count() or 1
    workers = spec.workers or cores
    threads = spec.threads or max(1, cores // workers)
    return workers, threads


def job_threads(spec) -> int:
    """Renderer threads each job is given under the ``executor`` config section ``spec``."""
    return workers_threads(spec)[1] if spec.kind == "local" else (spec.threads or 1)


def make_executor(spec) -> Executor:
    """The executor of a config's ``executor`` section (:class:`harness.config.ExecutorSpec`).

    ``kind: dask`` connects to ``scheduler`` (UserError if it cannot); a local executor
    with one worker runs jobs in this process (no worker start-up cost), with more it
    starts worker processes on first use.  ``SAMPLERBENCH_DISPATCH`` chooses the local
    dispatch policy (:attr:`LocalExecutor.POLICIES`).
    """
    if spec.kind == "dask":
        return DaskExecutor(spec.scheduler, spec.threads).connect()
    workers, threads = workers_threads(spec)
    if workers == 1:
        return InlineExecutor(threads)
    return LocalExecutor(workers, threads, policy=os.environ.get("SAMPLERBENCH_DISPATCH", "lane"))
