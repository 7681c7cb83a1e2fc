"""How fast the command lines answer ``--help`` (issue 17 item 4: at most 0.3 s each; not a test).

Run ``python benchmarks/bench_cli.py [--repeat 7] [--importtime]``. Each command is started afresh
``--repeat`` times (a new interpreter, as a user's shell starts it) and the median and range of the
wall time are printed, beside a bare ``python -c pass`` (the interpreter's own start-up). With
``--importtime`` the slowest imports of one more run (``python -X importtime``, cumulative
microseconds) follow: where to look when the figure grows. tests/cli/test_cli_imports.py holds the
behaviour behind the figure (no numpy, scipy, sympy, numba or dask for --help).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = {
    "python -c pass": ["-c", "pass"],
    "python -m derive --help": ["-m", "derive", "--help"],
    "python -m runtime --help": ["-m", "runtime", "--help"],
    "python -m runtime spectrum --help": ["-m", "runtime", "spectrum", "--help"],
}


def wall_times(args: list[str], repeat: int) -> list[float]:
    """Seconds from the start of a fresh interpreter running ``args`` to its exit, ``repeat`` times."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run([sys.executable, *args], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
        times.append(time.perf_counter() - start)
    return times


def slowest_imports(args: list[str], count: int = 8) -> list[tuple[int, str]]:
    """(cumulative microseconds, module) of the ``count`` slowest top-level imports of one run."""
    r = subprocess.run([sys.executable, "-X", "importtime", *args], cwd=ROOT, capture_output=True, text=True, check=True)
    rows = []
    for line in r.stderr.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        _, cumulative, name = line[len("import time:"):].split("|")
        if not name[1:].startswith(" "):  # nested imports are indented: keep the top level
            rows.append((int(cumulative), name.strip()))
    return sorted(rows, reverse=True)[:count]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=7, help="fresh runs per command (default 7)")
    parser.add_argument("--importtime", action="store_true", help="also list the slowest imports of each command")
    args = parser.parse_args()
    print(f"cores: {os.cpu_count()}, load average at start: {os.getloadavg()[0]:.2f}, {args.repeat} runs each")
    for label, argv in COMMANDS.items():
        times = wall_times(argv, args.repeat)
        print(f"{label:>36}: median {statistics.median(times):.3f} s (min {min(times):.3f}, max {max(times):.3f})")
        if args.importtime and label != "python -c pass":
            for micros, name in slowest_imports(argv):
                print(f"{'':>40}{micros / 1e3:8.1f} ms  {name}")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
