"""The granular family at run time: noisy RK4 (eq. 1d_powder), ensembles, the section-4 study.

:mod:`.stepper` (the compiled noisy RK4 loop), :mod:`.run` (one run: setup and observables),
:mod:`.ensemble` (seeded parallel ensembles), :mod:`.theory` (the linear relaxation theory of
eqs. form, h(u)), :mod:`.validate` (the section-4 study against the paper's f^(-4/3)).
"""

from __future__ import annotations

from .ensemble import Ensemble, EnsembleError, run_ensemble
from .run import NoisyRunError, NoisySetup, run_noisy
from .validate import validate

__all__ = ["Ensemble", "EnsembleError", "NoisyRunError", "NoisySetup", "run_ensemble", "run_noisy", "validate"]
