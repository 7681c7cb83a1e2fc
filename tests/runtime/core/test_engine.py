"""The Dask engine (runtime.core.engine): task order, identical results on every backend, errors, worker counts, Ctrl-C."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import psutil
import pytest

from runtime.core import engine as engine_module
from runtime.core.engine import Engine, TaskError, plan_workers, run_tasks
from runtime.granular.ensemble import SERIES, run_ensemble
from runtime.granular.run import NoisySetup, run_noisy
from tests.runtime.core import engine_tasks

ROOT = Path(__file__).resolve().parents[3]
SMALL = replace(NoisySetup(), N=64, t_max=32.0)  # the paper's setup, shorter and smaller: ~10 ms a run


@pytest.fixture(scope="module")
def external_scheduler():
    """A cluster the engine did not start (as `dask scheduler` + `dask worker` would be): its address."""
    import dask
    from distributed import LocalCluster

    with dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}), \
            LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                         scheduler_kwargs={"dashboard": False}, silence_logs=logging.ERROR) as cluster:
        yield cluster.scheduler_address


@pytest.mark.parametrize("workers", [0, 2])
def test_results_come_back_in_task_order(workers):
    tasks = list(range(12))  # later tasks finish first on a cluster
    assert run_tasks(engine_tasks.square_late, tasks, workers=workers) == [i * i for i in tasks]
    assert run_tasks(engine_tasks.square_late, [], workers=workers) == []


def test_ensemble_is_bitwise_the_same_on_every_backend(external_scheduler):
    """In-process, a LocalCluster of 2 workers, 1 process and an external scheduler: the same arrays, and run i is
    the run of SeedSequence(seed).spawn(runs)[i]."""
    runs = 7
    ref = run_ensemble("granular_paper", SMALL, runs, seed=5, workers=0)
    assert ref.metadata["backend"] == "in-process"
    local = run_ensemble("granular_paper", SMALL, runs, seed=5, workers=2)
    assert local.metadata["backend"] == "local" and local.metadata["workers"] == 2
    remote = run_ensemble("granular_paper", SMALL, runs, seed=5, scheduler=external_scheduler)
    assert remote.metadata["backend"] == external_scheduler
    one = run_ensemble("granular_paper", SMALL, runs, seed=5, workers=1)
    for other in (local, remote, one):
        for k in SERIES:
            assert np.array_equal(ref[k], other[k]), k
    alone = run_noisy("granular_paper", SMALL, np.random.SeedSequence(5).spawn(runs)[4])
    assert np.array_equal(ref["modes"][4], alone["modes"])
    other_seed = run_ensemble("granular_paper", SMALL, 2, seed=6, workers=0)
    assert not np.array_equal(other_seed["rho"][0], ref["rho"][0])


def test_an_engine_serves_several_jobs_on_one_cluster():
    with Engine(workers=2) as engine:
        a = run_ensemble("granular_paper", SMALL, 3, seed=1, engine=engine)
        cluster = engine.cluster
        # compiled tasks hold the GIL (no heartbeats): the scheduler must not time their workers out
        assert cluster.scheduler.worker_ttl is None
        b = run_ensemble("granular_paper", SMALL, 3, seed=1, engine=engine)
        assert engine.cluster is cluster is not None
    assert engine.cluster is None and engine.client is None
    assert np.array_equal(a["rho"], b["rho"])


@pytest.mark.parametrize("workers", [0, 2])
def test_a_failing_task_is_named(workers):
    with pytest.raises(TaskError, match=r"^demo: task 3: ValueError: task argument 3 is unlucky") as err:
        run_tasks(engine_tasks.fail_on_three, list(range(8)), workers=workers, desc="demo")
    assert err.value.index == 3 and isinstance(err.value.__cause__, ValueError)


@pytest.mark.parametrize("workers", [0, 2])
def test_on_error_return_keeps_going(workers):
    out = run_tasks(engine_tasks.fail_on_three, list(range(8)), workers=workers, on_error="return")
    assert isinstance(out[3], ValueError) and "unlucky" in str(out[3])
    assert [x for i, x in enumerate(out) if i != 3] == [-i for i in range(8) if i != 3]


def test_worker_count_is_clamped_to_tasks_and_machine():
    assert plan_workers(1000, 4, cores=64, memory_bytes=2**40) == 4
    assert plan_workers(None, 100, cores=8, memory_bytes=2**40) == 8
    assert plan_workers(None, 100, cores=64, memory_bytes=4 * engine_module.WORKER_MEMORY_BYTES) == 4
    assert plan_workers(1, 100, cores=8) == 1 and plan_workers(0, 100, cores=8) == 0
    with pytest.warns(RuntimeWarning, match="workers = 16: this machine allows 8"):
        assert plan_workers(16, 100, cores=8, memory_bytes=2**40) == 8
    with pytest.raises(ValueError, match="workers = -1"):
        plan_workers(-1, 4)
    # one task never starts a cluster
    assert run_tasks(engine_tasks.pid, [0], workers=1000) == [os.getpid()]


def test_more_workers_than_tasks_starts_one_per_task(monkeypatch):
    monkeypatch.setattr(engine_module, "usable_cores", lambda: 64)  # so the task count is what binds
    with Engine(workers=1000) as engine:
        pids = engine.run(engine_tasks.pid, [0, 1, 2], chunksize=1)
        assert engine.n_workers == 3
        assert len(engine.client.scheduler_info()["workers"]) == 3
    assert os.getpid() not in pids and len(set(pids)) <= 3


def test_no_scratch_folder_is_left_behind(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    run_tasks(engine_tasks.pid, [0, 1], workers=2)
    assert list(tmp_path.iterdir()) == []


def test_bad_arguments_are_refused(monkeypatch):
    with pytest.raises(ValueError, match="not both"):
        run_tasks(engine_tasks.pid, [0], workers=2, scheduler="tcp://127.0.0.1:1")
    with pytest.raises(ValueError, match="on_error"):
        run_tasks(engine_tasks.pid, [0], on_error="ignore")
    monkeypatch.setattr(engine_module, "CONNECT_TIMEOUT", 1.0)
    with pytest.raises(engine_module.EngineError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:9"):
        run_tasks(engine_tasks.pid, [0, 1], scheduler="tcp://127.0.0.1:9")


def _descendants(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def _alive(procs: list[psutil.Process]) -> list[int]:
    out = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p.pid)
        except psutil.NoSuchProcess:
            pass
    return out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_cancels_the_job_and_stops_the_workers(tmp_path, sig):
    """A job whose tasks hold the GIL in compiled code for hours: the signal (to the parent only, the harder case:
    a terminal's Ctrl-C also reaches the workers) ends the job within 1 s (the child prints "interrupted" once
    run_tasks has re-raised; ~0.05 s measured) and the process within 3 s (~0.6 s measured on a loaded 2-core
    machine: the rest is the interpreter's exit), status 130, and no process of it survives."""
    markers = tmp_path / "started"
    markers.mkdir()
    child = subprocess.Popen([sys.executable, str(ROOT / "tests" / "runtime" / "core" / "engine_tasks.py"), str(markers)], cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: list[tuple[float, str]] = []
    reader = threading.Thread(target=lambda: lines.extend((time.monotonic(), ln) for ln in child.stdout), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 40
        while len(list(markers.iterdir())) < 2 and child.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(list(markers.iterdir())) == 2, child.stderr.read()
        procs = _descendants(child.pid)
        assert {int(p.name) for p in markers.iterdir()} <= {p.pid for p in procs}
        start = time.monotonic()
        child.send_signal(sig)
        child.wait(timeout=10)
        exited = time.monotonic() - start
        reader.join(timeout=5)
        err = child.stderr.read()
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == 130, err
    assert [ln.strip() for _, ln in lines] == ["interrupted"]
    assert lines[0][0] - start < 1.0, f"job ended {lines[0][0] - start:.2f} s after the signal"
    assert exited < 3.0, f"process ended {exited:.2f} s after the signal"
    assert "Traceback" not in err and "distributed" not in err, err  # no log spam
    time.sleep(0.5)
    assert _alive(procs) == []
