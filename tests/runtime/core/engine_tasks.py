"""Task functions for tests/runtime/core/test_engine.py: top-level in an importable module, so Dask workers can unpickle them."""

from __future__ import annotations

import os
import sys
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


def main(argv: list[str]) -> int:
    """``python tests/runtime/core/engine_tasks.py MARKER_DIR``: a long engine job on 2 workers; 130 when interrupted (as the CLI)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[3]))
    from functools import partial

    from runtime.core.engine import run_tasks
    from runtime.core.errors import Interrupted
    from tests.runtime.core.engine_tasks import spin_forever

    try:
        run_tasks(partial(spin_forever, argv[0]), list(range(8)), workers=2, chunksize=1)
    except (KeyboardInterrupt, Interrupted):
        print("interrupted", flush=True)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
