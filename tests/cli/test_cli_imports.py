"""Issue 17 item 4: the command lines answer --help (and a refused argument) without the heavy packages.

A fresh interpreter per case (what a user's shell starts); the test reads ``sys.modules`` after the command
line returned, so it asserts behaviour (what was imported), not time (benchmarks/bench_cli.py times it)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = next(p for p in Path(__file__).resolve().parents if (p / "pyproject.toml").is_file())
HEAVY = ("numpy", "scipy", "sympy", "mpmath", "numba", "dask", "distributed", "matplotlib")
PROBE = """
import json, sys
from {package}.cli import main
try:
    main({argv!r})
except SystemExit:
    pass
print(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}})))
"""


def _imported(package: str, argv: list[str]) -> set[str]:
    code = PROBE.format(package=package, argv=argv)
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return set(json.loads(r.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize(("package", "argv"), [
    ("derive", ["--help"]),
    ("runtime", ["--help"]),
    ("runtime", ["simulate", "--help"]),
    ("runtime", ["phase-diagram", "--help"]),
    ("runtime", ["spectrum", "granular_paper", "--out"]),  # refused by argparse: --out needs a value
], ids=["derive", "runtime", "runtime-simulate", "runtime-phase-diagram", "runtime-refused"])
def test_help_imports_no_heavy_package(package, argv):
    assert not _imported(package, argv) & set(HEAVY)


def test_the_cli_lists_the_simulators_initial_conditions():
    """The family registry keeps its own copy of the --init choices (the simulators' modules import scipy)."""
    from runtime.cli import CLI_INITS, LAW_INITS
    from runtime.law.simulate import CLI_INITS as LAW_SIMULATOR_INITS
    from runtime.traffic.simulate import CLI_INITS as SIMULATOR_INITS

    assert CLI_INITS == SIMULATOR_INITS and LAW_INITS == LAW_SIMULATOR_INITS
