"""Fixtures of the law runtime's tests: the generated law modules they run (derive's own output, whose constants
tests/derive/law holds against independent oracles)."""

from __future__ import annotations

import pytest

from runtime.core.loader import load_generated
from tests.conftest import ROOT


@pytest.fixture(scope="session")
def law_files() -> dict:
    """{kind: path} of the law modules: "idm" (generated/idm.py, the IDM with Wilson & Ward's 2011 values) and
    "paper" (generated/gov_paper_law.py, the paper's model written as F = a (U(h) V(h_back) - v))."""
    return {"idm": ROOT / "generated" / "idm.py", "paper": ROOT / "generated" / "gov_paper_law.py"}


@pytest.fixture(scope="session")
def idm(law_files):
    return load_generated(law_files["idm"])


@pytest.fixture(scope="session")
def paper_law(law_files):
    return load_generated(law_files["paper"])
