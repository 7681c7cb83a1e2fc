"""One way to stop a long command: SIGINT and SIGTERM become :class:`~runtime.core.errors.Interrupted`.

The command line runs every command inside :func:`interruptible`. The first SIGINT (Ctrl-C) or
SIGTERM raises Interrupted in the main thread as soon as Python regains control, so ``finally``
blocks run (temporary files are removed, see :mod:`runtime.core.results`) and the command line
exits 130 with one line; later signals are ignored while that cleanup runs. Inside
:func:`deferred` a signal is only recorded and raised when the block ends: the simulation loop
runs each compiled chunk and its bookkeeping there, so an interrupted run always stops in a
consistent state, which it can checkpoint. Compiled code does not return to Python until its
call ends, so the loops bound each call by work (about 2^22 site-steps, tens of milliseconds).

Threads (the default engine runs small jobs on threads of this process, :mod:`runtime.core.engine`)
keep their own :func:`deferred` depth, so a thread inside a compiled chunk never holds back the
main thread's Interrupted; a thread's safe points (:func:`check`, the end of :func:`deferred`)
raise Interrupted once a signal arrived or once its job was cancelled (:func:`cancelled_by`: the
engine cancels the job when the main thread is interrupted).

Local Dask workers ignore SIGINT (Ctrl-C reaches the whole process group; the parent decides: they
inherit it from the forkserver, :mod:`runtime.core.cluster`) and are killed by the parent.

Outside :func:`interruptible` (the Python API) nothing is installed: Ctrl-C raises
KeyboardInterrupt as usual, and the loops treat it the same way.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

from .errors import Interrupted

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_state = {"active": False, "signal": None}
_thread = threading.local()  # .defer: depth of deferred() blocks in this thread; .cancel: the job's Event


def _depth() -> int:
    return getattr(_thread, "defer", 0)


def _handler(signum, frame) -> None:
    if _state["signal"] is not None:
        return  # already stopping: a second Ctrl-C must not break the cleanup
    _state["signal"] = signal.Signals(signum).name
    if _depth() == 0:  # the handler runs in the main thread: its own depth
        raise Interrupted(_state["signal"])


@contextmanager
def interruptible() -> Iterator[None]:
    """SIGINT and SIGTERM raise Interrupted inside this block (main thread only; nested blocks share one)."""
    if _state["active"] or threading.current_thread() is not threading.main_thread():
        yield
        return
    _state.update(active=True, signal=None)
    _thread.defer = 0
    previous = {sig: signal.signal(sig, _handler) for sig in SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        _state.update(active=False, signal=None)
        _thread.defer = 0


def check() -> None:
    """Raise Interrupted if a signal arrived, or this thread's job was cancelled (a safe point of a loop)."""
    if _state["signal"] is not None:
        raise Interrupted(_state["signal"])
    cancel = getattr(_thread, "cancel", None)
    if cancel is not None and cancel.is_set():
        raise Interrupted("cancelled", "the engine cancelled the job")


def cancelled_by(event: threading.Event | None) -> None:
    """Make ``event`` this thread's cancellation: once it is set, :func:`check` raises here (engine threads)."""
    _thread.cancel = event


@contextmanager
def deferred() -> Iterator[None]:
    """Hold signals until the block ends, then raise Interrupted (a compiled chunk and its bookkeeping)."""
    _thread.defer = _depth() + 1
    try:
        yield
    finally:
        _thread.defer -= 1
    if _thread.defer == 0:
        check()


def leave(code: int) -> None:
    """Exit with ``code`` at once: flush stdout and stderr, run the atexit hooks (temporary folders, distributed's
    and multiprocessing's) and end the process without the interpreter's finalisation, which takes ~1 s once
    numba and distributed are imported (more on a loaded machine: the heap's teardown, module by module). The
    command lines leave this way when interrupted (exit 130 within a second, benchmarks/bench_signals.py)."""
    import atexit
    import os
    import sys

    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    with contextlib.suppress(BaseException):
        atexit._run_exitfuncs()  # what sys.exit would run first; a hook that fails must not change the exit code
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)
