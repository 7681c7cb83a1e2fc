"""Shared fixtures: one derivation per shipped model per session, and loading generated modules."""

from __future__ import annotations

import os
from pathlib import Path

import mpmath
import pytest

mpmath.mp.dps = 40  # the precision the derivation carries (derive.traffic.WORKING_DPS)

ROOT = Path(__file__).resolve().parents[1]
MODELS = ("gov_paper", "ov_bando", "gov_f0_half", "gov_exp_back")
GRANULAR_MODELS = ("granular_paper", "granular_atan_exp")


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", help="run the full-length slow validation tests")


@pytest.fixture(scope="session", autouse=True)
def _private_caches(tmp_path_factory):
    """Each test session starts with empty caches, so the cold paths are what is tested."""
    os.environ["DERIVE_CACHE"] = str(tmp_path_factory.mktemp("derive-cache"))
    os.environ["HN_RUNTIME_CACHE"] = str(tmp_path_factory.mktemp("runtime-cache"))


@pytest.fixture(scope="session")
def runslow(request) -> bool:
    """True with --runslow: slow tests run at full length; otherwise in their shortened form."""
    return bool(request.config.getoption("--runslow"))


@pytest.fixture(scope="session")
def derivations():
    """{model name: verified TrafficDerivation} for every shipped model (derived once)."""
    from derive.traffic import derive_traffic
    from derive.verify import verify_traffic

    return _derive_all(MODELS, derive_traffic, verify_traffic)


@pytest.fixture(scope="session")
def granular_derivations():
    """{model name: verified GranularDerivation} for every shipped granular model."""
    from derive.granular import derive_granular
    from derive.verify import verify_granular

    return _derive_all(GRANULAR_MODELS, derive_granular, verify_granular)


def _derive_all(names, derive, verify) -> dict:
    from derive.model import load_model

    out = {}
    for name in names:
        out[name] = derive(load_model(ROOT / "models" / f"{name}.py"))
        verify(out[name])
    return out


def load_generated(name: str):
    """Import generated/NAME.py through the runtime's loader (one canonical module name)."""
    from runtime.loader import load_generated as load

    return load(ROOT / "generated" / f"{name}.py")
