"""Issue 12: every family through the same contract, for every model shipped in models/.

A new model file in models/ or a new family in the registries is picked up without editing this
file. For each shipped model: its family's implementations (derive and runtime) provide the
interface the entry points call; the checked-in module and report equal a fresh derivation (no
drift); the header names the source, its hash and the regenerating command; the module exports the
names of its family's contract (docs/DESIGN.md) and the names the runtime reads
(runtime.families.CONTRACT), consistent with each other (floats equal their
30-digit strings, every check within its tolerance); and the runtime routes it to its family.
"""

from __future__ import annotations

import hashlib
import math

import pytest

from derive.cli import render
from derive.codegen.module import drift_view, report_drift_view
from derive.families import REGISTRY, family
from derive.model import load_model
from runtime.families import PACKAGES, family_of, missing_names
from tests.conftest import GRANULAR_MODELS, MODELS, ROOT, load_generated

SHIPPED = sorted(p.stem for p in (ROOT / "models").glob("*.py"))

DERIVE_INTERFACE = ("derive", "verify", "render_module", "render_report", "summary")
RUNTIME_INTERFACE = {"traffic": ("validate", "simulate", "resume"), "granular": ("validate", "run_noisy", "run_ensemble"),
                     "law": ("simulate", "resume", "stepper_for", "travelling_wave", "stability_map")}

# The generated-module contract of each family (docs/DESIGN.md; issue 10 lists the traffic constants).
CONTRACT = {
    "traffic": {
        "constants": ("H_C", "A_C", "C0", "BETA", "ETA", "RHO23", "RHO32", "RHO41", "THETA_PLUS", "THETA_MINUS",
                      "GAMMA_PLUS", "GAMMA_MINUS", "GAMMA_STAR", "ALPHA", "AMPLITUDE", "RELAX_C", "RELAX_WIDTH"),
        "functions": ("U", "V", "neutral_curve", "growth_rate", "linear_coefficients", "coexistence_curve",
                      "kink_profile", "kink_headway", "jam_velocity", "relaxation_rate", "rhs", "rhs_reference"),
    },
    "granular": {
        "constants": ("H_C", "C0", "T_C", "ZETA", "EPS_COEFF", "TAU_COEFF", "Z_COEFF", "D_C", "KAPPA2", "KAPPA3",
                      "KAPPA4"),
        "functions": ("U", "phi", "neutral_curve", "growth_rate", "linear_coefficients", "bond", "force",
                      "scaled_variables", "rhs", "rhs_reference"),
    },
    # issue 19 (shared/DESIGN.md): H_C, CONTROL_C, V_C are nan where the law has no critical point (CRITICAL_REASON)
    "law": {
        "constants": ("H_C", "CONTROL_C", "V_C", "H_MIN", "H_LINEAR", "C0", "F_H", "F_DV", "F_V", "F_HB"),
        "functions": ("acceleration", "acceleration_slopes", "equilibrium_speed", "linear_coefficients", "string_unstable",
                      "platoon_stable", "neutral_curve", "growth_rate", "constants"),
    },
}
MODEL_KEYS = {"name", "family", "source", "sha256", "functions", "parameters", "is_paper_model", "derive_version"}


def test_every_family_has_a_contract_and_both_implementations():
    from importlib import import_module

    # the law family (issue 19) is registered at run time first; its derive side comes with its own contract
    assert set(REGISTRY) == set(CONTRACT) and set(REGISTRY) <= set(PACKAGES) == set(RUNTIME_INTERFACE)
    for name in REGISTRY:
        derive_impl = family(name).implementation()
        assert all(callable(getattr(derive_impl, f, None)) for f in DERIVE_INTERFACE), name
    for name in PACKAGES:
        runtime_impl = import_module(PACKAGES[name])
        assert all(callable(getattr(runtime_impl, f, None)) for f in RUNTIME_INTERFACE[name]), name


def test_every_family_ships_a_model():
    assert {load_model(ROOT / "models" / f"{n}.py").family for n in SHIPPED} == set(REGISTRY)


_RENDERED: dict[str, tuple[str, str]] = {}


@pytest.fixture
def rendered(request):
    """A function {name: (module text, report text)} of a fresh derivation of a shipped model: the session's
    derivations where conftest has them, the others (the parametric family, the laws) derived here, once."""
    def render_one(name: str) -> tuple[str, str]:
        if name not in _RENDERED:
            if name in MODELS or name in GRANULAR_MODELS:
                prefix = "" if name in MODELS else "granular_"
                der = request.getfixturevalue(f"{prefix}derivations")[name]
                ver = request.getfixturevalue(f"{prefix}verifications")[name]
                impl = family(der.model.family).implementation()
                _RENDERED[name] = (impl.render_module(der, ver), impl.render_report(der, ver))
            else:
                r = render(ROOT / "models" / f"{name}.py", ROOT / "generated")
                _RENDERED[name] = (r.module, r.report)
        return _RENDERED[name]
    return render_one


# the session's derivations in the default tier; the models derived only for this test (the parametric family,
# the laws: about a minute together) in the second tier, and by `python -m derive models/*.py --check`
DRIFT_CASES = [n if n in MODELS or n in GRANULAR_MODELS else pytest.param(n, marks=pytest.mark.full) for n in SHIPPED]


@pytest.mark.parametrize("name", DRIFT_CASES)
def test_checked_in_module_and_report_equal_a_fresh_derivation(rendered, name):
    module, report = rendered(name)
    on_disk = (ROOT / "generated" / f"{name}.py").read_text(encoding="utf-8")
    assert drift_view(on_disk) == drift_view(module), f"generated/{name}.py drifted: run python -m derive models/{name}.py"
    on_disk_report = (ROOT / "generated" / f"{name}.md").read_text(encoding="utf-8")
    assert report_drift_view(on_disk_report) == report_drift_view(report), (
        f"generated/{name}.md drifted: run python -m derive models/{name}.py")


@pytest.mark.parametrize("name", SHIPPED)
def test_header_names_source_hash_and_command(name):
    lines = (ROOT / "generated" / f"{name}.py").read_text(encoding="utf-8").splitlines()
    source = ROOT / "models" / f"{name}.py"
    assert lines[0].startswith(f"# GENERATED by `python -m derive models/{name}.py`")
    assert lines[1] == f"# source model: models/{name}.py"
    assert lines[2] == f"# model sha256: {hashlib.sha256(source.read_bytes()).hexdigest()}"


# one model per family in the default tier (each a compile of its kernels), every shipped one in the second
ONE_PER_FAMILY = ("gov_paper", "granular_paper", "idm")


@pytest.mark.parametrize("name", [n if n in ONE_PER_FAMILY else pytest.param(n, marks=pytest.mark.full) for n in SHIPPED])
def test_module_exports_its_familys_contract(name):
    mod = load_generated(name)
    assert set(mod.MODEL) >= MODEL_KEYS and mod.MODEL["name"] == name
    contract = CONTRACT[mod.MODEL["family"]]
    missing = [k for k in contract["constants"] if not isinstance(getattr(mod, k, None), float)]
    missing += [f for f in contract["functions"] if not callable(getattr(mod, f, None))]
    assert not missing, f"generated/{name}.py lacks {missing}"
    assert missing_names(mod) == [], f"generated/{name}.py lacks names the runtime reads (runtime.families.CONTRACT)"
    for key, digits in mod.CONSTANTS_30.items():
        value = getattr(mod, key)  # the float is the 30-digit value, rounded once (nan: a law without a critical point)
        assert float(digits) == value or (math.isnan(float(digits)) and math.isnan(value)), (name, key)
    assert set(contract["constants"]) - {"ZETA"} <= set(mod.CONSTANTS_30), name
    failed = {k: v for k, v in mod.VERIFICATION.items() if not v["residual"] <= v["tolerance"]}
    assert not failed, f"generated/{name}.py records failed checks: {failed}"
    if mod.MODEL["parameters"] and hasattr(mod, "constants"):  # a parametric family: its defaults reproduce the module
        at_defaults = mod.constants(**mod.PARAMETERS)
        for key in contract["constants"]:
            if key in at_defaults:
                assert at_defaults[key] == pytest.approx(getattr(mod, key), rel=1e-12, abs=1e-14, nan_ok=True), (name, key)


@pytest.mark.parametrize("name", SHIPPED)
def test_runtime_routes_the_module_to_its_family(name):
    mod = load_generated(name)
    assert family_of(mod).__name__ == PACKAGES[mod.MODEL["family"]]


def test_report_drift_view_ignores_measured_residuals_only():
    """A residual may differ in its last digits between processes; a tolerance, a method or a constant may not."""
    report = (ROOT / "generated" / "gov_paper.md").read_text(encoding="utf-8")
    row = next(ln for ln in report.splitlines() if ln.startswith("| ") and " | " in ln and "e-" in ln.split(" | ")[1])
    cells = row.split(" | ")
    residual_changed = report.replace(row, " | ".join([cells[0], "9.99e-99", *cells[2:]]))
    tolerance_changed = report.replace(row, " | ".join([*cells[:2], "1e+00", *cells[3:]]))
    assert report_drift_view(residual_changed) == report_drift_view(report)
    assert report_drift_view(tolerance_changed) != report_drift_view(report)
