"""Parametric models (issue 10): the paper's family V = 1 + f0 (1 - tanh(h - 2)) derived once.

The generated module's compiled constants(f0=...) against separate 40-digit derivations of the fixed-value
models at several f0 (double precision of the formulas and of the Newton root: 1e-11 relative), the paper's
printed values at its own f0 = 1/(1 + tanh 2), refusals where the critical point stops being physical, and
the runtime's bound view (runtime.core.bound.bind) against a fixed-value module written by --set.
"""

from __future__ import annotations

import mpmath
import numpy as np
import pytest

from derive.cli import main as derive_main
from derive.model import load_model
from derive.traffic import derive
from runtime.core.bound import bind
from runtime.core.errors import UsageError
from tests.conftest import ROOT, load_generated
from tests.derive.traffic.test_paper_constants import PRINTED, assert_printed

FAMILY = ROOT / "models" / "gov_family.py"


@pytest.fixture(scope="module")
def family():
    return load_generated("gov_family")


def test_module_declares_its_parameters(family):
    assert family.PARAMETERS == {"f0": 0.5}
    assert family.PARAMETER_RANGES == {"f0": (0.2, 0.8)}
    assert family.MODEL["parameters"] == {"f0": 0.5}
    assert set(family.CONSTANT_NAMES) >= {"H_C", "A_C", "C0", "BETA", "ETA", "RHO23", "RHO32", "RHO41", "THETA_PLUS",
                                           "THETA_MINUS", "GAMMA_PLUS", "GAMMA_MINUS", "GAMMA_STAR", "ALPHA", "AMPLITUDE"}
    at_default = family.constants()
    for name in family.CONSTANT_NAMES:
        assert abs(at_default[name] - getattr(family, name)) <= 1e-13 * max(1.0, abs(getattr(family, name))), name


@pytest.mark.parametrize("f0", ["3/10", "0.45", "0.6", "0.75"])
def test_constants_equal_separate_fixed_value_derivations(family, f0):
    """constants(f0=x) of the one family derivation == a full derivation of the model at f0 = x."""
    with mpmath.workdps(40):
        fixed = derive(load_model(FAMILY).at({"f0": f0}))
    got = family.constants(f0=float(mpmath.mpf(sp_rational(f0))))
    worst = max(abs(mpmath.mpf(got[k]) - v) / max(abs(v), mpmath.mpf(10) ** -300) for k, v in fixed.constants.items())
    assert worst < 1e-11


def sp_rational(text: str):
    import sympy as sp

    return sp.Rational(text)


def test_the_papers_printed_values_at_its_f0(family):
    """At f0 = 1/(1 + tanh 2) the family reproduces the paper's section-3 constants (its printed digits)."""
    c = family.constants(f0=float(1 / (1 + mpmath.tanh(2))))
    for name, printed in PRINTED:
        assert_printed(c[name], printed)


@pytest.mark.parametrize(("f0", "message"), [(-0.1, "f0 = -0.1 must be positive"), (float("nan"), "f0 = nan must be a finite"),
                                             ("0.6", "f0 = '0.6' is not a number")])
def test_unphysical_values_are_refused(family, f0, message):
    with pytest.raises(ValueError, match=f"^gov_family: parameter {message}"):
        family.constants(f0=f0)
    with pytest.raises(ValueError, match="unknown parameter"):
        family.constants(g=1.0)


def test_bound_module_equals_the_fixed_value_module(family, tmp_path, capsys):
    """derive --set f0=0.6 writes gov_family_f0_0p6 (its own name, verified like any model); the runtime's
    bound view of the family at f0 = 0.6 has the same constants and kernels."""
    assert derive_main([str(FAMILY), "--set", "f0=0.6", "--out", str(tmp_path)]) == 0
    fixed = load_generated_path(tmp_path / "gov_family_f0_0p6.py")
    bound = bind(family, {"f0": 0.6})
    assert bound.MODEL["parameters"]["f0"] == 0.6 and bound.PARAMETER_VALUES == (0.6,)
    for name in family.CONSTANT_NAMES:
        assert abs(getattr(bound, name) - getattr(fixed, name)) <= 2e-13 * max(1.0, abs(getattr(fixed, name))), name
    for y in (0.7, 1.6, 3.2):
        assert bound.site(y) == pytest.approx(fixed.site(y), rel=1e-15)
        assert bound.neutral_curve(y) == pytest.approx(fixed.neutral_curve(y), rel=1e-13)
        assert bound.coexistence_curve(y) == pytest.approx(fixed.coexistence_curve(y), rel=1e-12)
    assert bound.kink_headway(5.0, 0.25, 16.0, 48.0) == pytest.approx(fixed.kink_headway(5.0, 0.25, 16.0, 48.0), rel=1e-12)
    assert bound.relaxation_rate(0.125, 128) == pytest.approx(fixed.relaxation_rate(0.125, 128), rel=1e-12)
    with pytest.raises(UsageError, match=r"gov_family: parameter f0 = -0.1 must be positive \(the model declares"):
        bind(family, {"f0": -0.1})  # models/gov_family.py: symbols("h f0", positive=True)


def load_generated_path(path):
    from runtime.core.loader import load_generated as load

    return load(path)


@pytest.mark.full
def test_simulate_with_set_runs_the_fixed_value_model(parametric, tmp_path):
    """`python -m runtime simulate FAMILY --set f0=0.6` is the run of the fixed-value module (to rounding: sympy
    writes p_f0 (1 - t) in one and 0.6 - 0.6 t in the other) and records the value it ran at."""
    from runtime.cli import main as runtime_main
    from runtime.core.results import Result
    from runtime.traffic.simulate import simulate

    paths = parametric["gov_family"]
    args = ["--N", "32", "--eps", "0.5", "--t-max", "100"]
    assert runtime_main(["simulate", str(paths["module"]), *args, "--set", "f0=0.6", "--out", str(tmp_path / "a.npz")]) == 0
    ran = Result.load(tmp_path / "a.npz")
    fixed = simulate(load_generated_path(paths["fixed"]), 32, eps=0.5, t_max=100.0)
    np.testing.assert_allclose(ran.r, fixed.r, rtol=0, atol=1e-12)
    assert ran.metadata["model_parameters"] == {"f0": 0.6}
    default = simulate(load_generated_path(paths["module"]), 32, eps=0.5, t_max=100.0)
    assert np.max(np.abs(default.r - fixed.r)) > 1e-3


def test_set_against_the_declared_sign_is_refused_before_deriving(tmp_path, capsys):
    """models/gov_family.py declares f0 positive: `derive --set f0=-0.1` says so in one line, writes nothing."""
    assert derive_main([str(FAMILY), "--set", "f0=-0.1", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "f0 = -1/10 must be positive" in err and "gov_family.py" in err, err
    assert not (tmp_path / "out").exists()
