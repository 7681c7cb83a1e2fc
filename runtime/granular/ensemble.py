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
from functools import partial
from pathlib import Path

import numpy as np

from ..core import inputs
from ..core.bound import bind
from ..core.engine import Engine, TaskError
from ..core.errors import UsageError
from ..core.loader import load_generated
from ..core.results import Result
from ..core.runs import model_parameters, result_metadata
from .run import SERIES, NoisyRunError, NoisySetup, run_noisy
from .stepper import stepper_for

#: An ensemble is a :class:`~runtime.core.results.Result` whose series are stacked by run: shape (runs, samples)
#: (modes: (runs, samples, len(setup.modes))), with the sample times ``t``.
Ensemble = Result


class EnsembleError(UsageError):
    """An unreadable ensemble file."""


def load_ensemble(path: str | Path) -> Result:
    """An ensemble written by ``run_ensemble(...).save(path)``.

    Parameters
    ----------
    path : str or Path
        The .npz.

    Returns
    -------
    Result
        Its arrays (``t`` and the series, stacked by run) and metadata.

    Raises
    ------
    EnsembleError
        The file is not one.
    """
    return Result.load(path, ("t", *SERIES), what="readable ensemble file", error=EnsembleError)


def setup_of(result: Result) -> NoisySetup:
    """The setup a noisy run or an ensemble was made with (from its metadata)."""
    return NoisySetup.from_dict(result.metadata["setup"])


def _run_one(model_path: str, values: dict[str, float], setup: NoisySetup, root_seed: int, runs: int,
             task: tuple[int, np.random.SeedSequence]) -> dict[str, np.ndarray]:
    """Run i of the ensemble, an engine task (a worker loads the generated module from its path once, and
    binds it to the ensemble's parameter values)."""
    i, seq = task
    mod = load_generated(model_path)
    if values:
        mod = bind(mod, values)
    try:
        r = run_noisy(mod, setup, seq)
    except NoisyRunError as exc:
        raise NoisyRunError(f"run {i} (seed SeedSequence({root_seed}).spawn({runs})[{i}]): {exc}") from None
    return {k: r[k] for k in SERIES}


def check_ensemble(name: str, setup: NoisySetup, runs, seed, workers) -> int | None:
    """Every check of an ensemble before a run starts (the setup, runs >= 1, seed >= 0, workers >= 0, memory
    for the stacked series); returns the number of workers asked for (None: every core)."""
    setup.check(name)
    inputs.integer(name, "runs", runs, 1)
    inputs.seed_value(name, seed, allow_none=False)
    workers = inputs.engine_backend(name, workers)
    per_run = 8.0 * setup.n_samples * (4 + 2 * len(setup.modes))
    inputs.memory(name, 2 * runs * per_run + setup.run_bytes,
                  f"{runs} runs of {setup.n_samples:g} samples, kept and stacked")
    return workers


def run_ensemble(model: str | Path, setup: NoisySetup, runs: int, seed: int = 0, workers: int | None = None,
                 progress: bool | None = None, scheduler: str | None = None, engine: Engine | None = None) -> Result:
    """``runs`` independent runs of ``setup``.

    Parameters
    ----------
    model : module, str or Path
        A generated granular module (plain, or bound to parameter values: the workers bind it the same
        way), its path or its name.
    setup : NoisySetup
        The run (:class:`~runtime.granular.run.NoisySetup`).
    runs : int
        The number of runs; run i uses ``SeedSequence(seed).spawn(runs)[i]`` whatever the backend.
    seed : int
        The root seed (an integer >= 0).
    workers : int, optional
        0 or 1 in-process; K a LocalCluster of at most K processes; None every core.
    progress : bool, optional
        A bar on stderr when it is a terminal (None: automatic).
    scheduler : str, optional
        The address of an existing Dask scheduler (``tcp://host:8786``) instead of a local cluster.
    engine : Engine, optional
        An open :class:`~runtime.core.engine.Engine` (several ensembles on one cluster).

    Returns
    -------
    Result
        The series, stacked by run, and ``t``; metadata: model, hashes, parameter values, setup, seed rule,
        backend, version.
    """
    mod = stepper_for(model).model  # compile (or load from cache) once here, so local workers only load it
    name = mod.MODEL["name"]
    workers = check_ensemble(name, setup, runs, seed, workers)
    seeds = np.random.SeedSequence(seed).spawn(runs)
    task = partial(_run_one, str(Path(mod.__file__).resolve()), model_parameters(mod), setup, seed, runs)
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
        **result_metadata(mod, "ensemble"),
        "setup": setup.as_dict(),
        "T": float(mod.T_C * (1 - setup.mu)),
        "noise_intensity": setup.noise_intensity,
        "runs": runs,
        "seed": seed,
        "seeding": "run i uses numpy PCG64(SeedSequence(seed).spawn(runs)[i])",
        "workers": n_workers if backend == "local" else (1 if backend == "in-process" else None),
        "backend": backend,
        "wall_seconds": time.perf_counter() - start,
    }
    return Result({"t": setup.sample_interval * np.arange(1, setup.n_samples + 1), **series}, metadata)
