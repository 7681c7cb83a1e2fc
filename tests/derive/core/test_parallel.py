"""derive.core.parallel.fork_map: a loop's results and errors, in order, whether or not it forks."""

from __future__ import annotations

import os

import pytest

from derive.core import parallel, timing
from derive.errors import ModelError


def _square(k: int) -> tuple[int, int]:
    with timing.phase(f"item {k}"):
        return k * k, os.getpid()


def _fail_at_three(k: int) -> int:
    if k == 3:
        raise ModelError("m.py", "U", f"item {k} failed")
    return k


def _nested(k: int) -> list:
    return [pid for _, pid in parallel.fork_map(_square, [k, k + 1])]


@pytest.fixture(params=["1", "2"])
def workers(request, monkeypatch):
    monkeypatch.setenv("DERIVE_WORKERS", request.param)
    monkeypatch.setattr(parallel.threading, "active_count", lambda: 1)  # pytest may run helper threads
    return int(request.param)


def test_results_come_back_in_order_and_the_work_is_shared(workers):
    with timing.recording() as phases:
        out = parallel.fork_map(_square, list(range(7)), costs=[7, 1, 1, 1, 1, 1, 1])
    assert [v for v, _ in out] == [k * k for k in range(7)]
    pids = {pid for _, pid in out}
    assert len(pids) == workers and os.getpid() in pids
    assert sorted(p.name for p in phases) == sorted(f"item {k}" for k in range(7))  # a worker's phases come back


def test_the_first_error_in_order_is_raised_and_no_worker_is_left(workers, monkeypatch):
    forked = []
    real_fork = os.fork

    def fork():
        pid = real_fork()
        if pid:
            forked.append(pid)
        return pid

    monkeypatch.setattr(parallel.os, "fork", fork)
    with pytest.raises(ModelError, match="item 3 failed") as info:
        parallel.fork_map(_fail_at_three, list(range(6)))
    assert info.value.source == "m.py"  # it crossed the pipe intact
    assert len(forked) == workers - 1
    for pid in forked:  # reaped: not running, not a zombie
        with pytest.raises(ChildProcessError):
            os.waitpid(pid, os.WNOHANG)


def test_return_exceptions_attempts_every_item(workers):
    out = parallel.fork_map(_fail_at_three, list(range(6)), return_exceptions=True)
    assert [v for v in out if not isinstance(v, Exception)] == [0, 1, 2, 4, 5]
    assert isinstance(out[3], ModelError)


def test_a_nested_call_runs_in_its_process(workers):
    out = parallel.fork_map(_nested, [0, 10])
    for pids in out:
        assert len(set(pids)) == 1  # the inner call did not fork again


def test_with_threads_running_it_does_not_fork(monkeypatch):
    monkeypatch.setenv("DERIVE_WORKERS", "2")
    monkeypatch.setattr(parallel.threading, "active_count", lambda: 2)
    assert parallel.workers_available() == 1
    assert {pid for _, pid in parallel.fork_map(_square, [1, 2, 3])} == {os.getpid()}
