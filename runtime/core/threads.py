"""Tasks on threads of this process: the default engine's backend for jobs a cluster would not pay for.

The compiled loops release the GIL (``nogil=True`` in the RK4 skeleton and the steppers), so K
threads run K tasks' loops at once without a worker process to start, import into or feed.
:func:`run_on_threads` keeps the engine's contract (results in task order, ``on_error``, the
lowest failing task reported, see :mod:`runtime.core.engine`) and measures what the engine
decides with: each task's wall and CPU seconds (``time.thread_time``: the work of that thread
alone, whoever else wanted the GIL or the cores meanwhile).

The threads are daemons that take task indices from a shared queue in index order. When the
main thread is interrupted (or a task fails in "raise" mode) the job is cancelled: no thread
starts another task, a running one raises :class:`~runtime.core.errors.Interrupted` at its next
safe point (:func:`runtime.core.signals.check`, between compiled calls: ~0.1 s), and the main
thread does not wait for it, so Ctrl-C is answered at once and a thread still inside a task
cannot hold the interpreter's exit.
"""

from __future__ import annotations

import queue
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

from . import signals

#: Seconds the main thread waits for a result before it looks again (a signal is handled in between).
POLL_SECONDS = 0.05


def run_on_threads(fn: Callable[[Any], Any], tasks: Sequence[Any], indices: list[int], results: list, n_threads: int,
                   on_error: str, bar=None) -> tuple[list[tuple[float, float]], tuple[int, BaseException] | None]:
    """Run ``fn(tasks[i])`` for i in ``indices`` on ``n_threads`` threads, filling ``results[i]``.

    Returns ``(stats, failed)``: (wall, CPU) seconds of every task that completed, and (index, exception)
    of the lowest failing task in "raise" mode (None: none failed; tasks after it were not started, those
    before it completed). In "return" mode an exception takes its task's place in ``results``."""
    pending = deque(indices)
    lock = threading.Lock()
    finished: queue.SimpleQueue = queue.SimpleQueue()
    cancel = threading.Event()

    def work() -> None:
        signals.cancelled_by(cancel)
        try:
            while True:
                with lock:
                    if cancel.is_set() or not pending:
                        return
                    i = pending.popleft()
                wall, cpu = time.perf_counter(), time.thread_time()
                try:
                    outcome = (True, fn(tasks[i]))
                except Exception as exc:
                    outcome = (False, exc)
                finished.put((i, outcome, time.perf_counter() - wall, time.thread_time() - cpu))
        except BaseException:  # Interrupted at a safe point of a cancelled job: nobody waits for this task
            return
        finally:
            signals.cancelled_by(None)
            finished.put(None)

    threads = [threading.Thread(target=work, name=f"hn-engine-{j}", daemon=True) for j in range(min(n_threads, len(indices)))]
    stats: list[tuple[float, float]] = []
    failed: tuple[int, BaseException] | None = None
    try:
        for thread in threads:
            thread.start()
        live = len(threads)
        while live:
            try:
                item = finished.get(timeout=POLL_SECONDS)
            except queue.Empty:
                continue
            if item is None:
                live -= 1
                continue
            i, (ok, value), wall, cpu = item
            stats.append((wall, cpu))
            if ok or on_error == "return":
                results[i] = value
            elif failed is None or i < failed[0]:
                failed = (i, value)
                with lock:  # only earlier tasks are still of use: the lowest failing one is reported
                    earlier = [j for j in pending if j < i]
                    pending.clear()
                    pending.extend(earlier)
            if bar is not None:
                bar.update(1)
    except BaseException:
        cancel.set()
        raise
    return stats, failed
