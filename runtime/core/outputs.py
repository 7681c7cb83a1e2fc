"""The one output-path guard of the runtime: every command checks where it will write before it computes.

:func:`check_output_file` (``simulate``/``resume --out``, ``--checkpoint``, ``spectrum --out``)
refuses a directory, a parent that is not a folder or cannot be written, a ``.py`` target, and an
existing file that this runtime did not write (unless ``force``). :func:`check_output_folder`
(``validate --out``) accepts an empty or missing folder, or one holding a validation record of the
same model and mode (quick or full), unless ``force``. :func:`staged_folder` makes a validation
record appear whole: everything is written into a hidden staging folder inside the record's
folder and moved in only when complete; on an error or a signal the staging folder is removed, so
the old record stays as it was.

Writability is tested by creating (and removing) a temporary file: ``os.access`` says yes to root
for every folder, writable or not.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from . import signals
from .errors import UsageError
from .results import read_metadata

RECORD = "validation.json"
STAGING_PREFIX = ".partial-"


def _existing_ancestor(path: Path) -> Path:
    """The nearest ancestor of path that exists (path's parent first)."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    return parent


def _check_folder_writable(folder: Path, shown: Path) -> None:
    """Refuse when the nearest existing ancestor of folder (itself included) is not a writable folder."""
    base = folder if folder.exists() else _existing_ancestor(folder)
    if not base.is_dir():
        raise UsageError(f"{shown}: {base} is not a folder (it is a file): choose another place to write")
    try:
        with signals.deferred():  # a SIGTERM between creating and removing the probe would leave it behind
            fd, probe = tempfile.mkstemp(dir=base, prefix=".hn-write-test.")
            os.close(fd)
            os.unlink(probe)
    except OSError as exc:
        raise UsageError(f"{shown}: cannot write in {base} ({exc.strerror or exc})") from None


def written_by_runtime(path: Path) -> bool:
    """True for an .npz this runtime wrote (a result, checkpoint or ensemble)."""
    info = read_metadata(path)
    return info is not None and ("runtime_version" in info or str(info.get("format", "")).startswith("hn-runtime"))


def check_output_file(path: str | Path, force: bool = False, option: str = "--out") -> Path:
    """The output path, or a one-line :class:`UsageError` before anything is computed (see the module docstring)."""
    path = Path(path)
    if path.suffix == ".py":
        raise UsageError(f"{option} {path}: refusing to write a result over a .py file (results are .npz archives); "
                         "choose a name ending in .npz")
    if path.is_dir():
        raise UsageError(f"{option} {path}: is a folder; give a file name (e.g. {path / 'result.npz'})")
    _check_folder_writable(path.parent, path)
    if path.exists() and not force and not written_by_runtime(path):
        raise UsageError(f"{option} {path}: exists and is not a result this runtime wrote; refusing to replace it "
                         "(choose another name, or pass --force to overwrite it)")
    return path


def record_mode(folder: Path, record: str = RECORD) -> dict | None:
    """The record file (validation.json, sweep.json, ...) of a record folder, or None."""
    try:
        info = json.loads((folder / record).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return info if isinstance(info, dict) else None


def check_output_folder(folder: str | Path, model: str, quick: bool, force: bool = False, record: str = RECORD,
                        kind: str = "validation") -> Path:
    """A record's output folder (a validation's; a sweep's with record="sweep.json"), checked before it runs
    (see the module docstring)."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"--out {folder}: is a file, not a folder")
    _check_folder_writable(folder, folder)
    if force or not folder.exists():
        return folder
    contents = [p for p in folder.iterdir() if not p.name.startswith(".") and p.name != "__pycache__"]
    if not contents:
        return folder
    info = record_mode(folder, record)
    mode = "quick" if quick else "full"
    if info is None:
        raise UsageError(f"--out {folder}: holds files that are not a {kind} record; choose an empty folder "
                         "(or pass --force to write into it)")
    theirs_model = info.get("model", (info.get("metadata") or {}).get("model"))
    if theirs_model != model:
        raise UsageError(f"--out {folder}: holds the {kind} of {theirs_model!r}, not of {model!r}; choose "
                         "another folder (or pass --force to replace it)")
    theirs = "quick" if info.get("quick", False) else "full"
    if theirs != mode:
        raise UsageError(f"--out {folder}: holds a {theirs} {kind} of {model}; refusing to replace it with a {mode} "
                         "one (choose another folder, or pass --force)")
    return folder


def record_files(staging: Path, record: str = RECORD) -> list[str]:
    """The names a record file lists as its record's files (everything staged, and itself)."""
    return sorted({p.name for p in Path(staging).iterdir()} | {record})


@contextmanager
def staged_folder(folder: Path, record: str = RECORD) -> Iterator[Path]:
    """Yield a staging folder inside ``folder``; when the block succeeds its files replace the record's.

    The old record's files that the new one does not write again are removed (those listed in its
    record file's ``files``, or its ``metadata.files``); on any exception or signal the staging folder
    is removed instead."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=folder, prefix=STAGING_PREFIX))
    try:
        yield staging
        with signals.deferred():  # the move is quick: let it finish
            old = record_mode(folder, record) or {}
            new = sorted(p.name for p in staging.iterdir())
            for name in sorted(new, key=lambda n: n == record):  # the record file last
                os.replace(staging / name, folder / name)
            listed = old.get("files") or (old.get("metadata") or {}).get("files") or []
            for name in listed:
                stale = folder / str(name)
                if str(name) not in new and stale.is_file() and stale.parent == folder:
                    stale.unlink()
    finally:
        shutil.rmtree(staging, ignore_errors=True)
