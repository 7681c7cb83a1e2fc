"""A generated module works however it is imported (as a package, by importlib, through the runtime), in any order,
in fresh interpreters, with numba's cache intact wherever it lives; the public API imports from the package."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from tests.cli.commands import python_script, runtime

IMPORT_STYLES = {
    "package": "import generated.gov_paper as g",
    "importlib": ("import importlib.util\n"
                  "spec = importlib.util.spec_from_file_location('gov_paper', 'generated/gov_paper.py')\n"
                  "g = importlib.util.module_from_spec(spec)\n"
                  "spec.loader.exec_module(g)"),
    "runtime": "from runtime import load_generated\ng = load_generated('generated/gov_paper.py')",
}
CALLS = "print(repr((g.neutral_curve(1.6), g.site(1.6), g.jam_velocity(0.5), g.coexistence_curve(1.6))))"
# numba's own record of where each compiled function came from (wherever its cache lives: NUMBA_CACHE_DIR, beside
# the module, or the user-wide folder numba falls back to): cache hits loaded, cache misses compiled
CACHE_STATS = """
import json
from numba.core.registry import CPUDispatcher
stats = [v.stats for v in vars(g).values() if isinstance(v, CPUDispatcher) and v._can_compile and v._cache.cache_path]
print(json.dumps({"hits": sum(sum(s.cache_hits.values()) for s in stats),
                  "misses": sum(sum(s.cache_misses.values()) for s in stats)}))
"""
#: Where numba's cache lives for the subprocesses: beside the module (no NUMBA_CACHE_DIR) or in NUMBA_CACHE_DIR.
CACHE_PLACES = ("beside-module", "NUMBA_CACHE_DIR")


def _cache_env(proj: Path, place: str, fresh: str) -> dict:
    """The environment of one import order with an empty numba cache: numba's default place (generated/__pycache__,
    emptied here) or a new NUMBA_CACHE_DIR."""
    shutil.rmtree(proj / "generated" / "__pycache__", ignore_errors=True)
    if place == "beside-module":
        return {"NUMBA_CACHE_DIR": None}
    return {"NUMBA_CACHE_DIR": str(proj.parent / f"numba-cache-{fresh}")}


def _import_and_call(run, proj: Path, style: str, env: dict) -> tuple[str, dict]:
    """The values of CALLS and numba's cache statistics of one import style in a fresh process."""
    r = run(python_script(IMPORT_STYLES[style] + "\n" + CALLS + CACHE_STATS), proj, env=env)
    assert r.returncode == 0 and "<dynamic>" not in r.stderr, f"import style {style!r}:\n{r.describe()}"
    values, stats = r.stdout.strip().splitlines()[-2:]
    return values, json.loads(stats)


def _assert_cache_serves(stats: dict, who: str) -> None:
    """The process compiled nothing: every function it called came from numba's cache written before."""
    assert stats["misses"] == 0 and stats["hits"] > 0, f"{who} recompiled instead of loading numba's cache: {stats}"


def _simulate_uses_the_cache(run, proj: Path, env: dict) -> None:
    """A simulate that calls the generated module's own compiled functions (the travelling-wave start), then a fresh
    process that loads the module through the runtime and compiles nothing."""
    r = run(runtime("simulate", "gov_paper", "--N", "32", "--eps", "0.5", "--init", "travelling", "--t-max", "2",
                    "--out", "after.npz"), proj, env=env)
    assert r.returncode == 0 and "No module named" not in r.stderr, r.describe()
    _, stats = _import_and_call(run, proj, "runtime", env)
    _assert_cache_serves(stats, "a fresh process after simulate")


ROTATIONS = [("package", "importlib", "runtime"), ("importlib", "runtime", "package"), ("runtime", "package", "importlib")]


@pytest.mark.full
@pytest.mark.parametrize("place", CACHE_PLACES)
@pytest.mark.parametrize("rotation", ROTATIONS, ids="-".join)
def test_generated_module_works_however_imported(run, proj, rotation, place, runslow):
    """Issue 9: "A generated module cannot be used as the README and DESIGN promise ("importable on its own"):
    after the quick start has run `validate`, `import generated.gov_paper as g; g.neutral_curve(1.6)` fails with
    `ModuleNotFoundError: No module named 'hn_generated_gov_paper'`; and a user script that loads
    `generated/gov_paper.py` with plain importlib breaks numba's cache in `generated/__pycache__`, after which
    `validate`, `spectrum` and the test suite fail (`No module named '<dynamic>'`)" -- "A generated module
    importable by `import generated.NAME`, by importlib from a path, and through `runtime.loader`, in any order,
    with numba's cache intact."

    Each style in a fresh process, in this order, with an empty numba cache (beside the module, numba's default, or
    in a NUMBA_CACHE_DIR): the first style writes the cache, every later style loads it and compiles nothing; then a
    simulate that loads the module's compiled functions from the cache. By default the three rotations (each style
    writes the cache first and is followed by both others: what breaks today depends on which style writes the cache
    first); with --runslow each rotation is followed by its reverse, so all six orders run."""
    orders = [rotation, rotation[::-1]] if runslow else [rotation]
    for index, order in enumerate(orders):
        env = _cache_env(proj, place, f"{index}")
        results = [_import_and_call(run, proj, style, env) for style in order]
        values = [v for v, _ in results]
        assert len(set(values)) == 1, f"the import styles disagree: {dict(zip(order, values, strict=True))}"
        assert results[0][1]["misses"] > 0, f"the first style ({order[0]}) found a cache that should be empty: {results[0][1]}"
        for style, (_, stats) in zip(order[1:], results[1:], strict=True):
            _assert_cache_serves(stats, f"import style {style!r} after {order[0]!r}")
        _simulate_uses_the_cache(run, proj, env)


@pytest.mark.parametrize("place", [pytest.param(CACHE_PLACES[0], marks=pytest.mark.full), CACHE_PLACES[1]])
def test_generated_module_all_import_styles_in_one_process(run, proj, place):
    """Issue 9: "A generated module must work however it is imported" -- a user script that imports the module as a
    package, then by importlib, then through the runtime, in one process; then the runtime still works."""
    env = _cache_env(proj, place, "one-process")
    script = "\n".join(f"{IMPORT_STYLES[s]}\n{CALLS}" for s in ("package", "importlib", "runtime"))
    r = run(python_script(script), proj, env=env)
    assert r.returncode == 0, r.describe()
    assert len(set(r.stdout.split("\n")[:3])) == 1, r.stdout
    _simulate_uses_the_cache(run, proj, env)


def test_public_api_is_importable_from_the_package(run, proj):
    """DESIGN (contract additions): "`runtime` top level: the public API: simulate, run_noisy, NoisySetup,
    run_ensemble, load_generated, travelling_wave" (and resume)."""
    r = run(python_script("from runtime import simulate, resume, run_noisy, NoisySetup, run_ensemble, load_generated, "
                          "travelling_wave"), proj)
    assert r.returncode == 0, r.describe()

