"""Fig. 2: the steady profile of the RK4 runs against the exact travelling wave, with tolerances from their errors.

The validator's quick rings (eps, N) = (1/2, 32) and (1/4, 64), from its initial profile (the paper's, section 3.3),
at its dt = 1/16, run past the steady-state test until the transient is below 1e-3 of what remains. That remaining
distance to the Newton wave (runtime.traffic.travelling) has two sources, each measured here:

* the wave's own discretisation: E_w, the distance between the waves at p and 2p points per car (measured 3e-12
  and 1.3e-11 relative to eps A: Newton's round-off, the spectral derivatives being converged);
* RK4's truncation: the same run continued at dt/2 and dt/4. A fourth-order method puts its steady profile
  C dt^4 from the exact one, so d(dt) / d(dt/2) = 16 (measured 16.0-16.2) and E_rk(dt) = (16/15) (d(dt) - d(dt/2))
  (Richardson). d is measured against the 2p wave.

Asserted: the ratios are 16 within the scatter of d with the lattice phase (+-3 % at eps = 1/2), so the RK4 profile
converges to the Newton wave at fourth order (a different equation would leave d(dt/2) ~ d(dt), a lower order a ratio
<= 8); d(1/16) <= 1.1 (E_rk + E_w), the 10 % for that phase scatter; and the validator's profile fit
(runtime.traffic.validate._profile_fit, the numbers of the report's Fig. 2 table) of the RK4 profile and of the wave at
the same shift differ by no more than the distance allows: the RMS misfit by at most the RMS difference of the data
(the minimum over the fit parameters of a norm is 1-Lipschitz in the data), z+ and z- by the linearised bound
|d data|_2 / sigma_min(J), J the fit's Jacobian, plus curve_fit's own tolerance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from runtime.traffic.simulate import simulate
from runtime.traffic.steady import Aligner
from runtime.traffic.travelling import points_per_car, travelling_wave
from runtime.traffic.validate import _profile_fit
from tests.conftest import load_generated

DT = 2.0**-4  # the validator's step
RINGS = [(0.5, 32), (0.25, 64)]
T_FIRST = 15000.0  # relaxation time 664 at (1/4, 64): the transient is e^-22 of the initial distance
T_CONTINUE = 8000.0  # from the dt state to the dt/2 state: e^-12 of their difference
CURVE_FIT_XTOL = 1.49012e-8  # scipy's default relative tolerance on the parameters


def _jacobian(mod, z: np.ndarray, zp: float, zm: float) -> np.ndarray:
    """d R(z; z+, z-) / d(z+, z-) of eq. (zero-pbc), by central differences (R is smooth: error ~1e-10)."""
    def model(a, b):
        return np.array([mod.kink_profile(x, a, b) for x in z])

    h = 1e-5
    return np.stack([(model(zp + h, zm) - model(zp - h, zm)) / (2 * h), (model(zp, zm + h) - model(zp, zm - h)) / (2 * h)],
                    axis=1)


@pytest.fixture(scope="module")
def rings():
    """Per ring: the RK4 state at dt, the distances d(dt), d(dt/2), d(dt/4) to the 2p wave, E_w, and the waves."""
    mod = load_generated("gov_paper")
    out = {}
    for eps, n_cars in RINGS:
        p = points_per_car(mod, eps)
        wave, fine = travelling_wave(mod, eps, n_cars), travelling_wave(mod, eps, n_cars, p=2 * p)
        aligner = Aligner(fine)
        e_wave = aligner.align(wave.f[::p])[1]
        first = simulate(mod, n_cars, eps=eps, dt=DT, t_max=T_FIRST, init="paper-exact")
        distances, state = [aligner.align(first.r)[1]], (first.r, first.v)
        for dt in (DT / 2, DT / 4):
            res = simulate(mod, n_cars, eps=eps, dt=dt, t_max=T_CONTINUE, init="state", state=state)
            distances.append(aligner.align(res.r)[1])
            state = (res.r, res.v)
        out[eps] = (mod, first, np.array(distances), e_wave, aligner)
    return out


@pytest.mark.parametrize(("eps", "n_cars"), RINGS)
def test_rk4_steady_profile_converges_to_the_newton_wave_at_fourth_order(rings, eps, n_cars):
    _, _, d, e_wave, _ = rings[eps]
    assert e_wave < 1e-10
    ratios = d[:-1] / d[1:]
    assert np.all((ratios > 14) & (ratios < 18)), ratios
    e_rk = 16 / 15 * (d[0] - d[1])
    assert d[0] <= 1.1 * (e_rk + e_wave)
    assert d[2] > 10 * e_wave  # dt/4 still resolves RK4 above the wave's error (else the last ratio means nothing)


@pytest.mark.parametrize(("eps", "n_cars"), RINGS)
def test_steady_amplitude_is_the_newton_waves_within_rk4_error(rings, eps, n_cars):
    """The run's recorded jam amplitude (h_max - h_min) / (2 eps) at its last sample against the wave's at the same
    phase, max_n f(n + s) - min_n f(n + s): each extreme moves by at most the max-norm of r - f, <= sqrt(N) x its RMS,
    and that RMS is (E_rk + E_w) eps A_wave (to 10 %). Relative to A this is ~2e-6: the theory test of
    test_runtime.py allows eps^2 (the theory's own correction); this one is RK4's error."""
    mod, first, d, e_wave, aligner = rings[eps]
    shift, _ = aligner.align(first.r)
    f = aligner.shifted(shift)
    run = (first.h_max[-1] - first.h_min[-1]) / (2 * eps)
    assert run == pytest.approx((first.r.max() - first.r.min()) / (2 * eps), rel=1e-14)  # the last sample is r
    wave = (f.max() - f.min()) / (2 * eps)
    e_rk = 16 / 15 * (d[0] - d[1])
    assert abs(run - wave) <= math.sqrt(n_cars) * 1.1 * (e_rk + e_wave) * aligner.wave.amplitude
    assert abs(run / mod.AMPLITUDE - 1) < eps**2  # and the theory, as in test_runtime.py


@pytest.mark.parametrize(("eps", "n_cars"), RINGS)
def test_fig2_profile_fit_of_the_run_is_that_of_the_wave(rings, eps, n_cars):
    mod, first, d, _, aligner = rings[eps]
    r = first.r
    shift, distance = aligner.align(r)
    assert distance == d[0]
    wave_at_cars = aligner.shifted(shift)
    run_r, run_zp, run_zm, run_rms = _profile_fit(mod, eps, r)
    wave_r, wave_zp, wave_zm, wave_rms = _profile_fit(mod, eps, wave_at_cars)
    assert np.max(np.abs(run_r - wave_r)) < 1e-5  # rolled by the same number of cars (else the fits are not comparable)
    # RMS of r / (eps A) between the two: the distance is relative to eps x the wave's own amplitude
    data_rms = distance * aligner.wave.amplitude / mod.AMPLITUDE
    assert data_rms == pytest.approx(np.sqrt(np.mean((run_r - wave_r) ** 2)) / (eps * mod.AMPLITUDE), rel=1e-6)
    assert abs(run_rms - wave_rms) <= data_rms * (1 + 1e-6)
    z = eps * math.sqrt(6 * mod.GAMMA_STAR) * np.arange(n_cars, dtype=float)
    sigma_min = np.linalg.svd(_jacobian(mod, z, wave_zp, wave_zm), compute_uv=False)[-1]
    bound = data_rms * math.sqrt(n_cars) / sigma_min
    assert abs(run_zp - wave_zp) <= 2 * bound + 2 * CURVE_FIT_XTOL * abs(wave_zp)
    assert abs(run_zm - wave_zm) <= 2 * bound + 2 * CURVE_FIT_XTOL * abs(wave_zm)


def test_fig2_misfit_to_the_theory_shrinks_with_eps(rings):
    """The report's RMS of r / (eps A) - R(z) is the weakly nonlinear theory's next order: measured 0.161 at eps = 1/2
    and 0.041 at 1/4 (ratio 0.254, about eps^2); bound: it must fall at least like eps."""
    rms = {eps: _profile_fit(mod, eps, first.r)[3] for eps, (mod, first, *_rest) in rings.items()}
    assert rms[0.25] < 0.35 * rms[0.5]
