"""Ensembles of independent noisy runs (granular family), in parallel and reproducible.

Run i of an ensemble with root seed s draws from ``SeedSequence(s).spawn(runs)[i]``, so its
numbers do not depend on where the runs are computed: in-process, on one worker or many, on
a local Dask cluster or a remote one, the same root seed gives bitwise identical arrays, and
another seed gives others. The runs are tasks of :mod:`runtime.core.engine` (a whole run in
compiled code each; no more workers than runs). A failed run is reported by its index and seed.
On an interrupt the engine cancels the outstanding runs and stops the workers.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from .. import __version__
from ..core import checks
from ..core.engine import Engine, TaskError
from ..core.errors import UsageError
from ..core.loader import generated_sha256
from ..core.results import load_npz, save_npz
from .run import NoisyRunError, NoisySetup, run_noisy
from .stepper import stepper_for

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


def _run_one(model_path: str, setup: NoisySetup, root_seed: int, runs: int,
             task: tuple[int, np.random.SeedSequence]) -> dict[str, np.ndarray]:
    """Run i of the ensemble, an engine task (a worker loads the generated module from its path once)."""
    i, seq = task
    try:
        r = run_noisy(model_path, setup, seq)
    except NoisyRunError as exc:
        raise NoisyRunError(f"run {i} (seed SeedSequence({root_seed}).spawn({runs})[{i}]): {exc}") from None
    return {k: r[k] for k in SERIES}


def check_ensemble(name: str, setup: NoisySetup, runs, seed, workers) -> int | None:
    """Every check of an ensemble before a run starts (the setup, runs >= 1, seed >= 0, workers >= 0, memory
    for the stacked series); returns the number of workers asked for (None: every core)."""
    setup.check(name)
    if isinstance(runs, bool) or not (isinstance(runs, int | np.integer) and runs >= 1):
        raise UsageError(f"{name}: runs = {runs!r}: need an integer >= 1")
    checks.seed_value(name, seed, allow_none=False)
    if workers is not None and (isinstance(workers, bool) or not (isinstance(workers, int | np.integer) and workers >= 0)):
        raise UsageError(f"{name}: workers = {workers!r}: need an integer >= 0 (0 or 1: in-process)")
    per_run = 8.0 * setup.n_samples * (4 + 2 * len(setup.modes))
    checks.memory(name, 2 * runs * per_run + setup.run_bytes,
                  f"{runs} runs of {setup.n_samples:g} samples, kept and stacked")
    return None if workers is None else int(workers)


def run_ensemble(model: str | Path, setup: NoisySetup, runs: int, seed: int = 0, workers: int | None = None,
                 progress: bool | None = None, scheduler: str | None = None, engine: Engine | None = None) -> Ensemble:
    """``runs`` independent runs of ``setup``.

    Parameters
    ----------
    model : a generated granular module, its path or its name.
    setup : the run (:class:`~runtime.granular.run.NoisySetup`).
    runs : the number of runs; run i uses ``SeedSequence(seed).spawn(runs)[i]`` whatever the backend.
    seed : the root seed (an integer >= 0).
    workers : 0 or 1 in-process; K a LocalCluster of at most K processes; None every core.
    progress : a bar on stderr when it is a terminal (None: automatic).
    scheduler : the address of an existing Dask scheduler (``tcp://host:8786``) instead of a local cluster.
    engine : an open :class:`~runtime.core.engine.Engine` (several ensembles on one cluster).

    Returns
    -------
    Ensemble
        the series, stacked by run, with metadata (model, hashes, setup, seed rule, backend, version).
    """
    mod = stepper_for(model).model  # compile (or load from cache) once here, so local workers only load it
    name = mod.MODEL["name"]
    workers = check_ensemble(name, setup, runs, seed, workers)
    seeds = np.random.SeedSequence(seed).spawn(runs)
    task = partial(_run_one, str(Path(mod.__file__).resolve()), setup, seed, runs)
    start = time.perf_counter()
    own = engine is None
    engine = Engine(workers=workers, scheduler=scheduler) if own else engine
    try:
        results = engine.run(task, list(enumerate(seeds)), progress=progress, desc=f"{name} ensemble", unit="run")
        backend, n_workers = engine.backend, engine.n_workers
    except TaskError as exc:  # a run's own error (a collision...), with its run index, not the engine's wrapper
        if own:
            engine.close(fast=True)
        raise exc.exception from None
    except BaseException:
        if own:
            engine.close(fast=True)  # a failed or interrupted ensemble: stop the other runs now
        raise
    if own:
        engine.close()
    series = {k: np.stack([r[k] for r in results]) for k in SERIES}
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
        "workers": n_workers if backend == "local" else (1 if backend == "in-process" else None),
        "backend": backend,
        "runtime_version": __version__,
        "wall_seconds": time.perf_counter() - start,
    }
    return Ensemble(setup.sample_interval * np.arange(1, setup.n_samples + 1), series, metadata)
