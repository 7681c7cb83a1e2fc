"""Shared fixtures: one derivation per shipped model per session, and loading generated modules."""

from __future__ import annotations

import os

# one BLAS thread, as derive sets for itself (its small eigenproblems are faster and reproducible); before numpy loads
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from pathlib import Path  # noqa: E402

import mpmath  # noqa: E402
import pytest  # noqa: E402

mpmath.mp.dps = 40  # the precision the derivation carries (derive.core.precision.WORKING_DPS)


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
def _traffic():
    return _derive_all(MODELS)


@pytest.fixture(scope="session")
def _granular():
    return _derive_all(GRANULAR_MODELS)


@pytest.fixture(scope="session")
def derivations(_traffic):
    """{model name: TrafficDerivation} for every shipped traffic model (derived and verified once)."""
    return _traffic[0]


@pytest.fixture(scope="session")
def verifications(_traffic):
    """{model name: VERIFICATION record} of the shipped traffic models."""
    return _traffic[1]


@pytest.fixture(scope="session")
def granular_derivations(_granular):
    """{model name: GranularDerivation} for every shipped granular model (derived and verified once)."""
    return _granular[0]


@pytest.fixture(scope="session")
def granular_verifications(_granular):
    """{model name: VERIFICATION record} of the shipped granular models."""
    return _granular[1]


def _derive_all(names) -> tuple[dict, dict]:
    """Derive and verify models through their family's implementation (derive.families)."""
    from derive.families import family
    from derive.model import load_model

    derived, verified = {}, {}
    for name in names:
        model = load_model(ROOT / "models" / f"{name}.py")
        impl = family(model.family).implementation()
        derived[name] = impl.derive(model)
        verified[name] = impl.verify(derived[name])
    return derived, verified


def load_generated(name: str):
    """Import generated/NAME.py through the runtime's loader (one canonical module name)."""
    from runtime.core.loader import load_generated as load

    return load(ROOT / "generated" / f"{name}.py")


#: Parametric models of tests/data, each with a value at which a fixed-value module is derived too.
PARAMETRIC = {"gov_family": ("f0", "0.6", "gov_family_f0_0p6"), "granular_family": ("s", "1.5", "granular_family_s_1p5")}


@pytest.fixture(scope="session")
def parametric(tmp_path_factory) -> dict[str, dict]:
    """The parametric models of tests/data (gov_family: the paper's traffic model with f0 free, default 1/2;
    granular_family: the section-4 model with phi scaled by s, default 1), derived once per session:
    {name: {"module": its generated module, "fixed": the fixed-value module, "values": {parameter: value}}}."""
    import shutil

    from derive.cli import main as derive_main

    proj = tmp_path_factory.mktemp("parametric")
    (proj / "models").mkdir()
    out = {}
    for name, (parameter, value, fixed) in PARAMETRIC.items():
        model = shutil.copy(ROOT / "tests" / "data" / f"{name}.py", proj / "models" / f"{name}.py")
        for extra in ([], ["--set", f"{parameter}={value}"]):
            assert derive_main([str(model), "--out", str(proj / "generated"), *extra]) == 0
        out[name] = {"module": proj / "generated" / f"{name}.py", "fixed": proj / "generated" / f"{fixed}.py",
                     "values": {parameter: float(value)}}
    return out
