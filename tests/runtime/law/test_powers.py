"""runtime.law.powers: a law's integer powers as numba's own products (bitwise), so the stepper's passes vectorise."""

from __future__ import annotations

import numpy as np
from numba import njit

from runtime.law.powers import LARGEST, expanded
from tests.support.laws import idm


def _powers(x, y):
    return x**2 + y**3 - (x - y) ** 4 * x**LARGEST + 2.0**0.5 * y ** (-2)


def _no_powers(x, y):
    return x * y + x ** 0.5


def test_expanded_powers_are_numbas_bitwise():
    new = expanded(_powers)
    assert new is not _powers
    rng = np.random.default_rng(3)
    compiled, original = njit(new), njit(_powers)
    for x, y in rng.uniform(-3.0, 3.0, (200, 2)):
        assert compiled(x, y) == original(x, y)  # bitwise, under numba as in the stepper
        assert abs(new(x, y) - _powers(x, y)) <= 1e-12 * max(1.0, abs(_powers(x, y)))


def test_a_function_without_integer_powers_or_source_is_returned_as_it_is():
    assert expanded(_no_powers) is _no_powers
    assert expanded(max) is max  # a builtin: no source


def test_the_idm_acceleration_keeps_its_values():
    mod = idm()
    f = getattr(mod.acceleration, "py_func", mod.acceleration)
    new = expanded(f)
    args = tuple(mod.PARAMETERS.values())
    for h, dv, v in [(25.0, 0.3, 10.0), (7.5, -2.0, 1.0), (60.0, 0.0, 30.0)]:
        assert njit(new)(h, dv, v, h, *args) == mod.acceleration(h, dv, v, h, *args)
