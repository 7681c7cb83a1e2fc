"""The KdV soliton of a law as the start of its exact travelling wave (:func:`runtime.law.travelling.theory_guess`).

A law whose reduction is KdV (``REDUCTION == "KdV"``) carries ``KDV`` (derive.law.reduction.kdv_coefficients):
at control = CONTROL_C (1 - control_side eps^2) and the critical headway the selected soliton is

    f(y) = eps^2 amplitude sech^2(eps (y - y0) / width),   backward speed  speed + eps^2 speed_shift

(f the headway deviation, y = n + v t in cars). On a ring of N cars the mean headway is fixed, so the background
under the soliton is h_c + delta, delta = -2 eps amplitude width / N (the soliton's mass spread over the ring), and
the linear speed there is speed + 2 quadratic delta (quadratic = V_e''/2): the guess's speed includes it.
"""

from __future__ import annotations

import numpy as np

from ..traffic.travelling import TravellingWaveError

#: the keys of KDV the guess reads
SOLITON_KEYS = ("speed", "quadratic", "amplitude", "width", "speed_shift", "control_side")


def soliton_guess(mod, eps: float, x: np.ndarray, n_cars: int) -> tuple[np.ndarray, float]:
    """(f on the grid x, backward speed v) of the KdV soliton centred on the ring, at control = CONTROL_C
    (1 - CONTROL_SIDE eps^2) (the unstable side, where travelling_wave solves).

    Raises TravellingWaveError where the module's KDV lacks the soliton (its selection has no solution) or the
    soliton lives on the other side of the neutral curve (KDV's control_side, the soliton at CONTROL_C
    (1 - control_side eps^2), is not CONTROL_SIDE: the linearly stable side).
    """
    name = mod.MODEL.get("name")
    kdv = getattr(mod, "KDV", None) or {}
    missing = [k for k in SOLITON_KEYS if k not in kdv]
    if missing:
        raise TravellingWaveError(f"{name}: KDV has no soliton to start a travelling wave from (missing {', '.join(missing)}: "
                                  "the amplitude selection has no solution at the critical point); solve from a guess "
                                  "with runtime.law.travelling.solve")
    side, unstable = float(kdv["control_side"]), float(getattr(mod, "CONTROL_SIDE", 1))
    if side != unstable:
        def at(s):
            return f"CONTROL_C (1 {'-' if s > 0 else '+'} eps^2)"
        raise TravellingWaveError(f"{name}: the KdV soliton exists at {mod.CONTROL} = {at(side)} (control_side = {side:g}, "
                                  f"the linearly stable side), not at {at(unstable)} where travelling_wave solves; solve "
                                  "there with runtime.law.travelling.solve")
    amplitude, width = float(kdv["amplitude"]), float(kdv["width"])
    x = np.asarray(x, dtype=float)
    f = eps**2 * amplitude / np.cosh(eps * (x - n_cars / 2) / width) ** 2
    delta = -2 * eps * amplitude * width / n_cars
    v = float(kdv["speed"]) + eps**2 * float(kdv["speed_shift"]) + 2 * float(kdv["quadratic"]) * delta
    return f, v
