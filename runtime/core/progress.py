"""Progress bars: tqdm on stderr, only when stderr is a terminal (never in logs or CI)."""

from __future__ import annotations

import sys


def progress_bar(total: int, enabled: bool | None = True, **options):
    """A tqdm bar, or None when not enabled (None means: only on a terminal) or stderr is no terminal."""
    if enabled is False or not sys.stderr.isatty():
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, file=sys.stderr, **options)
