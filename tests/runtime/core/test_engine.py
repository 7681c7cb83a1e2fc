"""The engine (runtime.core.engine): task order, identical results on every backend, the default engine's choice,
errors, worker counts, Ctrl-C."""

from __future__ import annotations

import os
import re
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

from runtime.core import cluster as cluster_module
from runtime.core import engine as engine_module
from runtime.core.engine import Engine, TaskError, plan_workers, run_tasks
from runtime.granular.ensemble import SERIES, run_ensemble
from runtime.granular.run import NoisySetup, run_noisy
from tests.runtime.core import engine_tasks
from tests.support.processes import descendants, kill_session, session_processes

ROOT = Path(__file__).resolve().parents[3]
SMALL = replace(NoisySetup(), N=64, t_max=32.0)  # the paper's setup, shorter and smaller: ~10 ms a run


# a cluster in the second tier: the default tier's ensemble test holds the order on a cluster (run i is spawn i)
@pytest.mark.parametrize("workers", [0, pytest.param(2, marks=pytest.mark.full), None])
def test_results_come_back_in_task_order(workers):
    tasks = list(range(12))  # later tasks finish first on a cluster
    assert run_tasks(engine_tasks.square_late, tasks, workers=workers) == [i * i for i in tasks]
    assert run_tasks(engine_tasks.square_late, [], workers=workers) == []


# second tier: three clusters; the default tier holds the threads and a LocalCluster against in-process bit for bit
# (test_an_ensemble_states_its_cost_and_the_threshold_decides) and an external scheduler (tests/runtime/granular/
# test_noisy.py, tests/runtime/traffic/test_sweep.py)
@pytest.mark.full
def test_ensemble_is_bitwise_the_same_on_every_backend(dask_scheduler):
    """In-process, the default engine's threads, a LocalCluster of 2 workers, 1 process and an external scheduler:
    the same arrays, and run i is the run of SeedSequence(seed).spawn(runs)[i]."""
    runs = 7
    ref = run_ensemble("granular_paper", SMALL, runs, seed=5, workers=0)
    assert ref.metadata["backend"] == "in-process"
    local = run_ensemble("granular_paper", SMALL, runs, seed=5, workers=2)
    assert local.metadata["backend"] == "local" and local.metadata["workers"] == 2
    remote = run_ensemble("granular_paper", SMALL, runs, seed=5, scheduler=dask_scheduler)
    assert remote.metadata["backend"] == dask_scheduler
    one = run_ensemble("granular_paper", SMALL, runs, seed=5, workers=1)
    default = run_ensemble("granular_paper", SMALL, runs, seed=5)  # a small job: this process and its threads
    assert default.metadata["backend"] == "threads" and default.metadata["workers"] == min(2, engine_module.usable_cores())
    for other in (local, remote, one, default):
        for k in SERIES:
            assert np.array_equal(ref[k], other[k]), k
    alone = run_noisy("granular_paper", SMALL, np.random.SeedSequence(5).spawn(runs)[4])
    assert np.array_equal(ref["modes"][4], alone["modes"])
    other_seed = run_ensemble("granular_paper", SMALL, 2, seed=6, workers=0)
    assert not np.array_equal(other_seed["rho"][0], ref["rho"][0])


@pytest.mark.full  # a cluster of its own; the default tier holds the engine on clusters by the ensemble test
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


@pytest.mark.parametrize("workers", [0, 2, None])
def test_a_failing_task_is_named(workers):
    with pytest.raises(TaskError, match=r"^demo: task 3: ValueError: task argument 3 is unlucky") as err:
        run_tasks(engine_tasks.fail_on_three, list(range(8)), workers=workers, desc="demo")
    assert err.value.index == 3 and isinstance(err.value.__cause__, ValueError)


@pytest.mark.parametrize("workers", [0, pytest.param(2, marks=pytest.mark.full), None])
def test_on_error_return_keeps_going(workers):
    out = run_tasks(engine_tasks.fail_on_three, list(range(8)), workers=workers, on_error="return")
    assert isinstance(out[3], ValueError) and "unlucky" in str(out[3])
    assert [x for i, x in enumerate(out) if i != 3] == [-i for i in range(8) if i != 3]


needs_two_cores = pytest.mark.skipif(engine_module.usable_cores() < 2, reason="the default engine runs in-process on one core")


@needs_two_cores
def test_the_default_engine_keeps_a_small_job_in_this_process():
    """Issue 17 item 5: a job worth less than a cluster's start runs here: the first task in this thread, the
    others on threads of this process (no Dask imported for it), in task order."""
    with Engine() as engine:
        out = engine.run(engine_tasks.thread_and_pid, list(range(6)))
        assert engine.backend == "threads" and engine.cluster is None and engine.n_workers >= 2
        assert engine.chosen["backend"] == "threads" and "< CLUSTER_WORK_SECONDS" in engine.chosen["reason"]
        assert engine.history == [{"job": "", **engine.chosen}]
    assert {pid for _, pid in out} == {os.getpid()}
    assert out[0][0] == threading.get_ident() and len({ident for ident, _ in out[1:]} - {threading.get_ident()}) >= 1


@needs_two_cores
@pytest.mark.parametrize("efficiency", ["parallel", "serial"])
def test_the_default_engine_starts_a_cluster_only_for_long_jobs_the_threads_do_not_run_in_parallel(monkeypatch,
                                                                                                    efficiency):
    """With every job counted as long (CLUSTER_WORK_SECONDS 0): after the first task and a round of tasks on the
    threads, tasks that ran in parallel there stay on threads; tasks that did not (an efficiency above 1 is
    never reached) go to a LocalCluster, in task order."""
    monkeypatch.setattr(engine_module, "CLUSTER_WORK_SECONDS", 0.0)
    monkeypatch.setattr(engine_module, "THREAD_EFFICIENCY", 0.0 if efficiency == "parallel" else 2.0)
    with Engine() as engine:
        out = engine.run(engine_tasks.thread_and_pid, list(range(8)), chunksize=1)
        assert engine.backend == ("threads" if efficiency == "parallel" else "local")
        assert engine.chosen["backend"] == engine.backend and "THREAD_EFFICIENCY" in engine.chosen["reason"]
    pids = [pid for _, pid in out]
    assert pids[:3] == [os.getpid()] * 3  # the first task, then a round of two on threads
    if efficiency == "parallel":
        assert set(pids) == {os.getpid()}
    else:
        assert os.getpid() not in pids[3:]


@needs_two_cores
@pytest.mark.parametrize("where", ["threads", "local"])
def test_an_ensemble_states_its_cost_and_the_threshold_decides(monkeypatch, where):
    """The default engine's estimate: an ensemble costs runs x N x steps site-steps; below CLUSTER_SITE_STEPS it runs
    on threads of this process, at it on a LocalCluster of every core (2 workers here), and the numbers are the
    in-process ones either way."""
    runs = 3
    cost = runs * SMALL.N * SMALL.n_samples * SMALL.steps_per_sample
    monkeypatch.setattr(engine_module, "CLUSTER_SITE_STEPS", cost + 1 if where == "threads" else cost)
    chosen = run_ensemble("granular_paper", SMALL, runs, seed=3)
    assert chosen.metadata["backend"] == where and chosen.metadata["workers"] == min(runs, engine_module.usable_cores())
    assert chosen.metadata["engine"]["backend"] == where  # the record says why
    assert f"cost {float(cost):.3g} site-steps {'<' if where == 'threads' else '>='} CLUSTER_SITE_STEPS" in \
        chosen.metadata["engine"]["reason"]
    ref = run_ensemble("granular_paper", SMALL, runs, seed=3, workers=0)
    for k in SERIES:
        assert np.array_equal(ref[k], chosen[k]), k


def test_a_one_task_job_runs_in_this_thread():
    """Nothing to share: one task (whatever its cost) runs here, no thread and no cluster."""
    with Engine() as engine:
        assert engine.run(engine_tasks.thread_and_pid, [0], cost=1e30) == [(threading.get_ident(), os.getpid())]
        assert engine.backend == "in-process" and engine.cluster is None
        assert engine.chosen == {"backend": "in-process", "workers": 1, "reason": "default engine: one task: in this process"}


@needs_two_cores
def test_explicit_workers_are_obeyed_and_recorded():
    """--workers keeps its meaning whatever the job's cost: 0 in this process, 2 a LocalCluster of 2; a second job
    reuses the cluster; each job's choice is in the history."""
    with Engine(workers=0) as engine:
        engine.run(engine_tasks.pid, list(range(4)), cost=1e30, desc="big")
        assert engine.chosen == {"backend": "in-process", "workers": 1, "reason": "workers=0: in this process"}
    with Engine(workers=2) as engine:
        first = engine.run(engine_tasks.pid, list(range(4)), cost=0.0, desc="a")
        engine.run(engine_tasks.pid, list(range(4)), desc="b")
        assert os.getpid() not in first and engine.backend == "local"
        assert [(j["job"], j["backend"], j["workers"]) for j in engine.history] == [("a", "local", 2), ("b", "local", 2)]
        assert engine.history[0]["reason"] == "workers=2: a LocalCluster of 2 worker processes"
        assert "started by an earlier job" in engine.history[1]["reason"]


@pytest.mark.parametrize("bad", [-1.0, float("nan"), "big", True])
def test_a_bad_cost_is_refused(bad):
    from runtime.core.errors import UsageError

    with pytest.raises(UsageError, match=r"cost = .*: need a number of site-steps >= 0"):
        run_tasks(engine_tasks.pid, [0, 1], cost=bad)


@needs_two_cores
@pytest.mark.full  # the command line's --workers on a cluster of its own
def test_spectrum_on_the_default_engine_and_on_two_workers_saves_the_same_ensemble(tmp_path):
    """The command line (in this process): a tiny spectrum runs on this process's threads by default, on a 2-worker
    LocalCluster with --workers 2, and saves the same arrays; the record names the backend."""
    from runtime.cli import main
    from runtime.granular.ensemble import load_ensemble

    args = ["spectrum", "granular_paper", "--N", "16", "--runs", "4", "--t-max", "256", "--seed", "9"]
    assert main([*args, "--out", str(tmp_path / "default.npz")]) == 0
    assert main([*args, "--workers", "2", "--out", str(tmp_path / "two.npz")]) == 0
    default, two = load_ensemble(tmp_path / "default.npz"), load_ensemble(tmp_path / "two.npz")
    assert default.metadata["backend"] == "threads" and two.metadata["backend"] == "local"
    assert two.metadata["workers"] == 2
    assert "< CLUSTER_SITE_STEPS" in default.metadata["engine"]["reason"]
    assert two.metadata["engine"]["reason"] == "workers=2: a LocalCluster of 2 worker processes"
    for k in ("t", *SERIES):
        assert np.array_equal(default[k], two[k]), k


def test_the_compiled_loops_release_the_gil():
    """The steppers' compiled calls are nogil (so the default engine's threads run in parallel)."""
    from runtime.granular.stepper import stepper_for as granular_stepper
    from runtime.traffic.stepper import stepper_for as traffic_stepper

    for stepper in (granular_stepper("granular_paper"), traffic_stepper("gov_paper")):
        assert stepper.compiled.advance_steps.targetoptions.get("nogil") is True, stepper.model.MODEL["name"]


@pytest.mark.parametrize("bad", [-1, True, 1.5, "2"])
def test_workers_are_checked_once_with_one_error(bad):
    """Every entry point refuses a bad workers argument with the engine's one check: UsageError, one message."""
    from runtime.core.errors import UsageError
    from runtime.granular.ensemble import check_ensemble

    expected = rf"workers = {re.escape(repr(bad))}: need an integer >= 0 \(0 or 1: in this process\)"
    for call in (lambda: Engine(workers=bad), lambda: run_tasks(engine_tasks.pid, [0, 1], workers=bad),
                 lambda: plan_workers(bad, 4), lambda: check_ensemble("granular_paper", SMALL, 2, 0, bad),
                 lambda: run_ensemble("granular_paper", SMALL, 2, workers=bad)):
        with pytest.raises(UsageError, match=expected):
            call()
    assert engine_module.check_workers(np.int64(3)) == 3 and engine_module.check_workers(None) is None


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
    # distributed took 20 s to say "missing port number", as an internal error (exit 70) with a traceback
    with pytest.raises(ValueError, match=r"scheduler = 'bogus': need an address with its port, such as tcp://host:8786"):
        run_tasks(engine_tasks.pid, [0], scheduler="bogus")
    monkeypatch.setattr(cluster_module, "CONNECT_TIMEOUT", 1.0)
    with pytest.raises(engine_module.EngineError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:9"):
        run_tasks(engine_tasks.pid, [0, 1], scheduler="tcp://127.0.0.1:9")
    from runtime.core.errors import UsageError

    assert issubclass(engine_module.EngineError, UsageError)  # the user's address: exit 2, not an internal error (70)


def _alive(procs: list[psutil.Process]) -> list[int]:
    out = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p.pid)
        except psutil.NoSuchProcess:
            pass
    return out


def _wait_for_empty_session(sid: int) -> list[int]:
    for _ in range(200):  # 10 s: the pytest-timeout of the test catches a hang in the exit itself
        if not session_processes(sid):
            return []
        time.sleep(0.05)
    return session_processes(sid)


@pytest.mark.skipif(not hasattr(signal, "pthread_kill"), reason="POSIX signal masks")
def test_a_ctrl_c_while_the_forkserver_starts_is_not_lost(monkeypatch):
    """The forkserver starts with SIGINT ignored (so that it and the workers it forks never see a Ctrl-C), and
    blocked here meanwhile: a Ctrl-C in that moment is raised as soon as it has started, never discarded (the job
    would go on for hours). (Sent to the main thread: a process-directed signal may go to another thread.)"""
    import multiprocessing
    from multiprocessing import forkserver

    from runtime.core import signals
    from runtime.core.errors import Interrupted

    if "forkserver" not in multiprocessing.get_all_start_methods():
        pytest.skip("no forkserver here")
    started = []

    def ctrl_c_while_it_starts():
        started.append(True)
        signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)

    monkeypatch.setattr(forkserver, "ensure_running", ctrl_c_while_it_starts)
    with pytest.raises(Interrupted, match="SIGINT"), signals.interruptible():
        cluster_module._start_method()
    assert started == [True]


@pytest.mark.timeout(120)
@pytest.mark.parametrize("where", ["starting", "starting, Ctrl-C", "cluster", "threads"])
@pytest.mark.parametrize("sig", [signal.SIGINT, pytest.param(signal.SIGTERM, marks=pytest.mark.full)])
def test_interrupt_cancels_the_job_and_stops_the_workers(tmp_path, sig, where):
    """A job whose tasks run for hours: on 2 local workers holding the GIL in compiled code (signalled while the
    cluster starts, as soon as the first process is forked, or once both workers run a task), or on the default
    engine's threads in compiled chunks that release it. The signal (to the parent only, the harder case: a
    terminal's Ctrl-C also reaches the workers; and to the whole group while the cluster starts: the forkserver
    starts with SIGINT blocked, and a Ctrl-C meanwhile must still stop the job) ends the job (the child prints
    "interrupted" once run_tasks has re-raised) and the process with status 130, without a traceback or distributed's
    log, and no process of its session survives. (How soon: benchmarks/bench_signals.py; a hang: the timeout.)"""
    markers = tmp_path / "started"
    markers.mkdir()
    args = [sys.executable, str(ROOT / "tests" / "runtime" / "core" / "engine_tasks.py"), str(markers)]
    child = subprocess.Popen([*args, *(["threads"] if where == "threads" else [])], cwd=ROOT, start_new_session=True,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        if where.startswith("starting"):  # the forkserver, the cluster's first process, exists
            while not descendants(child.pid) and child.poll() is None:
                time.sleep(0.005)
        else:
            while len(list(markers.iterdir())) < 2 and child.poll() is None:
                time.sleep(0.05)
            assert len(list(markers.iterdir())) == 2, child.stderr.read()
        if where == "cluster":
            assert {int(p.name) for p in markers.iterdir()} <= {p.pid for p in descendants(child.pid)}
        assert child.poll() is None, child.stderr.read()
        if where == "starting, Ctrl-C":  # the whole group, the forkserver too (a signal it ignored was once lost)
            os.killpg(child.pid, sig)
        else:
            child.send_signal(sig)
        out, err = child.communicate(timeout=60)
    except subprocess.TimeoutExpired:  # where it hangs: the child's threads (faulthandler, engine_tasks.main)
        child.send_signal(signal.SIGUSR1)
        time.sleep(1.0)
        child.kill()
        out, err = child.communicate()
        pytest.fail(f"the job did not stop within 60 s of {signal.Signals(sig).name}; its threads:\n{err}")
    finally:
        if child.poll() is None:
            child.kill()
        kill_session(child.pid)  # a failure must not leave the job's workers loading the rest of the run
    assert child.returncode == 130, err
    assert out.split() == ["interrupted"]
    assert "Traceback" not in err and "distributed" not in err, err  # no log spam
    assert _wait_for_empty_session(child.pid) == [], "processes of the job left running"
