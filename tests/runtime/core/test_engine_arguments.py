"""The engine's one check of its backend arguments (runtime.core.engine.check_backend), whoever calls it."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.core.engine import Engine, check_backend
from runtime.core.errors import UsageError


@pytest.mark.parametrize("workers, scheduler, fragment", [
    (-1, None, "workers = -1: need an integer >= 0"), (1.5, None, "workers = 1.5"), (True, None, "workers = True"),
    ("2", None, "workers = '2'"), (2, "tcp://localhost:8786", "not both"), (None, 8786, "need an address"),
])
def test_check_backend_refuses_in_one_line_named(workers, scheduler, fragment):
    with pytest.raises(UsageError, match=r"^m: ") as err:
        check_backend(workers, scheduler, "m")
    assert fragment in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("workers, scheduler", [(-1, None), (2, "tcp://localhost:8786"), (None, 8786)])
def test_the_engine_refuses_what_check_backend_refuses(workers, scheduler):
    with pytest.raises(UsageError) as engine_err:
        Engine(workers=workers, scheduler=scheduler)
    with pytest.raises(UsageError) as check_err:
        check_backend(workers, scheduler)
    assert str(engine_err.value) == str(check_err.value)


def test_check_backend_returns_the_workers_as_an_int():
    assert check_backend(np.int64(3)) == 3 and type(check_backend(np.int64(3))) is int
    assert check_backend(None, "tcp://localhost:8786") is None
