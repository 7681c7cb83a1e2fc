"""Parametric models and sweeps (not a test): ``python benchmarks/bench_sweep.py [--points 16]``.

* ``constants(**values)`` of the paper's family (generated/gov_family.py) per call, against the
  40-digit derivation of one fixed-value model (the baseline: what a sweep would cost without it);
* sweep throughput (points per second: constants and the exact travelling wave at eps = 1/8,
  N = 128) on 1 worker (in-process) and on a LocalCluster of 2 workers, with its start-up
  and on a running cluster (the ratio 2 / 1 is the scaling).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from runtime.core.loader import load_generated  # noqa: E402
from runtime.traffic.sweep import run_sweep  # noqa: E402


def constants_per_call(mod, calls: int = 20000) -> float:
    mod.constants(f0=0.6)  # compile or load from cache
    start = time.perf_counter()
    for k in range(calls):
        mod.constants(f0=0.2 + 0.6 * k / calls)
    return (time.perf_counter() - start) / calls


def fixed_derivation_seconds() -> float:
    from derive.model import load_model
    from derive.traffic import derive

    model = load_model(ROOT / "models" / "gov_family.py")
    start = time.perf_counter()
    derive(model.at({"f0": "0.6"}))
    return time.perf_counter() - start


def sweep_rate(points: int, workers: int = 0, engine=None, offset: int = 0) -> float:
    """Points per second of one sweep (a grid shifted by ``offset`` so that no wave is reused from a cache)."""
    lo, hi = 0.2 + 0.01 * offset, 0.8 + 0.01 * offset
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        run_sweep(ROOT / "generated" / "gov_family.py", [f"f0={lo}:{hi}:{points}"], eps_values=[0.125], n_values=[128],
                  workers=workers, out=Path(tmp) / "s", progress=False, engine=engine)
        return points / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, default=16, help="points per sweep (default 16)")
    args = parser.parse_args()
    mod = load_generated(ROOT / "generated" / "gov_family.py")
    per_call = constants_per_call(mod)
    derivation = fixed_derivation_seconds()
    print(f"constants(f0=...): {per_call * 1e6:.2f} us per call; one 40-digit fixed-value derivation: {derivation:.2f} s "
          f"({derivation / per_call:.0f} x)")
    from runtime.core.engine import Engine

    sweep_rate(2, 0, offset=9)  # warm this process's caches (compiled kernels)
    one = sweep_rate(args.points, 0, offset=1)
    cold = sweep_rate(args.points, 2, offset=2)
    with Engine(workers=2) as engine:
        sweep_rate(4, engine=engine, offset=3)  # start the cluster and warm both workers
        warm = sweep_rate(args.points, engine=engine, offset=4)
    print(f"sweep of {args.points} points (constants + travelling wave, eps = 1/8, N = 128): 1 worker (in-process) "
          f"{one:.2f} points/s; LocalCluster of 2 workers {cold:.2f} with its start-up, {warm:.2f} running "
          f"(2 / 1 workers: {warm / one:.2f}x)")


if __name__ == "__main__":
    main()
