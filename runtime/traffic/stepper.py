"""The traffic family's stepper: classical RK4 with a fixed step, the whole time loop compiled.

The scheme is the template ``stepper.py.in`` beside this file, rendered once per generated
module with that model's ``site`` kernel (U and V of one headway) as a global and cached
(:mod:`runtime.core.compile`); one Python call advances a chunk of steps.

The loop advances ``r`` (headway deviations from the mean h) and ``v = dr/dt`` in place,
records the headway extremes h + max r and h + min r every ``steps_per_sample`` steps, and
after every step stops at the first non-finite value or non-positive headway (a
collision), reporting the step and the car.

Why the stepper applies eq. (rOV2) itself (through ``site``) rather than calling the
generated ``rhs`` four times per step: dr/dt = v, so RK4's position slopes are the stage
velocities v + c k, which need not be stored; each stage is then one pass evaluating the
model (the only expensive part: a tanh per car) and one cheap pass that forms the
accelerations and the next stage's headways, and the update and the blow-up check ride
on the fourth stage's cheap pass. Against ``rhs`` plus separate stage updates that
is about half the loads and stores. The arithmetic is the textbook scheme's, operation
for operation up to fused multiply-adds (the tests compare it with RK4 on
``rhs_reference``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from ..core.compile import compiled_template
from ..core.errors import UsageError
from ..core.loader import load_generated

TEMPLATE = (Path(__file__).parent / "stepper.py.in").read_text(encoding="utf-8")
WORK_ROWS = 5  # rows of the scratch array: headways y, products g, slopes k1, k2, k3


@dataclass(frozen=True)
class Stepper:
    """A model's generated module and its compiled RK4 stepper."""

    model: ModuleType
    advance: object  # the numba dispatcher of the template's advance (whole samples)
    advance_steps: object  # ... and of advance_steps (any number of steps, from any step of a run)


def stepper_for(model: str | Path | ModuleType) -> Stepper:
    """The RK4 stepper of a generated traffic module (written and imported once per process)."""
    mod = load_generated(model)
    check_family(mod)
    compiled = compiled_template(TEMPLATE, mod, "hn_rk4")
    return Stepper(mod, compiled.advance, compiled.advance_steps)


def check_family(mod: ModuleType) -> None:
    """Refuse a module of another family, pointing at the command that runs it."""
    family = mod.MODEL.get("family")
    if family != "traffic":
        name = mod.MODEL.get("name")
        raise UsageError(f"{name} is a {family} model, not a traffic model: simulate integrates the traffic lattice "
                         f"(eq. rOV2); run a {family} model with `python -m runtime spectrum {name}` "
                         f"(or `python -m runtime validate {name}`)")


def new_workspace(n: int) -> np.ndarray:
    """Scratch space for :func:`advance` (allocated once per run, never inside the loop)."""
    return np.empty((WORK_ROWS, n))
