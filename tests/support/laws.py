"""The law modules of the law runtime's tests.

``idm()`` is generated/idm.py (the IDM with Wilson & Ward's 2011 values). ``gov_law()`` is the paper's model written as a law,
F = a (U(h) V(h_back) - v), calling generated/gov_paper.py's own U and V (tests/data/law_gov_fixture.py).
The fixture runs from a sealed copy (derive's header and a valid content hash, written once per session),
so the API and the command line load the same module and compile its stepper once.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

from runtime.core.loader import HEADER_PREFIX, content_sha256, load_generated
from tests.conftest import ROOT

DATA = ROOT / "tests" / "data"
#: The IDM of Wilson & Ward 2011 (Table 1), SI units: the expected parameters of the IDM module.
WILSON_WARD = {"a": 0.73, "b": 1.67, "v0": 33.3, "T": 1.6, "s0": 2.0, "l": 5.0}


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


#: Where this session's sealed fixtures are written (set by tests/conftest.py to a session folder of pytest's).
SEALED_DIR: Path | None = None


def sealed_gov_law() -> Path:
    """The session's sealed copy of tests/data/law_gov_fixture.py (written once), which the API and the command
    line both run: one module, one compiled law stepper per session."""
    if SEALED_DIR is None:
        raise RuntimeError("tests.support.laws.SEALED_DIR is not set (tests/conftest.py sets it per session)")
    path = SEALED_DIR / "law_gov_fixture.py"
    return path if path.is_file() else sealed("law_gov_fixture", SEALED_DIR)


def gov_law() -> ModuleType:
    """The paper's model as a law (a fixture calling gov_paper's U and V), from the session's sealed copy."""
    return load_generated(sealed_gov_law())


def idm_acceleration(h, dv, v, a, b, v0, T, s0, length):
    """The IDM written out here (the tests' oracle, independent of the module's kernels); numpy arrays."""
    star = s0 + v * T - v * dv / (2.0 * (a * b) ** 0.5)
    return a * (1.0 - (v / v0) ** 4 - (star / (h - length)) ** 2)


def derived(folder: Path, name: str, text: str) -> ModuleType:
    """A law model file written from ``text`` (folder/NAME.py), derived by the command line into folder/gen (exit 0
    asserted) and loaded: the tests' careless and literature laws that are not shipped."""
    from derive.cli import main as derive

    model = folder / f"{name}.py"
    model.write_text(text, encoding="utf-8")
    assert derive([str(model), "--out", str(folder / "gen")]) == 0, f"derive refused {name}"
    return load_generated(folder / "gen" / f"{name}.py")
