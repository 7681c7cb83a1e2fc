"""The law modules of the law runtime's tests.

``idm()`` is generated/idm.py (the IDM with Wilson & Ward's 2011 values). ``gov_law()`` is the paper's model written as a law,
F = a (U(h) V(h_back) - v), calling generated/gov_paper.py's own U and V (tests/data/law_gov_fixture.py).
A fixture is imported under the canonical name the loader would give it (the rendered stepper imports
its kernels by that name).
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

from runtime.core.loader import HEADER_PREFIX, content_sha256, import_file, load_generated, module_name
from tests.conftest import ROOT

DATA = ROOT / "tests" / "data"
#: The IDM of Wilson & Ward 2011 (Table 1), SI units: the expected parameters of the IDM module.
WILSON_WARD = {"a": 0.73, "b": 1.67, "v0": 33.3, "T": 1.6, "s0": 2.0, "l": 5.0}


def fixture(stem: str) -> ModuleType:
    """A hand-written law fixture of tests/data, imported once under its canonical module name."""
    path = (DATA / f"{stem}.py").resolve()
    import sys

    return sys.modules.get(module_name(path)) or import_file(path, module_name(path))


def sealed(stem: str, folder: Path) -> Path:
    """A copy of a fixture of tests/data in folder that the command line accepts (it runs generated modules
    only: derive's first line and a matching content sha256 line, runtime.core.loader.check_generated).

    The header says what the copy is; a fixture that reads generated/ beside it reads this project's. For the
    command line's tests of a law that is not derived (the paper's model calling gov_paper's own U and V)."""
    text = (DATA / f"{stem}.py").read_text(encoding="utf-8")
    text = text.replace("Path(__file__).resolve().parents[2]", f"Path({str(ROOT)!r})")
    text = (f"{HEADER_PREFIX} tests/data/{stem}.py` -- NOT derived: a sealed copy of a hand-written test fixture "
            f"(tests/support/laws.py)\n# content sha256: {'0' * 64}\n" + text)
    digest = content_sha256(text)  # of the text with that line blanked
    path = folder / f"{stem}.py"
    path.write_text(text.replace("0" * 64, digest, 1), encoding="utf-8")
    return path


def idm() -> ModuleType:
    """The IDM law module, generated/idm.py."""
    return load_generated(ROOT / "generated" / "idm.py")


def gov_law() -> ModuleType:
    """The paper's model as a law (a fixture calling gov_paper's U and V)."""
    return fixture("law_gov_fixture")


def idm_acceleration(h, dv, v, a, b, v0, T, s0, length):
    """The IDM written out here (the tests' oracle, independent of the module's kernels); numpy arrays."""
    star = s0 + v * T - v * dv / (2.0 * (a * b) ** 0.5)
    return a * (1.0 - (v / v0) ** 4 - (star / (h - length)) ** 2)
