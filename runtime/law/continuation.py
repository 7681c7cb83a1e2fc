"""The travelling waves of any law followed in its control parameter: the equations of the continuation.

:mod:`runtime.traffic.continuation` follows the jams of the U, V family in the drag a (pseudo-arclength,
the plateaus kept equally long, grids refined, rings resized); its algorithms only ask the equations for
``value``, ``jacobian``, ``state``, ``weights`` and ``wave``. This module gives those of a law
x_n'' = F(h_n, dv_n, v_n, h_(n-1)) (:mod:`runtime.law.lattice`: the advance-delay equation in the
positions X), with the mean headway h an unknown as well, so every function of the traffic continuation
(``solve``, ``follow``, ``resize``, ``move_cars``, ``refine``) and of the phase diagram runs for a law.
The unknowns are y = (X, s, u, h) on m = N p grid points (s the wave's backward speed in cars per unit
time, u the cars' mean speed) and the parameter is the control's value a; the m + 3 equations are

* the residual s^2 X'' - F(h + X(y+1) - X(y), s (X'(y+1) - X'(y)), u + s X', h + X(y) - X(y-1)) at every
  grid point (it has no identically vanishing combination, unlike the differenced U, V form);
* mean(X) = 0 (a common shift of all cars changes nothing);
* the phase condition (dX_ref/dy) . (X - X_ref) = 0;
* the closure of :class:`runtime.traffic.continuation.Closure`: ``half``, f(y_jam) + f(y_free) = 0 with
  f(y) = X(y+1) - X(y) at the reference's plateau midpoints, or ``fixed``, h = h0.

The Jacobian in (X, s, u, h) is exact (the generated ``acceleration_slopes``); the derivative in the
control is a central difference of ``acceleration`` (:meth:`runtime.law.lattice.LawRing.d_control`), used
only by the predictor and the arclength condition: the waves at fixed control are solved to the
tolerance whatever it is. For F = a (U(h) V(h_back) - v) the headway profile of the solution solves the
traffic family's equation exactly, so both paths give the same binodal (tests/runtime/law/test_phase.py).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..traffic.continuation import Closure, RingWave
from ..traffic.travelling import TravellingWaveError
from .lattice import LawRing, law_values


class LawEquations:
    """F(y; a) = 0 of the module docstring for one reference wave (phase) and one closure."""

    def __init__(self, wave: RingWave, closure: Closure) -> None:
        self.mod, self.closure = wave.mod, closure
        plain = getattr(wave.mod, "__plain_module__", wave.mod)
        self.control = plain.CONTROL
        self.ring = LawRing(wave.mod, wave.n_cars, wave.p, wave.h)
        self.x_ref = np.array(wave.X, dtype=float)
        self.phase = self.ring.d1(self.x_ref)
        m, p = self.ring.m, self.ring.p
        self._closure_rows: list[tuple[int, float]] = []
        if closure.kind == "half":
            for i in (closure.i_jam, closure.i_free):
                self._closure_rows += [((i + p) % m, 1.0), (i, -1.0)]

    @property
    def size(self) -> int:
        return self.ring.m + 3

    def values(self, a: float) -> tuple[float, ...]:
        return law_values(self.mod, **{self.control: float(a)})

    def split(self, y: np.ndarray) -> tuple[np.ndarray, float, float, float]:
        m = self.ring.m
        return y[:m], float(y[m]), float(y[m + 1]), float(y[m + 2])

    def state(self, wave: RingWave) -> np.ndarray:
        return np.concatenate([wave.X, [wave.v, wave.u, wave.h]])

    def tolerance(self, tol: float, y: np.ndarray) -> float:
        """Newton's tolerance near y: tol, or the rounding floor of s^2 X'' where it is higher. The positions
        X of a long ring reach N (h_free - h_jam) / 4 (in a law's units, hundreds of metres), and their
        spectral second derivative carries 1e-16 max|X| max k^2 of rounding: measured 1.4e-11 on 512 cars of
        the FVDM at 0.5 kappa_c, above the traffic family's 1e-11."""
        X = y[: self.ring.m]
        floor = 64 * np.finfo(float).eps * float(np.max(np.abs(X))) * float(np.max(self.ring.k**2))
        return max(tol, floor)

    @property
    def weights(self) -> np.ndarray:
        """X / sqrt(m), s, u, h and the control weigh alike in the arclength."""
        return np.concatenate([np.full(self.ring.m, 1.0 / self.ring.m), [1.0, 1.0, 1.0, 1.0]])

    def _closure(self, X: np.ndarray, h: float) -> float:
        if self.closure.kind == "half":
            return float(sum(c * X[i] for i, c in self._closure_rows))
        return h - self.closure.h0

    def value(self, y: np.ndarray, a: float) -> np.ndarray:
        X, s, u, h = self.split(y)
        res = self.ring.residual(X, s, u, self.values(a), h)
        return np.concatenate([res, [X.mean(), self.phase @ (X - self.x_ref), self._closure(X, h)]])

    def jacobian(self, y: np.ndarray, a: float) -> tuple[np.ndarray, np.ndarray]:
        """(dF/dy as a square matrix, dF/da)."""
        X, s, u, h = self.split(y)
        m = self.ring.m
        values = self.values(a)
        jx, d_s, d_u, d_h = self.ring.jacobian_h(X, s, u, values, h)
        jac = np.zeros((m + 3, m + 3))
        jac[:m, :m] = jx
        jac[:m, m], jac[:m, m + 1], jac[:m, m + 2] = d_s, d_u, d_h
        jac[m, :m] = 1.0 / m
        jac[m + 1, :m] = self.phase
        if self.closure.kind == "half":
            for i, c in self._closure_rows:
                jac[m + 2, i] += c
        else:
            jac[m + 2, m + 2] = 1.0
        da = np.append(self.ring.d_control(X, s, u, values, h), [0.0, 0.0, 0.0])
        return jac, da

    def wave(self, y: np.ndarray, a: float, template: RingWave) -> RingWave:
        X, s, u, h = self.split(y)
        res = float(np.max(np.abs(self.value(y, a)[: self.ring.m])))
        X = X.copy()
        f = self.ring.headways(X)
        X.flags.writeable = f.flags.writeable = False
        return replace(template, f=f, X=X, v=s, u=u, h=h, a=float(a), residual=res)


def start_wave(mod, eps: float, n_cars: int, p: int | None = None) -> RingWave:
    """The law's exact jam at control = CONTROL_C (1 - CONTROL_SIDE eps^2), h = H_C (:func:`runtime.law.travelling.travelling_wave`)
    as a :class:`RingWave` of the continuation. A law without a weakly nonlinear reduction there (REDUCTION "none":
    F not smooth at the uniform flow) has no theory wave to start Newton's method from; its jam is then followed
    from the ring's Hopf point to that control value (:func:`runtime.law.jams.jam_branch`)."""
    from .travelling import travelling_wave

    if getattr(mod, "REDUCTION", None) not in ("mKdV", "KdV"):
        from .jams import jam_branch
        from .travelling import critical_point

        values, h_c = critical_point(mod, eps)  # refuses a law without a critical point
        control = values[list(getattr(mod, "__plain_module__", mod).PARAMETERS).index(mod.CONTROL)]
        try:
            branch = jam_branch(mod, n_cars, h_c, [control], p=p or 2)
        except TravellingWaveError as exc:
            if "not smooth" not in getattr(mod, "REDUCTION_REASON", ""):
                raise
            raise TravellingWaveError(f"{exc}; F is not smooth at the uniform flow, whose linearisation averages the "
                                      "one-sided slopes: the ring's Hopf point computed from it need not be where small "
                                      "jams appear") from None
        if not branch.records:
            raise TravellingWaveError(f"{mod.MODEL.get('name')}: no jam at {mod.CONTROL} = {control:.6g} on {n_cars} cars "
                                      f"at h = H_C = {h_c:.6g} to start from (REDUCTION {mod.REDUCTION!r}: no theory wave; "
                                      f"the ring's jam branch from its Hopf point {branch.hopf:.6g}: {branch.stopped_by})")
        wave = branch.records[0].wave
    else:
        wave = travelling_wave(mod, eps, n_cars, p=p)
    return RingWave(mod, n_cars, wave.p, np.array(wave.f), wave.v, wave.h, wave.control, wave.residual,
                    X=np.array(wave.X), u=wave.u)


def ring_wave(law_wave) -> RingWave:
    """A :class:`runtime.law.travelling.LawWave` (any parameter values) as a wave of the continuation."""
    return RingWave(law_wave.mod, law_wave.n_cars, law_wave.p, np.array(law_wave.f), law_wave.v, law_wave.h,
                    law_wave.control, law_wave.residual, X=np.array(law_wave.X), u=law_wave.u)


def critical_control(mod) -> float:
    """CONTROL_C of the law (nan when it has no critical point)."""
    return float(getattr(mod, "CONTROL_C", math.nan))
