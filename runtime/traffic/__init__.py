"""The traffic family at run time: RK4 on the ring (eq. rOV2), travelling waves, validation.

:mod:`.stepper` (its part of the RK4 ring skeleton), :mod:`.initial` (initial profiles), :mod:`.simulate`
(problem, run, result, checkpoints), :mod:`.travelling` (the exact lattice travelling wave),
:mod:`.steady` (steady-state test), :mod:`.validate` (theory against simulation).
"""

from __future__ import annotations

from ..core.results import Result
from .simulate import SimulationError, describe, resume, simulate
from .stepper import stepper_for
from .travelling import TravellingWave, travelling_wave
from .validate import validate

__all__ = ["Result", "SimulationError", "TravellingWave", "describe", "resume", "simulate", "stepper_for", "travelling_wave",
           "validate"]
