"""The two tiers of the suite, as a pytest plugin (imported by tests/conftest.py; tests/project/test_tiers.py runs it
on a suite of its own).

``python -m pytest`` is the default tier: fast, covering every module; the tests marked ``full`` are left out and the
tests marked ``slow`` run in their short form (they read the ``runslow`` fixture). ``python -m pytest --full`` is the
second tier: only the tests marked ``full`` and the tests marked ``slow``, these at full length, so that the two runs
together are the whole suite with each test once at its tier's length. A hang is caught by pytest-timeout (the
``timeout`` of pyproject.toml); in the second tier a test without its own ``timeout`` mark gets ``FULL_TIMEOUT``, the
limit of a full-length run.
"""

from __future__ import annotations

import pytest

FULL_TIMEOUT = 1800  # seconds: the hang guard of a full-length run in the second tier


def pytest_addoption(parser):
    parser.addoption("--full", "--runslow", action="store_true", dest="full",
                     help="run the second tier: the tests marked full, and the tests marked slow at full length")


def in_second_tier(item) -> bool:
    """A test of the second tier: marked full (second tier only) or slow (there at full length)."""
    return any(item.get_closest_marker(name) is not None for name in ("full", "slow"))


def pytest_collection_modifyitems(config, items):
    """Keep the tests of the tier asked for and deselect the rest (reported as deselected)."""
    full = config.getoption("full")
    keep, drop = [], []
    for item in items:
        wanted = in_second_tier(item) if full else item.get_closest_marker("full") is None
        (keep if wanted else drop).append(item)
        if wanted and full and item.get_closest_marker("timeout") is None:
            item.add_marker(pytest.mark.timeout(FULL_TIMEOUT))
    if drop:
        config.hook.pytest_deselected(items=drop)
        items[:] = keep


def first_in_default(names, first: int = 1) -> list:
    """``names`` as pytest parameters: the first ``first`` in the default tier (they stand for their kind there: one
    derivation and one compile each), every one in the second tier (the others marked ``full``)."""
    return [n if i < first else pytest.param(n, marks=pytest.mark.full) for i, n in enumerate(names)]


@pytest.fixture(scope="session")
def runslow(request) -> bool:
    """True in the second tier (--full): slow tests run at full length; otherwise in their short form."""
    return bool(request.config.getoption("full"))
