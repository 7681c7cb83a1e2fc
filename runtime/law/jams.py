"""A law's exact jams on one fixed ring, followed in its control parameter (no ring resizing).

On a ring of N cars at a fixed mean headway h the uniform flow of a law x_n'' = F(h_n, dv_n, v_n, h_(n-1))
loses its stability to the longest ring mode, theta_1 = 2 pi / N, at the control value a_H where the exact
ring dispersion relation (the generated ``growth_rate``)

    lambda^2 - lambda [F_v + F_dv (e^(i theta) - 1)] - F_h (e^(i theta) - 1) - F_hb (1 - e^(-i theta)) = 0

has max Re lambda(theta_1) = 0. There a travelling wave of one jam per ring branches off the uniform flow
(a Hopf bifurcation on the ring), moving at the linear phase speed Im lambda / theta_1 cars per unit time
against the traffic. :func:`jam_branch` solves that wave by Newton's method on the advance-delay equation of
:mod:`runtime.law.lattice` (:func:`runtime.law.travelling.solve`, h fixed), starting just beyond a_H from a
sinusoid of the mode, and follows it into the unstable side through the requested control values (downwards;
upwards for a law destabilised as its control grows, CONTROL_SIDE = -1) (secant predictor in a,
steps halved where Newton fails, the grid refined by 3/2 whenever the spectrum of the headway profile is not
resolved to 1e-10). Every point records the wave's speed, its headway extremes (the jam's and the free flow's
headways), the cars' speed extremes and Newton's residual.

This is the exact-lattice record of laws whose jams do not (yet) form plateaus on the rings the phase
diagram's continuation reaches (runtime.traffic.phase: ring doubling from a kink-antikink pair), e.g. the IDM,
whose critical point reduces to KdV: its jams on a ring of 100 cars are one ramp-shaped wave, not two kinks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..core.loader import load_generated
from ..traffic.continuation import is_law, resample
from ..traffic.phase_theory import past_critical, unstable_first
from ..traffic.travelling import TravellingWaveError
from .frame import control_side
from .lattice import headway_to_positions, law_values
from .travelling import LawWave, solve

#: refine the grid while the top third of the headway spectrum exceeds this (relative to its largest mode)
SPECTRAL_TAIL = 1e-10
#: the first wave is solved at a_H (1 - CONTROL_SIDE START), just past a_H, from a sinusoid of these peak-to-peak amplitudes (times h)
START = 1e-3
START_AMPLITUDES = (0.02, 0.05, 0.1, 0.2, 0.4)
#: the largest step in the control between two solved waves, relative to a_H; halvings before giving up
MAX_STEP = 0.02
HALVINGS = 8
#: the finest grid the refinement may reach (points per car)
P_MAX = 64


class UnresolvedJam(TravellingWaveError):
    """The jam needs a finer grid than P_MAX points per car."""


@dataclass(frozen=True)
class JamRecord:
    """One exact jam of the branch at control value ``a``.

    v is the wave's backward speed in cars per unit time (x_n(t) = n h + u t + X(n + v t)); ``c = u - v h`` its
    velocity on the road (negative: the jam moves against the traffic); h_max, h_min the free flow's and the
    jam's headways (extremes of the trigonometric interpolant's grid values), ``amplitude = h_max - h_min``;
    speed_min, speed_max the cars' speeds in the jam and in the free flow; residual Newton's max |residual|.
    """

    a: float
    v: float
    c: float
    u: float
    h_max: float
    h_min: float
    amplitude: float
    speed_min: float
    speed_max: float
    residual: float
    p: int
    wave: LawWave

    def row(self) -> dict:
        """The record without its wave (plain floats)."""
        return {k: getattr(self, k) for k in ("a", "v", "c", "u", "h_max", "h_min", "amplitude", "speed_min",
                                              "speed_max", "residual", "p")}


@dataclass(frozen=True)
class JamBranch:
    """The records at the requested control values reached (from a_H on), a_H, and why the branch stopped."""

    n_cars: int
    h: float
    hopf: float
    records: list[JamRecord]
    stopped_by: str


def ring_mode(mod, n_cars: int, h: float, a: float, mode: int = 1) -> complex:
    """The unstable-most eigenvalue lambda of the ring dispersion relation (module docstring) at theta = 2 pi mode / N."""
    plain = getattr(mod, "__plain_module__", mod)
    theta = 2 * math.pi * mode / n_cars
    f_h, f_dv, f_v, f_hb = plain.linear_coefficients(h, *law_values(mod, **{plain.CONTROL: a}))
    z = complex(math.cos(theta) - 1, math.sin(theta))
    b = f_v + f_dv * z
    c = f_h * z + f_hb * (1 - 1 / (z + 1))
    d = np.sqrt(complex(b * b + 4 * c))
    return max((b + d) / 2, (b - d) / 2, key=lambda lam: lam.real)


def hopf_control(mod, n_cars: int, h: float, a_low: float, mode: int = 1) -> float:
    """a_H: the control value between a_low (the farthest into the unstable side) and the neutral curve's a_n(h)
    where ring mode ``mode`` is neutral (brentq on the generated ``growth_rate`` at theta = 2 pi mode / N). Raises
    TravellingWaveError when the mode is stable at a_low."""
    plain = getattr(mod, "__plain_module__", mod)
    name, control = plain.MODEL.get("name"), plain.CONTROL
    side = control_side(mod)
    theta = 2 * math.pi * mode / n_cars

    def growth(a: float) -> float:
        return float(plain.growth_rate(theta, h, *law_values(mod, **{control: a})))

    a_n = float(plain.neutral_curve(h, *law_values(mod)))
    if not math.isfinite(a_n):
        raise TravellingWaveError(f"{name}: no neutral curve at h = {h:g} (neutral_curve is nan): no jam branch to follow")
    a_top = a_n * (1 + side * 1e-6)  # just on the stable side of the neutral curve
    if not growth(a_low) > 0:
        raise TravellingWaveError(f"{name}: ring mode {mode} of N = {n_cars} cars at h = {h:g} is stable at {control} = "
                                  f"{a_low:g} (growth rate {growth(a_low):.3g}): no jam {past_critical(side)} it to follow")
    if not growth(a_top) < 0:
        raise TravellingWaveError(f"{name}: ring mode {mode} of N = {n_cars} at h = {h:g} still grows at {control} = "
                                  f"{a_top:g}, {past_critical(-side)} the neutral curve's a_n(h): cannot bracket its neutral point")
    return float(brentq(growth, min(a_low, a_top), max(a_low, a_top), xtol=1e-14, rtol=1e-14))



def record(wave: LawWave) -> JamRecord:
    """The :class:`JamRecord` of a solved wave."""
    f, speeds = np.asarray(wave.f), wave.speeds()
    h_max, h_min = wave.h + float(f.max()), wave.h + float(f.min())
    return JamRecord(wave.control, wave.v, wave.u - wave.v * wave.h, wave.u, h_max, h_min, h_max - h_min,
                     float(speeds.min()), float(speeds.max()), wave.residual, wave.p, wave)


def _tail(f: np.ndarray) -> float:
    spec = np.abs(np.fft.rfft(f))
    return float(spec[2 * len(spec) // 3:].max() / spec.max())


def resolved(wave: LawWave) -> LawWave:
    """The wave re-solved on finer grids (x 3/2 points per car) until its headway spectrum is resolved."""
    while _tail(np.asarray(wave.f)) > SPECTRAL_TAIL:
        p = math.ceil(1.5 * wave.p)
        if p > P_MAX:
            raise UnresolvedJam(f"{wave.mod.MODEL.get('name')}: the jam at {wave.mod.CONTROL} = {wave.control:g} is not "
                                      f"resolved on {wave.p} points per car (spectral tail {_tail(np.asarray(wave.f)):.2g} > "
                                      f"{SPECTRAL_TAIL:g}) and P_MAX = {P_MAX}")
        X = resample(np.asarray(wave.X), wave.n_cars * p)
        wave = solve(wave.mod, wave.n_cars, p, wave.h, wave.values, X, wave.v, wave.u)
    return wave


def _first(mod, n_cars: int, h: float, a_h: float, p: int, side: int = 1) -> LawWave:
    """The wave at a_H (1 - side START) from a sinusoid of ring mode 1 moving at its linear phase speed."""
    name = mod.MODEL.get("name")
    a = a_h * (1 - side * START)
    theta = 2 * math.pi / n_cars
    v0 = abs(ring_mode(mod, n_cars, h, a_h).imag) / theta
    values = law_values(mod, **{mod.CONTROL: a})
    u0 = float(getattr(mod, "__plain_module__", mod).equilibrium_speed(h, *values))  # values: every parameter
    x = np.arange(n_cars * p) / p
    for amp in START_AMPLITUDES:
        X0 = headway_to_positions(0.5 * amp * h * np.cos(theta * x), p)
        try:
            return resolved(solve(mod, n_cars, p, h, values, X0, v0, u0))
        except TravellingWaveError:
            continue
    raise TravellingWaveError(f"{name}: no jam found at {mod.CONTROL} = {a:g} just {past_critical(side)} the ring's Hopf "
                              f"point {mod.CONTROL}_H = {a_h:g} (N = {n_cars}, h = {h:g}) from sinusoids of {START_AMPLITUDES} h")


def _step(prev: LawWave, last: LawWave, a: float) -> LawWave:
    """Newton at control a from the secant through the two last waves (the last alone when the grids differ)."""
    values = law_values(last.mod, **{last.mod.CONTROL: a})
    X, v, u = np.asarray(last.X), last.v, last.u
    if prev is not None and prev.p == last.p and prev.control != last.control:
        t = (a - last.control) / (last.control - prev.control)
        X, v, u = X + t * (X - np.asarray(prev.X)), v + t * (v - prev.v), u + t * (u - prev.u)
    return resolved(solve(last.mod, last.n_cars, last.p, last.h, values, X, v, u))


def jam_branch(model, n_cars: int, h: float, a_values, p: int = 2) -> JamBranch:
    """The exact one-jam travelling wave of a law on N = n_cars cars at mean headway h, at each control value
    of ``a_values`` beyond the ring's Hopf point a_H (module docstring: below it, or above it for a law with
    CONTROL_SIDE = -1), followed from a_H into the unstable side.

    Parameters
    ----------
    model : module, str or Path
        A generated law module (plain, or bound: its other parameters as bound), its path or its name.
    n_cars : int
        Cars on the ring (>= 8).
    h : float
        The mean headway (kept fixed: the ring's length is N h).
    a_values : sequence of float
        Values of the law's CONTROL, each beyond a_H; solved in order from a_H (descending for CONTROL_SIDE +1).
    p : int
        Grid points per car to start with (refined as the jam sharpens).

    Returns
    -------
    JamBranch
        ``records`` (one :class:`JamRecord` per value reached, in that order) and ``stopped_by``: "reached ..." or why
        the branch stopped early (Newton failing at the smallest step, a headway at or below H_MIN, a jam not
        resolved on P_MAX points per car).
    """
    mod = load_generated(model)
    plain = getattr(mod, "__plain_module__", mod)
    if not is_law(mod):
        raise ValueError(f"{plain.MODEL.get('name')}: jam_branch needs a law module (family 'law', x_n'' = F(h, dv, v, "
                         f"h_back)), got family {plain.MODEL.get('family')!r}")
    name, control = plain.MODEL.get("name"), plain.CONTROL
    side = control_side(mod)
    if isinstance(n_cars, bool) or not isinstance(n_cars, int) or n_cars < 8:
        raise ValueError(f"{name}: jam_branch needs n_cars an integer >= 8, got {n_cars!r}")
    if not (isinstance(p, int) and p >= 1):
        raise ValueError(f"{name}: jam_branch needs p an integer >= 1, got {p!r}")
    targets = unstable_first(mod, a_values)  # from a_H into the unstable side
    if not targets or not all(math.isfinite(a) and a > 0 for a in targets):
        raise ValueError(f"{name}: jam_branch needs positive finite values of {control}, got {list(a_values)!r}")
    if not (math.isfinite(h) and h > float(getattr(plain, "H_MIN", 0.0))):
        raise ValueError(f"{name}: jam_branch needs a mean headway h > H_MIN = {getattr(plain, 'H_MIN', 0.0)}, got {h!r}")
    a_h = hopf_control(mod, n_cars, float(h), targets[-1])
    # a_H is brentq's root to 1e-14 relative: a first value at a_H (1 - side START) computed from another estimate of it
    # may lie above this one by rounding, and is the start itself
    if side * (targets[0] - a_h * (1 - side * START) * (1 + side * 1e-12)) > 0:
        raise TravellingWaveError(f"{name}: {control} = {targets[0]:g} is not {past_critical(side)} the ring's Hopf point "
                                  f"{control}_H = {a_h:.6g} (N = {n_cars}, h = {h:g}) by {START:g} {control}_H: the uniform "
                                  "flow is stable to the ring's modes there, no jam")
    h_min_law = float(getattr(plain, "H_MIN", -math.inf))
    prev, last = None, _first(mod, n_cars, float(h), a_h, p, side)
    records: list[JamRecord] = []
    stopped = f"reached {control} = {targets[-1]:.6g}"
    for target in targets:
        while side * (last.control - target) > 0:
            step = min(MAX_STEP * a_h, abs(last.control - target))
            for _ in range(HALVINGS + 1):
                try:
                    nxt = last.control - side * step
                    new = _step(prev, last, max(target, nxt) if side == 1 else min(target, nxt))
                    break
                except UnresolvedJam as exc:
                    return JamBranch(n_cars, float(h), a_h, records, str(exc))
                except TravellingWaveError:
                    step *= 0.5
            else:
                return JamBranch(n_cars, float(h), a_h, records, f"Newton's method failed at the smallest step "
                                 f"({step:.3g}) {past_critical(side)} {control} = {last.control:.6g}")
            prev, last = last, new
            if last.h + float(np.min(last.f)) <= h_min_law:
                return JamBranch(n_cars, float(h), a_h, records, f"collision: headway {last.h + float(np.min(last.f)):.4g} "
                                 f"<= H_MIN = {h_min_law:g} at {control} = {last.control:.6g}")
        records.append(record(last))
    return JamBranch(n_cars, float(h), a_h, records, stopped)
