"""One engine for every parallel job: a function mapped over tasks, in-process or on Dask.

``run_tasks(fn, tasks)`` returns ``[fn(t) for t in tasks]`` in task order, whoever computes
it. Three backends, chosen by the arguments:

* in-process (``workers`` 0 or 1, or a single task): a plain loop, no Dask imported; the
  reference path of the tests and of tiny jobs;
* a ``distributed.LocalCluster`` (``workers=None``: one worker process per usable core;
  ``workers=K``: K of them, never more than the tasks nor the cores): each worker is one
  process with one thread, so numba loops are not oversubscribed;
* an existing Dask cluster (``scheduler="tcp://host:8786"``): a ``distributed.Client`` to
  it; no cluster is started.

A task's result depends only on its argument (ensembles pass each run its own
``SeedSequence`` child), so results are bitwise the same on every backend and for any
number of workers, as long as the workers run the same compiled code (same CPU type).

Tasks travel in chunks (one Dask task runs a list of tasks): the first chunks hold one task
each, later ones as many as fill about :data:`TARGET_CHUNK_SECONDS` of worker time at the
fastest per-task time seen, but never more than a share of the remaining tasks (so the last
chunks stay small and the workers finish together). A worker process lives for the whole
job, so a generated module and its compiled loops are imported once per worker, by its
first task. Ctrl-C or SIGTERM cancels the outstanding futures, stops the workers and raises
:class:`~runtime.core.errors.Interrupted` (:mod:`runtime.core.signals`; KeyboardInterrupt where
a caller's own handler raises that).

Functions and task arguments must pickle: a top-level function of an importable module (or
a ``functools.partial`` of one), plain data as arguments. Never a generated module or a numba
dispatcher: generated modules are imported under private names (``runtime.loader``) that a
worker cannot import, so pass the module's path and load it inside the task.

docs/engine.md: running on a cluster (``dask scheduler`` / ``dask worker``, dask-jobqueue),
the measured overheads and the pitfalls.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import signal
import sys
import tempfile
import threading
import time
import traceback
import warnings
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any, Literal

from . import signals
from .errors import Interrupted

#: Worker seconds a chunk of tasks aims at once the per-task time is known (a chunk costs ~1-10 ms).
TARGET_CHUNK_SECONDS = 0.5
#: Chunks in flight per worker thread (more keeps a worker's next chunk at hand; fewer keeps chunks adaptive).
IN_FLIGHT = 4
#: Memory a worker process is allowed at least when the engine clamps the worker count.
WORKER_MEMORY_BYTES = 512 * 2**20
#: Seconds the engine waits for the client and the cluster to close after an interrupt.
CLOSE_TIMEOUT = 1.0

#: Modules the forkserver imports once, so that every local worker starts with them (a missing one is skipped).
FORKSERVER_PRELOAD = ("dask", "distributed", "msgpack", "cloudpickle", "tornado", "toolz", "numpy", "numba",
                      "runtime.granular.run", "runtime.granular.ensemble")
#: Seconds to wait for an external scheduler to answer.
CONNECT_TIMEOUT = 10.0

OnError = Literal["raise", "return"]


class EngineError(RuntimeError):
    """The engine cannot run the job (an unreachable scheduler)."""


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


def plan_workers(requested: int | None, n_tasks: int, cores: int | None = None,
                 memory_bytes: int | None = None) -> int:
    """The number of local worker processes to start: ``requested`` (None: every core), never more
    than the tasks, the cores or memory / :data:`WORKER_MEMORY_BYTES`; warns when it clamps an
    explicit request to the machine. 0 or 1 means in-process."""
    if requested is not None and not (isinstance(requested, int) and requested >= 0):
        raise ValueError(f"workers = {requested!r}: need an integer >= 0 (0 or 1: in-process)")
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
              chunksize: int | None = None) -> list:
    """``[fn(t) for t in tasks]`` in task order, in-process or on Dask (see the module docstring).

    ``workers``: None, every usable core; 0 or 1, in-process; K, a LocalCluster of at most K
    single-threaded processes (never more than the tasks or the cores). ``scheduler``: the address
    of an existing Dask scheduler (then ``workers`` must be None). ``progress``: a tqdm bar on stderr
    when stderr is a terminal (False: never). ``on_error="raise"`` cancels the job at the first
    failing task and raises :class:`TaskError` naming the lowest failing index (the same task whatever
    the backend, as tasks before it still complete); ``"return"`` puts the exception
    object in that task's place and goes on. ``chunksize`` fixes the number of tasks per Dask task
    (default: adaptive). Ctrl-C, or SIGTERM while the job runs, cancels the
    futures, stops the workers and is re-raised. The cluster lives for this call only; to run several
    jobs on one cluster use :class:`Engine`.
    """
    with Engine(workers=workers, scheduler=scheduler) as engine:
        return engine.run(fn, tasks, progress=progress, desc=desc, unit=unit, on_error=on_error, chunksize=chunksize)


class Engine:
    """A backend kept over several jobs: ``with Engine(workers=2) as e: a = e.run(f, xs); b = e.run(g, ys)``.

    The LocalCluster starts with the first job that needs one (sized by it: at most its task count)
    and stops at ``close()`` (or the end of the ``with`` block), so later jobs pay no start-up. An
    interrupt stops it at once; a failed task cancels that job's futures and keeps the cluster.
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None):
        if scheduler is not None and workers is not None:
            raise ValueError("give workers (a local cluster) or scheduler (an existing one), not both")
        if workers is not None and not (isinstance(workers, int) and workers >= 0):
            raise ValueError(f"workers = {workers!r}: need an integer >= 0 (0 or 1: in-process)")
        if scheduler is not None and not isinstance(scheduler, str):
            raise ValueError(f"scheduler = {scheduler!r}: need an address such as tcp://host:8786")
        self.workers, self.scheduler = workers, scheduler
        self.client = self.cluster = self._scratch = None
        self.n_workers: int | None = None  # local worker processes started (None: none, or an external cluster)

    def __enter__(self) -> Engine:
        return self

    def __exit__(self, kind, value, tb) -> None:
        self.close(fast=kind is not None)

    @property
    def backend(self) -> str:
        """"in-process", "local" (a LocalCluster this engine started) or the scheduler's address."""
        if self.scheduler is not None:
            return self.scheduler
        return "local" if self.cluster is not None else "in-process"

    def run(self, fn: Callable[[Any], Any], tasks: Sequence[Any], *, progress: bool | None = None, desc: str = "",
            unit: str = "task", on_error: OnError = "raise", chunksize: int | None = None) -> list:
        """``[fn(t) for t in tasks]`` in task order (the arguments as for :func:`run_tasks`)."""
        if on_error not in ("raise", "return"):
            raise ValueError(f"on_error = {on_error!r}: expected 'raise' or 'return'")
        if chunksize is not None and not (isinstance(chunksize, int) and chunksize >= 1):
            raise ValueError(f"chunksize = {chunksize!r}: need an integer >= 1")
        tasks = list(tasks)
        if not tasks:
            return []
        bar = _progress_bar(len(tasks), desc, unit, progress)
        try:
            with signals.interruptible():  # SIGTERM as well as Ctrl-C raise (a no-op inside a command line's own)
                if self.client is None and (self.scheduler is None or _inside_dask_worker()):
                    n = 0 if _inside_dask_worker() else plan_workers(self.workers, len(tasks))
                    if n <= 1:
                        return _run_in_process(fn, tasks, on_error, desc, bar)
                    self._start(n)
                elif self.client is None:
                    self._start(None)
                return self._map(fn, tasks, on_error, desc, bar, chunksize)
        except (KeyboardInterrupt, Interrupted):
            self.close(fast=True)
            raise
        finally:
            if bar is not None:
                bar.close()

    def close(self, fast: bool = False) -> None:
        """Close the client and the cluster this engine started (``fast``: kill the workers, see _shutdown)."""
        client, cluster, scratch = self.client, self.cluster, self._scratch
        self.client = self.cluster = self._scratch = None
        _shutdown(client, cluster, fast=fast)
        if scratch is not None:
            with contextlib.suppress(OSError):
                scratch.cleanup()

    def _start(self, n_workers: int | None) -> None:
        self.client, self.cluster, self._scratch = _connect(n_workers, self.scheduler)
        self.n_workers = n_workers

    def _map(self, fn, tasks, on_error, desc, bar, chunksize) -> list:
        """Submit the tasks in chunks, IN_FLIGHT chunks per worker thread at most, and collect them."""
        from distributed import as_completed

        client = self.client
        results: list = [None] * len(tasks)
        pending = deque(range(len(tasks)))
        live: set = set()
        slots = _Slots(client, self.n_workers)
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
            fut = client.submit(_run_chunk, fn, idx, [tasks[i] for i in idx], on_error, True, pure=False)
            live.add(fut)
            done.add(fut)

        failed: tuple[int, BaseException] | None = None  # the lowest failing task seen ("raise" mode)
        try:
            while pending and len(live) < IN_FLIGHT * slots():
                submit()
            for fut, (indices, out, seconds) in done:
                live.discard(fut)
                fut.release()
                if out:
                    fastest = min(fastest, seconds / len(out))
                for index, (ok, value) in zip(indices, out, strict=True):
                    if ok:
                        results[index] = value
                    elif on_error == "return":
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
                raise TaskError(failed[0], failed[1], desc) from failed[1]
        except BaseException:
            if live:
                with _quiet_distributed(True), contextlib.suppress(Exception):
                    client.cancel(list(live), force=True)
            raise
        return results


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


def _collect(results: list, indices: list[int], out: list[tuple[bool, Any]], on_error: OnError, desc: str) -> None:
    for index, (ok, value) in zip(indices, out, strict=True):
        if not ok and on_error == "raise":
            raise TaskError(index, value, desc) from value
        results[index] = value


def _run_in_process(fn, tasks, on_error, desc, bar) -> list:
    results: list = [None] * len(tasks)
    for i, task in enumerate(tasks):
        _collect(results, *_run_chunk(fn, [i], [task], on_error, remote=False)[:2], on_error, desc)
        if bar is not None:
            bar.update(1)
    return results


class _Slots:
    """How many tasks the cluster runs at once: the local worker count, or the external cluster's
    total threads (refreshed at most once a second, as workers join or leave)."""

    def __init__(self, client, n_workers: int | None):
        self.client, self.fixed, self.value, self.when = client, n_workers, 1, -math.inf

    def __call__(self) -> int:
        if self.fixed is not None:
            return self.fixed
        now = time.monotonic()
        if now - self.when > 1.0:
            self.value, self.when = max(1, sum(self.client.nthreads().values())), now
        return self.value


def _connect(n_workers: int | None, scheduler: str | None):
    """A client, and the LocalCluster and its scratch folder when the engine starts one."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return Client(scheduler, set_as_default=False, timeout=CONNECT_TIMEOUT), None, None
        except OSError as exc:  # TimeoutError included
            raise EngineError(f"cannot reach the Dask scheduler at {scheduler} within {CONNECT_TIMEOUT:g} s ({exc}); "
                              "start one with `dask scheduler` and `dask worker ADDRESS`") from None
    from distributed.deploy.spec import SpecCluster

    scratch = tempfile.TemporaryDirectory(prefix="hn-dask-")
    before = set(SpecCluster._instances)
    client = None
    try:
        # worker-ttl None: a task in compiled code holds the GIL, so its worker sends no heartbeat; with the
        # default 5 minutes the scheduler would declare it dead, restart it and retry the task elsewhere
        # tick 1 s (default 20 ms): the event loops' health check; measured idle CPU, scheduler + client 3.1 -> 1.7 %
        # of a core, each worker 2.0 -> 0.8 %
        config = {"distributed.worker.multiprocessing-method": _start_method(), "distributed.scheduler.worker-ttl": None,
                  "distributed.admin.tick.interval": "1s"}
        with _deferred_interrupts(), dask.config.set(config):
            # env: a forkserver child inherits the server's environment, not ours of now (HN_RUNTIME_CACHE ...)
            # no dashboard; the scheduler's HTTP server (always started) on a free port, not 8787 with a warning
            cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                                   scheduler_kwargs={"dashboard": False}, local_directory=scratch.name,
                                   silence_logs=logging.ERROR, env=dict(os.environ))
            client = Client(cluster, set_as_default=False)
    except BaseException:  # stop what did start
        if client is not None:
            with _quiet_distributed(True), contextlib.suppress(Exception):
                client.close(timeout=CLOSE_TIMEOUT)
        for half_started in set(SpecCluster._instances) - before:
            _shutdown(None, half_started, fast=True)
        scratch.cleanup()
        raise
    return client, cluster, scratch


def _start_method() -> str:
    """How local workers start: "forkserver" where there is one (a server process, started once per
    session with distributed, numpy and numba imported, forks each worker: ~0.4 s a cluster instead of
    ~2.5 s with spawn, and workers close in ~0.05 s instead of ~0.8 s), else "spawn". Never "fork":
    this process runs the scheduler's and the client's threads."""
    import multiprocessing

    if "forkserver" not in multiprocessing.get_all_start_methods():
        return "spawn"
    import dask
    from distributed.utils import get_mp_context

    with dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}):
        context = get_mp_context()  # distributed sets its own preload list once; extend it
    context.set_forkserver_preload([*FORKSERVER_PRELOAD])
    if threading.current_thread() is threading.main_thread():
        # start the server now with SIGINT ignored (inherited through exec): a Ctrl-C at the terminal then
        # neither breaks its imports with a traceback nor reaches the workers it forks, whose lifetime is
        # this process's business (_shutdown)
        from multiprocessing import forkserver

        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            forkserver.ensure_running()
        finally:
            signal.signal(signal.SIGINT, old)
    return "forkserver"


def _shutdown(client, cluster, fast: bool) -> None:
    """Close the client and the cluster. ``fast`` (an interrupt or a failure): tell the nannies not to
    restart their workers, terminate the local worker processes (a task in compiled code holds the
    GIL and would not hear a polite request), silence distributed's logging meanwhile and close
    with short timeouts; SIGKILL whatever is left."""
    if client is None and cluster is None:
        return
    pids = _worker_pids(cluster) if fast else []
    with _quiet_distributed(fast):
        if fast:
            _no_restarts(cluster)
            _kill(pids, signal.SIGTERM)
        if client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=CLOSE_TIMEOUT if fast else None)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=CLOSE_TIMEOUT if fast else None)
            _forget(cluster)
        _kill(pids, signal.SIGKILL)


def _worker_pids(cluster) -> list[int]:
    if cluster is None:
        return []
    pids = []
    for nanny in list(getattr(cluster, "workers", {}).values()):
        with contextlib.suppress(Exception):
            if nanny.pid is not None:
                pids.append(nanny.pid)
    return pids


def _forget(cluster) -> None:
    """Drop a cluster that did not close in time from distributed's exit hook, which would wait 10 s
    more for it (``SpecCluster._instances``, private: best effort); its processes are killed."""
    from distributed.core import Status
    from distributed.deploy.spec import SpecCluster

    if getattr(cluster, "status", None) != Status.closed:
        with contextlib.suppress(Exception):
            SpecCluster._instances.discard(cluster)


def _no_restarts(cluster) -> None:
    """Tell the local nannies not to restart the workers the engine is about to kill."""
    for nanny in list(getattr(cluster, "workers", {}).values()):
        with contextlib.suppress(Exception):
            nanny.close_gracefully(reason="hn-engine-interrupt")


def _kill(pids: list[int], sig: int) -> None:
    for pid in pids:
        with contextlib.suppress(OSError):
            os.kill(pid, sig)


@contextlib.contextmanager
def _quiet_distributed(on: bool):
    """distributed's loggers at CRITICAL (a forced shutdown makes them complain about closed comms)."""
    if not on:
        yield
        return
    logger = logging.getLogger("distributed")
    old = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        logger.setLevel(old)


@contextlib.contextmanager
def _deferred_interrupts():
    """Hold SIGINT and SIGTERM while the local cluster starts, and raise Interrupted after: a worker
    forked while this process tears its half-built cluster down dies on the nanny's vanished queues with a
    traceback on the terminal; a started cluster stops cleanly (_shutdown). Costs at most one start-up."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    old = {sig: signal.signal(sig, lambda signum, frame: held.append(signum)) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
    if held:
        raise Interrupted(signal.Signals(held[0]).name, "while the cluster started")


def _inside_dask_worker() -> bool:
    """True inside a Dask task (a job started there runs in that worker's process, never a nested cluster)."""
    if "distributed" not in sys.modules:
        return False
    from distributed import get_worker

    try:
        get_worker()
    except ValueError:
        return False
    return True


def _progress_bar(total: int, desc: str, unit: str, enabled: bool | None):
    """A tqdm bar on stderr when stderr is a terminal (and ``enabled`` is not False); else None."""
    if enabled is False or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc or None, unit=unit, file=sys.stderr)
