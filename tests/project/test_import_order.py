"""Every module imports first in a fresh interpreter: an import cycle that only bites in one order (the command line's
phase-diagram imports runtime.traffic.phase first, whose arclength -> phase_theory -> runtime.law -> jams ->
phase_theory chain raised "cannot import name ... partially initialized module") fails here, whatever order the rest
of the suite happened to import them in."""

from __future__ import annotations

import pkgutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest

from tests.conftest import ROOT

#: the modules python -m runtime phase-diagram starts from (its cycle of 2026-12-25)
PHASE_DIAGRAM = ("runtime.traffic.phase", "runtime.traffic.arclength", "runtime.traffic.binodal", "runtime.traffic.spinodal",
                 "runtime.traffic.phase_theory", "runtime.law.jams", "runtime.law.jam_diagram", "runtime.law.frame")


def _all_modules() -> list[str]:
    names = []
    for package in ("runtime", "derive"):
        for info in pkgutil.walk_packages([str(ROOT / package)], prefix=f"{package}."):
            if not info.name.endswith("__main__"):
                names.append(info.name)
    return sorted(names)


def _failures(names) -> dict[str, str]:
    def run(name: str) -> tuple[str, subprocess.CompletedProcess]:
        return name, subprocess.run([sys.executable, "-c", f"import {name}"], cwd=ROOT, capture_output=True, text=True,
                                    timeout=120)

    with ThreadPoolExecutor(max_workers=2) as pool:
        done = list(pool.map(run, names))
    return {name: r.stderr.strip().splitlines()[-1] for name, r in done if r.returncode != 0}


def test_the_phase_diagrams_modules_import_first():
    assert not _failures(PHASE_DIAGRAM)


@pytest.mark.full
def test_every_module_imports_first():
    names = _all_modules()
    assert len(names) > 50 and not _failures(names)
