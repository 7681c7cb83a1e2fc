"""The law family at run time: any car-following law x_n'' = F(h_n, dv_n, v_n, h_(n-1)) (issue 19).

:mod:`.stepper` (its part of the RK4 ring skeleton), :mod:`.frame` (the co-moving frame of the state,
the floor, RK4's rate), :mod:`.simulate` (problem, run, result, checkpoints); the exact lattice:
:mod:`.lattice` and :mod:`.travelling` (Newton travelling waves), :mod:`.jams` (a law's jams on one fixed ring,
followed in its control), :mod:`.eigen` (their eigenvalues),
:mod:`.stability_map` (the string-unstable headways over a parameter grid, on the engine).
"""

from __future__ import annotations

from ..core.results import Result
from .jams import jam_branch
from .simulate import describe, resume, simulate
from .stability_map import stability_map
from .stepper import stepper_for
from .travelling import travelling_wave

__all__ = ["Result", "describe", "jam_branch", "resume", "simulate", "stability_map", "stepper_for", "travelling_wave"]
