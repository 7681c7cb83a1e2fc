"""The spectrum estimator and exponent fit on processes whose spectra are known exactly.

Every random input comes from a seeded numpy Generator, so each test is deterministic. The
tolerances are set from the expected statistical scatter (given in the comments) so that a
correct estimator passes with a wide margin and a wrong normalisation, exponent or fold fails.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import signal

from runtime.analysis.spectrum import Spectrum, ensemble_periodogram, fit_exponent, local_slopes

N = 2048  # samples per run, as in the paper
RUNS = 200

# Ornstein-Uhlenbeck test case: the corner of the Lorentzian is at lambda / (2 pi) cycles per
# unit time, i.e. OU_RATE N / (2 pi) = 3.26 cycles per record. The fit range starts at 6x the
# corner (the Lorentzian's departure from f^-2, (f_c/f)^2, is below 3 %) and stops at
# f/N < 0.1 cycles per sample, where the sampled spectrum's flattening towards Nyquist
# (local slope -2 x cot x, x = pi f/N) is still under 3 %. Over it the exact discrete
# spectrum has exponent 1.981.
OU_RATE = 0.01
OU_RANGE = (20, 200)


def ou_process(n_runs: int, n_samples: int, rate: float, dt: float, seed: int, var: float = 1.0) -> np.ndarray:
    """Stationary OU process by its exact discretisation (an AR(1) process), shape (runs, samples).

    x_{k+1} = phi x_k + sqrt(var (1 - phi^2)) N(0, 1), phi = exp(-rate dt), x_0 ~ N(0, var).
    """
    phi = np.exp(-rate * dt)
    step = np.sqrt(var * (1 - phi**2))
    noise = np.random.default_rng(seed).standard_normal((n_runs, n_samples))
    noise[:, 0] *= np.sqrt(var) / step  # so that x_0 = sqrt(var) N(0, 1)
    return signal.lfilter([step], [1.0, -phi], noise, axis=1)


def ou_spectrum(f: np.ndarray, rate: float, dt: float, var: float = 1.0) -> np.ndarray:
    """Exact one-sided spectral density of the sampled OU process (AR(1)) at f (cycles per unit time)."""
    phi = np.exp(-rate * dt)
    return 2 * dt * var * (1 - phi**2) / (1 - 2 * phi * np.cos(2 * np.pi * f * dt) + phi**2)


def exact(spectrum: Spectrum, density: np.ndarray) -> Spectrum:
    """A one-run Spectrum on spectrum's frequencies holding a known density (to fit it like data)."""
    return Spectrum(f_index=spectrum.f_index, f=spectrum.f, power=density[np.newaxis, :], window="exact",
                    detrend=False, n_samples=spectrum.n_samples, dt=spectrum.dt)


@pytest.fixture(scope="module")
def white() -> np.ndarray:
    return np.random.default_rng(20240601).standard_normal((RUNS, N))


@pytest.fixture(scope="module")
def ou() -> np.ndarray:
    return ou_process(RUNS, N, OU_RATE, 1.0, seed=7)


@pytest.fixture(scope="module")
def random_walk() -> np.ndarray:
    return np.cumsum(np.random.default_rng(11).standard_normal((RUNS, N)), axis=1)


@pytest.mark.parametrize("alpha", [0.0, 4 / 3, 2.0, 4.0])
def test_exact_power_law_is_recovered(white, alpha):
    # Noise-free f^-alpha: the only error is the binning's (mean power in a bin against its
    # geometric-mean frequency), measured at most 2.3e-4 over the paper's range, 3.5e-3 from f = 1.
    grid = ensemble_periodogram(white[:2])
    law = exact(grid, grid.f_index ** -alpha)
    assert fit_exponent(law, n_boot=0).alpha == pytest.approx(alpha, abs=1e-3)
    assert fit_exponent(law, f_range=(1, 1000), n_boot=0).alpha == pytest.approx(alpha, abs=1e-2)


def _plain_fit(f_index: np.ndarray, power: np.ndarray, f_range, bins_per_decade: int) -> float:
    """The estimator as the module docstring states it, one bin at a time: logarithmically spaced bins over f_range
    (both ends included, empty bins dropped), the mean power of each placed at the geometric mean of its
    frequencies, alpha = minus the least-squares slope of log10(power) on log10(f)."""
    lo, hi = f_range
    n_bins = int(np.ceil(bins_per_decade * np.log10(hi / lo) - 1e-9))
    edges = np.geomspace(lo, hi, n_bins + 1)
    xs, ys = [], []
    for b in range(n_bins):
        last = b == n_bins - 1
        sel = [i for i, f in enumerate(f_index) if edges[b] <= f and (f < edges[b + 1] or (last and f <= hi))]
        if sel:
            xs.append(np.mean([np.log10(f_index[i]) for i in sel]))
            ys.append(np.log10(np.mean([power[i] for i in sel])))
    x, y = np.array(xs), np.array(ys)
    slope = np.sum((x - x.mean()) * (y - y.mean())) / np.sum((x - x.mean()) ** 2)
    return -float(slope)


@pytest.mark.parametrize(("f_range", "bins_per_decade"), [((10, 1000), 10), ((1, 1000), 10), ((5, 200), 7), ((3, 17), 10)])
def test_fit_is_the_stated_estimator(white, f_range, bins_per_decade):
    # The vectorised fit (one-hot bin matrix, polyfit over bootstrap rows) against the plain statement above, on a
    # noisy spectrum (so that every bin's mean, centre and weight matters): equal to rounding.
    spec = ensemble_periodogram(white[:3])
    ref = _plain_fit(spec.f_index, spec.mean_power, f_range, bins_per_decade)
    assert fit_exponent(spec, f_range=f_range, bins_per_decade=bins_per_decade, n_boot=0).alpha == pytest.approx(ref, abs=1e-12)


# --- white noise -------------------------------------------------------------------------------

@pytest.mark.parametrize(("window", "detrend"), [("hann", "constant"), ("boxcar", False)])
def test_white_noise_is_flat(white, window, detrend):
    # Expected scatter of alpha: about 0.005 (20 bins over 2 decades, each a mean of 3 to 230
    # frequencies x 200 runs), so |alpha| < 0.05 is a 10 sigma bound. A fixed seed makes the
    # CI test deterministic; over random seeds a 95 % interval would miss 0 one time in 20.
    fit = fit_exponent(ensemble_periodogram(white, window=window, detrend=detrend))
    assert abs(fit.alpha) < 0.05
    assert fit.ci_low < 0 < fit.ci_high
    assert (fit.n_runs, fit.n_bins, fit.f_range) == (RUNS, 20, (10.0, 1000.0))


@pytest.mark.parametrize(("window", "detrend", "dt"), [("hann", "constant", 1.0), ("boxcar", False, 1.0),
                                                       ("hann", "constant", 0.25)])
def test_white_noise_level(white, window, detrend, dt):
    # One-sided density of white noise of variance s^2 sampled at dt is 2 s^2 dt. The mean
    # over 200 runs x 1023 frequencies has relative scatter about 0.3 %: a 2 % bound is ~7 sigma,
    # while a missing factor 2 (two-sided) or dt would fail. The Nyquist bin is excluded:
    # scipy does not double it (Parseval), so its level is s^2 dt.
    sigma = 3.0
    spec = ensemble_periodogram(sigma * white, dt=dt, window=window, detrend=detrend)
    level = spec.mean_power[:-1].mean()
    assert level == pytest.approx(2 * sigma**2 * dt, rel=0.02)
    assert spec.mean_power[-1] == pytest.approx(sigma**2 * dt, rel=0.2)  # one frequency x 200 runs: ~7 % scatter


def test_spectrum_records_its_grid_and_options(white):
    spec = ensemble_periodogram(white[:4], dt=0.5, window="boxcar", detrend=False)
    assert spec.power.shape == (4, N // 2)
    np.testing.assert_array_equal(spec.f_index, np.arange(1, N // 2 + 1))
    np.testing.assert_allclose(spec.f, spec.f_index / (N * 0.5))
    assert (spec.window, spec.detrend, spec.n_samples, spec.dt, spec.n_runs) == ("boxcar", False, N, 0.5, 4)
    assert spec.power_positive is None and spec.power_negative is None
    # the paper's estimator is the plain |FFT|^2 (density scaling: 2 |X_k|^2 dt / N for 0 < k < N/2)
    fft = np.fft.rfft(white[:4], axis=1)[:, 1:]
    np.testing.assert_allclose(spec.power[:, :-1], 2 * np.abs(fft[:, :-1]) ** 2 * 0.5 / N, rtol=1e-10)


def test_detrend_is_passed_through():
    # A pure ramp: a linear detrend leaves rounding only; removing the mean leaves the ramp's
    # ~f^-2 spectrum; no detrend also keeps it (and the mean's leakage with the Hann window).
    ramp = np.tile(3.0 + 0.01 * np.arange(256), (2, 1))
    linear, constant = (ensemble_periodogram(ramp, detrend=d).power.max() for d in ("linear", "constant"))
    assert linear < 1e-20 < 1e-3 < constant


# --- Ornstein-Uhlenbeck (Lorentzian) ------------------------------------------------------------

def test_ou_exponent(ou):
    spec = ensemble_periodogram(ou)
    fit = fit_exponent(spec, f_range=OU_RANGE)
    true_alpha = fit_exponent(exact(spec, ou_spectrum(spec.f, OU_RATE, 1.0)), f_range=OU_RANGE, n_boot=0).alpha
    assert true_alpha == pytest.approx(1.981, abs=0.001)
    # Scatter of alpha over this 1-decade range is about 0.015 (the CI below is ~0.05 wide).
    assert abs(fit.alpha - 2) < 0.1
    assert fit.ci_low < true_alpha < fit.ci_high


def test_ou_full_shape(ou):
    # Ensemble mean against the exact AR(1) density, in 5 bins per decade from f_index = 10 to
    # Nyquist. Per bin the bound is 4 standard errors (from the run-to-run scatter of the
    # binned ratio) plus 1 % for the Hann window's smoothing of the curved spectrum, measured
    # below 1 % above f_index = 10 with 4000 runs. The flattening towards Nyquist is in the exact
    # density, so an estimator that ignored aliasing (a pure Lorentzian) would fail there.
    spec = ensemble_periodogram(ou)
    keep = spec.f_index >= 10
    ratio = spec.power[:, keep] / ou_spectrum(spec.f[keep], OU_RATE, 1.0)
    edges = np.geomspace(10, N // 2 + 1, 11)
    for lo, hi in itertools.pairwise(edges):
        in_bin = (spec.f_index[keep] >= lo) & (spec.f_index[keep] < hi)
        if not in_bin.any():
            continue
        per_run = ratio[:, in_bin].mean(axis=1)
        stderr = per_run.std(ddof=1) / np.sqrt(RUNS)
        assert abs(per_run.mean() - 1) < 4 * stderr + 0.01, (lo, hi, per_run.mean(), stderr)


def test_ou_over_paper_range_is_flattened_by_aliasing(ou):
    # Over the paper's 10-1000 (of 1024) the sampled Lorentzian's exponent is 1.90, not 2:
    # the estimator reproduces the exact discrete spectrum's value (scatter ~0.005).
    spec = ensemble_periodogram(ou)
    true_alpha = fit_exponent(exact(spec, ou_spectrum(spec.f, OU_RATE, 1.0)), n_boot=0).alpha
    assert true_alpha == pytest.approx(1.898, abs=0.002)
    assert fit_exponent(spec, n_boot=0).alpha == pytest.approx(true_alpha, abs=0.03)


def test_local_slopes_of_exact_lorentzian(white):
    spec = ensemble_periodogram(white[:2])  # only for its frequency grid
    lorentz = exact(spec, ou_spectrum(spec.f, OU_RATE, 1.0))
    f, slope = local_slopes(lorentz)
    assert f.shape == slope.shape and np.all(np.diff(f) > 0)
    mid = (f > 20) & (f < 200)
    assert np.all(np.abs(slope[mid] + 2) < 0.07)  # -2 x cot x - (f_c/f)^2 corrections, both < 3.5 % here
    assert np.all(slope[f > 700] > -1.3)  # flattening near Nyquist (x cot x -> 0)
    assert np.all(np.abs(slope[f < 2]) < 1)  # flat below the corner (3.3)


# --- random walks: leakage --------------------------------------------------------------------

# The sampled random walk's spectrum is proportional to 1 / sin^2(pi f / N): exponent 1.993
# over (10, 200). Its integral's is 1 / sin^4: exponent 3.99 over (10, 100).
RW_RANGE = (10, 200)


@pytest.mark.parametrize(("window", "detrend"), [("boxcar", False), ("hann", "linear")])
def test_random_walk_is_f_minus_2(random_walk, window, detrend):
    # Scatter of alpha about 0.01; 0.1 bounds a 5 % error in the exponent.
    fit = fit_exponent(ensemble_periodogram(random_walk, window=window, detrend=detrend), f_range=RW_RANGE, n_boot=0)
    assert abs(fit.alpha - 2) < 0.1


def test_boxcar_cannot_see_steeper_than_f_minus_2(random_walk):
    # The integrated random walk is f^-4. The boxcar's Fejer-kernel side lobes (~f^-2) and the
    # record's end-to-end jump put an f^-2 tail on it; Hann's side lobes (~f^-6) do not.
    steep = np.cumsum(random_walk, axis=1)
    boxcar = fit_exponent(ensemble_periodogram(steep, window="boxcar", detrend=False), f_range=(10, 100), n_boot=0)
    hann = fit_exponent(ensemble_periodogram(steep, window="hann", detrend="linear"), f_range=(10, 100), n_boot=0)
    assert abs(boxcar.alpha - 2) < 0.1
    assert abs(hann.alpha - 4) < 0.2


# --- complex series -----------------------------------------------------------------------------

@pytest.mark.parametrize("sign", [1, -1])
def test_complex_exponential_lands_on_its_side(sign):
    rng = np.random.default_rng(3)
    f0 = 100  # cycles per record
    t = np.arange(N)
    phases = rng.uniform(0, 2 * np.pi, size=(8, 1))
    noise = 0.01 * (rng.standard_normal((8, N)) + 1j * rng.standard_normal((8, N)))
    spec = ensemble_periodogram(np.exp(1j * (sign * 2 * np.pi * f0 * t / N + phases)) + noise)
    here, there = (spec.power_positive, spec.power_negative) if sign > 0 else (spec.power_negative, spec.power_positive)
    assert spec.f_index[np.argmax(here.mean(axis=0))] == f0
    # The tone's power (~N/1.5 with Hann) against the noise floor (2e-4) on the other side: 1e6 apart.
    assert there[:, f0 - 1].max() < 1e-6 * here[:, f0 - 1].min()
    np.testing.assert_allclose(spec.power, spec.power_positive + spec.power_negative, rtol=1e-12)


@pytest.mark.parametrize("n", [N, N - 1])
def test_fold_of_real_data_matches_one_sided(n):
    # Real data passed as complex: P(f) = P(-f), and the fold is scipy's one-sided periodogram,
    # including the Nyquist bin (even n), which the fold counts once.
    x = np.random.default_rng(5).standard_normal((3, n))
    real = ensemble_periodogram(x)
    folded = ensemble_periodogram(x.astype(complex))
    np.testing.assert_allclose(folded.power, real.power, rtol=1e-10)
    np.testing.assert_allclose(folded.power_positive, folded.power_negative, rtol=1e-10)
    np.testing.assert_array_equal(folded.f_index, real.f_index)


# --- bootstrap -----------------------------------------------------------------------------------

def test_bootstrap_interval_shrinks_and_is_reproducible(ou):
    # Width should scale like 1/sqrt(runs): 0.32 from 20 to 200 runs (0.26 to 0.46 over seeds).
    few = fit_exponent(ensemble_periodogram(ou[:20]), f_range=OU_RANGE)
    many = fit_exponent(ensemble_periodogram(ou), f_range=OU_RANGE)
    assert many.ci_high - many.ci_low < 0.6 * (few.ci_high - few.ci_low)
    again = fit_exponent(ensemble_periodogram(ou[:20]), f_range=OU_RANGE)
    assert (again.ci_low, again.ci_high, again.alpha) == (few.ci_low, few.ci_high, few.alpha)
    other = fit_exponent(ensemble_periodogram(ou[:20]), f_range=OU_RANGE, seed=1)
    assert other.alpha == few.alpha and (other.ci_low, other.ci_high) != (few.ci_low, few.ci_high)
    assert few.ci_low < few.alpha < few.ci_high


def test_point_estimate_without_bootstrap(ou):
    fit = fit_exponent(ensemble_periodogram(ou[:1]), f_range=OU_RANGE, n_boot=0)
    assert np.isfinite(fit.alpha) and np.isnan(fit.ci_low) and np.isnan(fit.ci_high)


# --- bad input -----------------------------------------------------------------------------------

@pytest.mark.parametrize(("series", "kwargs", "message"), [
    (np.zeros(64), {}, "ndim=1"),
    (np.zeros((2, 3, 64)), {}, "ndim=3"),
    (np.zeros((2, 15)), {}, "at least 16 samples"),
    (np.zeros((0, 64)), {}, "no runs"),
    (np.array([[0.0] * 63 + [np.nan]] * 2), {}, "non-finite values .*run 0, sample 63"),
    (np.array([["a"] * 64] * 2), {}, "numeric"),
    (np.zeros((2, 64)), {"dt": 0.0}, "dt must be"),
    (np.zeros((2, 64)), {"detrend": "quadratic"}, "detrend must be"),
    (np.zeros((2, 64)), {"detrend": True}, "detrend must be"),
])
def test_bad_series(series, kwargs, message):
    with pytest.raises(ValueError, match=message):
        ensemble_periodogram(series, **kwargs)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"f_range": (10, 2000)}, "outside the available frequencies"),
    ({"f_range": (0.5, 100)}, "outside the available frequencies"),
    ({"f_range": (100, 10)}, "0 < low < high"),
    ({"f_range": (10, 12)}, "leaves 1 non-empty bins"),
    ({"bins_per_decade": 0}, "bins_per_decade"),
    ({"n_boot": -1}, "n_boot"),
    ({"confidence": 1.5}, "confidence"),
])
def test_bad_fit_options(white, kwargs, message):
    with pytest.raises(ValueError, match=message):
        fit_exponent(ensemble_periodogram(white[:2]), **kwargs)


def test_bootstrap_needs_two_runs(white):
    with pytest.raises(ValueError, match="at least 2 runs, got 1"):
        fit_exponent(ensemble_periodogram(white[:1]))


def test_zero_power_is_refused():
    with pytest.raises(ValueError, match="not positive"):
        fit_exponent(ensemble_periodogram(np.ones((3, 256))), f_range=(10, 100))
