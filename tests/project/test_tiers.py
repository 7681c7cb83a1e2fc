"""The two tiers (tests/tiers.py) on a suite of their own: the default run leaves out the tests marked full and runs
the slow ones short; --full runs exactly the full and slow ones, the slow ones long, with the second tier's hang
guard; together each test runs once."""

from __future__ import annotations

import pytest

from tests.tiers import FULL_TIMEOUT

SUITE = f"""
import pytest

def test_plain(runslow):
    assert not runslow

@pytest.mark.slow
def test_slow(runslow, request):
    assert runslow == request.config.getoption("full")  # short in the default tier, long in the second
    print("SLOW", "long" if runslow else "short", request.node.get_closest_marker("timeout"))

@pytest.mark.full
def test_full(request):
    assert request.node.get_closest_marker("timeout").args == ({FULL_TIMEOUT},)

@pytest.mark.full
@pytest.mark.timeout(7)
def test_full_with_its_own_limit(request):
    assert request.node.get_closest_marker("timeout").args == (7,)
"""

CONFTEST = "from tests.tiers import pytest_addoption, pytest_collection_modifyitems, runslow  # noqa: F401\n"


@pytest.fixture
def suite(pytester):
    pytester.makeconftest(CONFTEST)
    pytester.makeini("[pytest]\nmarkers =\n    slow: s\n    full: f\n")
    pytester.makepyfile(test_suite=SUITE)
    return pytester


def test_default_tier_leaves_out_full_and_runs_slow_short(suite):
    result = suite.runpytest("-s", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=2, deselected=2)
    result.stdout.fnmatch_lines(["*SLOW short None*"])


@pytest.mark.parametrize("option", ["--full", "--runslow"])
def test_second_tier_runs_only_full_and_slow_tests_long(suite, option):
    result = suite.runpytest("-s", "-p", "no:cacheprovider", option)
    result.assert_outcomes(passed=3, deselected=1)
    result.stdout.fnmatch_lines([f"*SLOW long*timeout*{FULL_TIMEOUT}*"])


def test_tiers_hold_on_xdist_workers(suite, monkeypatch):
    """The README's command runs the suite with -n auto: the workers keep the tier's tests and lengths (xdist
    reports no deselected count: the second tier passes three of the four, test_full asserting its hang guard; the
    default tier is this suite's own run)."""
    from tests.conftest import ROOT

    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # the workers import tests.tiers
    result = suite.runpytest_subprocess("-p", "no:cacheprovider", "-n", "2", "--full", "-rA")
    result.assert_outcomes(passed=3)
    assert "test_plain" not in result.stdout.str()


@pytest.mark.parametrize(("usable", "workers"), [(1, 1), (2, 2), (64, 4)])
def test_auto_workers_are_the_usable_cores_at_most_four(monkeypatch, usable, workers):
    import os

    from tests import conftest

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(usable)), raising=False)
    assert conftest.pytest_xdist_auto_num_workers(None) == workers == min(usable, conftest.MAX_WORKERS)


HANG = """
import time

import pytest


@pytest.mark.timeout(2)
def test_hangs():
    def where_it_hangs():
        time.sleep(60)

    where_it_hangs()
"""


def test_a_hang_on_an_xdist_worker_leaves_its_stack_in_the_log(pytester, monkeypatch):
    """pytest-timeout's thread method on an xdist worker said only "worker 'gw0' crashed" (a default-tier test hung
    for 300 s that way and left no trace of where): the stack of the hung test reaches the run's stderr."""
    from tests.conftest import ROOT

    pytester.makeconftest("from tests.support.timeouts import pytest_timeout_cancel_timer, pytest_timeout_set_timer"
                          "  # noqa: F401\n")
    pytester.makeini("[pytest]\ntimeout_method = thread\n")
    pytester.makepyfile(test_hang=HANG)
    monkeypatch.setenv("PYTHONPATH", str(ROOT))
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "-n", "1")
    assert result.ret != 0
    err = result.stderr.str()
    assert "+++ Timeout: test_hang.py::test_hangs ran longer than 2 s (xdist worker gw0)" in err
    assert "in where_it_hangs" in err and "in test_hangs" in err
