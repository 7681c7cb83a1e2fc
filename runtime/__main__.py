"""Entry point of ``python -m runtime``; see :mod:`runtime.cli`."""

import sys

from .cli import EXIT_INTERRUPTED, main

code = main()
if code == EXIT_INTERRUPTED:  # interrupted: leave at once (the interpreter's finalisation takes ~1 s), still 130
    from .core.signals import leave

    leave(code)
sys.exit(code)
