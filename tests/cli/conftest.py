"""Fixtures of the command-line tests (tests/cli/commands.py): processes started and killed per test, the shipped
files copied once per session, a fresh project copy per test, and the repository's own files left untouched."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from tests.cli.commands import FULL_RECORD, ROOT, SHIPPED, Process, Run, digest, main_in_process


@pytest.fixture
def spawn(tmp_path):
    """Start commands in the background; every process group still alive is killed at teardown."""
    started: list[Process] = []

    def start(args, cwd, **kw) -> Process:
        p = Process(args, cwd, tmp_path / "logs", **kw)
        started.append(p)
        return p

    yield start
    for p in started:
        p.kill()


@pytest.fixture
def run(spawn, runslow):
    """Run a command to completion (or kill it at the timeout) and return its :class:`Run`: in the default tier a
    command line with no process setting (env, umask, memory limit) through main(argv), otherwise a real process."""

    def execute(args, cwd, timeout: float = 60, **kw) -> Run:
        if not runslow and not kw and args[0] == "-m" and args[1] in ("derive", "runtime"):
            return main_in_process(args, cwd)
        p = spawn(args, cwd, **kw)
        result = p.finish(timeout)
        p.kill()  # orphaned workers, if any
        return result

    return execute


def _tracked(folders=("generated", "models", "docs")) -> list[Path]:
    try:
        names = subprocess.run(["git", "ls-files", *folders], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
        return [ROOT / n for n in names if (ROOT / n).is_file()]
    except (OSError, subprocess.CalledProcessError):
        return [p for f in folders for p in (ROOT / f).rglob("*") if p.is_file() and "__pycache__" not in p.parts]


@pytest.fixture(scope="module", autouse=True)
def checked_in_files_unchanged():
    """The repository's own generated/, models/ and docs/ are never touched by these tests."""
    before = {p: digest(p) for p in _tracked()}
    yield
    changed = [str(p.relative_to(ROOT)) for p, d in before.items() if not p.exists() or digest(p) != d]
    assert not changed, f"checked-in files were modified by the careless-user tests: {changed}"


@pytest.fixture(scope="session")
def shipped(tmp_path_factory) -> Path:
    """A session copy of the shipped generated modules, model files and the full validation record."""
    base = tmp_path_factory.mktemp("shipped")
    for name in SHIPPED:
        (base / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, base / name)
    shutil.copytree(ROOT / FULL_RECORD, base / FULL_RECORD, ignore=shutil.ignore_patterns("*.npz"))
    return base


@pytest.fixture
def proj(shipped, tmp_path) -> Path:
    """A fresh project folder (cwd of the commands): generated/, models/, docs/validation/gov_paper."""
    target = tmp_path / "proj"
    shutil.copytree(shipped, target)
    return target

