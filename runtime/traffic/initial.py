"""Initial headway profiles r_n (deviations from the mean headway h) and velocities.

Every profile is returned with its mean removed, so that sum_n r_n = 0 and the mean
headway is exactly h (to rounding). The paper's profile (section 3.3) does not sum to zero
for every N: we subtract its mean, which shifts all headways by the same small amount and
leaves its shape unchanged. RK4 preserves the linear invariant sum_n r_n, and sum_n v_n = 0
is preserved as well (sum_n dv_n = -a sum_n v_n).
"""

from __future__ import annotations

import numpy as np


def _centered(r: np.ndarray) -> np.ndarray:
    return r - r.mean()


def paper_profile(n_cars: int) -> np.ndarray:
    """The paper's exact profile (section 3.3), for reproducing its runs of its own model:
    r_n = 18.7/N (tanh(n - N/4) - tanh(n - 3N/4) - 1), n = 0..N-1, mean removed.

    Its numbers are in the paper's units (headway amplitude 18.7/N, kink width one car); for
    another model use :func:`kink_pair_profile`."""
    n = np.arange(n_cars, dtype=float)
    return _centered(18.7 / n_cars * (np.tanh(n - n_cars / 4) - np.tanh(n - 3 * n_cars / 4) - 1.0))


def kink_pair_profile(mod, eps: float, n_cars: int) -> np.ndarray:
    """A kink and an antikink in the model's own scales: the weakly nonlinear profile of eq.
    (scaling), r_n = eps A R(z), z = eps sqrt(6 gamma*) n, kink at car N/4 and antikink at 3N/4
    (the generated ``kink_headway``), mean removed. Its amplitude is eps A and its widths are
    the model's kink widths, whatever the units of the model, so one pair forms and relaxes."""
    n = np.arange(n_cars, dtype=float)
    h = np.array([mod.kink_headway(k, eps, n_cars / 4, 3 * n_cars / 4) for k in n])
    return _centered(h - mod.H_C)


def uniform_profile(n_cars: int, rng: np.random.Generator, amplitude: float = 1e-3) -> np.ndarray:
    """The uniform flow with a small seeded Gaussian perturbation of standard deviation amplitude."""
    return _centered(amplitude * rng.standard_normal(n_cars))


def rescaled_profile(r: np.ndarray, v: np.ndarray, eps_from: float, eps_to: float, n_cars: int
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Continuation (eq. scaling): a converged profile at eps_from, rescaled to eps_to on n_cars.

    Amplitudes scale with eps (r ~ eps R), lengths with 1/eps (z = eps sqrt(6 gamma) n), and
    v = dr/dt ~ c0 dr/dn with eps^2; the profile is interpolated periodically onto the new ring.
    """
    old = len(r)
    x_old = np.arange(old + 1, dtype=float) / old
    x_new = np.arange(n_cars, dtype=float) / n_cars
    ratio = eps_to / eps_from
    r_new = np.interp(x_new, x_old, np.append(r, r[0])) * ratio
    v_new = np.interp(x_new, x_old, np.append(v, v[0])) * ratio**2
    return _centered(r_new), _centered(v_new)
