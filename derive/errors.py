"""The error types of the derivation: a model that cannot be derived, a failed check, unusable arguments.

They belong to the one hierarchy both command lines share (:mod:`hn_errors`, which also holds the
exit codes). A :class:`ModelError` is a :class:`~hn_errors.UsageError`: the command line turns it
into a one-line message and exit status 2, its text naming the model file, the function concerned
and the condition that failed, so a user can fix the file without reading a traceback. A plain
:class:`UsageError` (an output that would overwrite another model's files, two models with one
name) is exit 2 as well; a :class:`VerificationError` is a :class:`~hn_errors.CheckFailed`, exit 3.
"""

from __future__ import annotations

from hn_errors import CheckFailed, UsageError

__all__ = ["ModelError", "UsageError", "VerificationError"]


class ModelError(UsageError):
    """A model file is unusable: bad syntax, missing or ill-behaved functions, no critical point."""

    def __init__(self, source: str, function: str | None, condition: str) -> None:
        self.source = source
        self.function = function
        self.condition = condition
        where = f"{source}: {function}" if function else source
        super().__init__(f"{where}: {condition}")

    def __reduce__(self):  # pickles (a derive worker process sends it to its parent)
        return (type(self), (self.source, self.function, self.condition))


class VerificationError(CheckFailed):
    """An independent numerical check disagreed with the derivation: nothing is written."""

    label = "verification failed"
