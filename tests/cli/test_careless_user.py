"""Acceptance tests of issue 9: safe by default (no file lost, nothing silently wrong, every user
error one line, Ctrl-C prompt).

Black-box where possible, so that the tests survive the move of files into the new layout: the
command lines run as subprocesses (``python -m derive ...``, ``python -m runtime ...``) in a
temporary copy of the project (``proj``: the shipped generated modules and model files, copied
once per session), and the Python API is imported only from the top-level packages, inside the
test (``from runtime import simulate, ...``), in a subprocess. Nothing here writes to the
repository: a module fixture checks that the checked-in files of generated/, models/ and docs/
are unchanged.

Exit codes (documented in the README, the same for both command lines): 0 success, 1 drift
(derive --check), 2 unusable input, 3 failed independent check, 130 interrupted. "One line" means
that stderr has exactly one non-empty line, that it starts with the program name (``derive:`` or
``runtime:``), names the problem, and that there is no traceback.

Every subprocess runs in its own session (process group) with an address-space limit, and the
whole group is killed when the test ends, so a regression (a hang, a runaway allocation, orphaned
worker processes) costs a timeout, not the machine.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import resource
import shutil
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

    def wait_for_empty_group(self, timeout: float = 10.0) -> list[int]:
        """Wait up to timeout (a hang, not a latency: benchmarks/bench_signals.py measures how soon) for every
        process of the group to end; return those still alive."""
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
def run(spawn):
    """Run a command to completion (or kill it at the timeout) and return its :class:`Run`."""

    def execute(args, cwd, timeout: float = 60, **kw) -> Run:
        p = spawn(args, cwd, **kw)
        result = p.finish(timeout)
        p.kill()  # orphaned workers, if any
        return result

    return execute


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


# ---------------------------------------------------------------------------------------------
# fixtures: one copy of the shipped files per session, a fresh project copy per test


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


def derive(*args) -> list[str]:
    return ["-m", "derive", *map(str, args)]


def runtime(*args) -> list[str]:
    return ["-m", "runtime", *map(str, args)]


SHORT_RUN = ("--N", "32", "--eps", "0.5", "--t-max", "2")
SHORT_ENSEMBLE = ("--N", "16", "--runs", "2", "--t-max", "256")


def model_text(name: str, new_name: str | None = None) -> str:
    text = (ROOT / "models" / f"{name}.py").read_text()
    return text + (f"\nname = {new_name!r}\n" if new_name else "")


# =============================================================================================
# Data loss and persistent damage


IMPORT_STYLES = {
    "package": "import generated.gov_paper as g",
    "importlib": ("import importlib.util\n"
                  "spec = importlib.util.spec_from_file_location('gov_paper', 'generated/gov_paper.py')\n"
                  "g = importlib.util.module_from_spec(spec)\n"
                  "spec.loader.exec_module(g)"),
    "runtime": "from runtime import load_generated\ng = load_generated('generated/gov_paper.py')",
}
CALLS = "print(repr((g.neutral_curve(1.6), g.site(1.6), g.jam_velocity(0.5), g.coexistence_curve(1.6))))"


def _import_and_call(run, proj: Path, style: str) -> str:
    r = run(python_script(IMPORT_STYLES[style] + "\n" + CALLS), proj)
    assert r.returncode == 0 and "<dynamic>" not in r.stderr, f"import style {style!r}:\n{r.describe()}"
    return r.stdout.strip()


def _simulate_uses_the_cache(run, proj: Path) -> None:
    """A simulate that calls the generated module's own compiled functions (the travelling-wave start)."""
    r = run(runtime("simulate", "gov_paper", "--N", "32", "--eps", "0.5", "--init", "travelling", "--t-max", "2",
                    "--out", "after.npz"), proj)
    assert r.returncode == 0 and "No module named" not in r.stderr, r.describe()
    assert list((proj / "generated" / "__pycache__").glob("gov_paper.*.nbi")), "numba wrote no cache in generated/__pycache__"


ROTATIONS = [("package", "importlib", "runtime"), ("importlib", "runtime", "package"), ("runtime", "package", "importlib")]


@pytest.mark.parametrize("rotation", ROTATIONS, ids="-".join)
def test_generated_module_works_however_imported(run, proj, rotation, runslow):
    """Issue 9: "A generated module cannot be used as the README and DESIGN promise ("importable on its own"):
    after the quick start has run `validate`, `import generated.gov_paper as g; g.neutral_curve(1.6)` fails with
    `ModuleNotFoundError: No module named 'hn_generated_gov_paper'`; and a user script that loads
    `generated/gov_paper.py` with plain importlib breaks numba's cache in `generated/__pycache__`, after which
    `validate`, `spectrum` and the test suite fail (`No module named '<dynamic>'`)" -- "A generated module
    importable by `import generated.NAME`, by importlib from a path, and through `runtime.loader`, in any order,
    with numba's cache intact."

    Each style in a fresh process, in this order, in a fresh copy of generated/ (empty __pycache__), then a
    simulate that loads the module's compiled functions from the cache. By default the three rotations (each style
    writes the cache first and is followed by both others: what breaks today depends on which style writes the cache
    first); with --runslow each rotation is followed by its reverse, so all six orders run."""
    orders = [rotation, rotation[::-1]] if runslow else [rotation]
    for order in orders:
        _fresh_cache(proj)
        values = [_import_and_call(run, proj, style) for style in order]
        assert len(set(values)) == 1, f"the import styles disagree: {dict(zip(order, values, strict=True))}"
        _simulate_uses_the_cache(run, proj)


def _fresh_cache(proj: Path) -> None:
    """Empty generated/__pycache__, so the first import style of an order writes numba's cache."""
    shutil.rmtree(proj / "generated" / "__pycache__", ignore_errors=True)


def test_generated_module_all_import_styles_in_one_process(run, proj):
    """Issue 9: "A generated module must work however it is imported" -- a user script that imports the module as a
    package, then by importlib, then through the runtime, in one process; then the runtime still works."""
    script = "\n".join(f"{IMPORT_STYLES[s]}\n{CALLS}" for s in ("package", "importlib", "runtime"))
    r = run(python_script(script), proj)
    assert r.returncode == 0, r.describe()
    assert len(set(r.stdout.split("\n")[:3])) == 1, r.stdout
    _simulate_uses_the_cache(run, proj)


GUARDED_TARGETS = {
    "simulate-onto-generated-module": (["simulate", "gov_paper", *SHORT_RUN], "generated/gov_paper.py"),
    "simulate-onto-model-file": (["simulate", "gov_paper", *SHORT_RUN], "models/gov_paper.py"),
    "spectrum-onto-py": (["spectrum", "granular_paper", *SHORT_ENSEMBLE], "generated/granular_paper.py"),
    "simulate-onto-foreign-file": (["simulate", "gov_paper", *SHORT_RUN], "notes.txt"),
}


@pytest.mark.parametrize("case", sorted(GUARDED_TARGETS))
def test_output_guard_refuses_files_it_did_not_write(run, proj, case):
    """Issue 9: "`simulate --out generated/gov_paper.py` (or `models/gov_paper.py`, or `spectrum --out ...py`)
    replaces the file with a zip, exit 0." -- "one output-path guard for every command (refuse `.py` targets and
    files this project did not write, unless `--force`)"."""
    args, target = GUARDED_TARGETS[case]
    path = proj / target
    if not path.exists():
        path.write_text("my own notes\n")
    before = digest(path)
    r = run(runtime(*args, "--out", target), proj)
    assert_refused(r, "runtime", re.escape(Path(target).name))
    assert digest(path) == before, f"{target} was replaced"


def test_output_guard_force_overwrites_a_foreign_file(run, proj):
    """Issue 9: "refuse `.py` targets and files this project did not write, unless `--force`"."""
    (proj / "notes.txt").write_text("my own notes\n")
    r = run(runtime("simulate", "gov_paper", *SHORT_RUN, "--out", "notes.txt", "--force"), proj)
    assert r.returncode == 0, r.describe()
    assert npz_metadata(proj / "notes.txt")["model"] == "gov_paper"


def test_output_guard_lets_a_result_be_replaced_by_a_new_run(run, proj):
    """Issue 9 (the guard must not get in the way): "refuse ... files this project did not write" -- a result this
    project wrote may be replaced by the next run without --force."""
    for _ in range(2):
        r = run(runtime("simulate", "gov_paper", *SHORT_RUN, "--out", "r.npz"), proj)
        assert r.returncode == 0, r.describe()


def test_derive_refuses_a_name_that_belongs_to_another_model(run, proj):
    """Issue 9: "`derive` overwrites other models' outputs: a user model with `name = "gov_paper"` replaces the
    shipped `generated/gov_paper.py`"."""
    (proj / "mine.py").write_text(model_text("ov_bando", "gov_paper"))
    before = tree_digest(proj / "generated")
    r = run(derive("mine.py"), proj, timeout=120)
    assert_refused(r, "derive", "gov_paper")
    assert tree_digest(proj / "generated") == before


def test_derive_refuses_to_overwrite_a_model_file(run, proj):
    """Issue 9: "with `--out models` it overwrites `models/gov_paper.py`"."""
    (proj / "mine.py").write_text(model_text("ov_bando", "gov_paper"))
    before = tree_digest(proj / "models")
    r = run(derive("mine.py", "--out", "models"), proj, timeout=120)
    assert_refused(r, "derive", "gov_paper")
    assert tree_digest(proj / "models") == before


def test_derive_refuses_two_models_with_one_name(run, proj):
    """Issue 9: "two models with the same name in one call silently keep the last"."""
    (proj / "a.py").write_text(model_text("ov_bando", "twin"))
    (proj / "b.py").write_text(model_text("gov_paper", "twin"))
    r = run(derive("a.py", "b.py", "--out", "out"), proj, timeout=120)
    assert_refused(r, "derive", "twin")
    assert not (proj / "out" / "twin.py").exists()


def test_validate_refuses_a_folder_holding_another_models_validation(run, proj):
    """Issue 9: "`validate B --out <folder holding A's validation>` replaces A's report or mixes both models'
    files"."""
    before = tree_digest(proj / FULL_RECORD)
    r = run(runtime("validate", "granular_paper", "--quick", "--out", FULL_RECORD), proj, timeout=20)
    assert_refused(r, "runtime", "gov_paper")
    assert tree_digest(proj / FULL_RECORD) == before


def test_quick_validate_refuses_to_replace_a_full_record(run, proj):
    """Issue 9: "`validate gov_paper --quick --out docs/validation/gov_paper` silently replaces the checked-in full
    record"."""
    before = tree_digest(proj / FULL_RECORD)
    r = run(runtime("validate", "gov_paper", "--quick", "--out", FULL_RECORD), proj, timeout=20)
    assert_refused(r, "runtime", "quick|full")
    assert tree_digest(proj / FULL_RECORD) == before


@linux_only
def test_interrupted_validate_leaves_no_stale_report(spawn, proj):
    """Issue 9: "an interrupted validate leaves a report that does not match its run files."

    Re-running the full validation into the folder of its own full record is allowed; interrupted (Ctrl-C) once its
    first run file is written, it exits 130 with one line, and the folder holds either the old record untouched or
    no old report beside the new run files."""
    folder = proj / FULL_RECORD
    before = tree_digest(folder)
    p = spawn(runtime("validate", "gov_paper", "--out", FULL_RECORD), proj)
    p.wait_until(lambda: tree_digest(folder) != before, 120, "change in the validation folder")
    p.send(signal.SIGINT, group=True)
    r = p.finish(10)
    assert r.returncode == EXIT_INTERRUPTED, r.describe()  # how soon: benchmarks/bench_signals.py
    assert_one_line(r, "runtime")
    after = tree_digest(folder)
    if after.get("report.md") == before["report.md"]:
        assert after == before, f"the old report.md is left beside new or changed files: {sorted(set(after.items()) - set(before.items()))}"
    assert not hidden_files(folder)


# =============================================================================================
# Silently wrong


EXITING_MODEL = "import sys\nsys.exit(0)\n"


def test_model_calling_sys_exit_is_an_unusable_model(run, proj):
    """Issue 9: "A model file that calls `sys.exit(0)` ends derive with exit 0 and no output; later models on the
    command line are skipped"."""
    (proj / "exiting.py").write_text(EXITING_MODEL)
    r = run(derive("exiting.py", "models/ov_bando.py", "--out", "out"), proj, timeout=120)
    assert_refused(r, "derive", r"exiting\.py", "exit")
    assert not (proj / "out" / "exiting.py").exists()


def test_sys_exit_in_a_model_does_not_make_check_pass(run, proj):
    """Issue 9: "and a `--check` run passes although a module has drifted.\""""
    (proj / "exiting.py").write_text(EXITING_MODEL)
    drifted = proj / "drifted"
    drifted.mkdir()
    text = (proj / "generated" / "gov_paper.py").read_text()
    (drifted / "gov_paper.py").write_text(text.replace("GAMMA_STAR = ", "GAMMA_STAR = 1 + "))
    r = run(derive("exiting.py", "models/gov_paper.py", "--out", drifted, "--check"), proj, timeout=120)
    assert r.returncode in (EXIT_DRIFT, EXIT_INPUT), f"--check passed:\n{r.describe()}"


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, f"{old!r} not in {path}"
    path.write_text(text.replace(old, new, 1))


def test_hand_edited_generated_module_is_noticed(run, proj):
    """Issue 9: "A hand-edited generated module is used without a word (a changed `A_C` runs ...)" -- "the runtime
    should notice a module that no longer matches what derive wrote"."""
    module = proj / "generated" / "gov_paper.py"
    line = next(x for x in module.read_text().splitlines() if x.startswith("A_C = "))
    _edit(module, line, "A_C = 1.7")
    r = run(runtime("simulate", "gov_paper", *SHORT_RUN, "--out", "r.npz"), proj)
    assert_refused(r, "runtime", r"gov_paper\.py", "edit|modif|chang|match|differ|hash|sha")
    assert not (proj / "r.npz").exists()


def test_results_and_checkpoints_record_the_generated_files_hash(run, proj):
    """Issue 9: "Results and checkpoints should record the generated file's own hash" (suggested key:
    ``generated_sha256``; the test looks for the value anywhere in the metadata)."""
    r = run(runtime("simulate", "gov_paper", "--N", "32", "--eps", "0.5", "--t-max", "3", "--checkpoint", "ck.npz",
                    "--checkpoint-interval", "1", "--out", "r.npz"), proj)
    assert r.returncode == 0, r.describe()
    r2 = run(runtime("spectrum", "granular_paper", *SHORT_ENSEMBLE, "--out", "s.npz"), proj)
    assert r2.returncode == 0, r2.describe()
    for result, module in (("r.npz", "gov_paper"), ("ck.npz", "gov_paper"), ("s.npz", "granular_paper")):
        meta = json.dumps(npz_metadata(proj / result))
        assert digest(proj / "generated" / f"{module}.py") in meta, f"{result} does not record the hash of {module}.py"


def test_resume_refuses_a_checkpoint_whose_module_changed(run, proj):
    """Issue 9: "a changed `site` resumes a checkpoint "bitwise" to a different result"."""
    r = run(runtime("simulate", "gov_paper", "--N", "32", "--eps", "0.5", "--t-max", "6", "--checkpoint", "ck.npz",
                    "--checkpoint-interval", "2", "--out", "r1.npz"), proj)
    assert r.returncode == 0 and (proj / "ck.npz").exists(), r.describe()
    _edit(proj / "generated" / "gov_paper.py", "return t0 + 0.96402758007581688", "return t0 + 0.97402758007581688")
    r = run(runtime("resume", "ck.npz", "--out", "r2.npz"), proj)
    assert_refused(r, "runtime", r"gov_paper")
    assert not (proj / "r2.npz").exists()


def test_travelling_init_does_not_return_the_uniform_flow(run, proj):
    """Issue 9: "`--init travelling` at eps = 0.9 returns the uniform flow as "the travelling wave" (amplitude
    1e-16)." Either refused in one line, or a real wave (headway spread well above rounding)."""
    r = run(runtime("simulate", "gov_paper", "--N", "32", "--eps", "0.9", "--init", "travelling", "--t-max", "1",
                    "--out", "r.npz"), proj)
    if r.returncode == 0:
        with np.load(proj / "r.npz", allow_pickle=False) as data:
            spread = float(data["h_max"][0] - data["h_min"][0])
        assert spread > 1e-2, f"the travelling start is the uniform flow (h_max - h_min = {spread:.3g})"
    else:
        assert_refused(r, "runtime", "travelling")


def test_travelling_wave_api_does_not_return_the_uniform_flow(run, proj):
    """Issue 9: "`--init travelling` at eps = 0.9 returns the uniform flow as "the travelling wave" (amplitude
    1e-16)." -- the public ``travelling_wave`` raises or returns a real wave."""
    r = run(python_script("""
        from runtime import load_generated, travelling_wave
        try:
            wave = travelling_wave(load_generated('generated/gov_paper.py'), 0.9, 32)
        except Exception as exc:
            print('raised', type(exc).__name__, exc)
        else:
            print('amplitude', wave.amplitude)
        """), proj)
    assert r.returncode == 0, r.describe()
    word, value = r.stdout.split()[:2]
    assert word == "raised" or float(value) > 1e-2, f"travelling_wave returned the uniform flow: {r.stdout.strip()}"


def test_validate_granular_refuses_zero_runs(run, proj):
    """Issue 9: "`validate granular_paper --runs 0` runs 24 runs"."""
    r = run(runtime("validate", "granular_paper", "--runs", "0", "--out", "v"), proj, timeout=20)
    assert_refused(r, "runtime", "runs")
    assert not tree_digest(proj / "v")


def test_spectrum_refuses_a_record_too_short_to_fit(run, proj):
    """Issue 9: "`spectrum` with a record shorter than 200 prints a header and no exponents, exit 0"."""
    r = run(runtime("spectrum", "granular_paper", "--N", "16", "--runs", "2", "--t-max", "150", "--out", "s.npz"), proj)
    assert_refused(r, "runtime", r"t.max|record|sample")
    assert not (proj / "s.npz").exists()


@pytest.mark.parametrize("command", ["simulate", "spectrum"])
def test_t_max_is_not_silently_shortened(run, proj, command):
    """Issue 9: "`--t-max 10.5` silently becomes 10". Either refused in one line, or the run lasts 10.5."""
    if command == "simulate":
        t_max, args = 10.5, ["simulate", "gov_paper", "--N", "32", "--eps", "0.5"]
    else:
        t_max, args = 256.5, ["spectrum", "granular_paper", "--N", "16", "--runs", "2"]
    r = run(runtime(*args, "--t-max", t_max, "--out", "r.npz"), proj)
    if r.returncode == 0:
        with np.load(proj / "r.npz", allow_pickle=False) as data:
            last = float(data["t"][-1])
        assert last == t_max, f"--t-max {t_max} ran to t = {last}"
    else:
        assert_refused(r, "runtime", r"t.max")


def test_check_with_absolute_paths_from_another_directory(run, proj, tmp_path):
    """Issue 9: "`derive ABS_PATH --out ABS_DIR --check` from another working directory reports false drift (the
    header path is made relative to the cwd)."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    r = run(derive(proj / "models" / "gov_paper.py", "--out", proj / "generated", "--check"), elsewhere, timeout=120)
    assert r.returncode == 0 and "no drift" in r.stdout, r.describe()


# =============================================================================================
# Hangs and slow interrupts


def test_negative_snapshot_interval_is_refused(run, proj):
    """Issue 9: "`simulate(..., snapshot_interval=-5)` loops forever and eats memory (180 MB/s)."""
    r = run(python_script("""
        from runtime import simulate
        try:
            simulate('generated/gov_paper.py', 32, eps=0.5, t_max=10.0, snapshot_interval=-5)
        except MemoryError:
            raise
        except Exception as exc:
            print('raised', type(exc).__name__, exc)
        else:
            print('returned')
        """), proj, timeout=20, memory_gib=3)
    assert r.returncode == 0 and r.stdout.startswith("raised"), r.describe()
    assert "snapshot" in r.stdout, r.stdout


def _checkpointed_run(spawn, proj: Path, n_cars: int, t_max: float, interval: float) -> tuple[Process, Path, Path]:
    (proj / "out").mkdir()
    (proj / "ck").mkdir()
    p = spawn(runtime("simulate", "gov_paper", "--N", n_cars, "--eps", "0.5", "--t-max", t_max, "--checkpoint", "ck/ck.npz",
                      "--checkpoint-interval", interval, "--out", "out/r.npz"), proj)
    return p, proj / "out", proj / "ck"


def _assert_interrupted(r: Run, *folders: Path) -> None:
    assert r.returncode == EXIT_INTERRUPTED, f"expected exit 130:\n{r.describe()}"
    assert_one_line(r, r.args[1] if r.args[0] == "-m" else "runtime")
    assert not hidden_files(*folders), f"temporary files left: {hidden_files(*folders)}"


def _cpu_seconds(pid: int) -> float:
    """User plus system CPU time of a process so far (0 once it is gone)."""
    try:
        fields = Path("/proc", str(pid), "stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@linux_only
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_simulate_stops_promptly_on_a_signal(spawn, proj, sig):
    """Issue 9: "Ctrl-C in `simulate` waits for the current 16384-step chunk (12 s at N = 2e5) and prints a
    traceback" -- "one signal handler per long command (SIGINT and SIGTERM: stop within about a second, clean up
    temp files, keep the last checkpoint, exit 130 with one line)".

    N = 50000 (a 16384-step chunk is 8e8 car-steps, seconds of work); the signal comes once the command has used
    4 s of CPU (past the imports and the compilation, inside the time loop)."""
    (proj / "out").mkdir()
    p = spawn(runtime("simulate", "gov_paper", "--N", "50000", "--eps", "0.5", "--t-max", "1e6", "--out", "out/r.npz"), proj)
    p.wait_until(lambda: _cpu_seconds(p.pid) > 4.0, 120, "4 s of CPU time")
    p.send(sig, group=sig == signal.SIGINT)
    r = p.finish(60)
    _assert_interrupted(r, proj / "out")


@linux_only
def test_interrupted_simulate_keeps_the_last_checkpoint(spawn, proj):
    """Issue 9: "one signal handler per long command (SIGINT and SIGTERM: ... keep the last checkpoint, exit 130
    with one line)" -- Ctrl-C after the first checkpoint: the checkpoint is still there and readable."""
    p, out, ck = _checkpointed_run(spawn, proj, 2000, 1.0e6, 64)
    p.wait_until((ck / "ck.npz").exists, 120, "first checkpoint")
    time.sleep(0.3)
    p.send(signal.SIGINT, group=True)
    r = p.finish(30)
    _assert_interrupted(r, out, ck)
    assert npz_metadata(ck / "ck.npz"), "the last checkpoint is not readable"


@linux_only
def test_sigterm_during_a_save_leaves_no_temp_file(spawn, proj):
    """Issue 9: "SIGTERM during a save leaves a hidden temp file of hundreds of MB"."""
    p, out, ck = _checkpointed_run(spawn, proj, 1000, 5.0e6, 100)  # 80 MB per checkpoint
    p.wait_until(lambda: bool(hidden_files(ck)), 120, "checkpoint being written")
    p.send(signal.SIGTERM, group=False)
    r = p.finish(30)
    _assert_interrupted(r, out, ck)
    if (ck / "ck.npz").exists():
        assert npz_metadata(ck / "ck.npz"), "the checkpoint is not readable"


def _wait_for_workers(p: Process) -> None:
    p.wait_until(lambda: len(p.group()) > 1, 120, "worker processes")
    time.sleep(1.0)


@linux_only
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_spectrum_stops_promptly_on_a_signal(spawn, proj, sig):
    """Issue 9: "[Ctrl-C] in `spectrum` and granular `validate` it waits for every queued run." -- SIGINT to the
    process group (Ctrl-C in a terminal), SIGTERM to the command alone; the workers stop too."""
    (proj / "out").mkdir()
    p = spawn(runtime("spectrum", "granular_paper", "--N", "256", "--runs", "40", "--t-max", "2048", "--workers", "2",
                      "--out", "out/ens.npz"), proj)
    _wait_for_workers(p)
    p.send(sig, group=sig == signal.SIGINT)
    r = p.finish(60)
    _assert_interrupted(r, proj / "out")
    assert not (proj / "out" / "ens.npz").exists()
    assert not p.wait_for_empty_group(), f"processes left running after the exit: {p.group()}"


@linux_only
def test_granular_validate_stops_promptly_on_ctrl_c(spawn, proj):
    """Issue 9: "[Ctrl-C] in `spectrum` and granular `validate` it waits for every queued run.\""""
    p = spawn(runtime("validate", "granular_paper", "--runs", "16", "--workers", "2", "--out", "v"), proj)
    _wait_for_workers(p)
    p.send(signal.SIGINT, group=True)
    r = p.finish(60)
    _assert_interrupted(r, proj / "v")
    assert not (proj / "v" / "report.md").exists()
    assert not p.wait_for_empty_group(), f"processes left running after the exit: {p.group()}"


@linux_only
@pytest.mark.parametrize("inherited", ["default", "ignored"])
def test_derive_stops_promptly_on_ctrl_c(spawn, proj, tmp_path, inherited):
    """Issue 9: "Tracebacks instead of one line ... SIGINT anywhere." -- derive, interrupted while deriving (cold
    cache and five models, a family among them, so it is still at work, on the cores: its workers stop too), exits 130
    with one line and writes nothing; also when it was started with SIGINT ignored, as `cmd &` in a script does
    (Python then keeps it ignored unless the command sets it)."""
    for name in ("gov_family", "gov_exp_back"):  # more work than a fast machine does in the 4 s before the signal
        shutil.copy2(ROOT / "models" / f"{name}.py", proj / "models" / f"{name}.py")
    models = sorted(str(m.relative_to(proj)) for m in (proj / "models").glob("*.py"))
    p = spawn(derive(*models, "--out", "out"), proj, env={"DERIVE_CACHE": str(tmp_path / "cold-cache")},
              sigint_ignored=inherited == "ignored")
    time.sleep(4.0)
    assert p.alive(), f"derive ended before the signal:\n{p.finish(0).describe()}"
    p.send(signal.SIGINT, group=True)
    r = p.finish(30)
    assert r.returncode == EXIT_INTERRUPTED, r.describe()  # how soon: benchmarks/bench_signals.py
    assert_one_line(r, "derive")
    assert not tree_digest(proj / "out")
    assert not p.wait_for_empty_group(), f"processes left running after the exit: {p.group()}"


@linux_only
def test_workers_beyond_the_runs_are_not_started(spawn, proj):
    """Issue 9: "`--workers 1000 --runs 4` forks 1000 processes (19 s instead of 0.3 s)." (here 40 workers for 2
    runs; a worker may come with one helper process, as a Dask nanny does)."""
    p = spawn(runtime("spectrum", "granular_paper", *SHORT_ENSEMBLE, "--workers", "40", "--out", "s.npz"), proj)
    largest = 0
    while p.alive():
        largest = max(largest, len(p.group()))
        time.sleep(0.01)
    r = p.finish(60)
    assert r.returncode == 0, r.describe()
    assert largest <= 2 + 2 * 2, f"{largest} processes for 2 runs"


UNWRITABLE = {
    "simulate-out": ["simulate", "gov_paper", "--N", "20000", "--eps", "0.5", "--t-max", "20000", "--out", "afile/r.npz"],
    "simulate-checkpoint": ["simulate", "gov_paper", "--N", "20000", "--eps", "0.5", "--t-max", "20000",
                            "--checkpoint", "afile/ck.npz", "--out", "r.npz"],
    "spectrum-out": ["spectrum", "granular_paper", "--N", "256", "--runs", "16", "--t-max", "2048", "--out", "afile/s.npz"],
    "validate-out": ["validate", "gov_paper", "--quick", "--out", "afile/v"],
}


@pytest.mark.parametrize("case", sorted(UNWRITABLE))
def test_unwritable_output_is_found_before_the_run(run, proj, case):
    """Issue 9: "An unwritable `--out` or `--checkpoint` is discovered only after the whole run." -- "one place that
    validates inputs and output writability before any computation" (the target lies under a regular file)."""
    (proj / "afile").write_text("a file, not a folder\n")
    r = run(runtime(*UNWRITABLE[case]), proj, timeout=15)
    assert_refused(r, "runtime", "afile")  # before the run: a run of it would outlast the timeout (no elapsed time)


# =============================================================================================
# Tracebacks instead of one line


def _write_npz(path: Path) -> None:
    np.savez(path, metadata=np.array(json.dumps({"format": "hn-runtime checkpoint 1"})), r=np.zeros(64))


def _setup_files(proj: Path) -> None:
    text = (proj / "generated" / "gov_paper.py").read_bytes()
    (proj / "generated" / "trunc.py").write_bytes(text[: len(text) // 2])
    (proj / "generated" / "empty.py").write_bytes(b"")
    _write_npz(proj / "whole.npz")
    data = (proj / "whole.npz").read_bytes()
    (proj / "trunc.npz").write_bytes(data[: len(data) // 2])
    (proj / "empty.npz").write_bytes(b"")
    (proj / "rand.npz").write_bytes(np.random.default_rng(9).bytes(5000))
    (proj / "afile").write_text("a file, not a folder\n")
    (proj / "afolder").mkdir()


ONE_LINE = {  # case: (arguments, fragments the line must name, fragments it must not show)
    "simulate-granular-model": (["simulate", "granular_paper", *SHORT_RUN, "--out", "r.npz"], ["granular|traffic"], []),
    "truncated-generated-module": (["simulate", "generated/trunc.py", *SHORT_RUN, "--out", "r.npz"], [r"trunc\.py"], []),
    "empty-generated-module": (["simulate", "generated/empty.py", *SHORT_RUN, "--out", "r.npz"], [r"empty\.py"], []),
    "resume-truncated-npz": (["resume", "trunc.npz", "--out", "r.npz"], [r"trunc\.npz"], []),
    "resume-empty-npz": (["resume", "empty.npz", "--out", "r.npz"], [r"empty\.npz"], []),
    "init-file-truncated-npz": (["simulate", "gov_paper", *SHORT_RUN, "--init", "file", "--init-file", "trunc.npz",
                                 "--out", "r.npz"], [r"trunc\.npz"], []),
    "init-file-empty-npz": (["simulate", "gov_paper", *SHORT_RUN, "--init", "file", "--init-file", "empty.npz",
                             "--out", "r.npz"], [r"empty\.npz"], []),
    "random-bytes-checkpoint": (["resume", "rand.npz", "--out", "r.npz"], [r"rand\.npz"], ["pickle"]),
    "out-is-a-directory": (["simulate", "gov_paper", *SHORT_RUN, "--out", "afolder"], ["afolder"], []),
    "out-under-a-file": (["simulate", "gov_paper", *SHORT_RUN, "--out", "afile/r.npz"], ["afile"], []),
    "sample-interval-inf": (["simulate", "gov_paper", *SHORT_RUN, "--sample-interval", "inf", "--out", "r.npz"],
                            [r"sample.interval"], []),
    "checkpoint-interval-nan": (["simulate", "gov_paper", *SHORT_RUN, "--checkpoint", "ck.npz", "--checkpoint-interval", "nan",
                                 "--out", "r.npz"], [r"checkpoint.interval"], []),
    "seed-negative": (["simulate", "gov_paper", *SHORT_RUN, "--init", "uniform", "--seed", "-1", "--out", "r.npz"], ["seed"], []),
    "travelling-N-3": (["simulate", "gov_paper", "--N", "3", "--eps", "0.5", "--t-max", "1", "--init", "travelling",
                        "--out", "r.npz"], [r"\bN\b"], []),
}


@pytest.mark.parametrize("case", sorted(ONE_LINE))
def test_user_error_is_one_line(run, proj, case):
    """Issue 9: "Tracebacks instead of one line (exit 1, which derive documents as "drift"): `simulate
    granular_paper`, ..., truncated or empty generated modules, truncated or empty `.npz` for `resume` /
    `--init-file` (BadZipFile, EOFError), `--out` to a directory or under a file, `--sample-interval inf`,
    `--checkpoint-interval nan`, `--seed -1`, `--init travelling --N 3`" -- and "random bytes as a checkpoint get
    numpy's "pickled data, load unsafely" text"."""
    _setup_files(proj)
    args, fragments, forbidden = ONE_LINE[case]
    r = run(runtime(*args), proj)
    assert_refused(r, "runtime", *fragments, forbidden=tuple(forbidden))
    assert not (proj / "r.npz").exists()


def test_simulate_refuses_a_model_file_without_executing_it(run, proj):
    """Issue 9: "`simulate models/gov_paper.py` (it also executes the file)"."""
    marker = proj / "executed"
    (proj / "models" / "mine.py").write_text(f"open({str(marker)!r}, 'w').close()\n" + model_text("gov_paper"))
    r = run(runtime("simulate", "models/mine.py", *SHORT_RUN, "--out", "r.npz"), proj)
    assert_refused(r, "runtime", r"mine\.py")
    assert not marker.exists(), "the model file was executed"


MEMORY = {
    "simulate-N": ["simulate", "gov_paper", "--N", "1000000000", "--eps", "0.5", "--t-max", "1", "--out", "r.npz"],
    "simulate-t-max": ["simulate", "gov_paper", "--N", "32", "--eps", "0.5", "--t-max", "1e12", "--out", "r.npz"],
    "spectrum-t-max": ["spectrum", "granular_paper", "--N", "16", "--runs", "2", "--t-max", "1e12", "--workers", "1",
                       "--out", "r.npz"],
}


@pytest.mark.parametrize("case", sorted(MEMORY))
def test_memory_is_checked_before_anything_is_allocated(run, proj, case):
    """Issue 9: "memory errors for `--N 1000000000` or `--t-max 1e12` (say how much memory is needed)" -- refused up
    front with a line that says how much memory the run needs (the process runs under a 4 GiB address-space
    limit, so an attempt fails instead of swapping)."""
    r = run(runtime(*MEMORY[case]), proj, timeout=20, memory_gib=4)
    assert_refused(r, "runtime", "memory", r"\d\s*([kMGTP]i?B|bytes)\b")  # up front: an attempt outlasts the timeout


def test_derive_out_is_an_existing_file(run, proj):
    """Issue 9: "`derive --out <existing file>`" (a traceback instead of one line)."""
    (proj / "afile").write_text("a file, not a folder\n")
    r = run(derive("models/ov_bando.py", "--out", "afile"), proj, timeout=120)
    assert_refused(r, "derive", "afile")
    assert (proj / "afile").read_text() == "a file, not a folder\n"


@pytest.mark.parametrize("program", ["runtime", "derive"])
def test_debug_shows_the_traceback(run, proj, program):
    """Issue 9: "one top-level error boundary per CLI (user errors are one line; `--debug` shows the traceback)"."""
    if program == "runtime":
        args = runtime("simulate", "gov_paper", *SHORT_RUN, "--init", "uniform", "--seed", "-1", "--out", "r.npz", "--debug")
    else:
        args = derive("missing_model.py", "--out", "out", "--debug")
    r = run(args, proj)
    assert r.returncode == EXIT_INPUT and "Traceback" in r.stderr, r.describe()


# =============================================================================================
# Smaller


@pytest.mark.parametrize("case", ["dt", "a"])
def test_numerical_instability_hints_at_dt(run, proj, case):
    """Issue 9: "a numerical instability (`--dt 10`, `--a 100`) is called a "collision" with no hint at dt"."""
    if case == "dt":
        args = ["--eps", "0.5", "--dt", "10", "--sample-interval", "10", "--t-max", "100"]
    else:
        args = ["--a", "100", "--t-max", "10"]
    r = run(runtime("simulate", "gov_paper", "--N", "32", *args, "--out", "r.npz"), proj)
    assert_refused(r, "runtime", r"\bdt\b")


def test_noisy_run_failure_names_the_run(run, proj):
    """Issue 9: "noisy-run failures print `np.float64(...)` and no run index" -- the same run is named whatever the
    number of workers."""
    lines = []
    for workers in ("1", "2"):
        r = run(runtime("spectrum", "granular_paper", "--N", "32", "--runs", "4", "--t-max", "256", "--X", "5",
                        "--workers", workers, "--out", "s.npz"), proj)
        lines.append(assert_refused(r, "runtime", r"\brun \d+", forbidden=(r"np\.float64",)))
    runs = [re.search(r"\brun (\d+)", line).group(1) for line in lines]
    assert runs[0] == runs[1], f"different runs named with 1 and 2 workers: {lines}"


@pytest.mark.parametrize("command", ["simulate", "spectrum", "derive"])
def test_outputs_respect_the_umask(run, proj, command):
    """Issue 9: "results are written with mode 0600" -- with umask 022 every written file is 0644."""
    if command == "simulate":
        args, files = runtime("simulate", "gov_paper", "--N", "32", "--eps", "0.5", "--t-max", "3", "--checkpoint", "ck.npz",
                              "--checkpoint-interval", "1", "--out", "r.npz"), ["r.npz", "ck.npz"]
    elif command == "spectrum":
        args, files = runtime("spectrum", "granular_paper", *SHORT_ENSEMBLE, "--out", "s.npz"), ["s.npz"]
    else:
        args, files = derive("models/ov_bando.py", "--out", "out"), ["out/ov_bando.py", "out/ov_bando.md"]
    r = run(args, proj, umask=0o022, timeout=120)
    assert r.returncode == 0, r.describe()
    modes = {f: oct((proj / f).stat().st_mode & 0o777) for f in files}
    assert set(modes.values()) == {oct(0o644)}, modes


def test_init_state_is_not_offered_by_the_cli(run, proj):
    """Issue 9: "`--init state` is offered by the CLI but can never work there"."""
    r = run(runtime("simulate", "--help"), proj)
    assert r.returncode == 0, r.describe()
    choices = re.search(r"--init \{([^}]*)\}", r.stdout)
    assert choices is None or "state" not in choices.group(1).split(","), f"--init offers {choices.group(1)}"
    r = run(runtime("simulate", "gov_paper", *SHORT_RUN, "--init", "state", "--out", "r.npz"), proj)
    assert_refused(r, "runtime", "state")


# =============================================================================================
# The public API and the README


def test_public_api_is_importable_from_the_package(run, proj):
    """DESIGN (contract additions): "`runtime` top level: the public API: simulate, run_noisy, NoisySetup,
    run_ensemble, load_generated, travelling_wave" (and resume)."""
    r = run(python_script("from runtime import simulate, resume, run_noisy, NoisySetup, run_ensemble, load_generated, "
                          "travelling_wave"), proj)
    assert r.returncode == 0, r.describe()


def test_readme_documents_the_exit_codes():
    """Issue 9: "Exit codes documented in the README and consistent across both CLIs: 0 success, 1 drift (derive
    --check), 2 unusable input, 3 failed independent check, 130 interrupted.\""""
    text = (ROOT / "README.md").read_text()
    for pattern in (r"\b0\b[^.]{0,40}success", r"\b1\b[^.]{0,40}drift", r"\b2\b[^.]{0,40}(unusable|bad input)",
                    r"\b3\b[^.]{0,40}independent check", r"\b130\b[^.]{0,40}interrupt"):
        assert re.search(pattern, text, re.I), f"README: no exit code matching {pattern!r}"
    assert "python -m runtime" in text and "python -m derive" in text


def test_readme_shows_a_user_script_that_imports_a_generated_module(run, proj):
    """Issue 9: "the README must show how a user's own script uses one" -- every python block of the README that
    imports a generated module runs in a copy of the project."""
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    scripts = [b for b in blocks if re.search(r"^\s*(import generated\.|from generated|.*load_generated)", b, re.M)]
    assert scripts, "the README shows no script that imports a generated module"
    for script in scripts:
        r = run(["-c", script], proj)
        assert r.returncode == 0, r.describe()
