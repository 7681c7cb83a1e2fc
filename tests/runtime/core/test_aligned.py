"""The loops' scratch rows start on 64-byte boundaries (runtime.core.aligned), whatever malloc returns."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.core.aligned import ALIGNMENT, aligned_rows
from runtime.granular.stepper import new_workspace as noisy_workspace
from runtime.traffic.stepper import new_workspace


@pytest.mark.parametrize("n", [3, 7, 8, 9, 256, 4097])
def test_every_row_is_aligned_and_long_enough(n):
    for work in [aligned_rows(3, n), new_workspace(n), noisy_workspace(n)] + [aligned_rows(2, n) for _ in range(8)]:
        assert work.flags.c_contiguous and work.shape[1] >= n
        assert all(row.ctypes.data % ALIGNMENT == 0 for row in work)


def test_the_steppers_leave_the_callers_arrays_as_after_the_last_step():
    """advance copies r, v into its aligned rows and back: the caller's arrays end as the rows do."""
    from runtime.traffic.stepper import stepper_for
    from tests.conftest import load_generated

    mod = load_generated("gov_paper")
    n = 13
    rng = np.random.default_rng(1)
    r0, v0 = rng.uniform(-0.1, 0.1, n), rng.uniform(-0.1, 0.1, n)
    results = []
    for steps in [(1, 8), (2, 4)]:  # 8 steps in one call, and 2 x 4 steps over two calls
        r, v, work = r0.copy(), v0.copy(), new_workspace(n)
        for _ in range(steps[0]):
            status = stepper_for(mod).advance(r, v, mod.A_C * 0.9, mod.H_C, 2.0**-4, 1, steps[1], work, np.empty(1),
                                              np.empty(1))
            assert status[0] == 0
        results.append((r, v))
    assert np.array_equal(results[0][0], results[1][0]) and np.array_equal(results[0][1], results[1][1])
    assert not np.array_equal(results[0][0], r0)
