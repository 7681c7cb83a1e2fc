"""Costs of the Dask engine (runtime.core.engine) and ensemble throughput through it (not a test).

Run `python benchmarks/bench_engine.py [--runs 16] [--repeat 3]`. Reports, in one run:
* start-up: a LocalCluster of 2 single-threaded worker processes until the first result of a trivial
  job, and its close (--repeat clusters in turn: the first also starts the forkserver);
* per-task overhead on a running 2-worker cluster: 2000 trivial tasks one per Dask task
  (chunksize=1) and with the engine's adaptive chunks; 200 tasks of 10 ms (time.sleep) against the
  ideal 1 s;
* the first and the later runs of the paper's granular setup on a fresh worker (what a worker pays
  once to import the generated module and load its compiled loops);
* ensemble throughput (runs/s) of the paper's section-4 setup (granular_paper, N = 256, dt = 1/16,
  t = 2^11): in-process, on a 2-worker LocalCluster counting its start-up (what `spectrum` pays) and
  on one already running, beside the previous engine (a fork ProcessPoolExecutor, 2 processes) in the
  same run; every ensemble is checked bitwise against the in-process one.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from functools import partial
from multiprocessing import get_context
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from runtime.core.engine import Engine  # noqa: E402
from runtime.granular.ensemble import SERIES, _run_one, run_ensemble  # noqa: E402
from runtime.granular.run import NoisySetup  # noqa: E402
from runtime.granular.stepper import stepper_for  # noqa: E402

MODEL = str(ROOT / "generated" / "granular_paper.py")


def identity(x):
    return x


def nap(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def timed_run(task, seq) -> tuple[int, float, float]:
    """(worker pid, wall seconds, CPU seconds) of one ensemble run."""
    start, cpu = time.perf_counter(), time.process_time()
    task(seq)
    return os.getpid(), time.perf_counter() - start, time.process_time() - cpu


def start_up(repeat: int) -> tuple[list[float], list[float]]:
    """Seconds from Engine(workers=2) to the first result, and of its close, for each of ``repeat`` clusters
    (the first one also starts the forkserver)."""
    starts, closes = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        engine = Engine(workers=2)
        engine.run(identity, [0, 1])
        t1 = time.perf_counter()
        engine.close()
        starts.append(t1 - t0)
        closes.append(time.perf_counter() - t1)
    return starts, closes


def overheads() -> dict[str, float]:
    """Per-task wall seconds on a running 2-worker cluster (and this process's CPU seconds: scheduler and client)."""
    out = {}
    with Engine(workers=2) as engine:
        engine.run(identity, [0, 1])
        for label, chunk in (("chunksize=1", 1), ("adaptive", None)):
            t, c = time.perf_counter(), time.process_time()
            engine.run(identity, list(range(2000)), chunksize=chunk)
            out[f"trivial, {label}"] = (time.perf_counter() - t) / 2000
            out[f"trivial, {label}, scheduler + client CPU"] = (time.process_time() - c) / 2000
        t = time.perf_counter()
        engine.run(nap, [0.01] * 200, chunksize=1)
        out["10 ms tasks, chunksize=1 (above 5 ms each ideal)"] = (time.perf_counter() - t - 1.0) / 200
    return out


def warm_up(setup: NoisySetup, seeds) -> tuple[float, float]:
    """Seconds of the first run on each fresh worker, and the median of the later ones."""
    task = partial(_run_one, MODEL, setup, 1, 0)
    with Engine(workers=2) as engine:
        rows = engine.run(partial(timed_run, task), list(enumerate(seeds)), chunksize=1)
    first, later, seen = [], [], set()
    for pid, seconds, _ in rows:
        (later if pid in seen else first).append(seconds)
        seen.add(pid)
    return statistics.median(first), statistics.median(later)


def pool_ensemble(setup: NoisySetup, seeds) -> dict[str, np.ndarray]:
    """The previous engine: fork ProcessPoolExecutor with 2 processes, one run per future."""
    task = partial(_run_one, MODEL, setup, 1, 0)
    with ProcessPoolExecutor(max_workers=2, mp_context=get_context("fork")) as pool:
        results = list(pool.map(task, list(enumerate(seeds))))
    return {k: np.stack([r[k] for r in results]) for k in SERIES}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=16, help="runs per ensemble (default 16)")
    parser.add_argument("--repeat", type=int, default=3, help="start-ups to time (default 3)")
    args = parser.parse_args()
    print(f"cores: {os.cpu_count()}, load average at start: {os.getloadavg()[0]:.2f}")
    setup = NoisySetup()
    stepper_for(MODEL)  # compile (or load) once, outside the timings
    starts, closes = start_up(args.repeat)
    print("engine start-up (LocalCluster, 2 workers, to the first result): "
          f"{', '.join(f'{s:.2f}' for s in starts)} s; close {', '.join(f'{s:.2f}' for s in closes)} s")
    for label, seconds in overheads().items():
        print(f"per-task overhead, {label}: {seconds * 1e3:.2f} ms")
    seeds = np.random.SeedSequence(1).spawn(args.runs)
    first, later = warm_up(setup, seeds[:8])
    print(f"a fresh worker's first run {first:.3f} s, later runs {later:.3f} s (one-off cost {first - later:.3f} s)")
    t = time.perf_counter()
    ref = run_ensemble(MODEL, setup, args.runs, seed=1, workers=1)
    rates = {"in-process": args.runs / (time.perf_counter() - t)}
    same = {}
    t = time.perf_counter()
    cold = run_ensemble(MODEL, setup, args.runs, seed=1, workers=2)
    rates["LocalCluster 2 workers, start-up included"] = args.runs / (time.perf_counter() - t)
    same["cold"] = all(np.array_equal(ref[k], cold[k]) for k in SERIES)
    warm_rates, pool_rates = [], []
    with Engine(workers=2) as engine:
        engine.run(partial(_run_one, MODEL, setup, 1, 0), list(enumerate(seeds[:2])), chunksize=1)  # start it and warm both workers
        c, wall = time.process_time(), 0.0
        for _ in range(args.repeat):  # alternate with the previous engine, so both see the same load
            t = time.perf_counter()
            warm = run_ensemble(MODEL, setup, args.runs, seed=1, engine=engine)
            wall += time.perf_counter() - t
            warm_rates.append(args.runs / (time.perf_counter() - t))
            t = time.perf_counter()
            old = pool_ensemble(setup, seeds)
            pool_rates.append(args.runs / (time.perf_counter() - t))
        parent_cpu = (time.process_time() - c) / (args.runs * args.repeat)  # includes the pool's parent share
        rows = engine.run(partial(timed_run, partial(_run_one, MODEL, setup, 1, 0)), list(enumerate(seeds)), chunksize=1)
    same["warm"] = all(np.array_equal(ref[k], warm[k]) for k in SERIES)
    same["pool"] = all(np.array_equal(ref[k], old[k]) for k in SERIES)
    rates["LocalCluster 2 workers, running (best of --repeat)"] = max(warm_rates)
    rates["previous engine (fork pool, 2 processes; best of --repeat)"] = max(pool_rates)
    t, c = time.perf_counter(), time.process_time()
    for seq in seeds[:4]:
        _run_one(MODEL, setup, 1, 0, (0, seq))
    in_process = ((time.perf_counter() - t) / 4, (time.process_time() - c) / 4)
    print(f"one run: in-process {in_process[0]:.3f} s wall, {in_process[1]:.3f} s CPU; on a warm worker (median) "
          f"{statistics.median(r[1] for r in rows):.3f} s wall, {statistics.median(r[2] for r in rows):.3f} s CPU; "
          f"this process's CPU per run (scheduler, client; both engines): {parent_cpu * 1e3:.1f} ms")
    print("runs/s, each repeat: Dask " + ", ".join(f"{r:.2f}" for r in warm_rates) + "; fork pool "
          + ", ".join(f"{r:.2f}" for r in pool_rates))
    for label, rate in rates.items():
        print(f"ensemble of {args.runs} runs, {label}: {rate:.2f} runs/s")
    print(f"bitwise identical to in-process: {same}; load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
