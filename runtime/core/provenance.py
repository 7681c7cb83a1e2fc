"""The code version a record names: the runtime's version and, inside a git checkout, its commit.

One place for it, so every record that names the code that wrote it says it the same way.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

from .. import __version__


def git_commit() -> str:
    """The commit of the code (``git rev-parse --short=12 HEAD``), or "unknown" outside a repository."""
    try:
        done = subprocess.run(["git", "-C", str(Path(__file__).resolve().parent), "rev-parse", "--short=12", "HEAD"],
                              capture_output=True, text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return done.stdout.strip() or "unknown"


def code_version(**parts: str) -> dict[str, str]:
    """{"runtime": runtime.__version__, **parts, "git": the commit}: the code version of a record
    (parts: the version of a record's own format, e.g. phase="phase 0.2")."""
    return {"runtime": __version__, **parts, "git": git_commit()}
