"""Shared fixtures (one derivation per shipped model per session, derived when a test first asks for it; loading
generated modules) and the two tiers of the suite.

The tiers (tests/tiers.py, docs/guide/testing.md): ``python -m pytest`` is the default tier, fast and covering every
module; ``python -m pytest --full`` is the second tier: the tests marked ``full`` (left out of the default tier) and the
tests marked ``slow`` at full length (the default tier runs them shortened; they read the ``runslow`` fixture)."""

from __future__ import annotations

import os

# one BLAS thread, as derive sets for itself (its small eigenproblems are faster and reproducible); before numpy loads
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from collections.abc import Mapping  # noqa: E402
from pathlib import Path  # noqa: E402

import mpmath  # noqa: E402
import pytest  # noqa: E402

from tests.support.timeouts import pytest_timeout_cancel_timer, pytest_timeout_set_timer  # noqa: E402, F401
from tests.tiers import pytest_addoption, pytest_collection_modifyitems, runslow  # noqa: E402, F401 (the tiers' hooks)

mpmath.mp.dps = 40  # the precision the derivation carries (derive.core.precision.WORKING_DPS)


ROOT = Path(__file__).resolve().parents[1]
MODELS = ("gov_paper", "ov_bando", "gov_f0_half", "gov_exp_back")
GRANULAR_MODELS = ("granular_paper", "granular_atan_exp")


#: The most pytest-xdist workers ``-n auto`` starts: each derives what its tests need (the workers share only the run's
#: runtime cache, below, and numba's on-disk cache), so past a few workers the duplicated work outgrows the gain.
MAX_WORKERS = 4


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_auto_num_workers(config) -> int:
    """``-n auto``: the cores this process may run on (its CPU affinity, not the machine's count), at most MAX_WORKERS."""
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(usable, MAX_WORKERS))


@pytest.fixture(scope="session", autouse=True)
def _private_caches(tmp_path_factory, pytestconfig):
    """Each test session starts with empty caches, so the cold paths are what is tested. The workers of one xdist run
    share its runtime cache (the rendered steppers, written atomically, and numba's cache of them beside them unless
    NUMBA_CACHE_DIR is set), so a stepper one worker compiled is loaded, not compiled again, by the other; the derive
    cache stays each worker's own (its tests count their own cache hits)."""
    os.environ["DERIVE_CACHE"] = str(tmp_path_factory.mktemp("derive-cache"))
    base = tmp_path_factory.getbasetemp()
    # an xdist worker of this run (not a pytest a worker's test started, which inherits PYTEST_XDIST_WORKER): its
    # basetemp is <the run's basetemp>/popen-gwN, whose parent is this run's alone
    if hasattr(pytestconfig, "workerinput") and base.name.startswith("popen-"):
        shared = base.parent / "runtime-cache"
        shared.mkdir(exist_ok=True)
        os.environ["HN_RUNTIME_CACHE"] = str(shared)
    else:
        os.environ["HN_RUNTIME_CACHE"] = str(tmp_path_factory.mktemp("runtime-cache"))
    from tests.support import laws

    laws.SEALED_DIR = tmp_path_factory.mktemp("sealed-fixtures")  # the law fixtures the command line accepts


@pytest.fixture(scope="session")
def dask_scheduler():
    """The address of a cluster the engine did not start (as `dask scheduler` + `dask worker` would be: 2 worker
    processes), started when a test first asks for it and shared by the session's tests that only need a cluster;
    the engine's own LocalCluster path has its tests in tests/runtime/core/test_engine.py."""
    import logging

    import dask
    from distributed import LocalCluster

    with dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}), \
            LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                         scheduler_kwargs={"dashboard": False}, silence_logs=logging.ERROR) as cluster:
        yield cluster.scheduler_address


class Derived(Mapping):
    """{model name: (derivation, VERIFICATION record)} of shipped models, each derived and verified through its
    family's implementation (derive.families) the first time a test asks for it, once per session."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self._names, self._done = names, {}

    def __getitem__(self, name: str):
        if name not in self._names:
            raise KeyError(name)
        if name not in self._done:
            from derive.families import family
            from derive.model import load_model

            model = load_model(ROOT / "models" / f"{name}.py")
            impl = family(model.family).implementation()
            derived = impl.derive(model)
            self._done[name] = (derived, impl.verify(derived))
        return self._done[name]

    def __iter__(self):
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


class _Part(Mapping):
    """One part (0: derivation, 1: VERIFICATION) of a :class:`Derived`, with the same laziness."""

    def __init__(self, derived: Derived, part: int) -> None:
        self._derived, self._part = derived, part

    def __getitem__(self, name: str):
        return self._derived[name][self._part]

    def __iter__(self):
        return iter(self._derived)

    def __len__(self) -> int:
        return len(self._derived)


@pytest.fixture(scope="session")
def _traffic() -> Derived:
    return Derived(MODELS)


@pytest.fixture(scope="session")
def _granular() -> Derived:
    return Derived(GRANULAR_MODELS)


@pytest.fixture(scope="session")
def derivations(_traffic) -> Mapping:
    """{model name: TrafficDerivation} for every shipped traffic model (each derived and verified once, when asked)."""
    return _Part(_traffic, 0)


@pytest.fixture(scope="session")
def verifications(_traffic) -> Mapping:
    """{model name: VERIFICATION record} of the shipped traffic models."""
    return _Part(_traffic, 1)


@pytest.fixture(scope="session")
def granular_derivations(_granular) -> Mapping:
    """{model name: GranularDerivation} for every shipped granular model (each derived and verified once, when asked)."""
    return _Part(_granular, 0)


@pytest.fixture(scope="session")
def granular_verifications(_granular) -> Mapping:
    """{model name: VERIFICATION record} of the shipped granular models."""
    return _Part(_granular, 1)


def load_generated(name: str):
    """Import generated/NAME.py through the runtime's loader (one canonical module name)."""
    from runtime.core.loader import load_generated as load

    return load(ROOT / "generated" / f"{name}.py")


#: The parametric models (gov_family shipped in models/, granular_family in tests/data), each with a value at which a
#: fixed-value module is derived too.
PARAMETRIC = {"gov_family": ("f0", "0.6", "gov_family_f0_0p6"), "granular_family": ("s", "1.5", "granular_family_s_1p5")}


class _Parametric(Mapping):
    """{name: {"module", "fixed", "values"}} of the parametric models, each the first time a test asks for it, once
    per session: the shipped module where models/ has the family (gov_family), else derived from tests/data; the
    fixed-value module derived (``--set``) in the session."""

    def __init__(self, folder: Path) -> None:
        self._folder, self._done = folder, {}

    def __getitem__(self, name: str) -> dict:
        if name not in self._done:
            import shutil

            from derive.cli import main as derive_main

            parameter, value, fixed = PARAMETRIC[name]
            generated = self._folder / "generated"
            shipped = ROOT / "generated" / f"{name}.py"
            if shipped.is_file():  # a shipped family (the drift tests hold its module to a fresh derivation)
                model, module = ROOT / "models" / f"{name}.py", shipped
            else:
                (self._folder / "models").mkdir(exist_ok=True)
                model = shutil.copy(ROOT / "tests" / "data" / f"{name}.py", self._folder / "models" / f"{name}.py")
                module = generated / f"{name}.py"
                assert derive_main([str(model), "--out", str(generated)]) == 0
            assert derive_main([str(model), "--out", str(generated), "--set", f"{parameter}={value}"]) == 0
            self._done[name] = {"module": module, "fixed": generated / f"{fixed}.py", "values": {parameter: float(value)}}
        return self._done[name]

    def __iter__(self):
        return iter(PARAMETRIC)

    def __len__(self) -> int:
        return len(PARAMETRIC)


@pytest.fixture(scope="session")
def parametric(tmp_path_factory) -> Mapping:
    """The parametric models (gov_family: the paper's traffic model with f0 free, default 1/2, shipped;
    granular_family: the section-4 model with phi scaled by s, default 1), each derived when first asked for:
    {name: {"module": its generated module, "fixed": the fixed-value module, "values": {parameter: value}}}."""
    return _Parametric(tmp_path_factory.mktemp("parametric"))
