"""Ensembles of independent noisy runs (granular family), in parallel and reproducible.

Run i of an ensemble with root seed s draws from ``SeedSequence(s).spawn(runs)[i]``, so its
numbers do not depend on how the runs are split over worker processes: one worker or many,
the same root seed gives bitwise identical arrays, and another seed gives others. Workers
are processes (``concurrent.futures``), each running whole runs in compiled code; no more are
started than there are batches of runs. A failed run is reported by its index (the lowest
failing index, whatever the number of workers).

Signals (:mod:`runtime.core.signals`): workers ignore SIGINT and die on SIGTERM; on an interrupt
(or any error) the parent cancels the queued batches, terminates the workers and re-raises.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..core import checks, signals
from ..core.errors import UsageError
from ..core.loader import generated_sha256
from ..core.progress import progress_bar
from ..core.results import load_npz, save_npz
from .run import NoisyRunError, NoisySetup, run_noisy
from .stepper import noisy_stepper

#: The per-run series an ensemble keeps, shape (runs, samples) (modes: (runs, samples, len(setup.modes))).
SERIES = ("rho", "mean_h", "modes", "detector", "x_cm")


class EnsembleError(UsageError):
    """An unreadable ensemble file."""


@dataclass
class Ensemble:
    """The sampled observables of ``runs`` independent runs and how they were made."""

    t: np.ndarray
    series: dict[str, np.ndarray]
    metadata: dict = field(default_factory=dict)

    @property
    def setup(self) -> NoisySetup:
        s = dict(self.metadata["setup"])
        s["modes"] = tuple(s["modes"])
        return NoisySetup(**s)

    def save(self, path: str | Path) -> Path:
        """Write atomically (.npz with a JSON metadata entry; load with allow_pickle=False)."""
        save_npz(Path(path), {"t": self.t, **self.series}, self.metadata)
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> Ensemble:
        arrays, metadata = load_npz(path, ("t", *SERIES), what="readable ensemble file", error=EnsembleError)
        return cls(arrays.pop("t"), arrays, metadata)


def _run_chunk(model_path: str, setup: NoisySetup, seeds: list[np.random.SeedSequence], indices: list[int],
               root_seed: int, runs: int):
    out = []
    for i, seq in zip(indices, seeds, strict=True):
        try:
            r = run_noisy(model_path, setup, seq)
        except NoisyRunError as exc:
            raise NoisyRunError(f"run {i} (seed SeedSequence({root_seed}).spawn({runs})[{i}]): {exc}") from None
        out.append((i, {k: r[k] for k in SERIES}))
    return out


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued batches and end the workers now, waiting up to a second for them to go.

    Python 3.14 has ``terminate_workers``; before it, the worker processes are only reachable through
    the executor's ``_processes`` (read before shutdown, which drops it)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    if hasattr(pool, "terminate_workers"):
        pool.terminate_workers()
    else:
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            proc.terminate()
    deadline = time.monotonic() + 1.0
    for proc in procs:
        proc.join(max(0.0, deadline - time.monotonic()))


def _context():
    # fork shares the already compiled stepper with the workers; elsewhere spawn re-imports it
    return multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")


def check_ensemble(name: str, setup: NoisySetup, runs, seed, workers) -> int:
    """Every check of an ensemble before a run starts (the setup, runs >= 1, seed >= 0, workers >= 1, memory
    for the stacked series); returns the number of workers asked for (default: all cores)."""
    setup.check(name)
    if isinstance(runs, bool) or not (isinstance(runs, int | np.integer) and runs >= 1):
        raise UsageError(f"{name}: runs = {runs!r}: need an integer >= 1")
    checks.seed_value(name, seed, allow_none=False)
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not (isinstance(workers, int | np.integer) and workers >= 1):
        raise UsageError(f"{name}: workers = {workers!r}: need an integer >= 1")
    per_run = 8.0 * setup.n_samples * (4 + 2 * len(setup.modes))
    checks.memory(name, 2 * runs * per_run + setup.run_bytes,
                  f"{runs} runs of {setup.n_samples:g} samples, kept and stacked")
    return int(workers)


def run_ensemble(model: str | Path, setup: NoisySetup, runs: int, seed: int = 0, workers: int | None = None,
                 progress: bool | None = None) -> Ensemble:
    """``runs`` independent runs of ``setup`` on ``workers`` processes (default: all cores)."""
    mod, _ = noisy_stepper(model)  # compile (or load from cache) once, before forking
    name = mod.MODEL["name"]
    workers = check_ensemble(name, setup, runs, seed, workers)
    seeds = np.random.SeedSequence(seed).spawn(runs)
    path = str(Path(mod.__file__).resolve())
    chunk = max(1, min(16, -(-runs // (4 * workers))))
    batches = [list(range(i, min(i + chunk, runs))) for i in range(0, runs, chunk)]
    workers = min(workers, len(batches))  # never a worker without a batch
    results: dict[int, dict] = {}
    start = time.perf_counter()
    bar = progress_bar(runs, progress, desc=f"{name} ensemble", unit="run")
    if workers == 1:
        for idx in batches:
            for i, r in _run_chunk(path, setup, [seeds[j] for j in idx], idx, seed, runs):
                results[i] = r
            signals.check()
            bar and bar.update(len(idx))
    else:
        with signals.blocked():  # the workers start with both signals blocked, until worker_signals has run
            pool = ProcessPoolExecutor(max_workers=workers, mp_context=_context(), initializer=signals.worker_signals)
            try:
                futures = [pool.submit(_run_chunk, path, setup, [seeds[j] for j in idx], idx, seed, runs)
                           for idx in batches]
            except BaseException:
                _terminate(pool)
                raise
        try:
            for fut in futures:  # in submission order: the first failure reported is the lowest run index
                done = fut.result()
                for i, r in done:
                    results[i] = r
                bar and bar.update(len(done))
        except BaseException:
            _terminate(pool)
            raise
        pool.shutdown()
    bar and bar.close()
    series = {k: np.stack([results[i][k] for i in range(runs)]) for k in SERIES}
    metadata = {
        "model": name,
        "model_sha256": mod.MODEL["sha256"],
        "generated_file": Path(mod.__file__).name,
        "generated_sha256": generated_sha256(mod),
        "setup": {**asdict(setup), "modes": list(setup.modes)},
        "T": float(mod.T_C * (1 - setup.mu)),
        "noise_intensity": setup.noise_intensity,
        "runs": runs,
        "seed": seed,
        "seeding": "run i uses numpy PCG64(SeedSequence(seed).spawn(runs)[i])",
        "workers": workers,
        "runtime_version": __version__,
        "wall_seconds": time.perf_counter() - start,
    }
    return Ensemble(setup.sample_interval * np.arange(1, setup.n_samples + 1), series, metadata)
