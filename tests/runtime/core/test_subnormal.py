"""No subnormal numbers in the RK4 ring skeleton (runtime/core/rk4.py.in), for both families.

Where neighbouring headways are bit-identical (a relaxed plateau of eq. rOV2; a quiet granular
ring), the accelerations reduce to -a v (-zeta v) and the velocities decay geometrically; without
the flush in the update pass they pass below 2.2e-308 and every step on them is many times slower.
"""

from __future__ import annotations

import math
import re
import time

import numpy as np
import pytest
from numba import njit

from runtime.core.pcg_lanes import pcg64_lanes
from runtime.granular.stepper import new_workspace as noisy_workspace
from runtime.granular.stepper import stepper_for as noisy_stepper_for
from runtime.traffic.stepper import new_workspace, stepper_for
from tests.conftest import load_generated

SMALLEST_NORMAL = np.finfo(float).tiny


def _subnormal(*arrays: np.ndarray) -> int:
    return sum(int(np.sum((a != 0) & (np.abs(a) < SMALLEST_NORMAL))) for a in arrays)


def _decaying_velocities(n: int) -> np.ndarray:
    """±1e-300, summing to 0: within t = 25 the undamped decay e^(-a t) takes them below 1e-316."""
    return 1e-300 * np.where(np.arange(n) % 2 == 0, 1.0, -1.0)


def _noisy_outputs(samples: int, modes: int) -> tuple:
    return (np.empty(samples), np.empty(samples), np.empty((samples, modes), dtype=complex), np.empty(samples),
            np.empty(samples))


def test_traffic_velocities_on_equal_headways_are_flushed_to_zero():
    mod = load_generated("gov_paper")
    advance = stepper_for(mod).advance
    n = 16
    r, v, work = np.zeros(n), _decaying_velocities(n), new_workspace(n)
    status, step, _ = advance(r, v, mod.A_C * 0.9, mod.H_C, 2.0**-4, 25, 16, work, np.empty(25), np.empty(25))
    assert (status, step) == (0, 400)
    assert _subnormal(r, v, work[:, :n]) == 0
    assert np.all(v == 0.0) and np.all(np.abs(r) < 1e-300)  # r moved by the vanishing velocities only


def test_granular_velocities_on_equal_headways_are_flushed_to_zero():
    stepper = noisy_stepper_for("granular_paper")
    mod = stepper.model
    n = 16
    h, v, work = np.full(n, mod.H_C), _decaying_velocities(n), noisy_workspace(n)
    state = np.array([0.0, mod.U(mod.H_C)])
    rng = np.random.Generator(np.random.PCG64(0))
    status, step, _ = stepper.advance_steps(h, v, state, mod.ZETA, mod.T_C * 0.9, 2.0**-4, 400, 0, 16, rng,
                                            np.empty(0, np.uint64), 0.0, False, False, work,
                                            np.array([1, 2], dtype=np.int64), 8.0, *_noisy_outputs(25, 2))
    assert (status, step) == (0, 400)
    assert _subnormal(h, v, work[:9, :n]) == 0  # rows 9, 10: observation scratch and tanh values
    assert np.all(v == 0.0) and np.all(h == mod.H_C)


def _steps_arguments(family: str, n: int) -> tuple:
    """A stepper's compiled module and the arguments of its _steps (the skeleton's loop) on n sites."""
    if family == "traffic":
        stepper = stepper_for(load_generated("gov_paper"))
        work, obs, forcing = new_workspace(n), (np.empty(1), np.empty(1)), ()
        x, aux, base, coef = np.zeros(n), np.zeros(2), 1.6, (1.0,)
    else:
        stepper = noisy_stepper_for("granular_paper")
        work, obs = noisy_workspace(n), (np.array([1], dtype=np.int64), 8.0, *_noisy_outputs(1, 1))
        rng = np.random.default_rng(0)
        forcing = (rng, pcg64_lanes(rng), 0.01, False, False)
        x, aux, base, coef = np.full(n, 2.0), np.array([0.0, 1.0]), 0.0, (2.0, 1.0)
    m = stepper.compiled.family_rows(work, n, obs)
    rows = [work[j, :n] for j in (2, 3, 4, 5)]  # y, k1, k2, k3
    return stepper.compiled, (x, np.zeros(n), aux, base, coef, 2.0**-4, 16, 0, 16, *rows, m, stepper.params, forcing, obs)


@pytest.mark.full  # a property of the compiled code (a fresh compile of the loop to read its IR), not of behaviour
@pytest.mark.parametrize("family", ["traffic", "granular"])
def test_the_flush_in_the_update_pass_is_vectorised(family):
    """The flush is a compare and a blend on SIMD vectors, not a branch that would de-vectorise the update."""
    compiled, args = _steps_arguments(family, 64)
    loop = compiled._steps
    options = {k: v for k, v in loop.targetoptions.items() if k not in ("cache", "nopython")}  # cached code has no IR
    fresh = njit(**options)(loop.py_func)
    fresh(*args)
    body = fresh.inspect_llvm(fresh.signatures[0]).split("\ndefine")[1]  # the loop itself, not its wrappers
    tiny = f"{compiled.TINY:.6e}"  # as LLVM prints a double constant
    assert re.search(rf"fcmp [^\n]*olt <\d+ x double> [^\n]*{re.escape(tiny)}", body), "the flush is not vectorised"
    assert re.search(r"select <\d+ x i1> [^\n]*<\d+ x double> zeroinitializer", body), "the flush is not a blend"


def test_vanishing_velocities_cost_no_more_than_ordinary_ones():
    """What the flush buys: a ring on equal headways whose velocities decay through the subnormal range
    (without the flush every step on them costs 10-15x more) steps as fast as a ring in motion. Thread CPU
    time, best of three, after a first call that decays the velocities; the 2x bound leaves room for a
    loaded machine and cannot hold with subnormal arithmetic."""
    mod = load_generated("gov_paper")
    advance = stepper_for(mod).advance
    n, a, h = 4096, mod.A_C * 0.9, mod.H_C
    rng = np.random.default_rng(3)
    moving = (rng.uniform(-0.1, 0.1, n), rng.uniform(-0.05, 0.05, n))
    out = (np.empty(64), np.empty(64))

    def cost(r0, v0):
        r, v, work = r0 - r0.mean(), v0 - v0.mean(), new_workspace(n)
        assert advance(r, v, a, h, 2.0**-4, 16, 16, work, *out)[0] == 0  # t = 16: 1e-300 e^(-a t) < 1e-310
        best = math.inf
        for _ in range(3):
            start = time.thread_time()
            assert advance(r, v, a, h, 2.0**-4, 16, 16, work, *out)[0] == 0
            best = min(best, time.thread_time() - start)
        return best

    assert cost(np.zeros(n), _decaying_velocities(n)) < 2.0 * cost(*moving)
