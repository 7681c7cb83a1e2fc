"""The paper's observable rho(t) = (1/N) sum_n 1/h_n (section 4, docs/paper_notes.md item 10), recorded by the noisy
stepper, against the headways themselves.

A run is a deterministic function of its seed, and a shorter run with the same seed is the same trajectory cut
short: its final headways h_final are the state at its t_max of the longer run. So every recorded sample can be
recomputed from the headways: rho = mean(1/h_n) and mean_h = mean(h_n). The fluctuations make the two readings of
"density" differ: mean(1/h) - 1/mean(h) ~ var(h) / h^3 is 4e-6 ... 2e-5 here (measured), 10^8 times the rounding.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from runtime.granular.run import NoisySetup, run_noisy

SETUP = NoisySetup(t_max=64.0, X=0.05)


@pytest.mark.parametrize("name", ["granular_paper", pytest.param("granular_atan_exp", marks=pytest.mark.full)])
def test_rho_is_the_mean_inverse_headway_at_every_checked_sample(name):
    long = run_noisy(name, SETUP, 3)
    assert np.array_equal(long["t"], np.arange(1.0, 65.0))
    for t_cut in (1.0, 8.0, 33.0, 64.0):
        h = run_noisy(name, replace(SETUP, t_max=t_cut), 3)["h_final"]
        j = int(t_cut) - 1  # sample j is taken at t = j + 1
        rho = np.mean(1.0 / h)
        assert abs(long["rho"][j] - rho) < 1e-14  # 256 terms of ~0.5: rounding ~1e-16 (measured <= 5e-16)
        assert abs(long["mean_h"][j] - np.mean(h)) < 1e-13
        if t_cut > 1:  # the other reading of the density is not what is recorded
            assert abs(1.0 / np.mean(h) - rho) > 1e-7
