"""Parametric models and sweeps (not a test): ``python benchmarks/bench_sweep.py [--points 16]``.

* ``constants(**values)`` of the paper's family (generated/gov_family.py) per call, against the
  40-digit derivation of one fixed-value model (the baseline: what a sweep would cost without it);
* sweep throughput (points per second: constants and the exact travelling wave at eps = 1/8,
  N = 128) in-process, and on a LocalCluster of 1 and 2 workers (start-up included, and the
  ratio 2 workers / 1 worker).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from runtime.analysis.sweep import run_sweep  # noqa: E402
from runtime.core.loader import load_generated  # noqa: E402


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


def sweep_rate(points: int, workers: int) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        run_sweep(ROOT / "generated" / "gov_family.py", [f"f0=0.2:0.8:{points}"], eps_values=[0.125], n_values=[128],
                  workers=workers, out=Path(tmp) / "s", progress=False)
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
    rates = {w: sweep_rate(args.points, w) for w in (0, 1, 2)}
    print(f"sweep of {args.points} points (constants + travelling wave, eps = 1/8, N = 128): "
          f"in-process {rates[0]:.2f} points/s, 1 worker {rates[1]:.2f}, 2 workers {rates[2]:.2f} "
          f"(2 / 1 workers: {rates[2] / rates[1]:.2f}x; start-up included)")


if __name__ == "__main__":
    main()
