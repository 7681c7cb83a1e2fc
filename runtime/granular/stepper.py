"""The granular family's stepper: noisy RK4 with a fixed step on the ring of eq. (1d_powder), compiled.

The scheme is the shared RK4 ring skeleton (:mod:`runtime.core.rk4`) with this family's part,
the template ``stepper.py.in`` beside this file: the state is the headways ``h`` and
``v = dh/dt``, the model pass evaluates U~ at the bonds and phi' at the sites (one tanh per
particle through ``site_tanh`` when the model allows), the noise of a step is drawn at its start
(uniform noise from numpy's PCG64 stream in four lanes, :mod:`runtime.core.pcg_lanes`), the
centre of mass rides along as the skeleton's auxiliary pair, and a sample records the
observables of :mod:`runtime.granular.run`.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np

from ..core.aligned import aligned_rows
from ..core.loader import load_generated
from ..core.rk4 import CORE_ROWS, RingStepper, compile_stepper
from ..families import require

TEMPLATE = Path(__file__).parent / "stepper.py.in"


class Stepper(RingStepper):
    """A granular model's generated module and its compiled noisy RK4 stepper."""

    FAMILY_ROWS = 5  # U~ at the bonds, phi' at the sites, the noise, observation scratch, the tanh values

    def advance_steps(self, h: np.ndarray, v: np.ndarray, state: np.ndarray, zeta: float, T: float, dt: float,
                      n_steps: int, first_step: int, steps_per_sample: int, rng: np.random.Generator,
                      lanes: np.ndarray, amplitude: float, gaussian: bool, conserve: bool, work: np.ndarray,
                      modes: np.ndarray, width: float, rho: np.ndarray, mean_h: np.ndarray, rho_modes: np.ndarray,
                      detector: np.ndarray, x_store: np.ndarray) -> tuple[int, int, int]:
        """Noisy RK4 for n_steps steps in place, continuing a run at its step first_step.

        Parameters
        ----------
        h, v : numpy.ndarray
            Headways and their velocities (finite on entry), updated in place.
        state : numpy.ndarray
            [X_cm, V_cm], updated in place.
        zeta, T, dt : float
            Drag, temperature, time step.
        n_steps, first_step, steps_per_sample : int
            Steps of this call, the run's step it starts from, steps per sample.
        rng : numpy.random.Generator
            The run's generator (Gaussian noise, or uniform noise without lanes).
        lanes : numpy.ndarray
            rng's state as PCG64 lanes (:func:`~runtime.core.pcg_lanes.pcg64_lanes`, advanced in place;
            write it back with restore_pcg64), or empty.
        amplitude, gaussian, conserve
            Noise X (uniform in [-X, X), or Gaussian of variance X^2/3), and whether its particle mean is removed.
        work : numpy.ndarray
            :func:`new_workspace` of len(h).
        modes, width
            Density modes (ascending positive integers) and the detector's width.
        rho, mean_h, rho_modes, detector, x_store : numpy.ndarray
            The whole run's observables: sample k goes to index k.

        Returns
        -------
        (status, step, particle)
            status 0 ok, 1 a non-finite value, 2 a headway <= 0, at this call's step ``step``.
        """
        self.check_call(h, v, work, n_steps, first_step, steps_per_sample,
                        {"rho": rho, "mean_h": mean_h, "rho_modes": rho_modes, "detector": detector, "x_store": x_store})
        return self.compiled.advance_steps(h, v, state, 0.0, (float(zeta), float(T)), float(dt), int(n_steps),
                                           int(first_step), int(steps_per_sample), work, self.params,
                                           (rng, lanes, float(amplitude), bool(gaussian), bool(conserve)),
                                           (modes, float(width), rho, mean_h, rho_modes, detector, x_store))


def stepper_for(model: str | Path | ModuleType) -> Stepper:
    """The noisy stepper of a generated granular module (a plain or a bound one; compiled once per file).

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
    return compile_stepper(Stepper, "granular", TEMPLATE, mod, "hn_noisy")


def check_family(mod: ModuleType) -> None:
    """Refuse a module of another family, pointing at the commands that run it (:func:`runtime.families.require`)."""
    require(mod, "spectrum", "the noisy simulation (eq. 1d_powder, U and phi)")


WORK_ROWS = CORE_ROWS + Stepper.FAMILY_ROWS  # the skeleton's rows and the family's


def new_workspace(n: int) -> np.ndarray:
    """Scratch space for the noisy stepper, as 64-byte aligned rows (:func:`runtime.core.aligned.aligned_rows`)."""
    return aligned_rows(WORK_ROWS, n)
