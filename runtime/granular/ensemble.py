"""Ensembles of independent noisy runs (granular family), in parallel and reproducible.

Run i of an ensemble with root seed s draws from ``SeedSequence(s).spawn(runs)[i]``, so its
numbers do not depend on how the runs are split over worker processes: one worker or many,
the same root seed gives bitwise identical arrays, and another seed gives others. Workers
are processes (``concurrent.futures``), each running whole runs in compiled code.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..core.progress import progress_bar
from ..core.results import load_npz, save_npz
from .run import NoisySetup, run_noisy
from .stepper import noisy_stepper

#: The per-run series an ensemble keeps, shape (runs, samples) (modes: (runs, samples, len(setup.modes))).
SERIES = ("rho", "mean_h", "modes", "detector", "x_cm")


class EnsembleError(RuntimeError):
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
        try:
            arrays, metadata = load_npz(path, ("t", *SERIES))
            return cls(arrays.pop("t"), arrays, metadata)
        except (OSError, ValueError, KeyError, json.JSONDecodeError) as exc:
            raise EnsembleError(f"{path}: not a readable ensemble file ({exc})") from None


def _run_chunk(model_path: str, setup: NoisySetup, seeds: list[np.random.SeedSequence], indices: list[int]):
    out = []
    for i, seq in zip(indices, seeds, strict=True):
        r = run_noisy(model_path, setup, seq)
        out.append((i, {k: r[k] for k in SERIES}))
    return out


def _context():
    # fork shares the already compiled stepper with the workers; elsewhere spawn re-imports it
    return multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")


def run_ensemble(model: str | Path, setup: NoisySetup, runs: int, seed: int = 0, workers: int | None = None,
                 progress: bool | None = None) -> Ensemble:
    """``runs`` independent runs of ``setup`` on ``workers`` processes (default: all cores)."""
    mod, _ = noisy_stepper(model)  # compile (or load from cache) once, before forking
    name = mod.MODEL["name"]
    setup.check(name)
    if not (isinstance(runs, int | np.integer) and runs >= 1):
        raise ValueError(f"{name}: runs = {runs!r}: need an integer >= 1")
    if not (isinstance(seed, int | np.integer) and seed >= 0):
        raise ValueError(f"{name}: seed = {seed!r}: need an integer >= 0 (the root of SeedSequence)")
    if workers is None:
        workers = os.cpu_count() or 1
    if not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"{name}: workers = {workers!r}: need an integer >= 1")
    seeds = np.random.SeedSequence(seed).spawn(runs)
    path = str(Path(mod.__file__).resolve())
    chunk = max(1, min(16, -(-runs // (4 * workers))))
    batches = [list(range(i, min(i + chunk, runs))) for i in range(0, runs, chunk)]
    results: dict[int, dict] = {}
    start = time.perf_counter()
    bar = progress_bar(runs, progress, desc=f"{name} ensemble", unit="run")
    if workers == 1:
        for idx in batches:
            for i, r in _run_chunk(path, setup, [seeds[j] for j in idx], idx):
                results[i] = r
            bar and bar.update(len(idx))
    else:
        with ProcessPoolExecutor(max_workers=workers, mp_context=_context()) as pool:
            futures = [pool.submit(_run_chunk, path, setup, [seeds[j] for j in idx], idx) for idx in batches]
            for fut in as_completed(futures):
                done = fut.result()
                for i, r in done:
                    results[i] = r
                bar and bar.update(len(done))
    bar and bar.close()
    series = {k: np.stack([results[i][k] for i in range(runs)]) for k in SERIES}
    metadata = {
        "model": name,
        "model_sha256": mod.MODEL["sha256"],
        "generated_file": Path(mod.__file__).name,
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
