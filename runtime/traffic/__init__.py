"""The traffic family at run time: RK4 on the ring (eq. rOV2), travelling waves, validation.

:mod:`.stepper` (the compiled RK4 loop), :mod:`.initial` (initial profiles), :mod:`.simulate`
(problem, run, result, checkpoints), :mod:`.travelling` (the exact lattice travelling wave),
:mod:`.steady` (steady-state test), :mod:`.validate` (theory against simulation).
"""

from __future__ import annotations

from .simulate import Result, SimulationError, resume, simulate
from .travelling import TravellingWave, travelling_wave
from .validate import validate

__all__ = ["Result", "SimulationError", "TravellingWave", "resume", "simulate", "travelling_wave", "validate"]
