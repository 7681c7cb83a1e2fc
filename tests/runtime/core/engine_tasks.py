"""Task functions for tests/runtime/core/test_engine.py: top-level in an importable module, so Dask workers can unpickle them."""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path

from numba import njit


def square_late(i: int) -> int:
    """i^2, later for small i (so tasks finish out of order)."""
    time.sleep(0.02 * (5 - i % 6))
    return i * i


def fail_on_three(i: int) -> int:
    if i == 3:
        raise ValueError(f"task argument {i} is unlucky")
    return -i


def pid(_) -> int:
    return os.getpid()


def thread_and_pid(_) -> tuple[int, int]:
    """Where the task ran: (thread id, process id); a little sleep, so threads share the tasks."""
    time.sleep(0.05)
    return threading.get_ident(), os.getpid()


@njit(cache=True)
def _spin(n):
    x = 0.0
    for i in range(n):
        x = x * 0.999999 + i * 1e-9
    return x


def spin_forever(marker_dir: str, _task: int) -> float:
    """Write this worker's pid under marker_dir, then hold the GIL in compiled code for a very long time."""
    _spin(10)
    Path(marker_dir, str(os.getpid())).touch()
    return _spin(10**13)


@njit(cache=True, nogil=True)
def _spin_released(n):
    x = 0.0
    for i in range(n):
        x = x * 0.999999 + i * 1e-9
    return x


def spin_in_chunks(marker_dir: str, task: int) -> float:
    """Task 0 returns at once (so the default engine puts the others on threads); the others write this thread's
    id under marker_dir and then run compiled chunks that release the GIL, with a safe point between (as
    runtime.core.runs.advance does), for a very long time."""
    from runtime.core import signals

    x = _spin_released(10)
    if task == 0:
        return x
    Path(marker_dir, f"thread-{threading.get_ident()}").touch()
    while True:
        x += _spin_released(10**6)
        signals.check()


# with a second argument "threads" main runs spin_in_chunks on the default engine, whose threads take it
def main(argv: list[str]) -> int:
    """``python tests/runtime/core/engine_tasks.py MARKER_DIR``: a long engine job on 2 workers; 130 when interrupted (as the CLI)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[3]))
    import faulthandler
    import signal
    from functools import partial

    faulthandler.register(signal.SIGUSR1, all_threads=True)  # the test asks where a job that does not stop hangs

    from runtime.core.engine import run_tasks
    from runtime.core.errors import Interrupted
    from tests.runtime.core.engine_tasks import spin_forever

    try:
        if argv[1:] == ["threads"]:  # this file's own function: threads need not unpickle it
            run_tasks(partial(spin_in_chunks, argv[0]), list(range(8)))
        else:
            run_tasks(partial(spin_forever, argv[0]), list(range(8)), workers=2, chunksize=1)
    except (KeyboardInterrupt, Interrupted):
        print("interrupted", flush=True)
        return 130
    return 0


if __name__ == "__main__":
    code = main(sys.argv[1:])
    if code == 130:  # as python -m runtime leaves when interrupted (runtime/__main__.py)
        from runtime.core.signals import leave

        leave(code)
    sys.exit(code)
