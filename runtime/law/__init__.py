"""The law family at run time: any car-following law x_n'' = F(h_n, dv_n, v_n, h_(n-1)) (issue 19).

:mod:`.stepper` (its part of the RK4 ring skeleton), :mod:`.frame` (the co-moving frame of the state,
the floor, RK4's rate), :mod:`.simulate` (problem, run, result, checkpoints).
"""

from __future__ import annotations

from ..core.results import Result
from .simulate import describe, resume, simulate
from .stepper import stepper_for

__all__ = ["Result", "describe", "resume", "simulate", "stepper_for"]
