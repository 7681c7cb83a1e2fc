"""The Dask side of the engine (:mod:`runtime.core.engine`): start, reach, feed and stop a cluster.

A local cluster is a ``distributed.LocalCluster`` of single-threaded worker processes forked by a
forkserver (started once per session with distributed, numpy and numba imported: ~0.4 s a cluster
instead of ~2.5 s with spawn). Stopping is the delicate part, as a task in compiled code may hold
the GIL and hear no polite request: on an interrupt or a failure the local worker processes are
terminated, distributed's loggers are silenced and client and cluster close with short timeouts.
An interrupt while the cluster starts stops the start at once: the forkserver is paused (it can
fork no more), every process it forked is killed (a half-started worker would otherwise die on its
nanny's vanished queues with a traceback on the terminal) and the forkserver with them (the next
cluster starts a new one).

Nothing here is imported before a job needs a cluster: ``import runtime.core.engine`` imports no Dask.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import signal
import tempfile
import threading
import time

from .errors import UsageError

#: Seconds to wait for an external scheduler to answer.
CONNECT_TIMEOUT = 10.0
#: Seconds the engine waits for the client and the cluster to close after an interrupt (workers are killed first).
CLOSE_TIMEOUT = 0.5
#: Modules the forkserver imports once, so that every local worker starts with them (a missing one is skipped).
FORKSERVER_PRELOAD = ("dask", "distributed", "msgpack", "cloudpickle", "tornado", "toolz", "numpy", "numba",
                      "runtime.granular.run", "runtime.granular.ensemble")


class EngineError(UsageError):
    """The engine cannot run the job (an unreachable scheduler: the user's address, so exit 2, not an internal error)."""


class Slots:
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


def connect(n_workers: int | None, scheduler: str | None):
    """(client, cluster, scratch folder): a client of ``scheduler`` (cluster and scratch None), or of a
    LocalCluster of ``n_workers`` processes that this call starts."""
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
        # worker-ttl None: a task in compiled code that holds the GIL sends no heartbeat; with the default 5 minutes
        # the scheduler would declare its worker dead, restart it and retry the task elsewhere
        # tick 1 s (default 20 ms): the event loops' health check; measured idle CPU, scheduler + client 3.1 -> 1.7 %
        # of a core, each worker 2.0 -> 0.8 %
        config = {"distributed.worker.multiprocessing-method": _start_method(), "distributed.scheduler.worker-ttl": None,
                  "distributed.admin.tick.interval": "1s"}
        with dask.config.set(config):
            # env: a forkserver child inherits the server's environment, not ours of now (HN_RUNTIME_CACHE ...)
            # no dashboard; the scheduler's HTTP server (always started) on a free port, not 8787 with a warning
            cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                                   scheduler_kwargs={"dashboard": False}, local_directory=scratch.name,
                                   silence_logs=logging.ERROR, env=dict(os.environ))
            client = Client(cluster, set_as_default=False)
    except BaseException:  # an interrupt or a failure while it started: stop what did start, at once
        with quiet_distributed(True):
            _kill_forked_workers()
            if client is not None:
                with contextlib.suppress(Exception):
                    client.close(timeout=CLOSE_TIMEOUT)
            for half_started in set(SpecCluster._instances) - before:
                shutdown(None, half_started, fast=True)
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
    if threading.current_thread() is threading.main_thread() and hasattr(signal, "pthread_sigmask"):
        # start the server now with SIGINT ignored (a disposition inherited through exec; a signal mask is not:
        # the spawn resets it): a Ctrl-C at the terminal then neither breaks its imports with a traceback nor
        # reaches the workers it forks, whose lifetime is this process's business (shutdown). Meanwhile SIGINT is
        # also blocked here, so a Ctrl-C in that moment stays pending (Linux never discards a blocked signal,
        # ignored or not) and is raised once the handler is back; ignored alone, it was lost and the job went on.
        # The resource tracker first: starting it unblocks SIGINT and SIGTERM, whatever the mask was (bpo-33613).
        # Both with fork, not vfork (subprocess._USE_VFORK, the documented switch): a Ctrl-C that reached the
        # process group while a vfork child shared this process's memory was lost here about every other time
        # (benchmarks/bench_signals.py, cluster-start +0 s), with fork never
        from multiprocessing import forkserver, resource_tracker

        with _without_vfork():
            resource_tracker.ensure_running()
            previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            try:
                old = signal.signal(signal.SIGINT, signal.SIG_IGN)
                try:
                    forkserver.ensure_running()
                finally:
                    signal.signal(signal.SIGINT, old)
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, previous)
    return "forkserver"


@contextlib.contextmanager
def _without_vfork():
    """multiprocessing's helper processes spawned with fork instead of vfork for the block."""
    import subprocess

    old = getattr(subprocess, "_USE_VFORK", None)
    if old is None:
        yield
        return
    subprocess._USE_VFORK = False
    try:
        yield
    finally:
        subprocess._USE_VFORK = old


def _kill_forked_workers() -> None:
    """Kill the forkserver and every process it forked (a cluster interrupted while it started): the server is
    stopped first, so that no worker is forked after the list of its children is taken."""
    from multiprocessing import forkserver

    pid = getattr(forkserver._forkserver, "_forkserver_pid", None)
    if not pid:
        return
    try:
        import psutil

        server = psutil.Process(pid)
        server.suspend()
        children = server.children(recursive=True)
    except Exception:  # psutil missing, or the server is gone
        return
    for proc in [*children, server]:
        with contextlib.suppress(Exception):
            proc.kill()
    with contextlib.suppress(Exception):
        forkserver._forkserver._stop()  # reaps it and forgets its address: the next cluster starts a new server


def shutdown(client, cluster, fast: bool) -> None:
    """Close the client and the cluster. ``fast`` (an interrupt or a failure): kill the local worker
    processes first (a task in compiled code holds the GIL and would not hear a polite request; their
    nannies are told not to restart them), silence distributed's logging meanwhile and close with
    short timeouts."""
    if client is None and cluster is None:
        return
    with quiet_distributed(fast):
        if fast:
            _no_restarts(cluster)
            _kill(_worker_pids(cluster), signal.SIGKILL)
        if client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=CLOSE_TIMEOUT if fast else None)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=CLOSE_TIMEOUT if fast else None)
            _forget(cluster)


def _worker_pids(cluster) -> list[int]:
    if cluster is None:
        return []
    pids = []
    for nanny in list(getattr(cluster, "workers", {}).values()):
        with contextlib.suppress(Exception):
            if nanny.pid is not None:  # the worker process (the nanny is an object of this process)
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
def quiet_distributed(on: bool):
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


def inside_dask_worker() -> bool:
    """True inside a Dask task (a job started there runs in that worker's process, never a nested cluster)."""
    import sys

    if "distributed" not in sys.modules:
        return False
    from distributed import get_worker

    try:
        get_worker()
    except ValueError:
        return False
    return True
