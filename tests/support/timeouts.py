"""pytest-timeout's "thread" method inside a pytest-xdist worker, with the stacks reaching the run's log.

pytest-timeout ends a hung test by dumping every thread's stack to the terminal and leaving the process
(os._exit); in an xdist worker that terminal is not the run's, so the log said only "worker 'gw0' crashed
while running ..." (a default-tier test once hung there for 300 s and left no trace of where). Here the
worker's timer writes the test's name and every thread's stack (faulthandler) to the process's own stderr,
which the worker inherits from the run, with the capture suspended, and then leaves as pytest-timeout
does. Outside xdist workers, or with another method, pytest-timeout's own timer runs.
"""

from __future__ import annotations

import faulthandler
import os
import threading

import pytest


def _in_xdist_worker(item) -> bool:
    return hasattr(item.config, "workerinput")


@pytest.hookimpl(tryfirst=True, optionalhook=True)
def pytest_timeout_set_timer(item, settings):
    if not _in_xdist_worker(item) or settings.method != "thread" or not settings.timeout:
        return None

    def expire() -> None:
        capman = item.config.pluginmanager.getplugin("capturemanager")
        if capman is not None:
            capman.suspend_global_capture(item)
        worker = item.config.workerinput.get("workerid", "?")
        os.write(2, f"\n+++ Timeout: {item.nodeid} ran longer than {settings.timeout:g} s (xdist worker {worker}); "
                    "every thread's stack +++\n".encode())
        faulthandler.dump_traceback(file=2, all_threads=True)
        os._exit(1)

    timer = threading.Timer(settings.timeout, expire)
    timer.name = "hn-timeout"
    timer.daemon = True
    item._hn_timeout_timer = timer
    timer.start()
    return True


@pytest.hookimpl(tryfirst=True, optionalhook=True)
def pytest_timeout_cancel_timer(item):
    timer = getattr(item, "_hn_timeout_timer", None)
    if timer is None:
        return None
    timer.cancel()
    return True
