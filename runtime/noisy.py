"""Noisy RK4 for the granular family (eq. 1d_powder), the whole time loop compiled.

How the noise enters. f_n(t) is a fresh random number per particle per time step, held
constant during the step: the four RK4 stages of a step see the same f_n (the forcing is
piecewise constant, which RK4 then integrates like any other smooth-in-the-step term). This
is what the paper's "uniform random number between -X and X for f_n(t)" with the classical
Runge-Kutta method amounts to. Its intensity as a white noise is therefore
Gamma = Var(f) dt (<int f dt int f dt> over a step = Var(f) dt^2): X^2 dt / 3 for the uniform
noise, and the Gaussian option draws N(0, X^2/3), the same variance. At fixed X the
intensity scales with dt (halving dt halves Gamma): the paper's dt = 1/16 is part of the
setup. ``conserve=True`` removes the mean of f over the particles at each step (a noise
that conserves sum h_n, the ring length), an experiment beside the paper's setup.

The random numbers come from a numpy Generator (PCG64) passed into the compiled loop (numba
draws the same stream as numpy's own methods); one Generator per run, from
``SeedSequence.spawn``, so a run does not depend on which worker ran it.

Observables, sampled every ``steps_per_sample`` steps (the paper: interval 1):
* ``rho``: the paper's rho(t) = (1/N) sum_n 1/h_n, exactly as printed (paper-notes item 10);
* ``mean_h``: (1/N) sum h_n = L(t)/N (the ring length is not conserved by this noise);
* ``modes``: rho_m(t) = sum_n exp(2 pi i m x_n / L(t)) for the requested m, i.e. k = 2 pi m / L;
* ``detector``: the number of particles in a window [0, w) fixed on the ring, divided by w;
* ``x_cm``: the centre of mass.
Positions are x_n = X_cm + y_n with y_0 = 0, y_{n+1} = y_n + h_n and the mean of y removed;
the centre of mass moves as V_cm' = zeta (mean_n U~(m_n) - V_cm), X_cm' = V_cm (the sum over
particles of x_n'' = zeta [U~((h_n + h_{n-1})/2) - x_n'] + T [phi'(h_n) - phi'(h_{n-1})], the
model of eq. (powder) whose differences give eq. (1d_powder)), integrated with the same
RK4 stages.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from .integrate import STATUS_COLLISION, STATUS_NONFINITE, compiled_template
from .loader import load_generated

NOISE_KINDS = ("uniform", "gaussian")

NOISY_TEMPLATE = '''"""Noisy RK4 stepper for {generated} (written by runtime.noisy; do not edit)."""
import math

import numpy as np
from numba import njit

import {module} as _model
from {module} import bond, force

# the generated modules' flags (no reassociation; NaN and infinity keep their meaning)
FAST = {{"nsz", "arcp", "contract", "afn"}}
# the sum of U~ over the bonds (the centre-of-mass drive) may be reassociated: it is
# vectorised that way, still deterministic on a given machine
SUM = {{"nsz", "arcp", "contract", "afn", "reassoc"}}
# True when the generated module has site_tanh, bond_from and force_from (derive.emit.shared_tanh_forms:
# U~ and phi' through one tanh per site); modules without them, or older ones, use bond and force
SHARED_TANH = getattr(_model, "SHARED_TANH", False)

if SHARED_TANH:
    from {module} import bond_from, force_from, site_tanh

    @njit(cache=True, fastmath=FAST, error_model="numpy")
    def evaluate(y, s, ub, f):
        """ub[i] = U~((y_i + y_(i+1))/2) at the bonds and f[i] = phi'(y_i) at the sites from one
        tanh per particle, s_i = site_tanh(y_i): the one pass per stage that evaluates the model.
        Two loops: a single one would carry s_(i+1) from one iteration to the next and not vectorise."""
        n = y.shape[0]
        for i in range(n):
            s[i] = site_tanh(y[i])
        for i in range(n - 1):
            ub[i] = bond_from(s[i], s[i + 1])
            f[i] = force_from(s[i])
        ub[n - 1] = bond_from(s[n - 1], s[0])
        f[n - 1] = force_from(s[n - 1])
else:
    @njit(cache=True, fastmath=FAST, error_model="numpy")
    def evaluate(y, s, ub, f):
        """ub[i] = U~((y_i + y_(i+1))/2) at the bonds and f[i] = phi'(y_i) at the sites (s unused):
        the one pass per stage that evaluates the model (two tanh per particle for tanh models)."""
        n = y.shape[0]
        for i in range(n - 1):
            ub[i] = bond(0.5 * (y[i] + y[i + 1]))
            f[i] = force(y[i])
        ub[n - 1] = bond(0.5 * (y[n - 1] + y[0]))
        f[n - 1] = force(y[n - 1])


@njit(cache=True, fastmath=SUM, error_model="numpy")
def mean(x):
    total = 0.0
    for i in range(x.shape[0]):
        total += x[i]
    return total / x.shape[0]


@njit(fastmath=FAST, error_model="numpy", inline="always")
def _slope(ub, f, noise, tv, zeta, T, i, ahead, behind):
    """dv_i/dt of eq. (1d_powder) at velocity tv."""
    return zeta * (ub[i] - ub[behind] - tv) + T * (f[ahead] + f[behind] - 2.0 * f[i]) + noise[i]


@njit(fastmath=FAST, error_model="numpy", inline="always")
def _stage(h, v, ub, f, noise, k_prev, c_prev, k, c_next, y, zeta, T, i, ahead, behind):
    """Particle i at an RK4 stage: velocity v + c_prev k_prev, slope k, and its headway at the next stage."""
    tv = v[i] + c_prev * k_prev[i]
    k[i] = _slope(ub, f, noise, tv, zeta, T, i, ahead, behind)
    y[i] = h[i] + c_next * tv


@njit(fastmath=FAST, error_model="numpy", inline="always")
def _stage_pass(h, v, ub, f, noise, k_prev, c_prev, k, c_next, y, zeta, T):
    n = h.shape[0]
    _stage(h, v, ub, f, noise, k_prev, c_prev, k, c_next, y, zeta, T, 0, 1, n - 1)
    for i in range(1, n - 1):
        _stage(h, v, ub, f, noise, k_prev, c_prev, k, c_next, y, zeta, T, i, i + 1, i - 1)
    _stage(h, v, ub, f, noise, k_prev, c_prev, k, c_next, y, zeta, T, n - 1, 0, n - 2)


@njit(fastmath=FAST, error_model="numpy", inline="always")
def _finish(h, v, ub, f, noise, k1, k2, k3, y, zeta, T, dt, half, sixth, i, ahead, behind):
    """Particle i after the fourth stage: the RK4 update of h_i, v_i (position slopes are the
    stage velocities) and its next headway into y. The finite/positive check is a separate
    loop (_healthy): folded in here it cost ~0.5 ns per particle-step more (it kept the update
    loop from vectorising as cleanly)."""
    v2 = v[i] + half * k1[i]
    v3 = v[i] + half * k2[i]
    v4 = v[i] + dt * k3[i]
    k4 = _slope(ub, f, noise, v4, zeta, T, i, ahead, behind)
    h_new = h[i] + sixth * (v[i] + 2.0 * (v2 + v3) + v4)
    v_new = v[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4)
    h[i] = h_new
    v[i] = v_new
    y[i] = h_new


@njit(fastmath=FAST, error_model="numpy", inline="always")
def _healthy(h, v):
    """True when every h_i > 0 and every h_i, v_i is finite: a branch-free reduction that vectorises
    (a NaN compares false; fastmath's nnan is off, so the comparisons keep their meaning)."""
    ok = True
    for i in range(h.shape[0]):
        ok = ok & (h[i] > 0.0) & (h[i] < math.inf) & (abs(v[i]) < math.inf)
    return ok


@njit(cache=True)
def _draw(rng, noise, amplitude, gaussian, conserve):
    n = noise.shape[0]
    if gaussian:
        sd = amplitude / math.sqrt(3.0)
        for i in range(n):
            noise[i] = sd * rng.standard_normal()
    else:
        for i in range(n):
            noise[i] = rng.uniform(-amplitude, amplitude)
    if conserve:
        total = 0.0
        for i in range(n):
            total += noise[i]
        total /= n
        for i in range(n):
            noise[i] -= total


@njit(cache=True, inline="always")
def _cis(s):
    """exp(2 pi i s) for 0 <= s <= 1 in straight-line arithmetic, so the loop over particles vectorises
    (numba's math.cos and math.sin are scalar libm calls: ~2 of the ~33 ns per particle-step at the paper's
    sampling interval 1). 4 s = q + f with q = round(4 s) from the rounding constant 1.5 2^52 (exact, and
    its low bits are q) and |f| <= 1/2, exact by Sterbenz; the angle a = f pi/2 (|a| <= pi/4, one rounding,
    as the libm phase 2 pi s had) gets sin and cos from their Taylor series to a^17 and a^16 (truncation
    < 1e-17 at pi/4), and i^q rotates the result by swaps and sign flips (selects, no branch)."""
    t = 4.0 * s + 6755399441055744.0  # 1.5 2^52 + q
    q = np.float64(t).view(np.int64)
    f = 4.0 * s - (t - 6755399441055744.0)
    a = f * 1.5707963267948966
    w = a * a
    sn = a + a * w * (-1.0 / 6.0 + w * (1.0 / 120.0 + w * (-1.0 / 5040.0 + w * (1.0 / 362880.0 + w * (
        -1.0 / 39916800.0 + w * (1.0 / 6227020800.0 + w * (-1.0 / 1307674368000.0 + w * (
            1.0 / 355687428096000.0))))))))
    cs = 1.0 + w * (-0.5 + w * (1.0 / 24.0 + w * (-1.0 / 720.0 + w * (1.0 / 40320.0 + w * (
        -1.0 / 3628800.0 + w * (1.0 / 479001600.0 + w * (-1.0 / 87178291200.0 + w * (
            1.0 / 20922789888000.0))))))))
    odd = (q & 1) == 1
    re = sn if odd else cs
    im = cs if odd else sn
    re = -re if ((q + 1) & 2) != 0 else re  # quadrants 1 and 2
    im = -im if (q & 2) != 0 else im  # quadrants 2 and 3
    return complex(re, im)


@njit(cache=True)
def _observe(h, x_cm, modes, width, sample, rho, mean_h, rho_modes, detector, x_store, y, squares):
    """The observables of one sample. rho_m = sum_n z_n^m with z_n = exp(2 pi i x_n / L): row k < len - 1 of
    squares holds z^(2^k) for every particle (2^(len - 2) <= the largest mode) and the last row is scratch;
    z^m is the product over m's set bits, in ascending order (so the paper's modes 1, 2, ..., 32 cost 5
    squarings per particle, and a power of two is the square itself). The work goes in passes over the
    particles, one per square and one per mode, rather than all modes per particle in turn: the bit loop per
    particle and mode was branchy and kept anything from vectorising (~5 of the ~36 ns per particle-step
    went to this function at the paper's sampling interval 1). The sums run in particle order as before."""
    n = h.shape[0]
    inv = 0.0
    total = 0.0
    for i in range(n):
        inv += 1.0 / h[i]
        total += h[i]
    rho[sample] = inv / n
    mean_h[sample] = total / n
    x_store[sample] = x_cm
    length = total
    acc = 0.0
    for i in range(n):
        y[i] = acc
        acc += h[i]
    shift = 0.0
    for i in range(n):
        shift += y[i]
    shift = x_cm - shift / n
    count = 0
    for i in range(n):
        x = y[i] + shift
        u = x - length * math.floor(x / length)
        if u < width:
            count += 1
        squares[0, i] = _cis(u / length)
    bits = squares.shape[0] - 1
    for k in range(1, bits):
        for i in range(n):
            squares[k, i] = squares[k - 1, i] * squares[k - 1, i]
    power = squares[bits]
    for j in range(modes.shape[0]):
        m = modes[j]
        k = 0
        while not (m >> k) & 1:
            k += 1
        if m == 1 << k:  # a power of two: the square itself
            row = squares[k]
        else:
            row = power
            for i in range(n):
                power[i] = squares[k, i]
            m >>= k + 1
            k += 1
            while m > 0:
                if m & 1:
                    for i in range(n):
                        power[i] *= squares[k, i]
                m >>= 1
                k += 1
        sum_m = complex(0.0, 0.0)
        for i in range(n):
            sum_m += row[i]
        rho_modes[sample, j] = sum_m
    detector[sample] = count / width


@njit(cache=True, fastmath=FAST, error_model="numpy")
def advance(h, v, state, zeta, T, dt, n_samples, steps_per_sample, rng, amplitude, gaussian, conserve,
            work, modes, width, rho, mean_h, rho_modes, detector, x_store):
    """RK4 with noise for n_samples * steps_per_sample steps in place; returns (status, step, particle).

    state = [X_cm, V_cm] (updated in place); work is a (9, N) scratch array; modes must be
    ascending positive integers. status: 0 ok, 1 a non-finite value, 2 a headway <= 0. The
    noise of a step is drawn once and used in all four stages. h, v finite on entry.
    """
    n = h.shape[0]
    y, ub, f, k1, k2, k3, noise, scratch, s = (work[0], work[1], work[2], work[3], work[4], work[5], work[6],
                                                work[7], work[8])
    half, sixth = 0.5 * dt, dt / 6.0
    bits = 1  # z^(2^k) for k < bits covers the largest mode
    while modes.shape[0] > 0 and (1 << bits) <= modes[modes.shape[0] - 1]:
        bits += 1
    squares = np.empty((bits + 1, n), dtype=np.complex128)  # z^(2^k) per particle, and a scratch row
    for i in range(n):
        y[i] = h[i]
        noise[i] = 0.0
    step = 0
    for sample in range(n_samples):
        for _ in range(steps_per_sample):
            if amplitude != 0.0:
                _draw(rng, noise, amplitude, gaussian, conserve)
            xc, vc = state[0], state[1]
            evaluate(y, s, ub, f)
            a1 = zeta * (mean(ub) - vc)
            _stage_pass(h, v, ub, f, noise, v, 0.0, k1, half, y, zeta, T)
            evaluate(y, s, ub, f)
            a2 = zeta * (mean(ub) - (vc + half * a1))
            _stage_pass(h, v, ub, f, noise, k1, half, k2, half, y, zeta, T)
            evaluate(y, s, ub, f)
            a3 = zeta * (mean(ub) - (vc + half * a2))
            _stage_pass(h, v, ub, f, noise, k2, half, k3, dt, y, zeta, T)
            evaluate(y, s, ub, f)
            a4 = zeta * (mean(ub) - (vc + dt * a3))
            state[0] = xc + sixth * (vc + 2.0 * (vc + half * a1 + vc + half * a2) + vc + dt * a3)
            state[1] = vc + sixth * (a1 + 2.0 * (a2 + a3) + a4)
            _finish(h, v, ub, f, noise, k1, k2, k3, y, zeta, T, dt, half, sixth, 0, 1, n - 1)
            for i in range(1, n - 1):
                _finish(h, v, ub, f, noise, k1, k2, k3, y, zeta, T, dt, half, sixth, i, i + 1, i - 1)
            _finish(h, v, ub, f, noise, k1, k2, k3, y, zeta, T, dt, half, sixth, n - 1, 0, n - 2)
            step += 1
            if not _healthy(h, v):
                for i in range(n):
                    if not (math.isfinite(h[i]) and math.isfinite(v[i])):
                        return 1, step, i
                for i in range(n):
                    if h[i] <= 0.0:
                        return 2, step, i
                return 1, step, -1
        _observe(h, state[0], modes, width, sample, rho, mean_h, rho_modes, detector, x_store, scratch, squares)
    return 0, step, -1
'''


class NoisyRunError(RuntimeError):
    """A noisy run met a collision or a non-finite value (the message names time and particle)."""


@dataclass(frozen=True)
class NoisySetup:
    """One noisy run of eq. (1d_powder): the paper's section-4 setup by default (N = 256,
    mu = 1/64, X = 9/1024, uniform noise, dt = 1/16, t_max = 2^11, sampled at interval 1)."""

    N: int = 256
    mu: float = 1 / 64
    X: float = 9 / 1024
    noise: str = "uniform"
    conserve: bool = False
    dt: float = 1 / 16
    t_max: float = 2.0**11
    sample_interval: float = 1.0
    modes: tuple[int, ...] = (1, 2, 4, 8, 16, 32)
    detector_width: float = 8.0

    def check(self, model: str) -> None:
        """Raise ValueError naming the parameter when the setup is unusable."""
        def bad(name, why):
            raise ValueError(f"{model}: {name} = {getattr(self, name)!r}: {why}")

        if not (isinstance(self.N, int | np.integer) and self.N >= 3):
            bad("N", "need an integer >= 3 particles")
        if not (np.isfinite(self.mu) and self.mu < 1):
            bad("mu", "need T = T_c (1 - mu) > 0, i.e. a finite mu < 1")
        if not (np.isfinite(self.X) and self.X >= 0):
            bad("X", "the noise amplitude must be finite and >= 0")
        if self.noise not in NOISE_KINDS:
            bad("noise", f"expected one of {NOISE_KINDS}")
        if not (np.isfinite(self.dt) and self.dt > 0):
            bad("dt", "the time step must be > 0")
        steps = self.sample_interval / self.dt
        if not (self.sample_interval > 0 and abs(steps - round(steps)) < 1e-9 and round(steps) >= 1):
            bad("sample_interval", f"must be a positive multiple of dt = {self.dt}")
        if not (np.isfinite(self.t_max) and self.t_max >= self.sample_interval):
            bad("t_max", "need at least one sample interval")
        if any(int(m) != m or m < 1 for m in self.modes) or list(self.modes) != sorted(set(self.modes)):
            bad("modes", "need distinct ascending positive integers")
        if not (self.detector_width > 0):
            bad("detector_width", "must be > 0")

    @property
    def steps_per_sample(self) -> int:
        return round(self.sample_interval / self.dt)

    @property
    def n_samples(self) -> int:
        return int(np.floor(self.t_max / self.sample_interval + 1e-9))

    @property
    def noise_intensity(self) -> float:
        """Gamma = Var(f) dt: the white-noise intensity of the piecewise-constant forcing."""
        return self.X**2 / 3 * self.dt


def noisy_stepper(model: str | Path | ModuleType):
    """The compiled noisy stepper of a granular generated module."""
    mod = model if isinstance(model, ModuleType) else load_generated(model)
    if mod.MODEL.get("family") != "granular":
        raise ValueError(f"{mod.MODEL.get('name')}: not a granular model (family {mod.MODEL.get('family')!r}); "
                         "the noisy simulation needs U and phi")
    return mod, compiled_template(NOISY_TEMPLATE, mod, "hn_noisy").advance


def run_noisy(model: str | Path | ModuleType, setup: NoisySetup, seed: np.random.SeedSequence | int) -> dict[str, np.ndarray]:
    """One run from the uniform state h_n = h_c, h_n' = 0 (the paper's start); returns the sampled observables.

    The centre of mass starts at X_cm = 0 moving at V_cm = U~(h_c), the uniform flow's speed.
    """
    mod, advance = noisy_stepper(model)
    setup.check(mod.MODEL["name"])
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    rng = np.random.Generator(np.random.PCG64(seq))
    n, ns = setup.N, setup.n_samples
    h = np.full(n, mod.H_C)
    v = np.zeros(n)
    state = np.array([0.0, mod.U(mod.H_C)])
    out = {"rho": np.empty(ns), "mean_h": np.empty(ns), "modes": np.empty((ns, len(setup.modes)), dtype=complex),
           "detector": np.empty(ns), "x_cm": np.empty(ns)}
    temperature = mod.T_C * (1.0 - setup.mu)
    status, step, where = advance(h, v, state, mod.ZETA, temperature, setup.dt, ns, setup.steps_per_sample, rng,
                                  setup.X, setup.noise == "gaussian", setup.conserve, np.empty((9, n)),
                                  np.asarray(setup.modes, dtype=np.int64), setup.detector_width,
                                  out["rho"], out["mean_h"], out["modes"], out["detector"], out["x_cm"])
    if status != 0:
        what = {STATUS_NONFINITE: "a non-finite value", STATUS_COLLISION: "a collision (headway <= 0)"}[status]
        raise NoisyRunError(f"{mod.MODEL['name']}: {what} at t = {step * setup.dt:g} (step {step}), particle {where}, "
                            f"value h = {h[where] if where >= 0 else float('nan')!r}")
    out["t"] = setup.sample_interval * np.arange(1, ns + 1)
    out["h_final"], out["v_final"] = h, v
    return out
