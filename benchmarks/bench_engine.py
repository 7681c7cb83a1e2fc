"""What the engine (runtime.core.engine) costs against the work (issue 17 item 5; not a test).

Run ``python benchmarks/bench_engine.py [--repeat 3] [--runs 64] [--skip-tiny] [--skip-large]``. Reports:

* the tiny job of the issue (``python -m runtime spectrum granular_paper --N 32 --runs 4``, each
  command a fresh interpreter as a user's shell starts it): on the default engine and in-process
  (``--workers 0``), alternately ``--repeat`` times; the median of each and their ratio (the target:
  at most 1.3), and the engine the default chose and why (the record's ``engine`` entry);
* a LocalCluster of 2 workers: seconds to the first result of a trivial job, and its close;
* a large ensemble (the paper's section-4 setup, granular_paper, N = 256, dt = 1/16, t = 2^11,
  ``--runs`` runs) in this process: ``workers=1``, ``workers=2`` (a LocalCluster, its start
  included) and the default engine, best of ``--repeat`` each; the speed-ups over one worker, the
  default's choice and why, and whether every ensemble is bitwise the in-process one.

The machine may be shared: the load average is printed at the start and the end; quote it beside
the figures. tests/runtime/core/test_engine.py holds the behaviour (which engine runs a job and why).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from runtime.core.engine import Engine  # noqa: E402
from runtime.core.results import read_metadata  # noqa: E402
from runtime.granular.ensemble import SERIES, run_ensemble  # noqa: E402
from runtime.granular.run import NoisySetup  # noqa: E402
from runtime.granular.stepper import stepper_for  # noqa: E402

MODEL = str(ROOT / "generated" / "granular_paper.py")
TINY = ["-m", "runtime", "spectrum", "granular_paper", "--N", "32", "--runs", "4", "--seed", "1"]


def identity(x):
    return x


def tiny_job(repeat: int) -> None:
    """The issue's tiny spectrum, default engine against --workers 0, as fresh processes (alternating)."""
    times: dict[str, list[float]] = {"default": [], "in-process": []}
    chosen = None
    with tempfile.TemporaryDirectory(prefix="bench-engine-") as tmp:
        for extra in ([], ["--workers", "0"]):  # untimed: numba's and the runtime's caches warm for both
            subprocess.run([sys.executable, *TINY, *extra, "--out", str(Path(tmp, "warm.npz")), "--force"], cwd=ROOT,
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for i in range(repeat):
            for label, extra in (("default", []), ("in-process", ["--workers", "0"])):
                out = Path(tmp, f"{label}-{i}.npz")
                start = time.perf_counter()
                subprocess.run([sys.executable, *TINY, *extra, "--out", str(out)], cwd=ROOT, check=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                times[label].append(time.perf_counter() - start)
                if label == "default":
                    chosen = read_metadata(out)["engine"]
    default, here = statistics.median(times["default"]), statistics.median(times["in-process"])
    print(f"tiny job `python {' '.join(TINY)}` (fresh processes, {repeat} each, alternating):")
    for label, ts in times.items():
        print(f"  {label}: median {statistics.median(ts):.2f} s (all: {', '.join(f'{t:.2f}' for t in ts)})")
    print(f"  default / in-process: {default / here:.2f} (target <= 1.3); the default chose {json.dumps(chosen)}")


def cluster_start(repeat: int) -> None:
    """Seconds from Engine(workers=2) to the first result of a trivial job, and of its close."""
    starts, closes = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        engine = Engine(workers=2)
        engine.run(identity, [0, 1])
        t1 = time.perf_counter()
        engine.close()
        starts.append(t1 - t0)
        closes.append(time.perf_counter() - t1)
    print(f"LocalCluster of 2 workers to the first result: {', '.join(f'{s:.2f}' for s in starts)} s "
          f"(the first also starts the forkserver); close {', '.join(f'{s:.2f}' for s in closes)} s")


def large_ensemble(runs: int, repeat: int) -> None:
    """The section-4 setup, ``runs`` runs: 1 worker, 2 workers (LocalCluster, start included), the default."""
    setup = NoisySetup()
    stepper_for(MODEL)  # compile (or load) once, outside the timings
    best: dict[str, float] = {}
    same: dict[str, bool] = {}
    chosen = None
    ref = None
    for _ in range(repeat):  # alternate, so that every engine sees the same load
        for label, workers in (("workers=1", 1), ("workers=2", 2), ("default", None)):
            start = time.perf_counter()
            ens = run_ensemble(MODEL, setup, runs, seed=1, workers=workers)
            seconds = time.perf_counter() - start
            best[label] = min(best.get(label, float("inf")), seconds)
            if ref is None:
                ref = ens
            same[label] = same.get(label, True) and all(np.array_equal(ref[k], ens[k]) for k in SERIES)
            if workers is None:
                chosen = ens.metadata["engine"]
    one = best["workers=1"]
    print(f"large ensemble ({runs} runs of the section-4 setup, N = {setup.N}, best of {repeat}):")
    for label, seconds in best.items():
        print(f"  {label}: {seconds:.2f} s, {runs / seconds:.2f} runs/s, speed-up over 1 worker {one / seconds:.2f}")
    print(f"  the default chose {json.dumps(chosen)}")
    print(f"  bitwise identical to the first in-process ensemble: {same}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="repeats of each measurement (default 3)")
    parser.add_argument("--runs", type=int, default=64, help="runs of the large ensemble (default 64)")
    parser.add_argument("--skip-tiny", action="store_true", help="leave out the tiny job")
    parser.add_argument("--skip-large", action="store_true", help="leave out the cluster start and the large ensemble")
    args = parser.parse_args()
    print(f"cores: {os.cpu_count()}, load average at start: {os.getloadavg()[0]:.2f}")
    if not args.skip_tiny:
        tiny_job(args.repeat)
    if not args.skip_large:
        cluster_start(args.repeat)
        large_ensemble(args.runs, args.repeat)
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
