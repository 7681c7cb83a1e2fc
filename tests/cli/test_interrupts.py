"""Ctrl-C (SIGINT to the process group) and SIGTERM stop every long command: exit 130 with one line, no temporary
file, the last checkpoint kept, no worker left; an interrupted validate leaves no stale report. Real processes.

The tests below are moved here unchanged from test_careless_user.py (their timing assertions belong to the
engine work of issue 17)."""

from __future__ import annotations

import os
import shutil
import signal
import time
from pathlib import Path

import pytest

from tests.cli.commands import (
    EXIT_INTERRUPTED,
    FULL_RECORD,
    ROOT,
    Process,
    Run,
    assert_one_line,
    derive,
    hidden_files,
    linux_only,
    npz_metadata,
    runtime,
    tree_digest,
)


@pytest.mark.full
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
@pytest.mark.parametrize("sig", [signal.SIGINT, pytest.param(signal.SIGTERM, marks=pytest.mark.full)], ids=["SIGINT", "SIGTERM"])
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
    # the checkpoint's temporary file, not the folder's write probe (a SIGTERM there left the probe behind, on a busy
    # core: now signals are held across it, runtime.core.outputs._check_folder_writable)
    p.wait_until(lambda: any(".hn-write-test." not in f for f in hidden_files(ck)), 120, "checkpoint being written")
    p.send(signal.SIGTERM, group=False)
    r = p.finish(30)
    _assert_interrupted(r, out, ck)
    if (ck / "ck.npz").exists():
        assert npz_metadata(ck / "ck.npz"), "the checkpoint is not readable"


def _wait_for_workers(p: Process) -> None:
    p.wait_until(lambda: len(p.group()) > 1, 120, "worker processes")
    time.sleep(1.0)


@pytest.mark.full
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


@pytest.mark.full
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
@pytest.mark.parametrize("inherited", ["default", pytest.param("ignored", marks=pytest.mark.full)])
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
