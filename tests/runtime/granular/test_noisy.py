"""Noisy RK4 and ensembles of the granular family: noise intensity, conservation, reproducibility, errors."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from runtime.analysis.spectrum import ensemble_periodogram, fit_exponent
from runtime.granular.ensemble import EnsembleError, load_ensemble, run_ensemble, setup_of
from runtime.granular.run import NoisyRunError, NoisySetup, run_noisy
from tests.tiers import first_in_default

SHORT = NoisySetup(t_max=64.0)


def test_without_noise_the_uniform_state_stays_uniform():
    out = run_noisy("granular_paper", replace(SHORT, X=0.0), 1)
    assert np.all(out["h_final"] == 2.0) and np.all(out["v_final"] == 0.0)
    assert np.all(out["rho"] == 0.5) and np.all(out["mean_h"] == 2.0)
    # the centre of mass drifts at U~(h_c) = tanh 2 exactly
    assert abs(out["x_cm"][-1] - 64.0 * math.tanh(2.0)) < 1e-9


def test_conserving_noise_keeps_the_ring_length():
    out = run_noisy("granular_paper", replace(SHORT, conserve=True, X=0.05), 2)
    assert np.max(np.abs(out["mean_h"] - 2.0)) < 1e-12
    # the density still fluctuates, at second order in the noise: rho = mean(1/h_n) >= 1/mean(h_n) = 1/2 (Jensen),
    # the gap being mean((h_n - 2)^2)/8 up to the cubic term, ~std(h)/2 ~ 0.6 % here (measured 0.03 %; std of rho
    # 7e-6, 10^10 times the rounding). rho = 1/mean_h would be 1/2 at every sample.
    gap = out["rho"] - 0.5
    assert gap.min() > -1e-15
    assert np.std(out["rho"]) > 1e-7
    assert abs(gap[-1] / (np.mean((out["h_final"] - 2.0) ** 2) / 8) - 1) < 0.01


@pytest.mark.parametrize("kind", ["uniform", "gaussian"])
def test_ring_length_diffuses_with_the_stated_intensity(kind):
    """S = sum h_n obeys S'' = -zeta S' + F with <F F> = N Gamma delta, Gamma = X^2 dt / 3 (noise held over a
    step): increments over tau have variance (N Gamma / zeta^2) (tau - (1 - e^{-zeta tau}) / zeta). 16 runs x 255
    increments: the variance is estimated to about 2 %, so a 10 % band can only fail if the intensity is wrong."""
    setup = NoisySetup(noise=kind, t_max=2048.0, mu=-1.0)
    tau, zeta = 8, 2.0
    increments = []
    for seed in range(16):
        s = run_noisy("granular_paper", setup, seed)["mean_h"] * setup.N
        increments.append(np.diff(s[tau - 1::tau])[1:])
    measured = np.var(np.concatenate(increments))
    expected = setup.N * setup.noise_intensity / zeta**2 * (tau - (1 - math.exp(-zeta * tau)) / zeta)
    assert abs(measured / expected - 1) < 0.1


def test_same_seed_same_run_other_seed_other_run():
    a, b, c = (run_noisy("granular_paper", SHORT, s) for s in (5, 5, 6))
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not np.array_equal(a["rho"], c["rho"])


def test_ensemble_does_not_depend_on_the_number_of_workers(tmp_path, dask_scheduler):
    one = run_ensemble("granular_paper", SHORT, 5, seed=11, workers=0)
    two = run_ensemble("granular_paper", SHORT, 5, seed=11, scheduler=dask_scheduler)  # two worker processes
    assert all(np.array_equal(one[k], two[k]) for k in one)
    # run i is the run of SeedSequence(seed).spawn(runs)[i], whatever the split
    alone = run_noisy("granular_paper", SHORT, np.random.SeedSequence(11).spawn(5)[3])
    assert np.array_equal(one["rho"][3], alone["rho"])
    path = one.save(tmp_path / "ens.npz")
    back = load_ensemble(path)
    assert back.metadata["seed"] == 11 and back.metadata["model"] == "granular_paper"
    assert back.metadata["model_sha256"] and back.metadata["runtime_version"]
    assert setup_of(back) == SHORT
    assert np.array_equal(back["modes"], one["modes"])
    (tmp_path / "bad.npz").write_bytes(b"not an npz")
    with pytest.raises(EnsembleError, match="not a readable ensemble"):
        load_ensemble(tmp_path / "bad.npz")


def test_paper_setup_spectrum_of_rho_is_f_minus_two():
    """The paper's observable and estimator, 16 runs of the full setup: the independent check found a slope near
    -2 over f = 10..1000; the random walk of the ring length gives f^-2 exactly (and a boxcar periodogram cannot
    be steeper than f^-2). Band 1.8..2.2: the bootstrap interval is about +-0.05 at 16 runs; 4/3 is far outside."""
    ens = run_ensemble("granular_paper", NoisySetup(), 16, seed=2026)
    spec = ensemble_periodogram(ens["rho"], window="boxcar", detrend=False)
    fit = fit_exponent(spec, f_range=(10, 1000), n_boot=200)
    assert 1.8 < fit.alpha < 2.2
    assert fit.ci_low > 4 / 3 + 0.3


def test_collision_is_reported_with_time_and_particle():
    with pytest.raises(NoisyRunError, match=r"collision \(headway <= 0\) at t = .*particle \d+"):
        run_noisy("granular_paper", replace(SHORT, X=200.0), 1)


@pytest.mark.parametrize(("field", "value", "fragment"), [
    ("N", 2, "N = 2"), ("dt", 0.0, "dt must be a positive"), ("noise", "cauchy", "noise = 'cauchy'"), ("mu", 1.5, "mu = 1.5"),
    ("sample_interval", 0.1, "multiple of dt"), ("modes", (4, 2), "ascending"), ("X", -1.0, "X = -1.0"),
])
def test_bad_setup_is_named(field, value, fragment):
    with pytest.raises(ValueError, match="granular_paper") as err:
        run_noisy("granular_paper", replace(SHORT, **{field: value}), 0)
    assert fragment in str(err.value)


def test_traffic_model_is_refused():
    with pytest.raises(ValueError, match="not a granular model"):
        run_noisy("gov_paper", SHORT, 0)


@pytest.mark.parametrize("name", first_in_default(["granular_paper", "granular_atan_exp"]))
def test_the_model_pass_of_the_noisy_stepper(name):
    """The paper's model takes the shared-tanh path (one tanh per particle, derive.granular.shared_tanh), the
    other the direct one; either way the model pass must compile to SIMD arithmetic with no scalar libm call
    (for atan/exp, numba's libm calls are scalar: only the paper's path is held to that)."""
    import re

    from numba import njit

    from runtime.granular.stepper import stepper_for

    compiled = stepper_for(name).compiled
    assert compiled.SHARED_TANH == (name == "granular_paper")
    evaluate = compiled.evaluate
    options = {k: v for k, v in evaluate.targetoptions.items() if k not in ("cache", "nopython")}  # cached code has no IR
    fresh = njit(**options)(evaluate.py_func)
    y = np.full(64, 2.0) + np.linspace(-0.5, 0.5, 64)

    def rows():  # m = (U~, phi', noise, scratch, tanh values, squares), see stepper.py.in
        return np.empty(64), np.empty(64), np.zeros(64), np.empty(64), np.empty(64), np.empty((2, 64), dtype=complex)

    mine, ref = rows(), rows()
    fresh(y, mine, np.empty(0))
    evaluate(y, ref, np.empty(0))
    ub, f, ref_ub, ref_f = mine[0], mine[1], ref[0], ref[1]
    assert np.array_equal(ub, ref_ub) and np.array_equal(f, ref_f)
    if name == "granular_paper":
        body = fresh.inspect_llvm(fresh.signatures[0]).split("\ndefine")[1]  # evaluate itself, not its wrappers
        assert len(re.findall(r"fdiv [^\n]*<\d+ x double>", body)) >= 3, "tanh, bond and force divisions not vectorised"
        assert not re.search(r"call [^\n]*double @(?!llvm\.)", body), "a scalar function call is left in the model pass"


def test_density_modes_equal_the_direct_sums():
    """rho_m (powers of z_n = exp(2 pi i x_n / L) by repeated squaring in _observe) against numpy's exp, for
    powers of two and other modes, from the final state of a short noisy run."""
    setup = replace(SHORT, N=37, t_max=8.0, X=0.05, modes=(1, 3, 4, 5, 12, 32, 45))
    out = run_noisy("granular_paper", setup, 3)
    h = out["h_final"]
    y = np.concatenate([[0.0], np.cumsum(h)[:-1]])
    x = out["x_cm"][-1] + y - y.mean()
    length = h.sum()
    direct = np.array([np.exp(2j * np.pi * m * x / length).sum() for m in setup.modes])
    assert np.max(np.abs(out["modes"][-1] - direct)) < 1e-12
    assert out["detector"][-1] == np.count_nonzero(np.mod(x, length) < setup.detector_width) / setup.detector_width
