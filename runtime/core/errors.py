"""The runtime's error types and the exit status the command line gives each (the README's exit codes).

* :class:`UsageError`: unusable input (a parameter, a file, an output path, a run the parameters
  made blow up). The command line prints its text as one line and exits 2. Every input check of
  the runtime raises it (or a subclass: SimulationError, NoisyRunError, EnsembleError).
* :class:`CheckFailed`: an independent check disagreed (exit 3).
* :class:`Interrupted`: SIGINT or SIGTERM arrived (:mod:`runtime.core.signals`; exit 130). It is a
  BaseException, like KeyboardInterrupt, so that ``except Exception`` in library code does not
  swallow it.
Anything else reaching the command line is a bug: exit :data:`EXIT_INTERNAL` with a hint to
rerun with ``--debug``.
"""

from __future__ import annotations

EXIT_OK, EXIT_DRIFT, EXIT_USAGE, EXIT_CHECK = 0, 1, 2, 3
EXIT_INTERNAL = 70  # EX_SOFTWARE of sysexits.h: an internal error (a bug), never 1 (derive's "drift")
EXIT_INTERRUPTED = 130  # 128 + SIGINT, for SIGTERM as well


class UsageError(ValueError):
    """Unusable input; the message is one line that names the input and what to do."""


class CheckFailed(RuntimeError):
    """An independent check failed (exit 3)."""


class Interrupted(BaseException):
    """SIGINT or SIGTERM; ``detail`` says what was kept (e.g. the last checkpoint)."""

    def __init__(self, signal_name: str, detail: str = "") -> None:
        super().__init__(signal_name)
        self.signal_name = signal_name
        self.detail = detail
