"""The runtime's error types and exit codes: those both command lines share (:mod:`hn_errors`).

* :class:`UsageError`: unusable input (a parameter, a file, an output path, a run the parameters
  made blow up). The command line prints its text as one line and exits 2. Every input check of
  the runtime raises it (or a subclass: SimulationError, NoisyRunError, EnsembleError,
  TravellingWaveError).
* :class:`CheckFailed`: an independent check disagreed (exit 3).
* :class:`Interrupted`: SIGINT or SIGTERM arrived (:mod:`runtime.core.signals`; exit 130). It is a
  BaseException, like KeyboardInterrupt, so that ``except Exception`` in library code does not
  swallow it.
Anything else reaching the command line is a bug: exit :data:`EXIT_INTERNAL` with a hint to
rerun with ``--debug``. The classes are derive's as well (``derive.errors.UsageError`` is this
class), so one ``except UsageError`` catches unusable input from either package.
"""

from __future__ import annotations

from hn_errors import (
    EXIT_CHECK,
    EXIT_DRIFT,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    CheckFailed,
    HNError,
    Interrupted,
    UsageError,
    exit_status,
)

__all__ = ["EXIT_CHECK", "EXIT_DRIFT", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_USAGE", "CheckFailed",
           "HNError", "Interrupted", "UsageError", "exit_status"]
