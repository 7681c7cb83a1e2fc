"""Steady-state test: does a simulated profile propagate rigidly as the exact travelling wave?

A state r_n of the ring is compared with the travelling wave f of :mod:`runtime.traffic.travelling`
in the co-moving frame: the shift s minimising RMS_n |r_n - f(n + s)| is found (f is
sampled at p points per car and interpolated spectrally, so the comparison stays exact for
sharp kinks), and the remaining RMS distance relative to the jam size eps A is the
measure. A run is declared steady when this distance stays below a tolerance at the last
two checks, and the shift then advances at the wave's speed. A state that oscillates
(pulses running through the free phase, as from the paper's profile at eps = 1/16) keeps
a large distance and is never declared steady; a run that settles on a different state is
reported as not converged, with its distance.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from .travelling import TravellingWave


class Aligner:
    """Compare lattice profiles with one travelling wave (precomputed spectrum)."""

    def __init__(self, wave: TravellingWave) -> None:
        self.wave = wave
        self.p = len(wave.x) // wave.n_cars
        self.k = 2 * np.pi * np.fft.fftfreq(len(wave.f), d=1.0 / self.p)
        self.spectrum = np.fft.fft(wave.f)

    def shifted(self, s: float) -> np.ndarray:
        """f(n + s) at the cars n = 0..N-1."""
        return np.real(np.fft.ifft(self.spectrum * np.exp(1j * self.k * s)))[:: self.p]

    def align(self, r: np.ndarray) -> tuple[float, float]:
        """(shift s in cars, RMS distance / (eps A)) of the best match r_n ~ f(n + s)."""
        f, p, n = self.wave.f, self.p, self.wave.n_cars
        # mean_n (r_n - f[n p + j])^2 for every grid shift j at once, by FFT correlations
        comb = np.zeros(len(f))
        comb[::p] = r
        ones = np.zeros(len(f))
        ones[::p] = 1.0
        cross = np.real(np.fft.ifft(np.conj(np.fft.fft(comb)) * self.spectrum))
        power = np.real(np.fft.ifft(np.conj(np.fft.fft(ones)) * np.fft.fft(f * f)))
        grid = (np.sum(r * r) + power - 2 * cross) / n
        s0 = int(np.argmin(grid)) / p
        # the offset from the best grid shift is minimised, not the shift itself: the bounded search's tolerance
        # has a part relative to its variable (1.5e-8 |x|), which at shifts of tens of cars would leave distances
        # of ~5e-8 above the true minimum
        best = minimize_scalar(lambda d: np.mean((r - self.shifted(s0 + d)) ** 2), bounds=(-1 / p, 1 / p),
                               method="bounded", options={"xatol": 1e-10})
        scale = self.wave.eps * self.wave.amplitude
        return float((s0 + best.x) % n), float(np.sqrt(best.fun) / scale)
