"""Processes of a session, for the tests and benchmarks that stop jobs with signals and check that nothing is left
(tests/runtime/core/test_engine.py, benchmarks/bench_signals.py)."""

from __future__ import annotations

import os

import psutil


def session_processes(sid: int) -> list[int]:
    """Live (not zombie) processes of session ``sid``: a child started in its own session and all it forked."""
    out = []
    for proc in psutil.process_iter(["status"]):
        try:
            if os.getsid(proc.pid) == sid and proc.info["status"] != psutil.STATUS_ZOMBIE:
                out.append(proc.pid)
        except (ProcessLookupError, PermissionError):
            pass
    return out


def descendants(pid: int) -> list[psutil.Process]:
    """Every process ``pid`` started, and they started (none once it is gone)."""
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def kill_session(sid: int) -> None:
    """SIGKILL every live process of session ``sid`` (a test that failed must not leave a job's workers running)."""
    import signal

    for pid in session_processes(sid):
        try:
            os.kill(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
