"""The lattice eigenvalues of a law about its exact travelling wave: the slow relaxation of a jam.

A perturbation x_n(t) = n h + u t + X(y) + e^(lambda t) g(y), y = n + v t, g periodic on the ring, solves
to first order the quadratic eigenvalue problem lambda^2 g + lambda B g + K g = 0 with

    K = d residual / d X   (the Jacobian of :class:`runtime.law.lattice.LawRing`),
    B g = 2 v g' - F_dv (g(y+1) - g(y)) - F_v g,

(F_dv, F_v from ``acceleration_slopes`` along the wave): the Floquet problem of the lattice in the
co-moving frame, as :mod:`runtime.traffic.stability` for the U, V family, whose eigen solvers
(shift-invert Arnoldi on the companion form, the dense spectrum) are used as they are. Two eigenvalues
are 0 exactly: the wave's translation (g = X') and a common shift of every car (g = 1). The slow mode is
the next one, real and negative (compare the generated ``relaxation_rate`` in the mKdV case).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..traffic.stability import Linearisation, dense_spectrum, eigen_near, residual
from .lattice import LawRing
from .travelling import LawWave, travelling_wave


def linearise(wave: LawWave) -> Linearisation:
    """K and B of the pencil about ``wave`` (module docstring), in runtime.traffic.stability's form."""
    ring = LawRing(wave.mod, wave.n_cars, wave.p, wave.h)
    X, v = np.asarray(wave.X), wave.v
    K, _, _ = ring.jacobian(X, v, wave.u, wave.values)
    _, f_dv, f_v, _ = ring._slopes(*ring.arguments(X, v, wave.u), *wave.values)
    d1, _ = ring.matrices()
    rows = np.arange(ring.m)
    B = 2 * v * d1
    B[rows, ring.ahead] -= f_dv
    B[rows, rows] += f_dv - f_v
    return Linearisation(wave, K, B, d1 @ X)


@dataclass(frozen=True)
class SlowMode:
    eps: float
    n_cars: int
    p: int
    rate: float  # -lambda of the slowest decaying real mode
    imag: float
    neutral: tuple[complex, ...]  # the eigenvalues set aside as 0 (translation, common shift)
    residual: float
    neighbours: tuple[complex, ...]


def slow_mode(model, eps: float, n_cars: int, guess: float | None = None, p: int | None = None, count: int = 8) -> SlowMode:
    """The slowest nonzero eigenvalue of the lattice about the law's travelling wave at eps on n_cars cars.

    ``guess`` (a rate) centres the shift: by default the generated relaxation_rate(eps, N) (mKdV laws).
    The eigenvalues within 1e-3 guess of 0 are the neutral modes; the slow mode is the remaining one of
    largest real part with |Im| < |Re|.
    """
    wave = travelling_wave(model, eps, n_cars, p=p)
    mod = wave.mod
    if guess is None:
        if not hasattr(mod, "relaxation_rate"):
            raise ValueError(f"{mod.MODEL.get('name')}: give the rate guess (the law has no relaxation_rate)")
        guess = float(mod.relaxation_rate(eps, n_cars))
    lin = linearise(wave)
    lam, vecs = eigen_near(lin, -0.5 * guess, count)
    tiny = 1e-3 * guess
    neutral = [k for k in range(len(lam)) if abs(lam[k]) < tiny]
    rest = [k for k in range(len(lam)) if k not in neutral and abs(lam[k].imag) < abs(lam[k].real)]
    if not rest:
        raise RuntimeError(f"no real slow mode near -{guess:.3e}: found {lam}")
    k1 = max(rest, key=lambda k: lam[k].real)
    others = tuple(complex(x) for i, x in enumerate(lam) if i not in neutral and i != k1)
    return SlowMode(eps, n_cars, wave.p, float(-lam[k1].real), float(lam[k1].imag),
                    tuple(complex(lam[k]) for k in neutral), residual(lin, lam[k1], vecs[:, k1]), others)


__all__ = ["SlowMode", "dense_spectrum", "linearise", "slow_mode"]
