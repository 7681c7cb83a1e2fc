"""Slow dynamics of one kink pair on a ring (issue 11): the derived law against the exact lattice.

Theory (derive/traffic/slow.py, emitted as relaxation_rate): rate = C eps^3 / (N - W/eps), C = 2 c0 alpha sqrt(gamma*),
W = 2 (theta+ - theta-)/sqrt(6 gamma*). Lattice (runtime/traffic/stability.py): the slowest
nonzero eigenvalue of eq. (rOV2) linearised about its exact travelling wave. Measured
lattice/theory at eps N = 16: 1.0011 (gov_paper) and 0.9868 (gov_exp_back) at eps = 1/8,
0.9996 and 0.9967 at eps = 1/16; the residual is O(eps^2).
"""

from __future__ import annotations

import mpmath
import numpy as np
import pytest

from derive.traffic import slow
from runtime.traffic import stability as ts
from tests.conftest import MODELS, load_generated
from tests.tiers import first_in_default

NEEDED = ("C0", "ALPHA", "GAMMA_STAR", "THETA_PLUS", "THETA_MINUS", "HIROTA")


def _constants(mod) -> dict:
    return {k: mod.CONSTANTS_30[k] for k in NEEDED}


def test_every_identity_of_the_derivation_holds():
    from derive.traffic.derivation import generic_traffic

    gen = generic_traffic()
    checks = slow.generic_checks(gen.plus, gen.minus, gen.gamma_star)
    assert len(checks) >= 10
    bad = {k: v for k, v in checks.items() if v != 0}
    assert not bad


@pytest.mark.parametrize("name", first_in_default(MODELS))
def test_kink_extent_by_quadrature(name):
    """<Psi0, d_z(z R0)> loses J(1/theta^2)/|theta| = 2|theta| per kink (closed form vs mpmath quadrature)."""
    mod = load_generated(name)
    with mpmath.workdps(30):
        for th in (mod.THETA_PLUS, mod.THETA_MINUS):
            assert abs(slow.extent_quadrature(mpmath.mpf(th)) - 2 * abs(mpmath.mpf(th))) < 1e-20


@pytest.mark.parametrize("name", first_in_default(MODELS))
def test_both_forms_of_the_prefactor_and_the_runtime_twin(name):
    mod = load_generated(name)
    k = slow.slow_constants(_constants(mod))
    assert abs(k["RELAX_C"] / k["RELAX_C_HIROTA_FORM"] - 1) < 1e-25
    for eps, n in ((0.125, 128), (0.0625, 1024)):
        assert abs(mod.relaxation_rate(eps, n) / slow.relaxation_rate(_constants(mod), eps, n) - 1) < 1e-13


@pytest.mark.parametrize("name", ["gov_paper", "gov_exp_back"])
@pytest.mark.parametrize("eps", [1 / 8, 1 / 16])
def test_relaxation_rate_against_the_lattice_eigenvalue(name, eps):
    """Within 2 % at eps N = 16 (measured 0.1-1.3 %); the plain C eps^3/N (no kink extent: 8-13 % off)
    and alpha gamma*/eta (the paper model's coincidence: 16 % off for gov_exp_back) must fail."""
    mod = load_generated(name)
    n_cars = round(16 / eps)
    lattice = ts.slow_mode(mod, eps, n_cars)
    assert abs(lattice.imag) < 1e-12 and lattice.translation < 1e-9 * lattice.rate
    theory = slow.relaxation_rate(_constants(mod), eps, n_cars)
    assert abs(lattice.rate / theory - 1) < 0.02
    k = slow.slow_constants(_constants(mod))
    without_extent = float(k["RELAX_C"]) * eps**3 / n_cars
    assert abs(lattice.rate / without_extent - 1) > 0.05
    if name == "gov_exp_back":
        coincidence = mod.ALPHA * mod.GAMMA_STAR / mod.ETA * eps**3 / n_cars
        assert abs(lattice.rate / coincidence - 1) > 0.1


def test_residual_is_second_order_in_eps():
    """At eps N = 32 (gov_exp_back) lattice/theory - 1 falls by about 4 per halving of eps."""
    mod = load_generated("gov_exp_back")
    dev = [ts.slow_mode(mod, e, round(32 / e)).rate / slow.relaxation_rate(_constants(mod), e, round(32 / e)) - 1
           for e in (1 / 8, 1 / 16)]
    assert 3.0 < dev[0] / dev[1] < 5.5


def test_eigenvalue_independent_of_the_grid_and_of_the_method():
    """p = 1 and p = 2 points per car, and the brute-force Floquet multipliers, give the same rate."""
    mod = load_generated("gov_paper")
    one, two = ts.slow_mode(mod, 0.125, 128, p=1), ts.slow_mode(mod, 0.125, 128, p=2)
    assert abs(one.rate / two.rate - 1) < 1e-8
    from runtime.traffic.travelling import travelling_wave

    lam = ts.floquet_multipliers(mod, travelling_wave(mod, 0.25, 32))
    lam = lam[np.argsort(-lam.real)]
    assert abs(lam[0]) < 1e-9  # translation
    assert abs(-lam[1].real / ts.slow_mode(mod, 0.25, 32).rate - 1) < 1e-7
    assert abs(lam[1].imag) < 1e-9


@pytest.mark.slow
def test_time_stepping_decays_at_the_eigenvalue(runslow):
    """RK4 (dt = 2^-4) from a detuned wave: the late decay of the co-moving distance is the slow eigenvalue."""
    from runtime.traffic.simulate import simulate
    from runtime.traffic.steady import Aligner
    from runtime.traffic.travelling import lattice_state, travelling_wave

    mod = load_generated("gov_paper")
    eps, n_cars = (0.125, 128) if runslow else (0.25, 64)
    target = travelling_wave(mod, eps, n_cars)
    r, v = lattice_state(travelling_wave(mod, eps * 1.15, n_cars))
    scale = (n_cars / 64) * (0.25 / eps) ** 3
    res = simulate(mod, n_cars, eps=eps, t_max=4.0e4 * scale, init="state", state=(r / 1.15, v / 1.15**2),
                   steady=Aligner(target), steady_tol=2e-6, snapshot_interval=10.0 * scale)
    sel = (res.distance < 1e-3) & (res.distance > 1e-5)  # faster modes gone, above the RK4 floor (~2e-7)
    rate = -np.polyfit(res.snap_t[sel], np.log(res.distance[sel]), 1)[0]
    assert abs(rate / ts.slow_mode(mod, eps, n_cars).rate - 1) < 1e-2  # measured 0.2 % (beats with the next, complex pair)
