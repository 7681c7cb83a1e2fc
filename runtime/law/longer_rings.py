"""A law's one-jam wave carried to longer rings at the same mean headway: what the jam becomes as N -> infinity.

A kink-antikink pair (an mKdV law, the U, V family) grows two plateaus as the ring grows at a fixed mean
headway h: the jam and free-flow headways converge to the binodal's, and the jam fraction is fixed by the lever
rule. A jam need not do that: it may keep a fixed core and a fixed number of excess cars while the rest of the
ring tends to the uniform flow at h (a solitary jam: then h_max - h ~ C / N). :func:`jam_ladder` tells the two
apart on the exact lattice. From a wave of :func:`runtime.law.jams.jam_branch` (N cars, h, the control fixed) it
grows the ring in steps, inserting grid points at the midpoints of the two plateaus (as
:func:`runtime.traffic.continuation.resize` does; by the lever rule, so that h stays fixed) and re-solving by
Newton's method at fixed h (the grid refined until the wave's spectrum is resolved, as along the jam
branch); steps shrink where Newton fails (a jam without flat plateaus takes small ones) and grow where it
succeeds. At each requested ring it records the wave's extremes, its plateau readings at the
midpoints, its speed and (h_max - h) N.

The positions X are spliced directly, as ramps of slope f per car: rebuilding X from a spliced headway profile
divides its spectrum by e^(i k) - 1, which can amplify the splice's leakage near k = 2 pi j.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..traffic.continuation import plateaus
from ..traffic.travelling import TravellingWaveError
from .jams import JamRecord, record, resolved
from .travelling import LawWave, solve

#: the first step lengthens the ring by this fraction; x 1.5 after a success (at most MAX_FRACTION), / 2 after a failure
FIRST_FRACTION = 0.25
MAX_FRACTION = 0.5
#: the largest grid (N p points) a ring may have: the Jacobian is dense (m^2 doubles)
M_MAX = 4096


@dataclass(frozen=True)
class LadderRung:
    """The wave on one ring of the ladder: its :class:`~runtime.law.jams.JamRecord`, the plateau readings at the
    midpoints between the mean-level crossings (nan where the wave crosses more than twice), and (h_max - h) N."""

    n_cars: int
    jam: JamRecord
    h_jam_mid: float
    h_free_mid: float
    excess: float

    def row(self) -> dict:
        return {"N": self.n_cars, **self.jam.row(), "h_jam_mid": self.h_jam_mid, "h_free_mid": self.h_free_mid,
                "excess": self.excess}


def splice_positions(X: np.ndarray, p: int, cuts: list[tuple[int, int, float]]) -> np.ndarray:
    """X with k grid points inserted after index i for each (i, k, f) of cuts, as a ramp of slope f per car
    (the headway f there), then made periodic (the ramps' net rise spread over the ring) with mean 0."""
    X = np.asarray(X, dtype=float)
    pieces, start, rise = [], 0, 0.0
    for i, k, f in sorted(cuts):
        pieces.append(X[start: i + 1] + rise)
        pieces.append(X[i] + rise + (f / p) * np.arange(1, k + 1))
        rise += k * f / p
        start = i + 1
    pieces.append(X[start:] + rise)
    out = np.concatenate(pieces)
    out -= rise * np.arange(len(out)) / len(out)
    return out - out.mean()


def grow(wave: LawWave, n_new: int) -> LawWave:
    """The wave on n_new > N cars at the same mean headway and parameter values (one Newton solve from the spliced
    guess of the module docstring); raises TravellingWaveError where Newton fails."""
    f, p, m = np.asarray(wave.f), wave.p, wave.n_cars * wave.p
    pl = plateaus(f, p, wave.h)
    if math.isfinite(pl.x_jam):
        i_jam, i_free = round(pl.x_jam * p) % m, round(pl.x_free * p) % m
    else:  # more than one jam's worth of crossings: at the extremes
        i_jam, i_free = int(np.argmin(f)), int(np.argmax(f))
    f_jam, f_free = float(f[i_jam]), float(f[i_free])
    q = p * (n_new - wave.n_cars)
    q_jam = round(q * f_free / (f_free - f_jam))  # q_jam f_jam + q_free f_free = 0: the mean headway stays h
    # a plateau of f at y0 is a ramp of X centred at y0 + 1/2 car (f(y) = X(y + 1) - X(y))
    cuts = [((i_jam + p // 2) % m, q_jam, f_jam), ((i_free + p // 2) % m, q - q_jam, f_free)]
    X = splice_positions(np.asarray(wave.X), p, cuts)
    return resolved(solve(wave.mod, n_new, p, wave.h, wave.values, X, wave.v, wave.u))


def rung(wave: LawWave) -> LadderRung:
    """The :class:`LadderRung` of a solved wave."""
    pl = plateaus(np.asarray(wave.f), wave.p, wave.h)
    jam = record(wave)
    return LadderRung(wave.n_cars, jam, pl.h_jam, pl.h_free, (jam.h_max - wave.h) * wave.n_cars)


def jam_ladder(wave: LawWave, rings, m_max: int = M_MAX) -> tuple[list[LadderRung], str]:
    """The wave carried to each ring size of ``rings`` (ascending, each > wave.n_cars) at its mean headway.

    Returns the rungs reached (the starting ring first) and why the ladder stopped ("reached N = ..." or the
    failure: Newton failing at a step of one car, or the grid exceeding m_max points)."""
    targets = sorted(int(n) for n in rings)
    if not targets or targets[0] <= wave.n_cars:
        raise ValueError(f"{wave.mod.MODEL.get('name')}: jam_ladder needs ring sizes above the wave's N = {wave.n_cars}, "
                         f"got {list(rings)!r}")
    rungs, fraction = [rung(wave)], FIRST_FRACTION
    for target in targets:
        if target * wave.p > m_max:  # checked on the current grid (resolved() may refine it on the way)
            return rungs, f"N = {target} needs {target * wave.p} grid points > m_max = {m_max}"
        while wave.n_cars < target:
            n_new = min(target, wave.n_cars + max(1, int(fraction * wave.n_cars)))
            try:
                wave = grow(wave, n_new)
            except TravellingWaveError:
                if n_new - wave.n_cars == 1:
                    return rungs, f"Newton's method failed growing the ring from N = {wave.n_cars} by one car"
                fraction /= 2
                continue
            fraction = min(MAX_FRACTION, 1.5 * fraction)
        rungs.append(rung(wave))
    return rungs, f"reached N = {targets[-1]}"
