"""An ensemble starts no more worker processes than it has runs. A real process (its process group is counted)."""

from __future__ import annotations

import time

import pytest

from tests.cli.commands import SHORT_ENSEMBLE, linux_only, runtime


@pytest.mark.full
@linux_only
def test_workers_beyond_the_runs_are_not_started(spawn, proj):
    """Issue 9: "`--workers 1000 --runs 4` forks 1000 processes (19 s instead of 0.3 s)." (here 40 workers for 2
    runs; a worker may come with one helper process, as a Dask nanny does)."""
    p = spawn(runtime("spectrum", "granular_paper", *SHORT_ENSEMBLE, "--workers", "40", "--out", "s.npz"), proj)
    largest = 0
    while p.alive():
        largest = max(largest, len(p.group()))
        time.sleep(0.01)
    r = p.finish(60)
    assert r.returncode == 0, r.describe()
    assert largest <= 2 + 2 * 2, f"{largest} processes for 2 runs"


