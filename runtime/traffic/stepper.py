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

Subnormal numbers. The headway of a stage is formed as h + r, rounded to the spacing of h
(2.2e-16 at h ~ 1.6), so in a relaxed plateau neighbouring cars soon have bit-identical
headways; then g_(i+1) - g_i is exactly 0, dv_i/dt = -a v_i, and v, its slopes k and the
stage velocities decay by ~e^(-a) per unit time, through 2.2e-308 into subnormal numbers, on
which x86 arithmetic is many times slower (4096 cars at eps = 1/16 from the paper's profile:
half the velocities subnormal by t = 2000, a step 10-15x slower). r does not decay with them: it
only moves by the vanishing velocities and stops at its plateau value. So the update pass sets
v to 0 below TINY = 1e-250 (a compare and a blend). From |v| >= TINY or 0, every value of the
next step is 0 or above TINY dt 2^-53 / 6 ~ 1e-270, never subnormal; differences of the O(1)
headways and products are multiples of 2^-53 or more, never subnormal either. The flushed
values are 250 orders of magnitude below any physical scale, and the results do not depend on
the machine's floating-point mode (the alternative, the FTZ/DAZ bits of MXCSR set around the
call, is x86-only and changes the arithmetic of the whole thread).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from ..core.aligned import aligned_rows
from ..core.compile import compiled_template
from ..core.errors import UsageError
from ..core.loader import load_generated

TEMPLATE = (Path(__file__).parent / "stepper.py.in").read_text(encoding="utf-8")
WORK_ROWS = 7  # rows of the scratch array: headways y, products g, slopes k1, k2, k3, and r and v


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
    """Scratch space for the stepper (allocated once per run, never inside the loop): 64-byte aligned rows
    (:func:`runtime.core.aligned.aligned_rows`)."""
    return aligned_rows(WORK_ROWS, n)
