"""Exact lattice travelling waves: they confirm the derived A and the general gamma* as eps -> 0,
tell the general selection from the paper's closed form, and are stable under time stepping."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.traffic.simulate import simulate
from runtime.traffic.steady import Aligner
from runtime.traffic.travelling import extrapolate, travelling_wave
from tests.conftest import load_generated
from tests.tiers import first_in_default

EPS = np.array([1 / 4, 1 / 8, 1 / 16])


def _extrapolated(name: str, eps=EPS):
    mod = load_generated(name)
    waves = [travelling_wave(mod, e, int(32 / e)) for e in eps]  # eps N = 32: kink interaction ~ e^-11
    assert all(w.residual < 1e-12 for w in waves)
    amp, _ = extrapolate(eps, np.array([w.amplitude for w in waves]))
    gam, _ = extrapolate(eps, np.array([w.gamma(mod.C0) for w in waves]))
    return mod, amp, gam


@pytest.mark.parametrize("name", first_in_default(["gov_paper", "gov_f0_half", "ov_bando", "gov_exp_back"]))
def test_lattice_meets_the_derived_amplitude_and_gamma_star(name):
    """Measured: A to 3e-5, gamma* to 7e-7 with eps = 1/4, 1/8, 1/16 (fit c0 + c2 eps^2 + c4 eps^4)."""
    mod, amp, gam = _extrapolated(name)
    assert abs(amp / mod.AMPLITUDE - 1) < 1e-4
    assert abs(gam / mod.GAMMA_STAR - 1) < 1e-5


def test_lattice_rejects_the_papers_closed_form_for_another_f0():
    """For f0 = 1/2, eq. (result) misses the lattice's gamma* by 0.37 %; the general selection by < 1e-5. beta from its
    definition (mpmath.diff of the model's U and V), not the module's BETA."""
    from derive.model import load_model
    from tests.conftest import ROOT
    from tests.derive.traffic.test_paper_constants import beta_by_definition

    mod, _, gam = _extrapolated("gov_f0_half")
    model = load_model(ROOT / "models" / "gov_f0_half.py")
    b = float(beta_by_definition(model.functions["U"], model.functions["V"], mod.H_C))
    printed_formula = 3 * (12 * b**2 + 25) / (61 * b**2 + 132)
    assert abs(printed_formula / gam - 1) > 3e-3
    assert abs(mod.GAMMA_STAR / gam - 1) < 1e-5


def test_travelling_wave_is_a_stable_state_of_the_time_stepper():
    """RK4 from the Newton solution follows r_n(t) = f(n + v t) for about 19 laps of the ring.

    The recorded extremes are compared with max_n f(n + v t) and min_n f(n + v t), f
    interpolated spectrally; the free-side extreme oscillates with the phase of its sharp
    peak relative to the lattice (by 2e-4 at eps = 1/4), the prediction follows it.
    """
    mod = load_generated("gov_paper")
    wave = travelling_wave(mod, 0.25, 128)
    res = simulate(mod, 128, eps=0.25, t_max=2000.0, init="travelling")
    prediction = Aligner(wave)
    for i in range(0, len(res.t), 97):
        lattice = prediction.shifted(wave.v * res.t[i])  # f(n + v t) at the cars
        assert abs(res.h_max[i] - (mod.H_C + lattice.max())) < 1e-6, res.t[i]
        assert abs(res.h_min[i] - (mod.H_C + lattice.min())) < 1e-6, res.t[i]


@pytest.mark.slow
def test_extrapolation_with_eps_one_thirty_second(runslow):
    """Adding eps = 1/32 (N = 1024): A to 2e-5, gamma* to 4e-7 (measured); shortened in CI to eps >= 1/16."""
    eps = np.array([1 / 4, 1 / 8, 1 / 16, 1 / 32]) if runslow else EPS
    mod, amp, gam = _extrapolated("gov_paper", eps)
    assert abs(amp / mod.AMPLITUDE - 1) < 1e-4
    assert abs(gam / mod.GAMMA_STAR - 1) < 1e-5
