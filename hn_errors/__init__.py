"""The errors and exit codes of both command lines (``python -m derive`` and ``python -m runtime``).

derive and runtime never import each other; both import this package, which imports nothing of
the project. One hierarchy, one table:

=====================  ====  =====================================================================
exception              exit  meaning
=====================  ====  =====================================================================
(none)                 0     success (``derive --check``: no drift)
(drift)                1     ``derive --check`` found a generated file that differs from a fresh derivation
:class:`UsageError`    2     unusable input: a model file, a parameter, a path; one line naming it
:class:`CheckFailed`   3     an independent numerical check disagreed; nothing was written
(anything else)        70    an internal error, a bug (EX_SOFTWARE of sysexits.h; ``--debug`` shows it)
:class:`Interrupted`   130   SIGINT or SIGTERM (128 + SIGINT for both)
=====================  ====  =====================================================================

:class:`UsageError` is a ValueError and :class:`CheckFailed` a RuntimeError, so library callers may
catch them as such; each family of errors of the two packages subclasses one of them (derive's
``ModelError`` a UsageError, its ``VerificationError`` a CheckFailed; the runtime's
``SimulationError`` ... UsageErrors). :class:`Interrupted` is a BaseException, like
KeyboardInterrupt, so that ``except Exception`` in library code does not swallow it.
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_DRIFT = 1
EXIT_USAGE = 2
EXIT_CHECK = 3
EXIT_INTERNAL = 70  # EX_SOFTWARE of sysexits.h: a bug, never 1 (derive's "drift")
EXIT_INTERRUPTED = 130  # 128 + SIGINT, for SIGTERM as well


class HNError(Exception):
    """Base of the errors a command line reports as one line with an exit status of its own."""

    #: the command line's exit status for this error
    exit_status = EXIT_INTERNAL
    #: the word the command line prints before the message (``derive: error: ...``)
    label = "error"


class UsageError(HNError, ValueError):
    """Unusable input; the message is one line that names the input and what to do (exit 2)."""

    exit_status = EXIT_USAGE


class CheckFailed(HNError, RuntimeError):
    """An independent check disagreed with what was computed (exit 3)."""

    exit_status = EXIT_CHECK
    label = "check failed"


class Interrupted(BaseException):
    """SIGINT or SIGTERM (exit 130); ``detail`` says what was kept (e.g. the last checkpoint)."""

    exit_status = EXIT_INTERRUPTED

    def __init__(self, signal_name: str, detail: str = "") -> None:
        super().__init__(signal_name)
        self.signal_name = signal_name
        self.detail = detail

    def __reduce__(self):  # pickles (a worker process sends it to its parent)
        return (type(self), (self.signal_name, self.detail))


def exit_status(exc: BaseException) -> int:
    """The exit status of an exception that reached a command line's error boundary (the table above)."""
    if isinstance(exc, Interrupted | KeyboardInterrupt):
        return EXIT_INTERRUPTED
    if isinstance(exc, HNError):
        return exc.exit_status
    return EXIT_INTERNAL


__all__ = ["EXIT_CHECK", "EXIT_DRIFT", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_USAGE", "CheckFailed",
           "HNError", "Interrupted", "UsageError", "exit_status"]
