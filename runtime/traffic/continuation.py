"""Travelling waves of the ring followed in the drag a: the jammed state far below a_c (a law's control: far on
its unstable side, runtime.traffic.phase_theory.control_side).

A steady jam of eq. (rOV2) on a ring of N cars is r_n(t) = f(n + v t) (see
:mod:`runtime.traffic.travelling`), with f solving the advance-delay equation

    v^2 f''(x) + a v f'(x) = a [U(h + f(x+1)) V(h + f(x)) - U(h + f(x)) V(h + f(x-1))].

Here the mean headway h is an unknown as well, so that the two plateaus can be kept equally
long along the whole branch (the finite-ring corrections to the plateau headways are then
smallest for a given N). On m = p N periodic points, with y = (f, v, h) and the parameter
a, the m + 2 equations are

* the residual of the equation above at every point but the first (its mean vanishes
  identically on the ring) and mean(f) = 0 in place of the first;
* a phase condition, (d f_ref / dx) . (f - f_ref) = 0, for a reference profile f_ref
  (the previous solution), which fixes the position of the wave;
* a closure: ``"half"``, f(x_jam) + f(x_free) = 0 at the two plateau midpoints of the
  reference (the mean headway midway between the plateaus: the jam fills half the ring),
  or ``"fixed"``, h = h0 (a given mean headway, to check that the plateaus do not depend
  on it).

:func:`runtime.traffic.arclength.follow` continues the solutions in a by pseudo-arclength (Keller): predictor along
the tangent of the solution curve in (y, a), corrector by Newton's method on the system
bordered with the arclength condition, its dense Jacobian exact and factorised by
scipy.linalg.lu_factor (LAPACK getrf: blocked, unlike MINPACK's QR, so rings of several
thousand points stay affordable). The grid is refined whenever the spectrum of f is no
longer resolved (the kinks sharpen as a falls), and the branch stops, with the reason
recorded, at a fold in a, at a change of shape (other than one kink-antikink pair), at a
headway <= 0 (a collision), or when Newton's method fails at the smallest step.

Imports from the existing code: :func:`runtime.traffic.travelling.travelling_wave` and
:func:`runtime.traffic.travelling.points_per_car` (the first solution near a_c),
``runtime.traffic.travelling.wavenumbers`` (the spectral wavenumbers, so that both solvers
differentiate alike).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.linalg import circulant, lu_factor, lu_solve
from scipy.optimize import brentq

from .travelling import points_per_car, travelling_wave, wavenumbers

#: spectral resolution: refine the grid when the top third of the spectrum exceeds this (relative)
SPECTRAL_TAIL = 1e-11
NEWTON_TOL = 1e-11


@dataclass(frozen=True)
class Plateaus:
    """Plateau headways of a kink-antikink wave, read at the midpoints between the kinks."""

    h_jam: float
    h_free: float
    x_jam: float  # positions (cars) of the plateau midpoints
    x_free: float
    crossings: int  # crossings of the mid level (2 for one kink-antikink pair)


@dataclass(frozen=True)
class RingWave:
    """A travelling wave of the ring: f on n_cars * p points, speed v, mean headway h, drag a.

    A wave of a law (runtime.law: any x_n'' = F(h, dv, v, h_back)) also carries its position profile X
    (f(y) = X(y+1) - X(y)), the unknown its equations are written in, and the cars' mean speed u; a is
    then the value of the law's control parameter (its other parameters as the module is bound).
    """

    mod: object
    n_cars: int
    p: int
    f: np.ndarray
    v: float
    h: float
    a: float
    residual: float = math.nan
    X: np.ndarray | None = None
    u: float = math.nan

    @property
    def m(self) -> int:
        return self.n_cars * self.p

    @property
    def x(self) -> np.ndarray:
        return np.arange(self.m) / self.p

    def plateaus(self) -> Plateaus:
        return plateaus(self.f, self.p, self.h)

    def spectral_tail(self) -> float:
        """max |f^_k| over the top third of the resolved wavenumbers, relative to the largest."""
        spec = np.abs(np.fft.rfft(self.f))
        return float(spec[2 * len(spec) // 3:].max() / spec.max())

    def min_headway(self) -> float:
        return float(self.h + self.f.min())


def interpolate(f: np.ndarray, p: int, x: np.ndarray | float) -> np.ndarray:
    """Trigonometric interpolant of f (m periodic points, spacing 1/p) at positions x (cars)."""
    m = len(f)
    _, k_odd = wavenumbers(m, p)  # the Nyquist mode zeroed: it is added below as a cosine
    spec = np.fft.fft(f) / m
    phases = np.exp(1j * np.multiply.outer(np.atleast_1d(x), k_odd))
    out = np.real(phases @ spec)
    if m % 2 == 0:  # the Nyquist mode, real on the grid
        out += np.real(spec[m // 2]) * (np.cos(np.pi * p * np.atleast_1d(x)) - 1.0)
    return out


def plateaus(f: np.ndarray, p: int, h: float) -> Plateaus:
    """Plateau headways at the midpoints between the crossings of the level (max f + min f)/2.

    The midpoints are the points farthest from both kinks, so the finite-ring corrections
    (the kinks' exponential tails) are smallest there; the extremes of f would include
    the overshoot of the kinks. The crossings are roots of the trigonometric interpolant
    (brentq), so the reading does not depend on the grid.
    """
    m = len(f)
    n_cars = m / p
    level = 0.5 * (f.max() + f.min())
    s = f - level
    nxt = np.roll(s, -1)
    idx = np.nonzero((s < 0) != (nxt < 0))[0]
    ups = [i for i in idx if s[i] < 0]
    downs = [i for i in idx if s[i] >= 0]
    if len(ups) != 1 or len(downs) != 1:
        return Plateaus(math.nan, math.nan, math.nan, math.nan, len(idx))

    def where(i: int) -> float:
        return brentq(lambda x: interpolate(f, p, x)[0] - level, i / p, (i + 1) / p, xtol=1e-13)

    x_up, x_down = where(ups[0]), where(downs[0])
    x_free = (x_up + ((x_down - x_up) % n_cars) / 2) % n_cars
    x_jam = (x_down + ((x_up - x_down) % n_cars) / 2) % n_cars
    f_jam, f_free = interpolate(f, p, np.array([x_jam, x_free]))
    return Plateaus(float(h + f_jam), float(h + f_free), float(x_jam), float(x_free), len(idx))


class RingSystem:
    """The discretised advance-delay equation with unknowns y = (f, v, h) and parameter a."""

    def __init__(self, mod, n_cars: int, p: int) -> None:
        self.mod, self.n_cars, self.p = mod, int(n_cars), int(p)
        self.m = m = self.n_cars * self.p
        self.k, self.k_odd = wavenumbers(m, p)
        shift = np.arange(m)
        self.ahead, self.behind = (shift + p) % m, (shift - p) % m
        self._site = np.vectorize(mod.site, otypes=[float, float])
        self._slopes = np.vectorize(mod.site_slopes, otypes=[float, float])

    def d1(self, f: np.ndarray) -> np.ndarray:
        return np.real(np.fft.ifft(1j * self.k_odd * np.fft.fft(f)))

    def d2(self, f: np.ndarray) -> np.ndarray:
        return np.real(np.fft.ifft(-(self.k**2) * np.fft.fft(f)))

    def flux_difference(self, f: np.ndarray, h: float) -> np.ndarray:
        """U(h + f(x+1)) V(h + f(x)) - U(h + f(x)) V(h + f(x-1))."""
        u, w = self._site(h + f)
        return u[self.ahead] * w - u * w[self.behind]

    def residual(self, f: np.ndarray, v: float, h: float, a: float) -> np.ndarray:
        """The advance-delay equation at every grid point (its mean vanishes identically)."""
        return v * v * self.d2(f) + a * v * self.d1(f) - a * self.flux_difference(f, h)

    def jacobian(self, f: np.ndarray, v: float, h: float, a: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Exact derivatives of :meth:`residual`: (d/df as an m x m matrix, d/dv, d/dh, d/da)."""
        m, ahead, behind, rows = self.m, self.ahead, self.behind, np.arange(self.m)
        u, w = self._site(h + f)
        du, dw = self._slopes(h + f)
        symbol = -(v * v) * self.k**2 + 1j * a * v * self.k_odd
        jac = circulant(np.real(np.fft.ifft(symbol)))
        local_ahead = -a * du[ahead] * w
        local_diag = -a * (u[ahead] * dw - du * w[behind])
        local_behind = a * u * dw[behind]
        jac[rows, ahead] += local_ahead
        jac[rows, rows] += local_diag
        jac[rows, behind] += local_behind
        d1f, d2f = self.d1(f), self.d2(f)
        d_v = 2 * v * d2f + a * d1f
        d_h = local_ahead + local_diag + local_behind  # the residual depends on h + f only
        d_a = v * d1f - (u[ahead] * w - u * w[behind])
        assert jac.shape == (m, m)
        return jac, d_v, d_h, d_a


@dataclass
class Closure:
    """The last equation: ``half`` (f at the plateau midpoints i_jam, i_free sums to 0) or ``fixed`` (h = h0)."""

    kind: str
    i_jam: int = 0
    i_free: int = 0
    h0: float = math.nan

    @classmethod
    def half_of(cls, wave: RingWave) -> Closure:
        pl = wave.plateaus()
        if pl.crossings != 2:
            raise RuntimeError(f"the wave has {pl.crossings} level crossings, not one kink-antikink pair")
        return cls("half", round(pl.x_jam * wave.p) % wave.m, round(pl.x_free * wave.p) % wave.m)


@dataclass
class Equations:
    """F(y; a) = 0 of the module docstring for one reference wave (phase) and one closure.

    The interface :func:`runtime.traffic.arclength.follow` and :func:`solve` use (a law's equations, runtime.law.continuation,
    have the same): ``size``, ``value(y, a)``, ``jacobian(y, a) -> (dF/dy, dF/da)``, ``state(wave)``
    (its y), ``weights`` (of the arclength, y then a) and ``wave(y, a, template)``.
    """

    system: RingSystem
    f_ref: np.ndarray
    closure: Closure
    phase: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.phase = self.system.d1(self.f_ref)

    @property
    def size(self) -> int:
        return self.system.m + 2

    def split(self, y: np.ndarray) -> tuple[np.ndarray, float, float]:
        m = self.system.m
        return y[:m], float(y[m]), float(y[m + 1])

    def value(self, y: np.ndarray, a: float) -> np.ndarray:
        f, v, h = self.split(y)
        res = self.system.residual(f, v, h, a)
        res[0] = f.mean()
        return np.concatenate([res, [self.phase @ (f - self.f_ref), self._closure(f, h)]])

    def _closure(self, f: np.ndarray, h: float) -> float:
        if self.closure.kind == "half":
            return f[self.closure.i_jam] + f[self.closure.i_free]
        return h - self.closure.h0

    def state(self, wave: RingWave) -> np.ndarray:
        return np.concatenate([wave.f, [wave.v, wave.h]])

    def tolerance(self, tol: float, y: np.ndarray) -> float:
        """Newton's tolerance on the residual near y: tol as given (the headways are O(1))."""
        return tol

    @property
    def weights(self) -> np.ndarray:
        """f / sqrt(m), v, h and a weigh alike in the arclength."""
        return np.concatenate([np.full(self.system.m, 1.0 / self.system.m), [1.0, 1.0, 1.0]])

    def wave(self, y: np.ndarray, a: float, template: RingWave) -> RingWave:
        f, v, h = self.split(y)
        res = float(np.max(np.abs(self.value(y, a))))
        f = f.copy()
        f.flags.writeable = False
        return replace(template, f=f, v=v, h=h, a=float(a), residual=res)

    def jacobian(self, y: np.ndarray, a: float) -> tuple[np.ndarray, np.ndarray]:
        """(dF/dy as a square matrix, dF/da)."""
        f, v, h = self.split(y)
        m = self.system.m
        jf, d_v, d_h, d_a = self.system.jacobian(f, v, h, a)
        jac = np.zeros((m + 2, m + 2))
        jac[:m, :m] = jf
        jac[:m, m] = d_v
        jac[:m, m + 1] = d_h
        jac[0, :] = 0.0
        jac[0, :m] = 1.0 / m
        jac[m, :m] = self.phase
        if self.closure.kind == "half":
            jac[m + 1, self.closure.i_jam] = jac[m + 1, self.closure.i_free] = 1.0
        else:
            jac[m + 1, m + 1] = 1.0
        da = np.append(d_a, [0.0, 0.0])
        da[0] = 0.0
        return jac, da


def _newton(value, jacobian, y0: np.ndarray, tol: float = NEWTON_TOL, max_iter: int = 12) -> tuple[np.ndarray, int, float]:
    """Newton's method for value(y) = 0, the Jacobian factorised by LU (scipy.linalg).

    A factorisation is reused (a chord step, O(m^2)) while it reduces the residual tenfold
    per step, and recomputed otherwise; max_iter counts factorisations. Returns
    (y, factorisations, max |value|); raises RuntimeError when it does not converge.
    """
    y = y0.copy()
    val = value(y)
    err = float(np.max(np.abs(val)))
    factorisations, lu, fresh = 0, None, False
    while err >= tol:
        if lu is None:
            if factorisations == max_iter:
                raise RuntimeError(f"Newton's method did not converge in {max_iter} iterations (residual {err:.3g})")
            lu, fresh = lu_factor(jacobian(y), check_finite=False), True
            factorisations += 1
        trial = y - lu_solve(lu, val, check_finite=False)
        trial_val = value(trial)
        trial_err = float(np.max(np.abs(trial_val)))
        if not math.isfinite(trial_err):
            raise RuntimeError("Newton's method met a non-finite residual")
        if trial_err >= err and not fresh:
            lu = None  # the old factorisation does not help here: refactorise at y
            continue
        if trial_err > 0.1 * err:
            lu = None
        y, val, err, fresh = trial, trial_val, trial_err, False
    return y, factorisations, err


def is_law(mod) -> bool:
    """True for a module of the law family (any x_n'' = F(h, dv, v, h_back), runtime.law)."""
    from ..families import in_family

    return in_family(mod, "law")


def equations_for(wave: RingWave, closure: Closure):
    """The equations of ``wave``'s family with ``wave`` as the reference (phase) and this closure."""
    if wave.X is not None:
        from ..law.continuation import LawEquations

        return LawEquations(wave, closure)
    return Equations(RingSystem(wave.mod, wave.n_cars, wave.p), np.array(wave.f), closure)


def _wave_from(eq, y: np.ndarray, a: float, template: RingWave) -> RingWave:
    return eq.wave(y, a, template)


def _with_headways(wave: RingWave, f: np.ndarray, h: float, **changes) -> RingWave:
    """``wave`` with the headway profile f and mean headway h (a law's X recomputed from f)."""
    if wave.X is None:
        return replace(wave, f=f, h=h, **changes)
    from ..law.lattice import headway_to_positions

    p = changes.get("p", wave.p)
    return replace(wave, f=f, h=h, X=headway_to_positions(np.asarray(f) - np.mean(f), p), **changes)


def blend(w0: RingWave, w1: RingWave, t: float) -> RingWave:
    """The wave (1 - t) w0 + t w1 (the same grid), as a guess between two points of a branch."""
    out = replace(w1, f=(1 - t) * np.asarray(w0.f) + t * np.asarray(w1.f), v=(1 - t) * w0.v + t * w1.v,
                  h=(1 - t) * w0.h + t * w1.h)
    if w1.X is not None:
        out = replace(out, X=(1 - t) * np.asarray(w0.X) + t * np.asarray(w1.X), u=(1 - t) * w0.u + t * w1.u)
    return out


def solve(guess: RingWave, a: float | None = None, closure: str | float = "half", tol: float = NEWTON_TOL) -> RingWave:
    """The travelling wave at drag a (default guess.a) from a nearby guess, by Newton's method.

    closure "half" keeps the plateaus equally long; a number fixes the mean headway h to it.
    """
    a = guess.a if a is None else float(a)
    clo = Closure.half_of(guess) if closure == "half" else Closure("fixed", h0=float(closure))
    eq = equations_for(guess, clo)
    y0 = eq.state(guess)
    y, _, _ = _newton(lambda y: eq.value(y, a), lambda y: eq.jacobian(y, a)[0], y0, eq.tolerance(tol, y0))
    return _wave_from(eq, y, a, guess)


def start(mod, eps: float, n_cars: int, p: int | None = None) -> RingWave:
    """The first wave of the branch: runtime.traffic.travelling's solution at a_c (1 - eps^2), h = h_c
    (a law: runtime.law.travelling's at control = CONTROL_C (1 - CONTROL_SIDE eps^2), h = H_C), then cars moved
    between its plateaus to make them about equally long, and re-solved with them equally long, on a
    grid fine enough (:func:`adequate_p`)."""
    if is_law(mod):
        from ..law.continuation import start_wave

        guess = start_wave(mod, eps, n_cars, p)
    else:
        tw = travelling_wave(mod, eps, n_cars, p=p or points_per_car(mod, eps))
        guess = RingWave(mod, n_cars, len(tw.x) // n_cars, np.array(tw.f), tw.v, tw.h, tw.a)
    pl = guess.plateaus()
    jam_fraction = (pl.h_free - guess.h) / (pl.h_free - pl.h_jam)
    cars = round(n_cars * (0.5 - jam_fraction))  # far from a_c the plateaus at h = h_c are unequal
    if cars:
        guess = _regrid(guess, cars, -cars)
    return adequate_p(solve(guess))


def resample(f: np.ndarray, m_new: int) -> np.ndarray:
    """A periodic profile on m_new points (spectral interpolation)."""
    m = len(f)
    spec = np.fft.rfft(f)
    n_keep = min(len(spec), m_new // 2 + 1)
    spec_new = np.zeros(m_new // 2 + 1, dtype=complex)
    spec_new[:n_keep] = spec[:n_keep]
    if m % 2 == 0 and n_keep == len(spec):
        spec_new[n_keep - 1] *= 0.5 if m_new > m else 1.0  # split the old Nyquist mode
    return np.fft.irfft(spec_new, n=m_new) * (m_new / m)


def refine(wave: RingWave, p_new: int) -> RingWave:
    """The same wave on p_new points per car (spectral interpolation), re-solved."""
    m_new = wave.n_cars * p_new
    guess = replace(wave, p=int(p_new), f=resample(wave.f, m_new))
    if wave.X is not None:
        guess = replace(guess, X=resample(wave.X, m_new))
    return solve(guess)


def _regrid(wave: RingWave, add_jam: int, add_free: int) -> RingWave:
    """A guess with add_jam (add_free) cars inserted at the jam (free) plateau's midpoint, or
    removed there when negative; the mean is moved into h."""
    pl = wave.plateaus()
    p, m = wave.p, wave.m
    j0 = round(pl.x_jam * p) % m
    f = np.roll(np.asarray(wave.f), -j0)  # jam midpoint at index 0
    i_f = (round(pl.x_free * p) - j0) % m
    cj, cf = p * add_jam, p * add_free
    if -cf >= min(i_f, m - i_f) or -cj >= min(i_f, m - i_f):
        raise ValueError(f"cannot shorten a plateau by {max(-add_jam, -add_free)} cars")
    head = f[:i_f] if cf >= 0 else f[: i_f + cf // 2]
    free = np.full(cf, f[i_f]) if cf >= 0 else np.empty(0)
    tail_start = i_f if cf >= 0 else i_f - cf + cf // 2
    tail = f[tail_start:] if cj >= 0 else f[tail_start: m + cj]
    jam = np.full(cj, f[0]) if cj >= 0 else np.empty(0)
    f_new = np.concatenate([head, free, tail, jam])
    shift = f_new.mean()
    return _with_headways(wave, f_new - shift, wave.h + shift, n_cars=len(f_new) // p)


def resize(wave: RingWave, n_new: int, closure: str | float = "half") -> RingWave:
    """The same jam on a ring of n_new cars: each plateau lengthened (or shortened) at its
    midpoint by (n_new - N)/2 cars, then re-solved."""
    if (n_new - wave.n_cars) % 2:
        raise ValueError("resize changes the ring by an even number of cars (half to each plateau)")
    half = (n_new - wave.n_cars) // 2
    return solve(_regrid(wave, half, half), closure=closure)


def move_cars(wave: RingWave, cars: int) -> RingWave:
    """The jam on the same ring with `cars` cars moved from the free plateau into the jam (fewer
    when negative): a lower mean headway, solved with that mean headway fixed."""
    guess = _regrid(wave, cars, -cars)
    return solve(guess, closure=guess.h)


def adequate_p(wave: RingWave, tail: float = SPECTRAL_TAIL) -> RingWave:
    """Refine the grid (by factors 3/2) until the spectrum is resolved to ``tail``."""
    while wave.spectral_tail() > tail:
        wave = refine(wave, math.ceil(1.5 * wave.p))
    return wave
