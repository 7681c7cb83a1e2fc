"""The traffic family's stepper: classical RK4 with a fixed step on the ring of eq. (rOV2), compiled.

The scheme is the shared RK4 ring skeleton (:mod:`runtime.core.rk4`) with this family's part,
the template ``stepper.py.in`` beside this file: the state is ``r`` (headway deviations from
the mean h) and ``v = dr/dt``, the model pass evaluates ``site`` (U and V of one headway) once
per car per stage, and a sample records the headway extremes h + max r and h + min r. It is
rendered once per generated module and cached (:mod:`runtime.core.compile`); one Python call
advances a chunk of steps, and after every step the loop stops at the first non-finite value
or non-positive headway (a collision), reporting the step and the car.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np

from ..core.aligned import aligned_rows
from ..core.errors import UsageError
from ..core.loader import load_generated
from ..core.rk4 import CORE_ROWS, RingStepper, compile_stepper
from ..families import require

TEMPLATE = Path(__file__).parent / "stepper.py.in"
_NO_FORCING = ()


class Stepper(RingStepper):
    """A traffic model's generated module and its compiled RK4 stepper."""

    FAMILY_ROWS = 1  # the products g

    def advance_steps(self, r: np.ndarray, v: np.ndarray, a: float, h: float, dt: float, n_steps: int, first_step: int,
                      steps_per_sample: int, work: np.ndarray, h_max: np.ndarray, h_min: np.ndarray
                      ) -> tuple[int, int, int]:
        """RK4 for n_steps steps of (r, v) in place, continuing a run at its step first_step.

        Parameters
        ----------
        r, v : numpy.ndarray
            Headway deviations and their velocities (finite on entry), updated in place.
        a, h, dt : float
            Drag, mean headway, time step.
        n_steps, first_step, steps_per_sample : int
            Steps of this call, the run's step it starts from, steps per sample.
        work : numpy.ndarray
            :func:`new_workspace` of len(r).
        h_max, h_min : numpy.ndarray
            The whole run's headway extremes: sample k (after step (k + 1) steps_per_sample of the
            run) goes to index k, so a call may begin and end inside a sample.

        Returns
        -------
        (status, step, car)
            status 0 ok, 1 a non-finite value, 2 a headway <= 0 (collision), at this call's step
            ``step`` and car ``car``; r and v are left as after that step.
        """
        self.check_call(r, v, work, n_steps, first_step, steps_per_sample, {"h_max": h_max, "h_min": h_min})
        return self.compiled.advance_steps(r, v, np.zeros(2), float(h), (float(a),), float(dt), int(n_steps),
                                           int(first_step), int(steps_per_sample), work, self.params, _NO_FORCING,
                                           (h_max, h_min))

    def advance(self, r: np.ndarray, v: np.ndarray, a: float, h: float, dt: float, n_samples: int,
                steps_per_sample: int, work: np.ndarray, h_max: np.ndarray, h_min: np.ndarray) -> tuple[int, int, int]:
        """:meth:`advance_steps` for n_samples whole samples from the start of a run."""
        return self.advance_steps(r, v, a, h, dt, n_samples * steps_per_sample, 0, steps_per_sample, work, h_max, h_min)


def stepper_for(model: str | Path | ModuleType) -> Stepper:
    """The RK4 stepper of a generated traffic module (a plain or a bound one; compiled once per file).

    Parameters
    ----------
    model : str, Path or module
        A generated module, its path or its name.

    Returns
    -------
    Stepper
        The module, the compiled code and the module's parameter values.
    """
    mod = load_generated(model)
    check_family(mod)
    return compile_stepper(Stepper, "traffic", TEMPLATE, mod, "hn_rk4")


def check_family(mod: ModuleType) -> None:
    """Refuse a module of another family, pointing at the commands that run it (:func:`runtime.families.require`)."""
    entry = require(mod, "simulate", "simulate (the traffic lattice, eq. rOV2)")
    if entry.package != __package__:  # another family that simulate runs (a law): its own simulate, not this one
        raise UsageError(f"{mod.MODEL.get('name')} is a {entry.name} model: runtime.traffic integrates eq. rOV2 only; "
                         f"runtime.simulate and `python -m runtime simulate` run {entry.equation} with "
                         f"{entry.package}.simulate")


WORK_ROWS = CORE_ROWS + Stepper.FAMILY_ROWS  # the skeleton's rows and the family's


def new_workspace(n: int) -> np.ndarray:
    """Scratch space for the stepper (allocated once per run, never inside the loop): 64-byte aligned rows
    (:func:`runtime.core.aligned.aligned_rows`)."""
    return aligned_rows(WORK_ROWS, n)
