"""The runtime's input checks (runtime.core.inputs): each refusal, its one-line message, the caller's error type."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.core import inputs
from runtime.core.errors import UsageError
from runtime.granular.run import NoisyRunError


@pytest.mark.parametrize("value, minimum, fragment", [
    ("x", "> 0", "dt must be a number, got 'x'"), (None, "> 0", "must be a number"),
    (0.0, "> 0", "must be a positive finite number, got 0.0"), (float("inf"), "> 0", "positive finite"),
    (-1e-300, ">= 0", "must be a finite number >= 0"), (float("nan"), None, "must be a finite number, got nan"),
    # a string or a bool is no number (float("25") was taken, and simulate's own "25" failed further on)
    ("0.5", "> 0", "dt must be a number, got '0.5'"), (True, "> 0", "dt must be a number, got True"),
    (np.True_, "> 0", "dt must be a number, got "),
])
def test_number_refuses(value, minimum, fragment):
    with pytest.raises(UsageError, match=r"^m: ") as err:
        inputs.number("m", "dt", value, minimum=minimum)
    assert fragment in str(err.value)


def test_number_accepts_its_bounds():
    assert inputs.number("m", "dt", 0.5) == 0.5 and inputs.number("m", "dt", np.float32(0.5)) == 0.5
    assert inputs.number("m", "X", 0, minimum=">= 0") == 0.0
    assert inputs.number("m", "a", -2, minimum=None) == -2.0


@pytest.mark.parametrize("value", [True, 2.0, 2, np.int64(-1), "3"])
def test_integer_refuses_bools_floats_strings_and_small_values(value):
    with pytest.raises(UsageError, match=r"m: N = .*: need an integer >= 3 \(why\)"):
        inputs.integer("m", "N", value, 3, " (why)")


def test_integer_accepts_numpy_integers():
    assert inputs.integer("m", "N", np.int32(3), 3) == 3 and type(inputs.integer("m", "N", np.int32(3), 3)) is int


def test_whole_multiple_refuses_rather_than_rounds_and_names_the_choices():
    assert inputs.whole_multiple("m", "t_max", 64.0, "the sample interval", 0.5) == 128
    with pytest.raises(UsageError, match=r"t_max = 10\.3 is not a whole multiple of the sample interval \(0\.5\): "
                                         r"use 10 or 10\.5"):
        inputs.whole_multiple("m", "t_max", 10.3, "the sample interval", 0.5)
    with pytest.raises(UsageError, match=r"use 0\.5$"):
        inputs.whole_multiple("m", "t_max", 0.1, "the sample interval", 0.5)


@pytest.mark.parametrize("check", [
    lambda e: inputs.number("m", "dt", -1, error=e),
    lambda e: inputs.integer("m", "N", 1, 3, error=e),
    lambda e: inputs.whole_multiple("m", "t_max", 1.5, "dt", 1.0, error=e),
    lambda e: inputs.seed_value("m", -1, error=e),
    lambda e: inputs.rk4_step("m", 10.0, "a", 1.0, error=e),
    lambda e: inputs.memory("m", float("inf"), "everything", error=e),
])
def test_every_check_raises_the_callers_error_type(check):
    with pytest.raises(NoisyRunError, match=r"^m: "):
        check(NoisyRunError)


def test_an_infinite_rate_is_refused_without_impossible_advice():
    """The IDM at a = 1e300: the fastest linear rate is inf, and the advice was "use dt <= 0"."""
    with pytest.raises(UsageError, match=r"^m: the rate is not finite \(inf\) at these parameter values: no time step"):
        inputs.rk4_step("m", float("inf"), "the rate", 0.0625)
    with pytest.raises(UsageError, match=r"use dt <= 0\.279"):
        inputs.rk4_step("m", 10.0, "the rate", 1.0)
