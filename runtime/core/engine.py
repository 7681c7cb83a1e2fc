"""One engine for every parallel job: a function mapped over tasks, in-process, on threads or on Dask.

``run_tasks(fn, tasks)`` returns ``[fn(t) for t in tasks]`` in task order, whoever computes
it. The backend follows the arguments:

* ``workers=None`` (the default): the engine picks what the job pays for (:meth:`Engine.run`).
  A one-task job, a one-core machine and a job inside a Dask worker run in-process. Otherwise
  the tasks run on threads of this process, one per usable core (the compiled loops release
  the GIL, :mod:`runtime.core.threads`), unless the job is long enough for a LocalCluster of
  one worker process per core to pay for its start (~1-3 s, and each worker's first task
  importing the generated module and loading its compiled loops). How long:

  - a job that states its cost (``cost=``, in site-steps: runs x cars x steps, what ensembles
    pass) starts a cluster when the cost is at least :data:`CLUSTER_SITE_STEPS`, the cost of
    ~60 s of one core (benchmarks/bench_engine.py measures the rate and the cluster's price);
  - a job that does not: its first task runs here and is timed; if the rest would take less
    than :data:`CLUSTER_WORK_SECONDS` of one core, they run on the threads. Otherwise one more
    round runs on the threads, and their CPU seconds per wall second say whether the threads
    ran in parallel: if they did (at least :data:`THREAD_EFFICIENCY`), or the rest is now
    estimated below CLUSTER_WORK_SECONDS, the job stays on the threads; else a LocalCluster
    starts for the rest (tasks that hold the GIL: only processes run them in parallel);
* ``workers=0`` or ``1``: in-process, a plain loop, no Dask imported (the reference path);
* ``workers=K``: a ``distributed.LocalCluster`` of K single-threaded worker processes (never more
  than the tasks nor the cores), whatever the job;
* ``scheduler="tcp://host:8786"``: a ``distributed.Client`` to an existing cluster; none is started.

A task's result depends only on its argument (ensembles pass each run its own
``SeedSequence`` child), so results are bitwise the same on every backend and for any
number of workers or threads, as long as they run the same compiled code (same CPU type).

On a cluster, tasks travel in chunks (one Dask task runs a list of tasks): the first chunks hold
one task each, later ones as many as fill about :data:`TARGET_CHUNK_SECONDS` of worker time at the
fastest per-task time seen, but never more than a share of the remaining tasks (so the last
chunks stay small and the workers finish together). A worker process lives for the whole job, so
a generated module and its compiled loops are imported once per worker, by its first task.
Ctrl-C or SIGTERM cancels the job, kills the local workers (also while the cluster starts,
:mod:`runtime.core.cluster`) and raises :class:`~runtime.core.errors.Interrupted` (KeyboardInterrupt
where a caller's own handler raises that), at once (benchmarks/bench_signals.py measures how soon).

Functions and task arguments must pickle: a top-level function of an importable module (or
a ``functools.partial`` of one), plain data as arguments. Never a generated module or a numba
dispatcher: generated modules are imported under private names (``runtime.core.loader``) that a
worker cannot import, so pass the module's path and load it inside the task. On threads a
task must not change shared state (every task of the runtime builds its own arrays).

docs/engine.md: what the default engine does, running on a cluster (``dask scheduler`` /
``dask worker``, dask-jobqueue), the measured overheads and the pitfalls.
"""

from __future__ import annotations

import contextlib
import math
import os
import statistics
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any, Literal

from . import signals
from .cluster import EngineError, Slots, connect, inside_dask_worker, quiet_distributed, shutdown
from .errors import Interrupted, UsageError
from .progress import progress_bar
from .threads import run_on_threads

__all__ = ["CLUSTER_SITE_STEPS", "CLUSTER_WORK_SECONDS", "Engine", "EngineError", "TaskError", "check_backend", "check_workers",
           "plan_workers", "run_tasks"]

#: Site-steps (runs x cars x steps) of a job at or above which the default engine starts a LocalCluster: ~60 s of one
#: core at the ~6 ns a site-step of the granular RK4 (the traffic one is ~2x cheaper). A 2-worker cluster costs ~1-3 s
#: before its workers compute (start-up, each worker's first import of the generated module and its compiled loops;
#: benchmarks/bench_engine.py), at most ~10 % of such a job on 2 cores, and spares it the threads' share of the GIL.
CLUSTER_SITE_STEPS = 1e10
#: One core's seconds of remaining work below which the default engine never starts a cluster for a job that states no
#: cost: against threads, a cluster pays only for long jobs whose tasks hold the GIL (see THREAD_EFFICIENCY).
CLUSTER_WORK_SECONDS = 10.0
#: CPU seconds per wall second of the tasks on the default engine's threads at or above which the threads count as
#: parallel (the tasks' loops release the GIL) and the job stays on them.
THREAD_EFFICIENCY = 0.7
#: Worker seconds a chunk of tasks aims at once the per-task time is known (a chunk costs ~1-10 ms).
TARGET_CHUNK_SECONDS = 0.5
#: Chunks in flight per worker thread (more keeps a worker's next chunk at hand; fewer keeps chunks adaptive).
IN_FLIGHT = 4
#: Memory a worker process is allowed at least when the engine clamps the worker count.
WORKER_MEMORY_BYTES = 512 * 2**20
#: The backends in the order of their cost (Engine.backend reports the costliest a job of it used).
_COST = {"in-process": 0, "threads": 1, "local": 2}

OnError = Literal["raise", "return"]


class TaskError(RuntimeError):
    """Task ``index`` raised ``exception`` (also the ``__cause__``); the message names both."""

    def __init__(self, index: int, exception: BaseException, desc: str = ""):
        what = f"{desc}: " if desc else ""
        super().__init__(f"{what}task {index}: {type(exception).__name__}: {exception}")
        self.index = index
        self.exception = exception


def usable_cores() -> int:
    """The cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # macOS, Windows
        return os.cpu_count() or 1


def check_workers(workers, name: str = "") -> int | None:
    """``workers`` as the engine takes it (None, or an integer >= 0; numpy integers too), else UsageError (a
    ValueError) in one line, prefixed with ``name``: the one check of every entry point's workers argument."""
    if workers is None:
        return None
    integer = not isinstance(workers, bool) and (isinstance(workers, int) or _is_numpy_integer(workers))
    if not integer or workers < 0:
        prefix = f"{name}: " if name else ""
        raise UsageError(f"{prefix}workers = {workers!r}: need an integer >= 0 (0 or 1: in this process)")
    return int(workers)


def check_backend(workers, scheduler=None, name: str = "") -> int | None:
    """The engine's backend arguments, checked once for every entry point (:class:`Engine` and the commands that
    refuse them before they compute): ``workers`` by :func:`check_workers`, ``scheduler`` an address (a str), and
    not both; a one-line UsageError prefixed with ``name``. Returns the workers as an int (or None)."""
    workers = check_workers(workers, name)
    prefix = f"{name}: " if name else ""
    if scheduler is not None and workers is not None:
        raise UsageError(f"{prefix}give workers (a local cluster) or scheduler (an existing one), not both")
    if scheduler is not None and not (isinstance(scheduler, str) and _has_port(scheduler)):
        # 'bogus' went to distributed, which took 20 s to say "missing port number" in an internal error's traceback
        raise UsageError(f"{prefix}scheduler = {scheduler!r}: need an address with its port, such as tcp://host:8786")
    return workers


def _has_port(address: str) -> bool:
    """host:port, optionally after a protocol (tcp://, tls://, ws:// ...); an in-process address needs none."""
    import re

    return address.startswith("inproc://") or re.fullmatch(r"([a-z]+://)?(\[[^\]]+\]|[^:/\s]+):\d+/?", address) is not None


def _is_numpy_integer(value) -> bool:
    numpy = sys.modules.get("numpy")  # a numpy integer can only come from a loaded numpy: no import for the check
    return numpy is not None and isinstance(value, numpy.integer)


def plan_workers(requested: int | None, n_tasks: int, cores: int | None = None,
                 memory_bytes: int | None = None) -> int:
    """The number of local workers (processes or threads) to start: ``requested`` (None: every core), never
    more than the tasks, the cores or memory / :data:`WORKER_MEMORY_BYTES`; warns when it clamps an
    explicit request to the machine. 0 or 1 means in-process."""
    import warnings

    requested = check_workers(requested)
    cores = cores or usable_cores()
    if memory_bytes is None:
        memory_bytes = _total_memory()
    limit = max(1, min(cores, memory_bytes // WORKER_MEMORY_BYTES)) if memory_bytes else cores
    wanted = limit if requested is None else requested
    if requested is not None and requested > limit and n_tasks > limit:
        warnings.warn(f"workers = {requested}: this machine allows {limit} worker processes "
                      f"({cores} cores); using {limit}", RuntimeWarning, stacklevel=3)
    return max(0, min(wanted, limit, n_tasks))


def _total_memory() -> int | None:
    try:
        import psutil  # a dependency of distributed; optional for the in-process path
    except ImportError:
        return None
    return int(psutil.virtual_memory().total)


def run_tasks(fn: Callable[[Any], Any], tasks: Sequence[Any], *, workers: int | None = None, scheduler: str | None = None,
              progress: bool | None = None, desc: str = "", unit: str = "task", on_error: OnError = "raise",
              chunksize: int | None = None, cost: float | None = None) -> list:
    """``[fn(t) for t in tasks]`` in task order, in-process, on threads or on Dask (see the module docstring).

    ``workers``: None, the default engine (in-process or threads, a LocalCluster only for long jobs); 0 or
    1, in-process; K, a LocalCluster of at most K single-threaded processes (never more than the tasks or
    the cores). ``scheduler``: the address of an existing Dask scheduler (then ``workers`` must be None).
    ``progress``: a tqdm bar on stderr when stderr is a terminal (False: never). ``on_error="raise"``
    cancels the job at the first failing task and raises :class:`TaskError` naming the lowest failing
    index (the same task whatever the backend, as tasks before it still complete); ``"return"`` puts the
    exception object in that task's place and goes on. ``chunksize`` fixes the number of tasks per Dask
    task (default: adaptive). ``cost``: the job's work in site-steps (runs x cars x steps), which the default
    engine compares with :data:`CLUSTER_SITE_STEPS` (None: it times the first task instead). Ctrl-C, or
    SIGTERM while the job runs, cancels the job, stops the workers and is re-raised. A cluster lives for
    this call only; to run several jobs on one cluster use :class:`Engine`.
    """
    with Engine(workers=workers, scheduler=scheduler) as engine:
        return engine.run(fn, tasks, progress=progress, desc=desc, unit=unit, on_error=on_error, chunksize=chunksize,
                          cost=cost)


class Engine:
    """A backend kept over several jobs: ``with Engine(workers=2) as e: a = e.run(f, xs); b = e.run(g, ys)``.

    A LocalCluster starts with the first job that needs one (sized by it: at most its task count)
    and stops at ``close()`` (or the end of the ``with`` block), so later jobs pay no start-up. An
    interrupt stops it at once; a failed task cancels that job's futures and keeps the cluster.
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None):
        workers = check_backend(workers, scheduler)
        self.workers, self.scheduler = workers, scheduler
        self.client = self.cluster = self._scratch = None
        self.n_workers: int | None = None  # local processes or threads used (None: in-process, or an external cluster)
        self._used = "in-process"  # the costliest local backend a job used
        #: The last job's engine and why (what runs record as provenance): {"backend", "workers", "reason"}.
        self.chosen: dict | None = None
        #: Every job's: {"job": its desc, "backend", "workers", "reason"} (its last choice, when a job changed engine).
        self.history: list[dict] = []

    def __enter__(self) -> Engine:
        return self

    def __exit__(self, kind, value, tb) -> None:
        self.close(fast=kind is not None)

    @property
    def backend(self) -> str:
        """"in-process", "threads" (the default engine's threads), "local" (a LocalCluster this engine started)
        or the scheduler's address."""
        if self.scheduler is not None:
            return self.scheduler
        return "local" if self.cluster is not None else self._used

    def run(self, fn: Callable[[Any], Any], tasks: Sequence[Any], *, progress: bool | None = None, desc: str = "",
            unit: str = "task", on_error: OnError = "raise", chunksize: int | None = None,
            cost: float | None = None) -> list:
        """``[fn(t) for t in tasks]`` in task order (the arguments as for :func:`run_tasks`).

        With ``workers=None`` and no scheduler, the backend is chosen per job (the module docstring): a job
        of one task, or on one core, in this thread; a job of ``cost`` >= :data:`CLUSTER_SITE_STEPS` site-steps
        on a LocalCluster of every core; a cheaper one on threads; a job without a ``cost`` by the time of its
        first task (:data:`CLUSTER_WORK_SECONDS`, :data:`THREAD_EFFICIENCY`).
        """
        if on_error not in ("raise", "return"):
            raise UsageError(f"on_error = {on_error!r}: expected 'raise' or 'return'")
        if chunksize is not None and not (isinstance(chunksize, int) and chunksize >= 1):
            raise UsageError(f"chunksize = {chunksize!r}: need an integer >= 1")
        if cost is not None and (isinstance(cost, bool) or not isinstance(cost, int | float) or not cost >= 0):
            raise UsageError(f"cost = {cost!r}: need a number of site-steps >= 0")
        tasks = list(tasks)
        if not tasks:
            return []
        results: list = [None] * len(tasks)
        self.chosen = None
        job = _Job(fn, tasks, results, on_error, desc, progress_bar(len(tasks), progress, desc=desc or None, unit=unit))
        try:
            with signals.interruptible():  # SIGTERM as well as Ctrl-C raise (a no-op inside a command line's own)
                if self.client is None and self.scheduler is not None:
                    self._start(None)
                if self.client is not None:
                    if self.scheduler is not None:
                        self._chose(self.scheduler, None, f"--scheduler: the Dask cluster at {self.scheduler}")
                    else:
                        by = "default engine" if self.workers is None else f"workers={self.workers}"
                        self._chose("local", self.n_workers, f"{by}: this engine's LocalCluster of {self.n_workers} "
                                                             "worker processes, started by an earlier job")
                    self._map(job, list(range(len(tasks))), chunksize)
                elif inside_dask_worker():
                    self._chose("in-process", 1, "inside a Dask worker: never a nested cluster")
                    job.here(range(len(tasks)))
                elif self.workers is not None:
                    n = plan_workers(self.workers, len(tasks))
                    if n <= 1:
                        why = "" if self.workers <= 1 else f", clamped to the {len(tasks)} task(s) and the machine"
                        self._chose("in-process", 1, f"workers={self.workers}: in this process{why}")
                        job.here(range(len(tasks)))
                    else:
                        self._chose("local", n, f"workers={self.workers}: a LocalCluster of {n} worker processes")
                        self._start(n)
                        self._map(job, list(range(len(tasks))), chunksize)
                elif cost is not None:
                    self._by_cost(job, chunksize, cost)
                else:
                    self._auto(job, chunksize)
            return results
        except (KeyboardInterrupt, Interrupted):
            self.close(fast=True)
            raise
        finally:
            if job.bar is not None:
                job.bar.close()
            if self.chosen is not None:
                self.history.append({"job": desc, **self.chosen})

    def close(self, fast: bool = False) -> None:
        """Close the client and the cluster this engine started (``fast``: kill the workers first)."""
        client, cluster, scratch = self.client, self.cluster, self._scratch
        self.client = self.cluster = self._scratch = None
        shutdown(client, cluster, fast=fast)
        if scratch is not None:
            with contextlib.suppress(OSError):
                scratch.cleanup()

    def _start(self, n_workers: int | None) -> None:
        self.client, self.cluster, self._scratch = connect(n_workers, self.scheduler)
        self.n_workers = n_workers

    def _used_backend(self, name: str, n: int | None) -> None:
        if _COST[name] >= _COST[self._used]:
            self._used, self.n_workers = name, n

    def _chose(self, backend: str, n: int | None, reason: str) -> None:
        """Record the job's engine and why (:attr:`chosen`)."""
        self.chosen = {"backend": backend, "workers": n, "reason": reason}
        if backend == "threads":
            self._used_backend(backend, n)

    def _alone(self, n_tasks: int) -> str:
        """Why a job of the default engine has one worker (plan_workers clamps to tasks, cores and memory)."""
        if n_tasks == 1:
            return "one task"
        return "one usable core" if usable_cores() <= 1 else f"memory for one worker of {WORKER_MEMORY_BYTES >> 20} MiB"

    def _by_cost(self, job: _Job, chunksize: int | None, cost: float) -> None:
        """The default engine for a job that states its cost: in-process, threads, or a LocalCluster."""
        n = plan_workers(None, len(job.tasks))
        everything = list(range(len(job.tasks)))
        if n <= 1:
            self._chose("in-process", 1, f"default engine: {self._alone(len(job.tasks))}: in this process")
            job.here(everything)
        elif cost < CLUSTER_SITE_STEPS:
            self._chose("threads", n, f"default engine: cost {cost:.3g} site-steps < CLUSTER_SITE_STEPS "
                                      f"{CLUSTER_SITE_STEPS:.3g}: {n} threads of this process")
            job.threads(everything, n)
        else:
            self._chose("local", n, f"default engine: cost {cost:.3g} site-steps >= CLUSTER_SITE_STEPS "
                                    f"{CLUSTER_SITE_STEPS:.3g}: a LocalCluster of {n} worker processes")
            self._start(n)
            self._map(job, everything, chunksize)

    def _auto(self, job: _Job, chunksize: int | None) -> None:
        """The default engine for a job without a cost: in-process, threads, or a LocalCluster for the rest."""
        n_threads = plan_workers(None, len(job.tasks))
        if n_threads <= 1:
            self._chose("in-process", 1, f"default engine: {self._alone(len(job.tasks))}: in this process")
            job.here(range(len(job.tasks)))
            return
        first = job.here([0])  # also imports and loads what every task needs, once, before threads share it
        rest = list(range(1, len(job.tasks)))
        estimate = first * len(rest)
        if estimate < CLUSTER_WORK_SECONDS:
            self._chose("threads", n_threads, f"default engine: the first task took {first:.3g} s, the rest ~{estimate:.3g} "
                                              f"s of one core < CLUSTER_WORK_SECONDS {CLUSTER_WORK_SECONDS:g}: "
                                              f"{n_threads} threads of this process")
            job.threads(rest, n_threads)
            return
        probe, rest = rest[:n_threads], rest[n_threads:]
        self._chose("threads", n_threads, f"default engine: the first task took {first:.3g} s, the rest ~{estimate:.3g} s "
                                          f"of one core; {n_threads} threads of this process")
        stats = job.threads(probe, n_threads)
        if not rest:
            return
        wall = sum(w for w, _ in stats)
        efficiency = sum(c for _, c in stats) / wall if wall > 0 else 1.0
        per_task = min(first, statistics.median(c for _, c in stats))  # one core's seconds, without the first's imports
        measured = (f"default engine: a round on {n_threads} threads ran at {efficiency:.2f} CPU s per wall s "
                    f"(THREAD_EFFICIENCY {THREAD_EFFICIENCY:g}), the rest ~{per_task * len(rest):.3g} s of one core "
                    f"(CLUSTER_WORK_SECONDS {CLUSTER_WORK_SECONDS:g})")
        if efficiency >= THREAD_EFFICIENCY or per_task * len(rest) < CLUSTER_WORK_SECONDS:
            self._chose("threads", n_threads, f"{measured}: {n_threads} threads of this process")
            job.threads(rest, n_threads)
            return
        n = plan_workers(None, len(rest))
        self._chose("local", n, f"{measured}: a LocalCluster of {n} worker processes for the rest")
        self._start(n)
        self._map(job, rest, chunksize)

    def _map(self, job: _Job, indices: list[int], chunksize: int | None) -> None:
        """Submit tasks ``indices`` in chunks, IN_FLIGHT chunks per worker thread at most, and collect them."""
        from distributed import as_completed

        client, tasks, results, on_error, bar = self.client, job.tasks, job.results, job.on_error, job.bar
        pending = deque(indices)
        live: set = set()
        slots = Slots(client, self.n_workers)
        fastest = math.inf  # the fastest per-task seconds seen
        done = as_completed(loop=client.loop, with_results=True)  # results gathered on the client's loop

        def submit() -> None:
            if chunksize is not None:
                size = chunksize
            elif math.isinf(fastest):
                size = 1
            else:  # fill TARGET_CHUNK_SECONDS, but leave every slot IN_FLIGHT chunks of what remains
                size = max(1, min(int(TARGET_CHUNK_SECONDS / max(fastest, 1e-9)), len(pending) // (IN_FLIGHT * slots())))
            idx = [pending.popleft() for _ in range(min(size, len(pending)))]
            fut = client.submit(_run_chunk, job.fn, idx, [tasks[i] for i in idx], on_error, True, pure=False)
            live.add(fut)
            done.add(fut)

        failed: tuple[int, BaseException] | None = None  # the lowest failing task seen ("raise" mode)
        try:
            while pending and len(live) < IN_FLIGHT * slots():
                submit()
            for fut, (chunk, out, seconds) in done:
                live.discard(fut)
                fut.release()
                if out:
                    fastest = min(fastest, seconds / len(out))
                for index, (ok, value) in zip(chunk, out, strict=True):
                    if ok or on_error == "return":
                        results[index] = value
                    elif failed is None or index < failed[0]:
                        failed = (index, value)
                if failed is not None:  # report the lowest failing task, whatever the order tasks finished in:
                    pending = deque(i for i in pending if i < failed[0])  # only earlier tasks are still of use
                if bar is not None:
                    bar.update(len(out))
                while pending and len(live) < IN_FLIGHT * slots():
                    submit()
                if failed is not None and not live:
                    break
            if failed is not None:
                raise TaskError(failed[0], failed[1], job.desc) from failed[1]
        except (KeyboardInterrupt, Interrupted):
            raise  # the cluster is killed at once (Engine.run): no need to cancel its futures first
        except BaseException:
            if live:
                with quiet_distributed(True), contextlib.suppress(Exception):
                    client.cancel(list(live), force=True)
            raise


class _Job:
    """One job's function, tasks, results (filled in place) and progress bar, and the in-process and thread runs."""

    def __init__(self, fn, tasks: list, results: list, on_error: OnError, desc: str, bar):
        self.fn, self.tasks, self.results, self.on_error, self.desc, self.bar = fn, tasks, results, on_error, desc, bar

    def here(self, indices) -> float:
        """Run tasks ``indices`` in this thread, in order; their wall seconds."""
        start = time.perf_counter()
        for i in indices:
            chunk, out, _ = _run_chunk(self.fn, [i], [self.tasks[i]], self.on_error, remote=False)
            for index, (ok, value) in zip(chunk, out, strict=True):
                if not ok and self.on_error == "raise":
                    raise TaskError(index, value, self.desc) from value
                self.results[index] = value
            if self.bar is not None:
                self.bar.update(1)
        return time.perf_counter() - start

    def threads(self, indices: list[int], n_threads: int) -> list[tuple[float, float]]:
        """Run tasks ``indices`` on ``n_threads`` threads (runtime.core.threads); (wall, CPU) seconds of each."""
        stats, failed = run_on_threads(self.fn, self.tasks, indices, self.results, n_threads, self.on_error, self.bar)
        if failed is not None:
            raise TaskError(failed[0], failed[1], self.desc) from failed[1]
        return stats


def _run_chunk(fn: Callable[[Any], Any], indices: list[int], items: list[Any], on_error: OnError,
               remote: bool) -> tuple[list[int], list[tuple[bool, Any]], float]:
    """Run ``fn`` over one chunk: (indices, [(ok, result or exception)], seconds). In "raise" mode the
    chunk stops at its first failure. Remote exceptions carry their traceback as a note and are
    replaced by a RuntimeError when they do not pickle."""
    start = time.perf_counter()
    out: list[tuple[bool, Any]] = []
    for item in items:
        try:
            out.append((True, fn(item)))
        except Exception as exc:
            if remote:
                exc = _portable(exc)
            out.append((False, exc))
            if on_error == "raise":
                break
    return indices[: len(out)], out, time.perf_counter() - start


def _portable(exc: Exception) -> Exception:
    import pickle

    tb = traceback.format_exc()
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:
        exc = RuntimeError(f"{type(exc).__name__}: {exc} (the exception itself does not pickle)")
    exc.add_note(f"worker traceback (pid {os.getpid()}):\n{tb}")
    return exc
