"""Speed of the noisy granular RK4 and of ensembles on 1 and 2 cores, in the same run (not a test).

Run `python benchmarks/bench_noisy.py [--runs 16]`. Reports, for the paper's section-4 setup
(granular_paper, N = 256, dt = 1/16, t = 2^11, uniform noise, observables every unit time):
* ns per particle per RK4 step, noise included, of one run (runtime.granular.run.run_noisy);
* the same loop with the noise amplitude 0 (the cost of drawing the noise is the difference);
* ensemble throughput (runs per second) with 1 and 2 worker processes and the scaling ratio;
  both ensembles are checked to be bitwise identical.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from runtime.granular.ensemble import run_ensemble  # noqa: E402
from runtime.granular.run import NoisySetup, run_noisy  # noqa: E402

MODEL = str(ROOT / "generated" / "granular_paper.py")


def per_step(setup: NoisySetup, repeat: int = 5) -> float:
    """Median ns per particle per RK4 step of one run."""
    steps = setup.N * setup.n_samples * setup.steps_per_sample
    times = []
    for seed in range(repeat):
        start = time.perf_counter()
        run_noisy(MODEL, setup, seed)
        times.append(time.perf_counter() - start)
    return float(np.median(times)) / steps * 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=16, help="runs per ensemble (default 16)")
    args = parser.parse_args()
    setup = NoisySetup()
    run_noisy(MODEL, replace(setup, t_max=8.0), 0)  # compile (or load from cache) outside the timings
    noisy = per_step(setup)
    quiet = per_step(replace(setup, X=0.0))
    print(f"one run of the paper's setup: {noisy:.1f} ns per particle per RK4 step with noise "
          f"({noisy * setup.N * setup.n_samples * setup.steps_per_sample / 1e9:.3f} s per run); "
          f"{quiet:.1f} ns without drawing noise")
    rates = {}
    arrays = {}
    for workers in (1, 2):
        start = time.perf_counter()
        ens = run_ensemble(MODEL, setup, args.runs, seed=1, workers=workers)
        rates[workers] = args.runs / (time.perf_counter() - start)
        arrays[workers] = ens["rho"]
    same = np.array_equal(arrays[1], arrays[2])
    print(f"ensemble of {args.runs} runs: {rates[1]:.2f} runs/s on 1 worker, {rates[2]:.2f} runs/s on 2 workers "
          f"(scaling {rates[2] / rates[1]:.2f}x); results identical: {same}")


if __name__ == "__main__":
    main()
