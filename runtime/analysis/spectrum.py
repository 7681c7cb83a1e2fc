"""Power spectra of ensembles of time series, and power-law exponents fitted to them.

The paper reports P(f) ~ f^(-4/3) for the density rho(t) of the noisy granular flow, with f
the integer DFT index (cycles per record length; records of 2048 unit-interval samples) and
a fit between f = 10 and 1000. This module provides an estimator whose choices are explicit
and recorded, so that the exponent can be measured rather than assumed.

Estimator. Each run is a record of ``n`` samples at interval ``dt``. Its periodogram is
computed by :func:`scipy.signal.periodogram` with ``scaling="density"`` (units of
``series**2 * dt``, one-sided for real input: white noise of variance s^2 has level
2 s^2 dt), and the ensemble mean over runs estimates the spectrum. Zero frequency is
dropped. For even ``n`` the Nyquist bin is kept as scipy returns it (not doubled, so that
Parseval holds; as a density it is half the level of its neighbours): it lies outside the
paper's fit range.

Complex input (the Fourier modes rho_k(t) of the density) has a spectrum that is not
symmetric in f, because a mode travelling one way shows up at positive frequency only. The
two-sided periodogram is computed and folded, power(f) = P(f) + P(-f) for f > 0, and the
two halves are kept in ``power_positive`` and ``power_negative``. At the Nyquist index
(even ``n``) +f and -f are the same bin: it is counted once in ``power`` and split equally
between the halves. For real input the fold equals scipy's one-sided periodogram.

Window and detrending. The default is a Hann window with the record mean removed. The
paper's estimator, the plain |FFT|^2 of the raw record, is ``window="boxcar",
detrend=False``. Its spectral window (the Fejer kernel) has side lobes that decay only like
f^-2, and a record that is not periodic (a random walk, a slow drift, any process whose
spectrum is steeper than f^-2 over the record) has an end-to-end jump whose leakage is an
f^-2 tail: with the boxcar, every spectrum steeper than f^-2 is reported as f^-2. A random
walk therefore gives f^-2 with either estimator (it is f^-2), but its integral, truly
f^-4, gives f^-2 with the boxcar and f^-4 with Hann and a linear detrend, whose side lobes
fall like f^-6. An exponent near 2 found with the boxcar is therefore a warning sign of
leakage, not a measurement, unless a tapered window gives the same.

Discreteness. A sampled process has a periodic spectrum: a continuous-time Lorentzian
(Ornstein-Uhlenbeck process, f^-2 above its corner) sampled at unit interval becomes
1 / (1 - 2 phi cos(2 pi f dt) + phi^2), which flattens towards Nyquist. Over the paper's
range 10-1000 of 1024 this alone turns an exponent 2 into about 1.9; fits meant to measure
the continuous-time exponent should stop well below Nyquist.

Fit. The model is ensemble-mean power ~ f_index^(-alpha). Within ``f_range`` the mean
power is averaged in logarithmically spaced bins (``bins_per_decade``; empty bins
dropped), each bin placed at the geometric mean of its frequencies, and alpha is minus the
least-squares slope of log10(power) against log10(f). Log bins give each decade equal
weight, instead of letting the many high frequencies dominate.

Interval. Independent runs are the independent units (frequencies of one run are not
independent once a window is applied), so the runs are resampled with replacement; with s
the standard deviation of alpha over the resamples, the interval is alpha +- t s sqrt(n/(n-1)),
t the Student quantile with n - 1 degrees of freedom (n runs). On simulated ensembles with a
known exponent it covers it in 93.8-95.1 % of repetitions at 10 to 100 runs (tests/runtime/analysis/
test_coverage.py). The percentile interval of the same resamples does not: 85 %, 91 % and
93 % at 10, 30 and 100 runs (a power law through the paper's estimator; 88 % and 93 % for an
OU process with Hann at 10 and 30): the resampled spread is too small for few runs, and the
resampled alphas are centred on alpha + bias (the log of a mean is biased low at the
sparsely filled low-frequency bins), which the percentile interval adds to the bias of
alpha itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal, stats

MIN_SAMPLES = 16
DETRENDS = ("constant", "linear", False)


@dataclass(frozen=True, eq=False)
class Spectrum:
    """Per-run periodograms of an ensemble, at positive frequencies.

    ``f_index`` is the frequency in cycles per record (the DFT index), ``f`` the same in
    cycles per unit time (``f_index / (n_samples * dt)``). ``power`` has shape
    (runs, nfreq): the one-sided (folded, for complex input) power spectral density.
    ``power_positive`` and ``power_negative`` are the unfolded halves P(+f) and P(-f) for
    complex input, None for real input.
    """

    f_index: np.ndarray
    f: np.ndarray
    power: np.ndarray
    window: str | tuple
    detrend: str | bool
    n_samples: int
    dt: float
    power_positive: np.ndarray | None = None
    power_negative: np.ndarray | None = None

    @property
    def n_runs(self) -> int:
        """Number of runs in the ensemble."""
        return self.power.shape[0]

    @property
    def mean_power(self) -> np.ndarray:
        """Ensemble mean of the periodograms, shape (nfreq,)."""
        return self.power.mean(axis=0)


@dataclass(frozen=True)
class ExponentFit:
    """Power-law exponent alpha of mean power ~ f_index^(-alpha), with its bootstrap interval.

    ``ci_low`` and ``ci_high`` are NaN when ``n_boot`` is 0.
    """

    alpha: float
    ci_low: float
    ci_high: float
    f_range: tuple[float, float]
    n_runs: int
    n_bins: int
    bins_per_decade: int
    n_boot: int
    confidence: float
    method: str


def _validated_series(series: np.ndarray) -> np.ndarray:
    """The series as a float or complex array of shape (runs, samples), or a ValueError."""
    x = np.asarray(series)
    if x.ndim != 2:
        raise ValueError(f"series must have shape (runs, samples), got ndim={x.ndim} (shape {x.shape}); "
                         "for a single run use series[np.newaxis, :]")
    if not (np.issubdtype(x.dtype, np.number) or x.dtype == bool):
        raise ValueError(f"series must be numeric, got dtype {x.dtype}")
    if x.shape[0] < 1:
        raise ValueError("series has no runs (shape[0] = 0)")
    if x.shape[1] < MIN_SAMPLES:
        raise ValueError(f"series needs at least {MIN_SAMPLES} samples per run, got {x.shape[1]}")
    if not np.all(np.isfinite(x)):
        bad = np.argwhere(~np.isfinite(x))[0]
        raise ValueError(f"series has non-finite values (first at run {bad[0]}, sample {bad[1]})")
    return x.astype(complex if np.iscomplexobj(x) else float, copy=False)


def _check_options(dt: float, detrend: str | bool) -> None:
    """Raise a ValueError for a bad sample interval or detrend choice."""
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a finite positive number, got {dt!r}")
    if not (detrend is False or (isinstance(detrend, str) and detrend in DETRENDS)):
        raise ValueError(f"detrend must be one of {DETRENDS}, got {detrend!r}")


def _fold(p: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """P(+k) and P(-k), k = 1..n//2, from a two-sided periodogram in FFT order (scipy's).

    For even n the Nyquist bin (the same bin for +k and -k) is split equally between the halves.
    """
    k = np.arange(1, n // 2 + 1)
    positive = p[:, k]
    negative = p[:, n - k]
    if n % 2 == 0:
        positive[:, -1] *= 0.5
        negative[:, -1] *= 0.5
    return positive, negative


def ensemble_periodogram(series: np.ndarray, dt: float = 1.0, window: str | tuple = "hann",
                         detrend: str | bool = "constant") -> Spectrum:
    """Periodogram of every run of ``series`` (shape (runs, samples), real or complex).

    ``window`` and ``detrend`` are passed to :func:`scipy.signal.periodogram`
    (``detrend`` one of "constant", "linear", False); ``window="boxcar", detrend=False`` is
    the plain ``|FFT|^2``, the paper's estimator. Density scaling, zero frequency dropped;
    complex input is folded (see the module docstring).

    Parameters
    ----------
    series : numpy.ndarray
        Shape (runs, samples), real or complex (e.g. ``ensemble["rho"]``).
    dt : float
        Sampling interval.
    window, detrend
        As :func:`scipy.signal.periodogram` takes them.

    Returns
    -------
    Spectrum
        Frequencies (index per record and physical), the power of every run, and the options.
    """
    x = _validated_series(series)
    _check_options(dt, detrend)
    n = x.shape[1]
    fs = 1.0 / dt
    k = np.arange(1, n // 2 + 1)
    common = {"fs": fs, "window": window, "detrend": detrend, "scaling": "density", "axis": -1}
    if np.iscomplexobj(x):
        _, p = signal.periodogram(x, return_onesided=False, **common)
        positive, negative = _fold(p, n)
        power = positive + negative
    else:
        _, p = signal.periodogram(x, return_onesided=True, **common)
        positive = negative = None
        power = p[:, 1:]
    return Spectrum(f_index=k.astype(float), f=k / (n * dt), power=power, window=window, detrend=detrend,
                    n_samples=n, dt=float(dt), power_positive=positive, power_negative=negative)


def _log_bins(f_index: np.ndarray, f_range: tuple[float, float], bins_per_decade: int) -> tuple[np.ndarray, np.ndarray]:
    """Logarithmic bins of f_index over f_range (both ends included), empty bins dropped.

    Returns (centres, averaging): the geometric mean frequency of each bin, and a matrix of
    shape (nfreq, nbins) such that ``power @ averaging`` is the mean power in each bin.
    """
    lo, hi = f_range
    n_bins = max(1, int(np.ceil(bins_per_decade * np.log10(hi / lo) - 1e-9)))
    edges = np.geomspace(lo, hi, n_bins + 1)
    inside = (f_index >= lo) & (f_index <= hi)
    label = np.clip(np.searchsorted(edges, f_index, side="right") - 1, 0, n_bins - 1)
    onehot = (label[:, None] == np.arange(n_bins)) & inside[:, None]
    counts = onehot.sum(axis=0)
    onehot, counts = onehot[:, counts > 0], counts[counts > 0]
    centres = np.exp(np.log(f_index) @ onehot / counts)
    return centres, onehot / counts


def _log10_power(binned: np.ndarray) -> np.ndarray:
    """log10 of binned power, or a ValueError if some of it is not positive."""
    if np.any(binned <= 0):
        raise ValueError("binned power is not positive (a constant or zero series?): cannot take its logarithm")
    return np.log10(binned)


def _slopes(log_f: np.ndarray, binned: np.ndarray) -> np.ndarray:
    """Least-squares slopes of log10(binned) against log_f, one per row of binned (2-D)."""
    return np.polyfit(log_f, _log10_power(binned).T, 1)[0]


def _check_fit_options(spectrum: Spectrum, f_range: tuple[float, float], bins_per_decade: int, n_boot: int,
                       confidence: float) -> None:
    """Raise a ValueError for fit options that do not fit the spectrum."""
    lo, hi = f_range
    available = (spectrum.f_index[0], spectrum.f_index[-1])
    if not (0 < lo < hi):
        raise ValueError(f"f_range must be (low, high) with 0 < low < high, got {f_range!r}")
    if lo < available[0] or hi > available[1]:
        raise ValueError(f"f_range {f_range!r} is outside the available frequencies: f_index from {available[0]:g} "
                         f"to {available[1]:g} (n_samples = {spectrum.n_samples})")
    if int(bins_per_decade) != bins_per_decade or bins_per_decade < 1:
        raise ValueError(f"bins_per_decade must be a positive integer, got {bins_per_decade!r}")
    if int(n_boot) != n_boot or n_boot < 0:
        raise ValueError(f"n_boot must be a non-negative integer, got {n_boot!r}")
    if n_boot > 0 and spectrum.n_runs < 2:
        raise ValueError(f"the bootstrap over runs needs at least 2 runs, got {spectrum.n_runs}; pass n_boot=0 for "
                         "the point estimate alone")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be between 0 and 1, got {confidence!r}")


def _bootstrap_means(binned: np.ndarray, n_boot: int, seed: int | None) -> np.ndarray:
    """Ensemble means of binned (runs, nbins) over n_boot resamples of the runs with replacement."""
    n_runs = binned.shape[0]
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, n_runs, size=(n_boot, n_runs))
    flat = (picks + n_runs * np.arange(n_boot)[:, None]).ravel()
    counts = np.bincount(flat, minlength=n_boot * n_runs).reshape(n_boot, n_runs)
    return counts @ binned / n_runs


def fit_exponent(spectrum: Spectrum, f_range: tuple[float, float] = (10, 1000), bins_per_decade: int = 10,
                 n_boot: int = 1000, seed: int | None = 0, confidence: float = 0.95) -> ExponentFit:
    """Fit ensemble-mean power ~ f_index^(-alpha) over f_range, with a bootstrap interval over runs.

    Least squares of log10(log-binned mean power) against log10(geometric-mean bin frequency);
    the interval is alpha +- t_(n-1) s sqrt(n/(n-1)), s the standard deviation of alpha over
    ``n_boot`` resamples of the n runs (``numpy.random.default_rng(seed)``; see the module
    docstring for why not their percentiles). ``n_boot=0`` gives the point estimate only.

    Parameters
    ----------
    spectrum : Spectrum
        From :func:`ensemble_periodogram`.
    f_range : (float, float)
        The fitted range of f_index (cycles per record).
    bins_per_decade : int
        Logarithmic bins.
    n_boot, seed, confidence
        Bootstrap resamples of the runs, their seed, and the interval's confidence.

    Returns
    -------
    ExponentFit
        alpha, its interval (ci_low, ci_high) and a description of the method.
    """
    _check_fit_options(spectrum, f_range, bins_per_decade, n_boot, confidence)
    centres, averaging = _log_bins(spectrum.f_index, f_range, bins_per_decade)
    if len(centres) < 3:
        raise ValueError(f"f_range {f_range!r} leaves {len(centres)} non-empty bins at {bins_per_decade} per decade; "
                         "a fit needs at least 3 (widen f_range or use more bins per decade)")
    binned = spectrum.power @ averaging
    log_f = np.log10(centres)
    alpha = -float(_slopes(log_f, binned.mean(axis=0)[None, :])[0])
    ci_low = ci_high = float("nan")
    if n_boot > 0:
        n = spectrum.n_runs
        boot = -_slopes(log_f, _bootstrap_means(binned, n_boot, seed))
        half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * np.std(boot, ddof=1) * np.sqrt(n / (n - 1)))
        ci_low, ci_high = alpha - half, alpha + half
    method = (f"least squares of log10(mean power) on log10(f_index) in {len(centres)} log bins "
              f"({bins_per_decade}/decade, geometric-mean centres); window={spectrum.window!r}, "
              f"detrend={spectrum.detrend!r}; {100 * confidence:g}% interval alpha +- t s sqrt(n/(n-1)), s the "
              f"bootstrap standard deviation over runs (n_boot={n_boot}, seed={seed})")
    return ExponentFit(alpha=alpha, ci_low=ci_low, ci_high=ci_high, f_range=(float(f_range[0]), float(f_range[1])),
                       n_runs=spectrum.n_runs, n_bins=len(centres), bins_per_decade=int(bins_per_decade),
                       n_boot=int(n_boot), confidence=float(confidence), method=method)


def local_slopes(spectrum: Spectrum, bins_per_decade: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Local log-log slopes d log10(P) / d log10(f) of the log-binned ensemble mean (-alpha locally).

    Bins span all positive f_index; the slope between adjacent bins is placed at the
    geometric mean of their centres. Returns (f_centres, slope), each of length nbins - 1.
    """
    if int(bins_per_decade) != bins_per_decade or bins_per_decade < 1:
        raise ValueError(f"bins_per_decade must be a positive integer, got {bins_per_decade!r}")
    f_range = (spectrum.f_index[0], spectrum.f_index[-1])
    centres, averaging = _log_bins(spectrum.f_index, f_range, bins_per_decade)
    log_f = np.log10(centres)
    log_p = _log10_power(spectrum.mean_power @ averaging)
    return 10 ** (0.5 * (log_f[1:] + log_f[:-1])), np.diff(log_p) / np.diff(log_f)
