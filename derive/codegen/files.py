"""Files written by derive: atomically, and with paths recorded the same way everywhere."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def source_label(path: str) -> str:
    """The model path as recorded: relative to the working directory when inside it."""
    p = Path(path).resolve()
    try:
        return p.relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return p.as_posix()


def write_atomically(files: dict[Path, str]) -> None:
    """Write several files so that each is either its old or its complete new content."""
    staged = []
    try:
        for path, text in files.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
            staged.append((tmp, path))
        for tmp, path in staged:
            os.replace(tmp, path)
    finally:
        for tmp, _ in staged:
            if os.path.exists(tmp):
                os.unlink(tmp)
