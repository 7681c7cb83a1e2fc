"""Calibration of fit_exponent's interval: on simulated ensembles with a known exponent, the nominal 95 % interval
must cover it in 95 +- a few % of repetitions.

Design. REPS independent ensembles per process (seeded), each fitted with its own bootstrap; the count of intervals
containing the true exponent is binomial. Accepted: 92.5 % ... 97.5 %. For a calibrated interval (p = 0.95, sd
0.7 % at 1000 repetitions) a coverage outside is a 3.6 sigma event; a 90 % interval reported as 95 % (p = 0.90, sd
0.95 %) passes only with probability 0.4 % (2.6 sigma), a 99 % one (p = 0.99, sd 0.3 %) with less than 1e-9. Measured
with RUNS = 20 over 4000 repetitions: 93.8 % (power law) and 95.1 % (OU) for the interval of runtime.analysis.spectrum;
88.7 % and 91.9 % for the percentile interval of the same resamples, used before; 88.9 % and 90.2 % for this interval
at confidence 0.90. With the seeds here: 94.1 % and 95.1 % (the percentile interval: 89.3 % and 92.5 %).

The true exponent is the fit of the exact expected spectrum on the same frequencies (so the binning's own small
error is not counted against the interval):
* a Gaussian process synthesised with E|X_k|^2 = k^(-4/3) (the paper's law) and the paper's estimator (boxcar,
  no detrend), whose periodogram is then unbiased at every k;
* a sampled Ornstein-Uhlenbeck process (AR(1), exact spectrum known) with the default Hann window, fitted above its
  corner (the window's smoothing there is below 1 %, tests/runtime/analysis/test_spectrum.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from runtime.analysis.spectrum import Spectrum, ensemble_periodogram, fit_exponent
from tests.tiers import first_in_default

REPS = 1000
RUNS = 20
N_BOOT = 400


def power_law(rng: np.random.Generator, runs: int, n: int = 512, alpha: float = 4 / 3) -> np.ndarray:
    """Real series whose DFT coefficients are independent complex Gaussians with E|X_k|^2 ~ k^-alpha."""
    k = np.arange(1, n // 2 + 1)
    coeff = np.zeros((runs, n // 2 + 1), dtype=complex)
    coeff[:, 1:] = np.sqrt(k**-alpha / 2) * (rng.standard_normal((runs, n // 2)) + 1j * rng.standard_normal((runs, n // 2)))
    coeff[:, -1] = coeff[:, -1].real * np.sqrt(2)  # the Nyquist coefficient of a real series is real
    return np.fft.irfft(coeff, n=n, axis=1)


def ornstein_uhlenbeck(rng: np.random.Generator, runs: int, n: int = 2048, rate: float = 0.01) -> np.ndarray:
    """Stationary AR(1) x_{k+1} = phi x_k + sqrt(1 - phi^2) N(0, 1), phi = exp(-rate), unit variance."""
    phi = np.exp(-rate)
    noise = rng.standard_normal((runs, n))
    noise[:, 0] /= np.sqrt(1 - phi**2)
    return signal.lfilter([np.sqrt(1 - phi**2)], [1.0, -phi], noise, axis=1)


def _ou_density(spec: Spectrum, rate: float = 0.01) -> np.ndarray:
    phi = np.exp(-rate)
    return 2 * (1 - phi**2) / (1 - 2 * phi * np.cos(2 * np.pi * spec.f) + phi**2)


CASES = {
    "power law, boxcar": (power_law, {"window": "boxcar", "detrend": False}, (5, 200), lambda s: s.f_index ** (-4 / 3)),
    "OU, Hann": (ornstein_uhlenbeck, {"window": "hann", "detrend": "constant"}, (20, 200), _ou_density),
}


@pytest.mark.parametrize("case", first_in_default(list(CASES)))  # the paper's estimator in the default tier
def test_nominal_95_percent_interval_covers_the_true_exponent(case):
    make, estimator, f_range, density = CASES[case]
    grid = ensemble_periodogram(make(np.random.default_rng(0), 2), **estimator)
    exact = Spectrum(grid.f_index, grid.f, density(grid)[np.newaxis, :], "exact", False, grid.n_samples, grid.dt)
    true = fit_exponent(exact, f_range=f_range, n_boot=0).alpha
    hits = 0
    for rep in range(REPS):
        spec = ensemble_periodogram(make(np.random.default_rng([20261215, rep]), RUNS), **estimator)
        fit = fit_exponent(spec, f_range=f_range, n_boot=N_BOOT, seed=rep)
        hits += fit.ci_low <= true <= fit.ci_high
    assert 0.925 <= hits / REPS <= 0.975, f"{case}: coverage {hits / REPS:.3f} of the nominal 95 % interval"
