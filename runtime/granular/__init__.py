"""The granular family at run time: noisy RK4 (eq. 1d_powder), ensembles, the section-4 study.

:mod:`.stepper` (its part of the RK4 ring skeleton), :mod:`.run` (one run: setup, observables,
checkpoints), :mod:`.ensemble` (seeded parallel ensembles), :mod:`.theory` (the linear relaxation
theory of eqs. form, h(u)), :mod:`.validate` (the section-4 study against the paper's f^(-4/3)).
"""

from __future__ import annotations

from .ensemble import Ensemble, EnsembleError, load_ensemble, run_ensemble, setup_of
from .run import NoisyRunError, NoisySetup, describe, resume, run_noisy
from .stepper import stepper_for
from .validate import validate

__all__ = ["Ensemble", "EnsembleError", "NoisyRunError", "NoisySetup", "describe", "load_ensemble", "resume", "run_ensemble",
           "run_noisy", "setup_of", "stepper_for", "validate"]
