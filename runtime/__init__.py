"""Simulation and validation of generated models; imports no sympy.

The public API (imported on first use, so ``python -m runtime`` starts fast):

* :func:`load_generated` (:mod:`runtime.core.loader`): import a generated module (checked first);
  :func:`bind` (:mod:`runtime.core.bound`): a parametric module at other parameter values;
* :class:`UsageError` (every input check raises one; a ValueError) and :class:`Interrupted`
  (SIGINT/SIGTERM under the command line) (:mod:`runtime.core.errors`);
* :class:`Result` (:mod:`runtime.core.results`): the one result type (arrays and metadata, one
  ``.npz`` reader and writer) of simulations, noisy runs and ensembles;
* traffic (:mod:`runtime.traffic`) and any acceleration law (:mod:`runtime.law`): :func:`simulate`
  (the module's family's), :class:`SimulationError`;
  :func:`travelling_wave` (the module's family's: the exact lattice's jam at eps); traffic: :class:`TravellingWave`;
* granular (:mod:`runtime.granular`): :class:`NoisySetup`, :func:`run_noisy`,
  :class:`NoisyRunError`, :func:`run_ensemble`, :func:`load_ensemble` (``Ensemble`` is Result);
* both: :func:`resume` (a checkpoint of either family) and :func:`validate` (each looks the family
  up in :mod:`runtime.families`);
* :func:`ensemble_periodogram`, :func:`fit_exponent` (:mod:`runtime.analysis.spectrum`).

Layout: ``core/`` (shared: the RK4 ring skeleton, runs and checkpoints, results, loader,
engine, signals), ``traffic/`` and ``granular/`` (the same role under the same file name:
``stepper``, ``validate``), ``analysis/``.
"""

from __future__ import annotations

import os
from importlib import import_module

# One BLAS thread, as derive sets for itself. The engine runs one single-threaded worker process per
# core; a threaded BLAS in each oversubscribes the cores (measured: the phase diagram's LU-bound
# binodal tasks 3x slower on 2 workers), and the last bits of an LU depend on the thread count
# (measured: the phase-diagram record of gov_paper, 1 against 2 threads), so the same result on
# every backend and machine needs one thread everywhere. Set before numpy loads when the runtime is
# imported first (the command line), and always for the worker processes. A value the user exported wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

__version__ = "0.1.0"

_API = {
    "load_generated": "runtime.core.loader",
    "bind": "runtime.core.bound",
    "UsageError": "runtime.core.errors",
    "Interrupted": "runtime.core.errors",
    "Result": "runtime.core.results",
    "SimulationError": "runtime.traffic.simulate",
    "TravellingWave": "runtime.traffic.travelling",
    "NoisySetup": "runtime.granular.run",
    "run_noisy": "runtime.granular.run",
    "NoisyRunError": "runtime.granular.run",
    "run_ensemble": "runtime.granular.ensemble",
    "load_ensemble": "runtime.granular.ensemble",
    "Ensemble": "runtime.granular.ensemble",
    "ensemble_periodogram": "runtime.analysis.spectrum",
    "fit_exponent": "runtime.analysis.spectrum",
}

__all__ = [*_API, "resume", "simulate", "travelling_wave", "validate"]


def simulate(model, n_cars: int, **options):
    """Simulate a generated model on the ring with its family's simulate (looked up in :mod:`runtime.families`).

    Parameters
    ----------
    model : module, str or Path
        A generated traffic module (eq. rOV2: :func:`runtime.traffic.simulate`) or law module (any
        x_n'' = F(h, dv, v, h_back): :func:`runtime.law.simulate`), plain or bound, its path or its name.
    n_cars : int
        Cars on the ring.
    **options
        The family's options, e.g. ``eps`` or ``a`` (traffic), ``h``, ``t_max``, ``init``, ``seed``.

    Returns
    -------
    Result
        The run (``t``, ``h_max``, ``h_min`` per sample, the final state, metadata).
    """
    from .core.loader import load_generated
    from .families import family_of

    mod = load_generated(model)
    run = getattr(family_of(mod), "simulate", None)
    if run is None:  # the traffic simulate refuses the module, naming the command that runs it
        from .traffic.simulate import simulate as run
    return run(mod, n_cars, **options)


def travelling_wave(model, eps: float, n_cars: int, **options):
    """The exact travelling wave (jam) at eps of a generated traffic or law module, by its family.

    Traffic: :func:`runtime.traffic.travelling.travelling_wave` at a = a_c (1 - eps^2), h = h_c; a law:
    :func:`runtime.law.travelling.travelling_wave` at control = CONTROL_C (1 - CONTROL_SIDE eps^2), h = H_C. Both give
    ``.amplitude`` ((h_max - h_min) / (2 eps)) and ``.v`` (the jam's backward speed, cars per unit time).
    """
    from .core.loader import load_generated
    from .families import in_family

    mod = load_generated(model)
    if in_family(mod, "law"):
        from .law.travelling import travelling_wave as solve
    else:
        from .traffic.travelling import travelling_wave as solve
    return solve(mod, eps, n_cars, **options)


def resume(checkpoint, progress: bool = False):
    """Continue a checkpoint of either family to its end (bitwise the result of an uninterrupted run).

    Parameters
    ----------
    checkpoint : str or Path
        A checkpoint written by :func:`simulate` or :func:`run_noisy` (its generated module unchanged).
    progress : bool
        A progress bar on stderr.

    Returns
    -------
    Result
        The run's result, as the function that started it returns it.
    """
    from .core.results import read_metadata
    from .families import checkpoint_family, family_named

    info = read_metadata(checkpoint) or {}
    return family_named(checkpoint_family(info), str(checkpoint)).resume(checkpoint, progress=progress)


def validate(model, quick: bool = False, out=None, progress: bool = False, force: bool = False, **options):
    """Validate a generated model with its family's validator (looked up in :mod:`runtime.families`).

    Parameters
    ----------
    model : module, str or Path
        A generated module, its path or its name.
    quick : bool
        The short validation (a minute or so) instead of the full one.
    out : str or Path, optional
        The record's folder (default validation/MODEL): empty, or holding a record of the same model
        and mode, unless force.
    progress : bool
        Progress bars on stderr.
    force : bool
        Replace a folder that holds something else.
    **options
        The family's own options (``RuntimeFamily.validate_options``; None means not given): granular
        models take runs, workers and scheduler (runs per case, local worker processes, or an existing
        Dask scheduler's address); an option the family has not is refused (UsageError).

    Returns
    -------
    Path
        The report (report.md in the record's folder).
    """
    from .core.loader import load_generated
    from .families import family_of, require, validate_options

    mod = load_generated(model)
    require(mod, "validate")  # a family without a validator (a law) is refused naming the commands that run it
    given = validate_options(mod, options)
    return family_of(mod).validate(mod, quick=quick, out=out, progress=progress, force=force, **given)


def __getattr__(name: str):
    if name in _API:
        return getattr(import_module(_API[name]), name)
    raise AttributeError(f"module 'runtime' has no attribute {name!r}")
