"""The noisy loop's four-lane PCG64 draws (runtime.core.pcg_lanes) are numpy's stream, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.core.pcg_lanes import pcg64_lanes, restore_pcg64
from runtime.granular.stepper import new_workspace, stepper_for

X = 9 / 1024


def _template():
    return stepper_for("granular_paper").compiled


@pytest.mark.parametrize("n", [1, 3, 4, 13, 256])
def test_lanes_draw_the_generators_uniform_stream_and_hand_its_state_back(n):
    lanes_rng, numpy_rng = (np.random.Generator(np.random.PCG64(2024)) for _ in range(2))
    lanes = pcg64_lanes(lanes_rng)
    noise = np.empty(n)
    for _ in range(3):  # n mod 4 != 0 rotates the lanes between calls
        _template()._uniform_lanes(lanes, noise, -X, X - -X)
        assert np.array_equal(noise, numpy_rng.uniform(-X, X, size=n))
    restore_pcg64(lanes_rng, lanes)
    assert lanes_rng.bit_generator.state == numpy_rng.bit_generator.state
    assert lanes_rng.random() == numpy_rng.random()


def test_other_bit_generators_draw_through_the_generator():
    assert pcg64_lanes(np.random.Generator(np.random.Philox(1))).size == 0


@pytest.mark.parametrize("conserve", [False, True])
def test_a_run_with_lanes_equals_a_run_drawing_through_numba(conserve):
    stepper = stepper_for("granular_paper")
    mod = stepper.model
    n, samples = 37, 8
    results = []
    for lanes_of in (pcg64_lanes, lambda _rng: np.empty(0, dtype=np.uint64)):
        rng = np.random.Generator(np.random.PCG64(5))
        lanes = lanes_of(rng)
        h, v, state = np.full(n, mod.H_C), np.zeros(n), np.array([0.0, mod.U(mod.H_C)])
        out = (np.empty(samples), np.empty(samples), np.empty((samples, 2), dtype=complex), np.empty(samples),
               np.empty(samples))
        status = stepper.advance_steps(h, v, state, mod.ZETA, mod.T_C, 2.0**-4, samples * 16, 0, 16, rng, lanes, 0.05,
                                       False, conserve, new_workspace(n), np.array([1, 3], dtype=np.int64), 8.0, *out)
        restore_pcg64(rng, lanes)
        results.append((status, h, v, state, *out, rng.bit_generator.state["state"]))
    (status, *one), (_, *other) = results
    assert status == (0, samples * 16, -1)
    assert all(np.array_equal(a, b) for a, b in zip(one, other, strict=True))
