"""Linear stability of the exact travelling wave of the ring: the slow relaxation of a jam.

A travelling wave of eq. (rOV2) is r_n(t) = f(n + v t) (:mod:`runtime.traffic.travelling`). A
perturbation r_n(t) = f(n + v t) + e^{lambda t} g(n + v t), g periodic with the ring length
N, solves to first order the quadratic eigenvalue problem

    lambda^2 g + lambda (2 v g' + a g) + (v^2 g'' + a v g' - a J[f] g) = 0,

    J[f] g (x) = U'(h + f(x+1)) V(h + f(x)) g(x+1)
                 + [U(h + f(x+1)) V'(h + f(x)) - U'(h + f(x)) V(h + f(x-1))] g(x)
                 - U(h + f(x)) V'(h + f(x-1)) g(x-1),

on the spectral grid of the travelling wave (p points per car: the shifts x +- 1 are index
shifts, g' and g'' are FFT derivatives). This is the Floquet problem of the lattice in the
co-moving frame (which is periodic in time with period 1/v); with p points per car the
spectrum holds copies lambda + 2 pi i k v, |k| < p/2.

The mean of the equation over the ring is (lambda^2 + a lambda) mean(g) = 0 exactly (the
coupling term telescopes), so every eigenvalue other than 0 and -a has a zero-mean
eigenvector; the mean (the change of the mean headway h, whose Jordan chain would make
lambda = 0 defective) is moved to the roots of lambda^2 + a lambda + a^2 by adding
a^2 mean(g) to the constant term. What remains at lambda = 0 is the translation of the wave
(g = f'); the slow eigenvalue is the next one, real and negative: the relaxation rate of a
kink pair (compare the generated ``relaxation_rate``, docs/slow_dynamics.md).

Eigenvalues near a target are found by shift-invert Arnoldi (scipy.sparse.linalg.eigs) on
the first-order companion form, whose inverse needs only an LU factorisation of the m x m
matrix Q(sigma) = K + sigma B + sigma^2 I; :func:`dense_spectrum` gives all of them
(scipy.linalg.eig) for small rings.

Uses :func:`runtime.traffic.travelling.travelling_wave` (the wave and its grid) and the generated module's ``site`` and
``site_slopes`` (U, V and U', V' of one headway), ``A_C``, ``H_C``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.sparse.linalg import LinearOperator, eigs

from ..core.bound import bind
from ..core.loader import load_generated
from .travelling import TravellingWave, travelling_wave


def spectral_matrices(m: int, p: int) -> tuple[np.ndarray, np.ndarray]:
    """Dense first and second derivative matrices (per car) on m periodic points of spacing 1/p.

    The Nyquist mode of an even grid gets no odd derivative (as in the travelling-wave solver).
    """
    k = 2 * np.pi * np.fft.fftfreq(m, d=1.0 / p)
    k_odd = k.copy()
    if m % 2 == 0:
        k_odd[m // 2] = 0.0
    eye_hat = np.fft.fft(np.eye(m), axis=0)
    d1 = np.real(np.fft.ifft(1j * k_odd[:, None] * eye_hat, axis=0))
    d2 = np.real(np.fft.ifft(-(k[:, None] ** 2) * eye_hat, axis=0))
    return d1, d2


@dataclass(frozen=True)
class Linearisation:
    """The quadratic pencil lambda^2 g + lambda B g + K g = 0 about one travelling wave."""

    wave: TravellingWave
    K: np.ndarray
    B: np.ndarray
    translation: np.ndarray  # f', the neutral mode (lambda = 0)

    @property
    def m(self) -> int:
        return len(self.wave.f)


def linearise(mod, wave: TravellingWave, mean_shift: bool = True) -> Linearisation:
    """K and B of the pencil about ``wave`` (see the module docstring).

    With ``mean_shift`` the mean mode is moved from lambda in {0, -a} to the roots of
    lambda^2 + a lambda + a^2 (adds a^2/m to every entry of K); no other eigenvalue changes.
    """
    m, p = len(wave.f), len(wave.x) // wave.n_cars
    a, h, v, f = wave.a, wave.h, wave.v, wave.f
    d1, d2 = spectral_matrices(m, p)
    site = np.vectorize(mod.site, otypes=[float, float])
    slopes = np.vectorize(mod.site_slopes, otypes=[float, float])
    u, w = site(h + f)
    du, dw = slopes(h + f)
    idx = np.arange(m)
    ahead, behind = (idx + p) % m, (idx - p) % m
    coupling = np.zeros((m, m))
    coupling[idx, ahead] += du[ahead] * w
    coupling[idx, idx] += u[ahead] * dw - du * w[behind]
    coupling[idx, behind] -= u * dw[behind]
    K = v * v * d2 + a * v * d1 - a * coupling
    if mean_shift:
        K = K + a * a / m
    B = 2 * v * d1 + a * np.eye(m)
    return Linearisation(wave, K, B, d1 @ f)


def residual(lin: Linearisation, lam: complex, g: np.ndarray) -> float:
    """|(lambda^2 + lambda B + K) g| / |g| (accuracy of an eigenpair)."""
    r = lam * lam * g + lam * (lin.B @ g) + lin.K @ g
    return float(np.linalg.norm(r) / np.linalg.norm(g))


def eigen_near(lin: Linearisation, sigma: float, count: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """The ``count`` eigenvalues nearest the real shift ``sigma`` and their g (columns).

    Shift-invert on the companion form y = (g, lambda g): (A - sigma)^{-1} needs only
    Q(sigma)^{-1}, Q = K + sigma B + sigma^2 I (LU, real).
    """
    m = lin.m
    Q = lin.K + sigma * lin.B + sigma * sigma * np.eye(m)
    lu = sla.lu_factor(Q)
    bs = lin.B + sigma * np.eye(m)

    def apply(y):
        b1, b2 = y[:m], y[m:]
        y1 = sla.lu_solve(lu, -b2 - bs @ b1) if np.isrealobj(y) else (
            sla.lu_solve(lu, np.real(-b2 - bs @ b1)) + 1j * sla.lu_solve(lu, np.imag(-b2 - bs @ b1)))
        return np.concatenate([y1, b1 + sigma * y1])

    op = LinearOperator((2 * m, 2 * m), matvec=apply, dtype=float)
    # a seeded start vector: ARPACK's own is random, and the last digits of the rate would vary from call to call
    start = np.random.default_rng(0).standard_normal(2 * m)
    mu, vecs = eigs(op, k=count, which="LM", tol=1e-13, ncv=max(4 * count, 40), v0=start)
    lam = sigma + 1.0 / mu
    order = np.argsort(np.abs(lam - sigma))
    return lam[order], vecs[:m, order]


def dense_spectrum(lin: Linearisation) -> np.ndarray:
    """All 2m eigenvalues of the pencil (companion form, scipy.linalg.eig); small rings only."""
    m = lin.m
    comp = np.zeros((2 * m, 2 * m))
    comp[:m, m:] = np.eye(m)
    comp[m:, :m] = -lin.K
    comp[m:, m:] = -lin.B
    return sla.eigvals(comp)


@dataclass(frozen=True)
class SlowMode:
    eps: float
    n_cars: int
    p: int
    rate: float  # -lambda of the slowest decaying real mode
    imag: float  # its imaginary part (should be ~ 0)
    translation: float  # |lambda| of the neutral translation mode (should be ~ 0)
    residual: float  # of the slow eigenpair
    neighbours: tuple[complex, ...]  # the other eigenvalues found near the shift


def slow_mode(model, eps: float, n_cars: int, p: int | None = None, guess: float | None = None,
              count: int = 8) -> SlowMode:
    """The slowest nonzero eigenvalue of the lattice about its kink-antikink travelling wave.

    a = a_c (1 - eps^2), h = h_c. ``guess`` (a rate) centres the shift; by default
    the generated relaxation_rate(eps, N) of the slow-dynamics theory. The translation mode (lambda ~ 0) is found
    among the eigenvalues near the shift and set aside; the slow mode is the remaining
    eigenvalue of largest real part among those with |Im| < its |Re| (the real relaxation).
    """
    mod = bind(load_generated(model))  # a plain parametric module at its defaults
    wave = travelling_wave(mod, eps, n_cars, p)
    lin = linearise(mod, wave)
    rate_guess = guess if guess is not None else float(mod.relaxation_rate(eps, n_cars))
    lam, vecs = eigen_near(lin, -0.5 * rate_guess, count)
    tiny = 1e-3 * rate_guess
    k0 = int(np.argmin(np.abs(lam)))
    trans = float(abs(lam[k0]))
    if trans > tiny:
        raise RuntimeError(f"no translation mode near 0 (nearest eigenvalue {lam[k0]:.3e})")
    rest = [k for k in range(len(lam)) if k != k0 and abs(lam[k].imag) < abs(lam[k].real)]
    if not rest:
        raise RuntimeError(f"no real slow mode near -{rate_guess:.3e}: found {lam}")
    k1 = max(rest, key=lambda k: lam[k].real)
    res = residual(lin, lam[k1], vecs[:, k1])
    others = tuple(complex(x) for i, x in enumerate(lam) if i not in (k0, k1))
    return SlowMode(eps, n_cars, len(wave.x) // n_cars, float(-lam[k1].real), float(lam[k1].imag), trans, res, others)


def floquet_multipliers(mod, wave: TravellingWave, rtol: float = 1e-12) -> np.ndarray:
    """Brute-force Floquet check: exponents lambda = v log(rho) of the lattice about the wave.

    The variational equation of eq. (rOV2) along r_n(t) = f(n + v t) (f interpolated
    spectrally) is integrated over one period 1/v (scipy DOP853) for all 2N unit vectors; after
    a period the wave has advanced by one car, so rho are the eigenvalues of S^-1 Phi(1/v), S
    the shift by one car. The mean mode is moved away as in :func:`linearise`
    (dv/dt gets -a^2 mean(dr)). Independent of the co-moving spectral grid.
    """
    from scipy.integrate import solve_ivp

    n_cars, p = wave.n_cars, len(wave.x) // wave.n_cars
    a, h, v = wave.a, wave.h, wave.v
    k = 2 * np.pi * np.fft.fftfreq(len(wave.f), d=1.0 / p)
    spectrum = np.fft.fft(wave.f)
    site = np.vectorize(mod.site, otypes=[float, float])
    slopes = np.vectorize(mod.site_slopes, otypes=[float, float])
    idx = np.arange(n_cars)
    ahead, behind = (idx + 1) % n_cars, (idx - 1) % n_cars

    def coupling(time):
        r = np.real(np.fft.ifft(spectrum * np.exp(1j * k * v * time)))[::p]
        u, w = site(h + r)
        du, dw = slopes(h + r)
        J = np.zeros((n_cars, n_cars))
        J[idx, ahead] += du[ahead] * w
        J[idx, idx] += u[ahead] * dw - du * w[behind]
        J[idx, behind] -= u * dw[behind]
        return J - a / n_cars  # the mean shift: a (J - a/N) dr = a J dr - a^2 mean(dr)

    def rhs(time, y):
        Y = y.reshape(2 * n_cars, 2 * n_cars)
        dr, dv = Y[:n_cars], Y[n_cars:]
        return np.concatenate([dv, a * (coupling(time) @ dr) - a * dv]).ravel()

    sol = solve_ivp(rhs, (0.0, 1.0 / v), np.eye(2 * n_cars).ravel(), method="DOP853", rtol=rtol, atol=rtol * 1e-2)
    phi = sol.y[:, -1].reshape(2 * n_cars, 2 * n_cars)
    back = np.concatenate([np.roll(np.arange(n_cars), 1), n_cars + np.roll(np.arange(n_cars), 1)])
    rho = sla.eigvals(phi[back])  # (S^-1 Phi)_ij = Phi_{i-1, j}
    return v * np.log(rho.astype(complex))
