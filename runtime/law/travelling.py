"""Exact travelling waves of any law on the ring, by Newton's method (:mod:`runtime.law.lattice`).

:func:`travelling_wave` solves the jam at control = CONTROL_C (1 - CONTROL_SIDE eps^2), h = H_C on a ring of N cars
(the law's critical point, as :func:`runtime.traffic.travelling.travelling_wave` for the U, V family),
starting from the weakly nonlinear theory the generated module carries: in the mKdV case its kink-antikink
headway profile ``kink_headway`` and speed ``jam_velocity``; in the KdV case the soliton of ``KDV``. From
the exact wave,

    amplitude (max f - min f) / (2 eps) -> A   and   (c0 - v) / (c0 eps^2) -> gamma*   (mKdV),
    (max f - min f) / eps^2 -> the soliton's amplitude coefficient                        (KdV),

as eps -> 0 (f the headway deviation profile, v the wave's backward speed in cars per unit time).
:func:`solve` is the general step: the wave at any parameter values and mean headway from a guess.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..core.loader import load_generated
from ..traffic.continuation import _newton
from ..traffic.travelling import TravellingWaveError
from .frame import control_at
from .lattice import LawRing, WaveEquations, headway_to_positions, law_values, residual_norm


@dataclass(frozen=True)
class LawWave:
    """A travelling wave of a law on the ring: x_n(t) = n h + u t + X(n + v t).

    Parameters
    ----------
    eps : float
        Distance from the critical point into the unstable side (control = CONTROL_C (1 - CONTROL_SIDE eps^2)); nan for a wave solved
        at other parameter values.
    n_cars, p : int
        Cars on the ring; grid points per car.
    values : tuple of float
        The law's parameter values (PARAMETERS order).
    h : float
        The mean headway.
    X : numpy.ndarray
        The position profile on the grid x = arange(N p) / p (mean 0).
    f : numpy.ndarray
        The headway deviation profile f(y) = X(y+1) - X(y) (the headway of car n is h + f(n + v t)).
    v : float
        The wave's backward speed (cars per unit time).
    u : float
        The cars' mean speed.
    residual : float
        max |residual| of the advance-delay equation at the solution.
    """

    mod: object
    eps: float
    n_cars: int
    p: int
    values: tuple
    h: float
    X: np.ndarray
    f: np.ndarray
    v: float
    u: float
    residual: float

    @property
    def x(self) -> np.ndarray:
        return np.arange(self.n_cars * self.p) / self.p

    @property
    def control(self) -> float:
        plain = getattr(self.mod, "__plain_module__", self.mod)
        return float(self.values[list(plain.PARAMETERS).index(plain.CONTROL)])

    @property
    def amplitude(self) -> float:
        """(max f - min f) / (2 eps), the lattice's value of the kink amplitude A."""
        return float((self.f.max() - self.f.min()) / (2 * self.eps))

    def gamma(self, c0: float) -> float:
        """(c0 - v) / (c0 eps^2), the lattice's value of gamma*."""
        return float((c0 - self.v) / (c0 * self.eps**2))

    def speeds(self) -> np.ndarray:
        """The cars' speeds on the grid, u + v X'(y)."""
        ring = LawRing(self.mod, self.n_cars, self.p, self.h)
        return self.u + self.v * ring.d1(self.X)


def solve(mod, n_cars: int, p: int, h: float, values: tuple, X0: np.ndarray, v0: float, u0: float,
          tol: float = 1e-11, eps: float = math.nan) -> LawWave:
    """The wave at the given parameter values and mean headway from the guess (X0, v0, u0), by Newton.

    Raises TravellingWaveError when Newton's method does not converge or lands on the uniform flow.
    """
    name = mod.MODEL.get("name")
    ring = LawRing(mod, n_cars, p, h)
    X0 = np.asarray(X0, dtype=float) - float(np.mean(X0))
    eq = WaveEquations(ring, X0)
    y0 = np.concatenate([X0, [v0, u0]])
    try:
        y, _, _ = _newton(lambda y: eq.value(y, values), lambda y: eq.jacobian(y, values), y0, tol, max_iter=25)
    except (RuntimeError, FloatingPointError, ValueError) as exc:
        raise TravellingWaveError(f"{name}: travelling wave on N = {n_cars}, h = {h:g} did not converge ({exc})") from None
    y = _polish(eq, y, values)
    X, v, u = eq.split(y)
    f = ring.headways(X)
    scale = float(np.max(np.abs(ring.headways(X0))))
    if float(np.max(np.abs(f))) < 1e-3 * scale:
        raise TravellingWaveError(f"{name}: Newton fell onto the uniform flow on N = {n_cars}, h = {h:g} (amplitude ~0): "
                                  "no travelling wave found from this guess")
    X, f = X.copy(), f.copy()
    X.flags.writeable = f.flags.writeable = False
    return LawWave(mod, eps, int(n_cars), int(p), tuple(values), float(h), X, f, v, u, residual_norm(eq, y, values))


def _polish(eq: WaveEquations, y: np.ndarray, values: tuple, steps: int = 3) -> np.ndarray:
    """Up to ``steps`` full Newton steps past the tolerance, each kept only if it lowers the residual: near the
    critical point the wave is weakly determined (a slow mode), so the last digits of the residual still move
    the profile; the steps stop at the rounding floor."""
    from scipy.linalg import lu_factor, lu_solve

    val = eq.value(y, values)
    err = float(np.max(np.abs(val)))
    for _ in range(steps):
        trial = y - lu_solve(lu_factor(eq.jacobian(y, values), check_finite=False), val, check_finite=False)
        trial_val = eq.value(trial, values)
        trial_err = float(np.max(np.abs(trial_val)))
        if not trial_err < err:
            break
        y, val, err = trial, trial_val, trial_err
    return y


def points_per_car(mod, eps: float) -> int:
    """Grid points per car: the steepest kink (width 1/(eps sqrt(6 gamma*) theta_+-)) spans >= 6 points (mKdV);
    a KdV soliton (width ~ 1/eps in cars) is resolved by 2 points per car down to eps ~ 0.05."""
    if getattr(mod, "REDUCTION", None) == "mKdV":
        width = 1.0 / (eps * math.sqrt(6 * mod.GAMMA_STAR) * max(abs(mod.THETA_PLUS), abs(mod.THETA_MINUS)))
        return max(1, math.ceil(6.0 / width))
    return 2


def critical_point(mod, eps: float) -> tuple[tuple[float, ...], float]:
    """(parameter values with control = CONTROL_C (1 - CONTROL_SIDE eps^2), H_C), or a TravellingWaveError naming what
    is missing."""
    name = mod.MODEL.get("name")
    control_c, h_c = float(getattr(mod, "CONTROL_C", math.nan)), float(getattr(mod, "H_C", math.nan))
    if not (math.isfinite(control_c) and math.isfinite(h_c)):
        why = getattr(mod, "CRITICAL_REASON", None) or getattr(mod, "REDUCTION_REASON", "")
        raise TravellingWaveError(f"{name}: travelling_wave(eps) needs the law's critical point (CONTROL_C, H_C), and the "
                                  f"law has none{': ' + why if why else ''}; solve at other values with runtime.law.travelling.solve")
    return law_values(mod, **{mod.CONTROL: control_at(mod, eps)}), h_c


def theory_module(mod):
    """The module whose reduction constants (the mKdV kinks, KDV) describe ``mod`` at its critical point: ``mod``
    itself, or for a law bound at another value of its control only, its plain module (eps sets the control, so
    its bound value does not change the critical point; a bound module has those constants nan). A law bound at
    other values of its other parameters is refused: derive computed the constants at the model's defaults only,
    and ``constants(**values)`` does not recompute them."""
    plain = getattr(mod, "__plain_module__", None)
    if plain is None or getattr(mod, "REDUCTION", None) not in ("mKdV", "KdV"):
        return mod
    bound = mod.MODEL.get("bound_parameters", {})
    off = {k: v for k, v in bound.items() if k != plain.CONTROL and float(v) != float(plain.PARAMETERS[k])}
    if off:
        name = plain.MODEL.get("name")
        given = ", ".join(f"{k} = {v:g}" for k, v in off.items())
        defaults = ", ".join(f"{k} = {float(plain.PARAMETERS[k]):g}" for k in off)
        sets = " ".join(f"--set {k}={v:g}" for k, v in off.items())
        raise TravellingWaveError(f"{name}: the {mod.REDUCTION} constants a travelling wave starts from are derived at the "
                                  f"model's defaults ({defaults}), not at {given}: derive the law there (python -m derive "
                                  f"MODEL.py {sets}) and run that module")
    return plain


def theory_guess(mod, eps: float, n_cars: int, p: int, h: float, values: tuple) -> tuple[np.ndarray, float, float]:
    """(X, v, u) of the weakly nonlinear theory at eps: the mKdV kink pair or the KdV soliton."""
    name = mod.MODEL.get("name")
    plain = getattr(mod, "__plain_module__", mod)
    x = np.arange(n_cars * p) / p
    u0 = float(plain.equilibrium_speed(h, *values))
    kind = getattr(mod, "REDUCTION", None)
    if kind == "mKdV":
        f = np.array([mod.kink_headway(xi, eps, n_cars / 4, 3 * n_cars / 4) for xi in x]) - h
        return headway_to_positions(f - f.mean(), p), float(mod.jam_velocity(eps)), u0
    if kind == "KdV":
        from .kdv import soliton_guess

        f, v = soliton_guess(mod, eps, x, n_cars)
        return headway_to_positions(f - f.mean(), p), v, u0
    reason = getattr(mod, "REDUCTION_REASON", "")
    raise TravellingWaveError(f"{name}: no weakly nonlinear theory to start a travelling wave from (REDUCTION = {kind!r}"
                              f"{'; ' + reason if reason else ''}); solve from a guess with runtime.law.travelling.solve")


def travelling_wave(model, eps: float, n_cars: int, p: int | None = None, tol: float = 1e-11) -> LawWave:
    """The jam of a law at control = CONTROL_C (1 - CONTROL_SIDE eps^2), h = H_C on n_cars cars.

    Parameters
    ----------
    model : module, str or Path
        A generated law module (plain, or bound: its other parameters as bound), its path or its name.
    eps : float
        Distance from the critical point into the unstable side, 0 < eps < 1.
    n_cars : int
        Cars on the ring (>= 8).
    p : int, optional
        Grid points per car (default :func:`points_per_car`).
    tol : float
        Newton's tolerance on the residual.

    Returns
    -------
    LawWave
        ``.amplitude`` = (h_max - h_min)/(2 eps), ``.v`` the jam's backward speed (cars per unit time).
    """
    mod = load_generated(model)
    name = mod.MODEL.get("name")
    if not (isinstance(eps, int | float) and 0 < eps < 1) or isinstance(n_cars, bool) or not isinstance(n_cars, int) \
            or n_cars < 8:
        raise TravellingWaveError(f"{name}: travelling waves need 0 < eps < 1 and an integer N >= 8, got eps = {eps!r}, "
                                  f"N = {n_cars!r}")
    values, h = critical_point(mod, float(eps))
    theory = theory_module(mod)
    p = p or points_per_car(theory, eps)
    X0, v0, u0 = theory_guess(theory, float(eps), n_cars, p, h, values)
    return solve(mod, n_cars, p, h, values, X0, v0, u0, tol, eps=float(eps))


def at(wave: LawWave, values: tuple | None = None, h: float | None = None, tol: float = 1e-11) -> LawWave:
    """The wave re-solved at other parameter values or mean headway, from ``wave`` as the guess."""
    out = solve(wave.mod, wave.n_cars, wave.p, wave.h if h is None else h, wave.values if values is None else values,
                np.array(wave.X), wave.v, wave.u, tol)
    return replace(out, eps=wave.eps if values is None else math.nan)
