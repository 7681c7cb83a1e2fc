"""The mutation check (tests/mutants/run.py) stays runnable: every mutant's text is found, once, in the file it
mutates, and its tests exist. A refactoring that moves the code a mutant targets fails here, not silently in a
15-minute run that reports the mutant as a setup error."""

from __future__ import annotations

import importlib.util
import sys

from tests.conftest import ROOT


def _mutants():
    spec = importlib.util.spec_from_file_location("hn_mutants_run", ROOT / "tests" / "mutants" / "run.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look the module up by name
    spec.loader.exec_module(module)
    return module.MUTANTS


def test_every_mutant_applies_to_the_current_code():
    mutants = _mutants()
    assert len(mutants) >= 20 and len({m.id for m in mutants}) == len(mutants)
    stale = []
    for m in mutants:
        if not any((ROOT / path).read_text(encoding="utf-8").count(old) == 1 for path, old, _ in m.sites()):
            stale.append(f"{m.id} ({m.file}: {m.what})")
        stale += [f"{m.id}: no test file {t}" for t in m.tests if not (ROOT / t.split("::")[0]).exists()]
    assert not stale, "mutants that no longer apply: " + "; ".join(stale)
