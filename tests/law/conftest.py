"""Fixtures of the law lattice tests: stand-in law modules (tests/law/law_fixture.py) written as generated files."""

from __future__ import annotations

import pytest

from runtime.core.loader import load_generated

from .law_fixture import stamp


@pytest.fixture(scope="session")
def law_files(tmp_path_factory) -> dict:
    """{kind: path} of the stamped fixture modules ("idm", "paper")."""
    folder = tmp_path_factory.mktemp("law-modules")
    return {kind: stamp(folder, kind) for kind in ("idm", "paper")}


@pytest.fixture(scope="session")
def idm(law_files):
    return load_generated(law_files["idm"])


@pytest.fixture(scope="session")
def paper_law(law_files):
    return load_generated(law_files["paper"])
