"""No subnormal numbers in the RK4 loops of either family (runtime/traffic and runtime/granular stepper.py.in).

Where neighbouring headways are bit-identical (a relaxed plateau of eq. rOV2; a quiet granular
ring), the accelerations reduce to -a v (-zeta v) and the velocities decay geometrically; without
the flush in the update pass they pass below 2.2e-308 and every step on them is many times slower.
"""

from __future__ import annotations

import math
import re
import sys

import numpy as np
from numba import njit

from runtime.granular.stepper import new_workspace as noisy_workspace
from runtime.granular.stepper import noisy_stepper
from runtime.traffic.stepper import new_workspace, stepper_for
from tests.conftest import load_generated

SMALLEST_NORMAL = np.finfo(float).tiny


def _subnormal(*arrays: np.ndarray) -> int:
    return sum(int(np.sum((a != 0) & (np.abs(a) < SMALLEST_NORMAL))) for a in arrays)


def _decaying_velocities(n: int) -> np.ndarray:
    """±1e-300, summing to 0: within t = 25 the undamped decay e^(-a t) takes them below 1e-316."""
    return 1e-300 * np.where(np.arange(n) % 2 == 0, 1.0, -1.0)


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
    mod, advance = noisy_stepper("granular_paper")
    n = 16
    h, v, work = np.full(n, mod.H_C), _decaying_velocities(n), noisy_workspace(n)
    state = np.array([0.0, mod.U(mod.H_C)])
    modes = np.array([1, 2], dtype=np.int64)
    out = (np.empty(25), np.empty(25), np.empty((25, 2), dtype=complex), np.empty(25), np.empty(25))
    rng = np.random.Generator(np.random.PCG64(0))
    status, step, _ = advance(h, v, state, mod.ZETA, mod.T_C * 0.9, 2.0**-4, 25, 16, rng, np.empty(0, np.uint64), 0.0,
                              False, False, work,
                              modes, 8.0, *out)
    assert (status, step) == (0, 400)
    assert _subnormal(h, v, work[:7, :n]) == 0  # rows 7, 8: observation scratch and tanh values
    assert np.all(v == 0.0) and np.all(h == mod.H_C)


def _assert_flush_vectorised(loop, *args) -> None:
    """The flush is a compare and a blend on SIMD vectors, not a branch that would de-vectorise the update."""
    template = sys.modules[loop.py_func.__module__]
    options = {k: v for k, v in loop.targetoptions.items() if k not in ("cache", "nopython")}  # cached code has no IR
    fresh = njit(**options)(loop.py_func)
    fresh(*args)
    body = fresh.inspect_llvm(fresh.signatures[0]).split("\ndefine")[1]  # the loop itself, not its wrappers
    tiny = f"{template.TINY:.6e}"  # as LLVM prints a double constant
    assert re.search(rf"fcmp [^\n]*olt <\d+ x double> [^\n]*{re.escape(tiny)}", body), "the flush is not vectorised"
    assert re.search(r"select <\d+ x i1> [^\n]*<\d+ x double> zeroinitializer", body), "the flush is not a blend"


def test_the_flush_in_the_traffic_update_pass_is_vectorised():
    n = 64
    advance = stepper_for(load_generated("gov_paper")).advance
    steps = sys.modules[advance.py_func.__module__]._steps  # advance's loop, on the aligned rows
    _assert_flush_vectorised(steps, np.zeros(n), np.zeros(n), 1.0, 1.6, 2.0**-4, 16, 0, 16, *new_workspace(n)[:5, :n],
                             np.empty(1), np.empty(1))


def test_the_flush_in_the_granular_update_pass_is_vectorised():
    n = 64
    steps = sys.modules[noisy_stepper("granular_paper")[1].py_func.__module__]._steps  # advance's loop
    out = (np.empty(1), np.empty(1), np.empty((1, 1), dtype=complex), np.empty(1), np.empty(1))
    _assert_flush_vectorised(steps, np.full(n, 2.0), np.zeros(n), np.array([0.0, 1.0]), 2.0, 1.0, 2.0**-4, 1, 16,
                             np.random.default_rng(0), np.empty(0, np.uint64), 0.01, False, False,
                             *noisy_workspace(n)[:9, :n], np.array([1], dtype=np.int64), 8.0, *out)


def test_vanishing_velocities_cost_no_more_than_ordinary_ones():
    """What the flush buys: a ring on equal headways whose velocities decay through the subnormal range
    (without the flush every step on them costs 10-15x more) steps as fast as a ring in motion. Thread CPU
    time, best of three, after a first call that decays the velocities; the 2x bound leaves room for a
    loaded machine and cannot hold with subnormal arithmetic."""
    import time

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
