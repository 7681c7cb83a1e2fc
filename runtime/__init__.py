"""Simulation and validation of generated models; imports no sympy.

The public API (imported on first use, so ``python -m runtime`` starts fast):

* :func:`load_generated` (:mod:`runtime.core.loader`): import a generated module (checked first);
* :class:`UsageError` (every input check raises one; a ValueError) and :class:`Interrupted`
  (SIGINT/SIGTERM under the command line) (:mod:`runtime.core.errors`);
* traffic (:mod:`runtime.traffic`): :func:`simulate`, :func:`resume`, :class:`Result`,
  :class:`SimulationError`, :func:`travelling_wave`, :class:`TravellingWave`;
* granular (:mod:`runtime.granular`): :class:`NoisySetup`, :func:`run_noisy`,
  :class:`NoisyRunError`, :func:`run_ensemble`, :class:`Ensemble`;
* both: :func:`validate` (looks the family up in :mod:`runtime.families`);
* :func:`ensemble_periodogram`, :func:`fit_exponent` (:mod:`runtime.analysis.spectrum`).

Layout: ``core/`` (shared), ``traffic/`` and ``granular/`` (the same role under the same
file name: ``stepper``, ``validate``), ``analysis/``.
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
    "UsageError": "runtime.core.errors",
    "Interrupted": "runtime.core.errors",
    "simulate": "runtime.traffic.simulate",
    "resume": "runtime.traffic.simulate",
    "Result": "runtime.traffic.simulate",
    "SimulationError": "runtime.traffic.simulate",
    "travelling_wave": "runtime.traffic.travelling",
    "TravellingWave": "runtime.traffic.travelling",
    "NoisySetup": "runtime.granular.run",
    "run_noisy": "runtime.granular.run",
    "NoisyRunError": "runtime.granular.run",
    "run_ensemble": "runtime.granular.ensemble",
    "Ensemble": "runtime.granular.ensemble",
    "ensemble_periodogram": "runtime.analysis.spectrum",
    "fit_exponent": "runtime.analysis.spectrum",
}

__all__ = [*_API, "validate"]


def validate(model, quick: bool = False, out=None, progress: bool = False, runs: int | None = None,
             workers: int | None = None, force: bool = False, scheduler: str | None = None):
    """Validate a generated model (module, path or name) with its family's validator; returns the report path.

    The output folder must be empty or hold a record of the same model and mode, unless force."""
    from .core.loader import load_generated
    from .families import family_of

    mod = load_generated(model)
    return family_of(mod).validate(mod, quick=quick, out=out, progress=progress, runs=runs, workers=workers,
                                   force=force, scheduler=scheduler)


def __getattr__(name: str):
    if name in _API:
        return getattr(import_module(_API[name]), name)
    raise AttributeError(f"module 'runtime' has no attribute {name!r}")
