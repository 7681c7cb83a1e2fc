"""Running the two command lines as a careless user does, and what the tests of tests/cli assert about the outcome.

Black-box where possible: the command lines run as ``python -m derive ...`` / ``python -m runtime ...`` in a temporary
copy of the project (``proj``: the shipped generated modules and model files, copied once per session), and the Python
API is imported only from the top-level packages. Nothing here writes to the repository (tests/cli/conftest.py checks
that the checked-in files of generated/, models/ and docs/ are unchanged).

Exit codes (the same for both command lines): 0 success, 1 drift (derive --check), 2 unusable input, 3 failed
independent check, 130 interrupted. "One line" means that stderr has exactly one non-empty line, that it starts with
the program name (``derive:`` or ``runtime:``), names the problem, and that there is no traceback.

Every subprocess runs in its own session (process group) with an address-space limit, and the whole group is killed
when the test ends, so a regression (a hang, a runaway allocation, orphaned worker processes) costs a timeout, not the
machine.

Two tiers (tests/conftest.py): the tests of the modules marked ``slow`` here run a command line with no process
setting through its own entry point (``main(argv)``, in the test process, in the project copy: the same exit status
and the same two streams, without a Python start-up per case) in the default tier, and in real processes in the second
(``--full``); what only a real process shows (imports in a fresh interpreter, numba's cache across processes, signals,
an address-space limit, the umask) runs as a process in both.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import re
import resource
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest


def _find_root() -> Path:
    """The project root (the folder holding pyproject.toml), wherever this file is moved to."""
    for parent in Path(__file__).resolve().parents:
        if (parent / "pyproject.toml").is_file():
            return parent
    raise RuntimeError("no pyproject.toml above the tests")


ROOT = _find_root()
SHIPPED = ("generated/gov_paper.py", "generated/gov_paper.md", "generated/granular_paper.py", "generated/granular_paper.md",
           "models/gov_paper.py", "models/granular_paper.py", "models/ov_bando.py")
FULL_RECORD = "docs/validation/gov_paper"  # the checked-in full validation record of the paper's traffic model
SIGNAL_LIMIT = 2.5  # seconds from the signal to the exit (the issue: "stop within about a second")
MEMORY_GIB = 8  # address-space limit of every subprocess (a runaway allocation fails instead of swapping)
EXIT_DRIFT, EXIT_INPUT, EXIT_CHECK, EXIT_INTERRUPTED = 1, 2, 3, 130
linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


# ---------------------------------------------------------------------------------------------
# running the command lines


@dataclass
class Run:
    """A finished (or killed) subprocess."""

    args: list[str]
    returncode: int | None  # None: still running at the timeout, killed
    stdout: str
    stderr: str
    seconds: float

    def describe(self) -> str:
        status = "killed at the timeout" if self.returncode is None else f"exit {self.returncode}"
        err = "\n    ".join(self.stderr.strip().splitlines()[-8:])
        out = "\n    ".join(self.stdout.strip().splitlines()[:4])
        return f"`{' '.join(self.args)}`: {status} after {self.seconds:.1f} s\n  stderr:\n    {err}\n  stdout:\n    {out}"


class Process:
    """A subprocess in its own process group, output to files (no pipe can fill up)."""

    def __init__(self, args: list[str], cwd: Path, logs: Path, env: dict | None = None, umask: int | None = None,
                 memory_gib: float = MEMORY_GIB, sigint_ignored: bool = False) -> None:
        self.args = [str(a) for a in args]
        logs.mkdir(parents=True, exist_ok=True)
        stem = f"{time.monotonic_ns()}"
        self.out_path, self.err_path = logs / f"{stem}.out", logs / f"{stem}.err"
        path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
        full_env = {**os.environ, "PYTHONPATH": path, **(env or {})}
        full_env = {k: v for k, v in full_env.items() if v is not None}  # env={"NAME": None} unsets NAME
        limit = int(memory_gib * 2**30)

        def prepare() -> None:
            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
            if umask is not None:
                os.umask(umask)
            if sigint_ignored:  # as a shell without job control starts a background command (cmd &)
                signal.signal(signal.SIGINT, signal.SIG_IGN)

        with open(self.out_path, "w") as out, open(self.err_path, "w") as err:
            self.proc = subprocess.Popen([sys.executable, *self.args], cwd=cwd, env=full_env, stdout=out, stderr=err,
                                         stdin=subprocess.DEVNULL, start_new_session=True, preexec_fn=prepare)
        self.start = time.monotonic()
        self.signalled: float | None = None

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def group(self) -> list[int]:
        """Live (not zombie) processes of this process group: the command and its workers."""
        members = []
        for entry in os.listdir("/proc"):
            if not entry.isdigit():
                continue
            try:
                stat = Path("/proc", entry, "stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if int(fields[2]) == self.pid and fields[0] != "Z":
                members.append(int(entry))
        return members

    def wait_until(self, ready, timeout: float, what: str) -> None:
        """Poll ``ready()`` until it is true; fail if the process ends first or the time runs out."""
        deadline = time.monotonic() + timeout
        while not ready():
            if not self.alive():
                pytest.fail(f"the command ended before {what}:\n{self.finish(0).describe()}")
            if time.monotonic() > deadline:
                self.kill()
                pytest.fail(f"no {what} within {timeout:g} s:\n{self.finish(0).describe()}")
            time.sleep(0.002)

    def send(self, sig: int, group: bool) -> None:
        """A signal to the process group (what Ctrl-C in a terminal does) or to the command alone (kill PID)."""
        self.signalled = time.monotonic()
        (os.killpg if group else os.kill)(self.pid, sig)

    def finish(self, timeout: float) -> Run:
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pass
        code = self.proc.poll()
        end = time.monotonic()
        if code is None:
            self.kill()
        since = self.signalled if self.signalled is not None else self.start
        return Run(self.args, code, self.out_path.read_text(errors="replace"), self.err_path.read_text(errors="replace"),
                   end - since)

    def wait_for_empty_group(self, timeout: float = 1.0) -> list[int]:
        """Wait up to timeout for every process of the group to end; return those still alive."""
        deadline = time.monotonic() + timeout
        while self.group() and time.monotonic() < deadline:
            time.sleep(0.02)
        return self.group()

    def kill(self) -> None:
        try:
            os.killpg(self.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass


def main_in_process(args: list[str], cwd: Path) -> Run:
    """``python -m derive|runtime ARGS`` through its ``main(argv)`` in this process, in cwd: the exit status and the
    two streams the command gives (argparse's refusals leave main with SystemExit, as they leave the process).

    As a process ends, the modules the command loaded from the project copy are forgotten afterwards, so the next
    command loads them from disk again, as a new process does (a test may edit one in between)."""
    if args[1] == "derive":
        from derive.cli import main
    else:
        from runtime.cli import main
    out, err = io.StringIO(), io.StringIO()
    start = time.monotonic()
    before = set(sys.modules)
    try:
        with contextlib.chdir(cwd), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main([str(a) for a in args[2:]])
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 1
    finally:
        _forget_modules_under(Path(cwd).resolve(), set(sys.modules) - before)
    return Run([str(a) for a in args], code, out.getvalue(), err.getvalue(), time.monotonic() - start)


def _forget_modules_under(folder: Path, names: set[str]) -> None:
    """Remove from sys.modules the modules among names whose file lies under folder."""
    for name in names:
        file = getattr(sys.modules.get(name), "__file__", None)
        if file and Path(file).resolve().is_relative_to(folder):
            del sys.modules[name]


def assert_one_line(r: Run, program: str, *fragments: str, forbidden: tuple[str, ...] = ()) -> str:
    """stderr is exactly one non-empty line starting with ``program:``, with no traceback; each
    regex fragment occurs in it (case-insensitive), no forbidden one does. Returns the line."""
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert "Traceback" not in r.stderr, f"a traceback instead of one line:\n{r.describe()}"
    assert len(lines) == 1, f"{len(lines)} lines on stderr instead of one:\n{r.describe()}"
    line = lines[0]
    assert line.startswith(f"{program}:"), f"the line does not start with '{program}:':\n{r.describe()}"
    for fragment in fragments:
        assert re.search(fragment, line, re.I), f"the line does not name {fragment!r}:\n{r.describe()}"
    for fragment in forbidden:
        assert not re.search(fragment, line, re.I), f"the line shows {fragment!r}:\n{r.describe()}"
    return line


def assert_refused(r: Run, program: str, *fragments: str, forbidden: tuple[str, ...] = ()) -> str:
    assert r.returncode == EXIT_INPUT, f"expected exit {EXIT_INPUT} (unusable input):\n{r.describe()}"
    return assert_one_line(r, program, *fragments, forbidden=forbidden)


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def tree_digest(folder: Path) -> dict[str, str]:
    """{relative path: sha256} of every file under folder (numba caches excluded; files that vanish while
    they are read, such as a temporary file being renamed, are skipped)."""
    out = {}
    for p in sorted(folder.rglob("*")) if folder.exists() else []:
        if "__pycache__" in p.parts:
            continue
        try:
            out[p.relative_to(folder).as_posix()] = digest(p)
        except (FileNotFoundError, IsADirectoryError):
            pass
    return out


def hidden_files(*folders: Path) -> list[str]:
    """Temporary files (names starting with a dot) left in the folders."""
    return [str(p) for f in folders if f.exists() for p in f.iterdir() if p.name.startswith(".")]


def npz_metadata(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as data:
        return json.loads(str(data["metadata"]))


def python_script(text: str) -> list[str]:
    return ["-c", textwrap.dedent(text)]


def derive(*args) -> list[str]:
    return ["-m", "derive", *map(str, args)]


def runtime(*args) -> list[str]:
    return ["-m", "runtime", *map(str, args)]


SHORT_RUN = ("--N", "32", "--eps", "0.5", "--t-max", "2")
SHORT_ENSEMBLE = ("--N", "16", "--runs", "2", "--t-max", "256")


def model_text(name: str, new_name: str | None = None) -> str:
    text = (ROOT / "models" / f"{name}.py").read_text()
    return text + (f"\nname = {new_name!r}\n" if new_name else "")

