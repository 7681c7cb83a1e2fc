"""Seconds from a signal to the exit, on every engine and at every stage of a job (issue 17 item 5; not a test).

Run ``python benchmarks/bench_signals.py [--repeat 3] [--parent-only] [--cases NAME ...]``. Each case
starts a fresh process in its own session, waits for the stage it is about, sends SIGINT to the
process group (what Ctrl-C at a terminal does; ``--parent-only``: to the command alone, the harder
case for a cluster) and times the signal to the exit. Printed per case: the median and the largest
latency, the exit codes (130 expected) and processes of the session still alive 1 s after the exit
(none expected). The target: at most 1 s from the signal to the exit.

Cases (tests/runtime/core/engine_tasks.py: tasks that run for hours; the command lines: long runs):

* ``threads``: the default engine's threads in compiled chunks that release the GIL;
* ``cluster``: 2 local workers holding the GIL in compiled code, both inside a task;
* ``cluster-start``: while the LocalCluster starts (at the first process forked, and
  ``--delays`` seconds after it, while no task has begun);
* ``cli-spectrum``: ``python -m runtime spectrum`` of a long ensemble on the default engine (threads);
* ``cli-spectrum-workers``: the same on ``--workers 2``, signalled while the cluster starts;
* ``cli-simulate``: ``python -m runtime simulate`` of a long traffic run (in-process).

The machine may be shared: the load average is printed; quote it beside the figures.
tests/runtime/core/test_engine.py and tests/cli/test_interrupts.py hold the behaviour (exit 130, one line,
nothing half written, no process left).
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tests" / "runtime" / "core" / "engine_tasks.py"
sys.path.insert(0, str(ROOT))
from tests.support.processes import descendants, session_processes  # noqa: E402  (the tests' own count of a job's processes)

SPECTRUM = ["-m", "runtime", "spectrum", "granular_paper", "--N", "256", "--runs", "16", "--t-max", "16384"]
SIMULATE = ["-m", "runtime", "simulate", "gov_paper", "--N", "20000", "--eps", "0.5", "--t-max", "20000"]
CASES = ("threads", "cluster", "cluster-start", "cli-spectrum", "cli-spectrum-workers", "cli-simulate")


def _wait(ready, child: subprocess.Popen, timeout: float = 120.0) -> bool:
    deadline = time.monotonic() + timeout
    while not ready():
        if child.poll() is not None or time.monotonic() > deadline:
            return False
        time.sleep(0.002)
    return True


def one(case: str, delay: float, tmp: Path, parent_only: bool) -> tuple[float | None, int | None, int]:
    """(seconds from the signal to the exit or None, exit code, processes of the session left) of one run."""
    markers = Path(tempfile.mkdtemp(dir=tmp))
    out = markers / "out.npz"
    args = {"threads": [str(TASKS), str(markers), "threads"], "cluster": [str(TASKS), str(markers)],
            "cluster-start": [str(TASKS), str(markers)], "cli-spectrum": [*SPECTRUM, "--out", str(out)],
            "cli-spectrum-workers": [*SPECTRUM, "--workers", "2", "--out", str(out)],
            "cli-simulate": [*SIMULATE, "--out", str(out)]}[case]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)}
    child = subprocess.Popen([sys.executable, *args], cwd=ROOT, env=env, start_new_session=True,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
    try:
        if case in ("threads", "cluster"):
            ok = _wait(lambda: len([p for p in markers.iterdir() if p.name != "out.npz"]) >= 2, child)
        elif case in ("cluster-start", "cli-spectrum-workers"):
            ok = _wait(lambda: bool(descendants(child.pid)), child)
        else:  # the command lines: well into the run (imports and compiled loops loaded)
            time.sleep(4.0)
            ok = child.poll() is None
        if ok and delay:
            time.sleep(delay)
        if child.poll() is not None or not ok:
            return None, child.poll(), 0
        start = time.perf_counter()
        if parent_only:
            child.send_signal(signal.SIGINT)
        else:
            os.killpg(child.pid, signal.SIGINT)
        child.wait(timeout=60)
        seconds = time.perf_counter() - start
        time.sleep(1.0)
        return seconds, child.returncode, len(session_processes(child.pid))
    finally:
        if child.poll() is None:
            child.kill()
        for pid in session_processes(child.pid):
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per case and delay (default 3)")
    parser.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES), help="the cases to run (default all)")
    parser.add_argument("--delays", type=float, nargs="+", default=[0.0, 0.3, 1.0],
                        help="seconds after the first forked process to signal a starting cluster (default 0 0.3 1)")
    parser.add_argument("--parent-only", action="store_true", help="signal the command alone, not its process group")
    args = parser.parse_args()
    print(f"cores: {os.cpu_count()}, load average at start: {os.getloadavg()[0]:.2f}, {args.repeat} runs each, "
          f"SIGINT to {'the command alone' if args.parent_only else 'the process group (Ctrl-C)'}")
    worst = 0.0
    with tempfile.TemporaryDirectory(prefix="bench-signals-") as tmp:
        for case in args.cases:
            for delay in (args.delays if case in ("cluster-start", "cli-spectrum-workers") else [0.0]):
                rows = [one(case, delay, Path(tmp), args.parent_only) for _ in range(args.repeat)]
                seconds = [s for s, _, _ in rows if s is not None]
                label = case + (f" (+{delay:g} s)" if case in ("cluster-start", "cli-spectrum-workers") else "")
                if not seconds:
                    print(f"{label:32} not signalled (the process ended first: exit codes {[c for _, c, _ in rows]})")
                    continue
                worst = max(worst, max(seconds))
                print(f"{label:32} median {statistics.median(seconds):.2f} s, max {max(seconds):.2f} s; exit codes "
                      f"{[c for _, c, _ in rows]}; processes left {[n for _, _, n in rows]}")
    print(f"largest signal-to-exit latency: {worst:.2f} s (target <= 1 s); load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
