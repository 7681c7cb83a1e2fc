"""The law family's stepper: classical RK4 with a fixed step for any car-following law, compiled.

x_n'' = F(h_n, dv_n, v_n, h_(n-1)) on a ring of N cars and length L = N h, with h_n = x_(n+1) - x_n,
dv_n = v_(n+1) - v_n and h_(n-1) = x_n - x_(n-1) (issue 19; the paper's eq. rOV2 is the law
F = a (U(h) V(h_back) - v)). The scheme is the shared RK4 ring skeleton (:mod:`runtime.core.rk4`)
with this family's part, the template ``stepper.py.in`` beside this file. The state is each car's
displacement xi_n from the uniform motion x_n = n h + u0 t (u0 = V_e(h), the generated
``equilibrium_speed``) and its velocity w_n = v_n - u0: the numbers stay of the size of the
perturbation instead of growing with the distance driven (positions of 10^5 m would leave 10^-11 m
of headway resolution), and the ring's wrap-around (car N-1 follows car 0 at x_0 + L) is exact.
The stage and update passes evaluate the generated ``acceleration`` once per car per stage at the
stage positions and velocities (the skeleton's ``slope`` hook, which sees the stage positions, and
``next_velocity``, which hands it each car's stage velocity): one pass per stage, with no pass of
the law's own; the health check after each step refuses a headway at or below the law's floor (its
minimum headway where the model has one, else 0) as a collision and names the car. Optional
noise: a uniform (or Gaussian) acceleration per car, drawn once per step from the run's numpy
Generator and held for the four stages, as in the granular family.
"""

from __future__ import annotations

import re
from pathlib import Path
from types import ModuleType

import numpy as np

from ..core.aligned import aligned_rows
from ..core.errors import UsageError
from ..core.loader import load_generated
from ..core.rk4 import CORE_ROWS, RingStepper, compile_stepper
from ..families import require

TEMPLATE = Path(__file__).parent / "stepper.py.in"


class Stepper(RingStepper):
    """A law's generated module and its compiled RK4 stepper."""

    FAMILY_ROWS = 3  # the stage velocities, the stage positions behind (a law with h_back), the noise
    GHOST = 1  # the stage positions and velocities have a column for car 0's values (stepper.py.in)

    @classmethod
    def family_fields(cls, mod: ModuleType) -> dict[str, str]:
        """USES_BACK of the template: whether F reads h_back (:func:`uses_back`)."""
        return {"uses_back": repr(uses_back(mod))}

    def advance_steps(self, x: np.ndarray, v: np.ndarray, h: float, u0: float, floor: float, dt: float, n_steps: int,
                      first_step: int, steps_per_sample: int, work: np.ndarray, h_max: np.ndarray, h_min: np.ndarray,
                      v_mean: np.ndarray, rng: np.random.Generator | None = None, amplitude: float = 0.0,
                      gaussian: bool = False, v_min: np.ndarray | None = None) -> tuple[int, int, int]:
        """RK4 for n_steps steps of (x, v) in place, continuing a run at its step first_step.

        Parameters
        ----------
        x, v : numpy.ndarray
            Displacements xi_n from the uniform motion n h + u0 t and velocities w_n = v_n - u0 (finite on
            entry), updated in place.
        h, u0, floor : float
            Mean headway, the reference speed (V_e(h)), the headway at or below which a car has collided.
        dt : float
            Time step.
        n_steps, first_step, steps_per_sample : int
            Steps of this call, the run's step it starts from, steps per sample.
        work : numpy.ndarray
            :func:`new_workspace` of len(x).
        h_max, h_min, v_mean : numpy.ndarray
            The whole run's headway extremes and mean speed: sample k (after step (k + 1) steps_per_sample
            of the run) goes to index k, so a call may begin and end inside a sample.
        rng, amplitude, gaussian
            The noise: uniform on [-amplitude, amplitude) per car and step (Gaussian of variance
            amplitude^2 / 3 with gaussian), drawn from rng; amplitude 0: none.
        v_min : numpy.ndarray, optional
            The lowest speed of a car per sample, as h_max (a law such as the IDM lets cars reverse); none kept
            without it.

        Returns
        -------
        (status, step, car)
            status 0 ok, 1 a non-finite value, 2 a collision (a headway at or below floor), at this call's
            step ``step`` and car ``car`` (the follower of the collided gap); x and v as after that step.
        """
        v_min = np.empty_like(h_max) if v_min is None else v_min
        self.check_call(x, v, work, n_steps, first_step, steps_per_sample,
                        {"h_max": h_max, "h_min": h_min, "v_mean": v_mean, "v_min": v_min})
        frame = np.array([h, u0, floor], dtype=np.float64)
        coef = (float(h), float(u0), *(float(p) for p in self.params))  # by value: in registers in the passes
        if amplitude != 0.0 and rng is None:
            raise UsageError(f"law stepper ({self.model.MODEL.get('name')}): noise amplitude {amplitude!r} needs a "
                             "numpy Generator rng")
        forcing = (None if amplitude == 0.0 else rng, float(amplitude), bool(gaussian))
        return self.compiled.advance_steps(x, v, np.zeros(2), frame, coef, float(dt), int(n_steps), int(first_step),
                                           int(steps_per_sample), work, self.params, forcing,
                                           (h_max, h_min, v_mean, frame, None if amplitude == 0.0 else True, v_min))


def stepper_for(model: str | Path | ModuleType) -> Stepper:
    """The RK4 stepper of a generated law module (a plain or a bound one; compiled once per file).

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
    return compile_stepper(Stepper, "law", TEMPLATE, mod, "hn_law")


def check_family(mod: ModuleType, command: str | None = None, extra: tuple[str, ...] = ()) -> None:
    """Refuse a module of another family (:func:`runtime.families.require`), or one that lacks names of the
    family's contract (:data:`runtime.families.CONTRACT`, plus ``extra``: e.g. :data:`runtime.families.LAW_ANALYSIS`
    for the analysis commands). ``command`` is the refusing command (default: simulate, the law stepper's)."""
    from ..families import missing_names

    what = f"{command} (a law x_n'' = F(h, dv, v, h_back))" if command else "simulate (a law x_n'' = F(h, dv, v, h_back))"
    entry = require(mod, command or "simulate", what)
    if entry.package != __package__:  # another family that the command runs (the U, V lattice): its own code
        raise UsageError(f"{mod.MODEL.get('name')}: a {entry.name} model, not a law ({command or 'the law stepper'} "
                         "takes a generated law module, x_n'' = F(h, dv, v, h_back))")
    missing = missing_names(mod, extra)
    if missing:
        raise UsageError(f"{mod.MODEL.get('name')}: {command or 'the law stepper'} needs {', '.join(missing)}, which "
                         "the generated law module lacks (regenerate it with python -m derive)")


WORK_ROWS = CORE_ROWS + Stepper.FAMILY_ROWS  # the skeleton's rows and the family's


def new_workspace(n: int) -> np.ndarray:
    """Scratch space for the stepper (allocated once per run), as 64-byte aligned rows of n + 1 columns (the
    ghost column of the stage positions and velocities)."""
    return aligned_rows(WORK_ROWS, n + Stepper.GHOST)


_H_BACK = re.compile(r"\bh_back\b")


def uses_back(mod: ModuleType) -> bool:
    """Whether the law's F reads h_back: from F's text in MODEL["functions"]["F"] (derive writes it); True where
    the module does not say (the stepper then keeps the positions behind, which is right for every law)."""
    text = mod.MODEL.get("functions", {}).get("F")
    return True if not isinstance(text, str) else bool(_H_BACK.search(text))
