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
    from derive.model import load_model
    from derive.traffic import derive_traffic
    from derive.verify import verify_traffic

    out = {}
    for name in MODELS:
        der = derive_traffic(load_model(ROOT / "models" / f"{name}.py"))
        verify_traffic(der)
        out[name] = der
    return out


@pytest.fixture(scope="session")
def granular_derivations():
    """{model name: verified GranularDerivation} for every shipped granular model."""
    from derive.granular import derive_granular
    from derive.model import load_model
    from derive.verify import verify_granular

    out = {}
    for name in GRANULAR_MODELS:
        der = derive_granular(load_model(ROOT / "models" / f"{name}.py"))
        verify_granular(der)
        out[name] = der
    return out


def load_generated(name: str):
    """Import generated/NAME.py through the runtime's loader (one canonical module name)."""
    from runtime.loader import load_generated as load

    return load(ROOT / "generated" / f"{name}.py")
