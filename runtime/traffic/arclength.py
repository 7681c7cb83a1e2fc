"""Pseudo-arclength continuation (Keller) of the ring's travelling waves in the drag a.

:func:`follow` steps along the solution curve in (y, a) of :mod:`runtime.traffic.continuation`'s
equations (a wave's family behind one interface: :func:`~runtime.traffic.continuation.equations_for`):
predictor along the tangent, corrector by Newton's method on the system bordered with the
arclength condition, the grid refined when the spectrum is no longer resolved, and a
:class:`Branch` that records why it stopped (a fold in a, a change of shape, a collision, Newton
failing at the smallest step). The waves and their equations are in the continuation module; this
one only walks along them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lu_factor, lu_solve

from .continuation import NEWTON_TOL, Closure, RingWave, _newton, _wave_from, adequate_p, blend, equations_for, solve
from .phase_theory import control_name, control_side


@dataclass
class Branch:
    """Points of a continuation in a (each a RingWave), the waves at requested drags, and why it stopped."""

    points: list[RingWave]
    at: dict[float, RingWave]
    stopped_by: str
    folds: list[float]


def follow(wave: RingWave, a_stop: float, targets: tuple[float, ...] = (), ds: float = 0.02, ds_max: float = 0.1,
           ds_min: float = 1e-5, max_steps: int = 2000, progress=None) -> Branch:
    """Pseudo-arclength continuation of the wave in a, from wave.a into the unstable side (downwards for the drag;
    upwards for a law whose jams lie above its critical control, CONTROL_SIDE = -1) until it passes a_stop.

    The arclength is measured in (f / sqrt(m), v, h, a), so every component weighs alike
    whatever the grid. Waves at the drags in ``targets`` are solved exactly (Newton at fixed
    a from the interpolated branch) when the branch passes them. The branch stops at
    a_stop, or with the reason recorded: a fold in a, a shape other than one kink-antikink
    pair, a headway <= 0, or Newton's failure at the smallest step.
    """
    wave = adequate_p(wave)
    c = control_name(wave.mod)
    points, at, folds = [wave], {}, []
    direction = -float(control_side(wave.mod))  # into the unstable side: downwards for the drag
    pending = sorted((t for t in targets if direction * (t - wave.a) >= 0), key=lambda t: direction * t)
    tangent = None
    stopped = f"reached {c} = {a_stop:.6g}"
    for _ in range(max_steps):
        eq = equations_for(wave, Closure.half_of(wave))
        y0 = eq.state(wave)
        weights = eq.weights
        if tangent is None or len(tangent) != len(weights):
            tangent = _tangent(eq, y0, wave.a, None, weights, direction)
        tangent = _tangent(eq, y0, wave.a, tangent, weights)
        new = None
        while ds >= ds_min:
            try:
                new, iters = _corrector(eq, y0, wave.a, tangent, weights, ds, wave)
                break
            except RuntimeError:
                ds *= 0.5
        if new is None:
            stopped = f"Newton's method failed at the smallest step near {c} = {wave.a:.6g}"
            break
        new_tangent = _tangent(eq, eq.state(new), new.a, tangent, weights)
        if new_tangent[-1] * tangent[-1] < 0:
            folds.append(new.a)
            stopped = f"fold in {c} at {c} = {new.a:.6g}"
            points.append(new)
            break
        shape = new.plateaus()
        if shape.crossings != 2:
            stopped = f"the wave lost its shape ({shape.crossings} level crossings) at {c} = {new.a:.6g}"
            break
        if new.min_headway() <= 0:
            stopped = f"collision: headway {new.min_headway():.3g} <= 0 at {c} = {new.a:.6g}"
            break
        while pending and direction * (new.a - pending[0]) >= 0:
            target = pending.pop(0)
            t = (target - wave.a) / (new.a - wave.a) if new.a != wave.a else 1.0
            guess = blend(wave, new, t) if new.p == wave.p else new
            at[target] = adequate_p(solve(guess, a=target))
        refined = adequate_p(new)
        if refined.p != new.p:
            tangent = None
        wave = refined
        points.append(wave)
        if progress is not None:
            progress(wave)
        if direction * (wave.a - a_stop) >= 0:
            break
        ds = min(ds_max, ds * (1.5 if iters <= 3 else 1.0 if iters <= 5 else 0.6))
    else:
        stopped = f"step limit ({max_steps}) at {c} = {wave.a:.6g}"
    return Branch(points, at, stopped, folds)


def _bordered(eq, y: np.ndarray, a: float, row: np.ndarray) -> np.ndarray:
    jac, da = eq.jacobian(y, a)
    big = np.zeros((eq.size + 1, eq.size + 1))
    big[:-1, :-1] = jac
    big[:-1, -1] = da
    big[-1] = row
    return big


def _tangent(eq, y: np.ndarray, a: float, previous: np.ndarray | None, weights: np.ndarray,
             direction: float = -1.0) -> np.ndarray:
    """Unit tangent (weighted norm) of the solution curve in (y, a); oriented along ``previous``,
    or, when there is none, towards decreasing a (direction -1) or increasing a (+1)."""
    row = weights * previous if previous is not None else np.eye(eq.size + 1)[-1] * direction
    rhs = np.zeros(eq.size + 1)
    rhs[-1] = 1.0
    t = lu_solve(lu_factor(_bordered(eq, y, a, row), check_finite=False), rhs, check_finite=False)
    return t / math.sqrt(float(np.sum(weights * t * t)))


def _corrector(eq, y0: np.ndarray, a0: float, tangent: np.ndarray, weights: np.ndarray, ds: float,
               template: RingWave) -> tuple[RingWave, int]:
    """Predictor along the tangent, then Newton on F = 0 and tangent . (Y - Y_pred) = 0."""
    z0 = np.append(y0, a0)
    pred = z0 + ds * tangent
    row = weights * tangent

    def value(z):
        return np.append(eq.value(z[:-1], z[-1]), row @ (z - pred))

    z, iters, _ = _newton(value, lambda z: _bordered(eq, z[:-1], z[-1], row), pred, eq.tolerance(NEWTON_TOL, y0),
                          max_iter=8)
    return _wave_from(eq, z[:-1], float(z[-1]), template), iters
