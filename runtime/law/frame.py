"""The law stepper's frame: displacements from the uniform motion, headways, the floor and the fastest rate.

A ring of N cars with mean headway h (length L = N h) in uniform flow moves as x_n = n h + u0 t
with u0 = V_e(h). The stepper's state is the displacement xi_n = x_n - n h - u0 t and the velocity
w_n = v_n - u0, so the headway of car n is h + xi_(n+1) - xi_n for every car, car N-1 included
(its leader is car 0 one ring length ahead: x_0 + L - x_(N-1) = h + xi_0 - xi_(N-1)).
"""

from __future__ import annotations

import math

import numpy as np

from ..core.bound import kernel

#: Wavenumbers at which the uniform flow's linear rates are evaluated for RK4's step limit.
_THETAS = np.linspace(0.0, np.pi, 65)


def headways(x: np.ndarray, h: float) -> np.ndarray:
    """h_n = h + xi_(n+1) - xi_n on the ring."""
    return h + (np.roll(x, -1) - x)


def to_frame(gaps: np.ndarray, speeds: np.ndarray, h: float, u0: float) -> tuple[np.ndarray, np.ndarray]:
    """(xi, w) of a state given as headways (mean h) and speeds: xi_(n+1) = xi_n + h_n - h, mean removed
    (a common shift of every car, which changes no headway)."""
    x = np.concatenate([[0.0], np.cumsum(gaps[:-1] - h)])
    return x - x.mean(), speeds - u0


def law_floor(mod) -> float:
    """The headway at or below which a car has collided: the law's minimum headway (``H_MIN`` of the
    generated module, where F is defined only above it, e.g. the IDM's vehicle length l) or 0."""
    floor = getattr(mod, "H_MIN", None)
    return 0.0 if floor is None else float(floor)


def control_side(mod) -> int:
    """CONTROL_SIDE of a law module: +1 where it destabilises as its control decreases, -1 as it grows. A module
    generated before CONTROL_SIDE existed: the side where long waves grow at its critical point (the generated
    growth_rate at theta = 1e-2, h = H_C, control CONTROL_C (1 -+ 1e-2)), +1 where that does not tell (or the module
    has no growth_rate)."""
    side = getattr(mod, "CONTROL_SIDE", None)
    if side is not None:
        return int(side)
    from .lattice import law_values

    plain = getattr(mod, "__plain_module__", mod)
    c_c = float(getattr(mod, "CONTROL_C", math.nan))
    if not math.isfinite(c_c) or not hasattr(plain, "growth_rate"):
        return 1

    def growth(c: float) -> float:
        return float(np.real(plain.growth_rate(1e-2, float(mod.H_C), *law_values(mod, **{plain.CONTROL: c}))))

    return -1 if (growth(c_c * 1.01) > 0 and not growth(c_c * 0.99) > 0) else 1


def control_at(mod, eps: float) -> float:
    """The control value eps away from the critical point, into the unstable side: CONTROL_C (1 - CONTROL_SIDE eps^2)
    (:func:`control_side`)."""
    return float(mod.CONTROL_C) * (1.0 - float(control_side(mod)) * eps * eps)


def linear_rate(mod, h: float, u0: float) -> float:
    """max |lambda| over the ring's modes of the uniform flow linearised at (h, u0): xi_n ~ exp(i n theta +
    lambda t) gives lambda^2 = F_h (e^(i theta) - 1) + F_hb (1 - e^(-i theta)) + lambda [F_v + F_dv
    (e^(i theta) - 1)] (the generated acceleration_slopes); RK4 needs |lambda| dt within its stability limit."""
    f_h, f_dv, f_v, f_hb = (float(s) for s in kernel(mod, "acceleration_slopes")(h, 0.0, u0, h))
    z = np.exp(1j * _THETAS)
    with np.errstate(all="ignore"):  # slopes of 1e300 (a parameter so large): an infinite rate, refused by the caller
        b = f_v + f_dv * (z - 1.0)
        c = f_h * (z - 1.0) + f_hb * (1.0 - 1.0 / z)
        root = np.sqrt(b * b + 4.0 * c)
        rate = float(np.max(np.maximum(np.abs(0.5 * (b + root)), np.abs(0.5 * (b - root)))))
    return rate if math.isfinite(rate) else math.inf
