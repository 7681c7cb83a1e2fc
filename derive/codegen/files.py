"""Files written by derive: atomically, with normal permissions, and with paths recorded the same way everywhere.

The recorded model path (the header's command, ``MODEL['source']``, the report) is relative to
the project root, which the command line takes to be the parent of ``--out`` (``generated/``'s
parent), so the same model gives the same text from any working directory (:func:`source_label`).

The permission lines of :func:`write_atomically` are a copy of runtime/core/results.py's
``umask``/``atomic_file`` (derive and runtime never import each other): ``mkstemp`` creates 0600,
and a generated module or report should be as readable as any file the user writes.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def source_label(path: str | Path, root: str | Path | None = None) -> str:
    """The model path as recorded: relative to root (default: the working directory) when inside it, else absolute."""
    p = Path(path).resolve()
    base = Path(root).resolve() if root is not None else Path.cwd().resolve()
    try:
        return p.relative_to(base).as_posix()
    except ValueError:
        return p.as_posix()


def project_root(out_dir: str | Path) -> Path:
    """The project root of an output folder: its parent (``generated/`` lives at the root)."""
    return Path(out_dir).resolve().parent


def model_label(m) -> str:
    """The path a model's outputs record: the label the command line set, or relative to the working directory."""
    return m.label or source_label(m.source)


def _umask() -> int:
    current = os.umask(0o022)
    os.umask(current)
    return current


def write_atomically(files: dict[Path, str]) -> None:
    """Write several files so that each is either its old or its complete new content (mode 0666 less the umask)."""
    staged = []
    mode = 0o666 & ~_umask()
    try:
        for path, text in files.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
            staged.append((tmp, path))
            os.fchmod(fd, mode)
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
        for tmp, path in staged:
            os.replace(tmp, path)
    finally:
        for tmp, _ in staged:
            if os.path.exists(tmp):
                os.unlink(tmp)
