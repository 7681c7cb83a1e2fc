"""The code version a record names: the runtime's version and, inside a git checkout, its commit.

One place for it, so every record that names the code that wrote it says it the same way.
"""

from __future__ import annotations

import functools
import subprocess
from pathlib import Path

from .. import __version__


def _git(*args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(Path(__file__).resolve().parent), *args],
                              capture_output=True, text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


@functools.cache  # once per process: the code that runs is the code imported (later edits do not run)
def git_commit() -> str:
    """The commit of the code (``git rev-parse --short=12 HEAD``), "+dirty" after it when tracked files differ from it
    (a record written from an edited checkout then does not name a commit that is not the code that ran), or
    "unknown" outside a repository."""
    commit = _git("rev-parse", "--short=12", "HEAD")
    if not commit:
        return "unknown"
    changed = _git("status", "--porcelain", "--untracked-files=no")
    return commit + ("+dirty" if changed else "")


def code_version(**parts: str) -> dict[str, str]:
    """{"runtime": runtime.__version__, **parts, "git": the commit}: the code version of a record
    (parts: the version of a record's own format, e.g. phase="phase 0.2")."""
    return {"runtime": __version__, **parts, "git": git_commit()}
